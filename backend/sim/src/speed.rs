//! How fast the robot moves along the path in each trial.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{SimError, non_negative, positive};

use silc_learner::PlannedSpeed;
pub use silc_learner::pace::PAPER_MIN_SPEED_M_S;

/// The speed along the path, trial by trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SpeedProfile {
    /// The paper's `v_j = a + b·j` for trial `j = 1, 2, …`, clamped at
    /// 0.05 m/s from below.
    Linear { a_m_s: f64, b_m_s: f64 },
    /// The same speed in every trial.
    Constant { speed_m_s: f64 },
    /// One speed per trial; the last one repeats.
    Table { speeds_m_s: Vec<f64> },
    /// A person's pace: a random walk around a nominal speed, with speed
    /// changes every 0.4–1.2 s and short pauses, starting from rest.
    /// Deterministic for a given seed and trial.
    HumanLike {
        nominal_m_s: f64,
        /// Relative spread of the speed around the nominal (0–0.9).
        #[serde(default = "default_variation")]
        variation: f64,
        /// Chance of a pause at each speed change (0–1).
        #[serde(default = "default_pause_probability")]
        pause_probability: f64,
        #[serde(default)]
        seed: u64,
    },
}

fn default_variation() -> f64 {
    0.4
}

fn default_pause_probability() -> f64 {
    0.1
}

impl SpeedProfile {
    /// Checks the numbers.
    ///
    /// # Errors
    /// Speeds that are not finite and positive, fractions out of range.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        match self {
            Self::Linear { .. } | Self::Constant { .. } | Self::Table { .. } => {
                if let Some(planned) = self.planned() {
                    planned.validate(field)?;
                }
            }
            Self::HumanLike {
                nominal_m_s,
                variation,
                pause_probability,
                ..
            } => {
                positive(&format!("{field}.nominal_m_s"), *nominal_m_s)?;
                non_negative(&format!("{field}.variation"), *variation)?;
                if *variation > 0.9 {
                    return Err(SimError::invalid(
                        format!("{field}.variation"),
                        "must be at most 0.9",
                    ));
                }
                non_negative(&format!("{field}.pause_probability"), *pause_probability)?;
                if *pause_probability > 1.0 {
                    return Err(SimError::invalid(
                        format!("{field}.pause_probability"),
                        "must be at most 1",
                    ));
                }
            }
        }
        Ok(())
    }

    /// The pace as a plan, where it is one (all but a person's).
    pub fn planned(&self) -> Option<PlannedSpeed> {
        match self {
            Self::Linear { a_m_s, b_m_s } => Some(PlannedSpeed::Linear {
                a_m_s: *a_m_s,
                b_m_s: *b_m_s,
            }),
            Self::Constant { speed_m_s } => Some(PlannedSpeed::Constant {
                speed_m_s: *speed_m_s,
            }),
            Self::Table { speeds_m_s } => Some(PlannedSpeed::Table {
                speeds_m_s: speeds_m_s.clone(),
            }),
            Self::HumanLike { .. } => None,
        }
    }

    /// The plan for trial `j` (1-based) over a path of `length_m`.
    pub fn plan(&self, j: usize, length_m: f64) -> SpeedPlan {
        match self {
            Self::Linear { .. } | Self::Constant { .. } | Self::Table { .. } => {
                SpeedPlan::Constant(self.planned().map_or(PAPER_MIN_SPEED_M_S, |p| p.speed(j)))
            }
            Self::HumanLike {
                nominal_m_s,
                variation,
                pause_probability,
                seed,
            } => human_like(
                *nominal_m_s,
                *variation,
                *pause_probability,
                *seed,
                j,
                length_m,
            ),
        }
    }
}

impl From<PlannedSpeed> for SpeedProfile {
    fn from(p: PlannedSpeed) -> Self {
        match p {
            PlannedSpeed::Linear { a_m_s, b_m_s } => Self::Linear { a_m_s, b_m_s },
            PlannedSpeed::Constant { speed_m_s } => Self::Constant { speed_m_s },
            PlannedSpeed::Table { speeds_m_s } => Self::Table { speeds_m_s },
        }
    }
}

/// The speed over one trial, as a function of time since it began.
#[derive(Debug, Clone, PartialEq)]
pub enum SpeedPlan {
    Constant(f64),
    /// Piecewise linear in time: `(t_s, v_m_s)`, held after the last point.
    Table(Vec<(f64, f64)>),
}

impl SpeedPlan {
    /// The speed at `t_s` after the trial began.
    #[inline]
    pub fn at(&self, t_s: f64) -> f64 {
        match self {
            Self::Constant(v) => *v,
            Self::Table(points) => silc_learner::function::interpolate_table(points, t_s),
        }
    }

    /// The time needed to cover `length_m` (s).
    pub fn duration(&self, length_m: f64) -> f64 {
        match self {
            Self::Constant(v) => length_m / v,
            Self::Table(points) => {
                let mut distance = 0.0;
                for w in points.windows(2) {
                    let ((t0, v0), (t1, v1)) = (w[0], w[1]);
                    let step = 0.5 * (v0 + v1) * (t1 - t0);
                    if distance + step >= length_m {
                        // Solve within the segment by bisection on the area.
                        let (mut lo, mut hi) = (t0, t1);
                        for _ in 0..60 {
                            let mid = 0.5 * (lo + hi);
                            let vm = v0 + (v1 - v0) * (mid - t0) / (t1 - t0);
                            if distance + 0.5 * (v0 + vm) * (mid - t0) < length_m {
                                lo = mid;
                            } else {
                                hi = mid;
                            }
                        }
                        return hi;
                    }
                    distance += step;
                }
                let (t_last, v_last) = points[points.len() - 1];
                t_last + (length_m - distance) / v_last.max(1e-9)
            }
        }
    }

    /// The mean speed over a trial of `length_m` (m/s).
    pub fn mean_speed(&self, length_m: f64) -> f64 {
        length_m / self.duration(length_m)
    }
}

fn human_like(
    nominal: f64,
    variation: f64,
    pause_probability: f64,
    seed: u64,
    j: usize,
    length_m: f64,
) -> SpeedPlan {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let mut points = vec![(0.0, 0.0)];
    let mut t = 0.0;
    let mut v = 0.0;
    let mut distance = 0.0;
    // Cover the path with margin so the plan never runs out.
    while distance < 1.5 * length_m {
        let (t_old, v_old) = (t, v);
        if v > 0.0 && rng.random::<f64>() < pause_probability {
            // Slow down to a stop in 0.15 s, stay 0.2–0.6 s, then go on.
            t += 0.15;
            v = 0.0;
            points.push((t, v));
            distance += 0.5 * v_old * 0.15;
            t += rng.random_range(0.2..0.6);
            points.push((t, v));
            continue;
        }
        t += rng.random_range(0.4..1.2);
        v = nominal * (1.0 + variation * rng.random_range(-1.0..1.0));
        points.push((t, v));
        distance += 0.5 * (v + v_old) * (t - t_old);
    }
    SpeedPlan::Table(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_profile_is_clamped_at_five_centimetres_per_second() {
        let p = SpeedProfile::Linear {
            a_m_s: 1.0,
            b_m_s: -0.02,
        };
        assert_eq!(p.plan(10, 1.0), SpeedPlan::Constant(0.8));
        assert_eq!(p.plan(60, 1.0), SpeedPlan::Constant(PAPER_MIN_SPEED_M_S));
    }

    #[test]
    fn human_like_profile_is_deterministic_and_covers_the_path() {
        let p = SpeedProfile::HumanLike {
            nominal_m_s: 0.1,
            variation: 0.4,
            pause_probability: 0.3,
            seed: 7,
        };
        let a = p.plan(3, 0.4);
        assert_eq!(a, p.plan(3, 0.4));
        assert_ne!(a, p.plan(4, 0.4));
        let d = a.duration(0.4);
        assert!(d > 1.0 && d < 20.0, "duration {d}");
        assert_eq!(a.at(0.0), 0.0);
        for i in 0..1000 {
            let v = a.at(d * i as f64 / 1000.0);
            assert!((0.0..=0.14 + 1e-12).contains(&v), "speed {v}");
        }
    }
}
