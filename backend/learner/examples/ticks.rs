//! The learner tick of `benches/tick.rs`, `N` times (the first argument,
//! a million by default), with nothing around it: a harness to count the
//! instructions a tick executes, which on a shared machine vary far less
//! than its time.
//!
//! ```sh
//! cargo build --profile bench --example ticks -p silc-learner
//! valgrind --tool=callgrind target/release/examples/ticks 1000000
//! ```

use silc_learner::{Grid, Impedance, Learner, LearnerConfig, Sample, SpatialFunction};
use std::hint::black_box;

fn main() {
    let ticks: usize = match std::env::args().nth(1).map(|a| a.parse()) {
        None => 1_000_000,
        Some(Ok(n)) => n,
        Some(Err(e)) => {
            eprintln!("ticks: the number of ticks: {e}");
            std::process::exit(2);
        }
    };
    let grid = Grid::new(std::f64::consts::TAU, 1e-3).expect("a valid grid");
    let cfg = LearnerConfig::single_axis(
        Impedance::PAPER_SURFACE,
        0.35,
        grid,
        1e-3,
        SpatialFunction::constant(0.0),
    );
    let mut learner = Learner::new(cfg).expect("a valid configuration");
    learner.begin_trial(0.0);
    let (mut t, mut s, mut sum) = (0.0, 0.0, 0.0);
    for _ in 0..ticks {
        let sample = Sample {
            t_s: t,
            s_m: s,
            speed_m_s: 0.11,
            position_m: &[0.1],
            velocity_m_s: &[0.0],
            force_n: &[black_box(0.3)],
        };
        sum += learner.tick(black_box(&sample)).expect("a sample taken")[0];
        t += 1e-3;
        s += 1.1e-4;
        if s > std::f64::consts::TAU {
            (s, t) = (0.0, 0.0);
            learner.end_trial();
            learner.begin_trial(0.0);
        }
    }
    println!("{ticks} ticks, the references summing to {sum}");
}
