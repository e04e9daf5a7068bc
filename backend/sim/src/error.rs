//! The simulator's error type.

use silc_learner::LearnerError;
use thiserror::Error;

/// Why a scenario cannot be built or run.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SimError {
    /// A parameter of the learner (or the path) is invalid.
    #[error(transparent)]
    Learner(#[from] LearnerError),
    /// A parameter of the simulated world is invalid.
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    /// The simulated robot or its safety limits refused.
    #[error(transparent)]
    Robot(#[from] silc_robot::RobotError),
    /// No built-in scenario has this name.
    #[error("unknown scenario {name:?}; known: {known}")]
    UnknownScenario { name: String, known: String },
}

impl SimError {
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The field the error is about, where there is one.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Learner(e) => Some(e.field()),
            Self::Invalid { field, .. } => Some(field),
            Self::Robot(silc_robot::RobotError::Invalid { field, .. }) => Some(field),
            Self::Robot(_) => None,
            Self::UnknownScenario { .. } => Some("scenario"),
        }
    }
}

/// Checks a finite, strictly positive number.
pub(crate) fn positive(field: &str, value: f64) -> Result<f64, SimError> {
    Ok(silc_learner::error::positive(field, value)?)
}

/// Checks a finite, non-negative number.
pub(crate) fn non_negative(field: &str, value: f64) -> Result<f64, SimError> {
    Ok(silc_learner::error::non_negative(field, value)?)
}
