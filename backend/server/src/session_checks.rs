//! The checks a session's document passes before it is stored, beyond
//! its own fields' (`model`): what its robot and its limits would refuse
//! at a trial's start — a path out of the workspace box or the arm's
//! reach, a desired force at the force limit — said when it is created or
//! changed, each named where the request has it.

use serde_json::Value;
use silc_robot::SafetyConfig;

use crate::error::{ApiError, ApiResult};
use crate::state::AppState;

/// A session's path lies inside its own workspace box, where it sets one:
/// a trial would be refused at its start otherwise, so the session is.
pub(crate) fn check_path_within(
    config: &silc_learner::TeachingSession,
    safety: &SafetyConfig,
) -> ApiResult<()> {
    let Some(box_) = safety.workspace else {
        return Ok(());
    };
    let path = silc_learner::NominalPath::new(&config.path)
        .map_err(|e| ApiError::invalid(format!("scenario.{}", e.field()), e.to_string()))?;
    for (k, p) in path.points().iter().enumerate() {
        if !box_.contains(&[p.x, p.y, p.z]) {
            return Err(ApiError::invalid(
                "safety.workspace",
                format!(
                    "the path's point {k} ({:.3}, {:.3}, {:.3}) m lies outside the workspace box \
                     ({:?} to {:?} m): every trial would be refused",
                    p.x, p.y, p.z, box_.min_m, box_.max_m
                ),
            ));
        }
    }
    Ok(())
}

/// Refuses a desired force the session's force limit would stop at (or
/// clamp below): no trial could ever hold it. `field` names where the
/// force came from (`scenario`, `overrides`), `limit_field` the limit
/// where the force was not what changed.
pub(crate) fn check_force_within(
    config: &silc_learner::TeachingSession,
    safety: &SafetyConfig,
    field: Option<&str>,
) -> ApiResult<()> {
    let Ok(path) = silc_learner::NominalPath::new(&config.path) else {
        return Ok(());
    };
    let limit = safety.force_n.value;
    for (i, fd) in config.desired_force_n.iter().enumerate() {
        let most = fd.max_abs_over(path.length(), 1001);
        if most >= limit {
            return Err(ApiError::invalid(
                field.map_or_else(
                    || "safety.force_n.value".to_owned(),
                    |f| format!("{f}.desired_force_n[{i}]"),
                ),
                format!(
                    "the desired force reaches {most} N along the path, at or above the force limit of {limit} N: every trial would stop (or be held) before it"
                ),
            ));
        }
    }
    Ok(())
}

/// Refuses scenario document `doc` where robots of `kind` could never run
/// it (a simulated arm's reach): a trial's start would, so the session is
/// not stored so. The field is named under `field` (`scenario.path.points`).
pub(crate) fn runnable_on(state: &AppState, kind: &str, doc: &Value, field: &str) -> ApiResult<()> {
    state
        .kinds
        .check_scenario(kind, doc)
        .map_err(|e| crate::model::under(field)(ApiError::from(e)))
}

/// `e`, a field of the merged document at fault, named where the client
/// sent it: `overrides.…` where the overrides set its first key.
pub(crate) fn named_as_sent(mut e: ApiError, overrides: Option<&Value>) -> ApiError {
    let Some(rest) = e.field.as_deref().and_then(|f| f.strip_prefix("scenario.")) else {
        return e;
    };
    let key = rest.split(['.', '[']).next().unwrap_or(rest);
    if overrides.is_some_and(|o| o.get(key).is_some()) {
        e.field = Some(format!("overrides.{rest}"));
    }
    e
}
