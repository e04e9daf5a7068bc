//! `silc serve` end to end: a real server on port 0 with a real SQLite file,
//! spoken to over HTTP and the live WebSocket.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

mod support;
use support::*;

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
    let (_, list) = get(a, &format!("/api/v1/sessions/{id}/accepted-paths"));
    assert_eq!(list.as_array().unwrap().len(), 1);

    // Exports of the accepted path.
    let pid = accepted["id"].as_i64().unwrap();
    let (status, json) = get(
        a,
        &format!("/api/v1/accepted-paths/{pid}/export?format=json"),
    );
    assert_eq!(status, 200, "{json}");
    assert_eq!(json["format_version"], 1);
    assert_eq!(
        json["samples"].as_array().unwrap().len(),
        401,
        "one per 1 mm node"
    );
    let timed_q = "max_velocity_m_s=0.25&max_acceleration_m_s2=1.0&sample_period_s=0.008";
    let (status, timed) = get(
        a,
        &format!("/api/v1/accepted-paths/{pid}/export?format=json&{timed_q}&z_m=0.3"),
    );
    assert_eq!(status, 200, "{timed}");
    let ts = timed["samples"].as_array().unwrap();
    assert_eq!(ts[0]["t_s"], 0.0);
    assert_eq!(ts[0]["position_m"][2], 0.3);
    for pair in ts.windows(2) {
        let d: f64 = (0..3)
            .map(|k| {
                (pair[1]["position_m"][k].as_f64().unwrap()
                    - pair[0]["position_m"][k].as_f64().unwrap())
                .powi(2)
            })
            .sum::<f64>()
            .sqrt();
        assert!(d / 0.008 <= 0.25, "speed {}", d / 0.008);
    }
    // With a jerk limit: slower, and no third difference past it.
    let (status, smooth) = get(
        a,
        &format!("/api/v1/accepted-paths/{pid}/export?format=json&{timed_q}&max_jerk_m_s3=4"),
    );
    assert_eq!(status, 200, "{smooth}");
    let ss = smooth["samples"].as_array().unwrap();
    let t_end = |s: &[Value]| s.last().unwrap()["t_s"].as_f64().unwrap();
    assert!(t_end(ss) > t_end(ts), "the jerk limit costs time");
    let p: Vec<[f64; 3]> = ss[..ss.len() - 1]
        .iter()
        .map(|s| std::array::from_fn(|k| s["position_m"][k].as_f64().unwrap()))
        .collect();
    for w in p.windows(4) {
        let j = (0..3)
            .map(|k| (w[3][k] - 3.0 * w[2][k] + 3.0 * w[1][k] - w[0][k]).powi(2))
            .sum::<f64>()
            .sqrt()
            / 0.008f64.powi(3);
        assert!(j <= 4.0, "jerk {j}");
    }
    for (format, needle) in [
        ("csv", "t_s,s_m,x_m"),
        ("ros2-path", "poses:"),
        ("urscript", "def silc_path():"),
        ("ros2-joint-trajectory", "joint_names: [joint1, joint2]"),
    ] {
        let (status, body) = http(
            a,
            "GET",
            &format!("/api/v1/accepted-paths/{pid}/export?format={format}&{timed_q}"),
            &[],
            b"",
        );
        assert_eq!(status, 200);
        assert!(String::from_utf8_lossy(&body).contains(needle), "{format}");
    }
    // Import: the export becomes a new session's initial path, exactly.
    let (status, imported) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "imported", "robot_id": robot, "from_export": json}),
    );
    assert_eq!(status, 201, "{imported}");
    let table = imported["scenario"]["initial_path_m"][0]["points"]
        .as_array()
        .unwrap();
    let values = json["offsets"][0]["values"].as_array().unwrap();
    assert_eq!(table.len(), values.len());
    for (p, v) in table.iter().zip(values) {
        assert_eq!(&p[1], v, "node for node");
    }
    assert_eq!(imported["scenario"]["path"], json["nominal_path"]);
    let (status, e) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "bad", "robot_id": robot, "from_export": {"format": "x"}}),
    );
    assert_eq!(status, 422, "{e}");
    assert!(
        e["error"]["field"]
            .as_str()
            .unwrap()
            .starts_with("from_export"),
        "{e}"
    );
    // A joint trajectory for a six-joint arm from its URDF (POST).
    let urdf = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/urdf/six-joint-demo.urdf"
    ))
    .unwrap();
    let body = json!({"format": "ros2-joint-trajectory", "urdf": urdf, "end_joint": "j6", "x_m": -0.2, "z_m": 0.3,
                      "max_velocity_m_s": 0.25, "max_acceleration_m_s2": 1.0, "sample_period_s": 0.05});
    let (status, yaml) = http(
        a,
        "POST",
        &format!("/api/v1/accepted-paths/{pid}/export"),
        &[("Content-Type", "application/json")],
        body.to_string().as_bytes(),
    );
    let yaml = String::from_utf8_lossy(&yaml).to_string();
    assert_eq!(status, 200, "{yaml}");
    assert!(
        yaml.contains("joint_names: [j1, j2, j3, j4, j5, j6]"),
        "{yaml}"
    );
    let bad = json!({"format": "ros2-joint-trajectory", "urdf": "<robot", "end_joint": "j6"});
    let (status, e) = post(a, &format!("/api/v1/accepted-paths/{pid}/export"), &bad);
    assert_eq!(
        (status, e["error"]["field"].as_str()),
        (422, Some("urdf")),
        "{e}"
    );
    // A URDF the server has, by name (the repository's urdf/ folder).
    let (status, urdfs) = get(a, "/api/v1/urdfs");
    assert_eq!(status, 200);
    let arm = |name: &str| {
        urdfs
            .as_array()
            .unwrap()
            .iter()
            .find(|u| u["name"] == name)
            .unwrap_or_else(|| panic!("no {name} in {urdfs}"))
            .clone()
    };
    assert_eq!(arm("six-joint-demo")["joints"].as_array().unwrap().len(), 6);
    // The real arms ship with it; their default end is the tool, never a finger.
    assert_eq!(arm("panda")["joints"].as_array().unwrap().len(), 7);
    assert_eq!(arm("panda")["end_joint"], "panda_hand_tcp_joint");
    assert_eq!(arm("ur5")["end_joint"], "wrist_3_link-tool0_fixed_joint");
    assert!(
        arm("ur10")["links"]
            .as_array()
            .unwrap()
            .contains(&json!("tool0"))
    );
    let (status, named) = http(
        a,
        "GET",
        &format!(
            "/api/v1/accepted-paths/{pid}/export?format=ros2-joint-trajectory&urdf_name=six-joint-demo&x_m=-0.2&z_m=0.3"
        ),
        &[],
        b"",
    );
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&named));
    assert!(String::from_utf8_lossy(&named).contains("joint_names: [j1, j2, j3, j4, j5, j6]"));
    // The Panda from its ready posture (not the stretched zero, outside its
    // fourth joint's range), the path on a table in front of it; an end
    // link by its name.
    for end in ["", "&end_joint=panda_hand_tcp", "&end_joint=panda_link8"] {
        let (status, panda) = http(
            a,
            "GET",
            &format!(
                "/api/v1/accepted-paths/{pid}/export?format=ros2-joint-trajectory&urdf_name=panda&x_m=-0.2&z_m=0.3{end}"
            ),
            &[],
            b"",
        );
        let text = String::from_utf8_lossy(&panda);
        assert_eq!(status, 200, "{end}: {text}");
        assert!(
            text.contains("panda_joint7") && !text.contains("finger"),
            "{text}"
        );
    }
    for (query, field) in [
        ("urdf_name=../etc/passwd", "urdf_name"),
        ("urdf_name=ur5e", "urdf_name"),
        ("end_joint=j6", "end_joint"),
        ("urdf_name=six-joint-demo&end_joint=j9", "end_joint"),
    ] {
        let (status, e) = get(
            a,
            &format!("/api/v1/accepted-paths/{pid}/export?format=ros2-joint-trajectory&{query}"),
        );
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (422, Some(field)),
            "{query}: {e}"
        );
    }
    // The same from the command line, on the server's database.
    let out = Command::new(env!("CARGO_BIN_EXE_silc"))
        .args([
            "export",
            "--accepted-path",
            &pid.to_string(),
            "--format",
            "json",
            "--db",
        ])
        .arg(database(&dir.0.join("silc.db")))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cli: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(cli["samples"], json["samples"]);
    // Its errors name its flags; `--urdf` takes a file or a name in
    // --urdf-dir; an empty folder says so.
    let export = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_silc"))
            .args(["export", "--accepted-path", &pid.to_string(), "--db"])
            .arg(database(&dir.0.join("silc.db")))
            .args(extra)
            .output()
            .unwrap()
    };
    let empty = dir.0.join("no-urdfs");
    std::fs::create_dir_all(&empty).unwrap();
    for (extra, says) in [
        (vec!["--max-velocity-m-s", "1"], "--max-velocity-m-s"),
        (
            vec![
                "--format",
                "ros2-joint-trajectory",
                "--urdf",
                "ur5",
                "--urdf-dir",
                empty.to_str().unwrap(),
            ],
            "--urdf: no URDF named \"ur5\"; ",
        ),
        (
            vec![
                "--format",
                "ros2-joint-trajectory",
                "--urdf-name",
                "ur5",
                "--urdf-dir",
                empty.to_str().unwrap(),
            ],
            "holds no .urdf file",
        ),
        (
            vec![
                "--format",
                "ros2-joint-trajectory",
                "--translation-m",
                "0.5",
                "0",
                "0",
            ],
            "--translation-m",
        ),
    ] {
        let out = export(&extra);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && stderr.contains(says),
            "{extra:?}: {stderr}"
        );
        assert!(
            !stderr.contains("_m_s") && !stderr.contains("urdf_name"),
            "{stderr}"
        );
    }
    let out = export(&[
        "--format",
        "ros2-joint-trajectory",
        "--urdf",
        "six-joint-demo",
        "--translation-m",
        "-0.2",
        "0",
        "0.3",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Where the placement put the path, to check it is where one meant.
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(
        said.contains("x 0.300…0.700") && said.contains("z 0.300…0.300"),
        "{said}"
    );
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
    ] {
        let (status, e) = get(a, &format!("/api/v1/accepted-paths/{pid}/export?{query}"));
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (422, Some(field)),
            "{query}: {e}"
        );
    }

    let (started, ended, samples) = watcher.join().unwrap();
    assert_eq!((started, ended), (5, 5));
    // About 3.6 s of trial at 50 Hz each.
    assert!(samples > 5 * 100, "{samples}");

    // A reset: the old trials stay, as history.
    let (status, s) = post(a, &format!("/api/v1/sessions/{id}/reset"), &json!({}));
    assert_eq!((status, s["epoch"].as_i64()), (200, Some(1)));
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/accept"), &json!({}));
    assert_eq!(status, 409, "nothing learned since the reset");

    let (status, doc) = get(a, "/api/v1/openapi.json");
    assert_eq!(status, 200);
    assert!(doc["openapi"].as_str().unwrap().starts_with('3'));
    assert!(doc["paths"]["/api/v1/sessions/{id}/trials"]["post"].is_object());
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
    // server's lease of the robot has expired (5 s) and this one takes it.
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
fn a_bridge_robot_killed_mid_trial_aborts_the_trial_with_the_reason() {
    let dir = Dir::new("bridge");
    let server = serve(
        &dir.0.join("silc.db"),
        &["--robot", "sim,bridge:127.0.0.1:0"],
    );
    let a = server.addr.as_str();
    let (_, robots) = get(a, "/api/v1/robots");
    let bridge = robots
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["kind"] == "bridge")
        .unwrap()
        .clone();
    let listen = bridge["address"].as_str().unwrap().to_owned();
    let mut sim = Command::new(env!("CARGO_BIN_EXE_silc"))
        .args([
            "robot-sim",
            "--connect",
            &listen,
            "--scenario",
            "teach-one-obstacle",
        ])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let until = Instant::now() + Duration::from_secs(10);
    while get(a, "/api/v1/robots")
        .1
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["connected"] != true || r["kind"] != "bridge")
    {
        assert!(Instant::now() < until, "the driver never connected");
        std::thread::sleep(Duration::from_millis(50));
    }
    let (status, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "b", "robot_id": bridge["id"], "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{session}");
    // A bridge robot runs under the collaborative limits, rate limit and all.
    assert_eq!(
        session["limits_in_force"]["force_n"]["value"], 40.0,
        "{session}"
    );
    assert_eq!(
        session["limits_in_force"]["reference_rate"]["speed_m_s"], 0.25,
        "{session}"
    );
    let id = session["id"].as_i64().unwrap();
    let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{t}");
    // A real robot cannot be pushed from the browser.
    let (mut ws, _) = tungstenite::connect(format!("ws://{a}/api/v1/sessions/{id}/live")).unwrap();
    ws.send(tungstenite::Message::Text(
        json!({"type": "push", "force_n": [1.0]}).to_string().into(),
    ))
    .unwrap();
    loop {
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        if v["type"] == "error" {
            assert_eq!(v["error"]["code"], "refused", "{v}");
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    sim.kill().unwrap();
    sim.wait().unwrap();
    let t = wait_trial(a, id, 1);
    assert_eq!(t["status"], "aborted");
    assert!(
        t["abort_reason"].as_str().unwrap().starts_with("link lost"),
        "{t}"
    );
    assert!(t["samples"].as_i64().unwrap() > 100, "{t}");
    // The robot is free again, and says it has no driver.
    let (status, e) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 409, "{e}");
}

#[test]
fn robots_registered_through_the_api_are_opened_again_after_a_restart() {
    let dir = Dir::new("reopen");
    let db = dir.0.join("silc.db");
    let server = serve(&db, &["--robot", "sim"]);
    let a = server.addr.as_str();
    // An arm nobody answers for (it is registered all the same), placed;
    // a bridge robot on a free port; a second simulated robot.
    let placement = json!({"translation_m": [0.5, 0.1, 0.3], "rotation_rpy_rad": [0.0, 0.0, 0.2]});
    let (status, arm) = post(
        a,
        "/api/v1/robots",
        &json!({"kind": "franka", "name": "fr3", "address": "127.0.0.1:1",
                "placement": placement, "force_deadband_n": 0.5}),
    );
    assert_eq!(status, 201, "{arm}");
    assert_eq!(
        (&arm["placement"], &arm["force_deadband_n"]),
        (&placement, &json!(0.5))
    );
    // The same arm by another name is the same arm.
    let (status, e) = post(
        a,
        "/api/v1/robots",
        &json!({"kind": "franka", "name": "fr3-again", "address": "localhost:1"}),
    );
    assert_eq!(status, 409, "{e}");
    assert!(
        e["error"]["message"].as_str().unwrap().contains("\"fr3\""),
        "{e}"
    );
    // Loopback is one machine (a simulator's); "any address" is no arm's.
    for (address, answer) in [("[::1]:1", 409), ("127.0.0.2:1", 409), ("0.0.0.0:1", 422)] {
        let (status, e) = post(
            a,
            "/api/v1/robots",
            &json!({"kind": "franka", "name": "fr3-again", "address": address}),
        );
        assert_eq!(status, answer, "{address}: {e}");
    }
    let (status, bridge) = post(a, "/api/v1/robots", &json!({"kind": "bridge", "name": "b"}));
    assert_eq!(status, 201, "{bridge}");
    let listen = bridge["address"].as_str().unwrap().to_owned();
    let (status, sim) = post(a, "/api/v1/robots", &json!({"kind": "sim", "name": "s2"}));
    assert_eq!(status, 201, "{sim}");
    let (_, before) = get(a, "/api/v1/robots");
    drop(server);

    let server = serve(&db, &["--robot", "sim"]);
    let a = server.addr.as_str();
    let named = |name: &str| robot_named(a, name);
    // Each is this server's again (once the killed server's leases have
    // expired, in a fleet's database), as it was registered.
    let until = Instant::now() + Duration::from_secs(20);
    while ["fr3", "b", "s2"]
        .iter()
        .any(|n| named(n)["driven_here"] != true)
    {
        assert!(Instant::now() < until, "{}", get(a, "/api/v1/robots").1);
        std::thread::sleep(Duration::from_millis(200));
    }
    let arm = named("fr3");
    assert_eq!(
        (&arm["placement"], &arm["force_deadband_n"], &arm["address"]),
        (&placement, &json!(0.5), &json!("127.0.0.1:1"))
    );
    let until = Instant::now() + Duration::from_secs(10);
    while named("fr3")["status"].is_null() {
        assert!(
            Instant::now() < until,
            "the arm never says why it does not answer"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        named("fr3")["status"]
            .as_str()
            .unwrap()
            .contains("127.0.0.1:1"),
        "{}",
        named("fr3")
    );
    assert_eq!(named("b")["address"], json!(listen));
    TcpStream::connect(&listen).expect("the bridge robot listens where it did");
    let (_, after) = get(a, "/api/v1/robots");
    assert_eq!(
        after.as_array().unwrap().len(),
        before.as_array().unwrap().len()
    );
    // An arm placed wrongly is placed again (from its next trial on); a
    // bad change names its field and changes nothing; a simulated robot
    // has nothing of the sort.
    let fr3 = named("fr3")["id"].as_i64().unwrap();
    let patch = |id: i64, body: Value| {
        let (status, out) = http(
            a,
            "PATCH",
            &format!("/api/v1/robots/{id}"),
            &[("Content-Type", "application/json")],
            body.to_string().as_bytes(),
        );
        (status, serde_json::from_slice::<Value>(&out).unwrap())
    };
    for (body, field) in [
        (
            json!({"placement": {"translation_m": [0.5, 0.0, 0.3], "rotation_rpy_rad": [0.0, 0.0, 90.0]}}),
            "placement.rotation_rpy_rad[2]",
        ),
        (json!({"force_deadband_n": -1}), "force_deadband_n"),
        (json!({"force_deadband": 1}), "force_deadband"),
    ] {
        let (status, e) = patch(fr3, body.clone());
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (422, Some(field)),
            "{body}: {e}"
        );
    }
    assert_eq!(named("fr3")["placement"], placement, "nothing changed");
    let (status, e) = patch(
        named("s2")["id"].as_i64().unwrap(),
        json!({"force_deadband_n": 1}),
    );
    assert_eq!(
        (status, e["error"]["field"].as_str()),
        (422, Some("force_deadband_n")),
        "{e}"
    );
    let (status, arm) = patch(fr3, json!({"placement": null, "force_deadband_n": 0.4}));
    assert_eq!(status, 200, "{arm}");
    assert_eq!(
        (&arm["placement"], &arm["force_deadband_n"]),
        (&Value::Null, &json!(0.4))
    );
    let (status, again) = get(a, &format!("/api/v1/robots/{fr3}"));
    assert_eq!(
        (status, &again["force_deadband_n"]),
        (200, &json!(0.4)),
        "{again}"
    );

    // A trial on the second simulated robot starts.
    let (status, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "after", "robot_id": named("s2")["id"], "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{session}");
    let id = session["id"].as_i64().unwrap();
    let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{t}");
}

#[test]
fn a_session_whose_path_leaves_its_own_workspace_is_refused() {
    let dir = Dir::new("workspace");
    let server = serve(&dir.0.join("silc.db"), &["--robot", "sim"]);
    let a = server.addr.as_str();
    let far = json!({"workspace": {"min_m": [5.0, 5.0, 5.0], "max_m": [6.0, 6.0, 6.0]}});
    let (status, e) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "w", "robot_id": 1, "preset": "teach-one-obstacle", "safety": far}),
    );
    assert_eq!(
        (status, e["error"]["field"].as_str()),
        (422, Some("safety.workspace")),
        "{e}"
    );
    assert_eq!(get(a, "/api/v1/sessions").1, json!([]), "nothing stored");
    let (status, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "w", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{session}");
    let id = session["id"].as_i64().unwrap();
    let (status, e) = http(
        a,
        "PATCH",
        &format!("/api/v1/sessions/{id}"),
        &[("Content-Type", "application/json")],
        json!({"safety": far}).to_string().as_bytes(),
    );
    assert_eq!(status, 422, "{}", String::from_utf8_lossy(&e));
    assert!(String::from_utf8_lossy(&e).contains("safety.workspace"));
    let (_, after) = get(a, &format!("/api/v1/sessions/{id}"));
    assert_eq!(
        after["updated_at"], session["updated_at"],
        "nothing changed"
    );
}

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
fn a_token_guards_every_change_and_non_loopback_needs_one() {
    let dir = Dir::new("token");
    let out = Command::new(env!("CARGO_BIN_EXE_silc"))
        .args(["serve", "--addr", "0.0.0.0:0", "--db"])
        .arg(dir.0.join("a.db"))
        .env_remove("SILC_TOKEN")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("without a token"));

    let server = serve(&dir.0.join("b.db"), &["--token", "s3cret"]);
    let a = server.addr.as_str();
    let body = json!({"name": "t", "robot_id": 1, "preset": "teach-one-obstacle"}).to_string();
    let (status, _) = http(
        a,
        "POST",
        "/api/v1/sessions",
        &[("Content-Type", "application/json")],
        body.as_bytes(),
    );
    assert_eq!(status, 401);
    let (status, _) = http(
        a,
        "POST",
        "/api/v1/sessions",
        &[
            ("Content-Type", "application/json"),
            ("Authorization", "Bearer s3cret"),
        ],
        body.as_bytes(),
    );
    assert_eq!(status, 201);
    // With a token, reading needs it too.
    assert_eq!(get(a, "/api/v1/sessions").0, 401);
    let (status, _) = http(
        a,
        "GET",
        "/api/v1/sessions",
        &[("Authorization", "Bearer s3cret")],
        b"",
    );
    assert_eq!(status, 200);
}

#[test]
fn with_a_token_every_route_and_the_live_stream_refuse_without_it() {
    let dir = Dir::new("matrix");
    let server = serve(&dir.0.join("silc.db"), &["--token", "s3cret"]);
    let a = server.addr.as_str();
    let bearer = ("Authorization", "Bearer s3cret");
    let (status, _) = http(
        a,
        "POST",
        "/api/v1/sessions",
        &[("Content-Type", "application/json"), bearer],
        json!({"name": "t", "robot_id": 1, "preset": "surface-fd0"})
            .to_string()
            .as_bytes(),
    );
    assert_eq!(status, 201);
    // Every route the document lists, with its parameters filled in.
    let (status, raw) = http(a, "GET", "/api/v1/openapi.json", &[bearer], b"");
    assert_eq!(status, 200);
    let doc: Value = serde_json::from_slice(&raw).unwrap();
    let mut checked = 0;
    for (path, item) in doc["paths"].as_object().unwrap() {
        for method in item.as_object().unwrap().keys() {
            let concrete = path
                .replace("{id}", "1")
                .replace("{n}", "1")
                .replace("{oid}", "1")
                .replace("{sid}", "1")
                .replace("{pid}", "1");
            let m = method.to_uppercase();
            let (status, raw) = http(
                a,
                &m,
                &concrete,
                &[("Content-Type", "application/json")],
                b"{}",
            );
            if path == "/api/v1/login" {
                assert_ne!(status, 401, "the login itself is open");
                continue;
            }
            assert_eq!(status, 401, "{m} {path}: {}", String::from_utf8_lossy(&raw));
            let (status, _) = http(a, &m, &concrete, &[("Authorization", "Bearer wrong")], b"");
            assert_eq!(status, 401, "{m} {path} with a wrong token");
            checked += 1;
        }
    }
    assert!(checked >= 25, "{checked} routes checked");
    // The live stream too.
    let refused = tungstenite::connect(format!("ws://{a}/api/v1/sessions/1/live"));
    assert!(refused.is_err(), "the live stream opened without the token");
    // A browser logs in once; its cookie carries the token from then on.
    let (status, _) = post(a, "/api/v1/login", &json!({"token": "wrong"}));
    assert_eq!(status, 401);
    let mut s = TcpStream::connect(a).unwrap();
    let body = json!({"token": "s3cret"}).to_string();
    write!(
        s,
        "POST /api/v1/login HTTP/1.1\r\nHost: {a}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut answer = String::new();
    s.read_to_string(&mut answer).unwrap();
    assert!(answer.starts_with("HTTP/1.1 204"), "{answer}");
    let cookie = answer
        .lines()
        .find_map(|l| l.strip_prefix("set-cookie: "))
        .expect("a cookie");
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"),
        "{cookie}"
    );
    let pair = cookie.split(';').next().unwrap();
    let (status, _) = http(a, "GET", "/api/v1/sessions", &[("Cookie", pair)], b"");
    assert_eq!(status, 200);
    let mut req = tungstenite::client::IntoClientRequest::into_client_request(format!(
        "ws://{a}/api/v1/sessions/1/live"
    ))
    .unwrap();
    req.headers_mut().insert("Cookie", pair.parse().unwrap());
    assert!(
        tungstenite::connect(req).is_ok(),
        "the live stream with the cookie"
    );
    // The UI's files load without it (they show the login).
    let (status, _) = http(a, "GET", "/", &[], b"");
    assert_ne!(status, 401);
}

fn patch(addr: &str, path: &str, body: &Value) -> (u16, Value) {
    let (status, body) = http(
        addr,
        "PATCH",
        path,
        &[("Content-Type", "application/json")],
        body.to_string().as_bytes(),
    );
    (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
}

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

    // Archive, then no more trials; delete.
    let (status, s4) = patch(
        a,
        &format!("/api/v1/sessions/{id}"),
        &json!({"status": "archived"}),
    );
    assert_eq!((status, s4["status"].as_str()), (200, Some("archived")));
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 409);
    let (status, _) = http(a, "DELETE", &format!("/api/v1/sessions/{id}"), &[], b"");
    assert_eq!(status, 204);
    assert_eq!(get(a, &format!("/api/v1/sessions/{id}")).0, 404);
}

fn wait_sweep(addr: &str, session: i64, id: i64) -> Value {
    wait_done(
        addr,
        &format!("/api/v1/sessions/{session}/sweeps/{id}"),
        Duration::from_secs(120),
    )
}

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
    let (status, csv) = http(
        a,
        "GET",
        &format!("/api/v1/sessions/{id}/sweeps/{sid}?format=csv"),
        &[],
        b"",
    );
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

/// The keys of a JSON object, sorted.
fn keys(v: &Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

#[test]
fn one_sample_vocabulary_from_the_runner_to_storage_rest_and_the_live_stream() {
    let dir = Dir::new("vocabulary");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, robots) = get(a, "/api/v1/robots");
    let robot = robots[0]["id"].as_i64().unwrap();
    let (status, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "words", "robot_id": robot, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{session}");
    let id = session["id"].as_i64().unwrap();
    let (mut ws, _) = tungstenite::connect(format!("ws://{a}/api/v1/sessions/{id}/live")).unwrap();
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202);
    let live = loop {
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        if v["type"] == "samples" {
            break v["samples"][0].clone();
        }
    };
    wait_trial(a, id, 1);

    // Stored and served as columns, as CSV, and streamed live: one set of
    // names, the one the OpenAPI document gives the Sample schema.
    let (_, columns) = get(a, &format!("/api/v1/sessions/{id}/trials/1/samples"));
    let mut rest: Vec<String> = keys(&columns)
        .into_iter()
        .filter(|k| k != "count")
        .collect();
    rest.sort();
    let (_, csv) = http(
        a,
        "GET",
        &format!("/api/v1/sessions/{id}/trials/1/samples"),
        &[("Accept", "text/csv")],
        b"",
    );
    let csv = String::from_utf8(csv).unwrap();
    let mut header: Vec<String> = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    header.sort();
    let (_, doc) = get(a, "/api/v1/openapi.json");
    let documented = keys(&doc["components"]["schemas"]["Sample"]["properties"]);
    assert_eq!(keys(&live), rest, "live against REST");
    assert_eq!(header, rest, "CSV against JSON");
    assert_eq!(documented, rest, "the document against the data");
    // And the same numbers: the first live sample is the first stored one.
    for k in &rest {
        assert_eq!(live[k], columns[k][0], "{k}");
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

/// Runs `sql` on the database behind the server's back.
fn damage(db: &Path, sql: &str) -> bool {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let address = database(db);
    runtime.block_on(async {
        use sqlx::ConnectOptions;
        let sql = sqlx::AssertSqlSafe(sql.to_owned());
        if address.starts_with("postgres") {
            let Ok(options) = address.parse::<sqlx::postgres::PgConnectOptions>() else {
                return false;
            };
            let Ok(mut c) = options.connect().await else {
                return false;
            };
            return sqlx::raw_sql(sql)
                .execute(&mut c)
                .await
                .is_ok_and(|r| r.rows_affected() > 0);
        }
        let Ok(mut c) = sqlx::sqlite::SqliteConnectOptions::new()
            .filename(db)
            .connect()
            .await
        else {
            return false;
        };
        sqlx::raw_sql(sql)
            .execute(&mut c)
            .await
            .is_ok_and(|r| r.rows_affected() > 0)
    })
}

/// A session with one trial run and its path accepted; returns the accepted
/// path's id.
fn accepted_path(a: &str) -> i64 {
    let (_, robots) = get(a, "/api/v1/robots");
    let robot = robots[0]["id"].as_i64().unwrap();
    let (_, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "to export", "robot_id": robot, "preset": "teach-one-obstacle"}),
    );
    let id = session["id"].as_i64().unwrap();
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202);
    assert_eq!(wait_trial(a, id, 1)["status"], "completed");
    let (status, accepted) = post(a, &format!("/api/v1/sessions/{id}/accept"), &json!({}));
    assert_eq!(status, 201, "{accepted}");
    accepted["id"].as_i64().unwrap()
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

#[test]
fn a_robot_whose_address_cannot_be_bound_is_not_stored() {
    let dir = Dir::new("half");
    let db = dir.0.join("silc.db");
    {
        let server = serve(&db, &["--robot", "bridge:127.0.0.1:0"]);
        let a = server.addr.as_str();
        // 0.0.0.0: off loopback, refused without a token.
        for address in [
            "not an address",
            "203.0.113.1:1",
            "127.0.0.1:99999",
            "0.0.0.0:0",
        ] {
            let (status, body) = post(
                a,
                "/api/v1/robots",
                &json!({"name": "cell-2", "kind": "bridge", "address": address}),
            );
            assert_eq!(status, 422, "{address}: {body}");
            assert_eq!(body["error"]["field"], "address");
            let (_, robots) = get(a, "/api/v1/robots");
            assert!(
                robots
                    .as_array()
                    .unwrap()
                    .iter()
                    .all(|r| r["name"] != "cell-2"),
                "{address} left a robot row: {robots}"
            );
        }
        // The same name with a good address works.
        let (status, body) = post(
            a,
            "/api/v1/robots",
            &json!({"name": "cell-2", "kind": "bridge", "address": "127.0.0.1:0"}),
        );
        assert_eq!(status, 201, "{body}");
    }
    // The same database, the bridge listening elsewhere: the server starts,
    // and the robot keeps its id with the new address.
    let server = serve(&db, &["--robot", "bridge:localhost:0"]);
    let (_, robots) = get(&server.addr, "/api/v1/robots");
    let bridge = robots
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == "bridge-1")
        .cloned()
        .unwrap();
    assert_eq!(bridge["id"], 1, "{robots}");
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
fn a_page_of_another_origin_cannot_change_anything_or_listen() {
    let dir = Dir::new("origin");
    let server = serve(&dir.0.join("silc.db"), &[]);
    let a = server.addr.as_str();
    let body = json!({"name": "x", "robot_id": 1, "preset": "surface-fd0"}).to_string();
    let own = format!("http://{a}");
    for origin in [
        "http://evil.example",
        "null",
        "http://127.0.0.1:1",
        "file://",
    ] {
        let (status, raw) = http(
            a,
            "POST",
            "/api/v1/sessions",
            &[("Content-Type", "application/json"), ("Origin", origin)],
            body.as_bytes(),
        );
        assert_eq!(status, 403, "{origin}: {}", String::from_utf8_lossy(&raw));
        let (status, _) = http(
            a,
            "POST",
            "/api/v1/sessions/1/trials",
            &[("Origin", origin)],
            b"",
        );
        assert_eq!(status, 403, "{origin}");
        let (status, _) = http(
            a,
            "GET",
            "/api/v1/sessions/1/live",
            &[
                ("Origin", origin),
                ("Upgrade", "websocket"),
                ("Connection", "Upgrade"),
            ],
            b"",
        );
        assert_eq!(status, 403, "{origin}: the live stream");
    }
    // Nothing was stored.
    let (_, sessions) = get(a, "/api/v1/sessions");
    assert_eq!(sessions.as_array().unwrap().len(), 0);
    // The server's own page, and a script with no Origin, may.
    let (status, _) = http(
        a,
        "POST",
        "/api/v1/sessions",
        &[
            ("Content-Type", "application/json"),
            ("Origin", own.as_str()),
        ],
        body.as_bytes(),
    );
    assert_eq!(status, 201);
    let (status, _) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "y", "robot_id": 1, "preset": "surface-fd0"}),
    );
    assert_eq!(status, 201);
    // Reads stay open to any page without a token (the threat model, docs/src/server.md).
    let (status, _) = http(
        a,
        "GET",
        "/api/v1/sessions",
        &[("Origin", "http://evil.example")],
        b"",
    );
    assert_eq!(status, 200);
}

#[test]
fn a_loopback_server_answers_only_requests_that_name_a_loopback_host() {
    let dir = Dir::new("host");
    let server = serve(&dir.0.join("silc.db"), &[]);
    let a = server.addr.as_str();
    let port = a.rsplit(':').next().unwrap();
    // A name that resolves to 127.0.0.1 by DNS rebinding is refused.
    for host in [
        "evil.example",
        "evil.example:80",
        "10.0.0.1",
        "127.0.0.1.nip.example",
    ] {
        let (status, raw) = http(a, "GET", "/api/v1/sessions", &[("Host", host)], b"");
        assert_eq!(status, 421, "{host}: {}", String::from_utf8_lossy(&raw));
        let v: Value = serde_json::from_slice(&raw).unwrap();
        assert_eq!(v["error"]["code"], "host");
    }
    for host in [
        format!("127.0.0.1:{port}"),
        format!("localhost:{port}"),
        format!("LOCALHOST:{port}"),
        "[::1]".to_owned(),
        "127.0.0.1".to_owned(),
    ] {
        let (status, _) = http(
            a,
            "GET",
            "/api/v1/sessions",
            &[("Host", host.as_str())],
            b"",
        );
        assert_eq!(status, 200, "{host}");
    }
}

#[test]
fn limits_belong_to_the_robot_and_the_latest_trial_can_be_discarded() {
    let dir = Dir::new("discard");
    let server = serve(
        &dir.0.join("silc.db"),
        &["--robot", "sim,arm", "--sim-time-scale", "max"],
    );
    let a = server.addr.as_str();
    let (_, robots) = get(a, "/api/v1/robots");
    let id_of = |kind: &str| {
        robots
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["kind"] == kind)
            .unwrap()["id"]
            .as_i64()
            .unwrap()
    };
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
fn one_driver_per_bridge_robot_and_an_idle_driver_that_dies_is_noticed() {
    let dir = Dir::new("drivers");
    let server = serve(&dir.0.join("silc.db"), &["--robot", "bridge:127.0.0.1:0"]);
    let a = server.addr.as_str();
    let (_, robots) = get(a, "/api/v1/robots");
    let listen = robots[0]["address"].as_str().unwrap().to_owned();
    let connected = || get(a, "/api/v1/robots").1[0]["connected"] == true;
    let robot_sim = || {
        Command::new(env!("CARGO_BIN_EXE_silc"))
            .args([
                "robot-sim",
                "--connect",
                &listen,
                "--scenario",
                "surface-fd0",
            ])
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let mut first = robot_sim();
    let until = Instant::now() + Duration::from_secs(10);
    while !connected() {
        assert!(Instant::now() < until, "the driver never connected");
        std::thread::sleep(Duration::from_millis(50));
    }
    // A second driver for the same robot is turned away; the first stays.
    let second = robot_sim().wait_with_output().unwrap();
    assert!(!second.status.success(), "the second driver was taken");
    assert!(connected());
    assert!(
        first.try_wait().unwrap().is_none(),
        "the first driver is still up"
    );
    // Nor while a trial has the first: the trial ends as it would, and
    // the first driver is still the robot's.
    let (status, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "d", "robot_id": robots[0]["id"], "preset": "surface-fd0"}),
    );
    assert_eq!(status, 201, "{session}");
    let id = session["id"].as_i64().unwrap();
    let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{t}");
    assert!(connected(), "a driver in a trial is connected");
    let mut intruder = robot_sim();
    let until = Instant::now() + Duration::from_secs(5);
    let refused = loop {
        if let Some(status) = intruder.try_wait().unwrap() {
            break !status.success();
        }
        if Instant::now() > until {
            intruder.kill().unwrap();
            break false;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(refused, "a driver took over during a trial");
    // (The paper's surface lies further off the path than a collaborative
    // robot may go: the trial ends at that limit, the driver holding.)
    let t = wait_trial(a, id, 1);
    assert!(t["samples"].as_i64().unwrap() > 1000, "{t}");
    assert!(
        !t["abort_reason"].as_str().unwrap_or("").contains("link"),
        "the first driver's link went with the intruder: {t}"
    );
    let until = Instant::now() + Duration::from_secs(5);
    while get(a, "/api/v1/robots").1[0]["busy"] == true {
        assert!(Instant::now() < until, "the robot stays busy");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(connected());
    let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "the first driver runs the next trial: {t}");
    let t = wait_trial(a, id, 2);
    assert!(t["samples"].as_i64().unwrap() > 1000, "{t}");
    // The first dies while idle: the robot says so within a second.
    first.kill().unwrap();
    first.wait().unwrap();
    let died = Instant::now();
    while connected() {
        assert!(died.elapsed() < Duration::from_secs(1), "still connected");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn delete(addr: &str, path: &str) -> u16 {
    let (status, _) = http(addr, "DELETE", path, &[], b"");
    status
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
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/undo"), &json!({}));
    assert_eq!(status, 409);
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
fn a_session_on_a_real_robot_has_no_simulated_world() {
    let dir = Dir::new("model");
    let server = serve(
        &dir.0.join("silc.db"),
        &["--robot", "sim,bridge:127.0.0.1:0"],
    );
    let a = server.addr.as_str();
    let (_, robots) = get(a, "/api/v1/robots");
    let id_of = |kind: &str| {
        robots
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["kind"] == kind)
            .unwrap()["id"]
            .clone()
    };
    let world_fields = [
        "environment",
        "seed",
        "rbfnn",
        "force_noise_n",
        "iterations",
        "robot_impedance",
        "realism",
        "pushes",
    ];
    for preset in ["teach-one-obstacle", "surface-fd1", "teach-realistic"] {
        let (status, b) = post(
            a,
            "/api/v1/sessions",
            &json!({"name": "b", "robot_id": id_of("bridge"), "preset": preset}),
        );
        assert_eq!(status, 201, "{b}");
        assert!(b["world"].is_null(), "{b}");
        for doc in [&b["scenario"], &b["session"]] {
            for f in world_fields {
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
fn robots_are_registered_with_their_kinds_own_fields_and_within_a_bound() {
    let dir = Dir::new("robots");
    let server = serve(&dir.0.join("silc.db"), &["--robot", "sim"]);
    let a = server.addr.as_str();
    // A bridge robot without an address listens on loopback, a free port.
    let (status, r) = post(
        a,
        "/api/v1/robots",
        &json!({"name": "cell", "kind": "bridge"}),
    );
    assert_eq!(status, 201, "{r}");
    let address = r["address"].as_str().unwrap();
    assert!(
        address.starts_with("127.0.0.1:") && !address.ends_with(":0"),
        "{r}"
    );
    // Only a bridge robot has an address; an unknown kind is named.
    let (status, e) = post(
        a,
        "/api/v1/robots",
        &json!({"name": "x", "kind": "sim", "address": "127.0.0.1:0"}),
    );
    assert_eq!(status, 422, "{e}");
    assert!(
        e["error"]["message"].as_str().unwrap().contains("address"),
        "{e}"
    );
    let (status, e) = post(a, "/api/v1/robots", &json!({"name": "x", "kind": "ur5"}));
    assert_eq!(status, 422, "{e}");
    // Names are text a person reads: no control characters (a NUL in a
    // bridge robot's name once took down the thread that listens for it).
    for name in ["a\u{0}b", "tab\there", "   "] {
        let (status, e) = post(
            a,
            "/api/v1/robots",
            &json!({"name": name, "kind": "bridge"}),
        );
        assert_eq!(status, 422, "{name:?}: {e}");
        assert_eq!(e["error"]["field"], "name", "{e}");
        let (status, e) = post(
            a,
            "/api/v1/sessions",
            &json!({"name": name, "robot_id": 1, "preset": "surface-fd0"}),
        );
        assert_eq!(status, 422, "{name:?}: {e}");
        assert_eq!(e["error"]["field"], "name", "{e}");
    }
    // A server holds every robot it registers for as long as it runs: there
    // is a bound, answered as a conflict with what it holds.
    let mut n = 2;
    loop {
        let (status, r) = post(
            a,
            "/api/v1/robots",
            &json!({"name": format!("sim-{n}"), "kind": "sim"}),
        );
        if status == 409 {
            assert!(
                r["error"]["message"].as_str().unwrap().contains("at most"),
                "{r}"
            );
            break;
        }
        assert_eq!(status, 201, "{r}");
        n += 1;
        assert!(n <= 1000, "no bound on robots");
    }
    assert_eq!(get(a, "/api/v1/robots").1.as_array().unwrap().len(), 64);
}

#[test]
fn trials_are_recorded_as_mcap_over_http_and_from_the_command_line() {
    let dir = Dir::new("mcap");
    let db = dir.0.join("silc.db");
    let server = serve(&db, &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "rec", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = s["id"].as_i64().unwrap();
    for n in 1..=2 {
        let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 202);
        wait_trial(a, id, n);
    }
    let (status, trial) = http(
        a,
        "GET",
        &format!("/api/v1/sessions/{id}/trials/1/export?format=mcap"),
        &[],
        b"",
    );
    assert_eq!(status, 200);
    assert!(trial.starts_with(b"\x89MCAP0\r\n"), "not an MCAP file");
    let (status, whole) = http(
        a,
        "GET",
        &format!("/api/v1/sessions/{id}/export?format=mcap"),
        &[],
        b"",
    );
    assert_eq!(status, 200);
    assert!(
        whole.len() > trial.len() * 3 / 2,
        "{} vs {}",
        whole.len(),
        trial.len()
    );
    for (path, field) in [
        (format!("/api/v1/sessions/{id}/export?format=csv"), "format"),
        (
            format!("/api/v1/sessions/{id}/trials/9/export?format=mcap"),
            "",
        ),
        (format!("/api/v1/sessions/{id}/export"), "query"),
    ] {
        let (status, e) = get(a, &path);
        if field.is_empty() {
            assert_eq!(status, 404, "{e}");
        } else {
            assert_eq!(
                (status, e["error"]["field"].as_str()),
                (422, Some(field)),
                "{e}"
            );
        }
    }
    // The same file from the command line, on the server's database.
    let out = Command::new(env!("CARGO_BIN_EXE_silc"))
        .args([
            "export",
            "--format",
            "mcap",
            "--session",
            &id.to_string(),
            "--trial",
            "1",
            "--db",
        ])
        .arg(database(&db))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.stdout.len(), trial.len());
    let out = Command::new(env!("CARGO_BIN_EXE_silc"))
        .args(["export", "--format", "mcap", "--accepted-path", "1", "--db"])
        .arg(database(&db))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("--session"));
}

#[test]
fn an_export_tells_the_live_clients_how_far_it_is() {
    let dir = Dir::new("export-progress");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "p", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = s["id"].as_i64().unwrap();
    post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    wait_trial(a, id, 1);
    let (status, accepted) = post(a, &format!("/api/v1/sessions/{id}/accept"), &json!({}));
    assert_eq!(status, 201, "{accepted}");
    let pid = accepted["id"].as_i64().unwrap();
    let (mut ws, _) = tungstenite::connect(format!("ws://{a}/api/v1/sessions/{id}/live")).unwrap();
    let (status, _) = http(
        a,
        "GET",
        &format!(
            "/api/v1/accepted-paths/{pid}/export?format=ros2-joint-trajectory&urdf_name=six-joint-demo&x_m=-0.2&z_m=0.3&max_velocity_m_s=0.2&max_acceleration_m_s2=1&sample_period_s=0.002"
        ),
        &[],
        b"",
    );
    assert_eq!(status, 200);
    heard_progress(&mut ws, ("export", "accepted_path", &json!(pid)), "done");
}

/// Reads the live stream until the job (`kind`, whose `field` is `id`)
/// ends with `end`: its progress never falls, ends at 1, and it says
/// `running` until then.
fn heard_progress<S: std::io::Read + std::io::Write>(
    ws: &mut tungstenite::WebSocket<S>,
    (kind, field, id): (&str, &str, &Value),
    end: &str,
) {
    let mut last = 0.0;
    loop {
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        if v["type"] != kind {
            continue;
        }
        assert_eq!(&v[field], id, "{v}");
        let p = v["progress"].as_f64().unwrap();
        assert!((last..=1.0).contains(&p), "{v} after {last}");
        last = p;
        if v["status"] == end {
            assert_eq!(p, 1.0);
            break;
        }
        assert_eq!(v["status"], "running", "{v}");
    }
}
