//! Accepted paths: frozen, versioned.

use crate::rows::AcceptedPath;
use crate::{Result, Storage, event, not_found};

impl Storage {
    /// Freezes `path` as the session's next accepted-path version.
    ///
    /// # Errors
    /// A database error.
    pub async fn accept(
        &self,
        session_id: i64,
        trial_number: Option<i64>,
        path: &serde_json::Value,
        name: Option<&str>,
        comment: Option<&str>,
    ) -> Result<AcceptedPath> {
        let mut tx = self.write().await?;
        let a: AcceptedPath = sqlx::query_as(
            "INSERT INTO accepted_paths (session_id, version, trial_number, path, name, comment)
             SELECT ?, COALESCE((SELECT MAX(version) FROM accepted_paths WHERE session_id = ?), 0) + 1, ?, ?, ?, ?
             RETURNING *",
        )
        .bind(session_id)
        .bind(session_id)
        .bind(trial_number)
        .bind(sqlx::types::Json(path))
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
}
