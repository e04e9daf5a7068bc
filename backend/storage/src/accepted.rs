//! Accepted paths: frozen, versioned.

use crate::rows::AcceptedPath;
use crate::{Result, Storage, not_found};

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
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let a: AcceptedPath = sqlx::query_as(
                "INSERT INTO accepted_paths (session_id, version, trial_number, path, name, comment)
             SELECT $1, COALESCE((SELECT MAX(version) FROM accepted_paths WHERE session_id = $2), 0) + 1, $3, $4, $5, $6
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
            crate::event!(self.actor.as_deref(), tx, session_id,
                "accept",
                &format!(
                    "{{\"version\": {}, \"trial\": {}}}",
                    a.version,
                    trial_number.map_or("null".into(), |n| n.to_string())
                ),
            )?;
            tx.commit().await?;
            Ok(a)
        })
    }

    /// # Errors
    /// A database error.
    pub async fn accepted_paths(&self, session_id: i64) -> Result<Vec<AcceptedPath>> {
        crate::on!(self, pool => {
            Ok(
                sqlx::query_as("SELECT * FROM accepted_paths WHERE session_id = $1 ORDER BY version")
                    .bind(session_id)
                    .fetch_all(pool)
                    .await?,
            )
        })
    }

    /// # Errors
    /// No such path, a database error.
    pub async fn accepted_path(&self, id: i64) -> Result<AcceptedPath> {
        crate::on!(self, pool => {
            sqlx::query_as("SELECT * FROM accepted_paths WHERE id = $1")
                .bind(id)
                .fetch_optional(pool)
                .await?
                .ok_or_else(|| not_found("accepted path", id))
        })
    }
}
