//! Cross-process latency of the shared-memory channels.
//!
//! ```text
//! cargo run --release -p aea-shm --example latency [-- --samples 20000 --period-us 500]
//! ```
//!
//! The benchmark starts itself a second time as the peer process and measures, with
//! `CLOCK_MONOTONIC` (one clock for both processes):
//!
//! - `analog one-way (blocking)`: plant publishes an [`AnalogSample`] stamped with the send time;
//!   the peer is blocked in `Subscriber::recv` (iceoryx2 event, no polling) and stamps the
//!   receive time, which it sends back in a [`StepAck`]. One sample in flight at a time, one
//!   every `--period-us` (the receiver is asleep when the sample comes, as in a real frame).
//! - `analog one-way (spinning)`: the same with a receiver that polls `try_recv` in a loop: the
//!   floor of the shared-memory path without the wake-up.
//! - `lock-step step`: `LockstepLeader::step` with a follower that does nothing: tick out,
//!   acknowledgement back (two wake-ups), back to back; then the same with both sides
//!   polling 50 us before they sleep (`RigOptions::spin_before_block`).
//! - `dead peer found`: the follower is SIGKILLed during a step; time from the kill until
//!   `end_step` returns `PeerDied`, with the default 20 ms liveness interval and with 5 ms
//!   (10 trials each).

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use aea_shm::{
    AnalogSample, LockstepFollower, LockstepLeader, Rig, RigOptions, StepAck, Subscriber, Tick,
    node_ids,
};
use hdrhistogram::Histogram;

const LONG: Duration = Duration::from_secs(10);

fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call;
    // CLOCK_MONOTONIC is always available on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

struct Args {
    samples: u64,
    period: Duration,
    peer: Option<String>,
    instance: String,
}

fn parse_args() -> Args {
    let mut args = Args {
        samples: 20_000,
        period: Duration::from_micros(500),
        peer: None,
        instance: format!("lat{}", std::process::id()),
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = || it.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--samples" => args.samples = value().parse().expect("--samples N"),
            "--period-us" => {
                args.period = Duration::from_micros(value().parse().expect("--period-us N"))
            }
            "--peer" => args.peer = Some(value()),
            "--instance" => args.instance = value(),
            other => panic!("unknown argument {other}"),
        }
    }
    args
}

fn spawn_peer(role: &str, instance: &str) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["--peer", role, "--instance", instance])
        .stdin(Stdio::null())
        .spawn()
        .unwrap()
}

/// Peer: answers each analog sample with an ack carrying its receive time.
fn echo(instance: &str, spin: bool) {
    let rig = Rig::open(instance, "echo").unwrap();
    let mut analog = rig.analog_subscriber().unwrap();
    let ack = rig.publisher::<StepAck>().unwrap();
    // Tell the plant we are subscribed (and learn that it is there).
    let hello = StepAck {
        step: u64::MAX,
        compute_ns: 0,
        node: node_ids::EMS,
        flags: StepAck::FLAG_JOIN,
    };
    loop {
        ack.update_connections().unwrap();
        ack.publish(&hello).unwrap();
        if let Some(s) = analog.recv_timeout(Duration::from_millis(20)).unwrap() {
            if s.step == u64::MAX {
                continue; // the plant's "I hear you"
            }
            reply(&ack, &s, now_ns());
            break;
        }
    }
    loop {
        let s = if spin {
            loop {
                if let Some(s) = analog.try_recv().unwrap() {
                    break s;
                }
                std::hint::spin_loop();
            }
        } else {
            match analog.recv_timeout(LONG).unwrap() {
                Some(s) => s,
                None => return,
            }
        };
        let t = now_ns();
        if s.valid == 0 {
            return; // end marker
        }
        reply(&ack, &s, t);
    }
}

fn reply(ack: &aea_shm::Publisher<StepAck>, s: &AnalogSample, received_ns: u64) {
    ack.publish(&StepAck {
        step: s.step,
        compute_ns: received_ns,
        node: node_ids::EMS,
        flags: 0,
    })
    .unwrap();
}

fn follower(instance: &str, spin: bool) {
    let rig = if spin {
        Rig::open_with(instance, "follower", spin_options()).unwrap()
    } else {
        Rig::open(instance, "follower").unwrap()
    };
    let mut f = LockstepFollower::new(&rig, node_ids::EMS).unwrap();
    while let Tick::Step(_) = f.next_tick(LONG).unwrap() {
        f.ack(0).unwrap();
    }
}

/// Acknowledges 10 steps, then hangs until killed.
fn follower_stuck(instance: &str) {
    let rig = Rig::open(instance, "follower").unwrap();
    let mut f = LockstepFollower::new(&rig, node_ids::EMS).unwrap();
    for _ in 0..10 {
        let Tick::Step(_) = f.next_tick(LONG).unwrap() else {
            return;
        };
        f.ack(0).unwrap();
    }
    loop {
        std::thread::park();
    }
}

/// SIGKILL the follower during a step; time until `end_step` reports `PeerDied`.
fn dead_peer_bench(args: &Args, liveness: Duration, trials: u32) -> Histogram<u64> {
    let mut h = Histogram::<u64>::new_with_bounds(1, 100_000_000_000, 3).unwrap();
    for trial in 0..trials {
        let instance = format!("{}-dead{}-{trial}", args.instance, liveness.as_millis());
        let options = RigOptions {
            liveness_interval: liveness,
            ..RigOptions::default()
        };
        let rig = Rig::open_with(&instance, "plant", options).unwrap();
        let mut peer = spawn_peer("follower-stuck", &instance);
        let mut leader = LockstepLeader::new(&rig, &[node_ids::EMS], 1_000_000).unwrap();
        for k in 0..10 {
            leader.step(k * 1_000_000, LONG).unwrap();
        }
        leader.begin_step(10_000_000, LONG).unwrap();
        let pid = libc::pid_t::try_from(peer.id()).unwrap();
        // SAFETY: kill(2) takes plain integers; `pid` is our child, not yet reaped.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
        let killed = Instant::now();
        match leader.end_step(LONG) {
            Err(aea_shm::LockstepError::PeerDied { .. }) => {}
            other => panic!("expected PeerDied, got {other:?}"),
        }
        h.record((killed.elapsed().as_nanos() as u64).max(1))
            .unwrap();
        peer.wait().unwrap();
    }
    h
}

fn report(name: &str, h: &Histogram<u64>) {
    let us = |ns: u64| ns as f64 / 1000.0;
    println!(
        "{name:<28} n={:<6} p50 {:>7.2} us  p99 {:>7.2} us  p99.9 {:>7.2} us  max {:>8.2} us",
        h.len(),
        us(h.value_at_quantile(0.50)),
        us(h.value_at_quantile(0.99)),
        us(h.value_at_quantile(0.999)),
        us(h.max()),
    );
}

fn wait_until(t: Instant) {
    let now = Instant::now();
    if t > now {
        std::thread::sleep(t - now);
    }
}

/// Plant side of the analog measurement.
fn analog_bench(args: &Args, spin: bool) -> (Histogram<u64>, Histogram<u64>) {
    let instance = format!("{}-{}", args.instance, if spin { "spin" } else { "blk" });
    let rig = Rig::open(&instance, "plant").unwrap();
    let analog = rig.analog_publisher().unwrap();
    let mut acks: Subscriber<StepAck> = rig.subscriber().unwrap();
    let mut peer = spawn_peer(if spin { "echo-spin" } else { "echo" }, &instance);

    // Handshake: wait for the peer's hello, answer it.
    loop {
        let a = acks.recv_timeout(LONG).unwrap().expect("peer hello");
        if a.flags & StepAck::FLAG_JOIN != 0 {
            break;
        }
    }
    let mut marker = AnalogSample::zeroed(u64::MAX, 0);
    marker.valid = 1;
    analog.publish(&marker).unwrap();

    let mut one_way = Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 3).unwrap();
    let mut round_trip = Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 3).unwrap();
    let warmup = 1_000;
    let mut next = Instant::now();
    for k in 0..warmup + args.samples {
        next += args.period;
        wait_until(next);
        let mut s = AnalogSample::zeroed(k, 0);
        s.valid = AnalogSample::VALID_GEN;
        s.sim_time_ns = now_ns(); // the send stamp
        analog.publish(&s).unwrap();
        let a = loop {
            let a = acks.recv_timeout(LONG).unwrap().expect("echo");
            if a.flags == 0 && a.step == k {
                break a;
            }
        };
        let back = now_ns();
        if k >= warmup {
            one_way
                .record(a.compute_ns.saturating_sub(s.sim_time_ns).max(1))
                .unwrap();
            round_trip
                .record(back.saturating_sub(s.sim_time_ns).max(1))
                .unwrap();
        }
    }
    analog
        .publish(&AnalogSample::zeroed(u64::MAX - 1, 0))
        .unwrap();
    let status = peer.wait().unwrap();
    assert!(status.success(), "peer failed: {status}");
    (one_way, round_trip)
}

fn spin_options() -> RigOptions {
    RigOptions {
        spin_before_block: Duration::from_micros(50),
        ..RigOptions::default()
    }
}

fn lockstep_bench(args: &Args, spin: bool) -> Histogram<u64> {
    let instance = format!("{}-ls{}", args.instance, if spin { "s" } else { "" });
    let rig = if spin {
        Rig::open_with(&instance, "plant", spin_options()).unwrap()
    } else {
        Rig::open(&instance, "plant").unwrap()
    };
    let mut peer = spawn_peer(if spin { "follower-spin" } else { "follower" }, &instance);
    let mut leader = LockstepLeader::new(&rig, &[node_ids::EMS], 1_000_000).unwrap();
    leader.wait_for_followers(LONG).unwrap();
    let mut h = Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 3).unwrap();
    let warmup = 1_000;
    let start = Instant::now();
    for k in 0..warmup + args.samples {
        let t0 = Instant::now();
        leader.step(k * 1_000_000, LONG).unwrap();
        if k >= warmup {
            h.record((t0.elapsed().as_nanos() as u64).max(1)).unwrap();
        }
    }
    let elapsed = start.elapsed();
    leader.shutdown().unwrap();
    let status = peer.wait().unwrap();
    assert!(status.success(), "peer failed: {status}");
    println!(
        "lock-step: {} steps in {:.2?} = {:.0} steps/s (real-time factor {:.0} at 1 ms frames, transport only)",
        warmup + args.samples,
        elapsed,
        (warmup + args.samples) as f64 / elapsed.as_secs_f64(),
        (warmup + args.samples) as f64 / elapsed.as_secs_f64() / 1000.0
    );
    h
}

fn main() {
    let args = parse_args();
    match args.peer.as_deref() {
        Some("echo") => return echo(&args.instance, false),
        Some("echo-spin") => return echo(&args.instance, true),
        Some("follower") => return follower(&args.instance, false),
        Some("follower-spin") => return follower(&args.instance, true),
        Some("follower-stuck") => return follower_stuck(&args.instance),
        Some(other) => panic!("unknown peer {other}"),
        None => {}
    }
    println!(
        "aea-shm latency, cross-process, {} samples per row (after 1000 warm-up), analog every {:?}",
        args.samples, args.period
    );
    let (one_way, rtt) = analog_bench(&args, false);
    report("analog one-way (blocking)", &one_way);
    report("analog round trip (blocking)", &rtt);
    let (one_way, rtt) = analog_bench(&args, true);
    report("analog one-way (spinning)", &one_way);
    report("analog round trip (spin rx)", &rtt);
    let steps = lockstep_bench(&args, false);
    report("lock-step step (tick+ack)", &steps);
    let steps = lockstep_bench(&args, true);
    report("lock-step step, 50 us spin", &steps);
    for ms in [20, 5] {
        let h = dead_peer_bench(&args, Duration::from_millis(ms), 10);
        report(&format!("dead peer found, {ms} ms liveness"), &h);
    }
}
