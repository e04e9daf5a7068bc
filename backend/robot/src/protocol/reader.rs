//! Reading and writing whole frames on a stream, with a deadline.

use std::io::{self, Read, Write};
use std::time::Instant;

use super::{Frame, HEADER_LEN, MAGIC, MAX_PAYLOAD, ProtocolError, VERSION};

/// Why reading a frame failed.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("connection closed")]
    Closed,
    #[error("{0}")]
    Io(#[from] io::Error),
    #[error("{0}")]
    Protocol(#[from] ProtocolError),
}

/// Reads whole frames from a stream with a deadline, keeping partial bytes
/// between calls (a timeout never loses sync).
#[derive(Debug, Default)]
pub struct FrameReader {
    buf: Vec<u8>,
}

/// Something to read frames from with a timeout: a `TcpStream`.
pub trait Source: Read {
    /// Sets how long one `read` may block (`None`: forever).
    ///
    /// # Errors
    /// As the socket's.
    fn set_timeout(&mut self, timeout: Option<std::time::Duration>) -> io::Result<()>;

    /// Reads what has already arrived, without waiting (`WouldBlock` when
    /// nothing has).
    ///
    /// # Errors
    /// As the socket's.
    fn read_arrived(&mut self, buf: &mut [u8]) -> io::Result<usize>;
}

impl Source for std::net::TcpStream {
    fn set_timeout(&mut self, timeout: Option<std::time::Duration>) -> io::Result<()> {
        self.set_read_timeout(timeout)
    }

    fn read_arrived(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.set_nonblocking(true)?;
        let read = self.read(buf);
        self.set_nonblocking(false)?;
        read
    }
}

impl FrameReader {
    /// The next frame if one arrives before `deadline` (`Ok(None)`: none did).
    ///
    /// # Errors
    /// The link closed or failed, or a frame breaks the protocol.
    pub fn read<S: Source>(
        &mut self,
        stream: &mut S,
        deadline: Instant,
    ) -> Result<Option<Frame>, ReadError> {
        loop {
            if let Some(frame) = self.parse()? {
                return Ok(Some(frame));
            }
            let now = Instant::now();
            if now >= deadline {
                // Past the deadline, what has already arrived still counts:
                // a reader that was itself late (a stalled thread) must not
                // report silence while frames sit in the socket.
                let mut chunk = [0u8; 4096];
                match stream.read_arrived(&mut chunk) {
                    Ok(0) => return Err(ReadError::Closed),
                    Ok(n) => {
                        self.buf.extend_from_slice(&chunk[..n]);
                        continue;
                    }
                    Err(e) if nothing_yet(&e) => return Ok(None),
                    Err(e) => return Err(e.into()),
                }
            }
            stream.set_timeout(Some(
                (deadline - now).max(std::time::Duration::from_micros(50)),
            ))?;
            let mut chunk = [0u8; 4096];
            match stream.read(&mut chunk) {
                Ok(0) => return Err(ReadError::Closed),
                Ok(n) => self.buf.extend_from_slice(&chunk[..n]),
                Err(e) if nothing_yet(&e) => {}
                Err(e) => return Err(e.into()),
            }
        }
    }

    /// A whole frame from the buffer, if there is one.
    fn parse(&mut self) -> Result<Option<Frame>, ProtocolError> {
        if self.buf.len() < HEADER_LEN {
            // Check the magic early: garbage is refused at its first bytes.
            if self.buf.len() >= 2 && self.buf[..2] != MAGIC {
                return Err(ProtocolError::Magic([self.buf[0], self.buf[1]]));
            }
            return Ok(None);
        }
        let h = &self.buf[..HEADER_LEN];
        if h[..2] != MAGIC {
            return Err(ProtocolError::Magic([h[0], h[1]]));
        }
        if h[2] != VERSION {
            return Err(ProtocolError::Version(h[2]));
        }
        let kind = h[3];
        let len = u32::from_le_bytes(h[4..8].try_into().expect("4 bytes")) as usize;
        if len > MAX_PAYLOAD {
            return Err(ProtocolError::Oversized(len));
        }
        if self.buf.len() < HEADER_LEN + len {
            return Ok(None);
        }
        let frame = Frame::decode(kind, &self.buf[HEADER_LEN..HEADER_LEN + len]);
        self.buf.drain(..HEADER_LEN + len);
        frame.map(Some)
    }
}

/// Whether a read error only means that nothing has arrived yet.
fn nothing_yet(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}

/// Writes one frame, reusing `scratch`.
///
/// # Errors
/// As the socket's.
pub fn write_frame<W: Write>(w: &mut W, frame: &Frame, scratch: &mut Vec<u8>) -> io::Result<()> {
    scratch.clear();
    frame.encode(scratch);
    w.write_all(scratch)
}
