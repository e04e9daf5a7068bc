//! Functions of the path coordinate `s`: desired force, environment stiffness,
//! rest position. Serialisable, so scenarios and sessions can carry them.

use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, finite};

/// One term `amplitude · sin(wavenumber · s + phase)`.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineTerm {
    pub amplitude: f64,
    /// Radians per metre of `s`.
    pub wavenumber: f64,
    #[serde(default)]
    pub phase: f64,
}

/// A scalar function of `s` (metres along the path).
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SpatialFunction {
    /// The same value everywhere.
    Constant { value: f64 },
    /// `intercept + slope · s`.
    Linear { intercept: f64, slope: f64 },
    /// Points `(s, value)` with strictly increasing `s`, linearly interpolated;
    /// held constant before the first and after the last point.
    Table {
        #[cfg_attr(feature = "openapi", schema(schema_with = pairs_schema))]
        points: Vec<(f64, f64)>,
    },
    /// `offset + Σ amplitude · sin(wavenumber · s + phase)`.
    Sines {
        #[serde(default)]
        offset: f64,
        terms: Vec<SineTerm>,
    },
}

/// The schema of a table's points: pairs `[s, value]` (two numbers each,
/// said without JSON Schema's boolean `items: false`, which code
/// generators do not all read).
#[cfg(feature = "openapi")]
fn pairs_schema() -> utoipa::openapi::schema::Array {
    use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Type};
    let number = ObjectBuilder::new().schema_type(Type::Number).format(Some(
        utoipa::openapi::SchemaFormat::KnownFormat(utoipa::openapi::KnownFormat::Double),
    ));
    let pair = ArrayBuilder::new()
        .items(number)
        .min_items(Some(2))
        .max_items(Some(2))
        .description(Some(
            "`[s, value]`: s (m) along the path, and the value there",
        ));
    ArrayBuilder::new().items(pair).build()
}

impl Default for SpatialFunction {
    fn default() -> Self {
        Self::Constant { value: 0.0 }
    }
}

impl SpatialFunction {
    /// A constant function.
    pub fn constant(value: f64) -> Self {
        Self::Constant { value }
    }

    /// Its value where it is the same everywhere (a loop that evaluates
    /// it each tick reads this once instead).
    pub fn as_constant(&self) -> Option<f64> {
        match self {
            Self::Constant { value } => Some(*value),
            _ => None,
        }
    }

    /// The value at `s`.
    #[inline]
    pub fn eval(&self, s: f64) -> f64 {
        match self {
            Self::Constant { value } => *value,
            Self::Linear { intercept, slope } => intercept + slope * s,
            Self::Table { points } => interpolate_table(points, s),
            Self::Sines { offset, terms } => {
                offset
                    + terms
                        .iter()
                        .map(|t| t.amplitude * (t.wavenumber * s + t.phase).sin())
                        .sum::<f64>()
            }
        }
    }

    /// Checks every number; `field` prefixes the names in the error.
    ///
    /// # Errors
    /// A non-finite coefficient, an empty table, or table points whose `s` do
    /// not strictly increase.
    pub fn validate(&self, field: &str) -> Result<(), LearnerError> {
        match self {
            Self::Constant { value } => {
                finite(&format!("{field}.value"), *value)?;
            }
            Self::Linear { intercept, slope } => {
                finite(&format!("{field}.intercept"), *intercept)?;
                finite(&format!("{field}.slope"), *slope)?;
            }
            Self::Table { points } => {
                if points.is_empty() {
                    return Err(LearnerError::invalid(
                        format!("{field}.points"),
                        "needs at least one point",
                    ));
                }
                // Named as the JSON has a point: `[s, value]`.
                for (i, (s, v)) in points.iter().enumerate() {
                    finite(&format!("{field}.points[{i}][0]"), *s)?;
                    finite(&format!("{field}.points[{i}][1]"), *v)?;
                    if i > 0 && *s <= points[i - 1].0 {
                        return Err(LearnerError::invalid(
                            format!("{field}.points[{i}][0]"),
                            "s must strictly increase from point to point",
                        ));
                    }
                }
            }
            Self::Sines { offset, terms } => {
                finite(&format!("{field}.offset"), *offset)?;
                for (i, t) in terms.iter().enumerate() {
                    finite(&format!("{field}.terms[{i}].amplitude"), t.amplitude)?;
                    finite(&format!("{field}.terms[{i}].wavenumber"), t.wavenumber)?;
                    finite(&format!("{field}.terms[{i}].phase"), t.phase)?;
                }
            }
        }
        Ok(())
    }

    /// The smallest value over `[0, length]`, sampled at `samples` points
    /// (exact for constant and linear functions).
    pub fn min_over(&self, length: f64, samples: usize) -> f64 {
        self.over(length, samples).fold(f64::INFINITY, f64::min)
    }

    /// The largest magnitude over `[0, length]`, sampled as
    /// [`min_over`](Self::min_over).
    pub fn max_abs_over(&self, length: f64, samples: usize) -> f64 {
        self.over(length, samples).map(f64::abs).fold(0.0, f64::max)
    }

    /// Its values at `samples` evenly spaced points of `[0, length]`.
    fn over(&self, length: f64, samples: usize) -> impl Iterator<Item = f64> + '_ {
        let n = samples.max(2);
        (0..n).map(move |i| self.eval(length * i as f64 / (n - 1) as f64))
    }
}

/// Linear interpolation in sorted `(x, y)` points, held at both ends.
pub fn interpolate_table(points: &[(f64, f64)], x: f64) -> f64 {
    match points {
        [] => 0.0,
        [(_, y)] => *y,
        _ => {
            let i = points.partition_point(|p| p.0 <= x);
            if i == 0 {
                points[0].1
            } else if i == points.len() {
                points[i - 1].1
            } else {
                let (x0, y0) = points[i - 1];
                let (x1, y1) = points[i];
                y0 + (y1 - y0) * (x - x0) / (x1 - x0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_interpolates_and_holds_at_the_ends() {
        let f = SpatialFunction::Table {
            points: vec![(0.0, 1.0), (1.0, 3.0), (2.0, 3.0)],
        };
        assert_eq!(f.eval(-1.0), 1.0);
        assert_eq!(f.eval(0.5), 2.0);
        assert_eq!(f.eval(1.5), 3.0);
        assert_eq!(f.eval(9.0), 3.0);
    }

    #[test]
    fn paper_surface_is_a_sum_of_sines() {
        let f = SpatialFunction::Sines {
            offset: 0.0,
            terms: vec![
                SineTerm {
                    amplitude: 1.0,
                    wavenumber: 1.0,
                    phase: 0.0,
                },
                SineTerm {
                    amplitude: 1.0,
                    wavenumber: 0.5,
                    phase: 0.0,
                },
            ],
        };
        let s = 1.3_f64;
        assert!((f.eval(s) - (s.sin() + (s / 2.0).sin())).abs() < 1e-15);
    }

    #[test]
    fn table_with_decreasing_s_is_refused_naming_the_point() {
        let f = SpatialFunction::Table {
            points: vec![(0.0, 1.0), (0.0, 2.0)],
        };
        let err = f.validate("desired_force").unwrap_err();
        assert_eq!(err.field(), "desired_force.points[1][0]");
    }

    #[test]
    fn nan_coefficient_is_refused() {
        let f = SpatialFunction::Linear {
            intercept: f64::NAN,
            slope: 0.0,
        };
        assert_eq!(f.validate("fd").unwrap_err().field(), "fd.intercept");
    }
}
