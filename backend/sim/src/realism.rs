//! What a real cell adds to the simulator's ideal loop ([`Realism`]:
//! latency, the position controller's bandwidth, the force sensor's bias
//! and low-pass) and the pushes a person gives ([`ScriptedPush`]).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::{SimError, non_negative, positive};

// The most axes of any robot: the learner's.
use silc_learner::config::MAX_AXES as AXES;

/// How far the simulated robot is from the ideal closed loop: what a real
/// cell adds between the controller and the contact. All zero or absent:
/// the ideal loop of the paper.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Realism {
    /// Loop latency (s, 0 to 0.05): a reference reaches the robot this
    /// long after it was computed.
    #[cfg_attr(feature = "openapi", schema(minimum = 0, maximum = 0.05))]
    pub latency_s: f64,
    /// The position controller's bandwidth (Hz): the robot follows its
    /// reference through a critically damped second-order lag. Absent: at
    /// once.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0, maximum = 10000))]
    pub controller_bandwidth_hz: Option<f64>,
    /// A constant bias of the force sensor (N).
    #[cfg_attr(feature = "openapi", schema(minimum = -100, maximum = 100))]
    pub force_bias_n: f64,
    /// The force sensor's low-pass (Hz, first order). Absent: none.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0, maximum = 10000))]
    pub force_lowpass_hz: Option<f64>,
}

/// A scripted push on the robot, as a person's hand gives it: from the
/// moment trial `trial` reaches `at_s_m`, for `duration_s`, `force_n` along
/// the first normal on top of what the environment does — or, with
/// `replace`, instead of it (a teacher who lets go). Positive `force_n`
/// pushes the robot towards positive offsets (the sensor reads `−force_n`,
/// as it reads a surface below the robot).
///
/// The ones a person gives: [`tap`](Self::tap), [`drag`](Self::drag),
/// [`wrong_way`](Self::wrong_way), [`stops_early`](Self::stops_early).
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptedPush {
    /// The trial (from 1).
    #[cfg_attr(feature = "openapi", schema(minimum = 1))]
    pub trial: usize,
    /// Where along the path it begins (m).
    #[cfg_attr(feature = "openapi", schema(minimum = 0))]
    pub at_s_m: f64,
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
    pub duration_s: f64,
    #[cfg_attr(feature = "openapi", schema(minimum = -10000, maximum = 10000))]
    pub force_n: f64,
    #[serde(default)]
    pub replace: bool,
}

impl ScriptedPush {
    /// A 60 ms tap of `force_n`.
    pub fn tap(trial: usize, at_s_m: f64, force_n: f64) -> Self {
        Self {
            trial,
            at_s_m,
            duration_s: 0.06,
            force_n,
            replace: false,
        }
    }

    /// A long drag: `force_n` for `duration_s`.
    pub fn drag(trial: usize, at_s_m: f64, duration_s: f64, force_n: f64) -> Self {
        Self {
            trial,
            at_s_m,
            duration_s,
            force_n,
            replace: false,
        }
    }

    /// A push the wrong way: the teacher's own push, turned round, for
    /// `duration_s` (replacing it).
    pub fn wrong_way(trial: usize, at_s_m: f64, duration_s: f64, force_n: f64) -> Self {
        Self {
            trial,
            at_s_m,
            duration_s,
            force_n,
            replace: true,
        }
    }

    /// A teacher who stops pushing at `at_s_m` for the rest of the trial.
    pub fn stops_early(trial: usize, at_s_m: f64) -> Self {
        Self {
            trial,
            at_s_m,
            duration_s: f64::MAX,
            force_n: 0.0,
            replace: true,
        }
    }

    fn validate(&self, field: &str) -> Result<(), SimError> {
        if self.trial == 0 {
            return Err(SimError::invalid(
                format!("{field}.trial"),
                "trials are numbered from 1",
            ));
        }
        non_negative(&format!("{field}.at_s_m"), self.at_s_m)?;
        positive(&format!("{field}.duration_s"), self.duration_s)?;
        if !self.force_n.is_finite() || self.force_n.abs() > 1e4 {
            return Err(SimError::invalid(
                format!("{field}.force_n"),
                "must be finite and within ±10 kN",
            ));
        }
        Ok(())
    }
}

/// The most scripted pushes a scenario may have.
pub const MAX_PUSHES: usize = 1000;

/// Checks a script of pushes.
///
/// # Errors
/// Too many, or the first push out of range.
pub fn validate_pushes(pushes: &[ScriptedPush], field: &str) -> Result<(), SimError> {
    if pushes.len() > MAX_PUSHES {
        return Err(SimError::invalid(
            field,
            format!("at most {MAX_PUSHES} pushes"),
        ));
    }
    for (i, p) in pushes.iter().enumerate() {
        p.validate(&format!("{field}[{i}]"))?;
    }
    Ok(())
}

/// The longest loop latency a scenario may have (s).
pub const MAX_LATENCY_S: f64 = 0.05;

impl Realism {
    /// Whether it is the ideal loop.
    pub fn is_ideal(&self) -> bool {
        *self == Self::default()
    }

    /// Checks the numbers.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        non_negative(&format!("{field}.latency_s"), self.latency_s)?;
        if self.latency_s > MAX_LATENCY_S {
            return Err(SimError::invalid(
                format!("{field}.latency_s"),
                format!("must be at most {MAX_LATENCY_S} s, got {}", self.latency_s),
            ));
        }
        if !self.force_bias_n.is_finite() || self.force_bias_n.abs() > 100.0 {
            return Err(SimError::invalid(
                format!("{field}.force_bias_n"),
                "must be finite and within ±100 N",
            ));
        }
        for (name, v) in [
            ("controller_bandwidth_hz", self.controller_bandwidth_hz),
            ("force_lowpass_hz", self.force_lowpass_hz),
        ] {
            if let Some(v) = v {
                positive(&format!("{field}.{name}"), v)?;
                if v > 10_000.0 {
                    return Err(SimError::invalid(
                        format!("{field}.{name}"),
                        "must be at most 10 kHz",
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The robot's side of the loop: the commands in flight (latency) and the
/// position controller's lag, per axis.
#[derive(Debug, Clone, Default)]
pub(crate) struct Actuation {
    in_flight: VecDeque<[f64; AXES]>,
    delay_ticks: usize,
    /// `ω` of the controller (rad/s) and its state (position, rate).
    omega: Option<f64>,
    lagged: [(f64, f64); AXES],
}

impl Actuation {
    pub(crate) fn new(realism: &Realism, dt_s: f64) -> Self {
        Self {
            in_flight: VecDeque::new(),
            delay_ticks: (realism.latency_s / dt_s).round() as usize,
            omega: realism
                .controller_bandwidth_hz
                .map(|f| std::f64::consts::TAU * f),
            lagged: [(0.0, 0.0); AXES],
        }
    }

    pub(crate) fn reset(&mut self, start: &[f64]) {
        let mut at = [0.0; AXES];
        at[..start.len()].copy_from_slice(start);
        self.in_flight.clear();
        self.in_flight
            .extend(std::iter::repeat_n(at, self.delay_ticks));
        for (l, x) in self.lagged.iter_mut().zip(at) {
            *l = (x, 0.0);
        }
    }

    /// What reaches the robot's impedance loop this tick for `commanded`.
    pub(crate) fn apply(&mut self, commanded: &[f64], dt_s: f64, out: &mut [f64]) {
        let mut now = [0.0; AXES];
        now[..commanded.len()].copy_from_slice(commanded);
        self.in_flight.push_back(now);
        let arrived = if self.in_flight.len() > self.delay_ticks {
            self.in_flight.pop_front().unwrap_or(now)
        } else {
            now
        };
        for (i, o) in out.iter_mut().enumerate() {
            *o = match self.omega {
                None => arrived[i],
                Some(w) => {
                    // ẍ = ω²·(u − x) − 2ω·ẋ, in sub-steps short enough to be
                    // accurate (ω·h ≤ 0.1), semi-implicit.
                    let steps = ((w * dt_s) / 0.1).ceil().max(1.0);
                    let h = dt_s / steps;
                    let (mut x, mut v) = self.lagged[i];
                    for _ in 0..steps as usize {
                        v += h * (w * w * (arrived[i] - x) - 2.0 * w * v);
                        x += h * v;
                    }
                    self.lagged[i] = (x, v);
                    x
                }
            };
        }
    }
}
