//! `/sessions/{id}/obstacles`: the obstacles of a session's simulated
//! teacher, checked so that the teacher still finds a way.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::get;
use serde::Serialize;
use serde_json::Value;
use silc_sim::{Method, Obstacle, RunOptions};
use utoipa::ToSchema;

use crate::error::{ApiError, ApiResult, Body, ErrorBody};
use crate::json::merge;
use crate::model::scenario_of;
use crate::state::{AppRef, AppState};

/// An obstacle in the path's plane.
#[derive(Debug, Serialize, ToSchema)]
pub struct ObstacleOut {
    pub id: i64,
    /// `{"kind": "rectangle", "center_m", "size_m"}` or `{"kind": "circle", "center_m", "radius_m"}`.
    #[schema(value_type = Object)]
    pub shape: Value,
    /// `above` or `below`.
    pub pass: String,
}

pub fn obstacle_out(id: i64, o: &Obstacle) -> ObstacleOut {
    let v = serde_json::to_value(o).unwrap_or(Value::Null);
    ObstacleOut {
        id,
        shape: v["shape"].clone(),
        pass: v["pass"].as_str().unwrap_or_default().to_owned(),
    }
}

#[utoipa::path(get, path = "/api/v1/sessions/{id}/obstacles", params(("id" = i64, Path)),
    responses((status = 200, body = Vec<ObstacleOut>), (status = 404, body = ErrorBody)))]
pub async fn list_obstacles(
    State(state): AppRef,
    Path(id): Path<i64>,
) -> ApiResult<Json<Vec<ObstacleOut>>> {
    state.storage.session(id).await?;
    let rows = state.storage.obstacles(id).await?;
    Ok(Json(
        rows.iter()
            .filter_map(|r| {
                serde_json::from_value::<Obstacle>(r.obstacle.clone())
                    .ok()
                    .map(|o| obstacle_out(r.id, &o))
            })
            .collect(),
    ))
}

fn check_obstacle(value: Value) -> ApiResult<Obstacle> {
    let o: Obstacle = crate::error::parse_value(value)?;
    // Named as the body has it (`shape.radius_m`), not as a scenario's.
    o.shape
        .validate("shape")
        .map_err(|e| ApiError::invalid(e.field().unwrap_or("shape"), e.to_string()))?;
    Ok(o)
}

/// Whether the simulated teacher still finds a way with `obstacles` (a
/// session on a real robot has no simulated teacher to ask).
fn check_all_obstacles(session: &silc_storage::Session, obstacles: &[Obstacle]) -> ApiResult<()> {
    let Some(scenario) = scenario_of(session, obstacles)? else {
        return Ok(());
    };
    // Building the world plans the teacher's way around them.
    scenario
        .prepare(Method::Silc, RunOptions::default())
        .and_then(|p| p.world())
        .map_err(|e| ApiError::invalid("shape", format!("with this obstacle: {e}")))?;
    Ok(())
}

async fn session_obstacles(
    state: &AppState,
    id: i64,
    except: Option<i64>,
) -> ApiResult<Vec<Obstacle>> {
    Ok(state
        .storage
        .obstacles(id)
        .await?
        .iter()
        .filter(|r| Some(r.id) != except)
        .filter_map(|r| serde_json::from_value(r.obstacle.clone()).ok())
        .collect())
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/obstacles", params(("id" = i64, Path), ("If-Match" = Option<String>, Header, description = "the session version the edit was made against (`\"v{version}\"`, its ETag)")),
    request_body(content = Object, description = "{\"shape\": …, \"pass\": \"above\"|\"below\"}"),
    responses((status = 201, body = ObstacleOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody)))]
pub async fn create_obstacle(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: axum::http::HeaderMap,
    Body(v): Body<Value>,
) -> ApiResult<impl axum::response::IntoResponse> {
    let (s, _edit) =
        crate::version::editable(&state, id, &headers, "obstacles change between trials").await?;
    let o = check_obstacle(v)?;
    let mut all = session_obstacles(&state, id, None).await?;
    all.push(o);
    check_all_obstacles(&s, &all)?;
    let row = state
        .storage
        .insert_obstacle(
            id,
            &serde_json::to_value(o).map_err(|e| ApiError::internal(e.to_string()))?,
        )
        .await?;
    let v = state.storage.session_version(id).await?;
    Ok((
        StatusCode::CREATED,
        crate::version::etag_header(v),
        crate::json::location(format!("/api/v1/sessions/{id}/obstacles/{}", row.id)),
        Json(obstacle_out(row.id, &o)),
    ))
}

#[utoipa::path(patch, path = "/api/v1/sessions/{id}/obstacles/{oid}", params(("id" = i64, Path), ("oid" = i64, Path), ("If-Match" = Option<String>, Header, description = "the session version the edit was made against (`\"v{version}\"`, its ETag)")),
    request_body(content = Object, description = "the whole obstacle, or the fields to change"),
    responses((status = 200, body = ObstacleOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody)))]
pub async fn patch_obstacle(
    State(state): AppRef,
    Path((id, oid)): Path<(i64, i64)>,
    headers: axum::http::HeaderMap,
    Body(v): Body<Value>,
) -> ApiResult<impl axum::response::IntoResponse> {
    let (s, _edit) =
        crate::version::editable(&state, id, &headers, "obstacles change between trials").await?;
    let row = state
        .storage
        .obstacles(id)
        .await?
        .into_iter()
        .find(|r| r.id == oid)
        .ok_or_else(|| ApiError::not_found(format!("obstacle {oid} not found")))?;
    let mut current: Value = serde_json::from_value(row.obstacle.clone())
        .map_err(|e| ApiError::internal(e.to_string()))?;
    if !v.is_object() {
        return Err(ApiError::invalid("obstacle", "must be an object"));
    }
    merge(&mut current, &v);
    let o = check_obstacle(current)?;
    // A patch that moves nothing stores nothing (no new version, no
    // history entry for undo to take back).
    if serde_json::from_value::<Obstacle>(row.obstacle.clone()).ok() == Some(o) {
        let v = state.storage.session_version(id).await?;
        return Ok((crate::version::etag_header(v), Json(obstacle_out(oid, &o))));
    }
    let mut all = session_obstacles(&state, id, Some(oid)).await?;
    all.push(o);
    check_all_obstacles(&s, &all)?;
    state
        .storage
        .update_obstacle(
            id,
            oid,
            &serde_json::to_value(o).map_err(|e| ApiError::internal(e.to_string()))?,
        )
        .await?;
    let v = state.storage.session_version(id).await?;
    Ok((crate::version::etag_header(v), Json(obstacle_out(oid, &o))))
}

#[utoipa::path(delete, path = "/api/v1/sessions/{id}/obstacles/{oid}", params(("id" = i64, Path), ("oid" = i64, Path), ("If-Match" = Option<String>, Header, description = "the session version the edit was made against (`\"v{version}\"`, its ETag)")),
    responses((status = 204), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody)))]
pub async fn delete_obstacle(
    State(state): AppRef,
    Path((id, oid)): Path<(i64, i64)>,
    headers: axum::http::HeaderMap,
) -> ApiResult<impl axum::response::IntoResponse> {
    let (_, _edit) =
        crate::version::editable(&state, id, &headers, "obstacles change between trials").await?;
    state.storage.delete_obstacle(id, oid).await?;
    let v = state.storage.session_version(id).await?;
    Ok((StatusCode::NO_CONTENT, crate::version::etag_header(v)))
}

pub async fn load_obstacles(state: &AppState, session_id: i64) -> Result<Vec<Obstacle>, ApiError> {
    state
        .storage
        .obstacles(session_id)
        .await?
        .iter()
        .map(|o| {
            serde_json::from_value(o.obstacle.clone())
                .map_err(|e| ApiError::internal(format!("stored obstacle unreadable: {e}")))
        })
        .collect()
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new()
        .route(
            "/sessions/{id}/obstacles",
            get(list_obstacles).post(create_obstacle),
        )
        .route(
            "/sessions/{id}/obstacles/{oid}",
            axum::routing::patch(patch_obstacle).delete(delete_obstacle),
        )
}
