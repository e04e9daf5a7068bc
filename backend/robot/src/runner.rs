//! The trial runner: read the state, let the controller decide, command the
//! robot, at the control rate. Every tick goes to a [`Sink`]: in memory for
//! a simulation ([`MemorySink`]), or in batches through bounded channels to
//! storage and the live view ([`ChannelSink`]: the live view's may drop,
//! counted; storage's never do, the runner waits and counts the waits).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
pub use silc_learner::TrialSample;
use silc_learner::controller::learned_profiles;
use silc_learner::{Controller, ErrorStats, Grid, Profile, Sample, SpatialFunction};

use crate::adapter::{Clock, MAX_AXES, Robot, State, TrialPlan};
use crate::error::RobotError;
use crate::safety::Violation;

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
    /// Mean |f − fd| of the force as it is, before the sensor, where the
    /// robot knows it (simulators with sensor noise, bias or lag).
    pub true_mean_abs_force_error_n: Option<f64>,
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

impl TrialReport {
    /// The report of a trial that never ran (its loop could not start).
    pub fn never_ran(trial: u32, reason: AbortReason) -> Self {
        Self {
            trial,
            status: TrialStatus::Aborted { reason },
            samples: 0,
            duration_s: 0.0,
            speed_m_s: 0.0,
            mean_abs_force_error_n: 0.0,
            rms_force_error_n: 0.0,
            max_abs_force_error_n: 0.0,
            rms_path_error_m: None,
            true_mean_abs_force_error_n: None,
            deadline_misses: 0,
            live_dropped: 0,
            storage_waits: 0,
            profile: None,
            traced: None,
        }
    }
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

/// What a sink counted over a trial.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SinkCounts {
    /// Sample batches the live view could not take.
    pub live_dropped: u64,
    /// Times the runner had to wait for storage.
    pub storage_waits: u64,
}

/// Where a trial's ticks go: memory, storage, the live view.
///
/// The runner calls [`started`](Self::started), then
/// [`record`](Self::record) on every tick, then [`flush`](Self::flush) and
/// [`ended`](Self::ended). `record` runs inside the control loop: it must
/// not block for long.
pub trait Sink {
    /// Trial `trial` begins.
    fn started(&mut self, _trial: u32) {}

    /// One tick: the sample as recorded, and the robot's state it came from
    /// (for what a sample does not hold, such as a simulator's target path).
    fn record(&mut self, sample: &TrialSample, state: &State);

    /// Sends on whatever is held back; says what was counted in the trial.
    fn flush(&mut self) -> SinkCounts {
        SinkCounts::default()
    }

    /// The trial ended with `report`.
    fn ended(&mut self, _report: &TrialReport) {}
}

/// Samples per batch (10 ms at 1 kHz, so that the live view lags little);
/// a batch also leaves after [`BATCH_MAX_AGE`]. Storage gathers batches
/// into larger writes.
const BATCH_SAMPLES: usize = 10;
const BATCH_MAX_AGE: Duration = Duration::from_millis(10);

/// The sink of a server's trial: batches of samples to storage (never lost:
/// the runner waits when the channel is full) and to the live view (which
/// takes what it can).
#[derive(Debug)]
pub struct ChannelSink {
    storage: SyncSender<Event>,
    live: Option<SyncSender<Event>>,
    trial: u32,
    batch: Vec<TrialSample>,
    batch_started: Instant,
    counts: SinkCounts,
}

impl ChannelSink {
    pub fn new(storage: SyncSender<Event>, live: Option<SyncSender<Event>>) -> Self {
        Self {
            storage,
            live,
            trial: 0,
            batch: Vec::with_capacity(BATCH_SAMPLES),
            batch_started: Instant::now(),
            counts: SinkCounts::default(),
        }
    }

    /// Offers `event` to the live view; false if it could not take it.
    fn send_live(&mut self, event: Event) -> bool {
        match &self.live {
            Some(live) => live.try_send(event).is_ok(),
            None => true,
        }
    }

    /// Sends to storage, waiting if it is full (and counting that).
    fn send_storage(&mut self, event: Event) {
        match self.storage.try_send(event) {
            Ok(()) => {}
            Err(TrySendError::Full(event)) => {
                self.counts.storage_waits += 1;
                if self.storage.send(event).is_err() {
                    tracing::error!("storage channel closed: samples cannot be kept");
                }
            }
            Err(TrySendError::Disconnected(_)) => {
                tracing::error!("storage channel closed: samples cannot be kept");
            }
        }
    }

    fn send_batch(&mut self) {
        if self.batch.is_empty() {
            return;
        }
        let samples = Arc::new(std::mem::replace(
            &mut self.batch,
            Vec::with_capacity(BATCH_SAMPLES),
        ));
        self.batch_started = Instant::now();
        let trial = self.trial;
        if !self.send_live(Event::Samples {
            trial,
            samples: Arc::clone(&samples),
        }) {
            self.counts.live_dropped += 1;
        }
        self.send_storage(Event::Samples { trial, samples });
    }
}

impl Sink for ChannelSink {
    fn started(&mut self, trial: u32) {
        self.trial = trial;
        self.counts = SinkCounts::default();
        self.batch_started = Instant::now();
        self.send_storage(Event::Started { trial });
        self.send_live(Event::Started { trial });
    }

    fn record(&mut self, sample: &TrialSample, _state: &State) {
        self.batch.push(*sample);
        if self.batch.len() >= BATCH_SAMPLES || self.batch_started.elapsed() >= BATCH_MAX_AGE {
            self.send_batch();
        }
    }

    fn flush(&mut self) -> SinkCounts {
        self.send_batch();
        self.counts
    }

    fn ended(&mut self, report: &TrialReport) {
        let event = Event::Ended(Box::new(report.clone()));
        self.send_live(event.clone());
        self.send_storage(event);
    }
}

/// A simulation's sink: every `every`-th tick kept in memory, with the
/// simulator's target path where the robot knows it.
#[derive(Debug, Clone, Default)]
pub struct MemorySink {
    every: Option<usize>,
    tick: usize,
    /// The kept samples of the current trial.
    pub samples: Vec<TrialSample>,
    /// The target path at each kept sample (zero where unknown).
    pub targets_m: Vec<[f64; MAX_AXES]>,
}

impl MemorySink {
    /// Keeps every `every`-th tick (`None`: nothing, only the figures).
    pub fn new(every: Option<usize>) -> Self {
        Self {
            every,
            ..Self::default()
        }
    }

    /// The samples and targets of the trial just played, leaving the sink
    /// empty for the next.
    pub fn take(&mut self) -> (Vec<TrialSample>, Vec<[f64; MAX_AXES]>) {
        (
            std::mem::take(&mut self.samples),
            std::mem::take(&mut self.targets_m),
        )
    }
}

impl Sink for MemorySink {
    fn started(&mut self, _trial: u32) {
        self.tick = 0;
        self.samples.clear();
        self.targets_m.clear();
    }

    #[inline]
    fn record(&mut self, sample: &TrialSample, state: &State) {
        if let Some(every) = self.every
            && self.tick.is_multiple_of(every.max(1))
        {
            self.samples.push(*sample);
            self.targets_m.push(state.target_m.unwrap_or_default());
        }
        self.tick += 1;
    }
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

/// Runs trials of one robot with one controller.
pub struct Runner<R> {
    robot: R,
    controller: Box<dyn Controller>,
    pace: Pace,
    stop: Arc<AtomicBool>,
}

impl<R: Robot> Runner<R> {
    pub fn new(robot: R, controller: Box<dyn Controller>, pace: Pace) -> Self {
        Self::with_stop(robot, controller, pace, Arc::new(AtomicBool::new(false)))
    }

    /// A runner stopped by `stop` (set it to stop the running trial).
    pub fn with_stop(
        robot: R,
        controller: Box<dyn Controller>,
        pace: Pace,
        stop: Arc<AtomicBool>,
    ) -> Self {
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

    pub fn controller(&self) -> &dyn Controller {
        self.controller.as_ref()
    }

    pub fn controller_mut(&mut self) -> &mut dyn Controller {
        self.controller.as_mut()
    }

    /// Plays one trial to its end, every tick to `sink`.
    pub fn run_trial(&mut self, spec: &TrialSpec, sink: &mut dyn Sink) -> TrialReport {
        let trial = spec.plan.trial;
        let axes = self.robot.info().axes;
        let mut run = TrialRun::new(trial, axes, spec, self.controller.is_demonstration());
        sink.started(trial);
        let status = match self.robot.start_trial(&spec.plan) {
            Err(e) => TrialStatus::Aborted { reason: e.into() },
            Ok(()) => {
                self.controller
                    .limit_reference_rate(self.robot.reference_rate());
                self.controller.begin_trial(0.0);
                let status = self.ticks(spec, &mut run, sink);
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
        let counts = sink.flush();
        if let Err(e) = self.robot.end_trial(status == TrialStatus::Completed) {
            tracing::warn!("ending the trial on the robot failed: {e}");
        }
        self.stop.store(false, Ordering::SeqCst);
        let report = run.report(status, counts, self.controller.as_ref());
        sink.ended(&report);
        report
    }

    fn ticks(&mut self, spec: &TrialSpec, run: &mut TrialRun, sink: &mut dyn Sink) -> TrialStatus {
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
            let sent = self.robot.send_reference(&mut reference[..axes]);
            run.record(&state, &force_error, reference, sink);
            if let (Some(stats), Some(f)) = (&mut run.true_force, state.true_force_n) {
                let mut e = [0.0; MAX_AXES];
                for i in 0..axes {
                    e[i] = f[i] - (state.force_n[i] - force_error[i]);
                }
                stats.push(silc_learner::metrics::norm(&e[..axes]));
            } else {
                run.true_force = None;
            }
            if let Err(e) = sent {
                return TrialStatus::Aborted { reason: e.into() };
            }
            if state.at_end {
                return TrialStatus::Completed;
            }
            run.deadline_misses += pacer.wait();
        }
    }
}

/// The bookkeeping of one trial.
struct TrialRun {
    trial: u32,
    axes: usize,
    force: ErrorStats,
    /// Of the force before the sensor, while every state has it.
    true_force: Option<ErrorStats>,
    path_sq: f64,
    path_known: bool,
    samples: u64,
    first_t: Option<f64>,
    last_t: f64,
    first_s: f64,
    last_s: f64,
    deadline_misses: u64,
    /// The path the robot traced (demonstrations only).
    traced: Vec<Profile>,
    traced_last: Option<(f64, [f64; MAX_AXES])>,
    trace: bool,
}

impl TrialRun {
    fn new(trial: u32, axes: usize, spec: &TrialSpec, trace: bool) -> Self {
        Self {
            trial,
            axes,
            force: ErrorStats::default(),
            true_force: Some(ErrorStats::default()),
            path_sq: 0.0,
            path_known: true,
            samples: 0,
            first_t: None,
            last_t: 0.0,
            first_s: 0.0,
            last_s: 0.0,
            deadline_misses: 0,
            traced: if trace {
                (0..axes)
                    .map(|i| Profile::constant(spec.grid, spec.plan.start_offsets[i]))
                    .collect()
            } else {
                Vec::new()
            },
            traced_last: None,
            trace,
        }
    }

    fn record(
        &mut self,
        state: &State,
        force_error: &[f64; MAX_AXES],
        reference: [f64; MAX_AXES],
        sink: &mut dyn Sink,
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
        if self.trace {
            self.trace_path(state);
        }
        let sample = TrialSample {
            t_s: state.t_s,
            s_m: state.s_m,
            speed_m_s: state.speed_m_s,
            position_m: state.position_m,
            velocity_m_s: state.velocity_m_s,
            force_n: state.force_n,
            reference_m: reference,
        };
        sink.record(&sample, state);
    }

    /// The traced path of a demonstration: every node the robot crossed.
    fn trace_path(&mut self, state: &State) {
        match self.traced_last {
            Some((s0, x0)) => {
                for (i, traced) in self.traced.iter_mut().enumerate() {
                    traced.write_segment((s0, x0[i]), (state.s_m, state.position_m[i]), |_| {});
                }
            }
            None => {
                for (i, traced) in self.traced.iter_mut().enumerate() {
                    traced.write_if_node(state.s_m, state.position_m[i]);
                }
            }
        }
        self.traced_last = Some((state.s_m, state.position_m));
    }

    fn report(
        self,
        status: TrialStatus,
        counts: SinkCounts,
        controller: &dyn Controller,
    ) -> TrialReport {
        let duration = self.last_t - self.first_t.unwrap_or(self.last_t);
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
            true_mean_abs_force_error_n: self
                .true_force
                .filter(|s| s.count() > 0)
                .map(|s| s.mean_abs()),
            deadline_misses: self.deadline_misses,
            live_dropped: counts.live_dropped,
            storage_waits: counts.storage_waits,
            profile: learned_profiles(controller),
            traced: controller.is_demonstration().then_some(self.traced),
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
