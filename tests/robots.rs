//! The robot is the unit of the live view: what it runs (in which session)
//! is said by `GET /robots` and on every session's live stream, and
//! `POST /robots/{id}/stop` stops it whatever session its trial is of.

use std::time::{Duration, Instant};

use serde_json::{Value, json};

mod support;
use support::*;

fn session(a: &str, name: &str, preset: &str) -> i64 {
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": name, "robot_id": 1, "preset": preset}),
    );
    assert_eq!(status, 201, "{s}");
    s["id"].as_i64().unwrap()
}

/// Reads `ws` until `pick` takes a message, for at most `within`.
fn read_until(
    ws: &mut tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>,
    within: Duration,
    mut pick: impl FnMut(&Value) -> bool,
) -> Value {
    let until = Instant::now() + within;
    loop {
        assert!(Instant::now() < until, "the message never came");
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        if pick(&v) {
            return v;
        }
    }
}

#[test]
fn stop_from_the_robot_ends_the_trial_of_another_session() {
    let dir = Dir::new("robot-stop");
    // Real time: the trial runs for seconds.
    let server = serve(&dir.0.join("silc.db"), &[]);
    let a = server.addr.as_str();
    let shown = session(a, "shown", "teach-one-obstacle");
    let other = session(a, "running elsewhere", "teach-two-obstacles");

    // Nothing runs: 409 naming the robot; an unknown robot is 404.
    let (status, e) = post(a, "/api/v1/robots/1/stop", &json!({}));
    assert_eq!(
        (status, e["error"]["code"].as_str()),
        (409, Some("not_running")),
        "{e}"
    );
    assert!(
        e["error"]["message"].as_str().unwrap().contains("sim"),
        "{e}"
    );
    assert_eq!(post(a, "/api/v1/robots/99/stop", &json!({})).0, 404);
    assert!(get(a, "/api/v1/robots/1").1["running"].is_null());

    // A page showing `shown` hears what the robot does in `other`.
    let (mut ws, _) =
        tungstenite::connect(format!("ws://{a}/api/v1/sessions/{shown}/live")).unwrap();
    let (status, t) = post(a, &format!("/api/v1/sessions/{other}/trials"), &json!({}));
    assert_eq!(status, 202, "{t}");
    let busy = read_until(&mut ws, Duration::from_secs(5), |v| v["type"] == "robot");
    assert_eq!(
        (
            &busy["robot_id"],
            &busy["session_id"],
            &busy["trial"],
            &busy["running"]
        ),
        (&json!(1), &json!(other), &json!(1), &json!(true)),
        "{busy}"
    );
    let (_, robot) = get(a, "/api/v1/robots/1");
    assert_eq!(
        robot["running"],
        json!({"session_id": other, "session_name": "running elsewhere", "trial": 1}),
        "{robot}"
    );
    // The shown session's own start is refused while the robot is busy.
    assert_eq!(
        post(a, &format!("/api/v1/sessions/{shown}/trials"), &json!({})).0,
        409
    );

    // Stop from the robot: the other session's trial ends, the robot holds.
    let asked = Instant::now();
    let (status, out) = post(a, "/api/v1/robots/1/stop", &json!({}));
    assert_eq!(status, 202, "{out}");
    assert_eq!(
        (&out["session_id"], &out["trial"]["number"]),
        (&json!(other), &json!(1))
    );
    let free = read_until(&mut ws, Duration::from_secs(5), |v| {
        v["type"] == "robot" && v["running"] == false
    });
    assert_eq!(free["session_id"], json!(other));
    let ended_in = asked.elapsed();
    assert!(ended_in < Duration::from_secs(1), "{ended_in:?}");
    let t = wait_trial(a, other, 1);
    assert_eq!(t["status"], "aborted");
    assert_eq!(t["abort_reason"], "stopped by the operator");
    assert!(get(a, "/api/v1/robots/1").1["running"].is_null());
    // Stopped once: nothing runs now.
    let (status, e) = post(a, "/api/v1/robots/1/stop", &json!({}));
    assert_eq!(
        (status, e["error"]["code"].as_str()),
        (409, Some("not_running"))
    );

    // The next trial starts, on either session.
    let (status, _) = post(a, &format!("/api/v1/sessions/{shown}/trials"), &json!({}));
    assert_eq!(status, 202);
    assert_eq!(
        post(a, "/api/v1/robots/1/stop", &json!({})).0,
        202,
        "the shown session's own trial stops the same way"
    );
    assert_eq!(wait_trial(a, shown, 1)["status"], "aborted");
}

#[test]
fn the_figures_are_the_learners_and_the_measured_one_is_beside_them() {
    let dir = Dir::new("robot-figures");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    // teach-realistic: the simulated sensor has a bias its tare removes.
    let id = session(a, "realistic", "teach-realistic");
    let mut learned = Vec::new();
    for n in 1..=5 {
        assert_eq!(
            post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({})).0,
            202
        );
        let t = wait_trial(a, id, n);
        assert_eq!(t["status"], "completed", "{t}");
        let headline = t["mean_abs_force_error_n"].as_f64().unwrap();
        let measured = t["measured_mean_abs_force_error_n"].as_f64().unwrap();
        // The bias is in the measured figure, not in the learner's (in
        // the first trials the person's push and the bias partly cancel).
        assert!(
            n < 3 || measured > headline + 0.2,
            "trial {n}: {measured} vs {headline}"
        );
        learned.push(headline);
        // The force before the simulated sensor, known only here: beside them.
        let truth = t["true_mean_abs_force_error_n"].as_f64().unwrap();
        assert!(
            truth > 0.0 && (truth - measured).abs() > 1e-6,
            "trial {n}: {t}"
        );

        // The headline is the mean of the samples' ef (what eq. 21 took).
        let (status, d) = get(a, &format!("/api/v1/sessions/{id}/trials/{n}/samples"));
        assert_eq!(status, 200);
        let ef: Vec<f64> = d["ef_n"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().expect("every sample has its ef"))
            .collect();
        let mean = ef.iter().map(|e| e.abs()).sum::<f64>() / ef.len() as f64;
        assert!(
            (mean - headline).abs() < 1e-9,
            "trial {n}: {mean} vs {headline}"
        );
    }
    // What the operator judges by falls as the learner learns.
    assert!(
        learned[4] < 0.2 * learned[0],
        "the learner's figure falls ≥ 80 % by trial 5: {learned:?}"
    );
    let (_, trials) = get(a, &format!("/api/v1/sessions/{id}/trials"));
    assert!(
        trials
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t["suggest_accept"] == true),
        "the accept suggestion comes: {learned:?}"
    );
}

#[test]
fn a_live_client_gets_every_sample_or_is_told_which_it_missed_and_a_trial_without_one_drops_none() {
    let dir = Dir::new("robot-live-all");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let id = session(a, "fast", "surface-fd0");
    // No client: nothing is dropped.
    assert_eq!(
        post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({})).0,
        202
    );
    let t = wait_trial(a, id, 1);
    assert_eq!(t["live_dropped"], 0, "{t}");
    // A client at the robot's full rate while the simulation runs as fast
    // as it can (about a hundred times real time here): what it does not
    // get, it is told of, with where to fetch it.
    let (mut ws, _) =
        tungstenite::connect(format!("ws://{a}/api/v1/sessions/{id}/live?rate_hz=100000")).unwrap();
    assert_eq!(
        post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({})).0,
        202
    );
    let mut got: Vec<f64> = Vec::new();
    let mut missed: Vec<(f64, f64)> = Vec::new();
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        assert!(Instant::now() < until, "the trial never ended");
        let tungstenite::Message::Text(text) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&text).unwrap();
        match v["type"].as_str().unwrap() {
            "samples" if v["trial"] == 2 => got.extend(
                v["samples"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|s| s["t_s"].as_f64().unwrap()),
            ),
            "lagged" => {
                assert_eq!(
                    v["samples_url"],
                    format!("/api/v1/sessions/{id}/trials/2/samples")
                );
                missed.push((
                    v["after_t_s"].as_f64().unwrap_or(f64::NEG_INFINITY),
                    v["before_t_s"].as_f64().unwrap(),
                ));
            }
            "trial_ended" if v["trial"]["number"] == 2 => break,
            _ => {}
        }
    }
    let t = wait_trial(a, id, 2);
    assert_eq!(
        t["live_dropped"], 0,
        "the server kept every batch for it: {t}"
    );
    assert!(got.windows(2).all(|w| w[1] > w[0]), "in order, none twice");
    // Every stored sample was sent, or lies where a `lagged` said.
    let (_, stored) = get(a, &format!("/api/v1/sessions/{id}/trials/2/samples"));
    let mut k = 0;
    for t in stored["t_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
    {
        while k < got.len() && got[k] < t - 1e-12 {
            k += 1;
        }
        let sent = k < got.len() && (got[k] - t).abs() <= 1e-12;
        let told = missed
            .iter()
            .any(|(after, before)| t > *after && t < *before);
        assert!(sent || told, "sample at {t} s neither sent nor said missed");
    }
    eprintln!(
        "{} of {} samples sent live, {} gaps said",
        got.len(),
        stored["count"],
        missed.len()
    );
}

#[test]
fn a_live_client_that_keeps_up_gets_every_sample() {
    let dir = Dir::new("robot-live-pace");
    // Five times real time: 5 000 samples a second to one client (a second
    // of the client's thread not scheduled, on a loaded machine, is still
    // within the stream's buffer).
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "5"]);
    let a = server.addr.as_str();
    let id = session(a, "paced", "teach-one-obstacle");
    let (mut ws, _) =
        tungstenite::connect(format!("ws://{a}/api/v1/sessions/{id}/live?rate_hz=100000")).unwrap();
    assert_eq!(
        post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({})).0,
        202
    );
    let (mut got, mut lagged) = (0usize, 0usize);
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        assert!(Instant::now() < until, "the trial never ended");
        let tungstenite::Message::Text(text) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&text).unwrap();
        match v["type"].as_str().unwrap() {
            "samples" => got += v["samples"].as_array().unwrap().len(),
            "lagged" => lagged += 1,
            "trial_ended" => break,
            _ => {}
        }
    }
    let t = wait_trial(a, id, 1);
    assert_eq!((t["live_dropped"].as_i64(), lagged), (Some(0), 0), "{t}");
    assert_eq!(got as i64, t["samples"].as_i64().unwrap(), "every sample");
}
