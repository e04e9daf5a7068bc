//! The server's state: the database, the robots, the trials running on
//! them, and the live streams. Trials run on real-time threads of their
//! own; a writer thread per trial stores its samples in batches.

use std::collections::HashMap;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc::{Receiver, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use silc_learner::{Profile, SpatialFunction};
use silc_robot::{
    BridgeConfig, BridgeListener, BridgeRobot, Event, Guarded, HandInput, Outputs, Pace, Robot,
    Runner, SafetyConfig, SimRobot, TrialReport, TrialSample, TrialSpec, TrialStatus,
};
use silc_sim::method::Controller;
use silc_sim::{ArmSpec, EnvironmentSpec, Method, Obstacle, Prepared, RunOptions, ScenarioConfig};
use silc_storage::{Storage, TrialEnd};
use tokio::sync::broadcast;

use crate::error::ApiError;

/// A message on a session's live stream.
#[derive(Debug, Clone)]
pub enum Live {
    Started {
        trial: i64,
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
}

/// A robot the server knows.
pub struct RobotSlot {
    pub kind: String,
    /// A bridge robot's driver, while connected and not in a trial.
    pub bridge: Option<Arc<Mutex<Option<BridgeRobot>>>>,
    pub bridge_addr: Option<String>,
}

/// A trial in progress on a robot.
pub struct Running {
    pub session_id: i64,
    pub trial: i64,
    pub stop: Arc<AtomicBool>,
    /// For simulated robots: the browser's hand.
    pub hand: Option<Arc<HandInput>>,
    pub force_limit_n: f64,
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
    pub sweep: crate::sweeps::SweepSlot,
}

/// Messages kept for a slow live client before it lags.
const LIVE_BUFFER: usize = 1024;
/// Samples are stored at least this often while a trial runs.
const STORE_EVERY: Duration = Duration::from_millis(250);

/// What `--robot` and `POST /robots` register.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotSpec {
    Sim,
    Arm,
    Bridge(String),
}

impl RobotSpec {
    /// Parses `sim`, `arm` or `bridge:ADDR`.
    ///
    /// # Errors
    /// Anything else.
    pub fn parse(text: &str) -> Result<Self, String> {
        match text {
            "sim" => Ok(Self::Sim),
            "arm" => Ok(Self::Arm),
            t => match t.strip_prefix("bridge:") {
                Some(a) if !a.is_empty() => Ok(Self::Bridge(a.to_owned())),
                _ => Err(format!("{t:?} is none of sim, arm, bridge:ADDR")),
            },
        }
    }

    pub fn kind(&self) -> &'static str {
        match self {
            Self::Sim => "sim",
            Self::Arm => "arm",
            Self::Bridge(_) => "bridge",
        }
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
        let row = match self.storage.robot_by_name(name).await? {
            Some(r) if r.kind == spec.kind() && r.address.as_deref() == address => r,
            Some(_) => return Err(ApiError::conflict(format!("a robot named {name:?} exists"))),
            None => {
                self.storage
                    .insert_robot(name, spec.kind(), address)
                    .await?
            }
        };
        let mut slot = RobotSlot {
            kind: spec.kind().into(),
            bridge: None,
            bridge_addr: None,
        };
        if let RobotSpec::Bridge(addr) = spec {
            let listener =
                BridgeListener::bind(addr.as_str(), BridgeConfig::default()).map_err(|e| {
                    ApiError::invalid("address", format!("cannot listen at {addr}: {e}"))
                })?;
            let bound = listener
                .local_addr()
                .map_or_else(|_| addr.clone(), |a| a.to_string());
            tracing::info!(robot = name, "listening for the robot's driver at {bound}");
            let cell = Arc::new(Mutex::new(None));
            let held = Arc::clone(&cell);
            std::thread::Builder::new()
                .name(format!("silc-bridge-{}", row.id))
                .spawn(move || {
                    loop {
                        match listener.accept() {
                            Ok(robot) => {
                                tracing::info!("robot driver {} connected", robot.peer());
                                *held.lock().expect("bridge lock") = Some(robot);
                            }
                            Err(e) => {
                                tracing::error!("bridge listener failed: {e}");
                                return;
                            }
                        }
                    }
                })
                .map_err(|e| ApiError::internal(e.to_string()))?;
            slot.bridge = Some(cell);
            slot.bridge_addr = Some(bound);
        }
        self.robots
            .lock()
            .expect("robots lock")
            .insert(row.id, slot);
        Ok(row)
    }
}

/// The scenario of a session with its stored obstacles merged into the
/// simulated teacher.
pub fn scenario_with_obstacles(
    config: &str,
    obstacles: &[Obstacle],
) -> Result<ScenarioConfig, ApiError> {
    let mut scenario: ScenarioConfig = serde_json::from_str(config)
        .map_err(|e| ApiError::internal(format!("stored scenario unreadable: {e}")))?;
    if let EnvironmentSpec::Teacher(t) = &mut scenario.environment {
        t.obstacles = obstacles.to_vec();
    }
    Ok(scenario)
}

/// What a new trial is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrialKind {
    Learning,
    /// The robot follows the teacher; with `keep`, the traced path becomes
    /// the session's initial path.
    Demonstration {
        keep: bool,
    },
}

/// Everything checked; the trial row created; the threads started.
pub async fn start_trial(
    state: &Arc<AppState>,
    session_id: i64,
    kind: TrialKind,
) -> Result<silc_storage::Trial, ApiError> {
    let session = state.storage.session(session_id).await?;
    if session.status != "active" {
        return Err(ApiError::conflict("the session is archived"));
    }
    let obstacles = load_obstacles(state, session_id).await?;
    let scenario = scenario_with_obstacles(&session.config, &obstacles)?;
    let safety: SafetyConfig = serde_json::from_str(&session.safety)
        .map_err(|e| ApiError::internal(format!("stored safety limits unreadable: {e}")))?;
    let trials = state.storage.trials(session_id).await?;
    let index = trials.iter().filter(|t| t.epoch == session.epoch).count() + 1;
    let current = state.storage.current_profile(session_id).await?;

    // Claim the robot first: one trial per robot.
    let slot_kind;
    let bridge_cell;
    {
        let robots = state.robots.lock().expect("robots lock");
        let slot = robots.get(&session.robot_id).ok_or_else(|| {
            ApiError::conflict("the session's robot is not registered with this server")
        })?;
        slot_kind = slot.kind.clone();
        bridge_cell = slot.bridge.clone();
    }
    let stop = Arc::new(AtomicBool::new(false));
    let hand = (slot_kind != "bridge").then(|| Arc::new(HandInput::default()));
    {
        let mut running = state.running.lock().expect("running lock");
        if running.contains_key(&session.robot_id) {
            return Err(ApiError::conflict(
                "a trial is already running on this robot",
            ));
        }
        running.insert(
            session.robot_id,
            Running {
                session_id,
                trial: 0,
                stop: Arc::clone(&stop),
                hand: hand.clone(),
                force_limit_n: safety.force_n.value,
            },
        );
    }
    let release = |state: &Arc<AppState>| {
        state
            .running
            .lock()
            .expect("running lock")
            .remove(&session.robot_id);
    };

    let method = match kind {
        TrialKind::Learning => Method::Silc,
        TrialKind::Demonstration { .. } => Method::Passive,
    };
    let built = build_robot(
        &scenario,
        method,
        &slot_kind,
        bridge_cell.as_ref(),
        hand.clone(),
        safety,
    );
    let (robot, mut prepared) = match built {
        Ok(b) => b,
        Err(e) => {
            release(state);
            return Err(e);
        }
    };
    if let (TrialKind::Learning, Some((_, profile))) = (kind, &current)
        && let Controller::Learning(learner) = &mut prepared.controller
    {
        let profiles: Vec<Profile> = serde_json::from_str(profile)
            .map_err(|e| ApiError::internal(format!("stored profile unreadable: {e}")))?;
        if let Err(e) = learner.set_profiles(profiles) {
            release(state);
            return Err(ApiError::internal(format!("stored profile refused: {e}")));
        }
    }
    let db_kind = match kind {
        TrialKind::Learning => "learning",
        TrialKind::Demonstration { .. } => "demonstration",
    };
    let trial = match state.storage.begin_trial(session_id, db_kind).await {
        Ok(t) => t,
        Err(e) => {
            release(state);
            return Err(e.into());
        }
    };
    if let Some(r) = state
        .running
        .lock()
        .expect("running lock")
        .get_mut(&session.robot_id)
    {
        r.trial = trial.number;
    }

    let start = prepared.controller.start_offsets(prepared.axes);
    let mut spec =
        TrialSpec::for_scenario(&prepared, index.min(prepared.plans.len().max(1)), &start);
    spec.plan.trial = index as u32;
    if index > prepared.plans.len() {
        // Past the scenario's planned trials: the speed profile goes on.
        let length = prepared.path.length();
        spec.max_duration_s =
            2.0 * prepared.config.speed.plan(index, length).duration(length) + 10.0;
    }
    let live = state.live(session_id);
    let (store_tx, store_rx) = sync_channel::<Event>(4096);
    let (live_tx, live_rx) = sync_channel::<Event>(256);
    let threshold = session.accept_threshold_n;
    let writer_state = Arc::clone(state);
    let trial_row = trial.clone();
    let robot_id = session.robot_id;
    let scenario_json = session.config.clone();
    std::thread::Builder::new()
        .name(format!("silc-store-{}", trial.id))
        .spawn(move || {
            store_trial(
                &writer_state,
                &trial_row,
                store_rx,
                threshold,
                kind,
                &scenario_json,
            );
            writer_state
                .running
                .lock()
                .expect("running lock")
                .remove(&robot_id);
        })
        .map_err(|e| ApiError::internal(e.to_string()))?;
    std::thread::Builder::new()
        .name(format!("silc-live-{}", trial.id))
        .spawn(move || forward_live(&live_rx, &live, trial.number))
        .map_err(|e| ApiError::internal(e.to_string()))?;
    let pace = state.pace;
    let controller = prepared.controller.clone();
    std::thread::Builder::new()
        .name(format!("silc-rt-{robot_id}"))
        .spawn(move || {
            // Real-time priority where the system grants it (root or an
            // rtprio limit): the loop keeps its period under load.
            if let Err(e) = silc_robot::realtime::promote_current_thread(70) {
                tracing::debug!("the control thread keeps normal priority: {e}");
            }
            let mut runner = Runner::with_stop(robot, controller, pace, stop);
            runner.run_trial(
                &spec,
                &Outputs {
                    storage: store_tx,
                    live: Some(live_tx),
                },
            );
            // A bridge robot goes back to its slot for the next trial.
            if let (Some(cell), AnyRobot::Bridge(robot)) =
                (bridge_cell, runner.into_robot().into_inner())
                && robot.connected()
            {
                let mut slot = cell.lock().expect("bridge lock");
                // A driver that connected meanwhile takes precedence.
                if slot.is_none() {
                    *slot = Some(*robot);
                }
            }
        })
        .map_err(|e| ApiError::internal(e.to_string()))?;
    Ok(trial)
}

/// Any of the server's robots, so a bridge robot can be given back.
enum AnyRobot {
    Sim(Box<SimRobot>),
    Arm(Box<SimRobot<silc_sim::ArmPlant>>),
    Bridge(Box<BridgeRobot>),
}

macro_rules! each {
    ($self:ident, $r:ident => $e:expr) => {
        match $self {
            AnyRobot::Sim($r) => $e,
            AnyRobot::Arm($r) => $e,
            AnyRobot::Bridge($r) => $e,
        }
    };
}

impl Robot for AnyRobot {
    fn info(&self) -> &silc_robot::RobotInfo {
        each!(self, r => r.info())
    }
    fn start_trial(&mut self, plan: &silc_robot::TrialPlan) -> Result<(), silc_robot::RobotError> {
        each!(self, r => r.start_trial(plan))
    }
    fn read_state(&mut self) -> Result<silc_robot::State, silc_robot::RobotError> {
        each!(self, r => r.read_state())
    }
    fn send_reference(&mut self, reference: &mut [f64]) -> Result<(), silc_robot::RobotError> {
        each!(self, r => r.send_reference(reference))
    }
    fn hold(&mut self) -> Result<(), silc_robot::RobotError> {
        each!(self, r => r.hold())
    }
    fn end_trial(&mut self, completed: bool) -> Result<(), silc_robot::RobotError> {
        each!(self, r => r.end_trial(completed))
    }
}

/// A robot behind its safety limits.
type BoxedRobot = Guarded<AnyRobot>;

fn build_robot(
    scenario: &ScenarioConfig,
    method: Method,
    kind: &str,
    bridge: Option<&Arc<Mutex<Option<BridgeRobot>>>>,
    hand: Option<Arc<HandInput>>,
    safety: SafetyConfig,
) -> Result<(BoxedRobot, Prepared), ApiError> {
    let (robot, prepared): (AnyRobot, Prepared) = match kind {
        "sim" | "arm" => {
            let prepared = scenario.prepare(method, RunOptions::default())?;
            let robot = if kind == "sim" {
                let mut r = SimRobot::new(&prepared, "sim")?;
                if let Some(h) = hand {
                    r = r.with_hand(h);
                }
                AnyRobot::Sim(Box::new(r))
            } else {
                let mut r = SimRobot::arm(&prepared, ArmSpec::default(), "arm")?;
                if let Some(h) = hand {
                    r = r.with_hand(h);
                }
                AnyRobot::Arm(Box::new(r))
            };
            (robot, prepared)
        }
        _ => {
            let robot = bridge
                .and_then(|c| c.lock().expect("bridge lock").take())
                .ok_or_else(|| {
                    ApiError::conflict("no robot driver is connected to this robot's bridge")
                })?;
            let prepared = scenario.prepare(
                method,
                RunOptions {
                    rate_hz: Some(robot.info().rate_hz),
                    ..RunOptions::default()
                },
            )?;
            (AnyRobot::Bridge(Box::new(robot)), prepared)
        }
    };
    let guarded = Guarded::new(robot, safety)?;
    Ok((guarded, prepared))
}

async fn load_obstacles(state: &AppState, session_id: i64) -> Result<Vec<Obstacle>, ApiError> {
    state
        .storage
        .obstacles(session_id)
        .await?
        .iter()
        .map(|o| {
            serde_json::from_str(&o.obstacle)
                .map_err(|e| ApiError::internal(format!("stored obstacle unreadable: {e}")))
        })
        .collect()
}

fn forward_live(rx: &Receiver<Event>, live: &broadcast::Sender<Arc<Live>>, trial: i64) {
    for e in rx {
        let msg = match e {
            Event::Started { .. } => Live::Started { trial },
            Event::Samples { samples, .. } => Live::Samples {
                trial,
                samples,
                full_rate: std::sync::OnceLock::new(),
                sent_unix_ms: unix_ms(),
            },
            // The writer announces the end, with the stored figures.
            Event::Ended(_) => continue,
        };
        // No subscriber is fine; a slow one lags on its own.
        let _ = live.send(Arc::new(msg));
    }
}

/// Now, in ms since the Unix epoch.
pub fn unix_ms() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1e3)
}

/// Stores a trial's samples in batches (at least every 250 ms) and its end.
fn store_trial(
    state: &Arc<AppState>,
    trial: &silc_storage::Trial,
    rx: Receiver<Event>,
    threshold: f64,
    kind: TrialKind,
    scenario_json: &str,
) {
    let rt = state.runtime.clone();
    let mut pending: Vec<TrialSample> = Vec::new();
    let mut seq = 0i64;
    let mut last_flush = Instant::now();
    let flush = |pending: &mut Vec<TrialSample>, seq: &mut i64| {
        if pending.is_empty() {
            return;
        }
        match rt.block_on(state.storage.append_samples(trial.id, *seq, pending)) {
            Ok(()) => {
                *seq += pending.len() as i64;
                pending.clear();
            }
            Err(e) => tracing::error!("storing samples of trial {} failed: {e}", trial.id),
        }
    };
    let mut report: Option<TrialReport> = None;
    loop {
        match rx.recv_timeout(STORE_EVERY) {
            Ok(Event::Samples { samples, .. }) => pending.extend_from_slice(&samples),
            Ok(Event::Ended(r)) => report = Some(*r),
            Ok(Event::Started { .. }) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if last_flush.elapsed() >= STORE_EVERY || pending.len() >= 2000 {
            flush(&mut pending, &mut seq);
            last_flush = Instant::now();
        }
    }
    flush(&mut pending, &mut seq);
    let Some(report) = report else {
        tracing::error!("trial {} ended without a report", trial.id);
        return;
    };
    let (status, reason) = match &report.status {
        TrialStatus::Completed => ("completed", None),
        TrialStatus::Aborted { reason } => ("aborted", Some(reason.to_string())),
    };
    let profile = report
        .profile
        .as_ref()
        .filter(|_| status == "completed")
        .and_then(|p| serde_json::to_string(p).ok());
    let end = TrialEnd {
        status,
        abort_reason: reason.as_deref(),
        speed_m_s: report.speed_m_s,
        mean_abs_force_error_n: report.mean_abs_force_error_n,
        rms_force_error_n: report.rms_force_error_n,
        max_abs_force_error_n: report.max_abs_force_error_n,
        rms_path_error_m: report.rms_path_error_m,
        deadline_misses: report.deadline_misses,
        live_dropped: report.live_dropped,
        profile: profile.as_deref(),
    };
    let stored = match rt.block_on(state.storage.finish_trial(trial.id, &end)) {
        Ok(t) => t,
        Err(e) => {
            tracing::error!("storing the end of trial {} failed: {e}", trial.id);
            return;
        }
    };
    if let (TrialKind::Demonstration { keep: true }, TrialStatus::Completed, Some(traced)) =
        (kind, &report.status, &report.traced)
    {
        keep_demonstration(state, trial.session_id, trial.number, scenario_json, traced);
    }
    let suggest = stored.status == "completed"
        && stored.mean_abs_force_error_n.is_some_and(|f| f < threshold)
        && stored.kind == "learning";
    let _ = state.live(trial.session_id).send(Arc::new(Live::Ended {
        trial: Box::new(stored),
        suggest_accept: suggest,
    }));
}

/// The traced path of a demonstration as the session's initial path.
fn keep_demonstration(
    state: &Arc<AppState>,
    session_id: i64,
    number: i64,
    scenario_json: &str,
    traced: &[Profile],
) {
    let Ok(mut scenario) = serde_json::from_str::<serde_json::Value>(scenario_json) else {
        return;
    };
    let functions: Vec<SpatialFunction> = traced.iter().map(Profile::to_function).collect();
    scenario["initial_path_m"] = serde_json::to_value(&functions).unwrap_or_default();
    let rt = state.runtime.clone();
    let result = rt.block_on(state.storage.replace_initial_path(
        session_id,
        &scenario.to_string(),
        &format!("{{\"initial_path_from_trial\": {number}}}"),
    ));
    if let Err(e) = result {
        tracing::error!("keeping demonstration {number} failed: {e}");
    }
}
