//! Errors: shapes, statuses, fields down to the leaf, nothing stored
//! half-way.

use super::*;

/// `(status, error.field)` of an answer.
pub(super) fn refusal(status: StatusCode, e: &Value) -> (u16, Option<&str>) {
    (status.as_u16(), e["error"]["field"].as_str())
}

#[tokio::test]
async fn a_body_of_the_wrong_shape_names_its_field_down_to_the_leaf() {
    // Inside a tagged object (a robot's kind, a speed profile, an
    // environment, a function) and where a field is missing, too.
    let app = app("shape").await;
    let (_, robots_before) = get(&app, "/api/v1/robots").await;
    let franka = |extra: Value| {
        let mut body = json!({"kind": "franka", "name": "f", "address": "10.0.0.2"});
        body.as_object_mut()
            .unwrap()
            .extend(extra.as_object().unwrap().clone());
        body
    };
    for (body, field) in [
        (json!({"name": "x"}), "kind"),
        (json!({"kind": "sim", "name": 7}), "name"),
        (franka(json!({"address": 5})), "address"),
        (
            json!({"kind": "bridge", "name": "b", "adress": "127.0.0.1:0"}),
            "adress",
        ),
        (
            franka(json!({"placement": {"translation_m": "here"}})),
            "placement.translation_m",
        ),
        (franka(json!({"placement": {}})), "placement.translation_m"),
        (
            franka(
                json!({"placement": {"translation_m": [0.5, 0.0], "rotation_rpy_rad": [0.0, 0.0, 0.0]}}),
            ),
            "placement.translation_m",
        ),
        (
            franka(json!({"placement": {"translation_m": [0.5, 0.0, 0.1]}})),
            "placement.rotation_rpy_rad",
        ),
        (franka(json!({"address": "http://10.0.0.2"})), "address"),
        (franka(json!({"address": "256.1.1.1"})), "address"),
    ] {
        let (status, e) = post(&app, "/api/v1/robots", body.clone()).await;
        assert_eq!(refusal(status, &e), (422, Some(field)), "{body}: {e}");
    }
    let (_, robots) = get(&app, "/api/v1/robots").await;
    assert_eq!(robots, robots_before, "nothing stored");
    let session = |overrides: Value| json!({"name": "x", "robot_id": 1, "preset": "surface-fd0", "overrides": overrides});
    for (body, field) in [
        (json!({"name": "x", "preset": "surface-fd0"}), "robot_id"),
        (
            json!({"name": "x", "robot_id": 1, "preset": "surface-fd0", "colour": "red"}),
            "colour",
        ),
        (session(json!({"lambda": 1})), "overrides.lambda"),
        (
            session(json!({"speed": {"kind": "linear", "a_m_s": "fast"}})),
            "overrides.speed.a_m_s",
        ),
        (
            session(json!({"speed": {"kind": "linear", "a_m_s": 0.1, "b": 1}})),
            "overrides.speed.b",
        ),
        (
            session(json!({"speed": {"kind": "human_like", "nominal_m_s": 0.1, "pace": 1}})),
            "overrides.speed.pace",
        ),
        (
            session(json!({"speed": {"kind": "walking"}})),
            "overrides.speed",
        ),
        (
            session(json!({"environment": {"stiffness_n_m": {"kind": "constant", "value": "q"}}})),
            "overrides.environment.stiffness_n_m.value",
        ),
        (
            session(json!({"desired_force_n": [{"kind": "constant", "value": [1]}]})),
            "overrides.desired_force_n[0].value",
        ),
    ] {
        let (status, e) = post(&app, "/api/v1/sessions", body.clone()).await;
        assert_eq!(refusal(status, &e), (422, Some(field)), "{body}: {e}");
    }
    let (_, sessions) = get(&app, "/api/v1/sessions").await;
    assert_eq!(sessions, json!([]), "nothing stored");
}

#[tokio::test]
async fn bad_input_is_answered_with_the_right_status_and_nothing_is_stored() {
    let app = app_at("bad", silc_robot::Pace::Scaled(1.0)).await;
    let json_h = [("content-type", "application/json")];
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
        ("negative lambda", br#"{"name": "x", "robot_id": 1, "preset": "teach-one-obstacle", "overrides": {"learning_rate_m_n": -0.1}}"#.to_vec(), &json_h, 422, Some("overrides.learning_rate_m_n")),
        ("unknown scenario field", br#"{"name": "x", "robot_id": 1, "preset": "teach-one-obstacle", "overrides": {"lambda": 1}}"#.to_vec(), &json_h, 422, Some("overrides.lambda")),
        ("unknown preset", br#"{"name": "x", "robot_id": 1, "preset": "nope"}"#.to_vec(), &json_h, 422, Some("preset")),
        ("no robot", br#"{"name": "x", "robot_id": 99, "preset": "teach-one-obstacle"}"#.to_vec(), &json_h, 422, Some("robot_id")),
        ("not json", b"name=x".to_vec(), &[("content-type", "application/x-www-form-urlencoded")], 415, None),
        ("oversized", {
            let mut b = b"{\"name\": \"".to_vec();
            b.extend(std::iter::repeat_n(b'x', 2 << 20));
            b.extend_from_slice(b"\"}");
            b
        }, &json_h, 413, None),
    ];
    for (name, body, headers, want, field) in cases {
        let (status, _, body) = raw(&app, "POST", "/api/v1/sessions", headers, body).await;
        assert_eq!(
            status.as_u16(),
            want,
            "{name}: {}",
            String::from_utf8_lossy(&body)
        );
        let v: Value =
            serde_json::from_slice(&body).unwrap_or_else(|_| panic!("{name}: the error shape"));
        assert!(
            v["error"]["code"].is_string() && v["error"]["message"].is_string(),
            "{name}: {v}"
        );
        if let Some(f) = field {
            let named = v["error"]["field"].as_str().unwrap_or_default();
            assert!(named.starts_with(f), "{name}: {v}");
        }
    }
    let (_, sessions) = get(&app, "/api/v1/sessions").await;
    assert_eq!(sessions, json!([]), "nothing stored");

    // Not found, in the same shape.
    let (status, v) = get(&app, "/api/v1/sessions/42").await;
    assert_eq!(
        (status, v["error"]["code"].as_str()),
        (StatusCode::NOT_FOUND, Some("not_found"))
    );

    // Concurrent starts: one runs, the others are refused, each its code.
    let (_, s) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "c", "robot_id": 1, "preset": "teach-one-obstacle"}),
    )
    .await;
    let id = s["id"].as_i64().unwrap();
    let path = format!("/api/v1/sessions/{id}/trials");
    let app = Arc::new(app);
    let starts: Vec<_> = (0..4)
        .map(|_| {
            let (app, path) = (Arc::clone(&app), path.clone());
            tokio::spawn(async move { post(&app, &path, json!({})).await })
        })
        .collect();
    let mut answers = Vec::new();
    for start in starts {
        let (status, v) = start.await.unwrap();
        answers.push((
            status.as_u16(),
            v["error"]["code"].as_str().map(str::to_owned),
        ));
    }
    answers.sort();
    assert_eq!(answers[0], (202, None), "{answers:?}");
    for refused in &answers[1..] {
        // The robot is taken, or the session's trial runs: each its code.
        let busy = matches!(refused.1.as_deref(), Some("robot_busy" | "trial_running"));
        assert!(refused.0 == 409 && busy, "{answers:?}");
    }
    // While it runs: no obstacle changes; then stop it.
    let (status, _) = post(
        &app,
        &format!("/api/v1/sessions/{id}/obstacles"),
        json!({"shape": {"kind": "circle", "center_m": [0.6, 0.0], "radius_m": 0.02}, "pass": "below"}),
    )
    .await;
    assert_eq!(status, StatusCode::CONFLICT);
    // The running trial counts the samples stored so far, wherever it is
    // read (its row says them at its end).
    let until = std::time::Instant::now() + std::time::Duration::from_secs(20);
    loop {
        let (_, t) = get(&app, &format!("{path}/1")).await;
        let (_, list) = get(&app, &path).await;
        let (_, stored) = get(&app, &format!("{path}/1/samples")).await;
        if t["samples"].as_i64() > Some(0) {
            assert_eq!(t["status"], "running", "{t}");
            assert!(list[0]["samples"].as_i64() > Some(0), "{list}");
            assert!(stored["count"].as_i64() > Some(0), "{stored}");
            break;
        }
        assert!(std::time::Instant::now() < until, "still no samples: {t}");
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
    let (status, _) = post(
        &app,
        &format!("/api/v1/sessions/{id}/trials/1/stop"),
        json!({}),
    )
    .await;
    assert_eq!(status, StatusCode::ACCEPTED);
    let t = ended_trial(&app, id, 1).await;
    assert_eq!(t["status"], "aborted");
    assert_eq!(t["abort_reason"], "stopped by the operator");
    let (_, trials) = get(&app, &path).await;
    assert_eq!(
        trials.as_array().unwrap().len(),
        1,
        "the refused starts stored nothing"
    );
}

#[tokio::test]
async fn every_error_of_the_api_has_the_json_shape() {
    let app = app("shape").await;
    let json_h: &[(&str, &str)] = &[("content-type", "application/json")];
    for (method, path, headers, body, status) in [
        // A path segment that does not parse.
        ("GET", "/api/v1/sessions/abc", &[][..], &b""[..], 400),
        ("GET", "/api/v1/sessions/1/trials/-x", &[], b"", 400),
        // A method the route does not take.
        ("DELETE", "/api/v1/robots", &[], b"", 405),
        ("PUT", "/api/v1/sessions", json_h, b"{}", 405),
        // Not JSON where JSON is read.
        (
            "POST",
            "/api/v1/sessions",
            &[("content-type", "text/plain")],
            b"{}",
            415,
        ),
        // The live route without the WebSocket upgrade.
        ("GET", "/api/v1/sessions/1/live", &[], b"", 426),
        ("GET", "/api/v1/no/such/route", &[], b"", 404),
    ] {
        let (got, _, bytes) = raw(&app, method, path, headers, body.to_vec()).await;
        let v: Value = serde_json::from_slice(&bytes).unwrap_or_else(|_| {
            panic!(
                "{method} {path}: not JSON: {}",
                String::from_utf8_lossy(&bytes)
            )
        });
        assert_eq!(got.as_u16(), status, "{method} {path}: {v}");
        assert!(v["error"]["code"].is_string(), "{method} {path}: {v}");
        assert!(
            !v["error"]["message"].as_str().unwrap().is_empty(),
            "{method} {path}: {v}"
        );
    }
}

/// A session of `teach-one-obstacle` on the simulated robot, as created.
pub(super) async fn one_obstacle(app: &App) -> Value {
    let (status, s) = post(
        app,
        "/api/v1/sessions",
        json!({"name": "p", "robot_id": 1, "preset": "teach-one-obstacle"}),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{s}");
    s
}

#[tokio::test]
async fn a_body_is_an_object_of_fields_each_given_once() {
    // A list would fill a struct's fields by their order; a key given
    // twice leaves which one was meant untold: both refused, nothing stored.
    let app = app("fields-once").await;
    let s = one_obstacle(&app).await;
    let id = s["id"].as_i64().unwrap();
    let json_type = [("content-type", "application/json")];
    for (method, path, body, field) in [
        (
            "PATCH",
            format!("/api/v1/sessions/{id}"),
            r#"["renamed", "archived", null, null, null]"#,
            "body",
        ),
        (
            "POST",
            format!("/api/v1/sessions/{id}/trials"),
            r#"["demonstration", false]"#,
            "body",
        ),
        (
            "POST",
            format!("/api/v1/sessions/{id}/trials"),
            r#"{"kind": "learning", "kind": "demonstration"}"#,
            "kind",
        ),
        (
            "PATCH",
            format!("/api/v1/sessions/{id}"),
            r#"{"overrides": {"impedance": {"mass_kg": 1, "mass_kg": 2}}}"#,
            "overrides.impedance.mass_kg",
        ),
        ("POST", format!("/api/v1/sessions/{id}/undo"), "[]", "body"),
        ("POST", format!("/api/v1/sessions/{id}/reset"), "[]", "body"),
        ("PATCH", "/api/v1/robots/1".to_owned(), "{}", "body"),
    ] {
        let (status, _, bytes) =
            raw(&app, method, &path, &json_type, body.as_bytes().to_vec()).await;
        let e: Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(
            refusal(status, &e),
            (422, Some(field)),
            "{method} {path} {body}: {e}"
        );
    }
    // Bytes that are not UTF-8 are no JSON (RFC 8259), in a value the
    // body's type reads or one it would not: malformed, not a field's fault.
    for body in [
        b"{\"name\": \"caf\xe9\"}".to_vec(),
        b"{\"name\": \"x\", \"unknown\": \"\xff\xfe\"}".to_vec(),
    ] {
        let (status, _, bytes) = raw(
            &app,
            "PATCH",
            &format!("/api/v1/sessions/{id}"),
            &json_type,
            body.clone(),
        )
        .await;
        let e: Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(status, StatusCode::BAD_REQUEST, "{e}");
        assert_eq!(e["error"]["code"], "malformed_json", "{e}");
    }
    let (_, trials) = get(&app, &format!("/api/v1/sessions/{id}/trials")).await;
    assert_eq!(trials, json!([]));
    let (_, now) = get(&app, &format!("/api/v1/sessions/{id}")).await;
    assert_eq!(
        (&now["name"], &now["status"], &now["version"]),
        (&s["name"], &s["status"], &s["version"])
    );
}

#[tokio::test]
async fn a_body_the_api_gets_is_json_on_every_route() {
    // A page of any origin may send text/plain or a form without asking
    // first: no route takes one, also those that read no body.
    let app = app("plain").await;
    let s = one_obstacle(&app).await;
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
            let body = b"{\"kind\": \"learning\"}".to_vec();
            let (status, _, bytes) = raw(&app, "POST", &path, &[("content-type", ct)], body).await;
            assert_eq!(
                status,
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "{path} {ct}: {}",
                String::from_utf8_lossy(&bytes)
            );
        }
    }
    // Nothing started; without a body the same routes answer as they do.
    let (_, trials) = get(&app, &format!("/api/v1/sessions/{id}/trials")).await;
    assert_eq!(trials, json!([]));
    // A media type is told in any case, with its parameters: JSON is JSON
    // on a route that reads a whole body, one that may take none, and one
    // that reads a change.
    for ct in ["APPLICATION/JSON", "Application/Json; charset=UTF-8"] {
        for (method, path, body) in [
            (
                "POST",
                format!("/api/v1/sessions/{id}/obstacles"),
                r#"{"shape": {"kind": "circle", "center_m": [0.6, 0.05], "radius_m": 0.01}, "pass": "above"}"#,
            ),
            ("POST", format!("/api/v1/sessions/{id}/reset"), "{}"),
            (
                "PATCH",
                format!("/api/v1/sessions/{id}"),
                r#"{"name": "shouted"}"#,
            ),
        ] {
            let (status, _, bytes) = raw(
                &app,
                method,
                &path,
                &[("content-type", ct)],
                body.as_bytes().to_vec(),
            )
            .await;
            assert!(
                status.is_success(),
                "{method} {path} as {ct}: {status} {}",
                String::from_utf8_lossy(&bytes)
            );
        }
    }
    // But a stop is taken whatever comes with it (it reads no body): here
    // the robot runs nothing, and says so.
    for ct in ["text/plain", "application/x-www-form-urlencoded"] {
        let (status, _, bytes) = raw(
            &app,
            "POST",
            "/api/v1/robots/1/stop",
            &[("content-type", ct)],
            b"stop".to_vec(),
        )
        .await;
        let e: Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(
            (status, e["error"]["code"].as_str()),
            (StatusCode::CONFLICT, Some("not_running")),
            "{ct}: {e}"
        );
    }
    let (status, _, _) = raw(
        &app,
        "POST",
        &format!("/api/v1/sessions/{id}/reset"),
        &[],
        Vec::new(),
    )
    .await;
    assert_eq!(status, StatusCode::OK);
}

#[tokio::test]
async fn an_export_that_would_be_unbounded_is_refused_naming_the_field() {
    let app = app("bounds").await;
    let pid = accepted_path(&app).await;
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
        let (status, body) = get(
            &app,
            &format!("/api/v1/accepted-paths/{pid}/export?{query}"),
        )
        .await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{query}: {body}");
        assert_eq!(body["error"]["field"], field, "{query}: {body}");
    }
    // A sensible export still works.
    let (status, _, _) = raw(
        &app,
        "GET",
        &format!(
            "/api/v1/accepted-paths/{pid}/export?format=csv&max_velocity_m_s=0.25&max_acceleration_m_s2=1&sample_period_s=0.008"
        ),
        &[],
        Vec::new(),
    )
    .await;
    assert_eq!(status, StatusCode::OK);
}

#[tokio::test]
async fn a_session_whose_path_leaves_its_own_workspace_is_refused() {
    let app = app("workspace").await;
    let far = json!({"workspace": {"min_m": [5.0, 5.0, 5.0], "max_m": [6.0, 6.0, 6.0]}});
    let (status, e) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "w", "robot_id": 1, "preset": "teach-one-obstacle", "safety": far}),
    )
    .await;
    assert_eq!(refusal(status, &e), (422, Some("safety.workspace")), "{e}");
    assert_eq!(
        get(&app, "/api/v1/sessions").await.1,
        json!([]),
        "nothing stored"
    );
    let (status, session) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "w", "robot_id": 1, "preset": "teach-one-obstacle"}),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{session}");
    let id = session["id"].as_i64().unwrap();
    let (status, _, e) = send(
        &app,
        "PATCH",
        &format!("/api/v1/sessions/{id}"),
        Some(json!({"safety": far})),
    )
    .await;
    assert_eq!(refusal(status, &e), (422, Some("safety.workspace")), "{e}");
    let (_, after) = get(&app, &format!("/api/v1/sessions/{id}")).await;
    assert_eq!(
        after["updated_at"], session["updated_at"],
        "nothing changed"
    );
}

#[tokio::test]
async fn robots_are_registered_with_their_kinds_own_fields_and_within_a_bound() {
    let app = app("robots").await;
    // A bridge robot without an address listens on loopback, a free port.
    let (status, r) = post(
        &app,
        "/api/v1/robots",
        json!({"name": "cell", "kind": "bridge"}),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{r}");
    let address = r["address"].as_str().unwrap();
    assert!(
        address.starts_with("127.0.0.1:") && !address.ends_with(":0"),
        "{r}"
    );
    // Only a bridge robot has an address; an unknown kind is named.
    let (status, e) = post(
        &app,
        "/api/v1/robots",
        json!({"name": "x", "kind": "sim", "address": "127.0.0.1:0"}),
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{e}");
    assert!(
        e["error"]["message"].as_str().unwrap().contains("address"),
        "{e}"
    );
    let (status, e) = post(&app, "/api/v1/robots", json!({"name": "x", "kind": "ur5"})).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{e}");
    // Names are text a person reads: no control characters (a NUL in a
    // bridge robot's name once took down the thread that listens for it).
    for name in ["a\u{0}b", "tab\there", "   "] {
        let (status, e) = post(
            &app,
            "/api/v1/robots",
            json!({"name": name, "kind": "bridge"}),
        )
        .await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{name:?}: {e}");
        assert_eq!(e["error"]["field"], "name", "{e}");
        let (status, e) = post(
            &app,
            "/api/v1/sessions",
            json!({"name": name, "robot_id": 1, "preset": "surface-fd0"}),
        )
        .await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{name:?}: {e}");
        assert_eq!(e["error"]["field"], "name", "{e}");
    }
    // A server holds every robot it registers for as long as it runs: there
    // is a bound, answered as a conflict with what it holds.
    let mut n = 2;
    loop {
        let (status, r) = post(
            &app,
            "/api/v1/robots",
            json!({"name": format!("sim-{n}"), "kind": "sim"}),
        )
        .await;
        if status == StatusCode::CONFLICT {
            assert!(
                r["error"]["message"].as_str().unwrap().contains("at most"),
                "{r}"
            );
            break;
        }
        assert_eq!(status, StatusCode::CREATED, "{r}");
        n += 1;
        assert!(n <= 1000, "no bound on robots");
    }
    assert_eq!(
        get(&app, "/api/v1/robots")
            .await
            .1
            .as_array()
            .unwrap()
            .len(),
        64
    );
}

#[tokio::test]
async fn an_export_with_a_bad_query_is_refused_naming_the_field() {
    let app = app("export-query").await;
    let pid = accepted_path(&app).await;
    for (query, field) in [
        ("format=pdf", "format"),
        (
            "format=json&max_velocity_m_s=-1&max_acceleration_m_s2=1&sample_period_s=0.01",
            "max_velocity_m_s",
        ),
        ("format=json&max_velocity_m_s=1", "max_velocity_m_s"),
        ("format=json&max_jerk_m_s3=5", "max_jerk_m_s3"),
        (
            "format=json&max_velocity_m_s=1&max_acceleration_m_s2=1&sample_period_s=0.01&max_jerk_m_s3=inf",
            "max_jerk_m_s3",
        ),
        ("format=json&colour=red", "colour"),
        ("format=ros2-joint-trajectory&x_m=0.5", "frame"),
        ("format=json&reach_m=0,-1,-1,0.7,1,1", "frame"),
        ("format=json&reach_m=1,2", "reach_m"),
        // Named as the query has them, not as the frame they make.
        ("format=json&x_m=nan", "x_m"),
        ("format=json&z_m=1e308", "z_m"),
        ("format=json&yaw_rad=inf", "yaw_rad"),
        // Each option of a URDF's arm named where it comes without one.
        ("format=ros2-joint-trajectory&start_rad=1,2,3", "start_rad"),
        (
            "format=ros2-joint-trajectory&orientation=normal",
            "orientation",
        ),
    ] {
        let (status, e) = get(
            &app,
            &format!("/api/v1/accepted-paths/{pid}/export?{query}"),
        )
        .await;
        assert_eq!(refusal(status, &e), (422, Some(field)), "{query}: {e}");
    }
}

/// A path under `/api` that is no route is the API's 404 in JSON, also
/// where the UI is served (whose page answers every other path): a script
/// that asks another version gets an error, not the UI's page.
#[tokio::test]
async fn a_path_under_the_api_that_is_no_route_is_a_json_404() {
    let with_ui = app_with_ui("api-404").await;
    for path in [
        "/api",
        "/api/",
        "/api/v2/sessions",
        "/api/v1/nope",
        "/api/v1",
    ] {
        let (status, headers, bytes) = raw(&with_ui, "GET", path, &[], Vec::new()).await;
        assert_eq!(status, StatusCode::NOT_FOUND, "{path}");
        assert!(
            headers[header::CONTENT_TYPE]
                .to_str()
                .unwrap()
                .starts_with("application/json"),
            "{path}: {headers:?}"
        );
        let e: Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(e["error"]["code"], "not_found", "{path}: {e}");
    }
    // Any other path is the UI's page (a link into it).
    let (status, _, bytes) = raw(&with_ui, "GET", "/library", &[], Vec::new()).await;
    assert_eq!(status, StatusCode::OK);
    assert!(String::from_utf8_lossy(&bytes).contains("<title>silc</title>"));
}
