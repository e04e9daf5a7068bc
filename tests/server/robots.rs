//! Robots: bridge robots and their drivers, registration, restarts.

use super::*;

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

#[test]
fn the_server_says_where_each_robot_with_an_address_is_reached() {
    // A bridge on port 0: the port chosen is printed beside the server's
    // own address, as `GET /robots` says it.
    let dir = Dir::new("robot-addresses");
    let db = database(&dir.0.join("silc.db"));
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_silc"))
        .args(["serve", "--addr", "127.0.0.1:0", "--db", &db])
        .args(["--robot", "sim,bridge:127.0.0.1:0"])
        .env_remove("SILC_TOKEN")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(child.stderr.take().unwrap()));
    let mut next = || lines.next().expect("the server says more").unwrap();
    let a = loop {
        if let Some(rest) = next().strip_prefix("silc listening on http://") {
            break rest.split_whitespace().next().unwrap().to_owned();
        }
    };
    let said = loop {
        let line = next();
        if line.starts_with("robot ") {
            break line;
        }
    };
    let bridge = robot_named(&a, "bridge-1");
    assert_eq!(
        said,
        format!(
            "robot bridge-1 (bridge) at {}",
            bridge["address"].as_str().unwrap()
        ),
    );
    child.kill().unwrap();
    child.wait().unwrap();
}

#[test]
fn a_session_the_arm_could_never_run_is_not_stored() {
    let dir = Dir::new("arm-reach");
    let server = serve(&dir.0.join("silc.db"), &["--robot", "sim,arm"]);
    let a = server.addr.as_str();
    let arm = robot_of_kind(a, "arm");
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "arm", "robot_id": arm, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{s}");
    let arm_session = s["id"].as_i64().unwrap();
    // A path the arm can never follow is refused when the session is made
    // or changed so, as its first start would refuse it; nothing stored.
    let (_, before) = get(a, "/api/v1/sessions");
    for (body, field) in [
        (
            json!({"name": "far", "robot_id": arm, "preset": "surface-fd0"}),
            "scenario.path.points",
        ),
        (
            json!({"name": "far", "robot_id": arm, "preset": "teach-one-obstacle", "overrides": {"path": {"points": [[0.5, 0.0], [5.0, 0.0]]}}}),
            "overrides.path.points",
        ),
    ] {
        let (status, e) = post(a, "/api/v1/sessions", &body);
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (422, Some(field)),
            "{e}"
        );
        let message = e["error"]["message"].as_str().unwrap();
        assert!(message.starts_with("the arm cannot follow"), "{message}");
    }
    assert_eq!(get(a, "/api/v1/sessions").1, before, "nothing stored");
    let (status, e) = patch(
        a,
        &format!("/api/v1/sessions/{arm_session}"),
        &json!({"overrides": {"path": {"points": [[0.5, 0.0], [5.0, 0.0]]}}}),
    );
    assert_eq!(
        (status, e["error"]["field"].as_str()),
        (422, Some("overrides.path.points")),
        "{e}"
    );
}
