//! One client of the hub: a reader thread that parses its commands and a
//! writer thread that drains its bounded queue into its socket.

use std::io::{Read, Write};
use std::net::{Shutdown, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant, SystemTime};

use super::bus::{self, BusEvent, CyclicOp, Pending, Sink};
use super::{ClientStats, HubConfig, NodeId, Registry};
use crate::frame::{CanFrame, CanId};
use crate::protocol::{self, Piece, Splitter};

pub(crate) const MODE_NOBUS: u8 = 0;
pub(crate) const MODE_BCM: u8 = 1;
pub(crate) const MODE_RAW: u8 = 2;
pub(crate) const MODE_CLOSED: u8 = 3;

/// What the writer thread of a client is asked to write.
pub(crate) enum Out {
    /// A frame from the bus, formatted for raw or BCM mode.
    Frame {
        frame: CanFrame,
        ts: SystemTime,
        bcm: bool,
    },
    /// A reply (`< ok >`, `< echo >`, `< error ... >`, `< stats ... >`).
    Text(String),
    /// Change the session mode, then write `reply`, then pause `grace`.
    Switch {
        mode: u8,
        reply: &'static str,
        grace: Duration,
    },
    /// Flush and close the connection.
    Close,
}

/// A BCM-mode subscription (`< subscribe sec usec id >`).
#[derive(Debug, Clone)]
pub(crate) struct Subscription {
    id: CanId,
    interval: Duration,
    last: Option<Instant>,
}

/// What the hub, the bus thread and both threads of a client share.
pub(crate) struct ClientShared {
    pub(crate) id: NodeId,
    peer: String,
    mode: AtomicU8,
    subs: Mutex<Vec<Subscription>>,
    pub(crate) frames_from: AtomicU64,
    pub(crate) frames_to: AtomicU64,
    pub(crate) drops: AtomicU64,
    pub(crate) errors: AtomicU64,
    cut_off: AtomicBool,
    in_flight: Mutex<usize>,
    in_flight_cv: Condvar,
    in_flight_max: usize,
    stream: TcpStream,
}

impl ClientShared {
    pub(crate) fn mode(&self) -> u8 {
        self.mode.load(Ordering::Acquire)
    }

    pub(crate) fn is_closed(&self) -> bool {
        self.mode() == MODE_CLOSED
    }

    /// Closes the connection; both threads of the client end.
    pub(crate) fn close(&self) {
        self.mode.store(MODE_CLOSED, Ordering::Release);
        let _ = self.stream.shutdown(Shutdown::Both);
        self.in_flight_cv.notify_all();
    }

    /// Waits for room in this node's transmit queue. False when closed.
    fn acquire_tx(&self) -> bool {
        let Ok(mut n) = self.in_flight.lock() else {
            return false;
        };
        while *n >= self.in_flight_max {
            if self.is_closed() {
                return false;
            }
            n = match self
                .in_flight_cv
                .wait_timeout(n, Duration::from_millis(100))
            {
                Ok((g, _)) => g,
                Err(_) => return false,
            };
        }
        *n += 1;
        true
    }

    /// A frame of this node left its transmit queue.
    pub(crate) fn release_tx(&self) {
        if let Ok(mut n) = self.in_flight.lock() {
            *n = n.saturating_sub(1);
        }
        self.in_flight_cv.notify_one();
    }

    /// In BCM mode: does a subscription let this frame through now?
    pub(crate) fn bcm_wants(&self, frame: &CanFrame, now: Instant) -> bool {
        let Ok(mut subs) = self.subs.lock() else {
            return false;
        };
        let Some(s) = subs.iter_mut().find(|s| s.id == frame.id()) else {
            return false;
        };
        if let Some(last) = s.last
            && now.duration_since(last) < s.interval
        {
            return false;
        }
        s.last = Some(now);
        true
    }

    pub(crate) fn stats(&self) -> ClientStats {
        ClientStats {
            id: self.id,
            peer: self.peer.clone(),
            mode: match self.mode() {
                MODE_NOBUS => "nobus",
                MODE_BCM => "bcm",
                MODE_RAW => "raw",
                _ => "closed",
            },
            frames_from: self.frames_from.load(Ordering::Relaxed),
            frames_to: self.frames_to.load(Ordering::Relaxed),
            drops: self.drops.load(Ordering::Relaxed),
            errors: self.errors.load(Ordering::Relaxed),
            cut_off: self.cut_off.load(Ordering::Relaxed),
        }
    }
}

/// Starts serving one accepted connection.
pub(crate) fn spawn(
    id: NodeId,
    stream: TcpStream,
    config: &HubConfig,
    bus_tx: SyncSender<BusEvent>,
    registry: Registry,
) -> std::io::Result<Arc<ClientShared>> {
    stream.set_nodelay(true)?;
    if let Some(bytes) = config.client_sndbuf_bytes {
        set_sndbuf(&stream, bytes);
    }
    let peer = stream
        .peer_addr()
        .map(|a| a.to_string())
        .unwrap_or_else(|_| "?".into());
    let write_stream = stream.try_clone()?;
    let shared = Arc::new(ClientShared {
        id,
        peer,
        mode: AtomicU8::new(MODE_NOBUS),
        subs: Mutex::new(Vec::new()),
        frames_from: AtomicU64::new(0),
        frames_to: AtomicU64::new(0),
        drops: AtomicU64::new(0),
        errors: AtomicU64::new(0),
        cut_off: AtomicBool::new(false),
        in_flight: Mutex::new(0),
        in_flight_cv: Condvar::new(),
        in_flight_max: config.node_tx_queue_len,
        stream: stream.try_clone()?,
    });
    let (tx, rx) = mpsc::sync_channel(config.client_queue_len);
    // The greeting goes first, before the bus knows the client.
    let _ = tx.try_send(Out::Text("< hi >".into()));
    if bus_tx
        .send(BusEvent::Register(Sink {
            shared: shared.clone(),
            tx: tx.clone(),
        }))
        .is_err()
    {
        return Err(std::io::Error::other("hub is shutting down"));
    }
    let w_shared = shared.clone();
    std::thread::Builder::new()
        .name(format!("hub-w{id}"))
        .spawn(move || writer(w_shared, write_stream, rx))?;
    let reader = Reader {
        shared: shared.clone(),
        stream,
        tx,
        bus_tx,
        registry,
        channel: config.channel.clone(),
        grace: config.handshake_grace,
        max_message_len: config.max_message_len,
        max_garbage_run: config.max_garbage_run,
        mode: MODE_NOBUS,
    };
    std::thread::Builder::new()
        .name(format!("hub-r{id}"))
        .spawn(move || reader.run())?;
    Ok(shared)
}

#[cfg(target_os = "linux")]
fn set_sndbuf(stream: &TcpStream, bytes: usize) {
    use std::os::fd::AsRawFd;
    let v: libc::c_int = bytes.min(i32::MAX as usize) as libc::c_int;
    // SAFETY: the fd is open (owned by `stream`, borrowed for the call); the
    // option value points to a c_int that lives across the call, and its size is passed.
    unsafe {
        libc::setsockopt(
            stream.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            (&v as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

#[cfg(not(target_os = "linux"))]
fn set_sndbuf(_stream: &TcpStream, _bytes: usize) {}

/// Batch limit of one socket write.
const WRITE_BATCH: usize = 32 * 1024;

fn writer(shared: Arc<ClientShared>, mut stream: TcpStream, rx: Receiver<Out>) {
    let mut buf = String::with_capacity(WRITE_BATCH + 256);
    'outer: while let Ok(first) = rx.recv() {
        let mut next = Some(first);
        let mut frames = 0u64;
        let mut close = false;
        let mut switch: Option<(u8, &'static str, Duration)> = None;
        while let Some(m) = next.take() {
            match m {
                Out::Frame { frame, ts, bcm } => {
                    if bcm {
                        protocol::write_bcm_frame(&mut buf, &frame, ts);
                    } else {
                        protocol::write_raw_frame(&mut buf, &frame, ts);
                    }
                    frames += 1;
                }
                Out::Text(t) => buf.push_str(&t),
                Out::Switch { mode, reply, grace } => {
                    switch = Some((mode, reply, grace));
                    break;
                }
                Out::Close => {
                    close = true;
                    break;
                }
            }
            if buf.len() < WRITE_BATCH {
                next = rx.try_recv().ok();
            }
        }
        if !buf.is_empty() {
            if stream.write_all(buf.as_bytes()).is_err() {
                break 'outer;
            }
            buf.clear();
            shared.frames_to.fetch_add(frames, Ordering::Relaxed);
        }
        if let Some((mode, reply, grace)) = switch {
            // The mode changes before the reply is on the wire: a frame sent
            // by anyone after the client saw its `< ok >` is delivered to it.
            let switched = shared
                .mode
                .fetch_update(Ordering::AcqRel, Ordering::Acquire, |m| {
                    (m != MODE_CLOSED).then_some(mode)
                })
                .is_ok();
            if !switched {
                break 'outer;
            }
            if stream.write_all(reply.as_bytes()).is_err() {
                break 'outer;
            }
            if !grace.is_zero() {
                std::thread::sleep(grace);
            }
        }
        if close {
            break 'outer;
        }
    }
    let _ = stream.flush();
    shared.close();
}

struct Reader {
    shared: Arc<ClientShared>,
    stream: TcpStream,
    tx: SyncSender<Out>,
    bus_tx: SyncSender<BusEvent>,
    registry: Registry,
    channel: String,
    grace: Duration,
    max_message_len: usize,
    max_garbage_run: usize,
    /// The mode as the reader sees it (the writer publishes it to the bus).
    mode: u8,
}

/// Keeps an error text free of the protocol's brackets.
fn clean(s: &str) -> String {
    let s: String = s
        .chars()
        .take(200)
        .map(|c| {
            if c == '<' || c == '>' || c.is_control() {
                '?'
            } else {
                c
            }
        })
        .collect();
    s
}

impl Reader {
    fn run(mut self) {
        let mut buf = vec![0u8; 16 * 1024];
        let mut splitter = Splitter::new(self.max_message_len);
        let mut garbage_run = 0usize;
        let mut pieces = Vec::new();
        'outer: loop {
            let n = match self.stream.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
            };
            splitter.push(&buf[..n], |p| pieces.push(p));
            for p in pieces.drain(..) {
                match p {
                    Piece::Message(m) => {
                        garbage_run = 0;
                        if !self.command(&m) {
                            break 'outer;
                        }
                    }
                    Piece::Garbage(k) => {
                        self.shared.errors.fetch_add(1, Ordering::Relaxed);
                        garbage_run += k;
                        if garbage_run > self.max_garbage_run {
                            self.cut_off(&format!(
                                "more than {} bytes outside any message, closing",
                                self.max_garbage_run
                            ));
                            break 'outer;
                        }
                        if !self.reply(format!("< error ignored {k} bytes outside any message >")) {
                            break 'outer;
                        }
                    }
                    Piece::Overlong => {
                        self.shared.errors.fetch_add(1, Ordering::Relaxed);
                        self.cut_off(&format!(
                            "message longer than {} bytes without >, closing",
                            self.max_message_len
                        ));
                        break 'outer;
                    }
                }
            }
        }
        let _ = self.bus_tx.send(BusEvent::Unregister(self.shared.id));
        match self.tx.try_send(Out::Close) {
            Ok(()) => {}
            Err(_) => self.shared.close(),
        }
    }

    fn cut_off(&self, why: &str) {
        self.shared.cut_off.store(true, Ordering::Relaxed);
        let _ = self
            .tx
            .try_send(Out::Text(format!("< error {} >", clean(why))));
        let _ = self.tx.try_send(Out::Close);
        // If the queue is full the client is not reading either: close now.
        let s = self.shared.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(500));
            s.close();
        });
    }

    /// Queues a reply (blocks while this client's own queue is full). False if gone.
    fn reply(&self, text: String) -> bool {
        self.tx.send(Out::Text(text)).is_ok()
    }

    fn error(&self, why: &str) -> bool {
        self.shared.errors.fetch_add(1, Ordering::Relaxed);
        self.reply(format!("< error {} >", clean(why)))
    }

    fn switch(&mut self, mode: u8, grace: Duration) -> bool {
        self.mode = mode;
        self.tx
            .send(Out::Switch {
                mode,
                reply: "< ok >",
                grace,
            })
            .is_ok()
    }

    fn cyclic(&self, op: CyclicOp) -> bool {
        self.bus_tx
            .send(BusEvent::Cyclic(self.shared.id, op))
            .is_ok()
    }

    /// Handles one message; false when the session must end.
    fn command(&mut self, msg: &str) -> bool {
        let w = protocol::words(msg);
        let Some(&cmd) = w.first() else {
            return self.error("empty command");
        };
        let args = &w[1..];
        match cmd {
            "echo" => return self.reply(msg.to_string()),
            "stats" => {
                let stats = bus::request_stats(&self.bus_tx, &self.registry);
                for line in stats.protocol_lines() {
                    if !self.reply(line) {
                        return false;
                    }
                }
                return true;
            }
            _ => {}
        }
        if self.mode == MODE_NOBUS {
            return match cmd {
                "open" => match args {
                    [ch] if *ch == self.channel => self.switch(MODE_BCM, Duration::ZERO),
                    [ch] => self.error(&format!(
                        "could not open bus '{ch}': this hub serves '{}'",
                        self.channel
                    )),
                    _ => self.error("syntax: < open CHANNEL >"),
                },
                _ => self.error(&format!("'{cmd}' before < open {} >", self.channel)),
            };
        }
        match cmd {
            "open" => self.error("a bus is already open"),
            "rawmode" => {
                if let Ok(mut s) = self.shared.subs.lock() {
                    s.clear();
                }
                self.cyclic(CyclicOp::Clear) && self.switch(MODE_RAW, self.grace)
            }
            "bcmmode" => self.cyclic(CyclicOp::Clear) && self.switch(MODE_BCM, Duration::ZERO),
            "send" => match protocol::parse_frame_tokens(args) {
                Ok(frame) => self.send(frame),
                Err(e) => self.error(&format!("syntax error in send command: {e}")),
            },
            "fdsend" | "fdframe" => self.error(&format!(
                "'{cmd}' is not supported by aea hub (classic CAN 2.0 only)"
            )),
            "controlmode" | "isotpmode" => self.error(&format!(
                "'{cmd}' is not supported by aea hub (raw and bcm mode only)"
            )),
            _ if self.mode == MODE_BCM => self.bcm_command(cmd, args),
            _ => self.error("unknown command"),
        }
    }

    fn send(&self, frame: CanFrame) -> bool {
        if !self.shared.acquire_tx() {
            return false;
        }
        self.shared.frames_from.fetch_add(1, Ordering::Relaxed);
        self.bus_tx
            .send(BusEvent::Frame(Pending::new(
                self.shared.id,
                frame,
                Some(self.shared.clone()),
            )))
            .is_ok()
    }

    fn bcm_command(&mut self, cmd: &str, args: &[&str]) -> bool {
        let interval = |s: &str, us: &str| -> Result<Duration, String> {
            let s: u64 = s.parse().map_err(|_| format!("bad seconds '{s}'"))?;
            let us: u64 = us.parse().map_err(|_| format!("bad microseconds '{us}'"))?;
            // Bounded: an interval near u64::MAX seconds overflowed `Instant + Duration`
            // in the bus thread and took the whole segment down (found by fuzzing).
            Duration::from_secs(s)
                .checked_add(Duration::from_micros(us))
                .filter(|d| *d <= MAX_BCM_INTERVAL)
                .ok_or_else(|| format!("interval {s} s {us} us: expected at most one day"))
        };
        match cmd {
            "add" => {
                let r = (|| {
                    if args.len() < 4 {
                        return Err("syntax: < add SEC USEC ID DLC DATA... >".to_string());
                    }
                    Ok((
                        interval(args[0], args[1])?,
                        protocol::parse_frame_tokens(&args[2..])?,
                    ))
                })();
                match r {
                    Ok((interval, frame)) => self.cyclic(CyclicOp::Add { frame, interval }),
                    Err(e) => self.error(&format!("syntax error in add command: {e}")),
                }
            }
            "update" => match protocol::parse_frame_tokens(args) {
                Ok(frame) => self.cyclic(CyclicOp::Update { frame }),
                Err(e) => self.error(&format!("syntax error in update command: {e}")),
            },
            "delete" => match args {
                [id] => match protocol::parse_id(id) {
                    Ok(id) => self.cyclic(CyclicOp::Delete { id }),
                    Err(e) => self.error(&format!("syntax error in delete command: {e}")),
                },
                _ => self.error("syntax: < delete ID >"),
            },
            "subscribe" => {
                let r = match args {
                    [s, us, id] => interval(s, us).and_then(|iv| Ok((iv, protocol::parse_id(id)?))),
                    _ => Err("syntax: < subscribe SEC USEC ID >".into()),
                };
                match r {
                    Ok((interval, id)) => {
                        if let Ok(mut subs) = self.shared.subs.lock() {
                            subs.retain(|s| s.id != id);
                            subs.push(Subscription {
                                id,
                                interval,
                                last: None,
                            });
                        }
                        true
                    }
                    Err(e) => self.error(&format!("syntax error in subscribe command: {e}")),
                }
            }
            "unsubscribe" => match args {
                [id] => match protocol::parse_id(id) {
                    Ok(id) => {
                        if let Ok(mut subs) = self.shared.subs.lock() {
                            subs.retain(|s| s.id != id);
                        }
                        true
                    }
                    Err(e) => self.error(&format!("syntax error in unsubscribe command: {e}")),
                },
                _ => self.error("syntax: < unsubscribe ID >"),
            },
            "filter" | "muxfilter" | "sendrtr" => self.error(&format!(
                "'{cmd}' is not supported by aea hub (use subscribe, or rawmode)"
            )),
            _ => self.error("unknown command"),
        }
    }
}

/// Longest BCM interval accepted (`add`, `subscribe`).
pub(crate) const MAX_BCM_INTERVAL: Duration = Duration::from_secs(86_400);

/// Sends on a client's queue without blocking; counts a drop when full.
pub(crate) fn offer(sink: &Sink, out: Out) -> bool {
    match sink.tx.try_send(out) {
        Ok(()) => true,
        Err(TrySendError::Full(_)) => {
            sink.shared.drops.fetch_add(1, Ordering::Relaxed);
            true
        }
        Err(TrySendError::Disconnected(_)) => false,
    }
}
