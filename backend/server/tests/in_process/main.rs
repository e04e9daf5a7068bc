//! The API's rules in-process, through the router (no server process, no
//! socket): validation and status codes, the error shape, query parameters
//! only as documented, pages of the lists that grow, `Location` on what a
//! request created, the document's bounds as the server's. What needs a
//! process (kill -9, a restart, the bridge, the fleet) is in `tests/`.

use std::sync::Arc;

use axum::body::Body;
use axum::http::{HeaderMap, Request, StatusCode, header};
use serde_json::{Value, json};
use silc_server::{Access, Server, ServerConfig};
use tower::ServiceExt;

mod bounds;
mod errors;
mod fields;
mod rules;

/// A server on a throwaway SQLite file with the simulated robot, its
/// router to send requests through; the file goes when it is dropped.
pub struct App {
    pub router: axum::Router,
    dir: std::path::PathBuf,
}

impl Drop for App {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// [`App`] whose simulated robot runs as fast as it can.
pub async fn app(name: &str) -> App {
    app_at(name, silc_robot::Pace::AsFastAsPossible).await
}

/// [`App`] whose simulated robot keeps `pace` (real time: a trial lasts
/// long enough to be stopped).
pub async fn app_at(name: &str, pace: silc_robot::Pace) -> App {
    app_with(name, pace, false).await
}

/// [`App`] that serves a UI too (a page of its own, in its folder's `ui`).
pub async fn app_with_ui(name: &str) -> App {
    app_with(name, silc_robot::Pace::AsFastAsPossible, true).await
}

async fn app_with(name: &str, pace: silc_robot::Pace, with_ui: bool) -> App {
    let dir = std::env::temp_dir().join(format!("silc-in-process-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let ui = dir.join("ui");
    if with_ui {
        std::fs::create_dir_all(&ui).unwrap();
        std::fs::write(ui.join("index.html"), "<!doctype html><title>silc</title>").unwrap();
    }
    let kinds = silc_server::kinds::registry(Default::default());
    let server = Server::start(ServerConfig {
        addr: "127.0.0.1:0".parse().unwrap(),
        db: silc_storage::Address::parse(dir.join("silc.db").to_str().unwrap()).unwrap(),
        cell: None,
        robots: vec![kinds.parse_cli("sim").unwrap()],
        token: None,
        pace,
        storage_outage_bound: std::time::Duration::from_secs(30),
        ui: None,
        urdf_dir: None,
        kinds,
    })
    .await
    .unwrap();
    let access = Access {
        token: None,
        loopback_only: true,
    };
    App {
        router: silc_server::router(
            Arc::clone(&server.state),
            access,
            with_ui.then_some(ui.as_path()),
        ),
        dir,
    }
}

/// `method path` with `headers` and the raw `body`: the status, the
/// headers and the body's bytes.
pub async fn raw(
    app: &App,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Vec<u8>,
) -> (StatusCode, HeaderMap, Vec<u8>) {
    let mut request = Request::builder()
        .method(method)
        .uri(path)
        .header(header::HOST, "127.0.0.1");
    for (k, v) in headers {
        request = request.header(*k, *v);
    }
    if !body.is_empty() {
        // As a client says it: the server tells a body by its length.
        request = request.header(header::CONTENT_LENGTH, body.len());
    }
    let response = app
        .router
        .clone()
        .oneshot(request.body(Body::from(body)).unwrap())
        .await
        .unwrap();
    let (parts, body) = response.into_parts();
    let bytes = axum::body::to_bytes(body, 1 << 26).await.unwrap();
    (parts.status, parts.headers, bytes.to_vec())
}

/// `method path` with a JSON `body` (or none): the status, the headers and
/// the body as JSON.
pub async fn send(
    app: &App,
    method: &str,
    path: &str,
    body: Option<Value>,
) -> (StatusCode, HeaderMap, Value) {
    let (headers, bytes): (&[(&str, &str)], Vec<u8>) = match &body {
        Some(b) => (
            &[("content-type", "application/json")],
            b.to_string().into_bytes(),
        ),
        None => (&[], Vec::new()),
    };
    let (status, headers, bytes) = raw(app, method, path, headers, bytes).await;
    let value = serde_json::from_slice(&bytes).unwrap_or(Value::Null);
    (status, headers, value)
}

/// `GET path`: the status and the body as JSON.
pub async fn get(app: &App, path: &str) -> (StatusCode, Value) {
    let (status, _, v) = send(app, "GET", path, None).await;
    (status, v)
}

/// `POST path` with a JSON body: the status and the answer as JSON.
pub async fn post(app: &App, path: &str, body: Value) -> (StatusCode, Value) {
    let (status, _, v) = send(app, "POST", path, Some(body)).await;
    (status, v)
}

/// Trial `n` of session `id` once it has ended.
pub async fn ended_trial(app: &App, id: i64, n: i64) -> Value {
    let path = format!("/api/v1/sessions/{id}/trials/{n}");
    for _ in 0..6000 {
        let (status, t) = get(app, &path).await;
        assert_eq!(status, StatusCode::OK, "{t}");
        if t["status"] != "running" {
            return t;
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    panic!("{path} never ended");
}

/// A path accepted after one trial of a new session: its id.
pub async fn accepted_path(app: &App) -> i64 {
    let (_, s) = post(
        app,
        "/api/v1/sessions",
        json!({"name": "to export", "robot_id": 1, "preset": "teach-one-obstacle"}),
    )
    .await;
    let id = s["id"].as_i64().unwrap();
    let (status, _) = post(app, &format!("/api/v1/sessions/{id}/trials"), json!({})).await;
    assert_eq!(status, StatusCode::ACCEPTED);
    assert_eq!(ended_trial(app, id, 1).await["status"], "completed");
    let (status, accepted) = post(app, &format!("/api/v1/sessions/{id}/accept"), json!({})).await;
    assert_eq!(status, StatusCode::CREATED, "{accepted}");
    accepted["id"].as_i64().unwrap()
}
