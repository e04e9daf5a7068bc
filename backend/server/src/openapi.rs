//! The OpenAPI document of the whole API, served at `/api/v1/openapi.json`.

use std::sync::Arc;

use axum::Json;
use axum::response::IntoResponse;
use axum::routing::get;

use crate::accepted::*;
use crate::changes::*;
use crate::error::ErrorBody;
use crate::export::*;
use crate::obstacles::*;
use crate::robots::*;
use crate::samples::*;
use crate::sessions::*;
use crate::state::AppState;
use crate::trials::*;

#[derive(utoipa::OpenApi)]
#[openapi(
    info(
        title = "silc",
        description = "Spatial iterative learning control: teaching sessions on robots"
    ),
    paths(
        crate::presets::list_presets,
        crate::login::login,
        crate::login::logout,
        list_robots,
        create_robot,
        list_sessions,
        create_session,
        get_session,
        patch_session,
        delete_session,
        list_obstacles,
        create_obstacle,
        patch_obstacle,
        delete_obstacle,
        create_trial,
        list_trials,
        get_trial,
        trial_samples,
        stop_trial,
        discard_trial,
        list_changes,
        undo,
        get_profile,
        accept,
        reset,
        list_accepted,
        get_accepted,
        export,
        export_post,
        list_urdfs,
        crate::sweeps::create_sweep,
        crate::sweeps::list_sweeps,
        crate::sweeps::get_sweep,
        crate::live::live,
    ),
    components(schemas(
        ErrorBody,
        crate::presets::PresetOut,
        crate::login::LoginIn,
        crate::samples::Sample,
        crate::samples::SampleColumns,
        RobotOut,
        RobotIn,
        SessionOut,
        SessionIn,
        SessionPatch,
        ObstacleOut,
        TrialOut,
        TrialIn,
        ProfileOut,
        AcceptedOut,
        AcceptIn,
        crate::urdf::UrdfEntry,
        crate::sweeps::SweepIn,
        crate::sweeps::SweepOut
    ))
)]
pub struct ApiDoc;

/// The document as pretty JSON (`silc openapi`; the UI's types are
/// generated from it).
pub fn document_json() -> String {
    use utoipa::OpenApi;
    ApiDoc::openapi()
        .to_pretty_json()
        .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

pub async fn openapi() -> impl IntoResponse {
    use utoipa::OpenApi;
    Json(ApiDoc::openapi())
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    axum::Router::new().route("/openapi.json", get(openapi))
}

#[cfg(test)]
mod tests {
    use silc_learner::TrialSample;

    fn properties(doc: &serde_json::Value, schema: &str) -> Vec<String> {
        let mut keys: Vec<String> = doc["components"]["schemas"][schema]["properties"]
            .as_object()
            .unwrap_or_else(|| panic!("no schema {schema}"))
            .keys()
            .cloned()
            .collect();
        keys.sort();
        keys
    }

    #[test]
    fn the_documented_sample_is_the_sample_vocabulary() {
        let doc: serde_json::Value = serde_json::from_str(&super::document_json()).unwrap();
        let mut columns: Vec<String> = TrialSample::COLUMNS.iter().map(|c| c.to_string()).collect();
        columns.sort();
        assert_eq!(properties(&doc, "Sample"), columns);
        columns.push("count".into());
        columns.sort();
        assert_eq!(properties(&doc, "SampleColumns"), columns);
    }
}
