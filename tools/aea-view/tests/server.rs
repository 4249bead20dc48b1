//! The server over loopback, without a rig: the page and its scripts, the layout, the
//! event stream's first events, the fault endpoint's refusals, and a viewer that never
//! reads while another keeps receiving.

use aea_view::{LiveView, ViewConfig};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

fn view() -> LiveView {
    LiveView::start(&ViewConfig {
        listen: "127.0.0.1:0".into(),
        shm: None,
        can_url: None,
        threshold_kw: Some(105.0),
        title: "unit".into(),
    })
    .expect("start")
}

/// One request; the status code and the body.
fn request(addr: SocketAddr, head: &str, body: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    write!(
        s,
        "{head}\r\nHost: x\r\nConnection: close\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .expect("write");
    let mut out = String::new();
    s.read_to_string(&mut out).expect("read");
    let code = out
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = out
        .split_once("\r\n\r\n")
        .map(|x| x.1)
        .unwrap_or("")
        .to_string();
    (code, body)
}

/// Opens the event stream and reads events (`data:` lines) until `n` arrived.
fn events(addr: SocketAddr, n: usize) -> Vec<serde_json::Value> {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    s.write_all(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
        .expect("write");
    let mut r = BufReader::new(s);
    let mut out = Vec::new();
    let mut line = String::new();
    while out.len() < n {
        line.clear();
        assert!(r.read_line(&mut line).expect("read") > 0, "stream ended");
        if let Some(d) = line.strip_prefix("data: ") {
            out.push(serde_json::from_str(d.trim()).expect("an event is JSON"));
        }
    }
    out
}

#[test]
fn serves_the_page_the_layout_and_events() {
    let v = view();
    let a = v.addr();
    assert!(a.ip().is_loopback() && a.port() != 0);
    let (code, page) = request(a, "GET / HTTP/1.1", "");
    assert_eq!(code, 200);
    assert!(page.contains("/uPlot.iife.min.js") && page.contains("/app.js"));
    let (code, js) = request(a, "GET /uPlot.iife.min.js HTTP/1.1", "");
    assert_eq!(code, 200);
    assert!(js.contains("uPlot"));
    let (code, layout) = request(a, "GET /api/layout HTTP/1.1", "");
    assert_eq!(code, 200);
    let l: serde_json::Value = serde_json::from_str(&layout).expect("json");
    assert_eq!(l["threshold_kw"], 105.0);
    assert_eq!(l["can"], false);
    assert!(
        l["fault_kinds"]
            .as_array()
            .expect("kinds")
            .iter()
            .any(|k| k["name"] == "GEN_FAIL" && k["applier"] == "PLANT")
    );
    assert_eq!(l["layout"]["columns"][0], "t_s");
    let (code, _) = request(a, "GET /nothing HTTP/1.1", "");
    assert_eq!(code, 404);

    let t0 = Instant::now();
    let ev = events(a, 3);
    assert_eq!(ev[0]["kind"], "history");
    assert_eq!(ev[1]["kind"], "live");
    assert!(ev[2]["status"]["timing"]["viewers"].as_u64() >= Some(1));
    // two live events at the broadcast period, with slack for a loaded machine
    assert!(t0.elapsed() < Duration::from_secs(3));
    v.stop();
}

#[test]
fn refuses_faults_it_cannot_send() {
    let v = view();
    let a = v.addr();
    let (code, body) = request(a, "POST /api/fault HTTP/1.1", r#"{"kind":"GEN_FAIL"}"#);
    assert_eq!(code, 415, "{body}");
    let json = "POST /api/fault HTTP/1.1\r\nContent-Type: application/json";
    let (code, body) = request(a, json, r#"{"kind":"NO_SUCH_KIND"}"#);
    assert_eq!(code, 400);
    assert!(body.contains("GEN_FAIL"), "{body}");
    let (code, body) = request(a, json, "not json");
    assert_eq!(code, 400, "{body}");
    let (code, body) = request(a, json, r#"{"kind":"GEN_FAIL","duration_s":0.5}"#);
    assert_eq!(code, 503, "{body}");
    assert!(body.contains("no CAN bus"), "{body}");
    v.stop();
}

#[test]
fn a_viewer_that_never_reads_holds_up_no_other() {
    let v = view();
    let a = v.addr();
    let mut stalled = TcpStream::connect(a).expect("connect");
    stalled
        .write_all(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
        .expect("write");
    let t0 = Instant::now();
    let ev = events(a, 20);
    // 19 live events at 50 ms: about 1 s
    assert!(t0.elapsed() < Duration::from_secs(4), "{:?}", t0.elapsed());
    assert_eq!(ev[19]["status"]["timing"]["viewers"], 2);
    drop(stalled);
    v.stop();
}

#[test]
fn a_bad_address_is_bad_input() {
    let e = LiveView::start(&ViewConfig {
        listen: "nowhere".into(),
        shm: None,
        can_url: None,
        threshold_kw: None,
        title: String::new(),
    })
    .err()
    .expect("refused");
    assert!(e.is_bad_input());
    assert!(e.to_string().contains("--listen nowhere"), "{e}");
}
