//! Whether a session tunes itself to its robot: after a trial, the robot's
//! response is identified from what it did and the learner's parameters
//! are tuned on a model of it (the tuning lab); the recommendation is
//! shown, applied, or not looked for.

use serde::{Deserialize, Serialize};

/// What a session does with the tuner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Tuning {
    /// The tuner runs after the first trial (and again while its data
    /// could not tell); its recommendation waits for a person to apply it.
    #[default]
    Advise,
    /// As `advise`, and the recommendation is applied before the next
    /// trial, re-checked every few trials (the robot's response
    /// identified again): recorded in the change history as the tuner's.
    /// Until the tuner has identified the robot, its trials learn between
    /// trials only, a teaching session's sensor tared at each trial's
    /// start ([`Robustness::cautious`](crate::Robustness::cautious)).
    Auto,
    /// No tuning: the parameters are only a person's (the paper's presets,
    /// so that they stay bit for bit).
    Off,
}
