//! The learner's parameters, validated once at construction.

use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, non_negative, positive};
use crate::filter::Impedance;
use crate::function::SpatialFunction;
use crate::grid::Grid;
use crate::robust::{RateLimit, Robustness};

/// What the learned profile is indexed by.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Indexing {
    /// By position `s` along the path: spatial ILC, the method.
    #[default]
    Space,
    /// By time since the trial began: the time-based ILC baseline.
    Time,
}

/// One normal axis: the direction in which force is measured and the path is
/// learned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisConfig {
    /// `fd(s)`, the desired force along this normal (N).
    #[serde(default)]
    pub desired_force_n: SpatialFunction,
}

/// Everything the learner needs to know, in SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerConfig {
    /// The target impedance `m, c, k` of eq. (10), also the force filter eq. (15).
    pub impedance: Impedance,
    /// `λ` (m/N), the learning rate of eq. (21).
    pub learning_rate_m_n: f64,
    /// `v_min` (m/s): `1/v` and the damping `v·c` use `max(|v|, v_min)`.
    #[serde(default = "default_min_speed")]
    pub min_speed_m_s: f64,
    /// Below this `|v|` (m/s) the robot counts as stopped: no update, the
    /// previous value is held.
    #[serde(default = "default_stop_speed")]
    pub stop_speed_m_s: f64,
    /// Time constant (s) with which the reference follows the learned
    /// profile. Keeps the tick-by-tick loop "force → profile → position →
    /// force" stable for stiff contacts (λ·ke up to 2τ/dt + 1); 0 turns it off.
    #[serde(default = "default_reference_time_constant")]
    pub reference_time_constant_s: f64,
    /// The control period (s) the filter is integrated with.
    pub control_period_s: f64,
    /// The grid the profile lives on (metres, or seconds when time-indexed).
    pub grid: Grid,
    /// Space (sILC) or time (baseline).
    #[serde(default)]
    pub indexing: Indexing,
    /// One entry per normal axis: one in 2-D, two in 3-D.
    pub axes: Vec<AxisConfig>,
    /// The robustness tools (Q-filter, per-trial bound, deadband, soft
    /// start); all off by default here: the paper's law.
    #[serde(default = "plain")]
    pub robustness: Robustness,
    /// The limit on the commanded reference's rate (from the robot's safety
    /// limits); none by default.
    #[serde(default)]
    pub reference_rate: Option<RateLimit>,
}

fn plain() -> Robustness {
    Robustness::PLAIN
}

/// The default `v_min`, 0.05 m/s as in the paper.
pub const DEFAULT_MIN_SPEED_M_S: f64 = 0.05;
/// The default stop threshold, 1 mm/s.
pub const DEFAULT_STOP_SPEED_M_S: f64 = 1e-3;
/// The most normal axes a path has (3-D).
pub const MAX_AXES: usize = 2;

/// The default reference time constant, 10 ms.
pub const DEFAULT_REFERENCE_TIME_CONSTANT_S: f64 = 0.01;

fn default_reference_time_constant() -> f64 {
    DEFAULT_REFERENCE_TIME_CONSTANT_S
}

fn default_min_speed() -> f64 {
    DEFAULT_MIN_SPEED_M_S
}

fn default_stop_speed() -> f64 {
    DEFAULT_STOP_SPEED_M_S
}

impl LearnerConfig {
    /// The phase lead in control ticks (0 without one), at most 10⁵.
    pub fn lead_ticks(&self) -> usize {
        self.robustness.learning_lead_s.map_or(0, |l| {
            (l / self.control_period_s).round().clamp(0.0, 1e5) as usize
        })
    }

    /// A one-axis configuration with the paper's defaults for speed handling.
    pub fn single_axis(
        impedance: Impedance,
        learning_rate_m_n: f64,
        grid: Grid,
        control_period_s: f64,
        desired_force_n: SpatialFunction,
    ) -> Self {
        Self {
            impedance,
            learning_rate_m_n,
            min_speed_m_s: DEFAULT_MIN_SPEED_M_S,
            stop_speed_m_s: DEFAULT_STOP_SPEED_M_S,
            reference_time_constant_s: DEFAULT_REFERENCE_TIME_CONSTANT_S,
            control_period_s,
            grid,
            indexing: Indexing::Space,
            axes: vec![AxisConfig { desired_force_n }],
            robustness: Robustness::PLAIN,
            reference_rate: None,
        }
    }

    /// Checks every parameter.
    ///
    /// # Errors
    /// The first parameter that is out of range, named by its field.
    pub fn validate(&self) -> Result<(), LearnerError> {
        self.impedance.validate("impedance")?;
        positive("learning_rate_m_n", self.learning_rate_m_n)?;
        positive("min_speed_m_s", self.min_speed_m_s)?;
        positive("stop_speed_m_s", self.stop_speed_m_s)?;
        if self.stop_speed_m_s > self.min_speed_m_s {
            return Err(LearnerError::out_of_range(
                "stop_speed_m_s",
                self.stop_speed_m_s,
                "must not exceed min_speed_m_s",
            ));
        }
        non_negative("reference_time_constant_s", self.reference_time_constant_s)?;
        if self.reference_time_constant_s > 10.0 {
            return Err(LearnerError::out_of_range(
                "reference_time_constant_s",
                self.reference_time_constant_s,
                "must be at most 10 s",
            ));
        }
        positive("control_period_s", self.control_period_s)?;
        if self.control_period_s > 0.1 {
            return Err(LearnerError::out_of_range(
                "control_period_s",
                self.control_period_s,
                "must be at most 0.1 s (a control rate of at least 10 Hz)",
            ));
        }
        self.grid.validate("grid")?;
        self.robustness.validate("robustness")?;
        if let Some(r) = &self.reference_rate {
            r.validate("reference_rate")?;
        }
        if self.axes.is_empty() || self.axes.len() > MAX_AXES {
            return Err(LearnerError::invalid(
                "axes",
                format!("needs 1 or {MAX_AXES} normal axes, got {}", self.axes.len()),
            ));
        }
        for (i, axis) in self.axes.iter().enumerate() {
            axis.desired_force_n
                .validate(&format!("axes[{i}].desired_force_n"))?;
        }
        Ok(())
    }
}
