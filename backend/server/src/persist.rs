//! Storing from the server's own threads (a trial's writer, a sweep, the
//! tuner): each call within a time, and what must be stored tried until it
//! is, while the database is down.

use std::time::Duration;

use crate::state::AppState;

/// How often a storage call is tried while the database is down.
const RETRY_EVERY: Duration = Duration::from_millis(250);

/// A storage call of the trial's writer that does not answer within this
/// long counts as the database down: it is dropped (its connection with
/// it) and tried again, so that a connection whose packets are lost does
/// not keep a trial from ending.
pub(crate) const STORAGE_CALL_TIMEOUT: Duration = Duration::from_secs(10);

/// `call` on the server's runtime, within [`STORAGE_CALL_TIMEOUT`].
pub(crate) fn within<T>(
    state: &AppState,
    call: impl std::future::Future<Output = silc_storage::Result<T>>,
) -> silc_storage::Result<T> {
    state
        .runtime
        .block_on(async { tokio::time::timeout(STORAGE_CALL_TIMEOUT, call).await })
        .unwrap_or(Err(silc_storage::StorageError::TimedOut(
            STORAGE_CALL_TIMEOUT,
        )))
}

/// How often a call that failed for another reason than the database
/// being down is tried, a second apart, before its failure is taken.
pub(crate) const TRIES_PAST_A_FAULT: u32 = 3;

/// Stores with `call` (on the server's runtime, each try within
/// [`STORAGE_CALL_TIMEOUT`]) until it is stored: while the database is
/// down, as long as it takes, since what must be stored (a trial's end, a
/// sweep's result) is not dropped for an outage; a failure of another kind
/// a few times, then it is returned.
pub(crate) fn until_stored<T, F>(
    state: &AppState,
    what: &dyn std::fmt::Display,
    mut call: impl FnMut() -> F,
) -> silc_storage::Result<T>
where
    F: std::future::Future<Output = silc_storage::Result<T>>,
{
    let mut faults = 0;
    let mut said = false;
    loop {
        match within(state, call()) {
            Err(e) if e.is_unavailable() => {
                if !said {
                    tracing::warn!("storing {what}: {e}; waiting for the database");
                    said = true;
                }
                std::thread::sleep(RETRY_EVERY);
            }
            Err(
                e @ (silc_storage::StorageError::NotFound { .. }
                | silc_storage::StorageError::Conflict { .. }),
            ) => return Err(e),
            Err(e) if faults + 1 < TRIES_PAST_A_FAULT => {
                faults += 1;
                tracing::warn!("storing {what} failed ({e}): trying again");
                std::thread::sleep(Duration::from_secs(1));
            }
            other => return other,
        }
    }
}
