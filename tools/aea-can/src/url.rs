//! Backend selection by a URL-like argument (design.md, Transports).
//!
//! ```
//! use aea_can::BackendUrl;
//! # fn main() -> Result<(), aea_can::BackendOpenError> {
//! let url: BackendUrl = "socketcand://127.0.0.1:29536/vcan0".parse()?;
//! assert_eq!(url, BackendUrl::Socketcand { host: "127.0.0.1".into(), port: 29536, channel: "vcan0".into() });
//! assert_eq!("socketcan:vcan0".parse::<BackendUrl>()?, BackendUrl::SocketCan { iface: "vcan0".into() });
//! # Ok(())
//! # }
//! ```

use std::fmt;
use std::io;
use std::str::FromStr;

use crate::backend::CanBackend;

/// Why a backend could not be opened.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BackendOpenError {
    /// The URL is not of a known form.
    #[error(
        "bad CAN URL '{url}': {reason} (expected socketcan:IFACE or socketcand://HOST:PORT/CHANNEL)"
    )]
    BadUrl {
        /// The URL as given.
        url: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The TCP connection to the socketcand server failed.
    #[error("cannot connect to socketcand server {addr}: {source}")]
    Connect {
        /// host:port.
        addr: String,
        /// The OS error.
        source: io::Error,
    },
    /// The server did not answer the handshake as socketcand does.
    #[error("socketcand handshake with {addr} failed: expected '{expected}', got '{got}'")]
    Handshake {
        /// host:port.
        addr: String,
        /// The message expected.
        expected: String,
        /// What came instead.
        got: String,
    },
    /// The kernel CAN interface cannot be opened (missing, down, no CAN in the kernel).
    #[error("cannot open CAN interface '{iface}': {source}")]
    Interface {
        /// Interface name.
        iface: String,
        /// The OS error.
        source: io::Error,
    },
    /// The backend does not exist on this platform.
    #[error("{0} is not available on this platform")]
    Unsupported(String),
}

/// A parsed backend URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BackendUrl {
    /// `socketcan:IFACE`: the Linux kernel interface.
    SocketCan {
        /// Interface name, at most 15 bytes (`vcan0`, `can0`).
        iface: String,
    },
    /// `socketcand://HOST:PORT/CHANNEL`: a socketcand server (daemon or hub).
    Socketcand {
        /// Host name or address.
        host: String,
        /// TCP port.
        port: u16,
        /// The bus to open on the server.
        channel: String,
    },
}

impl fmt::Display for BackendUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BackendUrl::SocketCan { iface } => write!(f, "socketcan:{iface}"),
            BackendUrl::Socketcand {
                host,
                port,
                channel,
            } => write!(f, "socketcand://{host}:{port}/{channel}"),
        }
    }
}

fn bad(url: &str, reason: impl Into<String>) -> BackendOpenError {
    BackendOpenError::BadUrl {
        url: url.to_string(),
        reason: reason.into(),
    }
}

fn check_name(url: &str, what: &str, name: &str) -> Result<(), BackendOpenError> {
    if name.is_empty() {
        return Err(bad(url, format!("empty {what}")));
    }
    if name.len() > 15 {
        return Err(bad(url, format!("{what} '{name}' longer than 15 bytes")));
    }
    if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.')
    {
        return Err(bad(
            url,
            format!("{what} '{name}' has characters other than A-Z a-z 0-9 _ - ."),
        ));
    }
    Ok(())
}

impl FromStr for BackendUrl {
    type Err = BackendOpenError;

    fn from_str(url: &str) -> Result<Self, Self::Err> {
        if let Some(rest) = url.strip_prefix("socketcand://") {
            let (hostport, channel) = rest
                .split_once('/')
                .ok_or_else(|| bad(url, "missing /CHANNEL"))?;
            let (host, port) = hostport
                .rsplit_once(':')
                .ok_or_else(|| bad(url, "missing :PORT"))?;
            let host = host.trim_start_matches('[').trim_end_matches(']');
            if host.is_empty() {
                return Err(bad(url, "empty host"));
            }
            let port: u16 = port
                .parse()
                .map_err(|_| bad(url, format!("port '{port}' is not a number 0-65535")))?;
            if port == 0 {
                return Err(bad(url, "port 0"));
            }
            check_name(url, "channel", channel)?;
            Ok(BackendUrl::Socketcand {
                host: host.to_string(),
                port,
                channel: channel.to_string(),
            })
        } else if let Some(iface) = url.strip_prefix("socketcan:") {
            let iface = iface.trim_start_matches("//");
            check_name(url, "interface", iface)?;
            Ok(BackendUrl::SocketCan {
                iface: iface.to_string(),
            })
        } else {
            Err(bad(url, "unknown scheme"))
        }
    }
}

impl BackendUrl {
    /// Opens the backend this URL names.
    pub fn open(&self) -> Result<Box<dyn CanBackend>, BackendOpenError> {
        match self {
            BackendUrl::Socketcand {
                host,
                port,
                channel,
            } => Ok(Box::new(crate::socketcand::SocketcandBackend::connect(
                host, *port, channel,
            )?)),
            BackendUrl::SocketCan { iface } => open_socketcan(iface),
        }
    }
}

#[cfg(target_os = "linux")]
fn open_socketcan(iface: &str) -> Result<Box<dyn CanBackend>, BackendOpenError> {
    Ok(Box::new(crate::socketcan_backend::SocketCanBackend::open(
        iface,
    )?))
}

#[cfg(not(target_os = "linux"))]
fn open_socketcan(_iface: &str) -> Result<Box<dyn CanBackend>, BackendOpenError> {
    Err(BackendOpenError::Unsupported("SocketCAN".into()))
}

/// Parses and opens a backend URL in one step.
///
/// ```no_run
/// # fn main() -> Result<(), aea_can::BackendOpenError> {
/// let mut bus = aea_can::open("socketcand://127.0.0.1:29536/vcan0")?;
/// # Ok(())
/// # }
/// ```
pub fn open(url: &str) -> Result<Box<dyn CanBackend>, BackendOpenError> {
    url.parse::<BackendUrl>()?.open()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_urls_clearly() {
        for (u, what) in [
            ("can0", "unknown scheme"),
            ("socketcand://127.0.0.1/vcan0", ":PORT"),
            ("socketcand://127.0.0.1:29536", "/CHANNEL"),
            ("socketcand://127.0.0.1:x/vcan0", "port 'x'"),
            ("socketcand://:29536/vcan0", "empty host"),
            ("socketcan:", "empty interface"),
            ("socketcan:averyveryverylongname", "longer than 15"),
            ("socketcan:vc an0", "characters"),
        ] {
            let e = u.parse::<BackendUrl>().unwrap_err().to_string();
            assert!(e.contains(what), "{u}: {e}");
        }
    }

    #[test]
    fn round_trips() {
        for u in ["socketcan:can0", "socketcand://localhost:29536/vcan0"] {
            assert_eq!(u.parse::<BackendUrl>().unwrap().to_string(), u);
        }
        assert_eq!(
            "socketcand://[::1]:1/x".parse::<BackendUrl>().unwrap(),
            BackendUrl::Socketcand {
                host: "::1".into(),
                port: 1,
                channel: "x".into()
            }
        );
    }
}
