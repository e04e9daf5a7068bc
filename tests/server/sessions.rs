//! Sessions: a scripted session learns, is accepted and watched live; a
//! session on a real robot. Its exports: `export.rs`; what a session's
//! body may not be: in-process (`backend/server/tests/in_process/`).

use super::*;

#[test]
fn a_scripted_session_learns_accepts_and_is_watched_live() {
    let dir = Dir::new("script");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "10"]);
    let a = server.addr.as_str();
    let (status, robots) = get(a, "/api/v1/robots");
    assert_eq!(status, 200);
    let robot = robots[0]["id"].as_i64().unwrap();
    let (status, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "one obstacle", "robot_id": robot, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{session}");
    let id = session["id"].as_i64().unwrap();
    assert_eq!(session["obstacles"].as_array().unwrap().len(), 1);

    // Watch live from the start, at 50 samples a second.
    let (mut ws, _) =
        tungstenite::connect(format!("ws://{a}/api/v1/sessions/{id}/live?rate_hz=50")).unwrap();
    let watcher = std::thread::spawn(move || {
        let (mut started, mut ended, mut samples, mut last_t) = (0, 0, 0usize, f64::NEG_INFINITY);
        while ended < 5 {
            let msg = ws.read().unwrap();
            let tungstenite::Message::Text(t) = msg else {
                continue;
            };
            let v: Value = serde_json::from_str(&t).unwrap();
            match v["type"].as_str().unwrap() {
                "trial_started" => {
                    assert_eq!(v["kind"], "learning", "{v}");
                    started += 1;
                    last_t = f64::NEG_INFINITY;
                }
                "trial_ended" => ended += 1,
                // What the robot does, told to every session's clients.
                "robot" => {}
                "samples" => {
                    for s in v["samples"].as_array().unwrap() {
                        let t = s["t_s"].as_f64().unwrap();
                        // Decimated to 50 Hz: at least 20 ms apart.
                        assert!(t - last_t >= 0.02 - 1e-9, "{t} after {last_t}");
                        last_t = t;
                        samples += 1;
                    }
                }
                other => panic!("unexpected {other}"),
            }
        }
        (started, ended, samples)
    });

    let mut forces = Vec::new();
    for n in 1..=5 {
        let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 202, "{t}");
        assert_eq!(t["number"], n);
        let t = wait_trial(a, id, n);
        assert_eq!(t["status"], "completed", "{t}");
        forces.push(t["mean_abs_force_error_n"].as_f64().unwrap());
        assert!(t["samples"].as_i64().unwrap() > 1000);
    }
    assert!(forces[4] < 0.05 * forces[0], "the force falls: {forces:?}");
    let (_, trials) = get(a, &format!("/api/v1/sessions/{id}/trials"));
    assert_eq!(trials.as_array().unwrap().len(), 5);
    for key in [
        "mean_abs_force_error_n",
        "rms_force_error_n",
        "max_abs_force_error_n",
    ] {
        assert!(trials[0][key].as_f64().is_some(), "{key}");
    }

    // Samples as JSON and CSV, the same count.
    let (status, samples) = get(a, &format!("/api/v1/sessions/{id}/trials/1/samples"));
    assert_eq!(status, 200);
    let n = samples["count"].as_u64().unwrap() as usize;
    assert_eq!(n as i64, trials[0]["samples"].as_i64().unwrap());
    assert_eq!(samples["f_n"].as_array().unwrap().len(), n);
    assert_eq!(samples["t_s"][1], 0.001);
    let (status, csv) = http(
        a,
        "GET",
        &format!("/api/v1/sessions/{id}/trials/1/samples"),
        &[("Accept", "text/csv")],
        b"",
    );
    assert_eq!(status, 200);
    let csv = String::from_utf8(csv).unwrap();
    assert!(csv.starts_with("t_s,s_m,"));
    assert_eq!(csv.lines().count(), n + 1);

    // The profile after trial 5, accepted as version 1.
    let (status, profile) = get(a, &format!("/api/v1/sessions/{id}/profiles/5"));
    assert_eq!(status, 200);
    let values = profile["profiles"][0]["values"].as_array().unwrap();
    let peak = values
        .iter()
        .map(|v| v.as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!(
        peak > 0.05,
        "the learned path rises over the obstacle: {peak}"
    );
    let (status, e) = post(
        a,
        &format!("/api/v1/sessions/{id}/accept"),
        &json!({"name": "x".repeat(201)}),
    );
    assert_eq!((status, e["error"]["field"].as_str()), (422, Some("name")));
    let (status, accepted) = post(
        a,
        &format!("/api/v1/sessions/{id}/accept"),
        &json!({"name": "around the block", "comment": "five trials"}),
    );
    assert_eq!(status, 201, "{accepted}");
    assert_eq!(accepted["name"], "around the block");
    assert_eq!(accepted["comment"], "five trials");
    assert_eq!(
        (
            accepted["version"].as_i64(),
            accepted["trial_number"].as_i64()
        ),
        (Some(1), Some(5))
    );
    let (status, again) = get(a, &format!("/api/v1/accepted-paths/{}", accepted["id"]));
    assert_eq!(status, 200);
    assert_eq!(again["path"], accepted["path"]);
    // A retry is the version it made, not a second one.
    let accept = |body: Value| post(a, &format!("/api/v1/sessions/{id}/accept"), &body);
    let (status, retried) = accept(json!({"name": "around the block", "comment": "five trials"}));
    assert_eq!(
        (status, &retried["id"]),
        (200, &accepted["id"]),
        "{retried}"
    );
    let (_, list) = get(a, &format!("/api/v1/sessions/{id}/accepted-paths"));
    assert_eq!(list.as_array().unwrap().len(), 1);

    let (started, ended, samples) = watcher.join().unwrap();
    assert_eq!((started, ended), (5, 5));
    // About 3.6 s of trial at 50 Hz each.
    assert!(samples > 5 * 100, "{samples}");

    // A reset: the old trials stay, as history.
    let (status, s) = post(a, &format!("/api/v1/sessions/{id}/reset"), &json!({}));
    assert_eq!((status, s["epoch"].as_i64()), (200, Some(1)));
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/accept"), &json!({}));
    assert_eq!(status, 409, "nothing learned since the reset");

    // Its accepted path is the library's: the session is not deleted
    // (nor it with it), whatever If-Match; archived, it is kept.
    for headers in [vec![], vec![("If-Match", "*")]] {
        let (status, e) = http(
            a,
            "DELETE",
            &format!("/api/v1/sessions/{id}"),
            &headers,
            b"",
        );
        let e: Value = serde_json::from_slice(&e).unwrap();
        assert_eq!(
            (status, e["error"]["code"].as_str()),
            (409, Some("accepted_paths")),
            "{e}"
        );
    }
    assert_eq!(
        get(a, &format!("/api/v1/accepted-paths/{}", accepted["id"])).0,
        200
    );
    let (_, audit) = get(a, &format!("/api/v1/events?session_id={id}&kind=accept"));
    assert_eq!(audit.as_array().map(Vec::len), Some(1), "{audit}");

    let (status, doc) = get(a, "/api/v1/openapi.json");
    assert_eq!(status, 200);
    assert!(doc["openapi"].as_str().unwrap().starts_with('3'));
    assert!(doc["paths"]["/api/v1/sessions/{id}/trials"]["post"].is_object());
}

#[test]
fn a_session_on_a_real_robot_has_no_simulated_world() {
    let dir = Dir::new("model");
    let server = serve(
        &dir.0.join("silc.db"),
        &["--robot", "sim,bridge:127.0.0.1:0"],
    );
    let a = server.addr.as_str();
    let id_of = |kind: &str| robot_of_kind(a, kind);
    for preset in ["teach-one-obstacle", "surface-fd1", "teach-realistic"] {
        let (status, b) = post(
            a,
            "/api/v1/sessions",
            &json!({"name": "b", "robot_id": id_of("bridge"), "preset": preset}),
        );
        assert_eq!(status, 201, "{b}");
        assert!(b["world"].is_null(), "{b}");
        for doc in [&b["scenario"], &b["session"]] {
            for f in silc_sim::WORLD_FIELDS {
                assert!(doc.get(f).is_none(), "{preset}: {f} in {doc}");
            }
            assert!(doc["path"]["points"].is_array(), "{doc}");
            assert!(doc["learning_rate_m_n"].is_f64(), "{doc}");
        }
        // The preset's planned pace is the session's; it is what a driver is told.
        assert!(b["session"]["speed"]["kind"].is_string(), "{b}");
        let (status, s) = post(
            a,
            "/api/v1/sessions",
            &json!({"name": "s", "robot_id": id_of("sim"), "preset": preset}),
        );
        assert_eq!(status, 201, "{s}");
        assert!(s["world"]["environment"].is_object(), "{s}");
        assert!(s["scenario"]["environment"].is_object(), "{s}");
        assert!(s["session"].get("environment").is_none(), "{s}");
        // The model is the same whichever robot it runs on.
        assert_eq!(s["session"], b["session"], "{preset}");
    }
    let (_, b) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "b", "robot_id": id_of("bridge"), "preset": "surface-fd1"}),
    );
    let bid = b["id"].as_i64().unwrap();
    let at = format!("/api/v1/sessions/{bid}");
    // A world's field, on creation or as a change, names itself.
    for (field, value) in [
        ("seed", json!(3)),
        ("environment", json!({"kind": "surface"})),
        ("force_noise_n", json!(0.1)),
        (
            "speed",
            json!({"kind": "human_like", "nominal_m_s": 0.1, "seed": 1}),
        ),
    ] {
        let (status, e) = patch(a, &at, &json!({"overrides": {field: value}}));
        assert_eq!(status, 422, "{e}");
        assert_eq!(e["error"]["field"], format!("overrides.{field}"), "{e}");
        let (status, e) = post(
            a,
            "/api/v1/sessions",
            &json!({"name": "x", "robot_id": id_of("bridge"), "preset": "surface-fd1",
                    "overrides": {field: value}}),
        );
        assert_eq!(status, 422, "{e}");
        assert_eq!(e["error"]["field"], format!("overrides.{field}"), "{e}");
    }
    // The model's own fields change as on any robot, checked as the learner would.
    let (status, s) = patch(
        a,
        &at,
        &json!({"overrides": {"learning_rate_m_n": 0.2, "speed": {"kind": "constant", "speed_m_s": 0.08}}}),
    );
    assert_eq!(status, 200, "{s}");
    assert_eq!(s["session"]["learning_rate_m_n"], 0.2);
    assert_eq!(s["session"]["speed"]["speed_m_s"], 0.08);
    assert!(s["world"].is_null(), "{s}");
    let (status, e) = patch(a, &at, &json!({"overrides": {"learning_rate_m_n": -1}}));
    assert_eq!(status, 422, "{e}");
    assert_eq!(e["error"]["field"], "overrides.learning_rate_m_n", "{e}");
    let (status, e) = patch(a, &at, &json!({"overrides": {"grid_cell_m": 0}}));
    assert_eq!(status, 422, "{e}");
    assert_eq!(e["error"]["field"], "overrides.grid_cell_m", "{e}");
    // The change is undone like any other.
    let (status, u) = post(a, &format!("{at}/undo"), &json!({}));
    assert_eq!(status, 200, "{u}");
    assert_eq!(u["session"]["session"], b["session"], "{u}");
    // With no world and no trials, the lab has nothing to model it on.
    let (status, e) = post(a, &format!("{at}/sweeps"), &json!({}));
    assert_eq!(status, 409, "{e}");
    assert!(
        e["error"]["message"]
            .as_str()
            .unwrap()
            .contains("real robot"),
        "{e}"
    );
}

#[test]
fn an_archived_session_is_kept_as_it_is_until_it_is_made_active_again() {
    let dir = Dir::new("archived");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let robot = robot_of_kind(a, "sim");
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "done", "robot_id": robot, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{s}");
    let id = s["id"].as_i64().unwrap();
    let base = format!("/api/v1/sessions/{id}");
    let (status, v) = post(a, &format!("{base}/trials"), &json!({}));
    assert_eq!(status, 202, "{v}");
    assert_eq!(wait_trial(a, id, 1)["status"], "completed");
    let (status, archived) = patch(a, &base, &json!({"status": "archived"}));
    assert_eq!(
        (status, archived["status"].as_str()),
        (200, Some("archived"))
    );
    let obstacle = archived["obstacles"][0]["id"].as_i64().unwrap();
    let learning_rate = archived["scenario"]["learning_rate_m_n"].clone();
    // Whatever would change what it keeps is refused, naming why and how
    // to change it after all; nothing is stored.
    let obstacles = format!("{base}/obstacles");
    let one = format!("{obstacles}/{obstacle}");
    let circle = json!({"shape": {"kind": "circle", "center_m": [0.55, 0.0], "radius_m": 0.01}, "pass": "above"});
    let refused: Vec<(&str, String, Value)> = vec![
        (
            "PATCH",
            base.clone(),
            json!({"overrides": {"learning_rate_m_n": 0.05}}),
        ),
        ("PATCH", base.clone(), json!({"safety": {}})),
        ("PATCH", base.clone(), json!({"accept_threshold_n": 0.1})),
        ("POST", obstacles.clone(), circle),
        ("PATCH", one.clone(), json!({"pass": "below"})),
        ("DELETE", one.clone(), Value::Null),
        ("POST", format!("{base}/undo"), json!({})),
        ("POST", format!("{base}/reset"), json!({})),
        ("POST", format!("{base}/trials"), json!({})),
        ("POST", format!("{base}/trials/1/discard"), json!({})),
        ("POST", format!("{base}/accept"), json!({})),
        ("POST", format!("{base}/tuning"), json!({})),
        ("POST", format!("{base}/tuning/apply"), json!({})),
    ];
    for (method, path, body) in &refused {
        let bytes = if body.is_null() {
            Vec::new()
        } else {
            body.to_string().into_bytes()
        };
        let (status, e) = http(
            a,
            method,
            path,
            &[("Content-Type", "application/json")],
            &bytes,
        );
        let e: Value = serde_json::from_slice(&e).unwrap_or(Value::Null);
        assert_eq!(
            (status, e["error"]["code"].as_str()),
            (409, Some("archived")),
            "{method} {path}: {e}"
        );
        assert!(
            e["error"]["message"]
                .as_str()
                .unwrap()
                .contains("make it active again"),
            "{e}"
        );
    }
    let (_, kept) = get(a, &base);
    assert_eq!(kept["version"], archived["version"], "{kept}");
    assert_eq!(kept["scenario"]["learning_rate_m_n"], learning_rate);
    assert_eq!(kept["obstacles"], archived["obstacles"]);
    let (_, trials) = get(a, &format!("{base}/trials"));
    assert!(trials[0]["discarded_at"].is_null(), "{trials}");
    assert_eq!(get(a, &format!("{base}/accepted-paths")).1, json!([]));
    // Its name may change; and made active again, so may the rest, in
    // the same patch.
    let (status, renamed) = patch(a, &base, &json!({"name": "done, kept"}));
    assert_eq!(
        (status, renamed["status"].as_str()),
        (200, Some("archived"))
    );
    let (status, active) = patch(
        a,
        &base,
        &json!({"status": "active", "overrides": {"learning_rate_m_n": 0.05}}),
    );
    assert_eq!(status, 200, "{active}");
    assert_eq!(
        (
            active["status"].as_str(),
            active["scenario"]["learning_rate_m_n"].as_f64()
        ),
        (Some("active"), Some(0.05))
    );
    let (status, added) = post(
        a,
        &obstacles,
        &json!({"shape": {"kind": "circle", "center_m": [0.55, 0.0], "radius_m": 0.01}, "pass": "above"}),
    );
    assert_eq!(status, 201, "{added}");
}
