//! The robot side of the bridge: serves any local [`Robot`] (the simulated
//! robot or arm in `silc robot-sim`) to a silc server. It keeps the clock,
//! sends a state each tick, applies the reference that answers it, and
//! holds when no reference came for the server's hold time (20 ms).

use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use silc_learner::PathSpec;

use crate::adapter::{MAX_AXES, Robot, State, TrialPlan};
use crate::error::RobotError;
use crate::protocol::{
    Frame, FrameReader, Hello, ReadError, StateFrame, TrialStart, Welcome, error_code,
    reference_flags, state_flags, write_frame,
};

/// How long a lockstep tick waits for its reference.
const LOCKSTEP_WAIT: Duration = Duration::from_secs(1);

/// How the driver runs.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverOptions {
    /// Tick at the robot's rate in real time (`true`), or as soon as each
    /// reference arrives (lockstep, for tests of simulated robots).
    pub real_time: bool,
    /// Stop after this many trials (`None`: until the server goes away).
    pub max_trials: Option<u32>,
    /// Keep trying to connect for this long.
    pub connect_timeout: Duration,
    /// The key to authenticate with (the server's token), if it has one.
    pub key: String,
    /// A file the driver appends what it sent and saw to, a line each
    /// (see [`DriverLog`]): what a checker compares with what the server
    /// stored.
    pub log: Option<std::path::PathBuf>,
}

impl Default for DriverOptions {
    fn default() -> Self {
        Self {
            real_time: true,
            max_trials: None,
            connect_timeout: Duration::from_secs(10),
            key: String::new(),
            log: None,
        }
    }
}

/// The driver's own record, a line per event, written as it happens (no
/// buffer: what was written survives the driver being killed):
///
/// - `connect WALL` — connected to the server (`WALL`: Unix time, s);
/// - `start TRIAL WALL` — the server started trial `TRIAL` (the session's
///   trial number);
/// - `state TRIAL SEQ T_S` — a state sent (its `t_s` as Rust prints an
///   `f64`: exactly the number sent);
/// - `end TRIAL COMPLETED WALL` — the server ended the trial (`1`
///   completed, `0` not);
/// - `close WALL WHY` — the driver stopped serving (`ok` or the error).
#[derive(Debug, Default)]
pub struct DriverLog {
    file: Option<std::fs::File>,
}

impl DriverLog {
    /// Appends to `path` (created if missing); none: a log that writes
    /// nothing.
    ///
    /// # Errors
    /// The file cannot be opened.
    pub fn open(path: Option<&std::path::Path>) -> std::io::Result<Self> {
        let file = match path {
            Some(p) => Some(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(p)?,
            ),
            None => None,
        };
        Ok(Self { file })
    }

    fn line(&mut self, text: std::fmt::Arguments<'_>) {
        use std::io::Write;
        if let Some(f) = &mut self.file {
            // A log that cannot be written is not a reason to stop a robot.
            let _ = f.write_all(format!("{text}\n").as_bytes());
        }
    }

    fn wall() -> f64 {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64())
    }
}

/// What the driver saw.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DriverReport {
    pub trials: u32,
    pub ticks: u64,
    /// Round trip per answered tick, state sent to reference received (µs).
    pub round_trip_us: Vec<u32>,
    /// Ticks whose reference had not arrived by the next tick.
    pub missed: u64,
    /// Times the watchdog made the robot hold.
    pub holds: u64,
}

impl DriverReport {
    /// The `q`-quantile of the round trips (µs).
    pub fn round_trip_quantile(&self, q: f64) -> Option<u32> {
        if self.round_trip_us.is_empty() {
            return None;
        }
        let mut v = self.round_trip_us.clone();
        v.sort_unstable();
        let i = ((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
        Some(v[i])
    }
}

/// Why the driver stopped.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("cannot connect: {0}")]
    Connect(String),
    #[error("link lost: {0}")]
    LinkLost(String),
    #[error("protocol error: {0}")]
    Protocol(String),
    #[error("server error {code}: {message}")]
    Server { code: u16, message: String },
}

struct Link {
    stream: TcpStream,
    reader: FrameReader,
    scratch: Vec<u8>,
    log: DriverLog,
}

impl Link {
    fn send(&mut self, frame: &Frame) -> Result<(), DriverError> {
        write_frame(&mut self.stream, frame, &mut self.scratch)
            .map_err(|e| DriverError::LinkLost(e.to_string()))
    }

    fn receive(&mut self, deadline: Instant) -> Result<Option<Frame>, DriverError> {
        match self.reader.read(&mut self.stream, deadline) {
            Ok(Some(Frame::Error { code, message })) => Err(DriverError::Server { code, message }),
            Ok(f) => Ok(f),
            Err(ReadError::Protocol(e)) => {
                let _ = self.send(&Frame::Error {
                    code: e.code(),
                    message: e.to_string(),
                });
                let _ = self.stream.shutdown(std::net::Shutdown::Both);
                Err(DriverError::Protocol(e.to_string()))
            }
            Err(e) => Err(DriverError::LinkLost(e.to_string())),
        }
    }
}

/// Connects to the server at `addr` and serves `robot` until the server
/// goes away or `max_trials` are done. Whatever ends it, the robot is left
/// holding.
///
/// # Errors
/// The server cannot be reached, the link broke, or the server broke the
/// protocol.
pub fn drive<R: Robot>(
    robot: &mut R,
    addr: impl ToSocketAddrs + Clone,
    options: DriverOptions,
) -> Result<DriverReport, DriverError> {
    let mut report = DriverReport::default();
    let mut log = DriverLog::open(options.log.as_deref())
        .map_err(|e| DriverError::Connect(format!("the driver's log: {e}")))?;
    let result = serve(robot, addr, options, &mut report, &mut log);
    if result.is_err() {
        let _ = robot.hold();
    }
    let why = result
        .as_ref()
        .err()
        .map_or("ok".to_owned(), ToString::to_string);
    log.line(format_args!(
        "close {} {}",
        DriverLog::wall(),
        why.replace('\n', " ")
    ));
    result.map(|()| report)
}

fn connect(addr: impl ToSocketAddrs + Clone, timeout: Duration) -> Result<TcpStream, DriverError> {
    let until = Instant::now() + timeout;
    loop {
        match TcpStream::connect(addr.clone()) {
            Ok(s) => return Ok(s),
            Err(e) if Instant::now() >= until => return Err(DriverError::Connect(e.to_string())),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

fn serve<R: Robot>(
    robot: &mut R,
    addr: impl ToSocketAddrs + Clone,
    options: DriverOptions,
    report: &mut DriverReport,
    log: &mut DriverLog,
) -> Result<(), DriverError> {
    let stream = connect(addr, options.connect_timeout)?;
    stream
        .set_nodelay(true)
        .map_err(|e| DriverError::Connect(e.to_string()))?;
    let mut link = Link {
        stream,
        reader: FrameReader::default(),
        scratch: Vec::with_capacity(256),
        log: std::mem::take(log),
    };
    link.log.line(format_args!("connect {}", DriverLog::wall()));
    let result = serve_link(robot, &mut link, &options, report);
    *log = std::mem::take(&mut link.log);
    result
}

fn serve_link<R: Robot>(
    robot: &mut R,
    link: &mut Link,
    options: &DriverOptions,
    report: &mut DriverReport,
) -> Result<(), DriverError> {
    let info = robot.info().clone();
    let w = info.limits.workspace;
    link.send(&Frame::Hello(Hello {
        axes: info.axes as u8,
        dims: info.axes as u8 + 1,
        rate_hz: info.rate_hz,
        max_force_n: info.limits.max_force_n,
        max_speed_m_s: info.limits.max_speed_m_s,
        workspace_min_m: w.min_m,
        workspace_max_m: w.max_m,
        name: info.name.clone(),
        key: options.key.clone(),
    }))?;
    let welcome = match link.receive(Instant::now() + Duration::from_secs(5))? {
        Some(Frame::Welcome(w)) => w,
        other => {
            return Err(DriverError::Protocol(format!(
                "expected welcome, got {other:?}"
            )));
        }
    };
    let heartbeat = Duration::from_micros(u64::from(welcome.heartbeat_us.max(1000)));
    let mut beat = 0u32;
    loop {
        if options.max_trials.is_some_and(|m| report.trials >= m) {
            return Ok(());
        }
        match link.receive(Instant::now() + heartbeat) {
            Ok(None) => {
                beat = beat.wrapping_add(1);
                link.send(&Frame::Heartbeat { seq: beat })?;
            }
            Ok(Some(Frame::TrialStart(start))) => {
                link.log
                    .line(format_args!("start {} {}", start.trial, DriverLog::wall()));
                let plan = plan_of(&start);
                if let Err(e) = robot.start_trial(&plan) {
                    link.send(&Frame::Error {
                        code: error_code::REFUSED,
                        message: e.to_string(),
                    })?;
                    continue;
                }
                link.send(&Frame::Ready { trial: start.trial })?;
                run_trial(
                    robot,
                    link,
                    &welcome,
                    options,
                    (start.trial, start.start_offsets_m),
                    report,
                )?;
                report.trials += 1;
            }
            Ok(Some(Frame::Heartbeat { .. } | Frame::TrialEnd { .. })) => {}
            Ok(Some(other)) => {
                return Err(DriverError::Protocol(format!(
                    "unexpected frame kind {} outside a trial",
                    other.kind()
                )));
            }
            // The server closing between trials is the normal end.
            Err(DriverError::LinkLost(_)) if report.trials > 0 => return Ok(()),
            Err(e) => return Err(e),
        }
    }
}

fn plan_of(start: &TrialStart) -> TrialPlan {
    TrialPlan {
        trial: start.trial,
        path: PathSpec {
            points: start
                .points
                .iter()
                .map(|p| p[..start.dims as usize].to_vec())
                .collect(),
        },
        start_offsets: start.start_offsets_m,
        speed_m_s: (start.speed_m_s > 0.0).then_some(start.speed_m_s),
        impedance: Some(silc_learner::Impedance {
            mass_kg: start.impedance[0],
            damping_n_s_m: start.impedance[1],
            stiffness_n_m: start.impedance[2],
        }),
    }
}

fn state_frame(seq: u32, s: &State, holding: bool) -> StateFrame {
    let mut flags = 0;
    if s.at_end {
        flags |= state_flags::END;
    }
    if holding {
        flags |= state_flags::HOLDING;
    }
    if s.target_m.is_some() {
        flags |= state_flags::TARGET;
    }
    StateFrame {
        seq,
        flags,
        t_s: s.t_s,
        s_m: s.s_m,
        speed_m_s: s.speed_m_s,
        position_m: s.position_m,
        velocity_m_s: s.velocity_m_s,
        force_n: s.force_n,
        target_m: s.target_m.unwrap_or([0.0; MAX_AXES]),
    }
}

/// Periods a missed reference is extrapolated for (then it stands still).
const EXTRAPOLATE_TICKS: u32 = 5;

fn run_trial<R: Robot>(
    robot: &mut R,
    link: &mut Link,
    welcome: &Welcome,
    options: &DriverOptions,
    (number, start_offsets): (u32, [f64; MAX_AXES]),
    report: &mut DriverReport,
) -> Result<(), DriverError> {
    let period = Duration::from_secs_f64(1.0 / robot.info().rate_hz);
    let mut trial = TrialLoop::new(robot.info().axes, period, welcome, start_offsets);
    let mut next_tick = Instant::now();
    let mut state = State::default();
    loop {
        if options.real_time && Instant::now() > next_tick + period {
            // Woken late: start the schedule again from now.
            next_tick = Instant::now();
        }
        match robot.read_state(&mut state) {
            Ok(()) => {}
            Err(e) => {
                let _ = robot.hold();
                link.send(&Frame::Error {
                    code: error_code::FAULT,
                    message: e.to_string(),
                })?;
                return Err(fault(e));
            }
        }
        trial.seq += 1;
        // Logged before it is sent: a driver killed between the two has
        // logged a state the server may not have, never the other way.
        link.log
            .line(format_args!("state {number} {} {:?}", trial.seq, state.t_s));
        // Timed from before the send: on one CPU the server may answer
        // before the send returns.
        let sent = Instant::now();
        link.send(&Frame::State(state_frame(trial.seq, &state, trial.holding)))?;
        report.ticks += 1;
        // Wait for the answer until the next tick (real time), or up to a
        // second (lockstep: a simulated robot's time stands still meanwhile).
        let deadline = if options.real_time {
            next_tick + period
        } else {
            sent + LOCKSTEP_WAIT
        };
        let answered = match trial.answer(robot, link, deadline, sent, report)? {
            Answer::Reference => true,
            Answer::Missed => false,
            Answer::Ended { completed } => {
                link.log.line(format_args!(
                    "end {number} {} {}",
                    u8::from(completed),
                    DriverLog::wall()
                ));
                let _ = robot.hold();
                robot.end_trial(completed).map_err(fault)?;
                return Ok(());
            }
        };
        trial.keep_on(robot, answered, report)?;
        // The physics goes on, with the last reference.
        let mut command = trial.reference;
        robot
            .send_reference(&mut command[..trial.axes])
            .map_err(fault)?;
        // The state flagged END was the trial's last: its reference, if
        // it missed its tick, and the TRIAL_END are waited for, no state
        // sent after it.
        if state.at_end {
            return wait_for_trial_end(robot, link, number);
        }
        if options.real_time {
            next_tick = sleep_until(next_tick + period);
        }
    }
}

fn fault(e: RobotError) -> DriverError {
    DriverError::Protocol(format!("the robot failed: {e}"))
}

/// What came for a state within its deadline.
enum Answer {
    /// Its reference (or a hold).
    Reference,
    /// Nothing in time.
    Missed,
    /// The server ended the trial (`completed`: at the path's end).
    Ended { completed: bool },
}

/// The driver's side of a trial: the reference it commands, and the
/// watchdog that holds the robot when the server falls silent.
struct TrialLoop {
    axes: usize,
    /// The watchdog counts ticks without a reference, so a robot that
    /// itself ran late does not blame the server for it.
    hold_ticks: u32,
    hold_after: Duration,
    unanswered: u32,
    /// The reference commanded, the last one received, and its rate per
    /// tick (for the ticks a reference misses).
    reference: [f64; MAX_AXES],
    received: [f64; MAX_AXES],
    step: [f64; MAX_AXES],
    holding: bool,
    seq: u32,
}

impl TrialLoop {
    /// The reference until the first one comes: the start (a robot at rest
    /// there).
    fn new(
        axes: usize,
        period: Duration,
        welcome: &Welcome,
        start_offsets: [f64; MAX_AXES],
    ) -> Self {
        let hold_after = Duration::from_micros(u64::from(welcome.hold_after_us));
        let hold_ticks = (hold_after.as_secs_f64() / period.as_secs_f64())
            .ceil()
            .max(1.0) as u32;
        Self {
            axes,
            hold_ticks,
            hold_after,
            unanswered: 0,
            reference: start_offsets,
            received: start_offsets,
            step: [0.0; MAX_AXES],
            holding: false,
            seq: 0,
        }
    }

    /// Reads the link until the reference for this tick's state comes, the
    /// trial ends, or `deadline` passes.
    fn answer<R: Robot>(
        &mut self,
        robot: &mut R,
        link: &mut Link,
        deadline: Instant,
        sent: Instant,
        report: &mut DriverReport,
    ) -> Result<Answer, DriverError> {
        loop {
            match link.receive(deadline)? {
                // HOLD is honoured whatever its seq: stop where it is.
                Some(Frame::Reference(r)) if r.flags & reference_flags::HOLD != 0 => {
                    self.holding = true;
                    robot.hold().map_err(fault)?;
                    if r.seq == self.seq {
                        return Ok(Answer::Reference);
                    }
                }
                Some(Frame::Reference(r)) if r.seq == self.seq => {
                    report
                        .round_trip_us
                        .push(u32::try_from(sent.elapsed().as_micros()).unwrap_or(u32::MAX));
                    if !self.holding {
                        // Its rate over the ticks since the last one came.
                        let ticks = f64::from(self.unanswered + 1);
                        for i in 0..self.axes {
                            self.step[i] = (r.offsets_m[i] - self.received[i]) / ticks;
                            self.received[i] = r.offsets_m[i];
                            self.reference[i] = r.offsets_m[i];
                        }
                    }
                    return Ok(Answer::Reference);
                }
                Some(Frame::Reference(r)) if r.seq < self.seq => {} // late: superseded
                Some(Frame::Reference(r)) => {
                    return Err(DriverError::Protocol(format!(
                        "a reference for state {}, which was not sent yet (the last was {})",
                        r.seq, self.seq
                    )));
                }
                Some(Frame::TrialEnd { completed, .. }) => {
                    return Ok(Answer::Ended { completed });
                }
                Some(Frame::Heartbeat { .. }) => {}
                Some(other) => {
                    return Err(DriverError::Protocol(format!(
                        "unexpected frame kind {} during a trial",
                        other.kind()
                    )));
                }
                None => return Ok(Answer::Missed),
            }
        }
    }

    /// After a tick's wait: a missed reference is extrapolated at its rate
    /// for a few ticks (as FCI does a motion generator's), so that the
    /// robot neither stops dead nor jumps when the next one comes; too many
    /// missed and the robot holds.
    fn keep_on<R: Robot>(
        &mut self,
        robot: &mut R,
        answered: bool,
        report: &mut DriverReport,
    ) -> Result<(), DriverError> {
        if answered {
            self.unanswered = 0;
        } else {
            report.missed += 1;
            self.unanswered += 1;
            if !self.holding && self.unanswered <= EXTRAPOLATE_TICKS {
                for i in 0..self.axes {
                    self.reference[i] += self.step[i];
                }
            }
        }
        if !self.holding && self.unanswered >= self.hold_ticks {
            self.holding = true;
            report.holds += 1;
            tracing::warn!(
                "no reference for {} ticks ({:?}): holding",
                self.unanswered,
                self.hold_after
            );
            robot.hold().map_err(fault)?;
        }
        Ok(())
    }
}

/// At the path's end: waits (up to a second) for the server to close the
/// trial.
fn wait_for_trial_end<R: Robot>(
    robot: &mut R,
    link: &mut Link,
    number: u32,
) -> Result<(), DriverError> {
    let until = Instant::now() + Duration::from_secs(1);
    loop {
        match link.receive(until)? {
            Some(Frame::TrialEnd { completed, .. }) => {
                link.log.line(format_args!(
                    "end {number} {} {}",
                    u8::from(completed),
                    DriverLog::wall()
                ));
                robot.end_trial(completed).map_err(fault)?;
                return Ok(());
            }
            Some(Frame::Heartbeat { .. } | Frame::Reference(_)) => {}
            Some(other) => {
                return Err(DriverError::Protocol(format!(
                    "unexpected frame kind {} after the last state",
                    other.kind()
                )));
            }
            None => {
                robot.end_trial(false).map_err(fault)?;
                return Ok(());
            }
        }
    }
}

/// Sleeps until `next_tick` (the last 150 µs spinning), which it returns;
/// already past, the schedule starts again from now.
fn sleep_until(next_tick: Instant) -> Instant {
    let now = Instant::now();
    if next_tick <= now {
        return now;
    }
    if let Some(sleep) = (next_tick - now).checked_sub(Duration::from_micros(150)) {
        std::thread::sleep(sleep);
    }
    while Instant::now() < next_tick {
        std::hint::spin_loop();
    }
    next_tick
}
