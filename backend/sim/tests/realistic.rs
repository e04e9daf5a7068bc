//! Learning on a real cell: the `surface-realistic` and `teach-realistic`
//! presets (latency, a slow position controller, a noisy biased sensor),
//! judged by the true force error the simulator reports beside the
//! measured one.

use silc_learner::Robustness;
use silc_sim::{Method, RunOptions, built_in, run};

fn true_errors(name: &str, robustness: Option<Robustness>) -> (Vec<f64>, Vec<&'static str>) {
    let mut c = built_in(name).unwrap();
    if let Some(r) = robustness {
        c.robustness = r;
    }
    let r = run(&c, Method::Silc, RunOptions::default()).unwrap();
    (
        r.iterations
            .iter()
            .map(|i| i.true_mean_abs_force_error_n)
            .collect(),
        r.iterations.iter().map(|i| i.status).collect(),
    )
}

/// Trial `t` (from 6 on) against the best trial before it.
fn worst_rise(errors: &[f64]) -> f64 {
    (5..errors.len())
        .map(|i| errors[i] / errors[..i].iter().copied().fold(f64::INFINITY, f64::min))
        .fold(0.0, f64::max)
}

#[test]
fn surface_realistic_learns_within_five_trials_and_stays_there() {
    let (e, status) = true_errors("surface-realistic", None);
    assert_eq!(e.len(), 20);
    assert!(status.iter().all(|s| *s == "completed"), "{status:?}");
    assert!(e[4] <= 0.2 * e[0], "not 80 % less by trial 5: {e:?}");
    let rise = worst_rise(&e);
    assert!(rise <= 1.1, "rose {rise}× above its best: {e:?}");
}

#[test]
fn with_in_trial_feedback_the_stiff_damped_surface_does_not_learn() {
    // The same session with eq. (18)'s e0f in the reference: the loop
    // through the latency and the 8 Hz controller rings against the
    // 2 kN/m surface (held only by the reference's rate limit), and
    // nothing is learned.
    let preset = built_in("surface-realistic").unwrap();
    let (e, _) = true_errors(
        "surface-realistic",
        Some(Robustness {
            in_trial_feedback: None,
            learning_lead_s: None,
            ..preset.robustness
        }),
    );
    assert!(e[4] > 0.5 * e[0] || e[4] > 5.0, "{e:?}");
}

#[test]
fn teach_realistic_learns_within_five_trials_and_stays_there() {
    let (e, status) = true_errors("teach-realistic", None);
    assert!(status.iter().all(|s| *s == "completed"), "{status:?}");
    assert!(e[0] > 0.5 && e[0] < 5.0, "a person's push: {}", e[0]);
    assert!(e[4] <= 0.2 * e[0], "{e:?}");
    let rise = worst_rise(&e);
    assert!(rise <= 1.1, "rose {rise}× above its best: {e:?}");
}
