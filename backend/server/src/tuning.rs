//! The tuner in a session: after a completed trial of a session whose
//! `tuning` is not `off`, the robot is identified from that trial's
//! samples ([`silc_lab::observe`]) and the learner's parameters are tuned
//! on the lab's model of it ([`silc_lab::tune`]), on low-priority threads.
//! `advise` keeps the recommendation for a person to apply
//! (`POST …/tuning/apply`, a change in the session's history, undoable);
//! `auto` applies it before the next trial may start, as the tuner's
//! change, and tunes again every [`RECHECK_EVERY`] trials. A recommendation
//! changes the learning rate, the impedance's damping and the robustness
//! tools only, never a safety limit.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use serde::Serialize;
use serde_json::Value;
use silc_learner::{TrialState, Tuning};
use utoipa::ToSchema;

use crate::error::{ApiError, ApiResult, ErrorBody};
use crate::json::{NoFields, optional_body};
use crate::sessions::{SessionOut, SessionPatch, change_session};
use crate::state::{AppRef, AppState};
use crate::tuning_report::{Identified, Judged, TuningReport, Unchanged, unapplied};

/// `auto`: the tuner identifies the robot again after this many trials
/// since its last tuning (the robot's response may drift, the pace change).
pub const RECHECK_EVERY: i64 = silc_lab::tune::RECHECK_EVERY as i64;

/// Who applies a tuning in `auto`.
const TUNER: &str = "the tuner";

/// How a tuning refused for want of a model of the robot's environment
/// begins its reason (a robot with no world on the server, before two of
/// its trials).
const NO_WORLD: &str =
    "the robot is not simulated: the tuner models its environment from the session's trials";

/// A session's latest tuning.
#[derive(Debug, Serialize, ToSchema)]
pub struct TuningOut {
    pub id: i64,
    /// The trial (its number) the robot was identified from.
    pub trial: i64,
    /// `running`, `ready`, `unchanged` (`auto`'s re-check: the robot
    /// responds as before, within 5 ms and 20 % of its lag, and the trials
    /// until the next re-check go at paces the last tuning judged; nothing
    /// tuned),
    /// `refused` (the trial could not tell: `reason` says what is missing),
    /// `failed` or `interrupted`.
    pub status: String,
    pub reason: Option<String>,
    pub created_at: String,
    pub finished_at: Option<String>,
    /// When it was applied (`null`: not applied, or applied and undone).
    pub applied_at: Option<String>,
    /// Who applied it: a person (their name; `the operator` on a station
    /// without accounts), or `the tuner` (`auto`).
    pub applied_by: Option<String>,
    /// Once settled (`ready` or `unchanged`): what the tuner identified and
    /// recommends. Served as it was stored: a report of an earlier version
    /// lacks the fields added since (marked optional).
    #[schema(value_type = Option<TuningReport>)]
    pub report: Option<Value>,
}

impl From<silc_storage::TuningRow> for TuningOut {
    fn from(t: silc_storage::TuningRow) -> Self {
        Self {
            id: t.id,
            trial: t.trial,
            status: t.status,
            reason: t.reason,
            created_at: t.created_at,
            finished_at: t.finished_at,
            applied_at: t.applied_at,
            applied_by: t.applied_by,
            report: t.report.and_then(|r| serde_json::from_str(&r).ok()),
        }
    }
}

/// A tuning begun (stored as running) for a trial whose end is being
/// stored: from then on, in `auto`, the next trial waits for it.
pub(crate) struct Begun {
    id: i64,
    mode: Tuning,
    /// What the tuner found last, and from which trial: the impedance the
    /// robot realised, and for `auto`'s re-check whether to tune again
    /// ([`silc_lab::tune::why_tune`]).
    before: Option<(i64, silc_lab::tune::Last)>,
    /// A re-check (it may find nothing to tune); not a person's tune-now.
    recheck: bool,
    /// The trial the robot is identified from where it is not the one just
    /// ended: an identification trial tried again ([`again_from`]).
    from: Option<silc_storage::Trial>,
}

/// What a settled tuning found (a report stored before reports said what
/// they judged is taken as judged from trial 1).
fn last_of(t: &silc_storage::TuningRow) -> Option<(i64, silc_lab::tune::Last)> {
    let report: Value = serde_json::from_str(t.report.as_deref()?).ok()?;
    let response = serde_json::from_value(report["identified"]["response"].clone()).ok()?;
    let judged_from = report["judged"]["from_trial"]
        .as_u64()
        .and_then(|j| usize::try_from(j).ok())
        .unwrap_or(1);
    // The impedance the robot was found to realise, where the tuner
    // modelled it (off the session's).
    let found = &report["identified"]["impedance"];
    let impedance = (found["material"] == true)
        .then(|| serde_json::from_value(found["impedance"].clone()).ok())
        .flatten();
    Some((
        t.trial,
        silc_lab::tune::Last {
            response,
            judged_from,
            impedance,
        },
    ))
}

/// Before a completed trial's end is stored (on its writer's thread):
/// begins a tuning where the session's `mode` (its parameters as the trial
/// ran: they do not change during one) asks for one and it is due.
pub(crate) fn begin(state: &AppState, trial: &silc_storage::Trial, mode: Tuning) -> Option<Begun> {
    if mode == Tuning::Off || !trial.kind.commanded() {
        return None;
    }
    state.runtime.block_on(async {
        let latest = state.storage.latest_tuning(trial.session_id).await.ok()?;
        let identification = trial.kind == silc_learner::TrialKind::Identification;
        if !due(mode, latest.as_ref(), trial.number, identification) {
            return None;
        }
        let before = latest.as_ref().filter(|t| settled(t)).and_then(last_of);
        let from = again_from(state, trial, latest.as_ref()).await;
        // A recommendation nobody applied is tuned again in full (and so
        // applied), not re-checked as the robot's response alone.
        let pending = latest.as_ref().is_some_and(unapplied);
        let number = from.as_ref().map_or(trial.number, |f| f.number);
        match state
            .storage
            .begin_tuning(trial.session_id, number, &state.holder)
            .await
        {
            // An identification is run to be tuned from: tuned in full,
            // as a person's tune-now, where a later trial is re-checked.
            Ok(id) => Some(Begun {
                id,
                mode,
                before,
                recheck: !identification && from.is_none() && !pending,
                from,
            }),
            Err(e) => {
                tracing::debug!(
                    "session {}: no tuning from trial {}: {e}",
                    trial.session_id,
                    trial.number
                );
                None
            }
        }
    })
}

/// The identification trial to tune from again after `trial`, where the
/// latest tuning (`latest`) was of it and refused (a robot with no world
/// on the server: its environment is modelled from two trials, which
/// `trial` now makes): tried once more, and only where the parameters it
/// ran with are still the session's and it is of the same epoch.
async fn again_from(
    state: &AppState,
    trial: &silc_storage::Trial,
    latest: Option<&silc_storage::TuningRow>,
) -> Option<silc_storage::Trial> {
    let latest = latest.filter(|t| {
        t.status == "refused"
            && t.trial < trial.number
            && t.reason.as_deref().is_some_and(|r| r.starts_with(NO_WORLD))
    })?;
    let before = state
        .storage
        .trial(trial.session_id, latest.trial)
        .await
        .ok()
        .filter(|t| {
            t.kind == silc_learner::TrialKind::Identification
                && t.status == TrialState::Completed
                && t.epoch == trial.epoch
        })?;
    let changed = state
        .storage
        .parameters_changed_since(trial.session_id, &before.started_at)
        .await
        .unwrap_or(true);
    (!changed).then_some(before)
}

/// Whether a trial numbered `number` is to be tuned from, given the
/// session's mode and its latest tuning: the first completed trial; the
/// next one while the data could not tell; in `auto`, every
/// [`RECHECK_EVERY`] trials after; an `identification` trial always (it
/// is run for it).
fn due(
    mode: Tuning,
    latest: Option<&silc_storage::TuningRow>,
    number: i64,
    identification: bool,
) -> bool {
    match (mode, latest) {
        (Tuning::Off, _) => false,
        (_, None) => true,
        (_, Some(t)) if t.status == "running" => false,
        _ if identification => true,
        (_, Some(t)) if !settled(t) => true,
        (Tuning::Auto, Some(t)) => number >= t.trial + RECHECK_EVERY || unapplied(t),
        (Tuning::Advise, Some(_)) => false,
    }
}

/// A tuning that identified the robot: `ready`, or `unchanged` (a
/// re-check that found the robot responding as before).
fn settled(t: &silc_storage::TuningRow) -> bool {
    matches!(t.status.as_str(), "ready" | "unchanged")
}

/// Runs `begun` on a thread of its own, from `trial` as stored: a trial
/// that did not end completed after all ends the tuning as failed.
pub(crate) fn spawn(state: &Arc<AppState>, begun: Begun, trial: silc_storage::Trial) {
    if trial.status != TrialState::Completed {
        let why = format!("trial {} ended {}", trial.number, trial.status.as_str());
        return abandon(state, begun, &why);
    }
    let state = Arc::clone(state);
    let started = std::thread::Builder::new()
        .name(format!("tuner-{}", trial.session_id))
        .spawn(move || {
            let from = begun.from.clone().unwrap_or(trial);
            let outcome = tune_from(&state, &from, begun.before, begun.recheck);
            finish(&state, &begun, &from, outcome);
        });
    if let Err(e) = started {
        tracing::error!("the tuner could not start: {e}");
    }
}

/// Ends `begun` as failed, for `why`, without tuning.
pub(crate) fn abandon(state: &AppState, begun: Begun, why: &str) {
    let ended = state.runtime.block_on(state.storage.finish_tuning(
        begun.id,
        "failed",
        None,
        Some(why),
        None,
    ));
    if let Err(e) = ended {
        tracing::warn!("tuning {}: {e}", begun.id);
    }
}

/// Stores a tuning's end; in `auto`, its recommendation applied first, so
/// that the next trial starts with it.
fn finish(
    state: &AppState,
    begun: &Begun,
    trial: &silc_storage::Trial,
    outcome: Result<TuningReport, Outcome>,
) {
    let (id, session_id) = (begun.id, trial.session_id);
    let (status, report, reason) = match outcome {
        Ok(report) if report.unchanged.is_some() => ("unchanged", Some(report), None),
        Ok(report) => ("ready", Some(report), None),
        Err(Outcome::Refused(why)) => ("refused", None, Some(why)),
        Err(Outcome::Failed(why)) => ("failed", None, Some(why)),
    };
    let applied = match (&report, begun.mode) {
        (Some(r), Tuning::Auto) if !r.changes.is_empty() && r.overrides.is_some() => {
            let origin = serde_json::json!({"tuner": {"tuning": id, "trial": trial.number}});
            let patch = SessionPatch {
                overrides: r.overrides.clone(),
                ..SessionPatch::default()
            };
            match state.runtime.block_on(async {
                let edit = state.edits.of(session_id).await;
                change_session(state, session_id, None, &patch, Some(origin), &edit).await
            }) {
                Ok(_) => true,
                Err(e) => {
                    tracing::warn!(
                        "session {session_id}: the tuning was not applied: {}",
                        e.message
                    );
                    false
                }
            }
        }
        _ => false,
    };
    let text = report
        .as_ref()
        .map(|r| serde_json::to_string(r).expect("a report is plain data"));
    let stored = crate::persist::until_stored(state, &format_args!("tuning {id}"), || {
        state.storage.finish_tuning(
            id,
            status,
            text.as_deref(),
            reason.as_deref(),
            applied.then_some(TUNER),
        )
    });
    if let Err(e) = stored {
        tracing::error!("session {session_id}: tuning {id} not stored: {e}");
    }
}

/// Why a tuning has no recommendation.
enum Outcome {
    /// The data could not tell (said to the person).
    Refused(String),
    /// Something else went wrong.
    Failed(String),
}

/// Identifies the robot from `trial` and tunes the session for it, over
/// the trials after it at their planned paces.
fn tune_from(
    state: &AppState,
    trial: &silc_storage::Trial,
    before: Option<(i64, silc_lab::tune::Last)>,
    recheck: bool,
) -> Result<TuningReport, Outcome> {
    let failed = |e: &dyn std::fmt::Display| Outcome::Failed(e.to_string());
    let (session, obstacles, samples, trials) = state
        .runtime
        .block_on(async {
            let session = state.storage.session(trial.session_id).await?;
            let obstacles = crate::obstacles::load_obstacles(state, trial.session_id).await?;
            let samples = state.storage.samples(trial.id).await?;
            let trials = state.storage.trials(trial.session_id).await?;
            Ok::<_, ApiError>((session, obstacles, samples, trials))
        })
        .map_err(|e| Outcome::Failed(e.message))?;
    let mut config = match crate::model::scenario_of(&session, &obstacles)
        .map_err(|e| Outcome::Failed(e.message))?
    {
        Some(config) => config,
        None => estimated_world(state, &session)?,
    };
    // Tuned under the limits the robot runs with: a candidate that would
    // trip one is not safe.
    config.safety = Some(session.safety);
    let last = before.as_ref().and_then(|(_, was)| was.impedance);
    // The pace index of the trial identified from, and of the next
    // learning trial: an identification runs at that one's pace, under
    // its own impedance.
    let at = silc_storage::pace_index(&trials, trial.epoch, Some(trial.number));
    let (n, next, ran) = match trial.kind {
        silc_learner::TrialKind::Identification => (
            at - 1,
            at,
            silc_lab::motion::as_identified(&session.config, at),
        ),
        _ => (at, at + 1, session.config.clone()),
    };
    let observed = silc_lab::observe::identify_trial_near(&ran, &samples, last)
        .map_err(|e| Outcome::Refused(format!("trial {}: {e}", trial.number)))?;
    let identified = Identified::of(&observed);
    if recheck
        && let Some((since, was)) = before
        && silc_lab::tune::why_tune(&config, Some(&was), &observed.response, n).is_none()
    {
        // Re-checked: the robot responds as it did, and the trials until
        // the next re-check go at paces judged then; nothing to tune.
        return Ok(TuningReport {
            trial: trial.number,
            identified,
            trace: observed.trace,
            current: None,
            recommended: None,
            candidates: None,
            judged: Some(Judged::from(was.judged_from)),
            changes: Vec::new(),
            overrides: None,
            unchanged: Some(Unchanged {
                since_trial: since,
                response: was.response,
            }),
        });
    }
    let pool = crate::sweeps::low_priority_pool("tuner").map_err(|e| failed(&e))?;
    let tuned = pool
        .install(|| silc_lab::tune::tune(&config, &observed.model, next, silc_lab::tune::TRIALS))
        .map_err(|e| failed(&e))?;
    let current = silc_lab::tune::current(&config);
    let changes = tuned
        .recommended
        .as_ref()
        .map(|r| changes(&current.overrides(), &r.candidate.overrides()))
        .unwrap_or_default();
    Ok(TuningReport {
        trial: trial.number,
        identified,
        trace: observed.trace,
        current: Some(tuned.current),
        overrides: tuned.recommended.as_ref().map(|r| r.candidate.overrides()),
        recommended: tuned.recommended,
        candidates: Some(tuned.candidates),
        judged: Some(Judged::from(next)),
        changes,
        unchanged: None,
    })
}

/// The world of a session on a robot that is not simulated, as its trials
/// showed it (the lab's estimate): from two completed trials on.
fn estimated_world(
    state: &AppState,
    session: &silc_storage::Session,
) -> Result<silc_sim::ScenarioConfig, Outcome> {
    let (estimate, environment, speed) = state
        .runtime
        .block_on(async {
            let (estimate, environment) =
                crate::sweeps::estimate_of(state, session.id, &session.config).await?;
            let (speed, _) = crate::sweeps::pace_of(state, session).await?;
            Ok::<_, ApiError>((estimate, environment, speed))
        })
        .map_err(|e| Outcome::Failed(e.message))?;
    let Some(estimate) = estimate else {
        return Err(Outcome::Refused(format!(
            "{NO_WORLD} ({}); it tries again after the next trial",
            environment.missing.as_deref().unwrap_or("none yet")
        )));
    };
    silc_lab::observe::world_of(&session.config, &estimate, speed)
        .map_err(|e| Outcome::Failed(e.to_string()))
}

/// Each field the recommendation changes, `{field, from, to}`.
fn changes(current: &Value, recommended: &Value) -> Vec<crate::json::FieldChange> {
    let mut out = Vec::new();
    crate::json::diff("", current, recommended, &mut out);
    out
}

/// The session's latest tuning.
#[utoipa::path(get, path = "/api/v1/sessions/{id}/tuning", params(("id" = i64, Path)),
    responses((status = 200, body = TuningOut), (status = 404, description = "no such session, or no tuning yet", body = ErrorBody)))]
pub async fn get_tuning(State(state): AppRef, Path(id): Path<i64>) -> ApiResult<Json<TuningOut>> {
    state.storage.session(id).await?;
    let latest = state.storage.latest_tuning(id).await?;
    latest.map(|t| Json(t.into())).ok_or_else(|| {
        ApiError::not_found(format!(
            "session {id} has no tuning yet: the tuner runs after a completed trial (its `tuning` not off), or POST here"
        ))
    })
}

/// Tunes the session from its latest completed trial now (whatever its
/// `tuning`), on the server's spare cores; the result in `GET …/tuning`.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/tuning", params(("id" = i64, Path)),
    request_body(content = Option<Object>, description = "nothing, `null` or `{}`"),
    responses((status = 202, description = "the tuner started; poll GET …/tuning (its `Location`)", body = TuningOut), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody), (status = 409, description = "a tuning runs (`tuning_running`), no completed trial run with the parameters as they are (`no_trial`), or the session is archived", body = ErrorBody)))]
pub async fn start_tuning(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<impl axum::response::IntoResponse> {
    let NoFields = optional_body(&headers, body)?;
    let session = state.storage.session(id).await?;
    crate::version::refuse_archived(&session, "to tune it")?;
    let trials = state.storage.trials(id).await?;
    let told = |t: &silc_storage::Trial| {
        t.status == TrialState::Completed && t.samples > 0 && t.kind.commanded()
    };
    let earlier = trials.iter().any(|t| told(t) && t.epoch != session.epoch);
    let Some(trial) = trials
        .into_iter()
        .filter(|t| told(t) && t.epoch == session.epoch)
        .max_by_key(|t| t.number)
    else {
        let since = if earlier {
            " since the initial path last changed (a reset, or a demonstration made the initial path)"
        } else {
            ""
        };
        return Err(ApiError::conflict(
            "no_trial",
            format!(
                "the tuner identifies the robot from a completed learning or identification trial (a demonstration moves it by hand), and there is none{since}: run one first"
            ),
        ));
    };
    // The robot is identified with the parameters its trial ran with,
    // which are the session's only where none changed since it started.
    if state
        .storage
        .parameters_changed_since(id, &trial.started_at)
        .await?
    {
        return Err(ApiError::conflict(
            "no_trial",
            format!(
                "the parameters changed after trial {} started: the tuner identifies the robot from a trial run with the session's parameters as they are; run one first",
                trial.number
            ),
        ));
    }
    let mode = match session.config.tuning {
        Tuning::Auto => Tuning::Auto,
        _ => Tuning::Advise,
    };
    let before = state
        .storage
        .latest_tuning(session.id)
        .await?
        .filter(settled)
        .and_then(|t| last_of(&t));
    let id = state
        .storage
        .begin_tuning(session.id, trial.number, &state.holder)
        .await?;
    spawn(
        &state,
        Begun {
            id,
            mode,
            before,
            recheck: false,
            from: None,
        },
        trial,
    );
    let t = state.storage.latest_tuning(session.id).await?;
    let out = t
        .map(TuningOut::from)
        .ok_or_else(|| ApiError::internal("the tuning just begun is gone"))?;
    // Where its progress and its report are read.
    let at = crate::json::location(format!("/api/v1/sessions/{}/tuning", session.id));
    Ok((StatusCode::ACCEPTED, at, Json(out)))
}

/// Applies the latest tuning's recommendation: its `overrides` merged into
/// the session, a change in its history (undo takes it back).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/tuning/apply", params(("id" = i64, Path)),
    request_body(content = Option<Object>, description = "nothing, `null` or `{}`"),
    params(("If-Match" = Option<String>, Header, description = "the version the recommendation is applied against (`\"v{version}\"`)")),
    responses((status = 200, body = SessionOut), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody), (status = 409, description = "nothing to apply (none ready, no recommendation, applied already), the parameters changed since the tuning (`tuning_stale`), or a trial running", body = ErrorBody), (status = 412, description = "the session changed since the version in If-Match", body = ErrorBody)))]
pub async fn apply_tuning(
    State(state): AppRef,
    Path(id): Path<i64>,
    headers: HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<impl axum::response::IntoResponse> {
    let NoFields = optional_body(&headers, body)?;
    // Read, checked and applied in one turn: a second Apply at once finds
    // it applied.
    let edit = state.edits.of(id).await;
    let session = state.storage.session(id).await?;
    crate::version::refuse_archived(&session, "to apply a tuning")?;
    let nothing = |why: String| ApiError::conflict("nothing_to_apply", why);
    let t = state
        .storage
        .latest_tuning(id)
        .await?
        .ok_or_else(|| nothing(format!("session {id} has no tuning yet")))?;
    if t.status != "ready" {
        return Err(nothing(format!(
            "the tuning from trial {} is {}{}",
            t.trial,
            t.status,
            t.reason
                .as_deref()
                .map(|r| format!(": {r}"))
                .unwrap_or_default()
        )));
    }
    if let Some(by) = &t.applied_by {
        return Err(nothing(format!(
            "the tuning from trial {} was applied by {by}",
            t.trial
        )));
    }
    let report: Value = t
        .report
        .as_deref()
        .and_then(|r| serde_json::from_str(r).ok())
        .unwrap_or_default();
    let overrides = report["overrides"].clone();
    if overrides.is_null() {
        return Err(nothing(format!(
            "no candidate learned on every model of the robot without ringing or a limit: the tuning from trial {} recommends nothing",
            t.trial
        )));
    }
    // Made against the parameters as they were: a person's change since
    // then is not overwritten unseen.
    let now = crate::model::stored_document(&state.storage, &session).await?;
    if let Some(c) = report["changes"]
        .as_array()
        .into_iter()
        .flatten()
        .find(|c| at_path(&now, c["field"].as_str().unwrap_or_default()) != &c["from"])
    {
        return Err(ApiError::conflict(
            "tuning_stale",
            format!(
                "{} changed since the tuning from trial {} ({} then, {} now): tune again (POST …/tuning)",
                c["field"].as_str().unwrap_or_default(),
                t.trial,
                c["from"],
                at_path(&now, c["field"].as_str().unwrap_or_default())
            ),
        ));
    }
    let patch = SessionPatch {
        overrides: Some(overrides),
        ..SessionPatch::default()
    };
    let origin = serde_json::json!({"tuning": {"tuning": t.id, "trial": t.trial}});
    let out = change_session(&state, id, Some(&headers), &patch, Some(origin), &edit).await?;
    let by = silc_storage::person().unwrap_or_else(|| "the operator".into());
    state.storage.mark_tuning_applied(t.id, &by).await?;
    Ok((crate::version::etag_header(out.version), Json(out)))
}

/// The value at a dotted `path` of a document (`null` where there is none).
fn at_path<'a>(doc: &'a Value, path: &str) -> &'a Value {
    path.split('.').fold(doc, |v, k| &v[k])
}

/// In `auto`, a trial waits for the tuning of the one before: refused
/// while it runs.
pub(crate) async fn refuse_while_tuning(state: &AppState, session_id: i64) -> ApiResult<()> {
    match state.storage.latest_tuning(session_id).await? {
        Some(t) if t.status == "running" => Err(ApiError::conflict(
            "tuning_running",
            format!(
                "the tuner is working on trial {}'s data (ten to twenty seconds): the next trial starts with what it finds",
                t.trial
            ),
        )),
        _ => Ok(()),
    }
}

/// Whether a session in `auto` does not know its robot yet: no tuning has
/// identified it and found parameters that learn safely on its model. Its
/// learning trials then learn between trials only
/// ([`Robustness::cautious`](silc_learner::Robustness::cautious)): an
/// unknown latency cannot set the in-trial loop ringing; a teaching
/// session's sensor is tared at each trial's start, so that no unknown
/// bias is learned into the path.
///
/// # Errors
/// A database error.
pub(crate) async fn robot_unknown(state: &AppState, session_id: i64) -> ApiResult<bool> {
    let Some(t) = state.storage.latest_ready_tuning(session_id).await? else {
        return Ok(true);
    };
    let report: Value = t
        .report
        .as_deref()
        .and_then(|r| serde_json::from_str(r).ok())
        .unwrap_or(Value::Null);
    Ok(report["recommended"].is_null())
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    axum::Router::new()
        .route(
            "/sessions/{id}/tuning",
            axum::routing::get(get_tuning).post(start_tuning),
        )
        .route(
            "/sessions/{id}/tuning/apply",
            axum::routing::post(apply_tuning),
        )
}

#[cfg(test)]
#[path = "tuning_tests.rs"]
mod tests;
