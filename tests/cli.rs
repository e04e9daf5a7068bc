//! The `silc` command line, run as a user runs it.

use std::process::Command;

fn silc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_silc"))
        .args(args)
        .output()
        .expect("silc runs")
}

#[test]
fn simulate_json_prints_one_object_with_the_documented_fields() {
    let out = silc(&["simulate", "--scenario", "teach-one-obstacle", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    assert_eq!(v["scenario"], "teach-one-obstacle");
    assert_eq!(v["method"], "silc");
    assert_eq!(v["rate_hz"], 1000.0);
    let its = v["iterations"].as_array().unwrap();
    assert_eq!(its.len(), 5);
    for (i, it) in its.iter().enumerate() {
        assert_eq!(it["iteration"], i + 1);
        for key in [
            "speed_m_s",
            "mean_abs_force_error_n",
            "rms_force_error_n",
            "max_abs_force_error_n",
            "rms_path_error_m",
        ] {
            assert!(it[key].as_f64().unwrap().is_finite(), "{key}");
        }
    }
    let first = its[0]["mean_abs_force_error_n"].as_f64().unwrap();
    let last = its[4]["mean_abs_force_error_n"].as_f64().unwrap();
    assert!(last < first);
}

#[test]
fn the_example_toml_scenario_and_a_printed_json_config_run() {
    let out = silc(&[
        "simulate",
        "--config",
        concat!(env!("CARGO_MANIFEST_DIR"), "/examples/wavy-surface.toml"),
        "--iterations",
        "2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("wavy-surface"));

    let dir = tempdir();
    let printed = silc(&["simulate", "--scenario", "impedance-ke5", "--print-config"]);
    let file = dir.join("ke5.json");
    std::fs::write(&file, &printed.stdout).unwrap();
    let out = silc(&[
        "simulate",
        "--config",
        file.to_str().unwrap(),
        "--method",
        "impedance",
        "--iterations",
        "1",
        "--rate-hz",
        "200",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn bad_input_is_refused_naming_the_field() {
    let out = silc(&["simulate", "--scenario", "surface-fd0", "--rate-hz", "1e9"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("rate_hz"));
    let out = silc(&["simulate", "--scenario", "surface-fd0", "--method", "pid"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("method"));

    let dir = tempdir();
    let file = dir.join("bad.json");
    let mut cfg: serde_json::Value = serde_json::from_slice(
        &silc(&["simulate", "--scenario", "surface-fd0", "--print-config"]).stdout,
    )
    .unwrap();
    cfg["learning_rate_m_n"] = serde_json::json!(-0.35);
    std::fs::write(&file, cfg.to_string()).unwrap();
    let out = silc(&["simulate", "--config", file.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("learning_rate_m_n"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    cfg["learning_rate_m_n"] = serde_json::json!(0.35);
    cfg["surprise"] = serde_json::json!(1);
    std::fs::write(&file, cfg.to_string()).unwrap();
    let out = silc(&["simulate", "--config", file.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("surprise"));

    // A Franka arm's flags, a negative number among them, name themselves.
    for (flags, named) in [
        (["--franka-deadband-n", "-1"], "--franka-deadband-n"),
        (["--franka-placement", "1,2,3"], "--franka-placement"),
    ] {
        let db = dir.join("never.db");
        let mut args = vec![
            "serve",
            "--robot",
            "franka:127.0.0.1:1",
            "--db",
            db.to_str().unwrap(),
        ];
        args.extend(flags);
        let out = silc(&args);
        assert!(!out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains(named) && !stderr.contains("unexpected argument"),
            "{stderr}"
        );
    }
    let db = dir.join("url.db");
    let out = silc(&[
        "serve",
        "--robot",
        "franka:http://10.0.0.2",
        "--db",
        db.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("without http://"));
}

#[test]
fn reproduce_writes_csv_plots_and_the_summary() {
    let dir = tempdir();
    let out = silc(&[
        "reproduce",
        "--out",
        dir.to_str().unwrap(),
        "--csv-rate-hz",
        "10",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in silc_sim::PAPER {
        assert!(dir.join(format!("{name}.svg")).is_file(), "{name}.svg");
        assert!(
            dir.join(format!("{name}-silc.csv")).is_file(),
            "{name}-silc.csv"
        );
    }
    for extra in [
        "speed-up-time-ilc.csv",
        "impedance-ke5-impedance.csv",
        "teach-two-obstacles-rbfnn.csv",
    ] {
        assert!(dir.join(extra).is_file(), "{extra}");
    }
    let csv = std::fs::read_to_string(dir.join("surface-fd0-silc.csv")).unwrap();
    assert!(csv.starts_with("iteration,t_s,s_m,x_m,xd_m,f_n,fd_n,reference_m\n"));
    let summary = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(summary.contains("Table I") && summary.contains("6.47"));
    let svg = std::fs::read_to_string(dir.join("teach-one-obstacle.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("path per trial"));
}

fn tempdir() -> std::path::PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "silc-cli-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn sweep_writes_the_csv_the_heat_map_and_a_recommendation() {
    let out_dir = tempdir().join("sweep");
    let dir = out_dir.to_str().unwrap();
    for backend in ["cpu", "gpu"] {
        let out = silc(&[
            "sweep",
            "--scenario",
            "teach-one-obstacle",
            "--variants",
            "500",
            "--trials",
            "3",
            "--estimate",
            "--backend",
            backend,
            // The shader runs the plain law (the tools sweep on the CPU).
            "--robustness",
            "plain",
            "--out",
            dir,
        ]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{backend}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains(&format!("on {backend}")), "{stdout}");
        assert!(stdout.contains("recommended λ = "), "{stdout}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("environment estimate from 2 trials"),
            "the estimate is reported"
        );
        let csv = std::fs::read_to_string(out_dir.join("sweep.csv")).unwrap();
        // A row per variant, the scenario's own last.
        assert_eq!(csv.lines().count(), 502);
        assert!(
            csv.lines()
                .next()
                .unwrap()
                .ends_with("mean_force_trial_3_n")
        );
        let png = std::fs::read(out_dir.join("sweep.png")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out_dir.join("sweep.json")).unwrap()).unwrap();
        assert_eq!(json["backend"], backend);
        assert_eq!(json["report"]["cells"].as_array().unwrap().len(), 500);
    }
    for (args, needle) in [
        (vec!["--backend", "tpu"], "backend"),
        (vec!["--variants", "3"], "--variants"),
        (vec!["--threshold-n", "-1"], "--threshold-n"),
    ] {
        let mut all = vec!["sweep", "--scenario", "surface-fd0", "--out", dir];
        all.extend(args);
        let out = silc(&all);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{needle}: {err}");
    }
}

#[test]
fn the_uis_copy_of_the_openapi_document_is_the_servers() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_silc"))
        .arg("openapi")
        .output()
        .unwrap();
    assert!(out.status.success());
    let served: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/frontend/openapi.json");
    let copy: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    assert!(
        served == copy,
        "frontend/openapi.json is stale: run `cargo run -- openapi > frontend/openapi.json`"
    );
}

#[test]
fn a_simulation_runs_behind_the_safety_limits_and_says_which_one_tripped() {
    let dir = tempdir();
    let out = silc(&["simulate", "--scenario", "surface-fd1", "--print-config"]);
    let mut config: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // The surface pushes back about 1 N: a 0.5 N force limit trips in every
    // trial, which ends aborted and learns nothing.
    config["safety"] = serde_json::json!({
        "force_n": {"value": 0.5, "action": "abort"},
        "reference_step_m": {"value": 1.0, "action": "clamp"},
        "speed_m_s": {"value": 1000.0, "action": "abort"},
        "workspace": null,
        "workspace_action": "abort",
        "deviation_m": {"value": 10.0, "action": "abort"}
    });
    config["iterations"] = 3.into();
    let path = dir.join("tight.json");
    std::fs::write(&path, config.to_string()).unwrap();
    let out = silc(&["simulate", "--config", path.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let its = v["iterations"].as_array().unwrap();
    assert_eq!(its.len(), 3);
    for it in its {
        assert_eq!(it["status"], "aborted", "{it}");
        let reason = it["abort_reason"].as_str().unwrap();
        assert!(reason.starts_with("force limit exceeded"), "{reason}");
        assert!(reason.contains("> 0.5000 N"), "{reason}");
    }
    // The table says it too.
    let out = silc(&["simulate", "--config", path.to_str().unwrap()]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("aborted: force limit exceeded"), "{table}");
    // Without the tight limit the same scenario completes every trial.
    let out = silc(&[
        "simulate",
        "--scenario",
        "surface-fd1",
        "--iterations",
        "3",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for it in v["iterations"].as_array().unwrap() {
        assert_eq!(it["status"], "completed");
        assert!(it.get("abort_reason").is_none());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_sweep_draws_its_progress_on_a_terminal_and_none_on_a_pipe() {
    let dir = tempdir();
    let bin = env!("CARGO_BIN_EXE_silc");
    let sweep = |out: &str| {
        vec![
            "sweep".to_owned(),
            "--scenario".into(),
            "surface-fd0".into(),
            "--variants".into(),
            "500".into(),
            "--trials".into(),
            "3".into(),
            "--backend".into(),
            "cpu".into(),
            "--out".into(),
            dir.join(out).display().to_string(),
        ]
    };
    // On a pipe: the results on stdout, nothing drawn on stderr.
    let piped = Command::new(bin).args(sweep("piped")).output().unwrap();
    assert!(
        piped.status.success(),
        "{}",
        String::from_utf8_lossy(&piped.stderr)
    );
    let stderr = String::from_utf8_lossy(&piped.stderr);
    assert!(!stderr.contains('%') && !stderr.contains('\r'), "{stderr}");
    assert!(String::from_utf8_lossy(&piped.stdout).contains("variants"));
    // On a pseudo-terminal (`script` gives the command one): a bar.
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("SKIP: no `script` (util-linux) to give the sweep a terminal");
        return;
    }
    let command = std::iter::once(bin.to_owned())
        .chain(sweep("tty"))
        .collect::<Vec<_>>()
        .join(" ");
    let tty = Command::new("script")
        .args(["-qfec", &command, "/dev/null"])
        .output()
        .unwrap();
    assert!(
        tty.status.success(),
        "{}",
        String::from_utf8_lossy(&tty.stdout)
    );
    let shown = String::from_utf8_lossy(&tty.stdout);
    assert!(shown.contains("sweep [") && shown.contains('%'), "{shown}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn tune_recommends_for_a_robot_and_refuses_what_it_cannot_model() {
    // A robot 40 ms late with a 30 ms lag, judged over 3 trials.
    let robot = |more: &[&str]| {
        let mut args = vec![
            "tune",
            "--scenario",
            "teach-one-obstacle",
            "--delay-ms",
            "40",
            "--lag-ms",
            "30",
            "--trials",
            "3",
        ];
        args.extend_from_slice(more);
        silc(&args)
    };
    let out = robot(&["--bias-n", "0.5", "--noise-n", "0.3", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let report = &v["report"];
    // Two stages: λ with the damping, then the robustness tools around
    // the best (no gain decay for teach-one-obstacle's rising pace).
    assert!(report["candidates"].as_u64().unwrap() > 30, "{report}");
    assert_eq!(report["model"]["delay_s"], 0.04);
    assert_eq!(
        v["judged"],
        serde_json::json!({"from_trial": 1, "trials": 3})
    );
    let tuned = &v["scenario"];
    assert_eq!(
        tuned["name"], "teach-one-obstacle",
        "the scenario, tuned: {v}"
    );
    let lr = tuned["learning_rate_m_n"].as_f64().unwrap();
    assert_eq!(
        lr,
        report["recommended"]["candidate"]["learning_rate_m_n"]
            .as_f64()
            .unwrap()
    );
    // Judged from a later trial, at its pace: the trials are the session's.
    // (and a negative bias, as a person types it)
    let later = robot(&["--from-trial", "12", "--bias-n", "-0.5"]);
    let text = String::from_utf8_lossy(&later.stdout);
    assert!(later.status.success(), "{text}");
    assert!(
        text.contains("(trial 12) →") && text.contains("(trial 14)"),
        "{text}"
    );
    // A robot that realises another impedance: judged with it and with
    // the scenario's.
    let stiffer = robot(&["--robot-impedance", "1,6,18", "--json"]);
    assert!(
        stiffer.status.success(),
        "{}",
        String::from_utf8_lossy(&stiffer.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&stiffer.stdout).unwrap();
    assert_eq!(
        v["report"]["model"]["impedance"],
        serde_json::json!({"mass_kg": 1.0, "damping_n_s_m": 6.0, "stiffness_n_m": 18.0})
    );
    for (flag, value) in [
        ("--robot-impedance", "1,6"),
        ("--robot-impedance", "1,-6,18"),
        ("--robot-impedance", "1,x,18"),
        ("--delay-ms", "90"),
        ("--noise-n", "-1"),
        ("--trials", "1"),
        ("--bandwidth-hz", "0"),
        ("--from-trial", "0"),
        ("--lag-ms", "-5"),
    ] {
        let given = format!("{flag}={value}");
        let out = silc(&["tune", "--scenario", "teach-one-obstacle", &given]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag), "{flag}: {err}");
    }
}
