//! SQLite storage for silc: robots, sessions, obstacles, trials with every
//! sample, the learned profile after each trial, accepted paths (versioned,
//! immutable) and session events. Every query of the project lives here.
//!
//! Durability: WAL with `synchronous = FULL`, so a committed trial survives
//! a crash or a power cut; samples are appended in batches while a trial
//! runs; [`Storage::open`] marks trials that were running when the process
//! died as interrupted, keeping every sample written.

use std::path::Path;
use std::time::Duration;

use serde::Serialize;
use silc_learner::TrialSample;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{FromRow, SqlitePool};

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
}

pub type Result<T> = std::result::Result<T, StorageError>;

/// The floats per stored sample.
const SAMPLE_FIELDS: usize = TrialSample::FIELDS;

#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct Robot {
    pub id: i64,
    pub name: String,
    pub kind: String,
    pub address: Option<String>,
    pub created_at: String,
}

#[derive(Debug, Clone, PartialEq, FromRow)]
pub struct Session {
    pub id: i64,
    pub name: String,
    pub robot_id: i64,
    pub status: String,
    /// The scenario (JSON).
    pub config: String,
    /// The safety limits (JSON).
    pub safety: String,
    pub accept_threshold_n: f64,
    pub epoch: i64,
    pub created_at: String,
    pub updated_at: String,
}

/// What a new session needs.
#[derive(Debug, Clone)]
pub struct NewSession<'a> {
    pub name: &'a str,
    pub robot_id: i64,
    pub config: &'a str,
    pub safety: &'a str,
    pub accept_threshold_n: f64,
}

#[derive(Debug, Clone, PartialEq, FromRow)]
pub struct Obstacle {
    pub id: i64,
    pub session_id: i64,
    /// `{"shape": …, "pass": …}` (JSON).
    pub obstacle: String,
    pub created_at: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct Trial {
    pub id: i64,
    pub session_id: i64,
    pub number: i64,
    pub kind: String,
    pub epoch: i64,
    pub status: String,
    pub abort_reason: Option<String>,
    pub started_at: String,
    pub ended_at: Option<String>,
    pub samples: i64,
    pub speed_m_s: Option<f64>,
    pub mean_abs_force_error_n: Option<f64>,
    pub rms_force_error_n: Option<f64>,
    pub max_abs_force_error_n: Option<f64>,
    pub rms_path_error_m: Option<f64>,
    pub deadline_misses: Option<i64>,
    pub live_dropped: Option<i64>,
}

/// How a trial ended, with its figures.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialEnd<'a> {
    /// `completed` or `aborted`.
    pub status: &'a str,
    pub abort_reason: Option<&'a str>,
    pub speed_m_s: f64,
    pub mean_abs_force_error_n: f64,
    pub rms_force_error_n: f64,
    pub max_abs_force_error_n: f64,
    pub rms_path_error_m: Option<f64>,
    /// Ticks that missed their deadline (runner-paced robots).
    pub deadline_misses: u64,
    /// Sample batches the live view could not take.
    pub live_dropped: u64,
    /// The learned profile after the trial (JSON), for learning trials.
    pub profile: Option<&'a str>,
}

#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct AcceptedPath {
    pub id: i64,
    pub session_id: i64,
    pub version: i64,
    pub trial_number: Option<i64>,
    /// The path (JSON).
    pub path: String,
    pub created_at: String,
    pub name: Option<String>,
    pub comment: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct Event {
    pub id: i64,
    pub session_id: i64,
    pub kind: String,
    /// JSON.
    pub detail: String,
    pub at: String,
}

/// A tuning-lab sweep (without its per-variant CSV).
#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct SweepRow {
    pub id: i64,
    pub session_id: i64,
    /// `running`, `completed`, `failed` or `interrupted`.
    pub status: String,
    /// What was asked (JSON).
    pub request: String,
    pub backend: Option<String>,
    pub device: Option<String>,
    pub error: Option<String>,
    /// The report (JSON), once completed.
    pub report: Option<String>,
    pub seconds: Option<f64>,
    pub created_at: String,
    pub finished_at: Option<String>,
}

/// A finished sweep's results.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepDone<'a> {
    pub backend: &'a str,
    pub device: &'a str,
    pub report: &'a str,
    pub variants_csv: &'a str,
    pub seconds: f64,
}

/// A sweep's columns but the CSV, for `concat!` (sqlx takes static SQL).
macro_rules! sweep_columns {
    () => {
        "id, session_id, status, request, backend, device, error, report, seconds, created_at, finished_at"
    };
}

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

    // --- robots ---

    /// # Errors
    /// A duplicate name, a database error.
    pub async fn insert_robot(
        &self,
        name: &str,
        kind: &str,
        address: Option<&str>,
    ) -> Result<Robot> {
        Ok(
            sqlx::query_as("INSERT INTO robots (name, kind, address) VALUES (?, ?, ?) RETURNING *")
                .bind(name)
                .bind(kind)
                .bind(address)
                .fetch_one(&self.pool)
                .await?,
        )
    }

    /// # Errors
    /// A database error.
    pub async fn robots(&self) -> Result<Vec<Robot>> {
        Ok(sqlx::query_as("SELECT * FROM robots ORDER BY id")
            .fetch_all(&self.pool)
            .await?)
    }

    /// # Errors
    /// No such robot, a database error.
    pub async fn robot(&self, id: i64) -> Result<Robot> {
        sqlx::query_as("SELECT * FROM robots WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| not_found("robot", id))
    }

    /// # Errors
    /// A database error.
    pub async fn robot_by_name(&self, name: &str) -> Result<Option<Robot>> {
        Ok(sqlx::query_as("SELECT * FROM robots WHERE name = ?")
            .bind(name)
            .fetch_optional(&self.pool)
            .await?)
    }

    // --- sessions ---

    /// Creates a session with its obstacles and a `created` event, all or
    /// nothing.
    ///
    /// # Errors
    /// A database error (nothing is stored).
    pub async fn insert_session(
        &self,
        s: &NewSession<'_>,
        obstacles: &[String],
    ) -> Result<Session> {
        let mut tx = self.pool.begin().await?;
        let session: Session = sqlx::query_as(
            "INSERT INTO sessions (name, robot_id, config, safety, accept_threshold_n)
             VALUES (?, ?, ?, ?, ?) RETURNING *",
        )
        .bind(s.name)
        .bind(s.robot_id)
        .bind(s.config)
        .bind(s.safety)
        .bind(s.accept_threshold_n)
        .fetch_one(&mut *tx)
        .await?;
        for o in obstacles {
            sqlx::query("INSERT INTO obstacles (session_id, obstacle) VALUES (?, ?)")
                .bind(session.id)
                .bind(o)
                .execute(&mut *tx)
                .await?;
        }
        sqlx::query(
            "INSERT INTO session_events (session_id, kind, detail) VALUES (?, 'created', '{}')",
        )
        .bind(session.id)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(session)
    }

    /// # Errors
    /// A database error.
    pub async fn sessions(&self) -> Result<Vec<Session>> {
        Ok(sqlx::query_as("SELECT * FROM sessions ORDER BY id")
            .fetch_all(&self.pool)
            .await?)
    }

    /// # Errors
    /// No such session, a database error.
    pub async fn session(&self, id: i64) -> Result<Session> {
        sqlx::query_as("SELECT * FROM sessions WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| not_found("session", id))
    }

    /// Changes a session's name, status, scenario, limits or threshold, and
    /// records an event saying what changed.
    ///
    /// # Errors
    /// No such session, a database error (nothing changes).
    pub async fn update_session(&self, s: &Session, event_detail: &str) -> Result<Session> {
        let mut tx = self.pool.begin().await?;
        let updated: Session = sqlx::query_as(
            "UPDATE sessions SET name = ?, status = ?, config = ?, safety = ?, accept_threshold_n = ?,
                 updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
             WHERE id = ? RETURNING *",
        )
        .bind(&s.name)
        .bind(&s.status)
        .bind(&s.config)
        .bind(&s.safety)
        .bind(s.accept_threshold_n)
        .bind(s.id)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or_else(|| not_found("session", s.id))?;
        sqlx::query(
            "INSERT INTO session_events (session_id, kind, detail) VALUES (?, 'parameters', ?)",
        )
        .bind(s.id)
        .bind(event_detail)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(updated)
    }

    /// Gives a session a new scenario (with a new initial path) and starts a
    /// new epoch from it, in one transaction.
    ///
    /// # Errors
    /// No such session, a database error (nothing changes).
    pub async fn replace_initial_path(
        &self,
        id: i64,
        config: &str,
        detail: &str,
    ) -> Result<Session> {
        let mut tx = self.pool.begin().await?;
        let s: Session = sqlx::query_as(
            "UPDATE sessions SET config = ?, epoch = epoch + 1,
                 updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
             WHERE id = ? RETURNING *",
        )
        .bind(config)
        .bind(id)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or_else(|| not_found("session", id))?;
        event(&mut tx, id, "demonstration", detail).await?;
        tx.commit().await?;
        Ok(s)
    }

    /// Deletes a session and everything it holds.
    ///
    /// # Errors
    /// No such session, a database error.
    pub async fn delete_session(&self, id: i64) -> Result<()> {
        let r = sqlx::query("DELETE FROM sessions WHERE id = ?")
            .bind(id)
            .execute(&self.pool)
            .await?;
        if r.rows_affected() == 0 {
            return Err(not_found("session", id));
        }
        Ok(())
    }

    /// Starts a new epoch: later trials learn from the initial path again.
    ///
    /// # Errors
    /// No such session, a database error.
    pub async fn reset_session(&self, id: i64) -> Result<Session> {
        let mut tx = self.pool.begin().await?;
        let s: Session = sqlx::query_as(
            "UPDATE sessions SET epoch = epoch + 1, updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
             WHERE id = ? RETURNING *",
        )
        .bind(id)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or_else(|| not_found("session", id))?;
        sqlx::query("INSERT INTO session_events (session_id, kind, detail) VALUES (?, 'reset', ?)")
            .bind(id)
            .bind(format!("{{\"epoch\": {}}}", s.epoch))
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(s)
    }

    // --- obstacles ---

    /// # Errors
    /// A database error.
    pub async fn obstacles(&self, session_id: i64) -> Result<Vec<Obstacle>> {
        Ok(
            sqlx::query_as("SELECT * FROM obstacles WHERE session_id = ? ORDER BY id")
                .bind(session_id)
                .fetch_all(&self.pool)
                .await?,
        )
    }

    /// # Errors
    /// A database error.
    pub async fn insert_obstacle(&self, session_id: i64, obstacle: &str) -> Result<Obstacle> {
        let mut tx = self.pool.begin().await?;
        let o: Obstacle = sqlx::query_as(
            "INSERT INTO obstacles (session_id, obstacle) VALUES (?, ?) RETURNING *",
        )
        .bind(session_id)
        .bind(obstacle)
        .fetch_one(&mut *tx)
        .await?;
        event(
            &mut tx,
            session_id,
            "obstacle",
            &format!("{{\"added\": {}}}", o.id),
        )
        .await?;
        tx.commit().await?;
        Ok(o)
    }

    /// # Errors
    /// No such obstacle in the session, a database error.
    pub async fn update_obstacle(
        &self,
        session_id: i64,
        id: i64,
        obstacle: &str,
    ) -> Result<Obstacle> {
        let mut tx = self.pool.begin().await?;
        let o: Obstacle = sqlx::query_as(
            "UPDATE obstacles SET obstacle = ? WHERE id = ? AND session_id = ? RETURNING *",
        )
        .bind(obstacle)
        .bind(id)
        .bind(session_id)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or_else(|| not_found("obstacle", id))?;
        event(
            &mut tx,
            session_id,
            "obstacle",
            &format!("{{\"moved\": {id}}}"),
        )
        .await?;
        tx.commit().await?;
        Ok(o)
    }

    /// # Errors
    /// No such obstacle in the session, a database error.
    pub async fn delete_obstacle(&self, session_id: i64, id: i64) -> Result<()> {
        let mut tx = self.pool.begin().await?;
        let r = sqlx::query("DELETE FROM obstacles WHERE id = ? AND session_id = ?")
            .bind(id)
            .bind(session_id)
            .execute(&mut *tx)
            .await?;
        if r.rows_affected() == 0 {
            return Err(not_found("obstacle", id));
        }
        event(
            &mut tx,
            session_id,
            "obstacle",
            &format!("{{\"removed\": {id}}}"),
        )
        .await?;
        tx.commit().await?;
        Ok(())
    }

    // --- trials ---

    /// Creates the session's next trial, running.
    ///
    /// # Errors
    /// A database error.
    pub async fn begin_trial(&self, session_id: i64, kind: &str) -> Result<Trial> {
        Ok(sqlx::query_as(
            "INSERT INTO trials (session_id, number, kind, epoch, status)
             SELECT ?, COALESCE((SELECT MAX(number) FROM trials WHERE session_id = ?), 0) + 1, ?,
                    (SELECT epoch FROM sessions WHERE id = ?), 'running'
             RETURNING *",
        )
        .bind(session_id)
        .bind(session_id)
        .bind(kind)
        .bind(session_id)
        .fetch_one(&self.pool)
        .await?)
    }

    /// Appends a batch of samples (`first_seq` is the index of its first
    /// sample in the trial), committed before it returns.
    ///
    /// # Errors
    /// A database error.
    pub async fn append_samples(
        &self,
        trial_id: i64,
        first_seq: i64,
        samples: &[TrialSample],
    ) -> Result<()> {
        let mut data = Vec::with_capacity(samples.len() * SAMPLE_FIELDS * 8);
        for s in samples {
            for v in s.to_array() {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
        sqlx::query(
            "INSERT INTO sample_batches (trial_id, first_seq, count, data) VALUES (?, ?, ?, ?)",
        )
        .bind(trial_id)
        .bind(first_seq)
        .bind(samples.len() as i64)
        .bind(data)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Appends many samples in batches of `batch` in one transaction (an
    /// import, or a benchmark of the store).
    ///
    /// # Errors
    /// A database error (nothing is stored).
    pub async fn append_all_samples(
        &self,
        trial_id: i64,
        samples: &[TrialSample],
        batch: usize,
    ) -> Result<()> {
        let mut tx = self.pool.begin().await?;
        let mut data = Vec::with_capacity(batch * SAMPLE_FIELDS * 8);
        for (k, chunk) in samples.chunks(batch.max(1)).enumerate() {
            data.clear();
            for s in chunk {
                for v in s.to_array() {
                    data.extend_from_slice(&v.to_le_bytes());
                }
            }
            sqlx::query(
                "INSERT INTO sample_batches (trial_id, first_seq, count, data) VALUES (?, ?, ?, ?)",
            )
            .bind(trial_id)
            .bind((k * batch) as i64)
            .bind(chunk.len() as i64)
            .bind(&data[..])
            .execute(&mut *tx)
            .await?;
        }
        tx.commit().await?;
        Ok(())
    }

    /// Ends a trial with its figures and profile, in one transaction.
    ///
    /// # Errors
    /// A database error (nothing changes).
    pub async fn finish_trial(&self, trial_id: i64, end: &TrialEnd<'_>) -> Result<Trial> {
        let mut tx = self.pool.begin().await?;
        let t: Trial = sqlx::query_as(
            "UPDATE trials SET status = ?, abort_reason = ?, ended_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now'),
                 samples = (SELECT COALESCE(SUM(count), 0) FROM sample_batches WHERE trial_id = ?),
                 speed_m_s = ?, mean_abs_force_error_n = ?, rms_force_error_n = ?,
                 max_abs_force_error_n = ?, rms_path_error_m = ?, deadline_misses = ?, live_dropped = ?
             WHERE id = ? RETURNING *",
        )
        .bind(end.status)
        .bind(end.abort_reason)
        .bind(trial_id)
        .bind(end.speed_m_s)
        .bind(end.mean_abs_force_error_n)
        .bind(end.rms_force_error_n)
        .bind(end.max_abs_force_error_n)
        .bind(end.rms_path_error_m)
        .bind(end.deadline_misses as i64)
        .bind(end.live_dropped as i64)
        .bind(trial_id)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or_else(|| not_found("trial", trial_id))?;
        if let Some(p) = end.profile {
            sqlx::query("INSERT INTO profiles (trial_id, profile) VALUES (?, ?)")
                .bind(trial_id)
                .bind(p)
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
        Ok(t)
    }

    /// # Errors
    /// A database error.
    pub async fn trials(&self, session_id: i64) -> Result<Vec<Trial>> {
        Ok(
            sqlx::query_as("SELECT * FROM trials WHERE session_id = ? ORDER BY number")
                .bind(session_id)
                .fetch_all(&self.pool)
                .await?,
        )
    }

    /// # Errors
    /// No such trial, a database error.
    pub async fn trial(&self, session_id: i64, number: i64) -> Result<Trial> {
        sqlx::query_as("SELECT * FROM trials WHERE session_id = ? AND number = ?")
            .bind(session_id)
            .bind(number)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| not_found("trial", number))
    }

    /// Every sample of a trial, in order.
    ///
    /// # Errors
    /// A database error, a corrupt batch.
    pub async fn samples(&self, trial_id: i64) -> Result<Vec<TrialSample>> {
        let rows: Vec<(i64, Vec<u8>)> = sqlx::query_as(
            "SELECT count, data FROM sample_batches WHERE trial_id = ? ORDER BY first_seq",
        )
        .bind(trial_id)
        .fetch_all(&self.pool)
        .await?;
        let total: i64 = rows.iter().map(|r| r.0).sum();
        let mut out = Vec::with_capacity(usize::try_from(total).unwrap_or(0));
        for (count, data) in rows {
            if data.len() != usize::try_from(count).unwrap_or(0) * SAMPLE_FIELDS * 8 {
                return Err(StorageError::Corrupt { trial_id });
            }
            for chunk in data.chunks_exact(SAMPLE_FIELDS * 8) {
                let mut v = [0.0; SAMPLE_FIELDS];
                for (k, b) in chunk.chunks_exact(8).enumerate() {
                    v[k] = f64::from_le_bytes(b.try_into().expect("8 bytes"));
                }
                out.push(TrialSample::from_array(v));
            }
        }
        Ok(out)
    }

    /// The learned profile after trial `number` (JSON).
    ///
    /// # Errors
    /// No such trial or no profile, a database error.
    pub async fn profile(&self, session_id: i64, number: i64) -> Result<String> {
        let row: Option<(String,)> = sqlx::query_as(
            "SELECT p.profile FROM profiles p JOIN trials t ON t.id = p.trial_id
             WHERE t.session_id = ? AND t.number = ?",
        )
        .bind(session_id)
        .bind(number)
        .fetch_optional(&self.pool)
        .await?;
        row.map(|r| r.0).ok_or_else(|| not_found("profile", number))
    }

    /// The latest learned profile of the session's current epoch, with the
    /// trial it came from (`None`: no trial learned since the last reset).
    ///
    /// # Errors
    /// A database error.
    pub async fn current_profile(&self, session_id: i64) -> Result<Option<(i64, String)>> {
        Ok(sqlx::query_as(
            "SELECT t.number, p.profile FROM profiles p JOIN trials t ON t.id = p.trial_id
             JOIN sessions s ON s.id = t.session_id
             WHERE t.session_id = ? AND t.epoch = s.epoch AND t.status = 'completed'
             ORDER BY t.number DESC LIMIT 1",
        )
        .bind(session_id)
        .fetch_optional(&self.pool)
        .await?)
    }

    // --- accepted paths ---

    /// Freezes `path` as the session's next accepted-path version.
    ///
    /// # Errors
    /// A database error.
    pub async fn accept(
        &self,
        session_id: i64,
        trial_number: Option<i64>,
        path: &str,
        name: Option<&str>,
        comment: Option<&str>,
    ) -> Result<AcceptedPath> {
        let mut tx = self.pool.begin().await?;
        let a: AcceptedPath = sqlx::query_as(
            "INSERT INTO accepted_paths (session_id, version, trial_number, path, name, comment)
             SELECT ?, COALESCE((SELECT MAX(version) FROM accepted_paths WHERE session_id = ?), 0) + 1, ?, ?, ?, ?
             RETURNING *",
        )
        .bind(session_id)
        .bind(session_id)
        .bind(trial_number)
        .bind(path)
        .bind(name)
        .bind(comment)
        .fetch_one(&mut *tx)
        .await?;
        event(
            &mut tx,
            session_id,
            "accept",
            &format!(
                "{{\"version\": {}, \"trial\": {}}}",
                a.version,
                trial_number.map_or("null".into(), |n| n.to_string())
            ),
        )
        .await?;
        tx.commit().await?;
        Ok(a)
    }

    /// # Errors
    /// A database error.
    pub async fn accepted_paths(&self, session_id: i64) -> Result<Vec<AcceptedPath>> {
        Ok(
            sqlx::query_as("SELECT * FROM accepted_paths WHERE session_id = ? ORDER BY version")
                .bind(session_id)
                .fetch_all(&self.pool)
                .await?,
        )
    }

    /// # Errors
    /// No such path, a database error.
    pub async fn accepted_path(&self, id: i64) -> Result<AcceptedPath> {
        sqlx::query_as("SELECT * FROM accepted_paths WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| not_found("accepted path", id))
    }

    // --- sweeps ---

    /// Records a sweep that starts now.
    ///
    /// # Errors
    /// No such session, a database error.
    pub async fn insert_sweep(&self, session_id: i64, request: &str) -> Result<SweepRow> {
        self.session(session_id).await?;
        Ok(sqlx::query_as(concat!(
            "INSERT INTO sweeps (session_id, status, request) VALUES (?, 'running', ?) RETURNING ",
            sweep_columns!(),
            ""
        ))
        .bind(session_id)
        .bind(request)
        .fetch_one(&self.pool)
        .await?)
    }

    /// Stores a sweep's results (one commit).
    ///
    /// # Errors
    /// No such sweep, a database error.
    pub async fn finish_sweep(&self, id: i64, done: &SweepDone<'_>) -> Result<SweepRow> {
        sqlx::query_as(concat!("UPDATE sweeps SET status = 'completed', backend = ?, device = ?, report = ?, variants_csv = ?,
                 seconds = ?, finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
             WHERE id = ? RETURNING ", sweep_columns!()))
        .bind(done.backend)
        .bind(done.device)
        .bind(done.report)
        .bind(done.variants_csv)
        .bind(done.seconds)
        .bind(id)
        .fetch_optional(&self.pool)
        .await?
        .ok_or_else(|| not_found("sweep", id))
    }

    /// Marks a sweep failed, with why.
    ///
    /// # Errors
    /// No such sweep, a database error.
    pub async fn fail_sweep(&self, id: i64, error: &str) -> Result<SweepRow> {
        sqlx::query_as(concat!("UPDATE sweeps SET status = 'failed', error = ?, finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
             WHERE id = ? RETURNING ", sweep_columns!()))
        .bind(error)
        .bind(id)
        .fetch_optional(&self.pool)
        .await?
        .ok_or_else(|| not_found("sweep", id))
    }

    /// The session's sweeps, newest last.
    ///
    /// # Errors
    /// A database error.
    pub async fn sweeps(&self, session_id: i64) -> Result<Vec<SweepRow>> {
        Ok(sqlx::query_as(concat!(
            "SELECT ",
            sweep_columns!(),
            " FROM sweeps WHERE session_id = ? ORDER BY id"
        ))
        .bind(session_id)
        .fetch_all(&self.pool)
        .await?)
    }

    /// # Errors
    /// No such sweep of the session, a database error.
    pub async fn sweep(&self, session_id: i64, id: i64) -> Result<SweepRow> {
        sqlx::query_as(concat!(
            "SELECT ",
            sweep_columns!(),
            " FROM sweeps WHERE session_id = ? AND id = ?"
        ))
        .bind(session_id)
        .bind(id)
        .fetch_optional(&self.pool)
        .await?
        .ok_or_else(|| not_found("sweep", id))
    }

    /// A sweep's row per variant (CSV), once completed.
    ///
    /// # Errors
    /// No such sweep, a database error.
    pub async fn sweep_csv(&self, session_id: i64, id: i64) -> Result<Option<String>> {
        let row: Option<(Option<String>,)> =
            sqlx::query_as("SELECT variants_csv FROM sweeps WHERE session_id = ? AND id = ?")
                .bind(session_id)
                .bind(id)
                .fetch_optional(&self.pool)
                .await?;
        row.map(|r| r.0).ok_or_else(|| not_found("sweep", id))
    }

    // --- events ---

    /// # Errors
    /// A database error.
    pub async fn add_event(&self, session_id: i64, kind: &str, detail: &str) -> Result<()> {
        let mut tx = self.pool.begin().await?;
        event(&mut tx, session_id, kind, detail).await?;
        tx.commit().await?;
        Ok(())
    }

    /// # Errors
    /// A database error.
    pub async fn events(&self, session_id: i64) -> Result<Vec<Event>> {
        Ok(
            sqlx::query_as("SELECT * FROM session_events WHERE session_id = ? ORDER BY id")
                .bind(session_id)
                .fetch_all(&self.pool)
                .await?,
        )
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    async fn fresh() -> (Storage, tempdir::Dir) {
        let dir = tempdir::Dir::new();
        (Storage::open(&dir.path.join("silc.db")).await.unwrap(), dir)
    }

    /// A temporary directory removed when dropped.
    mod tempdir {
        pub struct Dir {
            pub path: std::path::PathBuf,
        }
        impl Dir {
            pub fn new() -> Self {
                use std::sync::atomic::{AtomicU32, Ordering};
                static N: AtomicU32 = AtomicU32::new(0);
                let path = std::env::temp_dir().join(format!(
                    "silc-storage-{}-{}",
                    std::process::id(),
                    N.fetch_add(1, Ordering::SeqCst)
                ));
                std::fs::create_dir_all(&path).unwrap();
                Self { path }
            }
        }
        impl Drop for Dir {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.path);
            }
        }
    }

    /// A robot and a session on it, with no obstacles.
    async fn one_session(db: &Storage) -> Session {
        let robot = db.insert_robot("sim", "sim", None).await.unwrap();
        db.insert_session(
            &NewSession {
                name: "x",
                robot_id: robot.id,
                config: "{}",
                safety: "{}",
                accept_threshold_n: 0.1,
            },
            &[],
        )
        .await
        .unwrap()
    }

    fn sample(i: usize) -> TrialSample {
        TrialSample {
            t_s: i as f64 * 1e-3,
            s_m: i as f64 * 1e-4,
            force_n: [i as f64, 0.0],
            ..TrialSample::default()
        }
    }

    #[tokio::test]
    async fn a_session_keeps_its_trials_samples_profiles_and_paths() {
        let (db, _dir) = fresh().await;
        let robot = db.insert_robot("sim", "sim", None).await.unwrap();
        let s = db
            .insert_session(
                &NewSession {
                    name: "demo",
                    robot_id: robot.id,
                    config: "{}",
                    safety: "{}",
                    accept_threshold_n: 0.1,
                },
                &["{\"o\": 1}".into()],
            )
            .await
            .unwrap();
        assert_eq!(db.obstacles(s.id).await.unwrap().len(), 1);
        let t = db.begin_trial(s.id, "learning").await.unwrap();
        assert_eq!((t.number, t.status.as_str()), (1, "running"));
        let all: Vec<_> = (0..1000).map(sample).collect();
        db.append_samples(t.id, 0, &all[..600]).await.unwrap();
        db.append_samples(t.id, 600, &all[600..]).await.unwrap();
        let end = TrialEnd {
            status: "completed",
            abort_reason: None,
            speed_m_s: 0.1,
            mean_abs_force_error_n: 0.5,
            rms_force_error_n: 0.6,
            max_abs_force_error_n: 1.0,
            rms_path_error_m: None,
            deadline_misses: 0,
            live_dropped: 0,
            profile: Some("[1, 2]"),
        };
        let t = db.finish_trial(t.id, &end).await.unwrap();
        assert_eq!((t.status.as_str(), t.samples), ("completed", 1000));
        assert_eq!(db.samples(t.id).await.unwrap(), all);
        assert_eq!(db.profile(s.id, 1).await.unwrap(), "[1, 2]");
        assert_eq!(db.current_profile(s.id).await.unwrap().unwrap().0, 1);
        let a1 = db
            .accept(s.id, Some(1), "{\"p\": 1}", Some("first"), None)
            .await
            .unwrap();
        let a2 = db
            .accept(s.id, Some(1), "{\"p\": 2}", None, Some("better"))
            .await
            .unwrap();
        assert_eq!(
            (a1.name.as_deref(), a2.comment.as_deref()),
            (Some("first"), Some("better"))
        );
        assert_eq!((a1.version, a2.version), (1, 2));
        // Immutable.
        assert!(
            sqlx::query("UPDATE accepted_paths SET path = 'x' WHERE id = ?")
                .bind(a1.id)
                .execute(&db.pool)
                .await
                .is_err()
        );
        // A reset starts a new epoch: the old profile is history.
        db.reset_session(s.id).await.unwrap();
        assert!(db.current_profile(s.id).await.unwrap().is_none());
        let kinds: Vec<_> = db
            .events(s.id)
            .await
            .unwrap()
            .into_iter()
            .map(|e| e.kind)
            .collect();
        assert_eq!(kinds, ["created", "accept", "accept", "reset"]);
    }

    #[tokio::test]
    async fn running_trials_are_interrupted_on_reopen_with_their_samples() {
        let dir = tempdir::Dir::new();
        let file = dir.path.join("silc.db");
        {
            let db = Storage::open(&file).await.unwrap();
            let s = one_session(&db).await;
            let t = db.begin_trial(s.id, "learning").await.unwrap();
            let batch: Vec<_> = (0..250).map(sample).collect();
            db.append_samples(t.id, 0, &batch).await.unwrap();
            // The process dies here: no finish_trial.
        }
        let db = Storage::open(&file).await.unwrap();
        let t = db.trial(1, 1).await.unwrap();
        assert_eq!((t.status.as_str(), t.samples), ("interrupted", 250));
        assert_eq!(db.samples(t.id).await.unwrap().len(), 250);
    }

    #[tokio::test]
    async fn sweeps_keep_their_report_and_are_interrupted_on_reopen() {
        let dir = tempdir::Dir::new();
        let file = dir.path.join("silc.db");
        {
            let db = Storage::open(&file).await.unwrap();
            let s = one_session(&db).await;
            let a = db.insert_sweep(s.id, r#"{"variants": 10}"#).await.unwrap();
            assert_eq!(a.status, "running");
            let done = db
                .finish_sweep(
                    a.id,
                    &SweepDone {
                        backend: "cpu",
                        device: "2 threads",
                        report: "{}",
                        variants_csv: "variant\n0\n",
                        seconds: 1.5,
                    },
                )
                .await
                .unwrap();
            assert_eq!(
                (done.status.as_str(), done.seconds),
                ("completed", Some(1.5))
            );
            assert_eq!(
                db.sweep_csv(s.id, a.id).await.unwrap().as_deref(),
                Some("variant\n0\n")
            );
            let failed = db.insert_sweep(s.id, "{}").await.unwrap();
            let f = db.fail_sweep(failed.id, "no adapter").await.unwrap();
            assert_eq!(f.error.as_deref(), Some("no adapter"));
            db.insert_sweep(s.id, "{}").await.unwrap();
            assert!(db.insert_sweep(99, "{}").await.is_err(), "no such session");
            // The process dies with the third running.
        }
        let db = Storage::open(&file).await.unwrap();
        let all = db.sweeps(1).await.unwrap();
        let statuses: Vec<_> = all.iter().map(|s| s.status.as_str()).collect();
        assert_eq!(statuses, ["completed", "failed", "interrupted"]);
        assert!(matches!(
            db.sweep(1, 42).await,
            Err(StorageError::NotFound { .. })
        ));
    }
}
