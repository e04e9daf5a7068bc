//! The CPU path: every variant on its own core (rayon), in f64, the
//! learner itself (with the session's robustness tools) against the closed
//! loop eq. (10) and the tabulated surface: the simulator's surface
//! experiment tick for tick.

use rayon::prelude::*;
use silc_learner::{
    AxisConfig, Impedance, Indexing, Learner, LearnerConfig, Profile, Sample, SecondOrder,
    SpatialFunction,
};

use crate::Progress;
use crate::model::{SessionModel, Variant};
use crate::outcome::{BLOW_UP_N, Trace};
use crate::rng;

/// Simulates every variant, counting the ticks done into `progress`.
pub fn run(model: &SessionModel, variants: &[Variant], progress: &Progress) -> Vec<Trace> {
    let tables = Tables::new(model);
    variants
        .par_iter()
        .map(|v| {
            let trace = simulate(model, &tables, v);
            progress.add(model.ticks(v));
            trace
        })
        .collect()
}

/// The environment and desired force as profiles, shared by all variants.
pub(crate) struct Tables {
    stiffness: Profile,
    rest: Profile,
    desired: Profile,
    initial: Profile,
}

impl Tables {
    pub(crate) fn new(model: &SessionModel) -> Self {
        Self {
            stiffness: model.profile(&model.stiffness_n_m),
            rest: model.profile(&model.rest_m),
            desired: model.profile(&model.desired_n),
            initial: model.profile(&model.initial_m),
        }
    }
}

/// One variant, all its trials.
pub(crate) fn simulate(model: &SessionModel, t: &Tables, v: &Variant) -> Trace {
    let grid = model.grid;
    let length = grid.length;
    let dt = 1.0 / model.rate_hz;
    let imp = Impedance {
        mass_kg: v.mass_kg,
        damping_n_s_m: v.damping_n_s_m,
        stiffness_n_m: v.stiffness_n_m,
    };
    let config = LearnerConfig {
        impedance: imp,
        learning_rate_m_n: v.learning_rate_m_n,
        min_speed_m_s: model.min_speed_m_s,
        stop_speed_m_s: model
            .min_speed_m_s
            .min(silc_learner::config::DEFAULT_STOP_SPEED_M_S),
        reference_time_constant_s: model.reference_time_constant_s,
        control_period_s: dt,
        grid,
        indexing: Indexing::Space,
        // The force error is handed in: fd is not read from here.
        axes: vec![AxisConfig {
            desired_force_n: SpatialFunction::constant(0.0),
        }],
        robustness: model.robustness,
        reference_rate: None,
    };
    let mut trace = Trace::default();
    let Ok(mut learner) = Learner::with_initial(config, vec![t.initial.clone()]) else {
        // Parameters the learner refuses: nothing to learn with.
        trace.blew_up_at = Some(1);
        return trace;
    };
    'trials: for j in 1..=model.trials {
        let speed = v.trial_speed(j);
        let v_eff = speed.max(model.min_speed_m_s);
        let limit = silc_learner::trial_time_limit_s(length / speed);
        learner.begin_trial(0.0);
        let mut error = SecondOrder::default();
        // At rest on the current profile's start.
        let mut reference = learner.start_offset(0, 0.0);
        let (mut plan_s, mut time) = (0.0f64, 0.0f64);
        let (mut sum, mut count, mut peak) = (0.0f64, 0u64, 0.0f64);
        let mut tick = 0u32;
        loop {
            let s = plan_s;
            // Sense: the surface pushes back.
            let x = reference + error.y;
            let ke = t.stiffness.at(s) * v.environment_scale;
            let mut force = ke * (x - t.rest.at(s) * v.rest_scale);
            if v.noise_n > 0.0 {
                force += v.noise_n * rng::gaussian(v.seed, j, tick);
            }
            let ef = force - t.desired.at(s);
            let a = ef.abs();
            if a.is_nan() || a >= BLOW_UP_N {
                trace.push_trial(sum, count, a);
                trace.blew_up_at = Some(j);
                break 'trials;
            }
            sum += a;
            count += 1;
            peak = peak.max(a);
            // Learn: the learner's tick, eq. (15), (21), (18).
            let sample = Sample {
                t_s: time,
                s_m: s,
                speed_m_s: speed,
                position_m: &[x],
                velocity_m_s: &[0.0],
                force_n: &[force],
            };
            let next_reference = match learner.tick_with_force_error(&sample, &[ef]) {
                Ok(r) => r[0],
                Err(_) => {
                    trace.push_trial(sum, count, a);
                    trace.blew_up_at = Some(j);
                    break 'trials;
                }
            };
            // Act: the closed loop eq. (10) over the period.
            error.step(&imp, v_eff, -ef, dt);
            reference = next_reference;
            let at_end = plan_s >= length;
            plan_s = (plan_s + speed * dt).min(length);
            time += dt;
            tick += 1;
            if at_end || time >= limit {
                break;
            }
        }
        learner.end_trial();
        trace.push_trial(sum, count, peak);
    }
    trace
}
