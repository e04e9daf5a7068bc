//! The tuning lab's sweeps.

use std::time::Duration;

use crate::rows::{SweepDone, SweepRow};
use crate::{Result, Storage, not_found};

/// A sweep's columns but the CSV, for `concat!` (sqlx takes static SQL).
macro_rules! sweep_columns {
    () => {
        "id, session_id, status, request, backend, device, error, report, seconds, created_at, finished_at"
    };
}

impl Storage {
    /// Records a sweep that starts now, run by `holder` (a server), its
    /// heartbeat valid for `ttl` ([`renew_sweep`](Self::renew_sweep)).
    ///
    /// # Errors
    /// No such session, a database error.
    pub async fn insert_sweep(
        &self,
        session_id: i64,
        request: &str,
        holder: &str,
        ttl: Duration,
    ) -> Result<SweepRow> {
        crate::on!(self, pool => {
            self.session(session_id).await?;
            Ok(sqlx::query_as(concat!(
                "INSERT INTO sweeps (session_id, status, request, holder, expires_at)
                 VALUES ($1, 'running', $2, $3, $4) RETURNING ",
                sweep_columns!(),
                ""
            ))
            .bind(session_id)
            .bind(request)
            .bind(holder)
            .bind(crate::timestamp_after(ttl))
            .fetch_one(pool)
            .await?)
        })
    }

    /// The sweep's heartbeat, from its `holder`: valid for `ttl` more.
    /// `false` where the sweep no longer runs (ended, interrupted, gone).
    ///
    /// # Errors
    /// A database error.
    pub async fn renew_sweep(&self, id: i64, holder: &str, ttl: Duration) -> Result<bool> {
        Ok(crate::on!(self, pool => sqlx::query(
            "UPDATE sweeps SET expires_at = $1 WHERE id = $2 AND holder = $3 AND status = 'running'",
        )
        .bind(crate::timestamp_after(ttl))
        .bind(id)
        .bind(holder)
        .execute(pool)
        .await?
        .rows_affected())
            > 0)
    }

    /// Marks interrupted every running sweep whose heartbeat lapsed: its
    /// server died (any server of the fleet asks, every second). Returns
    /// how many.
    ///
    /// # Errors
    /// A database error.
    pub async fn interrupt_lapsed_sweeps(&self) -> Result<u64> {
        let now = crate::now();
        Ok(crate::on!(self, pool => sqlx::query(
            "UPDATE sweeps SET status = 'interrupted',
                 error = 'the server running the sweep stopped (its heartbeat lapsed)',
                 finished_at = $1
             WHERE status = 'running' AND (expires_at IS NULL OR expires_at < $1)",
        )
        .bind(&now)
        .execute(pool)
        .await?
        .rows_affected()))
    }

    /// Stores a sweep's results (one commit): of a running sweep, or of one
    /// marked interrupted while its server, stalled past its heartbeat,
    /// still ran it (the result is real). Not of a sweep that ended.
    ///
    /// # Errors
    /// No such sweep, a database error.
    pub async fn finish_sweep(&self, id: i64, done: &SweepDone<'_>) -> Result<SweepRow> {
        crate::on!(self, pool => {
            sqlx::query_as(concat!("UPDATE sweeps SET status = 'completed', backend = $1, device = $2, report = $3, variants_csv = $4,
                 seconds = $5, finished_at = $7, error = NULL
             WHERE id = $6 AND status IN ('running', 'interrupted') RETURNING ", sweep_columns!()))
            .bind(done.backend)
            .bind(done.device)
            .bind(done.report)
            .bind(done.variants_csv)
            .bind(done.seconds)
            .bind(id)
            .bind(crate::now())
            .fetch_optional(pool)
            .await?
            .ok_or_else(|| not_found("sweep", id))
        })
    }

    /// Marks a sweep failed, with why (as [`finish_sweep`](Self::finish_sweep):
    /// not one that ended).
    ///
    /// # Errors
    /// No such sweep, a database error.
    pub async fn fail_sweep(&self, id: i64, error: &str) -> Result<SweepRow> {
        crate::on!(self, pool => {
            sqlx::query_as(concat!("UPDATE sweeps SET status = 'failed', error = $1, finished_at = $3
                 WHERE id = $2 AND status IN ('running', 'interrupted') RETURNING ", sweep_columns!()))
            .bind(error)
            .bind(id)
            .bind(crate::now())
            .fetch_optional(pool)
            .await?
            .ok_or_else(|| not_found("sweep", id))
        })
    }

    /// The session's sweeps, newest last.
    ///
    /// # Errors
    /// A database error.
    pub async fn sweeps(&self, session_id: i64) -> Result<Vec<SweepRow>> {
        crate::on!(self, pool => {
            Ok(sqlx::query_as(concat!(
                "SELECT ",
                sweep_columns!(),
                " FROM sweeps WHERE session_id = $1 ORDER BY id"
            ))
            .bind(session_id)
            .fetch_all(pool)
            .await?)
        })
    }

    /// # Errors
    /// No such sweep of the session, a database error.
    pub async fn sweep(&self, session_id: i64, id: i64) -> Result<SweepRow> {
        crate::on!(self, pool => {
            sqlx::query_as(concat!(
                "SELECT ",
                sweep_columns!(),
                " FROM sweeps WHERE session_id = $1 AND id = $2"
            ))
            .bind(session_id)
            .bind(id)
            .fetch_optional(pool)
            .await?
            .ok_or_else(|| not_found("sweep", id))
        })
    }

    /// A sweep's row per variant (CSV), once completed.
    ///
    /// # Errors
    /// No such sweep, a database error.
    pub async fn sweep_csv(&self, session_id: i64, id: i64) -> Result<Option<String>> {
        crate::on!(self, pool => {
            let row: Option<(Option<String>,)> =
                sqlx::query_as("SELECT variants_csv FROM sweeps WHERE session_id = $1 AND id = $2")
                    .bind(session_id)
                    .bind(id)
                    .fetch_optional(pool)
                    .await?;
            row.map(|r| r.0).ok_or_else(|| not_found("sweep", id))
        })
    }
}
