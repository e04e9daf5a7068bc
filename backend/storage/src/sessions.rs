//! Sessions, their obstacles and their events.

use silc_learner::TeachingSession;
use sqlx::types::Json;

use crate::rows::{Event, NewSession, Obstacle, Session};
use crate::{Result, Storage, event, not_found};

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
        let mut tx = self.write().await?;
        let session: Session = sqlx::query_as(
            "INSERT INTO sessions (name, robot_id, config, world, safety, accept_threshold_n)
             VALUES (?, ?, ?, ?, ?, ?) RETURNING *",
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
            sqlx::query("INSERT INTO obstacles (session_id, obstacle) VALUES (?, ?)")
                .bind(session.id)
                .bind(Json(o))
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

    /// Changes a session's name, status, model, world, limits or threshold, and
    /// records an event saying what changed.
    ///
    /// # Errors
    /// No such session, a database error (nothing changes).
    pub async fn update_session(&self, s: &Session, event_detail: &str) -> Result<Session> {
        let mut tx = self.write().await?;
        let before: Session = sqlx::query_as("SELECT * FROM sessions WHERE id = ?")
            .bind(s.id)
            .fetch_optional(&mut *tx)
            .await?
            .ok_or_else(|| not_found("session", s.id))?;
        // What it was, so that the change can be undone.
        let mut detail: serde_json::Value =
            serde_json::from_str(event_detail).unwrap_or_else(|_| serde_json::json!({}));
        if let Some(d) = detail.as_object_mut() {
            d.insert(
                "before".into(),
                serde_json::json!({
                    "name": before.name,
                    "status": before.status.as_str(),
                    "config": before.config,
                    "world": before.world,
                    "safety": before.safety,
                    "accept_threshold_n": before.accept_threshold_n,
                }),
            );
        }
        let event_detail = detail.to_string();
        let updated: Session = sqlx::query_as(
            "UPDATE sessions SET name = ?, status = ?, config = ?, world = ?, safety = ?,
                 accept_threshold_n = ?, updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
             WHERE id = ? RETURNING *",
        )
        .bind(&s.name)
        .bind(s.status.as_str())
        .bind(Json(&s.config))
        .bind(s.world.as_ref().map(Json))
        .bind(Json(&s.safety))
        .bind(s.accept_threshold_n)
        .bind(s.id)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or_else(|| not_found("session", s.id))?;
        sqlx::query(
            "INSERT INTO session_events (session_id, kind, detail) VALUES (?, 'parameters', ?)",
        )
        .bind(s.id)
        .bind(&event_detail)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(updated)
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
        let mut tx = self.write().await?;
        let s: Session = sqlx::query_as(
            "UPDATE sessions SET config = ?, epoch = epoch + 1,
                 updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
             WHERE id = ? RETURNING *",
        )
        .bind(Json(config))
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
        let mut tx = self.write().await?;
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
    pub async fn insert_obstacle(
        &self,
        session_id: i64,
        obstacle: &serde_json::Value,
    ) -> Result<Obstacle> {
        let mut tx = self.write().await?;
        let o: Obstacle = sqlx::query_as(
            "INSERT INTO obstacles (session_id, obstacle) VALUES (?, ?) RETURNING *",
        )
        .bind(session_id)
        .bind(Json(obstacle))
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
        obstacle: &serde_json::Value,
    ) -> Result<Obstacle> {
        let mut tx = self.write().await?;
        let before = obstacle_in(&mut tx, session_id, id).await?;
        let o: Obstacle = sqlx::query_as(
            "UPDATE obstacles SET obstacle = ? WHERE id = ? AND session_id = ? RETURNING *",
        )
        .bind(Json(obstacle))
        .bind(id)
        .bind(session_id)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or_else(|| not_found("obstacle", id))?;
        event(
            &mut tx,
            session_id,
            "obstacle",
            &serde_json::json!({ "moved": id, "before": before.obstacle }).to_string(),
        )
        .await?;
        tx.commit().await?;
        Ok(o)
    }

    /// # Errors
    /// No such obstacle in the session, a database error.
    pub async fn delete_obstacle(&self, session_id: i64, id: i64) -> Result<()> {
        let mut tx = self.write().await?;
        let before = obstacle_in(&mut tx, session_id, id).await?;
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
            &serde_json::json!({ "removed": id, "before": before.obstacle }).to_string(),
        )
        .await?;
        tx.commit().await?;
        Ok(())
    }

    // --- events ---

    /// # Errors
    /// A database error.
    pub async fn add_event(&self, session_id: i64, kind: &str, detail: &str) -> Result<()> {
        let mut tx = self.write().await?;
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

/// Obstacle `id` of the session, within a transaction.
async fn obstacle_in(
    tx: &mut sqlx::Transaction<'static, sqlx::Sqlite>,
    session_id: i64,
    id: i64,
) -> Result<Obstacle> {
    sqlx::query_as("SELECT * FROM obstacles WHERE id = ? AND session_id = ?")
        .bind(id)
        .bind(session_id)
        .fetch_optional(&mut **tx)
        .await?
        .ok_or_else(|| not_found("obstacle", id))
}
