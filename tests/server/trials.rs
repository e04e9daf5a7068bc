//! Trials: obstacles, parameters, demonstrations and the push; limits and discarding; the gain decay; a start that fails; kill -9; undo.

use super::*;

#[test]
fn obstacles_parameters_demonstrations_and_the_operators_push() {
    let dir = Dir::new("ops");
    // Real time: a person demonstrates and pushes at their own pace (a
    // trial of a few seconds, long enough on a busy machine for the live
    // stream to reach the test while the trial runs).
    let server = serve(&dir.0.join("silc.db"), &[]);
    let a = server.addr.as_str();
    let (_, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "ops", "robot_id": 1, "preset": "teach-two-obstacles", "overrides": {"learning_rate_m_n": 0.06}}),
    );
    let id = s["id"].as_i64().unwrap();
    assert_eq!(s["scenario"]["learning_rate_m_n"], 0.06);
    let obstacles = s["obstacles"].as_array().unwrap();
    assert_eq!(obstacles.len(), 2);
    let oid = obstacles[1]["id"].as_i64().unwrap();

    // Move one, add one, remove one; a bad one is refused with its field.
    let (status, o) = patch(
        a,
        &format!("/api/v1/sessions/{id}/obstacles/{oid}"),
        &json!({"shape": {"center_m": [0.8, -0.01]}}),
    );
    assert_eq!(status, 200, "{o}");
    assert_eq!(o["shape"]["center_m"], json!([0.8, -0.01]));
    let (status, added) = post(
        a,
        &format!("/api/v1/sessions/{id}/obstacles"),
        &json!({"shape": {"kind": "circle", "center_m": [0.55, 0.0], "radius_m": 0.01}, "pass": "above"}),
    );
    assert_eq!(status, 201, "{added}");
    let (status, bad) = post(
        a,
        &format!("/api/v1/sessions/{id}/obstacles"),
        &json!({"shape": {"kind": "circle", "center_m": [0.55, 0.0], "radius_m": -1.0}, "pass": "above"}),
    );
    assert_eq!(status, 422, "{bad}");
    assert!(
        bad["error"]["field"].as_str().unwrap().contains("radius_m"),
        "{bad}"
    );
    let (status, _) = http(
        a,
        "DELETE",
        &format!("/api/v1/sessions/{id}/obstacles/{}", added["id"]),
        &[],
        b"",
    );
    assert_eq!(status, 204);
    let (_, list) = get(a, &format!("/api/v1/sessions/{id}/obstacles"));
    assert_eq!(list.as_array().unwrap().len(), 2);

    // Parameters: a bad patch changes nothing.
    let (status, e) = patch(
        a,
        &format!("/api/v1/sessions/{id}"),
        &json!({"overrides": {"impedance": {"mass_kg": 0.0}}}),
    );
    assert_eq!(status, 422, "{e}");
    let (status, s2) = patch(
        a,
        &format!("/api/v1/sessions/{id}"),
        &json!({"name": "renamed", "accept_threshold_n": 0.2}),
    );
    assert_eq!((status, s2["name"].as_str()), (200, Some("renamed")));
    assert_eq!(s2["scenario"]["impedance"]["mass_kg"], 1.0);

    // A demonstration: the robot follows; its path becomes the initial path.
    let (status, t) = post(
        a,
        &format!("/api/v1/sessions/{id}/trials"),
        &json!({"kind": "demonstration", "use_as_initial_path": true}),
    );
    assert_eq!(status, 202, "{t}");
    let t = wait_trial(a, id, 1);
    assert_eq!(
        (t["kind"].as_str(), t["status"].as_str()),
        (Some("demonstration"), Some("completed"))
    );
    let until = Instant::now() + Duration::from_secs(5);
    let s3 = loop {
        let (_, s3) = get(a, &format!("/api/v1/sessions/{id}"));
        if s3["scenario"]["initial_path_m"].is_array() {
            break s3;
        }
        assert!(
            Instant::now() < until,
            "the demonstration never became the initial path"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(s3["epoch"], 1);

    // The operator pushes the simulated robot through the live socket,
    // holding it as the page does (resent while held); should the stream
    // reach the test only after a trial's end, the next one is pushed (at
    // most three). Once the push shows, the operator stops the trial.
    let (mut ws, _) =
        tungstenite::connect(format!("ws://{a}/api/v1/sessions/{id}/live?rate_hz=1000")).unwrap();
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    }
    let push = |ws: &mut tungstenite::WebSocket<_>, v: Value| {
        ws.send(tungstenite::Message::Text(v.to_string().into()))
            .unwrap()
    };
    // Far over the limit: clamped to it (the simulation's 1000 N).
    let hold = json!({"type": "push", "force_n": [1e308], "mode": "replace"});
    let mut pushed_force = None;
    let mut errors = Vec::new();
    let mut trial = 1;
    while pushed_force.is_none() {
        trial += 1;
        assert!(trial <= 4, "the push never showed: {errors:?}");
        let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 202);
        let mut last_push: Option<Instant> = None;
        loop {
            let msg = ws.read().unwrap();
            let tungstenite::Message::Text(t) = msg else {
                continue;
            };
            let v: Value = serde_json::from_str(&t).unwrap();
            match v["type"].as_str().unwrap() {
                "trial_started" | "samples"
                    if v["trial"]["number"] == trial || v["trial"] == trial =>
                {
                    if last_push.is_none() {
                        // An unknown field: refused, naming it.
                        push(&mut ws, json!({"type": "push", "force": [1.0]}));
                    }
                    if last_push.is_none_or(|t| t.elapsed() >= Duration::from_millis(100)) {
                        push(&mut ws, hold.clone());
                        last_push = Some(Instant::now());
                    }
                    for s in v["samples"].as_array().into_iter().flatten() {
                        if s["f_n"].as_f64().unwrap() > 1.0 {
                            pushed_force = s["f_n"].as_f64();
                        }
                    }
                    if pushed_force.is_some() {
                        let stop = format!("/api/v1/sessions/{id}/trials/{trial}/stop");
                        let (status, _) = post(a, &stop, &json!({}));
                        assert!(matches!(status, 202 | 409), "stop: {status}");
                        break;
                    }
                }
                "error" => errors.push(v),
                "trial_ended" if v["trial"]["number"] == trial => break,
                _ => {}
            }
        }
        let _ = wait_trial(a, id, trial);
    }
    assert_eq!(
        pushed_force,
        Some(1000.0),
        "the push, clamped to the force limit"
    );
    // The unknown field was refused, naming it (the reply may come later).
    while !errors.iter().any(|e| e["error"]["code"] == "invalid") {
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        if v["type"] == "error" {
            errors.push(v);
        }
    }
    let invalid = errors
        .iter()
        .find(|e| e["error"]["code"] == "invalid")
        .unwrap();
    assert_eq!(invalid["error"]["field"], "force", "{invalid}");
    // A message over 4 KiB is answered with a close frame saying so (1009).
    push(&mut ws, json!({"type": "push", "note": "x".repeat(5000)}));
    let close = loop {
        match ws.read() {
            Ok(tungstenite::Message::Close(frame)) => break frame,
            Ok(_) => {}
            Err(e) => panic!("closed without a close frame: {e}"),
        }
    };
    let close = close.expect("a close frame with a code");
    assert_eq!(u16::from(close.code), 1009, "{close:?}");
    assert!(close.reason.contains("4096"), "{close:?}");

    // Archive, then no more trials; delete.
    let (status, s4) = patch(
        a,
        &format!("/api/v1/sessions/{id}"),
        &json!({"status": "archived"}),
    );
    assert_eq!((status, s4["status"].as_str()), (200, Some("archived")));
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 409);
    // Deleted against a version it no longer has: refused, kept.
    let (status, _) = http(
        a,
        "DELETE",
        &format!("/api/v1/sessions/{id}"),
        &[("If-Match", "\"v1\"")],
        b"",
    );
    assert_eq!(status, 412);
    let (status, _) = http(a, "DELETE", &format!("/api/v1/sessions/{id}"), &[], b"");
    assert_eq!(status, 204);
    assert_eq!(get(a, &format!("/api/v1/sessions/{id}")).0, 404);
}

#[test]
fn limits_belong_to_the_robot_and_the_latest_trial_can_be_discarded() {
    let dir = Dir::new("discard");
    let server = serve(
        &dir.0.join("silc.db"),
        &["--robot", "sim,arm", "--sim-time-scale", "max"],
    );
    let a = server.addr.as_str();
    let id_of = |kind: &str| robot_of_kind(a, kind);
    let (sim, arm) = (id_of("sim"), id_of("arm"));

    // No limits sent: the kind's. The arm is collaborative, its reference
    // rate limited; the ideal simulated robot has only runaway limits.
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "arm", "robot_id": arm, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{s}");
    assert_eq!(s["safety"]["force_n"]["value"], 40.0);
    assert_eq!(s["safety"]["reference_rate"]["speed_m_s"], 0.25);
    assert_eq!(s["safety_ceiling"], s["safety"]);
    let arm_session = s["id"].as_i64().unwrap();
    // A session may tighten one limit and keeps the rest...
    let (status, s) = patch(
        a,
        &format!("/api/v1/sessions/{arm_session}"),
        &json!({"safety": {"speed_m_s": {"value": 0.3}}}),
    );
    assert_eq!(status, 200, "{s}");
    assert_eq!(s["safety"]["speed_m_s"]["value"], 0.3);
    assert_eq!(s["safety"]["force_n"]["value"], 40.0);
    assert_eq!(s["limits_in_force"]["speed_m_s"]["value"], 0.3);
    // ...never loosen one: refused, naming it, nothing changed.
    for (body, field) in [
        (
            json!({"speed_m_s": {"value": 1000.0}}),
            "safety.speed_m_s.value",
        ),
        (
            json!({"force_n": {"action": "clamp"}}),
            "safety.force_n.action",
        ),
        (json!({"reference_rate": null}), "safety.reference_rate"),
        (
            json!({"reference_rate": {"accel_m_s2": 50.0}}),
            "safety.reference_rate.accel_m_s2",
        ),
    ] {
        let (status, e) = patch(
            a,
            &format!("/api/v1/sessions/{arm_session}"),
            &json!({ "safety": body }),
        );
        assert_eq!(status, 422, "{e}");
        assert_eq!(e["error"]["field"], field, "{e}");
    }
    let (_, s) = get(a, &format!("/api/v1/sessions/{arm_session}"));
    assert_eq!(s["safety"]["speed_m_s"]["value"], 0.3);
    let (status, e) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "loose", "robot_id": arm, "preset": "teach-one-obstacle",
                "safety": {"deviation_m": {"value": 10.0, "action": "abort"}}}),
    );
    assert_eq!(status, 422, "{e}");
    assert_eq!(e["error"]["field"], "safety.deviation_m.value");

    // The robustness options are session parameters like any other.
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "sim", "robot_id": sim, "preset": "teach-one-obstacle",
                "overrides": {"robustness": {"q_filter_m": 0.25}}}),
    );
    assert_eq!(status, 201, "{s}");
    assert_eq!(s["scenario"]["robustness"]["q_filter_m"], 0.25);
    assert_eq!(s["scenario"]["robustness"]["max_change_per_trial_m"], 0.04);
    let id = s["id"].as_i64().unwrap();
    let (status, e) = patch(
        a,
        &format!("/api/v1/sessions/{id}"),
        &json!({"overrides": {"robustness": {"force_deadband_n": -1.0}}}),
    );
    assert_eq!(status, 422, "{e}");
    assert_eq!(
        e["error"]["field"], "overrides.robustness.force_deadband_n",
        "{e}"
    );

    // Two trials; discard the second: it stays, marked, and the session's
    // profile is the first trial's again.
    for n in 1..=2 {
        let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 202, "{t}");
        assert_eq!(wait_trial(a, id, n)["status"], "completed");
    }
    let (status, e) = post(
        a,
        &format!("/api/v1/sessions/{id}/trials/1/discard"),
        &json!({}),
    );
    assert_eq!(status, 409, "only the latest: {e}");
    let (status, t) = post(
        a,
        &format!("/api/v1/sessions/{id}/trials/2/discard"),
        &json!({}),
    );
    assert_eq!(status, 200, "{t}");
    assert!(t["discarded_at"].is_string(), "{t}");
    assert_eq!(t["suggest_accept"], false);
    let (status, e) = post(
        a,
        &format!("/api/v1/sessions/{id}/trials/2/discard"),
        &json!({}),
    );
    assert_eq!(status, 409, "{e}");
    let (_, trials) = get(a, &format!("/api/v1/sessions/{id}/trials"));
    assert_eq!(trials.as_array().unwrap().len(), 2);
    // Accepting now takes the first trial's profile, node for node.
    let (status, accepted) = post(
        a,
        &format!("/api/v1/sessions/{id}/accept"),
        &json!({"name": "after discard"}),
    );
    assert_eq!(status, 201, "{accepted}");
    assert_eq!(accepted["trial_number"], 1, "{accepted}");
    let (_, first) = get(a, &format!("/api/v1/sessions/{id}/profiles/1"));
    assert_eq!(accepted["path"]["profiles"], first["profiles"]);
    let (_, second) = get(a, &format!("/api/v1/sessions/{id}/profiles/2"));
    assert_ne!(second["profiles"], first["profiles"]);
    // The next trial learns on from there and is trial 3.
    let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{t}");
    assert_eq!(t["number"], 3);
    wait_trial(a, id, 3);
    // Discarding the first now is refused: trial 3 counts.
    let (status, _) = post(
        a,
        &format!("/api/v1/sessions/{id}/trials/1/discard"),
        &json!({}),
    );
    assert_eq!(status, 409);
}

#[test]
fn a_session_learns_with_the_gain_decay_counted_across_trials_as_simulate_does() {
    // The server builds a learner per trial; the trials kept since the
    // learning began (its decay counts them) come from storage. Through
    // the decay's start the server's trials equal `silc simulate`'s (the
    // sensor noise off: the server's world draws it afresh each trial).
    let dir = Dir::new("decay");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, robots) = get(a, "/api/v1/robots");
    let robot = robots[0]["id"].as_i64().unwrap();
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "surface", "robot_id": robot, "preset": "surface-realistic",
                "overrides": {"force_noise_n": 0.0}}),
    );
    assert_eq!(status, 201, "{s}");
    assert_eq!(s["session"]["robustness"]["gain_decay_after_trials"], 5.0);
    let id = s["id"].as_i64().unwrap();
    let mut served = Vec::new();
    for n in 1..=7 {
        let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 202, "{t}");
        let t = wait_trial(a, id, n);
        assert_eq!(t["status"], "completed", "{t}");
        served.push(t["mean_abs_force_error_n"].as_f64().unwrap());
    }
    let config = dir.0.join("scenario.json");
    std::fs::write(&config, s["scenario"].to_string()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_silc"))
        .args(["simulate", "--iterations", "7", "--json", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    let direct: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|_| panic!("{}", String::from_utf8_lossy(&out.stderr)));
    let direct: Vec<f64> = direct["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["mean_abs_force_error_n"].as_f64().unwrap())
        .collect();
    for (x, y) in served.iter().zip(&direct) {
        assert!(
            (x - y).abs() <= 1e-9 * (1.0 + y),
            "{served:?} vs {direct:?}"
        );
    }
}

#[test]
fn a_failing_trial_start_leaves_the_robot_free() {
    let dir = Dir::new("claim");
    let db = dir.0.join("silc.db");
    let server = serve(&db, &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, robots) = get(a, "/api/v1/robots");
    let robot = robots[0]["id"].as_i64().unwrap();
    let (_, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "claim", "robot_id": robot, "preset": "surface-fd0"}),
    );
    let id = session["id"].as_i64().unwrap();
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202);
    assert_eq!(wait_trial(a, id, 1)["status"], "completed");
    // The learned profile is damaged behind the server's back: the next
    // start fails after the robot was claimed.
    let sql = format!(
        "UPDATE profiles SET profile = '\"not a profile\"' \
         WHERE trial_id IN (SELECT id FROM trials WHERE session_id = {id})"
    );
    assert!(damage(&db, &sql), "could not damage the stored profile");
    for _ in 0..3 {
        let (status, v) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 500, "{v}");
        let (_, robots) = get(a, "/api/v1/robots");
        assert_eq!(robots[0]["busy"], false, "the claim leaked: {robots}");
    }
    // Another session on the same robot still runs.
    let (_, other) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "next", "robot_id": robot, "preset": "surface-fd0"}),
    );
    let other = other["id"].as_i64().unwrap();
    let (status, v) = post(a, &format!("/api/v1/sessions/{other}/trials"), &json!({}));
    assert_eq!(status, 202, "{v}");
    assert_eq!(wait_trial(a, other, 1)["status"], "completed");
}

#[test]
fn kill_9_during_a_trial_leaves_it_interrupted_with_its_samples() {
    let dir = Dir::new("kill");
    let db = dir.0.join("silc.db");
    let mut server = serve(&db, &[]);
    let a = server.addr.clone();
    let (_, session) = post(
        &a,
        "/api/v1/sessions",
        &json!({"name": "k", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = session["id"].as_i64().unwrap();
    let (status, _) = post(&a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202);
    // Real time: a second into the 3.6 s trial.
    std::thread::sleep(Duration::from_millis(1200));
    server.child.kill().unwrap(); // SIGKILL
    server.child.wait().unwrap();
    let server = serve(&db, &[]);
    // On a station's file at once; on a fleet's database once the killed
    // server's lease of the robot has expired (10 s) and this one takes it.
    let t = wait_done(
        &server.addr,
        &format!("/api/v1/sessions/{id}/trials/1"),
        Duration::from_secs(20),
    );
    assert_eq!(t["status"], "interrupted", "{t}");
    let kept = t["samples"].as_i64().unwrap();
    // Batches are written at least every 250 ms.
    assert!(kept >= 500, "{kept}");
    let (_, samples) = get(
        &server.addr,
        &format!("/api/v1/sessions/{id}/trials/1/samples"),
    );
    assert_eq!(samples["count"].as_i64().unwrap(), kept);
    assert_eq!(
        samples["reference_m"].as_array().unwrap().len() as i64,
        kept
    );
}

#[test]
fn every_parameter_and_obstacle_change_can_be_undone_in_turn() {
    let dir = Dir::new("undo");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "undo", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = s["id"].as_i64().unwrap();
    let original = s.clone();
    let (status, e) = post(a, &format!("/api/v1/sessions/{id}/undo"), &json!({}));
    assert_eq!(status, 409, "nothing to undo yet: {e}");

    // λ, then an obstacle added, the preset's moved, the new one removed.
    let (status, _) = patch(
        a,
        &format!("/api/v1/sessions/{id}"),
        &json!({"overrides": {"learning_rate_m_n": 0.05}}),
    );
    assert_eq!(status, 200);
    // A rename is not a change of the parameters: not in the history, and
    // not taken back by an undo.
    let (status, _) = patch(
        a,
        &format!("/api/v1/sessions/{id}"),
        &json!({"name": "renamed"}),
    );
    assert_eq!(status, 200);
    let (status, added) = post(
        a,
        &format!("/api/v1/sessions/{id}/obstacles"),
        &json!({"shape": {"kind": "circle", "center_m": [0.55, 0.0], "radius_m": 0.01}, "pass": "above"}),
    );
    assert_eq!(status, 201, "{added}");
    let first = original["obstacles"][0]["id"].as_i64().unwrap();
    let (status, _) = patch(
        a,
        &format!("/api/v1/sessions/{id}/obstacles/{first}"),
        &json!({"shape": {"center_m": [0.75, 0.0]}}),
    );
    assert_eq!(status, 200);
    let added_id = added["id"].as_i64().unwrap();
    assert_eq!(
        delete(a, &format!("/api/v1/sessions/{id}/obstacles/{added_id}")),
        204
    );
    let (_, changes) = get(a, &format!("/api/v1/sessions/{id}/changes"));
    assert_eq!(changes.as_array().unwrap().len(), 4, "{changes}");

    // Undo, step by step, back to the session as created.
    let undo = || {
        let (status, u) = post(a, &format!("/api/v1/sessions/{id}/undo"), &json!({}));
        assert_eq!(status, 200, "{u}");
        u
    };
    let u = undo();
    assert!(u["undone"]["what"]["removed"].is_i64(), "{u}");
    assert_eq!(u["session"]["obstacles"].as_array().unwrap().len(), 2);
    let u = undo();
    assert!(u["undone"]["what"]["moved"].is_i64(), "{u}");
    assert_eq!(
        u["session"]["obstacles"][0]["shape"],
        original["obstacles"][0]["shape"]
    );
    let u = undo();
    assert!(u["undone"]["what"]["added"].is_i64(), "{u}");
    assert_eq!(u["session"]["obstacles"].as_array().unwrap().len(), 1);
    let u = undo();
    assert_eq!(u["undone"]["kind"], "parameters");
    assert_eq!(u["session"]["scenario"], original["scenario"]);
    assert_eq!(u["session"]["name"], "renamed", "{u}");
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/undo"), &json!({}));
    assert_eq!(status, 409);
    // Nor is an archive: an undo after it finds nothing, and the session
    // stays archived.
    let (status, _) = patch(
        a,
        &format!("/api/v1/sessions/{id}"),
        &json!({"status": "archived"}),
    );
    assert_eq!(status, 200);
    let (status, e) = post(a, &format!("/api/v1/sessions/{id}/undo"), &json!({}));
    assert_eq!(status, 409, "{e}");
    assert_eq!(
        get(a, &format!("/api/v1/sessions/{id}")).1["status"],
        "archived"
    );
    let (_, changes) = get(a, &format!("/api/v1/sessions/{id}/changes"));
    assert!(
        changes
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["undone"] == true),
        "{changes}"
    );
}

#[test]
fn a_trial_planned_past_the_speed_limit_is_refused_before_it_starts() {
    // A session whose pace would meet its speed limit: the trial would stop
    // at its first tick. Refused (409, saying which limit and what to do),
    // nothing stored; a slower pace starts and runs.
    let dir = Dir::new("speed-plan");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "fast", "robot_id": 1, "preset": "teach-one-obstacle",
                "safety": {"speed_m_s": {"value": 0.5}},
                "overrides": {"speed": {"kind": "constant", "speed_m_s": 0.5}}}),
    );
    assert_eq!(status, 201, "{s}");
    let id = s["id"].as_i64().unwrap();
    let (status, e) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 409, "{e}");
    assert_eq!(e["error"]["code"], "speed_above_limit", "{e}");
    let message = e["error"]["message"].as_str().unwrap();
    assert!(
        message.contains("0.500 m/s") && message.contains("safety.speed_m_s"),
        "{message}"
    );
    let (_, trials) = get(a, &format!("/api/v1/sessions/{id}/trials"));
    assert_eq!(trials.as_array().unwrap().len(), 0, "{trials}");
    let (status, s) = patch(
        a,
        &format!("/api/v1/sessions/{id}"),
        &json!({"overrides": {"speed": {"kind": "constant", "speed_m_s": 0.1}}}),
    );
    assert_eq!(status, 200, "{s}");
    let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{t}");
    // It runs (what the session learns on its way may meet the limit
    // later: that is the limit's to stop).
    let t = wait_trial(a, id, 1);
    assert!(t["samples"].as_i64().unwrap() > 1000, "{t}");
}

#[test]
fn a_trial_whose_end_the_database_refuses_is_not_left_running() {
    let dir = Dir::new("refused-end");
    let db = dir.0.join("silc.db");
    let server = serve(&db, &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let robot = get(a, "/api/v1/robots").1[0]["id"].as_i64().unwrap();
    let (_, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "refused", "robot_id": robot, "preset": "surface-fd0"}),
    );
    let id = session["id"].as_i64().unwrap();
    // Behind the server's back, the database refuses every completed end
    // (a fault no retry cures, unlike the database being down).
    let refuse = if database(&db).starts_with("postgres") {
        "CREATE FUNCTION refuse_end() RETURNS trigger LANGUAGE plpgsql AS \
         $$ BEGIN RAISE EXCEPTION 'refused by the test'; END $$; \
         CREATE TRIGGER refuse_end BEFORE UPDATE ON trials FOR EACH ROW \
         WHEN (NEW.status = 'completed') EXECUTE FUNCTION refuse_end();"
    } else {
        "CREATE TRIGGER refuse_end BEFORE UPDATE ON trials \
         WHEN NEW.status = 'completed' BEGIN SELECT RAISE(ABORT, 'refused by the test'); END;"
    };
    damage(&db, refuse);
    let (status, v) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{v}");
    let trial = wait_trial(a, id, 1);
    assert_eq!(trial["status"], "aborted", "{trial}");
    let reason = trial["abort_reason"].as_str().unwrap();
    assert!(
        reason.contains("could not be stored") && reason.contains("refused by the test"),
        "{reason}"
    );
    // Its samples are kept, and the robot is free for the next trial.
    let (_, samples) = get(a, &format!("/api/v1/sessions/{id}/trials/1/samples"));
    assert!(
        samples["count"].as_u64().is_some_and(|n| n > 100),
        "{samples}"
    );
    let (_, robots) = get(a, "/api/v1/robots");
    assert_eq!(robots[0]["busy"], false, "{robots}");
}
