//! The OpenAPI document of the whole API, served at `/api/v1/openapi.json`.

use std::sync::Arc;

use axum::Json;
use axum::response::IntoResponse;
use axum::routing::get;

use crate::accepted::*;
use crate::activity::*;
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
        crate::login::me,
        list_robots,
        create_robot,
        get_robot,
        update_robot,
        stop_robot,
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
        crate::library::library,
        crate::library::audit,
        export,
        export_post,
        list_urdfs,
        reach,
        crate::sweeps::create_sweep,
        crate::sweeps::list_sweeps,
        crate::sweeps::get_sweep,
        crate::tuning::get_tuning,
        crate::tuning::start_tuning,
        crate::identification::get_identification,
        crate::tuning::apply_tuning,
        crate::live::live,
        crate::recordings::trial_recording,
        crate::recordings::session_recording,
    ),
    components(schemas(
        ErrorBody,
        crate::presets::PresetOut,
        crate::login::LoginIn,
        crate::login::MeOut,
        crate::roles::Via,
        crate::live::LiveMessage,
        crate::live::LiveClientMessage,
        crate::samples::Sample,
        crate::samples::SampleColumns,
        RobotOut,
        RobotTrialOut,
        RobotEndedOut,
        RobotStopOut,
        RobotIn,
        RobotPatch,
        SessionOut,
        SessionIn,
        SessionPatch,
        ObstacleOut,
        TrialOut,
        TrialIn,
        ProfileOut,
        AcceptedOut,
        AcceptIn,
        crate::library::LibraryOut,
        crate::library::AuditOut,
        crate::urdf::UrdfEntry,
        crate::sweeps::SweepIn,
        crate::sweeps::SweepOut,
        crate::tuning::TuningOut,
        crate::identification::IdentificationOut,
        silc_lab::motion::IdentificationMotion,
        crate::export::ExportQuery,
        silc_export::Format,
        silc_export::ReachReport,
        silc_export::JointTiming,
        silc_learner::TrialKind,
        silc_learner::SafetyConfig,
        silc_learner::Limit,
        silc_learner::Action,
        silc_learner::Workspace,
        silc_learner::RateLimit,
        silc_learner::Robustness,
        silc_learner::SessionStatus
    )),
    modifiers(&CommonResponses)
)]
pub struct ApiDoc;

/// The statuses every operation may answer beyond its own, documented on
/// each: what the middleware and the extractors return before a handler
/// runs (a malformed path or query, the token, the origin, the host, a body
/// too large or not JSON, the request timeout) and an internal error. All
/// in the JSON error shape.
struct CommonResponses;

impl utoipa::Modify for CommonResponses {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::{ContentBuilder, Ref, RefOr, ResponseBuilder};
        let error = |description: &str| {
            RefOr::T(
                ResponseBuilder::new()
                    .description(description)
                    .content(
                        "application/json",
                        ContentBuilder::new()
                            .schema(Some(Ref::from_schema_name("ErrorBody")))
                            .build(),
                    )
                    .build(),
            )
        };
        for (path, item) in &mut doc.paths.paths {
            let has_params = path.contains('{');
            for (method, op) in [
                ("get", item.get.as_mut()),
                ("post", item.post.as_mut()),
                ("patch", item.patch.as_mut()),
                ("delete", item.delete.as_mut()),
                ("put", item.put.as_mut()),
            ] {
                let Some(op) = op else { continue };
                let mut add = |code: &str, description: &str| {
                    op.responses
                        .responses
                        .entry(code.to_owned())
                        .or_insert_with(|| error(description));
                };
                add(
                    "400",
                    "malformed: a path parameter, a query or a body that cannot be read",
                );
                add(
                    "401",
                    "the server has a token and the request does not carry it",
                );
                add(
                    "403",
                    "a state change or a live stream from a page of another origin",
                );
                add("408", "the request took longer than 30 s");
                add(
                    "421",
                    "a loopback server asked for another host (DNS rebinding)",
                );
                add("500", "an internal error (details in the server's log)");
                if has_params {
                    add("404", "no such resource");
                }
                if method != "get" {
                    // A body on any route that changes something is JSON.
                    add("415", "a body that is not application/json");
                }
                if method != "get" && method != "delete" {
                    add("413", "a body over 1 MiB");
                    add(
                        "422",
                        "a value out of range, of the wrong type or unknown, named by `field`",
                    );
                }
                if method == "get" && !op.parameters.as_ref().is_none_or(Vec::is_empty) {
                    add("422", "a query value out of range, named by `field`");
                }
            }
        }
    }
}

/// The document as pretty JSON (`silc openapi`; the UI's types are
/// generated from it).
pub fn document_json() -> String {
    serde_json::to_string_pretty(&document()).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// The document, with what the derives cannot say put in: the body is as
/// exact as a JSON schema can make it, so that a request it allows is one
/// the server takes apart from what only the data can tell (a path that
/// folds back, an obstacle the teacher cannot pass, an id not there).
pub fn document() -> serde_json::Value {
    use utoipa::OpenApi;
    let mut doc = serde_json::to_value(ApiDoc::openapi()).unwrap_or_default();
    let schemas = &mut doc["components"]["schemas"];
    // A robot's registration and change: one object per kind, from the
    // registry (its options beside `kind` and `name`).
    let kinds = crate::kinds::registry(silc_franka::FrankaOptions::default());
    let description = schemas["RobotIn"]["description"].clone();
    schemas["RobotIn"] = robot_in_schema(&kinds, description);
    let description = schemas["RobotPatch"]["description"].clone();
    schemas["RobotPatch"] = robot_patch_schema(&kinds, description);
    name_options_objects(schemas);
    // Every error code, and what it means, where the codes are.
    let code = &mut schemas["ErrorDetail"]["properties"]["code"];
    code["enum"] = crate::error::CODES.iter().map(|(c, _)| *c).collect();
    code["x-codes"] = crate::error::CODES
        .iter()
        .map(|(c, what)| ((*c).to_owned(), serde_json::Value::from(*what)))
        .collect::<serde_json::Map<_, _>>()
        .into();
    describe_and_tag(&mut doc);
    crate::schema_passes::inline_tagged_variants(&mut doc);
    let schemas = &mut doc["components"]["schemas"];
    // Only a demonstration traces a path to keep.
    schemas["TrialIn"]["not"] = serde_json::json!({
        "required": ["kind", "use_as_initial_path"],
        "properties": {"kind": {"const": "learning"}, "use_as_initial_path": {"const": true}}
    });
    // λ is positive at both ends of the range a sweep spans.
    let lr = &mut schemas["SweepIn"]["properties"]["learning_rate_range_m_n"];
    if lr.is_object() {
        lr["items"]["exclusiveMinimum"] = 0.into();
    }
    crate::schema_passes::close_request_objects(&mut doc);
    doc
}

/// The resource an operation is of, as its tag: the path's first segment
/// under `/api/v1`, and what follows a session's id.
fn tag_of(path: &str) -> &'static str {
    let rest = path.trim_start_matches("/api/v1/");
    let mut parts = rest.split('/');
    match (parts.next(), parts.nth(1)) {
        (Some("sessions"), Some("trials")) => {
            if path.ends_with("/export") {
                "recordings"
            } else {
                "trials"
            }
        }
        (Some("sessions"), Some("obstacles")) => "obstacles",
        (Some("sessions"), Some("sweeps")) => "tuning lab",
        (Some("sessions"), Some("live")) => "live",
        (Some("sessions"), Some("export")) => "recordings",
        (Some("sessions"), Some("accept" | "accepted-paths")) => "accepted paths",
        (Some("sessions"), _) => "sessions",
        (Some("accepted-paths"), _) if path.ends_with("/export") => "exports",
        (Some("accepted-paths" | "audit"), _) => "library",
        (Some("robots"), _) => "robots",
        (Some("urdfs"), _) => "exports",
        (Some("presets"), _) => "presets",
        (Some("events"), _) => "library",
        (Some("login" | "logout" | "me"), _) => "access",
        _ => "document",
    }
}

/// What each tag is.
const TAGS: &[(&str, &str)] = &[
    (
        "robots",
        "The robots a server drives, of the kinds it knows",
    ),
    (
        "sessions",
        "Teaching sessions: a robot, a path, the learner's parameters",
    ),
    (
        "trials",
        "Trials of a session: started, stopped, discarded, their samples",
    ),
    ("obstacles", "The obstacles of a session's simulated world"),
    ("accepted paths", "Paths accepted from a session's learning"),
    (
        "exports",
        "An accepted path for another robot: formats, arms, reach",
    ),
    ("recordings", "Trials as MCAP recordings"),
    ("live", "The live stream of a session (WebSocket)"),
    (
        "tuning lab",
        "Sweeps of a session's parameters in simulation",
    ),
    (
        "library",
        "Accepted paths and changes across sessions, robots and cells",
    ),
    ("presets", "The built-in scenarios"),
    ("access", "The token, as a cookie for the browser"),
    ("document", "This document"),
];

/// Every response has a description (what its status means where the
/// operation does not say), every operation a tag (its resource); the
/// token is a bearer scheme, optional where the server has none.
fn describe_and_tag(doc: &mut serde_json::Value) {
    let meaning = |code: &str| match code {
        "200" => "OK",
        "201" => "Created: the new resource (its URL in `Location`)",
        "202" => {
            "Accepted: under way (a trial started, a stop asked, a sweep begun); follow it on the live stream or by polling"
        }
        "204" => "Done: no content",
        "412" => "Stale: `If-Match` names another version of the session",
        "409" => "Conflict: the stored state refuses it (`error.code` says why)",
        "404" => "No such resource",
        "422" => "Invalid: `error.field` names the field at fault",
        "503" => "Unavailable now: the database, the robot, or the server's capacity",
        _ => "See `error.code`",
    };
    if let Some(paths) = doc["paths"].as_object_mut() {
        for (path, item) in paths.iter_mut() {
            let Some(ops) = item.as_object_mut() else {
                continue;
            };
            for op in ops.values_mut() {
                let Some(op) = op.as_object_mut() else {
                    continue;
                };
                op.insert("tags".into(), serde_json::json!([tag_of(path)]));
                // An If-Match that is no list of tags is refused (422) on
                // every operation that takes one, as `version` checks it.
                let takes_if_match = op
                    .get("parameters")
                    .and_then(|p| p.as_array())
                    .is_some_and(|ps| ps.iter().any(|p| p["name"] == "If-Match"));
                let Some(responses) = op.get_mut("responses").and_then(|r| r.as_object_mut())
                else {
                    continue;
                };
                if takes_if_match && !responses.contains_key("422") {
                    responses.insert(
                        "422".into(),
                        serde_json::json!({
                            "description": "an If-Match that is no list of entity tags (`field`: `If-Match`)",
                            "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}
                        }),
                    );
                }
                // What a creation created is at its `Location`.
                let creates = path.ends_with("/trials") || path.ends_with("/sweeps");
                for (code, response) in responses.iter_mut() {
                    if response.get("description").is_none_or(|d| d == "") {
                        response["description"] = meaning(code).into();
                    }
                    if code == "201" || (code == "202" && creates) {
                        response["headers"]["Location"] = serde_json::json!({
                            "description": "where what was created is (its URL under the server)",
                            "schema": {"type": "string"}
                        });
                    }
                }
            }
        }
    }
    doc["tags"] = TAGS
        .iter()
        .map(|(name, description)| serde_json::json!({"name": name, "description": description}))
        .collect();
    doc["components"]["securitySchemes"] = serde_json::json!({
        "bearer": {
            "type": "http",
            "scheme": "bearer",
            "description": "The server's token (`--token`), where it has one: every request carries it, the live stream too (or the UI's cookie, from `POST /login`)"
        }
    });
    doc["security"] = serde_json::json!([{}, {"bearer": []}]);
}

/// `POST /robots`'s body: for each kind, an object of `kind` (that name),
/// `name`, and the kind's options, nothing else.
fn robot_in_schema(
    kinds: &silc_robot::Registry,
    description: serde_json::Value,
) -> serde_json::Value {
    let name = serde_json::json!({
        "type": "string",
        "description": "1 to 64 characters, not only spaces, no control characters.",
        "minLength": 1,
        "maxLength": 64,
        "pattern": crate::json::NAME_PATTERN,
    });
    let variants: Vec<serde_json::Value> = kinds
        .kinds()
        .map(|k| {
            let options = k.options_schema();
            let mut properties = options["properties"]
                .as_object()
                .cloned()
                .unwrap_or_default();
            properties.insert(
                "kind".into(),
                serde_json::json!({"type": "string", "enum": [k.name()]}),
            );
            properties.insert("name".into(), name.clone());
            let mut required = vec![serde_json::json!("name"), serde_json::json!("kind")];
            required.extend(options["required"].as_array().cloned().unwrap_or_default());
            serde_json::json!({
                "type": "object",
                "description": k.summary(),
                "properties": properties,
                "required": required,
                "additionalProperties": false,
            })
        })
        .collect();
    serde_json::json!({"description": description, "oneOf": variants})
}

/// `PATCH /robots/{id}`'s body: the changeable options of any kind that
/// has some.
fn robot_patch_schema(
    kinds: &silc_robot::Registry,
    description: serde_json::Value,
) -> serde_json::Value {
    let mut variants: Vec<serde_json::Value> = kinds
        .kinds()
        .filter_map(|k| k.patch_schema())
        .map(|mut p| {
            p["additionalProperties"] = false.into();
            p
        })
        .collect();
    match variants.len() {
        1 => {
            let mut only = variants.remove(0);
            only["description"] = description;
            only
        }
        _ => serde_json::json!({"description": description, "anyOf": variants}),
    }
}

/// An object among a kind's options (a Franka arm's `placement`) becomes a
/// schema of its own, `{Kind}{Option}` (`FrankaPlacement`), referred to
/// where it is used: a union of inline objects inside an inline object is
/// what client generators do not read (openapi-python-client leaves the
/// whole kind out).
fn name_options_objects(schemas: &mut serde_json::Value) {
    use serde_json::Value;
    let pascal = |s: &str| -> String {
        s.split(['_', '-'])
            .map(|w| {
                let mut c = w.chars();
                c.next()
                    .map(|f| f.to_uppercase().chain(c).collect::<String>())
                    .unwrap_or_default()
            })
            .collect()
    };
    let mut named = serde_json::Map::new();
    for body in ["RobotIn", "RobotPatch"] {
        let union = ["oneOf", "anyOf"]
            .into_iter()
            .find(|u| schemas[body].get(*u).is_some());
        let variants: Vec<&mut Value> = match union {
            Some(u) => schemas[body][u]
                .as_array_mut()
                .map(|v| v.iter_mut().collect())
                .unwrap_or_default(),
            None => vec![&mut schemas[body]],
        };
        for variant in variants {
            // A registration names its kind; a change's options are named
            // after the body where they are not a registration's too.
            let owner = variant["properties"]["kind"]["enum"][0]
                .as_str()
                .unwrap_or(body)
                .to_owned();
            let Some(properties) = variant["properties"].as_object_mut() else {
                continue;
            };
            for (option, schema) in properties.iter_mut() {
                let members: Vec<&mut Value> = match schema.get_mut("oneOf") {
                    Some(Value::Array(m)) => m.iter_mut().collect(),
                    _ => vec![schema],
                };
                for member in members {
                    if member["type"] != "object" || member.get("properties").is_none() {
                        continue;
                    }
                    let name = named
                        .iter()
                        .find(|(_, v)| *v == member)
                        .map(|(k, _)| k.clone())
                        .unwrap_or_else(|| format!("{}{}", pascal(&owner), pascal(option)));
                    let reference =
                        serde_json::json!({"$ref": format!("#/components/schemas/{name}")});
                    named.insert(name, std::mem::replace(member, reference));
                }
            }
        }
    }
    if let Value::Object(all) = schemas {
        all.extend(named);
    }
}

pub async fn openapi() -> impl IntoResponse {
    Json(document())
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
    fn every_response_is_described_every_operation_tagged_and_every_code_listed() {
        let doc = super::document();
        let tags: Vec<&str> = super::TAGS.iter().map(|(t, _)| *t).collect();
        let mut operations = 0;
        for (path, item) in doc["paths"].as_object().unwrap() {
            for (method, op) in item.as_object().unwrap() {
                operations += 1;
                let tag = op["tags"][0].as_str().unwrap_or_default();
                assert!(tags.contains(&tag), "{method} {path}: tag {tag:?}");
                for (code, r) in op["responses"].as_object().unwrap() {
                    assert!(
                        r["description"].as_str().is_some_and(|d| !d.is_empty()),
                        "{method} {path} {code}: no description"
                    );
                }
                // Path parameters are the path's own.
                for p in op["parameters"].as_array().into_iter().flatten() {
                    if p["in"] == "path" {
                        let name = p["name"].as_str().unwrap();
                        assert!(
                            path.contains(&format!("{{{name}}}")),
                            "{method} {path}: {name}"
                        );
                    }
                }
            }
        }
        assert!(operations > 30, "{operations}");
        let codes = &doc["components"]["schemas"]["ErrorDetail"]["properties"]["code"]["enum"];
        for code in [
            "invalid",
            "trial_running",
            "stale",
            "method_not_allowed",
            "cross_origin",
        ] {
            assert!(codes.as_array().unwrap().contains(&code.into()), "{code}");
        }
        assert_eq!(
            doc["components"]["securitySchemes"]["bearer"]["scheme"],
            "bearer"
        );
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
