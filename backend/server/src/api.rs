//! The REST API under `/api/v1`.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use axum::Json;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use silc_robot::SafetyConfig;
use silc_sim::{EnvironmentSpec, Method, Obstacle, RunOptions, ScenarioConfig};
use utoipa::ToSchema;

use crate::app::{AppState, RobotSpec, TrialKind, scenario_with_obstacles, start_trial};
use crate::error::{ApiError, Body, ErrorBody};

type ApiResult<T> = Result<T, ApiError>;
type AppRef = State<Arc<AppState>>;

/// A robot.
#[derive(Debug, Serialize, ToSchema)]
pub struct RobotOut {
    pub id: i64,
    pub name: String,
    /// `sim`, `arm` or `bridge`.
    pub kind: String,
    /// Where a bridge robot's driver connects.
    pub address: Option<String>,
    /// A bridge robot's driver is connected (always true for simulated ones).
    pub connected: bool,
    /// A trial runs on it now.
    pub busy: bool,
    pub created_at: String,
}

/// Registers a robot.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotIn {
    pub name: String,
    /// `sim`, `arm` or `bridge`.
    pub kind: String,
    /// For a bridge: the address to listen at for the driver.
    pub address: Option<String>,
}

fn robot_out(state: &AppState, r: silc_storage::Robot) -> RobotOut {
    let robots = state.robots.lock().expect("robots lock");
    let slot = robots.get(&r.id);
    let connected = match slot.and_then(|s| s.bridge.as_ref()) {
        Some(cell) => cell.lock().expect("bridge lock").is_some(),
        None => slot.is_some(),
    };
    let busy = state
        .running
        .lock()
        .expect("running lock")
        .contains_key(&r.id);
    RobotOut {
        id: r.id,
        name: r.name,
        kind: r.kind,
        address: slot.and_then(|s| s.bridge_addr.clone()).or(r.address),
        connected: connected || busy,
        busy,
        created_at: r.created_at,
    }
}

#[utoipa::path(get, path = "/api/v1/robots", responses((status = 200, body = Vec<RobotOut>)))]
pub async fn list_robots(State(state): AppRef) -> ApiResult<Json<Vec<RobotOut>>> {
    let rows = state.storage.robots().await?;
    Ok(Json(
        rows.into_iter().map(|r| robot_out(&state, r)).collect(),
    ))
}

#[utoipa::path(post, path = "/api/v1/robots", request_body = RobotIn,
    responses((status = 201, body = RobotOut), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_robot(
    State(state): AppRef,
    Body(input): Body<RobotIn>,
) -> ApiResult<(StatusCode, Json<RobotOut>)> {
    let name = input.name.trim();
    if name.is_empty() || name.len() > 64 {
        return Err(ApiError::invalid("name", "1 to 64 characters"));
    }
    let spec = match (input.kind.as_str(), input.address) {
        ("sim", None) => RobotSpec::Sim,
        ("arm", None) => RobotSpec::Arm,
        ("bridge", Some(a)) => RobotSpec::Bridge(a),
        ("bridge", None) => {
            return Err(ApiError::invalid(
                "address",
                "a bridge robot needs the address to listen at",
            ));
        }
        ("sim" | "arm", Some(_)) => {
            return Err(ApiError::invalid(
                "address",
                "only a bridge robot has an address",
            ));
        }
        (other, _) => {
            return Err(ApiError::invalid(
                "kind",
                format!("{other:?} is none of sim, arm, bridge"),
            ));
        }
    };
    if state.storage.robot_by_name(name).await?.is_some() {
        return Err(ApiError::conflict(format!("a robot named {name:?} exists")));
    }
    let row = state.register_robot(name, &spec).await?;
    Ok((StatusCode::CREATED, Json(robot_out(&state, row))))
}

/// A teaching session.
#[derive(Debug, Serialize, ToSchema)]
pub struct SessionOut {
    pub id: i64,
    pub name: String,
    pub robot_id: i64,
    /// `active` or `archived`.
    pub status: String,
    /// The scenario (as `silc simulate --print-config`), obstacles included.
    #[schema(value_type = Object)]
    pub scenario: Value,
    #[schema(value_type = Object)]
    pub safety: Value,
    /// Below this mean |force error| (N) a trial suggests accepting.
    pub accept_threshold_n: f64,
    /// Resets so far: trials of earlier epochs are history.
    pub epoch: i64,
    pub obstacles: Vec<ObstacleOut>,
    pub trials: usize,
    pub trial_running: bool,
    pub created_at: String,
    pub updated_at: String,
}

/// Creates a session: from a preset (a built-in scenario of `silc
/// simulate`) with optional overrides, or from a whole scenario.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SessionIn {
    pub name: String,
    pub robot_id: i64,
    /// A built-in scenario: `teach-one-obstacle`, `surface-fd0`, …
    pub preset: Option<String>,
    /// Fields of the scenario to change (merged into the preset's).
    #[schema(value_type = Option<Object>)]
    pub overrides: Option<Value>,
    /// A whole scenario instead of a preset.
    #[schema(value_type = Option<Object>)]
    pub scenario: Option<Value>,
    /// A canonical JSON export (`GET /accepted-paths/{pid}/export?format=json`):
    /// its session's scenario, with the exported path as the initial path.
    #[schema(value_type = Option<Object>)]
    pub from_export: Option<Value>,
    /// Safety limits (default: for the robot's kind).
    #[schema(value_type = Option<Object>)]
    pub safety: Option<Value>,
    /// Default 0.05 N.
    pub accept_threshold_n: Option<f64>,
}

/// Changes a session.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SessionPatch {
    pub name: Option<String>,
    /// `active` or `archived`.
    pub status: Option<String>,
    /// Fields of the scenario to change.
    #[schema(value_type = Option<Object>)]
    pub overrides: Option<Value>,
    #[schema(value_type = Option<Object>)]
    pub safety: Option<Value>,
    pub accept_threshold_n: Option<f64>,
}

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

/// Merges `over` into `base`: objects field by field, anything else
/// replaced; an object whose `kind` changes (a speed profile, a shape, a
/// function) is replaced whole.
fn merge(base: &mut Value, over: &Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o))
            if o.get("kind").is_none_or(|k| b.get("kind") == Some(k)) =>
        {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) if slot.is_object() && v.is_object() => merge(slot, v),
                    _ => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

/// Reads and checks a scenario; returns it without its obstacles, and the
/// obstacles.
fn check_scenario(value: Value, field: &str) -> ApiResult<(ScenarioConfig, Vec<Obstacle>)> {
    let bytes = value.to_string();
    let mut scenario: ScenarioConfig = crate::error::parse(bytes.as_bytes()).map_err(|mut e| {
        e.field = Some(match e.field {
            Some(f) => format!("{field}.{f}"),
            None => field.to_owned(),
        });
        e
    })?;
    // Everything the learner and the world would refuse, refused now.
    scenario
        .prepare(Method::Silc, RunOptions::default())?
        .world()?;
    let obstacles = match &mut scenario.environment {
        EnvironmentSpec::Teacher(t) => std::mem::take(&mut t.obstacles),
        EnvironmentSpec::Surface { .. } => Vec::new(),
    };
    Ok((scenario, obstacles))
}

/// The scenario of a canonical export with its learned path as the
/// initial path: the nominal path and one table per axis, node for node.
fn scenario_from_export(export: Value) -> ApiResult<Value> {
    let c: silc_export::Canonical =
        crate::error::parse(export.to_string().as_bytes()).map_err(|mut e| {
            e.field = Some(
                e.field
                    .map_or_else(|| "from_export".into(), |f| format!("from_export.{f}")),
            );
            e
        })?;
    if c.format != "silc-path" || c.format_version != silc_export::FORMAT_VERSION {
        return Err(ApiError::invalid(
            "from_export.format_version",
            format!(
                "this server reads silc-path version {}",
                silc_export::FORMAT_VERSION
            ),
        ));
    }
    let mut scenario = c.about.scenario;
    if !scenario.is_object() {
        return Err(ApiError::invalid(
            "from_export.about.scenario",
            "must be a scenario",
        ));
    }
    scenario["path"] =
        serde_json::to_value(&c.nominal_path).map_err(|e| ApiError::internal(e.to_string()))?;
    let functions: Vec<silc_learner::SpatialFunction> = c
        .offsets
        .iter()
        .map(silc_learner::Profile::to_function)
        .collect();
    scenario["initial_path_m"] =
        serde_json::to_value(&functions).map_err(|e| ApiError::internal(e.to_string()))?;
    if let Some(cell) = c.offsets.first().map(|p| p.grid().cell) {
        scenario["grid_cell_m"] = cell.into();
    }
    Ok(scenario)
}

fn check_safety(value: Option<Value>, kind: &str) -> ApiResult<SafetyConfig> {
    let safety = match value {
        Some(v) => {
            let s: SafetyConfig =
                crate::error::parse(v.to_string().as_bytes()).map_err(|mut e| {
                    e.field = Some(
                        e.field
                            .map_or_else(|| "safety".into(), |f| format!("safety.{f}")),
                    );
                    e
                })?;
            s
        }
        None if kind == "sim" => SafetyConfig::simulation(),
        None => SafetyConfig::collaborative(),
    };
    safety.validate()?;
    Ok(safety)
}

fn check_threshold(t: Option<f64>) -> ApiResult<f64> {
    let t = t.unwrap_or(0.05);
    if !(t.is_finite() && t > 0.0) {
        return Err(ApiError::invalid(
            "accept_threshold_n",
            "must be finite and > 0",
        ));
    }
    Ok(t)
}

async fn session_out(state: &AppState, s: silc_storage::Session) -> ApiResult<SessionOut> {
    let obstacles = state.storage.obstacles(s.id).await?;
    let parsed: Vec<Obstacle> = obstacles
        .iter()
        .filter_map(|o| serde_json::from_str(&o.obstacle).ok())
        .collect();
    let scenario = scenario_with_obstacles(&s.config, &parsed)?;
    let trials = state.storage.trials(s.id).await?.len();
    let running = state
        .running
        .lock()
        .expect("running lock")
        .values()
        .any(|r| r.session_id == s.id);
    Ok(SessionOut {
        id: s.id,
        name: s.name,
        robot_id: s.robot_id,
        status: s.status,
        scenario: serde_json::to_value(&scenario).map_err(|e| ApiError::internal(e.to_string()))?,
        safety: serde_json::from_str(&s.safety).unwrap_or(Value::Null),
        accept_threshold_n: s.accept_threshold_n,
        epoch: s.epoch,
        obstacles: obstacles
            .into_iter()
            .zip(parsed)
            .map(|(row, o)| obstacle_out(row.id, &o))
            .collect(),
        trials,
        trial_running: running,
        created_at: s.created_at,
        updated_at: s.updated_at,
    })
}

fn obstacle_out(id: i64, o: &Obstacle) -> ObstacleOut {
    let v = serde_json::to_value(o).unwrap_or(Value::Null);
    ObstacleOut {
        id,
        shape: v["shape"].clone(),
        pass: v["pass"].as_str().unwrap_or_default().to_owned(),
    }
}

#[utoipa::path(get, path = "/api/v1/sessions", responses((status = 200, body = Vec<SessionOut>)))]
pub async fn list_sessions(State(state): AppRef) -> ApiResult<Json<Vec<SessionOut>>> {
    let mut out = Vec::new();
    for s in state.storage.sessions().await? {
        out.push(session_out(&state, s).await?);
    }
    Ok(Json(out))
}

#[utoipa::path(post, path = "/api/v1/sessions", request_body = SessionIn,
    responses((status = 201, body = SessionOut), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
              (status = 415, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_session(
    State(state): AppRef,
    Body(input): Body<SessionIn>,
) -> ApiResult<(StatusCode, Json<SessionOut>)> {
    let name = input.name.trim();
    if name.is_empty() || name.len() > 200 {
        return Err(ApiError::invalid("name", "1 to 200 characters"));
    }
    let robot = state.storage.robot(input.robot_id).await.map_err(|_| {
        let mut e = ApiError::invalid("robot_id", format!("no robot {}", input.robot_id));
        e.status = StatusCode::UNPROCESSABLE_ENTITY;
        e
    })?;
    let imported = match input.from_export {
        Some(export) => Some(scenario_from_export(export)?),
        None => None,
    };
    let mut scenario = match (&input.preset, input.scenario.or(imported)) {
        (Some(p), None) => {
            let s =
                silc_sim::built_in(p).map_err(|e| ApiError::invalid("preset", e.to_string()))?;
            serde_json::to_value(&s).map_err(|e| ApiError::internal(e.to_string()))?
        }
        (None, Some(s)) => s,
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid(
                "scenario",
                "give a preset or a scenario, not both",
            ));
        }
        (None, None) => {
            return Err(ApiError::invalid(
                "preset",
                "give a preset (a built-in scenario) or a whole scenario",
            ));
        }
    };
    if let Some(o) = &input.overrides {
        if !o.is_object() {
            return Err(ApiError::invalid(
                "overrides",
                "must be an object of scenario fields",
            ));
        }
        merge(&mut scenario, o);
    }
    let (scenario, obstacles) = check_scenario(scenario, "scenario")?;
    let safety = check_safety(input.safety, &robot.kind)?;
    let threshold = check_threshold(input.accept_threshold_n)?;
    let config = serde_json::to_string(&scenario).map_err(|e| ApiError::internal(e.to_string()))?;
    let safety = serde_json::to_string(&safety).map_err(|e| ApiError::internal(e.to_string()))?;
    let obstacles: Vec<String> = obstacles
        .iter()
        .map(|o| serde_json::to_string(o).unwrap_or_default())
        .collect();
    let s = state
        .storage
        .insert_session(
            &silc_storage::NewSession {
                name,
                robot_id: robot.id,
                config: &config,
                safety: &safety,
                accept_threshold_n: threshold,
            },
            &obstacles,
        )
        .await?;
    Ok((StatusCode::CREATED, Json(session_out(&state, s).await?)))
}

#[utoipa::path(get, path = "/api/v1/sessions/{id}", params(("id" = i64, Path)),
    responses((status = 200, body = SessionOut), (status = 404, body = ErrorBody)))]
pub async fn get_session(State(state): AppRef, Path(id): Path<i64>) -> ApiResult<Json<SessionOut>> {
    let s = state.storage.session(id).await?;
    Ok(Json(session_out(&state, s).await?))
}

fn session_busy(state: &AppState, id: i64) -> bool {
    state
        .running
        .lock()
        .expect("running lock")
        .values()
        .any(|r| r.session_id == id)
}

#[utoipa::path(patch, path = "/api/v1/sessions/{id}", params(("id" = i64, Path)), request_body = SessionPatch,
    responses((status = 200, body = SessionOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn patch_session(
    State(state): AppRef,
    Path(id): Path<i64>,
    Body(p): Body<SessionPatch>,
) -> ApiResult<Json<SessionOut>> {
    let mut s = state.storage.session(id).await?;
    if session_busy(&state, id)
        && (p.overrides.is_some() || p.safety.is_some() || p.status.is_some())
    {
        return Err(ApiError::conflict("a trial is running: stop it first"));
    }
    let mut changed = Vec::new();
    if let Some(name) = &p.name {
        let name = name.trim();
        if name.is_empty() || name.len() > 200 {
            return Err(ApiError::invalid("name", "1 to 200 characters"));
        }
        s.name = name.to_owned();
        changed.push("name");
    }
    if let Some(status) = &p.status {
        if status != "active" && status != "archived" {
            return Err(ApiError::invalid("status", "active or archived"));
        }
        s.status.clone_from(status);
        changed.push("status");
    }
    if let Some(o) = &p.overrides {
        if !o.is_object() {
            return Err(ApiError::invalid(
                "overrides",
                "must be an object of scenario fields",
            ));
        }
        let mut scenario: Value =
            serde_json::from_str(&s.config).map_err(|e| ApiError::internal(e.to_string()))?;
        merge(&mut scenario, o);
        let (checked, obstacles) = check_scenario(scenario, "overrides")?;
        if !obstacles.is_empty() {
            return Err(ApiError::invalid(
                "overrides.environment.obstacles",
                "change obstacles through /obstacles",
            ));
        }
        s.config =
            serde_json::to_string(&checked).map_err(|e| ApiError::internal(e.to_string()))?;
        changed.push("scenario");
    }
    if p.safety.is_some() {
        let robot = state.storage.robot(s.robot_id).await?;
        let safety = check_safety(p.safety, &robot.kind)?;
        s.safety = serde_json::to_string(&safety).map_err(|e| ApiError::internal(e.to_string()))?;
        changed.push("safety");
    }
    if p.accept_threshold_n.is_some() {
        s.accept_threshold_n = check_threshold(p.accept_threshold_n)?;
        changed.push("accept_threshold_n");
    }
    let detail = serde_json::json!({ "changed": changed }).to_string();
    let s = state.storage.update_session(&s, &detail).await?;
    Ok(Json(session_out(&state, s).await?))
}

#[utoipa::path(delete, path = "/api/v1/sessions/{id}", params(("id" = i64, Path)),
    responses((status = 204), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn delete_session(State(state): AppRef, Path(id): Path<i64>) -> ApiResult<StatusCode> {
    if session_busy(&state, id) {
        return Err(ApiError::conflict("a trial is running: stop it first"));
    }
    state.storage.delete_session(id).await?;
    Ok(StatusCode::NO_CONTENT)
}

// --- obstacles ---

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
                serde_json::from_str::<Obstacle>(&r.obstacle)
                    .ok()
                    .map(|o| obstacle_out(r.id, &o))
            })
            .collect(),
    ))
}

fn check_obstacle(value: Value) -> ApiResult<Obstacle> {
    let o: Obstacle = crate::error::parse(value.to_string().as_bytes())?;
    o.shape.validate("shape")?;
    Ok(o)
}

/// Whether the simulated teacher still finds a way with `obstacles`.
fn check_all_obstacles(session: &silc_storage::Session, obstacles: &[Obstacle]) -> ApiResult<()> {
    let scenario = scenario_with_obstacles(&session.config, obstacles)?;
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
        .filter_map(|r| serde_json::from_str(&r.obstacle).ok())
        .collect())
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/obstacles", params(("id" = i64, Path)),
    request_body(content = Object, description = "{\"shape\": …, \"pass\": \"above\"|\"below\"}"),
    responses((status = 201, body = ObstacleOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_obstacle(
    State(state): AppRef,
    Path(id): Path<i64>,
    Body(v): Body<Value>,
) -> ApiResult<(StatusCode, Json<ObstacleOut>)> {
    let s = state.storage.session(id).await?;
    if session_busy(&state, id) {
        return Err(ApiError::conflict(
            "a trial is running: obstacles change between trials",
        ));
    }
    let o = check_obstacle(v)?;
    let mut all = session_obstacles(&state, id, None).await?;
    all.push(o);
    check_all_obstacles(&s, &all)?;
    let row = state
        .storage
        .insert_obstacle(
            id,
            &serde_json::to_string(&o).map_err(|e| ApiError::internal(e.to_string()))?,
        )
        .await?;
    Ok((StatusCode::CREATED, Json(obstacle_out(row.id, &o))))
}

#[utoipa::path(patch, path = "/api/v1/sessions/{id}/obstacles/{oid}", params(("id" = i64, Path), ("oid" = i64, Path)),
    request_body(content = Object, description = "the whole obstacle, or the fields to change"),
    responses((status = 200, body = ObstacleOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn patch_obstacle(
    State(state): AppRef,
    Path((id, oid)): Path<(i64, i64)>,
    Body(v): Body<Value>,
) -> ApiResult<Json<ObstacleOut>> {
    let s = state.storage.session(id).await?;
    if session_busy(&state, id) {
        return Err(ApiError::conflict(
            "a trial is running: obstacles change between trials",
        ));
    }
    let row = state
        .storage
        .obstacles(id)
        .await?
        .into_iter()
        .find(|r| r.id == oid)
        .ok_or_else(|| ApiError::not_found(format!("obstacle {oid} not found")))?;
    let mut current: Value =
        serde_json::from_str(&row.obstacle).map_err(|e| ApiError::internal(e.to_string()))?;
    if !v.is_object() {
        return Err(ApiError::invalid("obstacle", "must be an object"));
    }
    merge(&mut current, &v);
    let o = check_obstacle(current)?;
    let mut all = session_obstacles(&state, id, Some(oid)).await?;
    all.push(o);
    check_all_obstacles(&s, &all)?;
    state
        .storage
        .update_obstacle(
            id,
            oid,
            &serde_json::to_string(&o).map_err(|e| ApiError::internal(e.to_string()))?,
        )
        .await?;
    Ok(Json(obstacle_out(oid, &o)))
}

#[utoipa::path(delete, path = "/api/v1/sessions/{id}/obstacles/{oid}", params(("id" = i64, Path), ("oid" = i64, Path)),
    responses((status = 204), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn delete_obstacle(
    State(state): AppRef,
    Path((id, oid)): Path<(i64, i64)>,
) -> ApiResult<StatusCode> {
    state.storage.session(id).await?;
    if session_busy(&state, id) {
        return Err(ApiError::conflict(
            "a trial is running: obstacles change between trials",
        ));
    }
    state.storage.delete_obstacle(id, oid).await?;
    Ok(StatusCode::NO_CONTENT)
}

// --- trials ---

/// A body that may be empty (the defaults) or JSON, read strictly.
fn optional_body<T: serde::de::DeserializeOwned + Default>(
    headers: &HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<T> {
    let body = body.map_err(crate::error::body_rejection)?;
    if body.is_empty() {
        return Ok(T::default());
    }
    let json = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    if !json {
        return Err(ApiError::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported_media_type",
            "send the body as Content-Type: application/json",
        ));
    }
    crate::error::parse(&body)
}

/// A trial, with the figures named as in `silc simulate --json`.
#[derive(Debug, Serialize, ToSchema)]
pub struct TrialOut {
    pub number: i64,
    /// `learning` or `demonstration`.
    pub kind: String,
    /// `running`, `completed`, `aborted` or `interrupted`.
    pub status: String,
    pub abort_reason: Option<String>,
    /// The reset epoch it belongs to; earlier than the session's: history.
    pub epoch: i64,
    pub started_at: String,
    pub ended_at: Option<String>,
    pub samples: i64,
    pub speed_m_s: Option<f64>,
    pub mean_abs_force_error_n: Option<f64>,
    pub rms_force_error_n: Option<f64>,
    pub max_abs_force_error_n: Option<f64>,
    pub rms_path_error_m: Option<f64>,
    /// Ticks that missed their deadline (simulated robots, paced by the server).
    pub deadline_misses: Option<i64>,
    /// Sample batches the live stream could not take (it never slows the loop).
    pub live_dropped: Option<i64>,
    /// The mean |force error| fell below the session's threshold: accepting
    /// the learned path is suggested.
    pub suggest_accept: bool,
}

pub fn trial_out(t: silc_storage::Trial, threshold: f64) -> TrialOut {
    let suggest = t.status == "completed"
        && t.kind == "learning"
        && t.mean_abs_force_error_n.is_some_and(|f| f < threshold);
    TrialOut {
        number: t.number,
        kind: t.kind,
        status: t.status,
        abort_reason: t.abort_reason,
        epoch: t.epoch,
        started_at: t.started_at,
        ended_at: t.ended_at,
        samples: t.samples,
        speed_m_s: t.speed_m_s,
        mean_abs_force_error_n: t.mean_abs_force_error_n,
        rms_force_error_n: t.rms_force_error_n,
        max_abs_force_error_n: t.max_abs_force_error_n,
        rms_path_error_m: t.rms_path_error_m,
        deadline_misses: t.deadline_misses,
        live_dropped: t.live_dropped,
        suggest_accept: suggest,
    }
}

/// Starts a trial; the body is optional.
#[derive(Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TrialIn {
    /// `learning` (default) or `demonstration` (the robot follows the
    /// teacher passively; nothing is learned).
    pub kind: Option<String>,
    /// For a demonstration: make the traced path the session's initial path
    /// (a reset follows). Default false.
    pub use_as_initial_path: Option<bool>,
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/trials", params(("id" = i64, Path)), request_body(content = Option<TrialIn>),
    responses((status = 202, body = TrialOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_trial(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<(StatusCode, Json<TrialOut>)> {
    let input: TrialIn = optional_body(&headers, body)?;
    let kind = match (input.kind.as_deref(), input.use_as_initial_path) {
        (None | Some("learning"), None | Some(false)) => TrialKind::Learning,
        (None | Some("learning"), Some(true)) => {
            return Err(ApiError::invalid(
                "use_as_initial_path",
                "only a demonstration traces a path",
            ));
        }
        (Some("demonstration"), keep) => TrialKind::Demonstration {
            keep: keep.unwrap_or(false),
        },
        (Some(other), _) => {
            return Err(ApiError::invalid(
                "kind",
                format!("{other:?} is neither learning nor demonstration"),
            ));
        }
    };
    let s = state.storage.session(id).await?;
    let t = start_trial(&state, id, kind).await?;
    Ok((
        StatusCode::ACCEPTED,
        Json(trial_out(t, s.accept_threshold_n)),
    ))
}

#[utoipa::path(get, path = "/api/v1/sessions/{id}/trials", params(("id" = i64, Path)),
    responses((status = 200, body = Vec<TrialOut>), (status = 404, body = ErrorBody)))]
pub async fn list_trials(
    State(state): AppRef,
    Path(id): Path<i64>,
) -> ApiResult<Json<Vec<TrialOut>>> {
    let s = state.storage.session(id).await?;
    let trials = state.storage.trials(id).await?;
    Ok(Json(
        trials
            .into_iter()
            .map(|t| trial_out(t, s.accept_threshold_n))
            .collect(),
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

/// The columns of a trial's samples, as named in JSON and CSV.
const SAMPLE_COLUMNS: [&str; silc_robot::TrialSample::FIELDS] = [
    "t_s",
    "s_m",
    "speed_m_s",
    "x_m",
    "x2_m",
    "v_m_s",
    "v2_m_s",
    "f_n",
    "f2_n",
    "reference_m",
    "reference2_m",
];

/// Every sample of a trial, by columns: `{"count": n, "t_s": […], "s_m":
/// […], …}` (JSON, the default), or CSV with a header row (`Accept:
/// text/csv`). Columns: time, progress, speed, offset, its rate, force and
/// reference per normal axis (the second axis is 0 on a 2-D path).
#[utoipa::path(get, path = "/api/v1/sessions/{id}/trials/{n}/samples", params(("id" = i64, Path), ("n" = i64, Path)),
    responses((status = 200, description = "JSON columns, or CSV with a header row"), (status = 404, body = ErrorBody)))]
pub async fn trial_samples(
    State(state): AppRef,
    Path((id, n)): Path<(i64, i64)>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    state.storage.session(id).await?;
    let t = state.storage.trial(id, n).await?;
    let samples = state.storage.samples(t.id).await?;
    let csv = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|a| a.contains("text/csv"));
    // Formatting 6 million numbers: off the async workers.
    let body = tokio::task::spawn_blocking(move || {
        if csv {
            samples_csv(&samples)
        } else {
            samples_json(&samples)
        }
    })
    .await
    .map_err(|e| ApiError::internal(e.to_string()))?;
    let kind = if csv {
        "text/csv; charset=utf-8"
    } else {
        "application/json"
    };
    Ok(([(header::CONTENT_TYPE, kind)], body).into_response())
}

fn samples_csv(samples: &[silc_robot::TrialSample]) -> Vec<u8> {
    let mut out = Vec::with_capacity(samples.len() * 120 + 128);
    out.extend_from_slice(SAMPLE_COLUMNS.join(",").as_bytes());
    out.push(b'\n');
    let mut buf = ryu::Buffer::new();
    for s in samples {
        for (k, v) in s.to_array().iter().enumerate() {
            if k > 0 {
                out.push(b',');
            }
            out.extend_from_slice(buf.format(*v).as_bytes());
        }
        out.push(b'\n');
    }
    out
}

/// One column as `,"name":[…]`.
fn json_column(samples: &[silc_robot::TrialSample], k: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(samples.len() * 20 + 32);
    out.extend_from_slice(format!(",\"{}\":[", SAMPLE_COLUMNS[k]).as_bytes());
    let mut buf = ryu::Buffer::new();
    for (i, s) in samples.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        // Stored samples are finite (the runner refuses others).
        out.extend_from_slice(buf.format(s.to_array()[k]).as_bytes());
    }
    out.push(b']');
    out
}

fn samples_json(samples: &[silc_robot::TrialSample]) -> Vec<u8> {
    // The columns formatted on every core.
    let threads = std::thread::available_parallelism()
        .map_or(1, std::num::NonZero::get)
        .clamp(1, 4);
    let mut columns: Vec<Vec<u8>> = vec![Vec::new(); SAMPLE_COLUMNS.len()];
    std::thread::scope(|scope| {
        let chunk = SAMPLE_COLUMNS.len().div_ceil(threads);
        for (t, slots) in columns.chunks_mut(chunk).enumerate() {
            scope.spawn(move || {
                for (j, slot) in slots.iter_mut().enumerate() {
                    *slot = json_column(samples, t * chunk + j);
                }
            });
        }
    });
    let total: usize = columns.iter().map(Vec::len).sum();
    let mut out = Vec::with_capacity(total + 32);
    out.extend_from_slice(format!("{{\"count\":{}", samples.len()).as_bytes());
    for c in &columns {
        out.extend_from_slice(c);
    }
    out.push(b'}');
    out
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/trials/{n}/stop", params(("id" = i64, Path), ("n" = i64, Path)),
    responses((status = 202, body = TrialOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn stop_trial(
    State(state): AppRef,
    Path((id, n)): Path<(i64, i64)>,
) -> ApiResult<(StatusCode, Json<TrialOut>)> {
    let s = state.storage.session(id).await?;
    let t = state.storage.trial(id, n).await?;
    let stopped = {
        let running = state.running.lock().expect("running lock");
        running
            .values()
            .find(|r| r.session_id == id && r.trial == n)
            .map(|r| r.stop.store(true, Ordering::SeqCst))
            .is_some()
    };
    if !stopped {
        return Err(ApiError::conflict(format!(
            "trial {n} is not running (it is {})",
            t.status
        )));
    }
    Ok((
        StatusCode::ACCEPTED,
        Json(trial_out(t, s.accept_threshold_n)),
    ))
}

// --- profiles and accepted paths ---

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
    let scenario: Value = serde_json::from_str(&s.config).unwrap_or(Value::Null);
    Ok(Json(ProfileOut {
        trial: Some(n),
        path: scenario["path"].clone(),
        profiles: serde_json::from_str(&p).map_err(|e| ApiError::internal(e.to_string()))?,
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
    pub name: Option<String>,
    /// At most 2000 characters.
    pub comment: Option<String>,
}

fn accepted_out(a: silc_storage::AcceptedPath) -> AcceptedOut {
    AcceptedOut {
        id: a.id,
        session_id: a.session_id,
        version: a.version,
        trial_number: a.trial_number,
        path: serde_json::from_str(&a.path).unwrap_or(Value::Null),
        created_at: a.created_at,
        name: a.name,
        comment: a.comment,
    }
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/accept", params(("id" = i64, Path)), request_body(content = Option<AcceptIn>),
    responses((status = 201, body = AcceptedOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn accept(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<(StatusCode, Json<AcceptedOut>)> {
    let input: AcceptIn = optional_body(&headers, body)?;
    let name = input
        .name
        .as_deref()
        .map(str::trim)
        .filter(|n| !n.is_empty());
    if name.is_some_and(|n| n.chars().count() > 200) {
        return Err(ApiError::invalid("name", "at most 200 characters"));
    }
    if input
        .comment
        .as_ref()
        .is_some_and(|c| c.chars().count() > 2000)
    {
        return Err(ApiError::invalid("comment", "at most 2000 characters"));
    }
    let s = state.storage.session(id).await?;
    if session_busy(&state, id) {
        return Err(ApiError::conflict(
            "a trial is running: accept between trials",
        ));
    }
    let (trial, profiles) = state.storage.current_profile(id).await?.ok_or_else(|| {
        ApiError::conflict("nothing learned since the last reset: run a trial first")
    })?;
    let scenario: Value = serde_json::from_str(&s.config).unwrap_or(Value::Null);
    let path = serde_json::json!({
        "path": scenario["path"],
        "profiles": serde_json::from_str::<Value>(&profiles).unwrap_or(Value::Null),
    });
    let a = state
        .storage
        .accept(
            id,
            Some(trial),
            &path.to_string(),
            name,
            input.comment.as_deref(),
        )
        .await?;
    Ok((StatusCode::CREATED, Json(accepted_out(a))))
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/reset", params(("id" = i64, Path)),
    responses((status = 200, body = SessionOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn reset(State(state): AppRef, Path(id): Path<i64>) -> ApiResult<Json<SessionOut>> {
    state.storage.session(id).await?;
    if session_busy(&state, id) {
        return Err(ApiError::conflict(
            "a trial is running: reset between trials",
        ));
    }
    let s = state.storage.reset_session(id).await?;
    Ok(Json(session_out(&state, s).await?))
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

#[derive(utoipa::OpenApi)]
#[openapi(
    info(
        title = "silc",
        description = "Spatial iterative learning control: teaching sessions on robots"
    ),
    paths(
        list_robots,
        create_robot,
        list_sessions,
        create_session,
        get_session,
        patch_session,
        delete_session,
        list_obstacles,
        create_obstacle,
        patch_obstacle,
        delete_obstacle,
        create_trial,
        list_trials,
        get_trial,
        trial_samples,
        stop_trial,
        get_profile,
        accept,
        reset,
        list_accepted,
        get_accepted,
        export,
        export_post,
        list_urdfs,
        crate::sweeps::create_sweep,
        crate::sweeps::list_sweeps,
        crate::sweeps::get_sweep,
        crate::live::live,
    ),
    components(schemas(
        ErrorBody,
        RobotOut,
        RobotIn,
        SessionOut,
        SessionIn,
        SessionPatch,
        ObstacleOut,
        TrialOut,
        TrialIn,
        ProfileOut,
        AcceptedOut,
        AcceptIn,
        crate::urdf::UrdfEntry,
        crate::sweeps::SweepIn,
        crate::sweeps::SweepOut
    ))
)]
pub struct ApiDoc;

pub async fn openapi() -> impl IntoResponse {
    use utoipa::OpenApi;
    Json(ApiDoc::openapi())
}

/// Export options (query parameters).
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
pub struct ExportQuery {
    /// `json`, `csv`, `ros2-path`, `urscript` or `ros2-joint-trajectory`
    /// (for the built-in two-link arm, in its plane).
    pub format: String,
    /// With all three, the path is timed for the target robot.
    pub max_velocity_m_s: Option<f64>,
    pub max_acceleration_m_s2: Option<f64>,
    pub sample_period_s: Option<f64>,
    /// With the three above: the jerk limit too (Ruckig on the path).
    pub max_jerk_m_s3: Option<f64>,
    /// The target's base frame: translation (m) and roll/pitch/yaw (rad).
    pub x_m: Option<f64>,
    pub y_m: Option<f64>,
    pub z_m: Option<f64>,
    pub roll_rad: Option<f64>,
    pub pitch_rad: Option<f64>,
    pub yaw_rad: Option<f64>,
    /// URScript's movel blend radius (m), default 0.005.
    pub blend_radius_m: Option<f64>,
    /// The target's reach as a box in its base frame:
    /// `xmin,ymin,zmin,xmax,ymax,zmax` (m); points outside are reported.
    pub reach_m: Option<String>,
    /// For `ros2-joint-trajectory` on another arm: its URDF (POST), or the
    /// name of one the server has (`GET /api/v1/urdfs`), and the last joint
    /// of the chain (default: the last movable one); without either, the
    /// built-in two-link arm.
    pub urdf: Option<String>,
    pub urdf_name: Option<String>,
    pub end_joint: Option<String>,
}

fn export_error(e: silc_export::ExportError) -> ApiError {
    let field = e.field().unwrap_or("export").to_owned();
    ApiError::invalid(field, e.to_string())
}

/// The arms the server can solve a joint trajectory for by name.
#[utoipa::path(get, path = "/api/v1/urdfs",
    responses((status = 200, body = [crate::urdf::UrdfEntry], description = "every NAME.urdf of the server's URDF folder")))]
pub async fn list_urdfs(State(state): AppRef) -> Json<Vec<crate::urdf::UrdfEntry>> {
    let urdfs = state.urdfs.clone();
    Json(
        tokio::task::spawn_blocking(move || urdfs.list())
            .await
            .unwrap_or_default(),
    )
}

/// The same export with the options in a JSON body (which may carry a URDF).
#[utoipa::path(post, path = "/api/v1/accepted-paths/{pid}/export", params(("pid" = i64, Path)),
    request_body(content = Object, description = "the query's fields, and `urdf` with `end_joint`"),
    responses((status = 200, description = "the export"), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn export_post(
    State(state): AppRef,
    Path(pid): Path<i64>,
    Body(q): Body<ExportQuery>,
) -> ApiResult<Response> {
    let (format, body) = render_export(&state.storage, &state.urdfs, pid, &q).await?;
    Ok(([(header::CONTENT_TYPE, format.media_type())], body).into_response())
}

/// An accepted path for another robot: placed in its base frame, timed for
/// its limits when given, in one of the export formats.
#[utoipa::path(get, path = "/api/v1/accepted-paths/{pid}/export", params(("pid" = i64, Path), ExportQuery),
    responses((status = 200, description = "the export, in the format's media type"), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn export(
    State(state): AppRef,
    Path(pid): Path<i64>,
    q: Result<axum::extract::Query<ExportQuery>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<Response> {
    let axum::extract::Query(q) = q.map_err(|e| ApiError::invalid("query", e.body_text()))?;
    let (format, body) = render_export(&state.storage, &state.urdfs, pid, &q).await?;
    Ok(([(header::CONTENT_TYPE, format.media_type())], body).into_response())
}

/// An accepted path exported as `q` asks (the API's and `silc export`'s).
///
/// # Errors
/// No such path, bad options (naming the field).
pub async fn render_export(
    storage: &silc_storage::Storage,
    urdfs: &crate::urdf::UrdfLibrary,
    pid: i64,
    q: &ExportQuery,
) -> ApiResult<(silc_export::Format, String)> {
    let format = silc_export::Format::parse(&q.format).map_err(export_error)?;
    let a = storage.accepted_path(pid).await?;
    let session = storage.session(a.session_id).await?;
    #[derive(Deserialize)]
    struct Stored {
        path: silc_learner::PathSpec,
        profiles: Vec<silc_learner::Profile>,
    }
    let stored: Stored = serde_json::from_str(&a.path)
        .map_err(|e| ApiError::internal(format!("stored path unreadable: {e}")))?;
    let mut samples =
        silc_export::sample_path(&stored.path, &stored.profiles).map_err(export_error)?;
    let placement = silc_export::Placement {
        translation_m: [
            q.x_m.unwrap_or(0.0),
            q.y_m.unwrap_or(0.0),
            q.z_m.unwrap_or(0.0),
        ],
        rotation_rpy_rad: [
            q.roll_rad.unwrap_or(0.0),
            q.pitch_rad.unwrap_or(0.0),
            q.yaw_rad.unwrap_or(0.0),
        ],
    };
    let reach = match &q.reach_m {
        None => None,
        Some(text) => {
            let v: Vec<f64> = text
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    ApiError::invalid("reach_m", "six numbers: xmin,ymin,zmin,xmax,ymax,zmax")
                })?;
            if v.len() != 6 || v.iter().any(|x| !x.is_finite()) || (0..3).any(|k| v[k] > v[k + 3]) {
                return Err(ApiError::invalid(
                    "reach_m",
                    "six finite numbers, each minimum at most its maximum",
                ));
            }
            Some(silc_export::Reach {
                min_m: [v[0], v[1], v[2]],
                max_m: [v[3], v[4], v[5]],
            })
        }
    };
    silc_export::place(&mut samples, &placement, reach.as_ref()).map_err(export_error)?;
    let limits = match (
        q.max_velocity_m_s,
        q.max_acceleration_m_s2,
        q.sample_period_s,
    ) {
        (None, None, None) => None,
        (Some(v), Some(a), Some(dt)) => Some(silc_export::Limits {
            max_velocity_m_s: v,
            max_acceleration_m_s2: a,
            sample_period_s: dt,
            max_jerk_m_s3: q.max_jerk_m_s3,
        }),
        _ => {
            return Err(ApiError::invalid(
                "max_velocity_m_s",
                "give max_velocity_m_s, max_acceleration_m_s2 and sample_period_s together",
            ));
        }
    };
    if limits.is_none() && q.max_jerk_m_s3.is_some() {
        return Err(ApiError::invalid(
            "max_jerk_m_s3",
            "a jerk limit needs max_velocity_m_s, max_acceleration_m_s2 and sample_period_s",
        ));
    }
    if let Some(l) = &limits {
        samples = silc_export::time_path(&samples, l).map_err(export_error)?;
    }
    let blend = q.blend_radius_m.unwrap_or(0.005);
    if !(blend.is_finite() && blend >= 0.0) {
        return Err(ApiError::invalid(
            "blend_radius_m",
            "must be finite and ≥ 0",
        ));
    }
    let canonical = silc_export::Canonical {
        format: "silc-path".into(),
        format_version: silc_export::FORMAT_VERSION,
        units: silc_export::Units {
            length: "m".into(),
            time: "s".into(),
        },
        frame: placement,
        about: silc_export::About {
            session_id: session.id,
            session_name: session.name.clone(),
            accepted_path_id: a.id,
            version: a.version,
            scenario: serde_json::from_str(&session.config).unwrap_or(Value::Null),
        },
        nominal_path: stored.path,
        offsets: stored.profiles,
        limits,
        samples,
    };
    let urdf: Option<std::borrow::Cow<'_, str>> = match (&q.urdf, &q.urdf_name) {
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid(
                "urdf_name",
                "give a URDF or the name of one, not both",
            ));
        }
        (Some(text), None) => Some(text.as_str().into()),
        (None, Some(name)) => Some(urdfs.load(name)?.into()),
        (None, None) => None,
    };
    if q.end_joint.is_some() && urdf.is_none() {
        return Err(ApiError::invalid(
            "end_joint",
            "only for an arm from a URDF (urdf or urdf_name)",
        ));
    }
    let (names, positions): (Vec<String>, Vec<Vec<f64>>) = match (format, &urdf) {
        (silc_export::Format::Ros2JointTrajectory, Some(urdf)) => {
            let arm =
                silc_export::UrdfArm::new(urdf, q.end_joint.as_deref()).map_err(export_error)?;
            let positions = arm.joints(&canonical.samples).map_err(export_error)?;
            (arm.joint_names.clone(), positions)
        }
        (silc_export::Format::Ros2JointTrajectory, None) => {
            let q2 = silc_export::two_link_joints(
                &canonical.samples,
                &silc_learner::kinematics::ArmSpec::default(),
            )
            .map_err(export_error)?;
            (
                vec!["joint1".into(), "joint2".into()],
                q2.iter().map(|q| q.to_vec()).collect(),
            )
        }
        _ => (Vec::new(), Vec::new()),
    };
    let joints = silc_export::Joints {
        names: &names,
        positions: &positions,
    };
    Ok((
        format,
        silc_export::write(format, &canonical, blend, Some(&joints)),
    ))
}
