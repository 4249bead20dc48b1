//! The hub as a library: recorder tap, injection, physics, statistics, errors.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::time::{Duration, SystemTime};

use aea_can::hub::{Hub, HubConfig, HubStartError};
use aea_can::{BackendOpenError, CanBackend, CanFrame, CanId, conformance};

fn hub(bitrate: Option<u32>) -> Hub {
    Hub::start(HubConfig {
        listen: "127.0.0.1:0".parse().expect("addr"),
        bitrate,
        ..HubConfig::default()
    })
    .expect("hub starts")
}

fn open(hub: &Hub) -> Box<dyn CanBackend> {
    aea_can::open(&hub.url()).expect("client")
}

fn frame(id: CanId, data: &[u8]) -> CanFrame {
    CanFrame::new(id, data).expect("frame")
}

#[test]
fn tap_sees_every_frame_in_bus_order() {
    let hub = hub(None);
    let (mut a, mut b) = (open(&hub), open(&hub));
    conformance::sync(a.as_mut(), b.as_mut());
    let tap = hub.tap_channel(10_000);
    for i in 0..500u32 {
        a.send(&frame(CanId::Standard(0x100), &i.to_le_bytes()))
            .expect("send");
    }
    for _ in 0..500 {
        b.recv_timeout(Duration::from_secs(5))
            .expect("recv")
            .expect("frame");
    }
    let seen: Vec<_> = tap.try_iter().collect();
    assert_eq!(seen.len(), 500);
    for (i, f) in seen.iter().enumerate() {
        assert_eq!(f.frame.data(), (i as u32).to_le_bytes());
        assert_eq!(f.sender, seen[0].sender);
    }
    assert!(
        seen.windows(2)
            .all(|w| w[0].seq < w[1].seq && w[0].timestamp <= w[1].timestamp)
    );
    let line = aea_can::candump_line(seen[0].timestamp, hub.channel(), &seen[0].frame);
    assert!(line.ends_with(" vcan0 100#00000000"), "{line}");
}

#[test]
fn injected_frames_reach_every_client() {
    let hub = hub(None);
    let mut clients: Vec<_> = (0..3).map(|_| open(&hub)).collect();
    std::thread::sleep(HubConfig::default().handshake_grace * 2);
    let f = frame(CanId::Extended(0x0123_4567), &[9, 8, 7]);
    hub.inject(f);
    for c in clients.iter_mut() {
        let got = c
            .recv_timeout(Duration::from_secs(5))
            .expect("recv")
            .expect("frame");
        assert_eq!(got.frame, f);
        let age = SystemTime::now()
            .duration_since(got.timestamp)
            .unwrap_or_default();
        assert!(age < Duration::from_secs(5));
    }
}

#[test]
fn physics_chains_frames_at_their_wire_time_and_arbitrates_by_id() {
    let bitrate = 10_000; // 13.5 ms a frame: the burst surely queues behind the first
    let hub = hub(Some(bitrate));
    let (mut a, mut b, mut rx) = (open(&hub), open(&hub), open(&hub));
    conformance::sync(a.as_mut(), rx.as_mut());
    conformance::sync(b.as_mut(), rx.as_mut());
    let tap = hub.tap_channel(10_000);
    // a occupies the bus; while it transmits a burst from a and b queues.
    a.send(&frame(CanId::Standard(0x7F0), &[0; 8]))
        .expect("send");
    // Let it reach the wire first (the two clients' frames travel through
    // different hub threads); the burst then arrives during its 13.5 ms.
    std::thread::sleep(Duration::from_millis(4));
    for i in 0..5u8 {
        a.send(&frame(CanId::Standard(0x400 + i as u16), &[i; 8]))
            .expect("send");
        b.send(&frame(CanId::Standard(0x200 + i as u16), &[i; 8]))
            .expect("send");
    }
    let mut ids = Vec::new();
    for _ in 0..11 {
        let got = rx
            .recv_timeout(Duration::from_secs(5))
            .expect("recv")
            .expect("frame");
        ids.push(got.frame.id().raw());
    }
    assert_eq!(ids[0], 0x7F0);
    // Node FIFOs keep each sender's order; between the heads the lower id wins,
    // so b's burst (0x200..) goes before a's (0x400..) once both are pending.
    let a_ids: Vec<_> = ids
        .iter()
        .copied()
        .filter(|i| (0x400..0x7F0).contains(i))
        .collect();
    let b_ids: Vec<_> = ids
        .iter()
        .copied()
        .filter(|i| (0x200..0x300).contains(i))
        .collect();
    assert_eq!(a_ids, vec![0x400, 0x401, 0x402, 0x403, 0x404]);
    assert_eq!(b_ids, vec![0x200, 0x201, 0x202, 0x203, 0x204]);
    let first_a = ids.iter().position(|&i| i == 0x400).expect("a");
    let last_b = ids.iter().position(|&i| i == 0x204).expect("b");
    assert!(last_b < first_a, "lower ids win arbitration: {ids:x?}");
    let seen: Vec<_> = tap.try_iter().collect();
    let wire = Duration::from_nanos(135 * 1_000_000_000 / bitrate as u64);
    for w in seen.windows(2) {
        let gap = w[1]
            .timestamp
            .duration_since(w[0].timestamp)
            .expect("forward");
        assert!(
            gap >= wire,
            "frames overlap on the wire: {gap:?} < {wire:?}"
        );
    }
    let stats = hub.stats();
    assert_eq!(stats.bitrate, Some(bitrate));
    assert!(stats.bus_load_pct.unwrap_or(0.0) > 0.0);
    assert!(stats.queue_delay.max_us >= wire.as_secs_f64() * 1e6);
    assert!(stats.max_pending >= 2);
}

#[test]
fn shutdown_closes_clients_and_returns_stats() {
    let hub = hub(None);
    let (mut a, mut b) = (open(&hub), open(&hub));
    conformance::sync(a.as_mut(), b.as_mut());
    let stats = hub.shutdown();
    assert!(stats.frames >= 1);
    assert_eq!(stats.clients.len(), 2);
    assert!(stats.to_string().contains("frames"));
    let r = b.recv_timeout(Duration::from_secs(5));
    assert!(r.is_err(), "client sees the hub gone: {r:?}");
}

#[test]
fn start_and_open_errors_are_clear() {
    let taken = TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = taken.local_addr().expect("addr");
    let e = Hub::start(HubConfig {
        listen: addr,
        ..HubConfig::default()
    })
    .expect_err("port in use");
    assert!(matches!(e, HubStartError::Bind { .. }), "{e}");
    let e = Hub::start(HubConfig {
        listen: "127.0.0.1:0".parse().expect("addr"),
        bitrate: Some(0),
        ..HubConfig::default()
    })
    .expect_err("bitrate 0");
    assert!(matches!(e, HubStartError::Config(_)), "{e}");

    // Nothing listens on a port we just released.
    let free = TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr");
    let Err(e) = aea_can::open(&format!("socketcand://127.0.0.1:{}/vcan0", free.port())) else {
        panic!("refused")
    };
    assert!(matches!(e, BackendOpenError::Connect { .. }), "{e}");

    // A server that is not socketcand.
    std::thread::spawn(move || {
        if let Ok((mut s, _)) = taken.accept() {
            let _ = s.write_all(b"HTTP/1.0 400 Bad Request\r\n\r\n< nope >");
            let mut buf = [0u8; 64];
            let _ = s.read(&mut buf);
        }
    });
    let Err(e) = aea_can::open(&format!("socketcand://127.0.0.1:{}/vcan0", addr.port())) else {
        panic!("not socketcand")
    };
    assert!(matches!(e, BackendOpenError::Handshake { .. }), "{e}");

    // The hub refuses a channel it does not serve, with an error line.
    let hub = hub(None);
    let mut s = TcpStream::connect(hub.local_addr()).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    let mut buf = [0u8; 256];
    let n = s.read(&mut buf).expect("hi");
    assert_eq!(&buf[..n], b"< hi >");
    s.write_all(b"< open can7 >").expect("write");
    let n = s.read(&mut buf).expect("reply");
    let reply = String::from_utf8_lossy(&buf[..n]);
    assert!(
        reply.starts_with("< error could not open bus 'can7'"),
        "{reply}"
    );
}

#[test]
fn stuck_client_drops_alone_while_others_get_everything() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    let hub = Hub::start(HubConfig {
        listen: "127.0.0.1:0".parse().expect("addr"),
        client_queue_len: 1024,
        ..HubConfig::default()
    })
    .expect("hub");
    let (mut tx, mut rx) = (open(&hub), open(&hub));
    conformance::sync(tx.as_mut(), rx.as_mut());
    // Handshakes, then never reads again.
    let mut stuck = TcpStream::connect(hub.local_addr()).expect("connect");
    stuck
        .write_all(b"< open vcan0 >< rawmode >")
        .expect("write");
    std::thread::sleep(HubConfig::default().handshake_grace * 3);

    let total = 50_000u64;
    let got = Arc::new(AtomicU64::new(0));
    let got_rx = got.clone();
    let reader = std::thread::spawn(move || {
        for n in 0..total {
            let f = rx
                .recv_timeout(Duration::from_secs(10))
                .expect("recv")
                .expect("a frame");
            assert_eq!(f.frame.data(), n.to_le_bytes(), "lost or reordered");
            got_rx.store(n + 1, Ordering::Relaxed);
        }
    });
    for n in 0..total {
        // At most 512 frames ahead of the live reader: its queue never
        // overflows, however fast or slow this build is. The stuck one's does.
        while got.load(Ordering::Relaxed) + 512 < n {
            std::thread::yield_now();
        }
        tx.send(&frame(CanId::Standard(0x123), &n.to_le_bytes()))
            .expect("send");
    }
    reader.join().expect("reader got everything");
    let stats = hub.stats();
    let stuck_stats: Vec<_> = stats.clients.iter().filter(|c| c.drops > 0).collect();
    assert_eq!(stuck_stats.len(), 1, "{stats}");
    assert!(stuck_stats[0].frames_to < total);
    drop(stuck);
}

#[test]
fn final_stats_count_exactly_what_the_taps_saw_even_mid_stream() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    let hub = hub(None);
    let (mut tx, mut rx) = (open(&hub), open(&hub));
    conformance::sync(tx.as_mut(), rx.as_mut());
    let before = hub.stats().frames; // the sync probes, before the tap
    let tapped = Arc::new(AtomicU64::new(0));
    let t = tapped.clone();
    hub.add_tap(move |_| {
        t.fetch_add(1, Ordering::Relaxed);
    });
    let blaster = std::thread::spawn(move || {
        let f = frame(CanId::Standard(0x10), &[1, 2, 3]);
        while tx.send(&f).is_ok() {}
    });
    let drain =
        std::thread::spawn(move || while rx.recv_timeout(Duration::from_secs(1)).is_ok() {});
    std::thread::sleep(Duration::from_millis(200));
    let stats = hub.shutdown();
    assert!(stats.frames > 0);
    assert_eq!(tapped.load(Ordering::Relaxed), stats.frames - before);
    blaster.join().expect("blaster ends when the hub is gone");
    drain.join().expect("drain ends");
}

#[test]
fn client_keeps_frames_glued_to_the_handshake() {
    // A server with no handshake grace: the frame rides along with `< ok >`.
    let l = TcpListener::bind("127.0.0.1:0").expect("bind");
    let port = l.local_addr().expect("addr").port();
    let server = std::thread::spawn(move || {
        let (mut s, _) = l.accept().expect("accept");
        let mut buf = [0u8; 256];
        s.write_all(b"< hi >").expect("hi");
        let _ = s.read(&mut buf).expect("open");
        s.write_all(b"< ok >").expect("ok");
        let _ = s.read(&mut buf).expect("rawmode");
        s.write_all(b"< ok >< frame 123 1.000001 AB >< frame 1ABCDEF0 2.000000  >")
            .expect("ok + frames");
        let _ = s.read(&mut buf);
    });
    let mut c = aea_can::SocketcandBackend::connect("127.0.0.1", port, "vcan0").expect("connect");
    let a = c
        .recv_timeout(Duration::from_secs(5))
        .expect("recv")
        .expect("frame 1");
    assert_eq!(a.frame, frame(CanId::Standard(0x123), &[0xAB]));
    assert_eq!(
        a.timestamp,
        SystemTime::UNIX_EPOCH + Duration::from_micros(1_000_001)
    );
    let b = c
        .recv_timeout(Duration::from_secs(5))
        .expect("recv")
        .expect("frame 2");
    assert_eq!(b.frame, frame(CanId::Extended(0x1ABC_DEF0), &[]));
    drop(c);
    server.join().expect("server");
}
