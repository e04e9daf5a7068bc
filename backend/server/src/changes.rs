//! `/sessions/{id}/changes` and `/sessions/{id}/undo`: the history of a
//! session's parameter and obstacle changes, and undoing the latest one.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::routing::{get, post};
use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

use crate::error::{ApiResult, ErrorBody};
use crate::sessions::{SessionOut, session_out};
use crate::state::{AppRef, AppState};

/// A change of a session's parameters or obstacles.
#[derive(Debug, Serialize, ToSchema)]
pub struct ChangeOut {
    pub id: i64,
    /// `parameters` or `obstacle`.
    pub kind: String,
    /// What changed: `{"changed": ["scenario", "safety",
    /// "accept_threshold_n"] (those that differ), "fields":
    /// [{"field": "learning_rate_m_n", "from": 0.08, "to": 0.12}, …]}` for
    /// parameters (every field changed, old → new, by its path in the
    /// session's document), `{"added" | "moved" | "removed": obstacle id}`
    /// for an obstacle. A change a tuning made says so in `by`:
    /// `{"tuning": {"tuning": id, "trial": n}}` where a person applied
    /// tuning `id` (identified from trial `n`), `{"tuner": {…}}` where the
    /// tuner applied it itself (`tuning: auto`).
    #[schema(value_type = Object)]
    pub what: Value,
    pub at: String,
    /// It has been undone.
    pub undone: bool,
}

fn change_out(e: silc_storage::Event, undone: bool) -> ChangeOut {
    let mut what: Value = serde_json::from_str(&e.detail).unwrap_or_default();
    if let Some(o) = what.as_object_mut() {
        o.remove("before");
        // A rename or an archive sent with parameters is not part of the
        // change of them (undo leaves the name and status): the audit
        // (`GET /events`) says it.
        if let Some(Value::Array(changed)) = o.get_mut("changed") {
            changed.retain(|c| !matches!(c.as_str(), Some("name" | "status")));
        }
    }
    ChangeOut {
        id: e.id,
        kind: e.kind,
        what,
        at: e.at,
        undone,
    }
}

/// What an undo did.
#[derive(Debug, Serialize, ToSchema)]
pub struct UndoOut {
    /// The change undone.
    pub undone: ChangeOut,
    /// The session as it is now.
    pub session: SessionOut,
}

#[utoipa::path(get, path = "/api/v1/sessions/{id}/changes", params(("id" = i64, Path)),
    responses((status = 200, body = Vec<ChangeOut>), (status = 404, body = ErrorBody)))]
pub async fn list_changes(
    State(state): AppRef,
    Path(id): Path<i64>,
) -> ApiResult<Json<Vec<ChangeOut>>> {
    state.storage.session(id).await?;
    let changes = state.storage.changes(id).await?;
    Ok(Json(
        changes
            .into_iter()
            .map(|(e, undone)| change_out(e, undone))
            .collect(),
    ))
}

/// Undoes the latest parameter or obstacle change not undone yet (again:
/// the one before). Refused while a trial runs.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/undo", params(("id" = i64, Path), ("If-Match" = Option<String>, Header, description = "the session version the edit was made against (`\"v{version}\"`, its ETag)")),
    request_body(content = Option<Object>, description = "nothing, `null` or `{}`"),
    responses((status = 200, body = UndoOut), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody)))]
pub async fn undo(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: axum::http::HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<impl axum::response::IntoResponse> {
    let (_, _edit) = crate::version::editable(&state, id, &headers, "undo between trials").await?;
    let crate::json::NoFields = crate::json::optional_body(&headers, body)?;
    let event = state.storage.undo_last_change(id).await?;
    // A tuning's recommendation undone may be applied again.
    let what: Value = serde_json::from_str(&event.detail).unwrap_or_default();
    if let Some(tuning) = ["tuning", "tuner"]
        .iter()
        .find_map(|k| what["by"][k]["tuning"].as_i64())
    {
        state.storage.unmark_tuning_applied(tuning).await?;
    }
    let s = state.storage.session(id).await?;
    let session = session_out(&state, s).await?;
    Ok((
        crate::version::etag_header(session.version),
        Json(UndoOut {
            undone: change_out(event, true),
            session,
        }),
    ))
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new()
        .route("/sessions/{id}/changes", get(list_changes))
        .route("/sessions/{id}/undo", post(undo))
}
