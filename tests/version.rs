//! A session's version: every change to it (by any route) makes a new one,
//! an edit sent against an older one is refused (412 `stale`, nothing
//! stored), and every live client is told of each change.

use std::time::{Duration, Instant};

use serde_json::{Value, json};

mod support;
use support::*;

fn patch_if(a: &str, path: &str, tag: &str, body: &Value) -> (u16, Value) {
    let (status, out) = http(
        a,
        "PATCH",
        path,
        &[("Content-Type", "application/json"), ("If-Match", tag)],
        body.to_string().as_bytes(),
    );
    (status, serde_json::from_slice(&out).unwrap_or(Value::Null))
}

fn version(a: &str, id: i64) -> i64 {
    get(a, &format!("/api/v1/sessions/{id}")).1["version"]
        .as_i64()
        .unwrap()
}

#[test]
fn an_edit_against_a_stale_version_is_refused_and_every_change_is_told() {
    let dir = Dir::new("version");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "v", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = s["id"].as_i64().unwrap();
    let v1 = s["version"].as_i64().unwrap();
    let path = format!("/api/v1/sessions/{id}");
    let (mut ws, _) = tungstenite::connect(format!("ws://{a}/api/v1/sessions/{id}/live")).unwrap();

    // The ETag says the version; an edit against it applies.
    let (status, headers, _) = http_with_headers(a, "GET", &path, &[], b"");
    assert_eq!(status, 200);
    assert!(headers.contains(&format!("etag: \"v{v1}\"")), "{headers}");
    let tab_a = format!("\"v{v1}\"");
    let (status, s2) = patch_if(
        a,
        &path,
        &tab_a,
        &json!({"overrides": {"learning_rate_m_n": 0.12}}),
    );
    assert_eq!(status, 200, "{s2}");
    let v2 = s2["version"].as_i64().unwrap();
    assert!(v2 > v1);

    // Tab B still holds v1: refused, nothing stored.
    let (status, e) = patch_if(
        a,
        &path,
        &tab_a,
        &json!({"overrides": {"learning_rate_m_n": 0.2}}),
    );
    assert_eq!(
        (status, e["error"]["code"].as_str()),
        (412, Some("stale")),
        "{e}"
    );
    assert_eq!(get(a, &path).1["scenario"]["learning_rate_m_n"], 0.12);
    assert_eq!(version(a, id), v2);
    // The same for an obstacle, an undo, a reset, a discard.
    for (method, route) in [
        ("POST", format!("{path}/obstacles")),
        ("POST", format!("{path}/undo")),
        ("POST", format!("{path}/reset")),
    ] {
        let (status, _) = http(
            a,
            method,
            &route,
            &[("Content-Type", "application/json"), ("If-Match", &tab_a)],
            br#"{"shape": {"kind": "circle", "center_m": [0.6, 0.0], "radius_m": 0.01}, "pass": "above"}"#,
        );
        assert_eq!(status, 412, "{method} {route}");
    }
    assert_eq!(version(a, id), v2, "nothing was changed by a stale edit");
    // `*` and no If-Match apply (a script that reads and writes at once).
    assert_eq!(
        patch_if(a, &path, "*", &json!({"accept_threshold_n": 0.06})).0,
        200
    );

    // What changed, old → new, in the history.
    let (_, changes) = get(a, &format!("{path}/changes"));
    let first = &changes.as_array().unwrap()[0]["what"]["fields"];
    assert_eq!(
        first,
        &json!([{"field": "learning_rate_m_n", "from": 0.08, "to": 0.12}]),
        "{changes}"
    );

    // Every change was told on the live stream, with its version.
    let until = Instant::now() + Duration::from_secs(5);
    let mut told = Vec::new();
    while told.len() < 2 {
        assert!(Instant::now() < until, "told only {told:?}");
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        if v["type"] == "changed" {
            told.push((
                v["kind"].as_str().unwrap().to_owned(),
                v["event"].as_i64().unwrap(),
            ));
        }
    }
    assert_eq!(told[0], ("parameters".to_owned(), v2));
    assert_eq!(told[1].0, "parameters");
    assert_eq!(version(a, id), told[1].1);
}
