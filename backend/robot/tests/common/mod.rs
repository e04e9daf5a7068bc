//! What the bridge tests share: a fake robot driver whose frames a test
//! scripts, a fake server, and the simulated robot served over the bridge.

use std::net::TcpStream;
use std::time::{Duration, Instant};

use silc_robot::protocol::{
    Frame, FrameReader, Hello, StateFrame, TrialStart, Welcome, write_frame,
};
use silc_robot::{DriverOptions, DriverReport, drive};
use silc_sim::{Prepared, SimRobot};

/// A fake driver: handshake, then the test scripts the frames.
pub struct FakeDriver {
    pub stream: TcpStream,
    reader: FrameReader,
    scratch: Vec<u8>,
}

impl FakeDriver {
    pub fn connect(addr: std::net::SocketAddr) -> Self {
        let stream = TcpStream::connect(addr).unwrap();
        stream.set_nodelay(true).unwrap();
        let mut d = Self {
            stream,
            reader: FrameReader::default(),
            scratch: Vec::new(),
        };
        d.send(&Frame::Hello(hello("fake", "")));
        assert!(matches!(d.recv(), Some(Frame::Welcome(_))));
        d
    }

    pub fn send(&mut self, f: &Frame) {
        write_frame(&mut self.stream, f, &mut self.scratch).unwrap();
    }

    pub fn recv(&mut self) -> Option<Frame> {
        self.reader
            .read(&mut self.stream, Instant::now() + Duration::from_secs(5))
            .ok()
            .flatten()
    }

    /// Answers the trial start with ready.
    pub fn accept_trial(&mut self) {
        match self.recv() {
            Some(Frame::TrialStart(t)) => self.send(&Frame::Ready { trial: t.trial }),
            other => panic!("expected a trial start, got {other:?}"),
        }
    }

    pub fn state(&mut self, seq: u32, force: f64) {
        self.send(&Frame::State(StateFrame {
            seq,
            flags: 0,
            t_s: f64::from(seq) * 1e-3,
            s_m: f64::from(seq) * 1e-4,
            speed_m_s: 0.1,
            force_n: [force, 0.0],
            ..StateFrame::default()
        }));
    }
}

/// The HELLO of a one-axis robot in the plane.
pub fn hello(name: &str, key: &str) -> Hello {
    Hello {
        axes: 1,
        dims: 2,
        rate_hz: 1000.0,
        max_force_n: 40.0,
        max_speed_m_s: 0.5,
        workspace_min_m: [-2.0, -2.0, 0.0],
        workspace_max_m: [2.0, 2.0, 0.0],
        name: name.into(),
        key: key.into(),
    }
}

/// A fake server for a driver under test: takes its HELLO, welcomes it
/// with the default watchdogs, starts trial 1 along `points`.
pub struct FakeServer {
    pub stream: TcpStream,
    pub reader: FrameReader,
    pub scratch: Vec<u8>,
}

impl FakeServer {
    pub fn start_trial(listener: &std::net::TcpListener, points: &[Vec<f64>]) -> Self {
        let (stream, _) = listener.accept().unwrap();
        stream.set_nodelay(true).unwrap();
        let mut s = Self {
            stream,
            reader: FrameReader::default(),
            scratch: Vec::new(),
        };
        assert!(matches!(s.recv(), Some(Frame::Hello(_))));
        s.send(&Frame::Welcome(Welcome {
            hold_after_us: 20_000,
            link_timeout_us: 100_000,
            heartbeat_us: 50_000,
        }));
        s.send(&Frame::TrialStart(TrialStart {
            trial: 1,
            axes: 1,
            dims: 2,
            speed_m_s: 0.0,
            start_offsets_m: [0.0; 2],
            impedance: [1.0, 6.0, 9.0],
            points: points.iter().map(|q| [q[0], q[1], 0.0]).collect(),
        }));
        s
    }

    pub fn send(&mut self, f: &Frame) {
        write_frame(&mut self.stream, f, &mut self.scratch).unwrap();
    }

    /// The next frame within 5 s.
    pub fn recv(&mut self) -> Option<Frame> {
        self.reader
            .read(&mut self.stream, Instant::now() + Duration::from_secs(5))
            .ok()
            .flatten()
    }
}

/// Drives `p`'s simulated robot (named `robot-sim`) against the server at
/// `addr` in a thread, as the bridge's `robot-sim` command does.
pub fn serve_sim_robot(
    p: &Prepared,
    addr: std::net::SocketAddr,
    options: DriverOptions,
) -> std::thread::JoinHandle<Result<DriverReport, silc_robot::DriverError>> {
    let p = p.clone();
    std::thread::spawn(move || {
        let mut robot = SimRobot::new(&p, "robot-sim").unwrap();
        drive(&mut robot, addr, options)
    })
}
