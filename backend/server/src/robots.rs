//! `/robots`: the robots a server drives, registered from the command line
//! or the API; a bridge robot's listener for its driver.

use std::sync::{Arc, Mutex};

use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::get;
use serde::{Deserialize, Serialize};
use silc_robot::{BridgeConfig, BridgeListener};
use utoipa::ToSchema;

pub use silc_robot::RobotSpec;

use crate::error::{ApiError, ApiResult, Body, ErrorBody};
use crate::state::{AppRef, AppState, BridgeCell, BridgeSlot, RobotSlot};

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
    /// A trial runs on it now (on this server).
    pub busy: bool,
    /// This server drives it (it is registered here and holds its lease):
    /// its sessions' trials start here.
    pub driven_here: bool,
    /// In a fleet, the server that drives it when it is not this one (its
    /// cell, host and process); null when this server does, or nobody.
    pub driven_by: Option<String>,
    pub created_at: String,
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
}

/// The most robots one server registers (one server per cell; a fleet
/// shares a database, not a server).
pub const MAX_ROBOTS: usize = 64;

/// Where a bridge robot listens when the client does not say.
pub const DEFAULT_BRIDGE_ADDRESS: &str = "127.0.0.1:0";

impl RobotIn {
    /// Its name and what it is.
    fn into_parts(self) -> (String, RobotSpec) {
        match self {
            Self::Sim { name } => (name, RobotSpec::Sim),
            Self::Arm { name } => (name, RobotSpec::Arm),
            Self::Bridge { name, address } => (
                name,
                RobotSpec::Bridge(address.unwrap_or_else(|| DEFAULT_BRIDGE_ADDRESS.to_owned())),
            ),
        }
    }
}

fn robot_out(state: &AppState, r: silc_storage::Robot, driven_by: Option<String>) -> RobotOut {
    let robots = state.robots.lock().expect("robots lock");
    let slot = robots.get(&r.id);
    let connected = match slot.and_then(|s| s.bridge.as_ref()) {
        Some(cell) => cell.lock().expect("bridge lock").connected(),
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
        driven_here: slot.is_some_and(|s| s.held),
        driven_by,
        created_at: r.created_at,
    }
}

#[utoipa::path(get, path = "/api/v1/robots", responses((status = 200, body = Vec<RobotOut>)))]
pub async fn list_robots(State(state): AppRef) -> ApiResult<Json<Vec<RobotOut>>> {
    let rows = state.storage.robots().await?;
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
        out.push(robot_out(&state, r, elsewhere));
    }
    Ok(Json(out))
}

#[utoipa::path(post, path = "/api/v1/robots", request_body = RobotIn,
    responses((status = 201, body = RobotOut), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_robot(
    State(state): AppRef,
    Body(input): Body<RobotIn>,
) -> ApiResult<(StatusCode, Json<RobotOut>)> {
    let (name, spec) = input.into_parts();
    let name = crate::json::check_name(&name, 64)?;
    if state.storage.robot_by_name(name).await?.is_some() {
        return Err(ApiError::conflict(format!("a robot named {name:?} exists")));
    }
    // Each robot holds its slot (a bridge robot two threads and a socket)
    // for as long as the server runs.
    if state.robots.lock().expect("robots lock").len() >= MAX_ROBOTS {
        return Err(ApiError::conflict(format!(
            "this server drives at most {MAX_ROBOTS} robots, and has as many"
        )));
    }
    let row = state.register_robot(name, &spec).await?;
    Ok((StatusCode::CREATED, Json(robot_out(&state, row, None))))
}

impl AppState {
    /// Registers a robot (and for a bridge, starts listening for its
    /// driver). Returns its row.
    ///
    /// # Errors
    /// A duplicate name, an address that cannot be bound.
    pub async fn register_robot(
        self: &Arc<Self>,
        name: &str,
        spec: &RobotSpec,
    ) -> Result<silc_storage::Robot, ApiError> {
        let address = match spec {
            RobotSpec::Bridge(a) => Some(a.as_str()),
            _ => None,
        };
        // Listen first: an address that cannot be bound stores nothing.
        let bridge = match spec {
            RobotSpec::Bridge(addr) => Some(listen_for_driver(name, addr, self.token.clone())?),
            _ => None,
        };
        let row = match self.storage.robot_by_name(name).await? {
            Some(r) if r.kind == spec.kind() && r.address.as_deref() == address => r,
            // The same robot, its bridge listening elsewhere now.
            Some(r) if r.kind == spec.kind() => {
                self.storage.set_robot_address(r.id, address).await?
            }
            Some(r) => {
                return Err(ApiError::conflict(format!(
                    "a robot named {name:?} exists, of kind {}",
                    r.kind
                )));
            }
            None => {
                self.storage
                    .insert_robot(name, spec.kind(), address)
                    .await?
            }
        };
        let (bridge, bridge_addr) = bridge.unzip();
        let slot = RobotSlot {
            kind: spec.kind().into(),
            bridge,
            bridge_addr,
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

/// Listens at `addr` for a bridge robot's driver, on a thread of its own;
/// returns the cell the connected driver waits in and the bound address.
///
/// # Errors
/// The address cannot be bound (422, naming `address`), no thread.
fn listen_for_driver(
    name: &str,
    addr: &str,
    key: Option<String>,
) -> Result<(BridgeCell, String), ApiError> {
    let config = BridgeConfig {
        key,
        ..BridgeConfig::default()
    };
    let listener = BridgeListener::bind(addr, config)
        .map_err(|e| ApiError::invalid("address", format!("cannot listen at {addr}: {e}")))?;
    let bound = listener
        .local_addr()
        .map_or_else(|_| addr.to_owned(), |a| a.to_string());
    tracing::info!(robot = name, "listening for the robot's driver at {bound}");
    let cell: BridgeCell = Arc::new(Mutex::new(BridgeSlot::default()));
    let held = Arc::clone(&cell);
    std::thread::Builder::new()
        .name("silc-bridge".into())
        .spawn(move || {
            loop {
                match listener.accept() {
                    Ok(robot) => {
                        let mut slot = held.lock().expect("bridge lock");
                        // One driver per robot: a second is refused while
                        // the first lives, in a trial or waiting.
                        if slot.in_trial {
                            tracing::warn!(
                                "robot driver {} refused: a trial runs on this robot",
                                robot.peer()
                            );
                            robot.refuse("another driver is in a trial on this robot");
                            continue;
                        }
                        if let Some(first) = slot.idle.as_mut()
                            && first.check_idle().is_ok()
                        {
                            tracing::warn!(
                                "robot driver {} refused: {} drives this robot",
                                robot.peer(),
                                first.peer()
                            );
                            robot.refuse("another driver is connected for this robot");
                            continue;
                        }
                        tracing::info!("robot driver {} connected", robot.peer());
                        slot.idle = Some(robot);
                    }
                    Err(e) => {
                        tracing::error!("bridge listener failed: {e}");
                        return;
                    }
                }
            }
        })
        .map_err(|e| ApiError::internal(e.to_string()))?;
    watch_idle_driver(Arc::clone(&cell))?;
    Ok((cell, bound))
}

/// How often an idle driver's link is looked at.
const IDLE_CHECK: std::time::Duration = std::time::Duration::from_millis(20);

/// Reads an idle driver's heartbeats on a thread of its own: a driver that
/// died or went silent between trials is marked disconnected within the
/// link timeout (past one heartbeat), not found out by the next trial.
fn watch_idle_driver(cell: BridgeCell) -> Result<(), ApiError> {
    std::thread::Builder::new()
        .name("silc-bridge-watch".into())
        .spawn(move || {
            // The server keeps the cell as long as the robot is registered.
            while Arc::strong_count(&cell) > 1 {
                {
                    let mut slot = cell.lock().expect("bridge lock");
                    if let Some(robot) = slot.idle.as_mut()
                        && let Err(e) = robot.check_idle()
                    {
                        tracing::warn!("robot driver {} lost while idle: {e}", robot.peer());
                        slot.idle = None;
                    }
                }
                std::thread::sleep(IDLE_CHECK);
            }
        })
        .map_err(|e| ApiError::internal(e.to_string()))?;
    Ok(())
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new().route("/robots", get(list_robots).post(create_robot))
}
