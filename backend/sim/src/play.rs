//! Playing a scenario: every trial through the one trial runner of
//! `silc-robot`, with the scenario's safety limits around the simulated
//! robot, its ticks kept in memory.

use serde::Serialize;
use silc_learner::Profile;
use silc_learner::{NominalPath, SafetyConfig, SpatialFunction, TrialSample};
use silc_robot::{
    AbortReason, Guarded, MAX_AXES, MemorySink, Pace, Runner, TrialSpec, TrialStatus,
};

use crate::error::SimError;
use crate::method::Method;
use crate::scenario::{Prepared, RunOptions, ScenarioConfig};
use crate::sim_robot::SimRobot;
use crate::speed::SpeedPlan;
use crate::world::Plant;

/// One trial's figures, as `silc simulate --json` prints them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IterationReport {
    pub iteration: usize,
    /// Mean speed along the path over the trial (m/s).
    pub speed_m_s: f64,
    /// Mean |ef| as the learner acted on it (after its tare and dead band;
    /// for the other methods `f − fd` as measured) (N).
    pub mean_abs_force_error_n: f64,
    pub rms_force_error_n: f64,
    pub max_abs_force_error_n: f64,
    /// Mean |f − fd| as measured, the sensor's bias and noise in it (N).
    pub measured_mean_abs_force_error_n: f64,
    /// RMS of `x − xd` over the trial (m).
    pub rms_path_error_m: f64,
    /// Mean |f − fd| of the force as it is, before the sensor's noise, bias
    /// and lag (N): what the measured figure estimates.
    pub true_mean_abs_force_error_n: f64,
    /// `completed`; `aborted` with the reason (a safety limit, the time
    /// limit); or `diverged`: the ideal loop ran away (a runaway limit of
    /// the simulation tripped, or a number stopped being finite) at
    /// `diverged_at_tick`, and the run ends there.
    pub status: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub abort_reason: Option<String>,
    /// The tick of the trial (from 0) at which it diverged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diverged_at_tick: Option<u64>,
    #[serde(skip)]
    pub duration_s: f64,
    /// The recorded ticks ([`RunOptions::record_every`]).
    #[serde(skip)]
    pub samples: Vec<TrialSample>,
    /// The target path `xd` at each recorded tick, per axis.
    #[serde(skip)]
    pub targets_m: Vec<[f64; MAX_AXES]>,
    /// The learned profile after the trial (learning methods only).
    #[serde(skip)]
    pub profile: Option<Vec<Profile>>,
}

/// A whole run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    pub scenario: String,
    pub method: Method,
    pub rate_hz: f64,
    pub iterations: Vec<IterationReport>,
    #[serde(skip)]
    pub axes: usize,
    /// `fd(s)` per axis, to evaluate along the recorded samples.
    #[serde(skip)]
    pub desired_force: Vec<SpatialFunction>,
}

/// Trial `j` (from 1) of a scenario, starting at `start` (the offset per
/// axis), at the scenario's pace for it (told to the robot where it is
/// constant; the profile goes on past its planned trials), with the time
/// limit of
/// [`trial_time_limit_s`](silc_learner::trial_time_limit_s).
pub fn trial_spec(
    config: &ScenarioConfig,
    path: &NominalPath,
    axes: usize,
    plans: &[SpeedPlan],
    j: usize,
    start: &[f64],
) -> TrialSpec {
    let length = path.length();
    let plan = match plans.get(j.saturating_sub(1)) {
        Some(p) => p.clone(),
        None => config.speed.plan(j, length),
    };
    // A constant pace is told (a bridge robot moves at it); a person's
    // pace varying within the trial is the robot's own.
    let told = match plan {
        SpeedPlan::Constant(v) => Some(v),
        SpeedPlan::Table(_) => None,
    };
    TrialSpec::new(
        &config.session(),
        path,
        axes,
        j as u32,
        start,
        told,
        plan.duration(length),
    )
}

impl Prepared {
    /// Trial `j` (from 1), starting at `start`: see [`trial_spec`]; a
    /// demonstration's traces the robot's path.
    pub fn trial_spec(&self, j: usize, start: &[f64]) -> TrialSpec {
        TrialSpec {
            trace_path: self.method == Method::Passive,
            ..trial_spec(&self.config, &self.path, self.axes, &self.plans, j, start)
        }
    }

    /// The scenario's safety limits, or `defaults` (its robot kind's).
    pub fn safety(&self, defaults: SafetyConfig) -> SafetyConfig {
        self.config.safety.unwrap_or(defaults)
    }
}

/// Whether a trial that ended for `reason` on the `ideal` loop diverged:
/// its default limits only catch numbers running away, so any of them
/// tripping (or a state no longer finite) is a verdict on the method, not a
/// stop of the robot. A limit the scenario set itself (`own_limits`) is an
/// abort like any other.
fn diverged(ideal: bool, own_limits: bool, reason: &AbortReason) -> bool {
    ideal
        && match reason {
            AbortReason::Limit(_) => !own_limits,
            AbortReason::Fault { message } => message.starts_with("non-finite"),
            _ => false,
        }
}

/// Plays `config` with `method` on the ideal simulated robot.
///
/// # Errors
/// An invalid scenario or safety limits.
pub fn run(
    config: &ScenarioConfig,
    method: Method,
    options: RunOptions,
) -> Result<RunReport, SimError> {
    let prepared = config.prepare(method, options)?;
    let robot = SimRobot::new(&prepared, "sim")?;
    play(prepared, robot, options)
}

/// Plays a prepared scenario on a simulated robot: every trial through the
/// one [`Runner`], with the scenario's safety limits ([`Guarded`]) around
/// the robot, as fast as it goes. A trial cut short (a limit, the time
/// limit) is reported `aborted` with its reason, and the next one starts
/// from the profile of before it.
///
/// # Errors
/// Invalid safety limits.
pub fn play<P: Plant + Send>(
    prepared: Prepared,
    robot: SimRobot<P>,
    options: RunOptions,
) -> Result<RunReport, SimError> {
    let own_limits = prepared.config.safety.is_some();
    let safety = prepared.safety(if P::IDEAL {
        SafetyConfig::simulation()
    } else {
        SafetyConfig::collaborative()
    });
    let robot = Guarded::new(robot, safety)?;
    let Prepared {
        config,
        method,
        path,
        axes,
        plans,
        controller,
    } = prepared;
    let length = path.length();
    let mut runner = Runner::new(robot, controller, Pace::AsFastAsPossible);
    let mut sink = MemorySink::new(options.record_every);
    let mut iterations = Vec::with_capacity(plans.len());
    for (j, plan) in plans.iter().enumerate() {
        let start = runner.controller().start_offsets(axes);
        let spec = trial_spec(&config, &path, axes, &plans, j + 1, &start);
        let report = runner.run_trial(&spec, &mut sink);
        let (samples, targets_m) = sink.take();
        let (status, abort_reason) = match report.status {
            TrialStatus::Completed => ("completed", None),
            TrialStatus::Aborted { reason } if diverged(P::IDEAL, own_limits, &reason) => {
                ("diverged", Some(reason))
            }
            TrialStatus::Aborted { reason } => ("aborted", Some(reason)),
        };
        let diverged_at_tick = (status == "diverged").then_some(report.samples);
        iterations.push(IterationReport {
            iteration: j + 1,
            speed_m_s: plan.mean_speed(length),
            mean_abs_force_error_n: report.mean_abs_force_error_n,
            rms_force_error_n: report.rms_force_error_n,
            max_abs_force_error_n: report.max_abs_force_error_n,
            measured_mean_abs_force_error_n: report.measured_mean_abs_force_error_n,
            rms_path_error_m: report.rms_path_error_m.unwrap_or(0.0),
            true_mean_abs_force_error_n: report
                .true_mean_abs_force_error_n
                .unwrap_or(report.measured_mean_abs_force_error_n),
            status,
            abort_reason: abort_reason.as_ref().map(AbortReason::to_string),
            diverged_at_tick,
            duration_s: report.duration_s,
            samples,
            targets_m,
            profile: report.profile,
        });
        if diverged_at_tick.is_some() {
            break;
        }
    }
    Ok(RunReport {
        scenario: config.name.clone(),
        method,
        rate_hz: config.rate_hz,
        iterations,
        axes,
        desired_force: config.desired_forces(axes),
    })
}
