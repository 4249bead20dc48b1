//! `socketcan:IFACE`: the Linux kernel CAN interface (vcan0, can0) through
//! the `socketcan` crate. No type of that crate leaves this module.
//!
//! ```no_run
//! use aea_can::{CanBackend, SocketCanBackend};
//! # fn main() -> Result<(), aea_can::BackendOpenError> {
//! let bus = SocketCanBackend::open("vcan0")?;
//! # Ok(())
//! # }
//! ```

use std::io;
use std::time::Duration;

use socketcan::{CanSocket, EmbeddedFrame, ExtendedId, Id, Socket, SocketOptions, StandardId};

use crate::backend::{BackendIoError, BackendStats, CanBackend};
use crate::frame::{CanFrame, CanId, RxFrame};
use crate::url::BackendOpenError;

/// A raw CAN socket bound to one interface. Own frames are not received
/// (the kernel's default: loopback to other sockets on, own-message receive off).
pub struct SocketCanBackend {
    name: String,
    socket: CanSocket,
    stats: BackendStats,
}

impl std::fmt::Debug for SocketCanBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SocketCanBackend")
            .field("name", &self.name)
            .finish()
    }
}

impl SocketCanBackend {
    /// Opens and binds a raw CAN socket on `iface`.
    pub fn open(iface: &str) -> Result<Self, BackendOpenError> {
        let err = |source| BackendOpenError::Interface {
            iface: iface.to_string(),
            source,
        };
        let socket = CanSocket::open(iface).map_err(err)?;
        // Kernel receive timestamps (SO_TIMESTAMPNS) for RxFrame::timestamp.
        socket.set_recv_timestamp(true).map_err(err)?;
        Ok(SocketCanBackend {
            name: format!("socketcan:{iface}"),
            socket,
            stats: BackendStats::default(),
        })
    }

    fn to_kernel(frame: &CanFrame) -> Result<socketcan::CanFrame, BackendIoError> {
        let id: Id = match frame.id() {
            CanId::Standard(id) => StandardId::new(id).map(Id::Standard),
            CanId::Extended(id) => ExtendedId::new(id).map(Id::Extended),
        }
        .ok_or_else(|| BackendIoError::Protocol(format!("id {} out of range", frame.id())))?;
        socketcan::CanFrame::new(id, frame.data())
            .ok_or_else(|| BackendIoError::Protocol(format!("frame {frame} not representable")))
    }

    /// Converts a kernel frame; `None` for remote and error frames (counted).
    fn convert_rx(&mut self, f: &socketcan::CanFrame) -> Option<CanFrame> {
        match f {
            socketcan::CanFrame::Data(_) => {
                let id = match f.id() {
                    Id::Standard(s) => CanId::Standard(s.as_raw()),
                    Id::Extended(e) => CanId::Extended(e.as_raw()),
                };
                CanFrame::new(id, f.data()).ok()
            }
            socketcan::CanFrame::Error(_) => {
                self.stats.peer_errors += 1;
                None
            }
            socketcan::CanFrame::Remote(_) => {
                self.stats.other_messages += 1;
                None
            }
        }
    }

    fn read_one(&mut self) -> Result<Option<RxFrame>, BackendIoError> {
        match self.socket.read_frame_with_timestamps() {
            Ok((f, ts)) => {
                let timestamp = ts.socket.unwrap_or_else(std::time::SystemTime::now);
                let frame = self.convert_rx(&f);
                Ok(frame.map(|frame| {
                    self.stats.rx_frames += 1;
                    RxFrame { frame, timestamp }
                }))
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e.into()),
        }
    }
}

impl CanBackend for SocketCanBackend {
    fn name(&self) -> &str {
        &self.name
    }

    fn send(&mut self, frame: &CanFrame) -> Result<(), BackendIoError> {
        let k = Self::to_kernel(frame)?;
        // A full TX queue (ENOBUFS, EAGAIN) is waited out for up to a second,
        // unlike socketcand, which drops its client.
        let start = std::time::Instant::now();
        loop {
            match self.socket.write_frame(&k) {
                Ok(()) => break,
                Err(e)
                    if (e.raw_os_error() == Some(libc::ENOBUFS)
                        || e.kind() == io::ErrorKind::WouldBlock
                        || e.kind() == io::ErrorKind::Interrupted)
                        && start.elapsed() < Duration::from_secs(1) =>
                {
                    std::thread::sleep(Duration::from_micros(100));
                }
                Err(e) => return Err(e.into()),
            }
        }
        self.stats.tx_frames += 1;
        Ok(())
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<RxFrame>, BackendIoError> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let now = std::time::Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let left = (deadline - now).max(Duration::from_micros(1));
            self.socket.set_read_timeout(Some(left))?;
            if let Some(f) = self.read_one()? {
                return Ok(Some(f));
            }
        }
    }

    fn try_recv(&mut self) -> Result<Option<RxFrame>, BackendIoError> {
        self.socket.set_nonblocking(true)?;
        let r = self.read_one();
        self.socket.set_nonblocking(false)?;
        r
    }

    fn stats(&self) -> BackendStats {
        self.stats
    }
}
