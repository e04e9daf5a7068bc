//! A whole `surface-fd0` run: 10 trials at 1 kHz (about 420 000 ticks),
//! through the one `Runner` with `Guarded` around the simulated robot; the
//! same through the `Runner` with `Guarded` around a robot that replays the
//! run's recorded states (the trial loop without the simulator's cost: a
//! real robot's is on the robot); beside them the learner alone over the
//! same ticks (the recorded samples replayed into a fresh learner), and the
//! simulated world alone over the same trials (sensed and stepped with the
//! recorded references, no learner, no runner).

use criterion::{Criterion, criterion_group, criterion_main};

mod support {
    pub mod replayed;
}
use silc_learner::{Indexing, Learner, NominalPath, SafetyConfig, Sample, TrialSample};
use silc_robot::{Guarded, MAX_AXES, MemorySink, Pace, Runner, TrialSpec};
use silc_sim::{Method, RunOptions, built_in, run};
use std::hint::black_box;
use support::replayed::{Replayed, replayed_info, states};

fn surface(c: &mut Criterion) {
    let scenario = built_in("surface-fd0").unwrap();
    let recorded = run(
        &scenario,
        Method::Silc,
        RunOptions {
            record_every: Some(1),
            ..RunOptions::default()
        },
    )
    .unwrap();
    let targets: Vec<Vec<[f64; MAX_AXES]>> = recorded
        .iterations
        .iter()
        .map(|i| i.targets_m.clone())
        .collect();
    let trials: Vec<Vec<TrialSample>> =
        recorded.iterations.into_iter().map(|i| i.samples).collect();
    let replayed = states(&trials, &targets);
    let ticks: usize = trials.iter().map(Vec::len).sum();
    eprintln!("surface-fd0: {ticks} ticks per run");
    let session = scenario.session();
    let path = NominalPath::new(&scenario.path).unwrap();
    let config = session
        .learner_config(&path, Indexing::Space, None)
        .unwrap();

    let mut group = c.benchmark_group("simulation");
    group.sample_size(20);
    group.throughput(criterion::Throughput::Elements(ticks as u64));
    group.bench_function(
        "surface-fd0, 10 trials at 1 kHz (Runner, Guarded, simulator)",
        |b| {
            b.iter(|| {
                black_box(run(black_box(&scenario), Method::Silc, RunOptions::default()).unwrap())
            })
        },
    );
    let prepared = scenario
        .prepare(Method::Silc, RunOptions::default())
        .unwrap();
    let info = replayed_info(&prepared, &path);
    let specs: Vec<TrialSpec> = (1..=trials.len())
        .map(|j| prepared.trial_spec(j, &[0.0]))
        .collect();
    group.bench_function(
        "surface-fd0, the same ticks through the Runner with Guarded, robot replayed",
        |b| {
            b.iter(|| {
                let robot = Replayed {
                    info: info.clone(),
                    trials: &replayed,
                    trial: 0,
                    tick: 0,
                };
                let guarded = Guarded::new(robot, SafetyConfig::simulation()).unwrap();
                let controller = Box::new(Learner::new(config.clone()).unwrap());
                let mut runner = Runner::new(guarded, controller, Pace::AsFastAsPossible);
                let mut sink = MemorySink::new(None);
                let mut sum = 0.0;
                for spec in &specs {
                    sum += runner.run_trial(spec, &mut sink).mean_abs_force_error_n;
                }
                black_box(sum)
            })
        },
    );
    group.bench_function("surface-fd0, the learner alone over the same ticks", |b| {
        b.iter(|| {
            let mut learner = Learner::new(config.clone()).unwrap();
            let mut sum = 0.0;
            for trial in &trials {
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
                    sum += learner.tick(black_box(&sample)).unwrap()[0];
                }
                learner.end_trial();
            }
            black_box(sum)
        })
    });
    group.bench_function(
        "surface-fd0, the simulated world alone over the same trials",
        |b| {
            b.iter(|| {
                let mut world = prepared.world().unwrap();
                let mut sum = 0.0;
                for (j, trial) in trials.iter().enumerate() {
                    world
                        .begin_trial(j + 1, prepared.plans[j].clone(), &[0.0])
                        .unwrap();
                    for t in trial {
                        world.sense();
                        sum += world.force()[0];
                        world.actuate(&t.reference_m[..1]).unwrap();
                    }
                }
                black_box(sum)
            })
        },
    );
    group.finish();
}

criterion_group!(benches, surface);
criterion_main!(benches);
