//! What a trial's end says: its status, the reason it was cut short, its
//! figures; and the events that leave the runner.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use silc_learner::{Profile, TrialSample};

use crate::error::RobotError;
use crate::safety::Violation;

/// Why a trial ended early.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AbortReason {
    /// The operator stopped it.
    Operator,
    LinkLost {
        message: String,
    },
    Limit(Violation),
    Fault {
        message: String,
    },
    Protocol {
        message: String,
    },
    /// The robot refused the plan or a command.
    Refused {
        message: String,
    },
    /// The trial ran past its time limit without reaching the end.
    TooLong {
        limit_s: f64,
    },
    /// The robot's lease (a fleet's: which server drives it) ran out
    /// while the trial ran, `late_ms` ago: this server stalled, and
    /// another one may drive the robot now.
    LeaseLost {
        late_ms: u64,
    },
}

impl std::fmt::Display for AbortReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Operator => write!(f, "stopped by the operator"),
            Self::LinkLost { message } => write!(f, "link lost: {message}"),
            Self::Limit(v) => write!(f, "{v}"),
            Self::Fault { message } => write!(f, "robot fault: {message}"),
            Self::Protocol { message } => write!(f, "protocol error: {message}"),
            Self::Refused { message } => write!(f, "refused: {message}"),
            Self::TooLong { limit_s } => {
                write!(f, "did not reach the end of the path within {limit_s:.1} s")
            }
            Self::LeaseLost { late_ms } => write!(
                f,
                "the robot's lease ran out {:.1} s ago (this server stalled; another server may drive the robot): holding",
                *late_ms as f64 / 1000.0
            ),
        }
    }
}

impl From<RobotError> for AbortReason {
    fn from(e: RobotError) -> Self {
        match e {
            RobotError::LinkLost(message) => Self::LinkLost { message },
            RobotError::LimitViolated(v) => Self::Limit(v),
            RobotError::Fault(message) => Self::Fault { message },
            RobotError::Protocol(message) => Self::Protocol { message },
            e @ RobotError::Invalid { .. } => Self::Refused {
                message: e.to_string(),
            },
        }
    }
}

/// How a trial ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum TrialStatus {
    Completed,
    Aborted { reason: AbortReason },
}

/// A trial's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialReport {
    pub trial: u32,
    pub status: TrialStatus,
    pub samples: u64,
    /// Time on the robot's clock from the first tick to the last (s).
    pub duration_s: f64,
    /// Mean speed along the path (m/s).
    pub speed_m_s: f64,
    /// Mean |ef| of the force error as the controller acted on it (for the
    /// learner: after its tare and dead band, eq. (21)'s `ef`): the
    /// headline figure, and what the accept suggestion reads (N).
    pub mean_abs_force_error_n: f64,
    pub rms_force_error_n: f64,
    pub max_abs_force_error_n: f64,
    /// Mean |f − fd| of the force as measured (N): with a tare, it keeps
    /// the sensor's bias the learner removed.
    pub measured_mean_abs_force_error_n: f64,
    /// RMS of `x − xd` where the robot knows `xd` (simulators).
    pub rms_path_error_m: Option<f64>,
    /// Mean |f − fd| of the force as it is, before the sensor, where the
    /// robot knows it (simulators with sensor noise, bias or lag).
    pub true_mean_abs_force_error_n: Option<f64>,
    /// Ticks whose work ended after the next tick was due (runner-paced).
    pub deadline_misses: u64,
    /// Sample batches the live view could not take.
    pub live_dropped: u64,
    /// Times the runner had to wait for storage.
    pub storage_waits: u64,
    /// The learned profile after the trial (learning methods).
    pub profile: Option<Vec<Profile>>,
    /// The path the robot traced, on the learner's grid (demonstrations).
    pub traced: Option<Vec<Profile>>,
}

impl TrialReport {
    /// The report of a trial that never ran (its loop could not start).
    pub fn never_ran(trial: u32, reason: AbortReason) -> Self {
        Self {
            trial,
            status: TrialStatus::Aborted { reason },
            samples: 0,
            duration_s: 0.0,
            speed_m_s: 0.0,
            mean_abs_force_error_n: 0.0,
            rms_force_error_n: 0.0,
            max_abs_force_error_n: 0.0,
            measured_mean_abs_force_error_n: 0.0,
            rms_path_error_m: None,
            true_mean_abs_force_error_n: None,
            deadline_misses: 0,
            live_dropped: 0,
            storage_waits: 0,
            profile: None,
            traced: None,
        }
    }
}

/// What leaves the runner.
#[derive(Debug, Clone)]
pub enum Event {
    Started {
        trial: u32,
    },
    Samples {
        trial: u32,
        samples: Arc<Vec<TrialSample>>,
    },
    Ended(Box<TrialReport>),
}
