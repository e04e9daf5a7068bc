//! Trials and the learned profile after each.

use silc_learner::{Profile, TrialKind, TrialState};
use sqlx::types::Json;

use crate::rows::{Trial, TrialEnd};
use crate::{Result, Storage, StorageError, not_found};

impl Storage {
    /// Creates the session's next trial, running.
    ///
    /// # Errors
    /// `archived` (409) where the session is (archived meanwhile, by
    /// another request or server); a database error.
    pub async fn begin_trial(&self, session_id: i64, kind: TrialKind) -> Result<Trial> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            // The session's row locked until the trial is stored (an archive
            // waits for it, and then sees it running), and active.
            let active = sqlx::query(
                "UPDATE sessions SET updated_at = updated_at WHERE id = $1 AND status = 'active'",
            )
            .bind(session_id)
            .execute(&mut *tx)
            .await?;
            if active.rows_affected() == 0 {
                return Err(StorageError::Conflict {
                    code: "archived",
                    message: format!("session {session_id} is archived (or gone): no trial starts"),
                });
            }
            let t: Trial = sqlx::query_as(
                "INSERT INTO trials (session_id, number, kind, epoch, status)
                 SELECT $1, COALESCE((SELECT MAX(number) FROM trials WHERE session_id = $2), 0) + 1, $3,
                        (SELECT epoch FROM sessions WHERE id = $4), 'running'
                 RETURNING *",
            )
            .bind(session_id)
            .bind(session_id)
            .bind(kind.as_str())
            .bind(session_id)
            .fetch_one(&mut *tx)
            .await?;
            crate::event!(self.actor.as_deref(), tx, session_id, "trial_started", format!("{{\"trial\": {}}}", t.number))?;
            tx.commit().await?;
            Ok(t)
        })
    }

    /// Ends trial `trial_id` with its figures (and its learned profile),
    /// in one transaction, if it still runs. A trial already ended — by an
    /// earlier call whose answer was lost, or interrupted by the server
    /// that took its robot over — is answered as it is stored, unchanged.
    ///
    /// # Errors
    /// No such trial, a database error.
    pub async fn finish_trial(&self, trial_id: i64, end: &TrialEnd<'_>) -> Result<Trial> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let updated: Option<Trial> = sqlx::query_as(
                "UPDATE trials SET status = $1, abort_reason = $2, ended_at = $12,
                 samples = (SELECT CAST(COALESCE(SUM(count), 0) AS BIGINT) FROM sample_batches WHERE trial_id = $3),
                 speed_m_s = $4, mean_abs_force_error_n = $5, rms_force_error_n = $6,
                 max_abs_force_error_n = $7, rms_path_error_m = $8, deadline_misses = $9, live_dropped = $10,
                 measured_mean_abs_force_error_n = $13, true_mean_abs_force_error_n = $14
             WHERE id = $11 AND status = 'running' RETURNING *",
            )
            .bind(end.status.as_str())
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
            .bind(crate::now())
            .bind(end.measured_mean_abs_force_error_n)
            .bind(end.true_mean_abs_force_error_n)
            .fetch_optional(&mut *tx)
            .await?;
            let Some(t) = updated else {
                // Not running (or no such trial): as it is stored.
                return sqlx::query_as("SELECT * FROM trials WHERE id = $1")
                    .bind(trial_id)
                    .fetch_optional(&mut *tx)
                    .await?
                    .ok_or_else(|| not_found("trial", trial_id));
            };
            if let Some(p) = end.profile {
                sqlx::query("INSERT INTO profiles (trial_id, profile) VALUES ($1, $2)")
                    .bind(trial_id)
                    .bind(Json(p))
                    .execute(&mut *tx)
                    .await?;
            }
            crate::event!(
                self.actor.as_deref(),
                tx,
                t.session_id,
                "trial_ended",
                serde_json::json!({"trial": t.number, "status": t.status.as_str(), "reason": t.abort_reason}).to_string()
            )?;
            tx.commit().await?;
            Ok(t)
        })
    }

    /// # Errors
    /// A database error.
    pub async fn trials(&self, session_id: i64) -> Result<Vec<Trial>> {
        let mut trials: Vec<Trial> = crate::on!(self, pool => {
            sqlx::query_as("SELECT * FROM trials WHERE session_id = $1 ORDER BY number")
                .bind(session_id)
                .fetch_all(pool)
                .await?
        });
        for t in trials
            .iter_mut()
            .filter(|t| t.status == TrialState::Running)
        {
            t.samples = self.stored_samples(t.id).await?;
        }
        Ok(trials)
    }

    /// How many samples of trial `trial_id` are stored so far: a running
    /// trial's count (its row says it at its end).
    async fn stored_samples(&self, trial_id: i64) -> Result<i64> {
        crate::on!(self, pool => {
            let (n,): (i64,) = sqlx::query_as(
                "SELECT CAST(COALESCE(SUM(count), 0) AS BIGINT) FROM sample_batches WHERE trial_id = $1",
            )
            .bind(trial_id)
            .fetch_one(pool)
            .await?;
            Ok(n)
        })
    }

    /// # Errors
    /// No such trial, a database error.
    pub async fn trial(&self, session_id: i64, number: i64) -> Result<Trial> {
        let mut t: Trial = crate::on!(self, pool => {
            sqlx::query_as("SELECT * FROM trials WHERE session_id = $1 AND number = $2")
                .bind(session_id)
                .bind(number)
                .fetch_optional(pool)
                .await?
                .ok_or_else(|| not_found("trial", number))?
        });
        if t.status == TrialState::Running {
            t.samples = self.stored_samples(t.id).await?;
        }
        Ok(t)
    }

    /// The learned profile after trial `number`, one per normal axis.
    ///
    /// # Errors
    /// No such trial or no profile, a database error.
    pub async fn profile(&self, session_id: i64, number: i64) -> Result<Vec<Profile>> {
        crate::on!(self, pool => {
            let row: Option<(Json<Vec<Profile>>,)> = sqlx::query_as(
                "SELECT p.profile FROM profiles p JOIN trials t ON t.id = p.trial_id
                 WHERE t.session_id = $1 AND t.number = $2",
            )
            .bind(session_id)
            .bind(number)
            .fetch_optional(pool)
            .await?;
            row.map(|r| r.0.0)
                .ok_or_else(|| not_found("profile", number))
        })
    }

    /// The latest learned profile of the session's current epoch, with the
    /// trial it came from (`None`: no trial learned since the last reset).
    ///
    /// # Errors
    /// A database error.
    pub async fn current_profile(&self, session_id: i64) -> Result<Option<(i64, Vec<Profile>)>> {
        crate::on!(self, pool => {
            let row: Option<(i64, Json<Vec<Profile>>)> = sqlx::query_as(
                "SELECT t.number, p.profile FROM profiles p JOIN trials t ON t.id = p.trial_id
             JOIN sessions s ON s.id = t.session_id
             WHERE t.session_id = $1 AND t.epoch = s.epoch AND t.status = 'completed'
               AND t.discarded_at IS NULL
             ORDER BY t.number DESC LIMIT 1",
            )
            .bind(session_id)
            .fetch_optional(pool)
            .await?;
            Ok(row.map(|(n, p)| (n, p.0)))
        })
    }

    /// How many learning trials the session has kept since its learning
    /// began: in the current epoch (since the last reset), completed, not
    /// discarded, started after its last change of parameters or obstacles
    /// (or undo of one, or a demonstration). The learner's gain decay counts
    /// from it.
    ///
    /// # Errors
    /// A database error.
    pub async fn trials_learned(&self, session_id: i64) -> Result<u32> {
        crate::on!(self, pool => {
            let (n,): (i64,) = sqlx::query_as(
                "SELECT COUNT(*) FROM trials t JOIN sessions s ON s.id = t.session_id
             WHERE t.session_id = $1 AND t.epoch = s.epoch AND t.status = 'completed'
               AND t.discarded_at IS NULL AND t.kind = 'learning'
               AND t.started_at > COALESCE((SELECT MAX(e.at) FROM session_events e
                   WHERE e.session_id = $2 AND e.kind IN ('parameters', 'obstacle', 'undo', 'demonstration')), '')",
            )
            .bind(session_id)
            .bind(session_id)
            .fetch_one(pool)
            .await?;
            Ok(u32::try_from(n).unwrap_or(u32::MAX))
        })
    }

    /// Discards trial `number`: it stays in the history, marked discarded,
    /// and the session learns on from the profile of before it. Only the
    /// latest trial of the current epoch not yet discarded, once it ended.
    ///
    /// # Errors
    /// No such trial; a trial still running, of an earlier epoch, already
    /// discarded or followed by a trial that counts ([`StorageError::Conflict`]);
    /// a database error.
    pub async fn discard_trial(&self, session_id: i64, number: i64) -> Result<Trial> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let t: Trial = sqlx::query_as("SELECT * FROM trials WHERE session_id = $1 AND number = $2")
                .bind(session_id)
                .bind(number)
                .fetch_optional(&mut *tx)
                .await?
                .ok_or_else(|| not_found("trial", number))?;
            let (epoch,): (i64,) = sqlx::query_as("SELECT epoch FROM sessions WHERE id = $1")
                .bind(session_id)
                .fetch_one(&mut *tx)
                .await?;
            let conflict = |code, message: String| Err(StorageError::Conflict { code, message });
            if t.discarded_at.is_some() {
                return conflict("already_discarded", format!("trial {number} is discarded already"));
            }
            if t.status == TrialState::Running {
                return conflict("trial_running", format!("trial {number} is running: stop it first"));
            }
            if t.epoch != epoch {
                return conflict(
                    "earlier_epoch",
                    format!("trial {number} belongs to an earlier epoch (before a reset)"),
                );
            }
            let (later,): (i64,) = sqlx::query_as(
                "SELECT COUNT(*) FROM trials WHERE session_id = $1 AND number > $2 AND discarded_at IS NULL",
            )
            .bind(session_id)
            .bind(number)
            .fetch_one(&mut *tx)
            .await?;
            if later > 0 {
                return conflict(
                    "not_latest",
                    "only the latest trial can be discarded; discard the later ones first".into(),
                );
            }
            sqlx::query(
                "UPDATE trials SET discarded_at = $2 WHERE id = $1",
            )
            .bind(t.id)
            .bind(crate::now())
            .execute(&mut *tx)
            .await?;
            crate::event!(
                self.actor.as_deref(),
                tx,
                session_id,
                "trial_discarded",
                serde_json::json!({ "trial": number }).to_string()
            )?;
            let t = sqlx::query_as("SELECT * FROM trials WHERE id = $1")
                .bind(t.id)
                .fetch_one(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(t)
        })
    }
}
