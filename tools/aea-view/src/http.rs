//! The server: one page and its scripts, a stream of server-sent events, and the
//! fault-injection endpoint, on `tiny_http` (a small, maintained, thread-per-connection
//! HTTP/1.1 server: no async runtime to build for one page and a handful of viewers).
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the page (`assets/index.html`, `assets/app.js`, uPlot) |
//! | `GET /api/layout` | the plotted columns by group, the threshold, the fault kinds |
//! | `GET /api/state` | the newest status (health, ECS, EMS, faults, timing) as JSON |
//! | `GET /events` | server-sent events: the history first, then every 50 ms the new rows and the status |
//! | `POST /api/fault` | `{"kind": "GEN_FAIL", "target": 0, "param": 0, "duration_s": 0.5}`: a `TEST_FaultCmd` on the bus |
//!
//! A viewer never holds up anything but its own connection: the broadcaster hands each
//! viewer's thread its events through a bounded queue ([`CLIENT_QUEUE`]) and drops the
//! event (counted) when the queue is full; a viewer that disconnects is forgotten at the
//! next event.

use crate::sources::{FaultOrder, FaultRequest};
use crate::state::{Layout, LiveState};
use can_dbc::contract::{EcsMode, FaultKind};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{Sender, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Events a viewer may be behind before its events are dropped.
pub const CLIENT_QUEUE: usize = 8;
/// Viewers (event streams) at most; more are answered 503.
pub const MAX_VIEWERS: usize = 16;
/// Requests handled at once at most (the streams included); more are answered 503.
pub const MAX_REQUESTS: usize = 64;
/// The broadcast period.
pub const EVENT_PERIOD: Duration = Duration::from_millis(50);
/// Rows in one live event at most (a lock-step run makes hundreds a second).
pub const ROWS_PER_EVENT: usize = 100;
/// Rows of history a new viewer gets at most.
pub const HISTORY_EVENT_ROWS: usize = 2000;

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const UPLOT_JS: &str = include_str!("../assets/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../assets/uPlot.min.css");

/// What the server shares with its threads.
pub struct Shared {
    /// The rig as the view sees it.
    pub state: Arc<Mutex<LiveState>>,
    /// The columns sent.
    pub layout: Layout,
    /// Their indices in a trace row.
    pub idx: Vec<usize>,
    /// The EMS's threshold, kW, if known.
    pub threshold_kw: Option<f64>,
    /// A title for the page.
    pub title: String,
    /// The viewers' queues.
    pub clients: Mutex<Vec<SyncSender<Arc<str>>>>,
    /// Requests being handled.
    pub busy: AtomicUsize,
    /// To the bus thread.
    pub faults: Mutex<Option<Sender<FaultOrder>>>,
    /// Set to end every thread.
    pub stop: Arc<AtomicBool>,
}

#[derive(Serialize)]
struct FaultKindInfo {
    name: &'static str,
    raw: u8,
    applier: &'static str,
}

#[derive(Serialize)]
struct LayoutReply<'a> {
    title: &'a str,
    layout: &'a Layout,
    threshold_kw: Option<f64>,
    fault_kinds: Vec<FaultKindInfo>,
    ecs_modes: Vec<&'static str>,
    can: bool,
}

#[derive(Serialize)]
struct Status<'a> {
    nodes: &'a std::collections::BTreeMap<&'static str, crate::state::NodeHealth>,
    ems: &'a crate::state::EmsHealth,
    ecs: &'a crate::state::EcsHealth,
    channels: &'a [crate::state::ChannelMeas],
    sent: &'a std::collections::VecDeque<crate::state::SentFault>,
    acks: &'a std::collections::VecDeque<crate::state::FaultAck>,
    timing: &'a crate::state::ViewTiming,
    bus_error: &'a Option<String>,
    telemetry_error: &'a Option<String>,
}

fn status_json(s: &LiveState) -> serde_json::Value {
    serde_json::to_value(status_of(s)).unwrap_or(serde_json::Value::Null)
}

fn status_of(s: &LiveState) -> Status<'_> {
    Status {
        nodes: &s.nodes,
        ems: &s.ems,
        ecs: &s.ecs,
        channels: &s.channels,
        sent: &s.sent,
        acks: &s.acks,
        timing: &s.timing,
        bus_error: &s.bus_error,
        telemetry_error: &s.telemetry_error,
    }
}

/// One event: `rows` (arrays of the layout's columns) and the status.
fn event(s: &LiveState, sh: &Shared, after: u64, max_rows: usize, kind: &str) -> String {
    let rows = s.rows_after(after, &sh.idx, max_rows);
    // NaN is not JSON: a missing value is sent as null.
    let rows: Vec<Vec<Option<f32>>> = rows
        .into_iter()
        .map(|r| r.into_iter().map(|v| v.is_finite().then_some(v)).collect())
        .collect();
    // A struct, not `json!`: serde_json writes an f32 in its shortest form (150.1), a
    // `Value` would widen it to f64 first (150.10000610351562).
    #[derive(Serialize)]
    struct Event<'a> {
        kind: &'a str,
        seq: u64,
        rows: Vec<Vec<Option<f32>>>,
        status: Status<'a>,
    }
    let ev = Event {
        kind,
        seq: s.last_seq(),
        rows,
        status: status_of(s),
    };
    let v = serde_json::to_string(&ev).unwrap_or_else(|_| "null".into());
    format!("data: {v}\n\n")
}

/// The broadcaster: every [`EVENT_PERIOD`], the new rows and the status to every viewer.
pub fn broadcast(sh: Arc<Shared>) {
    let mut sent_seq = 0u64;
    while !sh.stop.load(Ordering::Relaxed) {
        std::thread::sleep(EVENT_PERIOD);
        let msg: Arc<str> = {
            let Ok(mut s) = sh.state.lock() else { return };
            let viewers = sh.clients.lock().map(|c| c.len()).unwrap_or(0);
            s.timing.viewers = viewers;
            s.refresh(Instant::now());
            let m = event(&s, &sh, sent_seq, ROWS_PER_EVENT, "live");
            sent_seq = s.last_seq();
            m.into()
        };
        let (mut sent, mut dropped) = (0u64, 0u64);
        if let Ok(mut clients) = sh.clients.lock() {
            clients.retain(|c| match c.try_send(msg.clone()) {
                Ok(()) => {
                    sent += 1;
                    true
                }
                Err(TrySendError::Full(_)) => {
                    dropped += 1;
                    true
                }
                Err(TrySendError::Disconnected(_)) => false,
            });
        }
        if let Ok(mut s) = sh.state.lock() {
            s.timing.events_sent += sent;
            s.timing.events_dropped += dropped;
        }
    }
    // dropping the queues ends every viewer's thread
    if let Ok(mut c) = sh.clients.lock() {
        c.clear();
    }
}

fn header(name: &str, value: &str) -> tiny_http::Header {
    tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes())
        .expect("a valid header (ASCII name and value)")
}

fn reply(req: tiny_http::Request, code: u16, ctype: &str, body: impl Into<Vec<u8>>) {
    let r = tiny_http::Response::from_data(body.into())
        .with_status_code(code)
        .with_header(header("Content-Type", ctype))
        .with_header(header("Cache-Control", "no-store"));
    let _ = req.respond(r);
}

fn json_reply(req: tiny_http::Request, code: u16, v: &serde_json::Value) {
    reply(req, code, "application/json", v.to_string());
}

/// A viewer's stream, on its own thread, until it disconnects or the server stops.
fn stream(req: tiny_http::Request, sh: &Shared) {
    let (tx, rx) = std::sync::mpsc::sync_channel::<Arc<str>>(CLIENT_QUEUE);
    let first = {
        let Ok(s) = sh.state.lock() else { return };
        let Ok(mut clients) = sh.clients.lock() else {
            return;
        };
        if clients.len() >= MAX_VIEWERS {
            drop((clients, s));
            reply(req, 503, "text/plain", "too many viewers");
            return;
        }
        clients.push(tx);
        event(&s, sh, 0, HISTORY_EVENT_ROWS, "history")
    };
    // The response head is written by hand: tiny_http's chunked encoder holds back up to
    // 8 KiB before it writes, which would delay every event; an event stream needs no
    // length and ends with the connection.
    let mut w = req.into_writer();
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
    if w.write_all(head.as_bytes()).is_err() || w.write_all(first.as_bytes()).is_err() {
        return;
    }
    let _ = w.flush();
    while let Ok(m) = rx.recv() {
        if w.write_all(m.as_bytes()).and_then(|()| w.flush()).is_err() {
            return; // gone: the broadcaster forgets its queue at the next event
        }
    }
}

#[derive(Deserialize)]
struct FaultBody {
    kind: String,
    #[serde(default)]
    target: u8,
    #[serde(default)]
    param: u16,
    #[serde(default)]
    duration_s: f64,
}

fn inject(mut req: tiny_http::Request, sh: &Shared) {
    // Only `application/json`: a page of another origin cannot send that without a CORS
    // preflight, which this server never grants, so no other site can inject a fault.
    let json = req
        .headers()
        .iter()
        .any(|h| h.field.equiv("Content-Type") && h.value.as_str().starts_with("application/json"));
    if !json {
        return json_reply(
            req,
            415,
            &serde_json::json!({"error": "expected Content-Type: application/json"}),
        );
    }
    let mut body = String::new();
    if req
        .as_reader()
        .take(4096)
        .read_to_string(&mut body)
        .is_err()
    {
        return json_reply(req, 400, &serde_json::json!({"error": "unreadable body"}));
    }
    let b: FaultBody = match serde_json::from_str(&body) {
        Ok(b) => b,
        Err(e) => {
            return json_reply(
                req,
                400,
                &serde_json::json!({"error": format!("body: {e}")}),
            );
        }
    };
    let Some(kind) = FaultKind::from_name(&b.kind) else {
        let names: Vec<&str> = FaultKind::ALL.iter().map(|k| k.name()).collect();
        let msg = format!("kind {:?}: expected one of {}", b.kind, names.join(", "));
        return json_reply(req, 400, &serde_json::json!({"error": msg}));
    };
    let request = FaultRequest {
        kind,
        target: b.target,
        param: b.param,
        duration_s: b.duration_s,
    };
    let (atx, arx) = std::sync::mpsc::channel();
    let queued = sh
        .faults
        .lock()
        .ok()
        .and_then(|g| g.as_ref().map(|tx| tx.send((request, atx)).is_ok()))
        .unwrap_or(false);
    if !queued {
        return json_reply(
            req,
            503,
            &serde_json::json!({"error": "no CAN bus attached"}),
        );
    }
    match arx.recv_timeout(Duration::from_secs(2)) {
        Ok(Ok(seq)) => json_reply(
            req,
            200,
            &serde_json::json!({"seq": seq, "kind": kind.name()}),
        ),
        Ok(Err(e)) => json_reply(req, 400, &serde_json::json!({"error": e})),
        Err(_) => json_reply(
            req,
            503,
            &serde_json::json!({"error": "the bus thread did not answer"}),
        ),
    }
}

fn layout_json(sh: &Shared) -> serde_json::Value {
    let kinds = FaultKind::ALL
        .iter()
        .map(|k| FaultKindInfo {
            name: k.name(),
            raw: k.raw(),
            applier: k.applier().name(),
        })
        .collect();
    let can = sh.faults.lock().map(|g| g.is_some()).unwrap_or(false);
    serde_json::to_value(LayoutReply {
        title: &sh.title,
        layout: &sh.layout,
        threshold_kw: sh.threshold_kw,
        fault_kinds: kinds,
        // by raw value: the trace carries the ECS modes as numbers
        ecs_modes: EcsMode::ALL.iter().map(|m| m.name()).collect(),
        can,
    })
    .unwrap_or(serde_json::Value::Null)
}

/// Answers one request (on its own thread).
pub fn handle(req: tiny_http::Request, sh: &Shared) {
    let path = req.url().split('?').next().unwrap_or("/").to_string();
    match (req.method(), path.as_str()) {
        (tiny_http::Method::Get, "/") => reply(req, 200, "text/html; charset=utf-8", INDEX_HTML),
        (tiny_http::Method::Get, "/app.js") => reply(req, 200, "text/javascript", APP_JS),
        (tiny_http::Method::Get, "/uPlot.iife.min.js") => {
            reply(req, 200, "text/javascript", UPLOT_JS)
        }
        (tiny_http::Method::Get, "/uPlot.min.css") => reply(req, 200, "text/css", UPLOT_CSS),
        (tiny_http::Method::Get, "/api/layout") => json_reply(req, 200, &layout_json(sh)),
        (tiny_http::Method::Get, "/api/state") => {
            let v = match sh.state.lock() {
                Ok(mut s) => {
                    s.refresh(Instant::now());
                    status_json(&s)
                }
                Err(_) => serde_json::Value::Null,
            };
            json_reply(req, 200, &v)
        }
        (tiny_http::Method::Get, "/events") => stream(req, sh),
        (tiny_http::Method::Post, "/api/fault") => inject(req, sh),
        _ => reply(req, 404, "text/plain", "not found"),
    }
}

/// The accept loop: each request on a thread of its own, at most [`MAX_REQUESTS`] at once.
pub fn serve(server: Arc<tiny_http::Server>, sh: Arc<Shared>) {
    while !sh.stop.load(Ordering::Relaxed) {
        let req = match server.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(_) => continue,
        };
        if sh.busy.fetch_add(1, Ordering::SeqCst) >= MAX_REQUESTS {
            sh.busy.fetch_sub(1, Ordering::SeqCst);
            reply(req, 503, "text/plain", "busy");
            continue;
        }
        let s = sh.clone();
        let spawned = std::thread::Builder::new()
            .name("view-request".into())
            .spawn(move || {
                handle(req, &s);
                s.busy.fetch_sub(1, Ordering::SeqCst);
            });
        if spawned.is_err() {
            sh.busy.fetch_sub(1, Ordering::SeqCst);
        }
    }
}
