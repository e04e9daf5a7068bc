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

use silc_franka::FrankaOptions;
pub use silc_robot::RobotSpec;

use crate::error::{ApiError, ApiResult, Body, ErrorBody};
use crate::state::{AppRef, AppState, RobotSlot};

/// A robot.
#[derive(Debug, Serialize, ToSchema)]
pub struct RobotOut {
    pub id: i64,
    pub name: String,
    /// `sim`, `arm`, `bridge` or `franka`.
    pub kind: String,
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
    pub created_at: String,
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
    /// A Franka arm's placement (none: centred).
    #[serde(default)]
    pub placement: Option<silc_franka::Placement>,
    /// A Franka arm's force dead band (N).
    #[serde(default)]
    pub force_deadband_n: Option<f64>,
}

impl Registration {
    fn of(row: &silc_storage::Robot) -> Self {
        row.options
            .clone()
            .and_then(|v| serde_json::from_value(v).ok())
            .unwrap_or_default()
    }
}

/// Registers a robot: a simulated one, or a real one whose driver
/// connects to its bridge.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum RobotIn {
    /// The ideal simulated robot.
    Sim {
        /// 1 to 64 characters, not only spaces, no control characters.
        #[schema(
            min_length = 1,
            max_length = 64,
            pattern = r"^[^\u0000-\u001F\u007F]*[^\s\u0000-\u001F\u007F][^\u0000-\u001F\u007F]*$"
        )]
        name: String,
    },
    /// The simulated two-link arm.
    Arm {
        /// 1 to 64 characters, not only spaces, no control characters.
        #[schema(
            min_length = 1,
            max_length = 64,
            pattern = r"^[^\u0000-\u001F\u007F]*[^\s\u0000-\u001F\u007F][^\u0000-\u001F\u007F]*$"
        )]
        name: String,
    },
    /// A real robot over the bridge.
    Bridge {
        /// 1 to 64 characters, not only spaces, no control characters.
        #[schema(
            min_length = 1,
            max_length = 64,
            pattern = r"^[^\u0000-\u001F\u007F]*[^\s\u0000-\u001F\u007F][^\u0000-\u001F\u007F]*$"
        )]
        name: String,
        /// `HOST:PORT` to listen at for the driver; default `127.0.0.1:0`
        /// (loopback, a free port: the answer says which). Off loopback
        /// only with a token.
        #[schema(pattern = r"^\S+:[0-9]{1,5}$")]
        address: Option<String>,
    },
    /// A Franka arm (FR3, FER) over its own protocol, FCI: the server
    /// connects to it (and again whenever the connection is lost).
    Franka {
        /// 1 to 64 characters, not only spaces, no control characters.
        #[schema(
            min_length = 1,
            max_length = 64,
            pattern = r"^[^\u0000-\u001F\u007F]*[^\s\u0000-\u001F\u007F][^\u0000-\u001F\u007F]*$"
        )]
        name: String,
        /// The arm's FCI address, `HOST` or `HOST:PORT` (port 1337 when
        /// none is given).
        #[schema(min_length = 1, max_length = 255, pattern = r"^[^\s/]+$")]
        address: String,
        /// Where session paths lie in the arm's base frame; default: each
        /// path centred in front of the arm, its normal up.
        placement: Option<PlacementIn>,
        /// Forces within this of zero count as none (N, 0 to 20; default
        /// 0.3): the arm's estimate is noisy.
        #[schema(minimum = 0, maximum = 20)]
        force_deadband_n: Option<f64>,
    },
}

/// A path frame in a robot's base frame: the path's point `p` goes to
/// `R·p + translation`, `R` from roll, pitch, yaw about x, y, z (the
/// export's frame parameters).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlacementIn {
    /// Metres, each within 10 m of the base.
    pub translation_m: [f64; 3],
    /// Radians, each within a turn (±2π).
    pub rotation_rpy_rad: [f64; 3],
}

impl From<silc_franka::Placement> for PlacementIn {
    fn from(p: silc_franka::Placement) -> Self {
        Self {
            translation_m: p.translation_m,
            rotation_rpy_rad: p.rotation_rpy_rad,
        }
    }
}

impl From<PlacementIn> for silc_franka::Placement {
    fn from(p: PlacementIn) -> Self {
        Self {
            translation_m: p.translation_m,
            rotation_rpy_rad: p.rotation_rpy_rad,
        }
    }
}

/// The most robots one server registers (one server per cell; a fleet
/// shares a database, not a server).
pub const MAX_ROBOTS: usize = 64;

/// Where a bridge robot listens when the client does not say.
pub const DEFAULT_BRIDGE_ADDRESS: &str = "127.0.0.1:0";

impl RobotIn {
    /// Its name, what it is, and how a Franka arm is driven (`defaults`
    /// with what the request set).
    fn into_parts(self, defaults: &FrankaOptions) -> (String, RobotSpec, FrankaOptions) {
        match self {
            Self::Sim { name } => (name, RobotSpec::Sim, defaults.clone()),
            Self::Arm { name } => (name, RobotSpec::Arm, defaults.clone()),
            Self::Bridge { name, address } => (
                name,
                RobotSpec::Bridge(address.unwrap_or_else(|| DEFAULT_BRIDGE_ADDRESS.to_owned())),
                defaults.clone(),
            ),
            Self::Franka {
                name,
                address,
                placement,
                force_deadband_n,
            } => (
                name,
                RobotSpec::Franka(address),
                FrankaOptions {
                    placement: placement.map(Into::into).or(defaults.placement),
                    force_deadband_n: force_deadband_n.unwrap_or(defaults.force_deadband_n),
                    ..defaults.clone()
                },
            ),
        }
    }
}

fn robot_out(
    state: &AppState,
    r: silc_storage::Robot,
    driven_by: Option<String>,
    stored: &[silc_storage::RunningTrial],
) -> RobotOut {
    let running = crate::activity::running_on(state, r.id, driven_by.is_some(), stored);
    let robots = state.robots.lock().expect("robots lock");
    let slot = robots.get(&r.id);
    let franka = slot.and_then(|s| s.franka.as_ref());
    let connected = match (slot.and_then(|s| s.bridge.as_ref()), franka) {
        (Some(cell), _) => cell.lock().expect("bridge lock").connected(),
        (None, Some(arm)) => arm.connected(),
        (None, None) => slot.is_some(),
    };
    let status = franka.and_then(|arm| {
        if arm.connected() {
            arm.mode()
        } else {
            arm.last_error()
        }
    });
    let busy = state
        .running
        .lock()
        .expect("running lock")
        .contains_key(&r.id);
    let registration = Registration::of(&r);
    RobotOut {
        id: r.id,
        name: r.name,
        kind: r.kind,
        address: slot.and_then(|s| s.bridge_addr.clone()).or(r.address),
        connected: connected || busy,
        status,
        busy,
        driven_here: slot.is_some_and(|s| s.held),
        driven_by,
        placement: registration.placement.map(Into::into),
        force_deadband_n: registration.force_deadband_n,
        running,
        created_at: r.created_at,
    }
}

#[utoipa::path(get, path = "/api/v1/robots", responses((status = 200, body = Vec<RobotOut>)))]
pub async fn list_robots(State(state): AppRef) -> ApiResult<Json<Vec<RobotOut>>> {
    let rows = state.storage.robots().await?;
    let stored = state.storage.running_trials().await?;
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
        out.push(robot_out(&state, r, elsewhere, &stored));
    }
    Ok(Json(out))
}

#[utoipa::path(post, path = "/api/v1/robots", request_body = RobotIn,
    responses((status = 201, body = RobotOut), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_robot(
    State(state): AppRef,
    Body(input): Body<RobotIn>,
) -> ApiResult<(StatusCode, Json<RobotOut>)> {
    let (name, spec, franka) = input.into_parts(&state.franka);
    let name = crate::json::check_name(&name, 64)?;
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
        if here || elsewhere.is_some() || r.kind != spec.kind() {
            return Err(ApiError::conflict(format!("a robot named {name:?} exists")));
        }
    }
    // Each robot holds its slot (a bridge robot two threads and a socket)
    // for as long as the server runs.
    if state.robots.lock().expect("robots lock").len() >= MAX_ROBOTS {
        return Err(ApiError::conflict(format!(
            "this server drives at most {MAX_ROBOTS} robots, and has as many"
        )));
    }
    let row = state.register_robot(name, &spec, &franka, true).await?;
    Ok((StatusCode::CREATED, Json(robot_out(&state, row, None, &[]))))
}

impl AppState {
    /// Registers a robot (and for a bridge, starts listening for its
    /// driver), through the API (`api`) or from the command line. Returns
    /// its row.
    ///
    /// # Errors
    /// A duplicate name, an address that cannot be bound, an arm that is
    /// this server's already or whose host does not resolve.
    pub async fn register_robot(
        self: &Arc<Self>,
        name: &str,
        spec: &RobotSpec,
        franka: &FrankaOptions,
        api: bool,
    ) -> Result<silc_storage::Robot, ApiError> {
        // Listen first: an address that cannot be bound stores nothing.
        let bridge = match spec {
            RobotSpec::Bridge(addr) => Some(crate::listener::listen_for_driver(
                name,
                addr,
                self.token.clone(),
            )?),
            _ => None,
        };
        // An arm's address and options checked before anything is stored;
        // it is connected to from now on, whether it answers yet or not.
        let arm = match spec {
            RobotSpec::Franka(addr) => {
                // One robot per arm: a second connection to it would wait
                // in the arm's queue, and take it over from the first.
                let address = silc_franka::parse_address(addr)
                    .map_err(|m| ApiError::invalid("address", m))?;
                let ours = resolve(&address).await?;
                let others: Vec<(i64, String)> = self
                    .robots
                    .lock()
                    .expect("robots lock")
                    .iter()
                    .filter_map(|(id, s)| Some((*id, s.franka.as_ref()?.address().to_owned())))
                    .collect();
                for (other, at) in others {
                    // The same arm by another name (`localhost` and
                    // `127.0.0.1`): compared where they lead.
                    let same = at == address
                        || resolve(&at)
                            .await
                            .is_ok_and(|theirs| same_arm(&ours, &theirs));
                    if same {
                        let other = self.storage.robot(other).await?.name;
                        return Err(ApiError::conflict(format!(
                            "the robot {other:?} of this server is the arm at {address} already (as {at})"
                        )));
                    }
                }
                Some(silc_franka::FrankaArm::open(addr, franka.clone())?)
            }
            _ => None,
        };
        // A bridge's address is where it listens (the port bound for `:0`):
        // where its driver connects, again after a restart.
        let address = arm
            .as_ref()
            .map(|a| a.address())
            .or(bridge.as_ref().map(|(_, bound)| bound.as_str()))
            .or(spec.address());
        let registration = Registration {
            api,
            cell: self.cell.clone(),
            placement: arm.as_ref().and(franka.placement),
            force_deadband_n: arm.as_ref().map(|_| franka.force_deadband_n),
        };
        let options = serde_json::to_value(&registration).expect("a registration serialises");
        let row = match self.storage.robot_by_name(name).await? {
            Some(r)
                if r.kind == spec.kind()
                    && r.address.as_deref() == address
                    && Registration::of(&r) == registration =>
            {
                r
            }
            // The same robot, its bridge listening elsewhere now, or the
            // arm placed otherwise.
            Some(r) if r.kind == spec.kind() => {
                self.storage
                    .update_robot(r.id, address, Some(&options))
                    .await?
            }
            Some(r) => {
                return Err(ApiError::conflict(format!(
                    "a robot named {name:?} exists, of kind {}",
                    r.kind
                )));
            }
            None => {
                self.storage
                    .insert_robot(name, spec.kind(), address, Some(&options))
                    .await?
            }
        };
        let (bridge, bridge_addr) = bridge.unzip();
        let slot = RobotSlot {
            kind: spec.kind().into(),
            bridge,
            bridge_addr,
            franka: arm,
            held: false,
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
}

impl AppState {
    /// Opens again the robots this server's cell registered through the
    /// API before it last stopped (a bridge listening where it listened, an
    /// arm placed as it was); one that cannot be opened now (its port
    /// taken, its host gone) is said in the log and left as it is.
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
            let address = r.address.clone().unwrap_or_default();
            let spec = match r.kind.as_str() {
                "sim" => RobotSpec::Sim,
                "arm" => RobotSpec::Arm,
                "bridge" => RobotSpec::Bridge(address),
                "franka" => RobotSpec::Franka(address),
                other => {
                    tracing::warn!(
                        robot = r.name,
                        "a robot of kind {other} is not opened again"
                    );
                    continue;
                }
            };
            let franka = FrankaOptions {
                placement: registration.placement,
                force_deadband_n: registration
                    .force_deadband_n
                    .unwrap_or(self.franka.force_deadband_n),
                ..self.franka.clone()
            };
            match self.register_robot(&r.name, &spec, &franka, true).await {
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

/// Whether two arms' resolved addresses lead to one arm: an address in
/// common, or this machine's loopback at one port (`127.0.0.1`, `[::1]`,
/// `127.0.0.2`: a simulator; a real arm is never on loopback).
fn same_arm(ours: &[std::net::SocketAddr], theirs: &[std::net::SocketAddr]) -> bool {
    ours.iter().any(|a| {
        theirs.iter().any(|b| {
            a == b || (a.ip().is_loopback() && b.ip().is_loopback() && a.port() == b.port())
        })
    })
}

/// How long a Franka arm's host name may take to resolve.
const RESOLVE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(3);

/// Where an arm's `HOST:PORT` leads (the host name looked up).
///
/// # Errors
/// It does not resolve, or not in time (422, naming `address`).
async fn resolve(address: &str) -> Result<Vec<std::net::SocketAddr>, ApiError> {
    let found = tokio::time::timeout(RESOLVE_TIMEOUT, tokio::net::lookup_host(address))
        .await
        .map_err(|_| {
            ApiError::invalid(
                "address",
                format!(
                    "{address} did not resolve within {} s",
                    RESOLVE_TIMEOUT.as_secs()
                ),
            )
        })?
        .map_err(|e| ApiError::invalid("address", format!("{address} does not resolve: {e}")))?;
    Ok(found.collect())
}

/// Changes how a Franka arm is driven, from its next trial on: where paths
/// lie in its base frame, how its force estimate is read. A field left out
/// stays; `"placement": null` centres each path again.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotPatch {
    /// The path frame in the arm's base frame; null: each path centred in
    /// front of the arm, its normal up.
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<PlacementIn>, nullable)]
    pub placement: Option<Option<PlacementIn>>,
    /// Forces within this of zero count as none (N, 0 to 20).
    #[schema(minimum = 0, maximum = 20)]
    pub force_deadband_n: Option<f64>,
}

/// A field that is there (`null` included) as `Some`, one left out as `None`.
fn present<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    T::deserialize(d).map(Some)
}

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
    let stored = state.storage.running_trials().await?;
    Ok(Json(robot_out(&state, row, elsewhere, &stored)))
}

#[utoipa::path(patch, path = "/api/v1/robots/{id}", params(("id" = i64, Path)), request_body = RobotPatch,
    responses((status = 200, body = RobotOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn update_robot(
    State(state): AppRef,
    Path(id): Path<i64>,
    Body(patch): Body<RobotPatch>,
) -> ApiResult<Json<RobotOut>> {
    let row = state.storage.robot(id).await?;
    if row.kind != "franka" {
        let field = if patch.placement.is_some() {
            "placement"
        } else {
            "force_deadband_n"
        };
        return Err(ApiError::invalid(
            field,
            format!(
                "a {} robot has no placement or force dead band to change",
                row.kind
            ),
        ));
    }
    let arm = {
        let robots = state.robots.lock().expect("robots lock");
        robots.get(&id).and_then(|slot| slot.franka.clone())
    }
    .ok_or_else(|| {
        ApiError::conflict("this server does not drive this arm: change it on the one that does")
    })?;
    if state
        .running
        .lock()
        .expect("running lock")
        .contains_key(&id)
    {
        return Err(ApiError::conflict(
            "a trial runs on this arm: stop it first",
        ));
    }
    let now = arm.driving();
    let next = silc_franka::Driving {
        placement: patch.placement.map_or(now.placement, |p| p.map(Into::into)),
        force_deadband_n: patch.force_deadband_n.unwrap_or(now.force_deadband_n),
    };
    // Checked, then stored, then in force: nothing half-way.
    arm.check_driving(next)?;
    let registration = Registration {
        placement: next.placement,
        force_deadband_n: Some(next.force_deadband_n),
        ..Registration::of(&row)
    };
    let options = serde_json::to_value(&registration).expect("a registration serialises");
    let row = state
        .storage
        .update_robot(id, row.address.as_deref(), Some(&options))
        .await?;
    arm.set_driving(next)?;
    tracing::info!(
        robot = row.name,
        ?next,
        "the arm is driven otherwise from its next trial"
    );
    let stored = state.storage.running_trials().await?;
    Ok(Json(robot_out(&state, row, None, &stored)))
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new()
        .route("/robots", get(list_robots).post(create_robot))
        .route("/robots/{id}", get(get_robot).patch(update_robot))
}
