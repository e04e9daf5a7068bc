//! Laws of the learner that hold for all inputs.

use proptest::prelude::*;
use silc_learner::{Grid, Impedance, Learner, LearnerConfig, Sample, SpatialFunction};

fn learner() -> Learner {
    let grid = Grid::new(1.0, 0.005).unwrap();
    Learner::new(LearnerConfig::single_axis(
        Impedance::PAPER_TEACHING,
        0.08,
        grid,
        1e-3,
        SpatialFunction::constant(0.0),
    ))
    .unwrap()
}

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -10.0..10.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
    ]
}

proptest! {
    #[test]
    fn a_trial_at_zero_speed_changes_nothing(forces in prop::collection::vec(-50.0..50.0f64, 1..400), s in 0.0..1.0f64) {
        let mut l = learner();
        let before = l.profile(0).clone();
        l.begin_trial(0.0);
        for (n, f) in forces.iter().enumerate() {
            let out = l.tick(&Sample { t_s: n as f64 * 1e-3, s_m: s, speed_m_s: 0.0, position_m: &[0.0], velocity_m_s: &[0.0], force_n: &[*f] }).unwrap();
            prop_assert!(out[0].is_finite());
        }
        l.end_trial();
        prop_assert_eq!(l.profile(0), &before);
    }

    #[test]
    fn non_finite_samples_never_reach_the_profile(
        ticks in prop::collection::vec((value(), value(), value(), value()), 1..300)
    ) {
        let mut l = learner();
        l.begin_trial(0.0);
        let mut s = 0.0;
        for (n, (ds, v, x, f)) in ticks.iter().enumerate() {
            s += ds.abs() * 1e-3;
            let sample = Sample { t_s: n as f64 * 1e-3, s_m: s, speed_m_s: *v, position_m: &[*x], velocity_m_s: &[0.0], force_n: &[*f] };
            let before = l.profile(0).clone();
            match l.tick(&sample) {
                Ok(out) => prop_assert!(out[0].is_finite()),
                Err(_) => prop_assert_eq!(l.profile(0), &before),
            }
            prop_assert!(l.profile(0).values().iter().all(|v| v.is_finite()));
        }
    }
}
