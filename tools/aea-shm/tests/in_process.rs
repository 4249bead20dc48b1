//! Channels and the lock-step handshake between threads of one process (each thread has its
//! own node, as separate processes would). Every test uses its own rig instance.

use std::thread;
use std::time::Duration;

use aea_shm::{
    AnalogSample, LockstepError, LockstepFollower, LockstepLeader, Rig, TelemetryRecord, Tick,
    node_ids,
};

/// Generous: only reached when something is broken.
const LONG: Duration = Duration::from_secs(20);

fn instance(test: &str) -> String {
    format!("ip{}-{test}", std::process::id())
}

#[test]
fn analog_round_trip_and_timeout() {
    let inst = instance("analog");
    let plant = Rig::open(&inst, "plant").unwrap();
    let ems = Rig::open(&inst, "ems").unwrap();
    let mut sub = ems.analog_subscriber().unwrap();
    let publisher = plant.analog_publisher().unwrap();
    assert_eq!(sub.try_recv().unwrap(), None);
    // Nothing published: the wait ends by its timeout, with nothing.
    assert_eq!(sub.recv_timeout(Duration::from_millis(5)).unwrap(), None);

    let mut s = AnalogSample::zeroed(7, 7_000_000);
    s.gen_current_a = 412.5;
    s.bus_voltage_v = 270.0;
    s.load_current_a[7] = 277.0;
    s.valid = AnalogSample::VALID_GEN | AnalogSample::VALID_BUS;
    assert_eq!(publisher.publish(&s).unwrap(), 1);
    assert_eq!(sub.recv_timeout(LONG).unwrap(), Some(s));
    assert_eq!(sub.try_recv().unwrap(), None);
}

#[test]
fn blocked_receiver_is_woken_by_another_thread() {
    let inst = instance("wake");
    let ems = Rig::open(&inst, "ems").unwrap();
    let mut sub = ems.analog_subscriber().unwrap();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let inst2 = inst.clone();
    let t = thread::spawn(move || {
        let plant = Rig::open(&inst2, "plant").unwrap();
        let publisher = plant.analog_publisher().unwrap();
        ready_rx.recv().unwrap();
        for step in 0..100u64 {
            publisher
                .publish(&AnalogSample::zeroed(step, step * 1_000_000))
                .unwrap();
        }
        // A subscriber maps a publisher's memory when it first receives from it: a publisher
        // that is gone by then takes its samples along. A plant outlives its readers.
        done_rx.recv().unwrap();
    });
    ready_tx.send(()).unwrap();
    // The buffer holds 16 and overwrites the oldest: the last sample always arrives.
    let mut last = None;
    while last != Some(99) {
        let s = sub.recv_timeout(LONG).unwrap().expect("sample");
        assert!(last.is_none_or(|l| s.step > l), "in order");
        last = Some(s.step);
    }
    done_tx.send(()).unwrap();
    t.join().unwrap();
}

#[test]
fn telemetry_drops_nothing_with_a_slow_reader() {
    const N: u64 = 2_000; // > the 256-record buffer
    let inst = instance("telemetry");
    let rec = Rig::open(&inst, "recorder").unwrap();
    let mut sub = rec.telemetry_subscriber().unwrap();
    let inst2 = inst.clone();
    let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
    let t = thread::spawn(move || {
        let plant = Rig::open(&inst2, "plant").unwrap();
        let publisher = plant.telemetry_publisher().unwrap();
        // The recorder's "ready" (in a run: its lock-step JOIN).
        go_rx.recv().unwrap();
        for step in 0..N {
            let values = [step as f32, 2.0 * step as f32];
            let r = TelemetryRecord::from_values(step, step * 1_000_000, &values).unwrap();
            assert_eq!(publisher.publish(&r).unwrap(), 1);
        }
    });
    assert!(sub.wait_for_publisher(LONG).unwrap());
    go_tx.send(()).unwrap();
    for step in 0..N {
        let r = sub.recv_timeout(LONG).unwrap().expect("record");
        assert_eq!(r.step, step, "no record lost or reordered");
        assert_eq!(r.as_slice(), &[step as f32, 2.0 * step as f32]);
        if step % 500 == 0 {
            // Let the publisher fill the buffer and block on it.
            thread::sleep(Duration::from_millis(20));
        }
    }
    t.join().unwrap();
}

#[test]
fn instances_are_isolated() {
    let a = instance("iso-a");
    let b = instance("iso-b");
    let plant_a = Rig::open(&a, "plant").unwrap();
    let ems_b = Rig::open(&b, "ems").unwrap();
    let sub_b = ems_b.analog_subscriber().unwrap();
    let pub_a = plant_a.analog_publisher().unwrap();
    assert_eq!(pub_a.publish(&AnalogSample::zeroed(1, 0)).unwrap(), 0);
    assert_eq!(sub_b.try_recv().unwrap(), None);
    assert_ne!(pub_a.service(), sub_b.service());
}

#[test]
fn second_plant_on_one_instance_is_refused() {
    let inst = instance("two-plants");
    let one = Rig::open(&inst, "plant").unwrap();
    let two = Rig::open(&inst, "plant2").unwrap();
    let _p = one.analog_publisher().unwrap();
    match two.analog_publisher() {
        Err(e @ aea_shm::OpenError::Port { .. }) => {
            assert!(e.to_string().contains("another plant"), "{e}")
        }
        other => panic!("expected a refused publisher, got {other:?}"),
    }
}

fn follower_loop(inst: String, node: u32, steps: u64) -> Vec<u64> {
    let rig = Rig::open(&inst, &format!("f{node}")).unwrap();
    let mut f = LockstepFollower::new(&rig, node).unwrap();
    let mut seen = Vec::new();
    loop {
        match f.next_tick(LONG).unwrap() {
            Tick::Step(t) => {
                assert_eq!(t.sim_time_ns, t.step * 1_000_000);
                seen.push(t.step);
                f.ack(t.step * 10 + u64::from(node)).unwrap();
            }
            Tick::Shutdown { aborted } => {
                assert!(!aborted);
                break;
            }
        }
    }
    assert_eq!(seen.len() as u64, steps);
    seen
}

#[test]
fn lockstep_two_followers_in_threads() {
    const STEPS: u64 = 300;
    let inst = instance("lockstep");
    // Followers start first: their joins are repeated until the leader is there.
    let f1 = {
        let inst = inst.clone();
        thread::spawn(move || follower_loop(inst, node_ids::EMS, STEPS))
    };
    let f2 = {
        let inst = inst.clone();
        thread::spawn(move || follower_loop(inst, node_ids::RECORDER, STEPS))
    };
    let rig = Rig::open(&inst, "plant").unwrap();
    let mut leader =
        LockstepLeader::new(&rig, &[node_ids::EMS, node_ids::RECORDER], 1_000_000).unwrap();
    for k in 0..STEPS {
        let r = leader.step(k * 1_000_000, LONG).unwrap();
        assert_eq!(r.step, k);
        // Both answered for k: the larger compute_ns is the recorder's (k*10 + 2).
        assert_eq!(r.max_compute_ns, k * 10 + u64::from(node_ids::RECORDER));
    }
    leader.shutdown().unwrap();
    let expected: Vec<u64> = (0..STEPS).collect();
    assert_eq!(f1.join().unwrap(), expected);
    assert_eq!(f2.join().unwrap(), expected);
}

#[test]
fn leader_times_out_on_a_missing_follower_and_names_it() {
    let inst = instance("missing");
    let rig = Rig::open(&inst, "plant").unwrap();
    let mut leader = LockstepLeader::new(&rig, &[node_ids::EMS], 1_000_000).unwrap();
    match leader.step(0, Duration::from_millis(30)) {
        Err(LockstepError::Timeout {
            step: None,
            missing,
            ..
        }) => assert_eq!(missing, vec![node_ids::EMS]),
        other => panic!("expected a join timeout, got {other:?}"),
    }
}

#[test]
fn follower_must_ack_before_the_next_tick_and_sees_leave() {
    let inst = instance("protocol");
    let inst2 = inst.clone();
    let t = thread::spawn(move || {
        let rig = Rig::open(&inst2, "ems").unwrap();
        let mut f = LockstepFollower::new(&rig, node_ids::EMS).unwrap();
        assert!(matches!(f.ack(0), Err(LockstepError::NothingToAcknowledge)));
        let Tick::Step(t0) = f.next_tick(LONG).unwrap() else {
            panic!("tick 0 expected")
        };
        assert_eq!(t0.step, 0);
        assert!(matches!(
            f.next_tick(LONG),
            Err(LockstepError::NotAcknowledged { step: 0 })
        ));
        f.ack(0).unwrap();
        // Dropped here without waiting for the shutdown: sends LEAVE.
    });
    let rig = Rig::open(&inst, "plant").unwrap();
    let mut leader = LockstepLeader::new(&rig, &[node_ids::EMS], 1_000_000).unwrap();
    leader.step(0, LONG).unwrap();
    t.join().unwrap();
    assert!(matches!(
        leader.step(1_000_000, LONG),
        Err(LockstepError::PeerLeft { node }) if node == node_ids::EMS
    ));
}

#[test]
fn dropped_leader_aborts_the_followers() {
    let inst = instance("abort");
    let inst2 = inst.clone();
    let t = thread::spawn(move || {
        let rig = Rig::open(&inst2, "ems").unwrap();
        let mut f = LockstepFollower::new(&rig, node_ids::EMS).unwrap();
        let Tick::Step(_) = f.next_tick(LONG).unwrap() else {
            panic!("tick 0 expected")
        };
        f.ack(0).unwrap();
        f.next_tick(LONG).unwrap()
    });
    let rig = Rig::open(&inst, "plant").unwrap();
    let mut leader = LockstepLeader::new(&rig, &[node_ids::EMS], 1_000_000).unwrap();
    leader.step(0, LONG).unwrap();
    drop(leader);
    assert_eq!(t.join().unwrap(), Tick::Shutdown { aborted: true });
}

#[test]
fn split_step_begin_then_end() {
    let inst = instance("split");
    let inst2 = inst.clone();
    let t = thread::spawn(move || follower_loop(inst2, node_ids::EMS, 3));
    let rig = Rig::open(&inst, "plant").unwrap();
    let mut leader = LockstepLeader::new(&rig, &[node_ids::EMS], 1_000_000).unwrap();
    assert!(matches!(
        leader.end_step(LONG),
        Err(LockstepError::Protocol { .. })
    ));
    for k in 0..3u64 {
        assert_eq!(leader.begin_step(k * 1_000_000, LONG).unwrap(), k);
        // (the plant's work that must follow tick k goes here)
        if k == 1 {
            assert!(matches!(
                leader.begin_step(0, LONG),
                Err(LockstepError::Protocol { .. })
            ));
        }
        assert_eq!(leader.end_step(LONG).unwrap().step, k);
    }
    leader.shutdown().unwrap();
    assert_eq!(t.join().unwrap(), vec![0, 1, 2]);
}

#[test]
fn a_reader_that_never_waits_does_not_disturb_the_publisher() {
    // A passive observer (the bus recorder's clock tap) only polls; its listener is never
    // drained. The publisher's wake-up must not fill up or fail.
    let inst = instance("passive");
    let tap = Rig::open(&inst, "tap").unwrap();
    let ticks = tap.subscriber::<aea_shm::ClockTick>().unwrap();
    let plant = Rig::open(&inst, "plant").unwrap();
    let clock = plant.publisher::<aea_shm::ClockTick>().unwrap();
    for k in 0..20_000u64 {
        let t = aea_shm::ClockTick {
            step: k,
            sim_time_ns: k * 1_000_000,
            step_ns: 1_000_000,
            flags: 0,
        };
        assert_eq!(clock.publish(&t).unwrap(), 1);
    }
    // The buffer (4) kept the newest ticks.
    let mut newest = None;
    ticks.drain(|t| newest = Some(t.step)).unwrap();
    assert_eq!(newest, Some(19_999));
}

#[test]
fn spinning_receiver_gets_the_same_samples() {
    let inst = instance("spin");
    let options = aea_shm::RigOptions {
        spin_before_block: Duration::from_micros(200),
        ..aea_shm::RigOptions::default()
    };
    let ems = Rig::open_with(&inst, "ems", options).unwrap();
    let mut sub = ems.analog_subscriber().unwrap();
    let plant = Rig::open(&inst, "plant").unwrap();
    let publisher = plant.analog_publisher().unwrap();
    assert_eq!(sub.recv_timeout(Duration::from_millis(1)).unwrap(), None);
    publisher.publish(&AnalogSample::zeroed(5, 5)).unwrap();
    assert_eq!(sub.recv_timeout(LONG).unwrap().map(|s| s.step), Some(5));
}

#[test]
fn a_peer_with_another_layout_or_qos_is_refused() {
    use iceoryx2::prelude::*;
    // Another process (a build with a different payload, or different QoS) made the
    // services first, through iceoryx2 directly.
    let inst = instance("mismatch");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let analog: ServiceName = format!("aea-hil/{inst}/analog")
        .as_str()
        .try_into()
        .unwrap();
    let _other_layout = node
        .service_builder(&analog)
        .publish_subscribe::<u64>()
        .create()
        .unwrap();
    let clock: ServiceName = format!("aea-hil/{inst}/clock").as_str().try_into().unwrap();
    let _other_qos = node
        .service_builder(&clock)
        .publish_subscribe::<aea_shm::ClockTick>()
        .subscriber_max_buffer_size(1)
        .create()
        .unwrap();

    let rig = Rig::open(&inst, "ems").unwrap();
    for result in [
        rig.analog_subscriber().map(|_| ()),
        rig.subscriber::<aea_shm::ClockTick>().map(|_| ()),
    ] {
        match result {
            Err(aea_shm::OpenError::Service { reason, .. }) => {
                assert!(reason.starts_with("publish-subscribe"), "{reason}")
            }
            other => panic!("expected a refused service, got {other:?}"),
        }
    }
}

/// A wait whose remaining time is under a microsecond still ends. iceoryx2 0.10 passes the
/// listener's timeout to SO_RCVTIMEO in whole microseconds, and a timeval of {0, 0} means
/// "no timeout": a sub-microsecond remainder blocked until the next notification, forever
/// once the notifier was gone (a hung `aea run` after a lock-step run). Thousands of waits
/// of 0.3-3 us each reach that remainder many times over; the watchdog turns a hang into a
/// failure.
#[test]
fn sub_microsecond_remainders_of_a_wait_do_not_block() {
    let inst = instance("submicro");
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    thread::spawn(move || {
        let ems = Rig::open(&inst, "ems").unwrap();
        let mut sub = ems.analog_subscriber().unwrap();
        for i in 0..20_000u64 {
            let timeout = Duration::from_nanos(300 + (i * 7919) % 2700);
            assert_eq!(sub.recv_timeout(timeout).unwrap(), None);
        }
        done_tx.send(()).unwrap();
    });
    assert!(
        done_rx.recv_timeout(LONG).is_ok(),
        "a recv_timeout of a few microseconds blocked for {LONG:?}"
    );
}
