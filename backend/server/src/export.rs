//! `/accepted-paths/{pid}/export` and `/urdfs`: an accepted path for
//! another robot, through the export pipeline of `silc-export`; and
//! `/urdfs/{name}/reach`: how much of it an arm reaches where it is placed.

use std::sync::Arc;
use std::time::Duration;

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;

use crate::error::{ApiError, ApiResult, Body, ErrorBody};
use crate::state::{AppRef, AppState};

/// Export options (query parameters).
pub use silc_export::ExportRequest as ExportQuery;

fn export_error(e: silc_export::ExportError) -> ApiError {
    let field = e.field().unwrap_or("export").to_owned();
    let points = e.points_s_m().map(<[f64]>::to_vec);
    ApiError {
        points_s_m: points,
        ..ApiError::invalid(field, e.to_string())
    }
}

/// The arms the server can solve a joint trajectory for by name.
#[utoipa::path(get, path = "/api/v1/urdfs",
    responses((status = 200, body = [crate::urdf::UrdfEntry], description = "every NAME.urdf of the server's URDF folder")))]
pub async fn list_urdfs(State(state): AppRef) -> Json<Vec<crate::urdf::UrdfEntry>> {
    let urdfs = state.urdfs.clone();
    Json(
        tokio::task::spawn_blocking(move || urdfs.list())
            .await
            .unwrap_or_default(),
    )
}

/// The same export with the options in a JSON body (which may carry a URDF).
#[utoipa::path(post, path = "/api/v1/accepted-paths/{pid}/export", params(("pid" = i64, Path)),
    request_body(content = ExportQuery, description = "the query's fields, and `urdf` with `end_joint`"),
    responses((status = 200, description = "the export, in the format's media type", content((serde_json::Value = "application/json"), (String = "text/csv"), (serde_json::Value = "application/yaml"), (String = "text/plain")), headers(("x-silc-bounds-m" = String, description = "the path's bounding box in the target frame: xmin,ymin,zmin,xmax,ymax,zmax (m)"), ("x-silc-joint-timing" = String, description = "a joint trajectory's JointTiming as JSON: the limiting joint and where, the peak shares of the joints' limits, how much the path was slowed"))), (status = 404, body = ErrorBody), (status = 415, body = ErrorBody), (status = 422, body = ErrorBody), (status = 503, body = ErrorBody, description = "too many exports at once, or one that took too long")))]
pub async fn export_post(
    State(state): AppRef,
    Path(pid): Path<i64>,
    Body(q): Body<ExportQuery>,
) -> ApiResult<Response> {
    Ok(rendered_response(render_export(&state, pid, q).await?))
}

/// The header that says where an export's path lies in the target frame.
pub const BOUNDS_HEADER: &str = "x-silc-bounds-m";

/// An export as a response: its media type, and its path's bounding box in
/// the target frame in [`BOUNDS_HEADER`] (`xmin,ymin,zmin,xmax,ymax,zmax`).
fn rendered_response(r: silc_export::Rendered) -> Response {
    let bounds = r
        .bounds_m
        .iter()
        .map(|v| format!("{v:.6}"))
        .collect::<Vec<_>>()
        .join(",");
    let mut response = (
        [
            (header::CONTENT_TYPE, r.format.media_type().to_owned()),
            (header::HeaderName::from_static(BOUNDS_HEADER), bounds),
        ],
        r.text,
    )
        .into_response();
    if let Some(value) = r
        .joint_timing
        .as_ref()
        .and_then(|t| serde_json::to_string(t).ok())
        .and_then(|json| header::HeaderValue::from_str(&ascii_only(&json)).ok())
    {
        response
            .headers_mut()
            .insert(header::HeaderName::from_static(JOINT_TIMING_HEADER), value);
    }
    response
}

/// The header that says how a joint trajectory holds the arm's joint
/// limits: [`silc_export::JointTiming`] as compact JSON.
pub const JOINT_TIMING_HEADER: &str = "x-silc-joint-timing";

/// JSON text with every character outside visible ASCII written as a
/// `\u` escape (a header value carries visible ASCII only).
fn ascii_only(json: &str) -> String {
    let mut out = String::with_capacity(json.len());
    for c in json.chars() {
        if c.is_ascii_graphic() || c == ' ' {
            out.push(c);
        } else {
            let mut units = [0u16; 2];
            for u in c.encode_utf16(&mut units) {
                out.push_str(&format!("\\u{u:04x}"));
            }
        }
    }
    out
}

/// An accepted path for another robot: placed in its base frame, timed for
/// its limits when given, in one of the export formats.
#[utoipa::path(get, path = "/api/v1/accepted-paths/{pid}/export", params(("pid" = i64, Path), ExportQuery),
    responses((status = 200, description = "the export, in the format's media type", content((serde_json::Value = "application/json"), (String = "text/csv"), (serde_json::Value = "application/yaml"), (String = "text/plain")), headers(("x-silc-bounds-m" = String, description = "the path's bounding box in the target frame: xmin,ymin,zmin,xmax,ymax,zmax (m)"), ("x-silc-joint-timing" = String, description = "a joint trajectory's JointTiming as JSON: the limiting joint and where, the peak shares of the joints' limits, how much the path was slowed"))), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody), (status = 503, body = ErrorBody, description = "too many exports at once, or one that took too long")))]
pub async fn export(
    State(state): AppRef,
    Path(pid): Path<i64>,
    q: Result<axum::extract::Query<ExportQuery>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<Response> {
    let axum::extract::Query(q) = q.map_err(|e| ApiError::from_query(&e))?;
    Ok(rendered_response(render_export(&state, pid, q).await?))
}

/// The longest an export may compute before it is answered 503.
pub const EXPORT_TIMEOUT: Duration = Duration::from_secs(20);
/// Exports computed at once; more are answered 503 (each may take a core).
pub const EXPORTS_AT_ONCE: usize = 2;

/// How often a running export tells the live clients how far it is.
const EXPORT_PROGRESS_EVERY: std::time::Duration = std::time::Duration::from_millis(250);

/// An accepted path exported as `q` asks: the stored path and its session
/// from the database, then the export pipeline of `silc-export` (a URDF by
/// name from the library) on the blocking pool, at most
/// [`EXPORTS_AT_ONCE`] at a time and for at most [`EXPORT_TIMEOUT`], so
/// the API keeps answering meanwhile.
///
/// # Errors
/// No such path, bad options (naming the field), too busy or too long (503).
pub async fn render_export(
    state: &AppState,
    pid: i64,
    q: ExportQuery,
) -> ApiResult<silc_export::Rendered> {
    let a = state.storage.accepted_path(pid).await?;
    let session = state.storage.session(a.session_id).await?;
    let stored: silc_export::StoredPath = serde_json::from_value(a.path)
        .map_err(|e| ApiError::internal(format!("stored path unreadable: {e}")))?;
    let scenario = crate::model::stored_document(&state.storage, &session).await?;
    let about = silc_export::About {
        session_id: session.id,
        session_name: session.name.clone(),
        accepted_path_id: a.id,
        version: a.version,
        scenario,
    };
    let permit = export_permit(state)?;
    let urdfs = state.urdfs.clone();
    let progress = Arc::new(silc_export::Progress::default());
    let working = Arc::clone(&progress);
    let job = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        urdfs.render(&q, stored, about, &working)
    });
    // How far it is, to the session's live clients, while it runs.
    let live = state.live(session.id);
    let tell = move |status: &'static str, progress: f64| {
        let _ = live.send(Arc::new(crate::state::Live::Export {
            accepted_path: pid,
            status,
            progress,
        }));
    };
    let ticker = {
        let (tell, progress) = (tell.clone(), Arc::clone(&progress));
        tokio::spawn(async move {
            loop {
                tell("running", progress.fraction());
                tokio::time::sleep(EXPORT_PROGRESS_EVERY).await;
            }
        })
    };
    let outcome = within_export_time(job).await;
    ticker.abort();
    match &outcome {
        Ok(Ok(_)) => tell("done", 1.0),
        _ => tell("failed", progress.fraction()),
    }
    outcome?.map_err(export_error)
}

/// One of the [`EXPORTS_AT_ONCE`] places for an export's work, else 503.
fn export_permit(state: &AppState) -> ApiResult<tokio::sync::OwnedSemaphorePermit> {
    Arc::clone(&state.exports).try_acquire_owned().map_err(|_| {
        let mut e = ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "busy",
            format!("{EXPORTS_AT_ONCE} exports are being computed: try again shortly"),
        );
        e.retry_after_s = Some(2);
        e
    })
}

/// An export's work on the blocking pool, given [`EXPORT_TIMEOUT`] (503
/// past it).
async fn within_export_time<T>(job: tokio::task::JoinHandle<T>) -> ApiResult<T> {
    match tokio::time::timeout(EXPORT_TIMEOUT, job).await {
        Ok(Ok(done)) => Ok(done),
        Ok(Err(e)) => Err(ApiError::internal(format!("export failed: {e}"))),
        Err(_) => Err(ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "timeout",
            format!(
                "the export took longer than {} s: ask for fewer samples (a longer sample_period_s) or a simpler arm",
                EXPORT_TIMEOUT.as_secs()
            ),
        )),
    }
}

/// Where an arm reaches an accepted path: the placement and the tool as an
/// export takes them.
#[derive(Debug, serde::Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct ReachQuery {
    /// The accepted path to place.
    pub accepted_path: i64,
    /// The target's base frame: translation (m) and roll/pitch/yaw (rad).
    pub x_m: Option<f64>,
    pub y_m: Option<f64>,
    pub z_m: Option<f64>,
    pub roll_rad: Option<f64>,
    pub pitch_rad: Option<f64>,
    pub yaw_rad: Option<f64>,
    /// The last joint of the chain (default: the URDF's tool frame).
    pub end_joint: Option<String>,
    /// `fixed` (default), `normal` or `free`, as for an export.
    #[param(pattern = "^(free|fixed|normal)$")]
    pub orientation: Option<String>,
    /// Where the arm is now (rad, comma-separated).
    pub start_rad: Option<String>,
    /// With `orientation=normal`: how far the tool may tilt from the normal
    /// (deg), as for an export; the report then gives the tilt per sample.
    #[param(exclusive_minimum = 0, maximum = 45)]
    pub tilt_tolerance_deg: Option<f64>,
}

/// How much of an accepted path the arm `name` reaches at a placement, and
/// how close it comes to its joints' limits there: what the export form
/// shows while its frame is edited. Solved as the joint export is (the same
/// branches), untimed, one posture per grid cell.
#[utoipa::path(get, path = "/api/v1/urdfs/{name}/reach", params(("name" = String, Path), ReachQuery),
    responses((status = 200, body = silc_export::ReachReport), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody), (status = 503, body = ErrorBody, description = "too many exports at once, or one that took too long")))]
pub async fn reach(
    State(state): AppRef,
    Path(name): Path<String>,
    q: Result<axum::extract::Query<ReachQuery>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<Json<silc_export::ReachReport>> {
    let axum::extract::Query(q) = q.map_err(|e| ApiError::from_query(&e))?;
    let a = state
        .storage
        .accepted_path(q.accepted_path)
        .await
        .map_err(|_| ApiError::not_found(format!("no accepted path {}", q.accepted_path)))?;
    let stored: silc_export::StoredPath = serde_json::from_value(a.path)
        .map_err(|e| ApiError::internal(format!("stored path unreadable: {e}")))?;
    let request = ExportQuery {
        format: "ros2-joint-trajectory".into(),
        urdf_name: Some(name),
        x_m: q.x_m,
        y_m: q.y_m,
        z_m: q.z_m,
        roll_rad: q.roll_rad,
        pitch_rad: q.pitch_rad,
        yaw_rad: q.yaw_rad,
        end_joint: q.end_joint,
        orientation: q.orientation,
        start_rad: q.start_rad,
        tilt_tolerance_deg: q.tilt_tolerance_deg,
        ..ExportQuery::default()
    };
    let permit = export_permit(&state)?;
    let urdfs = state.urdfs.clone();
    let job = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        urdfs.reach(&request, stored)
    });
    within_export_time(job)
        .await?
        .map(Json)
        .map_err(export_error)
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new()
        .route(
            "/accepted-paths/{pid}/export",
            get(export).post(export_post),
        )
        .route("/urdfs", get(list_urdfs))
        .route("/urdfs/{name}/reach", get(reach))
}
