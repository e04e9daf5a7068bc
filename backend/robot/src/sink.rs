//! Where a trial's ticks go: in memory for a simulation ([`MemorySink`]),
//! or in batches through bounded channels to storage and the live view
//! ([`ChannelSink`]: the live view's may drop, counted; storage's never do,
//! the runner waits and counts the waits).

use std::sync::Arc;
use std::sync::mpsc::{SyncSender, TrySendError};
use std::time::{Duration, Instant};

use silc_learner::TrialSample;

use crate::adapter::{MAX_AXES, State};
use crate::report::{Event, TrialReport};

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
