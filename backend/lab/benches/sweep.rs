//! The tuning lab's benchmark: a sweep of `surface-fd0` at the grid
//! resolution (1 mm, 6 284 nodes), 10 trials a variant.
//!
//! - `cargo bench -p silc-lab --bench sweep`: the CPU path's kernels side
//!   by side on a part of the sweep (the learner, then 1, 2, 4 and 8 f64
//!   lanes, portable SSE2 and AVX2: the speed-up per lane), then the whole
//!   sweep (10 001 variants) on the best kernel and on the GPU where there
//!   is one, with the largest difference between the two;
//! - `… -- --gpu-only`: the GPU path alone, the adapter's name and its
//!   ticks per second (for a machine lent with a GPU);
//! - `SILC_BENCH_VARIANTS=1000` for a shorter whole sweep,
//!   `SILC_BENCH_PART=200` for a shorter comparison of the kernels.

use std::time::Instant;

use silc_lab::cpu::{self, Kernel};
use silc_lab::{Backend, Progress, SessionModel, Sweep, SweepSpec, Trace, Variant};

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn ticks(model: &SessionModel, variants: &[Variant]) -> f64 {
    variants.iter().map(|v| model.ticks(v)).sum()
}

/// Runs `f`, printing its seconds and ticks per second.
fn timed(label: &str, ticks: f64, f: impl FnOnce() -> Vec<Trace>) -> (Vec<Trace>, f64) {
    let started = Instant::now();
    let traces = f();
    let s = started.elapsed().as_secs_f64();
    println!("{label:<44} {s:8.2} s  {:8.1} M ticks/s", ticks / s / 1e6);
    (traces, ticks / s)
}

fn gpu(sweep: &Sweep, ticks: f64) -> Option<Vec<Trace>> {
    let started = Instant::now();
    match silc_lab::simulate(
        &sweep.model,
        &sweep.variants,
        Backend::Gpu,
        &Progress::default(),
    ) {
        Ok((traces, ran)) => {
            let s = started.elapsed().as_secs_f64();
            println!(
                "{:<44} {s:8.2} s  {:8.1} M ticks/s  ({})",
                "gpu (f32)",
                ticks / s / 1e6,
                ran.device
            );
            Some(traces)
        }
        Err(e) => {
            println!("gpu: not run: {e}");
            None
        }
    }
}

fn main() {
    let gpu_only = std::env::args().any(|a| a == "--gpu-only");
    let variants = env("SILC_BENCH_VARIANTS", 10_000);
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
    let all = ticks(&sweep.model, &sweep.variants);
    println!(
        "surface-fd0: {} variants × {} trials, {} grid nodes, {:.2e} control ticks in all; {} rayon threads",
        sweep.variants.len(),
        sweep.model.trials,
        sweep.model.grid.nodes(),
        all,
        rayon::current_num_threads()
    );
    if gpu_only {
        gpu(&sweep, all);
        return;
    }

    // The kernels on the same part of the sweep: the first variants of
    // every speed change of the map (whole groups of 8 lanes each).
    let rows = sweep.speed_changes.len();
    let row = sweep.learning_rates.len() * sweep.replicates;
    let per_row = (env("SILC_BENCH_PART", 400) / rows).div_ceil(8) * 8;
    let part: Vec<Variant> = (0..rows)
        .flat_map(|r| &sweep.variants[r * row..r * row + per_row.min(row)])
        .copied()
        .collect();
    let part_ticks = ticks(&sweep.model, &part);
    println!(
        "\nthe kernels on {} of the variants ({part_ticks:.2e} ticks):",
        part.len()
    );
    let (reference, base) = timed("learner (scalar)", part_ticks, || {
        cpu::run_with(&sweep.model, &part, &Progress::default(), Kernel::Learner)
    });
    for avx2 in [false, true] {
        if avx2 && !cpu::has_avx2() {
            println!("(no AVX2 on this CPU)");
            continue;
        }
        for width in [1, 2, 4, 8] {
            let kernel = Kernel::Lanes { width, avx2 };
            let (traces, rate) = timed(&kernel.describe(), part_ticks, || {
                cpu::run_with(&sweep.model, &part, &Progress::default(), kernel)
            });
            assert_eq!(traces, reference, "{kernel:?} differs from the learner");
            println!("{:>44} ×{:.1} the learner", "", rate / base);
        }
    }

    println!("\nthe whole sweep:");
    let (cpu_traces, _) = timed(&format!("cpu: {}", Kernel::best().describe()), all, || {
        cpu::run(&sweep.model, &sweep.variants, &Progress::default())
    });
    let report = sweep.report(&cpu_traces);
    println!(
        "recommended λ {:?} m/N",
        report.recommended.map(|r| r.learning_rate_m_n)
    );
    if silc_lab::gpu::Gpu::hardware().is_err() {
        println!("gpu: no hardware adapter here (`-- --gpu-only` runs the software one)");
    } else if let Some(gpu_traces) = gpu(&sweep, all) {
        let worst = gpu_traces
            .iter()
            .zip(&cpu_traces)
            .flat_map(|(g, c)| g.mean_force_n.iter().zip(&c.mean_force_n))
            .map(|(a, b)| (a - b).abs() / b.abs().max(1e-3))
            .fold(0.0, f64::max);
        println!("largest GPU/CPU difference of a trial's mean force: {worst:.2e} (relative)");
    }
}
