//! `/sessions`: teaching sessions, created from a preset with overrides, a
//! whole scenario or an export; changed, archived, reset, deleted.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use silc_learner::SessionStatus;
use silc_robot::SafetyConfig;
use silc_sim::Obstacle;
use utoipa::ToSchema;

use crate::error::{ApiError, ApiResult, Body, ErrorBody};
use crate::json::merge;
use crate::model::{check_document, check_overrides, document};
use crate::obstacles::{ObstacleOut, obstacle_out};
use crate::session_checks::{check_force_within, check_path_within, named_as_sent, runnable_on};
use crate::state::{AppRef, AppState};

/// A teaching session.
#[derive(Debug, Serialize, ToSchema)]
pub struct SessionOut {
    pub id: i64,
    pub name: String,
    pub robot_id: i64,
    /// `active` or `archived`.
    pub status: String,
    /// The session's parameters as one flat document (the scenario's field
    /// names, as `silc simulate --print-config`): the model and, on a
    /// simulated robot, its world with the obstacles in its teacher. What
    /// `overrides` change.
    #[schema(value_type = crate::model::SessionDocument)]
    pub scenario: Value,
    /// The teaching model alone: path, impedance, λ, fd(s), grid, initial
    /// path, rate, robustness, the planned pace.
    #[schema(value_type = silc_learner::TeachingSession)]
    pub session: Value,
    /// The simulated world a simulated robot adds (environment, a person's
    /// pace, noise, the simulated robot's model); `null` on a real robot.
    #[schema(value_type = Option<silc_sim::WorldSpec>)]
    pub world: Option<Value>,
    /// The session's limits (the robot kind's defaults, tightened where
    /// the session asked).
    #[schema(value_type = silc_learner::SafetyConfig)]
    pub safety: Value,
    /// The limits a trial runs under now: the session's, within what the
    /// robot declares, with which the reference's rate is limited.
    #[schema(value_type = silc_learner::SafetyConfig)]
    pub limits_in_force: Value,
    /// The most the robot's kind allows; a session may only tighten it.
    #[schema(value_type = silc_learner::SafetyConfig)]
    pub safety_ceiling: Value,
    /// Below this mean |force error| (N) a trial suggests accepting.
    pub accept_threshold_n: f64,
    /// Resets so far: trials of earlier epochs are history.
    pub epoch: i64,
    pub obstacles: Vec<ObstacleOut>,
    pub trials: usize,
    pub trial_running: bool,
    pub created_at: String,
    pub updated_at: String,
    /// The session's version: it grows with every change to it (by any
    /// client, on any server). Also its `ETag` (`"v{version}"`); an edit
    /// that sends it back as `If-Match` is refused with 412 `stale` when
    /// the session changed meanwhile.
    pub version: i64,
}

/// Creates a session: from a preset (a built-in scenario of `silc
/// simulate`) with optional overrides, or from a whole scenario.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SessionIn {
    /// 1 to 200 characters, not only spaces, no control characters.
    #[schema(
        min_length = 1,
        max_length = 200,
        pattern = r"^[^\u0000-\u001F\u007F]*[^\s\u0000-\u001F\u007F][^\u0000-\u001F\u007F]*$"
    )]
    pub name: String,
    pub robot_id: i64,
    /// A built-in scenario: `teach-one-obstacle`, `surface-fd0`, …
    pub preset: Option<String>,
    /// Fields of the scenario to change (merged into the preset's). On a
    /// robot with no simulated world (a bridge robot) the world's fields
    /// are refused; the preset's world is dropped.
    #[schema(value_type = Option<Object>)]
    pub overrides: Option<Value>,
    /// A whole scenario instead of a preset (its world dropped on a robot
    /// with no simulated world).
    #[schema(value_type = Option<crate::model::SessionDocument>)]
    pub scenario: Option<Value>,
    /// A canonical JSON export (`GET /accepted-paths/{pid}/export?format=json`):
    /// its session's scenario, with the exported path as the initial path.
    #[schema(value_type = Option<Object>)]
    pub from_export: Option<Value>,
    /// Limits to tighten, any of them (the rest are the robot kind's
    /// defaults); a limit looser than the kind allows is refused.
    #[schema(value_type = Option<Object>)]
    pub safety: Option<Value>,
    /// Default 0.05 N.
    #[schema(exclusive_minimum = 0)]
    pub accept_threshold_n: Option<f64>,
}

/// Changes a session.
#[derive(Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SessionPatch {
    /// 1 to 200 characters, not only spaces, no control characters.
    #[schema(
        min_length = 1,
        max_length = 200,
        pattern = r"^[^\u0000-\u001F\u007F]*[^\s\u0000-\u001F\u007F][^\u0000-\u001F\u007F]*$"
    )]
    pub name: Option<String>,
    /// `active` or `archived`.
    #[schema(value_type = Option<SessionStatus>)]
    pub status: Option<String>,
    /// Fields of the scenario to change.
    #[schema(value_type = Option<Object>)]
    pub overrides: Option<Value>,
    #[schema(value_type = Option<Object>)]
    pub safety: Option<Value>,
    #[schema(exclusive_minimum = 0)]
    pub accept_threshold_n: Option<f64>,
}

/// The scenario of a canonical export with its learned path as the
/// initial path: the nominal path and one table per axis, node for node.
fn scenario_from_export(export: Value) -> ApiResult<Value> {
    let c: silc_export::Canonical = crate::error::parse_value(export).map_err(|mut e| {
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
    // Its numbers are read as they are written: metres and seconds.
    for (field, unit, ours) in [
        ("length", &c.units.length, "m"),
        ("time", &c.units.time, "s"),
    ] {
        if unit != ours {
            return Err(ApiError::invalid(
                format!("from_export.units.{field}"),
                format!(
                    "{unit:?}: a silc-path export's numbers are in {ours}, as silc writes them"
                ),
            ));
        }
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

/// A session's limits: `value` (any subset of the fields) over `base` (the
/// robot kind's defaults for a new session, the session's own for a
/// change). A session may tighten a limit of its robot's kind, never loosen
/// it: a looser value is refused, naming the field.
fn check_safety(
    state: &AppState,
    value: Option<Value>,
    base: &SafetyConfig,
    kind: &str,
) -> ApiResult<SafetyConfig> {
    let Some(value) = value else {
        return Ok(*base);
    };
    if !value.is_object() {
        return Err(ApiError::invalid(
            "safety",
            "must be an object of limits (any of them; the rest stay as they are)",
        ));
    }
    let mut merged = serde_json::to_value(base).map_err(|e| ApiError::internal(e.to_string()))?;
    merge(&mut merged, &value);
    let safety: SafetyConfig = crate::error::parse_value(merged).map_err(|mut e| {
        e.field = Some(
            e.field
                .map_or_else(|| "safety".into(), |f| format!("safety.{f}")),
        );
        e
    })?;
    safety.validate()?;
    if let Some(l) = safety.loosens(&state.kinds.safety(kind)) {
        return Err(ApiError::invalid(
            l.field,
            format!("{} ({})", l.message, silc_robot::a_robot_of(kind)),
        ));
    }
    Ok(safety)
}

/// The limits in force for a session: its own, within what its robot
/// declares (a connected bridge robot's driver says; a simulated robot's
/// own limits are wider than any session's).
fn limits_in_force(state: &AppState, robot_id: i64, safety: SafetyConfig) -> SafetyConfig {
    let robots = state.robots.lock().expect("robots lock");
    let declared = robots
        .get(&robot_id)
        .and_then(|slot| slot.handle.declared_limits());
    match declared {
        Some(limits) => safety.within(&limits),
        None => safety,
    }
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

pub async fn session_out(state: &AppState, s: silc_storage::Session) -> ApiResult<SessionOut> {
    let obstacles = state.storage.obstacles(s.id).await?;
    let parsed: Vec<Obstacle> = obstacles
        .iter()
        .filter_map(|o| serde_json::from_value(o.obstacle.clone()).ok())
        .collect();
    let scenario = document(&s, &parsed)?;
    let trials = state.storage.trials(s.id).await?.len();
    let kind = state.storage.robot(s.robot_id).await?.kind;
    let version = state.storage.session_version(s.id).await?;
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
        status: s.status.as_str().to_owned(),
        scenario,
        session: serde_json::to_value(&s.config).map_err(|e| ApiError::internal(e.to_string()))?,
        world: s.world,
        safety: serde_json::to_value(s.safety).map_err(|e| ApiError::internal(e.to_string()))?,
        limits_in_force: serde_json::to_value(limits_in_force(state, s.robot_id, s.safety))
            .map_err(|e| ApiError::internal(e.to_string()))?,
        safety_ceiling: serde_json::to_value(state.kinds.safety(&kind))
            .map_err(|e| ApiError::internal(e.to_string()))?,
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
        version,
    })
}

/// The sessions, by id; a page of them with `limit` and `after`.
#[utoipa::path(get, path = "/api/v1/sessions", params(crate::page::Page),
    responses((status = 200, body = Vec<SessionOut>, headers(("link" = String, description = "the next page, while there is one: `<…?limit=N&after=ID>; rel=\"next\"`"))), (status = 422, body = ErrorBody)))]
pub async fn list_sessions(
    State(state): AppRef,
    q: Result<axum::extract::Query<crate::page::Page>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<(axum::http::HeaderMap, Json<Vec<SessionOut>>)> {
    let page = crate::page::Page::of(q)?;
    let (headers, sessions) = page.cut(
        state.storage.sessions().await?,
        |s| s.id,
        "/api/v1/sessions",
    );
    let mut out = Vec::with_capacity(sessions.len());
    for s in sessions {
        out.push(session_out(&state, s).await?);
    }
    Ok((headers, Json(out)))
}

#[utoipa::path(post, path = "/api/v1/sessions", request_body = SessionIn,
    responses((status = 201, body = SessionOut), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
              (status = 415, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_session(
    State(state): AppRef,
    Body(input): Body<SessionIn>,
) -> ApiResult<(
    StatusCode,
    [(axum::http::HeaderName, String); 1],
    [(axum::http::HeaderName, axum::http::HeaderValue); 1],
    Json<SessionOut>,
)> {
    let name = crate::json::check_name(&input.name, 200)?;
    let robot = state.storage.robot(input.robot_id).await.map_err(|_| {
        let mut e = ApiError::invalid("robot_id", format!("no robot {}", input.robot_id));
        e.status = StatusCode::UNPROCESSABLE_ENTITY;
        e
    })?;
    let imported = match input.from_export {
        Some(export) => Some(scenario_from_export(export)?),
        None => None,
    };
    let whole = if input.scenario.is_some() {
        "scenario"
    } else {
        "from_export"
    };
    let mut scenario = match (&input.preset, input.scenario.or(imported)) {
        (Some(p), None) => {
            let s =
                silc_sim::built_in(p).map_err(|e| ApiError::invalid("preset", e.to_string()))?;
            serde_json::to_value(&s).map_err(|e| ApiError::internal(e.to_string()))?
        }
        // A whole scenario names itself; where it does not, the session's
        // name does (the schema leaves it optional).
        (None, Some(mut s)) => {
            if let Some(map) = s.as_object_mut() {
                map.entry("name")
                    .or_insert_with(|| input.name.clone().into());
            }
            s
        }
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid(
                whole,
                format!("give a preset or {whole}, not both"),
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
        check_overrides(o, &robot.kind, state.kinds.simulated(&robot.kind))?;
        merge(&mut scenario, o);
    }
    let simulated = state.kinds.simulated(&robot.kind);
    let doc = simulated.then(|| scenario.clone());
    let checked = check_document(scenario, simulated, "scenario")
        .map_err(|e| named_as_sent(e, input.overrides.as_ref()))?;
    if let Some(doc) = &doc {
        runnable_on(&state, &robot.kind, doc, "scenario")
            .map_err(|e| named_as_sent(e, input.overrides.as_ref()))?;
    }
    let safety = check_safety(
        &state,
        input.safety,
        &state.kinds.safety(&robot.kind),
        &robot.kind,
    )?;
    check_path_within(&checked.session, &safety)?;
    check_force_within(&checked.session, &safety, Some("scenario"))
        .map_err(|e| named_as_sent(e, input.overrides.as_ref()))?;
    let threshold = check_threshold(input.accept_threshold_n)?;
    let world = checked.world_value()?;
    let obstacles = checked
        .obstacles
        .iter()
        .map(serde_json::to_value)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| ApiError::internal(e.to_string()))?;
    let s = state
        .storage
        .insert_session(
            &silc_storage::NewSession {
                name,
                robot_id: robot.id,
                config: &checked.session,
                world: world.as_ref(),
                safety: &safety,
                accept_threshold_n: threshold,
            },
            &obstacles,
        )
        .await?;
    let at = crate::json::location(format!("/api/v1/sessions/{}", s.id));
    let out = session_out(&state, s).await?;
    // Its version as a read says it: the first edit may carry it back.
    let tag = crate::version::etag_header(out.version);
    Ok((StatusCode::CREATED, at, tag, Json(out)))
}

#[utoipa::path(get, path = "/api/v1/sessions/{id}", params(("id" = i64, Path)),
    responses((status = 200, body = SessionOut, headers(("ETag" = String, description = "the session's version, `\"v{version}\"`: send it as `If-Match` with an edit"))), (status = 404, body = ErrorBody)))]
pub async fn get_session(
    State(state): AppRef,
    Path(id): Path<i64>,
) -> ApiResult<impl axum::response::IntoResponse> {
    let s = state.storage.session(id).await?;
    let out = session_out(&state, s).await?;
    Ok((crate::version::etag_header(out.version), Json(out)))
}

#[utoipa::path(patch, path = "/api/v1/sessions/{id}", params(("id" = i64, Path), ("If-Match" = Option<String>, Header, description = "the version the edit was made against (`\"v{version}\"`)")), request_body = SessionPatch,
    responses((status = 200, body = SessionOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn patch_session(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: axum::http::HeaderMap,
    Body(p): Body<SessionPatch>,
) -> ApiResult<impl axum::response::IntoResponse> {
    let edit = state.edits.of(id).await;
    let out = change_session(&state, id, Some(&headers), &p, None, &edit).await?;
    Ok((crate::version::etag_header(out.version), Json(out)))
}

/// Changes session `id` as `p` says (against the version in `headers`'
/// If-Match, where given), recorded in its history with every field old →
/// new, and `origin` beside them where the change is not a person's edit
/// (the tuner's: which tuning, from which trial). The session's edit lock
/// is held (`_edit`); a change another server stored meanwhile is read and
/// `p` applied to it again, where `p` was not made against a version.
/// A patch that changes nothing stores nothing (the session's version
/// stays).
///
/// # Errors
/// As `PATCH /sessions/{id}`.
pub(crate) async fn change_session(
    state: &AppState,
    id: i64,
    headers: Option<&axum::http::HeaderMap>,
    p: &SessionPatch,
    origin: Option<Value>,
    _edit: &crate::edits::Edit<'_>,
) -> ApiResult<SessionOut> {
    let pinned = headers.is_some_and(|h| h.contains_key(axum::http::header::IF_MATCH));
    let mut tries = 0;
    loop {
        match change_once(state, id, headers, p, origin.clone()).await {
            Err(e) if e.code == "stale" && !pinned && tries < 3 => tries += 1,
            done => return done,
        }
    }
}

/// [`change_session`] once, from the session as it is read now.
async fn change_once(
    state: &AppState,
    id: i64,
    headers: Option<&axum::http::HeaderMap>,
    p: &SessionPatch,
    origin: Option<Value>,
) -> ApiResult<SessionOut> {
    // The version first: a change stored after it is one this one must
    // not overwrite (the database refuses it as `stale`).
    let read_at = state.storage.session_version(id).await?;
    let mut s = state.storage.session(id).await?;
    if let Some(headers) = headers {
        crate::version::check_if_match_at(headers, read_at)?;
    }
    let was = (s.name.clone(), s.status);
    let before = (
        document(&s, &[])?,
        serde_json::to_value(s.safety).ok(),
        s.accept_threshold_n,
    );
    if state.session_busy(id) && (p.overrides.is_some() || p.safety.is_some() || p.status.is_some())
    {
        return Err(ApiError::conflict(
            "trial_running",
            "a trial is running: stop it first",
        ));
    }
    // Archived, only its name and status change; a patch that makes it
    // active may change the rest with it.
    let activates = p.status.as_deref() == Some(SessionStatus::Active.as_str());
    if !activates && (p.overrides.is_some() || p.safety.is_some() || p.accept_threshold_n.is_some())
    {
        crate::version::refuse_archived(&s, "to change its parameters")?;
    }
    if let Some(name) = &p.name {
        let name = crate::json::check_name(name, 200)?;
        s.name = name.to_owned();
    }
    if let Some(status) = &p.status {
        s.status = status
            .parse::<SessionStatus>()
            .map_err(|_| ApiError::invalid("status", "active or archived"))?;
    }
    if let Some(o) = &p.overrides {
        overridden(state, &mut s, o).await?;
    }
    if p.safety.is_some() {
        let robot = state.storage.robot(s.robot_id).await?;
        s.safety = check_safety(state, p.safety.clone(), &s.safety, &robot.kind)?;
    }
    if p.accept_threshold_n.is_some() {
        s.accept_threshold_n = check_threshold(p.accept_threshold_n)?;
    }
    check_path_within(&s.config, &s.safety)?;
    if p.overrides.is_some() || p.safety.is_some() {
        let force_sent = p
            .overrides
            .as_ref()
            .is_some_and(|o| o.get("desired_force_n").is_some());
        check_force_within(&s.config, &s.safety, force_sent.then_some("overrides"))?;
    }
    // What changed — only what differs from before, whatever was sent (a
    // name sent as it was is no rename) — and every field old → new, for
    // the history and Undo's label.
    let after = (document(&s, &[])?, serde_json::to_value(s.safety).ok());
    let changed: Vec<&str> = [
        ("name", s.name != was.0),
        ("status", s.status != was.1),
        ("scenario", after.0 != before.0),
        ("safety", after.1 != before.1),
        ("accept_threshold_n", s.accept_threshold_n != before.2),
    ]
    .into_iter()
    .filter_map(|(what, differs)| differs.then_some(what))
    .collect();
    if changed.is_empty() {
        return session_out(state, s).await;
    }
    let mut fields = Vec::new();
    crate::json::diff("", &before.0, &after.0, &mut fields);
    if let (Some(old), Some(new)) = (&before.1, &after.1) {
        crate::json::diff("safety", old, new, &mut fields);
    }
    if before.2 != s.accept_threshold_n {
        fields.push(crate::json::FieldChange {
            field: "accept_threshold_n".into(),
            from: serde_json::json!(before.2),
            to: serde_json::json!(s.accept_threshold_n),
        });
    }
    let mut detail = serde_json::json!({ "changed": changed, "fields": fields });
    if let Some(origin) = origin {
        detail["by"] = origin;
    }
    let s = match state
        .storage
        .update_session(&s, &detail.to_string(), Some(read_at))
        .await
    {
        Err(silc_storage::StorageError::Conflict {
            code: "stale",
            message,
        }) => {
            let mut e = ApiError::new(
                axum::http::StatusCode::PRECONDITION_FAILED,
                "stale",
                format!("{message}: read it again, then edit"),
            );
            e.field = headers.map(|_| "If-Match".to_owned());
            return Err(e);
        }
        stored => stored?,
    };
    session_out(state, s).await
}

/// Deletes a session with its trials, obstacles and history: not while a
/// trial of it runs, nor while a sweep or the tuner works on it, not one
/// with accepted paths (the library's, kept for good), not against a stale
/// `If-Match`.
#[utoipa::path(delete, path = "/api/v1/sessions/{id}", params(("id" = i64, Path), ("If-Match" = Option<String>, Header, description = "the session version the delete was decided on (`\"v{version}\"`, its ETag)")),
    responses((status = 204), (status = 404, body = ErrorBody), (status = 409, description = "a trial of it runs (`trial_running`), a sweep (`sweep_running`) or the tuner (`tuning_running`) works on it, or it has accepted paths (`accepted_paths`: archive it instead)", body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody)))]
pub async fn delete_session(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: axum::http::HeaderMap,
) -> ApiResult<StatusCode> {
    // A start, an accept or an edit at once waits, then finds it gone.
    let _edit = state.edits.of(id).await;
    state.storage.session(id).await?;
    crate::version::check_if_match(&state, id, &headers).await?;
    if state.session_busy(id) {
        return Err(ApiError::conflict(
            "trial_running",
            "a trial is running: stop it first",
        ));
    }
    // Work of the session still running (on this server's spare cores or
    // another's) would go on for a row that is gone.
    if state
        .storage
        .sweeps(id)
        .await?
        .iter()
        .any(|w| w.status == "running")
    {
        return Err(ApiError::conflict(
            "sweep_running",
            "a sweep of this session runs: delete the session once it has ended",
        ));
    }
    if state
        .storage
        .latest_tuning(id)
        .await?
        .is_some_and(|t| t.status == "running")
    {
        return Err(ApiError::conflict(
            "tuning_running",
            "the tuner works on this session: delete it once the tuning has ended",
        ));
    }
    state.storage.delete_session(id).await?;
    Ok(StatusCode::NO_CONTENT)
}

#[utoipa::path(post, path = "/api/v1/sessions/{id}/reset", params(("id" = i64, Path), ("If-Match" = Option<String>, Header, description = "the session version the edit was made against (`\"v{version}\"`, its ETag)")),
    request_body(content = Option<Object>, description = "nothing, `null` or `{}`"),
    responses((status = 200, body = SessionOut), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody)))]
pub async fn reset(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: axum::http::HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<impl axum::response::IntoResponse> {
    let (_, _edit) = crate::version::editable(&state, id, &headers, "reset between trials").await?;
    // No fields, as undo: a body that is something else is refused.
    let crate::json::NoFields = crate::json::optional_body(&headers, body)?;
    let s = state.storage.reset_session(id).await?;
    let out = session_out(&state, s).await?;
    Ok((crate::version::etag_header(out.version), Json(out)))
}

/// Session `s` with `overrides` merged into its document, checked as a
/// trial's start would check it.
///
/// # Errors
/// 422 naming the override at fault.
async fn overridden(
    state: &AppState,
    s: &mut silc_storage::Session,
    overrides: &Value,
) -> ApiResult<()> {
    let kind = state.storage.robot(s.robot_id).await?.kind;
    check_overrides(overrides, &kind, state.kinds.simulated(&kind))?;
    let mut scenario = document(s, &[])?;
    merge(&mut scenario, overrides);
    let checked = check_document(scenario.clone(), s.world.is_some(), "overrides")?;
    if s.world.is_some() {
        runnable_on(state, &kind, &scenario, "overrides")?;
    }
    if !checked.obstacles.is_empty() {
        return Err(ApiError::invalid(
            "overrides.environment.obstacles",
            "change obstacles through /obstacles",
        ));
    }
    s.world = checked.world_value()?;
    s.config = checked.session;
    Ok(())
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new()
        .route("/sessions", get(list_sessions).post(create_session))
        .route(
            "/sessions/{id}",
            get(get_session).patch(patch_session).delete(delete_session),
        )
        .route("/sessions/{id}/reset", post(reset))
}
