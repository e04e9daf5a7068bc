//! The `bridge` kind: a real robot whose driver connects to a listener of
//! ours ([`docs/bridge.md`]), one driver at a time, its heartbeats read
//! while no trial has it.

use std::sync::{Arc, Mutex};

use serde_json::{Value, json};

use crate::adapter::{Robot, RobotInfo, RobotLimits, State, TrialPlan};
use crate::bridge::{BridgeConfig, BridgeListener, BridgeRobot};
use crate::error::RobotError;
use crate::kind::{
    KindError, Lending, Link, LinkState, OpenEnv, RobotHandle, RobotKind, address_options,
    options_of, schema_of,
};

/// Where a bridge robot listens when its options do not say.
pub const DEFAULT_BRIDGE_ADDRESS: &str = "127.0.0.1:0";

/// A bridge robot's options.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BridgeOptions {
    /// `HOST:PORT` to listen at for the driver; default `127.0.0.1:0`
    /// (loopback, a free port: the answer says which). Off loopback only
    /// with a token.
    #[schema(pattern = r"^\S+:[0-9]{1,5}$")]
    #[serde(default)]
    pub address: Option<String>,
}

/// The `bridge` kind.
#[derive(Debug, Clone, Copy, Default)]
pub struct BridgeKind;

impl RobotKind for BridgeKind {
    fn name(&self) -> &'static str {
        "bridge"
    }
    fn summary(&self) -> &'static str {
        "A real robot over the bridge: its driver connects to the address the server listens at."
    }
    fn options_schema(&self) -> Value {
        schema_of::<BridgeOptions>()
    }
    fn options_from_cli(&self, address: Option<&str>) -> Result<Value, KindError> {
        address_options(
            address,
            "a bridge robot listens at an address: bridge:HOST:PORT",
        )
    }
    fn check_options(&self, options: &Value) -> Result<Value, KindError> {
        let mut o: BridgeOptions = options_of(options)?;
        let address = o
            .address
            .get_or_insert_with(|| DEFAULT_BRIDGE_ADDRESS.to_owned());
        if address.is_empty() || address.len() > 255 || address.contains(char::is_whitespace) {
            return Err(KindError::invalid(
                "address",
                "HOST:PORT, at most 255 characters",
            ));
        }
        Ok(serde_json::to_value(o).unwrap_or(Value::Null))
    }
    fn open(
        &self,
        name: &str,
        options: &Value,
        env: &OpenEnv,
    ) -> Result<Box<dyn RobotHandle>, KindError> {
        let o: BridgeOptions = options_of(options)?;
        let addr = o.address.as_deref().unwrap_or(DEFAULT_BRIDGE_ADDRESS);
        let (cell, bound) = listen_for_driver(name, addr, env.key.clone())?;
        Ok(Box::new(BridgeHandle { cell, bound }))
    }
}

/// A bridge robot's driver: waiting between trials, or lent to one.
#[derive(Default)]
struct BridgeSlot {
    /// The connected driver while no trial has it.
    idle: Option<BridgeRobot>,
    /// A trial has the driver: another driver is refused meanwhile, and
    /// the driver comes back here when the trial ends.
    in_trial: bool,
}

type BridgeCell = Arc<Mutex<BridgeSlot>>;

/// An opened bridge robot: where it listens, the driver's slot.
struct BridgeHandle {
    cell: BridgeCell,
    bound: String,
}

fn no_driver() -> KindError {
    KindError::Refused("no robot driver is connected to this robot's bridge".into())
}

impl RobotHandle for BridgeHandle {
    fn address(&self) -> Option<String> {
        Some(self.bound.clone())
    }
    fn options(&self) -> Value {
        json!({ "address": self.bound })
    }
    fn connected(&self) -> bool {
        let slot = self.cell.lock().expect("bridge lock");
        slot.in_trial || slot.idle.is_some()
    }
    fn link(&self) -> Link {
        let at = &self.bound;
        if self.connected() {
            Link {
                text: "driver connected".into(),
                state: LinkState::Connected,
                title: format!("The robot's driver is connected to {at}"),
            }
        } else {
            Link {
                text: "driver not connected".into(),
                state: LinkState::Disconnected,
                title: format!("The robot's driver has not connected to {at}"),
            }
        }
    }
    fn waiting(&self) -> Option<String> {
        Some(format!("listening for a robot driver at {}", self.bound))
    }
    fn declared_limits(&self) -> Option<RobotLimits> {
        let slot = self.cell.lock().expect("bridge lock");
        slot.idle.as_ref().map(|r| r.info().limits)
    }
    fn ready(&self) -> Result<Option<f64>, KindError> {
        let slot = self.cell.lock().expect("bridge lock");
        let driver = slot.idle.as_ref().ok_or_else(no_driver)?;
        Ok(Some(driver.info().rate_hz))
    }
    fn lend(&self, _: &Lending<'_>) -> Result<Box<dyn Robot + Send>, KindError> {
        let mut slot = self.cell.lock().expect("bridge lock");
        let robot = slot.idle.take().ok_or_else(no_driver)?;
        slot.in_trial = true;
        Ok(Box::new(LentDriver {
            robot: Some(robot),
            cell: Arc::clone(&self.cell),
        }))
    }
}

/// A driver lent to a trial: back in its slot when the trial drops it (if
/// its link still lives).
struct LentDriver {
    robot: Option<BridgeRobot>,
    cell: BridgeCell,
}

impl LentDriver {
    fn robot(&self) -> &BridgeRobot {
        self.robot.as_ref().expect("a lent driver until dropped")
    }
    fn robot_mut(&mut self) -> &mut BridgeRobot {
        self.robot.as_mut().expect("a lent driver until dropped")
    }
}

impl Drop for LentDriver {
    fn drop(&mut self) {
        if let Ok(mut slot) = self.cell.lock() {
            slot.in_trial = false;
            if slot.idle.is_none() {
                slot.idle = self.robot.take().filter(BridgeRobot::connected);
            }
        }
    }
}

impl Robot for LentDriver {
    fn info(&self) -> &RobotInfo {
        self.robot().info()
    }
    fn start_trial(&mut self, plan: &TrialPlan) -> Result<(), RobotError> {
        self.robot_mut().start_trial(plan)
    }
    fn read_state(&mut self, state: &mut State) -> Result<(), RobotError> {
        self.robot_mut().read_state(state)
    }
    fn send_reference(&mut self, reference: &mut [f64]) -> Result<(), RobotError> {
        self.robot_mut().send_reference(reference)
    }
    fn hold(&mut self) -> Result<(), RobotError> {
        self.robot_mut().hold()
    }
    fn end_trial(&mut self, completed: bool) -> Result<(), RobotError> {
        self.robot_mut().end_trial(completed)
    }
}

/// Listens at `addr` for a bridge robot's driver, on a thread of its own;
/// returns the cell the connected driver waits in and the bound address.
fn listen_for_driver(
    name: &str,
    addr: &str,
    key: Option<String>,
) -> Result<(BridgeCell, String), KindError> {
    let config = BridgeConfig {
        key,
        ..BridgeConfig::default()
    };
    let listener = BridgeListener::bind(addr, config)
        .map_err(|e| KindError::invalid("address", format!("cannot listen at {addr}: {e}")))?;
    let bound = listener
        .local_addr()
        .map_or_else(|_| addr.to_owned(), |a| a.to_string());
    tracing::info!(robot = name, "listening for the robot's driver at {bound}");
    let cell: BridgeCell = Arc::new(Mutex::new(BridgeSlot::default()));
    let held = Arc::clone(&cell);
    std::thread::Builder::new()
        .name("silc-bridge".into())
        .spawn(move || accept_drivers(&listener, &held))
        .map_err(|e| KindError::Failed(e.to_string()))?;
    watch_idle_driver(Arc::clone(&cell))?;
    Ok((cell, bound))
}

/// Takes each driver that connects into the slot: one driver per robot, a
/// second refused while the first lives, in a trial or waiting.
fn accept_drivers(listener: &BridgeListener, cell: &BridgeCell) {
    loop {
        match listener.accept() {
            Ok(robot) => {
                let mut slot = cell.lock().expect("bridge lock");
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
}

/// How often an idle driver's link is looked at.
const IDLE_CHECK: std::time::Duration = std::time::Duration::from_millis(20);

/// Reads an idle driver's heartbeats on a thread of its own: a driver that
/// died or went silent between trials is marked disconnected within the
/// link timeout (past one heartbeat), not found out by the next trial.
fn watch_idle_driver(cell: BridgeCell) -> Result<(), KindError> {
    std::thread::Builder::new()
        .name("silc-bridge-watch".into())
        .spawn(move || {
            // The handle keeps the cell as long as the robot is registered.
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
        .map_err(|e| KindError::Failed(e.to_string()))?;
    Ok(())
}
