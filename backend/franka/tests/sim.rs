//! The adapter against a simulated FR3: franka-sim (PyPI, MuJoCo) serving
//! the FCI v10 on loopback, run in-process by drivers/franka/push_server.py,
//! which publishes its scripted pushes — here a simulated person's hand —
//! as the arm's external wrench estimate `O_F_ext_hat_K` (franka-sim has
//! none of its own). `scripts/franka-sim.sh setup` installs it in a venv;
//! where it cannot be installed these tests say so and pass without
//! running.
//!
//! The arm's time runs 1 ms per cycle, slower than the wall clock on a busy
//! machine: everything here is judged in the arm's time.

mod common;

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{Sim, post, sim_lock, teacher_push, wanted_path};
use silc_franka::{FrankaArm, FrankaOptions, Placement};
use silc_robot::{
    AbortReason, Guarded, MemorySink, Pace, Robot, RobotError, Runner, Sink, SinkCounts, Tick,
    TrialPlan, TrialReport, TrialStatus,
};
use silc_sim::{Method, RunOptions, ScenarioConfig};

/// A sink that counts the samples, keeps where the arm went (`s`, offset)
/// when asked to, and does something once, at a sample.
struct Trigger<F: FnMut()> {
    inner: MemorySink,
    at: usize,
    seen: usize,
    action: Option<F>,
    traced: Option<Arc<Mutex<Vec<[f64; 2]>>>>,
}

impl<F: FnMut()> Trigger<F> {
    fn new(at: usize, action: Option<F>) -> Self {
        Self {
            inner: MemorySink::new(None),
            at,
            seen: 0,
            action,
            traced: None,
        }
    }
}

impl<F: FnMut()> Sink for Trigger<F> {
    fn record(&mut self, tick: &Tick<'_>) {
        self.inner.record(tick);
        let state = tick.state;
        self.seen += 1;
        if let Some(t) = &self.traced {
            t.lock().unwrap().push([state.s_m, state.position_m[0]]);
        }
        // SILC_FRANKA_DEBUG=1: every 50th state on stderr, to see a trial.
        if std::env::var_os("SILC_FRANKA_DEBUG").is_some() && self.seen.is_multiple_of(50) {
            eprintln!(
                "t {:.3} s {:.4} v {:.3} x {:.4} xd {:.3} f {:.3} ref {:?}",
                state.t_s,
                state.s_m,
                state.speed_m_s,
                state.position_m[0],
                state.velocity_m_s[0],
                state.force_n[0],
                tick.reference_m
            );
        }
        if self.seen == self.at
            && let Some(mut f) = self.action.take()
        {
            f();
        }
    }
    fn flush(&mut self) -> SinkCounts {
        self.inner.flush()
    }
}

fn teaching() -> ScenarioConfig {
    silc_sim::presets::built_in("teach-one-obstacle").unwrap()
}

/// Plays trials of `config` on the arm at `address` through the runner
/// with the collaborative limits, each to `sink_for(j)`.
fn play(
    address: &str,
    config: &ScenarioConfig,
    trials: usize,
    mut sink_for: impl FnMut(usize) -> Box<dyn Sink>,
) -> Vec<TrialReport> {
    let prepared = config.prepare(Method::Silc, RunOptions::default()).unwrap();
    let arm = FrankaArm::open(address, FrankaOptions::default()).unwrap();
    arm.wait_connected(Duration::from_secs(20)).unwrap();
    let robot = arm.robot("franka", prepared.axes).unwrap();
    let safety = prepared.safety(silc_robot::RobotKind::safety(
        &silc_franka::FrankaKind::default(),
    ));
    let robot = Guarded::new(robot, safety).unwrap();
    let mut runner = Runner::new(robot, prepared.controller.clone(), Pace::AsFastAsPossible);
    let mut reports = Vec::new();
    for j in 1..=trials {
        let start = runner.controller().start_offsets(prepared.axes);
        let spec = prepared.trial_spec(j, &start);
        let mut sink = sink_for(j);
        let report = runner.run_trial(&spec, sink.as_mut());
        eprintln!(
            "trial {j}: {:?}, {} samples, {:.2} s, mean |ef| {:.3} N",
            report.status, report.samples, report.duration_s, report.mean_abs_force_error_n
        );
        reports.push(report);
    }
    reports
}

/// The first trial of a 0.4 m line at 0.1 m/s, on the paper's teaching
/// impedance.
fn line_plan() -> TrialPlan {
    TrialPlan {
        trial: 1,
        path: silc_learner::PathSpec::line(&[0.0, 0.0], &[0.4, 0.0]),
        start_offsets: [0.0; 2],
        speed_m_s: Some(0.1),
        impedance: Some(silc_learner::Impedance::PAPER_TEACHING),
    }
}

/// The simulated arm, driven with `options`, once it answers.
fn connected(sim: &Sim, options: FrankaOptions) -> FrankaArm {
    let arm = FrankaArm::open(&sim.address(), options).unwrap();
    arm.wait_connected(Duration::from_secs(20)).unwrap();
    arm
}

#[test]
fn connects_reads_the_state_and_refuses_a_path_out_of_reach() {
    let Some(_sim) = sim_lock() else {
        return;
    };
    let sim = Sim::start(&[]);
    let arm = connected(&sim, FrankaOptions::default());
    let q = arm.joints().expect("the joints are read");
    assert!(q.iter().all(|v| v.is_finite()));
    assert_eq!(arm.mode().as_deref(), Some("Idle"));
    drop(arm);

    // A path placed out of the arm's reach is refused before anything moves.
    let far = connected(
        &sim,
        FrankaOptions {
            placement: Some(Placement {
                translation_m: [1.2, 0.0, 0.3],
                rotation_rpy_rad: [0.0; 3],
            }),
            ..FrankaOptions::default()
        },
    );
    let mut robot = far.robot("franka", 1).unwrap();
    let plan = line_plan();
    match robot.start_trial(&plan) {
        Err(RobotError::Invalid { field, message }) => {
            assert_eq!(field, "path");
            assert!(
                message.contains("cannot reach the path at s = 0.000 m"),
                "{message}"
            );
        }
        other => panic!("a path out of reach: {other:?}"),
    }
    assert_eq!(far.mode().as_deref(), Some("Idle"), "nothing moved");
}

#[test]
fn a_stop_on_the_way_to_the_start_holds_the_arm_where_it_is() {
    let Some(_sim) = sim_lock() else {
        return;
    };
    let sim = Sim::start(&[]);
    let arm = connected(&sim, FrankaOptions::default());
    let before = arm.joints().unwrap();
    let plan = line_plan();
    let distance = |a: &[f64; 7], b: &[f64; 7]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    // Where the start pose is: reached once, undisturbed.
    let mut robot = arm.robot("franka", 1).unwrap();
    robot.start_trial(&plan).unwrap();
    robot.end_trial(false).unwrap();
    drop(robot);
    std::thread::sleep(Duration::from_millis(300));
    let start = arm.joints().unwrap();
    // To the line's other end (the start of the line drawn the other way).
    let far_end = TrialPlan {
        path: silc_learner::PathSpec::line(&[0.4, 0.0], &[0.0, 0.0]),
        ..plan.clone()
    };
    let mut robot = arm.robot("franka", 1).unwrap();
    robot.start_trial(&far_end).unwrap();
    robot.end_trial(false).unwrap();
    drop(robot);
    std::thread::sleep(Duration::from_millis(300));
    let away = arm.joints().unwrap();
    let span = distance(&away, &start);
    eprintln!(
        "from the far end to the start: {span:.3} rad (first pose {:.3} rad off)",
        distance(&before, &start)
    );
    assert!(span > 0.2, "{span}");

    // The operator stops the trial 0.2 s into the arm's way back.
    let mut robot = arm.robot("franka", 1).unwrap();
    let stopper = {
        let arm = arm.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(200));
            arm.request_stop();
        })
    };
    match robot.start_trial(&plan) {
        Err(e) => assert!(
            e.to_string().contains("stopped before the start pose"),
            "{e}"
        ),
        Ok(()) => panic!("the arm went on to its start pose"),
    }
    stopper.join().unwrap();
    robot.end_trial(false).unwrap();
    drop(robot);
    std::thread::sleep(Duration::from_millis(300));
    let held = arm.joints().unwrap();
    // It held on the way: short of the start pose.
    let short = distance(&held, &start);
    eprintln!("held {short:.3} rad short of the start pose");
    assert!(
        short > 0.25 * span,
        "held {short} rad short of a {span} rad way"
    );
}

#[test]
fn a_teaching_preset_learns_the_persons_path_over_five_trials() {
    let Some(_sim) = sim_lock() else {
        return;
    };
    let config = teaching();
    let sim = Sim::start(&[teacher_push(&config)]);
    let traces: Vec<Arc<Mutex<Vec<[f64; 2]>>>> = (0..5).map(|_| Arc::default()).collect();
    let reports = play(&sim.address(), &config, 5, |j| {
        let mut sink = Trigger::new(0, None::<fn()>);
        sink.traced = Some(Arc::clone(&traces[j - 1]));
        Box::new(sink)
    });
    for r in &reports {
        assert_eq!(r.status, TrialStatus::Completed, "trial {}", r.trial);
        // A sample every millisecond of the arm's time over the path.
        assert!(r.samples as f64 > 0.9 * r.duration_s * 1000.0, "{r:?}");
    }
    let first = reports[0].mean_abs_force_error_n;
    let last = reports[4].mean_abs_force_error_n;
    assert!(
        first > 0.3,
        "the person pushes in the first trial: {first} N"
    );
    assert!(
        last <= 0.2 * first,
        "mean |force error| {first:.3} N -> {last:.3} N: less than 80 % learned"
    );
    // And the arm goes where the person wants it: the rms distance of its
    // path from theirs (the force estimate's dead band hides nothing here).
    let wanted = wanted_path(&config);
    let off = |t: &Arc<Mutex<Vec<[f64; 2]>>>| {
        let t = t.lock().unwrap();
        (t.iter()
            .map(|[s, x]| (x - wanted.at(*s)).powi(2))
            .sum::<f64>()
            / t.len() as f64)
            .sqrt()
    };
    let (before, after) = (off(&traces[0]), off(&traces[4]));
    eprintln!("rms distance from the wanted path: {before:.4} m -> {after:.4} m");
    assert!(before > 0.01, "{before}");
    assert!(
        after <= 0.5 * before,
        "the arm's path {before:.4} m -> {after:.4} m from the person's"
    );
}

/// Plays two trials of the teaching preset, `push` (a `/push` body of the
/// sim's control port) applied 0.5 s into the first: how the first ended,
/// once the second has run to its end (the arm held, and recovers at the
/// next trial's start) and the first kept its samples.
fn two_trials_pushed_in_the_first(push: serde_json::Value) -> TrialStatus {
    let config = teaching();
    let sim = Sim::start(&[]);
    let control = sim.control;
    let mut reports = play(&sim.address(), &config, 2, |j| {
        let push = push.clone();
        let action = move || {
            if j == 1 {
                assert_eq!(post(control, "/push", &push), 200);
            }
        };
        Box::new(Trigger::new(500, Some(action)))
    });
    assert!(reports[0].samples >= 500, "{reports:?}");
    assert_eq!(reports[1].status, TrialStatus::Completed, "{reports:?}");
    reports.swap_remove(0).status
}

#[test]
fn a_reflex_ends_the_trial_with_the_arms_reason_and_the_next_trial_runs() {
    let Some(_sim) = sim_lock() else {
        return;
    };
    // 70 N along the path (which silc's limit along the normal does not
    // see), above the 50 N reflex the adapter sets.
    let first = two_trials_pushed_in_the_first(
        serde_json::json!({"force_n": [0.0, 70.0, 0.0], "duration_s": 0.3}),
    );
    match first {
        TrialStatus::Aborted {
            reason: AbortReason::Fault { message },
        } => assert!(message.contains("cartesian_reflex"), "{message}"),
        other => panic!("the reflex ended trial 1 as {other:?}"),
    }
}

#[test]
fn a_hard_push_is_stopped_by_silcs_own_limits_before_the_arms_reflex() {
    let Some(_sim) = sim_lock() else {
        return;
    };
    // A person pressing the tool down, harder and harder to 45 N over
    // 0.25 s, then letting go: the paper's soft teaching impedance yields,
    // and silc's limits (0.5 m/s, 40 N along the normal) stop the trial
    // before the arm's 50 N reflex.
    let first = two_trials_pushed_in_the_first(
        serde_json::json!({"force_n": [0.0, 0.0, -45.0], "duration_s": 0.5, "ramp_s": 0.25}),
    );
    match first {
        TrialStatus::Aborted {
            reason: AbortReason::Limit(v),
        } => eprintln!("silc stopped trial 1: {v}"),
        other => panic!("the push ended trial 1 as {other:?}"),
    }
}

#[test]
fn a_simulator_killed_mid_trial_is_a_lost_link_with_the_samples_kept() {
    let Some(_sim) = sim_lock() else {
        return;
    };
    let config = teaching();
    let sim = Arc::new(Mutex::new(Sim::start(&[])));
    let address = sim.lock().unwrap().address();
    let killer = Arc::clone(&sim);
    let started = Instant::now();
    let reports = play(&address, &config, 1, |_| {
        let killer = Arc::clone(&killer);
        Box::new(Trigger::new(
            800,
            Some(move || killer.lock().unwrap().kill()),
        ))
    });
    let report = &reports[0];
    match &report.status {
        TrialStatus::Aborted {
            reason: AbortReason::LinkLost { message },
        } => assert!(message.contains("no state from the arm"), "{message}"),
        other => panic!("killing the simulator ended the trial as {other:?}"),
    }
    assert!(report.samples >= 800, "{} samples kept", report.samples);
    assert!(started.elapsed() < Duration::from_secs(120));
}

#[test]
fn a_hand_on_the_arm_at_the_start_keeps_the_trial_from_starting() {
    let Some(_sim) = sim_lock() else {
        return;
    };
    // 5 N down on the flange all along: read as the force estimate's bias,
    // it would become a phantom 5 N the other way when the hand lets go.
    // 20 N holds the arm off its start pose, still: said as such.
    for (force_n, said) in [
        (5.0, "is someone touching the arm"),
        (20.0, "is something or someone holding it?"),
    ] {
        let hand = serde_json::json!({"force_n": [0.0, 0.0, -force_n], "duration_s": 1e6, "clock": "connection", "t_s": 0.0});
        let sim = Sim::start(&[hand]);
        let reports = play(&sim.address(), &teaching(), 1, |_| {
            Box::new(MemorySink::new(None))
        });
        match &reports[0].status {
            TrialStatus::Aborted {
                reason: AbortReason::Fault { message },
            } => assert!(message.contains(said), "{force_n} N: {message}"),
            other => panic!("a hand on the arm at the start: {other:?}"),
        }
        assert_eq!(reports[0].samples, 0);
    }
}
