//! The hub as a fault insertion unit, over real sockets; and hostile BCM intervals.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use aea_can::hub::faults::{FAULT_ACK_ID, FaultCmd};
use aea_can::hub::{Hub, HubConfig};
use aea_can::{CanBackend, CanFrame, CanId};

fn hub() -> Hub {
    Hub::start(HubConfig {
        listen: "127.0.0.1:0".parse().expect("addr"),
        ..HubConfig::default()
    })
    .expect("hub starts")
}

fn open(hub: &Hub) -> Box<dyn CanBackend> {
    aea_can::open(&hub.url()).expect("client connects")
}

fn frame(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::new(CanId::standard(id).expect("id"), data).expect("frame")
}

/// Frames `rx` receives within `t`.
fn collect(rx: &mut dyn CanBackend, t: Duration) -> Vec<CanFrame> {
    let end = Instant::now() + t;
    let mut v = Vec::new();
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        match rx.recv_timeout(left) {
            Ok(Some(f)) => v.push(f.frame),
            _ => break,
        }
    }
    v
}

#[test]
fn a_drop_fault_is_acked_applied_and_expires() {
    let hub = hub();
    let mut test = open(&hub);
    let mut node = open(&hub);
    let mut rx = open(&hub);
    let cmd = FaultCmd {
        seq: 9,
        kind: 2,
        can_id: 0x020,
        target: 0,
        param: 0,
        duration_cs: 30,
    };
    test.send(&frame(0x7D0, &cmd.encode())).expect("send");
    std::thread::sleep(Duration::from_millis(50));
    node.send(&frame(0x020, &[1])).expect("send");
    node.send(&frame(0x021, &[2])).expect("send");
    let got = collect(rx.as_mut(), Duration::from_millis(150));
    let ids: Vec<u32> = got.iter().map(|f| f.id().raw()).collect();
    assert_eq!(ids, vec![0x7D0, FAULT_ACK_ID, 0x021], "{got:?}");
    assert_eq!(got[1].data(), &[9, 2, 1]); // seq 9, BUS_DROP, ACCEPTED, applier BUS
    std::thread::sleep(Duration::from_millis(250));
    node.send(&frame(0x020, &[3])).expect("send");

    let got = collect(rx.as_mut(), Duration::from_millis(150));
    let ids: Vec<u32> = got.iter().map(|f| f.id().raw()).collect();
    assert_eq!(
        ids,
        vec![FAULT_ACK_ID, 0x020],
        "expired ack then the frame again: {got:?}"
    );
    assert_eq!(got[0].data()[1] >> 5, 3);
    assert_eq!(hub.stats().faults.dropped, 1);
}

#[test]
fn a_huge_bcm_interval_is_refused_and_the_bus_lives_on() {
    let hub = hub();
    let mut s = TcpStream::connect(hub.local_addr()).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(2)))
        .expect("timeout");
    let mut buf = [0u8; 256];
    let _ = s.read(&mut buf).expect("hi");
    s.write_all(b"< open vcan0 >").expect("open");
    let _ = s.read(&mut buf).expect("ok");
    for cmd in [
        "< add 18446744073709551615 0 123 1 00 >",
        "< add 0 18446744073709551615 123 1 00 >",
        "< subscribe 18446744073709551615 999999 123 >",
    ] {
        s.write_all(cmd.as_bytes()).expect("add");
        let n = s.read(&mut buf).expect("reply");
        let reply = String::from_utf8_lossy(&buf[..n]);
        assert!(reply.starts_with("< error"), "{cmd}: {reply}");
    }
    let mut a = open(&hub);
    let mut b = open(&hub);
    a.send(&frame(0x123, &[7])).expect("send");
    let got = collect(b.as_mut(), Duration::from_millis(200));
    assert_eq!(got.len(), 1, "the bus still carries frames");
}
