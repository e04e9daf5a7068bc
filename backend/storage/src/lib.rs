//! Storage for silc: robots, sessions, obstacles, trials with every
//! sample, the learned profile after each trial, accepted paths (versioned,
//! immutable) and session events. Every query of the project lives here,
//! behind a typed boundary: the session's limits and the learned profiles
//! as their types, JSON documents as `serde_json::Value`, states and kinds
//! as the core's enums; samples packed in one place ([`samples`]).
//!
//! Durability: WAL with `synchronous = FULL`, so a committed trial survives
//! a crash or a power cut; samples are appended in batches while a trial
//! runs; [`Storage::open`] marks trials that were running when the process
//! died as interrupted, keeping every sample written.

mod accepted;
mod robots;
mod rows;
pub mod samples;
mod sessions;
mod sweeps;
mod trials;
mod undo;

#[cfg(test)]
mod tests;

use std::path::Path;
use std::time::Duration;

use sqlx::SqlitePool;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};

pub use rows::{
    AcceptedPath, Event, NewSession, Obstacle, Robot, Session, SweepDone, SweepRow, Trial, TrialEnd,
};

/// Why a storage call failed.
#[derive(Debug, thiserror::Error)]
pub enum StorageError {
    #[error("database: {0}")]
    Database(#[from] sqlx::Error),
    #[error("migration: {0}")]
    Migration(#[from] sqlx::migrate::MigrateError),
    #[error("{what} {id} not found")]
    NotFound { what: &'static str, id: String },
    #[error("corrupt sample batch of trial {trial_id}")]
    Corrupt { trial_id: i64 },
    /// The request does not fit the stored state (a trial that is not the
    /// latest, one already discarded).
    #[error("{0}")]
    Conflict(String),
}

pub type Result<T> = std::result::Result<T, StorageError>;

/// The database.
#[derive(Debug, Clone)]
pub struct Storage {
    pool: SqlitePool,
}

fn not_found(what: &'static str, id: impl ToString) -> StorageError {
    StorageError::NotFound {
        what,
        id: id.to_string(),
    }
}

impl Storage {
    /// A transaction that writes: `BEGIN IMMEDIATE`, so that it takes the
    /// write lock at its start (waiting up to the busy timeout for another
    /// writer) instead of reading first and failing at once with "database
    /// is locked" when it then writes after another connection did.
    async fn write(&self) -> Result<sqlx::Transaction<'static, sqlx::Sqlite>> {
        Ok(self.pool.begin_with("BEGIN IMMEDIATE").await?)
    }

    /// Opens (creating it if missing) the database file at `path`, applies
    /// the migrations, and marks trials left running by a crash as
    /// interrupted.
    ///
    /// # Errors
    /// The file cannot be opened or migrated.
    pub async fn open(path: &Path) -> Result<Self> {
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .foreign_keys(true)
            .busy_timeout(Duration::from_secs(5));
        let pool = SqlitePoolOptions::new()
            .max_connections(4)
            .connect_with(options)
            .await?;
        sqlx::migrate!("../../migrations").run(&pool).await?;
        let storage = Self { pool };
        let interrupted = storage.mark_interrupted().await?;
        if interrupted > 0 {
            tracing::warn!(
                "{interrupted} trial(s) were running when silc stopped: marked interrupted"
            );
        }
        let sweeps = sqlx::query(
            "UPDATE sweeps SET status = 'interrupted', error = 'silc stopped while the sweep ran',
                 finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
             WHERE status = 'running'",
        )
        .execute(&storage.pool)
        .await?
        .rows_affected();
        if sweeps > 0 {
            tracing::warn!("{sweeps} sweep(s) were running when silc stopped: marked interrupted");
        }
        Ok(storage)
    }

    /// Marks running trials as interrupted (after a crash); returns how many.
    ///
    /// # Errors
    /// A database error.
    pub async fn mark_interrupted(&self) -> Result<u64> {
        let r = sqlx::query(
            "UPDATE trials SET status = 'interrupted',
                 abort_reason = 'silc stopped while the trial ran',
                 ended_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now'),
                 samples = (SELECT COALESCE(SUM(count), 0) FROM sample_batches b WHERE b.trial_id = trials.id)
             WHERE status = 'running'",
        )
        .execute(&self.pool)
        .await?;
        Ok(r.rows_affected())
    }
}

/// Records a session event inside `tx`.
async fn event(
    tx: &mut sqlx::Transaction<'static, sqlx::Sqlite>,
    session_id: i64,
    kind: &str,
    detail: &str,
) -> Result<()> {
    sqlx::query("INSERT INTO session_events (session_id, kind, detail) VALUES (?, ?, ?)")
        .bind(session_id)
        .bind(kind)
        .bind(detail)
        .execute(&mut **tx)
        .await?;
    Ok(())
}
