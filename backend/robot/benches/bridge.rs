//! The bridge loop over loopback, the robot (the simulated robot, paced in
//! real time) in this process and the server (runner, learner, safety) in
//! another: round-trip latency and missed deadlines at 1 kHz for 60 s, then
//! the highest rate held without a miss.
//!
//! `cargo bench -p silc-robot --bench bridge`; `SILC_BENCH_SECONDS` shortens
//! the 1 kHz run.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;

use silc_learner::PlannedSpeed;
use silc_robot::{
    BridgeConfig, BridgeListener, ChannelSink, DriverOptions, DriverReport, Guarded, Pace, Robot,
    Runner, SafetyConfig, drive,
};
use silc_sim::{Method, Prepared, RunOptions, SimRobot, SpeedProfile, built_in};

/// `surface-fd0` at one constant speed so that its one trial lasts `seconds`.
fn scenario(rate_hz: f64, seconds: f64) -> Prepared {
    let mut s = built_in("surface-fd0").unwrap();
    s.speed = SpeedProfile::Planned(PlannedSpeed::Constant {
        speed_m_s: std::f64::consts::TAU / seconds,
    });
    s.prepare(
        Method::Silc,
        RunOptions {
            iterations: Some(1),
            rate_hz: Some(rate_hz),
            ..RunOptions::default()
        },
    )
    .unwrap()
}

/// The server's side: accept one driver, run its trial, exit.
fn server(seconds: f64) {
    let listener = BridgeListener::bind("127.0.0.1:0", BridgeConfig::default()).unwrap();
    println!("{}", listener.local_addr().unwrap());
    let robot = listener.accept().unwrap();
    let p = scenario(robot.info().rate_hz, seconds);
    let robot = Guarded::new(robot, SafetyConfig::simulation()).unwrap();
    let (tx, rx) = mpsc::sync_channel(4096);
    // Storage drains on its own thread, as in the server.
    let storage = std::thread::spawn(move || rx.iter().count());
    let mut runner = Runner::new(robot, p.controller.clone(), Pace::AsFastAsPossible);
    let mut spec = p.trial_spec(1, &[0.0]);
    spec.max_duration_s = seconds * 2.0 + 10.0;
    let worker = std::thread::Builder::new()
        .name("silc-rt".into())
        .spawn(move || {
            rt("server", 0);
            runner.run_trial(&spec, &mut ChannelSink::new(tx, None))
        })
        .unwrap();
    let report = worker.join().unwrap();
    storage.join().unwrap();
    eprintln!("server: {:?}, {} samples", report.status, report.samples);
}

/// How the two control threads are scheduled, per `SILC_BENCH_RT`: `none`
/// (the default: as the system places them), `pin` (both on CPU 0, where a
/// wake-up needs no inter-processor interrupt, which a virtual machine
/// makes slow), `fifo` (`SCHED_FIFO` at priority 80), or `fifo+pin`.
fn mode() -> String {
    std::env::var("SILC_BENCH_RT").unwrap_or_else(|_| "none".into())
}

fn rt(who: &str, cpu: usize) {
    let mode = mode();
    if mode.contains("pin")
        && let Err(e) = silc_robot::realtime::pin_current_thread(cpu)
    {
        eprintln!("{who}: {e}");
    }
    if mode.contains("fifo")
        && let Err(e) = silc_robot::realtime::promote_current_thread(80)
    {
        eprintln!("{who}: {e}");
    }
}

fn run(rate_hz: f64, seconds: f64) -> Result<DriverReport, String> {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .env("SILC_BENCH_SERVER", seconds.to_string())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line.trim().to_owned();
    let p = scenario(rate_hz, seconds);
    let mut robot = SimRobot::new(&p, "bench robot").unwrap();
    rt("robot", 0);
    let report = drive(
        &mut robot,
        addr.as_str(),
        DriverOptions {
            real_time: true,
            max_trials: Some(1),
            ..DriverOptions::default()
        },
    )
    .map_err(|e| e.to_string());
    child.wait().unwrap();
    report
}

/// Time the hypervisor took from this virtual machine so far (ms), from
/// the `steal` column of `/proc/stat` (0 where there is none).
fn steal_ms() -> f64 {
    std::fs::read_to_string("/proc/stat")
        .ok()
        .and_then(|s| {
            let cpu = s
                .lines()
                .next()?
                .split_whitespace()
                .nth(8)?
                .parse::<f64>()
                .ok()?;
            Some(cpu * 10.0) // USER_HZ = 100
        })
        .unwrap_or(0.0)
}

fn print(rate_hz: f64, seconds: f64, r: &DriverReport, steal: f64) {
    let q = |p| r.round_trip_quantile(p).unwrap_or(0);
    println!(
        "{rate_hz:>6.0} Hz {seconds:>4.0} s  ticks {:>6}  round trip p50 {:>4} µs  p99 {:>4} µs  max {:>6} µs  missed {:>3}  steal {steal:.0} ms",
        r.ticks,
        q(0.5),
        q(0.99),
        q(1.0),
        r.missed
    );
}

fn main() {
    if let Ok(seconds) = std::env::var("SILC_BENCH_SERVER") {
        server(seconds.parse().unwrap());
        return;
    }
    // `cargo test --benches` runs benches as tests: keep that short.
    let quick = std::env::args().any(|a| a == "--test" || a == "--list");
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let seconds: f64 = std::env::var("SILC_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(if quick { 1.0 } else { 60.0 });
    println!(
        "bridge loop over loopback, robot and server in two processes (scheduling: {})",
        mode()
    );
    // A run the server ended (a stall past its 100 ms watchdog) counts as
    // missed throughout.
    let timed = |rate: f64, seconds: f64| -> u64 {
        let before = steal_ms();
        match run(rate, seconds) {
            Ok(r) => {
                print(rate, seconds, &r, steal_ms() - before);
                r.missed
            }
            Err(e) => {
                println!(
                    "{rate:>6.0} Hz {seconds:>4.0} s  ended: {e}  steal {:.0} ms",
                    steal_ms() - before
                );
                u64::MAX
            }
        }
    };
    timed(1000.0, seconds);
    if quick {
        return;
    }
    let mut best = 0.0;
    for rate in [1000.0, 2000.0, 4000.0, 8000.0] {
        if timed(rate, 5.0) == 0 {
            best = rate;
        }
    }
    println!("highest rate held for 5 s without a miss: {best} Hz");
}
