//! The standard robustness tools of iterative learning control, each a
//! session parameter and each off in the paper's plain law:
//!
//! - a **Q-filter** on each trial's update: a zero-phase low-pass across
//!   `s`, so that what one trial learns from a spike (a tap, a sensor glitch)
//!   is spread over a length the robot can follow instead of kept as a
//!   step. Filtering the *update* rather than the whole profile keeps the
//!   learned path free of bias for anything longer than the cut-off: the
//!   fixed point is `Q(ef) = 0`, not `Q(x) = x` (Bristow, Tharayil and
//!   Alleyne, "A survey of iterative learning control", IEEE Control
//!   Systems 26(3), 2006, §"Robustness"; Longman, "Iterative learning
//!   control and repetitive control for engineering practice", IJC 73(10),
//!   2000, on zero-phase filtering of the update);
//! - a **bound on the path change per trial**: no trial moves the learned
//!   path (or the reference it commands) more than this from where it
//!   began, so one wild trial cannot undo the good ones;
//! - a **force deadband**: force errors smaller than this are not learned
//!   from (sensor noise, a small bias);
//! - a **soft start**: over the first metres a trial travels, the update is
//!   eased in by a raised cosine, so that a trial starting at rest with a
//!   force error does not kick the reference (`ev/v` with `v` floored at
//!   `v_min` is at its largest there).
//!
//! - **learning between trials** (`in_trial_feedback`): eq. (18) adds the
//!   force filter `e0f` to the reference *within* the trial, and eq. (21)
//!   its rate `ev/v` to the update, on the assumption that the robot
//!   realises the target impedance at once, so that its own deflection
//!   cancels `e0f` and the robot ends on `x̂d`. That cancellation is a
//!   feedback loop of gain `ke/k` (contact over target stiffness) through
//!   the robot's latency and its controller's lag: on a real cell, or on a
//!   contact stiffer than the impedance, it rings or diverges. A share
//!   below 1 scales both terms (0: the reference is the learned path, the
//!   robot's own impedance takes the contact, and the session learns from
//!   one trial to the next only — the "previous-cycle" learning of ILC);
//! - a **phase lead** (`learning_lead_s`): with latency, what the reference
//!   did at `s` shows in the force a while later. The update of `s` is
//!   taken from the force error measured `lead` later (written behind the
//!   robot as it goes, so it serves the next trial), the non-causal lead of
//!   ILC practice (Wang and Longman, "Use of non-causal digital signal
//!   processing in learning and repetitive control", Adv. Astronautical
//!   Sciences 90, 1996; Longman 2000, §"phase cancellation"). With the
//!   Q-filter it keeps the learning monotonic where the lag would turn it
//!   round.
//!
//! And the **rate limit of the commanded reference** (speed and
//! acceleration, from the robot's safety limits), with anti-windup: where
//! the limit holds the reference back, the learner learns the reference it
//! actually commanded, not the one it wanted (the back-calculation of ILC
//! with saturated inputs), so that the next trial starts from where the
//! robot really was.

use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, positive};
use crate::grid::Profile;

/// The robustness options of a session. A field left out of the JSON takes
/// the recommended value ([`Robustness::RECOMMENDED`]); `null` turns it off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Robustness {
    /// The Q-filter's cut-off wavelength (m): parts of a trial's update
    /// shorter than this along `s` are attenuated (to 1/√2 at the cut-off).
    #[serde(default = "recommended::q_filter")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0, maximum = 100))]
    pub q_filter_m: Option<f64>,
    /// The most a trial may change the learned path anywhere (m).
    #[serde(default = "recommended::max_change")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0, maximum = 100))]
    pub max_change_per_trial_m: Option<f64>,
    /// Force errors within ± this (N) are not learned from.
    #[serde(default = "recommended::deadband")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0, maximum = 10000))]
    pub force_deadband_n: Option<f64>,
    /// The distance (m) over which a trial's update is eased in.
    #[serde(default = "recommended::soft_start")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0, maximum = 100))]
    pub soft_start_m: Option<f64>,
    /// Tares the force sensor over the first this-many seconds of each
    /// trial: their mean force error is taken as the sensor's bias and
    /// subtracted from then on (nothing is learned meanwhile). Only for
    /// sessions that start out of contact with nobody touching the robot
    /// (teaching with `fd = 0`); off by default.
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0, maximum = 10))]
    pub force_tare_s: Option<f64>,
    /// The share (0 to 1) of the current trial's force filter `e0f` the
    /// reference takes, and of its rate `ev/v` the update: 1 or absent is
    /// eq. (18)/(21) as they stand; 0 learns between trials only (for
    /// robots that do not realise the impedance at once: latency, a slow
    /// controller, a contact stiffer than the impedance). Off by default.
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(minimum = 0, maximum = 1))]
    pub in_trial_feedback: Option<f64>,
    /// The phase lead of the update (s): the learned path at `s` is
    /// corrected by the force error measured this long after the robot
    /// passed `s` (its latency, its controller's lag, the contact's
    /// response). Off by default (the update at `s` from the error at `s`).
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0, maximum = 1))]
    pub learning_lead_s: Option<f64>,
    /// After this many trials at the full learning rate, trial `j` learns
    /// with `λ·n/j`: what a noisy sensor adds to each trial averages out
    /// instead of being learned again and again (the decreasing gain of
    /// stochastic ILC). Counted from the session's start, its last reset
    /// and its last change of parameters or obstacles. Off by default.
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0, maximum = 1000000))]
    pub gain_decay_after_trials: Option<f64>,
}

mod recommended {
    pub fn q_filter() -> Option<f64> {
        super::Robustness::RECOMMENDED.q_filter_m
    }
    pub fn max_change() -> Option<f64> {
        super::Robustness::RECOMMENDED.max_change_per_trial_m
    }
    pub fn deadband() -> Option<f64> {
        super::Robustness::RECOMMENDED.force_deadband_n
    }
    pub fn soft_start() -> Option<f64> {
        super::Robustness::RECOMMENDED.soft_start_m
    }
}

impl Default for Robustness {
    fn default() -> Self {
        Self::RECOMMENDED
    }
}

impl Robustness {
    /// How long a force tare averages at a trial's start (s), where a
    /// sensor is tared because its bias is not known: the tuner's, and a
    /// cautious trial's ([`cautious`](Self::cautious)).
    pub const TARE_S: f64 = 0.2;

    /// These tools for a trial on a robot whose response is not known yet
    /// (a session in [`Tuning::Auto`](crate::Tuning::Auto) before the tuner
    /// has identified it): learning between trials only. The force does
    /// not feed back into the reference within the trial, so an unknown
    /// latency or a slow controller cannot set that loop ringing; the
    /// robot's own impedance takes the contact or the person's push, and
    /// what the trial learns is learned after it. A session that `teaches`
    /// ([`TeachingSession::teaches`](crate::TeachingSession::teaches):
    /// its trials start out of contact, nobody touching the robot) has its
    /// sensor tared at each trial's start too, where it is not already: a
    /// bias nobody knows yet, learned from, moves the path for ever — and
    /// the person pushes against it in every trial after.
    #[must_use]
    pub fn cautious(&self, teaches: bool) -> Self {
        Self {
            in_trial_feedback: Some(0.0),
            force_tare_s: self.force_tare_s.or(teaches.then_some(Self::TARE_S)),
            ..*self
        }
    }

    /// Every tool off: the paper's law eq. (21) as it stands.
    pub const PLAIN: Self = Self {
        q_filter_m: None,
        max_change_per_trial_m: None,
        force_deadband_n: None,
        soft_start_m: None,
        force_tare_s: None,
        in_trial_feedback: None,
        learning_lead_s: None,
        gain_decay_after_trials: None,
    };

    /// The defaults of a teaching session (see docs/src/robustness.md for the
    /// evidence): a 30 cm Q-filter, at most 4 cm of change per trial, a
    /// 0.02 N deadband (below the default accept threshold, 0.05 N), a 2 cm
    /// soft start. With them, the change a 40 N drag leaves has a slope
    /// below 1 (the bound's ±4 cm swing spread by the filter's σ = 4 cm).
    pub const RECOMMENDED: Self = Self {
        q_filter_m: Some(0.3),
        max_change_per_trial_m: Some(0.04),
        force_deadband_n: Some(0.02),
        soft_start_m: Some(0.02),
        force_tare_s: None,
        in_trial_feedback: None,
        learning_lead_s: None,
        gain_decay_after_trials: None,
    };

    /// Whether every tool is off.
    pub fn is_plain(&self) -> bool {
        *self == Self::PLAIN
    }

    /// Checks the numbers.
    ///
    /// # Errors
    /// A value that is not finite and positive (or, for the deadband, not
    /// finite and non-negative), or beyond a sane bound.
    pub fn validate(&self, field: &str) -> Result<(), LearnerError> {
        for (name, value, max) in [
            ("q_filter_m", self.q_filter_m, 100.0),
            ("max_change_per_trial_m", self.max_change_per_trial_m, 100.0),
            ("soft_start_m", self.soft_start_m, 100.0),
            ("force_deadband_n", self.force_deadband_n, 1e4),
            ("force_tare_s", self.force_tare_s, 10.0),
            ("learning_lead_s", self.learning_lead_s, 1.0),
            ("gain_decay_after_trials", self.gain_decay_after_trials, 1e6),
        ] {
            if let Some(v) = value {
                let field = format!("{field}.{name}");
                positive(&field, v)?;
                if v > max {
                    return Err(LearnerError::out_of_range(
                        field,
                        v,
                        &format!("must be at most {max}"),
                    ));
                }
            }
        }
        if let Some(share) = self.in_trial_feedback
            && !(0.0..=1.0).contains(&share)
        {
            return Err(LearnerError::out_of_range(
                format!("{field}.in_trial_feedback"),
                share,
                "must be between 0 and 1",
            ));
        }
        Ok(())
    }

    /// The learning rate's factor in the `trial`-th trial (from 1) since the
    /// learning began: 1, or `n/trial` past the decay's start `n`.
    #[inline]
    pub fn gain_factor(&self, trial: u32) -> f64 {
        match self.gain_decay_after_trials {
            Some(n) if f64::from(trial) > n => n / f64::from(trial),
            _ => 1.0,
        }
    }

    /// The share of the in-trial feedback terms (1: the paper's).
    #[inline]
    pub fn feedback_share(&self) -> f64 {
        self.in_trial_feedback.unwrap_or(1.0)
    }

    /// `ef` through the deadband: zero within it, shifted towards zero by
    /// its width outside (continuous, so no step where it starts).
    #[inline]
    pub fn deadband(&self, ef: f64) -> f64 {
        match self.force_deadband_n {
            Some(d) => (ef.abs() - d).max(0.0).copysign(ef),
            None => ef,
        }
    }

    /// The weight of the update after `travelled_m` of a trial: a raised
    /// cosine from 0 to 1 over the soft start, 1 without one.
    #[inline]
    pub fn start_weight(&self, travelled_m: f64) -> f64 {
        match self.soft_start_m {
            Some(l) if travelled_m < l => {
                0.5 * (1.0 - (std::f64::consts::PI * travelled_m / l).cos())
            }
            _ => 1.0,
        }
    }

    /// `value` kept within the per-trial bound `b` around `start`: the
    /// change passes unaltered up to `b/2` and then bends smoothly onto
    /// `±b` (a hard clamp would stop the robot dead at the bound, with a
    /// jolt a person feels and a kick in the reference).
    #[inline]
    pub fn bound(&self, start: f64, value: f64) -> f64 {
        match self.max_change_per_trial_m {
            Some(b) => {
                let d = value - start;
                let knee = 0.5 * b;
                if d.abs() <= knee {
                    value
                } else {
                    start + (knee + knee * ((d.abs() - knee) / knee).tanh()).copysign(d)
                }
            }
            None => value,
        }
    }

    /// Applies the Q-filter to the change from `start` to `profile` (same
    /// grid), `profile = start + Q(profile − start)`, and keeps every node
    /// within the per-trial bound of `start`. `scratch` is reused.
    pub fn filter_update(&self, start: &Profile, profile: &mut Profile, scratch: &mut Vec<f64>) {
        if let Some(b) = self.max_change_per_trial_m {
            // Written between ticks, a node may lie a hair outside.
            let values = profile
                .values()
                .iter()
                .zip(start.values())
                .map(|(p, s)| p.clamp(s - b, s + b))
                .collect();
            if let Ok(bounded) = Profile::from_values(*profile.grid(), values) {
                *profile = bounded;
            }
        }
        let Some(cutoff) = self.q_filter_m else {
            return;
        };
        let cell = profile.grid().cell;
        let delta: Vec<f64> = profile
            .values()
            .iter()
            .zip(start.values())
            .map(|(p, s)| p - s)
            .collect();
        gaussian_smooth(&delta, gaussian_sigma(cutoff) / cell, scratch);
        let values = scratch
            .iter()
            .zip(start.values())
            .map(|(d, s)| s + d)
            .collect();
        if let Ok(filtered) = Profile::from_values(*profile.grid(), values) {
            *profile = filtered;
        }
    }
}

/// The standard deviation (m) of the Gaussian whose gain at wavelength
/// `cutoff_m` is 1/√2: its response is `exp(−2π²σ²/λ²)`.
pub fn gaussian_sigma(cutoff_m: f64) -> f64 {
    cutoff_m * std::f64::consts::LN_2.sqrt() / std::f64::consts::TAU
}

/// Zero-phase smoothing of `values` with a Gaussian of `sigma` nodes,
/// truncated at ±3σ. At the ends the kernel is renormalised over the nodes
/// that exist: no padding pulls the ends towards zero, and no
/// extrapolation steepens an update running into an end (within 3σ of an
/// end a slope is flattened, which errs on the side of learning less).
pub fn gaussian_smooth(values: &[f64], sigma: f64, out: &mut Vec<f64>) {
    out.clear();
    let n = values.len();
    if sigma < 0.5 || n < 2 {
        out.extend_from_slice(values);
        return;
    }
    let reach = (3.0 * sigma).ceil() as usize;
    let kernel: Vec<f64> = (0..=reach)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    out.extend((0..n).map(|i| {
        let lo = i.saturating_sub(reach);
        let hi = (i + reach).min(n - 1);
        let (mut sum, mut weight) = (0.0, 0.0);
        for (j, v) in values.iter().enumerate().take(hi + 1).skip(lo) {
            let w = kernel[i.abs_diff(j)];
            sum += w * v;
            weight += w;
        }
        sum / weight
    }));
}

/// A limit on how fast the commanded reference may move along a normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct RateLimit {
    /// The highest rate of the reference offset (m/s).
    pub speed_m_s: f64,
    /// The highest change of that rate (m/s²).
    pub accel_m_s2: f64,
}

impl RateLimit {
    /// Checks the numbers.
    ///
    /// # Errors
    /// Not finite and positive.
    pub fn validate(&self, field: &str) -> Result<(), LearnerError> {
        positive(&format!("{field}.speed_m_s"), self.speed_m_s)?;
        positive(&format!("{field}.accel_m_s2"), self.accel_m_s2)?;
        Ok(())
    }

    /// The tighter of two limits, field by field.
    pub fn tighter(self, other: Self) -> Self {
        Self {
            speed_m_s: self.speed_m_s.min(other.speed_m_s),
            accel_m_s2: self.accel_m_s2.min(other.accel_m_s2),
        }
    }
}

/// The state of one axis's rate limiter.
#[derive(Debug, Clone, Copy, Default)]
pub struct RateLimiter {
    /// The last output and its rate; `None` before the first tick.
    state: Option<(f64, f64)>,
    /// The last target, for its rate.
    last_target: f64,
}

impl RateLimiter {
    /// Forgets where it was: the next step starts at its target.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Starts at `x`, at rest (where the robot is when a trial begins).
    pub fn start_at(&mut self, x: f64) {
        self.state = Some((x, 0.0));
        self.last_target = x;
    }

    /// The output for `target` one period `dt_s` on: the target itself
    /// where it can be reached within the limits, otherwise a chase at the
    /// highest rate that can still brake onto it. Returns the output and
    /// whether the limit held it back.
    #[inline]
    pub fn step(&mut self, limit: &RateLimit, target: f64, dt_s: f64) -> (f64, bool) {
        let (x, r) = match self.state {
            Some(s) => s,
            None => {
                // The first tick: the reference starts where it is.
                self.state = Some((target, 0.0));
                self.last_target = target;
                return (target, false);
            }
        };
        let target_rate = (target - self.last_target) / dt_s;
        self.last_target = target;
        let reach = (target - x) / dt_s;
        let dv = limit.accel_m_s2 * dt_s;
        if reach.abs() <= limit.speed_m_s && (reach - r).abs() <= dv {
            self.state = Some((target, reach));
            return (target, false);
        }
        let d = target - x;
        // The fastest closing rate that still stops on the target when the
        // rate falls by a·dt per tick: r²/(2a) + r·dt/2 = |d|.
        let a = limit.accel_m_s2;
        let closing =
            (a * (-0.5 * dt_s + (0.25 * dt_s * dt_s + 2.0 * d.abs() / a).sqrt())).copysign(d);
        let want = (target_rate + closing).clamp(-limit.speed_m_s, limit.speed_m_s);
        let rate = want.clamp(r - dv, r + dv);
        let out = x + rate * dt_s;
        self.state = Some((out, rate));
        (out, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;

    #[test]
    fn plain_changes_nothing() {
        let p = Robustness::PLAIN;
        assert_eq!(p.deadband(0.05), 0.05);
        assert_eq!(p.start_weight(0.0), 1.0);
        assert_eq!(p.bound(0.0, 5.0), 5.0);
        let grid = Grid::new(1.0, 0.01).unwrap();
        let start = Profile::constant(grid, 0.0);
        let mut spiky = Profile::from_fn(grid, |s| if (s - 0.5).abs() < 0.005 { 1.0 } else { 0.0 });
        let before = spiky.clone();
        p.filter_update(&start, &mut spiky, &mut Vec::new());
        assert_eq!(spiky, before);
    }

    #[test]
    fn a_missing_field_is_recommended_and_null_is_off() {
        let r: Robustness = serde_json::from_str(r#"{"q_filter_m": null}"#).unwrap();
        assert_eq!(r.q_filter_m, None);
        assert_eq!(
            r.max_change_per_trial_m,
            Robustness::RECOMMENDED.max_change_per_trial_m
        );
        let bad: Robustness = serde_json::from_str(r#"{"soft_start_m": -1}"#).unwrap();
        assert_eq!(
            bad.validate("robustness").unwrap_err().field(),
            "robustness.soft_start_m"
        );
    }

    #[test]
    fn the_deadband_is_continuous_and_odd() {
        let r = Robustness {
            force_deadband_n: Some(0.5),
            ..Robustness::PLAIN
        };
        assert_eq!(r.deadband(0.4), 0.0);
        assert_eq!(r.deadband(-0.4), 0.0);
        assert!((r.deadband(1.5) - 1.0).abs() < 1e-12);
        assert!((r.deadband(-1.5) + 1.0).abs() < 1e-12);
        assert!(r.deadband(0.5000001) < 1e-6);
    }

    #[test]
    fn the_q_filter_has_the_stated_gain_at_its_cutoff_and_no_phase() {
        // A sine of the cut-off wavelength comes out at 1/√2 of itself, in
        // phase (its peaks stay where they were).
        let cutoff = 0.08;
        let grid = Grid::new(2.0, 1e-3).unwrap();
        let k = std::f64::consts::TAU / cutoff;
        let start = Profile::constant(grid, 0.0);
        let mut p = Profile::from_fn(grid, |s| (k * s).sin());
        Robustness {
            q_filter_m: Some(cutoff),
            ..Robustness::PLAIN
        }
        .filter_update(&start, &mut p, &mut Vec::new());
        for s in [6.25 * cutoff, 12.25 * cutoff] {
            let got = p.at(s);
            assert!(
                (got - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.01,
                "{got}"
            );
        }
        // A long wave passes nearly untouched away from the ends: no bias
        // on what is learned.
        let mut long = Profile::from_fn(grid, |s| (std::f64::consts::PI * s).sin());
        let want = long.clone();
        let sigma = gaussian_sigma(Robustness::RECOMMENDED.q_filter_m.unwrap());
        Robustness {
            q_filter_m: Robustness::RECOMMENDED.q_filter_m,
            ..Robustness::PLAIN
        }
        .filter_update(&start, &mut long, &mut Vec::new());
        for (k, s) in grid.node_positions().enumerate() {
            if s > 3.0 * sigma && s < 2.0 - 3.0 * sigma {
                let d = (long.values()[k] - want.values()[k]).abs();
                assert!(d < 0.01, "at {s}: {d}");
            }
        }
    }

    #[test]
    fn the_q_filter_flattens_a_bounded_step() {
        // The worst a bounded trial can leave: a step of the whole bound.
        // After the recommended filter its slope stays below 1.
        let r = Robustness::RECOMMENDED;
        let b = r.max_change_per_trial_m.unwrap();
        let grid = Grid::new(1.0, 1e-3).unwrap();
        let start = Profile::constant(grid, 0.0);
        let mut p = Profile::from_fn(grid, |s| if s > 0.5 { b } else { 0.0 });
        r.filter_update(&start, &mut p, &mut Vec::new());
        let slope = p
            .values()
            .windows(2)
            .map(|w| ((w[1] - w[0]) / 1e-3).abs())
            .fold(0.0, f64::max);
        assert!(slope < 1.0, "slope {slope}");
    }

    #[test]
    fn the_rate_limiter_passes_what_it_can_and_brakes_onto_the_rest() {
        let limit = RateLimit {
            speed_m_s: 0.25,
            accel_m_s2: 2.5,
        };
        let dt = 1e-3;
        // A motion within the limits passes exactly: 1 cm at 1 Hz
        // (6 cm/s, 0.4 m/s²).
        let mut l = RateLimiter::default();
        for n in 0..3000 {
            let t = n as f64 * dt;
            let target = 0.01 * (1.0 - (std::f64::consts::TAU * t).cos());
            assert_eq!(l.step(&limit, target, dt), (target, false), "at {t} s");
        }
        // A step of 10 cm: speed and acceleration within the limit, no
        // overshoot to speak of, and it arrives.
        let mut l = RateLimiter::default();
        l.step(&limit, 0.0, dt);
        let (mut last, mut rate) = (0.0, 0.0_f64);
        let mut peak = 0.0_f64;
        for _ in 0..3000 {
            let (x, _) = l.step(&limit, 0.1, dt);
            let r = (x - last) / dt;
            assert!(r.abs() <= limit.speed_m_s + 1e-9);
            assert!((r - rate).abs() <= limit.accel_m_s2 * dt + 1e-9);
            peak = peak.max(x);
            rate = r;
            last = x;
        }
        assert!((last - 0.1).abs() < 1e-9, "{last}");
        assert!(peak < 0.1 + 1e-4, "overshoot to {peak}");
    }
}
