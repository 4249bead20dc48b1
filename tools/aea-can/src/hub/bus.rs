//! The bus thread: one global order, bus time, optional wire physics, fan-out.

use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TryRecvError};
use std::time::{Duration, Instant, SystemTime};

use hdrhistogram::Histogram;

use super::faults::Faults;
use super::session::{self, ClientShared, MODE_BCM, MODE_RAW, Out};
use super::{BusFrame, HubConfig, HubStats, NodeId, Percentiles, Registry};
use crate::frame::{CanFrame, CanId};

/// Window of the peak bus load figure.
const LOAD_WINDOW: Duration = Duration::from_secs(1);

/// A recorder or monitor called with every frame in bus order.
pub(crate) type Tap = Box<dyn FnMut(&BusFrame) + Send>;

/// The bus thread's end of a client.
pub(crate) struct Sink {
    pub(crate) shared: Arc<ClientShared>,
    pub(crate) tx: SyncSender<Out>,
}

/// A frame waiting for the bus.
pub(crate) struct Pending {
    pub(crate) node: NodeId,
    pub(crate) frame: CanFrame,
    arrived: Instant,
    /// The sender's transmit-queue slot, released when the frame has gone.
    pub(crate) credit: Option<Arc<ClientShared>>,
}

impl Pending {
    pub(crate) fn new(node: NodeId, frame: CanFrame, credit: Option<Arc<ClientShared>>) -> Self {
        Pending {
            node,
            frame,
            arrived: Instant::now(),
            credit,
        }
    }
}

/// Cyclic transmission jobs of BCM mode (`add`, `update`, `delete`).
pub(crate) enum CyclicOp {
    Add { frame: CanFrame, interval: Duration },
    Update { frame: CanFrame },
    Delete { id: CanId },
    Clear,
}

pub(crate) enum BusEvent {
    Register(Sink),
    Unregister(NodeId),
    Frame(Pending),
    Cyclic(NodeId, CyclicOp),
    AddTap(Tap),
    Stats(mpsc::Sender<HubStats>),
    /// Stop; the final figures go back through the channel, so that they
    /// count exactly the frames every tap saw.
    Shutdown(mpsc::Sender<HubStats>),
}

struct Job {
    node: NodeId,
    frame: CanFrame,
    interval: Duration,
    due: Instant,
}

struct OnWire {
    p: Pending,
    start: Instant,
    finish: Instant,
}

pub(crate) struct Bus {
    bitrate: Option<u32>,
    rx: Receiver<BusEvent>,
    sinks: Vec<Sink>,
    taps: Vec<Tap>,
    seq: u64,
    base_inst: Instant,
    base_wall: SystemTime,
    fifos: BTreeMap<NodeId, VecDeque<Pending>>,
    n_pending: usize,
    max_pending: usize,
    on_wire: Option<OnWire>,
    jobs: Vec<Job>,
    frames: u64,
    data_bytes: u64,
    wire_bits: u64,
    /// Start of the current 1 s bus-load window, and the bits finished in it.
    window_start: Instant,
    window_bits: u64,
    peak_load_pct: f64,
    queue_hist: Histogram<u64>,
    latency_hist: Histogram<u64>,
    tap_drops: Arc<AtomicU64>,
    /// Fault insertion (`TEST_FaultCmd`), between the nodes and the bus.
    faults: Faults,
}

fn hist() -> Histogram<u64> {
    // ns, 1 ns .. 100 s, 3 significant digits; bounds are valid constants.
    Histogram::new_with_bounds(1, 100_000_000_000, 3)
        .unwrap_or_else(|_| Histogram::new(3).unwrap_or_else(|_| unreachable_hist()))
}

#[allow(clippy::panic)]
fn unreachable_hist() -> Histogram<u64> {
    panic!("hdrhistogram rejected constant bounds")
}

fn percentiles(h: &Histogram<u64>) -> Percentiles {
    if h.is_empty() {
        return Percentiles::default();
    }
    Percentiles {
        count: h.len(),
        p50_us: h.value_at_quantile(0.5) as f64 / 1000.0,
        p99_us: h.value_at_quantile(0.99) as f64 / 1000.0,
        max_us: h.max() as f64 / 1000.0,
    }
}

/// Asks the bus thread for its figures and adds the clients'.
pub(crate) fn request_stats(bus_tx: &SyncSender<BusEvent>, registry: &Registry) -> HubStats {
    let (tx, rx) = mpsc::channel();
    let mut stats = if bus_tx.send(BusEvent::Stats(tx)).is_ok() {
        rx.recv_timeout(Duration::from_secs(2)).unwrap_or_default()
    } else {
        HubStats::default()
    };
    if let Ok(clients) = registry.lock() {
        stats.clients = clients.iter().map(|c| c.stats()).collect();
    }
    stats
}

/// Less timer slack for this thread: wake-ups on a frame's end of
/// transmission land within microseconds instead of the default 50 us.
fn tighten_timer_slack() {
    #[cfg(target_os = "linux")]
    // SAFETY: PR_SET_TIMERSLACK takes one unsigned long argument (nanoseconds)
    // and only changes the calling thread's timer slack; no memory is passed.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
    }
}

impl Bus {
    pub(crate) fn new(
        config: HubConfig,
        rx: Receiver<BusEvent>,
        tap_drops: Arc<AtomicU64>,
    ) -> Self {
        Bus {
            bitrate: config.bitrate,
            rx,
            sinks: Vec::new(),
            taps: Vec::new(),
            seq: 0,
            base_inst: Instant::now(),
            base_wall: SystemTime::now(),
            fifos: BTreeMap::new(),
            n_pending: 0,
            max_pending: 0,
            on_wire: None,
            jobs: Vec::new(),
            frames: 0,
            data_bytes: 0,
            wire_bits: 0,
            window_start: Instant::now(),
            window_bits: 0,
            peak_load_pct: 0.0,
            queue_hist: hist(),
            latency_hist: hist(),
            tap_drops,
            faults: Faults::new(config.bitrate),
        }
    }

    pub(crate) fn run(mut self) {
        if self.bitrate.is_some() {
            tighten_timer_slack();
        }
        loop {
            let now = Instant::now();
            let deadline = [
                self.on_wire.as_ref().map(|w| w.finish),
                self.jobs.iter().map(|j| j.due).min(),
                self.faults.next_due(),
            ]
            .into_iter()
            .flatten()
            .min();
            let ev = match deadline {
                Some(d) if d > now => match self.rx.recv_timeout(d - now) {
                    Ok(e) => Some(e),
                    Err(RecvTimeoutError::Timeout) => None,
                    Err(RecvTimeoutError::Disconnected) => break,
                },
                Some(_) => match self.rx.try_recv() {
                    Ok(e) => Some(e),
                    Err(TryRecvError::Empty) => None,
                    Err(TryRecvError::Disconnected) => break,
                },
                None => match self.rx.recv() {
                    Ok(e) => Some(e),
                    Err(_) => break,
                },
            };
            if let Some(ev) = ev
                && !self.handle(ev)
            {
                break;
            }
            self.advance(Instant::now());
        }
        for s in &self.sinks {
            s.shared.close();
        }
    }

    fn wall(&self, t: Instant) -> SystemTime {
        self.base_wall + t.saturating_duration_since(self.base_inst)
    }

    fn handle(&mut self, ev: BusEvent) -> bool {
        match ev {
            BusEvent::Register(sink) => self.sinks.push(sink),
            BusEvent::Unregister(id) => {
                self.sinks.retain(|s| s.shared.id != id);
                self.jobs.retain(|j| j.node != id);
            }
            BusEvent::Frame(p) => self.submit(p, Instant::now()),
            BusEvent::Cyclic(node, op) => self.cyclic(node, op),
            BusEvent::AddTap(t) => self.taps.push(t),
            BusEvent::Stats(reply) => {
                let _ = reply.send(self.stats());
            }
            BusEvent::Shutdown(reply) => {
                let _ = reply.send(self.stats());
                return false;
            }
        }
        true
    }

    fn cyclic(&mut self, node: NodeId, op: CyclicOp) {
        match op {
            CyclicOp::Add { frame, interval } => {
                self.jobs
                    .retain(|j| !(j.node == node && j.frame.id() == frame.id()));
                if interval.is_zero() {
                    // BCM TX_SETUP without an interval: sent once.
                    self.submit(Pending::new(node, frame, None), Instant::now());
                } else {
                    self.jobs.push(Job {
                        node,
                        frame,
                        interval,
                        due: Instant::now() + interval,
                    });
                }
            }
            CyclicOp::Update { frame } => {
                for j in self
                    .jobs
                    .iter_mut()
                    .filter(|j| j.node == node && j.frame.id() == frame.id())
                {
                    j.frame = frame;
                }
            }
            CyclicOp::Delete { id } => self
                .jobs
                .retain(|j| !(j.node == node && j.frame.id() == id)),
            CyclicOp::Clear => self.jobs.retain(|j| j.node != node),
        }
    }

    /// A node's frame goes through the fault insertion unit, then to the bus with
    /// whatever the unit sends itself (acks, released or babbled frames).
    fn submit(&mut self, p: Pending, now: Instant) {
        if let Some(p) = self.faults.filter(p, now) {
            self.enter(p, now);
        }
        self.flush_faults(now);
    }

    fn flush_faults(&mut self, now: Instant) {
        if self.faults.has_out() {
            for q in self.faults.take_out() {
                self.enter(q, now);
            }
        }
    }

    /// A frame enters the bus: delivered at once, or queued for the wire.
    fn enter(&mut self, p: Pending, now: Instant) {
        if self.bitrate.is_none() {
            let arrived = p.arrived;
            self.deliver(p, arrived, now);
            return;
        }
        self.fifos.entry(p.node).or_default().push_back(p);
        self.n_pending += 1;
        self.max_pending = self.max_pending.max(self.n_pending);
        if self.on_wire.is_none() {
            self.start_next(now);
        }
    }

    /// Ends transmissions that are over by `now`, chains the next ones, fires cyclic jobs.
    fn advance(&mut self, now: Instant) {
        if self.faults.next_due().is_some_and(|t| t <= now) {
            self.faults.due(now);
            self.flush_faults(now);
        }
        while let Some(w) = self.on_wire.take_if(|w| w.finish <= now) {
            let finish = w.finish;
            self.deliver(w.p, w.start, finish);
            self.start_next(finish);
        }
        let mut due = Vec::new();
        for j in self.jobs.iter_mut().filter(|j| j.due <= now) {
            due.push(Pending {
                node: j.node,
                frame: j.frame,
                arrived: j.due,
                credit: None,
            });
            j.due += j.interval;
            if j.due + Duration::from_secs(1) < now {
                j.due = now + j.interval; // far behind (suspended): do not burst
            }
        }
        for p in due {
            self.submit(p, now);
        }
    }

    /// Arbitration at bus time `t`: among the heads of the nodes' FIFOs that
    /// were pending by then, the lowest identifier wins.
    fn start_next(&mut self, t: Instant) {
        let Some(bitrate) = self.bitrate else { return };
        if self.n_pending == 0 {
            return;
        }
        let Some(first) = self
            .fifos
            .values()
            .filter_map(|q| q.front().map(|p| p.arrived))
            .min()
        else {
            return;
        };
        let t = t.max(first); // the bus idled until the first pending frame
        let winner = self
            .fifos
            .iter()
            .filter_map(|(node, q)| q.front().map(|p| (node, p)))
            .filter(|(_, p)| p.arrived <= t)
            .min_by_key(|(_, p)| (p.frame.id().arbitration_key(), p.arrived))
            .map(|(node, _)| *node);
        let Some(node) = winner else { return };
        let Some(p) = self.fifos.get_mut(&node).and_then(|q| q.pop_front()) else {
            return;
        };
        if self.fifos.get(&node).is_some_and(|q| q.is_empty()) {
            self.fifos.remove(&node);
        }
        self.n_pending -= 1;
        let bits = p.frame.worst_case_bits() as u64;
        let ns = bits * 1_000_000_000 / bitrate as u64;
        self.on_wire = Some(OnWire {
            p,
            start: t,
            finish: t + Duration::from_nanos(ns),
        });
    }

    fn deliver(&mut self, p: Pending, start: Instant, finish: Instant) {
        if let Some(c) = &p.credit {
            c.release_tx();
        }
        self.seq += 1;
        self.frames += 1;
        self.data_bytes += p.frame.dlc() as u64;
        self.wire_bits += p.frame.worst_case_bits() as u64;
        if let Some(rate) = self.bitrate {
            // Bus load per 1 s window of bus time (ends of transmission).
            while finish.saturating_duration_since(self.window_start) >= LOAD_WINDOW {
                let load =
                    100.0 * self.window_bits as f64 / rate as f64 / LOAD_WINDOW.as_secs_f64();
                self.peak_load_pct = self.peak_load_pct.max(load);
                self.window_bits = 0;
                self.window_start += LOAD_WINDOW;
            }
            self.window_bits += p.frame.worst_case_bits() as u64;
        }
        let now = Instant::now();
        let queue_delay = start.saturating_duration_since(p.arrived);
        let hub_latency = now.saturating_duration_since(p.arrived);
        self.queue_hist
            .saturating_record(queue_delay.as_nanos().max(1) as u64);
        self.latency_hist
            .saturating_record(hub_latency.as_nanos().max(1) as u64);
        let bf = BusFrame {
            seq: self.seq,
            timestamp: self.wall(finish),
            frame: p.frame,
            sender: p.node,
            queue_delay,
            hub_latency,
        };
        for t in &mut self.taps {
            t(&bf);
        }
        let mut dead = false;
        for sink in &self.sinks {
            if sink.shared.id == bf.sender {
                continue; // no own-message loopback, as socketcand
            }
            let bcm = match sink.shared.mode() {
                MODE_RAW => false,
                MODE_BCM if sink.shared.bcm_wants(&bf.frame, now) => true,
                _ => continue,
            };
            dead |= !session::offer(
                sink,
                Out::Frame {
                    frame: bf.frame,
                    ts: bf.timestamp,
                    bcm,
                },
            );
        }
        if dead {
            self.sinks.retain(|s| !s.shared.is_closed());
        }
    }

    fn stats(&self) -> HubStats {
        let uptime = self.base_inst.elapsed();
        HubStats {
            uptime,
            bitrate: self.bitrate,
            frames: self.frames,
            data_bytes: self.data_bytes,
            wire_bits: self.wire_bits,
            bus_load_pct: self.bitrate.map(|b| {
                let s = uptime.as_secs_f64();
                if s > 0.0 {
                    100.0 * self.wire_bits as f64 / b as f64 / s
                } else {
                    0.0
                }
            }),
            bus_load_peak_pct: self.bitrate.map(|b| {
                // The window in progress counts over the time it has run (at least 100 ms).
                let run = self.window_start.elapsed().max(Duration::from_millis(100));
                let current = 100.0 * self.window_bits as f64 / b as f64 / run.as_secs_f64();
                self.peak_load_pct.max(current.min(100.0))
            }),
            queue_delay: percentiles(&self.queue_hist),
            hub_latency: percentiles(&self.latency_hist),
            max_pending: self.max_pending,
            tap_drops: self.tap_drops.load(Ordering::Relaxed),
            clients: Vec::new(),
            faults: self.faults.stats(),
        }
    }
}
