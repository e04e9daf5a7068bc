//! Failed logins counted per name and per address within a window: past
//! a bound, the login answers 429 until the window is over. Kept in each
//! server's memory, bounded in size.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Failed logins allowed per name within [`FAILURE_WINDOW`].
pub const FAILURES_PER_NAME: u32 = 5;
/// Failed logins allowed per address within [`FAILURE_WINDOW`].
pub const FAILURES_PER_ADDRESS: u32 = 20;
/// The window the failures are counted in.
pub const FAILURE_WINDOW: Duration = Duration::from_secs(60);
/// The most names and addresses the limiter remembers (its memory bound).
const THROTTLE_KEYS: usize = 10_000;

/// Failed logins per name and per address, within a window.
#[derive(Debug, Default)]
pub struct Throttle {
    failures: Mutex<HashMap<String, (Instant, u32)>>,
}

impl Throttle {
    /// How long `key` must wait before it may try again, if it must.
    pub fn wait(&self, key: &str, allowed: u32) -> Option<Duration> {
        let failures = self.failures.lock().expect("throttle lock");
        let (since, n) = failures.get(key)?;
        let left = FAILURE_WINDOW.checked_sub(since.elapsed())?;
        (*n >= allowed).then_some(left)
    }

    pub fn fail(&self, key: String) {
        let mut failures = self.failures.lock().expect("throttle lock");
        if failures.len() >= THROTTLE_KEYS {
            failures.retain(|_, (since, _)| since.elapsed() < FAILURE_WINDOW);
            if failures.len() >= THROTTLE_KEYS {
                failures.clear();
            }
        }
        let entry = failures.entry(key).or_insert((Instant::now(), 0));
        if entry.0.elapsed() >= FAILURE_WINDOW {
            *entry = (Instant::now(), 0);
        }
        entry.1 += 1;
    }

    pub fn clear(&self, key: &str) {
        self.failures.lock().expect("throttle lock").remove(key);
    }
}
