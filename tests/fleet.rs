//! A fleet: three `silc serve` processes (one per teaching cell) on one
//! PostgreSQL. Runs where the test command started a throwaway PostgreSQL
//! (`SILC_TEST_POSTGRES`, and `scripts/pg.sh` to stop and restart it);
//! elsewhere it says so and passes.

use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

mod support;
use support::*;

fn fleet_database() -> Option<String> {
    let server = std::env::var("SILC_TEST_POSTGRES")
        .ok()
        .filter(|s| !s.is_empty())?;
    Some(format!(
        "{}/silc_fleet_{}",
        server.trim_end_matches('/'),
        std::process::id()
    ))
}

fn cell(db: &str, name: &str, extra: &[&str]) -> Server {
    let mut args = vec!["--cell", name, "--robot", "sim"];
    args.extend_from_slice(extra);
    serve_at(db, &args)
}

fn robot_id(a: &str, name: &str) -> i64 {
    robot_named(a, name)["id"].as_i64().unwrap()
}

fn session_on(a: &str, robot: i64) -> i64 {
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "fleet", "robot_id": robot, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{s}");
    s["id"].as_i64().unwrap()
}

fn start(a: &str, session: i64) -> Value {
    let (status, t) = post(a, &format!("/api/v1/sessions/{session}/trials"), &json!({}));
    assert_eq!(status, 202, "{t}");
    t
}

/// The trial's samples are there from its start, one control period
/// apart, none missing.
fn assert_continuous(a: &str, session: i64, n: i64) -> usize {
    let (status, s) = get(a, &format!("/api/v1/sessions/{session}/trials/{n}/samples"));
    assert_eq!(status, 200, "{s}");
    let t: Vec<f64> = s["t_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        !t.is_empty(),
        "trial {n} of session {session} kept no sample"
    );
    assert!(t[0] < 2e-3, "the first sample at {} s", t[0]);
    for w in t.windows(2) {
        let dt = w[1] - w[0];
        assert!((dt - 1e-3).abs() < 1e-6, "a gap of {dt} s at {} s", w[0]);
    }
    t.len()
}

/// Held by the tests that need the database up throughout and by the one
/// that stops it: they take turns.
static DATABASE: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn pg(cmd: &str) {
    let ok = Command::new("bash")
        .args(["scripts/pg.sh", cmd])
        .status()
        .unwrap()
        .success();
    assert!(ok, "scripts/pg.sh {cmd}");
}

#[test]
fn three_cells_on_one_database() {
    let Some(db) = fleet_database() else {
        eprintln!("SKIP fleet test: no SILC_TEST_POSTGRES (the test command starts one)");
        return;
    };
    let _turn = DATABASE.lock().unwrap_or_else(|e| e.into_inner());
    // Cell C waits for the database 1 s at most (the default: 30 s).
    let servers: Vec<Server> = [
        ("cell-a", &[][..]),
        ("cell-b", &[][..]),
        ("cell-c", &["--storage-outage-s", "1"][..]),
    ]
    .iter()
    .map(|(c, extra)| cell(&db, c, extra))
    .collect();
    let addr: Vec<String> = servers.iter().map(|s| s.addr.clone()).collect();
    let robots: Vec<i64> = ["cell-a/sim", "cell-b/sim", "cell-c/sim"]
        .iter()
        .zip(&addr)
        .map(|(name, a)| robot_id(a, name))
        .collect();
    let sessions: Vec<i64> = addr
        .iter()
        .zip(&robots)
        .map(|(a, r)| session_on(a, *r))
        .collect();

    // Every session from every server.
    for a in &addr {
        let (_, all) = get(a, "/api/v1/sessions");
        let ids: Vec<i64> = all
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["id"].as_i64().unwrap())
            .collect();
        for s in &sessions {
            assert!(ids.contains(s), "{a}: {ids:?}");
        }
    }
    // A robot is driven by the server holding its lease.
    let (status, e) = post(
        &addr[0],
        &format!("/api/v1/sessions/{}/trials", sessions[1]),
        &json!({}),
    );
    assert_eq!(status, 409, "{e}");
    let message = e["error"]["message"].as_str().unwrap();
    assert!(message.contains("cell-b"), "{message}");
    // And the robots say so, for the UI.
    let (_, seen) = get(&addr[0], "/api/v1/robots");
    for r in seen.as_array().unwrap() {
        let own = r["name"] == "cell-a/sim";
        assert_eq!(r["driven_here"], own, "{r}");
        let by = r["driven_by"].as_str();
        assert!(
            own == by.is_none() && by.is_none_or(|b| b.starts_with("cell-")),
            "{r}"
        );
    }

    // Another server's trial reaches this server's live clients within a
    // second.
    let (mut ws, _) = tungstenite::connect(format!(
        "ws://{}/api/v1/sessions/{}/live?rate_hz=1",
        addr[0], sessions[1]
    ))
    .unwrap();
    let asked = Instant::now();
    start(&addr[1], sessions[1]);
    loop {
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let m: Value = serde_json::from_str(&t).unwrap();
        if m["type"] == "trial_started" {
            assert_eq!(
                (&m["trial"], &m["kind"]),
                (&json!(1), &json!("learning")),
                "{m}"
            );
            break;
        }
    }
    let heard = asked.elapsed();
    assert!(heard < Duration::from_secs(1), "heard after {heard:?}");
    for (a, s) in addr.iter().zip(&sessions).skip(2) {
        start(a, *s);
    }
    start(&addr[0], sessions[0]);
    let mut whole = 0;
    for (a, s) in addr.iter().zip(&sessions) {
        assert_eq!(wait_trial(a, *s, 1)["status"], "completed");
        whole = assert_continuous(a, *s, 1);
    }

    // The database stops for 3 s while all three run a trial: the samples
    // wait in memory and every one is stored when it is back; cell C, whose
    // bound is 1 s, stops its trial (`storage unavailable`) and keeps what
    // it had.
    for (a, s) in addr.iter().zip(&sessions) {
        start(a, *s);
    }
    std::thread::sleep(Duration::from_millis(800));
    pg("--stop-server");
    let down = Instant::now();
    // Meanwhile: 503, and a new trial is refused.
    let (status, e) = get(&addr[0], "/api/v1/sessions");
    assert_eq!(status, 503, "{e}");
    let (status, e) = post(
        &addr[0],
        &format!("/api/v1/sessions/{}/trials", sessions[0]),
        &json!({}),
    );
    assert_eq!(status, 503, "{e}");
    assert!(
        down.elapsed() < Duration::from_secs(3),
        "{:?}",
        down.elapsed()
    );
    std::thread::sleep(Duration::from_secs(3).saturating_sub(down.elapsed()));
    pg("--start-server");
    for (k, (a, s)) in addr.iter().zip(&sessions).enumerate() {
        let t = wait_trial(a, *s, 2);
        let n = assert_continuous(a, *s, 2);
        assert_eq!(t["samples"].as_i64().unwrap() as usize, n);
        if k < 2 {
            assert_eq!(t["status"], "completed", "{t}");
        } else {
            assert_eq!(t["status"], "aborted", "{t}");
            let reason = t["abort_reason"].as_str().unwrap();
            assert!(reason.starts_with("storage unavailable"), "{reason}");
            assert!(n > 1000 && n < whole, "{n} of {whole}");
        }
    }

    // A path accepted through one server is in every server's library, its
    // audit says which server accepted it, and the live clients hear it.
    let (status, a) = post(
        &addr[0],
        &format!("/api/v1/sessions/{}/accept", sessions[1]),
        &json!({"name": "glue bead"}),
    );
    assert_eq!(status, 201, "{a}");
    let heard = Instant::now();
    loop {
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let m: Value = serde_json::from_str(&t).unwrap();
        if m["type"] == "accepted" {
            assert_eq!(m["version"], 1);
            break;
        }
    }
    assert!(
        heard.elapsed() < Duration::from_secs(1),
        "{:?}",
        heard.elapsed()
    );
    let (_, found) = get(&addr[2], "/api/v1/accepted-paths?q=GLUE&cell=cell-b");
    let found = found.as_array().unwrap();
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0]["robot_name"], "cell-b/sim");
    let (status, _) = get(
        &addr[2],
        &format!(
            "/api/v1/accepted-paths/{}/export?format=csv",
            found[0]["id"]
        ),
    );
    assert_eq!(status, 200);
    let (_, events) = get(&addr[1], "/api/v1/events?cell=cell-b&kind=accept");
    let by = events[0]["by"].as_str().unwrap();
    assert!(by.starts_with("cell-a "), "{events}");
    let (_, fleet) = get(&addr[1], "/api/v1/events?kind=trial_ended&limit=1000");
    assert_eq!(
        fleet.as_array().unwrap().len(),
        6,
        "two trials on each of three cells"
    );
    let (status, e) = get(&addr[1], "/api/v1/events?since=yesterday");
    assert_eq!((status, e["error"]["field"].as_str()), (422, Some("since")));

    // kill -9 one cell's server mid-trial, and start it again: its trial is
    // interrupted, its samples up to the last batch kept.
    let mut servers = servers;
    start(&addr[2], sessions[2]);
    std::thread::sleep(Duration::from_millis(1500));
    let mut c = servers.pop().unwrap();
    c.child.kill().unwrap();
    c.child.wait().unwrap();
    let c = cell(&db, "cell-c", &[]);
    let t = wait_done(
        &c.addr,
        &format!("/api/v1/sessions/{}/trials/3", sessions[2]),
        Duration::from_secs(20),
    );
    assert_eq!(t["status"], "interrupted", "{t}");
    let kept = assert_continuous(&c.addr, sessions[2], 3);
    assert!(kept >= 1000, "{kept}");
    assert_eq!(t["samples"].as_i64().unwrap() as usize, kept);
    // Seen from another cell too, and the restarted server drives again.
    let (_, seen) = get(
        &addr[0],
        &format!("/api/v1/sessions/{}/trials/3", sessions[2]),
    );
    assert_eq!(seen["status"], "interrupted");
    start(&c.addr, sessions[2]);
    assert_eq!(wait_trial(&c.addr, sessions[2], 4)["status"], "completed");
}

#[test]
fn a_stations_history_moves_into_the_fleet_database_once() {
    let Some(db) = fleet_database().map(|u| format!("{u}_copy")) else {
        eprintln!("SKIP db copy test: no SILC_TEST_POSTGRES (the test command starts one)");
        return;
    };
    let dir = Dir::new("station");
    let file = dir.0.join("station.db");
    let station = serve_at(
        file.to_str().unwrap(),
        &["--sim-time-scale", "max", "--cell", "station"],
    );
    let robot = robot_id(&station.addr, "station/sim");
    let session = session_on(&station.addr, robot);
    start(&station.addr, session);
    assert_eq!(wait_trial(&station.addr, session, 1)["status"], "completed");
    let samples = assert_continuous(&station.addr, session, 1);
    drop(station);
    let copy = || {
        let out = Command::new(env!("CARGO_BIN_EXE_silc"))
            .args([
                "db",
                "copy",
                "--from",
                &format!("sqlite:{}", file.display()),
                "--to",
                &db,
            ])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{stderr}");
        stderr
    };
    let first = copy();
    assert!(first.contains("copied 1 session(s) (1 trial(s)"), "{first}");
    let again = copy();
    assert!(
        again.contains("copied 0 session(s)") && again.contains("1 copied before"),
        "{again}"
    );
    // The fleet sees it, samples and all.
    let fleet = cell(&db, "cell-a", &[]);
    let (_, all) = get(&fleet.addr, "/api/v1/sessions");
    let copied = all.as_array().unwrap();
    assert_eq!(copied.len(), 1, "{all}");
    let id = copied[0]["id"].as_i64().unwrap();
    let (_, t) = get(&fleet.addr, &format!("/api/v1/sessions/{id}/trials/1"));
    assert_eq!(t["status"], "completed");
    assert_eq!(assert_continuous(&fleet.addr, id, 1), samples);
}

#[test]
fn a_sweep_whose_server_dies_is_interrupted_within_the_lease_time() {
    let Some(db) = fleet_database().map(|u| format!("{u}_sweep")) else {
        eprintln!("SKIP fleet test: no SILC_TEST_POSTGRES (the test command starts one)");
        return;
    };
    let _turn = DATABASE.lock().unwrap_or_else(|e| e.into_inner());
    let mut a = cell(&db, "cell-a", &[]);
    let b = cell(&db, "cell-b", &[]);
    let session = session_on(&a.addr, robot_id(&a.addr, "cell-a/sim"));
    // Long enough to be running when its server dies (a minute or more).
    let (status, sweep) = post(
        &a.addr,
        &format!("/api/v1/sessions/{session}/sweeps"),
        &json!({"variants": 5000, "backend": "cpu"}),
    );
    assert_eq!(status, 202, "{sweep}");
    let path = format!("/api/v1/sessions/{session}/sweeps/{}", sweep["id"]);
    std::thread::sleep(Duration::from_millis(2500));
    let (_, seen) = get(&b.addr, &path);
    assert_eq!(seen["status"], "running", "{seen}");
    a.child.kill().unwrap();
    a.child.wait().unwrap();
    let killed = Instant::now();
    let seen = loop {
        let (status, s) = get(&b.addr, &path);
        if status == 200 && s["status"] != "running" {
            break s;
        }
        assert!(killed.elapsed() < Duration::from_secs(30), "still {s}");
        std::thread::sleep(Duration::from_millis(100));
    };
    let took = killed.elapsed();
    eprintln!(
        "a sweep whose server was killed: interrupted {took:.1?} later, seen from another server"
    );
    assert_eq!(seen["status"], "interrupted", "{seen}");
    assert!(
        seen["error"].as_str().unwrap().contains("heartbeat"),
        "{seen}"
    );
    // Within a robot's lease time (10 s), though nobody took cell-a's.
    assert!(took <= Duration::from_secs(10), "{took:?}");
}

/// What a live stream of `session` at `addr` heard until the end of trial
/// `n`, opened as `auth` (a cookie's pair): for each batch of samples, its
/// last sample's time and when it came; and the trial as its end said it.
fn watch(
    addr: &str,
    session: i64,
    n: i64,
    auth: &str,
) -> std::thread::JoinHandle<(Vec<(f64, Instant)>, Value)> {
    let mut req = tungstenite::client::IntoClientRequest::into_client_request(format!(
        "ws://{addr}/api/v1/sessions/{session}/live?rate_hz=100"
    ))
    .unwrap();
    req.headers_mut().insert("Cookie", auth.parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).unwrap();
    std::thread::spawn(move || {
        let mut heard = Vec::new();
        loop {
            let tungstenite::Message::Text(t) = ws.read().unwrap() else {
                continue;
            };
            let m: Value = serde_json::from_str(&t).unwrap();
            match m["type"].as_str() {
                Some("samples") if m["trial"] == n => {
                    if let Some(last) = m["samples"].as_array().unwrap().last() {
                        heard.push((last["t_s"].as_f64().unwrap(), Instant::now()));
                    }
                }
                Some("trial_ended") if m["trial"]["number"] == n => {
                    return (heard, m["trial"].clone());
                }
                _ => {}
            }
        }
    })
}

/// How long after the robot-side stream (`near`) the other stream had each
/// of its batches: the median and the most, over the batches.
fn lag_behind(near: &[(f64, Instant)], far: &[(f64, Instant)]) -> (Duration, Duration) {
    let mut lags: Vec<Duration> = far
        .iter()
        .filter_map(|&(t, at)| {
            let first = near.iter().find(|&&(tn, _)| tn >= t - 1e-9)?;
            Some(at.saturating_duration_since(first.1))
        })
        .collect();
    assert!(lags.len() >= 4, "only {} batches relayed", lags.len());
    lags.sort();
    (lags[lags.len() / 2], *lags.last().unwrap())
}

/// `method path` as `auth` (a cookie's pair), a JSON body: the status and
/// the answer.
fn call(a: &str, method: &str, path: &str, auth: &str) -> (u16, Value) {
    let (status, raw) = http(
        a,
        method,
        path,
        &[("Content-Type", "application/json"), ("Cookie", auth)],
        if method == "GET" { b"" } else { b"{}" },
    );
    (status, serde_json::from_slice(&raw).unwrap_or(Value::Null))
}

/// Waits until trial `n` at `addr` no longer runs: how long that took.
fn until_ended(addr: &str, session: i64, n: i64, since: Instant, auth: &str) -> (Duration, Value) {
    loop {
        let (_, t) = call(
            addr,
            "GET",
            &format!("/api/v1/sessions/{session}/trials/{n}"),
            auth,
        );
        if t["status"] != "running" {
            return (since.elapsed(), t);
        }
        assert!(since.elapsed() < Duration::from_secs(10), "still {t}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Adds `name` with `role` to the fleet's database (`silc user add`).
fn add_person(db: &str, name: &str, role: &str) {
    let (ok, _, err) = silc_user(db, &["add", name, "--role", role], "a good password\n");
    assert!(ok, "{err}");
}

/// Logs `name` in at `a`: the cookie's pair.
fn login(a: &str, name: &str) -> String {
    let (status, head, raw) = http_with_headers(
        a,
        "POST",
        "/api/v1/login",
        &[("Content-Type", "application/json")],
        json!({"name": name, "password": "a good password"})
            .to_string()
            .as_bytes(),
    );
    assert_eq!(status, 204, "{}", String::from_utf8_lossy(&raw));
    head.lines()
        .find_map(|l| l.strip_prefix("set-cookie: "))
        .and_then(|c| c.split(';').next())
        .unwrap()
        .to_owned()
}

#[test]
fn an_operator_at_another_cell_watches_and_stops_a_trial() {
    let Some(db) = fleet_database().map(|u| format!("{u}_stop")) else {
        eprintln!("SKIP fleet test: no SILC_TEST_POSTGRES (the test command starts one)");
        return;
    };
    let _turn = DATABASE.lock().unwrap_or_else(|e| e.into_inner());
    let a = cell(&db, "cell-a", &[]);
    let b = cell(&db, "cell-b", &[]);
    let robot = robot_id(&a.addr, "cell-a/sim");
    let session = session_on(&a.addr, robot);
    // People: from now on every server asks who a request is.
    add_person(&db, "ana", "operator");
    add_person(&db, "bo", "operator");
    assert_eq!(get(&b.addr, "/api/v1/sessions").0, 401);
    let ana_at_a = login(&a.addr, "ana");
    let bo_at_b = login(&b.addr, "bo");

    // Bo at cell B watches cell A's trial: its samples come through the
    // database, within a second of cell A's own live view (the robot's,
    // near enough).
    let near = watch(&a.addr, session, 1, &ana_at_a);
    let far = watch(&b.addr, session, 1, &bo_at_b);
    let (status, t) = call(
        &a.addr,
        "POST",
        &format!("/api/v1/sessions/{session}/trials"),
        &ana_at_a,
    );
    assert_eq!(status, 202, "{t}");
    std::thread::sleep(Duration::from_millis(2000));
    // And stops it (the UI's Stop: the robot's route).
    let asked = Instant::now();
    let (status, out) = call(
        &b.addr,
        "POST",
        &format!("/api/v1/robots/{robot}/stop"),
        &bo_at_b,
    );
    assert_eq!(status, 202, "{out}");
    assert_eq!(
        (out["session_id"].as_i64(), out["trial"]["number"].as_i64()),
        (Some(session), Some(1))
    );
    let (held, t) = until_ended(&a.addr, session, 1, asked, &ana_at_a);
    eprintln!(
        "stopped from cell-b: cell-a's trial ended (the robot holding, its end stored) {held:?} after the request"
    );
    assert!(held < Duration::from_millis(300), "{held:?}");
    assert_eq!(t["status"], "aborted", "{t}");
    assert_eq!(t["abort_reason"], "stopped by bo at cell-b", "{t}");
    let (near, _) = near.join().unwrap();
    let (far, ended) = far.join().unwrap();
    assert_eq!(ended["abort_reason"], "stopped by bo at cell-b");
    let (median, most) = lag_behind(&near, &far);
    eprintln!(
        "cell-b's live view of cell-a's trial: {median:?} behind cell-a's (at most {most:?})"
    );
    assert!(most < Duration::from_secs(1), "{most:?}");
    // To the robot's stop (the samples at the viewing rate: the
    // decimation's own test).
    let last = far.last().unwrap().0;
    assert!((last - near.last().unwrap().0).abs() < 0.02, "{last}");
    assert!(last > 1.5, "{last}");

    // The session's own route from cell B too; a trial that ended is not
    // stopped again, from either cell.
    call(
        &a.addr,
        "POST",
        &format!("/api/v1/sessions/{session}/trials"),
        &ana_at_a,
    );
    std::thread::sleep(Duration::from_millis(500));
    let asked = Instant::now();
    let (status, out) = call(
        &b.addr,
        "POST",
        &format!("/api/v1/sessions/{session}/trials/2/stop"),
        &bo_at_b,
    );
    assert_eq!(status, 202, "{out}");
    let (held, t) = until_ended(&a.addr, session, 2, asked, &ana_at_a);
    eprintln!("stopped from cell-b by its session's route: {held:?}");
    assert!(held < Duration::from_millis(300), "{held:?}");
    assert_eq!(t["abort_reason"], "stopped by bo at cell-b", "{t}");
    for (addr, auth) in [(&a.addr, &ana_at_a), (&b.addr, &bo_at_b)] {
        let (status, e) = call(
            addr,
            "POST",
            &format!("/api/v1/sessions/{session}/trials/2/stop"),
            auth,
        );
        assert_eq!(
            (status, e["error"]["code"].as_str()),
            (409, Some("not_running")),
            "{e}"
        );
    }
    let (_, events) = call(
        &a.addr,
        "GET",
        "/api/v1/events?kind=stop_requested",
        &ana_at_a,
    );
    let events = events.as_array().unwrap();
    assert_eq!(events.len(), 2, "{events:?}");
    assert!(events.iter().all(|e| e["person"] == "bo"), "{events:?}");

    // Bo disabled: his logins at both cells refused at once.
    let bo_at_a = login(&a.addr, "bo");
    assert_eq!(call(&a.addr, "GET", "/api/v1/me", &bo_at_a).0, 200);
    let (ok, _, err) = silc_user(&db, &["disable", "bo"], "");
    assert!(ok, "{err}");
    assert_eq!(call(&a.addr, "GET", "/api/v1/me", &bo_at_a).0, 401);
    assert_eq!(call(&b.addr, "GET", "/api/v1/me", &bo_at_b).0, 401);
    assert_eq!(call(&a.addr, "GET", "/api/v1/me", &ana_at_a).0, 200);
}
