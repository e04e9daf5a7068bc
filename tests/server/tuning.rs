//! The tuner in a session: the robot identified from its first trial, a
//! recommendation shown (`advise`) or applied before the next trial
//! (`auto`), as a change in the history that undo takes back; the paper's
//! presets left alone.

use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::support::*;

/// The session's tuning once it is no longer running.
fn tuned(a: &str, id: i64) -> Value {
    let since = Instant::now();
    loop {
        let (status, t) = get(a, &format!("/api/v1/sessions/{id}/tuning"));
        if status == 200 && t["status"] != "running" {
            return t;
        }
        assert!(
            since.elapsed() < Duration::from_secs(240),
            "still {status}: {t}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// A session of the realistic teaching preset (20 ms of latency, an 8 Hz
/// controller: a robot the paper's parameters ring on), with the paper's
/// soft damping and a high learning rate, as a person new to the robot
/// might set it.
fn session(a: &str, tuning: Option<&str>) -> i64 {
    let robot = robot_of_kind(a, "sim");
    let mut overrides = json!({"learning_rate_m_n": 0.2, "impedance": {"damping_n_s_m": 6.0}});
    if let Some(t) = tuning {
        overrides["tuning"] = json!(t);
    }
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "new robot", "robot_id": robot, "preset": "teach-realistic", "overrides": overrides}),
    );
    assert_eq!(status, 201, "{s}");
    s["id"].as_i64().unwrap()
}

fn learning_rate(a: &str, id: i64) -> f64 {
    get(a, &format!("/api/v1/sessions/{id}")).1["scenario"]["learning_rate_m_n"]
        .as_f64()
        .unwrap()
}

#[test]
fn advise_identifies_the_robot_after_its_first_trial_and_apply_is_a_change_undo_takes_back() {
    let dir = Dir::new("tuning-advise");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let id = session(a, None);
    let (_, s) = get(a, &format!("/api/v1/sessions/{id}"));
    assert_eq!(
        s["scenario"]["tuning"], "advise",
        "the default of a new session"
    );
    let (status, none) = get(a, &format!("/api/v1/sessions/{id}/tuning"));
    assert_eq!(status, 404, "{none}");
    let (status, v) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{v}");
    assert_eq!(wait_trial(a, id, 1)["status"], "completed");
    let t = tuned(a, id);
    assert_eq!(t["status"], "ready", "{t}");
    assert_eq!(t["trial"], 1);
    // The preset's robot: 20 ms late, a critically damped 8 Hz controller
    // (2/ω ≈ 40 ms as one time constant).
    let r = &t["report"]["identified"]["response"];
    let delay = r["delay_s"].as_f64().unwrap();
    assert!((delay - 0.02).abs() <= 0.005, "{r}");
    let lag = match r["lag"]["order"].as_str() {
        Some("second") => {
            r["lag"]["tau1_s"].as_f64().unwrap() + r["lag"]["tau2_s"].as_f64().unwrap()
        }
        Some("first") => r["lag"]["tau_s"].as_f64().unwrap(),
        _ => 0.0,
    };
    let tau = 2.0 / (std::f64::consts::TAU * 8.0);
    assert!((lag / tau - 1.0).abs() <= 0.2, "{r}");
    // The simulated robot realises the impedance it is told: found so,
    // and the tuner keeps the session's.
    let z = &t["report"]["identified"]["impedance"];
    assert_eq!(z["status"], "identified", "{z}");
    let k = z["stiffness_scale"].as_f64().unwrap();
    assert!((k - 1.0).abs() <= 0.2, "{z}");
    assert_eq!(z["material"], false, "{z}");
    // A teaching session starts out of contact: its sensor's bias is read
    // over the first ticks.
    let identified = &t["report"]["identified"];
    assert_eq!(identified["bias"]["status"], "identified", "{identified}");
    assert!(identified["bias_n"].is_f64(), "{identified}");
    assert!(
        identified["bias_note"]
            .as_str()
            .unwrap()
            .contains("before the robot moved"),
        "{identified}"
    );
    let trace = &t["report"]["trace"];
    let n = trace["t_s"].as_array().unwrap().len();
    assert!(
        n > 100 && trace["modelled_m"].as_array().unwrap().len() == n,
        "{trace}"
    );
    // Judged over the 8 trials after it, each at its planned pace.
    assert_eq!(
        t["report"]["judged"],
        json!({"from_trial": 2, "trials": 8}),
        "{t}"
    );
    let recommended = &t["report"]["recommended"]["candidate"];
    assert!(recommended.is_object(), "{t}");
    assert!(
        !t["report"]["changes"].as_array().unwrap().is_empty(),
        "{t}"
    );
    // Nothing changed until a person applies it.
    assert_eq!(learning_rate(a, id), 0.2);
    let apply = format!("/api/v1/sessions/{id}/tuning/apply");
    // Not over a person's edit made since, nor against a stale version,
    // nor with a body it does not take.
    let edit = json!({"overrides": {"learning_rate_m_n": 0.15}});
    assert_eq!(
        crate::patch(a, &format!("/api/v1/sessions/{id}"), &edit).0,
        200
    );
    let (status, stale) = post(a, &apply, &json!({}));
    assert_eq!(
        (status, stale["error"]["code"].as_str()),
        (409, Some("tuning_stale")),
        "{stale}"
    );
    assert_eq!(
        post(a, &format!("/api/v1/sessions/{id}/undo"), &json!({})).0,
        200
    );
    let json_type = ("Content-Type", "application/json");
    let (status, _, _) = http_with_headers(
        a,
        "POST",
        &apply,
        &[("If-Match", "\"v1\""), json_type],
        b"{}",
    );
    assert_eq!(status, 412);
    let (status, junk) = post(a, &apply, &json!({"a": 1}));
    assert_eq!(status, 422, "{junk}");
    // Two at once (a double click, two tabs): applied once.
    let both = std::thread::scope(|scope| {
        let one = scope.spawn(|| post(a, &apply, &json!({})));
        let two = scope.spawn(|| post(a, &apply, &json!({})));
        [one.join().unwrap(), two.join().unwrap()]
    });
    let statuses: Vec<u16> = both.iter().map(|(s, _)| *s).collect();
    assert!(
        statuses.contains(&200) && statuses.contains(&409),
        "{both:?}"
    );
    let (_, applied) = both.into_iter().find(|(s, _)| *s == 200).unwrap();
    let (_, changes) = get(a, &format!("/api/v1/sessions/{id}/changes"));
    let by_tuning = changes
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| !c["what"]["by"]["tuning"].is_null())
        .count();
    assert_eq!(by_tuning, 1, "{changes}");
    assert_eq!(
        applied["scenario"]["learning_rate_m_n"], recommended["learning_rate_m_n"],
        "{applied}"
    );
    assert_eq!(
        applied["scenario"]["impedance"]["damping_n_s_m"],
        recommended["damping_n_s_m"]
    );
    let (status, again) = post(
        a,
        &format!("/api/v1/sessions/{id}/tuning/apply"),
        &json!({}),
    );
    assert_eq!(
        (status, again["error"]["code"].as_str()),
        (409, Some("nothing_to_apply"))
    );
    assert!(get(a, &format!("/api/v1/sessions/{id}/tuning")).1["applied_at"].is_string());
    // In the history, as the tuning's; undone, the person's values return.
    let (_, changes) = get(a, &format!("/api/v1/sessions/{id}/changes"));
    let last = changes.as_array().unwrap().last().unwrap().clone();
    assert_eq!(last["what"]["by"]["tuning"]["trial"], 1, "{last}");
    let (status, u) = post(a, &format!("/api/v1/sessions/{id}/undo"), &json!({}));
    assert_eq!(status, 200, "{u}");
    assert_eq!(learning_rate(a, id), 0.2);
    // Undone, it may be applied again.
    assert!(get(a, &format!("/api/v1/sessions/{id}/tuning")).1["applied_at"].is_null());
    assert_eq!(post(a, &apply, &json!({})).0, 200);
    // Tuning again now would identify the robot from trial 1 with the
    // parameters applied since, which it did not run with: refused.
    let now = format!("/api/v1/sessions/{id}/tuning");
    let (status, refused) = post(a, &now, &json!({}));
    assert_eq!(
        (status, refused["error"]["code"].as_str()),
        (409, Some("no_trial")),
        "{refused}"
    );
    assert!(
        refused["error"]["message"]
            .as_str()
            .unwrap()
            .contains("the parameters changed after trial 1 started"),
        "{refused}"
    );
    // A rename changes no parameter: still refused, for the apply.
    let rename = json!({"name": "renamed"});
    assert_eq!(
        crate::patch(a, &format!("/api/v1/sessions/{id}"), &rename).0,
        200
    );
    assert_eq!(post(a, &now, &json!({})).0, 409);
    // The apply undone, the parameters are trial 1's again: tuned from it.
    assert_eq!(
        post(a, &format!("/api/v1/sessions/{id}/undo"), &json!({})).0,
        200
    );
    let (status, head, again) = http_with_headers(
        a,
        "POST",
        &now,
        &[("Content-Type", "application/json")],
        b"{}",
    );
    assert_eq!(status, 202, "{}", String::from_utf8_lossy(&again));
    assert!(
        head.lines().any(|l| l == format!("location: {now}")),
        "{head}"
    );
    let t = tuned(a, id);
    assert_eq!(
        (t["trial"].as_i64(), t["status"].as_str()),
        (Some(1), Some("ready")),
        "{t}"
    );
    // A list is no empty body; an archived session is not tuned.
    assert_eq!(post(a, &now, &json!([])).0, 422);
    let archive = json!({"status": "archived"});
    assert_eq!(
        crate::patch(a, &format!("/api/v1/sessions/{id}"), &archive).0,
        200
    );
    let (status, archived) = post(a, &now, &json!({}));
    assert_eq!(
        (status, archived["error"]["code"].as_str()),
        (409, Some("archived")),
        "{archived}"
    );
}

#[test]
fn auto_applies_before_the_next_trial_and_the_papers_presets_are_left_alone() {
    let dir = Dir::new("tuning-auto");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let id = session(a, Some("auto"));
    let (status, v) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{v}");
    assert_eq!(wait_trial(a, id, 1)["status"], "completed");
    // The robot unknown, trial 1 learned between trials only: its
    // reference stood still, and the tuner says it cannot tell from it.
    let t = tuned(a, id);
    assert_eq!(t["status"], "refused", "{t}");
    assert!(
        t["reason"]
            .as_str()
            .unwrap()
            .contains("too little excitation"),
        "{t}"
    );
    let (status, v) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(status, 202, "{v}");
    assert_eq!(wait_trial(a, id, 2)["status"], "completed");
    // Told the end, the next trial waits for the tuner.
    let (status, wait) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
    assert_eq!(
        (status, wait["error"]["code"].as_str()),
        (409, Some("tuning_running")),
        "{wait}"
    );
    let t = tuned(a, id);
    assert_eq!(
        (
            t["trial"].as_i64(),
            t["status"].as_str(),
            t["applied_by"].as_str()
        ),
        (Some(2), Some("ready"), Some("the tuner")),
        "{t}"
    );
    assert_eq!(t["report"]["judged"]["from_trial"], 3, "{t}");
    let recommended = &t["report"]["recommended"]["candidate"];
    assert_eq!(
        json!(learning_rate(a, id)),
        recommended["learning_rate_m_n"]
    );
    let (_, changes) = get(a, &format!("/api/v1/sessions/{id}/changes"));
    let last = changes.as_array().unwrap().last().unwrap().clone();
    assert_eq!(last["what"]["by"]["tuner"]["trial"], 2, "{last}");
    for n in 3..=5 {
        let (status, v) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 202, "{v}");
        assert_eq!(wait_trial(a, id, n)["status"], "completed");
    }
    // Re-checked after trial 5: the robot responds as it did.
    let t = tuned(a, id);
    assert_eq!(
        (t["trial"].as_i64(), t["status"].as_str()),
        (Some(5), Some("unchanged")),
        "{t}"
    );
    assert_eq!(t["report"]["unchanged"]["since_trial"], 2, "{t}");
    // The preset's one pace: trials 6–8 go at the pace judged then.
    assert_eq!(t["report"]["judged"]["from_trial"], 3, "{t}");

    // The paper's teaching preset: off, nothing tuned.
    let robot = robot_of_kind(a, "sim");
    let (_, paper) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "paper", "robot_id": robot, "preset": "teach-one-obstacle"}),
    );
    let paper = paper["id"].as_i64().unwrap();
    assert_eq!(
        get(a, &format!("/api/v1/sessions/{paper}")).1["scenario"]["tuning"],
        "off"
    );
    post(a, &format!("/api/v1/sessions/{paper}/trials"), &json!({}));
    assert_eq!(wait_trial(a, paper, 1)["status"], "completed");
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(get(a, &format!("/api/v1/sessions/{paper}/tuning")).0, 404);
}

#[test]
fn an_identification_trial_before_the_first_tunes_an_unknown_robot_and_learns_nothing() {
    let dir = Dir::new("tuning-identification");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let id = session(a, Some("auto"));
    let trials = format!("/api/v1/sessions/{id}/trials");
    // Only a demonstration traces a path; a kind it does not know is named.
    for (body, field) in [
        (
            json!({"kind": "identification", "use_as_initial_path": true}),
            "use_as_initial_path",
        ),
        (json!({"kind": "identify"}), "kind"),
    ] {
        let (status, e) = post(a, &trials, &body);
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (422, Some(field)),
            "{e}"
        );
    }
    assert_eq!(get(a, &trials).1, json!([]), "nothing stored");
    // What it will make the robot do, said before it starts.
    let (status, m) = get(a, &format!("/api/v1/sessions/{id}/identification"));
    assert_eq!(status, 200, "{m}");
    let amplitude = m["amplitude_m"].as_f64().unwrap();
    assert!((0.001..=0.004).contains(&amplitude), "{m}");
    // Its path takes 4 s: the chirp shortened so that it ends before.
    let lasts = m["duration_s"].as_f64().unwrap();
    assert!((3.0..=3.5).contains(&lasts), "{m}");
    assert!(m["description"].as_str().unwrap().contains("chirp"), "{m}");
    assert!(m.get("offsets_m").is_none(), "{m}");
    // The session's soft damping (6 N·s/m) raised for it: critical at its pace.
    let c = m["impedance"]["damping_n_s_m"].as_f64().unwrap();
    assert!(c > 6.0 * 5.0, "{m}");
    assert!(
        m["description"]
            .as_str()
            .unwrap()
            .contains("damping raised from 6"),
        "{m}"
    );
    assert_eq!(get(a, "/api/v1/sessions/999/identification").0, 404);
    let (status, v) = post(a, &trials, &json!({"kind": "identification"}));
    assert_eq!(
        (status, v["kind"].as_str()),
        (202, Some("identification")),
        "{v}"
    );
    let t1 = wait_trial(a, id, 1);
    assert_eq!(
        (
            t1["status"].as_str(),
            t1["kind"].as_str(),
            t1["suggest_accept"].as_bool()
        ),
        (Some("completed"), Some("identification"), Some(false)),
        "{t1}"
    );
    // The reference made the motion along the first normal: a step and a
    // chirp of a few millimetres, within the limits (never a step of more
    // than half the per-tick limit).
    let (_, samples) = get(a, &format!("{trials}/1/samples"));
    let r: Vec<f64> = samples["reference_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let range =
        r.iter().cloned().fold(f64::MIN, f64::max) - r.iter().cloned().fold(f64::MAX, f64::min);
    assert!((0.002..=0.0081).contains(&range), "moved {range} m");
    assert!(
        (r[r.len() - 1] - r[0]).abs() < 1e-9,
        "back at its start: {}",
        r[r.len() - 1]
    );
    let safety = &get(a, &format!("/api/v1/sessions/{id}")).1["safety"];
    let step = safety["reference_step_m"]["value"].as_f64().unwrap();
    assert!(
        r.windows(2)
            .all(|w| (w[1] - w[0]).abs() <= 0.5 * step + 1e-12)
    );
    // Nothing learned from it: no profile.
    assert_eq!(get(a, &format!("/api/v1/sessions/{id}/profiles/1")).0, 404);
    // Tuned from it, applied by the tuner before the first learning trial,
    // judged from that trial's pace on.
    let t = tuned(a, id);
    assert_eq!(
        (
            t["trial"].as_i64(),
            t["status"].as_str(),
            t["applied_by"].as_str()
        ),
        (Some(1), Some("ready"), Some("the tuner")),
        "{t}"
    );
    assert_eq!(t["report"]["judged"]["from_trial"], 1, "{t}");
    let delay = t["report"]["identified"]["response"]["delay_s"]
        .as_f64()
        .unwrap();
    assert!((delay - 0.02).abs() <= 0.005, "{t}");
    assert_eq!(
        json!(learning_rate(a, id)),
        t["report"]["recommended"]["candidate"]["learning_rate_m_n"]
    );
    // The first learning trial runs with the tuned parameters, and learns.
    let (status, v) = post(a, &trials, &json!({}));
    assert_eq!(status, 202, "{v}");
    let t2 = wait_trial(a, id, 2);
    assert_eq!(
        (t2["status"].as_str(), t2["kind"].as_str()),
        (Some("completed"), Some("learning")),
        "{t2}"
    );
    assert_eq!(get(a, &format!("/api/v1/sessions/{id}/profiles/2")).0, 200);
}

#[test]
fn a_demonstration_is_not_tuned_from_the_first_learning_trial_is() {
    let dir = Dir::new("tuning-demonstration");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let id = session(a, None);
    let trials = format!("/api/v1/sessions/{id}/trials");
    let tuning = format!("/api/v1/sessions/{id}/tuning");
    // The person guides the robot: its motion is theirs, not how the robot
    // realises what it is told.
    let (status, v) = post(
        a,
        &trials,
        &json!({"kind": "demonstration", "use_as_initial_path": false}),
    );
    assert_eq!(status, 202, "{v}");
    let t1 = wait_trial(a, id, 1);
    assert_eq!(
        (t1["status"].as_str(), t1["kind"].as_str()),
        (Some("completed"), Some("demonstration")),
        "{t1}"
    );
    std::thread::sleep(Duration::from_millis(300));
    let (status, none) = get(a, &tuning);
    assert_eq!(status, 404, "tuned from a demonstration: {none}");
    // Nor when asked: the latest trial the tuner can tell from is missing.
    let (status, e) = post(a, &tuning, &json!({}));
    assert_eq!(
        (status, e["error"]["code"].as_str()),
        (409, Some("no_trial")),
        "{e}"
    );
    assert!(
        e["error"]["message"]
            .as_str()
            .unwrap()
            .contains("demonstration"),
        "{e}"
    );
    assert_eq!(get(a, &tuning).0, 404, "nothing stored");
    // The first learning trial after it is the one the tuner identifies from.
    let (status, v) = post(a, &trials, &json!({}));
    assert_eq!(status, 202, "{v}");
    assert_eq!(wait_trial(a, id, 2)["status"], "completed");
    let t = tuned(a, id);
    assert_eq!(
        (t["trial"].as_i64(), t["status"].as_str()),
        (Some(2), Some("ready")),
        "{t}"
    );
}

#[test]
fn a_robot_over_the_bridge_is_tuned_once_two_trials_show_its_world() {
    let dir = Dir::new("tuning-bridge");
    let server = serve(&dir.0.join("silc.db"), &["--robot", "bridge:127.0.0.1:0"]);
    let a = server.addr.as_str();
    let bridge = robot_named(a, "bridge-1");
    let listen = bridge["address"].as_str().unwrap().to_owned();
    // The driver simulates the realistic cell (20 ms, an 8 Hz controller);
    // the server knows only what its trials show.
    let mut driver = std::process::Command::new(env!("CARGO_BIN_EXE_silc"))
        .args([
            "robot-sim",
            "--connect",
            &listen,
            "--scenario",
            "teach-realistic",
            "--lockstep",
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let until = Instant::now() + Duration::from_secs(20);
    while robot_named(a, "bridge-1")["connected"] != true {
        assert!(Instant::now() < until, "the driver never connected");
        std::thread::sleep(Duration::from_millis(50));
    }
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "over the bridge", "robot_id": bridge["id"], "preset": "teach-realistic"}),
    );
    assert_eq!(status, 201, "{s}");
    let id = s["id"].as_i64().unwrap();
    assert!(s["world"].is_null(), "a real robot's session has no world");
    for n in 1..=2 {
        let (status, v) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 202, "{v}");
        assert_eq!(wait_trial(a, id, n)["status"], "completed");
        let t = tuned(a, id);
        assert_eq!(t["trial"], n, "{t}");
        if n == 1 {
            assert_eq!(t["status"], "refused", "{t}");
            let why = t["reason"].as_str().unwrap();
            assert!(
                why.contains("1 finished trial(s) with samples, of the two it takes")
                    && why.ends_with("it tries again after the next trial")
                    && !why.contains("configured environment is used"),
                "{t}"
            );
        } else {
            assert_eq!(t["status"], "ready", "{t}");
            let delay = t["report"]["identified"]["response"]["delay_s"]
                .as_f64()
                .unwrap();
            eprintln!("over the bridge: {}", t["report"]["identified"]);
            assert!((delay - 0.02).abs() <= 0.005, "{t}");
        }
    }
    // A session that begins with an identification trial: refused for
    // want of its world, then identified from it once the next trial
    // gives the second trial its environment is modelled from.
    let (status, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "identified first", "robot_id": bridge["id"], "preset": "teach-realistic"}),
    );
    assert_eq!(status, 201, "{s}");
    let id = s["id"].as_i64().unwrap();
    let trials = format!("/api/v1/sessions/{id}/trials");
    let (status, v) = post(a, &trials, &json!({"kind": "identification"}));
    assert_eq!(status, 202, "{v}");
    assert_eq!(wait_trial(a, id, 1)["status"], "completed");
    let t = tuned(a, id);
    assert_eq!(
        (t["trial"].as_i64(), t["status"].as_str()),
        (Some(1), Some("refused")),
        "{t}"
    );
    let (status, v) = post(a, &trials, &json!({}));
    assert_eq!(status, 202, "{v}");
    assert_eq!(wait_trial(a, id, 2)["status"], "completed");
    let t = tuned(a, id);
    assert_eq!(
        (
            t["trial"].as_i64(),
            t["status"].as_str(),
            t["report"]["trial"].as_i64()
        ),
        (Some(1), Some("ready"), Some(1)),
        "identified from the identification trial: {t}"
    );
    let delay = t["report"]["identified"]["response"]["delay_s"]
        .as_f64()
        .unwrap();
    assert!((delay - 0.02).abs() <= 0.005, "{t}");
    driver.kill().unwrap();
    driver.wait().unwrap();
}
