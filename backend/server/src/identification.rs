//! `/sessions/{id}/identification`: what an identification trial (`POST
//! …/trials` with `kind: identification`) would make the session's robot
//! do, said before it starts.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use serde::Serialize;
use utoipa::ToSchema;

use crate::error::{ApiError, ApiResult, ErrorBody};
use crate::state::{AppRef, AppState};

/// What an identification trial of the session would make its robot do
/// now: the motion sized to the session's limits at the robot's rate.
#[derive(Debug, Serialize, ToSchema)]
pub struct IdentificationOut {
    #[serde(flatten)]
    pub motion: silc_lab::motion::IdentificationMotion,
    /// The chirp's lowest frequency (Hz).
    pub chirp_from_hz: f64,
    /// The control rate it is made at (Hz): the robot's, or the session's
    /// on a simulated robot.
    pub rate_hz: f64,
    /// The target impedance it runs under: the session's, its damping
    /// raised where the impedance's mode would be damped less than
    /// critically at the trial's pace.
    pub impedance: silc_learner::Impedance,
    /// In words, as the page says it before the trial starts.
    pub description: String,
}

/// What an identification trial (`POST …/trials` with `kind:
/// identification`) would make the robot do: a step and a chirp of the
/// reference along the first normal, sized to the session's limits (a
/// robot's own tighter limits may make it smaller still), at the robot's
/// rate, from where the next learning trial starts and at its pace.
#[utoipa::path(get, path = "/api/v1/sessions/{id}/identification", params(("id" = i64, Path)),
    responses((status = 200, body = IdentificationOut), (status = 404, body = ErrorBody), (status = 409, description = "the robot does not answer (its rate unknown) or is not registered", body = ErrorBody)))]
pub async fn get_identification(
    State(state): AppRef,
    Path(id): Path<i64>,
) -> ApiResult<Json<IdentificationOut>> {
    let session = state.storage.session(id).await?;
    let (_, handle, _) = crate::trial_run::robot_slot(&state, session.robot_id)?;
    let rate_hz = handle
        .ready()
        .map_err(ApiError::from)?
        .unwrap_or(session.config.rate_hz);
    let trials = state.storage.trials(id).await?;
    let index = silc_storage::pace_index(&trials, session.epoch, None);
    let length = silc_learner::NominalPath::new(&session.config.path)
        .map_err(|e| ApiError::invalid("scenario.path", e.to_string()))?
        .length();
    let motion = silc_lab::motion::IdentificationMotion::for_trial(
        &session.config,
        index,
        length,
        None,
        &session.safety,
        rate_hz,
    )?;
    let impedance = silc_lab::motion::identification_impedance(&session.config, index);
    let damped = if impedance == session.config.impedance {
        String::new()
    } else {
        format!(
            ". It runs under the session's impedance with its damping raised from {:.0} to {:.0} N·s/m (damped critically at the trial's pace, so that the robot does not swing)",
            session.config.impedance.damping_n_s_m, impedance.damping_n_s_m
        )
    };
    Ok(Json(IdentificationOut {
        description: format!("{motion}{damped}"),
        impedance,
        motion,
        chirp_from_hz: silc_lab::motion::MOTION_CHIRP_FROM_HZ,
        rate_hz,
    }))
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    axum::Router::new().route(
        "/sessions/{id}/identification",
        axum::routing::get(get_identification),
    )
}
