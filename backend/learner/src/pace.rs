//! The pace a session plans for each trial: how fast along the path trial
//! `j` is meant to go. A robot that moves along the path by itself (a
//! bridge driver's) is told it; a simulated teacher walks it; a person's
//! own pace is not a plan (the simulator models it as a world's).

use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, finite, positive};

/// The paper clamps its speed profiles at 0.05 m/s from below.
pub const PAPER_MIN_SPEED_M_S: f64 = 0.05;

/// The planned speed along the path, trial by trial.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlannedSpeed {
    /// The paper's `v_j = a + b·j` for trial `j = 1, 2, …`, clamped at
    /// 0.05 m/s from below.
    Linear { a_m_s: f64, b_m_s: f64 },
    /// The same speed in every trial.
    Constant { speed_m_s: f64 },
    /// One speed per trial; the last one repeats.
    Table { speeds_m_s: Vec<f64> },
}

/// The most speeds a table may list.
pub const MAX_PLANNED_SPEEDS: usize = 10_000;

impl PlannedSpeed {
    /// Checks the numbers.
    ///
    /// # Errors
    /// Speeds that are not finite and positive, an empty or huge table.
    pub fn validate(&self, field: &str) -> Result<(), LearnerError> {
        match self {
            Self::Linear { a_m_s, b_m_s } => {
                finite(&format!("{field}.a_m_s"), *a_m_s)?;
                finite(&format!("{field}.b_m_s"), *b_m_s)?;
            }
            Self::Constant { speed_m_s } => {
                positive(&format!("{field}.speed_m_s"), *speed_m_s)?;
            }
            Self::Table { speeds_m_s } => {
                if speeds_m_s.is_empty() || speeds_m_s.len() > MAX_PLANNED_SPEEDS {
                    return Err(LearnerError::invalid(
                        format!("{field}.speeds_m_s"),
                        format!("needs between 1 and {MAX_PLANNED_SPEEDS} speeds"),
                    ));
                }
                for (i, v) in speeds_m_s.iter().enumerate() {
                    positive(&format!("{field}.speeds_m_s[{i}]"), *v)?;
                }
            }
        }
        Ok(())
    }

    /// Every trial of the plan fast enough to learn from: at or above
    /// `stop_speed_m_s`, below which the learner holds (a trial would run
    /// and learn nothing).
    ///
    /// # Errors
    /// The slowest speed, named, where it is below.
    pub fn check_learnable(&self, field: &str, stop_speed_m_s: f64) -> Result<(), LearnerError> {
        let (slowest, field) = self.slowest(field);
        if slowest < stop_speed_m_s {
            return Err(LearnerError::out_of_range(
                field,
                slowest,
                &format!(
                    "must be at least stop_speed_m_s ({stop_speed_m_s} m/s), below which the learner holds: a trial would learn nothing"
                ),
            ));
        }
        Ok(())
    }

    /// The slowest speed the plan asks of any trial, and the field that
    /// asks it (under `field`): a linear plan that slows reaches its
    /// clamp.
    pub fn slowest(&self, field: &str) -> (f64, String) {
        match self {
            Self::Linear { a_m_s, b_m_s } => {
                let first = (a_m_s + b_m_s).max(PAPER_MIN_SPEED_M_S);
                let v = if *b_m_s < 0.0 {
                    PAPER_MIN_SPEED_M_S
                } else {
                    first
                };
                (v, format!("{field}.a_m_s"))
            }
            Self::Constant { speed_m_s } => (*speed_m_s, format!("{field}.speed_m_s")),
            Self::Table { speeds_m_s } => speeds_m_s
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(b.1))
                .map_or((f64::INFINITY, format!("{field}.speeds_m_s")), |(i, v)| {
                    (*v, format!("{field}.speeds_m_s[{i}]"))
                }),
        }
    }

    /// The speed of trial `j` (from 1) (m/s).
    pub fn speed(&self, j: usize) -> f64 {
        match self {
            Self::Linear { a_m_s, b_m_s } => (a_m_s + b_m_s * j as f64).max(PAPER_MIN_SPEED_M_S),
            Self::Constant { speed_m_s } => *speed_m_s,
            Self::Table { speeds_m_s } => speeds_m_s[(j.max(1) - 1).min(speeds_m_s.len() - 1)],
        }
    }

    /// The plan from trial `first` (from 1) on: its trial `j` is this
    /// one's trial `first + j − 1` (what a session's next trials are
    /// planned to go at, from the one after those already run).
    #[must_use]
    pub fn from_trial(&self, first: usize) -> Self {
        let skip = first.max(1) - 1;
        match self {
            Self::Linear { a_m_s, b_m_s } => Self::Linear {
                a_m_s: a_m_s + b_m_s * skip as f64,
                b_m_s: *b_m_s,
            },
            Self::Constant { .. } => self.clone(),
            Self::Table { speeds_m_s } => Self::Table {
                speeds_m_s: speeds_m_s[skip.min(speeds_m_s.len() - 1)..].to_vec(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_profile_is_clamped_and_a_table_repeats_its_last_speed() {
        let p = PlannedSpeed::Linear {
            a_m_s: 1.0,
            b_m_s: -0.02,
        };
        assert!((p.speed(10) - 0.8).abs() < 1e-12);
        assert_eq!(p.speed(60), PAPER_MIN_SPEED_M_S);
        let t = PlannedSpeed::Table {
            speeds_m_s: vec![0.1, 0.2],
        };
        assert_eq!((t.speed(1), t.speed(2), t.speed(9)), (0.1, 0.2, 0.2));
        assert!(
            PlannedSpeed::Table { speeds_m_s: vec![] }
                .validate("speed")
                .is_err()
        );
        let e = PlannedSpeed::Constant { speed_m_s: -1.0 }
            .validate("speed")
            .unwrap_err();
        assert_eq!(e.field(), "speed.speed_m_s");
    }

    #[test]
    fn the_slowest_speed_is_named_where_the_plan_asks_it() {
        let table = PlannedSpeed::Table {
            speeds_m_s: vec![0.2, 0.01, 0.3],
        };
        assert_eq!(table.slowest("speed"), (0.01, "speed.speeds_m_s[1]".into()));
        let constant = PlannedSpeed::Constant { speed_m_s: 0.1 };
        assert_eq!(constant.slowest("speed"), (0.1, "speed.speed_m_s".into()));
        let slowing = PlannedSpeed::Linear {
            a_m_s: 1.0,
            b_m_s: -0.02,
        };
        assert_eq!(slowing.slowest("speed").0, PAPER_MIN_SPEED_M_S);
        let rising = PlannedSpeed::Linear {
            a_m_s: 0.1,
            b_m_s: 0.02,
        };
        assert!((rising.slowest("speed").0 - 0.12).abs() < 1e-12);
    }

    #[test]
    fn a_plan_from_a_later_trial_is_the_same_plan_shifted() {
        let plans = [
            PlannedSpeed::Linear {
                a_m_s: 0.1,
                b_m_s: 0.01,
            },
            PlannedSpeed::Linear {
                a_m_s: 1.0,
                b_m_s: -0.02,
            },
            PlannedSpeed::Constant { speed_m_s: 0.2 },
            PlannedSpeed::Table {
                speeds_m_s: vec![0.1, 0.2, 0.3],
            },
        ];
        for p in &plans {
            for first in [1, 2, 7, 60] {
                let later = p.from_trial(first);
                for j in 1..=80 {
                    let (got, want) = (later.speed(j), p.speed(first + j - 1));
                    assert!(
                        (got - want).abs() < 1e-12,
                        "{p:?} from {first}, trial {j}: {got} {want}"
                    );
                }
            }
            assert_eq!(&p.from_trial(0), p);
        }
    }
}
