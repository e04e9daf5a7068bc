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

/// Runs `$body` with `$pool` bound to the engine's own pool: the one query
/// text (placeholders `$1…`, valid in both dialects) checked and run
/// against either engine's types.
macro_rules! on {
    ($storage:expr, $pool:ident => $body:expr) => {
        match &$storage.pool {
            $crate::Pool::Sqlite($pool) => $body,
            $crate::Pool::Postgres($pool) => $body,
        }
    };
}
pub(crate) use on;

/// Every kind of event a session's history and the audit hold (what
/// [`event!`] writes; `GET /events?kind=` takes one of them).
pub const EVENT_KINDS: &[&str] = &[
    "created",
    "parameters",
    "obstacle",
    "undo",
    "reset",
    "demonstration",
    "trial_started",
    "trial_ended",
    "trial_discarded",
    "stop_requested",
    "accept",
    "tuning",
];

/// Records a session event inside the transaction `$tx`, by `$by` (the
/// storage's actor, the server) for the person acting now, if any
/// ([`as_person`]).
macro_rules! event {
    ($by:expr, $tx:expr, $session_id:expr, $kind:expr, $detail:expr $(,)?) => {{
        debug_assert!(
            $crate::EVENT_KINDS.contains(&AsRef::<str>::as_ref(&$kind)),
            "event kind {:?} is not in EVENT_KINDS",
            AsRef::<str>::as_ref(&$kind)
        );
        sqlx::query("INSERT INTO session_events (session_id, kind, detail, by_whom, person) VALUES ($1, $2, $3, $4, $5)")
            .bind($session_id)
            .bind($kind)
            .bind($detail)
            .bind($by)
            .bind($crate::person())
            .execute(&mut *$tx)
            .await
            .map(|_| ())
    }};
}
pub(crate) use event;

tokio::task_local! {
    /// The person a request acts for (its logged-in user).
    static PERSON: String;
}

/// Runs `work` with every event the storage records in it as `person`'s
/// (a request of a logged-in user; `None`: nobody named).
pub async fn as_person<F: std::future::Future>(person: Option<String>, work: F) -> F::Output {
    match person {
        Some(p) => PERSON.scope(p, work).await,
        None => work.await,
    }
}

/// The person the current request acts for, if one is named.
pub fn person() -> Option<String> {
    PERSON.try_with(Clone::clone).ok()
}

mod accepted;
mod copy;
mod leases;
mod library;
mod robots;
mod rows;
pub mod samples;
mod sessions;
mod stops;
mod sweeps;
mod trials;
mod tunings;
mod undo;
mod users;

#[cfg(test)]
mod edit_tests;
#[cfg(test)]
mod fleet_tests;
#[cfg(test)]
mod migration_tests;
#[cfg(test)]
mod tests;

use std::path::Path;
use std::time::Duration;

use sqlx::postgres::{PgConnectOptions, PgPool, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{ConnectOptions, SqlitePool};

pub use copy::CopyReport;
pub use leases::Lease;
pub use library::{AuditEntry, LibraryEntry, Search};
pub use rows::{
    AcceptedPath, EndedTrial, Event, NewSession, Obstacle, Robot, RunningTrial, Session, SweepDone,
    SweepRow, Trial, TrialEnd, pace_index,
};
pub use stops::StopRequest;
pub use tunings::{TUNING_LAPSE, TuningRow};
pub use users::{Role, TokenRow, User};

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
    /// latest, one already discarded): `code` says which, as the API's
    /// error codes do.
    #[error("{message}")]
    Conflict { code: &'static str, message: String },
    /// A database address that names no engine silc speaks.
    #[error("{0}")]
    Address(String),
    /// A call the database did not answer within its time (packets lost
    /// on the way): the database counts as down.
    #[error("the database did not answer within {} s", .0.as_secs_f64())]
    TimedOut(Duration),
}

pub type Result<T> = std::result::Result<T, StorageError>;

impl StorageError {
    /// The database could not do it now, and the same call may succeed
    /// later: it is down, restarting or out of reach; it ended the call's
    /// connection or transaction (a timeout, an administrator); it rolled
    /// the transaction back to let another through; it has no space. Every
    /// such call leaves nothing stored, so it is safe to try again.
    pub fn is_unavailable(&self) -> bool {
        match self {
            Self::TimedOut(_) => true,
            Self::Database(
                sqlx::Error::Io(_)
                | sqlx::Error::PoolTimedOut
                | sqlx::Error::PoolClosed
                | sqlx::Error::Tls(_)
                | sqlx::Error::WorkerCrashed,
            ) => true,
            Self::Database(sqlx::Error::Database(e)) => {
                let sqlite = e.try_downcast_ref::<sqlx::sqlite::SqliteError>().is_some();
                e.code().is_some_and(|c| transient(sqlite, &c))
            }
            _ => false,
        }
    }
}

/// Whether a database's error code (`sqlite`: SQLite's, else PostgreSQL's)
/// says "not now" rather than "never".
///
/// PostgreSQL's SQLSTATE: the connection (class 08); an operator or a
/// timeout ending the call or the connection (57: shutdown, restart,
/// `statement_timeout`, `idle_session_timeout`); a transaction ended for
/// idling (25P03, `idle_in_transaction_session_timeout`); a transaction
/// rolled back for another (40001 serialization, 40P01 deadlock, 40003
/// completion unknown); resources (53: disk full, memory, connections);
/// the system (58: I/O). SQLite's result codes, with their extended codes
/// in the high bits: busy past the busy timeout (5), locked (6), failing
/// to write (10), the disk full (13).
fn transient(sqlite: bool, code: &str) -> bool {
    const CLASSES: [&str; 5] = ["08", "57", "53", "58", "25P03"];
    const ROLLED_BACK: [&str; 3] = ["40001", "40P01", "40003"];
    if sqlite {
        return code
            .parse::<u32>()
            .is_ok_and(|n| matches!(n & 0xff, 5 | 6 | 10 | 13));
    }
    CLASSES.iter().any(|class| code.starts_with(class)) || ROLLED_BACK.contains(&code)
}

/// Which database engine holds the data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// One station's file.
    Sqlite,
    /// A fleet's server.
    Postgres,
}

impl Engine {
    /// The engine's name, as in an address (`sqlite`, `postgres`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Sqlite => "sqlite",
            Self::Postgres => "postgres",
        }
    }
}

/// Where the data lives: a SQLite file (a path, or `sqlite:PATH`) or a
/// PostgreSQL server (`postgres://…` or `postgresql://…`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    Sqlite(std::path::PathBuf),
    Postgres(String),
}

impl Address {
    /// Reads an address as `--db` and `SILC_DB` take it.
    ///
    /// # Errors
    /// An empty address, or a URL of another engine.
    pub fn parse(text: &str) -> Result<Self> {
        let text = text.trim();
        if text.is_empty() {
            return Err(StorageError::Address(
                "the database address is empty".into(),
            ));
        }
        if text.starts_with("postgres://") || text.starts_with("postgresql://") {
            return Ok(Self::Postgres(text.to_owned()));
        }
        if let Some(path) = text
            .strip_prefix("sqlite://")
            .or_else(|| text.strip_prefix("sqlite:"))
        {
            return Ok(Self::Sqlite(path.into()));
        }
        if let Some((scheme, _)) = text.split_once("://") {
            return Err(StorageError::Address(format!(
                "`{scheme}://` is no database silc speaks: a SQLite file (a path or sqlite:PATH) or postgres://…"
            )));
        }
        Ok(Self::Sqlite(text.into()))
    }

    /// The engine it names.
    pub fn engine(&self) -> Engine {
        match self {
            Self::Sqlite(_) => Engine::Sqlite,
            Self::Postgres(_) => Engine::Postgres,
        }
    }

    /// The address as shown to people: a PostgreSQL URL without its password.
    pub fn redacted(&self) -> String {
        match self {
            Self::Sqlite(p) => p.display().to_string(),
            Self::Postgres(url) => match url.split_once("://").and_then(|(s, rest)| {
                let (auth, host) = rest.split_once('@')?;
                let user = auth.split(':').next().unwrap_or("");
                Some(format!("{s}://{user}@{host}"))
            }) {
                Some(r) => r,
                None => url.clone(),
            },
        }
    }
}

/// The connection pool of one engine or the other.
#[derive(Debug, Clone)]
enum Pool {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

/// A transaction that writes. SQLite: `BEGIN IMMEDIATE`, so that it takes
/// the write lock at its start (waiting up to the busy timeout for another
/// writer) instead of reading first and failing at once with "database is
/// locked" when it then writes after another connection did. PostgreSQL:
/// a plain transaction (rows lock as they are written).
trait Begin {
    type Db: sqlx::Database;
    async fn write(&self) -> Result<sqlx::Transaction<'static, Self::Db>>;
}

impl Begin for SqlitePool {
    type Db = sqlx::Sqlite;
    async fn write(&self) -> Result<sqlx::Transaction<'static, sqlx::Sqlite>> {
        Ok(self.begin_with("BEGIN IMMEDIATE").await?)
    }
}

impl Begin for PgPool {
    type Db = sqlx::Postgres;
    async fn write(&self) -> Result<sqlx::Transaction<'static, sqlx::Postgres>> {
        Ok(self.begin().await?)
    }
}

/// The database.
#[derive(Debug, Clone)]
pub struct Storage {
    pool: Pool,
    /// Who records the events (the server: its cell, host and process).
    actor: Option<String>,
}

fn not_found(what: &'static str, id: impl ToString) -> StorageError {
    StorageError::NotFound {
        what,
        id: id.to_string(),
    }
}

/// Now, in UTC, as every timestamp is stored (`YYYY-MM-DDTHH:MM:SS.mmmZ`).
pub(crate) fn now() -> String {
    timestamp_after(Duration::ZERO)
}

/// `before` now, as a stored timestamp.
pub(crate) fn timestamp_before(before: Duration) -> String {
    let ms = std::time::SystemTime::now()
        .checked_sub(before)
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_millis());
    timestamp(i64::try_from(ms).unwrap_or(i64::MAX))
}

/// `after` from now, as a stored timestamp.
pub(crate) fn timestamp_after(after: Duration) -> String {
    let ms = std::time::SystemTime::now()
        .checked_add(after)
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_millis());
    timestamp(i64::try_from(ms).unwrap_or(i64::MAX))
}

/// Milliseconds since 1970 as a stored timestamp (the civil calendar from
/// the day count: Howard Hinnant's `civil_from_days`).
fn timestamp(unix_ms: i64) -> String {
    let (days, ms) = (
        unix_ms.div_euclid(86_400_000),
        unix_ms.rem_euclid(86_400_000),
    );
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        ms / 3_600_000,
        ms / 60_000 % 60,
        ms / 1000 % 60,
        ms % 1000
    )
}

impl Storage {
    /// Opens (creating it if missing) the SQLite file at `path`: see
    /// [`connect`](Self::connect).
    ///
    /// # Errors
    /// The file cannot be opened or migrated.
    pub async fn open(path: &Path) -> Result<Self> {
        Self::connect(&Address::Sqlite(path.to_owned())).await
    }

    /// Opens the database at `address` (creating a SQLite file, or a
    /// PostgreSQL database on its server, when missing), applies the
    /// engine's migrations, and marks trials left running by a crash as
    /// interrupted.
    ///
    /// # Errors
    /// The database cannot be reached, created or migrated.
    pub async fn connect(address: &Address) -> Result<Self> {
        let pool = match address {
            Address::Sqlite(path) => {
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
                sqlx::migrate!("../../migrations/sqlite").run(&pool).await?;
                Pool::Sqlite(pool)
            }
            Address::Postgres(url) => {
                let options: PgConnectOptions = url.parse()?;
                // A server that freezes inside a transaction (stopped, its
                // VM paused) holds its row locks no longer than this: the
                // database ends its session, and a takeover goes on.
                let options = options
                    .log_statements(tracing::log::LevelFilter::Trace)
                    .options([("idle_in_transaction_session_timeout", "5s")]);
                let connect = || {
                    PgPoolOptions::new()
                        .max_connections(8)
                        .acquire_timeout(Duration::from_secs(1))
                        .connect_with(options.clone())
                };
                let pool = match connect().await {
                    Ok(pool) => pool,
                    // No such database (3D000): created, through the
                    // server's maintenance database (another server of
                    // the fleet may create it meanwhile: 42P04).
                    Err(sqlx::Error::Database(e)) if e.code().as_deref() == Some("3D000") => {
                        use sqlx::migrate::MigrateDatabase;
                        match sqlx::Postgres::create_database(url).await {
                            Ok(()) => {}
                            Err(sqlx::Error::Database(e))
                                if e.code().as_deref() == Some("42P04") => {}
                            Err(e) => return Err(e.into()),
                        }
                        connect().await?
                    }
                    Err(e) => return Err(e.into()),
                };
                sqlx::migrate!("../../migrations/postgres")
                    .run(&pool)
                    .await?;
                Pool::Postgres(pool)
            }
        };
        let storage = Self { pool, actor: None };
        // One station, one file: whatever was running when it stopped was
        // its own. A fleet's database is shared: trials are interrupted
        // robot by robot as servers take their leases over (`take_lease`).
        if storage.engine() == Engine::Sqlite {
            let interrupted = storage.mark_interrupted().await?;
            if interrupted > 0 {
                tracing::warn!(
                    "{interrupted} trial(s) were running when silc stopped: marked interrupted"
                );
            }
            let sweeps = on!(storage, pool => sqlx::query(
                "UPDATE sweeps SET status = 'interrupted', error = 'silc stopped while the sweep ran',
                     finished_at = $1
                 WHERE status = 'running'",
            )
            .bind(now())
            .execute(pool)
            .await?
            .rows_affected());
            if sweeps > 0 {
                tracing::warn!(
                    "{sweeps} sweep(s) were running when silc stopped: marked interrupted"
                );
            }
        }
        Ok(storage)
    }

    /// The same database, its events recorded as `actor`'s.
    pub fn with_actor(mut self, actor: impl Into<String>) -> Self {
        self.actor = Some(actor.into());
        self
    }

    /// The engine behind it.
    pub fn engine(&self) -> Engine {
        match self.pool {
            Pool::Sqlite(_) => Engine::Sqlite,
            Pool::Postgres(_) => Engine::Postgres,
        }
    }

    /// Closes every connection (waits for those in use).
    pub async fn close(&self) {
        on!(self, pool => pool.close().await);
    }

    /// Marks running trials as interrupted (after a crash); returns how many.
    ///
    /// # Errors
    /// A database error.
    pub async fn mark_interrupted(&self) -> Result<u64> {
        let r = on!(self, pool => sqlx::query(
            "UPDATE trials SET status = 'interrupted',
                 abort_reason = 'silc stopped while the trial ran',
                 ended_at = $1,
                 samples = (SELECT CAST(COALESCE(SUM(count), 0) AS BIGINT) FROM sample_batches b WHERE b.trial_id = trials.id)
             WHERE status = 'running'",
        )
        .bind(now())
        .execute(pool)
        .await?
        .rows_affected());
        Ok(r)
    }
}

#[cfg(test)]
mod time_tests {
    #[test]
    fn timestamps_are_civil_utc_to_the_millisecond() {
        assert_eq!(super::timestamp(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(
            super::timestamp(951_782_400_000),
            "2000-02-29T00:00:00.000Z"
        );
        assert_eq!(
            super::timestamp(1_797_552_000_123),
            "2026-12-18T00:00:00.123Z"
        );
        assert_eq!(super::timestamp(-1), "1969-12-31T23:59:59.999Z");
    }
}

#[cfg(test)]
mod error_tests {
    use super::transient;

    #[test]
    fn not_now_is_told_from_never_by_each_engines_codes() {
        for code in [
            "08006", "57P01", "57P03", "57014", "57P05", "25P03", "40001", "40P01", "53100",
            "53300", "58030",
        ] {
            assert!(transient(false, code), "PostgreSQL {code}");
        }
        for code in [
            "23505", "23503", "22P02", "42P01", "40002", "25P02", "5", "13",
        ] {
            assert!(!transient(false, code), "PostgreSQL {code}");
        }
        // SQLite: busy (and BUSY_SNAPSHOT 517), locked, I/O, full.
        for code in ["5", "517", "6", "10", "266", "13"] {
            assert!(transient(true, code), "SQLite {code}");
        }
        for code in ["19", "2067", "1", "11", "57P01"] {
            assert!(!transient(true, code), "SQLite {code}");
        }
    }
}
