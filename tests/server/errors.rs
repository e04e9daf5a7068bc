//! Errors: shapes, statuses, fields down to the leaf, nothing stored half-way.

use super::*;

#[test]
fn a_body_of_the_wrong_shape_names_its_field_down_to_the_leaf() {
    // Inside a tagged object (a robot's kind, a speed profile, an
    // environment, a function) and where a field is missing, too.
    let dir = Dir::new("shape");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "1"]);
    let a = server.addr.as_str();
    let (_, robots_before) = get(a, "/api/v1/robots");
    for (body, field) in [
        (json!({"name": "x"}), "kind"),
        (json!({"kind": "sim", "name": 7}), "name"),
        (
            json!({"kind": "franka", "name": "f", "address": 5}),
            "address",
        ),
        (
            json!({"kind": "bridge", "name": "b", "adress": "127.0.0.1:0"}),
            "adress",
        ),
        (
            json!({"kind": "franka", "name": "f", "address": "10.0.0.2",
                   "placement": {"translation_m": "here"}}),
            "placement.translation_m",
        ),
        (
            json!({"kind": "franka", "name": "f", "address": "10.0.0.2", "placement": {}}),
            "placement.translation_m",
        ),
        (
            json!({"kind": "franka", "name": "f", "address": "10.0.0.2",
                   "placement": {"translation_m": [0.5, 0.0], "rotation_rpy_rad": [0.0, 0.0, 0.0]}}),
            "placement.translation_m",
        ),
        (
            json!({"kind": "franka", "name": "f", "address": "10.0.0.2",
                   "placement": {"translation_m": [0.5, 0.0, 0.1]}}),
            "placement.rotation_rpy_rad",
        ),
        (
            json!({"kind": "franka", "name": "f", "address": "http://10.0.0.2"}),
            "address",
        ),
        (
            json!({"kind": "franka", "name": "f", "address": "256.1.1.1"}),
            "address",
        ),
    ] {
        let (status, e) = post(a, "/api/v1/robots", &body);
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (422, Some(field)),
            "{body}: {e}"
        );
    }
    let (_, robots) = get(a, "/api/v1/robots");
    assert_eq!(robots, robots_before, "nothing stored");
    let session = |overrides: Value| json!({"name": "x", "robot_id": 1, "preset": "surface-fd0", "overrides": overrides});
    for (body, field) in [
        (json!({"name": "x", "preset": "surface-fd0"}), "robot_id"),
        (
            json!({"name": "x", "robot_id": 1, "preset": "surface-fd0", "colour": "red"}),
            "colour",
        ),
        (session(json!({"lambda": 1})), "scenario.lambda"),
        (
            session(json!({"speed": {"kind": "linear", "a_m_s": "fast"}})),
            "scenario.speed.a_m_s",
        ),
        (
            session(json!({"speed": {"kind": "linear", "a_m_s": 0.1, "b": 1}})),
            "scenario.speed.b",
        ),
        (
            session(json!({"environment": {"stiffness_n_m": {"kind": "constant", "value": "q"}}})),
            "scenario.environment.stiffness_n_m.value",
        ),
        (
            session(json!({"desired_force_n": [{"kind": "constant", "value": [1]}]})),
            "scenario.desired_force_n[0].value",
        ),
    ] {
        let (status, e) = post(a, "/api/v1/sessions", &body);
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (422, Some(field)),
            "{body}: {e}"
        );
    }
    let (_, sessions) = get(a, "/api/v1/sessions");
    assert_eq!(sessions.as_array().unwrap().len(), 0, "nothing stored");
}

#[test]
fn bad_input_is_answered_with_the_right_status_and_nothing_is_stored() {
    let dir = Dir::new("bad");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "1"]);
    let a = server.addr.as_str();
    let json_h = [("Content-Type", "application/json")];
    // (what, body, headers, status, field named)
    type Case<'a> = (
        &'a str,
        Vec<u8>,
        &'a [(&'a str, &'a str)],
        u16,
        Option<&'a str>,
    );
    let cases: Vec<Case> = vec![
        ("malformed", b"{\"name\": ".to_vec(), &json_h, 400, None),
        ("NaN", b"{\"name\": \"x\", \"robot_id\": 1, \"preset\": \"teach-one-obstacle\", \"accept_threshold_n\": NaN}".to_vec(), &json_h, 400, None),
        ("infinity", b"{\"name\": \"x\", \"robot_id\": 1, \"preset\": \"teach-one-obstacle\", \"accept_threshold_n\": 1e999}".to_vec(), &json_h, 422, Some("accept_threshold_n")),
        ("wrong type", br#"{"name": "x", "robot_id": "one", "preset": "teach-one-obstacle"}"#.to_vec(), &json_h, 422, Some("robot_id")),
        ("unknown field", br#"{"name": "x", "robot_id": 1, "preset": "teach-one-obstacle", "colour": "red"}"#.to_vec(), &json_h, 422, None),
        ("negative lambda", br#"{"name": "x", "robot_id": 1, "preset": "teach-one-obstacle", "overrides": {"learning_rate_m_n": -0.1}}"#.to_vec(), &json_h, 422, Some("scenario.learning_rate_m_n")),
        ("unknown scenario field", br#"{"name": "x", "robot_id": 1, "preset": "teach-one-obstacle", "overrides": {"lambda": 1}}"#.to_vec(), &json_h, 422, Some("scenario")),
        ("unknown preset", br#"{"name": "x", "robot_id": 1, "preset": "nope"}"#.to_vec(), &json_h, 422, Some("preset")),
        ("no robot", br#"{"name": "x", "robot_id": 99, "preset": "teach-one-obstacle"}"#.to_vec(), &json_h, 422, Some("robot_id")),
        ("not json", b"name=x".to_vec(), &[("Content-Type", "application/x-www-form-urlencoded")], 415, None),
        ("oversized", {
            let mut b = b"{\"name\": \"".to_vec();
            b.extend(std::iter::repeat_n(b'x', 2 << 20));
            b.extend_from_slice(b"\"}");
            b
        }, &json_h, 413, None),
    ];
    for (name, body, headers, want, field) in cases {
        let (status, body) = http(a, "POST", "/api/v1/sessions", headers, &body);
        assert_eq!(status, want, "{name}: {}", String::from_utf8_lossy(&body));
        let v: Value =
            serde_json::from_slice(&body).unwrap_or_else(|_| panic!("{name}: the error shape"));
        assert!(
            v["error"]["code"].is_string() && v["error"]["message"].is_string(),
            "{name}: {v}"
        );
        if let Some(f) = field {
            assert!(
                v["error"]["field"]
                    .as_str()
                    .unwrap_or_default()
                    .starts_with(f),
                "{name}: {v}"
            );
        }
    }
    let (_, sessions) = get(a, "/api/v1/sessions");
    assert_eq!(sessions.as_array().unwrap().len(), 0, "nothing stored");

    // Not found, in the same shape.
    let (status, v) = get(a, "/api/v1/sessions/42");
    assert_eq!(
        (status, v["error"]["code"].as_str()),
        (404, Some("not_found"))
    );

    // Concurrent starts: one runs, the other is refused.
    let (_, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "c", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = s["id"].as_i64().unwrap();
    let path = format!("/api/v1/sessions/{id}/trials");
    let starts: Vec<_> = (0..4)
        .map(|_| {
            let (a, p) = (a.to_owned(), path.clone());
            std::thread::spawn(move || post(&a, &p, &json!({})).0)
        })
        .collect();
    let mut codes: Vec<u16> = starts.into_iter().map(|h| h.join().unwrap()).collect();
    codes.sort_unstable();
    assert_eq!(codes, [202, 409, 409, 409]);
    // While it runs: no obstacle changes; then stop it.
    let (status, _) = post(
        a,
        &format!("/api/v1/sessions/{id}/obstacles"),
        &json!({"shape": {"kind": "circle", "center_m": [0.6, 0.0], "radius_m": 0.02}, "pass": "below"}),
    );
    assert_eq!(status, 409);
    let (status, _) = post(
        a,
        &format!("/api/v1/sessions/{id}/trials/1/stop"),
        &json!({}),
    );
    assert_eq!(status, 202);
    let t = wait_trial(a, id, 1);
    assert_eq!(t["status"], "aborted");
    assert_eq!(t["abort_reason"], "stopped by the operator");
    let (_, trials) = get(a, &path);
    assert_eq!(
        trials.as_array().unwrap().len(),
        1,
        "the refused starts stored nothing"
    );
}

#[test]
fn every_error_of_the_api_has_the_json_shape() {
    let dir = Dir::new("shape");
    let server = serve(&dir.0.join("silc.db"), &[]);
    let a = server.addr.as_str();
    for (method, path, headers, body, status) in [
        // A path segment that does not parse.
        ("GET", "/api/v1/sessions/abc", vec![], &b""[..], 400),
        ("GET", "/api/v1/sessions/1/trials/-x", vec![], &b""[..], 400),
        // A method the route does not take.
        ("DELETE", "/api/v1/robots", vec![], &b""[..], 405),
        (
            "PUT",
            "/api/v1/sessions",
            vec![("Content-Type", "application/json")],
            &b"{}"[..],
            405,
        ),
        // Not JSON where JSON is read.
        (
            "POST",
            "/api/v1/sessions",
            vec![("Content-Type", "text/plain")],
            &b"{}"[..],
            415,
        ),
        // The live route without the WebSocket upgrade.
        ("GET", "/api/v1/sessions/1/live", vec![], &b""[..], 400),
        ("GET", "/api/v1/no/such/route", vec![], &b""[..], 404),
    ] {
        let (got, raw) = http(a, method, path, &headers, body);
        let v: Value = serde_json::from_slice(&raw).unwrap_or_else(|_| {
            panic!(
                "{method} {path}: not JSON: {}",
                String::from_utf8_lossy(&raw)
            )
        });
        assert_eq!(got, status, "{method} {path}: {v}");
        assert!(v["error"]["code"].is_string(), "{method} {path}: {v}");
        assert!(
            !v["error"]["message"].as_str().unwrap().is_empty(),
            "{method} {path}: {v}"
        );
    }
}

#[test]
fn a_body_the_api_gets_is_json_on_every_route() {
    // A page of any origin may send text/plain or a form without asking
    // first: no route takes one, also those that read no body.
    let dir = Dir::new("plain");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "p", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = s["id"].as_i64().unwrap();
    for path in [
        format!("/api/v1/sessions/{id}/reset"),
        format!("/api/v1/sessions/{id}/trials"),
        format!("/api/v1/sessions/{id}/undo"),
        "/api/v1/logout".to_owned(),
    ] {
        for ct in [
            "text/plain",
            "application/x-www-form-urlencoded",
            "multipart/form-data; boundary=x",
        ] {
            let (status, raw) = http(
                a,
                "POST",
                &path,
                &[("Content-Type", ct)],
                b"{\"kind\": \"learning\"}",
            );
            assert_eq!(
                status,
                415,
                "{path} {ct}: {}",
                String::from_utf8_lossy(&raw)
            );
        }
    }
    // Nothing started; without a body the same routes answer as they do.
    let (_, trials) = get(a, &format!("/api/v1/sessions/{id}/trials"));
    assert_eq!(trials.as_array().unwrap().len(), 0);
    let (status, _) = http(a, "POST", &format!("/api/v1/sessions/{id}/reset"), &[], b"");
    assert_eq!(status, 200);
}

#[test]
fn an_export_that_would_be_unbounded_is_refused_naming_the_field() {
    let dir = Dir::new("bounds");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let pid = accepted_path(a);
    for (query, field) in [
        // 31 PB of samples, as a fuzzer found: 0.4 m at 1 nm/s every µs.
        (
            "format=csv&max_velocity_m_s=1e-9&max_acceleration_m_s2=1&sample_period_s=1e-6",
            "max_velocity_m_s",
        ),
        // A plausible duration, far too many samples.
        (
            "format=csv&max_velocity_m_s=0.001&max_acceleration_m_s2=1&sample_period_s=1e-6",
            "sample_period_s",
        ),
        (
            "format=ros2-joint-trajectory&max_velocity_m_s=0.01&max_acceleration_m_s2=1&sample_period_s=0.0002",
            "sample_period_s",
        ),
    ] {
        let (status, body) = get(a, &format!("/api/v1/accepted-paths/{pid}/export?{query}"));
        assert_eq!(status, 422, "{query}: {body}");
        assert_eq!(body["error"]["field"], field, "{query}: {body}");
    }
    // The server is still there, and a sensible export still works.
    let (status, _) = http(
        a,
        "GET",
        &format!(
            "/api/v1/accepted-paths/{pid}/export?format=csv&max_velocity_m_s=0.25&max_acceleration_m_s2=1&sample_period_s=0.008"
        ),
        &[],
        b"",
    );
    assert_eq!(status, 200);
}
