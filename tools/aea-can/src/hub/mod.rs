//! `aea hub`: the userspace CAN segment. A TCP server that behaves to each
//! client like the socketcand daemon (raw and BCM mode) and to all clients
//! together like one CAN segment: one global order, a bus timestamp, the
//! sender not echoed.
//!
//! Threads: one acceptor, one bus thread (orders, times and fans out every
//! frame), and per client a reader (parses commands) and a writer (drains
//! the client's bounded queue into its socket). A client that stops reading
//! fills only its own queue; what overflows is dropped and counted for that
//! client. With [`HubConfig::bitrate`] the bus thread also models the wire:
//! each frame takes its worst-case stuffed transmission time, and the heads of
//! the nodes' transmit FIFOs win arbitration by lowest identifier.
//!
//! Protocol, as socketcand (`src/state_raw.c`, `src/state_bcm.c`), with these differences:
//! - A full client queue drops frames for that client and counts them
//!   (socketcand drops the client); a bad command gets `< error ... >`
//!   (socketcand logs a `send` syntax error and says nothing).
//! - A client sending more than [`HubConfig::max_message_len`] bytes without
//!   `>`, or [`HubConfig::max_garbage_run`] bytes outside any message, is told
//!   why and disconnected; nobody else notices.
//! - After the `< ok >` of `rawmode`, frames wait [`HubConfig::handshake_grace`]
//!   in the client's queue, so python-can's one-`recv` handshake check sees
//!   `< ok >` alone even on a busy bus.
//! - BCM mode: `send`, `add`/`update`/`delete` (cyclic jobs, first frame one
//!   interval after `add`; `add 0 0 ...` sends once, at once),
//!   `subscribe` (interval = at most one frame per interval) and `unsubscribe`
//!   are served; `filter`, `muxfilter`, `sendrtr`, `fdsend`, `controlmode`
//!   and `isotpmode` are answered with `< error ... not supported ... >`.
//! - Fault insertion: `TEST_FaultCmd` frames (0x7D0) from any client apply bus
//!   faults (drop, delay, corrupt, replay, bus-off, babbling) and are acknowledged
//!   with `FIU_FaultAck` (0x7D1) from the hub; see [`faults`].
//! - Extensions: `< stats >` answers `< stats key=value ... >` (summary, then
//!   one `< stats client ... >` per client); python-can ignores such lines.
//! - Ids are range-checked (standard <= 0x7FF unless written with 8 digits).
//!
//! ```no_run
//! use aea_can::hub::{Hub, HubConfig};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let hub = Hub::start(HubConfig { listen: "127.0.0.1:0".parse()?, ..HubConfig::default() })?;
//! let frames = hub.tap_channel(65_536); // every frame in bus order, for a recorder
//! println!("{}", hub.url()); // socketcand://127.0.0.1:PORT/vcan0
//! let stats = hub.shutdown();
//! # Ok(())
//! # }
//! ```

mod bus;
pub mod faults;
mod session;

use std::fmt;
use std::io;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

use crate::frame::CanFrame;

use bus::BusEvent;
pub(crate) use session::ClientShared;

/// Default listen address of the hub (socketcand's own default port).
pub const DEFAULT_LISTEN: &str = "127.0.0.1:29536";
/// Default channel name served.
pub const DEFAULT_CHANNEL: &str = "vcan0";

/// Identifies a node on the segment: a client connection, or 0 for the hub itself.
pub type NodeId = u64;

/// How the hub is set up.
#[derive(Debug, Clone)]
pub struct HubConfig {
    /// Address to listen on; port 0 picks a free port ([`Hub::local_addr`] tells which).
    pub listen: SocketAddr,
    /// The one bus name clients may `open`.
    pub channel: String,
    /// Bus physics: transmission time and arbitration at this bit rate (bit/s). None: instant.
    pub bitrate: Option<u32>,
    /// Messages a client's outgoing queue holds before frames for it are dropped (and counted).
    pub client_queue_len: usize,
    /// Frames a node may have waiting for the bus before its `send`s block (its TX queue).
    pub node_tx_queue_len: usize,
    /// Pause after the `< ok >` of `rawmode` before frames flow, so that a client
    /// that reads its handshake replies with one `recv` (python-can) gets the
    /// `< ok >` alone. Frames are queued, not lost, meanwhile.
    pub handshake_grace: Duration,
    /// Longest accepted message; a client sending more without `>` is cut off.
    pub max_message_len: usize,
    /// Bytes outside `< >` accepted in a row before the client is cut off.
    pub max_garbage_run: usize,
    /// Kernel send buffer of each client socket (SO_SNDBUF), so that a stuck
    /// client holds a bounded backlog in the kernel too (autotuning would let
    /// it grow to megabytes of stale frames). None: the kernel's autotuning.
    pub client_sndbuf_bytes: Option<usize>,
}

impl Default for HubConfig {
    fn default() -> Self {
        HubConfig {
            listen: DEFAULT_LISTEN
                .parse()
                .unwrap_or(SocketAddr::from(([127, 0, 0, 1], 29536))),
            channel: DEFAULT_CHANNEL.to_string(),
            bitrate: None,
            client_queue_len: 16_384,
            node_tx_queue_len: 1024,
            handshake_grace: Duration::from_millis(50),
            max_message_len: 1024,
            max_garbage_run: 4096,
            client_sndbuf_bytes: Some(128 * 1024),
        }
    }
}

/// Why the hub could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HubStartError {
    /// The listen address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The OS error.
        source: io::Error,
    },
    /// A configuration value is out of range.
    #[error("bad hub configuration: {0}")]
    Config(String),
    /// A thread could not be spawned.
    #[error("cannot start hub thread: {0}")]
    Thread(io::Error),
}

/// One frame as it went over the segment, in bus order (what a recorder taps).
#[derive(Debug, Clone, Copy)]
pub struct BusFrame {
    /// Position in the global bus order, from 1.
    pub seq: u64,
    /// Bus time: end of transmission (with physics) or when the hub ordered it.
    pub timestamp: SystemTime,
    /// The frame.
    pub frame: CanFrame,
    /// Who sent it.
    pub sender: NodeId,
    /// Time it waited for the bus (arbitration, a busy wire): zero without physics.
    pub queue_delay: Duration,
    /// From the hub reading it off the sender's socket to its delivery to the receivers' queues.
    pub hub_latency: Duration,
}

/// A few points of a distribution, in microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Percentiles {
    /// Number of samples.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Maximum.
    pub max_us: f64,
}

/// Per-client counters.
#[derive(Debug, Clone, PartialEq)]
pub struct ClientStats {
    /// Node id.
    pub id: NodeId,
    /// Peer address.
    pub peer: String,
    /// `nobus`, `bcm`, `raw` or `closed`.
    pub mode: &'static str,
    /// Frames this client put on the bus.
    pub frames_from: u64,
    /// Frames written to this client's socket.
    pub frames_to: u64,
    /// Frames for this client dropped because its queue was full.
    pub drops: u64,
    /// Protocol errors (bad commands, garbage).
    pub errors: u64,
    /// Cut off for garbage or an overlong message.
    pub cut_off: bool,
}

/// Statistics of the segment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HubStats {
    /// Time since start.
    pub uptime: Duration,
    /// Bit rate of the physics model, if on.
    pub bitrate: Option<u32>,
    /// Frames that went over the bus.
    pub frames: u64,
    /// Their data bytes.
    pub data_bytes: u64,
    /// Their worst-case stuffed bits on the wire (with interframe space).
    pub wire_bits: u64,
    /// Bus load in percent (bits on the wire / bit rate / uptime); with physics only.
    pub bus_load_pct: Option<f64>,
    /// Highest bus load over a 1 s window of bus time, in percent; with physics only.
    pub bus_load_peak_pct: Option<f64>,
    /// Time frames waited for the bus (physics), in microseconds.
    pub queue_delay: Percentiles,
    /// Hub latency (socket read to delivery), in microseconds.
    pub hub_latency: Percentiles,
    /// Most frames ever pending for the bus at once.
    pub max_pending: usize,
    /// Frames a tap channel dropped because its receiver fell behind.
    pub tap_drops: u64,
    /// Every client seen (the latest 1024).
    pub clients: Vec<ClientStats>,
    /// The fault insertion unit's counters ([`faults`]).
    pub faults: faults::FaultStats,
}

impl HubStats {
    /// Drops over all clients.
    pub fn total_drops(&self) -> u64 {
        self.clients.iter().map(|c| c.drops).sum()
    }

    /// The stats as socketcand-style messages: one summary, one per client.
    pub fn protocol_lines(&self) -> Vec<String> {
        let mut v = vec![format!(
            "< stats uptime_s={:.3} frames={} data_bytes={} wire_bits={} bitrate={} bus_load_pct={} bus_load_peak_pct={} queue_delay_p50_us={:.1} queue_delay_p99_us={:.1} queue_delay_max_us={:.1} hub_latency_p50_us={:.1} hub_latency_p99_us={:.1} max_pending={} clients={} drops={} tap_drops={} >",
            self.uptime.as_secs_f64(),
            self.frames,
            self.data_bytes,
            self.wire_bits,
            self.bitrate.map_or("off".to_string(), |b| b.to_string()),
            self.bus_load_pct
                .map_or("n/a".to_string(), |l| format!("{l:.2}")),
            self.bus_load_peak_pct
                .map_or("n/a".to_string(), |l| format!("{l:.2}")),
            self.queue_delay.p50_us,
            self.queue_delay.p99_us,
            self.queue_delay.max_us,
            self.hub_latency.p50_us,
            self.hub_latency.p99_us,
            self.max_pending,
            self.clients.len(),
            self.total_drops(),
            self.tap_drops,
        )];
        for c in &self.clients {
            v.push(format!(
                "< stats client id={} peer={} mode={} frames_from={} frames_to={} drops={} errors={} cut_off={} >",
                c.id, c.peer, c.mode, c.frames_from, c.frames_to, c.drops, c.errors, c.cut_off as u8
            ));
        }
        v
    }
}

impl fmt::Display for HubStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let up = self.uptime.as_secs_f64();
        writeln!(
            f,
            "frames {} ({:.0}/s), data bytes {}, wire bits {}",
            self.frames,
            if up > 0.0 {
                self.frames as f64 / up
            } else {
                0.0
            },
            self.data_bytes,
            self.wire_bits
        )?;
        match (self.bitrate, self.bus_load_pct) {
            (Some(b), Some(l)) => writeln!(
                f,
                "bitrate {b} bit/s, bus load {l:.2} % (peak 1 s window {:.2} %), queueing delay p50 {:.1} us p99 {:.1} us max {:.1} us, max pending {}",
                self.bus_load_peak_pct.unwrap_or(0.0),
                self.queue_delay.p50_us,
                self.queue_delay.p99_us,
                self.queue_delay.max_us,
                self.max_pending
            )?,
            _ => writeln!(f, "bus physics off")?,
        }
        writeln!(
            f,
            "hub latency p50 {:.1} us p99 {:.1} us max {:.1} us; tap drops {}",
            self.hub_latency.p50_us,
            self.hub_latency.p99_us,
            self.hub_latency.max_us,
            self.tap_drops
        )?;
        for c in &self.clients {
            writeln!(
                f,
                "client {} {} {}: from {} to {} drops {} errors {}{}",
                c.id,
                c.peer,
                c.mode,
                c.frames_from,
                c.frames_to,
                c.drops,
                c.errors,
                if c.cut_off { " (cut off)" } else { "" }
            )?;
        }
        Ok(())
    }
}

/// Every client seen, for statistics.
pub(crate) type Registry = Arc<Mutex<Vec<Arc<ClientShared>>>>;

struct HubShared {
    config: HubConfig,
    shutdown: AtomicBool,
    next_id: AtomicU64,
    clients: Registry,
    tap_drops: Arc<AtomicU64>,
}

/// A running hub. Dropping it shuts it down.
pub struct Hub {
    addr: SocketAddr,
    shared: Arc<HubShared>,
    bus_tx: SyncSender<BusEvent>,
    acceptor: Option<JoinHandle<()>>,
    bus: Option<JoinHandle<()>>,
}

impl fmt::Debug for Hub {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Hub").field("addr", &self.addr).finish()
    }
}

impl Hub {
    /// Binds the listen address and starts serving.
    pub fn start(config: HubConfig) -> Result<Hub, HubStartError> {
        if config.client_queue_len == 0 || config.node_tx_queue_len == 0 {
            return Err(HubStartError::Config(
                "queue lengths must be at least 1".into(),
            ));
        }
        if config.bitrate == Some(0) {
            return Err(HubStartError::Config("bitrate must be above 0".into()));
        }
        if config.channel.is_empty() || config.channel.len() > 15 {
            return Err(HubStartError::Config(format!(
                "channel '{}' must be 1 to 15 bytes",
                config.channel
            )));
        }
        let listener = TcpListener::bind(config.listen).map_err(|source| HubStartError::Bind {
            addr: config.listen,
            source,
        })?;
        let addr = listener
            .local_addr()
            .map_err(|source| HubStartError::Bind {
                addr: config.listen,
                source,
            })?;
        let shared = Arc::new(HubShared {
            config,
            shutdown: AtomicBool::new(false),
            next_id: AtomicU64::new(1),
            clients: Arc::new(Mutex::new(Vec::new())),
            tap_drops: Arc::new(AtomicU64::new(0)),
        });
        let (bus_tx, bus_rx) = mpsc::sync_channel(65_536);
        let bus_state = bus::Bus::new(shared.config.clone(), bus_rx, shared.tap_drops.clone());
        let bus = std::thread::Builder::new()
            .name("hub-bus".into())
            .spawn(move || bus_state.run())
            .map_err(HubStartError::Thread)?;
        let acc_shared = shared.clone();
        let acc_tx = bus_tx.clone();
        let acceptor = std::thread::Builder::new()
            .name("hub-accept".into())
            .spawn(move || accept_loop(listener, acc_shared, acc_tx))
            .map_err(HubStartError::Thread)?;
        Ok(Hub {
            addr,
            shared,
            bus_tx,
            acceptor: Some(acceptor),
            bus: Some(bus),
        })
    }

    /// The address actually bound (the real port when asked for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The channel served.
    pub fn channel(&self) -> &str {
        &self.shared.config.channel
    }

    /// `socketcand://HOST:PORT/CHANNEL` for [`crate::open`].
    pub fn url(&self) -> String {
        format!("socketcand://{}/{}", self.addr, self.shared.config.channel)
    }

    /// Calls `tap` from the bus thread with every frame, in bus order. Keep it
    /// short (a buffered write): the bus waits for it.
    pub fn add_tap(&self, tap: impl FnMut(&BusFrame) + Send + 'static) {
        let _ = self.bus_tx.send(BusEvent::AddTap(Box::new(tap)));
    }

    /// Every frame in bus order through a bounded channel; what the receiver
    /// does not take in time is dropped and counted (`HubStats::tap_drops`).
    pub fn tap_channel(&self, capacity: usize) -> Receiver<BusFrame> {
        let (tx, rx) = mpsc::sync_channel(capacity.max(1));
        let drops = self.shared.tap_drops.clone();
        self.add_tap(move |f| {
            if let Err(mpsc::TrySendError::Full(_)) = tx.try_send(*f) {
                drops.fetch_add(1, Ordering::Relaxed);
            }
        });
        rx
    }

    /// Puts a frame on the bus as node 0 (the hub itself); every client gets it.
    pub fn inject(&self, frame: CanFrame) {
        let _ = self
            .bus_tx
            .send(BusEvent::Frame(bus::Pending::new(0, frame, None)));
    }

    /// Current statistics.
    pub fn stats(&self) -> HubStats {
        bus::request_stats(&self.bus_tx, &self.shared.clients)
    }

    /// Stops accepting, stops the bus, closes every client, and returns the
    /// final statistics: `frames` is exactly the number of frames the taps saw.
    pub fn shutdown(mut self) -> HubStats {
        self.stop()
    }

    fn stop(&mut self) -> HubStats {
        if self.shared.shutdown.swap(true, Ordering::SeqCst) {
            return HubStats::default();
        }
        // Wake the acceptor.
        let mut wake = self.addr;
        if wake.ip().is_unspecified() {
            wake.set_ip([127, 0, 0, 1].into());
        }
        let _ = TcpStream::connect_timeout(&wake, Duration::from_millis(200));
        if let Some(h) = self.acceptor.take() {
            let _ = h.join();
        }
        let (tx, rx) = mpsc::channel();
        let _ = self.bus_tx.send(BusEvent::Shutdown(tx));
        // Joined: every tap has seen its last frame and is dropped (flushed).
        if let Some(h) = self.bus.take() {
            let _ = h.join();
        }
        let mut stats = rx.try_recv().unwrap_or_default();
        if let Ok(clients) = self.shared.clients.lock() {
            stats.clients = clients.iter().map(|c| c.stats()).collect();
            for c in clients.iter() {
                c.close();
            }
        }
        stats
    }
}

impl Drop for Hub {
    fn drop(&mut self) {
        self.stop();
    }
}

fn accept_loop(listener: TcpListener, shared: Arc<HubShared>, bus_tx: SyncSender<BusEvent>) {
    for conn in listener.incoming() {
        if shared.shutdown.load(Ordering::SeqCst) {
            break;
        }
        let stream = match conn {
            Ok(s) => s,
            Err(_) => {
                // EMFILE and friends: back off instead of spinning.
                std::thread::sleep(Duration::from_millis(10));
                continue;
            }
        };
        let id = shared.next_id.fetch_add(1, Ordering::Relaxed);
        match session::spawn(
            id,
            stream,
            &shared.config,
            bus_tx.clone(),
            shared.clients.clone(),
        ) {
            Ok(client) => {
                if let Ok(mut clients) = shared.clients.lock() {
                    clients.push(client);
                    if clients.len() > 1024 {
                        // Forget the oldest closed client.
                        if let Some(pos) = clients.iter().position(|c| c.is_closed()) {
                            clients.remove(pos);
                        }
                    }
                }
            }
            Err(e) => eprintln!("aea hub: cannot serve client {id}: {e}"),
        }
    }
}
