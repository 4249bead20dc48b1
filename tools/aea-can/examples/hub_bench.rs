//! Hub benchmark: throughput and frame latency through the socketcand hub.
//!
//! `cargo run --release -p aea-can --example hub_bench -- [--frames N] [--receivers R] [--latency-frames N] [--url URL]`
//!
//! Without `--url` it starts its own hubs in-process (TCP on 127.0.0.1, the
//! same code path as `aea hub`): one without physics for throughput and
//! latency, one with `--bitrate 500000` for latency. With `--url` it measures
//! an external server (an `aea hub`, or the real socketcand) instead.
//!
//! - throughput: one sender writes N 8-byte frames as fast as it can, but at
//!   most `--window` frames ahead of the slowest receiver (so that no
//!   receiver's hub queue overflows: lossless throughput; `--window 0` blasts
//!   and lets the hub drop for slow receivers); every receiver counts them;
//!   frames/s = N / (last receive - first send).
//! - latency: one frame per millisecond, send -> receive at another client,
//!   p50/p99/max over the run (both clients on this machine, one clock).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use aea_can::hub::{Hub, HubConfig};
use aea_can::{CanBackend, CanFrame, CanId};
use hdrhistogram::Histogram;

struct Opts {
    frames: u64,
    receivers: usize,
    latency_frames: u64,
    window: u64,
    url: Option<String>,
}

fn parse() -> Opts {
    let mut o = Opts {
        frames: 200_000,
        receivers: 1,
        latency_frames: 3000,
        window: 8192,
        url: None,
    };
    let mut a = std::env::args().skip(1);
    while let Some(k) = a.next() {
        let v = a.next().unwrap_or_default();
        match k.as_str() {
            "--frames" => o.frames = v.parse().unwrap_or(o.frames),
            "--receivers" => o.receivers = v.parse().unwrap_or(o.receivers),
            "--latency-frames" => o.latency_frames = v.parse().unwrap_or(o.latency_frames),
            "--url" => o.url = Some(v),
            "--window" => o.window = v.parse().unwrap_or(o.window),
            _ => {
                eprintln!("unknown option {k}");
                std::process::exit(2);
            }
        }
    }
    o
}

fn open(url: &str) -> Box<dyn CanBackend> {
    aea_can::open(url).unwrap_or_else(|e| {
        eprintln!("hub_bench: {e}");
        std::process::exit(1)
    })
}

fn start_hub(bitrate: Option<u32>) -> Hub {
    Hub::start(HubConfig {
        listen: "127.0.0.1:0"
            .parse()
            .unwrap_or_else(|_| std::process::exit(1)),
        bitrate,
        ..HubConfig::default()
    })
    .unwrap_or_else(|e| {
        eprintln!("hub_bench: {e}");
        std::process::exit(1)
    })
}

/// Sends probes until `rx` sees one (past the hub's handshake grace), then drains.
fn settle(tx: &mut dyn CanBackend, rx: &mut dyn CanBackend) {
    let probe = CanFrame::new(CanId::Extended(0x1FFF_FFF0), &[0xA5])
        .unwrap_or_else(|_| std::process::exit(1));
    loop {
        let _ = tx.send(&probe);
        if let Ok(Some(_)) = rx.recv_timeout(Duration::from_millis(100)) {
            break;
        }
    }
    while let Ok(Some(_)) = rx.recv_timeout(Duration::from_millis(200)) {}
}

fn throughput(url: &str, frames: u64, receivers: usize, window: u64) {
    let mut tx = open(url);
    let mut rxs: Vec<Box<dyn CanBackend>> = (0..receivers).map(|_| open(url)).collect();
    for rx in rxs.iter_mut() {
        settle(tx.as_mut(), rx.as_mut());
    }
    let (done_tx, done_rx) = mpsc::channel();
    let counts: Arc<Vec<AtomicU64>> = Arc::new((0..receivers).map(|_| AtomicU64::new(0)).collect());
    let start = Instant::now();
    let handles: Vec<_> = rxs
        .into_iter()
        .enumerate()
        .map(|(k, mut rx)| {
            let done = done_tx.clone();
            let counts = counts.clone();
            std::thread::spawn(move || {
                let mut n = 0u64;
                let mut in_order = true;
                while n < frames {
                    match rx.recv_timeout(Duration::from_secs(5)) {
                        // A late settle probe of another receiver.
                        Ok(Some(f)) if f.frame.id() == CanId::Extended(0x1FFF_FFF0) => {}
                        Ok(Some(f)) => {
                            let seq =
                                u64::from_le_bytes(f.frame.data().try_into().unwrap_or([0; 8]));
                            in_order &= seq == n;
                            n += 1;
                            if n.is_multiple_of(256) {
                                counts[k].store(n, Ordering::Relaxed);
                            }
                        }
                        _ => break,
                    }
                }
                let _ = done.send((n, in_order, Instant::now()));
            })
        })
        .collect();
    for i in 0..frames {
        if window > 0 {
            while counts
                .iter()
                .map(|c| c.load(Ordering::Relaxed))
                .min()
                .unwrap_or(0)
                + window
                < i
            {
                std::thread::yield_now();
            }
        }
        let f = CanFrame::new(CanId::Standard(0x100), &i.to_le_bytes())
            .unwrap_or_else(|_| std::process::exit(1));
        if tx.send(&f).is_err() {
            eprintln!("hub_bench: send failed");
            std::process::exit(1);
        }
    }
    let sent_s = start.elapsed().as_secs_f64();
    drop(done_tx);
    for h in handles {
        let _ = h.join();
    }
    for (n, in_order, end) in done_rx.iter() {
        let s = end.duration_since(start).as_secs_f64();
        println!(
            "throughput: {n}/{frames} frames received in {s:.3} s = {:.0} frames/s (sender done after {sent_s:.3} s, {:.0} frames/s), in order: {in_order}",
            n as f64 / s,
            frames as f64 / sent_s
        );
    }
}

fn latency(url: &str, frames: u64, label: &str) {
    let mut tx = open(url);
    let mut rx = open(url);
    settle(tx.as_mut(), rx.as_mut());
    let base = Instant::now();
    let h = std::thread::spawn(move || {
        let mut hist = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3)
            .unwrap_or_else(|_| std::process::exit(1));
        let mut got = 0u64;
        while got < frames {
            match rx.recv_timeout(Duration::from_secs(5)) {
                Ok(Some(f)) => {
                    let now = base.elapsed().as_nanos() as u64;
                    let sent = u64::from_le_bytes(f.frame.data().try_into().unwrap_or([0; 8]));
                    hist.saturating_record(now.saturating_sub(sent).max(1));
                    got += 1;
                }
                _ => break,
            }
        }
        hist
    });
    let period = Duration::from_millis(1);
    let mut next = Instant::now();
    for _ in 0..frames {
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        let stamp = base.elapsed().as_nanos() as u64;
        let f = CanFrame::new(CanId::Standard(0x200), &stamp.to_le_bytes())
            .unwrap_or_else(|_| std::process::exit(1));
        let _ = tx.send(&f);
    }
    let hist = h.join().unwrap_or_else(|_| std::process::exit(1));
    println!(
        "latency ({label}): {} frames at 1 kHz, send -> receive p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        hist.len(),
        hist.value_at_quantile(0.5) as f64 / 1e3,
        hist.value_at_quantile(0.99) as f64 / 1e3,
        hist.max() as f64 / 1e3
    );
}

fn main() {
    let o = parse();
    if let Some(url) = &o.url {
        throughput(url, o.frames, o.receivers, o.window);
        latency(url, o.latency_frames, url);
        return;
    }
    let hub = start_hub(None);
    throughput(&hub.url(), o.frames, o.receivers, o.window);
    latency(&hub.url(), o.latency_frames, "bitrate off");
    let stats = hub.shutdown();
    println!(
        "hub (bitrate off): {} frames, drops {}",
        stats.frames,
        stats.total_drops()
    );
    let hub = start_hub(Some(500_000));
    latency(&hub.url(), o.latency_frames, "bitrate 500000");
    let stats = hub.shutdown();
    print!("hub (bitrate 500000):\n{stats}");
}
