//! A trial as a small pipeline of named stages, each with one owner: the
//! control stage (the runner at the control rate, on a real-time thread)
//! feeds the storage stage and the live stage through bounded channels;
//! one thread owns the pipeline, runs the storage stage itself, joins the
//! other two, and only then lets the robot go.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc::{Receiver, sync_channel};
use std::time::Duration;

use silc_learner::{Controller, TrialKind};
use silc_robot::{ChannelSink, Event, Guarded, Pace, Robot, Runner, TrialSpec};
use tokio::sync::broadcast;

use crate::claim::RobotClaim;
use crate::error::ApiError;
use crate::state::{AppState, Live, unix_ms};
use crate::trial_store::Writer;

/// A robot behind its safety limits.
pub(crate) type BoxedRobot = Guarded<Box<dyn Robot + Send>>;

/// What the control stage runs.
pub(crate) struct TrialJob {
    pub robot: BoxedRobot,
    pub controller: Box<dyn Controller>,
    pub spec: TrialSpec,
    pub stop: Arc<AtomicBool>,
    /// Until when the robot's lease is this server's: the runner stops
    /// past it.
    pub lease_until_ms: Arc<std::sync::atomic::AtomicU64>,
}

/// How long a trial runs on while the database does not answer, unless
/// the server is told otherwise (`--storage-outage-s`): its samples wait
/// in memory (30 s at 1 kHz: about 6 MB) and are written when it answers
/// again; past this the trial is stopped, `storage unavailable`, and what
/// it has is written when the database is back.
pub const STORAGE_OUTAGE_BOUND: Duration = Duration::from_secs(30);

/// The samples waiting for the storage stage (a second at 4 kHz: the
/// control stage waits beyond it, and counts the waits).
const STORE_QUEUE: usize = 4096;

/// The batches waiting for the live stage (it holds back what its clients
/// cannot take yet, itself).
const LIVE_QUEUE: usize = 256;

/// The control stage: one trial through the runner; the robot lent to it
/// goes back as the runner drops it.
struct Control {
    job: TrialJob,
    pace: Pace,
    sink: ChannelSink,
}

impl Control {
    fn run(self) {
        // Real-time priority where the system grants it (root or an rtprio
        // limit): the loop keeps its period under load.
        if let Err(e) = silc_robot::realtime::promote_current_thread(70) {
            tracing::debug!("the control thread keeps normal priority: {e}");
        }
        let Self {
            job,
            pace,
            mut sink,
        } = self;
        let mut runner = Runner::with_stop(job.robot, job.controller, pace, job.stop)
            .with_lease(job.lease_until_ms);
        runner.run_trial(&job.spec, &mut sink);
    }
}

/// The live stage: the trial's batches to the session's live clients.
struct Forward {
    rx: Receiver<Event>,
    live: broadcast::Sender<Arc<Live>>,
    trial: i64,
    kind: TrialKind,
}

impl Forward {
    fn run(self) {
        forward_live(&self.rx, &self.live, self.trial, self.kind);
    }
}

/// The storage stage: samples in batches, the trial's end
/// ([`crate::trial_store`]).
struct Store {
    state: Arc<AppState>,
    writer: Writer,
    rx: Receiver<Event>,
}

impl Store {
    fn run(self) {
        crate::trial_store::store_trial(&self.state, &self.writer, self.rx);
    }
}

/// A trial's stages, wired, and the robot's claim they hold.
pub(crate) struct TrialPipeline {
    control: Control,
    forward: Forward,
    store: Store,
    claim: RobotClaim,
}

impl TrialPipeline {
    /// The stages of `job`'s trial, their channels bounded.
    pub fn new(state: &Arc<AppState>, job: TrialJob, writer: Writer, claim: RobotClaim) -> Self {
        let (store_tx, store_rx) = sync_channel::<Event>(STORE_QUEUE);
        let (live_tx, live_rx) = sync_channel::<Event>(LIVE_QUEUE);
        Self {
            forward: Forward {
                rx: live_rx,
                live: state.live(writer.trial.session_id),
                trial: writer.trial.number,
                kind: writer.trial.kind,
            },
            control: Control {
                job,
                pace: state.pace,
                sink: ChannelSink::new(store_tx, Some(live_tx)),
            },
            store: Store {
                state: Arc::clone(state),
                writer,
                rx: store_rx,
            },
            claim,
        }
    }

    /// Starts the pipeline's own thread.
    ///
    /// # Errors
    /// No thread (the claim is let go).
    pub fn start(self) -> Result<(), ApiError> {
        let id = self.store.writer.trial.id;
        std::thread::Builder::new()
            .name(format!("silc-trial-{id}"))
            .spawn(move || self.run(id))
            .map(|_| ())
            .map_err(|e| ApiError::internal(e.to_string()))
    }

    /// The control and live stages on threads of their own, the storage
    /// stage here; all three joined, then the robot let go. A stage that
    /// cannot start drops its end of the channels: the storage stage then
    /// keeps the trial as aborted, the control loop never having run.
    fn run(self, id: i64) {
        let Self {
            control,
            forward,
            store,
            claim,
        } = self;
        std::thread::scope(|scope| {
            let started = std::thread::Builder::new()
                .name(format!("silc-rt-{id}"))
                .spawn_scoped(scope, move || control.run());
            if let Err(e) = started {
                tracing::error!("trial {id}: the control thread cannot start: {e}");
            }
            let started = std::thread::Builder::new()
                .name(format!("silc-live-{id}"))
                .spawn_scoped(scope, move || forward.run());
            if let Err(e) = started {
                tracing::error!("trial {id}: the live forwarder cannot start: {e}");
            }
            store.run();
        });
        drop(claim);
    }
}

fn forward_live(
    rx: &Receiver<Event>,
    live: &broadcast::Sender<Arc<Live>>,
    trial: i64,
    kind: TrialKind,
) {
    for e in rx {
        let msg = match e {
            Event::Started { .. } => Live::Started { trial, kind },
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
