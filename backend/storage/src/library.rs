//! Across sessions, robots and cells: the library of accepted paths and
//! the audit of what was done (every session event, by whom, when).

use serde::Serialize;
use sqlx::FromRow;

use crate::{Result, Storage};

/// A library search: every field optional, all given ones must hold.
#[derive(Debug, Clone, Default)]
pub struct Search<'a> {
    /// Part of the accepted path's name or its session's (any case).
    pub text: Option<&'a str>,
    pub session_id: Option<i64>,
    /// The robot's whole name (`cell-a/sim`).
    pub robot: Option<&'a str>,
    /// The cell: robots named `CELL/…`.
    pub cell: Option<&'a str>,
    /// The event's kind (audit only).
    pub kind: Option<&'a str>,
    /// The person it was recorded for (audit only).
    pub person: Option<&'a str>,
    /// From this time on (a stored timestamp or its prefix: `2026-12-18`).
    pub since: Option<&'a str>,
    /// Before this time.
    pub until: Option<&'a str>,
    /// Older than the entry of this id (the next page after it).
    pub before: Option<i64>,
    /// At most this many, newest first.
    pub limit: i64,
}

/// An accepted path in the library (its path itself from
/// `accepted_path`).
#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct LibraryEntry {
    pub id: i64,
    pub session_id: i64,
    pub version: i64,
    pub trial_number: Option<i64>,
    pub name: Option<String>,
    pub comment: Option<String>,
    pub created_at: String,
    pub session_name: String,
    pub robot_id: i64,
    pub robot_name: String,
}

/// An event of the audit.
#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct AuditEntry {
    pub id: i64,
    pub session_id: i64,
    pub kind: String,
    /// JSON.
    pub detail: String,
    pub at: String,
    pub by_whom: Option<String>,
    /// The person (a logged-in user), where one was named.
    pub person: Option<String>,
    pub session_name: String,
    pub robot_name: String,
}

/// `text` for a `LIKE` pattern (`ESCAPE '\\'`): its own `%`, `_` and `\\`
/// taken literally.
fn literal(text: &str) -> String {
    let mut p = String::with_capacity(text.len() + 2);
    for c in text.chars() {
        if matches!(c, '%' | '_' | '\\') {
            p.push('\\');
        }
        p.push(c);
    }
    p
}

/// Matches `text` anywhere, in any case (compared with `LOWER(…)`).
fn contains(text: &str) -> String {
    format!("%{}%", literal(&text.to_lowercase()))
}

/// The robots of `cell` (names `CELL/…`, case as given: `LIKE` is
/// case-sensitive on PostgreSQL).
fn in_cell(cell: &str) -> String {
    format!("{}/%", literal(cell))
}

impl Storage {
    /// The accepted paths that match, newest first.
    ///
    /// # Errors
    /// A database error.
    pub async fn library(&self, q: &Search<'_>) -> Result<Vec<LibraryEntry>> {
        let text = q.text.map(contains);
        let cell = q.cell.map(in_cell);
        crate::on!(self, pool => Ok(sqlx::query_as(
            "SELECT a.id, a.session_id, a.version, a.trial_number, a.name, a.comment, a.created_at,
                    s.name AS session_name, r.id AS robot_id, r.name AS robot_name
             FROM accepted_paths a JOIN sessions s ON s.id = a.session_id JOIN robots r ON r.id = s.robot_id
             WHERE ($1 IS NULL OR LOWER(COALESCE(a.name, '')) LIKE $1 ESCAPE '\\' OR LOWER(s.name) LIKE $1 ESCAPE '\\')
               AND ($2 IS NULL OR a.session_id = $2)
               AND ($3 IS NULL OR r.name = $3)
               AND ($4 IS NULL OR r.name LIKE $4 ESCAPE '\\')
               AND ($5 IS NULL OR a.created_at >= $5)
               AND ($6 IS NULL OR a.created_at < $6)
               AND ($8 IS NULL OR a.id < $8)
             ORDER BY a.id DESC LIMIT $7",
        )
        .bind(text.as_deref())
        .bind(q.session_id)
        .bind(q.robot)
        .bind(cell.as_deref())
        .bind(q.since)
        .bind(q.until)
        .bind(q.limit)
        .bind(q.before)
        .fetch_all(pool)
        .await?))
    }

    /// The events that match (of a session, a robot, a cell or the whole
    /// fleet), newest first.
    ///
    /// # Errors
    /// A database error.
    pub async fn audit(&self, q: &Search<'_>) -> Result<Vec<AuditEntry>> {
        let cell = q.cell.map(in_cell);
        crate::on!(self, pool => Ok(sqlx::query_as(
            "SELECT e.id, e.session_id, e.kind, e.detail, e.at, e.by_whom, e.person,
                    s.name AS session_name, r.name AS robot_name
             FROM session_events e JOIN sessions s ON s.id = e.session_id JOIN robots r ON r.id = s.robot_id
             WHERE ($1 IS NULL OR r.name LIKE $1 ESCAPE '\\')
               AND ($2 IS NULL OR e.session_id = $2)
               AND ($3 IS NULL OR e.kind = $3)
               AND ($4 IS NULL OR e.at >= $4)
               AND ($5 IS NULL OR e.at < $5)
               AND ($6 IS NULL OR r.name = $6)
               AND ($8 IS NULL OR e.person = $8)
               AND ($9 IS NULL OR e.id < $9)
             ORDER BY e.id DESC LIMIT $7",
        )
        .bind(cell.as_deref())
        .bind(q.session_id)
        .bind(q.kind)
        .bind(q.since)
        .bind(q.until)
        .bind(q.robot)
        .bind(q.limit)
        .bind(q.person)
        .bind(q.before)
        .fetch_all(pool)
        .await?))
    }
}
