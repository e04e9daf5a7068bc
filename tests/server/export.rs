//! Exports of an accepted path: every format, timed and jerk-limited;
//! back in as a new session's initial path; joint trajectories from a URDF,
//! posted or by name; the command line on the server's database. (A bad
//! query refused: in-process, `backend/server/tests/in_process/errors.rs`.)

use super::*;

/// A server (as fast as it goes) with a session of five trials around one
/// obstacle and its path accepted: the server, its folder, the accepted
/// path's id.
fn accepted(tag: &str) -> (Server, Dir, i64) {
    let dir = Dir::new(tag);
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let pid = accepted_after(&server.addr, 5);
    (server, dir, pid)
}

/// The canonical JSON export of the accepted path `pid`.
fn json_export(a: &str, pid: i64) -> Value {
    let (status, json) = get(
        a,
        &format!("/api/v1/accepted-paths/{pid}/export?format=json"),
    );
    assert_eq!(status, 200, "{json}");
    json
}

#[test]
fn an_accepted_path_exports_in_every_format_timed_and_jerk_limited() {
    let (server, _dir, pid) = accepted("export-formats");
    let a = server.addr.as_str();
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
        let (status, body) = get_bytes(
            a,
            &format!("/api/v1/accepted-paths/{pid}/export?format={format}&{timed_q}"),
        );
        assert_eq!(status, 200);
        assert!(String::from_utf8_lossy(&body).contains(needle), "{format}");
    }
}

#[test]
fn an_export_comes_back_as_a_new_sessions_initial_path() {
    let (server, _dir, pid) = accepted("export-import");
    let a = server.addr.as_str();
    let robot = 1;
    let json = json_export(a, pid);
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
    // The file as silc writes it, nothing else: a field it does not have,
    // anywhere in it, is named; numbers in other units are not read as
    // metres. Nothing is stored.
    let (_, before) = get(a, "/api/v1/sessions");
    let changed = |at: &[&str], key: &str, value: Value| {
        let mut e = json.clone();
        let mut o = &mut e;
        for k in at {
            o = &mut o[*k];
        }
        o[key] = value;
        e
    };
    for (export, field) in [
        (changed(&[], "zz", json!(1)), "from_export"),
        (changed(&["about"], "zz", json!(1)), "from_export.about"),
        (changed(&["units"], "zz", json!(1)), "from_export.units"),
        (
            changed(&["units"], "length", json!("mm")),
            "from_export.units.length",
        ),
        (
            changed(&["units"], "time", json!("ms")),
            "from_export.units.time",
        ),
    ] {
        let (status, e) = post(
            a,
            "/api/v1/sessions",
            &json!({"name": "bad", "robot_id": robot, "from_export": export}),
        );
        assert_eq!(status, 422, "{field}: {e}");
        let named = e["error"]["field"].as_str().unwrap_or_default();
        assert!(named.starts_with(field), "{field}: {e}");
        let said = e.to_string();
        assert!(
            field.ends_with("length") || field.ends_with("time") || said.contains("zz"),
            "{e}"
        );
    }
    let (_, after) = get(a, "/api/v1/sessions");
    assert_eq!(before, after, "nothing stored");
}

#[test]
fn joint_trajectories_come_from_a_urdf_posted_or_named() {
    let (server, _dir, pid) = accepted("export-urdf");
    let a = server.addr.as_str();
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
    let (status, named) = get_bytes(
        a,
        &format!(
            "/api/v1/accepted-paths/{pid}/export?format=ros2-joint-trajectory&urdf_name=six-joint-demo&x_m=-0.2&z_m=0.3"
        ),
    );
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&named));
    assert!(String::from_utf8_lossy(&named).contains("joint_names: [j1, j2, j3, j4, j5, j6]"));
    // How the joints' limits are held: a header of JSON, and the file's
    // comment; an untimed joint export is timed all the same.
    let (status, head, body) = http_with_headers(
        a,
        "GET",
        &format!(
            "/api/v1/accepted-paths/{pid}/export?format=ros2-joint-trajectory&urdf_name=ur5&x_m=-0.3&y_m=0.155&z_m=0.3"
        ),
        &[],
        b"",
    );
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
    let timing = head
        .lines()
        .find_map(|l| l.strip_prefix("x-silc-joint-timing: "))
        .expect("the joint timing header");
    let timing: Value = serde_json::from_str(timing).unwrap();
    assert!(
        timing["limiting_joint"]
            .as_str()
            .unwrap()
            .ends_with("_joint"),
        "{timing}"
    );
    assert!(
        timing["peak_velocity_share"].as_f64().unwrap() <= 1.0,
        "{timing}"
    );
    assert!(timing["duration_s"].as_f64().unwrap() > 0.0, "{timing}");
    assert!(String::from_utf8_lossy(&body).contains("# joint limits held"));
    let at_zero = String::from_utf8_lossy(&body)
        .matches("time_from_start: {sec: 0, nanosec: 0}")
        .count();
    assert_eq!(at_zero, 1, "only the first point at time 0");
    // The Panda from its ready posture (not the stretched zero, outside its
    // fourth joint's range), the path on a table in front of it; an end
    // link by its name.
    for end in ["", "&end_joint=panda_hand_tcp", "&end_joint=panda_link8"] {
        let (status, panda) = get_bytes(
            a,
            &format!(
                "/api/v1/accepted-paths/{pid}/export?format=ros2-joint-trajectory&urdf_name=panda&x_m=-0.2&z_m=0.3{end}"
            ),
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
}

#[test]
fn the_command_line_exports_what_the_api_does_and_names_its_flags() {
    let (server, dir, pid) = accepted("export-cli");
    let a = server.addr.as_str();
    let json = json_export(a, pid);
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
        (
            vec![
                "--format",
                "ros2-joint-trajectory",
                "--urdf",
                "ur5",
                "--tilt-tolerance-deg",
                "10",
            ],
            "--tilt-tolerance-deg: a tilt from the normal: give orientation=normal",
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
}
