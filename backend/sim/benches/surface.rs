//! A whole `surface-fd0` run: 10 trials at 1 kHz (about 450 000 ticks).

use criterion::{Criterion, criterion_group, criterion_main};
use silc_sim::{Method, RunOptions, built_in, run};
use std::hint::black_box;

fn surface(c: &mut Criterion) {
    let scenario = built_in("surface-fd0").unwrap();
    let ticks: usize = run(&scenario, Method::Silc, RunOptions::default())
        .unwrap()
        .iterations
        .iter()
        .map(|i| (i.duration_s * scenario.rate_hz).round() as usize)
        .sum();
    eprintln!("surface-fd0: {ticks} ticks per run");
    let mut group = c.benchmark_group("simulation");
    group.sample_size(20);
    group.bench_function("surface-fd0, 10 trials at 1 kHz", |b| {
        b.iter(|| {
            black_box(run(black_box(&scenario), Method::Silc, RunOptions::default()).unwrap())
        })
    });
    group.finish();
}

criterion_group!(benches, surface);
criterion_main!(benches);
