//! The paper's claims, checked on the built-in scenarios.

use silc_sim::{Method, RunOptions, RunReport, built_in, paper, run};

fn play(name: &str, method: Method) -> RunReport {
    run(&paper(name).unwrap(), method, RunOptions::default()).unwrap()
}

fn mean_force(r: &RunReport) -> Vec<f64> {
    r.iterations
        .iter()
        .map(|i| i.mean_abs_force_error_n)
        .collect()
}

#[test]
fn silc_converges_on_the_surface_by_about_one_over_one_plus_lambda_ke() {
    let r = play("surface-fd0", Method::Silc);
    let f = mean_force(&r);
    assert_eq!(f.len(), 10);
    for w in f.windows(2) {
        let ratio = w[1] / w[0];
        // 1/(1 + λ·ke) = 1/1.35 = 0.74
        assert!((ratio - 1.0 / 1.35).abs() < 0.03, "ratio {ratio} in {f:?}");
    }
    assert!(f[9] < 0.08 * f[0], "{f:?}");
}

#[test]
fn with_fd_one_the_learned_path_ends_parallel_to_the_surface() {
    let scenario = paper("surface-fd1").unwrap();
    let r = run(
        &scenario,
        Method::Silc,
        RunOptions {
            iterations: Some(20),
            ..Default::default()
        },
    )
    .unwrap();
    let profile = &r.iterations.last().unwrap().profile.as_ref().unwrap()[0];
    let surface = silc_sim::presets::paper_surface();
    // The gap to the surface's rest position is fd/ke = 1 m everywhere past
    // the start (where the first trial's jump is smoothed).
    let gaps: Vec<f64> = profile
        .grid()
        .node_positions()
        .zip(profile.values())
        .filter(|(s, _)| *s > 0.5)
        .map(|(s, x)| x - surface.eval(s))
        .collect();
    let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
    let spread = gaps.iter().map(|g| (g - mean).abs()).fold(0.0, f64::max);
    assert!((mean - 1.0).abs() < 0.02, "mean gap {mean}");
    assert!(spread < 0.05, "gap varies by {spread}");
}

#[test]
fn ramped_desired_force_is_reached() {
    let r = play("surface-fd-ramp", Method::Silc);
    let f = mean_force(&r);
    assert!(f[9] < 0.1 * f[0], "{f:?}");
}

#[test]
fn time_indexed_ilc_does_worse_than_silc_when_the_speed_changes() {
    for name in ["speed-up", "speed-down"] {
        let silc = mean_force(&play(name, Method::Silc));
        let time = mean_force(&play(name, Method::TimeIlc));
        assert!(
            time[9] > 1.8 * silc[9],
            "{name}: time-ILC {time:?} vs sILC {silc:?}"
        );
        // sILC keeps converging; time-ILC stalls.
        assert!(silc[9] < 0.1 * silc[0]);
        assert!(time[9] / time[8] > silc[9] / silc[8]);
    }
}

#[test]
fn impedance_control_leaves_a_large_force_and_silc_does_not() {
    let silc = play("impedance-ke5", Method::Silc);
    let imp = play("impedance-ke5", Method::Impedance);
    let s = silc.iterations.last().unwrap();
    let i = imp.iterations.last().unwrap();
    assert!(
        i.mean_abs_force_error_n > 1.0,
        "impedance {}",
        i.mean_abs_force_error_n
    );
    assert!(
        s.mean_abs_force_error_n < 0.01,
        "sILC {}",
        s.mean_abs_force_error_n
    );
    assert!(i.rms_path_error_m > 50.0 * s.rms_path_error_m);
}

#[test]
fn teaching_converges_and_the_rbf_network_does_not() {
    for name in ["teach-one-obstacle", "teach-two-obstacles"] {
        let silc = mean_force(&play(name, Method::Silc));
        let rbf = mean_force(&play(name, Method::Rbfnn));
        assert_eq!(silc.len(), 5);
        assert!(silc[4] < 0.1 * silc[0], "{name}: {silc:?}");
        assert!(
            rbf[4] > 10.0 * silc[4],
            "{name}: rbfnn {rbf:?} vs sILC {silc:?}"
        );
        let path = play(name, Method::Silc).iterations[4].rms_path_error_m;
        assert!(path < 0.005, "{name}: path error {path}");
    }
}

#[test]
fn every_built_in_scenario_runs_with_every_method() {
    for name in silc_sim::BUILT_IN {
        for method in Method::ALL {
            let r = run(
                &built_in(name).unwrap(),
                method,
                RunOptions {
                    iterations: Some(1),
                    rate_hz: Some(100.0),
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(r.iterations.len(), 1);
            assert!(
                r.iterations[0].mean_abs_force_error_n.is_finite(),
                "{name} {method}"
            );
        }
    }
}
