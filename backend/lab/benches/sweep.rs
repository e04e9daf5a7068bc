//! The tuning lab's benchmark: one sweep of `surface-fd0` at the grid
//! resolution (1 mm, 6 284 nodes) on the GPU path and on the CPU path, in
//! one run, naming the adapter behind each figure.
//!
//! `cargo bench -p silc-lab --bench sweep` (10 000 variants × 10 trials);
//! `SILC_BENCH_VARIANTS=1000` for a shorter run.

use std::time::Instant;

use silc_lab::{Backend, Progress, SessionModel, Sweep, SweepSpec};

fn main() {
    let variants: usize = std::env::var("SILC_BENCH_VARIANTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let config = silc_sim::built_in("surface-fd0").expect("built in");
    let model = SessionModel::from_scenario(&config, 10, 0.05, None).expect("model");
    let sweep = Sweep::new(
        model,
        &SweepSpec {
            variants,
            ..SweepSpec::default()
        },
    )
    .expect("sweep");
    let ticks: f64 = sweep.variants.iter().map(|v| sweep.model.ticks(v)).sum();
    println!(
        "surface-fd0: {} variants × {} trials, {} grid nodes, {:.2e} control ticks in all",
        sweep.variants.len(),
        sweep.model.trials,
        sweep.model.grid.nodes(),
        ticks
    );
    let mut results = Vec::new();
    for backend in [Backend::Gpu, Backend::Cpu] {
        let started = Instant::now();
        match silc_lab::simulate(&sweep.model, &sweep.variants, backend, &Progress::default()) {
            Ok((traces, ran)) => {
                let s = started.elapsed().as_secs_f64();
                println!(
                    "{:>3}: {:8.1} s  {:6.1} M ticks/s  {}",
                    ran.backend,
                    s,
                    ticks / s / 1e6,
                    ran.device
                );
                results.push(traces);
            }
            Err(e) => println!("{backend:?}: not run: {e}"),
        }
    }
    if let [gpu, cpu] = &results[..] {
        let worst = gpu
            .iter()
            .zip(cpu)
            .flat_map(|(g, c)| g.mean_force_n.iter().zip(&c.mean_force_n))
            .map(|(a, b)| (a - b).abs() / b.abs().max(1e-3))
            .fold(0.0, f64::max);
        let report = sweep.report(cpu);
        println!(
            "largest GPU/CPU difference of a trial's mean force: {:.2e} (relative); recommended λ {:?} m/N",
            worst,
            report.recommended.map(|r| r.learning_rate_m_n)
        );
    }
}
