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

use crate::error::{ApiError, ApiResult, ErrorBody};
use crate::sessions::{SessionOut, session_out};
use crate::state::{AppRef, AppState};

/// A change of a session's parameters or obstacles.
#[derive(Debug, Serialize, ToSchema)]
pub struct ChangeOut {
    pub id: i64,
    /// `parameters` or `obstacle`.
    pub kind: String,
    /// What changed: `{"changed": ["scenario", "safety", …], "fields":
    /// [{"field": "learning_rate_m_n", "from": 0.08, "to": 0.12}, …]}` for
    /// parameters (every field changed, old → new, by its path in the
    /// session's document), `{"added" | "moved" | "removed": obstacle id}`
    /// for an obstacle.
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
    }
    ChangeOut {
        id: e.id,
        kind: e.kind,
        what,
        at: e.at,
        undone,
    }
}

/// The most fields one change lists (a whole new path is one field).
const MAX_FIELDS: usize = 64;

/// Appends to `out` every field where `old` and `new` differ, by its path
/// under `at` (`robustness.force_deadband_n`), old → new: objects field by
/// field, anything else (numbers, arrays, text) whole.
pub fn diff(at: &str, old: &Value, new: &Value, out: &mut Vec<Value>) {
    if out.len() >= MAX_FIELDS || old == new {
        return;
    }
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                diff(
                    &path,
                    a.get(k).unwrap_or(&Value::Null),
                    b.get(k).unwrap_or(&Value::Null),
                    out,
                );
            }
        }
        _ => out.push(serde_json::json!({"field": at, "from": old, "to": new})),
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
    responses((status = 200, body = UndoOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody)))]
pub async fn undo(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: axum::http::HeaderMap,
) -> ApiResult<impl axum::response::IntoResponse> {
    state.storage.session(id).await?;
    crate::version::check_if_match(&state, id, &headers).await?;
    if state.session_busy(id) {
        return Err(ApiError::conflict(
            "a trial is running: undo between trials",
        ));
    }
    let event = state.storage.undo_last_change(id).await?;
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

#[cfg(test)]
mod tests {
    use super::diff;
    use serde_json::json;

    #[test]
    fn a_change_lists_every_field_old_to_new() {
        let old = json!({"learning_rate_m_n": 0.08, "robustness": {"force_deadband_n": 0.02, "q_filter_m": null}, "path": [1, 2]});
        let new = json!({"learning_rate_m_n": 0.12, "robustness": {"force_deadband_n": 0.02, "q_filter_m": 0.01}, "path": [1, 3]});
        let mut out = Vec::new();
        diff("", &old, &new, &mut out);
        assert_eq!(
            out,
            vec![
                json!({"field": "learning_rate_m_n", "from": 0.08, "to": 0.12}),
                json!({"field": "path", "from": [1, 2], "to": [1, 3]}),
                json!({"field": "robustness.q_filter_m", "from": null, "to": 0.01}),
            ]
        );
        let mut none = Vec::new();
        diff("", &old, &old, &mut none);
        assert!(none.is_empty());
    }
}
