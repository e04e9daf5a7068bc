//! Identifying a robot from one of its trials, as it ran: the samples of
//! reference, position and force along the first normal, tick by tick.
//!
//! In a trial the robot is not free: a surface or a person pushes it, and
//! its impedance gives way by `e = x − xr`, `m·ë + v·c·ė + k·e = −(f − fd)`
//! (eq. 10, the session's target impedance). That part of the motion is
//! worked out from the measured force and taken off the position; what is
//! left is how the robot realises its reference (the loop's delay, its
//! position controller's lag), fitted as [`identify_response`] does. The
//! force sensor's noise is read from the force's tick-to-tick change
//! (robust to the contact's slower force); its bias cannot be told in a
//! trial (there is no moment at rest and out of contact the data can
//! vouch for), so it is left unknown.

use serde::Serialize;
use silc_learner::{TeachingSession, TrialSample};
use silc_sim::robot::ClosedLoopRobot;

use crate::identify::{NotIdentifiable, Response, Sensor, identify_response, predict};
use crate::tune::RobotModel;

/// The most points of the measured and modelled traces kept for a plot.
pub const TRACE_POINTS: usize = 600;

/// A robot identified from a trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observed {
    /// How it realises its reference, with the fit's quality.
    pub response: Response,
    /// The force sensor's noise (N, a standard deviation).
    pub noise_n: f64,
    /// The model the tuner is given: the response, the sensor's noise
    /// (its bias unknown, taken as none).
    pub model: RobotModel,
    /// The position along the first normal as measured and as the model
    /// gives it, at up to [`TRACE_POINTS`] instants.
    pub trace: Trace,
}

/// The position measured and modelled, for a plot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    pub t_s: Vec<f64>,
    pub measured_m: Vec<f64>,
    pub modelled_m: Vec<f64>,
}

/// A response identified again differs from an earlier one by more than
/// this delay (s) or this share of its lag: the robot drifted, and is tuned
/// for again. The identification's own accuracy on a trial.
pub const DRIFT_DELAY_S: f64 = 0.005;
pub const DRIFT_LAG: f64 = 0.2;

/// Whether the robot's response `now` drifted from `before`.
pub fn drifted(before: &Response, now: &Response) -> bool {
    let (a, b) = (before.lag.time_constant_s(), now.lag.time_constant_s());
    (now.delay_s - before.delay_s).abs() > DRIFT_DELAY_S
        || (a.max(b) > 0.0 && ((b - a).abs() / a.max(1e-3)) > DRIFT_LAG)
}

/// Identifies the robot that ran `samples` (a trial of `session`).
///
/// # Errors
/// What [`identify_response`] refuses (too short, too little excitation, a
/// poor fit, a value not finite), and samples not one tick apart.
pub fn identify_trial(
    session: &TeachingSession,
    samples: &[TrialSample],
) -> Result<Observed, NotIdentifiable> {
    let dt = match samples {
        [a, b, ..] => b.t_s - a.t_s,
        _ => return Err(NotIdentifiable::TooShort(samples.len(), 2)),
    };
    if !(dt.is_finite() && dt > 0.0) {
        return Err(NotIdentifiable::NotFinite(1));
    }
    // The impedance's give under the measured force, taken off the
    // position: what the reference alone made of it.
    let mut give = ClosedLoopRobot::new(session.impedance, true, 1);
    give.reset([0.0]);
    let fd = session.desired_force_n.first();
    let mut reference = Vec::with_capacity(samples.len());
    let mut free = Vec::with_capacity(samples.len());
    let mut gave = Vec::with_capacity(samples.len());
    for s in samples {
        let e = give.position(0);
        gave.push(e);
        reference.push(s.reference_m[0]);
        free.push(s.position_m[0] - e);
        let error = s.force_n[0] - fd.map_or(0.0, |f| f.eval(s.s_m));
        if !error.is_finite() {
            return Err(NotIdentifiable::NotFinite(reference.len() - 1));
        }
        give.step(&[0.0], &[error], s.speed_m_s, session.min_speed_m_s, dt);
    }
    let response = identify_response(dt, &reference, &free)?;
    let noise_n = tick_noise(samples);
    let model = RobotModel {
        delay_s: response.delay_s,
        lag: response.lag,
        sensor: Some(Sensor {
            bias_n: 0.0,
            noise_n,
            drift_n: 0.0,
        }),
    };
    let modelled = predict(dt, &reference, &response);
    let offset = free.iter().zip(&modelled).map(|(x, m)| x - m).sum::<f64>() / free.len() as f64;
    let every = samples.len().div_ceil(TRACE_POINTS).max(1);
    let picked = (0..samples.len()).step_by(every);
    Ok(Observed {
        response,
        noise_n,
        model,
        trace: Trace {
            t_s: picked
                .clone()
                .map(|k| samples[k].t_s - samples[0].t_s)
                .collect(),
            measured_m: picked.clone().map(|k| samples[k].position_m[0]).collect(),
            modelled_m: picked.map(|k| modelled[k] + offset + gave[k]).collect(),
        },
    })
}

/// A world for a session on a robot that is not simulated: the surface
/// (or the person, as the spring they are about where they want the
/// robot) its trials showed ([`Estimate`](crate::Estimate), along the
/// first normal), at the session's planned pace or `speed_m_s` in every
/// trial; what the tuner simulates the robot's model in.
///
/// # Errors
/// The session and the estimate do not make a scenario (a bad pace, an
/// estimate on another grid).
pub fn world_of(
    session: &TeachingSession,
    estimate: &crate::Estimate,
    speed_m_s: f64,
) -> Result<silc_sim::ScenarioConfig, crate::LabError> {
    use silc_learner::{PlannedSpeed, SpatialFunction};
    let table = |values: &[f64]| SpatialFunction::Table {
        points: estimate
            .grid
            .node_positions()
            .zip(values.iter().copied())
            .collect(),
    };
    let mut session = session.clone();
    session.speed = session.speed.or(Some(PlannedSpeed::Constant { speed_m_s }));
    let world = silc_sim::WorldSpec {
        name: "estimated from the session's trials".into(),
        description: String::new(),
        environment: silc_sim::EnvironmentSpec::Surface {
            stiffness_n_m: table(&estimate.stiffness_n_m),
            rest_position_m: vec![table(&estimate.rest_m)],
            damping_n_s_m: 0.0,
        },
        iterations: 10,
        force_noise_n: 0.0,
        seed: 0,
        robot_impedance: None,
        rbfnn: silc_sim::RbfnnSpec::default(),
        realism: silc_sim::Realism::default(),
        pushes: Vec::new(),
        speed: None,
    };
    silc_sim::ScenarioConfig::from_parts(session, world)
        .map_err(|e| crate::LabError::invalid("estimate", e.to_string()))
}

/// The sensor's noise from the force's change from one tick to the next:
/// white noise of σ changes by σ·√2; a contact's force, far slower, hardly
/// at all. The median absolute change, robust to a few jumps.
fn tick_noise(samples: &[TrialSample]) -> f64 {
    let mut changes: Vec<f64> = samples
        .windows(2)
        .map(|w| (w[1].force_n[0] - w[0].force_n[0]).abs())
        .collect();
    if changes.is_empty() {
        return 0.0;
    }
    let mid = changes.len() / 2;
    let (_, median, _) = changes.select_nth_unstable_by(mid, f64::total_cmp);
    // The median of |N(0, 2σ²)| is 0.6745·√2·σ.
    *median / (0.6745 * std::f64::consts::SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use silc_sim::{Method, RunOptions};

    /// A preset's first trial on a robot with `delay_s` and a critically
    /// damped controller of whole time constant `tau_s`, its sensor 0.5 N
    /// off and 0.3 N noisy.
    fn first_trial(preset: &str, delay_s: f64, tau_s: f64) -> (TeachingSession, Vec<TrialSample>) {
        let mut c = silc_sim::built_in(preset).unwrap();
        c.realism.latency_s = delay_s;
        c.realism.controller_bandwidth_hz = Some(2.0 / tau_s / std::f64::consts::TAU);
        c.realism.force_bias_n = 0.5;
        c.force_noise_n = 0.3;
        let options = RunOptions {
            iterations: Some(1),
            record_every: Some(1),
            ..RunOptions::default()
        };
        let mut report = silc_sim::run(&c, Method::Silc, options).unwrap();
        (c.session(), report.iterations.remove(0).samples)
    }

    #[test]
    fn a_robot_in_contact_is_identified_from_its_first_trial() {
        for preset in ["teach-one-obstacle", "surface-fd1"] {
            for (delay, tau) in [(0.04, 0.03), (0.01, 0.01), (0.025, 0.06)] {
                let (session, samples) = first_trial(preset, delay, tau);
                let o = identify_trial(&session, &samples).unwrap();
                let r = &o.response;
                assert!(
                    (r.delay_s - delay).abs() <= 0.005,
                    "{preset} {delay} {tau}: {r:?}"
                );
                let lag = r.lag.time_constant_s();
                assert!(
                    (lag / tau - 1.0).abs() <= 0.2,
                    "{preset} {delay} {tau}: {r:?}"
                );
                assert!(
                    (o.noise_n - 0.3).abs() < 0.05,
                    "{preset}: noise {}",
                    o.noise_n
                );
                assert!(o.trace.t_s.len() <= TRACE_POINTS && o.trace.t_s.len() > 100);
                let worst = o
                    .trace
                    .measured_m
                    .iter()
                    .zip(&o.trace.modelled_m)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                let (lo, hi) = o
                    .trace
                    .measured_m
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(*x), hi.max(*x)));
                assert!(
                    worst < 0.05 * (hi - lo),
                    "{preset}: the trace is off by {worst} m of {} m",
                    hi - lo
                );
            }
        }
    }

    #[test]
    fn a_drift_is_a_change_past_the_identifications_own_accuracy() {
        let r = |delay_s, tau_s| Response {
            delay_s,
            lag: crate::identify::Lag::First { tau_s },
            residual_m: 0.0,
            explained: 1.0,
            samples: 1000,
        };
        assert!(!drifted(&r(0.040, 0.030), &r(0.043, 0.034)));
        assert!(
            drifted(&r(0.040, 0.030), &r(0.047, 0.030)),
            "a delay 7 ms longer"
        );
        assert!(
            drifted(&r(0.040, 0.030), &r(0.040, 0.040)),
            "a lag a third longer"
        );
        assert!(!drifted(&r(0.0, 0.0), &r(0.0, 0.0)));
    }

    #[test]
    fn a_trial_whose_reference_did_not_move_says_so() {
        // The realistic surface's first trial holds its reference (no
        // in-trial feedback, nothing learned yet).
        let (session, samples) = first_trial("surface-realistic", 0.02, 0.04);
        match identify_trial(&session, &samples) {
            Err(NotIdentifiable::TooLittleExcitation { .. }) => {}
            other => panic!("{other:?}"),
        }
    }
}
