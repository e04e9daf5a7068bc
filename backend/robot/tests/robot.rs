//! The adapter interface, the bridge (server and robot side, in one
//! process over loopback), the watchdogs and the safety limits.

use std::io::Write;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use silc_robot::protocol::{Frame, ReferenceFrame, StateFrame, error_code, state_flags};
use silc_robot::{
    AbortReason, BridgeConfig, BridgeListener, ChannelSink, DriverOptions, Event, Guarded,
    LimitKind, Pace, Robot, Runner, SafetyConfig, TrialReport, TrialSpec, TrialStatus,
};
use silc_sim::{Method, Prepared, RunOptions, SimRobot, built_in};

mod common;
use common::FakeDriver;

fn prepare(name: &str, rate_hz: f64, iterations: usize) -> Prepared {
    built_in(name)
        .unwrap()
        .prepare(
            Method::Silc,
            RunOptions {
                iterations: Some(iterations),
                rate_hz: Some(rate_hz),
                ..RunOptions::default()
            },
        )
        .unwrap()
}

fn spec(p: &Prepared, j: usize, start: &[f64]) -> TrialSpec {
    p.trial_spec(j, start)
}

/// Plays every trial of `p` on `robot`; returns the reports and, per trial,
/// the samples storage received.
fn play<R: Robot>(robot: Guarded<R>, p: &Prepared) -> (Vec<TrialReport>, Vec<u64>) {
    let (tx, rx) = mpsc::sync_channel(100_000);
    let mut out = ChannelSink::new(tx, None);
    let mut runner = Runner::new(robot, p.controller.clone(), Pace::AsFastAsPossible);
    let mut reports = Vec::new();
    for j in 1..=p.plans.len() {
        let start = runner.controller().start_offsets(p.axes);
        let r = runner.run_trial(&spec(p, j, &start), &mut out);
        let done = r.status != TrialStatus::Completed;
        reports.push(r);
        if done {
            break;
        }
    }
    drop(out);
    let mut kept = vec![0u64; reports.len()];
    for e in rx.try_iter() {
        if let Event::Samples { trial, samples } = e {
            kept[trial as usize - 1] += samples.len() as u64;
        }
    }
    (reports, kept)
}

/// One trial's figures from the reference loop.
struct Direct {
    /// Of the force error as the learner acted on it.
    mean_abs_force_error_n: f64,
    max_abs_force_error_n: f64,
    /// Of `f − fd` as measured.
    measured_mean_abs_force_error_n: f64,
    rms_path_error_m: f64,
}

/// The reference: the ideal closed loop eq. (10) stepped directly with the
/// controller, no adapter, no runner, no limits (the simulator's loop as it
/// was before it became an adapter).
fn direct(p: &Prepared) -> Vec<Direct> {
    let mut world = p.world().unwrap();
    let mut controller = p.controller.clone();
    let length = p.path.length();
    let dt = 1.0 / p.config.rate_hz;
    let mut out = Vec::new();
    for (j, plan) in p.plans.iter().enumerate() {
        let j = j + 1;
        let limit = silc_learner::trial_time_limit_s(plan.duration(length));
        let start = controller.start_offsets(p.axes);
        world.begin_trial(j, plan.clone(), &start).unwrap();
        controller.begin_trial(0.0);
        let mut stats = silc_learner::ErrorStats::default();
        let mut measured = silc_learner::ErrorStats::default();
        let (mut path_sq, mut ticks) = (0.0, 0usize);
        let mut acted = vec![0.0; p.axes];
        while !world.finished() && world.time() < limit {
            world.sense();
            let refs = controller
                .tick(&world.sample(), world.force_error(), dt)
                .unwrap()
                .to_vec();
            controller.acted_force_error(world.force_error(), &mut acted);
            stats.push(silc_learner::metrics::norm(&acted));
            measured.push(silc_learner::metrics::norm(world.force_error()));
            for i in 0..p.axes {
                path_sq += (world.position()[i] - world.target(i)).powi(2);
            }
            world.actuate(&refs).unwrap();
            ticks += 1;
        }
        controller.end_trial();
        out.push(Direct {
            mean_abs_force_error_n: stats.mean_abs(),
            max_abs_force_error_n: stats.max_abs(),
            measured_mean_abs_force_error_n: measured.mean_abs(),
            rms_path_error_m: (path_sq / (ticks.max(1) * p.axes) as f64).sqrt(),
        });
    }
    out
}

#[test]
fn adapter_interface_gives_the_simulators_results() {
    for name in silc_sim::BUILT_IN {
        let p = prepare(name, 200.0, 3);
        let direct = direct(&p);
        let robot = Guarded::new(
            SimRobot::new(&p, "sim").unwrap(),
            SafetyConfig::simulation(),
        )
        .unwrap();
        let (reports, kept) = play(robot, &p);
        assert_eq!(
            reports.len(),
            direct.len(),
            "{name}: {:?}",
            reports.last().map(|r| &r.status)
        );
        for (r, d) in reports.iter().zip(&direct) {
            assert_eq!(r.status, TrialStatus::Completed, "{name}");
            // Tolerance: the same arithmetic in the same order, so equal
            // to rounding.
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
            assert!(
                close(r.mean_abs_force_error_n, d.mean_abs_force_error_n),
                "{name} trial {}: {} vs {}",
                r.trial,
                r.mean_abs_force_error_n,
                d.mean_abs_force_error_n
            );
            assert!(close(r.max_abs_force_error_n, d.max_abs_force_error_n));
            assert!(close(
                r.measured_mean_abs_force_error_n,
                d.measured_mean_abs_force_error_n
            ));
            assert!(close(r.rms_path_error_m.unwrap(), d.rms_path_error_m));
        }
        for (r, k) in reports.iter().zip(kept) {
            assert_eq!(r.samples, k, "{name}: storage lost samples");
        }
    }
}

/// Serves `p`'s simulated robot over the bridge in a thread (lockstep) and
/// plays the trials on the server side.
fn play_over_bridge(p: &Prepared) -> (Vec<TrialReport>, silc_robot::DriverReport) {
    let listener = BridgeListener::bind("127.0.0.1:0", BridgeConfig::default()).unwrap();
    let addr = listener.local_addr().unwrap();
    let trials = p.plans.len() as u32;
    let driver = common::serve_sim_robot(
        p,
        addr,
        DriverOptions {
            real_time: false,
            max_trials: Some(trials),
            ..DriverOptions::default()
        },
    );
    let robot = listener.accept().unwrap();
    assert_eq!(robot.info().name, "robot-sim");
    let guarded = Guarded::new(robot, SafetyConfig::simulation()).unwrap();
    let (reports, _) = play(guarded, p);
    let report = driver.join().unwrap().unwrap();
    (reports, report)
}

#[test]
fn bridge_gives_the_simulators_results() {
    for name in ["surface-fd1", "speed-down", "teach-two-obstacles"] {
        let p = prepare(name, 200.0, 3);
        let direct = direct(&p);
        let (reports, driver) = play_over_bridge(&p);
        assert_eq!(driver.trials, 3, "{name}");
        assert_eq!(driver.holds, 0, "{name}");
        for (r, d) in reports.iter().zip(&direct) {
            assert_eq!(r.status, TrialStatus::Completed, "{name}: {:?}", r.status);
            // Floats cross the wire as their bytes: equal to rounding.
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
            assert!(
                close(r.mean_abs_force_error_n, d.mean_abs_force_error_n),
                "{name} trial {}: {} vs {}",
                r.trial,
                r.mean_abs_force_error_n,
                d.mean_abs_force_error_n
            );
            assert!(
                close(r.rms_path_error_m.unwrap(), d.rms_path_error_m),
                "{name}"
            );
        }
    }
}

/// A server for one trial with `fake` scripted in a thread.
fn server_trial(
    script: impl FnOnce(FakeDriver) + Send + 'static,
    safety: SafetyConfig,
) -> (TrialReport, u64, Duration) {
    let listener = BridgeListener::bind("127.0.0.1:0", BridgeConfig::default()).unwrap();
    let addr = listener.local_addr().unwrap();
    let fake = std::thread::spawn(move || script(FakeDriver::connect(addr)));
    let robot = listener.accept().unwrap();
    let p = prepare("teach-one-obstacle", 1000.0, 1);
    let guarded = Guarded::new(robot, safety).unwrap();
    let started = Instant::now();
    let (mut reports, kept) = play(guarded, &p);
    let took = started.elapsed();
    fake.join().unwrap();
    (reports.remove(0), kept[0], took)
}

fn answer(d: &mut FakeDriver) -> ReferenceFrame {
    loop {
        match d.recv() {
            Some(Frame::Reference(r)) => return r,
            Some(Frame::Heartbeat { .. }) => {}
            other => panic!("expected a reference, got {other:?}"),
        }
    }
}

#[test]
fn silent_robot_ends_the_trial_as_link_lost_keeping_its_samples() {
    let (report, kept, _) = server_trial(
        |mut d| {
            d.accept_trial();
            for seq in 1..=50 {
                d.state(seq, 0.0);
                answer(&mut d);
            }
            let silent_from = Instant::now();
            // Silence: the server must give up after its 100 ms.
            match d.recv() {
                Some(Frame::Error { code, .. }) => assert_eq!(code, error_code::WATCHDOG),
                other => panic!("expected the watchdog's error, got {other:?}"),
            }
            let waited = silent_from.elapsed();
            assert!(
                waited >= Duration::from_millis(100),
                "gave up after {waited:?}"
            );
            assert!(waited < Duration::from_secs(2), "took {waited:?}");
        },
        SafetyConfig::collaborative(),
    );
    assert_eq!(report.samples, 50);
    assert_eq!(kept, 50);
    match report.status {
        TrialStatus::Aborted {
            reason: AbortReason::LinkLost { message },
        } => assert!(message.contains("no state for 100 ms"), "{message}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn closed_link_ends_the_trial_as_link_lost_at_once() {
    let (report, kept, took) = server_trial(
        |mut d| {
            d.accept_trial();
            for seq in 1..=30 {
                d.state(seq, 0.0);
                answer(&mut d);
            }
            // The process dies: the socket closes.
            drop(d);
        },
        SafetyConfig::collaborative(),
    );
    assert_eq!((report.samples, kept), (30, 30));
    assert!(matches!(
        report.status,
        TrialStatus::Aborted {
            reason: AbortReason::LinkLost { .. }
        }
    ));
    assert!(took < Duration::from_secs(2), "{took:?}");
}

/// A frame that breaks the protocol closes the link; nothing of it reaches
/// the learner (the samples before it are kept).
#[test]
fn bad_frames_close_the_link_and_reach_nothing() {
    type Bad = fn(&mut FakeDriver);
    let cases: [(&str, Bad); 5] = [
        ("non-finite", |d| {
            let mut buf = Vec::new();
            Frame::State(StateFrame {
                seq: 11,
                ..StateFrame::default()
            })
            .encode(&mut buf);
            let at = 8 + 8 + 8 * 7;
            buf[at..at + 8].copy_from_slice(&f64::INFINITY.to_le_bytes());
            d.stream.write_all(&buf).unwrap();
        }),
        ("out of order", |d| d.state(5, 0.0)),
        ("oversized", |d| {
            let mut h = vec![b'S', b'B', silc_robot::protocol::VERSION, 5];
            h.extend_from_slice(&(1u32 << 30).to_le_bytes());
            d.stream.write_all(&h).unwrap();
        }),
        ("garbage", |d| {
            d.stream.write_all(b"{\"state\": 1}\n").unwrap()
        }),
        ("wrong size", |d| {
            let mut buf = Vec::new();
            Frame::Heartbeat { seq: 1 }.encode(&mut buf);
            buf[3] = 5; // a state kind with a heartbeat's payload
            d.stream.write_all(&buf).unwrap();
        }),
    ];
    for (name, bad) in cases {
        let (report, kept, _) = server_trial(
            move |mut d| {
                d.accept_trial();
                for seq in 1..=10 {
                    d.state(seq, 0.0);
                    answer(&mut d);
                }
                bad(&mut d);
                // The server says why and closes.
                match d.recv() {
                    Some(Frame::Error { .. }) | None => {}
                    other => panic!("{name}: expected the link closed, got {other:?}"),
                }
            },
            SafetyConfig::collaborative(),
        );
        assert_eq!((report.samples, kept), (10, 10), "{name}");
        assert!(
            matches!(
                report.status,
                TrialStatus::Aborted {
                    reason: AbortReason::Protocol { .. }
                }
            ),
            "{name}: {:?}",
            report.status
        );
    }
}

#[test]
fn force_limit_aborts_holds_and_says_where() {
    let (report, kept, _) = server_trial(
        |mut d| {
            d.accept_trial();
            for seq in 1..=20 {
                d.state(seq, if seq < 20 { 1.0 } else { 55.0 });
                if seq < 20 {
                    answer(&mut d);
                }
            }
            // The server holds the robot.
            let r = answer(&mut d);
            assert_eq!(r.flags & silc_robot::protocol::reference_flags::HOLD, 1);
        },
        SafetyConfig {
            // The learner's first reaction to 1 N is a step of λ·ef = 8 cm.
            reference_step_m: silc_robot::Limit::clamp(1.0),
            ..SafetyConfig::collaborative()
        },
    );
    match report.status {
        TrialStatus::Aborted {
            reason: AbortReason::Limit(v),
        } => {
            assert_eq!(v.limit, LimitKind::Force);
            assert_eq!((v.value, v.bound), (55.0, 40.0));
            assert!((v.s_m - 20.0 * 1e-4).abs() < 1e-12 && (v.t_s - 0.02).abs() < 1e-12);
            assert!(
                v.to_string()
                    .contains("force limit exceeded: 55.0000 N > 40.0000 N")
            );
        }
        other => panic!("{other:?}"),
    }
    // The state that crossed it is the trial's last sample: what ended the
    // trial is in its data and its figures.
    assert_eq!((report.samples, kept), (20, 20));
    // The learner's figure: the 55 N less its dead band.
    let deadband = silc_learner::Robustness::RECOMMENDED
        .force_deadband_n
        .unwrap_or(0.0);
    assert!(
        (report.max_abs_force_error_n - (55.0 - deadband)).abs() < 1e-9,
        "{}",
        report.max_abs_force_error_n
    );
}

/// The robot side: when the server stops answering, the robot holds after
/// its watchdog's 20 ticks (20 ms at 1 kHz) and says so in its states.
#[test]
fn robot_holds_when_references_stop() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let p = prepare("teach-one-obstacle", 1000.0, 1);
    let driver = common::serve_sim_robot(&p, addr, DriverOptions::default());
    let mut server = common::FakeServer::start_trial(&listener, &p.config.path.points);
    let mut last_answered_t = None;
    let mut held_at = None;
    let mut held_s = None;
    let mut speed_after_hold = Vec::new();
    while let Some(frame) = server.recv() {
        let Frame::State(s) = frame else { continue };
        if s.flags & state_flags::HOLDING != 0 {
            if held_at.is_none() {
                held_at = Some(s.t_s);
                held_s = Some(s.s_m);
            }
            speed_after_hold.push(s.speed_m_s);
            if speed_after_hold.len() > 50 {
                break;
            }
            continue;
        }
        if s.seq <= 100 {
            let r = ReferenceFrame {
                seq: s.seq,
                ..ReferenceFrame::default()
            };
            server.send(&Frame::Reference(r));
            last_answered_t = Some(s.t_s);
        }
    }
    drop(server);
    let gap = held_at.expect("the robot never held") - last_answered_t.unwrap();
    assert!(gap <= 0.021 + 1e-9, "held {gap} s after the last reference");
    // Holding: the robot no longer moves along the path.
    assert!(
        speed_after_hold.iter().skip(2).all(|v| v.abs() < 1e-9),
        "{speed_after_hold:?}"
    );
    assert!(held_s.unwrap() > 0.0);
    assert!(
        driver.join().unwrap().is_err(),
        "the link closed under the driver"
    );
}

#[test]
fn every_limit_trips_and_is_reported() {
    use silc_robot::{Action, Limit};
    // The simulated teacher's push around the obstacle, against limits
    // tightened one at a time.
    let p = prepare("teach-one-obstacle", 500.0, 1);
    let base = SafetyConfig::collaborative();
    let cases = [
        (
            LimitKind::Force,
            SafetyConfig {
                force_n: Limit::abort(0.02),
                ..base
            },
        ),
        (
            LimitKind::ReferenceStep,
            // (Without a rate limit: the learner keeps to the one it has,
            // within the step limit.)
            SafetyConfig {
                reference_step_m: Limit::abort(1e-5),
                reference_rate: None,
                ..base
            },
        ),
        (
            LimitKind::Speed,
            SafetyConfig {
                speed_m_s: Limit::abort(0.08),
                ..base
            },
        ),
        (
            LimitKind::Workspace,
            SafetyConfig {
                workspace: Some(silc_robot::Workspace {
                    min_m: [0.4, -0.01, 0.0],
                    max_m: [1.0, 0.01, 0.0],
                }),
                ..base
            },
        ),
        (
            LimitKind::Deviation,
            SafetyConfig {
                deviation_m: Limit::abort(0.01),
                ..base
            },
        ),
    ];
    for (kind, config) in cases {
        let robot = Guarded::new(SimRobot::new(&p, "sim").unwrap(), config).unwrap();
        let (reports, _) = play(robot, &p);
        match &reports[0].status {
            TrialStatus::Aborted {
                reason: AbortReason::Limit(v),
            } => {
                assert_eq!(v.limit, kind, "{v}");
                assert!(v.value > v.bound, "{v}");
                assert!(v.s_m >= 0.0 && v.t_s >= 0.0, "{v}");
            }
            other => panic!("{kind:?}: {other:?}"),
        }
    }
    // Clamping instead: the trial completes and the reference stays within.
    let config = SafetyConfig {
        deviation_m: Limit::clamp(0.01),
        reference_step_m: Limit {
            value: 1e-4,
            action: Action::Clamp,
        },
        ..SafetyConfig::simulation()
    };
    let robot = Guarded::new(SimRobot::new(&p, "sim").unwrap(), config).unwrap();
    let (tx, rx) = mpsc::sync_channel(100_000);
    let mut runner = Runner::new(robot, p.controller.clone(), Pace::AsFastAsPossible);
    let report = runner.run_trial(&spec(&p, 1, &[0.0]), &mut ChannelSink::new(tx, None));
    assert_eq!(report.status, TrialStatus::Completed);
    let clamps = runner.robot().clamps();
    assert!(clamps.deviation > 0, "{clamps:?}");
    let max_ref = rx
        .try_iter()
        .filter_map(|e| match e {
            Event::Samples { samples, .. } => Some(samples),
            _ => None,
        })
        .flat_map(|s| s.iter().map(|x| x.reference_m[0].abs()).collect::<Vec<_>>())
        .fold(0.0, f64::max);
    assert!(max_ref <= 0.01 + 1e-12, "{max_ref}");
}

#[test]
fn demonstration_traces_the_teachers_path() {
    let p = built_in("teach-one-obstacle")
        .unwrap()
        .prepare(
            Method::Passive,
            RunOptions {
                iterations: Some(1),
                rate_hz: Some(500.0),
                ..RunOptions::default()
            },
        )
        .unwrap();
    let robot = Guarded::new(
        SimRobot::new(&p, "sim").unwrap(),
        SafetyConfig::simulation(),
    )
    .unwrap();
    let (reports, _) = play(robot, &p);
    let r = &reports[0];
    assert_eq!(r.status, TrialStatus::Completed);
    let traced = &r.traced.as_ref().expect("a demonstration traces")[0];
    assert!(r.profile.is_none(), "nothing is learned");
    // Around the obstacle (centre x = 0.7, s = 0.2) the person pushed the
    // robot up; before the ramp it stayed on the nominal.
    assert!(traced.at(0.2) > 0.02, "{}", traced.at(0.2));
    assert!(traced.at(0.02).abs() < 1e-3, "{}", traced.at(0.02));
}

/// A live view that reads slower than batches come gets every sample, once
/// and in order: what it could not take yet goes with the next batch.
#[test]
fn a_slow_live_view_gets_every_sample_in_order() {
    let p = prepare("teach-one-obstacle", 1000.0, 1);
    let robot = Guarded::new(
        SimRobot::new(&p, "sim").unwrap(),
        SafetyConfig::simulation(),
    )
    .unwrap();
    let (storage, stored) = mpsc::sync_channel(4096);
    let (live, read) = mpsc::sync_channel(2);
    let reader = std::thread::spawn(move || {
        let mut times = Vec::new();
        let mut batches = 0;
        for e in read {
            if let Event::Samples { samples, .. } = e {
                times.extend(samples.iter().map(|s| s.t_s));
                batches += 1;
                std::thread::sleep(Duration::from_millis(3));
            }
        }
        (times, batches)
    });
    let keeper = std::thread::spawn(move || stored.iter().count());
    let mut runner = Runner::new(robot, p.controller.clone(), Pace::AsFastAsPossible);
    let report = runner.run_trial(
        &spec(&p, 1, &[0.0]),
        &mut ChannelSink::new(storage, Some(live)),
    );
    drop(runner);
    let (times, batches) = reader.join().unwrap();
    keeper.join().unwrap();
    assert_eq!(report.live_dropped, 0);
    assert_eq!(times.len() as u64, report.samples, "every sample, once");
    assert!(times.windows(2).all(|w| w[1] > w[0]), "in order");
    // It read fewer, larger batches than were made.
    assert!((batches as u64) < report.samples / 10, "{batches} batches");
}

/// A live view that never reads loses what it cannot hold (counted);
/// storage loses none.
#[test]
fn slow_live_view_drops_and_storage_keeps_everything() {
    let p = prepare("teach-one-obstacle", 1000.0, 1);
    let robot = Guarded::new(
        SimRobot::new(&p, "sim").unwrap(),
        SafetyConfig::simulation(),
    )
    .unwrap();
    let (storage, stored) = mpsc::sync_channel(8);
    let (live, _unread) = mpsc::sync_channel(1);
    // Storage drains slowly on its own thread: the runner waits, never drops.
    let keeper = std::thread::spawn(move || {
        let mut n = 0u64;
        for e in stored {
            if let Event::Samples { samples, .. } = e {
                n += samples.len() as u64;
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        n
    });
    let mut runner = Runner::new(robot, p.controller.clone(), Pace::AsFastAsPossible);
    let report = runner.run_trial(
        &spec(&p, 1, &[0.0]),
        &mut ChannelSink::new(storage, Some(live)),
    );
    drop(runner);
    assert_eq!(report.status, TrialStatus::Completed);
    assert!(report.live_dropped > 0, "{}", report.live_dropped);
    assert!(
        report.storage_waits > 0,
        "storage was slower than the trial"
    );
    assert_eq!(keeper.join().unwrap(), report.samples);
}

#[test]
fn robot_sim_carries_a_missed_reference_on_at_its_rate_instead_of_jumping() {
    // The server answers nine states in ten, the reference moving along the
    // normal at 0.1 m/s; the simulated robot (which follows its reference
    // exactly) must neither stop at a missed one nor jump two ticks' worth
    // at the next: its velocity stays smooth.
    let p = prepare("teach-one-obstacle", 1000.0, 1);
    let listener = BridgeListener::bind("127.0.0.1:0", BridgeConfig::default()).unwrap();
    let addr = listener.local_addr().unwrap();
    let driver = common::serve_sim_robot(
        &p,
        addr,
        DriverOptions {
            max_trials: Some(1),
            ..DriverOptions::default()
        },
    );
    let mut robot = listener.accept().unwrap();
    let start = p.controller.start_offsets(p.axes);
    robot.start_trial(&spec(&p, 1, &start).plan).unwrap();
    let mut velocities = Vec::new();
    let mut reference = start[0];
    for k in 1..=600 {
        // (A machine so busy that the robot's own watchdog trips ends it
        // early: what came is judged.)
        let mut state = silc_robot::State::default();
        if robot.read_state(&mut state).is_err() {
            break;
        }
        velocities.push(state.velocity_m_s[0]);
        reference += 1e-4;
        if k % 10 != 5 {
            robot.send_reference(&mut [reference]).unwrap();
        }
    }
    robot.hold().unwrap();
    robot.end_trial(false).unwrap();
    let report = driver.join().unwrap().unwrap();
    assert!(velocities.len() >= 100, "{} states", velocities.len());
    assert!(
        report.missed >= velocities.len() as u64 / 10 - 1,
        "{report:?}"
    );
    // A jump: the velocity changing by more than half the reference's rate
    // in one tick (holding the last reference makes two at every miss).
    let jumps = velocities
        .windows(2)
        .skip(10)
        .filter(|w| (w[1] - w[0]).abs() > 0.05)
        .count();
    assert!(jumps <= 10, "{jumps} jumps in {} states", velocities.len());
}

/// A runner fenced by its robot's lease drives while the lease lasts and
/// stops, the robot holding, at a tick past it: a server that stalled
/// beyond its lease drives nothing another server may hold by now.
#[test]
fn a_runner_stops_at_a_tick_past_its_robots_lease() {
    use std::sync::Arc;
    use std::sync::atomic::AtomicU64;
    let p = prepare("teach-one-obstacle", 1000.0, 1);
    let now_ms = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_millis() as u64
    };
    let run = |until_ms: u64| {
        let robot = Guarded::new(
            SimRobot::new(&p, "sim").unwrap(),
            SafetyConfig::simulation(),
        )
        .unwrap();
        let (tx, rx) = mpsc::sync_channel(100_000);
        let mut runner = Runner::new(robot, p.controller.clone(), Pace::AsFastAsPossible)
            .with_lease(Arc::new(AtomicU64::new(until_ms)));
        let report = runner.run_trial(&spec(&p, 1, &[0.0]), &mut ChannelSink::new(tx, None));
        drop(runner);
        let kept: usize = rx
            .try_iter()
            .map(|e| match e {
                Event::Samples { samples, .. } => samples.len(),
                _ => 0,
            })
            .sum();
        (report, kept)
    };
    let (held, _) = run(now_ms() + 60_000);
    assert_eq!(held.status, TrialStatus::Completed);
    let (lapsed, kept) = run(now_ms().saturating_sub(2_500));
    let TrialStatus::Aborted {
        reason: AbortReason::LeaseLost { late_ms },
    } = lapsed.status
    else {
        panic!("{:?}", lapsed.status)
    };
    assert!((2_500..60_000).contains(&late_ms), "{late_ms}");
    assert_eq!((lapsed.samples, kept), (0, 0), "not a tick past the lease");
    assert!(
        AbortReason::LeaseLost { late_ms: 2_500 }
            .to_string()
            .contains("lease ran out 2.5 s ago"),
    );
}
