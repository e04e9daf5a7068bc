//! The fleet's library of accepted paths (`GET /accepted-paths`) and its
//! audit (`GET /events`): across sessions, robots and cells, from any
//! server of the fleet.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::extract::rejection::QueryRejection;
use axum::extract::{Query, RawQuery, State};
use axum::response::{AppendHeaders, IntoResponse};
use axum::routing::get;
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use crate::error::{ApiError, ApiResult, ErrorBody};
use crate::state::{AppRef, AppState};

/// The most entries one answer holds.
pub const MAX_LIMIT: i64 = 1000;

/// A search of the library: every field optional, all given ones must
/// hold; newest first.
#[derive(Debug, Default, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct LibraryQuery {
    /// Part of the accepted path's or its session's name, any case.
    #[param(max_length = 200)]
    pub q: Option<String>,
    pub session_id: Option<i64>,
    /// The robot's name (`cell-a/sim`).
    #[param(max_length = 200)]
    pub robot: Option<String>,
    /// The cell: robots named `CELL/…` (`silc serve --cell`).
    #[param(min_length = 1, max_length = 64, pattern = "^[A-Za-z0-9._-]+$")]
    pub cell: Option<String>,
    /// From this time on (UTC): `2026-12-18` or `2026-12-18T09:30:00Z`.
    #[param(
        pattern = "^[0-9]{4}-((0[13578]|1[02])-(0[1-9]|[12][0-9]|3[01])|(0[469]|11)-(0[1-9]|[12][0-9]|30)|02-(0[1-9]|[12][0-9]))(T([01][0-9]|2[0-3]):[0-5][0-9](:[0-5][0-9](\\.[0-9]{1,3})?)?Z?)?$"
    )]
    pub since: Option<String>,
    /// Before this time (UTC), as `since`.
    #[param(
        pattern = "^[0-9]{4}-((0[13578]|1[02])-(0[1-9]|[12][0-9]|3[01])|(0[469]|11)-(0[1-9]|[12][0-9]|30)|02-(0[1-9]|[12][0-9]))(T([01][0-9]|2[0-3]):[0-5][0-9](:[0-5][0-9](\\.[0-9]{1,3})?)?Z?)?$"
    )]
    pub until: Option<String>,
    /// At most this many (1–1000, default 100).
    #[param(minimum = 1, maximum = 1000)]
    pub limit: Option<i64>,
    /// Only those older than the one of this id: the next page after it
    /// (a full page's `Link: <…>; rel="next"` has it).
    #[param(minimum = 1)]
    pub before: Option<i64>,
}

/// A search of the audit: every field optional, all given ones must hold;
/// newest first.
#[derive(Debug, Default, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct AuditQuery {
    pub session_id: Option<i64>,
    /// The robot's name (`cell-a/sim`).
    #[param(max_length = 200)]
    pub robot: Option<String>,
    /// The cell: robots named `CELL/…` (`silc serve --cell`).
    #[param(min_length = 1, max_length = 64, pattern = "^[A-Za-z0-9._-]+$")]
    pub cell: Option<String>,
    /// The event's kind: `accept`, `reset`, `trial_discarded`,
    /// `parameters`, `obstacle`, `undo`, `created`, `demonstration`,
    /// `trial_started`, `trial_ended`, `stop_requested` (a stop asked at
    /// another station than the one driving the robot), `tuning` (a
    /// tuning's end: ready, refused, unchanged, failed). Another is 422.
    #[param(
        pattern = "^(created|parameters|obstacle|undo|reset|demonstration|trial_started|trial_ended|trial_discarded|stop_requested|accept|tuning)$"
    )]
    pub kind: Option<String>,
    /// The person who did it (a user's name).
    #[param(max_length = 64)]
    pub person: Option<String>,
    /// From this time on (UTC): `2026-12-18` or `2026-12-18T09:30:00Z`.
    #[param(
        pattern = "^[0-9]{4}-((0[13578]|1[02])-(0[1-9]|[12][0-9]|3[01])|(0[469]|11)-(0[1-9]|[12][0-9]|30)|02-(0[1-9]|[12][0-9]))(T([01][0-9]|2[0-3]):[0-5][0-9](:[0-5][0-9](\\.[0-9]{1,3})?)?Z?)?$"
    )]
    pub since: Option<String>,
    /// Before this time (UTC), as `since`.
    #[param(
        pattern = "^[0-9]{4}-((0[13578]|1[02])-(0[1-9]|[12][0-9]|3[01])|(0[469]|11)-(0[1-9]|[12][0-9]|30)|02-(0[1-9]|[12][0-9]))(T([01][0-9]|2[0-3]):[0-5][0-9](:[0-5][0-9](\\.[0-9]{1,3})?)?Z?)?$"
    )]
    pub until: Option<String>,
    /// At most this many (1–1000, default 100).
    #[param(minimum = 1, maximum = 1000)]
    pub limit: Option<i64>,
    /// Only those older than the one of this id: the next page after it
    /// (a full page's `Link: <…>; rel="next"` has it).
    #[param(minimum = 1)]
    pub before: Option<i64>,
}

/// An accepted path of the library (its path: `GET /accepted-paths/{pid}`,
/// its exports: `GET /accepted-paths/{pid}/export`).
#[derive(Debug, Serialize, ToSchema)]
pub struct LibraryOut {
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

/// What was done: a session event, by the server that recorded it.
#[derive(Debug, Serialize, ToSchema)]
pub struct AuditOut {
    pub id: i64,
    pub session_id: i64,
    pub kind: String,
    /// What changed (a JSON object).
    #[schema(value_type = Object)]
    pub detail: serde_json::Value,
    pub at: String,
    /// The server that did it: its cell, host and process.
    pub by: Option<String>,
    /// The person it did it for (a logged-in user); null where nobody was
    /// named (an open station, the server's token, the server itself).
    pub person: Option<String>,
    pub session_name: String,
    pub robot_name: String,
}

/// A page's answer: the link to the next, where there is one, and the
/// entries.
type Page<O> = (
    AppendHeaders<Option<(axum::http::HeaderName, String)>>,
    Json<Vec<O>>,
);

/// One page of a search, newest first, as JSON: each entry `found` as
/// `out` makes it; a full page links to the next (`Link: <…>;
/// rel="next"`: the same search, `path?query`, its entries older than the
/// page's last, `before` its `id`).
fn page<T, O: Serialize>(
    path: &str,
    query: Option<&str>,
    limit: Option<i64>,
    found: Vec<T>,
    id: impl Fn(&T) -> i64,
    out: impl FnMut(T) -> O,
) -> Page<O> {
    let full = i64::try_from(found.len()).is_ok_and(|n| n >= limit.unwrap_or(DEFAULT_LIMIT));
    let next = found.last().filter(|_| full).map(|last| {
        let mut next = form_urlencoded::Serializer::new(String::new());
        for (k, v) in form_urlencoded::parse(query.unwrap_or_default().as_bytes()) {
            if k != "before" {
                next.append_pair(&k, &v);
            }
        }
        next.append_pair("before", &id(last).to_string());
        (
            axum::http::header::LINK,
            format!("<{path}?{}>; rel=\"next\"", next.finish()),
        )
    });
    (
        AppendHeaders(next),
        Json(found.into_iter().map(out).collect::<Vec<_>>()),
    )
}

/// The entries one answer holds unless `limit` says.
const DEFAULT_LIMIT: i64 = 100;

/// The checks both searches share: lengths (as documented), the cell's
/// characters, the times, the limit. Search text is only ever a bound
/// parameter: any character is fine.
fn check(
    texts: &[(&str, &Option<String>, usize)],
    cell: Option<&str>,
    times: [(&str, &Option<String>); 2],
    (limit, before): (Option<i64>, Option<i64>),
) -> ApiResult<[Option<String>; 2]> {
    for (field, value, max) in texts {
        if let Some(v) = value
            && v.chars().count() > *max
        {
            return Err(ApiError::invalid(
                *field,
                format!("at most {max} characters"),
            ));
        }
    }
    if let Some(c) = cell
        && (c.is_empty()
            || c.len() > 64
            || !c
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c)))
    {
        return Err(ApiError::invalid(
            "cell",
            "1 to 64 letters, digits, '.', '_' or '-'",
        ));
    }
    let mut instants = [None, None];
    for ((field, value), out) in times.into_iter().zip(&mut instants) {
        if let Some(v) = value {
            *out = Some(instant(v).ok_or_else(|| {
                ApiError::invalid(
                    field,
                    format!(
                        "{v:?}: a UTC date or time there is, 2026-12-18 or 2026-12-18T09:30:00Z"
                    ),
                )
            })?);
        }
    }
    if let Some(l) = limit
        && !(1..=MAX_LIMIT).contains(&l)
    {
        return Err(ApiError::invalid(
            "limit",
            format!("from 1 to {MAX_LIMIT}, got {l}"),
        ));
    }
    if let Some(b) = before
        && b < 1
    {
        return Err(ApiError::invalid(
            "before",
            format!("an id, from 1, got {b}"),
        ));
    }
    Ok(instants)
}

/// `YYYY-MM-DD`, optionally `THH:MM`, `:SS`, `.m` to `.mmm`, `Z` (UTC
/// either way), a date and time there is, as the instant it names in the
/// stored form `YYYY-MM-DDTHH:MM:SS.mmmZ` — which sorts as text in time
/// order, as a shorter form does not (`…:49Z` sorted after `…:49.067Z`).
fn instant(v: &str) -> Option<String> {
    let b = v.as_bytes();
    let number = |r: std::ops::Range<usize>| -> Option<u32> {
        let digits = b.get(r)?;
        digits
            .iter()
            .all(u8::is_ascii_digit)
            .then(|| digits.iter().fold(0, |n, d| n * 10 + u32::from(d - b'0')))
    };
    let (year, month, day) = (number(0..4)?, number(5..7)?, number(8..10)?);
    if b.get(4) != Some(&b'-') || b.get(7) != Some(&b'-') {
        return None;
    }
    // February 29 in any year, as the document's pattern says it (a
    // pattern cannot tell leap years): one that is not there sorts between
    // the 28th and March 1st, where it would be.
    let days = match month {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 => 29,
        _ => return None,
    };
    if !(1..=days).contains(&day) {
        return None;
    }
    let rest = v[10..].strip_suffix('Z').unwrap_or(&v[10..]);
    let r = rest.as_bytes();
    let (mut hour, mut minute, mut second, mut millis) = (0, 0, 0, 0);
    if !r.is_empty() {
        let field = |at: usize| -> Option<u32> {
            let d = r.get(at..at + 2)?;
            d.iter()
                .all(u8::is_ascii_digit)
                .then(|| u32::from(d[0] - b'0') * 10 + u32::from(d[1] - b'0'))
        };
        if r[0] != b'T' || r.get(3) != Some(&b':') {
            return None;
        }
        (hour, minute) = (field(1)?, field(4)?);
        match r.len() {
            6 => {}
            9.. if r[6] == b':' => {
                second = field(7)?;
                match &r[9..] {
                    [] => {}
                    [b'.', frac @ ..] if (1..=3).contains(&frac.len()) => {
                        if !frac.iter().all(u8::is_ascii_digit) {
                            return None;
                        }
                        // `.5` is 500 ms.
                        millis = frac
                            .iter()
                            .chain([b'0', b'0'].iter())
                            .take(3)
                            .fold(0, |n, d| n * 10 + u32::from(d - b'0'));
                    }
                    _ => return None,
                }
            }
            _ => return None,
        }
        if hour > 23 || minute > 59 || second > 59 {
            return None;
        }
    } else if v.len() != 10 {
        return None;
    }
    Some(format!(
        "{year:04}-{month:02}-{day:02}T{hour:02}:{minute:02}:{second:02}.{millis:03}Z"
    ))
}

/// The library: accepted paths of every session, robot and cell.
#[utoipa::path(get, path = "/api/v1/accepted-paths", params(LibraryQuery),
    responses((status = 200, body = Vec<LibraryOut>, headers(("Link" = String, description = "on a full page: the next one, `<…&before=ID>; rel=\"next\"`"))), (status = 422, body = ErrorBody)))]
pub async fn library(
    State(state): AppRef,
    q: Result<Query<LibraryQuery>, QueryRejection>,
    RawQuery(raw): RawQuery,
) -> ApiResult<impl IntoResponse> {
    let Query(q) = q.map_err(|e| ApiError::from_query(&e))?;
    let [since, until] = check(
        &[("q", &q.q, 200), ("robot", &q.robot, 200)],
        q.cell.as_deref(),
        [("since", &q.since), ("until", &q.until)],
        (q.limit, q.before),
    )?;
    let found = state
        .storage
        .library(&silc_storage::Search {
            text: q.q.as_deref(),
            session_id: q.session_id,
            robot: q.robot.as_deref(),
            cell: q.cell.as_deref(),
            kind: None,
            person: None,
            since: since.as_deref(),
            until: until.as_deref(),
            limit: q.limit.unwrap_or(DEFAULT_LIMIT),
            before: q.before,
        })
        .await?;
    Ok(page(
        "/api/v1/accepted-paths",
        raw.as_deref(),
        q.limit,
        found,
        |e| e.id,
        |e| LibraryOut {
            id: e.id,
            session_id: e.session_id,
            version: e.version,
            trial_number: e.trial_number,
            name: e.name,
            comment: e.comment,
            created_at: e.created_at,
            session_name: e.session_name,
            robot_id: e.robot_id,
            robot_name: e.robot_name,
        },
    ))
}

/// The audit: who accepted, reset, discarded, changed what, and when — for
/// a session, a robot, a cell or the whole fleet.
#[utoipa::path(get, path = "/api/v1/events", params(AuditQuery),
    responses((status = 200, body = Vec<AuditOut>, headers(("Link" = String, description = "on a full page: the next one, `<…&before=ID>; rel=\"next\"`"))), (status = 422, body = ErrorBody)))]
pub async fn audit(
    State(state): AppRef,
    q: Result<Query<AuditQuery>, QueryRejection>,
    RawQuery(raw): RawQuery,
) -> ApiResult<impl IntoResponse> {
    let Query(q) = q.map_err(|e| ApiError::from_query(&e))?;
    let [since, until] = check(
        &[
            ("robot", &q.robot, 200),
            ("kind", &q.kind, 64),
            ("person", &q.person, 64),
        ],
        q.cell.as_deref(),
        [("since", &q.since), ("until", &q.until)],
        (q.limit, q.before),
    )?;
    if let Some(kind) = q.kind.as_deref()
        && !silc_storage::EVENT_KINDS.contains(&kind)
    {
        return Err(ApiError::invalid(
            "kind",
            format!(
                "{kind:?} is no kind of event: one of {}",
                silc_storage::EVENT_KINDS.join(", ")
            ),
        ));
    }
    let found = state
        .storage
        .audit(&silc_storage::Search {
            text: None,
            session_id: q.session_id,
            robot: q.robot.as_deref(),
            cell: q.cell.as_deref(),
            kind: q.kind.as_deref(),
            person: q.person.as_deref(),
            since: since.as_deref(),
            until: until.as_deref(),
            limit: q.limit.unwrap_or(DEFAULT_LIMIT),
            before: q.before,
        })
        .await?;
    Ok(page(
        "/api/v1/events",
        raw.as_deref(),
        q.limit,
        found,
        |e| e.id,
        |e| AuditOut {
            id: e.id,
            session_id: e.session_id,
            detail: serde_json::from_str(&e.detail).unwrap_or(serde_json::Value::Null),
            kind: e.kind,
            at: e.at,
            by: e.by_whom,
            person: e.person,
            session_name: e.session_name,
            robot_name: e.robot_name,
        },
    ))
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new()
        .route("/accepted-paths", get(library))
        .route("/events", get(audit))
}

#[cfg(test)]
mod tests {
    /// A time asked for is the instant it names, in the stored form (which
    /// sorts in time order as text); a date or time there is not is none.
    #[test]
    fn times_are_utc_instants_in_the_stored_form() {
        for (given, stored) in [
            ("2026-12-18", "2026-12-18T00:00:00.000Z"),
            ("2026-12-18T09:30", "2026-12-18T09:30:00.000Z"),
            ("2026-12-18T09:30Z", "2026-12-18T09:30:00.000Z"),
            ("2026-12-18T09:30:49Z", "2026-12-18T09:30:49.000Z"),
            ("2026-12-18T09:30:49.5Z", "2026-12-18T09:30:49.500Z"),
            ("2026-12-18T09:30:00.123Z", "2026-12-18T09:30:00.123Z"),
            ("2024-02-29", "2024-02-29T00:00:00.000Z"),
            ("2000-02-29T23:59:59.999", "2000-02-29T23:59:59.999Z"),
            ("2026-02-29", "2026-02-29T00:00:00.000Z"),
        ] {
            assert_eq!(super::instant(given).as_deref(), Some(stored), "{given}");
        }
        // `…:49Z` is before `…:49.067Z`, as their stored forms sort.
        assert!(
            super::instant("2026-12-25T15:10:49Z").unwrap().as_str() < "2026-12-25T15:10:49.067Z"
        );
        for bad in [
            "",
            "2026-1-18",
            "2026-12-18 09:30",
            "2026-12-18T9:30",
            "yesterday",
            "2026-12-18T09:30:00.Z",
            "2026-12-18T09:30:00.1234Z",
            "2026-13-01",
            "2026-00-10",
            "2026-02-30",
            "2026-12-32",
            "2026-12-00",
            "2026-12-18T25:00:00Z",
            "2026-12-18T09:60",
            "2026-12-18T09:30:60Z",
            "2026-12-18T09:30:00ZZ",
            "2026-12-18Z",
            "2026-12-18T",
        ] {
            assert_eq!(super::instant(bad), None, "{bad}");
        }
    }

    /// The document's pattern of `kind` is the kinds there are.
    #[test]
    fn the_audits_kinds_in_the_document_are_the_stores() {
        let doc = crate::openapi::document();
        let params = doc["paths"]["/api/v1/events"]["get"]["parameters"]
            .as_array()
            .unwrap();
        let kind = params.iter().find(|p| p["name"] == "kind").unwrap();
        let pattern = kind["schema"]["pattern"].as_str().unwrap();
        let listed: Vec<&str> = pattern
            .trim_start_matches("^(")
            .trim_end_matches(")$")
            .split('|')
            .collect();
        assert_eq!(listed, silc_storage::EVENT_KINDS, "{pattern}");
    }
}
