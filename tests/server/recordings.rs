//! Samples, recordings and the live stream of an export.

use super::*;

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
    let (status, trial) = get_bytes(
        a,
        &format!("/api/v1/sessions/{id}/trials/1/export?format=mcap"),
    );
    assert_eq!(status, 200);
    assert!(trial.starts_with(b"\x89MCAP0\r\n"), "not an MCAP file");
    let (status, whole) = get_bytes(a, &format!("/api/v1/sessions/{id}/export?format=mcap"));
    assert_eq!(status, 200);
    assert!(
        whole.len() > trial.len() * 3 / 2,
        "{} vs {}",
        whole.len(),
        trial.len()
    );
    // A ROS 2 bag: the folder as a tar, its metadata and its MCAP file of
    // CDR messages (read value for value by `rosbags` in
    // scripts/check-mcap.py).
    let (status, bag) = get_bytes(a, &format!("/api/v1/sessions/{id}/export?format=rosbag2"));
    assert_eq!(status, 200);
    let folder = format!("silc-session{id}/");
    let metadata = tar_entry(&bag, &format!("{folder}metadata.yaml"));
    let metadata = String::from_utf8(metadata).unwrap();
    for needed in [
        "storage_identifier: mcap",
        "geometry_msgs/msg/WrenchStamped",
        "nav_msgs/msg/Path",
        "serialization_format: cdr",
    ] {
        assert!(metadata.contains(needed), "{needed}: {metadata}");
    }
    let storage = tar_entry(&bag, &format!("{folder}silc-session{id}_0.mcap"));
    assert!(storage.starts_with(b"\x89MCAP0\r\n"), "not an MCAP file");
    for (path, field) in [
        (format!("/api/v1/sessions/{id}/export?format=csv"), "format"),
        (
            format!("/api/v1/sessions/{id}/export?format=rosbag"),
            "format",
        ),
        (
            format!("/api/v1/sessions/{id}/trials/9/export?format=mcap"),
            "",
        ),
        // A missing parameter is named too.
        (format!("/api/v1/sessions/{id}/export"), "format"),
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
    let (status, _) = get_bytes(
        a,
        &format!(
            "/api/v1/accepted-paths/{pid}/export?format=ros2-joint-trajectory&urdf_name=six-joint-demo&x_m=-0.2&z_m=0.3&max_velocity_m_s=0.2&max_acceleration_m_s2=1&sample_period_s=0.002"
        ),
    );
    assert_eq!(status, 200);
    heard_progress(&mut ws, ("export", "accepted_path", &json!(pid)), "done");
}

/// The file `name` of a tar archive.
fn tar_entry(tar: &[u8], name: &str) -> Vec<u8> {
    use std::io::Read as _;
    let mut archive = tar::Archive::new(tar);
    for entry in archive.entries().unwrap() {
        let mut entry = entry.unwrap();
        if entry.path().unwrap().to_str() == Some(name) {
            let mut data = Vec::new();
            entry.read_to_end(&mut data).unwrap();
            return data;
        }
    }
    panic!("no {name} in the tar");
}
