//! `/presets`: the built-in scenarios a session starts from, each with its
//! whole default scenario, so that a client shows (and sends) nothing it
//! does not know.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::routing::get;
use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

use crate::error::{ApiError, ApiResult};
use crate::state::AppState;

/// A preset: a built-in scenario of `silc simulate`.
#[derive(Debug, Serialize, ToSchema)]
pub struct PresetOut {
    /// What `POST /sessions` takes as `preset`.
    pub name: String,
    pub description: String,
    /// The whole default scenario, as a session created from the preset
    /// without overrides has it.
    #[schema(value_type = silc_sim::ScenarioConfig)]
    pub scenario: Value,
}

/// The presets, in the order the paper introduces them.
#[utoipa::path(get, path = "/api/v1/presets", responses((status = 200, body = Vec<PresetOut>)))]
pub async fn list_presets() -> ApiResult<Json<Vec<PresetOut>>> {
    silc_sim::BUILT_IN
        .iter()
        .map(|name| {
            let scenario =
                silc_sim::built_in(name).map_err(|e| ApiError::internal(e.to_string()))?;
            Ok(PresetOut {
                name: (*name).to_owned(),
                description: scenario.description.clone(),
                scenario: serde_json::to_value(&scenario)
                    .map_err(|e| ApiError::internal(e.to_string()))?,
            })
        })
        .collect::<ApiResult<Vec<_>>>()
        .map(Json)
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> Router<Arc<AppState>> {
    Router::new().route("/presets", get(list_presets))
}
