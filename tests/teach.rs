//! `silc teach` on every kind of robot, and the robot bridge between real
//! processes: `silc robot-sim` and the Python example driver.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

fn silc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_silc"))
}

fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

fn forces(v: &Value) -> Vec<f64> {
    v["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|it| it["mean_abs_force_error_n"].as_f64().unwrap())
        .collect()
}

/// `silc teach --robot bridge:127.0.0.1:0 ARGS…`, started; returns the
/// child and the address it listens at.
fn bridge_server(args: &[&str]) -> (Child, String) {
    let (child, addr, _) = bridge_server_logged(args);
    (child, addr)
}

/// [`bridge_server`], and what the server writes to stderr after it
/// listens (once it ends).
fn bridge_server_logged(args: &[&str]) -> (Child, String, std::thread::JoinHandle<String>) {
    let mut child = silc()
        .args(["teach", "--robot", "bridge:127.0.0.1:0", "--json"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let mut lines = BufReader::new(stderr).lines();
    let addr = loop {
        let line = lines
            .next()
            .expect("the server says where it listens")
            .unwrap();
        if let Some(a) = line.strip_prefix("listening for a robot driver at ") {
            break a.trim().to_owned();
        }
    };
    // Keep draining stderr so the server never blocks on it.
    let log = std::thread::spawn(move || {
        lines
            .map_while(Result::ok)
            .fold(String::new(), |log, line| log + &line + "\n")
    });
    (child, addr, log)
}

/// `silc robot-sim --connect ADDR ARGS…` run to its end, which must be a
/// success.
fn robot_sim<S: AsRef<std::ffi::OsStr>>(addr: &str, args: impl IntoIterator<Item = S>) {
    let sim = silc()
        .args(["robot-sim", "--connect", addr])
        .args(args)
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
}

fn finish(child: Child) -> Value {
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "the server failed");
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

#[test]
fn teach_on_the_simulated_robot_matches_simulate() {
    for scenario in ["teach-two-obstacles", "speed-up"] {
        let args = ["--scenario", scenario, "--iterations", "3", "--json"];
        let sim = json(&silc().arg("simulate").args(args).output().unwrap());
        let teach = json(
            &silc()
                .args(["teach", "--robot", "sim"])
                .args(args)
                .output()
                .unwrap(),
        );
        assert_eq!(teach["scenario"], sim["scenario"]);
        assert_eq!(teach["rate_hz"], sim["rate_hz"]);
        for (t, s) in teach["iterations"]
            .as_array()
            .unwrap()
            .iter()
            .zip(sim["iterations"].as_array().unwrap())
        {
            assert_eq!(t["status"], "completed");
            // The measured mean speed (from the ticks) against the plan's.
            let (a, b) = (
                t["speed_m_s"].as_f64().unwrap(),
                s["speed_m_s"].as_f64().unwrap(),
            );
            assert!((a - b).abs() <= 1e-3 * b, "{scenario} speed: {a} vs {b}");
            for key in [
                "mean_abs_force_error_n",
                "rms_force_error_n",
                "max_abs_force_error_n",
                "rms_path_error_m",
            ] {
                let (a, b) = (t[key].as_f64().unwrap(), s[key].as_f64().unwrap());
                assert!(
                    (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                    "{scenario} {key}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn teach_on_the_arm_learns_and_refuses_paths_out_of_reach() {
    let v = json(
        &silc()
            .args([
                "teach",
                "--robot",
                "arm",
                "--scenario",
                "teach-two-obstacles",
                "--json",
            ])
            .output()
            .unwrap(),
    );
    let f = forces(&v);
    assert_eq!(f.len(), 5);
    assert!(f[4] < 0.1 * f[0], "{f:?}");
    let out = silc()
        .args(["teach", "--robot", "arm", "--scenario", "surface-fd0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("path.points") && err.contains("arm cannot follow"),
        "{err}"
    );
}

#[test]
fn bridge_with_robot_sim_gives_the_simulators_results() {
    // Tolerance: bit-identical floats cross the wire, so equal to 1e-9.
    for (scenario, robot) in [("surface-fd-ramp", "sim"), ("teach-one-obstacle", "arm")] {
        let (server, addr) = bridge_server(&[
            "--scenario",
            scenario,
            "--iterations",
            "3",
            "--safety",
            "simulation",
            // The wire's fidelity, not the robustness tools, is tested here.
            "--robustness",
            "plain",
        ]);
        robot_sim(
            &addr,
            [
                "--scenario",
                scenario,
                "--robot",
                robot,
                "--lockstep",
                "--rate-hz",
                "250",
            ],
        );
        let over_bridge = finish(server);
        let direct = json(
            &silc()
                .args(["teach", "--robot", robot, "--scenario", scenario])
                .args(["--iterations", "3", "--json", "--robustness", "plain"])
                .args(["--time-scale", "max"])
                .output()
                .unwrap(),
        );
        assert_eq!(over_bridge["rate_hz"], 250.0);
        let a = forces(&over_bridge);
        assert_eq!(a.len(), 3, "{over_bridge}");
        if robot == "sim" {
            let s = json(
                &silc()
                    .args(["simulate", "--scenario", scenario, "--iterations", "3"])
                    .args(["--rate-hz", "250", "--json", "--robustness", "plain"])
                    .output()
                    .unwrap(),
            );
            for (x, y) in a.iter().zip(forces(&s)) {
                assert!((x - y).abs() <= 1e-9 * (1.0 + y), "{scenario}: {x} vs {y}");
            }
        } else {
            // The arm at 250 Hz against the arm at 1 kHz: the same learning.
            let d = forces(&direct);
            assert!(a[2] < 0.2 * a[0] && d[2] < 0.2 * d[0], "{a:?} {d:?}");
        }
    }
}

#[test]
fn surface_realistic_over_the_bridge_is_the_simulators_run() {
    // The realistic cell (latency, an 8 Hz controller, a noisy sensor) as
    // a separate driver process, under a bridge robot's collaborative
    // limits, with the preset's tools unmodified: it starts without a
    // limit trip and learns trial for trial as `silc simulate` does (whose
    // true force error, which the bridge does not carry, is tested in
    // backend/sim/tests/realistic.rs).
    let scenario = "surface-realistic";
    let (server, addr) = bridge_server(&["--scenario", scenario, "--iterations", "20"]);
    robot_sim(&addr, ["--scenario", scenario, "--lockstep"]);
    let over_bridge = finish(server);
    let statuses: Vec<_> = over_bridge["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["status"].as_str().unwrap().to_owned())
        .collect();
    assert!(statuses.iter().all(|s| s == "completed"), "{statuses:?}");
    let direct = json(
        &silc()
            .args(["simulate", "--scenario", scenario, "--json"])
            .output()
            .unwrap(),
    );
    let (a, d) = (forces(&over_bridge), forces(&direct));
    assert_eq!(a.len(), 20);
    for (x, y) in a.iter().zip(&d) {
        assert!((x - y).abs() <= 1e-9 * (1.0 + y), "{a:?} vs {d:?}");
    }
    assert!(a[4] <= 0.2 * a[0], "measured: {a:?}");
}

#[test]
fn killed_robot_sim_ends_the_trial_as_link_lost_with_its_samples() {
    // Simulation limits: under load a burst of late references makes the
    // simulated robot jump, which the collaborative speed limit would stop.
    let (server, addr) = bridge_server(&[
        "--scenario",
        "teach-one-obstacle",
        "--iterations",
        "2",
        "--safety",
        "simulation",
    ]);
    // Real time: a trial lasts about 3.6 s; kill it a second in.
    let mut sim = silc()
        .args([
            "robot-sim",
            "--connect",
            &addr,
            "--scenario",
            "teach-one-obstacle",
        ])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1200));
    let killed = Instant::now();
    sim.kill().unwrap();
    sim.wait().unwrap();
    let v = finish(server);
    let its = v["iterations"].as_array().unwrap();
    assert_eq!(its.len(), 1, "{v}");
    assert_eq!(its[0]["status"], "aborted");
    let reason = its[0]["abort_reason"].as_str().unwrap();
    assert!(reason.starts_with("link lost"), "{reason}");
    // Every state received was kept: about a second's worth at 1 kHz.
    let samples = its[0]["samples"].as_u64().unwrap();
    assert!(samples > 100, "{samples}");
    assert!(killed.elapsed() < Duration::from_secs(10));
}

#[test]
fn python_example_driver_runs_trials_over_the_bridge() {
    let (server, addr) = bridge_server(&["--scenario", "teach-one-obstacle", "--iterations", "3"]);
    let py = Command::new("python3")
        .args([
            "drivers/python/silc_driver.py",
            "--connect",
            &addr,
            "--lockstep",
            "--trials",
            "3",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("python3 runs");
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let v = finish(server);
    assert_eq!(v["rate_hz"], 500.0, "the learner runs at the driver's rate");
    let its = v["iterations"].as_array().unwrap();
    assert!(its.iter().all(|it| it["status"] == "completed"), "{v}");
    assert!(
        its.iter().all(|it| it["rms_path_error_m"].is_null()),
        "a real robot knows no xd"
    );
    // Below the session's accept threshold, and still falling (the
    // deadband of the robust defaults keeps it from reaching zero).
    let f = forces(&v);
    assert!(f[2] < 0.5 * f[0] && f[2] < 0.05, "{f:?}");
}

#[test]
fn a_demonstration_becomes_the_initial_path() {
    let dir = std::env::temp_dir().join(format!("silc-demo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let traced = dir.join("traced.json");
    let v = json(
        &silc()
            .args([
                "teach",
                "--robot",
                "sim",
                "--scenario",
                "teach-one-obstacle",
            ])
            .args([
                "--method",
                "passive",
                "--iterations",
                "1",
                "--json",
                "--save-path",
            ])
            .arg(&traced)
            .output()
            .unwrap(),
    );
    assert_eq!(v["method"], "passive");
    // The scenario again, starting from the demonstrated path.
    let mut scenario: Value = serde_json::from_slice(
        &silc()
            .args([
                "simulate",
                "--scenario",
                "teach-one-obstacle",
                "--print-config",
            ])
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    scenario["initial_path_m"] = serde_json::from_slice(&std::fs::read(&traced).unwrap()).unwrap();
    let config = dir.join("from-demo.json");
    std::fs::write(&config, scenario.to_string()).unwrap();
    let from_demo = json(
        &silc()
            .args(["simulate", "--json", "--config"])
            .arg(&config)
            .output()
            .unwrap(),
    );
    let straight = json(
        &silc()
            .args(["simulate", "--json", "--scenario", "teach-one-obstacle"])
            .output()
            .unwrap(),
    );
    // Starting from the demonstration, the first trial needs less push.
    assert!(
        forces(&from_demo)[0] < 0.5 * forces(&straight)[0],
        "{:?} vs {:?}",
        forces(&from_demo),
        forces(&straight)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn safety_file_limits_trip_and_are_reported() {
    let dir = std::env::temp_dir().join(format!("silc-safety-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("safety.toml");
    std::fs::write(
        &file,
        r#"
workspace_action = "abort"
force_n = { value = 0.03, action = "abort" }
reference_step_m = { value = 0.01, action = "clamp" }
speed_m_s = { value = 1.0, action = "abort" }
deviation_m = { value = 0.5, action = "abort" }
"#,
    )
    .unwrap();
    let v = json(
        &silc()
            .args([
                "teach",
                "--robot",
                "sim",
                "--scenario",
                "teach-one-obstacle",
                "--json",
                "--safety",
            ])
            .arg(&file)
            .output()
            .unwrap(),
    );
    let it = &v["iterations"][0];
    assert_eq!(it["status"], "aborted");
    let reason = it["abort_reason"].as_str().unwrap();
    assert!(
        reason.starts_with("force limit exceeded") && reason.contains("> 0.0300 N at s ="),
        "{reason}"
    );
    // A bad limit is refused with its field.
    std::fs::write(&file, "force_n = { value = -1.0, action = \"abort\" }\nreference_step_m = { value = 0.01, action = \"clamp\" }\nspeed_m_s = { value = 1.0, action = \"abort\" }\ndeviation_m = { value = 0.5, action = \"abort\" }\nworkspace_action = \"abort\"\n").unwrap();
    let out = silc()
        .args([
            "teach",
            "--robot",
            "sim",
            "--scenario",
            "teach-one-obstacle",
            "--safety",
        ])
        .arg(&file)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("safety.force_n.value"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The same slow robot, realising twice the stiffness it is told and its
/// own damping whatever it is told: the tuner finds the stiffness from
/// trial 1 and judges its candidates on a model that realises it and on
/// one that realises the session's; re-checked once it changed the
/// session's damping, it finds the robot about the impedance found
/// before; no limit trips, and the error falls by 80 % in five trials.
#[test]
fn auto_tuning_models_a_robot_that_realises_another_stiffness() {
    let (dir, file) = preset_file("silc-teach-stiffer", "teach-one-obstacle", |robot| {
        slow_robot(robot);
        let mut z = robot["impedance"].clone();
        z["stiffness_n_m"] = (2.0 * z["stiffness_n_m"].as_f64().unwrap()).into();
        robot["robot_impedance"] = z;
    });
    let (v, err) = slow_robot_run("teach-one-obstacle", &file, 5, &["--tuning", "auto"]);
    assert!(
        err.contains("2.00× the session's")
            && err.contains("modelled with it, and with the session's"),
        "{err}"
    );
    // Re-checked after trial 4, the damping the tuner gave the session
    // not realised by this robot: told from the impedance found before.
    assert!(err.contains("tuner: from trial 4: "), "{err}");
    assert!(!err.contains("cannot tell"), "{err}");
    let trials = v["iterations"].as_array().unwrap();
    assert_eq!(trials.len(), 5, "{v}");
    assert!(trials.iter().all(|t| t["status"] == "completed"), "{v}");
    let f = forces(&v);
    assert!(f[4] < 0.2 * f[0], "{f:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A robot slower than every preset: 40 ms late, a 30 ms lag, a 0.5 N
/// biased and 0.3 N noisy sensor behind a 30 Hz low-pass.
fn slow_robot(robot: &mut Value) {
    robot["realism"] = serde_json::json!({
        "latency_s": 0.04,
        "controller_bandwidth_hz": 2.0 / 0.03 / std::f64::consts::TAU,
        "force_bias_n": 0.5,
        "force_lowpass_hz": 30.0,
    });
    robot["force_noise_n"] = 0.3.into();
}

/// A scenario file in a fresh directory: `preset` as `silc simulate
/// --print-config` prints it, changed by `edit`.
fn preset_file(
    name: &str,
    preset: &str,
    edit: impl FnOnce(&mut Value),
) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut config = json(
        &silc()
            .args(["simulate", "--scenario", preset, "--print-config"])
            .output()
            .unwrap(),
    );
    edit(&mut config);
    let file = dir.join("scenario.json");
    std::fs::write(&file, config.to_string()).unwrap();
    (dir, file)
}

#[test]
fn teach_with_tuning_auto_applies_what_the_tuner_finds_after_the_first_trial() {
    // The realistic cell with the paper's soft damping and a high λ, as a
    // person new to the robot might set them.
    // Its pace 0.1 m/s for ten trials, then 0.12: the tuning from trial 2
    // judges trials 3–10; the check after trial 5 finds nothing new, the
    // one after trial 8 that trial 11 goes at a pace not judged.
    let (dir, file) = preset_file("silc-teach-tuning", "teach-realistic", |config| {
        config["learning_rate_m_n"] = 0.2.into();
        config["impedance"]["damping_n_s_m"] = 6.0.into();
        let mut paces = vec![0.1; 10];
        paces.push(0.12);
        config["speed"] = serde_json::json!({"kind": "table", "speeds_m_s": paces});
    });
    let out = silc()
        .args(["teach", "--robot", "sim", "--config"])
        .arg(&file)
        .args(["--iterations", "9", "--tuning", "auto", "--json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    let v = json(&out);
    // The robot unknown, trial 1 learns between trials only: its
    // reference stands still, and cannot tell; trial 2's can.
    assert!(err.contains("learn between trials only"), "{err}");
    assert!(
        err.contains("tuner: trial 1 cannot tell (too little excitation"),
        "{err}"
    );
    assert!(
        err.contains("tuner: from trial 2: 2") && err.contains("ms late"),
        "{err}"
    );
    // Its robot realises the impedance it is told.
    assert!(
        err.contains("tuner: it realises a stiffness of")
            && err.contains("within 20 % of the session's, which is kept"),
        "{err}"
    );
    assert!(err.contains("tuner: applied from trial 3 on"), "{err}");
    assert!(
        err.contains("tuner: trial 5: the robot responds as before: nothing to tune"),
        "{err}"
    );
    assert!(
        err.contains("tuner: trial 8: the robot responds as before, and the next trials go at paces not judged yet"),
        "{err}"
    );
    assert!(err.contains("tuner: from trial 8: "), "{err}");
    let f = forces(&v);
    assert_eq!(f.len(), 9, "{v}");
    assert!(
        v["iterations"]
            .as_array()
            .unwrap()
            .iter()
            .all(|i| i["status"] == "completed"),
        "{v}"
    );
    assert!(f[4] < 0.5 * f[0], "{f:?}\n{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A robot slower than every preset (40 ms late, a 30 ms lag, a 0.5 N
/// biased and 0.3 N noisy sensor behind a 30 Hz low-pass), as `silc
/// robot-sim` over the bridge, and the paper's teaching preset unmodified:
/// its in-trial feedback rings through that delay and trips the speed
/// limit in trial 1. In `auto` the first trial learns between trials only
/// and the tuner, from it, finds the delay and lag and parameters that
/// learn on that robot (realised by it: the damping travels in
/// TRIAL_START): no limit trips, and the error falls.
#[test]
fn auto_tuning_learns_on_a_robot_the_preset_rings_on() {
    let (dir, file) = preset_file("silc-teach-unknown", "teach-one-obstacle", |robot| {
        slow_robot(robot);
    });
    let run =
        |tuning: &str| slow_robot_run("teach-one-obstacle", &file, 5, &["--tuning", tuning]).0;
    let off = run("off");
    let first = &off["iterations"][0];
    assert_eq!(first["status"], "aborted", "{off}");
    assert!(
        first["abort_reason"]
            .as_str()
            .unwrap()
            .contains("speed limit"),
        "{off}"
    );
    let auto = run("auto");
    let trials = auto["iterations"].as_array().unwrap();
    assert_eq!(trials.len(), 5, "{auto}");
    assert!(trials.iter().all(|t| t["status"] == "completed"), "{auto}");
    let f = forces(&auto);
    assert!(f[4] < 0.4 * f[0], "{f:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `iterations` trials of `preset` (seed 3), `silc teach`'s `args` beside,
/// over the bridge to `silc robot-sim` running the robot of `file`: the
/// run's JSON and the server's log.
fn slow_robot_run(
    preset: &str,
    file: &std::path::Path,
    iterations: u32,
    args: &[&str],
) -> (Value, String) {
    let iterations = iterations.to_string();
    let mut all = vec![
        "--scenario",
        preset,
        "--iterations",
        &iterations,
        "--seed",
        "3",
    ];
    all.extend_from_slice(args);
    let (server, addr, log) = bridge_server_logged(&all);
    let config = file.to_str().unwrap();
    robot_sim(&addr, ["--lockstep", "--seed", "3", "--config", config]);
    (finish(server), log.join().unwrap())
}

/// The force-holding preset at a robot's scale (`surface-realistic`,
/// unmodified: 5 N on a stiff surface) on the robot slower than every
/// preset, over the bridge, in `auto`: the tuner finds its 40 ms and 30 ms
/// from trial 2 (trial 1's reference stands still: it learns between
/// trials only) and the force error falls, no limit tripped.
#[test]
fn auto_tuning_holds_a_force_on_a_robot_slower_than_every_preset() {
    let (dir, file) = preset_file("silc-teach-surface", "surface-realistic", slow_robot);
    let (v, log) = slow_robot_run("surface-realistic", &file, 5, &["--tuning", "auto"]);
    let trials = v["iterations"].as_array().unwrap();
    assert_eq!(trials.len(), 5, "{v}");
    assert!(trials.iter().all(|t| t["status"] == "completed"), "{v}");
    let late: f64 = log
        .split("tuner: from trial 2: ")
        .nth(1)
        .and_then(|l| l.split(" ms late").next())
        .and_then(|ms| ms.parse().ok())
        .unwrap_or_else(|| panic!("no delay found from trial 2:\n{log}"));
    assert!((late - 40.0).abs() <= 5.0, "{log}");
    assert!(log.contains("tuner: applied from trial 3 on"), "{log}");
    let f = forces(&v);
    assert!(f[4] < 0.2 * f[0], "{f:?}\n{log}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `--identify` over the bridge on the robot slower than every preset, on
/// the paper's teaching preset: before trial 1 an identification trial
/// makes its step and chirp — under a damped impedance: on the paper's
/// soft one (9 N/m, 6 N·s/m) that robot swings against the person's hand
/// by itself, and the motion tripped the speed limit —, the tuner tells
/// the robot's 40 ms from it and its parameters run from trial 1 on,
/// which no limit stops.
#[test]
fn an_identification_trial_tells_the_tuner_the_robot_before_trial_1() {
    let (dir, file) = preset_file("silc-teach-identify", "teach-one-obstacle", slow_robot);
    let (v, err) = slow_robot_run(
        "teach-one-obstacle",
        &file,
        3,
        &["--tuning", "auto", "--identify"],
    );
    assert!(
        err.contains("identification: before trial 1: the reference moves")
            && err.contains("The impedance's damping 55 N·s/m"),
        "{err}"
    );
    let late: f64 = err
        .split("tuner: from the identification trial: ")
        .nth(1)
        .and_then(|r| r.split(" ms late").next())
        .and_then(|ms| ms.parse().ok())
        .unwrap_or_else(|| panic!("{err}"));
    assert!((late - 40.0).abs() <= 5.0, "{err}");
    assert!(err.contains("tuner: applied from trial 1 on"), "{err}");
    let trials = v["iterations"].as_array().unwrap();
    assert_eq!(trials.len(), 3, "{v}");
    assert!(trials.iter().all(|t| t["status"] == "completed"), "{v}");
    let f = forces(&v);
    assert!(f[2] < f[0], "{f:?}\n{err}");
    std::fs::remove_dir_all(&dir).ok();
}
