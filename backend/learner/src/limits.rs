//! Safety limits as data: what a session allows a robot (force, reference
//! step, speed, workspace, deviation from the path) and what to do past
//! each, and what a robot declares it can take. The robot layer's `Guarded`
//! decorator enforces them on every tick.

use serde::{Deserialize, Serialize};

use crate::error::LearnerError;
use crate::robust::RateLimit;

/// An axis-aligned box in the robot's base frame (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Workspace {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

impl Workspace {
    /// Whether `p` (2-D points have z = 0) lies inside.
    pub fn contains(&self, p: &[f64; 3]) -> bool {
        (0..3).all(|k| p[k] >= self.min_m[k] && p[k] <= self.max_m[k])
    }

    /// The box around `points` grown by `margin_m` on every side.
    pub fn around(points: impl IntoIterator<Item = [f64; 3]>, margin_m: f64) -> Self {
        let mut min = [f64::INFINITY; 3];
        let mut max = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                min[k] = min[k].min(p[k] - margin_m);
                max[k] = max[k].max(p[k] + margin_m);
            }
        }
        Self {
            min_m: min,
            max_m: max,
        }
    }
}

/// What the robot itself can take (its driver or model says so).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotLimits {
    pub max_force_n: f64,
    pub max_speed_m_s: f64,
    pub workspace: Workspace,
}

/// What to do when a limit is exceeded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Keep the value within the bound and go on.
    Clamp,
    /// Hold the robot and end the trial.
    Abort,
}

/// One limit: a bound and what to do past it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Limit {
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
    pub value: f64,
    pub action: Action,
}

impl Limit {
    pub const fn abort(value: f64) -> Self {
        Self {
            value,
            action: Action::Abort,
        }
    }
    pub const fn clamp(value: f64) -> Self {
        Self {
            value,
            action: Action::Clamp,
        }
    }
}

/// Which limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitKind {
    /// `|f|` over the normal axes (N).
    Force,
    /// How far the reference moves in one tick (m).
    ReferenceStep,
    /// The tool's speed, along the path and across it (m/s).
    Speed,
    /// The reference's or the tool's position against the workspace box:
    /// the value is the distance outside it (m).
    Workspace,
    /// The reference's or the tool's offset from the nominal path (m).
    Deviation,
}

impl LimitKind {
    pub const ALL: [LimitKind; 5] = [
        Self::Force,
        Self::ReferenceStep,
        Self::Speed,
        Self::Workspace,
        Self::Deviation,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Force => "force",
            Self::ReferenceStep => "reference_step",
            Self::Speed => "speed",
            Self::Workspace => "workspace",
            Self::Deviation => "deviation",
        }
    }

    fn unit(self) -> &'static str {
        match self {
            Self::Force => "N",
            Self::Speed => "m/s",
            _ => "m",
        }
    }
}

/// A limit exceeded with the action "abort".
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    pub limit: LimitKind,
    pub value: f64,
    pub bound: f64,
    pub s_m: f64,
    pub t_s: f64,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let u = self.limit.unit();
        if self.limit == LimitKind::Workspace {
            // Its value is how far outside the box the point is; the box
            // itself has no one number to compare with.
            return write!(
                f,
                "workspace limit exceeded: {:.4} m outside the workspace box at s = {:.4} m, t = {:.4} s",
                self.value, self.s_m, self.t_s
            );
        }
        write!(
            f,
            "{} limit exceeded: {:.4} {u} > {:.4} {u} at s = {:.4} m, t = {:.4} s",
            self.limit.name(),
            self.value,
            self.bound,
            self.s_m,
            self.t_s
        )
    }
}

/// Every limit. [`SafetyConfig::collaborative`] is safe for a small
/// collaborative arm (a robot kind says which it gets by default:
/// `silc_robot::RobotKind::safety`); [`SafetyConfig::within`] keeps within what the robot itself declares.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    pub force_n: Limit,
    pub reference_step_m: Limit,
    pub speed_m_s: Limit,
    /// `None`: the robot's declared workspace.
    pub workspace: Option<Workspace>,
    pub workspace_action: Action,
    pub deviation_m: Limit,
    /// How fast the commanded reference may move along each normal: the
    /// learner keeps to it (with anti-windup), so it never trips the
    /// reference step limit. `None`: no limit.
    #[serde(default)]
    pub reference_rate: Option<RateLimit>,
}

/// A limit of a session that a robot kind does not allow.
#[derive(Debug, Clone, PartialEq)]
pub struct Loosened {
    /// The field, as `safety.speed_m_s.value`.
    pub field: String,
    pub message: String,
}

impl SafetyConfig {
    /// Defaults for a small collaborative arm next to a person: 40 N (below
    /// the quasi-static contact limits of ISO/TS 15066 for the hand and
    /// arm), 0.5 m/s, a reference step of at most 0.5 mm per tick, 0.3 m
    /// off the nominal path; every one aborts. The commanded reference
    /// moves at most 0.25 m/s and 25 m/s² across the path (slower
    /// accelerations hold back a person's in-trial correction so much that
    /// learning oscillates). (Clamping the reference
    /// inside the learning loop slows it down where the learner expects it
    /// to follow, which can make the loop oscillate: an abort says plainly
    /// what happened.)
    pub const fn collaborative() -> Self {
        Self {
            force_n: Limit::abort(40.0),
            reference_step_m: Limit::abort(5e-4),
            speed_m_s: Limit::abort(0.5),
            workspace: None,
            workspace_action: Action::Abort,
            deviation_m: Limit::abort(0.3),
            reference_rate: Some(RateLimit {
                speed_m_s: 0.25,
                accel_m_s2: 25.0,
            }),
        }
    }

    /// Defaults for the ideal simulated closed loop. It is not a machine:
    /// the paper's scenarios move it metres off the nominal, and the law
    /// eq. (21) moves its reference by `λ·ef` at once where a trial starts
    /// with a force error (tens of m/s at 1 kHz). Only runaway numbers trip.
    pub const fn simulation() -> Self {
        Self {
            force_n: Limit::abort(1e3),
            reference_step_m: Limit::clamp(1.0),
            speed_m_s: Limit::abort(1e3),
            workspace: None,
            workspace_action: Action::Abort,
            deviation_m: Limit::abort(10.0),
            reference_rate: None,
        }
    }

    /// The first limit of `self` looser than `ceiling`: a higher bound, a
    /// clamp where the ceiling aborts, no reference rate limit where the
    /// ceiling has one, a workspace reaching outside the ceiling's.
    pub fn loosens(&self, ceiling: &Self) -> Option<Loosened> {
        let looser = |field: &str, mine: Limit, max: Limit| -> Option<Loosened> {
            if mine.value > max.value {
                return Some(Loosened {
                    field: format!("safety.{field}.value"),
                    message: format!(
                        "{} is above the robot kind's ceiling {}",
                        mine.value, max.value
                    ),
                });
            }
            (max.action == Action::Abort && mine.action == Action::Clamp).then(|| Loosened {
                field: format!("safety.{field}.action"),
                message: "this robot kind aborts past this limit; a session may not clamp instead"
                    .into(),
            })
        };
        looser("force_n", self.force_n, ceiling.force_n)
            .or_else(|| looser("reference_step_m", self.reference_step_m, ceiling.reference_step_m))
            .or_else(|| looser("speed_m_s", self.speed_m_s, ceiling.speed_m_s))
            .or_else(|| looser("deviation_m", self.deviation_m, ceiling.deviation_m))
            .or_else(|| {
                (ceiling.workspace_action == Action::Abort && self.workspace_action == Action::Clamp)
                    .then(|| Loosened {
                        field: "safety.workspace_action".into(),
                        message: "this robot kind aborts outside the workspace; a session may not clamp instead".into(),
                    })
            })
            .or_else(|| match (self.reference_rate, ceiling.reference_rate) {
                (None, Some(_)) => Some(Loosened {
                    field: "safety.reference_rate".into(),
                    message: "this robot kind limits the reference's rate; a session may tighten it, not remove it".into(),
                }),
                (Some(mine), Some(max)) if mine.speed_m_s > max.speed_m_s => Some(Loosened {
                    field: "safety.reference_rate.speed_m_s".into(),
                    message: format!("{} is above the robot kind's ceiling {}", mine.speed_m_s, max.speed_m_s),
                }),
                (Some(mine), Some(max)) if mine.accel_m_s2 > max.accel_m_s2 => Some(Loosened {
                    field: "safety.reference_rate.accel_m_s2".into(),
                    message: format!("{} is above the robot kind's ceiling {}", mine.accel_m_s2, max.accel_m_s2),
                }),
                _ => None,
            })
    }

    /// The rate limit the learner keeps to at `rate_hz`: the configured one,
    /// no faster than 90 % of the reference step limit per tick.
    pub fn reference_rate_at(&self, rate_hz: f64) -> Option<RateLimit> {
        self.reference_rate.map(|r| RateLimit {
            speed_m_s: r.speed_m_s.min(0.9 * self.reference_step_m.value * rate_hz),
            ..r
        })
    }

    /// Checks the numbers.
    ///
    /// # Errors
    /// The first field that is not finite and positive, or a box turned
    /// inside out.
    pub fn validate(&self) -> Result<(), LearnerError> {
        if let Some(r) = &self.reference_rate {
            r.validate("safety.reference_rate")?;
        }
        for (field, l) in [
            ("force_n", self.force_n),
            ("reference_step_m", self.reference_step_m),
            ("speed_m_s", self.speed_m_s),
            ("deviation_m", self.deviation_m),
        ] {
            if !(l.value.is_finite() && l.value > 0.0) {
                return Err(LearnerError::invalid(
                    format!("safety.{field}.value"),
                    format!("must be finite and > 0, got {}", l.value),
                ));
            }
        }
        if let Some(w) = &self.workspace {
            for k in 0..3 {
                if !(w.min_m[k].is_finite() && w.max_m[k].is_finite() && w.min_m[k] <= w.max_m[k]) {
                    return Err(LearnerError::invalid(
                        format!("safety.workspace.min_m[{k}]"),
                        "must be finite and not above max_m",
                    ));
                }
            }
        }
        Ok(())
    }

    /// These limits, tightened to what the robot declares it can take.
    pub fn within(mut self, limits: &RobotLimits) -> Self {
        self.force_n.value = self.force_n.value.min(limits.max_force_n);
        self.speed_m_s.value = self.speed_m_s.value.min(limits.max_speed_m_s);
        let declared = limits.workspace;
        let w = self.workspace.unwrap_or(declared);
        let mut both = w;
        for k in 0..3 {
            both.min_m[k] = w.min_m[k].max(declared.min_m[k]);
            both.max_m[k] = w.max_m[k].min(declared.max_m[k]);
        }
        self.workspace = Some(both);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_violation_says_its_value_against_its_bound_and_the_workspace_how_far_out() {
        let at = |limit, value, bound| {
            Violation {
                limit,
                value,
                bound,
                s_m: 0.25,
                t_s: 1.5,
            }
            .to_string()
        };
        assert_eq!(
            at(LimitKind::Speed, 0.5031, 0.5),
            "speed limit exceeded: 0.5031 m/s > 0.5000 m/s at s = 0.2500 m, t = 1.5000 s"
        );
        assert_eq!(
            at(LimitKind::Workspace, 0.044, 0.0),
            "workspace limit exceeded: 0.0440 m outside the workspace box at s = 0.2500 m, t = 1.5000 s"
        );
    }
}
