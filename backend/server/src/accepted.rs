//! Learned profiles and accepted paths: `/sessions/{id}/profiles/{n}`,
//! `/sessions/{id}/accept`, `/sessions/{id}/accepted-paths`,
//! `/accepted-paths/{pid}`.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::routing::{get, post};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

use crate::error::{ApiError, ApiResult, ErrorBody};
use crate::json::optional_body;
use crate::state::{AppRef, AppState};

/// A learned profile: per normal axis, the offsets on the spatial grid.
#[derive(Debug, Serialize, ToSchema)]
pub struct ProfileOut {
    /// The trial it was learned in (`null`: the initial path).
    pub trial: Option<i64>,
    #[schema(value_type = Object)]
    pub path: Value,
    /// Per axis: `{"grid": {"length", "cell"}, "values": [...]}`.
    #[schema(value_type = Vec<Object>)]
    pub profiles: Value,
}

#[utoipa::path(get, path = "/api/v1/sessions/{id}/profiles/{n}", params(("id" = i64, Path), ("n" = i64, Path)),
    responses((status = 200, body = ProfileOut), (status = 404, body = ErrorBody)))]
pub async fn get_profile(
    State(state): AppRef,
    Path((id, n)): Path<(i64, i64)>,
) -> ApiResult<Json<ProfileOut>> {
    let s = state.storage.session(id).await?;
    let p = state.storage.profile(id, n).await?;
    Ok(Json(ProfileOut {
        trial: Some(n),
        path: serde_json::to_value(&s.config.path)
            .map_err(|e| ApiError::internal(e.to_string()))?,
        profiles: serde_json::to_value(&p).map_err(|e| ApiError::internal(e.to_string()))?,
    }))
}

/// An accepted path: frozen, versioned.
#[derive(Debug, Serialize, ToSchema)]
pub struct AcceptedOut {
    pub id: i64,
    pub session_id: i64,
    pub version: i64,
    pub trial_number: Option<i64>,
    /// `{"path": nominal path, "profiles": per-axis offsets}`.
    #[schema(value_type = Object)]
    pub path: Value,
    pub created_at: String,
    pub name: Option<String>,
    pub comment: Option<String>,
}

/// Accepting: an optional name and comment.
#[derive(Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AcceptIn {
    /// At most 200 characters.
    #[schema(max_length = 200)]
    pub name: Option<String>,
    /// At most 2000 characters.
    #[schema(max_length = 2000)]
    pub comment: Option<String>,
}

fn accepted_out(a: silc_storage::AcceptedPath) -> AcceptedOut {
    AcceptedOut {
        id: a.id,
        session_id: a.session_id,
        version: a.version,
        trial_number: a.trial_number,
        path: a.path,
        created_at: a.created_at,
        name: a.name,
        comment: a.comment,
    }
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/accept", params(("id" = i64, Path), ("If-Match" = Option<String>, Header, description = "the session version the path was accepted from (`\"v{version}\"`, its ETag)")), request_body(content = Option<AcceptIn>),
    responses((status = 201, body = AcceptedOut), (status = 200, description = "the same path accepted again with the same name and comment (a retry): the version it made", body = AcceptedOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn accept(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<(
    StatusCode,
    [(axum::http::HeaderName, String); 1],
    Json<AcceptedOut>,
)> {
    let input: AcceptIn = optional_body(&headers, body)?;
    let name = input
        .name
        .as_deref()
        .map(str::trim)
        .filter(|n| !n.is_empty());
    if name.is_some_and(|n| n.chars().count() > 200) {
        return Err(ApiError::invalid("name", "at most 200 characters"));
    }
    // A name is one line of text, as a session's; a comment may have lines.
    if name.is_some_and(|n| n.chars().any(char::is_control)) {
        return Err(ApiError::invalid("name", "no control characters"));
    }
    if input.comment.as_ref().is_some_and(|c| {
        c.chars()
            .any(|ch| ch.is_control() && !matches!(ch, '\n' | '\r' | '\t'))
    }) {
        return Err(ApiError::invalid(
            "comment",
            "no control characters but line breaks and tabs",
        ));
    }
    if input
        .comment
        .as_ref()
        .is_some_and(|c| c.chars().count() > 2000)
    {
        return Err(ApiError::invalid("comment", "at most 2000 characters"));
    }
    let _edit = state.edits.of(id).await;
    let s = state.storage.session(id).await?;
    crate::version::refuse_archived(&s, "to accept its path")?;
    // Accepted from a view of the session: the path it showed.
    crate::version::check_if_match(&state, id, &headers).await?;
    if state.session_busy(id) {
        return Err(ApiError::conflict(
            "trial_running",
            "a trial is running: accept between trials",
        ));
    }
    let (trial, profiles) = state.storage.current_profile(id).await?.ok_or_else(|| {
        ApiError::conflict(
            "nothing_learned",
            "nothing learned since the last reset: run a trial first",
        )
    })?;
    let path = serde_json::json!({
        "path": s.config.path,
        "profiles": profiles,
    });
    // A retry (its answer lost on the way) is the version it made, not a
    // second one of the same path; the same path under other words is a
    // new version, as a person who names it again means.
    if let Some(last) = state.storage.accepted_paths(id).await?.pop().filter(|a| {
        a.trial_number == Some(trial)
            && a.path == path
            && a.name.as_deref() == name
            && a.comment.as_deref() == input.comment.as_deref()
    }) {
        let at = crate::json::location(format!("/api/v1/accepted-paths/{}", last.id));
        return Ok((StatusCode::OK, at, Json(accepted_out(last))));
    }
    let a = state
        .storage
        .accept(id, Some(trial), &path, name, input.comment.as_deref())
        .await?;
    let at = crate::json::location(format!("/api/v1/accepted-paths/{}", a.id));
    Ok((StatusCode::CREATED, at, Json(accepted_out(a))))
}

#[utoipa::path(get, path = "/api/v1/sessions/{id}/accepted-paths", params(("id" = i64, Path)),
    responses((status = 200, body = Vec<AcceptedOut>), (status = 404, body = ErrorBody)))]
pub async fn list_accepted(
    State(state): AppRef,
    Path(id): Path<i64>,
) -> ApiResult<Json<Vec<AcceptedOut>>> {
    state.storage.session(id).await?;
    Ok(Json(
        state
            .storage
            .accepted_paths(id)
            .await?
            .into_iter()
            .map(accepted_out)
            .collect(),
    ))
}

#[utoipa::path(get, path = "/api/v1/accepted-paths/{pid}", params(("pid" = i64, Path)),
    responses((status = 200, body = AcceptedOut), (status = 404, body = ErrorBody)))]
pub async fn get_accepted(
    State(state): AppRef,
    Path(pid): Path<i64>,
) -> ApiResult<Json<AcceptedOut>> {
    Ok(Json(accepted_out(state.storage.accepted_path(pid).await?)))
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new()
        .route("/sessions/{id}/profiles/{n}", get(get_profile))
        .route("/sessions/{id}/accept", post(accept))
        .route("/sessions/{id}/accepted-paths", get(list_accepted))
        .route("/accepted-paths/{pid}", get(get_accepted))
}
