//! Watching another cell's trial: the samples of a trial another server of
//! the fleet drives, read from the batches it commits (at least every
//! 250 ms) and told to this server's live clients, decimated for viewing.
//! No connection between servers: the database carries them, within about
//! half a second of the robot.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use silc_learner::{TrialSample, TrialState};

use crate::state::{AppState, Live, unix_ms};

/// Samples per second of trial time relayed (the live clients take at
/// most this of a trial another server drives).
pub const RELAY_RATE_HZ: f64 = 100.0;

/// A watched trial quiet this long (no new batch) is looked up: one that no
/// longer runs (ended without its end reaching this server, interrupted)
/// is let go.
const QUIET: Duration = Duration::from_secs(5);

/// The trials of other servers this server follows, read at every turn of
/// the event relay: after the events, before they are told, so that a
/// trial's end reaches the clients after its last samples (its server
/// commits them before the end).
#[derive(Default)]
pub struct Watched {
    trials: HashMap<(i64, i64), Follow>,
}

/// One trial followed: where its stored samples are read from.
struct Follow {
    trial_id: i64,
    /// The index of the next sample to read; unknown while nobody watches
    /// (what was missed is not relayed late: a page that comes in midway
    /// reads what came before, as for any running trial).
    next: Option<i64>,
    decimator: Decimator,
    last_new: Instant,
}

impl Watched {
    /// Follows trial `n` of session `session_id` (another server's) from
    /// its start.
    pub async fn start(&mut self, state: &AppState, session_id: i64, n: i64) {
        if let Ok(t) = state.storage.trial(session_id, n).await {
            self.trials.insert(
                (session_id, n),
                Follow {
                    trial_id: t.id,
                    next: Some(0),
                    decimator: Decimator::default(),
                    last_new: Instant::now(),
                },
            );
        }
    }

    /// Stops following it (its end was told).
    pub fn end(&mut self, session_id: i64, n: i64) {
        self.trials.remove(&(session_id, n));
    }

    /// Reads the batches stored since the last turn and tells them to the
    /// live clients of each trial's session, decimated.
    pub async fn poll(&mut self, state: &AppState) {
        let mut gone = Vec::new();
        for (&(session_id, n), f) in &mut self.trials {
            if !state.has_live_clients(session_id) {
                f.next = None;
            } else if let Some(from) = f.next {
                if let Ok((samples, after)) = state.storage.samples_from(f.trial_id, from).await {
                    f.next = Some(after);
                    if !samples.is_empty() {
                        f.last_new = Instant::now();
                    }
                    let kept = f.decimator.keep(&samples);
                    if !kept.is_empty() {
                        let _ = state.live(session_id).send(Arc::new(Live::Samples {
                            trial: n,
                            samples: Arc::new(kept),
                            full_rate: std::sync::OnceLock::new(),
                            sent_unix_ms: unix_ms(),
                        }));
                    }
                }
            } else {
                f.next = state.storage.samples_end(f.trial_id).await.ok();
            }
            if f.last_new.elapsed() > QUIET {
                f.last_new = Instant::now();
                match state.storage.trial(session_id, n).await {
                    Ok(t) if t.status == TrialState::Running => {}
                    Err(e) if e.is_unavailable() => {}
                    _ => gone.push((session_id, n)),
                }
            }
        }
        for key in gone {
            self.trials.remove(&key);
        }
    }
}

/// Keeps one sample per `1 / RELAY_RATE_HZ` s of trial time.
#[derive(Debug, Default)]
struct Decimator {
    next_t: f64,
}

impl Decimator {
    fn keep(&mut self, samples: &[TrialSample]) -> Vec<TrialSample> {
        let mut kept = Vec::with_capacity(samples.len() / 8 + 1);
        for s in samples {
            if s.t_s + 1e-9 >= self.next_t {
                kept.push(*s);
                self.next_t = s.t_s + 1.0 / RELAY_RATE_HZ;
            }
        }
        kept
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_watched_trial_is_relayed_at_the_viewing_rate_across_batches() {
        let sample = |k: usize| {
            let mut v = [0.0; TrialSample::FIELDS];
            v[0] = k as f64 * 1e-3;
            TrialSample::from_array(v)
        };
        let all: Vec<TrialSample> = (0..1000).map(sample).collect();
        let mut d = Decimator::default();
        let kept: Vec<f64> = all
            .chunks(37)
            .flat_map(|c| d.keep(c))
            .map(|s| s.t_s)
            .collect();
        assert_eq!(kept.len(), 100);
        for w in kept.windows(2) {
            assert!((w[1] - w[0] - 0.01).abs() < 1e-9, "{w:?}");
        }
    }
}
