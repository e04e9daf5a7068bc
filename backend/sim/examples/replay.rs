//! `surface-fd0`'s recorded ticks through the `Runner` with `Guarded`
//! around a robot that replays them, and through the learner alone (the
//! pair `benches/surface.rs` times): a harness to count the instructions
//! each executes, which on a shared machine vary far less than its time.
//!
//! ```sh
//! cargo build --profile bench --example replay -p silc-sim
//! valgrind --tool=callgrind --toggle-collect='replay::through_the_runner' target/release/examples/replay
//! valgrind --tool=callgrind --toggle-collect='replay::the_learner_alone' target/release/examples/replay
//! valgrind --tool=callgrind --toggle-collect='replay::the_whole_simulation' target/release/examples/replay
//! target/release/examples/replay --time 30   # each 30 times: the fastest, the median, their ratio
//! ```

use silc_learner::{
    Indexing, Learner, LearnerConfig, NominalPath, SafetyConfig, Sample, TrialSample,
};
use silc_robot::{Guarded, MAX_AXES, MemorySink, Pace, RobotInfo, Runner, State, TrialSpec};
use silc_sim::{Method, RunOptions, built_in, run};
use std::hint::black_box;

#[path = "../benches/support/replayed.rs"]
mod replayed;
use replayed::{Replayed, replayed_info, states};

#[inline(never)]
fn through_the_runner(
    info: &RobotInfo,
    replayed: &[Vec<State>],
    config: &LearnerConfig,
    specs: &[TrialSpec],
) -> f64 {
    let robot = Replayed {
        info: info.clone(),
        trials: replayed,
        trial: 0,
        tick: 0,
    };
    let guarded = Guarded::new(robot, SafetyConfig::simulation()).expect("valid limits");
    let controller = Box::new(Learner::new(config.clone()).expect("a valid configuration"));
    let mut runner = Runner::new(guarded, controller, Pace::AsFastAsPossible);
    let mut sink = MemorySink::new(None);
    specs
        .iter()
        .map(|spec| runner.run_trial(spec, &mut sink).mean_abs_force_error_n)
        .sum()
}

#[inline(never)]
fn the_learner_alone(config: &LearnerConfig, trials: &[Vec<TrialSample>]) -> f64 {
    let mut learner = Learner::new(config.clone()).expect("a valid configuration");
    let mut sum = 0.0;
    for trial in trials {
        learner.begin_trial(0.0);
        for t in trial {
            let sample = Sample {
                t_s: t.t_s,
                s_m: t.s_m,
                speed_m_s: t.speed_m_s,
                position_m: &t.position_m[..1],
                velocity_m_s: &t.velocity_m_s[..1],
                force_n: &t.force_n[..1],
            };
            sum += learner.tick(black_box(&sample)).expect("a sample taken")[0];
        }
        learner.end_trial();
    }
    sum
}

/// The whole run as `silc simulate` makes it: the simulated world, the
/// `Runner`, `Guarded`, the learner.
#[inline(never)]
fn the_whole_simulation(scenario: &silc_sim::ScenarioConfig) -> f64 {
    run(scenario, Method::Silc, RunOptions::default())
        .expect("the run")
        .iterations
        .iter()
        .map(|i| i.mean_abs_force_error_n)
        .sum()
}

fn main() {
    let scenario = built_in("surface-fd0").expect("a preset");
    println!("the whole simulation {}", the_whole_simulation(&scenario));
    let options = RunOptions {
        record_every: Some(1),
        ..RunOptions::default()
    };
    let recorded = run(&scenario, Method::Silc, options).expect("the run");
    let targets: Vec<Vec<[f64; MAX_AXES]>> = recorded
        .iterations
        .iter()
        .map(|i| i.targets_m.clone())
        .collect();
    let trials: Vec<Vec<TrialSample>> =
        recorded.iterations.into_iter().map(|i| i.samples).collect();
    let replayed = states(&trials, &targets);
    let ticks: usize = trials.iter().map(Vec::len).sum();
    let session = scenario.session();
    let path = NominalPath::new(&scenario.path).expect("a valid path");
    let config = session
        .learner_config(&path, Indexing::Space, None)
        .expect("a valid configuration");
    let prepared = scenario
        .prepare(Method::Silc, RunOptions::default())
        .expect("prepared");
    let info = replayed_info(&prepared, &path);
    let specs: Vec<TrialSpec> = (1..=trials.len())
        .map(|j| prepared.trial_spec(j, &[0.0]))
        .collect();
    let a = through_the_runner(&info, &replayed, &config, &specs);
    let b = the_learner_alone(&config, &trials);
    println!("{ticks} ticks: through the runner {a}, the learner alone {b}");
    // `--time N`: each N times, in turn, and the fastest and the median of
    // each (ms), with their ratio.
    let mut args = std::env::args().skip(1);
    if args.next().as_deref() == Some("--time") {
        let n: usize = args.next().and_then(|n| n.parse().ok()).unwrap_or(30);
        let (mut runner, mut alone) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let t = std::time::Instant::now();
            black_box(through_the_runner(&info, &replayed, &config, &specs));
            runner.push(t.elapsed().as_secs_f64() * 1e3);
            let t = std::time::Instant::now();
            black_box(the_learner_alone(&config, &trials));
            alone.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let figures = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            (v[0], v[v.len() / 2])
        };
        let ((r_min, r_med), (l_min, l_med)) = (figures(&mut runner), figures(&mut alone));
        println!(
            "through the runner {r_min:.2} ms fastest, {r_med:.2} median; the learner alone {l_min:.2}, {l_med:.2}; {:.2}× fastest, {:.2}× median",
            r_min / l_min,
            r_med / l_med
        );
    }
}
