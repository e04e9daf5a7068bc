//! What a robot does now, whatever session asked: the trial it runs and in
//! which session (`GET /robots` says it, every live stream tells it), and
//! `POST /robots/{id}/stop`, which stops that trial. The live view follows
//! the robot, not the page.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use serde::Serialize;
use utoipa::ToSchema;

use crate::error::{ApiError, ApiResult, ErrorBody};
use crate::state::{AppRef, AppState};

/// The trial a robot runs now.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RobotTrialOut {
    pub session_id: i64,
    pub session_name: String,
    /// The trial's number in its session.
    pub trial: i64,
}

/// A robot's trial stopped.
#[derive(Debug, Serialize, ToSchema)]
pub struct RobotStopOut {
    pub session_id: i64,
    /// The trial as it was when asked to stop (`running`): its end comes
    /// on the live stream, and `GET …/trials/{n}` says it.
    pub trial: crate::trials::TrialOut,
}

/// What robot `robot_id` runs now: on this server, the trial it has
/// claimed; driven elsewhere, the one the database says runs.
pub(crate) fn running_on(
    state: &AppState,
    robot_id: i64,
    elsewhere: bool,
    stored: &[silc_storage::RunningTrial],
) -> Option<RobotTrialOut> {
    let here = state
        .running
        .lock()
        .expect("running lock")
        .get(&robot_id)
        .map(|r| (r.session_id, r.trial))
        .filter(|&(_, trial)| trial > 0);
    let row = |session_id: Option<i64>, trial: Option<i64>| {
        stored.iter().find(|t| {
            t.robot_id == robot_id
                && session_id.is_none_or(|s| s == t.session_id)
                && trial.is_none_or(|n| n == t.number)
        })
    };
    let found = match here {
        Some((session_id, trial)) => row(Some(session_id), Some(trial)),
        None if elsewhere => row(None, None),
        None => None,
    }?;
    Some(RobotTrialOut {
        session_id: found.session_id,
        session_name: found.session_name.clone(),
        trial: found.number,
    })
}

/// Stops the trial robot `id` runs, whatever session it is of: the robot
/// holds where it is and the trial ends `stopped by the operator` (as
/// `POST /sessions/{s}/trials/{n}/stop`). What a Stop button next to the
/// robot means. Where another server of the fleet drives the robot, the
/// stop is asked of that server through the database: it holds the robot
/// within 300 ms, and the trial ends `stopped by the operator at {this
/// station}`. 409 `not_running` when it runs none.
#[utoipa::path(post, path = "/api/v1/robots/{id}/stop", params(("id" = i64, Path)),
    responses((status = 202, body = RobotStopOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn stop_robot(
    State(state): AppRef,
    Path(id): Path<i64>,
) -> ApiResult<(StatusCode, Json<RobotStopOut>)> {
    let row = state.storage.robot(id).await?;
    if let Some((session_id, n)) = state.stop_robot(id) {
        let session = state.storage.session(session_id).await?;
        let trial = state.storage.trial(session_id, n).await?;
        tracing::info!(
            robot = row.name,
            session = session_id,
            trial = n,
            "stopped from the robot"
        );
        return Ok((
            StatusCode::ACCEPTED,
            Json(RobotStopOut {
                session_id,
                trial: crate::trials::trial_out(trial, session.accept_threshold_n),
            }),
        ));
    }
    // Driven by another server of the fleet: the trial the database says
    // it runs is asked to stop there, through the database.
    if !state.drives(id)
        && let Some(t) = state
            .storage
            .running_trials()
            .await?
            .into_iter()
            .find(|t| t.robot_id == id)
    {
        state.request_remote_stop(t.session_id, t.number).await?;
        let session = state.storage.session(t.session_id).await?;
        let trial = state.storage.trial(t.session_id, t.number).await?;
        return Ok((
            StatusCode::ACCEPTED,
            Json(RobotStopOut {
                session_id: t.session_id,
                trial: crate::trials::trial_out(trial, session.accept_threshold_n),
            }),
        ));
    }
    Err(ApiError::new(
        StatusCode::CONFLICT,
        "not_running",
        format!("robot {} runs no trial", row.name),
    ))
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new().route("/robots/{id}/stop", axum::routing::post(stop_robot))
}
