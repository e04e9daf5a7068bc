//! Stop from any station: a request to stop a running trial, made at a
//! server that does not drive the trial's robot, carried by the database to
//! the server that does. It names the trial, never only the robot: a
//! request that arrives late stops nothing that started after it.

use serde::Serialize;
use sqlx::FromRow;

use crate::{Result, Storage, StorageError, not_found};

/// A request to stop a running trial.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, FromRow)]
pub struct StopRequest {
    pub id: i64,
    pub robot_id: i64,
    pub session_id: i64,
    /// The trial's number in its session.
    pub trial: i64,
    /// Who asked (the person, or `the operator` where nobody logged in).
    pub by_whom: String,
    /// Where they asked: the station's cell, or its server.
    pub station: String,
    pub requested_at: String,
}

/// A request as stored, with when it was settled and how.
#[derive(FromRow)]
struct Stored {
    #[sqlx(flatten)]
    request: StopRequest,
    settled_at: Option<String>,
    outcome: Option<String>,
}

/// The columns of a [`StopRequest`], from `stop_requests r JOIN trials t`.
macro_rules! stop_columns {
    () => {
        "r.id, r.robot_id, t.session_id, t.number AS trial, r.by_whom, r.station, r.requested_at"
    };
}

impl Storage {
    /// Asks the server driving the robot to stop trial `number` of session
    /// `session_id`, for `by_whom` at `station`; recorded in the session's
    /// history (`stop_requested`).
    ///
    /// # Errors
    /// No such trial; `Conflict` (`not_running`) where it does not run; a
    /// database error.
    pub async fn request_stop(
        &self,
        session_id: i64,
        number: i64,
        by_whom: &str,
        station: &str,
    ) -> Result<StopRequest> {
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let row: Option<(i64, i64, String)> = sqlx::query_as(
                "SELECT t.id, s.robot_id, t.status FROM trials t JOIN sessions s ON s.id = t.session_id
                 WHERE t.session_id = $1 AND t.number = $2",
            )
            .bind(session_id)
            .bind(number)
            .fetch_optional(&mut *tx)
            .await?;
            let Some((trial_id, robot_id, status)) = row else {
                return Err(not_found("trial", format!("{session_id}/{number}")));
            };
            if status != "running" {
                return Err(StorageError::Conflict {
                    code: "not_running",
                    message: format!("trial {number} is not running (it is {status})"),
                });
            }
            let requested_at = crate::now();
            let (id,): (i64,) = sqlx::query_as(
                "INSERT INTO stop_requests (trial_id, robot_id, by_whom, station, requested_at)
                 VALUES ($1, $2, $3, $4, $5) RETURNING id",
            )
            .bind(trial_id)
            .bind(robot_id)
            .bind(by_whom)
            .bind(station)
            .bind(&requested_at)
            .fetch_one(&mut *tx)
            .await?;
            let detail = serde_json::json!({"trial": number, "by": by_whom, "station": station});
            crate::event!(self.actor.as_deref(), tx, session_id, "stop_requested", detail.to_string())?;
            tx.commit().await?;
            Ok(StopRequest {
                id,
                robot_id,
                session_id,
                trial: number,
                by_whom: by_whom.to_owned(),
                station: station.to_owned(),
                requested_at,
            })
        })
    }

    /// The unsettled stop requests for the robots in `robot_ids` whose
    /// trial still runs, oldest first. Requests whose trial ended meanwhile
    /// (stopped here, at a limit, interrupted) are settled as such first.
    /// A read while nothing waits: it is asked every few tens of
    /// milliseconds while a trial runs, and writes only what it settles.
    ///
    /// # Errors
    /// A database error.
    pub async fn pending_stops(&self, robot_ids: &[i64]) -> Result<Vec<StopRequest>> {
        #[derive(FromRow)]
        struct Unsettled {
            #[sqlx(flatten)]
            request: StopRequest,
            status: String,
        }
        let unsettled: Vec<Unsettled> = crate::on!(self, pool => sqlx::query_as(concat!(
            "SELECT ",
            stop_columns!(),
            ", t.status FROM stop_requests r JOIN trials t ON t.id = r.trial_id
             WHERE r.settled_at IS NULL ORDER BY r.id"
        ))
        .fetch_all(pool)
        .await?);
        let mut pending = Vec::new();
        for u in unsettled {
            if u.status != "running" {
                self.settle_stop(u.request.id, "the trial had ended")
                    .await?;
            } else if robot_ids.contains(&u.request.robot_id) {
                pending.push(u.request);
            }
        }
        Ok(pending)
    }

    /// Settles stop request `id`: what came of it (`stopped`, or why not).
    /// Once: a request already settled keeps its first outcome.
    ///
    /// # Errors
    /// A database error.
    pub async fn settle_stop(&self, id: i64, outcome: &str) -> Result<()> {
        crate::on!(self, pool => sqlx::query(
            "UPDATE stop_requests SET settled_at = $1, outcome = $2 WHERE id = $3 AND settled_at IS NULL",
        )
        .bind(crate::now())
        .bind(outcome)
        .bind(id)
        .execute(pool)
        .await
        .map(|_| ()))?;
        Ok(())
    }

    /// Stop request `id` as stored: the request, when it was settled and
    /// what came of it (`None` while it waits).
    ///
    /// # Errors
    /// No such request, a database error.
    pub async fn stop_request(&self, id: i64) -> Result<(StopRequest, Option<(String, String)>)> {
        let row: Option<Stored> = crate::on!(self, pool => sqlx::query_as(concat!(
            "SELECT ",
            stop_columns!(),
            ", r.settled_at, r.outcome FROM stop_requests r JOIN trials t ON t.id = r.trial_id
             WHERE r.id = $1"
        ))
        .bind(id)
        .fetch_optional(pool)
        .await?);
        let row = row.ok_or_else(|| not_found("stop request", id))?;
        Ok((row.request, row.settled_at.zip(row.outcome)))
    }
}
