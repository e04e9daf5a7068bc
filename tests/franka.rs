//! `silc serve --robot franka:HOST:PORT` against a simulated FR3 (franka-sim,
//! see backend/franka/tests/sim.rs): the arm is registered and shown like
//! any robot, a teaching preset's trial runs on it through the API with a
//! simulated person's hand, its samples are stored; the simulator killed in
//! the next trial ends it as a lost link with what it recorded kept, and
//! the robot says it does not answer. Skipped where franka-sim cannot be
//! installed.

#[allow(dead_code)]
#[path = "../backend/franka/tests/common/mod.rs"]
mod franka_sim;
mod support;

use std::time::{Duration, Instant};

use franka_sim::{Sim, sim_lock, teacher_push};
use serde_json::json;
use support::{Dir, get, http, post, robot_named, serve, wait_trial};

fn robot(addr: &str) -> serde_json::Value {
    robot_named(addr, "franka-1")
}

#[test]
fn a_franka_arm_teaches_through_the_server_and_keeps_a_lost_trials_samples() {
    let Some(_sim) = sim_lock() else {
        return;
    };
    let config = silc_sim::presets::built_in("teach-one-obstacle").unwrap();
    let mut sim = Sim::start(&[teacher_push(&config)]);
    let dir = Dir::new("franka");
    let arm = format!("franka:{}", sim.address());
    let server = serve(&dir.0.join("silc.db"), &["--robot", &arm]);
    let a = server.addr.as_str();

    // Registered as franka-1, connected once the arm answers.
    let until = Instant::now() + Duration::from_secs(30);
    let mut r = robot(a);
    while r["connected"] != true && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(100));
        r = robot(a);
    }
    assert_eq!(r["name"], "franka-1", "{r}");
    assert_eq!(r["connected"], true, "{r}");
    assert_eq!(r["address"], sim.address());
    assert_eq!(r["status"], "Idle", "{r}");
    let robot_id = r["id"].as_i64().unwrap();

    // A bad registration names its field and stores nothing.
    let (status, e) = post(
        a,
        "/api/v1/robots",
        &json!({"kind": "franka", "name": "fr3", "address": "a b"}),
    );
    assert_eq!(
        (status, e["error"]["field"].as_str()),
        (422, Some("address")),
        "{e}"
    );
    let (status, e) = post(
        a,
        "/api/v1/robots",
        &json!({"kind": "franka", "name": "fr3", "address": "127.0.0.1", "force_deadband_n": -1}),
    );
    assert_eq!(
        (status, e["error"]["field"].as_str()),
        (422, Some("force_deadband_n")),
        "{e}"
    );
    // One robot per arm: the same arm again is refused.
    let (status, e) = post(
        a,
        "/api/v1/robots",
        &json!({"kind": "franka", "name": "fr3", "address": sim.address()}),
    );
    assert_eq!(status, 409, "{e}");
    let (_, robots) = get(a, "/api/v1/robots");
    assert!(!robots.to_string().contains("fr3"), "{robots}");

    // A path the arm cannot reach (surface-fd0's 6.28 m) is refused before
    // anything moves, and before a trial is stored.
    let (status, far) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "too long", "robot_id": robot_id, "preset": "surface-fd0"}),
    );
    assert_eq!(status, 201, "{far}");
    let far = far["id"].as_i64().unwrap();
    let (status, e) = post(a, &format!("/api/v1/sessions/{far}/trials"), &json!({}));
    assert_eq!(status, 409, "{e}");
    assert!(e.to_string().contains("cannot reach"), "{e}");
    assert_eq!(
        get(a, &format!("/api/v1/sessions/{far}/trials")).1,
        json!([])
    );

    // A trial stopped on its way to the start (the arm holds where it is)
    // has no samples, and no figures (none reads as a perfect trial).
    let (status, stopped) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "stopped", "robot_id": robot_id, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{stopped}");
    let stopped = stopped["id"].as_i64().unwrap();
    let (status, t) = post(a, &format!("/api/v1/sessions/{stopped}/trials"), &json!({}));
    assert_eq!(status, 202, "{t}");
    let (status, _) = post(
        a,
        &format!("/api/v1/sessions/{stopped}/trials/1/stop"),
        &json!({}),
    );
    assert_eq!(status, 202);
    let ended = wait_trial(a, stopped, 1);
    assert_eq!(ended["status"], "aborted", "{ended}");
    assert_eq!(ended["abort_reason"], "stopped by the operator", "{ended}");
    assert_eq!(ended["samples"], 0, "{ended}");
    for figure in [
        "speed_m_s",
        "mean_abs_force_error_n",
        "rms_force_error_n",
        "max_abs_force_error_n",
    ] {
        assert!(ended[figure].is_null(), "{figure}: {ended}");
    }

    // A teaching preset, started without touching anything.
    let (status, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "on the arm", "robot_id": robot_id, "preset": "teach-one-obstacle"}),
    );
    assert_eq!(status, 201, "{session}");
    let id = session["id"].as_i64().unwrap();
    // A real arm next to a person: the collaborative ceiling, which a
    // session may tighten and not loosen.
    assert_eq!(
        session["safety_ceiling"]["force_n"]["value"], 40.0,
        "{session}"
    );
    assert_eq!(session["limits_in_force"]["force_n"]["value"], 40.0);
    let (status, e) = http(
        a,
        "PATCH",
        &format!("/api/v1/sessions/{id}"),
        &[("Content-Type", "application/json")],
        json!({"safety": {"force_n": {"value": 100.0}}})
            .to_string()
            .as_bytes(),
    );
    assert_eq!(status, 422, "{}", String::from_utf8_lossy(&e));
    assert!(String::from_utf8_lossy(&e).contains("safety.force_n.value"));
    let (status, t) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{t}");
    let first = wait_trial(a, id, 1);
    assert_eq!(first["status"], "completed", "{first}");
    assert!(first["samples"].as_i64().unwrap() > 2000, "{first}");
    // The person pushed: the arm felt it.
    assert!(
        first["mean_abs_force_error_n"].as_f64().unwrap() > 0.2,
        "{first}"
    );

    // The next trial learns from the first; the simulator dies in it.
    let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202);
    // Wait until the arm moves along the path (past the motion to the start).
    let until = Instant::now() + Duration::from_secs(60);
    let stored = |n: i64| {
        let (_, s) = get(a, &format!("/api/v1/sessions/{id}/trials/{n}/samples"));
        s["t_s"].as_array().map_or(0, Vec::len)
    };
    while stored(2) < 500 {
        assert!(Instant::now() < until, "trial 2 never ran");
        std::thread::sleep(Duration::from_millis(50));
    }
    sim.kill();
    let lost = wait_trial(a, id, 2);
    assert_eq!(lost["status"], "aborted", "{lost}");
    assert!(
        lost["abort_reason"]
            .as_str()
            .unwrap()
            .starts_with("link lost"),
        "{lost}"
    );
    // Every sample it recorded is kept: the row's count and the table agree.
    let kept = lost["samples"].as_i64().unwrap();
    assert!(kept > 500, "{lost}");
    assert_eq!(stored(2), kept as usize);
    // And the robot says so.
    let until = Instant::now() + Duration::from_secs(10);
    let mut r = robot(a);
    while r["connected"] == true && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(100));
        r = robot(a);
    }
    assert_eq!(r["connected"], false, "{r}");
    assert!(r["status"].as_str().is_some_and(|s| !s.is_empty()), "{r}");
    // A trial now is refused, saying why.
    let (status, e) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 409, "{e}");
    assert!(
        e["error"]["message"]
            .as_str()
            .unwrap()
            .contains("does not answer"),
        "{e}"
    );
}

/// `silc teach --tuning auto` on the simulated arm with its person: the
/// teaching preset unmodified, the tuner identifying the arm from its
/// trials (its world estimated from two, as for any robot that is not
/// simulated) and the person's path learned by trial 5 with the default
/// dead band.
#[test]
fn auto_tuning_on_the_arm_learns_the_persons_path() {
    let Some(_sim) = sim_lock() else {
        return;
    };
    let config = silc_sim::presets::built_in("teach-one-obstacle").unwrap();
    let sim = Sim::start(&[teacher_push(&config)]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_silc"))
        .args(["teach", "--robot", &format!("franka:{}", sim.address())])
        .args(["--scenario", "teach-one-obstacle", "--iterations", "5"])
        .args(["--tuning", "auto", "--json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let trials = v["iterations"].as_array().unwrap();
    assert_eq!(trials.len(), 5, "{v}\n{err}");
    assert!(
        trials.iter().all(|t| t["status"] == "completed"),
        "{v}\n{err}"
    );
    let f: Vec<f64> = trials
        .iter()
        .map(|t| t["mean_abs_force_error_n"].as_f64().unwrap())
        .collect();
    eprintln!("{err}\n{f:?}");
    assert!(err.contains("tuner: from trial"), "{err}");
    assert!(f[4] <= 0.2 * f[0], "{f:?}\n{err}");
}
