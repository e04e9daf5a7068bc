//! The tuning lab: a sweep of a session.

use super::*;

#[test]
fn a_sweep_of_a_session_estimates_its_environment_and_recommends_a_learning_rate() {
    let dir = Dir::new("sweep");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "lab", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = s["id"].as_i64().unwrap();
    // Before any trial: the scenario's own environment.
    let small = json!({"variants": 40, "learning_rate_steps": 5, "speed_change_steps": 4,
                       "trials": 4, "backend": "cpu"});
    let (mut ws, _) = tungstenite::connect(format!("ws://{a}/api/v1/sessions/{id}/live")).unwrap();
    let (status, first) = post(a, &format!("/api/v1/sessions/{id}/sweeps"), &small);
    assert_eq!(status, 202, "{first}");
    assert_eq!(first["status"], "running");
    let done = wait_sweep(a, id, first["id"].as_i64().unwrap());
    assert_eq!(done["status"], "completed", "{done}");
    // The live clients heard how far it was, and its end.
    heard_progress(&mut ws, ("sweep", "sweep", &first["id"]), "completed");
    drop(ws);
    assert_eq!(done["result"]["environment"]["source"], "scenario");

    // Two trials along different paths: the estimate of this teacher.
    for n in 1..=2 {
        let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 202);
        assert_eq!(wait_trial(a, id, n)["status"], "completed");
    }
    let (status, second) = post(a, &format!("/api/v1/sessions/{id}/sweeps"), &small);
    assert_eq!(status, 202, "{second}");
    let sid = second["id"].as_i64().unwrap();
    let done = wait_sweep(a, id, sid);
    assert_eq!(done["status"], "completed", "{done}");
    assert_eq!(done["backend"], "cpu");
    assert_eq!(done["progress"], 1.0);
    let env = &done["result"]["environment"];
    assert_eq!(env["source"], "estimate", "{env}");
    assert_eq!(env["trials"], json!([2, 1]));
    assert!(
        env["summary"]["confident_fraction"].as_f64().unwrap() > 0.0,
        "{env}"
    );
    let report = &done["result"]["report"];
    assert_eq!(report["cells"].as_array().unwrap().len(), 20);
    assert_eq!(report["learning_rates_m_n"].as_array().unwrap().len(), 5);
    assert_eq!(report["trials"], 4);
    assert!(
        report["recommended"]["learning_rate_m_n"].as_f64().unwrap() > 0.0,
        "{report}"
    );
    assert_eq!(report["nominal"]["variant"]["learning_rate_m_n"], 0.08);
    // A row per variant (and the session's own) as CSV.
    let (status, csv) = get_bytes(a, &format!("/api/v1/sessions/{id}/sweeps/{sid}?format=csv"));
    assert_eq!(status, 200);
    let csv = String::from_utf8(csv).unwrap();
    assert!(csv.starts_with("variant,learning_rate_m_n,"));
    assert_eq!(csv.lines().count(), 42);
    let (_, all) = get(a, &format!("/api/v1/sessions/{id}/sweeps"));
    assert_eq!(all.as_array().unwrap().len(), 2);

    // One at a time.
    let (status, big) = post(
        a,
        &format!("/api/v1/sessions/{id}/sweeps"),
        &json!({"variants": 4000, "backend": "cpu"}),
    );
    assert_eq!(status, 202, "{big}");
    let (status, e) = post(a, &format!("/api/v1/sessions/{id}/sweeps"), &small);
    assert_eq!(
        (status, e["error"]["code"].as_str()),
        (409, Some("sweep_running")),
        "{e}"
    );
    // Nor is the session deleted under its running sweep (which would run
    // on for a row that is gone).
    assert_eq!(delete(a, &format!("/api/v1/sessions/{id}")), 409);
    assert_eq!(
        wait_sweep(a, id, big["id"].as_i64().unwrap())["status"],
        "completed"
    );

    // Bad requests name the field; nothing is stored.
    for (body, field) in [
        (json!({"variants": 1}), "variants"),
        (json!({"backend": "tpu"}), "backend"),
        (
            json!({"learning_rate_range_m_n": [1.0, -1.0]}),
            "learning_rate_range_m_n",
        ),
        (json!({"trials": 0}), "trials"),
        (json!({"colour": "red"}), "colour"),
    ] {
        let (status, e) = post(a, &format!("/api/v1/sessions/{id}/sweeps"), &body);
        assert_eq!(status, 422, "{body}: {e}");
        let f = e["error"]["field"].as_str().unwrap_or_default();
        assert!(f.contains(field), "{body}: {e}");
    }
    let (_, all) = get(a, &format!("/api/v1/sessions/{id}/sweeps"));
    assert_eq!(
        all.as_array().unwrap().len(),
        3,
        "nothing stored from refusals"
    );
    let (status, _) = post(a, "/api/v1/sessions/999/sweeps", &small);
    assert_eq!(status, 404);
    let (status, _) = get(a, &format!("/api/v1/sessions/{id}/sweeps/999"));
    assert_eq!(status, 404);
    let (status, e) = get(a, &format!("/api/v1/sessions/{id}/sweeps/{sid}?format=pdf"));
    assert_eq!(
        (status, e["error"]["field"].as_str()),
        (422, Some("format"))
    );
}
