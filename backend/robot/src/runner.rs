//! The trial runner: read the state, let the controller decide, command the
//! robot, at the control rate. Every tick goes to a [`Sink`] (see `sink`).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

pub use silc_learner::TrialSample;
use silc_learner::{
    Controller, ErrorStats, Grid, NominalPath, Profile, Sample, SpatialFunction, TeachingSession,
};

use crate::adapter::{Clock, MAX_AXES, Robot, State, TrialPlan};
pub use crate::report::{AbortReason, Event, TrialReport, TrialStatus};
use crate::safety::Guarded;
pub use crate::sink::{ChannelSink, MemorySink, Sink, SinkCounts, Tick};

/// How fast a runner-paced robot runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// Real time multiplied by a factor (1: real time).
    Scaled(f64),
    /// No waiting at all.
    AsFastAsPossible,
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
    /// Trace the robot's path on `grid` (a demonstration: its result).
    /// Off by default: a learning trial's loop does not pay for it.
    pub trace_path: bool,
}

impl TrialSpec {
    /// Trial `trial` (from 1) of `session` along its built `path` with
    /// `axes` normals, starting at `start`; `speed_m_s` told to the robot
    /// (a constant pace; `None`: the robot's own), `planned_s` the time the
    /// trial is planned to take, from which its time limit follows.
    pub fn new(
        session: &TeachingSession,
        path: &NominalPath,
        axes: usize,
        trial: u32,
        start: &[f64],
        speed_m_s: Option<f64>,
        planned_s: f64,
    ) -> Self {
        let mut start_offsets = [0.0; MAX_AXES];
        let n = start.len().min(MAX_AXES);
        start_offsets[..n].copy_from_slice(&start[..n]);
        Self {
            plan: TrialPlan {
                trial,
                path: session.path.clone(),
                start_offsets,
                speed_m_s,
                impedance: Some(session.impedance),
            },
            desired_force: session.desired_forces(axes),
            grid: Grid {
                length: path.length(),
                cell: session.grid_cell_m,
            },
            max_duration_s: silc_learner::trial_time_limit_s(planned_s),
            trace_path: false,
        }
    }

    /// Trial `trial` of a session on a robot with no simulated world: the
    /// session's planned pace told where it has one; planned at that pace,
    /// or at the slowest a trial is learned at.
    pub fn planned(
        session: &TeachingSession,
        path: &NominalPath,
        axes: usize,
        trial: u32,
        start: &[f64],
    ) -> Self {
        let speed = session.speed.as_ref().map(|p| p.speed(trial as usize));
        let pace = speed.unwrap_or(session.min_speed_m_s);
        Self::new(
            session,
            path,
            axes,
            trial,
            start,
            speed,
            path.length() / pace,
        )
    }
}

/// Now, in ms since the Unix epoch: the clock a robot's lease is kept by.
pub fn unix_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_millis()).unwrap_or(u64::MAX))
}

/// Runs trials of one robot with one controller.
/// Trials at the control rate on a robot behind its safety limits (the
/// runner takes no other: what ended a trial at a limit, the limit's own
/// reference rate, are the decorator's to say).
pub struct Runner<R> {
    robot: Guarded<R>,
    controller: Box<dyn Controller>,
    pace: Pace,
    stop: Arc<AtomicBool>,
    /// Until when (ms since the Unix epoch) the robot's lease lets this
    /// runner drive it, where a fleet shares it.
    lease_until_ms: Option<Arc<AtomicU64>>,
}

impl<R: Robot> Runner<R> {
    pub fn new(robot: Guarded<R>, controller: Box<dyn Controller>, pace: Pace) -> Self {
        Self::with_stop(robot, controller, pace, Arc::new(AtomicBool::new(false)))
    }

    /// A runner stopped by `stop` (set it to stop the running trial).
    pub fn with_stop(
        robot: Guarded<R>,
        controller: Box<dyn Controller>,
        pace: Pace,
        stop: Arc<AtomicBool>,
    ) -> Self {
        Self {
            robot,
            controller,
            pace,
            stop,
            lease_until_ms: None,
        }
    }

    /// The same runner, fenced by the robot's lease: a tick after
    /// `until_ms` (ms since the Unix epoch; renewed by the lease's keeper)
    /// ends the trial, the robot holding — a server that stalled past its
    /// lease must assume another drives the robot now.
    #[must_use]
    pub fn with_lease(mut self, until_ms: Arc<AtomicU64>) -> Self {
        self.lease_until_ms = Some(until_ms);
        self
    }

    /// Set it to stop the running trial (the robot holds; the trial is
    /// aborted by the operator). Cleared when a trial ends.
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.stop)
    }

    pub fn robot(&self) -> &Guarded<R> {
        &self.robot
    }

    pub fn robot_mut(&mut self) -> &mut Guarded<R> {
        &mut self.robot
    }

    /// The robot back, for its next runner.
    pub fn into_robot(self) -> Guarded<R> {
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
        let mut run = TrialRun::new(trial, axes, spec);
        sink.started(trial);
        let status = match self.robot.start_trial(&spec.plan) {
            // Stopped while the robot was getting ready: the operator's.
            Err(_) if self.stop.load(Ordering::Relaxed) => TrialStatus::Aborted {
                reason: AbortReason::Operator,
            },
            Err(e) => TrialStatus::Aborted { reason: e.into() },
            Ok(()) => {
                self.controller
                    .limit_reference_rate(self.robot.reference_rate());
                self.controller.begin_trial(0.0);
                // Compiled for the robot's axes, so that every loop over
                // them unrolls.
                let status = match axes {
                    1 => self.ticks::<1>(spec, &mut run, sink),
                    MAX_AXES => self.ticks::<MAX_AXES>(spec, &mut run, sink),
                    n => TrialStatus::Aborted {
                        reason: AbortReason::Refused {
                            message: format!(
                                "the robot has {n} axes: a trial drives 1 to {MAX_AXES}"
                            ),
                        },
                    },
                };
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
        // The robot is done: what the live view still waits for may go now.
        let counts = sink.settle().unwrap_or(counts);
        self.stop.store(false, Ordering::SeqCst);
        let report = run.report(status, counts, self.controller.as_ref());
        sink.ended(&report);
        report
    }

    /// How long ago the robot's lease ran out, where it did.
    fn lease_lapsed_ms(&self) -> Option<u64> {
        let until = self.lease_until_ms.as_ref()?.load(Ordering::Relaxed);
        let now = unix_ms();
        (now > until).then(|| now - until)
    }

    fn ticks<const N: usize>(
        &mut self,
        spec: &TrialSpec,
        run: &mut TrialRun,
        sink: &mut dyn Sink,
    ) -> TrialStatus {
        let info = self.robot.info();
        let axes = N;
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
        let fd = DesiredForce::of(spec);
        // The force error as the controller acted on it (the learner's ef).
        let mut acted = [0.0; MAX_AXES];
        // What the robot was last sent: a refused state is kept with it.
        let mut sent_reference = spec.plan.start_offsets;
        // One state for the trial, which the robot writes each tick.
        let mut state = State::default();
        loop {
            if self.stop.load(Ordering::Relaxed) {
                return TrialStatus::Aborted {
                    reason: AbortReason::Operator,
                };
            }
            if let Some(late_ms) = self.lease_lapsed_ms() {
                return TrialStatus::Aborted {
                    reason: AbortReason::LeaseLost { late_ms },
                };
            }
            match self.robot.read_state(&mut state) {
                Ok(()) => {}
                Err(e) => {
                    // The state that crossed a limit is the trial's last
                    // sample: what ended it is in the data.
                    if let Some(refused) = self.robot.refused_state() {
                        fd.errors(&refused, axes, &mut force_error);
                        self.controller
                            .acted_force_error(&force_error[..axes], &mut acted[..axes]);
                        run.record::<N>(&refused, [&force_error, &acted], sent_reference, sink);
                    }
                    return TrialStatus::Aborted { reason: e.into() };
                }
            }
            if state.t_s > spec.max_duration_s {
                return TrialStatus::Aborted {
                    reason: AbortReason::TooLong {
                        limit_s: spec.max_duration_s,
                    },
                };
            }
            fd.errors(&state, axes, &mut force_error);
            let sample = Sample {
                t_s: state.t_s,
                s_m: state.s_m,
                speed_m_s: state.speed_m_s,
                position_m: &state.position_m[..axes],
                velocity_m_s: &state.velocity_m_s[..axes],
                force_n: &state.force_n[..axes],
            };
            let references = match self.controller.tick_acting(
                &sample,
                &force_error[..axes],
                dt,
                &mut acted[..axes],
            ) {
                Ok(r) => r,
                Err(e) => {
                    return TrialStatus::Aborted {
                        reason: AbortReason::Refused {
                            message: e.to_string(),
                        },
                    };
                }
            };
            if references.len() != axes {
                return TrialStatus::Aborted {
                    reason: AbortReason::Refused {
                        message: format!(
                            "the controller gave {} references for {axes} axes",
                            references.len()
                        ),
                    },
                };
            }
            let mut reference = silc_learner::axes_array(references);
            let sent = self.robot.send_reference(&mut reference[..axes]);
            run.record::<N>(&state, [&force_error, &acted], reference, sink);
            sent_reference = reference;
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

/// A trial's desired force `fd(s)` along each normal, its constants read
/// once (most sessions') rather than evaluated each tick.
struct DesiredForce<'a> {
    functions: &'a [SpatialFunction],
    constant: [Option<f64>; MAX_AXES],
}

impl<'a> DesiredForce<'a> {
    fn of(spec: &'a TrialSpec) -> Self {
        Self {
            functions: &spec.desired_force,
            constant: std::array::from_fn(|i| {
                spec.desired_force
                    .get(i)
                    .and_then(SpatialFunction::as_constant)
            }),
        }
    }

    /// The force error `f − fd` along each of `axes` normals at `state`.
    #[inline(always)]
    fn errors(&self, state: &State, axes: usize, out: &mut [f64; MAX_AXES]) {
        for (i, e) in out.iter_mut().enumerate().take(axes) {
            let fd = match self.constant[i] {
                Some(fd) => fd,
                None => self.functions[i].eval(state.s_m),
            };
            *e = state.force_n[i] - fd;
        }
    }
}

/// The bookkeeping of one trial.
struct TrialRun {
    trial: u32,
    axes: usize,
    /// Of the force error as the controller acted on it (the headline).
    force: ErrorStats,
    /// Of the force error as measured, `f − fd`.
    measured: ErrorStats,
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
    /// The path the robot traced, where the spec asks for it.
    traced: Option<Vec<Profile>>,
    traced_last: Option<(f64, [f64; MAX_AXES])>,
}

impl TrialRun {
    fn new(trial: u32, axes: usize, spec: &TrialSpec) -> Self {
        Self {
            trial,
            axes,
            force: ErrorStats::default(),
            measured: ErrorStats::default(),
            true_force: Some(ErrorStats::default()),
            path_sq: 0.0,
            path_known: true,
            samples: 0,
            first_t: None,
            last_t: 0.0,
            first_s: 0.0,
            last_s: 0.0,
            deadline_misses: 0,
            traced: spec.trace_path.then(|| {
                (0..axes)
                    .map(|i| Profile::constant(spec.grid, spec.plan.start_offsets[i]))
                    .collect()
            }),
            traced_last: None,
        }
    }

    /// Records one tick: `measured` is `f − fd`, `acted` the force error
    /// as the controller acted on it, per axis.
    #[inline(always)]
    fn record<const N: usize>(
        &mut self,
        state: &State,
        [measured, acted]: [&[f64; MAX_AXES]; 2],
        reference: [f64; MAX_AXES],
        sink: &mut dyn Sink,
    ) {
        let n = N;
        self.force.push(silc_learner::metrics::norm(&acted[..n]));
        self.measured
            .push(silc_learner::metrics::norm(&measured[..n]));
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
        if self.traced.is_some() {
            self.trace_path(state);
        }
        sink.record(&Tick {
            state,
            reference_m: &reference,
            force_error_n: acted,
        });
    }

    /// The traced path of a demonstration: every node the robot crossed.
    fn trace_path(&mut self, state: &State) {
        let Some(traced) = self.traced.as_mut() else {
            return;
        };
        for (i, profile) in traced.iter_mut().enumerate() {
            match self.traced_last {
                Some((s0, x0)) => {
                    profile.write_segment((s0, x0[i]), (state.s_m, state.position_m[i]), |_| {});
                }
                None => {
                    profile.write_if_node(state.s_m, state.position_m[i]);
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
            measured_mean_abs_force_error_n: self.measured.mean_abs(),
            rms_path_error_m: (self.path_known && self.samples > 0)
                .then(|| (self.path_sq / (self.samples as usize * self.axes) as f64).sqrt()),
            true_mean_abs_force_error_n: self
                .true_force
                .filter(|s| s.count() > 0)
                .map(|s| s.mean_abs()),
            deadline_misses: self.deadline_misses,
            live_dropped: counts.live_dropped,
            storage_waits: counts.storage_waits,
            profile: controller.learned_profiles(),
            traced: self.traced,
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
