//! A session's version, for edits that must not be made against a stale
//! view: what reads a session says its version (`version` in the body,
//! `ETag: "v{n}"`), an edit may carry it back (`If-Match: "v{n}"`) and is
//! refused with 412 `stale` when the session changed meanwhile (another tab,
//! another station, a script), so that nothing is applied silently over a
//! change its author never saw. Without `If-Match` an edit applies as
//! before (scripts that read and write at once).

use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use silc_learner::SessionStatus;

use crate::error::{ApiError, ApiResult};
use crate::state::AppState;

/// The entity tag of version `v`.
pub fn etag(v: i64) -> HeaderValue {
    HeaderValue::from_str(&format!("\"v{v}\"")).expect("an ASCII tag")
}

/// The `ETag` header of version `v`.
pub fn etag_header(v: i64) -> [(header::HeaderName, HeaderValue); 1] {
    [(header::ETAG, etag(v))]
}

/// Whether `If-Match` (as sent: `*`, or tags separated by commas) admits
/// version `v`. Strong comparison (RFC 9110 §13.1.1): a weak tag never
/// matches.
fn admits(if_match: &str, v: i64) -> bool {
    let want = format!("\"v{v}\"");
    if_match
        .split(',')
        .map(str::trim)
        .any(|tag| tag == "*" || tag == want)
}

/// Whether `if_match` is `*` or a list of entity tags (`"…"` or `W/"…"`,
/// separated by commas), as RFC 9110 §13.1.1 has it.
fn well_formed(if_match: &str) -> bool {
    if_match.trim() == "*"
        || if_match.split(',').map(str::trim).all(|tag| {
            let quoted = tag.strip_prefix("W/").unwrap_or(tag);
            quoted.len() >= 2
                && quoted.starts_with('"')
                && quoted.ends_with('"')
                && !quoted[1..quoted.len() - 1].contains('"')
        })
}

/// Refuses the edit of session `id` when `headers` carry an `If-Match`
/// that its current version does not match.
///
/// # Errors
/// 412 `stale`: the session changed since that version was read (or the
/// tag is none of its versions).
pub async fn check_if_match(state: &AppState, id: i64, headers: &HeaderMap) -> ApiResult<()> {
    if headers.get(header::IF_MATCH).is_none() {
        return Ok(());
    }
    let now = state.storage.session_version(id).await?;
    check_if_match_at(headers, now)
}

/// As [`check_if_match`], the session's version `now` known.
///
/// # Errors
/// As [`check_if_match`].
pub fn check_if_match_at(headers: &HeaderMap, now: i64) -> ApiResult<()> {
    if headers.get(header::IF_MATCH).is_none() {
        return Ok(());
    }
    // Several If-Match headers are one list (RFC 9110 §5.3); bytes that
    // are no text match no tag.
    let joined: Vec<&str> = headers
        .get_all(header::IF_MATCH)
        .iter()
        .map(|v| v.to_str().unwrap_or("(not text)"))
        .collect();
    let text = joined.join(", ");
    let text = text.as_str();
    if !well_formed(text) {
        return Err(ApiError::invalid(
            "If-Match",
            format!(
                "takes the session's ETag as it was sent, quoted (`If-Match: \"v7\"`), or `*`; got {text}"
            ),
        ));
    }
    if admits(text, now) {
        return Ok(());
    }
    let mut e = ApiError::new(
        StatusCode::PRECONDITION_FAILED,
        "stale",
        format!(
            "the session changed since it was read (it is at \"v{now}\", the edit was made against {text}): read it again, then edit"
        ),
    );
    e.field = Some("If-Match".into());
    Err(e)
}

/// Refuses what would change an archived session `s` (`doing` says what,
/// as "to run a trial"): it is kept as it was archived — its parameters,
/// obstacles, trials and accepted paths — and only its name and status
/// change, until it is made active again.
///
/// # Errors
/// 409 `archived`.
pub fn refuse_archived(s: &silc_storage::Session, doing: &str) -> ApiResult<()> {
    if s.status == SessionStatus::Active {
        return Ok(());
    }
    Err(ApiError::conflict(
        "archived",
        format!(
            "the session is archived (kept as it is): make it active again (PATCH its status to \"active\") {doing}"
        ),
    ))
}

/// What every edit between trials checks first, its session's edit lock
/// held ([`crate::edits`]): the session exists and is not archived, the
/// edit was made against its current version (`If-Match`, where sent), and
/// no trial of it runs (409 saying `what` waits for the trial's end: `undo
/// between trials`). The session as it is, and the lock, to hold until the
/// edit is stored.
///
/// # Errors
/// 404, 412 `stale`, 409.
pub async fn editable<'a>(
    state: &'a AppState,
    id: i64,
    headers: &HeaderMap,
    what: &str,
) -> ApiResult<(silc_storage::Session, crate::edits::Edit<'a>)> {
    let edit = state.edits.of(id).await;
    let s = state.storage.session(id).await?;
    refuse_archived(&s, "to change it")?;
    check_if_match(state, id, headers).await?;
    if state.session_busy(id) {
        return Err(ApiError::conflict(
            "trial_running",
            format!("a trial is running: {what}"),
        ));
    }
    Ok((s, edit))
}

#[cfg(test)]
mod tests {
    use super::admits;

    #[test]
    fn if_match_admits_the_current_version_or_any() {
        assert!(admits("\"v7\"", 7));
        assert!(admits("\"v3\", \"v7\"", 7));
        assert!(admits("*", 7));
        assert!(!admits("\"v6\"", 7));
        assert!(!admits("W/\"v7\"", 7), "weak tags never match");
        assert!(!admits("v7", 7), "a tag is quoted");
    }

    #[test]
    fn if_match_is_told_apart_when_it_is_not_a_list_of_tags() {
        use super::well_formed;
        for ok in ["\"v7\"", "*", " \"v3\", \"v7\" ", "W/\"v7\""] {
            assert!(well_formed(ok), "{ok}");
        }
        for bad in ["v7", "", "\"v7", "\"v\"7\"", "\"v3\", v7", "banana"] {
            assert!(!well_formed(bad), "{bad}");
        }
    }
}
