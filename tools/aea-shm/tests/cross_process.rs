//! The lock-step handshake and dead-peer detection across processes. The second process is
//! this test binary run again with `AEA_SHM_TEST_PEER=<role>` (test `peer_main`, which does
//! nothing in a normal run). Tests here run one at a time (they look at the dead nodes of the
//! whole machine) and each uses its own rig instance.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::sync::mpsc::{self, Receiver};
use std::thread;
use std::time::{Duration, Instant};

use aea_shm::{
    AnalogSample, LockstepError, LockstepFollower, LockstepLeader, Payload, PublishError, Rig,
    RigOptions, TelemetryRecord, Tick, node_ids, remove_stale_resources,
};

const PEER_ENV: &str = "AEA_SHM_TEST_PEER";
const INSTANCE_ENV: &str = "AEA_SHM_TEST_INSTANCE";
/// Only reached when something is broken (a dead peer must be found long before).
const LONG: Duration = Duration::from_secs(30);
const STEP_NS: u32 = 1_000_000;
const ROUND_TRIP_STEPS: u64 = 2_000;

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn instance(test: &str) -> String {
    format!("xp{}-{test}", std::process::id())
}

/// A peer process; killed (SIGKILL) and reaped when dropped.
struct Peer {
    child: Child,
}

impl Peer {
    /// Starts this test binary as `role` on `instance`; returns the peer and its `PEER ...`
    /// lines (without the prefix).
    fn spawn(role: &str, instance: &str) -> (Self, Receiver<String>) {
        let exe = std::env::current_exe().unwrap();
        let mut child = Command::new(exe)
            .args(["--exact", "peer_main", "--nocapture", "--test-threads", "1"])
            .env(PEER_ENV, role)
            .env(INSTANCE_ENV, instance)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                // The harness may have written "test peer_main ... " on the same line.
                if let Some(at) = line.find("PEER ")
                    && tx.send(line[at + 5..].to_owned()).is_err()
                {
                    break;
                }
            }
        });
        (Self { child }, rx)
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn wait_success(mut self) {
        let status = self.child.wait().unwrap();
        assert!(status.success(), "peer failed: {status}");
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn expect_line(rx: &Receiver<String>, want: &str) {
    let got = rx.recv_timeout(LONG).expect("peer line");
    assert_eq!(got, want);
}

fn sigkill(pid: u32) {
    let pid = libc::pid_t::try_from(pid).unwrap();
    // SAFETY: kill(2) takes plain integers; `pid` is our own child, not yet reaped (its
    // `Child` is still held), so the pid cannot have been reused.
    let rc = unsafe { libc::kill(pid, libc::SIGKILL) };
    assert_eq!(rc, 0, "kill -9 {pid}");
}

/// Kills `pid` once the peer says `when`; returns the moment of the kill.
fn kill_when(rx: Receiver<String>, when: &'static str, pid: u32) -> thread::JoinHandle<Instant> {
    thread::spawn(move || {
        expect_line(&rx, when);
        sigkill(pid);
        Instant::now()
    })
}

fn block_forever() -> ! {
    // Blocks until the parent kills us (it never writes to our stdin).
    let mut buf = [0u8; 1];
    let _ = std::io::stdin().read(&mut buf);
    panic!("stdin closed: the parent went away");
}

fn say(msg: &str) {
    use std::io::Write;
    println!("PEER {msg}");
    std::io::stdout().flush().unwrap();
}

/// EMS-like follower: on tick k reads the analog sample of step k (published before the tick)
/// and answers with `compute_ns` = the sample's generator current. `stuck_at`: on that tick,
/// announce `STUCK` and hang instead of answering.
fn run_follower(inst: &str, stuck_at: Option<u64>) {
    let rig = Rig::open(inst, "ems").unwrap();
    let analog = rig.analog_subscriber().unwrap();
    let mut f = LockstepFollower::new(&rig, node_ids::EMS).unwrap();
    say("READY");
    loop {
        match f.next_tick(LONG).unwrap() {
            Tick::Step(t) => {
                if Some(t.step) == stuck_at {
                    say("STUCK");
                    block_forever();
                }
                let s = analog
                    .try_recv()
                    .unwrap()
                    .expect("analog sample before the tick");
                assert_eq!(s.step, t.step);
                f.ack(s.gen_current_a as u64).unwrap();
            }
            Tick::Shutdown { aborted } => {
                assert!(!aborted);
                say("DONE");
                return;
            }
        }
    }
}

fn analog_for(step: u64) -> AnalogSample {
    let mut s = AnalogSample::zeroed(step, step * u64::from(STEP_NS));
    s.gen_current_a = (step % 1000) as f32 + 100.0;
    s.valid = AnalogSample::VALID_GEN;
    s
}

/// Plant-like leader: analog sample k, then tick k, `steps` times.
fn lead(rig: &Rig, steps: u64) -> LockstepLeader {
    let analog = rig.analog_publisher().unwrap();
    let mut leader = LockstepLeader::new(rig, &[node_ids::EMS], STEP_NS).unwrap();
    // The follower subscribed to everything before it joined: from here on it sees every sample.
    leader.wait_for_followers(LONG).unwrap();
    for k in 0..steps {
        analog.publish(&analog_for(k)).unwrap();
        let r = leader.step(k * u64::from(STEP_NS), LONG).unwrap();
        assert_eq!(r.step, k);
        assert_eq!(r.max_compute_ns, analog_for(k).gen_current_a as u64);
    }
    leader
}

#[test]
fn peer_main() {
    let Ok(role) = std::env::var(PEER_ENV) else {
        return; // a normal test run: nothing to do
    };
    let inst = std::env::var(INSTANCE_ENV).unwrap();
    match role.as_str() {
        "follower" => run_follower(&inst, None),
        "follower-stuck-at-10" => run_follower(&inst, Some(10)),
        "leader-stuck-after-5" => {
            let rig = Rig::open(&inst, "plant").unwrap();
            let _leader = lead(&rig, 5);
            say("STUCK");
            block_forever();
        }
        "recorder-stuck" => {
            let rig = Rig::open(&inst, "recorder").unwrap();
            let mut telemetry = rig.telemetry_subscriber().unwrap();
            assert!(telemetry.wait_for_publisher(LONG).unwrap());
            say("READY");
            block_forever(); // never reads
        }
        "crash-holding-ports" => {
            let rig = Rig::open(&inst, "plant").unwrap();
            let _leader = LockstepLeader::new(&rig, &[node_ids::EMS], STEP_NS).unwrap();
            let _analog = rig.analog_publisher().unwrap();
            let _telemetry = rig.telemetry_publisher().unwrap();
            say("READY");
            block_forever();
        }
        other => panic!("unknown peer role {other}"),
    }
}

#[test]
fn lockstep_round_trip_across_processes() {
    let _serial = serial();
    let inst = instance("roundtrip");
    let (peer, lines) = Peer::spawn("follower", &inst);
    let rig = Rig::open(&inst, "plant").unwrap();
    let mut leader = lead(&rig, ROUND_TRIP_STEPS);
    leader.shutdown().unwrap();
    expect_line(&lines, "READY");
    expect_line(&lines, "DONE");
    peer.wait_success();
}

#[test]
fn killed_follower_is_reported_and_the_next_run_starts_cleanly() {
    let _serial = serial();
    let inst = instance("deadfollower");
    let (peer, lines) = Peer::spawn("follower-stuck-at-10", &inst);
    expect_line(&lines, "READY");
    let killer = kill_when(lines, "STUCK", peer.pid());
    {
        let rig = Rig::open(&inst, "plant").unwrap();
        let mut leader = lead(&rig, 10);
        let err = leader.step(10 * u64::from(STEP_NS), LONG).unwrap_err();
        let detected = Instant::now();
        let killed = killer.join().unwrap();
        match err {
            LockstepError::PeerDied { peers } => {
                assert!(
                    // Named by our scan; or, if another iceoryx2 process on the machine cleaned
                    // it up first, by the dead-notifier event of its channel.
                    peers.iter().any(|p| p.contains(&format!("{inst}/ems"))
                        || p.contains(&format!("{inst}/ack"))),
                    "{peers:?}"
                );
            }
            other => panic!("expected PeerDied, got {other:?}"),
        }
        eprintln!(
            "dead follower detected {:?} after SIGKILL",
            detected.saturating_duration_since(killed)
        );
    }
    drop(peer);

    // Same instance again, as after a crash of a run: a full run goes through.
    let (peer, lines) = Peer::spawn("follower", &inst);
    let rig = Rig::open(&inst, "plant").unwrap();
    let mut leader = lead(&rig, 100);
    leader.shutdown().unwrap();
    expect_line(&lines, "READY");
    expect_line(&lines, "DONE");
    peer.wait_success();
}

#[test]
fn dead_notifier_event_wakes_the_leader_when_another_process_cleans_up() {
    let _serial = serial();
    let inst = instance("deadevent");
    let (peer, lines) = Peer::spawn("follower-stuck-at-10", &inst);
    expect_line(&lines, "READY");
    let pid = peer.pid();
    let prefix = format!("aea-hil/{inst}/");
    // A third party kills the follower and removes its resources, as any iceoryx2 process
    // starting on the machine would.
    let cleaner = thread::spawn(move || {
        expect_line(&lines, "STUCK");
        sigkill(pid);
        loop {
            let dead = remove_stale_resources(&prefix).unwrap();
            if !dead.is_empty() {
                return dead;
            }
            thread::sleep(Duration::from_millis(1));
        }
    });
    // The leader never scans by itself here: only the dead-notifier event can tell it.
    let options = RigOptions {
        liveness_interval: Duration::from_secs(3600),
        ..RigOptions::default()
    };
    let rig = Rig::open_with(&inst, "plant", options).unwrap();
    let mut leader = lead(&rig, 10);
    let err = leader.step(10 * u64::from(STEP_NS), LONG).unwrap_err();
    let dead = cleaner.join().unwrap();
    assert_eq!(dead.len(), 1);
    assert!(dead[0].name.ends_with("/ems"), "{dead:?}");
    match err {
        LockstepError::PeerDied { peers } => {
            // Named if the node could still be read, else the channel that reported it.
            assert!(
                peers
                    .iter()
                    .any(|p| p.contains(&format!("{inst}/ems"))
                        || p.contains(&format!("{inst}/ack"))),
                "{peers:?}"
            );
        }
        other => panic!("expected PeerDied, got {other:?}"),
    }
}

#[test]
fn telemetry_publisher_reports_a_dead_reader() {
    let _serial = serial();
    let inst = instance("deadreader");
    let options = RigOptions {
        backpressure_limit: Duration::from_millis(200),
        ..RigOptions::default()
    };
    let rig = Rig::open_with(&inst, "plant", options).unwrap();
    let telemetry = rig.telemetry_publisher().unwrap();
    let (mut peer, lines) = Peer::spawn("recorder-stuck", &inst);
    expect_line(&lines, "READY");
    // Fill the reader's buffer: every record is delivered, none dropped.
    for k in 0..TelemetryRecord::QOS.buffer as u64 {
        let r = TelemetryRecord::from_values(k, k, &[k as f32]).unwrap();
        assert_eq!(telemetry.publish(&r).unwrap(), 1);
    }
    sigkill(peer.pid());
    peer.child.wait().unwrap();
    // The next record cannot be delivered; the publisher finds out why.
    match telemetry.publish(&TelemetryRecord::empty(999, 0)) {
        Err(PublishError::PeerDied { peers, .. }) => {
            assert!(
                peers
                    .iter()
                    .any(|p| p.contains(&format!("{inst}/recorder"))),
                "{peers:?}"
            );
        }
        other => panic!("expected PeerDied, got {other:?}"),
    }
}

#[test]
fn killed_leader_is_reported_to_the_follower() {
    let _serial = serial();
    let inst = instance("deadleader");
    let (peer, lines) = Peer::spawn("leader-stuck-after-5", &inst);
    let killer = kill_when(lines, "STUCK", peer.pid());
    let rig = Rig::open(&inst, "ems").unwrap();
    let analog = rig.analog_subscriber().unwrap();
    let mut f = LockstepFollower::new(&rig, node_ids::EMS).unwrap();
    for k in 0..5 {
        let Tick::Step(t) = f.next_tick(LONG).unwrap() else {
            panic!("tick expected")
        };
        assert_eq!(t.step, k);
        let s = analog.try_recv().unwrap().expect("analog sample");
        f.ack(s.gen_current_a as u64).unwrap();
    }
    let err = f.next_tick(LONG).unwrap_err();
    let detected = Instant::now();
    let killed = killer.join().unwrap();
    match err {
        LockstepError::PeerDied { peers } => {
            assert!(
                // (or the dead-notifier event of the clock, see above)
                peers.iter().any(|p| p.contains(&format!("{inst}/plant"))
                    || p.contains(&format!("{inst}/clock"))),
                "{peers:?}"
            );
        }
        other => panic!("expected PeerDied, got {other:?}"),
    }
    eprintln!(
        "dead leader detected {:?} after SIGKILL",
        detected.saturating_duration_since(killed)
    );
}

#[test]
fn stale_resources_of_a_crashed_process_are_removed_at_start() {
    let _serial = serial();
    let inst = instance("stale");
    let (mut peer, lines) = Peer::spawn("crash-holding-ports", &inst);
    expect_line(&lines, "READY");
    sigkill(peer.pid());
    peer.child.wait().unwrap();

    // The crashed plant still holds the single clock, analog and telemetry publishers.
    let rig = Rig::open(&inst, "plant").unwrap();
    // Our open removed it, unless a process outside this test binary (any iceoryx2 node
    // being created on this machine) was quicker; either way it must be gone now.
    let removed: Vec<&str> = rig
        .stale_removed()
        .iter()
        .map(|d| d.name.as_str())
        .collect();
    let plant = format!("aea-hil/{inst}/plant");
    assert!(
        removed.is_empty() || removed == [plant.as_str()],
        "{removed:?}"
    );
    assert!(rig.check_dead_peers().unwrap().is_empty());

    // Now a new plant gets them and runs.
    let (peer2, lines2) = Peer::spawn("follower", &inst);
    let telemetry = rig.telemetry_publisher().unwrap();
    let mut leader = lead(&rig, 50);
    leader.shutdown().unwrap();
    drop(telemetry);
    expect_line(&lines2, "READY");
    expect_line(&lines2, "DONE");
    peer2.wait_success();
}
