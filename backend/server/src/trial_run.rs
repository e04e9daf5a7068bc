//! A trial from start to storage: the checks, the robot's claim, the
//! control thread (the runner with the safety limits around the robot),
//! the live forwarder and the storage writer.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use crate::claim::RobotClaim;
use crate::trial_pipeline::BoxedRobot;
use crate::trial_store::Writer;
use silc_learner::{Controller, NominalPath, Profile, TeachingSession, TrialKind};
use silc_robot::{Guarded, HandInput, Lending, RobotHandle, RobotKind, SafetyConfig, TrialSpec};
use silc_sim::{Method, Prepared, RunOptions, ScenarioConfig};

use crate::error::ApiError;
use crate::model::scenario_of;
use crate::obstacles::load_obstacles;
use crate::state::{AppState, Running};

/// What a new trial is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NewTrial {
    Learning,
    /// The robot follows the teacher; with `keep`, the traced path becomes
    /// the session's initial path.
    Demonstration {
        keep: bool,
    },
    /// The robot's reference makes the identification motion, sized to
    /// the limits it runs under ([`silc_lab::motion::IdentificationMotion`]),
    /// from where the next learning trial starts and at its pace; nothing
    /// is learned. The tuner identifies the robot from it.
    Identification,
}

impl NewTrial {
    /// The method its controller runs: sILC, or following the push (an
    /// identification runs in sILC's world, its controller replaced).
    fn method(self) -> Method {
        match self {
            Self::Learning | Self::Identification => Method::Silc,
            Self::Demonstration { .. } => Method::Passive,
        }
    }

    /// The kind of trial it is.
    pub fn kind(self) -> TrialKind {
        match self {
            Self::Learning => TrialKind::Learning,
            Self::Demonstration { .. } => TrialKind::Demonstration,
            Self::Identification => TrialKind::Identification,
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
    headers: &axum::http::HeaderMap,
) -> Result<silc_storage::Trial, ApiError> {
    // Until the trial is stored and its robot claimed: an archive or an
    // edit at once waits, and then finds it running.
    let _edit = state.edits.of(session_id).await;
    let mut session = state.storage.session(session_id).await?;
    crate::version::refuse_archived(&session, "to run a trial")?;
    // Started from a view of the session: with the parameters it showed.
    crate::version::check_if_match(state, session_id, headers).await?;
    if session.config.tuning == silc_learner::Tuning::Auto {
        crate::tuning::refuse_while_tuning(state, session_id).await?;
        if kind == NewTrial::Learning && crate::tuning::robot_unknown(state, session_id).await? {
            let teaches = session.config.teaches();
            session.config.robustness = session.config.robustness.cautious(teaches);
        }
    }
    let obstacles = load_obstacles(state, session_id).await?;
    let scenario = scenario_of(&session, &obstacles)?;
    let safety = session.safety;
    let trials = state.storage.trials(session_id).await?;
    let index = silc_storage::pace_index(&trials, session.epoch, None);

    if let Some(refusal) = state.refuse_undriven(session.robot_id).await {
        return Err(refusal);
    }
    if !state.database_reachable() {
        return Err(ApiError::unavailable(
            "the database does not answer: a trial would have nowhere to keep its samples",
        ));
    }
    let (robot_kind, handle, lease_until_ms) = robot_slot(state, session.robot_id)?;
    let stop = Arc::new(AtomicBool::new(false));
    let stopped_by = Arc::new(std::sync::OnceLock::new());
    let hand = robot_kind
        .simulated()
        .then(|| Arc::new(HandInput::default()));
    let claim = RobotClaim::take(
        state,
        session.robot_id,
        Running {
            session_id,
            trial: 0,
            stop: Arc::clone(&stop),
            hand: hand.clone(),
            force_limit_n: safety.force_n.value,
            stopped_by: Arc::clone(&stopped_by),
        },
    )?;

    // From here on an error drops the claim, which frees the robot.
    // An identification starts where the next learning trial would.
    let learned = match kind {
        NewTrial::Learning | NewTrial::Identification => {
            match state.storage.current_profile(session_id).await? {
                Some((_, p)) => Some((p, state.storage.trials_learned(session_id).await?)),
                None => None,
            }
        }
        NewTrial::Demonstration { .. } => None,
    };
    let site = TrialSite {
        handle: &*handle,
        hand: hand.as_ref(),
        safety,
        index,
    };
    let (robot, controller, spec) =
        build_trial(&session.config, scenario.as_ref(), kind, &site, learned)?;
    // A robot that cannot take the path (an arm that cannot reach it where
    // it is placed) refuses it now, before a trial is stored.
    handle
        .check_plan(&spec.plan, silc_robot::Robot::info(&robot).axes)
        .map_err(ApiError::from)?;
    let trial = state.storage.begin_trial(session_id, kind.kind()).await?;
    claim.set_trial(trial.number);
    let job = crate::trial_pipeline::TrialJob {
        robot,
        controller,
        spec,
        stop,
        lease_until_ms,
    };
    let writer = Writer {
        trial: trial.clone(),
        threshold: session.accept_threshold_n,
        keep_demonstration: kind == (NewTrial::Demonstration { keep: true }),
        model: session.config.clone(),
        stop: Arc::clone(&job.stop),
        stopped_by,
    };
    crate::trial_pipeline::TrialPipeline::new(state, job, writer, claim).start()?;
    Ok(trial)
}

/// A robot's kind, the robot opened, and until when its lease is this
/// server's (ms since the Unix epoch).
type KindAndHandle = (
    Arc<dyn RobotKind>,
    Arc<dyn RobotHandle>,
    Arc<std::sync::atomic::AtomicU64>,
);

/// The robot's kind and the robot opened, for a trial (or for what one
/// would do).
pub(crate) fn robot_slot(state: &AppState, robot_id: i64) -> Result<KindAndHandle, ApiError> {
    let robots = state.robots.lock().expect("robots lock");
    let slot = robots.get(&robot_id).ok_or_else(|| {
        ApiError::conflict(
            "not_registered",
            "the session's robot is not registered with this server",
        )
    })?;
    Ok((
        Arc::clone(&slot.kind),
        Arc::clone(&slot.handle),
        Arc::clone(&slot.lease_until_ms),
    ))
}

/// Where a trial runs: the robot opened, the operator's hand on a
/// simulated one, the limits around it, the trial's index in its epoch.
struct TrialSite<'a> {
    handle: &'a dyn RobotHandle,
    hand: Option<&'a Arc<HandInput>>,
    safety: SafetyConfig,
    index: usize,
}

/// The robot (behind its limits), the controller (from the learned
/// profiles, if any, and the trials kept since the learning began) and trial `index`'s spec: a simulated robot's from
/// the session's scenario, a bridge robot's from the model alone at the
/// driver's rate.
fn build_trial(
    model: &TeachingSession,
    scenario: Option<&ScenarioConfig>,
    kind: NewTrial,
    site: &TrialSite<'_>,
    learned: Option<(Vec<Profile>, u32)>,
) -> Result<(BoxedRobot, Box<dyn Controller>, TrialSpec), ApiError> {
    let demonstration = matches!(kind, NewTrial::Demonstration { .. });
    let index = site.index;
    // An identification runs under an impedance damped enough that its
    // motion does not set the robot swinging (the tuner identifies the
    // robot with it).
    let damped = (kind == NewTrial::Identification)
        .then(|| silc_lab::motion::identification_impedance(model, index));
    let model = &TeachingSession {
        impedance: damped.unwrap_or(model.impedance),
        ..model.clone()
    };
    let scenario = scenario.map(|s| ScenarioConfig {
        impedance: damped.unwrap_or(s.impedance),
        ..s.clone()
    });
    let scenario = scenario.as_ref();
    let (mut controller, axes, spec_of, document) =
        match site.handle.ready().map_err(ApiError::from)? {
            // A simulated robot: the session's scenario, its world and all.
            None => {
                let scenario = scenario.ok_or_else(|| {
                    ApiError::internal("a session on a simulated robot has no stored world")
                })?;
                let prepared = scenario.prepare(kind.method(), RunOptions::default())?;
                let document = serde_json::to_value(&prepared.config)
                    .map_err(|e| ApiError::internal(e.to_string()))?;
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
                (controller, axes, spec_of, Some(document))
            }
            // A real robot: the session's model alone, at the robot's rate.
            Some(rate_hz) => {
                site.safety.validate()?;
                let mut model = model.clone();
                model.rate_hz = rate_hz;
                let controller = model.controller(demonstration)?;
                let path = NominalPath::new(&model.path)?;
                let axes = model.axes(&path)?;
                let spec_of: SpecOf = Box::new(move |start: &[f64]| {
                    TrialSpec::planned(&model, &path, axes, index as u32, start)
                });
                (controller, axes, spec_of, None)
            }
        };
    let robot = site
        .handle
        .lend(&Lending {
            axes,
            scenario: document.as_ref(),
            method: kind.method().name(),
            hand: site.hand,
        })
        .map_err(ApiError::from)?;
    if let Some((profiles, trials)) = learned {
        controller
            .resume(profiles, trials)
            .map_err(|e| ApiError::internal(format!("stored profile refused: {e}")))?;
    }
    let start = controller.start_offsets(axes);
    let spec = TrialSpec {
        trace_path: demonstration,
        ..spec_of(&start)
    };
    let guarded = Guarded::new(robot, site.safety)?;
    refuse_plan_past_speed_limit(&spec, guarded.config())?;
    if kind == NewTrial::Identification {
        // Sized to the limits as the robot tightened them, at its rate.
        let motion = silc_lab::motion::IdentificationMotion::for_trial(
            model,
            index,
            spec.grid.length,
            spec.plan.speed_m_s,
            guarded.config(),
            silc_robot::Robot::info(&guarded).rate_hz,
        )?;
        controller = Box::new(motion.controller(start));
    }
    Ok((guarded, controller, spec))
}

/// A trial planned at or above the speed limit that stops a trial would
/// stop at its first tick (a session whose pace rises trial by trial
/// reaches it): refused before it is stored, saying so.
fn refuse_plan_past_speed_limit(spec: &TrialSpec, safety: &SafetyConfig) -> Result<(), ApiError> {
    let limit = safety.speed_m_s;
    match spec.plan.speed_m_s {
        Some(v) if limit.action == silc_learner::Action::Abort && v >= limit.value => {
            Err(ApiError::conflict(
                "speed_above_limit",
                format!(
                    "the next trial is planned at {v:.3} m/s along the path, at or above the speed limit of {:.3} m/s that stops a trial (safety.speed_m_s): it would stop at once; accept the path, reset the session, or plan a slower pace (scenario.speed)",
                    limit.value
                ),
            ))
        }
        _ => Ok(()),
    }
}

/// How a trial's spec follows from where the robot starts.
type SpecOf = Box<dyn FnOnce(&[f64]) -> TrialSpec>;
