//! `/robots`: the robots a server drives, registered from the command line
//! or the API; a bridge robot's listener for its driver.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::get;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use serde_json::Value;
use silc_robot::{KindError, Link, RobotKind};

use crate::error::{ApiError, ApiResult, Body, ErrorBody};
use crate::state::{AppRef, AppState, RobotSlot};

/// A robot.
#[derive(Debug, Serialize, ToSchema)]
pub struct RobotOut {
    pub id: i64,
    pub name: String,
    /// Its kind: `sim`, `arm`, `bridge`, `franka` (what each takes to be
    /// registered: `POST /robots`'s schema, one object per kind).
    pub kind: String,
    /// Simulated in-process: its sessions carry a simulated world, and
    /// the operator's browser may push it.
    pub simulated: bool,
    /// Its kind takes surface tasks (a Franka arm not yet: it reaches a
    /// surface task's start stiffly, inside the surface).
    pub surface_tasks: bool,
    /// Its link as the operator's page shows it (null for a robot this
    /// server does not drive).
    pub link: Option<Link>,
    /// Its kind's options as they stand (`{}` for a robot this server does
    /// not drive: see the server that does).
    #[schema(value_type = Object)]
    pub options: Value,
    /// Where a bridge robot's driver connects; a Franka arm's FCI address.
    pub address: Option<String>,
    /// A bridge robot's driver is connected, a Franka arm answers (always
    /// true for simulated ones).
    pub connected: bool,
    /// What a real robot says of itself: a Franka arm's mode (`Idle`,
    /// `Move`, `Reflex`, …), or why it does not answer.
    pub status: Option<String>,
    /// A trial runs on it now (on this server).
    pub busy: bool,
    /// This server drives it (it is registered here and holds its lease):
    /// its sessions' trials start here.
    pub driven_here: bool,
    /// In a fleet, the server that drives it when it is not this one (its
    /// cell, host and process); null when this server does, or nobody.
    pub driven_by: Option<String>,
    /// A Franka arm's path frame in its base frame; null: each path
    /// centred in front of the arm, its normal up (and for other kinds).
    pub placement: Option<PlacementIn>,
    /// A Franka arm's force dead band (N); null for other kinds.
    pub force_deadband_n: Option<f64>,
    /// The trial it runs now and in which session, whatever session asked
    /// (on this server, or in a fleet on the server that drives it); null
    /// when it runs none. Stop it with `POST /robots/{id}/stop`.
    pub running: Option<crate::activity::RobotTrialOut>,
    /// The latest trial it ended, of whatever session: after a stop or a
    /// limit the robot holds where that trial left it until the next
    /// starts. Null before its first.
    pub last_trial: Option<RobotEndedOut>,
    pub created_at: String,
}

/// The latest trial a robot ended.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RobotEndedOut {
    pub session_id: i64,
    pub session_name: String,
    /// The trial's number in its session.
    pub trial: i64,
    /// `completed`, `aborted` or `interrupted`.
    #[schema(pattern = "^(completed|aborted|interrupted)$")]
    pub status: String,
    pub abort_reason: Option<String>,
}

/// The robots' trials as stored: those running, each one's latest ended.
#[derive(Default)]
struct Seen {
    running: Vec<silc_storage::RunningTrial>,
    ended: Vec<silc_storage::EndedTrial>,
}

impl Seen {
    async fn read(state: &AppState) -> ApiResult<Self> {
        Ok(Self {
            running: state.storage.running_trials().await?,
            ended: state.storage.ended_trials().await?,
        })
    }
}

/// How a robot was registered, stored with it (`robots.options`) so that
/// the server that registered it through the API opens it again, the same
/// way, when it starts next; the command line's robots are the command
/// line's.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Registration {
    /// Through `POST /robots` (else `--robot`).
    #[serde(default)]
    pub api: bool,
    /// The cell of the server that registered it.
    #[serde(default)]
    pub cell: Option<String>,
    /// Its kind's options (the address apart: the row's column), as its
    /// kind gave them back once opened (an arm's placement and force dead
    /// band).
    #[serde(flatten)]
    pub options: serde_json::Map<String, Value>,
}

impl Registration {
    fn of(row: &silc_storage::Robot) -> Self {
        row.options
            .clone()
            .and_then(|v| serde_json::from_value(v).ok())
            .unwrap_or_default()
    }

    /// With the kind's `options` as its handle gives them, the address
    /// apart (the row's column).
    fn with_options(mut self, options: &Value) -> Self {
        self.options = options.as_object().cloned().unwrap_or_default();
        self.options.remove("address");
        self
    }

    /// The options a robot of this row opens with again: its stored ones
    /// and its address.
    fn reopening(&self, row: &silc_storage::Robot) -> Value {
        let mut options = self.options.clone();
        if let Some(address) = &row.address {
            options.insert("address".into(), address.clone().into());
        }
        Value::Object(options)
    }
}

/// Registers a robot: its `kind`, its name, and its kind's options beside
/// them (this document's schema of the request is one object per kind,
/// each with its own fields).
#[derive(Debug, Deserialize, ToSchema)]
pub struct RobotIn {
    /// The kind's name.
    pub kind: String,
    /// 1 to 64 characters, not only spaces, no control characters.
    pub name: String,
    /// The kind's own fields.
    #[serde(flatten)]
    #[schema(value_type = Object)]
    pub options: serde_json::Map<String, Value>,
}

/// A path frame in a robot's base frame: the path's point `p` goes to
/// `R·p + translation`, `R` from roll, pitch, yaw about x, y, z (the
/// export's frame parameters).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlacementIn {
    /// Metres, each within 10 m of the base.
    #[schema(min_items = 3, max_items = 3)]
    pub translation_m: [f64; 3],
    /// Radians, each within a turn (±2π).
    #[schema(min_items = 3, max_items = 3)]
    pub rotation_rpy_rad: [f64; 3],
}

/// The most robots one server registers (one server per cell; a fleet
/// shares a database, not a server).
pub const MAX_ROBOTS: usize = 64;

fn robot_out(
    state: &AppState,
    r: silc_storage::Robot,
    driven_by: Option<String>,
    seen: &Seen,
) -> RobotOut {
    let running = crate::activity::running_on(state, r.id, driven_by.is_some(), &seen.running);
    let last_trial = seen
        .ended
        .iter()
        .find(|t| t.robot_id == r.id)
        .map(|t| RobotEndedOut {
            session_id: t.session_id,
            session_name: t.session_name.clone(),
            trial: t.number,
            status: t.status.clone(),
            abort_reason: t.abort_reason.clone(),
        });
    let busy = state
        .running
        .lock()
        .expect("running lock")
        .contains_key(&r.id);
    let robots = state.robots.lock().expect("robots lock");
    let slot = robots.get(&r.id);
    let registration = Registration::of(&r);
    // A robot driven here says what it is now; another's, what was stored.
    let options = slot.map_or_else(
        || Value::Object(registration.options.clone()),
        |s| s.handle.options(),
    );
    // An arm's placement and dead band, where its kind has them.
    let placement = options
        .get("placement")
        .and_then(|p| serde_json::from_value(p.clone()).ok());
    let force_deadband_n = options.get("force_deadband_n").and_then(Value::as_f64);
    RobotOut {
        id: r.id,
        simulated: state.kinds.simulated(&r.kind),
        surface_tasks: state.kinds.get(&r.kind).is_none_or(|k| k.surface_tasks()),
        kind: r.kind,
        address: slot.and_then(|s| s.handle.address()).or(r.address),
        connected: slot.is_some_and(|s| s.handle.connected()) || busy,
        status: slot.and_then(|s| s.handle.status()),
        link: slot.map(|s| s.handle.link()),
        options: if slot.is_some() {
            options
        } else {
            Value::Object(Default::default())
        },
        busy,
        driven_here: slot.is_some_and(|s| s.held),
        driven_by,
        placement,
        force_deadband_n,
        running,
        last_trial,
        created_at: r.created_at,
        name: r.name,
    }
}

#[utoipa::path(get, path = "/api/v1/robots", responses((status = 200, body = Vec<RobotOut>)))]
pub async fn list_robots(State(state): AppRef) -> ApiResult<Json<Vec<RobotOut>>> {
    let rows = state.storage.robots().await?;
    let seen = Seen::read(&state).await?;
    let mut out = Vec::with_capacity(rows.len());
    for r in rows {
        let elsewhere = if state.drives(r.id) {
            None
        } else {
            state
                .storage
                .lease_holder(r.id)
                .await?
                .map(|(holder, _)| holder)
        };
        out.push(robot_out(&state, r, elsewhere, &seen));
    }
    Ok(Json(out))
}

#[utoipa::path(post, path = "/api/v1/robots", request_body = RobotIn,
    responses((status = 201, body = RobotOut), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_robot(
    State(state): AppRef,
    Body(input): Body<RobotIn>,
) -> ApiResult<(
    StatusCode,
    [(axum::http::HeaderName, String); 1],
    Json<RobotOut>,
)> {
    let name = crate::json::check_name(&input.name, 64)?;
    let kind = Arc::clone(
        state
            .kinds
            .kind(&input.kind, "kind")
            .map_err(ApiError::from)?,
    );
    // Names are told apart as a person reads them: one that differs from a
    // robot's only in case (`SIM2` beside `sim2`) is taken too.
    if let Some(alike) = state
        .storage
        .robots()
        .await?
        .into_iter()
        .find(|r| r.name != name && r.name.to_lowercase() == name.to_lowercase())
    {
        let mut e = ApiError::conflict(
            "name_taken",
            format!(
                "a robot named {:?} exists: a name must differ from it by more than case",
                alike.name
            ),
        );
        e.field = Some("name".into());
        return Err(e);
    }
    // A name that is a robot here, or another server's, is taken; one
    // that no server opens any more (a restart could not open it again)
    // is registered anew, of the same kind, where the request says.
    if let Some(r) = state.storage.robot_by_name(name).await? {
        let here = state
            .robots
            .lock()
            .expect("robots lock")
            .contains_key(&r.id);
        let elsewhere = state.storage.lease_holder(r.id).await?;
        if here || elsewhere.is_some() || r.kind != kind.name() {
            let mut e = ApiError::conflict("name_taken", format!("a robot named {name:?} exists"));
            e.field = Some("name".into());
            return Err(e);
        }
    }
    // Each robot holds its slot (a bridge robot two threads and a socket)
    // for as long as the server runs.
    if state.robots.lock().expect("robots lock").len() >= MAX_ROBOTS {
        return Err(ApiError::conflict(
            "too_many_robots",
            format!("this server drives at most {MAX_ROBOTS} robots, and has as many"),
        ));
    }
    let options = Value::Object(input.options);
    let row = state.register_robot(name, kind, options, true).await?;
    let at = crate::json::location(format!("/api/v1/robots/{}", row.id));
    Ok((
        StatusCode::CREATED,
        at,
        Json(robot_out(&state, row, None, &Seen::default())),
    ))
}

/// `work` off the async workers (a kind may resolve a host name, bind a
/// socket, start threads).
async fn blocking<T: Send + 'static>(
    work: impl FnOnce() -> Result<T, KindError> + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(work)
        .await
        .map_err(|e| ApiError::internal(e.to_string()))?
        .map_err(ApiError::from)
}

impl AppState {
    /// Registers a robot of `kind` (its options checked, then opened: a
    /// bridge listens for its driver, an arm is connected to), through the
    /// API (`api`) or from the command line. Returns its row.
    ///
    /// # Errors
    /// A field of the options at fault, a duplicate name, an address that
    /// cannot be bound, a device this server has already by another name.
    pub async fn register_robot(
        self: &Arc<Self>,
        name: &str,
        kind: Arc<dyn RobotKind>,
        options: Value,
        api: bool,
    ) -> Result<silc_storage::Robot, ApiError> {
        // Checked before anything is stored or opened.
        let checking = Arc::clone(&kind);
        let options = blocking(move || checking.check_options(&options)).await?;
        self.refuse_same_device(&kind, &options).await?;
        // Opened first: an address that cannot be bound stores nothing.
        let (opening, robot, env) = (
            Arc::clone(&kind),
            name.to_owned(),
            silc_robot::OpenEnv {
                key: self.token.clone(),
            },
        );
        let handle = blocking(move || opening.open(&robot, &options, &env)).await?;
        // A bridge's address is where it listens (the port bound for `:0`):
        // where its driver connects, again after a restart.
        let address = handle.address();
        let registration = Registration {
            api,
            cell: self.cell.clone(),
            options: Default::default(),
        }
        .with_options(&handle.options());
        let row = self
            .store_robot(name, kind.name(), address.as_deref(), &registration)
            .await?;
        let slot = RobotSlot {
            kind,
            handle: Arc::from(handle),
            held: false,
            lease_until_ms: Arc::default(),
        };
        self.robots
            .lock()
            .expect("robots lock")
            .insert(row.id, slot);
        // Driven from here once its lease is this server's (at once, unless
        // another server of the fleet drives it: then when that one stops).
        self.renew_lease(row.id).await?;
        Ok(row)
    }

    /// One registration per device: a second (an arm by another name of
    /// its host) would take it over from the first.
    async fn refuse_same_device(
        &self,
        kind: &Arc<dyn RobotKind>,
        options: &Value,
    ) -> Result<(), ApiError> {
        let Some(address) = options.get("address").and_then(Value::as_str) else {
            return Ok(());
        };
        let others: Vec<(i64, String)> = self
            .robots
            .lock()
            .expect("robots lock")
            .iter()
            .filter(|(_, s)| s.kind.name() == kind.name())
            .filter_map(|(id, s)| Some((*id, s.handle.address()?)))
            .collect();
        for (other, at) in others {
            let (k, a, b) = (Arc::clone(kind), address.to_owned(), at.clone());
            let same = tokio::task::spawn_blocking(move || k.same_device(&a, &b))
                .await
                .unwrap_or(false);
            if same {
                let other = self.storage.robot(other).await?.name;
                return Err(ApiError::conflict(
                    "same_device",
                    format!(
                        "the robot {other:?} of this server is the {} at {address} already (as {at})",
                        kind.name()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The robot's row: as stored where nothing changed, its address and
    /// options updated where they did (a bridge listening elsewhere now, an
    /// arm placed otherwise), new where there is none.
    async fn store_robot(
        &self,
        name: &str,
        kind: &str,
        address: Option<&str>,
        registration: &Registration,
    ) -> Result<silc_storage::Robot, ApiError> {
        let options = serde_json::to_value(registration).expect("a registration serialises");
        Ok(match self.storage.robot_by_name(name).await? {
            Some(r)
                if r.kind == kind
                    && r.address.as_deref() == address
                    && Registration::of(&r) == *registration =>
            {
                r
            }
            Some(r) if r.kind == kind => {
                self.storage
                    .update_robot(r.id, address, Some(&options))
                    .await?
            }
            Some(r) => {
                return Err(ApiError::conflict(
                    "name_taken",
                    format!("a robot named {name:?} exists, of kind {}", r.kind),
                ));
            }
            None => {
                self.storage
                    .insert_robot(name, kind, address, Some(&options))
                    .await?
            }
        })
    }

    /// Opens again the robots this server's cell registered through the
    /// API before it last stopped (a bridge listening where it listened, an
    /// arm placed as it was); one that cannot be opened now (its port
    /// taken, its host gone, its kind unknown here) is said in the log and
    /// left as it is.
    pub async fn restore_robots(self: &Arc<Self>) {
        let rows = match self.storage.robots().await {
            Ok(rows) => rows,
            Err(e) => {
                tracing::error!("the registered robots cannot be read: {e}");
                return;
            }
        };
        for r in rows {
            let registration = Registration::of(&r);
            let here = self.robots.lock().expect("robots lock").contains_key(&r.id);
            if here || !registration.api || registration.cell != self.cell {
                continue;
            }
            let Some(kind) = self.kinds.get(&r.kind).cloned() else {
                tracing::warn!(
                    robot = r.name,
                    "a robot of kind {} is not opened again: this server knows no such kind",
                    r.kind
                );
                continue;
            };
            let options = registration.reopening(&r);
            match self.register_robot(&r.name, kind, options, true).await {
                Ok(_) => tracing::info!(robot = r.name, "registered again, as it was"),
                Err(e) => tracing::warn!(
                    robot = r.name,
                    "not opened again: {} (register it anew under another name, or free what it needs)",
                    e.message
                ),
            }
        }
    }
}

/// What `PATCH /robots/{id}` changes, from the robot's next trial on: the
/// fields of its kind's options that may change (a Franka arm's placement
/// and force dead band). A field left out stays; `null` goes back to the
/// kind's default.
#[derive(Debug, Deserialize, ToSchema)]
#[schema(value_type = Object)]
pub struct RobotPatch(pub serde_json::Map<String, Value>);

#[utoipa::path(get, path = "/api/v1/robots/{id}", params(("id" = i64, Path)),
    responses((status = 200, body = RobotOut), (status = 404, body = ErrorBody)))]
pub async fn get_robot(State(state): AppRef, Path(id): Path<i64>) -> ApiResult<Json<RobotOut>> {
    let row = state.storage.robot(id).await?;
    let elsewhere = if state.drives(id) {
        None
    } else {
        state
            .storage
            .lease_holder(id)
            .await?
            .map(|(holder, _)| holder)
    };
    Ok(Json(robot_out(
        &state,
        row,
        elsewhere,
        &Seen::read(&state).await?,
    )))
}

#[utoipa::path(patch, path = "/api/v1/robots/{id}", params(("id" = i64, Path)), request_body = RobotPatch,
    responses((status = 200, body = RobotOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn update_robot(
    State(state): AppRef,
    Path(id): Path<i64>,
    Body(patch): Body<RobotPatch>,
) -> ApiResult<Json<RobotOut>> {
    let row = state.storage.robot(id).await?;
    let patch = Value::Object(patch.0);
    let changeable = state
        .kinds
        .get(&row.kind)
        .is_some_and(|k| k.patch_schema().is_some());
    if !changeable {
        // The first option asked for, or the body where it asks none.
        let field = patch
            .as_object()
            .and_then(|m| m.keys().next().cloned())
            .unwrap_or_else(|| "body".into());
        return Err(ApiError::invalid(
            field,
            format!(
                "{} has no option to change",
                silc_robot::a_robot_of(&row.kind)
            ),
        ));
    }
    if state
        .running
        .lock()
        .expect("running lock")
        .contains_key(&id)
    {
        return Err(ApiError::conflict(
            "trial_running",
            "a trial runs on this robot: stop it first",
        ));
    }
    // Checked, then stored, then in force: nothing half-way.
    let next = {
        let robots = state.robots.lock().expect("robots lock");
        let slot = robots.get(&id).ok_or_else(|| {
            ApiError::conflict(
                "driven_elsewhere",
                "this server does not drive this robot: change it on the one that does",
            )
        })?;
        slot.handle.plan_change(&patch).map_err(ApiError::from)?
    };
    let stored = Registration::of(&row).with_options(&next);
    let options = serde_json::to_value(&stored).expect("a registration serialises");
    let row = state
        .storage
        .update_robot(id, row.address.as_deref(), Some(&options))
        .await?;
    if let Some(slot) = state.robots.lock().expect("robots lock").get(&id) {
        slot.handle.apply(&next).map_err(ApiError::from)?;
    }
    tracing::info!(robot = row.name, %next, "driven otherwise from its next trial");
    Ok(Json(robot_out(
        &state,
        row,
        None,
        &Seen::read(&state).await?,
    )))
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new()
        .route("/robots", get(list_robots).post(create_robot))
        .route("/robots/{id}", get(get_robot).patch(update_robot))
}
