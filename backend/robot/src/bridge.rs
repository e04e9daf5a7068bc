//! The server side of the robot bridge: a [`Robot`] whose driver is a
//! separate program (a ROS 2 node, a vendor-SDK script, `silc robot-sim`)
//! connected over TCP. The robot keeps the clock; this side answers each
//! state with a reference and ends the trial as link lost when no state
//! came for the link timeout (100 ms by default).

use std::io::Write;
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use silc_learner::NominalPath;

use crate::adapter::{Clock, MAX_AXES, Robot, RobotInfo, RobotLimits, State, TrialPlan, Workspace};
use crate::error::RobotError;
use crate::protocol::{
    Frame, FrameReader, ProtocolError, ReadError, ReferenceFrame, TrialStart, VERSION, Welcome,
    error_code, reference_flags, state_flags, write_frame,
};

/// The bridge's timing.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeConfig {
    /// The robot holds when no reference came for this long.
    pub hold_after: Duration,
    /// A trial ends as link lost when no state came for this long.
    pub link_timeout: Duration,
    /// The robot sends a heartbeat at least this often outside trials.
    pub heartbeat: Duration,
    /// How long the driver has to introduce itself once connected.
    pub handshake_timeout: Duration,
    /// How long the robot may take to reach the start pose.
    pub ready_timeout: Duration,
    /// The key a driver must give in HELLO (the server's token); `None`:
    /// any driver (a listener on loopback only).
    pub key: Option<String>,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            hold_after: Duration::from_millis(20),
            link_timeout: Duration::from_millis(100),
            heartbeat: Duration::from_millis(50),
            handshake_timeout: Duration::from_secs(5),
            ready_timeout: Duration::from_secs(30),
            key: None,
        }
    }
}

/// Listens for robot drivers.
#[derive(Debug)]
pub struct BridgeListener {
    listener: TcpListener,
    config: BridgeConfig,
}

impl BridgeListener {
    /// Binds `addr` (`host:port`; port 0 picks a free one).
    ///
    /// # Errors
    /// The address cannot be bound.
    /// Off loopback, anyone on the network could drive the robot: such a
    /// listener needs a key (the server's token), which every driver must
    /// give in its HELLO.
    ///
    /// # Errors
    /// The address cannot be bound, or is not loopback and no key is set.
    pub fn bind(addr: impl ToSocketAddrs, config: BridgeConfig) -> std::io::Result<Self> {
        let addrs: Vec<SocketAddr> = addr.to_socket_addrs()?.collect();
        if config.key.is_none() && !addrs.iter().all(|a| a.ip().is_loopback()) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::PermissionDenied,
                "not a loopback address: a bridge reachable from the network needs a key (the server's --token, which drivers give in HELLO)",
            ));
        }
        Ok(Self {
            listener: TcpListener::bind(&addrs[..])?,
            config,
        })
    }

    /// The bound address.
    ///
    /// # Errors
    /// As the socket's.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Waits for one driver and completes its handshake. A driver that
    /// fails the handshake is logged and dropped, and the wait goes on.
    ///
    /// # Errors
    /// The listener failed.
    pub fn accept(&self) -> Result<BridgeRobot, RobotError> {
        loop {
            let (stream, peer) = self
                .listener
                .accept()
                .map_err(|e| RobotError::LinkLost(format!("accept failed: {e}")))?;
            match BridgeRobot::handshake(stream, peer, self.config.clone()) {
                Ok(robot) => return Ok(robot),
                Err(e) => tracing::warn!(%peer, "robot driver refused: {e}"),
            }
        }
    }
}

/// A robot behind the bridge.
#[derive(Debug)]
pub struct BridgeRobot {
    stream: Option<TcpStream>,
    closed_because: String,
    peer: SocketAddr,
    reader: FrameReader,
    scratch: Vec<u8>,
    info: RobotInfo,
    config: BridgeConfig,
    path: Option<NominalPath>,
    trial: u32,
    last_seq: Option<u32>,
    last_state: State,
    /// When the driver was last heard from (any frame).
    last_heard: Instant,
}

impl BridgeRobot {
    fn handshake(
        mut stream: TcpStream,
        peer: SocketAddr,
        config: BridgeConfig,
    ) -> Result<Self, RobotError> {
        stream
            .set_nodelay(true)
            .map_err(|e| RobotError::LinkLost(e.to_string()))?;
        let mut reader = FrameReader::default();
        let mut scratch = Vec::new();
        let deadline = Instant::now() + config.handshake_timeout;
        let hello = match reader.read(&mut stream, deadline) {
            Ok(Some(Frame::Hello(h))) => h,
            Ok(Some(other)) => {
                return Err(refuse(
                    &mut stream,
                    error_code::OUT_OF_ORDER,
                    format!("expected hello first, got frame kind {}", other.kind()),
                ));
            }
            Ok(None) => {
                // Said to the driver too: it may be waiting for something.
                return Err(refuse(
                    &mut stream,
                    error_code::WATCHDOG,
                    format!(
                        "no hello within {} s of connecting",
                        config.handshake_timeout.as_secs_f64()
                    ),
                ));
            }
            Err(ReadError::Protocol(e @ ProtocolError::Version(v)))
                if (1..VERSION).contains(&v) =>
            {
                // In the driver's own version, which it reads.
                return Err(refuse_as(&mut stream, v, e.code(), e.to_string()));
            }
            Err(ReadError::Protocol(e)) => {
                return Err(refuse(&mut stream, e.code(), e.to_string()));
            }
            Err(e) => return Err(RobotError::LinkLost(e.to_string())),
        };
        if let Some(key) = &config.key
            && !same_key(key.as_bytes(), hello.key.as_bytes())
        {
            return Err(refuse(
                &mut stream,
                error_code::REFUSED,
                "wrong or missing key: give the server's token in HELLO".into(),
            ));
        }
        let welcome = Frame::Welcome(Welcome {
            hold_after_us: micros(config.hold_after),
            link_timeout_us: micros(config.link_timeout),
            heartbeat_us: micros(config.heartbeat),
        });
        write_frame(&mut stream, &welcome, &mut scratch)
            .map_err(|e| RobotError::LinkLost(e.to_string()))?;
        tracing::info!(%peer, name = %hello.name, axes = hello.axes, rate_hz = hello.rate_hz, "robot driver said hello");
        Ok(Self {
            stream: Some(stream),
            closed_because: String::new(),
            peer,
            reader,
            scratch,
            info: RobotInfo {
                name: hello.name,
                kind: "bridge".into(),
                axes: usize::from(hello.axes),
                rate_hz: hello.rate_hz,
                limits: RobotLimits {
                    max_force_n: hello.max_force_n,
                    max_speed_m_s: hello.max_speed_m_s,
                    workspace: Workspace {
                        min_m: hello.workspace_min_m,
                        max_m: hello.workspace_max_m,
                    },
                },
                clock: Clock::Robot,
                simulated: false,
            },
            config,
            path: None,
            trial: 0,
            last_seq: None,
            last_state: State::default(),
            last_heard: Instant::now(),
        })
    }

    /// Between trials: reads what the driver sent (heartbeats; the states
    /// a holding robot goes on sending after a trial ended early) and
    /// closes the link when the driver has been silent for the link
    /// timeout, or broke the protocol. Call it often while idle.
    ///
    /// # Errors
    /// The link is down: the driver died, went silent or misbehaved.
    pub fn check_idle(&mut self) -> Result<(), RobotError> {
        loop {
            match self.receive(Instant::now())? {
                Some(Frame::Heartbeat { .. } | Frame::State(_)) => {}
                Some(Frame::Error { message, .. }) => {
                    let reason =
                        self.close(error_code::FAULT, format!("the robot reports: {message}"));
                    return Err(RobotError::Fault(reason));
                }
                Some(other) => {
                    return Err(self.protocol_error(
                        error_code::OUT_OF_ORDER,
                        format!("unexpected frame kind {} between trials", other.kind()),
                    ));
                }
                None => break,
            }
        }
        let silent = self.last_heard.elapsed();
        // Heartbeats come every `heartbeat`; allow the link timeout past one.
        if silent > self.config.heartbeat + self.config.link_timeout {
            let reason = self.close(
                error_code::WATCHDOG,
                format!("no heartbeat for {} ms", silent.as_millis()),
            );
            return Err(RobotError::LinkLost(reason));
        }
        Ok(())
    }

    /// Turns this driver away (another one drives the robot): it is told
    /// why, and the link closes.
    pub fn refuse(mut self, message: &str) {
        self.close(error_code::REFUSED, message.to_owned());
    }

    /// The driver's address.
    pub fn peer(&self) -> SocketAddr {
        self.peer
    }

    /// Whether the link is up.
    pub fn connected(&self) -> bool {
        self.stream.is_some()
    }

    /// Closes the link for `reason`, telling the driver when the link still
    /// works, and logs it.
    fn close(&mut self, code: u16, reason: String) -> String {
        if let Some(mut s) = self.stream.take() {
            tracing::warn!(peer = %self.peer, "closing the robot link: {reason}");
            let _ = write_frame(
                &mut s,
                &Frame::Error {
                    code,
                    message: reason.clone(),
                },
                &mut self.scratch,
            );
            let _ = s.flush();
            let _ = s.shutdown(Shutdown::Both);
            self.closed_because.clone_from(&reason);
        }
        reason
    }

    fn stream(&mut self) -> Result<&mut TcpStream, RobotError> {
        match self.stream.as_mut() {
            Some(s) => Ok(s),
            None => Err(RobotError::LinkLost(format!(
                "the link is closed ({})",
                self.closed_because
            ))),
        }
    }

    fn send(&mut self, frame: &Frame) -> Result<(), RobotError> {
        let mut scratch = std::mem::take(&mut self.scratch);
        let result = write_frame(self.stream()?, frame, &mut scratch);
        self.scratch = scratch;
        result.map_err(|e| {
            let reason = self.close(error_code::MALFORMED, format!("write failed: {e}"));
            RobotError::LinkLost(reason)
        })
    }

    /// The next frame before `deadline`, or the error that closed the link.
    fn receive(&mut self, deadline: Instant) -> Result<Option<Frame>, RobotError> {
        let mut reader = std::mem::take(&mut self.reader);
        let result = reader.read(self.stream()?, deadline);
        self.reader = reader;
        match result {
            Ok(frame) => {
                if frame.is_some() {
                    self.last_heard = Instant::now();
                }
                Ok(frame)
            }
            Err(ReadError::Protocol(e)) => {
                let reason = self.close(e.code(), e.to_string());
                Err(RobotError::Protocol(reason))
            }
            Err(e) => {
                let reason = self.close(error_code::MALFORMED, e.to_string());
                Err(RobotError::LinkLost(reason))
            }
        }
    }

    fn protocol_error(&mut self, code: u16, message: String) -> RobotError {
        RobotError::Protocol(self.close(code, message))
    }
}

/// Compares two keys in time independent of where they differ.
fn same_key(a: &[u8], b: &[u8]) -> bool {
    let mut diff = u8::from(a.len() != b.len());
    for i in 0..a.len().max(b.len()) {
        diff |= a.get(i).copied().unwrap_or(0) ^ b.get(i).copied().unwrap_or(0);
    }
    diff == 0
}

fn micros(d: Duration) -> u32 {
    u32::try_from(d.as_micros()).unwrap_or(u32::MAX)
}

fn refuse(stream: &mut TcpStream, code: u16, message: String) -> RobotError {
    refuse_as(stream, VERSION, code, message)
}

/// Sends ERROR framed as protocol `version` (best effort) and closes.
fn refuse_as(stream: &mut TcpStream, version: u8, code: u16, message: String) -> RobotError {
    let mut frame = Vec::new();
    Frame::Error {
        code,
        message: message.clone(),
    }
    .encode_as(version, &mut frame);
    let _ = stream.write_all(&frame);
    let _ = stream.shutdown(Shutdown::Both);
    RobotError::Protocol(message)
}

impl Robot for BridgeRobot {
    fn info(&self) -> &RobotInfo {
        &self.info
    }

    fn start_trial(&mut self, plan: &TrialPlan) -> Result<(), RobotError> {
        let (path, impedance) = plan.path_and_impedance(self.info.axes)?;
        if path.points().len() > crate::protocol::MAX_POINTS {
            return Err(RobotError::invalid(
                "path.points",
                format!(
                    "at most {} points over the bridge",
                    crate::protocol::MAX_POINTS
                ),
            ));
        }
        let frame = Frame::TrialStart(TrialStart {
            trial: plan.trial,
            axes: self.info.axes as u8,
            dims: path.dims() as u8,
            speed_m_s: plan.speed_m_s.unwrap_or(0.0),
            start_offsets_m: plan.start_offsets,
            impedance: [
                impedance.mass_kg,
                impedance.damping_n_s_m,
                impedance.stiffness_n_m,
            ],
            points: path.points().iter().map(|p| [p.x, p.y, p.z]).collect(),
        });
        self.path = Some(path);
        self.trial = plan.trial;
        self.last_seq = None;
        self.last_state = State::default();
        self.send(&frame)?;
        let deadline = Instant::now() + self.config.ready_timeout;
        loop {
            match self.receive(deadline)? {
                Some(Frame::Ready { trial }) if trial == plan.trial => return Ok(()),
                // What a robot sent before it read TRIAL_START: heartbeats,
                // and the states a holding robot goes on sending after the
                // trial before ended early. Stale: skipped.
                Some(Frame::Heartbeat { .. } | Frame::State(_)) => {}
                Some(Frame::Error { code, message }) => {
                    return Err(if code == error_code::REFUSED {
                        RobotError::invalid(
                            "trial",
                            format!("the robot refused the trial: {message}"),
                        )
                    } else {
                        RobotError::Fault(message)
                    });
                }
                Some(other) => {
                    return Err(self.protocol_error(
                        error_code::OUT_OF_ORDER,
                        format!(
                            "expected ready for trial {}, got frame kind {}",
                            plan.trial,
                            other.kind()
                        ),
                    ));
                }
                None => {
                    return Err(RobotError::LinkLost(format!(
                        "the robot did not reach the start within {:?}",
                        self.config.ready_timeout
                    )));
                }
            }
        }
    }

    fn read_state(&mut self, out: &mut State) -> Result<(), RobotError> {
        let deadline = Instant::now() + self.config.link_timeout;
        loop {
            let frame = match self.receive(deadline)? {
                Some(f) => f,
                None => {
                    let reason = self.close(
                        error_code::WATCHDOG,
                        format!("no state for {} ms", self.config.link_timeout.as_millis()),
                    );
                    return Err(RobotError::LinkLost(reason));
                }
            };
            match frame {
                Frame::State(s) => {
                    if self.last_seq.is_some_and(|last| s.seq <= last) {
                        return Err(self.protocol_error(
                            error_code::OUT_OF_ORDER,
                            format!("state {} after state {}", s.seq, self.last_seq.unwrap_or(0)),
                        ));
                    }
                    let had_previous = self.last_seq.is_some();
                    self.last_seq = Some(s.seq);
                    let n = self.info.axes;
                    let mut state = State {
                        t_s: s.t_s,
                        s_m: s.s_m,
                        speed_m_s: s.speed_m_s,
                        at_end: s.flags & state_flags::END != 0,
                        ..State::default()
                    };
                    state.position_m[..n].copy_from_slice(&s.position_m[..n]);
                    state.velocity_m_s[..n].copy_from_slice(&s.velocity_m_s[..n]);
                    state.force_n[..n].copy_from_slice(&s.force_n[..n]);
                    if s.flags & state_flags::TARGET != 0 {
                        let mut t = [0.0; MAX_AXES];
                        t[..n].copy_from_slice(&s.target_m[..n]);
                        state.target_m = Some(t);
                    }
                    if had_previous && state.t_s < self.last_state.t_s {
                        return Err(self.protocol_error(
                            error_code::OUT_OF_ORDER,
                            "time ran backwards".into(),
                        ));
                    }
                    self.last_state = state;
                    if s.flags & state_flags::FAULT != 0 {
                        return Err(RobotError::Fault(
                            "the robot reports a fault and holds".into(),
                        ));
                    }
                    if s.flags & state_flags::HOLDING != 0 {
                        return Err(RobotError::LinkLost(format!(
                            "the robot holds: no reference reached it within {} ms",
                            self.config.hold_after.as_millis()
                        )));
                    }
                    *out = state;
                    return Ok(());
                }
                Frame::Heartbeat { .. } => {}
                Frame::Error { message, .. } => {
                    let reason =
                        self.close(error_code::FAULT, format!("the robot reports: {message}"));
                    return Err(RobotError::Fault(reason));
                }
                other => {
                    return Err(self.protocol_error(
                        error_code::OUT_OF_ORDER,
                        format!("unexpected frame kind {} during a trial", other.kind()),
                    ));
                }
            }
        }
    }

    fn send_reference(&mut self, reference: &mut [f64]) -> Result<(), RobotError> {
        let n = self.info.axes;
        if reference.len() != n || reference.iter().any(|r| !r.is_finite()) {
            return Err(RobotError::invalid(
                "reference",
                format!("needs {n} finite offsets"),
            ));
        }
        let Some(seq) = self.last_seq else {
            return Err(RobotError::invalid("reference", "no state to answer yet"));
        };
        let mut offsets = [0.0; 2];
        offsets[..n].copy_from_slice(reference);
        let point = self
            .path
            .as_ref()
            .map(|p| p.to_cartesian(self.last_state.s_m, reference))
            .map_or([0.0; 3], |c| [c.x, c.y, c.z]);
        self.send(&Frame::Reference(ReferenceFrame {
            seq,
            flags: 0,
            offsets_m: offsets,
            point_m: point,
        }))
    }

    fn hold(&mut self) -> Result<(), RobotError> {
        if self.stream.is_none() {
            // Nothing to tell: the driver holds by its own watchdog.
            return Ok(());
        }
        // HOLD is honoured whatever its seq (docs/bridge.md): the robot
        // stops where it is. The offsets and point are where the server
        // last saw it, for a driver that must command a pose.
        let n = self.info.axes;
        let offsets = [self.last_state.position_m[0], self.last_state.position_m[1]];
        let point = self
            .path
            .as_ref()
            .map(|p| p.to_cartesian(self.last_state.s_m, &offsets[..n]))
            .map_or([0.0; 3], |c| [c.x, c.y, c.z]);
        let frame = Frame::Reference(ReferenceFrame {
            seq: self.last_seq.unwrap_or(0),
            flags: reference_flags::HOLD,
            offsets_m: offsets,
            point_m: point,
        });
        self.send(&frame)
    }

    fn end_trial(&mut self, completed: bool) -> Result<(), RobotError> {
        if self.stream.is_none() {
            return Ok(());
        }
        let trial = self.trial;
        self.send(&Frame::TrialEnd { trial, completed })
    }
}
