//! The tuning lab against the simulator, the GPU path against the CPU path,
//! the environment estimate against the surface it estimates.

use silc_lab::estimate::{TrialColumns, TrialSamples};
use silc_lab::{Backend, Estimate, SessionModel, Sweep, SweepSpec, cpu, gpu};
use silc_learner::{Grid, SpatialFunction};
use silc_sim::{EnvironmentSpec, Method, RunOptions, ScenarioConfig};

/// The paper's surface on a shorter path, its rest position tabulated on
/// the learner's grid (so the lab's tables are the simulator's functions).
fn short_surface(length: f64) -> ScenarioConfig {
    let mut c = silc_sim::built_in("surface-fd0").unwrap();
    c.path = silc_learner::PathSpec::line(&[0.0, 0.0], &[length, 0.0]);
    let grid = Grid::new(length, c.grid_cell_m).unwrap();
    c.environment = EnvironmentSpec::Surface {
        stiffness_n_m: SpatialFunction::constant(1.0),
        rest_position_m: vec![SpatialFunction::Table {
            points: grid
                .node_positions()
                .map(|s| (s, s.sin() + (s / 2.0).sin() + 0.2))
                .collect(),
        }],
        damping_n_s_m: 0.0,
    };
    c.iterations = 4;
    c
}

#[test]
fn the_cpu_path_is_the_simulator_tick_for_tick() {
    let config = short_surface(1.0);
    let report = silc_sim::run(&config, Method::Silc, RunOptions::default()).unwrap();
    let model = SessionModel::from_scenario(&config, 4, 0.05, None).unwrap();
    let traces = cpu::run(&model, &[model.nominal], &silc_lab::Progress::default());
    assert_eq!(traces[0].mean_force_n.len(), 4);
    for (it, lab) in report.iterations.iter().zip(&traces[0].mean_force_n) {
        let sim = it.mean_abs_force_error_n;
        assert!(
            (sim - lab).abs() <= 1e-9 * sim.abs().max(1e-3),
            "trial {}: simulator {sim}, lab {lab}",
            it.iteration
        );
    }
    for (it, lab) in report.iterations.iter().zip(&traces[0].peak_force_n) {
        assert!((it.max_abs_force_error_n - lab).abs() < 1e-9);
    }
    // Learning happened: the force fell.
    let m = &traces[0].mean_force_n;
    assert!(m[3] < 0.5 * m[0], "{m:?}");
}

fn small_sweep() -> Sweep {
    let model = SessionModel::from_scenario(&short_surface(0.5), 6, 0.05, None).unwrap();
    Sweep::new(
        model,
        &SweepSpec {
            variants: 96,
            learning_rate_steps: 8,
            speed_change_steps: 4,
            learning_rate_range_m_n: Some([0.05, 60.0]),
            speed_change_range_m_s: Some([-0.02, 0.02]),
            noise_n: 0.01,
            ..SweepSpec::default()
        },
    )
    .unwrap()
}

/// Within 0.2 % (f32 against f64 over tens of thousands of ticks), or a
/// thousandth of the session's threshold.
fn close(gpu: f64, cpu: f64) -> bool {
    (gpu - cpu).abs() <= 2e-3 * cpu.abs() + 5e-5
}

#[test]
fn the_gpu_path_computes_what_the_cpu_path_does() {
    let sweep = small_sweep();
    let g = gpu::Gpu::new().expect(
        "a wgpu adapter (the test command installs Mesa's lavapipe: apt-get install mesa-vulkan-drivers)",
    );
    eprintln!("adapter: {}", g.adapter_name());
    let done = silc_lab::Progress::default();
    let on_gpu = g.run(&sweep.model, &sweep.variants, &done).unwrap();
    let on_cpu = cpu::run(
        &sweep.model,
        &sweep.variants,
        &silc_lab::Progress::default(),
    );
    assert!(done.fraction() == 0.0 || done.fraction() > 0.99);
    let (mut statuses_equal, mut compared) = (0, 0);
    for (i, (g, c)) in on_gpu.iter().zip(&on_cpu).enumerate() {
        assert_eq!(
            g.blew_up_at.is_some(),
            c.blew_up_at.is_some(),
            "variant {i}: {g:?} / {c:?}"
        );
        if c.blew_up_at.is_none() {
            for (j, (a, b)) in g.mean_force_n.iter().zip(&c.mean_force_n).enumerate() {
                assert!(
                    close(*a, *b),
                    "variant {i} trial {}: gpu {a}, cpu {b}",
                    j + 1
                );
                compared += 1;
            }
        }
        let (og, oc) = (
            silc_lab::Outcome::of(g, sweep.model.threshold_n),
            silc_lab::Outcome::of(c, sweep.model.threshold_n),
        );
        statuses_equal += usize::from(og.status == oc.status);
    }
    assert!(compared > 300, "{compared} trial means compared");
    assert_eq!(statuses_equal, on_cpu.len(), "every status the same");
}

#[test]
fn the_lanes_compute_what_the_learner_does_bit_for_bit() {
    use silc_lab::cpu::Kernel;
    let sweep = small_sweep();
    // A ragged count (groups of a speed schedule that do not fill the
    // lanes), every speed change of the map, noise, and λ from converging
    // to blowing up in the first trials.
    let variants: Vec<_> = sweep.variants.iter().copied().take(93).collect();
    let progress = silc_lab::Progress::default();
    let learner = cpu::run_with(&sweep.model, &variants, &progress, Kernel::Learner);
    assert!(learner.iter().any(|t| t.blew_up_at.is_some()));
    assert!(learner.iter().any(|t| t.blew_up_at.is_none()));
    assert!(variants.iter().any(|v| v.noise_n > 0.0));
    for width in [1, 2, 4, 8] {
        for avx2 in [false, true] {
            let kernel = Kernel::Lanes { width, avx2 };
            let progress = silc_lab::Progress::default();
            progress_started(&progress, &sweep.model, &variants);
            let lanes = cpu::run_with(&sweep.model, &variants, &progress, kernel);
            for (i, (a, b)) in lanes.iter().zip(&learner).enumerate() {
                assert_eq!(a, b, "{kernel:?}: variant {i}");
            }
            assert!((progress.fraction() - 1.0).abs() < 1e-9, "{kernel:?}");
            let (report, reference) =
                (sweep_report(&sweep, &lanes), sweep_report(&sweep, &learner));
            assert_eq!(report, reference, "{kernel:?}: the verdicts");
        }
    }
    // The default CPU path is the widest lanes.
    assert_eq!(cpu::run(&sweep.model, &variants, &progress), learner);
}

/// The statuses and convergence of every variant.
fn sweep_report(sweep: &Sweep, traces: &[silc_lab::Trace]) -> Vec<silc_lab::Outcome> {
    traces
        .iter()
        .map(|t| silc_lab::Outcome::of(t, sweep.model.threshold_n))
        .collect()
}

fn progress_started(
    progress: &silc_lab::Progress,
    model: &SessionModel,
    variants: &[silc_lab::Variant],
) {
    progress.start(variants.iter().map(|v| model.ticks(v)).sum());
}

#[test]
fn a_sweep_finds_the_unstable_learning_rates_and_recommends_one_below() {
    let sweep = small_sweep();
    let (traces, ran) = silc_lab::simulate(
        &sweep.model,
        &sweep.variants,
        Backend::Cpu,
        &silc_lab::Progress::default(),
    )
    .unwrap();
    assert_eq!(ran.backend, "cpu");
    let report = sweep.report(&traces);
    assert_eq!(report.cells.len(), 32);
    assert!(report.counts.unstable > 0, "{:?}", report.counts);
    assert!(report.counts.converged > 0, "{:?}", report.counts);
    let rec = report.recommended.expect("a recommendation");
    let safe = rec.largest_safe_m_n.expect("a safe λ");
    assert!(rec.learning_rate_m_n <= safe);
    // With ke = 1 the sampled loop needs λ·ke < 2τ/dt + 1 = 21.
    assert!(safe < 21.0, "largest safe {safe}");
    assert_eq!(rec.flagged_fraction, 0.0);
    // The largest λ is unstable at every speed.
    let last_column: Vec<_> = (0..4).map(|row| &report.cells[row * 8 + 7]).collect();
    assert!(
        last_column.iter().all(|c| c.unstable_fraction > 0.5),
        "{last_column:?}"
    );
    let csv = sweep.csv(&traces);
    assert_eq!(csv.lines().count(), sweep.variants.len() + 1);
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .starts_with("variant,learning_rate_m_n")
    );
    assert!(csv.contains(",unstable,") && csv.contains(",converged,"));
}

fn recorded(config: &ScenarioConfig) -> Vec<TrialColumns> {
    let report = silc_sim::run(
        config,
        Method::Silc,
        RunOptions {
            record_every: Some(1),
            ..RunOptions::default()
        },
    )
    .unwrap();
    report
        .iterations
        .iter()
        .map(|it| TrialColumns::from_samples(&it.samples))
        .collect()
}

#[test]
fn the_estimate_finds_the_surface_from_two_trials() {
    let mut config = silc_sim::built_in("surface-fd0").unwrap();
    config.iterations = 2;
    config.environment = EnvironmentSpec::Surface {
        stiffness_n_m: SpatialFunction::constant(2.5),
        rest_position_m: vec![silc_sim::presets::paper_surface()],
        damping_n_s_m: 0.0,
    };
    let trials = recorded(&config);
    let grid = Grid::new(std::f64::consts::TAU, 1e-3).unwrap();
    let samples: Vec<TrialSamples<'_>> = trials.iter().map(TrialColumns::view).collect();
    let e = Estimate::from_trials(grid, &samples).unwrap();
    assert_eq!(e.trials, 2);
    assert!(e.summary.confident_fraction > 0.5, "{:?}", e.summary);
    assert!(
        (e.summary.stiffness_median_n_m - 2.5).abs() < 0.05,
        "{:?}",
        e.summary
    );
    for (i, s) in grid.node_positions().enumerate() {
        if e.confident[i] {
            let x0 = s.sin() + (s / 2.0).sin();
            assert!(
                (e.rest_m[i] - x0).abs() < 0.02,
                "x0 at {s}: {} vs {x0}",
                e.rest_m[i]
            );
        }
    }
    // Where the two trials ran together, the cells are marked.
    assert!(e.confident.iter().any(|c| !c), "some cells too alike");

    // One trial, or two along the same path, cannot give a slope.
    let one = Estimate::from_trials(grid, &samples[..1]).unwrap_err();
    assert_eq!(one.field(), Some("trials"));
    let same = Estimate::from_trials(grid, &[samples[0], samples[0]]).unwrap_err();
    assert!(same.to_string().contains("same path"), "{same}");
}

/// The error of a result that must be one (without printing the value).
fn refused<T>(r: Result<T, silc_lab::LabError>, what: &str) -> silc_lab::LabError {
    match r {
        Ok(_) => panic!("{what}: accepted"),
        Err(e) => e,
    }
}

#[test]
fn bad_sweeps_name_the_field() {
    let model = SessionModel::from_scenario(&short_surface(0.5), 6, 0.05, None).unwrap();
    for (spec, field) in [
        (
            SweepSpec {
                variants: 3,
                ..SweepSpec::default()
            },
            "variants",
        ),
        (
            SweepSpec {
                trials: Some(0),
                ..SweepSpec::default()
            },
            "trials",
        ),
        (
            SweepSpec {
                learning_rate_range_m_n: Some([-1.0, 1.0]),
                ..SweepSpec::default()
            },
            "learning_rate_range_m_n",
        ),
        (
            SweepSpec {
                speed_change_range_m_s: Some([0.1, f64::NAN]),
                ..SweepSpec::default()
            },
            "speed_change_range_m_s",
        ),
        (
            SweepSpec {
                impedance_spread: 2.0,
                ..SweepSpec::default()
            },
            "impedance_spread",
        ),
        (
            SweepSpec {
                variants: 100_000,
                trials: Some(50),
                ..SweepSpec::default()
            },
            "variants",
        ),
    ] {
        let e = refused(Sweep::new(model.clone(), &spec), field);
        assert_eq!(e.field(), Some(field), "{e}");
    }
    let mut three_d = short_surface(0.5);
    three_d.path = silc_learner::PathSpec::line(&[0.0, 0.0, 0.0], &[0.5, 0.0, 0.0]);
    three_d.environment = EnvironmentSpec::Surface {
        stiffness_n_m: SpatialFunction::constant(1.0),
        rest_position_m: vec![SpatialFunction::constant(0.0); 2],
        damping_n_s_m: 0.0,
    };
    let e = refused(
        SessionModel::from_scenario(&three_d, 6, 0.05, None),
        "a 3-D path",
    );
    assert_eq!(e.field(), Some("scenario.path"), "{e}");
}

#[test]
fn the_robustness_tools_are_swept_on_the_cpu_path_as_the_simulator_runs_them() {
    // The CPU path is the learner itself: with the tools on it is still the
    // simulator tick for tick, and differs from the plain law.
    let mut config = short_surface(1.0);
    config.robustness = silc_learner::Robustness::RECOMMENDED;
    let report = silc_sim::run(&config, Method::Silc, RunOptions::default()).unwrap();
    let model = SessionModel::from_scenario(&config, 4, 0.05, None).unwrap();
    assert_eq!(model.robustness, silc_learner::Robustness::RECOMMENDED);
    let robust = cpu::run(&model, &[model.nominal], &silc_lab::Progress::default());
    // The lab measures |f − fd| as the sensor gives it (its verdicts, the
    // GPU path's likewise), not through the learner's dead band.
    for (it, lab) in report.iterations.iter().zip(&robust[0].mean_force_n) {
        let sim = it.measured_mean_abs_force_error_n;
        assert!(
            (sim - lab).abs() <= 1e-9 * sim.abs().max(1e-3),
            "{sim} vs {lab}"
        );
    }
    let plain_model = SessionModel {
        robustness: silc_learner::Robustness::PLAIN,
        ..model.clone()
    };
    let plain = cpu::run(
        &plain_model,
        &[plain_model.nominal],
        &silc_lab::Progress::default(),
    );
    assert_ne!(plain[0].mean_force_n, robust[0].mean_force_n);

    // A sweep may set them for every variant; its report says which; the
    // GPU path (the plain law) is refused for it, naming the backend.
    let spec = SweepSpec {
        variants: 8,
        learning_rate_steps: 4,
        speed_change_steps: 2,
        robustness: Some(silc_learner::Robustness {
            q_filter_m: None,
            ..silc_learner::Robustness::RECOMMENDED
        }),
        ..SweepSpec::default()
    };
    let sweep = Sweep::new(plain_model, &spec).unwrap();
    let (traces, ran) = silc_lab::simulate(
        &sweep.model,
        &sweep.variants,
        silc_lab::Backend::Auto,
        &silc_lab::Progress::default(),
    )
    .unwrap();
    assert_eq!(ran.backend, "cpu");
    assert_eq!(sweep.report(&traces).robustness.q_filter_m, None);
    let err = silc_lab::simulate(
        &sweep.model,
        &sweep.variants,
        silc_lab::Backend::Gpu,
        &silc_lab::Progress::default(),
    )
    .unwrap_err();
    assert_eq!(err.field(), Some("backend"));
}
