//! The live view of a running rig: one page in a browser that shows, as the rig runs, the
//! total power against the EMS's threshold, each load channel's supply voltage and
//! power, the ECS's mode and flags, the cabin's temperature and pressure, each node's
//! health on the bus (frames, silence, E2E errors, the EMS's heartbeat and degraded
//! flags) and the view's timing figures; and that injects the contract's faults
//! (`TEST_FaultCmd`) and shows their acknowledgements (`FIU_FaultAck`).
//!
//! Fed from the rig's iceoryx2 telemetry (the trace's columns,
//! `plant_emulator::record::trace`) and from the rig's CAN bus, each drained by a thread
//! of its own; served by threads of their own ([`http`]). Nothing here runs in the rig's
//! loops, and a viewer that stalls or leaves only loses its own events.
//!
//! ```no_run
//! use aea_view::{LiveView, ViewConfig};
//! fn main() -> Result<(), Box<dyn std::error::Error>> {
//!     let view = LiveView::start(&ViewConfig {
//!         listen: "127.0.0.1:8080".into(),
//!         shm: Some("run1234".into()),
//!         can_url: Some("socketcand://127.0.0.1:29536/vcan0".into()),
//!         threshold_kw: Some(105.0),
//!         title: "paper".into(),
//!     })?;
//!     println!("live view at http://{}/", view.addr());
//!     view.stop();
//!     Ok(())
//! }
//! ```

pub mod http;
pub mod sources;
pub mod state;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// What the view attaches to.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewConfig {
    /// The address to serve on (`127.0.0.1:0`: a free port on loopback).
    pub listen: String,
    /// The rig's iceoryx2 instance (`rig.json` `shm`); None: no telemetry.
    pub shm: Option<String>,
    /// The rig's CAN bus (`rig.json` `can_url`); None: no bus figures and no faults.
    pub can_url: Option<String>,
    /// The EMS's threshold, kW, drawn against the total power.
    pub threshold_kw: Option<f64>,
    /// The page's title (the scenario's name).
    pub title: String,
}

/// Why the view could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewStartError {
    /// The listen address is not an address.
    #[error("--listen {addr}: expected HOST:PORT ({reason})")]
    BadAddress {
        /// The address given.
        addr: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The address could not be bound.
    #[error("--listen {addr}: cannot listen: {reason}")]
    Listen {
        /// The address given.
        addr: String,
        /// The OS's reason.
        reason: String,
    },
    /// The rig's shared memory could not be opened.
    #[error("--shm {shm}: {reason}")]
    Shm {
        /// The instance name.
        shm: String,
        /// Why.
        reason: String,
    },
    /// The rig's bus could not be joined.
    #[error("--can {url}: {reason}")]
    Bus {
        /// The URL.
        url: String,
        /// Why.
        reason: String,
    },
}

impl ViewStartError {
    /// True for errors of the input (an address, a name or a URL that is not one).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, Self::BadAddress { .. })
    }
}

/// A running view.
pub struct LiveView {
    addr: SocketAddr,
    server: Arc<tiny_http::Server>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    // The rig's node must outlive its subscriber (the telemetry thread).
    _rig: Option<aea_shm::Rig>,
}

impl LiveView {
    /// Binds `cfg.listen`, attaches to the rig's telemetry and bus, and serves.
    pub fn start(cfg: &ViewConfig) -> Result<Self, ViewStartError> {
        let addr: SocketAddr = cfg.listen.parse().map_err(|e: std::net::AddrParseError| {
            ViewStartError::BadAddress {
                addr: cfg.listen.clone(),
                reason: e.to_string(),
            }
        })?;
        let server = tiny_http::Server::http(addr).map_err(|e| ViewStartError::Listen {
            addr: cfg.listen.clone(),
            reason: e.to_string(),
        })?;
        let bound = server
            .server_addr()
            .to_ip()
            .ok_or_else(|| ViewStartError::Listen {
                addr: cfg.listen.clone(),
                reason: "not an IP socket".into(),
            })?;
        let server = Arc::new(server);
        let stop = Arc::new(AtomicBool::new(false));
        let state = Arc::new(Mutex::new(state::LiveState::new()));
        let mut threads = Vec::new();

        // The telemetry: a subscriber on a node of its own role (`view<pid>`), so that
        // several views can attach to one rig.
        let rig = match &cfg.shm {
            Some(shm) => {
                let err = |e: aea_shm::OpenError| ViewStartError::Shm {
                    shm: shm.clone(),
                    reason: e.to_string(),
                };
                let role = format!("view{}-{}", std::process::id(), next_view_id());
                let rig = aea_shm::Rig::open(shm, &role).map_err(err)?;
                let sub = rig.telemetry_subscriber().map_err(err)?;
                threads.push(sources::spawn_telemetry(sub, state.clone(), stop.clone()));
                Some(rig)
            }
            None => None,
        };
        let faults = match &cfg.can_url {
            Some(url) => {
                let bus = aea_can::open(url).map_err(|e| ViewStartError::Bus {
                    url: url.clone(),
                    reason: e.to_string(),
                })?;
                let (tx, rx) = std::sync::mpsc::channel();
                threads.push(sources::spawn_bus(bus, state.clone(), rx, stop.clone()));
                Some(tx)
            }
            None => None,
        };
        let layout = state::Layout::of_trace();
        let idx = layout.indices();
        let shared = Arc::new(http::Shared {
            state,
            layout,
            idx,
            threshold_kw: cfg.threshold_kw,
            title: cfg.title.clone(),
            clients: Mutex::new(Vec::new()),
            busy: AtomicUsize::new(0),
            faults: Mutex::new(faults),
            stop: stop.clone(),
        });
        let sh = shared.clone();
        threads.push(
            std::thread::Builder::new()
                .name("view-broadcast".into())
                .spawn(move || http::broadcast(sh))
                .expect("spawn the broadcaster"),
        );
        let (srv, sh) = (server.clone(), shared);
        threads.push(
            std::thread::Builder::new()
                .name("view-accept".into())
                .spawn(move || http::serve(srv, sh))
                .expect("spawn the accept loop"),
        );
        Ok(Self {
            addr: bound,
            server,
            stop,
            threads,
            _rig: rig,
        })
    }

    /// The address it serves on (the port chosen when `:0` was asked for).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops serving and detaches from the rig.
    pub fn stop(self) {
        self.stop.store(true, Ordering::SeqCst);
        self.server.unblock();
        for t in self.threads {
            let _ = t.join();
        }
    }
}

fn next_view_id() -> usize {
    static N: AtomicUsize = AtomicUsize::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}
