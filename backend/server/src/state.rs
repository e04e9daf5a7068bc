//! The server's state: the database, the robots it knows, the trials
//! running on them, the live streams, the URDF library, the lab's sweep.

use std::collections::HashMap;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use silc_learner::TrialSample;
use silc_robot::HandInput;
use silc_robot::Pace;
use silc_storage::Storage;
use tokio::sync::broadcast;

/// The server's state, as handlers take it.
pub type AppRef = axum::extract::State<Arc<AppState>>;

/// A message on a session's live stream.
#[derive(Debug, Clone)]
pub enum Live {
    Started {
        trial: i64,
        kind: silc_learner::TrialKind,
    },
    Samples {
        trial: i64,
        samples: Arc<Vec<TrialSample>>,
        /// The message at full rate, serialised once for every client that
        /// takes every sample.
        full_rate: std::sync::OnceLock<Arc<str>>,
        /// When the batch left the control loop (ms since the Unix epoch).
        sent_unix_ms: f64,
    },
    Ended {
        trial: Box<silc_storage::Trial>,
        suggest_accept: bool,
    },
    /// A sweep of the session's: how far it is (0–1), at least every
    /// 250 ms while it runs, and how it ended.
    Sweep {
        sweep: i64,
        status: &'static str,
        progress: f64,
    },
    /// A path of the session's was accepted (by any server of the fleet).
    Accepted { version: i64 },
    /// The session was changed (by any server of the fleet, through any
    /// route): `kind` as its event says it (`parameters`, `obstacle`,
    /// `reset`, `undo`, `trial_discarded`, `demonstration`), `event` its id.
    /// Every client shows the session as it is now.
    Changed { kind: String, event: i64 },
    /// What a robot does now, told to every client whatever session it
    /// shows: it started trial `trial` of session `session_id`
    /// (`running`), or that trial ended and the robot is free.
    Robot {
        robot_id: i64,
        session_id: i64,
        trial: i64,
        running: bool,
    },
    /// An export of one of the session's accepted paths, likewise.
    Export {
        accepted_path: i64,
        status: &'static str,
        progress: f64,
    },
}

/// A robot the server knows: its kind, and the robot opened.
pub struct RobotSlot {
    pub kind: Arc<dyn silc_robot::RobotKind>,
    pub handle: Arc<dyn silc_robot::RobotHandle>,
    /// This server holds the robot's lease: it may drive it.
    pub held: bool,
    /// Until when the lease lets this server drive it (ms since the Unix
    /// epoch; 0: not held): a trial's runner stops at a tick past it.
    pub lease_until_ms: Arc<std::sync::atomic::AtomicU64>,
}

/// A trial in progress on a robot.
pub struct Running {
    pub session_id: i64,
    pub trial: i64,
    pub stop: Arc<AtomicBool>,
    /// For simulated robots: the browser's hand.
    pub hand: Option<Arc<HandInput>>,
    pub force_limit_n: f64,
    /// Who stopped it from another station (`NAME at cell-b`), set before
    /// its stop flag: the trial's end says so.
    pub stopped_by: Arc<std::sync::OnceLock<String>>,
}

pub struct AppState {
    pub storage: Storage,
    pub robots: Mutex<HashMap<i64, RobotSlot>>,
    pub running: Mutex<HashMap<i64, Running>>,
    pub live: Mutex<HashMap<i64, broadcast::Sender<Arc<Live>>>>,
    pub pace: Pace,
    pub runtime: tokio::runtime::Handle,
    pub urdfs: crate::urdf::UrdfLibrary,
    /// The tuning-lab sweep running now.
    pub sweep: SweepSlot,
    /// Exports computed now (CPU-heavy work, off the async workers).
    pub exports: Arc<tokio::sync::Semaphore>,
    /// The server's token, when it has one (`POST /login` checks it).
    pub token: Option<String>,
    /// The robot kinds this server knows.
    pub kinds: silc_robot::Registry,
    /// Who this server is, as its leases name it: its cell, host and
    /// process.
    pub holder: String,
    /// This server's teaching cell (`--cell`), if it has one.
    pub cell: Option<String>,
    /// The database answered the last lease renewal.
    pub database_reachable: AtomicBool,
    /// How long a trial runs on while the database does not answer.
    pub storage_outage_bound: std::time::Duration,
    /// Failed logins per name and address.
    pub throttle: crate::throttle::Throttle,
    /// One edit of a session at a time ([`crate::edits`]).
    pub edits: crate::edits::Edits,
}

/// Messages kept for a slow live client before it lags.
const LIVE_BUFFER: usize = 1024;

/// Now, in ms since the Unix epoch.
pub fn unix_ms() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1e3)
}

/// The sweep running now, and how far it is.
#[derive(Debug, Default)]
pub struct SweepSlot {
    pub(crate) running: Mutex<Option<(i64, Arc<silc_lab::Progress>)>>,
}

impl SweepSlot {
    pub fn progress(&self, id: i64) -> Option<f64> {
        let r = self.running.lock().expect("sweep lock");
        r.as_ref()
            .filter(|(sid, _)| *sid == id)
            .map(|(_, p)| p.fraction())
    }
}

impl AppState {
    /// The live stream of a session.
    pub fn live(&self, session_id: i64) -> broadcast::Sender<Arc<Live>> {
        let mut live = self.live.lock().expect("live lock");
        live.entry(session_id)
            .or_insert_with(|| broadcast::channel(LIVE_BUFFER).0)
            .clone()
    }

    /// Whether the database answered the last lease renewal.
    pub fn database_reachable(&self) -> bool {
        self.database_reachable
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    pub(crate) fn set_database_reachable(&self, up: bool) {
        let was = self
            .database_reachable
            .swap(up, std::sync::atomic::Ordering::Relaxed);
        if was != up {
            if up {
                tracing::info!("the database answers again");
            } else {
                tracing::warn!(
                    "the database does not answer: new trials are refused until it does"
                );
            }
        }
    }

    /// Tells every live client, whatever session it shows, what robot
    /// `robot_id` does now: the live view follows the robot, not the page.
    pub fn tell_robot(&self, robot_id: i64, session_id: i64, trial: i64, running: bool) {
        let msg = Arc::new(Live::Robot {
            robot_id,
            session_id,
            trial,
            running,
        });
        for tx in self.live.lock().expect("live lock").values() {
            let _ = tx.send(Arc::clone(&msg));
        }
    }

    /// Stops the trial running on robot `robot_id` here, if one is: the
    /// runner sees the flag at its next tick (a Franka arm is told at once:
    /// on its way to the start pose the runner does not have it yet). The
    /// session and number of the trial stopped.
    pub fn stop_robot(&self, robot_id: i64) -> Option<(i64, i64)> {
        self.stop_on(robot_id, None)
    }

    /// Stops trial `trial` of session `session_id` on robot `robot_id`, if
    /// that trial runs here, for a person at another station: its end says
    /// `stopped by {by}`. Whether it ran here.
    pub fn stop_for(&self, robot_id: i64, session_id: i64, trial: i64, by: String) -> bool {
        self.stop_on(robot_id, Some(((session_id, trial), by)))
            .is_some()
    }

    fn stop_on(&self, robot_id: i64, only: Option<((i64, i64), String)>) -> Option<(i64, i64)> {
        use std::sync::atomic::Ordering;
        let stopped = {
            let running = self.running.lock().expect("running lock");
            let r = running.get(&robot_id)?;
            if let Some((which, by)) = only {
                if (r.session_id, r.trial) != which {
                    return None;
                }
                // Stopped here already: that stop is the one its end says.
                if !r.stop.load(Ordering::SeqCst) {
                    let _ = r.stopped_by.set(by);
                }
            }
            r.stop.store(true, Ordering::SeqCst);
            (r.session_id, r.trial)
        };
        if let Some(slot) = self.robots.lock().expect("robots lock").get(&robot_id) {
            slot.handle.request_stop();
        }
        Some(stopped)
    }

    /// Where this server is, as a stop made here names it: its cell, or
    /// its holder name where it has none.
    pub fn station(&self) -> &str {
        self.cell.as_deref().unwrap_or(&self.holder)
    }

    /// The robots this server knows.
    pub fn robot_ids(&self) -> Vec<i64> {
        self.robots
            .lock()
            .expect("robots lock")
            .keys()
            .copied()
            .collect()
    }

    /// The robots that run a trial here now.
    pub fn running_robot_ids(&self) -> Vec<i64> {
        self.running
            .lock()
            .expect("running lock")
            .keys()
            .copied()
            .collect()
    }

    /// Whether this server drives robot `id` (holds its lease).
    pub fn drives(&self, id: i64) -> bool {
        self.robots
            .lock()
            .expect("robots lock")
            .get(&id)
            .is_some_and(|s| s.held)
    }

    /// Whether session `id` has a live client here.
    pub fn has_live_clients(&self, id: i64) -> bool {
        self.live
            .lock()
            .expect("live lock")
            .get(&id)
            .is_some_and(|tx| tx.receiver_count() > 0)
    }

    /// Whether a trial of session `id` is running.
    pub fn session_busy(&self, id: i64) -> bool {
        self.running
            .lock()
            .expect("running lock")
            .values()
            .any(|r| r.session_id == id)
    }
}
