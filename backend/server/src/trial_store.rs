//! A trial's storage writer: its samples in batches while it runs (kept in
//! memory while the database does not answer, within a bound), its end,
//! a demonstration's path kept, the live clients told.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use silc_learner::{Profile, TeachingSession, TrialSample, TrialState, suggest_accept};
use silc_robot::{Event, TrialReport, TrialStatus};
use silc_storage::TrialEnd;

use crate::persist::{TRIES_PAST_A_FAULT, until_stored, within};
use crate::state::{AppState, Live};

/// What the storage writer needs to know of the trial.
pub(crate) struct Writer {
    pub trial: silc_storage::Trial,
    pub threshold: f64,
    /// A demonstration whose traced path becomes the initial path.
    pub keep_demonstration: bool,
    pub model: TeachingSession,
    /// Stops the trial when its samples have had nowhere to go for too long.
    pub stop: Arc<AtomicBool>,
    /// Who stopped it from another station, if someone did.
    pub stopped_by: Arc<std::sync::OnceLock<String>>,
}

/// Samples are stored at least this often while a trial runs.
pub(crate) const STORE_EVERY: Duration = Duration::from_millis(250);

/// Stores a trial's samples in batches (at least every 250 ms) and its end.
pub(crate) fn store_trial(state: &Arc<AppState>, writer: &Writer, rx: Receiver<Event>) {
    let mut batches = Batches::new(state, writer.trial.id);
    let mut report: Option<TrialReport> = None;
    loop {
        match rx.recv_timeout(STORE_EVERY) {
            Ok(Event::Samples { samples, .. }) => batches.pending.extend_from_slice(&samples),
            Ok(Event::Ended(r)) => report = Some(*r),
            Ok(Event::Started { .. }) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
        batches.flush_when_due();
        if batches.outage_past_bound() || batches.fenced {
            writer.stop.store(true, Ordering::Relaxed);
        }
    }
    // The end: what is left, written once the database answers (the trial
    // is over, the robot holds; this thread keeps the robot's claim until
    // then, and the database being down refuses new trials anyway).
    batches.flush_all();
    let report = report.unwrap_or_else(|| {
        // The control loop never ran (its thread could not start): the
        // trial is kept, aborted, rather than left running.
        tracing::error!("trial {} ended without a report", writer.trial.id);
        TrialReport::never_ran(
            writer.trial.number as u32,
            silc_robot::AbortReason::Fault {
                message: "the trial's control loop could not start".into(),
            },
        )
    });
    finish_trial(
        state,
        writer,
        &report,
        batches.gave_up.then_some(batches.bound),
    );
}

/// A trial's samples on their way to the database: the batch waiting, the
/// next one's place, and the database's outage (since when it refuses
/// them, and whether the trial was stopped for it).
struct Batches<'a> {
    state: &'a AppState,
    trial_id: i64,
    bound: Duration,
    pending: Vec<TrialSample>,
    seq: i64,
    last_flush: Instant,
    down_since: Option<Instant>,
    gave_up: bool,
    /// The trial no longer runs in the database (another server took the
    /// robot over and interrupted it, or it is gone): nothing more is
    /// stored, and the trial is stopped.
    fenced: bool,
}

impl<'a> Batches<'a> {
    fn new(state: &'a AppState, trial_id: i64) -> Self {
        Self {
            state,
            trial_id,
            bound: state.storage_outage_bound,
            pending: Vec::new(),
            seq: 0,
            last_flush: Instant::now(),
            down_since: None,
            gave_up: false,
            fenced: false,
        }
    }

    /// Writes the batch every `STORE_EVERY`, or sooner when it is large.
    fn flush_when_due(&mut self) {
        if self.last_flush.elapsed() >= STORE_EVERY || self.pending.len() >= 2000 {
            self.flush();
            self.last_flush = Instant::now();
        }
    }

    /// Writes everything left, waiting for the database as long as it is
    /// down; a batch it refuses for another reason is tried a few times.
    fn flush_all(&mut self) {
        let mut faults = 0;
        while !self.pending.is_empty() {
            faults += u32::from(self.flush() == Flushed::Fault);
            if faults >= TRIES_PAST_A_FAULT {
                tracing::error!(
                    "trial {}: {} samples refused {faults} times are dropped",
                    self.trial_id,
                    self.pending.len()
                );
                self.pending.clear();
            }
            if !self.pending.is_empty() {
                std::thread::sleep(STORE_EVERY);
            }
        }
    }

    /// Whether the database has refused the samples for longer than the
    /// bound, said once: the trial is to be stopped.
    fn outage_past_bound(&mut self) -> bool {
        if self.gave_up || self.down_since.is_none_or(|t| t.elapsed() <= self.bound) {
            return false;
        }
        tracing::error!(
            "trial {}: the database has not answered for {} s: stopping the trial",
            self.trial_id,
            self.bound.as_secs_f64()
        );
        self.gave_up = true;
        true
    }

    fn flush(&mut self) -> Flushed {
        if self.pending.is_empty() {
            return Flushed::Done;
        }
        let stored = within(
            self.state,
            self.state
                .storage
                .append_samples(self.trial_id, self.seq, &self.pending),
        );
        match stored {
            Err(
                e @ (silc_storage::StorageError::Conflict { .. }
                | silc_storage::StorageError::NotFound { .. }),
            ) => {
                tracing::warn!(
                    "trial {}: {e}; {} samples dropped, the trial stopped",
                    self.trial_id,
                    self.pending.len()
                );
                self.fenced = true;
                self.pending.clear();
                Flushed::Done
            }
            Ok(()) => {
                if let Some(t) = self.down_since.take() {
                    tracing::info!(
                        "trial {}: the database answers again; {} samples kept in memory for {:.1} s written",
                        self.trial_id,
                        self.pending.len(),
                        t.elapsed().as_secs_f64()
                    );
                }
                self.seq += self.pending.len() as i64;
                self.pending.clear();
                Flushed::Done
            }
            Err(e) => {
                if self.down_since.is_none() {
                    tracing::warn!(
                        "storing samples of trial {} failed ({e}): keeping them in memory for up to {} s",
                        self.trial_id,
                        self.bound.as_secs_f64()
                    );
                    self.down_since = Some(Instant::now());
                }
                if e.is_unavailable() {
                    Flushed::Down
                } else {
                    Flushed::Fault
                }
            }
        }
    }
}

/// What became of a batch: stored (or dropped for a trial that no longer
/// runs), kept for the database being down, kept after another failure.
#[derive(Debug, PartialEq, Eq)]
enum Flushed {
    Done,
    Down,
    Fault,
}

/// Stores a trial's end (waiting for the database), keeps a demonstration's
/// path where asked, and tells the live clients. `gave_up`: the trial was
/// stopped after the database had not answered for that long.
fn finish_trial(
    state: &Arc<AppState>,
    writer: &Writer,
    report: &TrialReport,
    gave_up: Option<Duration>,
) {
    let trial = &writer.trial;
    let (status, reason) = match (&report.status, gave_up) {
        (_, Some(bound)) => (
            TrialState::Aborted,
            Some(format!(
                "storage unavailable: the database did not answer for {} s; the trial was stopped, its samples kept",
                bound.as_secs_f64()
            )),
        ),
        (TrialStatus::Completed, None) => (TrialState::Completed, None),
        // Stopped from another station: who and where.
        (
            TrialStatus::Aborted {
                reason: silc_robot::AbortReason::Operator,
            },
            None,
        ) if writer.stopped_by.get().is_some() => (
            TrialState::Aborted,
            writer.stopped_by.get().map(|by| format!("stopped by {by}")),
        ),
        (TrialStatus::Aborted { reason }, None) => (TrialState::Aborted, Some(reason.to_string())),
    };
    let profile = report
        .profile
        .as_deref()
        .filter(|_| status == TrialState::Completed);
    // A trial that ended before its first sample has no figures.
    let figure = |x: f64| (report.samples > 0).then_some(x);
    let end = TrialEnd {
        status,
        abort_reason: reason.as_deref(),
        speed_m_s: figure(report.speed_m_s),
        mean_abs_force_error_n: figure(report.mean_abs_force_error_n),
        rms_force_error_n: figure(report.rms_force_error_n),
        max_abs_force_error_n: figure(report.max_abs_force_error_n),
        measured_mean_abs_force_error_n: figure(report.measured_mean_abs_force_error_n),
        true_mean_abs_force_error_n: report
            .true_mean_abs_force_error_n
            .filter(|_| report.samples > 0),
        rms_path_error_m: report.rms_path_error_m,
        deadline_misses: report.deadline_misses,
        live_dropped: report.live_dropped,
        profile,
    };
    // Begun before the end is stored: in `auto`, a client told the end
    // finds the next trial waiting for the tuning.
    let tuning = (status == TrialState::Completed && report.samples > 0)
        .then(|| crate::tuning::begin(state, trial, writer.model.tuning))
        .flatten();
    let what = format_args!("the end of trial {}", trial.id);
    let stored = match until_stored(state, &what, || state.storage.finish_trial(trial.id, &end)) {
        Ok(t) => t,
        Err(e) => {
            // Not left running: the trial ends aborted without its
            // figures, saying why.
            tracing::error!("storing the end of trial {} failed: {e}", trial.id);
            let reason = format!("the end of the trial could not be stored: {e}");
            let bare = TrialEnd {
                status: TrialState::Aborted,
                abort_reason: Some(&reason),
                speed_m_s: None,
                mean_abs_force_error_n: None,
                rms_force_error_n: None,
                max_abs_force_error_n: None,
                measured_mean_abs_force_error_n: None,
                true_mean_abs_force_error_n: None,
                rms_path_error_m: None,
                profile: None,
                ..end
            };
            match until_stored(state, &what, || state.storage.finish_trial(trial.id, &bare)) {
                Ok(t) => t,
                Err(e) => {
                    tracing::error!("trial {} is left as stored: {e}", trial.id);
                    if let Some(begun) = tuning {
                        crate::tuning::abandon(
                            state,
                            begun,
                            &format!("trial {}'s end could not be stored", trial.number),
                        );
                    }
                    return;
                }
            }
        }
    };
    if let (true, TrialStatus::Completed, Some(traced)) =
        (writer.keep_demonstration, &report.status, &report.traced)
    {
        keep_demonstration(state, trial.session_id, trial.number, &writer.model, traced);
    }
    let suggest = suggest_accept(
        stored.kind,
        stored.status,
        stored.mean_abs_force_error_n,
        writer.threshold,
    );
    let ended = tuning.map(|t| (t, stored.clone()));
    let _ = state.live(trial.session_id).send(Arc::new(Live::Ended {
        trial: Box::new(stored),
        suggest_accept: suggest,
    }));
    if let Some((begun, trial)) = ended {
        crate::tuning::spawn(state, begun, trial);
    }
}

/// The traced path of a demonstration as the session's initial path.
fn keep_demonstration(
    state: &Arc<AppState>,
    session_id: i64,
    number: i64,
    model: &TeachingSession,
    traced: &[Profile],
) {
    let mut model = model.clone();
    model.initial_path_m = Some(traced.iter().map(Profile::to_function).collect());
    let rt = state.runtime.clone();
    let result = rt.block_on(state.storage.replace_initial_path(
        session_id,
        &model,
        &format!("{{\"initial_path_from_trial\": {number}}}"),
    ));
    if let Err(e) = result {
        tracing::error!("keeping demonstration {number} failed: {e}");
    }
}
