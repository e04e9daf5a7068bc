//! Laws that must hold for every speed profile a person might walk at.

use proptest::prelude::*;
use silc_sim::{HumanPace, Method, RunOptions, SpeedProfile, built_in, run};

/// Trials for the invariance test: enough that the first trial's error has
/// shrunk to a millimetre (0.74^24 of it) whatever the speeds were.
const TRIALS: usize = 24;
/// How far two learned paths may differ after [`TRIALS`] trials (m), over
/// the grid: the surface spans ±1.8 m and the first trial's error is about
/// 0.6 m RMS. What remains is each trial's own disturbance where the pace
/// changes (the start and stop of a pause), which does not decay.
const INVARIANCE_RMS_TOLERANCE_M: f64 = 0.005;
const INVARIANCE_MAX_TOLERANCE_M: f64 = 0.03;

fn human_like(seed: u64) -> SpeedProfile {
    SpeedProfile::HumanLike(HumanPace {
        nominal_m_s: 0.3,
        variation: 0.5,
        pause_probability: 0.2,
        seed,
    })
}

fn learned_after(speed: SpeedProfile, trials: usize) -> (Vec<f64>, Vec<f64>) {
    let mut scenario = built_in("surface-fd0").unwrap();
    scenario.speed = speed;
    let r = run(
        &scenario,
        Method::Silc,
        RunOptions {
            iterations: Some(trials),
            rate_hz: Some(250.0),
            ..Default::default()
        },
    )
    .unwrap();
    let forces = r
        .iterations
        .iter()
        .map(|i| i.mean_abs_force_error_n)
        .collect();
    let profile = r.iterations.last().unwrap().profile.as_ref().unwrap()[0]
        .values()
        .to_vec();
    (forces, profile)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    #[test]
    fn silc_converges_for_any_human_like_pace(seed in any::<u64>()) {
        let (forces, _) = learned_after(human_like(seed), 8);
        prop_assert!(forces[7] < 0.2 * forces[0], "{forces:?}");
        // The mean is over time, so a long pause where the force is still
        // high weighs on it: allow a small rise from one trial to the next.
        for w in forces.windows(2) {
            prop_assert!(w[1] < w[0] * 1.15, "force rose: {forces:?}");
        }
    }

    #[test]
    fn the_learned_path_does_not_depend_on_the_pace(a in any::<u64>(), b in any::<u64>()) {
        let (_, pa) = learned_after(human_like(a), TRIALS);
        let (_, pb) = learned_after(human_like(b), TRIALS);
        let worst = pa.iter().zip(&pb).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let rms = (pa.iter().zip(&pb).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / pa.len() as f64).sqrt();
        prop_assert!(rms < INVARIANCE_RMS_TOLERANCE_M, "paths differ by {rms} m RMS");
        prop_assert!(worst < INVARIANCE_MAX_TOLERANCE_M, "paths differ by up to {worst} m");
    }
}
