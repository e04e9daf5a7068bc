//! The CPU path: the variants of a plain-law session on SIMD lanes
//! ([`crate::lanes`]), 8 at a time, on every core (rayon); a session with
//! robustness tools runs the learner itself, one variant at a time. Both
//! are the simulator's surface experiment tick for tick, in f64: the closed
//! loop eq. (10) against the tabulated surface, and they agree bit for bit.

use std::collections::BTreeMap;

use rayon::prelude::*;
use silc_learner::{
    AxisConfig, Impedance, Indexing, Learner, LearnerConfig, Sample, SecondOrder, SpatialFunction,
};

use crate::Progress;
use crate::lanes::{self, MAX_LANES};
use crate::model::{SessionModel, Variant};
use crate::outcome::{BLOW_UP_N, Trace};
use crate::rng;
use crate::trial::{Tables, TrialClock};

/// How the CPU path runs a batch (the benchmark compares them; a sweep
/// takes [`Kernel::best`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// The learner itself, one variant at a time.
    Learner,
    /// `width` variants at once (1, 2, 4 or 8 lanes), compiled for AVX2
    /// where `avx2` and the CPU has it. A variant the lanes do not compute
    /// as the learner does (robustness tools) runs on the learner.
    Lanes { width: usize, avx2: bool },
}

impl Kernel {
    /// The widest lanes, with AVX2 where the CPU has it.
    pub fn best() -> Self {
        Self::Lanes {
            width: MAX_LANES,
            avx2: true,
        }
    }

    /// What runs, in words: the lanes and the instruction set.
    pub fn describe(self) -> String {
        match self {
            Self::Learner => "the learner, one variant at a time".to_owned(),
            Self::Lanes { width, avx2 } => format!(
                "{width} f64 lanes ({})",
                if avx2 && has_avx2() { "AVX2" } else { "SSE2" }
            ),
        }
    }
}

/// Whether this CPU runs AVX2.
pub fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Simulates every variant, counting the ticks done into `progress`.
pub fn run(model: &SessionModel, variants: &[Variant], progress: &Progress) -> Vec<Trace> {
    run_with(model, variants, progress, Kernel::best())
}

/// [`run`] on `kernel`.
///
/// # Panics
/// A lane width other than 1, 2, 4 or 8.
pub fn run_with(
    model: &SessionModel,
    variants: &[Variant],
    progress: &Progress,
    kernel: Kernel,
) -> Vec<Trace> {
    let tables = Tables::new(model);
    let Kernel::Lanes { width, avx2 } = kernel else {
        return variants
            .par_iter()
            .map(|v| {
                let trace = simulate(model, &tables, v);
                progress.add(model.ticks(v));
                trace
            })
            .collect();
    };
    assert!(
        matches!(width, 1 | 2 | 4 | 8),
        "lanes come 1, 2, 4 or 8 wide"
    );
    let avx2 = avx2 && has_avx2();
    let mut traces = vec![Trace::default(); variants.len()];
    let chunks = groups(model, variants, width);
    let done: Vec<Vec<(usize, Trace)>> = chunks
        .par_iter()
        .map(|chunk| {
            let out = match chunk {
                Chunk::Learner(i) => vec![(*i, simulate(model, &tables, &variants[*i]))],
                Chunk::Lanes(indices) => match width {
                    1 => on_lanes::<1>(model, &tables, variants, indices, avx2),
                    2 => on_lanes::<2>(model, &tables, variants, indices, avx2),
                    4 => on_lanes::<4>(model, &tables, variants, indices, avx2),
                    _ => on_lanes::<8>(model, &tables, variants, indices, avx2),
                },
            };
            progress.add(out.iter().map(|(i, _)| model.ticks(&variants[*i])).sum());
            out
        })
        .collect();
    for (i, trace) in done.into_iter().flatten() {
        traces[i] = trace;
    }
    traces
}

/// A unit of work: variants on lanes (the same speed on every trial), or
/// one on the learner.
enum Chunk {
    Lanes(Vec<usize>),
    Learner(usize),
}

/// The variants in chunks of `width` lanes that share the speed of every
/// trial; those the lanes do not fit run on the learner.
fn groups(model: &SessionModel, variants: &[Variant], width: usize) -> Vec<Chunk> {
    let mut by_pace: BTreeMap<(u64, u64), Vec<usize>> = BTreeMap::new();
    let mut chunks = Vec::new();
    for (i, v) in variants.iter().enumerate() {
        if lanes::fits(model, v) && learner_config(model, v).validate().is_ok() {
            by_pace
                .entry((v.speed_m_s.to_bits(), v.speed_change_m_s.to_bits()))
                .or_default()
                .push(i);
        } else {
            chunks.push(Chunk::Learner(i));
        }
    }
    for indices in by_pace.into_values() {
        chunks.extend(indices.chunks(width).map(|c| Chunk::Lanes(c.to_vec())));
    }
    chunks
}

/// The variants at `indices` (at most `L`) on `L` lanes, the spare lanes
/// running copies of the first.
fn on_lanes<const L: usize>(
    model: &SessionModel,
    tables: &Tables,
    variants: &[Variant],
    indices: &[usize],
    avx2: bool,
) -> Vec<(usize, Trace)> {
    let vs: [Variant; L] =
        std::array::from_fn(|k| variants[indices.get(k).copied().unwrap_or(indices[0])]);
    let traces = lanes_dispatch::<L>(model, tables, &vs, avx2);
    indices.iter().copied().zip(traces).collect()
}

/// The lanes, in the AVX2 copy where `avx2` (the CPU was asked).
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn lanes_dispatch<const L: usize>(
    model: &SessionModel,
    tables: &Tables,
    vs: &[Variant; L],
    avx2: bool,
) -> [Trace; L] {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: `run_with` asked the CPU: it runs AVX2.
        return unsafe { lanes_avx2::<L>(model, tables, vs) };
    }
    lanes::simulate::<L>(model, tables, vs)
}

/// The lanes compiled for AVX2 (the kernel is inlined here). Exact as the
/// portable copy: Rust never fuses a multiply and an add on its own.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn lanes_avx2<const L: usize>(
    model: &SessionModel,
    tables: &Tables,
    vs: &[Variant; L],
) -> [Trace; L] {
    lanes::simulate::<L>(model, tables, vs)
}

/// The learner of variant `v`.
fn learner_config(model: &SessionModel, v: &Variant) -> LearnerConfig {
    LearnerConfig {
        impedance: Impedance {
            mass_kg: v.mass_kg,
            damping_n_s_m: v.damping_n_s_m,
            stiffness_n_m: v.stiffness_n_m,
        },
        learning_rate_m_n: v.learning_rate_m_n,
        min_speed_m_s: model.min_speed_m_s,
        stop_speed_m_s: model
            .min_speed_m_s
            .min(silc_learner::config::DEFAULT_STOP_SPEED_M_S),
        reference_time_constant_s: model.reference_time_constant_s,
        control_period_s: 1.0 / model.rate_hz,
        grid: model.grid,
        indexing: Indexing::Space,
        // The force error is handed in: fd is not read from here.
        axes: vec![AxisConfig {
            desired_force_n: SpatialFunction::constant(0.0),
        }],
        robustness: model.robustness,
        reference_rate: None,
    }
}

/// One variant, all its trials, on the learner.
pub(crate) fn simulate(model: &SessionModel, t: &Tables, v: &Variant) -> Trace {
    let dt = 1.0 / model.rate_hz;
    let config = learner_config(model, v);
    let imp = config.impedance;
    let mut trace = Trace::default();
    let Ok(mut learner) = Learner::with_initial(config, vec![t.initial.clone()]) else {
        // Parameters the learner refuses: nothing to learn with.
        trace.blew_up_at = Some(1);
        return trace;
    };
    'trials: for j in 1..=model.trials {
        let speed = v.trial_speed(j);
        let v_eff = speed.max(model.min_speed_m_s);
        learner.begin_trial(0.0);
        let mut error = SecondOrder::default();
        // At rest on the current profile's start.
        let mut reference = learner.start_offset(0, 0.0);
        let mut clock = TrialClock::new(model, speed);
        let (mut sum, mut count, mut peak) = (0.0f64, 0u64, 0.0f64);
        loop {
            let (s, tick) = (clock.s, clock.tick);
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
                t_s: clock.time,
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
            if !clock.advance() {
                break;
            }
        }
        learner.end_trial();
        trace.push_trial(sum, count, peak);
    }
    trace
}
