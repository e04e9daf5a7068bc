//! A trial from start to storage: the checks, the robot's claim, the
//! control thread (the runner with the safety limits around the robot),
//! the live forwarder and the storage writer.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc::{Receiver, sync_channel};
use std::time::Duration;

use crate::trial_store::Writer;
use silc_learner::kinematics::ArmSpec;
use silc_learner::{Controller, NominalPath, Profile, SessionStatus, TeachingSession, TrialKind};
use silc_robot::{
    BridgeRobot, ChannelSink, Event, Guarded, Pace, Robot, Runner, SafetyConfig, TrialSpec,
};
use silc_sim::{HandInput, Method, Prepared, RunOptions, ScenarioConfig, SimRobot};
use tokio::sync::broadcast;

use crate::error::ApiError;
use crate::model::{scenario_of, simulated};
use crate::obstacles::load_obstacles;
use crate::state::{AppState, BridgeCell, Live, Running, unix_ms};

/// What a new trial is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NewTrial {
    Learning,
    /// The robot follows the teacher; with `keep`, the traced path becomes
    /// the session's initial path.
    Demonstration {
        keep: bool,
    },
}

impl NewTrial {
    /// The method its controller runs: sILC, or following the push.
    fn method(self) -> Method {
        match self {
            Self::Learning => Method::Silc,
            Self::Demonstration { .. } => Method::Passive,
        }
    }

    /// The kind of trial it is.
    pub fn kind(self) -> TrialKind {
        match self {
            Self::Learning => TrialKind::Learning,
            Self::Demonstration { .. } => TrialKind::Demonstration,
        }
    }
}

/// A robot claimed for one trial: while it lives, the robot answers 409 to
/// any other start. Dropping it releases the robot, whatever way the start
/// or the trial ends (an error, a failed thread spawn, the writer's end).
pub struct RobotClaim {
    state: Arc<AppState>,
    robot_id: i64,
}

impl RobotClaim {
    /// Claims `robot_id` for a trial of `session_id`.
    ///
    /// # Errors
    /// 409 when a trial is already running on the robot.
    pub fn take(state: &Arc<AppState>, robot_id: i64, running: Running) -> Result<Self, ApiError> {
        let mut all = state.running.lock().expect("running lock");
        if all.contains_key(&robot_id) {
            return Err(ApiError::conflict(
                "a trial is already running on this robot",
            ));
        }
        all.insert(robot_id, running);
        Ok(Self {
            state: Arc::clone(state),
            robot_id,
        })
    }

    /// Records the trial's number once its row exists, and tells every
    /// live client that the robot runs it.
    fn set_trial(&self, number: i64) {
        let session = self
            .state
            .running
            .lock()
            .expect("running lock")
            .get_mut(&self.robot_id)
            .map(|r| {
                r.trial = number;
                r.session_id
            });
        if let Some(session_id) = session {
            self.state
                .tell_robot(self.robot_id, session_id, number, true);
        }
    }
}

impl Drop for RobotClaim {
    fn drop(&mut self) {
        // A bridge robot's driver lent to a trial that never ran (or whose
        // control loop could not give it back) is not in a trial any more.
        if let Ok(robots) = self.state.robots.lock()
            && let Some(cell) = robots.get(&self.robot_id).and_then(|s| s.bridge.as_ref())
            && let Ok(mut slot) = cell.lock()
        {
            slot.in_trial = false;
        }
        let ended = self
            .state
            .running
            .lock()
            .ok()
            .and_then(|mut running| running.remove(&self.robot_id));
        // A trial that had its row: every client learns the robot is free.
        if let Some(r) = ended.filter(|r| r.trial > 0) {
            self.state
                .tell_robot(self.robot_id, r.session_id, r.trial, false);
        }
    }
}

/// Everything checked; the trial row created; the threads started.
///
/// # Errors
/// An archived session, a busy or absent robot, stored data that cannot be
/// read; the robot is free again after any of them.
pub async fn start_trial(
    state: &Arc<AppState>,
    session_id: i64,
    kind: NewTrial,
) -> Result<silc_storage::Trial, ApiError> {
    let session = state.storage.session(session_id).await?;
    if session.status != SessionStatus::Active {
        return Err(ApiError::conflict("the session is archived"));
    }
    let obstacles = load_obstacles(state, session_id).await?;
    let scenario = scenario_of(&session, &obstacles)?;
    let safety = session.safety;
    let trials = state.storage.trials(session_id).await?;
    let index = trials.iter().filter(|t| t.epoch == session.epoch).count() + 1;

    if let Some(refusal) = state.refuse_undriven(session.robot_id).await {
        return Err(refusal);
    }
    if !state.database_reachable() {
        return Err(ApiError::unavailable(
            "the database does not answer: a trial would have nowhere to keep its samples",
        ));
    }
    let (slot_kind, bridge_cell, franka) = robot_slot(state, session.robot_id)?;
    let stop = Arc::new(AtomicBool::new(false));
    let hand = simulated(&slot_kind).then(|| Arc::new(HandInput::default()));
    let claim = RobotClaim::take(
        state,
        session.robot_id,
        Running {
            session_id,
            trial: 0,
            stop: Arc::clone(&stop),
            hand: hand.clone(),
            force_limit_n: safety.force_n.value,
        },
    )?;

    // From here on an error drops the claim, which frees the robot.
    let learned = match kind {
        NewTrial::Learning => match state.storage.current_profile(session_id).await? {
            Some((_, p)) => Some((p, state.storage.trials_learned(session_id).await?)),
            None => None,
        },
        NewTrial::Demonstration { .. } => None,
    };
    let place = Placement {
        kind: &slot_kind,
        bridge: bridge_cell.as_ref(),
        franka: franka.as_ref(),
        hand,
        safety,
    };
    let (robot, controller, spec) = build_trial(
        &session.config,
        scenario.as_ref(),
        kind,
        place,
        index,
        learned,
    )?;
    // An arm that cannot reach the path refuses it now, before a trial is
    // stored (its start would refuse it the same way, nothing moved).
    if let Some(arm) = &franka {
        arm.check_start(&spec.plan, silc_robot::Robot::info(&robot).axes)
            .map_err(|e| match e {
                silc_robot::RobotError::Invalid { message, .. } => ApiError::conflict(format!(
                    "the arm cannot take this session's path where it is placed: {message}"
                )),
                other => ApiError::conflict(other.to_string()),
            })?;
    }
    let trial = state.storage.begin_trial(session_id, kind.kind()).await?;
    claim.set_trial(trial.number);
    let job = TrialJob {
        robot,
        controller,
        spec,
        stop,
        bridge_cell,
    };
    let writer = Writer {
        trial: trial.clone(),
        threshold: session.accept_threshold_n,
        keep_demonstration: kind == (NewTrial::Demonstration { keep: true }),
        model: session.config.clone(),
        stop: Arc::clone(&job.stop),
    };
    spawn_trial(state, job, writer, claim)?;
    Ok(trial)
}

/// The robot's slot: its kind and, for a bridge robot, its driver's
/// cell, for a Franka arm, the arm.
type SlotParts = (String, Option<BridgeCell>, Option<silc_franka::FrankaArm>);

fn robot_slot(state: &AppState, robot_id: i64) -> Result<SlotParts, ApiError> {
    let robots = state.robots.lock().expect("robots lock");
    let slot = robots.get(&robot_id).ok_or_else(|| {
        ApiError::conflict("the session's robot is not registered with this server")
    })?;
    Ok((slot.kind.clone(), slot.bridge.clone(), slot.franka.clone()))
}

/// What the control thread runs.
struct TrialJob {
    robot: BoxedRobot,
    controller: Box<dyn Controller>,
    spec: TrialSpec,
    stop: Arc<AtomicBool>,
    /// Where a bridge robot goes back to after the trial.
    bridge_cell: Option<BridgeCell>,
}

/// How long a trial runs on while the database does not answer, unless
/// the server is told otherwise (`--storage-outage-s`): its samples wait
/// in memory (30 s at 1 kHz: about 6 MB) and are written when it answers
/// again; past this the trial is stopped, `storage unavailable`, and what
/// it has is written when the database is back.
pub const STORAGE_OUTAGE_BOUND: Duration = Duration::from_secs(30);

/// Starts the trial's three threads: the writer (which holds the robot's
/// claim until the trial is stored), the live forwarder, the control loop.
fn spawn_trial(
    state: &Arc<AppState>,
    job: TrialJob,
    writer: Writer,
    claim: RobotClaim,
) -> Result<(), ApiError> {
    let live = state.live(writer.trial.session_id);
    let (store_tx, store_rx) = sync_channel::<Event>(4096);
    let (live_tx, live_rx) = sync_channel::<Event>(256);
    let writer_state = Arc::clone(state);
    let trial_id = writer.trial.id;
    let number = writer.trial.number;
    std::thread::Builder::new()
        .name(format!("silc-store-{trial_id}"))
        .spawn(move || {
            crate::trial_store::store_trial(&writer_state, &writer, store_rx);
            drop(claim);
        })
        .map_err(|e| ApiError::internal(e.to_string()))?;
    std::thread::Builder::new()
        .name(format!("silc-live-{trial_id}"))
        .spawn(move || forward_live(&live_rx, &live, number))
        .map_err(|e| ApiError::internal(e.to_string()))?;
    let pace = state.pace;
    std::thread::Builder::new()
        .name(format!("silc-rt-{trial_id}"))
        .spawn(move || run_control_loop(job, pace, ChannelSink::new(store_tx, Some(live_tx))))
        .map_err(|e| ApiError::internal(e.to_string()))?;
    Ok(())
}

/// The control thread: one trial through the runner, then a bridge robot
/// goes back to its slot for the next trial.
fn run_control_loop(job: TrialJob, pace: Pace, mut sink: ChannelSink) {
    // Real-time priority where the system grants it (root or an rtprio
    // limit): the loop keeps its period under load.
    if let Err(e) = silc_robot::realtime::promote_current_thread(70) {
        tracing::debug!("the control thread keeps normal priority: {e}");
    }
    let mut runner = Runner::with_stop(job.robot, job.controller, pace, job.stop);
    runner.run_trial(&job.spec, &mut sink);
    if let Some(cell) = job.bridge_cell {
        let robot = match runner.into_robot().into_inner() {
            AnyRobot::Bridge(robot) => Some(*robot),
            _ => None,
        };
        cell.lock().expect("bridge lock").give_back(robot);
    }
}

/// Any of the server's robots, so a bridge robot can be given back.
enum AnyRobot {
    Sim(Box<SimRobot>),
    Arm(Box<SimRobot<silc_sim::ArmPlant>>),
    Bridge(Box<BridgeRobot>),
    Franka(Box<silc_franka::FrankaRobot>),
}

macro_rules! each {
    ($self:ident, $r:ident => $e:expr) => {
        match $self {
            AnyRobot::Sim($r) => $e,
            AnyRobot::Arm($r) => $e,
            AnyRobot::Bridge($r) => $e,
            AnyRobot::Franka($r) => $e,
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

/// Where a trial runs: the robot's kind, a bridge robot's slot, the hand
/// input of a simulated one, the limits around it.
struct Placement<'a> {
    kind: &'a str,
    bridge: Option<&'a BridgeCell>,
    franka: Option<&'a silc_franka::FrankaArm>,
    hand: Option<Arc<HandInput>>,
    safety: SafetyConfig,
}

/// The robot (behind its limits), the controller (from the learned
/// profiles, if any, and the trials kept since the learning began) and trial `index`'s spec: a simulated robot's from
/// the session's scenario, a bridge robot's from the model alone at the
/// driver's rate.
fn build_trial(
    model: &TeachingSession,
    scenario: Option<&ScenarioConfig>,
    kind: NewTrial,
    place: Placement<'_>,
    index: usize,
    learned: Option<(Vec<Profile>, u32)>,
) -> Result<(BoxedRobot, Box<dyn Controller>, TrialSpec), ApiError> {
    let (robot, mut controller, axes, spec_of): (AnyRobot, Box<dyn Controller>, usize, SpecOf) =
        if simulated(place.kind) {
            let scenario = scenario.ok_or_else(|| {
                ApiError::internal("a session on a simulated robot has no stored world")
            })?;
            let prepared = scenario.prepare(kind.method(), RunOptions::default())?;
            let robot = if place.kind == "sim" {
                let mut r = SimRobot::new(&prepared, "sim")?;
                if let Some(h) = place.hand {
                    r = r.with_hand(h);
                }
                AnyRobot::Sim(Box::new(r))
            } else {
                let mut r = SimRobot::arm(&prepared, ArmSpec::default(), "arm")?;
                if let Some(h) = place.hand {
                    r = r.with_hand(h);
                }
                AnyRobot::Arm(Box::new(r))
            };
            let Prepared {
                config,
                path,
                axes,
                plans,
                controller,
                ..
            } = prepared;
            let spec_of: SpecOf = Box::new(move |start: &[f64]| {
                silc_sim::trial_spec(&config, &path, axes, &plans, index, start)
            });
            (robot, controller, axes, spec_of)
        } else {
            // A real robot: the session's model alone, at the robot's rate.
            let real = RealRobot::of(&place)?;
            place.safety.validate()?;
            let mut model = model.clone();
            model.rate_hz = real.rate_hz();
            let demonstration = matches!(kind, NewTrial::Demonstration { .. });
            let controller = model.controller(demonstration)?;
            let path = NominalPath::new(&model.path)?;
            let axes = model.axes(&path)?;
            let spec_of: SpecOf = Box::new(move |start: &[f64]| {
                TrialSpec::planned(&model, &path, axes, index as u32, start)
            });
            (real.lend(axes)?, controller, axes, spec_of)
        };
    if let Some((profiles, trials)) = learned
        && let Some(learner) = controller.learner_mut()
    {
        learner
            .set_profiles(profiles)
            .map_err(|e| ApiError::internal(format!("stored profile refused: {e}")))?;
        learner.set_trials_learned(trials);
    }
    let spec = spec_of(&controller.start_offsets(axes));
    let guarded = Guarded::new(robot, place.safety)?;
    Ok((guarded, controller, spec))
}

/// A real robot about to be lent to a trial: a bridge robot's connected
/// driver, or a Franka arm that answers.
enum RealRobot<'a> {
    Bridge { cell: &'a BridgeCell, rate_hz: f64 },
    Franka(&'a silc_franka::FrankaArm),
}

impl<'a> RealRobot<'a> {
    /// Everything that can refuse the trial first: the robot is lent to
    /// it only when it will run.
    fn of(place: &Placement<'a>) -> Result<Self, ApiError> {
        if let Some(arm) = place.franka {
            if !arm.connected() {
                return Err(ApiError::conflict(format!(
                    "the arm at {} does not answer: {}",
                    arm.address(),
                    arm.last_error()
                        .unwrap_or_else(|| "not connected yet".into())
                )));
            }
            return Ok(Self::Franka(arm));
        }
        let cell = place.bridge.ok_or_else(no_driver)?;
        let rate_hz = {
            let slot = cell.lock().expect("bridge lock");
            slot.idle.as_ref().ok_or_else(no_driver)?.info().rate_hz
        };
        Ok(Self::Bridge { cell, rate_hz })
    }

    /// The control rate the learner runs at.
    fn rate_hz(&self) -> f64 {
        match self {
            Self::Bridge { rate_hz, .. } => *rate_hz,
            Self::Franka(_) => 1000.0,
        }
    }

    fn lend(self, axes: usize) -> Result<AnyRobot, ApiError> {
        match self {
            Self::Bridge { cell, .. } => {
                let robot = cell
                    .lock()
                    .expect("bridge lock")
                    .lend()
                    .ok_or_else(no_driver)?;
                Ok(AnyRobot::Bridge(Box::new(robot)))
            }
            Self::Franka(arm) => {
                let robot = arm
                    .robot(&format!("franka at {}", arm.address()), axes)
                    .map_err(|e| ApiError::conflict(e.to_string()))?;
                Ok(AnyRobot::Franka(Box::new(robot)))
            }
        }
    }
}

fn no_driver() -> ApiError {
    ApiError::conflict("no robot driver is connected to this robot's bridge")
}

/// How a trial's spec follows from where the robot starts.
type SpecOf = Box<dyn FnOnce(&[f64]) -> TrialSpec>;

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
