//! Robots.

use crate::rows::Robot;
use crate::{Result, Storage, not_found};

impl Storage {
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

    /// Moves a robot to another address (a bridge that listens elsewhere now).
    ///
    /// # Errors
    /// No such robot, a database error.
    pub async fn set_robot_address(&self, id: i64, address: Option<&str>) -> Result<Robot> {
        sqlx::query_as("UPDATE robots SET address = ? WHERE id = ? RETURNING *")
            .bind(address)
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| not_found("robot", id))
    }
}
