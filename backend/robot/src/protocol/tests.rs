//! The codec's round trips and refusals.
use std::io::{self, Read};
use std::time::Instant;

use super::reader::Source;
use super::*;

fn roundtrip(f: Frame) {
    let mut buf = Vec::new();
    f.encode(&mut buf);
    assert_eq!(&buf[..2], b"SB");
    let len = u32::from_le_bytes(buf[4..8].try_into().unwrap()) as usize;
    assert_eq!(len, buf.len() - HEADER_LEN);
    assert_eq!(Frame::decode(buf[3], &buf[HEADER_LEN..]).unwrap(), f);
}

#[test]
fn every_frame_round_trips() {
    roundtrip(Frame::Hello(Hello {
        axes: 1,
        dims: 2,
        rate_hz: 1000.0,
        max_force_n: 40.0,
        max_speed_m_s: 0.5,
        workspace_min_m: [-1.0, -1.0, 0.0],
        workspace_max_m: [1.0, 1.0, 0.0],
        name: "sawyer".into(),
        key: "s3cret".into(),
    }));
    roundtrip(Frame::Welcome(Welcome {
        hold_after_us: 20_000,
        link_timeout_us: 100_000,
        heartbeat_us: 50_000,
    }));
    roundtrip(Frame::TrialStart(TrialStart {
        trial: 3,
        axes: 1,
        dims: 2,
        speed_m_s: 0.12,
        start_offsets_m: [0.01, 0.0],
        impedance: [1.0, 6.0, 9.0],
        points: vec![[0.5, 0.0, 0.0], [0.9, 0.0, 0.0]],
    }));
    roundtrip(Frame::Ready { trial: 3 });
    roundtrip(Frame::State(StateFrame {
        seq: 7,
        flags: state_flags::TARGET,
        t_s: 0.007,
        s_m: 0.01,
        speed_m_s: 0.1,
        position_m: [0.001, 0.0],
        velocity_m_s: [0.01, 0.0],
        force_n: [-1.0, 0.0],
        target_m: [0.002, 0.0],
    }));
    roundtrip(Frame::Reference(ReferenceFrame {
        seq: 7,
        flags: 0,
        offsets_m: [0.003, 0.0],
        point_m: [0.51, 0.003, 0.0],
    }));
    roundtrip(Frame::TrialEnd {
        trial: 3,
        completed: true,
    });
    roundtrip(Frame::Heartbeat { seq: 9 });
    roundtrip(Frame::Error {
        code: error_code::WATCHDOG,
        message: "no reference".into(),
    });
}

#[test]
fn bad_frames_are_refused() {
    let mut buf = Vec::new();
    Frame::State(StateFrame::default()).encode(&mut buf);
    // Non-finite force.
    let mut nan = buf.clone();
    let at = HEADER_LEN + 8 + 8 * 7;
    nan[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    assert_eq!(
        Frame::decode(kind::STATE, &nan[HEADER_LEN..]),
        Err(ProtocolError::NonFinite("force_n"))
    );
    // Short state.
    assert!(matches!(
        Frame::decode(kind::STATE, &buf[HEADER_LEN..buf.len() - 8]),
        Err(ProtocolError::Malformed { .. })
    ));
    // Unknown kind.
    assert_eq!(Frame::decode(42, &[]), Err(ProtocolError::UnknownKind(42)));
}

struct Bytes(std::io::Cursor<Vec<u8>>);
impl Read for Bytes {
    fn read(&mut self, b: &mut [u8]) -> io::Result<usize> {
        // One byte at a time: the reader must reassemble.
        let n = 1.min(b.len());
        self.0.read(&mut b[..n])
    }
}
impl Source for Bytes {
    fn set_timeout(&mut self, _: Option<std::time::Duration>) -> io::Result<()> {
        Ok(())
    }
    fn read_arrived(&mut self, b: &mut [u8]) -> io::Result<usize> {
        self.read(b)
    }
}

#[test]
fn a_reader_past_its_deadline_still_reads_what_arrived() {
    // A reader that was itself late (its thread stalled) must not call
    // frames that sit in the socket silence.
    let mut buf = Vec::new();
    Frame::Heartbeat { seq: 7 }.encode(&mut buf);
    let mut src = Bytes(std::io::Cursor::new(buf));
    let mut r = FrameReader::default();
    let past = Instant::now() - std::time::Duration::from_millis(150);
    assert_eq!(
        r.read(&mut src, past).unwrap(),
        Some(Frame::Heartbeat { seq: 7 })
    );
}

#[test]
fn reader_reassembles_and_refuses_oversized_or_garbage() {
    let mut buf = Vec::new();
    Frame::Heartbeat { seq: 1 }.encode(&mut buf);
    Frame::Ready { trial: 2 }.encode(&mut buf);
    let mut src = Bytes(std::io::Cursor::new(buf));
    let mut r = FrameReader::default();
    let far = Instant::now() + std::time::Duration::from_secs(1);
    assert_eq!(
        r.read(&mut src, far).unwrap(),
        Some(Frame::Heartbeat { seq: 1 })
    );
    assert_eq!(
        r.read(&mut src, far).unwrap(),
        Some(Frame::Ready { trial: 2 })
    );
    assert!(matches!(r.read(&mut src, far), Err(ReadError::Closed)));

    let mut big = vec![b'S', b'B', VERSION, 5];
    big.extend_from_slice(&(10_000_000u32).to_le_bytes());
    let mut src = Bytes(std::io::Cursor::new(big));
    assert!(matches!(
        FrameReader::default().read(&mut src, far),
        Err(ReadError::Protocol(ProtocolError::Oversized(10_000_000)))
    ));
    let mut src = Bytes(std::io::Cursor::new(b"GET / HTTP/1.1\r\n".to_vec()));
    assert!(matches!(
        FrameReader::default().read(&mut src, far),
        Err(ReadError::Protocol(ProtocolError::Magic(_)))
    ));
}
