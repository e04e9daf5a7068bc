//! Sessions, their obstacles and their events.

use silc_learner::{SessionStatus, TeachingSession};
use sqlx::types::Json;

use crate::rows::{Event, NewSession, Obstacle, Session};
use crate::{Result, Storage, StorageError, not_found};

/// The obstacle `$id` of session `$session_id`, read inside `$tx`.
macro_rules! obstacle_in {
    ($tx:expr, $session_id:expr, $id:expr) => {
        sqlx::query_as::<_, Obstacle>("SELECT * FROM obstacles WHERE id = $1 AND session_id = $2")
            .bind($id)
            .bind($session_id)
            .fetch_optional(&mut *$tx)
            .await?
            .ok_or_else(|| not_found("obstacle", $id))
    };
}

/// A session's version: its latest event of a change (SQL, the session's
/// id bound as `$1`).
const VERSION: &str = "SELECT CAST(COALESCE(MAX(id), 0) AS BIGINT) FROM session_events WHERE session_id = $1
     AND kind IN ('created', 'parameters', 'obstacle', 'reset', 'undo', 'trial_discarded', 'demonstration')";

impl Storage {
    /// Creates a session with its obstacles and a `created` event, all or
    /// nothing.
    ///
    /// # Errors
    /// A database error (nothing is stored).
    pub async fn insert_session(
        &self,
        s: &NewSession<'_>,
        obstacles: &[serde_json::Value],
    ) -> Result<Session> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let session: Session = sqlx::query_as(
                "INSERT INTO sessions (name, robot_id, config, world, safety, accept_threshold_n)
                 VALUES ($1, $2, $3, $4, $5, $6) RETURNING *",
            )
            .bind(s.name)
            .bind(s.robot_id)
            .bind(Json(s.config))
            .bind(s.world.map(Json))
            .bind(Json(s.safety))
            .bind(s.accept_threshold_n)
            .fetch_one(&mut *tx)
            .await?;
            for o in obstacles {
                sqlx::query("INSERT INTO obstacles (session_id, obstacle) VALUES ($1, $2)")
                    .bind(session.id)
                    .bind(Json(o))
                    .execute(&mut *tx)
                    .await?;
            }
            crate::event!(self.actor.as_deref(), tx, session.id, "created", "{}")?;
            tx.commit().await?;
            Ok(session)
        })
    }

    /// # Errors
    /// A database error.
    pub async fn sessions(&self) -> Result<Vec<Session>> {
        crate::on!(self, pool => {
            Ok(sqlx::query_as("SELECT * FROM sessions ORDER BY id")
                .fetch_all(pool)
                .await?)
        })
    }

    /// # Errors
    /// No such session, a database error.
    pub async fn session(&self, id: i64) -> Result<Session> {
        crate::on!(self, pool => {
            sqlx::query_as("SELECT * FROM sessions WHERE id = $1")
                .bind(id)
                .fetch_optional(pool)
                .await?
                .ok_or_else(|| not_found("session", id))
        })
    }

    /// The session's version: the id of its latest change (its parameters,
    /// obstacles, a reset, an undo, a discard, a demonstration kept, its
    /// creation), by any server. It grows with every change, so an edit
    /// made against an older one was made against a stale view.
    ///
    /// # Errors
    /// A database error.
    pub async fn session_version(&self, id: i64) -> Result<i64> {
        crate::on!(self, pool => {
            let (v,): (i64,) = sqlx::query_as(VERSION).bind(id).fetch_one(pool).await?;
            Ok(v)
        })
    }

    /// Changes a session's name, status, model, world, limits or threshold, and
    /// records an event saying what changed. `read_at`: the version the
    /// change was made from, where it must still be the session's (a change
    /// stored meanwhile, by another request or server, is not overwritten).
    ///
    /// # Errors
    /// No such session; `stale` (409) where the session is no longer at
    /// `read_at`; `trial_running` where it would be archived while one of
    /// its trials runs; a database error (nothing changes).
    pub async fn update_session(
        &self,
        s: &Session,
        event_detail: &str,
        read_at: Option<i64>,
    ) -> Result<Session> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            // The row locked until the transaction ends (PostgreSQL; SQLite's
            // write transaction holds the whole database), so that what is
            // read next is what this change replaces.
            sqlx::query("UPDATE sessions SET updated_at = updated_at WHERE id = $1")
                .bind(s.id)
                .execute(&mut *tx)
                .await?;
            let before: Session = sqlx::query_as("SELECT * FROM sessions WHERE id = $1")
                .bind(s.id)
                .fetch_optional(&mut *tx)
                .await?
                .ok_or_else(|| not_found("session", s.id))?;
            if let Some(read_at) = read_at {
                let (now,): (i64,) = sqlx::query_as(VERSION).bind(s.id).fetch_one(&mut *tx).await?;
                if now != read_at {
                    return Err(StorageError::Conflict {
                        code: "stale",
                        message: format!("the session changed meanwhile (it is at \"v{now}\", the change was made from \"v{read_at}\")"),
                    });
                }
            }
            if s.status == SessionStatus::Archived && before.status != SessionStatus::Archived {
                let (running,): (i64,) = sqlx::query_as(
                    "SELECT COUNT(*) FROM trials WHERE session_id = $1 AND status = 'running'",
                )
                .bind(s.id)
                .fetch_one(&mut *tx)
                .await?;
                if running > 0 {
                    return Err(StorageError::Conflict {
                        code: "trial_running",
                        message: "a trial is running: stop it first".into(),
                    });
                }
            }
            // What it was, so that the change can be undone.
            let mut detail: serde_json::Value =
                serde_json::from_str(event_detail).unwrap_or_else(|_| serde_json::json!({}));
            if let Some(d) = detail.as_object_mut() {
                d.insert("before".into(), crate::undo::snapshot(&before));
            }
            let event_detail = detail.to_string();
            let updated: Session = sqlx::query_as(
                "UPDATE sessions SET name = $1, status = $2, config = $3, world = $4, safety = $5,
                 accept_threshold_n = $6, updated_at = $8
             WHERE id = $7 RETURNING *",
            )
            .bind(&s.name)
            .bind(s.status.as_str())
            .bind(Json(&s.config))
            .bind(s.world.as_ref().map(Json))
            .bind(Json(&s.safety))
            .bind(s.accept_threshold_n)
            .bind(s.id)
            .bind(crate::now())
            .fetch_optional(&mut *tx)
            .await?
            .ok_or_else(|| not_found("session", s.id))?;
            crate::event!(self.actor.as_deref(), tx, s.id, "parameters", &event_detail)?;
            tx.commit().await?;
            Ok(updated)
        })
    }

    /// Gives a session a new model (with a new initial path) and starts a
    /// new epoch from it, in one transaction.
    ///
    /// # Errors
    /// No such session, a database error (nothing changes).
    pub async fn replace_initial_path(
        &self,
        id: i64,
        config: &TeachingSession,
        detail: &str,
    ) -> Result<Session> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let s: Session = sqlx::query_as(
                "UPDATE sessions SET config = $1, epoch = epoch + 1,
                 updated_at = $3
             WHERE id = $2 RETURNING *",
            )
            .bind(Json(config))
            .bind(id)
            .bind(crate::now())
            .fetch_optional(&mut *tx)
            .await?
            .ok_or_else(|| not_found("session", id))?;
            crate::event!(self.actor.as_deref(), tx, id, "demonstration", detail)?;
            tx.commit().await?;
            Ok(s)
        })
    }

    /// Deletes a session and everything it holds — unless it has accepted
    /// paths: those are the library's, immutable, and are never deleted
    /// with it (archive the session instead).
    ///
    /// # Errors
    /// No such session; `accepted_paths` (409) where it has some; a
    /// database error (nothing is deleted).
    pub async fn delete_session(&self, id: i64) -> Result<()> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let r = sqlx::query(
                "DELETE FROM sessions WHERE id = $1
                 AND NOT EXISTS (SELECT 1 FROM accepted_paths WHERE session_id = $1)",
            )
            .bind(id)
            .execute(&mut *tx)
            .await?;
            if r.rows_affected() == 0 {
                let (accepted,): (i64,) =
                    sqlx::query_as("SELECT COUNT(*) FROM accepted_paths WHERE session_id = $1")
                        .bind(id)
                        .fetch_one(&mut *tx)
                        .await?;
                if accepted > 0 {
                    return Err(StorageError::Conflict {
                        code: "accepted_paths",
                        message: format!(
                            "the session has {accepted} accepted path{}: they are the library's, kept for good, and so is the session they came from (archive it instead)",
                            if accepted == 1 { "" } else { "s" }
                        ),
                    });
                }
                return Err(not_found("session", id));
            }
            tx.commit().await?;
            Ok(())
        })
    }

    /// Starts a new epoch: later trials learn from the initial path again.
    ///
    /// # Errors
    /// No such session, a database error.
    pub async fn reset_session(&self, id: i64) -> Result<Session> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let s: Session = sqlx::query_as(
                "UPDATE sessions SET epoch = epoch + 1, updated_at = $2
                 WHERE id = $1 RETURNING *",
            )
            .bind(id)
            .bind(crate::now())
            .fetch_optional(&mut *tx)
            .await?
            .ok_or_else(|| not_found("session", id))?;
            crate::event!(
                self.actor.as_deref(),
                tx,
                id,
                "reset",
                format!("{{\"epoch\": {}}}", s.epoch)
            )?;
            tx.commit().await?;
            Ok(s)
        })
    }

    // --- obstacles ---

    /// # Errors
    /// A database error.
    pub async fn obstacles(&self, session_id: i64) -> Result<Vec<Obstacle>> {
        crate::on!(self, pool => {
            Ok(
                sqlx::query_as("SELECT * FROM obstacles WHERE session_id = $1 ORDER BY id")
                    .bind(session_id)
                    .fetch_all(pool)
                    .await?,
            )
        })
    }

    /// # Errors
    /// A database error.
    pub async fn insert_obstacle(
        &self,
        session_id: i64,
        obstacle: &serde_json::Value,
    ) -> Result<Obstacle> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let o: Obstacle = sqlx::query_as(
                "INSERT INTO obstacles (session_id, obstacle) VALUES ($1, $2) RETURNING *",
            )
            .bind(session_id)
            .bind(Json(obstacle))
            .fetch_one(&mut *tx)
            .await?;
            crate::event!(self.actor.as_deref(), tx, session_id,
                "obstacle",
                &format!("{{\"added\": {}}}", o.id),
            )?;
            tx.commit().await?;
            Ok(o)
        })
    }

    /// # Errors
    /// No such obstacle in the session, a database error.
    pub async fn update_obstacle(
        &self,
        session_id: i64,
        id: i64,
        obstacle: &serde_json::Value,
    ) -> Result<Obstacle> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let before = obstacle_in!(tx, session_id, id)?;
            let o: Obstacle = sqlx::query_as(
                "UPDATE obstacles SET obstacle = $1 WHERE id = $2 AND session_id = $3 RETURNING *",
            )
            .bind(Json(obstacle))
            .bind(id)
            .bind(session_id)
            .fetch_optional(&mut *tx)
            .await?
            .ok_or_else(|| not_found("obstacle", id))?;
            crate::event!(self.actor.as_deref(), tx, session_id,
                "obstacle",
                &serde_json::json!({ "moved": id, "before": before.obstacle }).to_string(),
            )?;
            tx.commit().await?;
            Ok(o)
        })
    }

    /// # Errors
    /// No such obstacle in the session, a database error.
    pub async fn delete_obstacle(&self, session_id: i64, id: i64) -> Result<()> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let before = obstacle_in!(tx, session_id, id)?;
            let r = sqlx::query("DELETE FROM obstacles WHERE id = $1 AND session_id = $2")
                .bind(id)
                .bind(session_id)
                .execute(&mut *tx)
                .await?;
            if r.rows_affected() == 0 {
                return Err(not_found("obstacle", id));
            }
            crate::event!(self.actor.as_deref(), tx, session_id,
                "obstacle",
                &serde_json::json!({ "removed": id, "before": before.obstacle }).to_string(),
            )?;
            tx.commit().await?;
            Ok(())
        })
    }

    // --- events ---

    /// # Errors
    /// A database error.
    pub async fn add_event(&self, session_id: i64, kind: &str, detail: &str) -> Result<()> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            crate::event!(self.actor.as_deref(), tx, session_id, kind, detail)?;
            tx.commit().await?;
            Ok(())
        })
    }

    /// # Errors
    /// A database error.
    pub async fn events_after(&self, after_id: i64, limit: i64) -> Result<Vec<Event>> {
        crate::on!(self, pool => Ok(sqlx::query_as("SELECT * FROM session_events WHERE id > $1 ORDER BY id LIMIT $2")
            .bind(after_id)
            .bind(limit)
            .fetch_all(pool)
            .await?))
    }

    /// The latest event's id (0 when there is none).
    ///
    /// # Errors
    /// A database error.
    pub async fn last_event_id(&self) -> Result<i64> {
        let (id,): (i64,) = crate::on!(self, pool => sqlx::query_as("SELECT CAST(COALESCE(MAX(id), 0) AS BIGINT) FROM session_events")
            .fetch_one(pool)
            .await?);
        Ok(id)
    }

    /// The session's events, oldest first.
    ///
    /// # Errors
    /// A database error.
    pub async fn events(&self, session_id: i64) -> Result<Vec<Event>> {
        crate::on!(self, pool => {
            Ok(
                sqlx::query_as("SELECT * FROM session_events WHERE session_id = $1 ORDER BY id")
                    .bind(session_id)
                    .fetch_all(pool)
                    .await?,
            )
        })
    }
}
