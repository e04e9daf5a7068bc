//! A bridge robot's listener: where its driver connects, one driver at a
//! time, its heartbeats read while no trial has it.

use std::sync::{Arc, Mutex};

use silc_robot::{BridgeConfig, BridgeListener};

use crate::error::ApiError;
use crate::state::{BridgeCell, BridgeSlot};

/// Listens at `addr` for a bridge robot's driver, on a thread of its own;
/// returns the cell the connected driver waits in and the bound address.
///
/// # Errors
/// The address cannot be bound (422, naming `address`), no thread.
pub fn listen_for_driver(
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
