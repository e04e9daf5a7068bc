//! The trial runner: read the state, let the controller decide, command the
//! robot, at the control rate, on a thread of its own. Samples leave in
//! batches through bounded channels: the live view's may drop (counted),
//! storage's never do (the runner waits, and counts the waits).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use silc_learner::{ErrorStats, Grid, Profile, Sample, SpatialFunction};
use silc_sim::method::Controller;

use crate::adapter::{Clock, MAX_AXES, Robot, State, TrialPlan};
use crate::error::RobotError;
use crate::safety::Violation;

/// One tick of a trial as stored and streamed.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrialSample {
    pub t_s: f64,
    pub s_m: f64,
    pub speed_m_s: f64,
    pub position_m: [f64; MAX_AXES],
    pub velocity_m_s: [f64; MAX_AXES],
    pub force_n: [f64; MAX_AXES],
    pub reference_m: [f64; MAX_AXES],
}

impl TrialSample {
    /// The fields in storage order: t, s, speed, position[2], velocity[2],
    /// force[2], reference[2].
    pub const FIELDS: usize = 11;

    pub fn to_array(&self) -> [f64; Self::FIELDS] {
        [
            self.t_s,
            self.s_m,
            self.speed_m_s,
            self.position_m[0],
            self.position_m[1],
            self.velocity_m_s[0],
            self.velocity_m_s[1],
            self.force_n[0],
            self.force_n[1],
            self.reference_m[0],
            self.reference_m[1],
        ]
    }

    pub fn from_array(v: [f64; Self::FIELDS]) -> Self {
        Self {
            t_s: v[0],
            s_m: v[1],
            speed_m_s: v[2],
            position_m: [v[3], v[4]],
            velocity_m_s: [v[5], v[6]],
            force_n: [v[7], v[8]],
            reference_m: [v[9], v[10]],
        }
    }
}

/// Why a trial ended early.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AbortReason {
    /// The operator stopped it.
    Operator,
    LinkLost {
        message: String,
    },
    Limit(Violation),
    Fault {
        message: String,
    },
    Protocol {
        message: String,
    },
    /// The robot refused the plan or a command.
    Refused {
        message: String,
    },
    /// The trial ran past its time limit without reaching the end.
    TooLong {
        limit_s: f64,
    },
}

impl std::fmt::Display for AbortReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Operator => write!(f, "stopped by the operator"),
            Self::LinkLost { message } => write!(f, "link lost: {message}"),
            Self::Limit(v) => write!(f, "{v}"),
            Self::Fault { message } => write!(f, "robot fault: {message}"),
            Self::Protocol { message } => write!(f, "protocol error: {message}"),
            Self::Refused { message } => write!(f, "refused: {message}"),
            Self::TooLong { limit_s } => {
                write!(f, "did not reach the end of the path within {limit_s:.1} s")
            }
        }
    }
}

impl From<RobotError> for AbortReason {
    fn from(e: RobotError) -> Self {
        match e {
            RobotError::LinkLost(message) => Self::LinkLost { message },
            RobotError::LimitViolated(v) => Self::Limit(v),
            RobotError::Fault(message) => Self::Fault { message },
            RobotError::Protocol(message) => Self::Protocol { message },
            e @ RobotError::Invalid { .. } => Self::Refused {
                message: e.to_string(),
            },
        }
    }
}

/// How a trial ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum TrialStatus {
    Completed,
    Aborted { reason: AbortReason },
}

/// A trial's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialReport {
    pub trial: u32,
    pub status: TrialStatus,
    pub samples: u64,
    /// Time on the robot's clock from the first tick to the last (s).
    pub duration_s: f64,
    /// Mean speed along the path (m/s).
    pub speed_m_s: f64,
    pub mean_abs_force_error_n: f64,
    pub rms_force_error_n: f64,
    pub max_abs_force_error_n: f64,
    /// RMS of `x − xd` where the robot knows `xd` (simulators).
    pub rms_path_error_m: Option<f64>,
    /// Ticks whose work ended after the next tick was due (runner-paced).
    pub deadline_misses: u64,
    /// Sample batches the live view could not take.
    pub live_dropped: u64,
    /// Times the runner had to wait for storage.
    pub storage_waits: u64,
    /// The learned profile after the trial (learning methods).
    pub profile: Option<Vec<Profile>>,
    /// The path the robot traced, on the learner's grid (demonstrations).
    pub traced: Option<Vec<Profile>>,
}

/// What leaves the runner.
#[derive(Debug, Clone)]
pub enum Event {
    Started {
        trial: u32,
    },
    Samples {
        trial: u32,
        samples: Arc<Vec<TrialSample>>,
    },
    Ended(Box<TrialReport>),
}

/// How fast a runner-paced robot runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// Real time multiplied by a factor (1: real time).
    Scaled(f64),
    /// No waiting at all.
    AsFastAsPossible,
}

/// Where the samples go.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// Storage: never loses a batch (the runner waits if it is full).
    pub storage: SyncSender<Event>,
    /// The live view: takes what it can.
    pub live: Option<SyncSender<Event>>,
}

/// What one trial needs beyond the robot and the controller.
#[derive(Debug, Clone)]
pub struct TrialSpec {
    pub plan: TrialPlan,
    /// `fd(s)` per axis.
    pub desired_force: Vec<SpatialFunction>,
    /// The grid a demonstration's traced path is written on.
    pub grid: Grid,
    /// Give up if the end is not reached within this time on the robot's clock.
    pub max_duration_s: f64,
}

impl TrialSpec {
    /// Trial `j` (from 1) of a prepared scenario, starting at `start` (the
    /// offset per axis), at the robot's own pace, with twice the planned
    /// duration and 10 s to reach the end.
    pub fn for_scenario(prepared: &silc_sim::Prepared, j: usize, start: &[f64]) -> Self {
        let config = &prepared.config;
        let mut start_offsets = [0.0; MAX_AXES];
        start_offsets[..start.len()].copy_from_slice(start);
        let length = prepared.path.length();
        let planned = prepared
            .plans
            .get(j.saturating_sub(1))
            .map_or(0.0, |p| p.duration(length));
        Self {
            plan: TrialPlan {
                trial: j as u32,
                path: config.path.clone(),
                start_offsets,
                speed_m_s: None,
            },
            desired_force: config.desired_forces(prepared.axes),
            grid: Grid {
                length,
                cell: config.grid_cell_m,
            },
            max_duration_s: 2.0 * planned + 10.0,
        }
    }
}

/// Samples per batch (10 ms at 1 kHz, so that the live view lags little);
/// a batch also leaves after [`BATCH_MAX_AGE`]. Storage gathers batches
/// into larger writes.
const BATCH_SAMPLES: usize = 10;
const BATCH_MAX_AGE: Duration = Duration::from_millis(10);

/// Runs trials of one robot with one controller.
pub struct Runner<R> {
    robot: R,
    controller: Controller,
    pace: Pace,
    stop: Arc<AtomicBool>,
}

impl<R: Robot> Runner<R> {
    pub fn new(robot: R, controller: Controller, pace: Pace) -> Self {
        Self::with_stop(robot, controller, pace, Arc::new(AtomicBool::new(false)))
    }

    /// A runner stopped by `stop` (set it to stop the running trial).
    pub fn with_stop(robot: R, controller: Controller, pace: Pace, stop: Arc<AtomicBool>) -> Self {
        Self {
            robot,
            controller,
            pace,
            stop,
        }
    }

    /// Set it to stop the running trial (the robot holds; the trial is
    /// aborted by the operator). Cleared when a trial ends.
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.stop)
    }

    pub fn robot(&self) -> &R {
        &self.robot
    }

    pub fn robot_mut(&mut self) -> &mut R {
        &mut self.robot
    }

    /// The robot back, for its next runner.
    pub fn into_robot(self) -> R {
        self.robot
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }

    /// Plays one trial to its end, sending its samples to `out`.
    pub fn run_trial(&mut self, spec: &TrialSpec, out: &Outputs) -> TrialReport {
        let trial = spec.plan.trial;
        let axes = self.robot.info().axes;
        let mut run = TrialRun::new(trial, axes, spec);
        send_storage(out, Event::Started { trial }, &mut run.storage_waits);
        if let Some(live) = &out.live {
            let _ = live.try_send(Event::Started { trial });
        }
        let status = match self.robot.start_trial(&spec.plan) {
            Err(e) => TrialStatus::Aborted { reason: e.into() },
            Ok(()) => {
                self.controller.begin_trial(0.0);
                let status = self.ticks(spec, &mut run, out);
                if status == TrialStatus::Completed {
                    self.controller.end_trial();
                } else {
                    if let Err(e) = self.robot.hold() {
                        tracing::warn!("hold at the trial's end failed: {e}");
                    }
                    self.controller.abort_trial();
                }
                status
            }
        };
        run.flush(out);
        if let Err(e) = self.robot.end_trial(status == TrialStatus::Completed) {
            tracing::warn!("ending the trial on the robot failed: {e}");
        }
        self.stop.store(false, Ordering::SeqCst);
        let report = run.report(status, &self.controller);
        send_storage(out, Event::Ended(Box::new(report.clone())), &mut 0);
        if let Some(live) = &out.live {
            let _ = live.try_send(Event::Ended(Box::new(report.clone())));
        }
        report
    }

    fn ticks(&mut self, spec: &TrialSpec, run: &mut TrialRun, out: &Outputs) -> TrialStatus {
        let info = self.robot.info();
        let axes = info.axes;
        let dt = 1.0 / info.rate_hz;
        let paced = info.clock == Clock::Runner;
        let mut pacer = Pacer::new(
            dt,
            if paced {
                self.pace
            } else {
                Pace::AsFastAsPossible
            },
        );
        let mut force_error = [0.0; MAX_AXES];
        loop {
            if self.stop.load(Ordering::Relaxed) {
                return TrialStatus::Aborted {
                    reason: AbortReason::Operator,
                };
            }
            let state = match self.robot.read_state() {
                Ok(s) => s,
                Err(e) => return TrialStatus::Aborted { reason: e.into() },
            };
            if state.t_s > spec.max_duration_s {
                return TrialStatus::Aborted {
                    reason: AbortReason::TooLong {
                        limit_s: spec.max_duration_s,
                    },
                };
            }
            for (i, e) in force_error.iter_mut().enumerate().take(axes) {
                *e = state.force_n[i] - spec.desired_force[i].eval(state.s_m);
            }
            let sample = Sample {
                t_s: state.t_s,
                s_m: state.s_m,
                speed_m_s: state.speed_m_s,
                position_m: &state.position_m[..axes],
                velocity_m_s: &state.velocity_m_s[..axes],
                force_n: &state.force_n[..axes],
            };
            let references = match self.controller.tick(&sample, &force_error[..axes], dt) {
                Ok(r) => r,
                Err(e) => {
                    return TrialStatus::Aborted {
                        reason: AbortReason::Refused {
                            message: e.to_string(),
                        },
                    };
                }
            };
            let mut reference = [0.0; MAX_AXES];
            reference[..axes].copy_from_slice(references);
            if let Err(e) = self.robot.send_reference(&mut reference[..axes]) {
                run.record(&state, &force_error, reference, out);
                return TrialStatus::Aborted { reason: e.into() };
            }
            run.record(&state, &force_error, reference, out);
            if state.at_end {
                return TrialStatus::Completed;
            }
            run.deadline_misses += pacer.wait();
        }
    }
}

/// Sends to storage, waiting if it is full (and counting that).
fn send_storage(out: &Outputs, event: Event, waits: &mut u64) {
    match out.storage.try_send(event) {
        Ok(()) => {}
        Err(TrySendError::Full(event)) => {
            *waits += 1;
            if out.storage.send(event).is_err() {
                tracing::error!("storage channel closed: samples cannot be kept");
            }
        }
        Err(TrySendError::Disconnected(_)) => {
            tracing::error!("storage channel closed: samples cannot be kept");
        }
    }
}

/// The bookkeeping of one trial.
struct TrialRun {
    trial: u32,
    axes: usize,
    batch: Vec<TrialSample>,
    batch_started: Instant,
    force: ErrorStats,
    path_sq: f64,
    path_known: bool,
    samples: u64,
    first_t: Option<f64>,
    last_t: f64,
    first_s: f64,
    last_s: f64,
    deadline_misses: u64,
    live_dropped: u64,
    storage_waits: u64,
    traced: Vec<Profile>,
    traced_last: Option<(f64, [f64; MAX_AXES])>,
}

impl TrialRun {
    fn new(trial: u32, axes: usize, spec: &TrialSpec) -> Self {
        Self {
            trial,
            axes,
            batch: Vec::with_capacity(BATCH_SAMPLES),
            batch_started: Instant::now(),
            force: ErrorStats::default(),
            path_sq: 0.0,
            path_known: true,
            samples: 0,
            first_t: None,
            last_t: 0.0,
            first_s: 0.0,
            last_s: 0.0,
            deadline_misses: 0,
            live_dropped: 0,
            storage_waits: 0,
            traced: (0..axes)
                .map(|i| Profile::constant(spec.grid, spec.plan.start_offsets[i]))
                .collect(),
            traced_last: None,
        }
    }

    fn record(
        &mut self,
        state: &State,
        force_error: &[f64; MAX_AXES],
        reference: [f64; MAX_AXES],
        out: &Outputs,
    ) {
        let n = self.axes;
        self.force
            .push(silc_learner::metrics::norm(&force_error[..n]));
        match state.target_m {
            Some(t) => {
                self.path_sq += (0..n)
                    .map(|i| (state.position_m[i] - t[i]).powi(2))
                    .sum::<f64>();
            }
            None => self.path_known = false,
        }
        if self.first_t.is_none() {
            self.first_t = Some(state.t_s);
            self.first_s = state.s_m;
        }
        self.last_t = state.t_s;
        self.last_s = state.s_m;
        self.samples += 1;
        // The traced path, for a demonstration.
        match self.traced_last {
            Some((s0, x0)) => {
                for (i, traced) in self.traced.iter_mut().enumerate() {
                    traced.write_segment((s0, x0[i]), (state.s_m, state.position_m[i]), |_| {});
                }
            }
            None => {
                for i in 0..n {
                    self.traced[i].write_if_node(state.s_m, state.position_m[i]);
                }
            }
        }
        self.traced_last = Some((state.s_m, state.position_m));
        self.batch.push(TrialSample {
            t_s: state.t_s,
            s_m: state.s_m,
            speed_m_s: state.speed_m_s,
            position_m: state.position_m,
            velocity_m_s: state.velocity_m_s,
            force_n: state.force_n,
            reference_m: reference,
        });
        if self.batch.len() >= BATCH_SAMPLES || self.batch_started.elapsed() >= BATCH_MAX_AGE {
            self.flush(out);
        }
    }

    fn flush(&mut self, out: &Outputs) {
        if self.batch.is_empty() {
            return;
        }
        let samples = Arc::new(std::mem::replace(
            &mut self.batch,
            Vec::with_capacity(BATCH_SAMPLES),
        ));
        self.batch_started = Instant::now();
        if let Some(live) = &out.live
            && live
                .try_send(Event::Samples {
                    trial: self.trial,
                    samples: Arc::clone(&samples),
                })
                .is_err()
        {
            self.live_dropped += 1;
        }
        send_storage(
            out,
            Event::Samples {
                trial: self.trial,
                samples,
            },
            &mut self.storage_waits,
        );
    }

    fn report(self, status: TrialStatus, controller: &Controller) -> TrialReport {
        let duration = self.last_t - self.first_t.unwrap_or(self.last_t);
        let learning = controller.learner();
        let passive = matches!(controller, Controller::Passive { .. });
        TrialReport {
            trial: self.trial,
            status,
            samples: self.samples,
            duration_s: duration,
            speed_m_s: if duration > 0.0 {
                (self.last_s - self.first_s).abs() / duration
            } else {
                0.0
            },
            mean_abs_force_error_n: self.force.mean_abs(),
            rms_force_error_n: self.force.rms(),
            max_abs_force_error_n: self.force.max_abs(),
            rms_path_error_m: (self.path_known && self.samples > 0)
                .then(|| (self.path_sq / (self.samples as usize * self.axes) as f64).sqrt()),
            deadline_misses: self.deadline_misses,
            live_dropped: self.live_dropped,
            storage_waits: self.storage_waits,
            profile: learning.map(|l| l.profiles().cloned().collect()),
            traced: passive.then_some(self.traced),
        }
    }
}

/// Keeps a runner-paced loop on its period: sleeps until shortly before the
/// deadline, then spins.
struct Pacer {
    period: Option<Duration>,
    next: Instant,
}

/// Sleep until this long before a deadline, then spin.
const SPIN: Duration = Duration::from_micros(150);

impl Pacer {
    fn new(dt_s: f64, pace: Pace) -> Self {
        let period = match pace {
            Pace::Scaled(k) if k.is_finite() && k > 0.0 => Some(Duration::from_secs_f64(dt_s / k)),
            _ => None,
        };
        Self {
            period,
            next: Instant::now(),
        }
    }

    /// Waits for the next tick; returns 1 if this one's deadline was missed.
    fn wait(&mut self) -> u64 {
        let Some(period) = self.period else {
            return 0;
        };
        self.next += period;
        let now = Instant::now();
        if now > self.next {
            // Missed: start counting again from now rather than rushing.
            self.next = now;
            return 1;
        }
        if let Some(sleep) = (self.next - now).checked_sub(SPIN) {
            std::thread::sleep(sleep);
        }
        while Instant::now() < self.next {
            std::hint::spin_loop();
        }
        0
    }
}
