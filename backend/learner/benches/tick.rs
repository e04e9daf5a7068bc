//! One learner tick: previous-profile lookup, update, filter step, reference.

use criterion::{Criterion, criterion_group, criterion_main};
use silc_learner::{Grid, Impedance, Learner, LearnerConfig, Sample, SpatialFunction};
use std::hint::black_box;

fn tick(c: &mut Criterion) {
    let grid = Grid::new(std::f64::consts::TAU, 1e-3).unwrap();
    let cfg = LearnerConfig::single_axis(
        Impedance::PAPER_SURFACE,
        0.35,
        grid,
        1e-3,
        SpatialFunction::constant(0.0),
    );
    let mut learner = Learner::new(cfg).unwrap();
    learner.begin_trial(0.0);
    let (mut t, mut s) = (0.0, 0.0);
    c.bench_function("learner tick (1 axis, 1 mm grid)", |b| {
        b.iter(|| {
            let sample = Sample {
                t_s: t,
                s_m: s,
                speed_m_s: 0.11,
                position_m: &[0.1],
                velocity_m_s: &[0.0],
                force_n: &[black_box(0.3)],
            };
            let out = learner.tick(black_box(&sample)).unwrap()[0];
            t += 1e-3;
            s += 1.1e-4;
            if s > std::f64::consts::TAU {
                s = 0.0;
                t = 0.0;
                learner.end_trial();
                learner.begin_trial(0.0);
            }
            black_box(out)
        })
    });
}

criterion_group!(benches, tick);
criterion_main!(benches);
