//! The tuner's work on a session: one row a trial it identified the robot
//! from, running, then ready (with its report), refused (the data could
//! not tell, saying why) or failed; applied once, by a person or the tuner.

use std::time::Duration;

use serde::Serialize;
use sqlx::FromRow;

use crate::{Result, Storage, StorageError};

/// A tuning still running after this long has lost its server.
pub const TUNING_LAPSE: Duration = Duration::from_secs(300);

/// A tuning as stored.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, FromRow)]
pub struct TuningRow {
    pub id: i64,
    pub session_id: i64,
    /// The trial (its number) the robot was identified from.
    pub trial: i64,
    /// `running`, `ready`, `unchanged` (a re-check: the robot as before),
    /// `refused`, `failed` or `interrupted`.
    pub status: String,
    /// The server that ran it.
    pub holder: String,
    /// What it found (JSON), once ready.
    pub report: Option<String>,
    /// Why it is refused or failed.
    pub reason: Option<String>,
    pub created_at: String,
    pub finished_at: Option<String>,
    pub applied_at: Option<String>,
    pub applied_by: Option<String>,
}

macro_rules! tuning_columns {
    () => {
        "id, session_id, trial, status, holder, report, reason, created_at, finished_at, applied_at, applied_by"
    };
}

impl Storage {
    /// Starts a tuning of session `session_id` from its trial `trial`, run
    /// by `holder`. One at a time a session: `Conflict` (`tuning_running`)
    /// while another runs.
    ///
    /// # Errors
    /// `Conflict` as said; a database error.
    pub async fn begin_tuning(&self, session_id: i64, trial: i64, holder: &str) -> Result<i64> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            // One that lost its server ends here.
            sqlx::query(
                "UPDATE tunings SET status = 'interrupted', finished_at = $1,
                        reason = 'its server stopped while it ran'
                 WHERE session_id = $2 AND status = 'running' AND created_at < $3",
            )
            .bind(crate::now())
            .bind(session_id)
            .bind(crate::timestamp_before(TUNING_LAPSE))
            .execute(&mut *tx)
            .await?;
            let running: Option<(i64,)> = sqlx::query_as(
                "SELECT trial FROM tunings WHERE session_id = $1 AND status = 'running'",
            )
            .bind(session_id)
            .fetch_optional(&mut *tx)
            .await?;
            if let Some((other,)) = running {
                return Err(StorageError::Conflict {
                    code: "tuning_running",
                    message: format!("the tuner is working on trial {other}'s data"),
                });
            }
            let (id,): (i64,) = sqlx::query_as(
                "INSERT INTO tunings (session_id, trial, status, holder, created_at)
                 VALUES ($1, $2, 'running', $3, $4) RETURNING id",
            )
            .bind(session_id)
            .bind(trial)
            .bind(holder)
            .bind(crate::now())
            .fetch_one(&mut *tx)
            .await?;
            let detail = serde_json::json!({"tuning": id, "trial": trial, "status": "running"});
            crate::event!(self.actor.as_deref(), tx, session_id, "tuning", detail.to_string())?;
            tx.commit().await?;
            Ok(id)
        })
    }

    /// Ends tuning `id`: `ready` with its `report`, or `refused`/`failed`
    /// with the `reason`; recorded in the session's history (`tuning`). A
    /// tuning no longer running keeps its end. `applied_by`: who applied it
    /// as it ended (the tuner, in `auto`), in the same write — no reader
    /// sees it ready and not yet applied.
    ///
    /// # Errors
    /// A database error.
    pub async fn finish_tuning(
        &self,
        id: i64,
        status: &str,
        report: Option<&str>,
        reason: Option<&str>,
        applied_by: Option<&str>,
    ) -> Result<()> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let now = crate::now();
            let ended: Option<(i64, i64)> = sqlx::query_as(
                "UPDATE tunings SET status = $1, report = $2, reason = $3, finished_at = $4,
                        applied_at = $5, applied_by = $6
                 WHERE id = $7 AND status = 'running' RETURNING session_id, trial",
            )
            .bind(status)
            .bind(report)
            .bind(reason)
            .bind(&now)
            .bind(applied_by.map(|_| now.clone()))
            .bind(applied_by)
            .bind(id)
            .fetch_optional(&mut *tx)
            .await?;
            if let Some((session_id, trial)) = ended {
                let detail = serde_json::json!({"tuning": id, "trial": trial, "status": status, "reason": reason});
                crate::event!(self.actor.as_deref(), tx, session_id, "tuning", detail.to_string())?;
            }
            tx.commit().await?;
            Ok(())
        })
    }

    /// The session's latest tuning, if any.
    ///
    /// # Errors
    /// A database error.
    pub async fn latest_tuning(&self, session_id: i64) -> Result<Option<TuningRow>> {
        let row: Option<TuningRow> = crate::on!(self, pool => sqlx::query_as(concat!(
            "SELECT ", tuning_columns!(),
            " FROM tunings WHERE session_id = $1 ORDER BY id DESC LIMIT 1"
        ))
        .bind(session_id)
        .fetch_optional(pool)
        .await?);
        Ok(row.map(lapsed))
    }

    /// The session's latest tuning that identified its robot and tuned for
    /// it (`ready`; a re-check that found the robot as before is not one).
    ///
    /// # Errors
    /// A database error.
    pub async fn latest_ready_tuning(&self, session_id: i64) -> Result<Option<TuningRow>> {
        Ok(crate::on!(self, pool => sqlx::query_as(concat!(
            "SELECT ", tuning_columns!(),
            " FROM tunings WHERE session_id = $1 AND status = 'ready' ORDER BY id DESC LIMIT 1"
        ))
        .bind(session_id)
        .fetch_optional(pool)
        .await?))
    }

    /// Marks tuning `id` applied by `by`; `false` where it is not ready or
    /// was applied already.
    ///
    /// # Errors
    /// A database error.
    pub async fn mark_tuning_applied(&self, id: i64, by: &str) -> Result<bool> {
        Ok(crate::on!(self, pool => sqlx::query(
            "UPDATE tunings SET applied_at = $1, applied_by = $2
             WHERE id = $3 AND status = 'ready' AND applied_at IS NULL",
        )
        .bind(crate::now())
        .bind(by)
        .bind(id)
        .execute(pool)
        .await?
        .rows_affected())
            > 0)
    }

    /// Tuning `id` no longer applied (the change that applied it undone):
    /// it may be applied again.
    ///
    /// # Errors
    /// A database error.
    pub async fn unmark_tuning_applied(&self, id: i64) -> Result<()> {
        crate::on!(self, pool => sqlx::query(
            "UPDATE tunings SET applied_at = NULL, applied_by = NULL WHERE id = $1",
        )
        .bind(id)
        .execute(pool)
        .await
        .map(|_| ()))?;
        Ok(())
    }
}

/// A tuning running past [`TUNING_LAPSE`] lost its server: it reads as
/// interrupted.
fn lapsed(mut t: TuningRow) -> TuningRow {
    if t.status == "running" && t.created_at < crate::timestamp_before(TUNING_LAPSE) {
        t.status = "interrupted".into();
        t.reason = Some("its server stopped while it ran".into());
    }
    t
}
