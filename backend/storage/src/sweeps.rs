//! The tuning lab's sweeps.

use crate::rows::{SweepDone, SweepRow};
use crate::{Result, Storage, not_found};

/// A sweep's columns but the CSV, for `concat!` (sqlx takes static SQL).
macro_rules! sweep_columns {
    () => {
        "id, session_id, status, request, backend, device, error, report, seconds, created_at, finished_at"
    };
}

impl Storage {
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
}
