//! The rows storage answers, as types.

use serde::Serialize;
use silc_learner::{Profile, SafetyConfig, SessionStatus, TeachingSession, TrialKind, TrialState};
use sqlx::FromRow;

#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct Robot {
    pub id: i64,
    pub name: String,
    pub kind: String,
    pub address: Option<String>,
    /// How it is driven (a Franka arm's placement and force dead band), as
    /// it was registered.
    #[sqlx(json(nullable))]
    pub options: Option<serde_json::Value>,
    pub created_at: String,
}

#[derive(Debug, Clone, PartialEq, FromRow)]
pub struct Session {
    pub id: i64,
    pub name: String,
    pub robot_id: i64,
    #[sqlx(try_from = "String")]
    pub status: SessionStatus,
    /// The teaching session's model.
    #[sqlx(json)]
    pub config: TeachingSession,
    /// A simulated robot's world (the simulator's document); none for a
    /// real robot.
    #[sqlx(json(nullable))]
    pub world: Option<serde_json::Value>,
    /// The safety limits.
    #[sqlx(json)]
    pub safety: SafetyConfig,
    pub accept_threshold_n: f64,
    pub epoch: i64,
    pub created_at: String,
    pub updated_at: String,
}

/// What a new session needs.
#[derive(Debug, Clone)]
pub struct NewSession<'a> {
    pub name: &'a str,
    pub robot_id: i64,
    pub config: &'a TeachingSession,
    pub world: Option<&'a serde_json::Value>,
    pub safety: &'a SafetyConfig,
    pub accept_threshold_n: f64,
}

#[derive(Debug, Clone, PartialEq, FromRow)]
pub struct Obstacle {
    pub id: i64,
    pub session_id: i64,
    /// `{"shape": …, "pass": …}`.
    #[sqlx(json)]
    pub obstacle: serde_json::Value,
    pub created_at: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct Trial {
    pub id: i64,
    pub session_id: i64,
    pub number: i64,
    #[sqlx(try_from = "String")]
    pub kind: TrialKind,
    pub epoch: i64,
    #[sqlx(try_from = "String")]
    pub status: TrialState,
    pub abort_reason: Option<String>,
    pub started_at: String,
    pub ended_at: Option<String>,
    pub samples: i64,
    pub speed_m_s: Option<f64>,
    /// Of the force error as the learner acted on it (after its tare and
    /// dead band): the headline.
    pub mean_abs_force_error_n: Option<f64>,
    pub rms_force_error_n: Option<f64>,
    pub max_abs_force_error_n: Option<f64>,
    pub rms_path_error_m: Option<f64>,
    pub deadline_misses: Option<i64>,
    pub live_dropped: Option<i64>,
    /// When the operator discarded it (its learning no longer counts).
    pub discarded_at: Option<String>,
    /// Mean |f − fd| as measured, the sensor's bias in it.
    pub measured_mean_abs_force_error_n: Option<f64>,
    /// Mean |f − fd| of the force before the sensor: known only on a
    /// simulated robot.
    pub true_mean_abs_force_error_n: Option<f64>,
}

/// The index in its epoch (from 1) of the trial after those of `trials`
/// numbered below `before` (all of them: `None`): what its plan and its
/// pace are read at. An identification trial does not count: it runs at
/// the pace of the learning trial after it.
pub fn pace_index(trials: &[Trial], epoch: i64, before: Option<i64>) -> usize {
    trials
        .iter()
        .filter(|t| t.epoch == epoch && t.kind != TrialKind::Identification)
        .filter(|t| before.is_none_or(|n| t.number < n))
        .count()
        + 1
}

/// A trial stored as running, with its robot and session.
#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct RunningTrial {
    pub robot_id: i64,
    pub session_id: i64,
    pub session_name: String,
    pub number: i64,
}

/// The latest trial a robot ended, whatever its session.
#[derive(Debug, Clone, PartialEq, FromRow)]
pub struct EndedTrial {
    pub robot_id: i64,
    pub session_id: i64,
    pub session_name: String,
    pub number: i64,
    /// `completed`, `aborted` or `interrupted`.
    pub status: String,
    pub abort_reason: Option<String>,
}

/// How a trial ended, with its figures.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialEnd<'a> {
    /// `completed` or `aborted`.
    pub status: TrialState,
    pub abort_reason: Option<&'a str>,
    /// The figures of its samples; none for a trial that ended before its
    /// first (a refused start: no figure reads as a perfect trial).
    pub speed_m_s: Option<f64>,
    /// Of the force error as the learner acted on it.
    pub mean_abs_force_error_n: Option<f64>,
    pub rms_force_error_n: Option<f64>,
    pub max_abs_force_error_n: Option<f64>,
    /// Of `f − fd` as measured.
    pub measured_mean_abs_force_error_n: Option<f64>,
    /// Of the force before the sensor (simulated robots only).
    pub true_mean_abs_force_error_n: Option<f64>,
    pub rms_path_error_m: Option<f64>,
    /// Ticks that missed their deadline (runner-paced robots).
    pub deadline_misses: u64,
    /// Sample batches the live view could not take.
    pub live_dropped: u64,
    /// The learned profile after the trial, for learning trials.
    pub profile: Option<&'a [Profile]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct AcceptedPath {
    pub id: i64,
    pub session_id: i64,
    pub version: i64,
    pub trial_number: Option<i64>,
    /// `{"path": the nominal path, "profiles": the offsets per axis}`.
    #[sqlx(json)]
    pub path: serde_json::Value,
    pub created_at: String,
    pub name: Option<String>,
    pub comment: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct Event {
    pub id: i64,
    pub session_id: i64,
    pub kind: String,
    /// JSON.
    pub detail: String,
    pub at: String,
    /// The server that recorded it (its cell, host and process); none
    /// before the fleet existed.
    pub by_whom: Option<String>,
    /// The person it was recorded for (a logged-in user); none where
    /// nobody logged in.
    pub person: Option<String>,
}

/// A tuning-lab sweep (without its per-variant CSV).
#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct SweepRow {
    pub id: i64,
    pub session_id: i64,
    /// `running`, `completed`, `failed` or `interrupted`.
    pub status: String,
    /// What was asked (JSON).
    pub request: String,
    pub backend: Option<String>,
    pub device: Option<String>,
    pub error: Option<String>,
    /// The report (JSON), once completed.
    pub report: Option<String>,
    pub seconds: Option<f64>,
    pub created_at: String,
    pub finished_at: Option<String>,
}

/// A finished sweep's results.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepDone<'a> {
    pub backend: &'a str,
    pub device: &'a str,
    pub report: &'a str,
    pub variants_csv: &'a str,
    pub seconds: f64,
}
