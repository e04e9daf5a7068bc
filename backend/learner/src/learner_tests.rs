//! The learner's unit tests.
use super::*;
use crate::{Grid, Impedance, SpatialFunction};

fn learner() -> Learner {
    let grid = Grid::new(1.0, 0.01).unwrap();
    let cfg = LearnerConfig::single_axis(
        Impedance::PAPER_SURFACE,
        0.35,
        grid,
        1e-3,
        SpatialFunction::constant(0.0),
    );
    Learner::new(cfg).unwrap()
}

fn sample<'a>(t: f64, s: f64, v: f64, x: &'a [f64], f: &'a [f64]) -> Sample<'a> {
    Sample {
        t_s: t,
        s_m: s,
        speed_m_s: v,
        position_m: x,
        velocity_m_s: &[0.0],
        force_n: f,
    }
}

#[test]
fn a_trial_at_zero_speed_changes_nothing() {
    let mut l = learner();
    let before = l.profile(0).clone();
    l.begin_trial(0.0);
    for n in 0..2000 {
        l.tick(&sample(n as f64 * 1e-3, 0.3, 0.0, &[0.0], &[5.0]))
            .unwrap();
    }
    let m = l.end_trial();
    assert_eq!(*l.profile(0), before);
    assert_eq!(m.coverage, 0.0);
    assert_eq!(m.profile_change_rms_m, 0.0);
}

#[test]
fn stopping_holds_the_previous_value() {
    let mut l = learner();
    l.begin_trial(0.0);
    let mut t = 0.0;
    let mut s = 0.0;
    let mut last = 0.0;
    for _ in 0..200 {
        last = l.tick(&sample(t, s, 0.1, &[0.0], &[1.0])).unwrap()[0];
        s += 0.1e-3;
        t += 1e-3;
    }
    let written = l.profile(0).values().to_vec();
    // Stopped with a large push: the profile is untouched and the learned
    // part of the reference is held (only the filter term moves).
    let held = l.axes[0].held.unwrap();
    for _ in 0..500 {
        l.tick(&sample(t, s, 0.0, &[0.0], &[50.0])).unwrap();
        t += 1e-3;
    }
    assert_eq!(l.profile(0).values(), &written[..]);
    assert_eq!(l.axes[0].held, Some(held));
    assert!(last.is_finite());
}

#[test]
fn one_over_v_is_clamped_at_min_speed() {
    // At a crawl (above the stop threshold, below v_min) the update uses
    // v_min: ev/v with ev = −ė0f is the same at 2 mm/s as at v_min.
    let run = |speed: f64| {
        let mut l = learner();
        l.begin_trial(0.0);
        l.tick(&sample(0.0, 0.0, 0.1, &[0.0], &[1.0])).unwrap();
        l.tick(&sample(1e-3, 0.0, speed, &[0.0], &[1.0])).unwrap();
        l.axes[0].held.unwrap()
    };
    assert_eq!(run(0.002), run(0.05));
    assert_ne!(run(0.05), run(0.1));
}

#[test]
fn non_finite_samples_are_refused_and_change_nothing() {
    let mut l = learner();
    l.begin_trial(0.0);
    l.tick(&sample(0.0, 0.0, 0.1, &[0.0], &[1.0])).unwrap();
    let snapshot = l.clone();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let err = l
            .tick(&sample(1e-3, 0.01, 0.1, &[0.0], &[bad]))
            .unwrap_err();
        assert_eq!(err.field(), "force_n[0]");
        let err = l.tick(&sample(1e-3, bad, 0.1, &[0.0], &[0.0])).unwrap_err();
        assert_eq!(err.field(), "s_m");
        let err = l
            .tick(&sample(1e-3, 0.01, bad, &[0.0], &[0.0]))
            .unwrap_err();
        assert_eq!(err.field(), "speed_m_s");
        let err = l
            .tick(&sample(1e-3, 0.01, 0.1, &[bad], &[0.0]))
            .unwrap_err();
        assert_eq!(err.field(), "position_m[0]");
    }
    assert_eq!(l.profile(0), snapshot.profile(0));
    assert_eq!(l.metrics(), snapshot.metrics());
    assert!(l.tick(&sample(-1.0, 0.0, 0.1, &[0.0], &[0.0])).is_err());
    assert_eq!(
        l.tick(&sample(0.0, 0.0, 0.1, &[0.0, 1.0], &[0.0]))
            .unwrap_err()
            .field(),
        "position_m"
    );
}

#[test]
fn finite_values_whose_sum_overflows_are_taken() {
    // The learner tests a sample's values by their sum first: finite ones
    // that overflow it (to an infinity, or to NaN as +inf − inf) are looked
    // at one by one, and taken.
    let mut l = learner();
    l.begin_trial(0.0);
    assert!(
        l.tick(&sample(0.0, 0.0, 0.1, &[f64::MAX], &[f64::MAX]))
            .is_ok()
    );
    assert!(
        l.tick(&sample(1e-3, 0.01, 0.1, &[f64::MAX], &[-f64::MAX]))
            .is_ok()
    );
    assert_eq!(
        l.tick(&sample(2e-3, 0.02, 0.1, &[f64::MAX], &[f64::INFINITY]))
            .unwrap_err()
            .field(),
        "force_n[0]"
    );
    // A force error handed in is tested with the sample, and named first.
    let ok = sample(3e-3, 0.03, 0.1, &[0.0], &[0.0]);
    assert_eq!(
        l.tick_with_force_error(&ok, &[f64::NAN])
            .unwrap_err()
            .field(),
        "force_n[0]"
    );
    assert!(l.tick_with_force_error(&ok, &[f64::MAX]).is_ok());
    assert_eq!(
        l.tick_with_force_error(&ok, &[0.0, 0.0])
            .unwrap_err()
            .field(),
        "force_error"
    );
}

#[test]
fn a_return_pass_learns_from_the_forward_pass() {
    let mut l = learner();
    l.begin_trial(0.0);
    let (mut t, mut s) = (0.0, 0.0);
    // Forward to 0.5 m with a constant push of 1 N, then back to 0.
    while s < 0.5 {
        l.tick(&sample(t, s, 0.1, &[0.0], &[1.0])).unwrap();
        s += 1e-4;
        t += 1e-3;
    }
    let after_forward = l.profile(0).at(0.25);
    while s > 0.0 {
        l.tick(&sample(t, s, -0.1, &[0.0], &[1.0])).unwrap();
        s -= 1e-4;
        t += 1e-3;
    }
    let m = l.end_trial();
    let after_return = l.profile(0).at(0.25);
    assert!(after_forward < -0.1, "forward pass learned {after_forward}");
    // The return pass reads what the forward pass wrote and adds its own
    // correction against the same push.
    assert!(
        after_return < after_forward - 0.02,
        "{after_return} vs {after_forward}"
    );
    assert!((m.coverage - 0.51).abs() < 0.011, "coverage {}", m.coverage);
}

#[test]
fn discarding_a_trial_restores_the_profile() {
    let mut l = learner();
    let before = l.profile(0).clone();
    l.begin_trial(0.0);
    for n in 0..100 {
        l.tick(&sample(
            n as f64 * 1e-3,
            n as f64 * 1e-3,
            1.0,
            &[0.0],
            &[2.0],
        ))
        .unwrap();
    }
    assert_ne!(*l.profile(0), before);
    l.discard_trial();
    assert_eq!(*l.profile(0), before);
}

#[test]
fn config_refuses_a_negative_learning_rate() {
    let grid = Grid::new(1.0, 0.01).unwrap();
    let cfg = LearnerConfig::single_axis(
        Impedance::PAPER_SURFACE,
        -0.1,
        grid,
        1e-3,
        SpatialFunction::constant(0.0),
    );
    assert_eq!(Learner::new(cfg).unwrap_err().field(), "learning_rate_m_n");
}

/// One trial along the unit path at 0.1 m/s with the force `f(s)`; returns
/// the references commanded.
fn run_trial(l: &mut Learner, f: impl Fn(f64) -> f64) -> Vec<f64> {
    l.begin_trial(0.0);
    let mut refs = Vec::new();
    for n in 0..=10_000 {
        let s = (n as f64 * 1e-4).min(1.0);
        let x = refs.last().copied().unwrap_or(0.0);
        refs.push(
            l.tick(&sample(n as f64 * 1e-3, s, 0.1, &[x], &[f(s)]))
                .unwrap()[0],
        );
    }
    l.end_trial();
    refs
}

fn with_robustness(r: crate::Robustness) -> Learner {
    let mut l = learner();
    l.config.robustness = r;
    Learner::new(l.config).unwrap()
}

#[test]
fn a_full_in_trial_feedback_share_is_the_papers_law_to_the_bit() {
    let force = |s: f64| 0.3 * (7.0 * s).sin() + 0.1;
    let mut plain = with_robustness(crate::Robustness::PLAIN);
    let mut full = with_robustness(crate::Robustness {
        in_trial_feedback: Some(1.0),
        ..crate::Robustness::PLAIN
    });
    for _ in 0..3 {
        assert_eq!(run_trial(&mut plain, force), run_trial(&mut full, force));
        assert_eq!(plain.profile(0), full.profile(0));
    }
}

#[test]
fn without_in_trial_feedback_the_reference_is_the_learned_path() {
    // Share 0: no e0f in the reference, no ev/v in the update: the first
    // trial commands the initial path (zero), and learns −λ·ef.
    let mut l = with_robustness(crate::Robustness {
        in_trial_feedback: Some(0.0),
        learning_lead_s: Some(0.05),
        ..crate::Robustness::PLAIN
    });
    let refs = run_trial(&mut l, |_| 1.0);
    assert!(refs.iter().all(|r| *r == 0.0), "{:?}", &refs[..5]);
    for v in l.profile(0).values() {
        assert!((v + 0.35).abs() < 1e-12, "{v}");
    }
    // The next trial commands what was learned (smoothed from the start).
    let refs = run_trial(&mut l, |_| 0.0);
    assert!((refs[5000] + 0.35).abs() < 1e-9, "{}", refs[5000]);
    let bad = crate::Robustness {
        in_trial_feedback: Some(1.5),
        ..crate::Robustness::PLAIN
    };
    assert_eq!(
        bad.validate("robustness").unwrap_err().field(),
        "robustness.in_trial_feedback"
    );
}

#[test]
fn the_phase_lead_writes_each_error_where_the_robot_was_a_lead_before() {
    // A force error that starts at s = 0.5 (at 0.1 m/s): with a 0.1 s lead
    // the update starts 1 cm earlier, at s = 0.49, and the path's end takes
    // the last error.
    let step = |s: f64| if s >= 0.5 { 1.0 } else { 0.0 };
    let lead = |l: Option<f64>| {
        let mut learner = with_robustness(crate::Robustness {
            in_trial_feedback: Some(0.0),
            learning_lead_s: l,
            ..crate::Robustness::PLAIN
        });
        run_trial(&mut learner, step);
        learner.profile(0).clone()
    };
    let (none, led) = (lead(None), lead(Some(0.1)));
    let first_change = |p: &Profile| {
        p.grid()
            .node_positions()
            .zip(p.values())
            .find(|(_, v)| **v != 0.0)
            .map(|(s, _)| s)
            .unwrap()
    };
    assert!(
        (first_change(&none) - 0.5).abs() < 0.011,
        "{}",
        first_change(&none)
    );
    assert!(
        (first_change(&led) - 0.49).abs() < 0.011,
        "{}",
        first_change(&led)
    );
    assert!((led.at(1.0) + 0.35).abs() < 1e-12 && (led.at(0.7) + 0.35).abs() < 1e-12);
}

/// The control loop's one call a tick says the `ef` the tick learned from
/// as `learned_force_error` says it after the tick: while taring (0), at
/// the tare's end (the bias taken off), within the dead band.
#[test]
fn a_tick_says_the_error_it_learned_from() {
    let mut l = learner();
    l.config.robustness.force_tare_s = Some(0.01);
    l.config.robustness.force_deadband_n = Some(0.05);
    l.begin_trial(0.0);
    for k in 0..40 {
        let t = k as f64 * 1e-3;
        let measured = [0.3 + 0.02 * (k as f64).sin()];
        let (mut said, mut after) = ([f64::NAN], [f64::NAN]);
        let s = sample(t, 0.01 * t, 0.1, &[0.0], &[0.0]);
        let r = l
            .tick_learning_from(&s, &measured, &mut said)
            .unwrap()
            .to_vec();
        l.learned_force_error(&measured, &mut after);
        assert_eq!(said[0].to_bits(), after[0].to_bits(), "tick {k}");
        assert_eq!(r.len(), 1);
        if t < 0.01 {
            assert_eq!(said[0], 0.0, "taring at tick {k}");
        }
    }
}
