//! Obstacles in the plane of a 2-D path, and which side the path passes them.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use silc_learner::error::within_cell;

use crate::error::{SimError, positive};

/// Which side of an obstacle the path must pass, along the path's normal.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pass {
    /// On the side the normal points to (for a path along +x, above: +y).
    Above,
    /// On the other side.
    Below,
}

/// The outline of an obstacle, in the path's plane (m): its centre within
/// ±1000 m, its size or radius > 0 and at most 1000 m.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// An axis-aligned rectangle.
    Rectangle {
        center_m: [f64; 2],
        size_m: [f64; 2],
    },
    Circle {
        center_m: [f64; 2],
        radius_m: f64,
    },
}

/// An obstacle the simulated teacher steers the robot around.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    pub shape: Shape,
    pub pass: Pass,
}

impl Shape {
    /// Checks the numbers.
    ///
    /// # Errors
    /// Coordinates that are not finite or lie outside a robot's cell
    /// ([`silc_learner::error::MAX_EXTENT_M`]), sizes that are not positive or larger than it.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        let (center_m, sizes) = match self {
            Self::Rectangle { center_m, size_m } => (
                center_m,
                vec![("size_m[0]", size_m[0]), ("size_m[1]", size_m[1])],
            ),
            Self::Circle { center_m, radius_m } => (center_m, vec![("radius_m", *radius_m)]),
        };
        for (k, c) in center_m.iter().enumerate() {
            within_cell(&format!("{field}.center_m[{k}]"), *c)?;
        }
        for (name, size) in sizes {
            let name = format!("{field}.{name}");
            positive(&name, size)?;
            within_cell(&name, size)?;
        }
        Ok(())
    }

    /// The same shape grown by `margin_m` on every side.
    pub fn inflated(&self, margin_m: f64) -> Self {
        match *self {
            Self::Rectangle { center_m, size_m } => Self::Rectangle {
                center_m,
                size_m: [size_m[0] + 2.0 * margin_m, size_m[1] + 2.0 * margin_m],
            },
            Self::Circle { center_m, radius_m } => Self::Circle {
                center_m,
                radius_m: radius_m + margin_m,
            },
        }
    }

    /// Where the line `origin + u·direction` runs inside the shape: the range
    /// of `u`, if it meets the shape at all. `direction` is a unit vector.
    pub fn chord(&self, origin: &Vector3<f64>, direction: &Vector3<f64>) -> Option<(f64, f64)> {
        match *self {
            Self::Rectangle { center_m, size_m } => {
                let mut lo = f64::NEG_INFINITY;
                let mut hi = f64::INFINITY;
                for k in 0..2 {
                    let min = center_m[k] - 0.5 * size_m[k];
                    let max = center_m[k] + 0.5 * size_m[k];
                    if direction[k].abs() < 1e-12 {
                        if origin[k] < min || origin[k] > max {
                            return None;
                        }
                    } else {
                        let a = (min - origin[k]) / direction[k];
                        let b = (max - origin[k]) / direction[k];
                        lo = lo.max(a.min(b));
                        hi = hi.min(a.max(b));
                    }
                }
                (lo <= hi).then_some((lo, hi))
            }
            Self::Circle { center_m, radius_m } => {
                let c = Vector3::new(center_m[0], center_m[1], 0.0);
                let d = origin - c;
                let b = d.dot(direction);
                let disc = b * b - (d.norm_squared() - radius_m * radius_m);
                (disc >= 0.0).then(|| (-b - disc.sqrt(), -b + disc.sqrt()))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chords_of_a_rectangle_and_a_circle() {
        let rect = Shape::Rectangle {
            center_m: [0.7, 0.0],
            size_m: [0.1, 0.2],
        };
        let up = Vector3::y();
        assert_eq!(
            rect.chord(&Vector3::new(0.7, 0.0, 0.0), &up),
            Some((-0.1, 0.1))
        );
        assert_eq!(rect.chord(&Vector3::new(0.9, 0.0, 0.0), &up), None);
        let circle = Shape::Circle {
            center_m: [0.0, 1.0],
            radius_m: 0.5,
        };
        let (lo, hi) = circle.chord(&Vector3::zeros(), &up).unwrap();
        assert!((lo - 0.5).abs() < 1e-12 && (hi - 1.5).abs() < 1e-12);
        assert_eq!(circle.chord(&Vector3::new(1.0, 0.0, 0.0), &up), None);
    }
}
