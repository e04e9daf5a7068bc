//! The bridge against a driver that behaves as docs/bridge.md says a robot
//! does: states go on after a trial ended early, heartbeats between trials,
//! a HOLD that arrives after newer states.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use silc_robot::protocol::{
    Frame, FrameReader, ReferenceFrame, StateFrame, reference_flags, state_flags,
};
use silc_robot::{
    AbortReason, BridgeConfig, BridgeListener, ChannelSink, DriverOptions, Guarded, LimitKind,
    Pace, Robot, Runner, SafetyConfig, TrialStatus,
};
use silc_sim::{Method, RunOptions, built_in};

mod common;
use common::FakeDriver;

fn teach(iterations: usize) -> silc_sim::Prepared {
    built_in("teach-one-obstacle")
        .unwrap()
        .prepare(
            Method::Silc,
            RunOptions {
                iterations: Some(iterations),
                rate_hz: Some(1000.0),
                ..RunOptions::default()
            },
        )
        .unwrap()
}

/// Answers states until the server's reference, skipping heartbeats.
fn reference(d: &mut FakeDriver) -> Option<ReferenceFrame> {
    loop {
        match d.recv() {
            Some(Frame::Reference(r)) => return Some(r),
            Some(Frame::Heartbeat { .. }) => {}
            _ => return None,
        }
    }
}

#[test]
fn states_left_in_the_socket_after_an_abort_do_not_break_the_next_trial() {
    let listener = BridgeListener::bind("127.0.0.1:0", BridgeConfig::default()).unwrap();
    let addr = listener.local_addr().unwrap();
    let fake = std::thread::spawn(move || {
        let mut d = FakeDriver::connect(addr);
        // Trial 1: a push over the force limit at state 20 ends it.
        d.accept_trial();
        for seq in 1..=20 {
            d.state(seq, if seq < 20 { 0.0 } else { 55.0 });
            if seq < 20 {
                reference(&mut d).unwrap();
            }
        }
        // As the doc says, a robot goes on: 30 states flagged HOLDING, sent
        // before it reads the server's HOLD and TRIAL_END.
        for seq in 21..=50 {
            d.send(&Frame::State(StateFrame {
                seq,
                flags: state_flags::HOLDING,
                t_s: f64::from(seq) * 1e-3,
                s_m: 20.0 * 1e-4,
                ..StateFrame::default()
            }));
        }
        // Trial 2: start, then states to the end of the path.
        loop {
            match d.recv() {
                Some(Frame::TrialStart(t)) => {
                    assert_eq!(t.trial, 2);
                    d.send(&Frame::Ready { trial: 2 });
                    break;
                }
                Some(_) => {}
                None => panic!("no second trial start"),
            }
        }
        for seq in 1..=40u32 {
            d.send(&Frame::State(StateFrame {
                seq,
                flags: if seq == 40 { state_flags::END } else { 0 },
                t_s: f64::from(seq) * 1e-3,
                s_m: f64::from(seq) * 1e-2,
                speed_m_s: 0.1,
                ..StateFrame::default()
            }));
            reference(&mut d).unwrap();
        }
        assert!(matches!(
            d.recv(),
            Some(Frame::TrialEnd {
                trial: 2,
                completed: true
            })
        ));
    });
    let robot = listener.accept().unwrap();
    let p = teach(2);
    let guarded = Guarded::new(robot, SafetyConfig::collaborative()).unwrap();
    let (tx, _rx) = mpsc::sync_channel(100_000);
    let mut sink = ChannelSink::new(tx, None);
    let mut runner = Runner::new(guarded, p.controller.clone(), Pace::AsFastAsPossible);
    let start = runner.controller().start_offsets(p.axes);
    let first = runner.run_trial(&p.trial_spec(1, &start), &mut sink);
    assert!(
        matches!(&first.status, TrialStatus::Aborted { reason: AbortReason::Limit(v) } if v.limit == LimitKind::Force),
        "{:?}",
        first.status
    );
    let start = runner.controller().start_offsets(p.axes);
    let second = runner.run_trial(&p.trial_spec(2, &start), &mut sink);
    assert_eq!(second.status, TrialStatus::Completed, "{:?}", second.status);
    assert_eq!(second.samples, 40);
    fake.join().unwrap();
}

#[test]
fn an_idle_driver_that_goes_silent_or_dies_is_found_out_within_the_link_timeout() {
    let config = BridgeConfig::default();
    let listener = BridgeListener::bind("127.0.0.1:0", config.clone()).unwrap();
    let addr = listener.local_addr().unwrap();
    let (go_silent, silent) = mpsc::channel::<()>();
    let fake = std::thread::spawn(move || {
        let mut d = FakeDriver::connect(addr);
        // Heartbeats every 20 ms for a while, then silence (a hung driver).
        let mut seq = 0;
        while silent.try_recv().is_err() {
            seq += 1;
            d.send(&Frame::Heartbeat { seq });
            std::thread::sleep(Duration::from_millis(20));
        }
        // Keeps the socket open, says nothing: the server must notice.
        std::thread::sleep(Duration::from_millis(600));
    });
    let mut robot = listener.accept().unwrap();
    let alive_until = Instant::now() + Duration::from_millis(300);
    while Instant::now() < alive_until {
        robot.check_idle().expect("heartbeats keep the link up");
        std::thread::sleep(Duration::from_millis(10));
    }
    go_silent.send(()).unwrap();
    let silent_from = Instant::now();
    let lost = loop {
        if let Err(e) = robot.check_idle() {
            break e;
        }
        assert!(
            silent_from.elapsed() < Duration::from_secs(1),
            "never noticed"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let took = silent_from.elapsed();
    assert!(
        took <= config.heartbeat + config.link_timeout + Duration::from_millis(60),
        "noticed after {took:?}"
    );
    assert!(lost.to_string().contains("no heartbeat"), "{lost}");
    assert!(!robot.connected());
    fake.join().unwrap();

    // A driver that dies: noticed at once.
    let fake = std::thread::spawn(move || drop(FakeDriver::connect(addr)));
    let mut robot = listener.accept().unwrap();
    fake.join().unwrap();
    std::thread::sleep(Duration::from_millis(20));
    assert!(robot.check_idle().is_err());
}

#[test]
fn a_hold_behind_newer_states_is_honoured_by_the_driver() {
    // The server's HOLD answers the state it last read; the robot has sent
    // newer ones since. The driver of this crate (and the doc) honours HOLD
    // whatever its seq: every state after it is flagged HOLDING, and the
    // robot no longer moves along the path.
    let tcp = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = tcp.local_addr().unwrap();
    let p = teach(1);
    let driver = common::serve_sim_robot(
        &p,
        addr,
        DriverOptions {
            max_trials: Some(1),
            ..DriverOptions::default()
        },
    );
    let mut server = common::FakeServer::start_trial(&tcp, &p.config.path.points);
    let mut after_hold = Vec::new();
    let mut held = false;
    while let Some(frame) = server.recv() {
        let Frame::State(s) = frame else { continue };
        if held {
            after_hold.push(s);
            if after_hold.len() >= 30 {
                break;
            }
            continue;
        }
        let answer = ReferenceFrame {
            seq: s.seq,
            ..ReferenceFrame::default()
        };
        if s.seq == 100 {
            // A HOLD for state 90: ten states old.
            let hold = ReferenceFrame {
                seq: 90,
                flags: reference_flags::HOLD,
                ..ReferenceFrame::default()
            };
            server.send(&Frame::Reference(hold));
            held = true;
        }
        server.send(&Frame::Reference(answer));
    }
    server.send(&Frame::TrialEnd {
        trial: 1,
        completed: false,
    });
    drop(server);
    let _ = driver.join();
    // The state the HOLD met may still be the one in flight; every later
    // one holds.
    let later = &after_hold[1..];
    assert!(
        later.iter().all(|s| s.flags & state_flags::HOLDING != 0),
        "{later:?}"
    );
    assert!(
        later.iter().skip(2).all(|s| s.speed_m_s.abs() < 1e-9),
        "still moving"
    );
}

#[test]
fn a_driver_that_sends_states_instead_of_ready_is_refused_at_the_ready_timeout() {
    // Skipping stale states has its bound: a robot that never answers
    // READY but only sends states is refused at the ready timeout, never
    // taken into a trial.
    let config = BridgeConfig {
        ready_timeout: Duration::from_millis(300),
        ..BridgeConfig::default()
    };
    let listener = BridgeListener::bind("127.0.0.1:0", config).unwrap();
    let addr = listener.local_addr().unwrap();
    let fake = std::thread::spawn(move || {
        let mut d = FakeDriver::connect(addr);
        assert!(matches!(d.recv(), Some(Frame::TrialStart(_))));
        for seq in 1..=100 {
            d.state(seq, 0.0);
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    let mut robot = listener.accept().unwrap();
    let p = teach(1);
    let spec = p.trial_spec(1, &[0.0]);
    let err = robot.start_trial(&spec.plan).unwrap_err();
    assert!(err.to_string().contains("did not reach the start"), "{err}");
    fake.join().unwrap();
}

/// A HELLO with `key`, raw: a driver of this test's own.
fn hello_with(addr: std::net::SocketAddr, key: &str, version: u8) -> Option<Frame> {
    let mut stream = std::net::TcpStream::connect(addr).unwrap();
    let mut buf = Vec::new();
    Frame::Hello(common::hello("keyed", key)).encode(&mut buf);
    buf[2] = version;
    use std::io::Write;
    stream.write_all(&buf).unwrap();
    let mut reader = FrameReader::default();
    reader
        .read(&mut stream, Instant::now() + Duration::from_secs(5))
        .ok()
        .flatten()
}

#[test]
fn a_driver_authenticates_with_the_key_and_an_old_protocol_is_refused_clearly() {
    use silc_robot::protocol::error_code;
    let config = BridgeConfig {
        key: Some("s3cret".into()),
        ..BridgeConfig::default()
    };
    let listener = BridgeListener::bind("127.0.0.1:0", config).unwrap();
    let addr = listener.local_addr().unwrap();
    let accepted = std::thread::spawn(move || listener.accept().unwrap().info().name.clone());
    // A version-1 driver reads the refusal: it comes framed as version 1.
    {
        let mut stream = std::net::TcpStream::connect(addr).unwrap();
        let mut buf = Vec::new();
        Frame::Hello(common::hello("old", "s3cret")).encode(&mut buf);
        buf[2] = 1;
        use std::io::{Read, Write};
        stream.write_all(&buf).unwrap();
        let mut reply = Vec::new();
        stream.read_to_end(&mut reply).unwrap();
        assert_eq!(&reply[..4], &[b'S', b'B', 1, 9], "{reply:?}");
        assert_eq!(
            u16::from_le_bytes([reply[8], reply[9]]),
            error_code::VERSION
        );
        let text = String::from_utf8_lossy(&reply[12..]);
        assert!(
            text.contains("protocol version 1, this server speaks 2"),
            "{text}"
        );
    }
    for (key, version, want) in [
        ("", 2, Some(error_code::REFUSED)),
        ("s3creT", 2, Some(error_code::REFUSED)),
        ("s3cret-and-more", 2, Some(error_code::REFUSED)),
        ("s3cret", 3, Some(error_code::VERSION)),
        ("s3cret", 2, None),
    ] {
        match (hello_with(addr, key, version), want) {
            (Some(Frame::Error { code, message }), Some(w)) => {
                assert_eq!(code, w, "{key:?} v{version}: {message}");
                if w == error_code::VERSION {
                    assert!(message.contains("version 3"), "{message}");
                }
            }
            (Some(Frame::Welcome(_)), None) => {}
            (other, _) => panic!("{key:?} v{version}: {other:?}"),
        }
    }
    assert_eq!(accepted.join().unwrap(), "keyed");
}

#[test]
fn a_driver_that_sends_no_hello_is_told_before_it_is_closed() {
    let config = BridgeConfig {
        handshake_timeout: Duration::from_millis(200),
        ..BridgeConfig::default()
    };
    let listener = BridgeListener::bind("127.0.0.1:0", config).unwrap();
    let addr = listener.local_addr().unwrap();
    std::thread::spawn(move || listener.accept());
    let mut stream = std::net::TcpStream::connect(addr).unwrap();
    let mut reader = FrameReader::default();
    match reader.read(&mut stream, Instant::now() + Duration::from_secs(5)) {
        Ok(Some(Frame::Error { code, message })) => {
            assert_eq!(
                code,
                silc_robot::protocol::error_code::WATCHDOG,
                "{message}"
            );
            assert!(message.contains("no hello within 0.2 s"), "{message}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_listener_off_loopback_needs_a_key() {
    let err = BridgeListener::bind("0.0.0.0:0", BridgeConfig::default()).unwrap_err();
    assert!(err.to_string().contains("needs a key"), "{err}");
    let keyed = BridgeConfig {
        key: Some("k".into()),
        ..BridgeConfig::default()
    };
    assert!(BridgeListener::bind("0.0.0.0:0", keyed).is_ok());
}

#[test]
fn the_trial_start_tells_the_robot_its_impedance_and_pace() {
    let listener = BridgeListener::bind("127.0.0.1:0", BridgeConfig::default()).unwrap();
    let addr = listener.local_addr().unwrap();
    let fake = std::thread::spawn(move || {
        let mut d = FakeDriver::connect(addr);
        match d.recv() {
            Some(Frame::TrialStart(t)) => t,
            other => panic!("{other:?}"),
        }
    });
    let mut robot = listener.accept().unwrap();
    let p = teach(1);
    let spec = p.trial_spec(1, &[0.0]);
    // Nobody answers READY: the start times out, the frame is what counts.
    let _ = std::thread::spawn(move || robot.start_trial(&spec.plan));
    let start = fake.join().unwrap();
    let m = p.config.impedance;
    assert_eq!(
        start.impedance,
        [m.mass_kg, m.damping_n_s_m, m.stiffness_n_m]
    );
    // teach-one-obstacle's trial 1 runs at 0.1 + 0.01·1 m/s.
    assert!(
        (start.speed_m_s - 0.11).abs() < 1e-12,
        "{}",
        start.speed_m_s
    );
}

#[test]
fn after_its_last_state_the_driver_waits_and_its_log_holds_every_state_it_sent() {
    // The reference of the state flagged END comes late (after the next
    // tick was due): the driver sends no state after the END one, waits
    // for the TRIAL_END, and its log (`--log`) lists exactly the states
    // the server read, in order, and the trial's end as the server said.
    let dir = std::env::temp_dir().join(format!("silc-driver-log-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("driver.log");
    let _ = std::fs::remove_file(&log);
    let tcp = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = tcp.local_addr().unwrap();
    let p = teach(1);
    let driver = common::serve_sim_robot(
        &p,
        addr,
        DriverOptions {
            max_trials: Some(1),
            log: Some(log.clone()),
            ..DriverOptions::default()
        },
    );
    let mut server = common::FakeServer::start_trial(&tcp, &p.config.path.points);
    let mut read = Vec::new();
    let mut after_end = 0;
    while let Some(frame) = server.recv() {
        let Frame::State(s) = frame else { continue };
        if read
            .last()
            .is_some_and(|l: &StateFrame| l.flags & state_flags::END != 0)
        {
            after_end += 1;
            continue;
        }
        read.push(s);
        if s.flags & state_flags::END != 0 {
            // Late: ten periods after it was due (the robot holds after 20).
            std::thread::sleep(Duration::from_millis(10));
            server.send(&Frame::Reference(ReferenceFrame {
                seq: s.seq,
                ..ReferenceFrame::default()
            }));
            server.send(&Frame::TrialEnd {
                trial: 1,
                completed: true,
            });
            // Whatever comes within a few periods more is counted.
            std::thread::sleep(Duration::from_millis(20));
            server
                .stream
                .set_read_timeout(Some(Duration::from_millis(50)))
                .unwrap();
            continue;
        }
        server.send(&Frame::Reference(ReferenceFrame {
            seq: s.seq,
            ..ReferenceFrame::default()
        }));
    }
    drop(server);
    let report = driver.join().unwrap().unwrap();
    assert!(report.missed >= 1, "the last reference came late");
    assert_eq!(after_end, 0, "states sent after the END one");
    assert_eq!(report.trials, 1);
    let text = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("connect "), "{}", lines[0]);
    assert!(lines[1].starts_with("start 1 "), "{}", lines[1]);
    let states: Vec<(u32, f64)> = lines
        .iter()
        .filter_map(|l| l.strip_prefix("state 1 "))
        .map(|r| {
            let mut it = r.split(' ');
            (
                it.next().unwrap().parse().unwrap(),
                it.next().unwrap().parse().unwrap(),
            )
        })
        .collect();
    let sent: Vec<(u32, f64)> = read.iter().map(|s| (s.seq, s.t_s)).collect();
    assert_eq!(
        states, sent,
        "the log's states are the ones the server read"
    );
    assert!(lines.iter().any(|l| l.starts_with("end 1 1 ")), "{text}");
    assert!(lines.last().unwrap().starts_with("close "), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
