//! The one small interface every CAN backend implements.

use std::io;
use std::time::Duration;

use crate::frame::{CanFrame, RxFrame};

/// Why sending or receiving on an open backend failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BackendIoError {
    /// The peer (socketcand server, hub) closed the connection.
    #[error("connection closed by the peer")]
    Closed,
    /// The operating system reported an error.
    #[error("I/O error: {0}")]
    Io(#[from] io::Error),
    /// The peer sent something this backend cannot understand.
    #[error("protocol error: {0}")]
    Protocol(String),
}

/// Counters a backend keeps about its own traffic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BackendStats {
    /// Frames sent.
    pub tx_frames: u64,
    /// Frames received.
    pub rx_frames: u64,
    /// `< error ... >` messages (or error frames) received from the peer.
    pub peer_errors: u64,
    /// Messages received that were neither frames nor errors (echo, stats...).
    pub other_messages: u64,
}

/// A CAN bus endpoint: what the firmware runner, the plant and the tools
/// see, whatever carries the frames.
///
/// Semantics every backend keeps (checked by [`crate::conformance`]): frames
/// sent by one endpoint reach every other endpoint on the bus in send order;
/// an endpoint does not receive its own frames.
pub trait CanBackend: Send {
    /// A human-readable name: the URL it was opened with.
    fn name(&self) -> &str;

    /// Puts one frame on the bus (blocks while the transmit queue is full).
    fn send(&mut self, frame: &CanFrame) -> Result<(), BackendIoError>;

    /// Puts several frames on the bus, in order, as if by one `send` each.
    ///
    /// A node sends all of a time step's frames together; a backend whose
    /// transport has a per-call cost (one TCP write per message for
    /// socketcand) overrides this to pay it once per batch. On an error the
    /// frames before the failing one have been sent.
    fn send_batch(&mut self, frames: &[CanFrame]) -> Result<(), BackendIoError> {
        frames.iter().try_for_each(|f| self.send(f))
    }

    /// Waits up to `timeout` for a frame; `Ok(None)` when none came.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<RxFrame>, BackendIoError>;

    /// Returns a frame that has already arrived, without waiting.
    fn try_recv(&mut self) -> Result<Option<RxFrame>, BackendIoError>;

    /// Traffic counters.
    fn stats(&self) -> BackendStats;
}

impl<B: CanBackend + ?Sized> CanBackend for Box<B> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn send(&mut self, frame: &CanFrame) -> Result<(), BackendIoError> {
        (**self).send(frame)
    }
    fn send_batch(&mut self, frames: &[CanFrame]) -> Result<(), BackendIoError> {
        (**self).send_batch(frames)
    }
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<RxFrame>, BackendIoError> {
        (**self).recv_timeout(timeout)
    }
    fn try_recv(&mut self) -> Result<Option<RxFrame>, BackendIoError> {
        (**self).try_recv()
    }
    fn stats(&self) -> BackendStats {
        (**self).stats()
    }
}
