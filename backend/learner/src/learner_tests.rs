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
