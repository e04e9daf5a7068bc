//! The robot bridge's wire format, version 1: little-endian binary frames
//! over TCP. `docs/bridge.md` is the reference a driver is written from;
//! this module is its implementation.
//!
//! Every frame is an 8-byte header, `"SB"`, the version, the kind, the
//! payload's length (u32), then the payload. Fixed-size frames (state,
//! reference) must have exactly their size; nothing over
//! [`MAX_PAYLOAD`] is read; every float must be finite.

mod reader;
pub use reader::{FrameReader, ReadError, Source, write_frame};

/// The two magic bytes that open every frame.
pub const MAGIC: [u8; 2] = *b"SB";
/// The protocol version this build speaks.
pub const VERSION: u8 = 2;
pub const HEADER_LEN: usize = 8;
/// The largest payload accepted (a trial start with about 2700 3-D points).
pub const MAX_PAYLOAD: usize = 65_536;
/// Robot names are at most this many bytes of UTF-8.
pub const MAX_NAME: usize = 64;
/// The longest driver key (bytes).
pub const MAX_KEY: usize = 256;
/// A trial's nominal path has at most this many points.
pub const MAX_POINTS: usize = 2000;

/// Frame kinds.
pub mod kind {
    pub const HELLO: u8 = 1;
    pub const WELCOME: u8 = 2;
    pub const TRIAL_START: u8 = 3;
    pub const READY: u8 = 4;
    pub const STATE: u8 = 5;
    pub const REFERENCE: u8 = 6;
    pub const TRIAL_END: u8 = 7;
    pub const HEARTBEAT: u8 = 8;
    pub const ERROR: u8 = 9;
}

/// State frame flags.
pub mod state_flags {
    /// This is the trial's last tick: the robot is at the end of the path.
    pub const END: u32 = 1;
    /// The robot's watchdog tripped: it is holding.
    pub const HOLDING: u32 = 2;
    /// The robot has a fault and is holding.
    pub const FAULT: u32 = 4;
    /// `target_m` is valid (simulators that know `xd`).
    pub const TARGET: u32 = 8;
    pub const ALL: u32 = END | HOLDING | FAULT | TARGET;
}

/// Reference frame flags.
pub mod reference_flags {
    /// Stop where you are (the server aborted the trial).
    pub const HOLD: u32 = 1;
}

/// Error frame codes.
pub mod error_code {
    pub const MALFORMED: u16 = 1;
    pub const OUT_OF_ORDER: u16 = 2;
    pub const OVERSIZED: u16 = 3;
    pub const NON_FINITE: u16 = 4;
    pub const VERSION: u16 = 5;
    pub const WATCHDOG: u16 = 6;
    pub const FAULT: u16 = 7;
    pub const REFUSED: u16 = 8;
}

/// The robot introduces itself (robot → server, the first frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Hello {
    pub axes: u8,
    pub dims: u8,
    pub rate_hz: f64,
    pub max_force_n: f64,
    pub max_speed_m_s: f64,
    pub workspace_min_m: [f64; 3],
    pub workspace_max_m: [f64; 3],
    pub name: String,
    /// The key the driver authenticates with (the server's token; empty
    /// when the server has none).
    pub key: String,
}

/// The server's answer to [`Hello`]: the watchdog times it will apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Welcome {
    /// The robot holds when no reference came for this long (µs).
    pub hold_after_us: u32,
    /// The server ends a trial as link lost when no state came for this long (µs).
    pub link_timeout_us: u32,
    /// Send a heartbeat at least this often outside trials (µs).
    pub heartbeat_us: u32,
}

/// A trial begins (server → robot).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialStart {
    pub trial: u32,
    pub axes: u8,
    pub dims: u8,
    /// Speed along the path (m/s); 0: the robot's own pace.
    pub speed_m_s: f64,
    pub start_offsets_m: [f64; 2],
    /// The target impedance the robot is to realise along each normal:
    /// mass (kg), damping (N·s/m, scaled by the speed as eq. 10 has it),
    /// stiffness (N/m).
    pub impedance: [f64; 3],
    /// The nominal path's vertices (z = 0 for 2-D paths).
    pub points: Vec<[f64; 3]>,
}

/// The robot's state at one tick (robot → server).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateFrame {
    pub seq: u32,
    pub flags: u32,
    pub t_s: f64,
    pub s_m: f64,
    pub speed_m_s: f64,
    pub position_m: [f64; 2],
    pub velocity_m_s: [f64; 2],
    pub force_n: [f64; 2],
    pub target_m: [f64; 2],
}

/// The reference for one tick (server → robot).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceFrame {
    /// The `seq` of the state it answers.
    pub seq: u32,
    pub flags: u32,
    /// Offset along each normal (m).
    pub offsets_m: [f64; 2],
    /// The same reference as a point in the base frame (m).
    pub point_m: [f64; 3],
}

/// One frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Frame {
    Hello(Hello),
    Welcome(Welcome),
    TrialStart(TrialStart),
    Ready { trial: u32 },
    State(StateFrame),
    Reference(ReferenceFrame),
    TrialEnd { trial: u32, completed: bool },
    Heartbeat { seq: u32 },
    Error { code: u16, message: String },
}

pub const STATE_PAYLOAD: usize = 8 + 8 * 11;
pub const REFERENCE_PAYLOAD: usize = 8 + 8 * 5;

/// A frame that breaks the protocol.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    #[error("bad magic bytes {0:02x?}")]
    Magic([u8; 2]),
    #[error("protocol version {0}, this server speaks {VERSION}")]
    Version(u8),
    #[error("unknown frame kind {0}")]
    UnknownKind(u8),
    #[error("frame of {0} bytes is over the limit of {MAX_PAYLOAD}")]
    Oversized(usize),
    #[error("malformed {kind} frame: {message}")]
    Malformed { kind: &'static str, message: String },
    #[error("non-finite {0}")]
    NonFinite(&'static str),
}

impl ProtocolError {
    /// The error frame code for it.
    pub fn code(&self) -> u16 {
        match self {
            Self::Version(_) => error_code::VERSION,
            Self::Oversized(_) => error_code::OVERSIZED,
            Self::NonFinite(_) => error_code::NON_FINITE,
            _ => error_code::MALFORMED,
        }
    }
}

fn kind_name(kind: u8) -> &'static str {
    match kind {
        kind::HELLO => "hello",
        kind::WELCOME => "welcome",
        kind::TRIAL_START => "trial start",
        kind::READY => "ready",
        kind::STATE => "state",
        kind::REFERENCE => "reference",
        kind::TRIAL_END => "trial end",
        kind::HEARTBEAT => "heartbeat",
        kind::ERROR => "error",
        _ => "unknown",
    }
}

impl Frame {
    pub fn kind(&self) -> u8 {
        match self {
            Self::Hello(_) => kind::HELLO,
            Self::Welcome(_) => kind::WELCOME,
            Self::TrialStart(_) => kind::TRIAL_START,
            Self::Ready { .. } => kind::READY,
            Self::State(_) => kind::STATE,
            Self::Reference(_) => kind::REFERENCE,
            Self::TrialEnd { .. } => kind::TRIAL_END,
            Self::Heartbeat { .. } => kind::HEARTBEAT,
            Self::Error { .. } => kind::ERROR,
        }
    }

    /// Appends the frame, header and payload, to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        self.encode_as(VERSION, out);
    }

    /// [`Frame::encode`] with another version in the header: an ERROR to
    /// a driver of an older version, framed so that it reads it (ERROR's
    /// layout is the same in every version).
    pub fn encode_as(&self, version: u8, out: &mut Vec<u8>) {
        let start = out.len();
        out.extend_from_slice(&MAGIC);
        out.push(version);
        out.push(self.kind());
        out.extend_from_slice(&[0; 4]);
        let w = |out: &mut Vec<u8>, v: f64| out.extend_from_slice(&v.to_le_bytes());
        match self {
            Self::Hello(h) => {
                let name = truncate(&h.name, MAX_NAME);
                out.push(h.axes);
                out.push(h.dims);
                out.extend_from_slice(&(name.len() as u16).to_le_bytes());
                for v in [h.rate_hz, h.max_force_n, h.max_speed_m_s] {
                    w(out, v);
                }
                for v in h.workspace_min_m.iter().chain(&h.workspace_max_m) {
                    w(out, *v);
                }
                out.extend_from_slice(name.as_bytes());
                let key = truncate(&h.key, MAX_KEY);
                out.extend_from_slice(&(key.len() as u16).to_le_bytes());
                out.extend_from_slice(key.as_bytes());
            }
            Self::Welcome(x) => {
                for v in [x.hold_after_us, x.link_timeout_us, x.heartbeat_us] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
            Self::TrialStart(t) => {
                out.extend_from_slice(&t.trial.to_le_bytes());
                out.push(t.axes);
                out.push(t.dims);
                out.extend_from_slice(&(t.points.len() as u16).to_le_bytes());
                w(out, t.speed_m_s);
                w(out, t.start_offsets_m[0]);
                w(out, t.start_offsets_m[1]);
                for v in t.impedance {
                    w(out, v);
                }
                for p in &t.points {
                    for v in &p[..t.dims as usize] {
                        w(out, *v);
                    }
                }
            }
            Self::Ready { trial } => out.extend_from_slice(&trial.to_le_bytes()),
            Self::State(s) => {
                out.extend_from_slice(&s.seq.to_le_bytes());
                out.extend_from_slice(&s.flags.to_le_bytes());
                for v in [s.t_s, s.s_m, s.speed_m_s] {
                    w(out, v);
                }
                for v in s
                    .position_m
                    .iter()
                    .chain(&s.velocity_m_s)
                    .chain(&s.force_n)
                    .chain(&s.target_m)
                {
                    w(out, *v);
                }
            }
            Self::Reference(r) => {
                out.extend_from_slice(&r.seq.to_le_bytes());
                out.extend_from_slice(&r.flags.to_le_bytes());
                for v in r.offsets_m.iter().chain(&r.point_m) {
                    w(out, *v);
                }
            }
            Self::TrialEnd { trial, completed } => {
                out.extend_from_slice(&trial.to_le_bytes());
                out.extend_from_slice(&[u8::from(*completed), 0, 0, 0]);
            }
            Self::Heartbeat { seq } => out.extend_from_slice(&seq.to_le_bytes()),
            Self::Error { code, message } => {
                let m = truncate(message, 1024);
                out.extend_from_slice(&code.to_le_bytes());
                out.extend_from_slice(&(m.len() as u16).to_le_bytes());
                out.extend_from_slice(m.as_bytes());
            }
        }
        let len = (out.len() - start - HEADER_LEN) as u32;
        out[start + 4..start + 8].copy_from_slice(&len.to_le_bytes());
    }

    /// Decodes one payload of `kind`.
    ///
    /// # Errors
    /// Wrong sizes, values out of range, non-finite numbers.
    pub fn decode(kind: u8, payload: &[u8]) -> Result<Self, ProtocolError> {
        let mut c = Cursor {
            kind: kind_name(kind),
            bytes: payload,
        };
        let frame = match kind {
            kind::HELLO => Self::Hello(decode_hello(&mut c)?),
            kind::WELCOME => Self::Welcome(Welcome {
                hold_after_us: c.u32()?,
                link_timeout_us: c.u32()?,
                heartbeat_us: c.u32()?,
            }),
            kind::TRIAL_START => Self::TrialStart(decode_trial_start(&mut c)?),
            kind::READY => Self::Ready { trial: c.u32()? },
            kind::STATE => Self::State(decode_state(&mut c)?),
            kind::REFERENCE => {
                c.exact(REFERENCE_PAYLOAD)?;
                let seq = c.u32()?;
                let flags = c.u32()?;
                if flags & !reference_flags::HOLD != 0 {
                    return Err(c.malformed(format!("unknown flags {flags:#x}")));
                }
                Self::Reference(ReferenceFrame {
                    seq,
                    flags,
                    offsets_m: [c.f64("offsets_m")?, c.f64("offsets_m")?],
                    point_m: [c.f64("point_m")?, c.f64("point_m")?, c.f64("point_m")?],
                })
            }
            kind::TRIAL_END => {
                let trial = c.u32()?;
                let completed = c.u8()? != 0;
                c.take(3)?;
                Self::TrialEnd { trial, completed }
            }
            kind::HEARTBEAT => Self::Heartbeat { seq: c.u32()? },
            kind::ERROR => {
                let code = c.u16()?;
                let len = c.u16()? as usize;
                let message = String::from_utf8_lossy(c.take(len)?).into_owned();
                Self::Error { code, message }
            }
            other => return Err(ProtocolError::UnknownKind(other)),
        };
        if !c.bytes.is_empty() {
            return Err(c.malformed(format!("{} bytes left over", c.bytes.len())));
        }
        Ok(frame)
    }
}

/// A HELLO payload: the driver's robot, checked.
fn decode_hello(c: &mut Cursor<'_>) -> Result<Hello, ProtocolError> {
    let axes = c.u8()?;
    let dims = c.u8()?;
    let name_len = c.u16()? as usize;
    let rate_hz = c.f64("rate_hz")?;
    let max_force_n = c.f64("max_force_n")?;
    let max_speed_m_s = c.f64("max_speed_m_s")?;
    let workspace_min_m = [
        c.f64("workspace")?,
        c.f64("workspace")?,
        c.f64("workspace")?,
    ];
    let workspace_max_m = [
        c.f64("workspace")?,
        c.f64("workspace")?,
        c.f64("workspace")?,
    ];
    if name_len > MAX_NAME {
        return Err(c.malformed(format!("name of {name_len} bytes, at most {MAX_NAME}")));
    }
    let name = std::str::from_utf8(c.take(name_len)?)
        .map_err(|_| c.malformed("name is not UTF-8"))?
        .to_owned();
    let key_len = c.u16()? as usize;
    if key_len > MAX_KEY {
        return Err(c.malformed(format!("key of {key_len} bytes, at most {MAX_KEY}")));
    }
    let key = std::str::from_utf8(c.take(key_len)?)
        .map_err(|_| c.malformed("key is not UTF-8"))?
        .to_owned();
    if !(1..=2).contains(&axes)
        || !(2..=3).contains(&dims)
        || usize::from(axes) > usize::from(dims) - 1
    {
        return Err(c.malformed(format!(
            "{axes} axes in {dims}-D: a 2-D path has 1 normal axis, a 3-D one 1 or 2"
        )));
    }
    if !(rate_hz > 0.0 && rate_hz <= 10_000.0) {
        return Err(c.malformed(format!("rate_hz {rate_hz} outside (0, 10000]")));
    }
    if max_force_n <= 0.0 || max_speed_m_s <= 0.0 {
        return Err(c.malformed("max_force_n and max_speed_m_s must be > 0"));
    }
    if (0..3).any(|k| workspace_min_m[k] > workspace_max_m[k]) {
        return Err(c.malformed("workspace minimum above its maximum"));
    }
    Ok(Hello {
        axes,
        dims,
        rate_hz,
        max_force_n,
        max_speed_m_s,
        workspace_min_m,
        workspace_max_m,
        name,
        key,
    })
}

/// A TRIAL_START payload: the trial's path and impedance, checked.
fn decode_trial_start(c: &mut Cursor<'_>) -> Result<TrialStart, ProtocolError> {
    let trial = c.u32()?;
    let axes = c.u8()?;
    let dims = c.u8()?;
    let n = c.u16()? as usize;
    let speed_m_s = c.f64("speed_m_s")?;
    let start_offsets_m = [c.f64("start_offsets_m")?, c.f64("start_offsets_m")?];
    let impedance = [
        c.f64("impedance")?,
        c.f64("impedance")?,
        c.f64("impedance")?,
    ];
    if impedance.iter().any(|v| *v <= 0.0) {
        return Err(c.malformed("impedance: mass, damping and stiffness must be > 0"));
    }
    if !(2..=3).contains(&dims) || !(1..=2).contains(&axes) {
        return Err(c.malformed(format!("{axes} axes in {dims}-D")));
    }
    if !(2..=MAX_POINTS).contains(&n) {
        return Err(c.malformed(format!("{n} points, need 2 to {MAX_POINTS}")));
    }
    if speed_m_s < 0.0 {
        return Err(c.malformed("negative speed_m_s"));
    }
    let mut points = Vec::with_capacity(n);
    for _ in 0..n {
        let mut p = [0.0; 3];
        for v in p.iter_mut().take(dims as usize) {
            *v = c.f64("points")?;
        }
        points.push(p);
    }
    Ok(TrialStart {
        trial,
        axes,
        dims,
        speed_m_s,
        start_offsets_m,
        impedance,
        points,
    })
}

/// A STATE payload: one measurement of the robot, of its fixed size.
fn decode_state(c: &mut Cursor<'_>) -> Result<StateFrame, ProtocolError> {
    c.exact(STATE_PAYLOAD)?;
    let seq = c.u32()?;
    let flags = c.u32()?;
    if flags & !state_flags::ALL != 0 {
        return Err(c.malformed(format!("unknown flags {flags:#x}")));
    }
    let mut s = StateFrame {
        seq,
        flags,
        t_s: c.f64("t_s")?,
        s_m: c.f64("s_m")?,
        speed_m_s: c.f64("speed_m_s")?,
        ..StateFrame::default()
    };
    for (field, arr) in [
        ("position_m", &mut s.position_m),
        ("velocity_m_s", &mut s.velocity_m_s),
        ("force_n", &mut s.force_n),
        ("target_m", &mut s.target_m),
    ] {
        for v in arr.iter_mut() {
            *v = c.f64(field)?;
        }
    }
    Ok(s)
}

fn truncate(s: &str, max: usize) -> &str {
    if s.len() <= max {
        return s;
    }
    let mut end = max;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

struct Cursor<'a> {
    kind: &'static str,
    bytes: &'a [u8],
}

impl<'a> Cursor<'a> {
    fn malformed(&self, message: impl Into<String>) -> ProtocolError {
        ProtocolError::Malformed {
            kind: self.kind,
            message: message.into(),
        }
    }

    fn exact(&self, len: usize) -> Result<(), ProtocolError> {
        if self.bytes.len() == len {
            Ok(())
        } else {
            Err(self.malformed(format!("{} bytes, must be {len}", self.bytes.len())))
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], ProtocolError> {
        if self.bytes.len() < n {
            return Err(self.malformed("too short"));
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }

    fn u8(&mut self) -> Result<u8, ProtocolError> {
        Ok(self.take(1)?[0])
    }

    fn u16(&mut self) -> Result<u16, ProtocolError> {
        Ok(u16::from_le_bytes(
            self.take(2)?.try_into().expect("2 bytes"),
        ))
    }

    fn u32(&mut self) -> Result<u32, ProtocolError> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, ProtocolError> {
        let v = f64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes"));
        if v.is_finite() {
            Ok(v)
        } else {
            Err(ProtocolError::NonFinite(field))
        }
    }
}

#[cfg(test)]
mod tests;
