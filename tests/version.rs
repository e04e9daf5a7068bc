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

/// A session `name` of `teach-one-obstacle` on the simulated robot, as created.
fn one_obstacle(a: &str, name: &str) -> Value {
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": name, "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{s}");
    s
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
    let s = one_obstacle(a, "v");
    let id = s["id"].as_i64().unwrap();
    let v1 = s["version"].as_i64().unwrap();
    // Created, it says its version as a read does.
    let (status, headers, _) = http_with_headers(
        a,
        "POST",
        "/api/v1/sessions",
        &[("Content-Type", "application/json")],
        br#"{"name": "tagged", "robot_id": 1, "preset": "teach-one-obstacle"}"#,
    );
    assert_eq!(status, 201);
    assert!(headers.contains("etag: \"v"), "{headers}");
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
    // A trial's start and an accept made from the stale view too: no
    // trial runs with parameters its starter never saw.
    for route in [format!("{path}/trials"), format!("{path}/accept")] {
        let (status, e) = http(
            a,
            "POST",
            &route,
            &[("Content-Type", "application/json"), ("If-Match", &tab_a)],
            b"{}",
        );
        assert_eq!(status, 412, "{route}: {}", String::from_utf8_lossy(&e));
    }
    assert_eq!(
        get(a, &format!("{path}/trials")).1.as_array().map(Vec::len),
        Some(0),
        "no trial was started from the stale view"
    );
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

    // Two If-Match headers are one list: the current version among them applies.
    let current = format!("\"v{}\"", version(a, id));
    let (status, out) = http(
        a,
        "PATCH",
        &path,
        &[
            ("Content-Type", "application/json"),
            ("If-Match", &tab_a),
            ("If-Match", &current),
        ],
        br#"{"accept_threshold_n": 0.07}"#,
    );
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&out));
    // Started from the session as it is: it runs.
    let now = format!("\"v{}\"", version(a, id));
    let (status, t) = http(
        a,
        "POST",
        &format!("{path}/trials"),
        &[("Content-Type", "application/json"), ("If-Match", &now)],
        b"{}",
    );
    assert_eq!(status, 202, "{}", String::from_utf8_lossy(&t));
}

/// `n` requests at once, each made by `request(k)`: their statuses and
/// bodies, in `k`'s order.
fn at_once(n: usize, request: impl Fn(usize) -> (u16, Value) + Sync) -> Vec<(u16, Value)> {
    let barrier = std::sync::Barrier::new(n);
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..n)
            .map(|k| {
                let (barrier, request) = (&barrier, &request);
                scope.spawn(move || {
                    barrier.wait();
                    request(k)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

#[test]
fn edits_at_once_take_turns_and_none_is_lost() {
    let dir = Dir::new("version-at-once");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let s = one_obstacle(a, "at once");
    let id = s["id"].as_i64().unwrap();
    let path = format!("/api/v1/sessions/{id}");
    // Eight edits against one version: one is stored, seven are stale.
    let tag = format!("\"v{}\"", version(a, id));
    let out = at_once(8, |k| {
        patch_if(
            a,
            &path,
            &tag,
            &json!({"accept_threshold_n": 0.2 + k as f64 * 0.01}),
        )
    });
    let stored: Vec<_> = out.iter().filter(|(s, _)| *s == 200).collect();
    let stale = out
        .iter()
        .filter(|(s, e)| *s == 412 && e["error"]["code"] == "stale");
    assert_eq!((stored.len(), stale.count()), (1, 7), "{out:?}");
    let (_, now) = get(a, &path);
    assert_eq!(now["accept_threshold_n"], stored[0].1["accept_threshold_n"]);
    // Two edits of different fields at once, against no version: both kept.
    let out = at_once(2, |k| {
        let body = if k == 0 {
            json!({"overrides": {"learning_rate_m_n": 0.05}})
        } else {
            json!({"accept_threshold_n": 0.3})
        };
        patch(a, &path, &body)
    });
    assert!(out.iter().all(|(s, _)| *s == 200), "{out:?}");
    let (_, now) = get(a, &path);
    assert_eq!(
        (
            now["scenario"]["learning_rate_m_n"].as_f64(),
            now["accept_threshold_n"].as_f64()
        ),
        (Some(0.05), Some(0.3)),
        "{now}"
    );
    // A patch that changes nothing stores nothing.
    let v = version(a, id);
    for body in [
        json!({}),
        json!({"name": null}),
        json!({"accept_threshold_n": 0.3}),
        json!({"name": s["name"], "status": "active", "overrides": {"learning_rate_m_n": 0.05}}),
    ] {
        let (status, same) = patch(a, &path, &body);
        assert_eq!((status, same["version"].as_i64()), (200, Some(v)), "{body}");
    }
    // An obstacle moved to where it is, or patched with nothing, too.
    let obstacle = s["obstacles"][0].clone();
    let at = format!("{path}/obstacles/{}", obstacle["id"]);
    for body in [
        json!({}),
        json!({"pass": obstacle["pass"]}),
        json!({"shape": obstacle["shape"]}),
    ] {
        let (status, same) = patch(a, &at, &body);
        assert_eq!(status, 200, "{body}: {same}");
        assert_eq!(version(a, id), v, "{body}");
    }
    // Two undos at once: each takes back a change of its own.
    let out = at_once(2, |_| post(a, &format!("{path}/undo"), &json!({})));
    assert!(out.iter().all(|(s, _)| *s == 200), "{out:?}");
    assert_ne!(
        out[0].1["undone"]["id"], out[1].1["undone"]["id"],
        "{out:?}"
    );
    let (_, now) = get(a, &path);
    assert_eq!(
        now["scenario"]["learning_rate_m_n"],
        s["scenario"]["learning_rate_m_n"]
    );

    // A rename sent with a change of the parameters: the audit says both,
    // the history (what undo takes back) the parameters alone; the status
    // sent as it was is no change at all.
    let (status, _) = patch(
        a,
        &path,
        &json!({"name": "renamed", "status": "active", "overrides": {"learning_rate_m_n": 0.06}}),
    );
    assert_eq!(status, 200);
    let (_, changes) = get(a, &format!("{path}/changes"));
    let last = changes.as_array().unwrap().last().unwrap().clone();
    assert_eq!(last["what"]["changed"], json!(["scenario"]), "{last}");
    let (_, events) = get(
        a,
        &format!("/api/v1/events?session_id={id}&kind=parameters"),
    );
    let event = events
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == last["id"])
        .unwrap_or_else(|| panic!("{events}"));
    assert_eq!(
        event["detail"]["changed"],
        json!(["name", "scenario"]),
        "{event}"
    );
}

fn patch(a: &str, path: &str, body: &Value) -> (u16, Value) {
    let (status, out) = http(
        a,
        "PATCH",
        path,
        &[("Content-Type", "application/json")],
        body.to_string().as_bytes(),
    );
    (status, serde_json::from_slice(&out).unwrap_or(Value::Null))
}

/// An archive and a trial's start at once: one of them, never an archived
/// session with a trial running.
#[test]
fn an_archive_and_a_start_at_once_are_one_or_the_other() {
    let dir = Dir::new("version-archive-start");
    let server = serve(&dir.0.join("silc.db"), &[]);
    let a = server.addr.as_str();
    let s = one_obstacle(a, "archive or start");
    let id = s["id"].as_i64().unwrap();
    let path = format!("/api/v1/sessions/{id}");
    // Two starts at once: one runs, the other is told this session's runs.
    let out = at_once(2, |_| post(a, &format!("{path}/trials"), &json!({})));
    let mut statuses: Vec<u16> = out.iter().map(|(s, _)| *s).collect();
    statuses.sort_unstable();
    assert_eq!(statuses, [202, 409], "{out:?}");
    let (started, refused) = if out[0].0 == 202 {
        (&out[0].1, &out[1].1)
    } else {
        (&out[1].1, &out[0].1)
    };
    assert_eq!(refused["error"]["code"], "trial_running", "{refused}");
    let n = started["number"].as_i64().unwrap();
    assert_eq!(
        post(a, &format!("{path}/trials/{n}/stop"), &json!({})).0,
        202
    );
    wait_trial(a, id, n);
    for round in 0..6 {
        let out = at_once(2, |k| {
            if k == 0 {
                patch(a, &path, &json!({"status": "archived"}))
            } else {
                post(a, &format!("{path}/trials"), &json!({}))
            }
        });
        let (archived, started) = (out[0].0 == 200, out[1].0 == 202);
        assert!(archived != started, "round {round}: {out:?}");
        if started {
            assert_eq!(out[0].1["error"]["code"], "trial_running", "{out:?}");
            let n = out[1].1["number"].as_i64().unwrap();
            let stop = post(a, &format!("{path}/trials/{n}/stop"), &json!({}));
            assert_eq!(stop.0, 202, "{stop:?}");
            wait_trial(a, id, n);
        } else {
            assert_eq!(out[1].1["error"]["code"], "archived", "{out:?}");
            assert_eq!(patch(a, &path, &json!({"status": "active"})).0, 200);
        }
    }
}
