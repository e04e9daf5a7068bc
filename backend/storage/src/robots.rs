//! Robots.

use sqlx::types::Json;

use crate::rows::{EndedTrial, Robot, RunningTrial};
use crate::{Result, Storage, not_found};

impl Storage {
    /// # Errors
    /// A duplicate name, a database error.
    pub async fn insert_robot(
        &self,
        name: &str,
        kind: &str,
        address: Option<&str>,
        options: Option<&serde_json::Value>,
    ) -> Result<Robot> {
        crate::on!(self, pool => {
            Ok(
                sqlx::query_as("INSERT INTO robots (name, kind, address, options) VALUES ($1, $2, $3, $4) RETURNING *")
                    .bind(name)
                    .bind(kind)
                    .bind(address)
                    .bind(options.map(Json))
                    .fetch_one(pool)
                    .await?,
            )
        })
    }

    /// # Errors
    /// A database error.
    pub async fn robots(&self) -> Result<Vec<Robot>> {
        crate::on!(self, pool => {
            Ok(sqlx::query_as("SELECT * FROM robots ORDER BY id")
                .fetch_all(pool)
                .await?)
        })
    }

    /// The trials stored as running, each with its robot and session:
    /// `(robot_id, session_id, session name, trial number)`, the newest of
    /// each robot first. What a robot that another server drives does now.
    ///
    /// # Errors
    /// A database error.
    pub async fn running_trials(&self) -> Result<Vec<RunningTrial>> {
        crate::on!(self, pool => {
            Ok(sqlx::query_as(
                "SELECT s.robot_id, s.id AS session_id, s.name AS session_name, t.number
                 FROM trials t JOIN sessions s ON s.id = t.session_id
                 WHERE t.status = 'running' ORDER BY t.id DESC",
            )
            .fetch_all(pool)
            .await?)
        })
    }

    /// The latest trial each robot ended (of any session): whether it
    /// holds after a stop or a limit, whatever session a page shows.
    ///
    /// # Errors
    /// A database error.
    pub async fn ended_trials(&self) -> Result<Vec<EndedTrial>> {
        crate::on!(self, pool => {
            // A robot runs one trial at a time: its latest started of those
            // ended is its latest ended.
            Ok(sqlx::query_as(
                "SELECT s.robot_id, s.id AS session_id, s.name AS session_name, t.number, t.status, t.abort_reason
                 FROM trials t JOIN sessions s ON s.id = t.session_id
                 WHERE t.id IN (SELECT MAX(t2.id) FROM trials t2 JOIN sessions s2 ON s2.id = t2.session_id
                                WHERE t2.status <> 'running' GROUP BY s2.robot_id)",
            )
            .fetch_all(pool)
            .await?)
        })
    }

    /// # Errors
    /// No such robot, a database error.
    pub async fn robot(&self, id: i64) -> Result<Robot> {
        crate::on!(self, pool => {
            sqlx::query_as("SELECT * FROM robots WHERE id = $1")
                .bind(id)
                .fetch_optional(pool)
                .await?
                .ok_or_else(|| not_found("robot", id))
        })
    }

    /// # Errors
    /// A database error.
    pub async fn robot_by_name(&self, name: &str) -> Result<Option<Robot>> {
        crate::on!(self, pool => {
            Ok(sqlx::query_as("SELECT * FROM robots WHERE name = $1")
                .bind(name)
                .fetch_optional(pool)
                .await?)
        })
    }

    /// Moves a robot to another address (a bridge that listens elsewhere
    /// now) or drives it otherwise (an arm placed elsewhere).
    ///
    /// # Errors
    /// No such robot, a database error.
    pub async fn update_robot(
        &self,
        id: i64,
        address: Option<&str>,
        options: Option<&serde_json::Value>,
    ) -> Result<Robot> {
        crate::on!(self, pool => {
            sqlx::query_as("UPDATE robots SET address = $1, options = $2 WHERE id = $3 RETURNING *")
                .bind(address)
                .bind(options.map(Json))
                .bind(id)
                .fetch_optional(pool)
                .await?
                .ok_or_else(|| not_found("robot", id))
        })
    }
}
