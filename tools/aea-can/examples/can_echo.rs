//! A responder on any backend: for every frame received it sends back the
//! frame with identifier + 1 and every data byte inverted. Used by the
//! python-can exchange tests (`hil_tests/test_hub*.py`), on the hub and on a
//! kernel vcan0 inside the VM.
//!
//! `cargo run -p aea-can --example can_echo -- socketcand://127.0.0.1:29536/vcan0 [COUNT] [IDLE_S]`
//!
//! Prints `can_echo: ready URL` once open, and `can_echo: echoed N` at the end.
//! Exits 0 after COUNT replies (default 100), 1 when idle for IDLE_S seconds (default 20).

use std::time::Duration;

use aea_can::{CanBackend, CanFrame, CanId};

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(url) = args.next() else {
        eprintln!("usage: can_echo URL [COUNT] [IDLE_S]");
        std::process::exit(2);
    };
    let count: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(100);
    let idle_s: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let mut bus = match aea_can::open(&url) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("can_echo: {e}");
            std::process::exit(2);
        }
    };
    println!("can_echo: ready {}", bus.name());
    let mut echoed = 0u64;
    while echoed < count {
        match bus.recv_timeout(Duration::from_secs_f64(idle_s)) {
            Ok(Some(rx)) => {
                let f = rx.frame;
                let id = match f.id() {
                    CanId::Standard(id) => CanId::Standard((id + 1) & 0x7FF),
                    CanId::Extended(id) => CanId::Extended((id + 1) & 0x1FFF_FFFF),
                };
                let data: Vec<u8> = f.data().iter().map(|b| !b).collect();
                let Ok(reply) = CanFrame::new(id, &data) else {
                    continue;
                };
                if let Err(e) = bus.send(&reply) {
                    eprintln!("can_echo: send: {e}");
                    std::process::exit(1);
                }
                echoed += 1;
            }
            Ok(None) => {
                eprintln!("can_echo: idle for {idle_s} s after {echoed} frames");
                println!("can_echo: echoed {echoed}");
                std::process::exit(1);
            }
            Err(e) => {
                eprintln!("can_echo: receive: {e}");
                std::process::exit(1);
            }
        }
    }
    println!("can_echo: echoed {echoed}");
}
