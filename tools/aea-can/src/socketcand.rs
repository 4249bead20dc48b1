//! `socketcand://HOST:PORT/CHANNEL`: a client of the socketcand daemon (or of
//! [`crate::hub`]) in raw mode.
//!
//! ```no_run
//! use aea_can::{CanBackend, CanFrame, CanId, SocketcandBackend};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut bus = SocketcandBackend::connect("127.0.0.1", 29536, "vcan0")?;
//! bus.send(&CanFrame::new(CanId::standard(0x123)?, &[1, 2, 3])?)?;
//! let rx = bus.recv_timeout(std::time::Duration::from_millis(100))?;
//! # Ok(())
//! # }
//! ```

use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use crate::backend::{BackendIoError, BackendStats, CanBackend};
use crate::frame::{CanFrame, RxFrame};
use crate::protocol::{self, Piece, Splitter};
use crate::url::BackendOpenError;

/// How long the handshake may take, each step.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// Longest message accepted from the server.
const MAX_MESSAGE: usize = 4096;

/// A raw-mode socketcand session.
#[derive(Debug)]
pub struct SocketcandBackend {
    name: String,
    stream: TcpStream,
    splitter: Splitter,
    inbox: VecDeque<RxFrame>,
    stats: BackendStats,
    out: String,
    readbuf: Box<[u8]>,
    closed: bool,
    /// Messages read during the handshake and not consumed by it yet.
    early: VecDeque<String>,
}

impl SocketcandBackend {
    /// Connects, opens `channel` and switches to raw mode.
    pub fn connect(host: &str, port: u16, channel: &str) -> Result<Self, BackendOpenError> {
        let addr = format!("{host}:{port}");
        let connect_err = |source| BackendOpenError::Connect {
            addr: addr.clone(),
            source,
        };
        let stream = TcpStream::connect((host, port)).map_err(connect_err)?;
        stream.set_nodelay(true).map_err(connect_err)?;
        let mut me = SocketcandBackend {
            name: format!("socketcand://{addr}/{channel}"),
            stream,
            splitter: Splitter::new(MAX_MESSAGE),
            inbox: VecDeque::new(),
            stats: BackendStats::default(),
            out: String::with_capacity(64),
            readbuf: vec![0u8; 64 * 1024].into_boxed_slice(),
            closed: false,
            early: VecDeque::new(),
        };
        me.expect(&addr, "< hi >")?;
        me.write_raw(&format!("< open {channel} >"))
            .map_err(|e| connect_err(into_io(e)))?;
        me.expect(&addr, "< ok >")?;
        me.write_raw("< rawmode >")
            .map_err(|e| connect_err(into_io(e)))?;
        me.expect(&addr, "< ok >")?;
        // Frames that came in the same read as the last `< ok >` are kept.
        let early: Vec<String> = me.early.drain(..).collect();
        for m in early {
            me.absorb(&m);
        }
        Ok(me)
    }

    fn expect(&mut self, addr: &str, expected: &str) -> Result<(), BackendOpenError> {
        let deadline = Instant::now() + HANDSHAKE_TIMEOUT;
        let mut got: Option<String> = self.early.pop_front();
        while got.is_none() {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            self.stream
                .set_read_timeout(Some(deadline - now))
                .map_err(|source| BackendOpenError::Connect {
                    addr: addr.into(),
                    source,
                })?;
            let n = match self.stream.read(&mut self.readbuf) {
                Ok(0) => {
                    return Err(BackendOpenError::Handshake {
                        addr: addr.into(),
                        expected: expected.into(),
                        got: "connection closed".into(),
                    });
                }
                Ok(n) => n,
                Err(e) if is_timeout(&e) => break,
                Err(source) => {
                    return Err(BackendOpenError::Connect {
                        addr: addr.into(),
                        source,
                    });
                }
            };
            let buf = &self.readbuf[..n];
            let early = &mut self.early;
            self.splitter.push(buf, |p| {
                if let Piece::Message(m) = p {
                    early.push_back(m);
                }
            });
            got = self.early.pop_front();
        }
        match got {
            Some(m) if m == expected => Ok(()),
            other => Err(BackendOpenError::Handshake {
                addr: addr.into(),
                expected: expected.into(),
                got: other.unwrap_or_else(|| "nothing (timeout)".into()),
            }),
        }
    }

    fn write_raw(&mut self, s: &str) -> Result<(), BackendIoError> {
        self.stream.write_all(s.as_bytes()).map_err(map_write_err)
    }

    /// Reads once (blocking per the socket's current mode/timeout) and parses.
    /// Returns false on timeout/would-block.
    fn fill(&mut self) -> Result<bool, BackendIoError> {
        if self.closed {
            return Err(BackendIoError::Closed);
        }
        let n = match self.stream.read(&mut self.readbuf) {
            Ok(0) => {
                self.closed = true;
                return Err(BackendIoError::Closed);
            }
            Ok(n) => n,
            Err(e) if is_timeout(&e) => return Ok(false),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => return Ok(false),
            Err(e) => return Err(e.into()),
        };
        let inbox = &mut self.inbox;
        let stats = &mut self.stats;
        let buf = &self.readbuf[..n];
        self.splitter.push(buf, |p| match p {
            Piece::Message(m) => absorb(inbox, stats, &m),
            Piece::Garbage(_) | Piece::Overlong => stats.peer_errors += 1,
        });
        Ok(true)
    }

    fn absorb(&mut self, m: &str) {
        absorb(&mut self.inbox, &mut self.stats, m);
    }
}

/// Files one message from the server: a frame into the inbox, the rest counted.
fn absorb(inbox: &mut VecDeque<RxFrame>, stats: &mut BackendStats, m: &str) {
    if let Some((frame, timestamp)) = protocol::parse_frame_message(m) {
        stats.rx_frames += 1;
        inbox.push_back(RxFrame { frame, timestamp });
    } else if m.starts_with("< error") {
        stats.peer_errors += 1;
    } else {
        stats.other_messages += 1;
    }
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
    )
}

fn map_write_err(e: io::Error) -> BackendIoError {
    match e.kind() {
        io::ErrorKind::BrokenPipe | io::ErrorKind::ConnectionReset => BackendIoError::Closed,
        _ => BackendIoError::Io(e),
    }
}

fn into_io(e: BackendIoError) -> io::Error {
    match e {
        BackendIoError::Io(e) => e,
        other => io::Error::other(other.to_string()),
    }
}

impl CanBackend for SocketcandBackend {
    fn name(&self) -> &str {
        &self.name
    }

    fn send(&mut self, frame: &CanFrame) -> Result<(), BackendIoError> {
        self.out.clear();
        protocol::write_send(&mut self.out, frame);
        self.stream
            .write_all(self.out.as_bytes())
            .map_err(map_write_err)?;
        self.stats.tx_frames += 1;
        Ok(())
    }

    /// One write for the whole batch: the socketcand protocol is a byte
    /// stream, so `< send ... >` messages back to back are exactly what a
    /// write per frame would have put on the socket.
    fn send_batch(&mut self, frames: &[CanFrame]) -> Result<(), BackendIoError> {
        self.out.clear();
        for f in frames {
            protocol::write_send(&mut self.out, f);
        }
        self.stream
            .write_all(self.out.as_bytes())
            .map_err(map_write_err)?;
        self.stats.tx_frames += frames.len() as u64;
        Ok(())
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<RxFrame>, BackendIoError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(f) = self.inbox.pop_front() {
                return Ok(Some(f));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            // A zero read timeout means "block forever" to the OS: keep >= 1 us.
            let left = (deadline - now).max(Duration::from_micros(1));
            self.stream.set_read_timeout(Some(left))?;
            self.fill()?;
        }
    }

    fn try_recv(&mut self) -> Result<Option<RxFrame>, BackendIoError> {
        if let Some(f) = self.inbox.pop_front() {
            return Ok(Some(f));
        }
        self.stream.set_nonblocking(true)?;
        let r = self.fill();
        self.stream.set_nonblocking(false)?;
        r?;
        Ok(self.inbox.pop_front())
    }

    fn stats(&self) -> BackendStats {
        self.stats
    }
}
