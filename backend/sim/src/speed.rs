//! How fast the robot moves along the path in each trial.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{SimError, non_negative, positive};

use silc_learner::PlannedSpeed;
pub use silc_learner::pace::PAPER_MIN_SPEED_M_S;

/// The speed along the path, trial by trial: a session's plan (the
/// paper's linear profile, a constant, a table), or a simulated person's
/// own pace, which is no plan. One `kind` names either (`linear`,
/// `constant`, `table`, `human_like`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SpeedProfile {
    /// A person's pace (see [`HumanPace`]).
    HumanLike(HumanPace),
    /// The session's plan, as a robot that moves along the path by itself
    /// is told it.
    #[serde(untagged)]
    Planned(PlannedSpeed),
}

/// A person's pace: a random walk around a nominal speed, with speed
/// changes every 0.4–1.2 s and short pauses, starting from rest.
/// Deterministic for a given seed and trial.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanPace {
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
    pub nominal_m_s: f64,
    /// Relative spread of the speed around the nominal (0–0.9).
    #[serde(default = "default_variation")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0, maximum = 0.9))]
    pub variation: f64,
    /// Chance of a pause at each speed change (0–1).
    #[serde(default = "default_pause_probability")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0, maximum = 1))]
    pub pause_probability: f64,
    #[serde(default)]
    pub seed: u64,
}

/// The `kind` of a person's pace.
pub const HUMAN_LIKE: &str = "human_like";

/// A person's pace as the document tags it (`{"kind": "human_like", …}`).
#[derive(Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
enum Tagged {
    HumanLike(HumanPace),
}

/// The `kind` tells a person's pace from a plan; everything else is the
/// plan's to read (its variants, its fields, its errors).
impl<'de> Deserialize<'de> for SpeedProfile {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let value = serde_json::Value::deserialize(d)?;
        if value.get("kind").and_then(serde_json::Value::as_str) == Some(HUMAN_LIKE) {
            let Tagged::HumanLike(pace) = Tagged::deserialize(value).map_err(D::Error::custom)?;
            return Ok(Self::HumanLike(pace));
        }
        PlannedSpeed::deserialize(value)
            .map(Self::Planned)
            .map_err(|e| match e.to_string() {
                m if m.starts_with("unknown variant") => {
                    D::Error::custom(format!("{m}, or a person's pace `{HUMAN_LIKE}`"))
                }
                m => D::Error::custom(m),
            })
    }
}

fn default_variation() -> f64 {
    0.4
}

fn default_pause_probability() -> f64 {
    0.1
}

impl HumanPace {
    /// Checks the numbers.
    ///
    /// # Errors
    /// A nominal speed that is not positive, fractions out of range.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        positive(&format!("{field}.nominal_m_s"), self.nominal_m_s)?;
        non_negative(&format!("{field}.variation"), self.variation)?;
        if self.variation > 0.9 {
            return Err(SimError::invalid(
                format!("{field}.variation"),
                "must be at most 0.9",
            ));
        }
        non_negative(
            &format!("{field}.pause_probability"),
            self.pause_probability,
        )?;
        if self.pause_probability > 1.0 {
            return Err(SimError::invalid(
                format!("{field}.pause_probability"),
                "must be at most 1",
            ));
        }
        Ok(())
    }
}

impl SpeedProfile {
    /// Checks the numbers.
    ///
    /// # Errors
    /// Speeds that are not finite and positive, fractions out of range.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        match self {
            Self::Planned(p) => Ok(p.validate(field)?),
            Self::HumanLike(h) => h.validate(field),
        }
    }

    /// The pace as a plan, where it is one (all but a person's).
    pub fn planned(&self) -> Option<&PlannedSpeed> {
        match self {
            Self::Planned(p) => Some(p),
            Self::HumanLike(_) => None,
        }
    }

    /// A person's pace, where it is one.
    pub fn persons(&self) -> Option<&HumanPace> {
        match self {
            Self::HumanLike(h) => Some(h),
            Self::Planned(_) => None,
        }
    }

    /// The pace from trial `first` (from 1) on: a plan shifted so that its
    /// trial 1 is this one's trial `first` ([`PlannedSpeed::from_trial`]);
    /// a person's pace as it is (it varies around one nominal in every
    /// trial).
    #[must_use]
    pub fn from_trial(&self, first: usize) -> Self {
        match self {
            Self::Planned(p) => Self::Planned(p.from_trial(first)),
            Self::HumanLike(_) => self.clone(),
        }
    }

    /// The plan for trial `j` (1-based) over a path of `length_m`.
    pub fn plan(&self, j: usize, length_m: f64) -> SpeedPlan {
        match self {
            Self::Planned(p) => SpeedPlan::Constant(p.speed(j)),
            Self::HumanLike(h) => human_like(h, j, length_m),
        }
    }
}

impl From<PlannedSpeed> for SpeedProfile {
    fn from(p: PlannedSpeed) -> Self {
        Self::Planned(p)
    }
}

impl From<HumanPace> for SpeedProfile {
    fn from(h: HumanPace) -> Self {
        Self::HumanLike(h)
    }
}

/// The document's schema of a pace: one of the session's plans, or a
/// person's pace with its `kind` (what [`SpeedProfile`]'s serde reads).
#[cfg(feature = "openapi")]
mod schema {
    use silc_learner::PlannedSpeed;
    use utoipa::openapi::schema::{ObjectBuilder, OneOfBuilder, Schema, Type};
    use utoipa::openapi::{Ref, RefOr};
    use utoipa::{PartialSchema, ToSchema};

    use super::{HUMAN_LIKE, HumanPace, SpeedProfile};

    impl PartialSchema for SpeedProfile {
        fn schema() -> RefOr<Schema> {
            let mut human = match HumanPace::schema() {
                RefOr::T(Schema::Object(o)) => o,
                other => return other,
            };
            let kind = ObjectBuilder::new()
                .schema_type(Type::String)
                .enum_values(Some([HUMAN_LIKE]));
            human.properties.insert("kind".into(), kind.into());
            human.required.insert(0, "kind".into());
            human.description =
                Some("A simulated person's pace (a simulated robot's alone).".into());
            OneOfBuilder::new()
                .item(Ref::from_schema_name(PlannedSpeed::name()))
                .item(human)
                .description(Some(
                    "The speed along the path, trial by trial: the session's plan (`linear`, \
                     `constant`, `table`) or a simulated person's pace (`human_like`).",
                ))
                .into()
        }
    }

    impl ToSchema for SpeedProfile {
        fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
            schemas.push((PlannedSpeed::name().into(), PlannedSpeed::schema()));
            PlannedSpeed::schemas(schemas);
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

fn human_like(pace: &HumanPace, j: usize, length_m: f64) -> SpeedPlan {
    let HumanPace {
        nominal_m_s: nominal,
        variation,
        pause_probability,
        seed,
    } = *pace;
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
        let p = SpeedProfile::Planned(PlannedSpeed::Linear {
            a_m_s: 1.0,
            b_m_s: -0.02,
        });
        assert_eq!(p.plan(10, 1.0), SpeedPlan::Constant(0.8));
        assert_eq!(p.plan(60, 1.0), SpeedPlan::Constant(PAPER_MIN_SPEED_M_S));
    }

    #[test]
    fn human_like_profile_is_deterministic_and_covers_the_path() {
        let p = SpeedProfile::HumanLike(HumanPace {
            nominal_m_s: 0.1,
            variation: 0.4,
            pause_probability: 0.3,
            seed: 7,
        });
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
