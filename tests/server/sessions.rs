//! Sessions: a whole scripted session, the workspace check, a session on a real robot.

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
