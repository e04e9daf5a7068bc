//! `/sessions/{id}/trials`: start the next trial, list, read, stop.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::routing::{get, post};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::error::{ApiError, ApiResult, ErrorBody};
use crate::json::optional_body;
use crate::state::{AppRef, AppState};
use crate::trial_run::{NewTrial, start_trial};

/// A trial, with the figures named as in `silc simulate --json`.
#[derive(Debug, Serialize, ToSchema)]
pub struct TrialOut {
    pub number: i64,
    /// `learning`, `demonstration` or `identification`.
    pub kind: String,
    /// `running`, `completed`, `aborted` or `interrupted`.
    pub status: String,
    pub abort_reason: Option<String>,
    /// The reset epoch it belongs to; earlier than the session's: history.
    pub epoch: i64,
    pub started_at: String,
    pub ended_at: Option<String>,
    /// Its samples: a running trial's, those stored so far (they reach the
    /// database in batches, a fraction of a second behind the robot).
    pub samples: i64,
    pub speed_m_s: Option<f64>,
    /// Mean |ef| of the force error as the learner acted on it: `f − fd`
    /// less the tare's bias and within the dead band (eq. (21)'s `ef`, the
    /// samples' `ef_n`). The headline figure: the bars and the accept
    /// suggestion read it.
    pub mean_abs_force_error_n: Option<f64>,
    /// RMS of the same.
    pub rms_force_error_n: Option<f64>,
    /// Largest |ef| of the same.
    pub max_abs_force_error_n: Option<f64>,
    /// Mean |f − fd| of the force as measured (the samples' `f_n`): with a
    /// tare, the sensor's bias the learner removed is in it.
    pub measured_mean_abs_force_error_n: Option<f64>,
    /// Mean |f − fd| of the force before the sensor (its noise, bias and
    /// lag left out): known only on a simulated robot, null otherwise.
    pub true_mean_abs_force_error_n: Option<f64>,
    pub rms_path_error_m: Option<f64>,
    /// Ticks that missed their deadline (simulated robots, paced by the server).
    pub deadline_misses: Option<i64>,
    /// Sample batches the live stream could not take (it never slows the loop).
    pub live_dropped: Option<i64>,
    /// The mean |force error| fell below the session's threshold: accepting
    /// the learned path is suggested.
    pub suggest_accept: bool,
    /// When the operator discarded it: it stays in the history, and what it
    /// learned no longer counts.
    pub discarded_at: Option<String>,
}

pub fn trial_out(t: silc_storage::Trial, threshold: f64) -> TrialOut {
    let suggest = t.discarded_at.is_none()
        && silc_learner::suggest_accept(t.kind, t.status, t.mean_abs_force_error_n, threshold);
    TrialOut {
        number: t.number,
        kind: t.kind.as_str().to_owned(),
        status: t.status.as_str().to_owned(),
        abort_reason: t.abort_reason,
        epoch: t.epoch,
        started_at: t.started_at,
        ended_at: t.ended_at,
        samples: t.samples,
        speed_m_s: t.speed_m_s,
        mean_abs_force_error_n: t.mean_abs_force_error_n,
        rms_force_error_n: t.rms_force_error_n,
        max_abs_force_error_n: t.max_abs_force_error_n,
        measured_mean_abs_force_error_n: t.measured_mean_abs_force_error_n,
        true_mean_abs_force_error_n: t.true_mean_abs_force_error_n,
        rms_path_error_m: t.rms_path_error_m,
        deadline_misses: t.deadline_misses,
        live_dropped: t.live_dropped,
        suggest_accept: suggest,
        discarded_at: t.discarded_at,
    }
}

/// Starts a trial; the body is optional.
#[derive(Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TrialIn {
    /// `learning` (default), `demonstration` (the robot follows the
    /// teacher passively; nothing is learned) or `identification` (the
    /// robot's reference makes the identification motion, a step and a
    /// chirp of a few millimetres along the first normal within the
    /// session's limits, from where the next learning trial starts and at
    /// its pace; nothing is learned; a session whose `tuning` is not off
    /// is tuned from it).
    #[schema(value_type = Option<silc_learner::TrialKind>)]
    pub kind: Option<String>,
    /// For a demonstration: make the traced path the session's initial path
    /// (a reset follows). Default false; `true` without a `kind` is a
    /// demonstration, with `kind: learning` it is refused.
    pub use_as_initial_path: Option<bool>,
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/trials", params(("id" = i64, Path), ("If-Match" = Option<String>, Header, description = "the session version the trial was started from (`\"v{version}\"`, its ETag): refused where its parameters changed since")), request_body(content = Option<TrialIn>),
    responses((status = 202, body = TrialOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_trial(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<(
    StatusCode,
    [(axum::http::HeaderName, String); 1],
    Json<TrialOut>,
)> {
    let input: TrialIn = optional_body(&headers, body)?;
    let kind = match (input.kind.as_deref(), input.use_as_initial_path) {
        (None | Some("learning"), None | Some(false)) => NewTrial::Learning,
        // Only a demonstration traces a path: asking for it says which.
        (None, Some(true)) => NewTrial::Demonstration { keep: true },
        (Some("learning"), Some(true)) => {
            return Err(ApiError::invalid(
                "use_as_initial_path",
                "only a demonstration traces a path",
            ));
        }
        (Some("demonstration"), keep) => NewTrial::Demonstration {
            keep: keep.unwrap_or(false),
        },
        (Some("identification"), None | Some(false)) => NewTrial::Identification,
        (Some("identification"), Some(true)) => {
            return Err(ApiError::invalid(
                "use_as_initial_path",
                "only a demonstration traces a path",
            ));
        }
        (Some(other), _) => {
            return Err(ApiError::invalid(
                "kind",
                format!("{other:?} is none of learning, demonstration, identification"),
            ));
        }
    };
    let s = state.storage.session(id).await?;
    let t = start_trial(&state, id, kind, &headers).await?;
    Ok((
        StatusCode::ACCEPTED,
        crate::json::location(format!("/api/v1/sessions/{id}/trials/{}", t.number)),
        Json(trial_out(t, s.accept_threshold_n)),
    ))
}

/// A session's trials, by number; a page of them with `limit` and `after`
/// (a trial's number).
#[utoipa::path(get, path = "/api/v1/sessions/{id}/trials", params(("id" = i64, Path), crate::page::Page),
    responses((status = 200, body = Vec<TrialOut>, headers(("link" = String, description = "the next page, while there is one"))), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn list_trials(
    State(state): AppRef,
    Path(id): Path<i64>,
    q: Result<axum::extract::Query<crate::page::Page>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<(axum::http::HeaderMap, Json<Vec<TrialOut>>)> {
    let page = crate::page::Page::of(q)?;
    let s = state.storage.session(id).await?;
    let (headers, trials) = page.cut(
        state.storage.trials(id).await?,
        |t| t.number,
        &format!("/api/v1/sessions/{id}/trials"),
    );
    Ok((
        headers,
        Json(
            trials
                .into_iter()
                .map(|t| trial_out(t, s.accept_threshold_n))
                .collect(),
        ),
    ))
}

#[utoipa::path(get, path = "/api/v1/sessions/{id}/trials/{n}", params(("id" = i64, Path), ("n" = i64, Path)),
    responses((status = 200, body = TrialOut), (status = 404, body = ErrorBody)))]
pub async fn get_trial(
    State(state): AppRef,
    Path((id, n)): Path<(i64, i64)>,
) -> ApiResult<Json<TrialOut>> {
    let s = state.storage.session(id).await?;
    Ok(Json(trial_out(
        state.storage.trial(id, n).await?,
        s.accept_threshold_n,
    )))
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/trials/{n}/stop", params(("id" = i64, Path), ("n" = i64, Path)),
    responses((status = 202, body = TrialOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn stop_trial(
    State(state): AppRef,
    Path((id, n)): Path<(i64, i64)>,
) -> ApiResult<(StatusCode, Json<TrialOut>)> {
    let s = state.storage.session(id).await?;
    let t = state.storage.trial(id, n).await?;
    let robot_id = {
        let running = state.running.lock().expect("running lock");
        running
            .iter()
            .find(|(_, r)| r.session_id == id && r.trial == n)
            .map(|(robot_id, _)| *robot_id)
    };
    let stopped = robot_id.and_then(|r| state.stop_robot(r)).is_some();
    // Running on a robot another server drives: asked of it through the
    // database (it holds the robot within 300 ms); its end comes as any.
    if !stopped && t.status == silc_learner::TrialState::Running && !state.drives(s.robot_id) {
        state.request_remote_stop(id, n).await?;
    } else if !stopped {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            "not_running",
            format!("trial {n} is not running (it is {})", t.status),
        ));
    }
    Ok((
        StatusCode::ACCEPTED,
        Json(trial_out(t, s.accept_threshold_n)),
    ))
}

/// Discards the latest trial: it stays in the history, marked discarded,
/// and the next trial learns on from the profile of before it (a trial a
/// person pushed wrongly, a sensor glitch). Refused while any trial of the
/// session runs, and for any trial but the latest one that counts.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/trials/{n}/discard", params(("id" = i64, Path), ("n" = i64, Path), ("If-Match" = Option<String>, Header, description = "the session version the edit was made against (`\"v{version}\"`, its ETag)")),
    responses((status = 200, body = TrialOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody)))]
pub async fn discard_trial(
    State(state): AppRef,
    Path((id, n)): Path<(i64, i64)>,
    headers: HeaderMap,
) -> ApiResult<impl axum::response::IntoResponse> {
    let (s, _edit) =
        crate::version::editable(&state, id, &headers, "discard between trials").await?;
    let t = state.storage.discard_trial(id, n).await?;
    let v = state.storage.session_version(id).await?;
    Ok((
        crate::version::etag_header(v),
        Json(trial_out(t, s.accept_threshold_n)),
    ))
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new()
        .route("/sessions/{id}/trials", get(list_trials).post(create_trial))
        .route("/sessions/{id}/trials/{n}", get(get_trial))
        .route("/sessions/{id}/trials/{n}/stop", post(stop_trial))
        .route("/sessions/{id}/trials/{n}/discard", post(discard_trial))
}
