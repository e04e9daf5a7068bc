//! The change history of a session's parameters and obstacles, and undo:
//! every change is an event carrying what it replaced; undo reverses the
//! latest one not undone yet (again and again, back to the first). A
//! rename or an archive is not a change of the parameters: it is neither in
//! the history nor undone (an undo leaves the name and the status as they
//! are).

use silc_learner::{SafetyConfig, SessionStatus, TeachingSession};
use sqlx::types::Json;

use crate::rows::Event;
use crate::{Result, Storage, StorageError};

impl Storage {
    /// The session's parameter and obstacle changes, oldest first, each
    /// with whether it has been undone.
    ///
    /// # Errors
    /// A database error.
    pub async fn changes(&self, session_id: i64) -> Result<Vec<(Event, bool)>> {
        crate::on!(self, pool => {
            let rows: Vec<Event> = sqlx::query_as(
                "SELECT * FROM session_events WHERE session_id = $1 AND kind IN ('parameters', 'obstacle')
                 ORDER BY id",
            )
            .bind(session_id)
            .fetch_all(pool)
            .await?;
            let undone = self.undone(session_id).await?;
            Ok(rows
                .into_iter()
                .filter(changes_parameters)
                .map(|e| {
                    let u = undone.contains(&e.id);
                    (e, u)
                })
                .collect())
        })
    }

    /// Whether the session's parameters (its model, world and limits) are
    /// other than they were at `since` (a trial's start: then it ran with
    /// others). What the first change or undo of them after `since`
    /// recorded it found is compared with the session as it is, so a
    /// rename, or a change undone since, leaves them as they were.
    ///
    /// # Errors
    /// No such session, a database error.
    pub async fn parameters_changed_since(&self, session_id: i64, since: &str) -> Result<bool> {
        let rows: Vec<Event> = crate::on!(self, pool => {
            sqlx::query_as(
                "SELECT * FROM session_events WHERE session_id = $1 AND kind IN ('parameters', 'undo')
                 AND at > $2 ORDER BY id",
            )
            .bind(session_id)
            .bind(since)
            .fetch_all(pool)
            .await?
        });
        let first = rows.iter().find_map(|e| {
            let detail: serde_json::Value = serde_json::from_str(&e.detail).unwrap_or_default();
            let relevant = match e.kind.as_str() {
                "undo" => detail["kind"] == "parameters",
                _ => changes_parameters(e),
            };
            relevant.then_some(detail)
        });
        let Some(first) = first else {
            return Ok(false);
        };
        let then = &first["before"];
        if then.is_null() {
            // Recorded before changes said what they found.
            return Ok(true);
        }
        let now = snapshot(&self.session(session_id).await?);
        Ok(["config", "world", "safety"]
            .iter()
            .any(|k| then[*k] != now[*k]))
    }

    async fn undone(&self, session_id: i64) -> Result<Vec<i64>> {
        crate::on!(self, pool => {
            let rows: Vec<(String,)> = sqlx::query_as(
                "SELECT detail FROM session_events WHERE session_id = $1 AND kind = 'undo'",
            )
            .bind(session_id)
            .fetch_all(pool)
            .await?;
            Ok(rows
                .iter()
                .filter_map(|(d,)| serde_json::from_str::<serde_json::Value>(d).ok())
                .filter_map(|d| d["event"].as_i64())
                .collect())
        })
    }

    /// Reverses the latest parameter or obstacle change not undone yet, in
    /// one transaction, and records that it did. Returns the event undone.
    ///
    /// # Errors
    /// Nothing left to undo, or a change recorded without what it replaced
    /// (before undo existed) ([`StorageError::Conflict`]); a database error.
    pub async fn undo_last_change(&self, session_id: i64) -> Result<Event> {
        crate::on!(self, pool => {
            let undone = self.undone(session_id).await?;
            let mut tx = crate::Begin::write(pool).await?;
            let changes: Vec<Event> = sqlx::query_as(
                "SELECT * FROM session_events WHERE session_id = $1 AND kind IN ('parameters', 'obstacle')
                 ORDER BY id DESC",
            )
            .bind(session_id)
            .fetch_all(&mut *tx)
            .await?;
            let Some(last) = changes
                .into_iter()
                .find(|e| !undone.contains(&e.id) && changes_parameters(e))
            else {
                return Err(StorageError::Conflict {
                    code: "nothing_to_undo",
                    message: "nothing to undo: no parameter or obstacle change left".into(),
                });
            };
            let detail: serde_json::Value = serde_json::from_str(&last.detail).unwrap_or_default();
            let old = || {
                StorageError::Conflict {
                    code: "not_undoable",
                    message: format!(
                        "change {} was recorded before undo existed: it cannot be undone",
                        last.id
                    ),
                }
            };
            let before = &detail["before"];
            let mut undo_before = serde_json::Value::Null;
            match last.kind.as_str() {
                "parameters" => {
                    // The session as the undo found it, as a change records
                    // what it replaced (what a trial started before it ran
                    // with: `parameters_changed_since`).
                    let current: crate::rows::Session =
                        sqlx::query_as("SELECT * FROM sessions WHERE id = $1")
                            .bind(session_id)
                            .fetch_one(&mut *tx)
                            .await?;
                    undo_before = snapshot(&current);
                    // What it replaced was recorded whole; its name and
                    // status are not put back (a later rename or archive
                    // stands), but a change without them is an old one.
                    before["status"]
                        .as_str()
                        .and_then(|s| s.parse::<SessionStatus>().ok())
                        .ok_or_else(old)?;
                    before["name"].as_str().ok_or_else(old)?;
                    let safety: SafetyConfig =
                        serde_json::from_value(before["safety"].clone()).map_err(|_| old())?;
                    // A change recorded before sessions and worlds were split
                    // holds a whole scenario: it cannot be put back as a model.
                    let config: TeachingSession =
                        serde_json::from_value(before["config"].clone()).map_err(|_| old())?;
                    let world = before.get("world").ok_or_else(old)?;
                    sqlx::query(
                        "UPDATE sessions SET config = $1, world = $2, safety = $3,
                         accept_threshold_n = $4, updated_at = $6
                     WHERE id = $5",
                    )
                    .bind(Json(&config))
                    .bind((!world.is_null()).then_some(Json(world)))
                    .bind(Json(&safety))
                    .bind(before["accept_threshold_n"].as_f64().ok_or_else(old)?)
                    .bind(session_id)
                    .bind(crate::now())
                    .execute(&mut *tx)
                    .await?;
                }
                _ => {
                    if let Some(id) = detail["added"].as_i64() {
                        sqlx::query("DELETE FROM obstacles WHERE id = $1 AND session_id = $2")
                            .bind(id)
                            .bind(session_id)
                            .execute(&mut *tx)
                            .await?;
                    } else if let Some(id) = detail["moved"].as_i64() {
                        if before.is_null() {
                            return Err(old());
                        }
                        sqlx::query(
                            "UPDATE obstacles SET obstacle = $1 WHERE id = $2 AND session_id = $3",
                        )
                        .bind(Json(before))
                        .bind(id)
                        .bind(session_id)
                        .execute(&mut *tx)
                        .await?;
                    } else if let Some(id) = detail["removed"].as_i64() {
                        if before.is_null() {
                            return Err(old());
                        }
                        sqlx::query(
                            "INSERT INTO obstacles (id, session_id, obstacle) VALUES ($1, $2, $3)",
                        )
                        .bind(id)
                        .bind(session_id)
                        .bind(Json(before))
                        .execute(&mut *tx)
                        .await?;
                    } else {
                        return Err(old());
                    }
                }
            }
            let mut detail = serde_json::json!({ "event": last.id, "kind": last.kind });
            if !undo_before.is_null() {
                detail["before"] = undo_before;
            }
            crate::event!(self.actor.as_deref(), tx, session_id, "undo", &detail.to_string())?;
            tx.commit().await?;
            Ok(last)
        })
    }
}

/// Whether `e` changed the session's parameters or obstacles: not a
/// rename or an archive alone (a change recorded before it said what it
/// changed counts).
fn changes_parameters(e: &Event) -> bool {
    if e.kind != "parameters" {
        return true;
    }
    let detail: serde_json::Value = serde_json::from_str(&e.detail).unwrap_or_default();
    match detail["changed"].as_array() {
        Some(changed) => changed
            .iter()
            .any(|c| !matches!(c.as_str(), Some("name" | "status"))),
        None => true,
    }
}

/// What a change of `s`'s parameters records it replaced (and an undo of
/// one, what it found): its name, status, model, world, limits and
/// threshold.
pub(crate) fn snapshot(s: &crate::rows::Session) -> serde_json::Value {
    serde_json::json!({
        "name": s.name,
        "status": s.status.as_str(),
        "config": s.config,
        "world": s.world,
        "safety": s.safety,
        "accept_threshold_n": s.accept_threshold_n,
    })
}
