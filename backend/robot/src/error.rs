//! What can go wrong with a robot.

use thiserror::Error;

use silc_learner::LearnerError;
use silc_learner::limits::Violation;

/// Why a robot cannot go on with a trial.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum RobotError {
    /// The link to the robot is gone or silent (the bridge's watchdog).
    #[error("link lost: {0}")]
    LinkLost(String),
    /// A safety limit was exceeded with the action "abort".
    #[error("{0}")]
    LimitViolated(Violation),
    /// The robot reported a fault, or its model refused the motion.
    #[error("robot fault: {0}")]
    Fault(String),
    /// The robot's driver broke the bridge protocol.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// A request the robot cannot take (a bad trial plan, a wrong call order).
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
}

impl RobotError {
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl From<LearnerError> for RobotError {
    fn from(e: LearnerError) -> Self {
        Self::invalid(e.field(), e.to_string())
    }
}
