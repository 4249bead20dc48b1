//! CAN backends behind one small interface, and the userspace CAN segment.
//!
//! - [`CanFrame`] / [`CanId`]: the transport-neutral classic CAN frame.
//! - [`CanBackend`]: send, receive with timeout, try-receive, stats.
//! - [`open`] / [`BackendUrl`]: `socketcan:IFACE` (Linux kernel, [`SocketCanBackend`])
//!   or `socketcand://HOST:PORT/CHANNEL` ([`SocketcandBackend`]).
//! - [`hub`]: `aea hub`, a socketcand-protocol server that is one CAN segment.
//! - [`conformance`]: the suite every backend passes.
//!
//! ```no_run
//! use aea_can::{CanBackend, CanFrame, CanId};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let hub = aea_can::hub::Hub::start(aea_can::hub::HubConfig {
//!     listen: "127.0.0.1:0".parse()?,
//!     ..Default::default()
//! })?;
//! let mut a = aea_can::open(&hub.url())?;
//! let mut b = aea_can::open(&hub.url())?;
//! a.send(&CanFrame::new(CanId::standard(0x100)?, &[1, 2])?)?;
//! let rx = b.recv_timeout(std::time::Duration::from_secs(1))?;
//! # Ok(())
//! # }
//! ```

pub mod backend;
pub mod conformance;
pub mod frame;
pub mod hub;
pub mod protocol;
#[cfg(target_os = "linux")]
pub mod socketcan_backend;
pub mod socketcand;
pub mod url;

pub use backend::{BackendIoError, BackendStats, CanBackend};
pub use frame::{CanFrame, CanId, FrameBuildError, RxFrame, candump_line};
#[cfg(target_os = "linux")]
pub use socketcan_backend::SocketCanBackend;
pub use socketcand::SocketcandBackend;
pub use url::{BackendOpenError, BackendUrl, open};
