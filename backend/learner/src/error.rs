//! The learner's one error type.

use thiserror::Error;

/// Everything the learner can refuse. Each variant names the offending field,
/// so a caller (CLI, HTTP, bridge) can point the user at it.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum LearnerError {
    /// A number that must be finite was NaN or infinite.
    #[error("{field} must be a finite number, got {value}")]
    NotFinite { field: String, value: f64 },
    /// A number outside the range it must lie in.
    #[error("{field} = {} is out of range: {expected}", Short(*value))]
    OutOfRange {
        field: String,
        value: f64,
        expected: String,
    },
    /// A collection of the wrong size (axes, table points, polyline vertices).
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
}

/// A number as a person reads it: `1e308`, not its 309 digits.
struct Short(f64);

impl std::fmt::Display for Short {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
            write!(f, "{v:e}")
        } else {
            write!(f, "{v}")
        }
    }
}

impl LearnerError {
    pub fn out_of_range(field: impl Into<String>, value: f64, expected: &str) -> Self {
        Self::OutOfRange {
            field: field.into(),
            value,
            expected: expected.to_owned(),
        }
    }

    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The same error about `field` (a caller's name for what was checked).
    #[must_use]
    pub fn with_field(mut self, name: impl Into<String>) -> Self {
        match &mut self {
            Self::NotFinite { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::Invalid { field, .. } => *field = name.into(),
        }
        self
    }

    /// The name of the field this error is about (`"learning_rate"`, `"axes[1].force_n"`).
    pub fn field(&self) -> &str {
        match self {
            Self::NotFinite { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::Invalid { field, .. } => field,
        }
    }
}

/// Checks that `value` is finite.
pub fn finite(field: &str, value: f64) -> Result<f64, LearnerError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(LearnerError::NotFinite {
            field: field.to_owned(),
            value,
        })
    }
}

/// The farthest a point of a robot's cell lies from its origin, and the
/// largest thing in it (m): no cell is a kilometre across, and a number
/// beyond it (`1e308`) would overflow what is computed from it.
pub const MAX_EXTENT_M: f64 = 1e3;

/// Checks a coordinate or a length in a robot's cell: finite and within
/// [`MAX_EXTENT_M`] of zero.
pub fn within_cell(field: &str, value: f64) -> Result<f64, LearnerError> {
    finite(field, value)?;
    if value.abs() <= MAX_EXTENT_M {
        Ok(value)
    } else {
        Err(LearnerError::out_of_range(
            field,
            value,
            "must be within ±1000 m (a robot's cell)",
        ))
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn positive(field: &str, value: f64) -> Result<f64, LearnerError> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(LearnerError::out_of_range(field, value, "must be > 0"))
    }
}

/// Checks that `value` is finite and not negative.
pub fn non_negative(field: &str, value: f64) -> Result<f64, LearnerError> {
    finite(field, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(LearnerError::out_of_range(field, value, "must be >= 0"))
    }
}

/// Refuses a force error with a NaN or an infinity, naming the axis.
///
/// # Errors
/// The first axis whose value is not finite.
pub fn finite_forces(force_error: &[f64]) -> Result<(), LearnerError> {
    match force_error.iter().position(|f| !f.is_finite()) {
        Some(i) => Err(LearnerError::NotFinite {
            field: format!("force_n[{i}]"),
            value: force_error[i],
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_number_out_of_range_is_said_short() {
        let said = |v: f64| LearnerError::out_of_range("x", v, "must be small").to_string();
        assert_eq!(said(1e308), "x = 1e308 is out of range: must be small");
        assert_eq!(said(-2.5e-9), "x = -2.5e-9 is out of range: must be small");
        assert_eq!(said(0.35), "x = 0.35 is out of range: must be small");
        assert_eq!(said(-1.0), "x = -1 is out of range: must be small");
        assert_eq!(within_cell("p", 1e4).unwrap_err().field(), "p");
        assert!(within_cell("p", -999.0).is_ok());
    }
}
