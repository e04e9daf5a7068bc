//! Where a trial's ticks go: in memory for a simulation ([`MemorySink`]),
//! or in batches through bounded channels to storage and the live view
//! ([`ChannelSink`]: storage's never drop, the runner waits and counts the
//! waits; the live view's hold back what it cannot take yet and send it with
//! the next batch, dropping only past [`LIVE_HOLD_SAMPLES`], counted).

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

    /// One tick: the robot's state, the reference sent, the force error
    /// acted on ([`Tick::sample`] the sample as recorded, built where a
    /// sink keeps it; the state has what a sample does not hold, such as a
    /// simulator's target path).
    fn record(&mut self, tick: &Tick<'_>);

    /// Sends on whatever is held back; says what was counted in the trial.
    fn flush(&mut self) -> SinkCounts {
        SinkCounts::default()
    }

    /// After the robot's trial has ended (no deadline any more): what is
    /// still held back may wait a while to go; the counts then, where they
    /// changed.
    fn settle(&mut self) -> Option<SinkCounts> {
        None
    }

    /// The trial ended with `report`.
    fn ended(&mut self, _report: &TrialReport) {}
}

/// One tick as the runner hands it to its sink, by reference: nothing is
/// copied for a sink that keeps nothing of it.
#[derive(Debug, Clone, Copy)]
pub struct Tick<'a> {
    /// The robot's state as read (and checked by its limits).
    pub state: &'a State,
    /// The reference sent, per axis.
    pub reference_m: &'a [f64; MAX_AXES],
    /// The force error as the controller acted on it, per axis.
    pub force_error_n: &'a [f64; MAX_AXES],
}

impl Tick<'_> {
    /// The sample as it is stored and streamed.
    #[inline]
    pub fn sample(&self) -> TrialSample {
        let s = self.state;
        TrialSample {
            t_s: s.t_s,
            s_m: s.s_m,
            speed_m_s: s.speed_m_s,
            position_m: s.position_m,
            velocity_m_s: s.velocity_m_s,
            force_n: s.force_n,
            reference_m: *self.reference_m,
            force_error_n: *self.force_error_n,
        }
    }
}

/// Samples per batch (10 ms at 1 kHz, so that the live view lags little);
/// a batch also leaves after [`BATCH_MAX_AGE`]. Storage gathers batches
/// into larger writes.
const BATCH_SAMPLES: usize = 10;
const BATCH_MAX_AGE: Duration = Duration::from_millis(10);

/// Samples held back for a live view that cannot take them yet (its
/// forwarder is not scheduled: a busy machine, the control loop at
/// real-time priority running a simulation at full speed): they go with the
/// next batch it takes. Past this many (2 min at 1 kHz, about 12 MB, what
/// the browser's charts hold) the oldest held batch is dropped and counted.
pub const LIVE_HOLD_SAMPLES: usize = 120_000;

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
    /// Batches the live view could not take yet, oldest first.
    live_held: std::collections::VecDeque<Arc<Vec<TrialSample>>>,
    live_held_samples: usize,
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
            live_held: std::collections::VecDeque::new(),
            live_held_samples: 0,
            counts: SinkCounts::default(),
        }
    }

    /// Offers `samples` to the live view, after whatever it could not take
    /// before: all of it in one batch when it has room, else held back.
    fn send_live_samples(&mut self, samples: Arc<Vec<TrialSample>>) {
        if self.live.is_none() {
            return;
        }
        self.live_held_samples += samples.len();
        self.live_held.push_back(samples);
        while self.live_held_samples > LIVE_HOLD_SAMPLES
            && let Some(oldest) = self.live_held.pop_front()
        {
            self.live_held_samples -= oldest.len();
            self.counts.live_dropped += 1;
        }
        let samples = if self.live_held.len() == 1 {
            Arc::clone(&self.live_held[0])
        } else {
            let mut all = Vec::with_capacity(self.live_held_samples);
            for b in &self.live_held {
                all.extend_from_slice(b);
            }
            Arc::new(all)
        };
        let trial = self.trial;
        if self.send_live(Event::Samples { trial, samples }) {
            self.live_held.clear();
            self.live_held_samples = 0;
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
        self.send_live_samples(Arc::clone(&samples));
        self.send_storage(Event::Samples { trial, samples });
    }
}

impl ChannelSink {
    /// What the live view could not take yet goes before the trial's end,
    /// waiting for room up to `patience_ms` (1 ms steps) rather than losing
    /// the trial's last samples; counted as dropped only past that.
    fn flush_live(&mut self, patience_ms: u32) {
        let Some(live) = &self.live else { return };
        if self.live_held.is_empty() {
            return;
        }
        let mut all = Vec::with_capacity(self.live_held_samples);
        for b in self.live_held.drain(..) {
            all.extend_from_slice(&b);
        }
        self.live_held_samples = 0;
        let mut event = Some(Event::Samples {
            trial: self.trial,
            samples: Arc::new(all),
        });
        for k in 0..=patience_ms {
            match live.try_send(event.take().expect("an event to send")) {
                Err(TrySendError::Full(back)) => {
                    event = Some(back);
                    if k < patience_ms {
                        std::thread::sleep(Duration::from_millis(1));
                    }
                }
                _ => break,
            }
        }
        // Not taken: held again (a later call may wait longer).
        if let Some(Event::Samples { samples, .. }) = event {
            self.live_held_samples = samples.len();
            self.live_held.push_back(samples);
        }
    }
}

impl Sink for ChannelSink {
    fn started(&mut self, trial: u32) {
        self.trial = trial;
        self.counts = SinkCounts::default();
        self.live_held.clear();
        self.live_held_samples = 0;
        self.batch_started = Instant::now();
        self.send_storage(Event::Started { trial });
        self.send_live(Event::Started { trial });
    }

    fn record(&mut self, tick: &Tick<'_>) {
        self.batch.push(tick.sample());
        if self.batch.len() >= BATCH_SAMPLES || self.batch_started.elapsed() >= BATCH_MAX_AGE {
            self.send_batch();
        }
    }

    fn flush(&mut self) -> SinkCounts {
        self.send_batch();
        // Inside the trial's deadline: no wait (a driver's watchdog).
        self.flush_live(0);
        self.counts
    }

    fn settle(&mut self) -> Option<SinkCounts> {
        // The robot's trial has ended: up to a second for the live view.
        self.flush_live(1000);
        if !self.live_held.is_empty() {
            self.counts.live_dropped += self.live_held.len() as u64;
            self.live_held.clear();
            self.live_held_samples = 0;
        }
        Some(self.counts)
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
    fn record(&mut self, tick: &Tick<'_>) {
        if let Some(every) = self.every
            && self.tick.is_multiple_of(every.max(1))
        {
            self.samples.push(tick.sample());
            self.targets_m.push(tick.state.target_m.unwrap_or_default());
        }
        self.tick += 1;
    }
}
