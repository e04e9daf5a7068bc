//! One edit of a session at a time on this server. What reads a session,
//! checks it and writes it back (a `PATCH`, Apply, the tuner's own apply,
//! undo, an obstacle, a reset, a discard, a trial's start, an accept)
//! holds the session's lock from its read to its write, so that two
//! requests at once (a double click, two tabs, a script) take turns and
//! the second sees what the first did. Across the servers of a fleet the
//! database keeps them apart: a change made from a version that is no
//! longer the session's is refused there (`stale`), and a trial does not
//! start on a session archived meanwhile.

use tokio::sync::{Mutex, MutexGuard};

/// How many locks the sessions share (a session's is its id's stripe):
/// sessions edited at once rarely wait on one another, and the locks are
/// as many whatever the number of sessions.
const STRIPES: usize = 64;

/// The sessions' edit locks.
pub struct Edits {
    stripes: Box<[Mutex<()>]>,
}

/// A session's edit lock, held: the edit it guards is the only one of
/// this server's until it is dropped.
#[must_use = "the lock is held only while this lives"]
pub struct Edit<'a> {
    _held: MutexGuard<'a, ()>,
}

impl Default for Edits {
    fn default() -> Self {
        Self {
            stripes: (0..STRIPES).map(|_| Mutex::new(())).collect(),
        }
    }
}

impl Edits {
    /// Waits for session `id`'s lock. Whoever holds it takes no other
    /// session's (so two edits never wait on each other).
    pub async fn of(&self, id: i64) -> Edit<'_> {
        let stripe = id.rem_euclid(STRIPES as i64) as usize;
        Edit {
            _held: self.stripes[stripe].lock().await,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_sessions_edits_take_turns_and_another_sessions_go_on() {
        let edits = Edits::default();
        let first = edits.of(7).await;
        // Session 7 again waits for the first edit's end.
        let again = tokio::time::timeout(std::time::Duration::from_millis(50), edits.of(7)).await;
        assert!(again.is_err(), "a second edit of session 7 went ahead");
        // Another session (another stripe) does not.
        let other = tokio::time::timeout(std::time::Duration::from_millis(50), edits.of(8)).await;
        assert!(other.is_ok());
        drop(other);
        drop(first);
        let after = tokio::time::timeout(std::time::Duration::from_millis(50), edits.of(7)).await;
        assert!(after.is_ok(), "the lock was not let go");
        // Negative ids too have a stripe.
        drop(after);
        let _ = edits.of(-3).await;
    }
}
