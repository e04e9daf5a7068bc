//! The tuning lab over HTTP: a sweep of a session's variants, on the
//! environment its own trials show, run beside the server (one at a time,
//! below the real-time threads), kept in the database.

use std::sync::Arc;
use std::time::Instant;

use axum::Json;
use axum::extract::{Path, Query, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use silc_lab::estimate::TrialColumns;
use silc_lab::model::MIN_TRIAL_SPEED_M_S;
use silc_lab::{Backend, Estimate, LabError, Progress, SessionModel, Sweep, SweepSpec};
use silc_learner::{Grid, NominalPath, PlannedSpeed, TeachingSession};
use utoipa::ToSchema;

use crate::error::ApiResult;
use crate::error::{ApiError, Body, ErrorBody};
use crate::fleet::{LEASE_RENEW, SWEEP_TTL};
use crate::model::scenario_of;
use crate::persist::until_stored;
use crate::state::{AppRef, AppState, Live};

/// The trials (the latest) the environment estimate reads.
const ESTIMATE_TRIALS: usize = 8;
/// Points of the estimate's curves in the report.
const ESTIMATE_POINTS: usize = 400;

/// A sweep to run. Every field may be left out: the session gives it.
#[derive(Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepIn {
    /// Variants in all (default 2000), whole replicates of the grid: at
    /// least `learning_rate_steps × speed_change_steps`.
    #[schema(minimum = 1, maximum = 100_000)]
    pub variants: Option<usize>,
    /// Trials per variant (default: the scenario's, at least 5).
    #[schema(minimum = 1, maximum = 50)]
    pub trials: Option<u32>,
    /// `[from, to]` (m/N, both > 0), log-spaced; default a tenth to a
    /// hundred times the session's λ.
    #[schema(min_items = 2, max_items = 2)]
    pub learning_rate_range_m_n: Option<[f64; 2]>,
    /// `[from, to]` (m/s) speed change per trial.
    #[schema(min_items = 2, max_items = 2)]
    pub speed_change_range_m_s: Option<[f64; 2]>,
    /// Grid steps (default 25 and 20).
    #[schema(minimum = 1, maximum = 200)]
    pub learning_rate_steps: Option<usize>,
    #[schema(minimum = 1, maximum = 200)]
    pub speed_change_steps: Option<usize>,
    /// Replicates jitter m, c, k (default ±10 %), ke and x0 (±20 %), and add
    /// noise up to this (N, default 0).
    #[schema(minimum = 0, maximum = 0.9)]
    pub impedance_spread: Option<f64>,
    #[schema(minimum = 0, maximum = 0.9)]
    pub environment_spread: Option<f64>,
    #[schema(minimum = 0, maximum = 1000)]
    pub noise_n: Option<f64>,
    pub seed: Option<u64>,
    /// `auto` (a hardware GPU, else the CPU), `gpu` (any adapter, software
    /// too; the plain law only) or `cpu`.
    #[schema(pattern = "^(auto|gpu|cpu)$")]
    pub backend: Option<String>,
    /// The learner's robustness tools for every variant (as a session's
    /// `robustness`; a field left out: recommended, `null`: off); absent:
    /// the session's own. With any tool on, the sweep runs on the CPU.
    #[schema(nullable)]
    pub robustness: Option<silc_learner::Robustness>,
}

/// A sweep, as the API shows it.
#[derive(Debug, Serialize, ToSchema)]
pub struct SweepOut {
    pub id: i64,
    pub session_id: i64,
    /// `running`, `completed`, `failed` or `interrupted`.
    pub status: String,
    /// 0–1 while running.
    pub progress: f64,
    #[schema(value_type = Object)]
    pub request: Value,
    /// `gpu` or `cpu`, and the adapter or threads.
    pub backend: Option<String>,
    pub device: Option<String>,
    pub error: Option<String>,
    pub seconds: Option<f64>,
    pub created_at: String,
    pub finished_at: Option<String>,
    /// Once completed: the heat map and its recommendation, and the
    /// environment the variants were simulated in.
    #[schema(value_type = Option<SweepResult>)]
    pub result: Option<Value>,
}

/// A completed sweep's result.
#[derive(Debug, Serialize, ToSchema)]
pub struct SweepResult {
    pub report: silc_lab::SweepReport,
    pub environment: SweepEnvironment,
}

/// Where the environment a sweep (or the tuner) simulates comes from: the
/// stiffness estimated from the session's trials, or the session's
/// configured scenario, and why.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SweepEnvironment {
    /// `estimate` (from the trials) or `scenario` (the configured one).
    #[schema(pattern = "^(estimate|scenario)$")]
    pub source: &'static str,
    /// Why the scenario's is used (absent with an estimate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The trials (their numbers) read (absent before two).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trials: Option<Vec<i64>>,
    /// With an estimate: its summary, and the stiffness and rest position
    /// at up to 200 points along the path (`s_m`), each confident or not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub summary: Option<silc_lab::EstimateSummary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub s_m: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_n_m: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rest_m: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub confident: Option<Vec<bool>>,
    /// Why there is no estimate, without what is used instead (for a
    /// session with no configured environment: a robot's that is not
    /// simulated).
    #[serde(skip)]
    pub missing: Option<String>,
}

impl SweepEnvironment {
    /// The scenario's, because there is no estimate: `missing` says why
    /// (`trials` read, where any).
    fn scenario(missing: String, trials: Option<Vec<i64>>) -> Self {
        Self {
            source: "scenario",
            reason: Some(format!(
                "{missing}; the session's configured environment is used"
            )),
            missing: Some(missing),
            trials,
            summary: None,
            s_m: None,
            stiffness_n_m: None,
            rest_m: None,
            confident: None,
        }
    }

    /// Why there is no estimate (`none yet` with one).
    pub fn reason(&self) -> &str {
        self.reason.as_deref().unwrap_or("none yet")
    }
}

fn sweep_out(state: &AppState, row: silc_storage::SweepRow) -> SweepOut {
    let progress = match row.status.as_str() {
        "completed" => 1.0,
        "running" => state.sweep.progress(row.id).unwrap_or(0.0),
        _ => 0.0,
    };
    SweepOut {
        id: row.id,
        session_id: row.session_id,
        status: row.status,
        progress,
        request: serde_json::from_str(&row.request).unwrap_or(Value::Null),
        backend: row.backend,
        device: row.device,
        error: row.error,
        seconds: row.seconds,
        created_at: row.created_at,
        finished_at: row.finished_at,
        result: row.report.and_then(|r| serde_json::from_str(&r).ok()),
    }
}

fn lab_error(e: LabError) -> ApiError {
    let field = e.field().unwrap_or("sweep").to_owned();
    ApiError::invalid(field, e.to_string())
}

/// Starts a sweep of the session's variants: the environment estimated
/// from its trials (where two differ enough), its parameters at the centre.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/sweeps", params(("id" = i64, Path)), request_body = SweepIn,
    responses((status = 202, body = SweepOut), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create_sweep(
    State(state): AppRef,
    Path(id): Path<i64>,
    Body(input): Body<SweepIn>,
) -> ApiResult<(
    StatusCode,
    [(axum::http::HeaderName, String); 1],
    Json<SweepOut>,
)> {
    let session = state.storage.session(id).await?;
    let backend = Backend::parse(input.backend.as_deref().unwrap_or("auto")).map_err(lab_error)?;
    let obstacles: Vec<silc_sim::Obstacle> = state
        .storage
        .obstacles(id)
        .await?
        .iter()
        .filter_map(|o| serde_json::from_value(o.obstacle.clone()).ok())
        .collect();
    let scenario = scenario_of(&session, &obstacles)?;
    let (estimate, environment) = estimate_of(&state, id, &session.config).await?;
    let d = SweepSpec::default();
    let spec = SweepSpec {
        variants: input.variants.unwrap_or(d.variants),
        trials: Some(input.trials.unwrap_or_else(|| {
            scenario.as_ref().map_or(DEFAULT_TRIALS, |s| {
                (s.iterations as u32).max(DEFAULT_TRIALS)
            })
        })),
        learning_rate_range_m_n: input.learning_rate_range_m_n,
        speed_change_range_m_s: input.speed_change_range_m_s,
        learning_rate_steps: input.learning_rate_steps.unwrap_or(d.learning_rate_steps),
        speed_change_steps: input.speed_change_steps.unwrap_or(d.speed_change_steps),
        impedance_spread: input.impedance_spread.unwrap_or(d.impedance_spread),
        environment_spread: input.environment_spread.unwrap_or(d.environment_spread),
        noise_n: input.noise_n.unwrap_or(d.noise_n),
        seed: input.seed.unwrap_or(d.seed),
        robustness: input.robustness,
    };
    let trials = spec.trials.unwrap_or(DEFAULT_TRIALS);
    let model = match (&scenario, &estimate) {
        (Some(scenario), _) => SessionModel::from_scenario(
            scenario,
            trials,
            session.accept_threshold_n,
            estimate.as_ref(),
        ),
        (None, Some(estimate)) => SessionModel::from_estimate(
            &session.config,
            pace_of(&state, &session).await?,
            trials,
            session.accept_threshold_n,
            estimate,
        ),
        (None, None) => {
            return Err(ApiError::conflict("no_world", format!(
                "session {id} is on a real robot: the lab models its environment from its trials, \
                 and needs at least two finished trials with samples that differ enough ({})",
                environment.reason()
            )));
        }
    }
    .map_err(lab_error)?;
    let sweep = Sweep::new(model, &spec).map_err(lab_error)?;
    let request = serde_json::json!({ "spec": spec, "backend": backend });
    // One sweep at a time: the slot is taken before anything is stored.
    let progress = Arc::new(Progress::default());
    {
        let mut slot = state.sweep.running.lock().expect("sweep lock");
        if let Some((other, _)) = slot.as_ref() {
            return Err(ApiError::conflict(
                "sweep_running",
                format!("sweep {other} is running: one at a time"),
            ));
        }
        *slot = Some((0, Arc::clone(&progress)));
    }
    let row = match state
        .storage
        .insert_sweep(id, &request.to_string(), &state.holder, SWEEP_TTL)
        .await
    {
        Ok(row) => row,
        Err(e) => {
            *state.sweep.running.lock().expect("sweep lock") = None;
            return Err(e.into());
        }
    };
    *state.sweep.running.lock().expect("sweep lock") = Some((row.id, Arc::clone(&progress)));
    let worker = Arc::clone(&state);
    let sweep_id = row.id;
    std::thread::Builder::new()
        .name(format!("sweep-{sweep_id}"))
        .spawn(move || {
            run_sweep(
                &worker,
                (id, sweep_id),
                &sweep,
                backend,
                &progress,
                environment,
            )
        })
        .map_err(|e| ApiError::internal(format!("cannot start the sweep: {e}")))?;
    let at = crate::json::location(format!("/api/v1/sessions/{id}/sweeps/{sweep_id}"));
    Ok((StatusCode::ACCEPTED, at, Json(sweep_out(&state, row))))
}

/// Stores a sweep's result (or why it failed), waiting for the database
/// while it is down.
fn store(
    state: &AppState,
    id: i64,
    sweep: &Sweep,
    result: Result<&(Vec<silc_lab::Trace>, silc_lab::Ran), &String>,
    (environment, started): (&SweepEnvironment, Instant),
) -> Result<silc_storage::SweepRow, silc_storage::StorageError> {
    let what = format_args!("the result of sweep {id}");
    match result {
        Ok((traces, ran)) => {
            let report = sweep.report(traces);
            let result = serde_json::to_value(SweepResult {
                report,
                environment: environment.clone(),
            })
            .expect("a sweep's result is plain data");
            let csv = sweep.csv(traces);
            let seconds = started.elapsed().as_secs_f64();
            let done = silc_storage::SweepDone {
                backend: &ran.backend,
                device: &ran.device,
                report: &result.to_string(),
                variants_csv: &csv,
                seconds,
            };
            until_stored(state, &what, || state.storage.finish_sweep(id, &done))
        }
        Err(e) => until_stored(state, &what, || state.storage.fail_sweep(id, e)),
    }
}

/// Simulates, reports, stores; frees the slot.
fn run_sweep(
    state: &Arc<AppState>,
    (session_id, id): (i64, i64),
    sweep: &Sweep,
    backend: Backend,
    progress: &Progress,
    environment: SweepEnvironment,
) {
    let started = Instant::now();
    let live = state.live(session_id);
    let tell = |status: &'static str, fraction: f64| {
        // No one listening is fine.
        let _ = live.send(Arc::new(Live::Sweep {
            sweep: id,
            status,
            progress: fraction,
        }));
    };
    let done = std::sync::atomic::AtomicBool::new(false);
    let (ok, stored) = std::thread::scope(|scope| {
        // How far it is, to the session's live clients, while it runs; and
        // its heartbeat, so that the fleet knows its server lives, until
        // its result is stored.
        let _ = std::thread::Builder::new().spawn_scoped(scope, || {
            let mut beat = Instant::now();
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                tell("running", progress.fraction());
                if beat.elapsed() >= LEASE_RENEW {
                    beat = Instant::now();
                    let renewed = state.runtime.block_on(state.storage.renew_sweep(
                        id,
                        &state.holder,
                        SWEEP_TTL,
                    ));
                    if let Err(e) = renewed {
                        tracing::debug!("sweep {id}: heartbeat not renewed: {e}");
                    }
                }
                std::thread::sleep(SWEEP_PROGRESS_EVERY);
            }
        });
        let result = low_priority_pool("sweep").and_then(|pool| {
            pool.install(|| silc_lab::simulate(&sweep.model, &sweep.variants, backend, progress))
                .map_err(|e| e.to_string())
        });
        let stored = store(state, id, sweep, result.as_ref(), (&environment, started));
        // Stored, then free: a client told the end may start the next.
        *state.sweep.running.lock().expect("sweep lock") = None;
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        (result.is_ok(), stored)
    });
    match stored {
        Ok(_) => {}
        // Its session was deleted while it ran (the sweep with it).
        Err(silc_storage::StorageError::NotFound { .. }) => {
            tracing::info!("sweep {id}: its session was deleted meanwhile; the result is dropped");
        }
        Err(e) => tracing::error!("sweep {id}: cannot store the result: {e}"),
    }
    // Stored first: a client told the end finds the result.
    if ok {
        tell("completed", 1.0);
    } else {
        tell("failed", progress.fraction());
    }
}

/// The CPU path's threads (`name-cpu-i`): all cores but one, at the lowest
/// priority, so that a sweep or a tuning never takes time from a trial's
/// real-time loop.
pub(crate) fn low_priority_pool(name: &'static str) -> Result<rayon::ThreadPool, String> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    rayon::ThreadPoolBuilder::new()
        .num_threads(cores.saturating_sub(1).max(1))
        .thread_name(move |i| format!("{name}-cpu-{i}"))
        .start_handler(|_| {
            // SAFETY: setpriority on the calling thread (who = 0) only
            // changes its nice value.
            unsafe {
                libc::setpriority(libc::PRIO_PROCESS, 0, 19);
            }
        })
        .build()
        .map_err(|e| e.to_string())
}

/// The environment from the session's latest trials, or why the scenario's
/// own is used.
/// How often a running sweep tells the live clients how far it is.
const SWEEP_PROGRESS_EVERY: std::time::Duration = std::time::Duration::from_millis(250);

/// Trials per variant when neither the request nor the world says.
const DEFAULT_TRIALS: u32 = 5;

/// The pace of a session with no simulated world as `a + b·j`: its
/// planned pace where it has one, else the mean speed its trials went at.
pub(crate) async fn pace_of(
    state: &AppState,
    session: &silc_storage::Session,
) -> ApiResult<(f64, f64)> {
    Ok(match &session.config.speed {
        Some(PlannedSpeed::Linear { a_m_s, b_m_s }) => (*a_m_s, *b_m_s),
        Some(p @ (PlannedSpeed::Constant { .. } | PlannedSpeed::Table { .. })) => (p.speed(1), 0.0),
        None => {
            let speeds: Vec<f64> = state
                .storage
                .trials(session.id)
                .await?
                .iter()
                .filter_map(|t| t.speed_m_s)
                .filter(|v| v.is_finite() && *v > 0.0)
                .collect();
            let mean = speeds.iter().sum::<f64>() / speeds.len().max(1) as f64;
            (mean.max(MIN_TRIAL_SPEED_M_S), 0.0)
        }
    })
}

pub(crate) async fn estimate_of(
    state: &AppState,
    session_id: i64,
    scenario: &TeachingSession,
) -> ApiResult<(Option<Estimate>, SweepEnvironment)> {
    let path = NominalPath::new(&scenario.path)
        .map_err(|e| ApiError::invalid("scenario.path", e.to_string()))?;
    let grid = Grid::new(path.length(), scenario.grid_cell_m)
        .map_err(|e| ApiError::invalid("scenario.grid_cell_m", e.to_string()))?;
    let trials: Vec<_> = state
        .storage
        .trials(session_id)
        .await?
        .into_iter()
        .filter(|t| t.samples > 0 && t.status != silc_learner::TrialState::Running)
        .rev()
        .take(ESTIMATE_TRIALS)
        .collect();
    let mut columns = Vec::with_capacity(trials.len());
    for t in &trials {
        let samples = state.storage.samples(t.id).await?;
        columns.push(TrialColumns::from_samples(&samples));
    }
    let numbers: Vec<i64> = trials.iter().map(|t| t.number).collect();
    if columns.len() < 2 {
        return Ok((
            None,
            SweepEnvironment::scenario(
                format!(
                    "{} finished trial(s) with samples, of the two it takes",
                    columns.len()
                ),
                None,
            ),
        ));
    }
    match Estimate::from_columns(grid, &columns) {
        Ok(e) => {
            let step = (grid.nodes() / ESTIMATE_POINTS).max(1);
            let pick = |v: &[f64]| v.iter().step_by(step).copied().collect::<Vec<_>>();
            let s: Vec<f64> = grid.node_positions().step_by(step).collect();
            let confident: Vec<bool> = e.confident.iter().step_by(step).copied().collect();
            let value = SweepEnvironment {
                source: "estimate",
                reason: None,
                trials: Some(numbers),
                summary: Some(e.summary.clone()),
                s_m: Some(s),
                stiffness_n_m: Some(pick(&e.stiffness_n_m)),
                rest_m: Some(pick(&e.rest_m)),
                confident: Some(confident),
                missing: None,
            };
            Ok((Some(e), value))
        }
        Err(err) => Ok((
            None,
            SweepEnvironment::scenario(err.to_string(), Some(numbers)),
        )),
    }
}

/// The session's sweeps.
#[utoipa::path(get, path = "/api/v1/sessions/{id}/sweeps", params(("id" = i64, Path)),
    responses((status = 200, body = [SweepOut]), (status = 404, body = ErrorBody)))]
pub async fn list_sweeps(
    State(state): AppRef,
    Path(id): Path<i64>,
) -> ApiResult<Json<Vec<SweepOut>>> {
    state.storage.session(id).await?;
    let rows = state.storage.sweeps(id).await?;
    Ok(Json(
        rows.into_iter().map(|r| sweep_out(&state, r)).collect(),
    ))
}

/// `?format=csv`: a row per variant instead.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct SweepQuery {
    /// `json` (default) or `csv`.
    #[param(pattern = "^(json|csv)$")]
    pub format: Option<String>,
}

/// A sweep: its progress while running; its heat map, recommendation and
/// environment once completed; `?format=csv` for a row per variant.
#[utoipa::path(get, path = "/api/v1/sessions/{id}/sweeps/{sid}", params(("id" = i64, Path), ("sid" = i64, Path), SweepQuery),
    responses((status = 200, description = "the sweep (JSON), or a row per variant (`?format=csv`)", content((SweepOut = "application/json"), (String = "text/csv"))), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn get_sweep(
    State(state): AppRef,
    Path((id, sid)): Path<(i64, i64)>,
    q: Result<Query<SweepQuery>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<Response> {
    let Query(q) = q.map_err(|e| ApiError::from_query(&e))?;
    let row = state.storage.sweep(id, sid).await?;
    match q.format.as_deref() {
        None | Some("json") => Ok(Json(sweep_out(&state, row)).into_response()),
        Some("csv") => {
            let csv = state.storage.sweep_csv(id, sid).await?.ok_or_else(|| {
                ApiError::conflict(
                    "sweep_running",
                    format!("sweep {sid} is {}: no variants yet", row.status),
                )
            })?;
            Ok((
                [
                    (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_owned()),
                    (
                        header::CONTENT_DISPOSITION,
                        format!("attachment; filename=\"sweep-{sid}.csv\""),
                    ),
                ],
                csv,
            )
                .into_response())
        }
        Some(other) => Err(ApiError::invalid(
            "format",
            format!("unknown format {other:?}; known: json, csv"),
        )),
    }
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    axum::Router::new()
        .route(
            "/sessions/{id}/sweeps",
            axum::routing::get(list_sweeps).post(create_sweep),
        )
        .route("/sessions/{id}/sweeps/{sid}", axum::routing::get(get_sweep))
}
