//! Teaching that survives a push: a person's 40 N drag and 1 N tap during
//! `teach-one-obstacle`, scripted, against the robust defaults and against
//! the paper's plain law.

use silc_learner::{Profile, Robustness};
use silc_sim::{
    ArmSpec, Method, RunOptions, RunReport, ScenarioConfig, ScriptedPush, SimRobot, built_in, play,
    run,
};

/// The default accept threshold of a session (N).
const THRESHOLD_N: f64 = 0.05;
/// The trial the person pushes in.
const PUSHED: usize = 3;

fn pushed(push: ScriptedPush, robustness: Robustness) -> ScenarioConfig {
    let mut c = built_in("teach-one-obstacle").unwrap();
    c.iterations = PUSHED + 2;
    c.robustness = robustness;
    c.pushes = vec![push];
    c
}

fn options() -> RunOptions {
    RunOptions {
        record_every: Some(1),
        ..RunOptions::default()
    }
}

fn profile(r: &RunReport, trial: usize) -> &Profile {
    &r.iterations[trial - 1].profile.as_ref().unwrap()[0]
}

/// The steepest slope of what trial `trial` changed in the learned path.
fn change_slope(r: &RunReport, trial: usize) -> (f64, f64) {
    let (after, before) = (profile(r, trial), profile(r, trial - 1));
    let change: Vec<f64> = after
        .values()
        .iter()
        .zip(before.values())
        .map(|(a, b)| a - b)
        .collect();
    let cell = after.grid().cell;
    let slope = change
        .windows(2)
        .map(|w| ((w[1] - w[0]) / cell).abs())
        .fold(0.0, f64::max);
    if std::env::var("SHOW").is_ok() {
        for (i, c) in change.iter().enumerate().step_by(10) {
            println!("{:.3} {c:.4}", i as f64 * cell);
        }
    }
    let largest = change.iter().fold(0.0_f64, |m, c| m.max(c.abs()));
    (slope, largest)
}

fn mean_errors(r: &RunReport) -> Vec<f64> {
    r.iterations
        .iter()
        .map(|i| i.mean_abs_force_error_n)
        .collect()
}

fn pushes() -> [(&'static str, ScriptedPush); 4] {
    [
        (
            "40 N drag for 1.5 s",
            ScriptedPush::drag(PUSHED, 0.1, 1.5, 40.0),
        ),
        (
            "the same drag the other way",
            ScriptedPush::drag(PUSHED, 0.1, 1.5, -40.0),
        ),
        ("1 N tap for 60 ms", ScriptedPush::tap(PUSHED, 0.1, 1.0)),
        (
            "a push the wrong way for 1 s",
            ScriptedPush::wrong_way(PUSHED, 0.12, 1.0, -3.0),
        ),
    ]
}

#[test]
fn with_the_robust_defaults_a_push_leaves_no_spike_and_teaching_recovers() {
    let r = Robustness::RECOMMENDED;
    let bound = r.max_change_per_trial_m.unwrap();
    for (name, push) in pushes() {
        let report = run(&pushed(push, r), Method::Silc, options()).unwrap();
        assert!(
            report.iterations.iter().all(|i| i.status == "completed"),
            "{name}: {:?}",
            report
                .iterations
                .iter()
                .map(|i| &i.abort_reason)
                .collect::<Vec<_>>()
        );
        let (slope, largest) = change_slope(&report, PUSHED);
        assert!(slope <= 1.0, "{name}: the push left a slope of {slope}");
        assert!(
            largest <= bound + 1e-9,
            "{name}: changed {largest} m, bound {bound}"
        );
        let errors = mean_errors(&report);
        assert!(
            errors[PUSHED + 1] < THRESHOLD_N,
            "{name}: two push-free trials later {errors:?}"
        );
    }
}

#[test]
fn with_the_plain_law_the_drag_stays_in_the_learned_path() {
    // The failure the robustness tools exist for, kept visible: the plain
    // law learns the drag as a spike and is still far off two trials on.
    let report = run(
        &pushed(pushes()[0].1, Robustness::PLAIN),
        Method::Silc,
        options(),
    )
    .unwrap();
    let (slope, largest) = change_slope(&report, PUSHED);
    assert!(slope > 100.0, "slope {slope}");
    assert!(largest > 0.5, "changed {largest} m");
    let errors = mean_errors(&report);
    assert!(errors[PUSHED + 1] > 5.0 * THRESHOLD_N, "{errors:?}");
}

#[test]
fn discarding_the_pushed_trial_gives_the_run_that_was_never_pushed() {
    // After a discard the learner is back on the profile of before the
    // pushed trial; teaching on from there is the run that was never
    // pushed, to the last bit (at one pace, so that trial numbers do not
    // change the speed).
    let r = Robustness::RECOMMENDED;
    let at_one_pace = |mut c: ScenarioConfig| {
        c.speed = silc_sim::SpeedProfile::Planned(silc_learner::PlannedSpeed::Constant {
            speed_m_s: 0.1,
        });
        c
    };
    let pushed_run = run(
        &at_one_pace(pushed(pushes()[0].1, r)),
        Method::Silc,
        options(),
    )
    .unwrap();
    let mut never = at_one_pace(built_in("teach-one-obstacle").unwrap());
    never.iterations = PUSHED + 1;
    never.robustness = r;
    let never = run(&never, Method::Silc, options()).unwrap();
    let before_push = profile(&pushed_run, PUSHED - 1);
    assert_eq!(before_push, profile(&never, PUSHED - 1));
    let mut resumed = at_one_pace(built_in("teach-one-obstacle").unwrap());
    resumed.iterations = 2;
    resumed.robustness = r;
    resumed.initial_path_m = Some(vec![before_push.to_function()]);
    let resumed = run(&resumed, Method::Silc, options()).unwrap();
    let d = profile(&resumed, 2).rms_difference(profile(&never, PUSHED + 1));
    assert!(d < 1e-12, "{d}");
}

#[test]
fn on_the_arm_the_drag_trips_a_limit_or_keeps_to_the_speed_limit() {
    // The arm has the collaborative limits (0.5 m/s, 40 N): the drag either
    // ends the trial, which then leaves the profile as it was, or the tool
    // never goes faster than the limit.
    let config = pushed(pushes()[0].1, Robustness::RECOMMENDED);
    let prepared = config.prepare(Method::Silc, options()).unwrap();
    let robot = SimRobot::arm(&prepared, ArmSpec::default(), "arm").unwrap();
    let report = play(prepared, robot, options()).unwrap();
    let trial = &report.iterations[PUSHED - 1];
    if trial.status == "completed" {
        let fastest = trial
            .samples
            .iter()
            .map(|s| s.speed_m_s.hypot(s.velocity_m_s[0]))
            .fold(0.0, f64::max);
        assert!(fastest <= 0.5, "{fastest} m/s");
    } else {
        assert_eq!(trial.status, "aborted");
        assert_eq!(profile(&report, PUSHED), profile(&report, PUSHED - 1));
    }
}

#[test]
fn with_every_tool_off_the_law_is_the_papers() {
    // The plain law through the robust code equals a session that never
    // had the tools: the built-in paper presets are plain already.
    for name in ["surface-fd0", "surface-fd1"] {
        let c = built_in(name).unwrap();
        assert!(c.robustness.is_plain(), "{name}");
    }
}
