//! The CPU path's batched kernel: `L` variants of the plain law at once,
//! one per SIMD lane, in f64 and in the learner's own order of operations,
//! so that every lane computes bit for bit what [`crate::cpu::simulate`]
//! (the learner itself) computes for its variant.
//!
//! The lanes of a group share the speed of every trial, so they share
//! everything that depends on where the robot is along the path: the grid
//! lookup, the tabulated environment, the nodes a tick writes and when a
//! trial ends. What differs per lane — the impedance, λ, the environment's
//! scale, the noise — is an array of `L` numbers that the compiler keeps in
//! vector registers (the loops over lanes are written for LLVM's
//! vectoriser; on x86-64 the group runs in a copy compiled for AVX2 where
//! the CPU has it, chosen at run time).
//!
//! Profiles are node-major (`[node][lane]`), so a tick reads and writes
//! one contiguous run of `L` values per node.

// Loops over the lanes index several arrays at once: the form LLVM
// vectorises.
#![allow(clippy::needless_range_loop)]

use silc_learner::{At, Profile};

use crate::model::{SessionModel, Variant};
use crate::outcome::{BLOW_UP_N, Trace};
use crate::rng;
use crate::trial::{Tables, TrialClock};

/// The widest group: 8 f64 lanes are two AVX2 registers per quantity.
pub const MAX_LANES: usize = 8;

/// The value of every lane of a node-major profile at `at`.
#[inline(always)]
fn lanes_at<const L: usize>(at: At, profile: &[[f64; L]]) -> [f64; L] {
    match at {
        At::Node(i) => profile[i],
        At::Between(i, w) => {
            let (a, b) = (&profile[i], &profile[i + 1]);
            std::array::from_fn(|k| a[k] + w * (b[k] - a[k]))
        }
    }
}

/// The integrator's coefficients of one trial, per lane (as
/// `silc_learner::SecondOrder::step` caches them).
struct Coefficients<const L: usize> {
    a: [f64; L],
    b: [f64; L],
    inv_mass: [f64; L],
    inv_det: [f64; L],
}

impl<const L: usize> Coefficients<L> {
    fn new(vs: &[Variant; L], v_eff: f64, h: f64) -> Self {
        let a: [f64; L] = std::array::from_fn(|k| vs[k].stiffness_n_m / vs[k].mass_kg);
        let b: [f64; L] = std::array::from_fn(|k| v_eff * vs[k].damping_n_s_m / vs[k].mass_kg);
        Self {
            a,
            b,
            inv_mass: std::array::from_fn(|k| 1.0 / vs[k].mass_kg),
            inv_det: std::array::from_fn(|k| 1.0 / (1.0 + 0.5 * h * b[k] + 0.25 * h * h * a[k])),
        }
    }

    /// One trapezoidal step of `(y, ẏ)` with input `u`, every lane.
    #[inline(always)]
    fn step(&self, y: &mut [f64; L], ydot: &mut [f64; L], u: &[f64; L], h: f64) {
        for k in 0..L {
            let r0 = y[k] + 0.5 * h * ydot[k];
            let r1 = ydot[k]
                + 0.5 * h * (-self.a[k] * y[k] - self.b[k] * ydot[k])
                + h * u[k] * self.inv_mass[k];
            y[k] = (r0 * (1.0 + 0.5 * h * self.b[k]) + 0.5 * h * r1) * self.inv_det[k];
            ydot[k] = (r1 - 0.5 * h * self.a[k] * r0) * self.inv_det[k];
        }
    }
}

/// A force error the variant stops at, as the learner's path has it.
#[inline(always)]
fn blown(a: f64) -> bool {
    a.is_nan() || a >= BLOW_UP_N
}

/// Whether the lanes kernel computes `variant` of `model` as the learner
/// does: the plain law, moving on every trial.
pub(crate) fn fits(model: &SessionModel, v: &Variant) -> bool {
    let stop = model
        .min_speed_m_s
        .min(silc_learner::config::DEFAULT_STOP_SPEED_M_S);
    model.robustness.is_plain() && (1..=model.trials).all(|j| v.trial_speed(j).abs() >= stop)
}

/// Writes this tick's value of every lane as the learner's `write` does:
/// at the first tick into the node at `s` (if it is one), then the segment
/// from the last tick's point into every node it crosses (`grid` names the
/// grid's nodes: any profile on it).
#[inline(always)]
fn write<const L: usize>(
    grid: &Profile,
    current: &mut [[f64; L]],
    first: bool,
    (s0, y0): (f64, &[f64; L]),
    (s1, y1): (f64, &[f64; L]),
) {
    if first {
        if let Some(i) = grid.node_at(s1) {
            current[i] = *y1;
        }
        return;
    }
    let nodes = grid.segment_nodes(s0, s1);
    if nodes.is_empty() {
        return;
    }
    let slope: [f64; L] = std::array::from_fn(|k| (y1[k] - y0[k]) / (s1 - s0));
    for i in nodes {
        let si = grid.grid().node_s(i);
        for k in 0..L {
            current[i][k] = y0[k] + slope[k] * (si - s0);
        }
    }
}

/// The per-lane state of a trial.
struct LaneState<const L: usize> {
    filt_y: [f64; L],
    filt_ydot: [f64; L],
    error_y: [f64; L],
    error_ydot: [f64; L],
    reference: [f64; L],
    smoothed: [f64; L],
    last_value: [f64; L],
    sum: [f64; L],
    peak: [f64; L],
}

/// Simulates `vs` (all with the same speed of every trial, all fitting the
/// kernel), every trial, into one trace per lane.
#[inline(always)]
pub(crate) fn simulate<const L: usize>(
    model: &SessionModel,
    t: &Tables,
    vs: &[Variant; L],
) -> [Trace; L] {
    let dt = 1.0 / model.rate_hz;
    let follow = dt / (model.reference_time_constant_s + dt);
    let (stiffness, rest, desired) = (t.stiffness.values(), t.rest.values(), t.desired.values());
    let initial = t.initial.values();
    let mut current: Vec<[f64; L]> = initial.iter().map(|&x| [x; L]).collect();
    let mut previous = current.clone();
    let mut traces: [Trace; L] = std::array::from_fn(|_| Trace::default());
    let mut alive = [true; L];
    let learning_rate: [f64; L] = std::array::from_fn(|k| vs[k].learning_rate_m_n);
    let environment_scale: [f64; L] = std::array::from_fn(|k| vs[k].environment_scale);
    let rest_scale: [f64; L] = std::array::from_fn(|k| vs[k].rest_scale);
    let noisy = vs.iter().any(|v| v.noise_n > 0.0);
    for j in 1..=model.trials {
        let speed = vs[0].trial_speed(j);
        let v_eff = speed.max(model.min_speed_m_s);
        let c = Coefficients::new(vs, v_eff, dt);
        previous.copy_from_slice(&current);
        let zero = [0.0; L];
        let mut st = LaneState {
            filt_y: zero,
            filt_ydot: zero,
            error_y: zero,
            error_ydot: zero,
            // At rest on the current profile's start.
            reference: current[0],
            smoothed: zero,
            last_value: zero,
            sum: zero,
            peak: zero,
        };
        let mut clock = TrialClock::new(model, speed);
        let mut last_s = 0.0f64;
        let mut count = 0u64;
        loop {
            let (s, tick) = (clock.s, clock.tick);
            // Every table lies on the grid: one lookup for all.
            let at = t.stiffness.locate(s);
            let (ke, x0, fd) = (at.of(stiffness), at.of(rest), at.of(desired));
            // Sense: the surface pushes back.
            let mut ef = [0.0; L];
            let mut mag = [0.0; L];
            let mut bad = false;
            for k in 0..L {
                let x = st.reference[k] + st.error_y[k];
                let mut force = ke * environment_scale[k] * (x - x0 * rest_scale[k]);
                if noisy && vs[k].noise_n > 0.0 {
                    force += vs[k].noise_n * rng::gaussian(vs[k].seed, j, tick);
                }
                ef[k] = force - fd;
                mag[k] = ef[k].abs();
                bad |= alive[k] & blown(mag[k]);
            }
            if bad {
                for k in 0..L {
                    if alive[k] && blown(mag[k]) {
                        traces[k].push_trial(st.sum[k], count, mag[k]);
                        traces[k].blew_up_at = Some(j);
                        alive[k] = false;
                    }
                }
                if !alive.contains(&true) {
                    return traces;
                }
            }
            for k in 0..L {
                st.sum[k] += mag[k];
                st.peak[k] = st.peak[k].max(mag[k]);
            }
            count += 1;
            // Learn: eq. (15), (21), (18), as the learner's tick.
            let before = lanes_at(at, &previous);
            let ev: [f64; L] = std::array::from_fn(|k| -st.filt_ydot[k]);
            c.step(&mut st.filt_y, &mut st.filt_ydot, &ef, dt);
            let mut value = [0.0; L];
            for k in 0..L {
                // The plain law's gain, share and start weight are 1.
                let learn = -learning_rate[k] * ef[k];
                value[k] = before[k] + learn + ev[k] / v_eff;
            }
            if tick == 0 {
                st.smoothed = before;
            }
            let mut next_reference = [0.0; L];
            for k in 0..L {
                st.smoothed[k] += follow * (value[k] - st.smoothed[k]);
                next_reference[k] = st.filt_y[k] + st.smoothed[k];
            }
            write(
                &t.initial,
                &mut current,
                tick == 0,
                (last_s, &st.last_value),
                (s, &value),
            );
            last_s = s;
            st.last_value = value;
            // Act: the closed loop eq. (10) over the period.
            let u: [f64; L] = std::array::from_fn(|k| -ef[k]);
            c.step(&mut st.error_y, &mut st.error_ydot, &u, dt);
            st.reference = next_reference;
            if !clock.advance() {
                break;
            }
        }
        for k in 0..L {
            if alive[k] {
                traces[k].push_trial(st.sum[k], count, st.peak[k]);
            }
        }
    }
    traces
}
