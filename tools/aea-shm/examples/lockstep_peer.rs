//! One side of a lock-step rig over shared memory, to run by hand in two or three terminals
//! (or to kill with `kill -9` and watch the others report it):
//!
//! ```text
//! cargo run -p aea-shm --example lockstep_peer -- plant    --shm demo --steps 5000 --followers ems,recorder
//! cargo run -p aea-shm --example lockstep_peer -- ems      --shm demo
//! cargo run -p aea-shm --example lockstep_peer -- recorder --shm demo
//! ```
//!
//! The order that makes every sample count: a follower creates its subscribers first, then
//! its `LockstepFollower` (whose JOIN tells the plant it is ready; the recorder also waits for
//! the telemetry publisher first); the plant creates its publishers, waits for the followers,
//! then for every step publishes the step's data and then the tick.

use std::time::{Duration, Instant};

use aea_shm::{
    AnalogSample, DEFAULT_INSTANCE, LockstepFollower, LockstepLeader, Rig, TelemetryRecord, Tick,
    node_ids,
};

const TIMEOUT: Duration = Duration::from_secs(10);
const STEP_NS: u32 = 1_000_000;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let role = args.next().ok_or("usage: lockstep_peer plant|ems|recorder [--shm NAME] [--steps N] [--followers ems,recorder]")?;
    let (mut shm, mut steps, mut followers) =
        (DEFAULT_INSTANCE.to_owned(), 1_000u64, vec![node_ids::EMS]);
    while let Some(a) = args.next() {
        let v = args.next().ok_or(format!("{a} needs a value"))?;
        match a.as_str() {
            "--shm" => shm = v,
            "--steps" => steps = v.parse()?,
            "--followers" => {
                followers = v
                    .split(',')
                    .map(|f| match f {
                        "ems" => Ok(node_ids::EMS),
                        "recorder" => Ok(node_ids::RECORDER),
                        other => Err(format!("unknown follower {other}")),
                    })
                    .collect::<Result<_, _>>()?
            }
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let rig = Rig::open(&shm, &role)?;
    for d in rig.stale_removed() {
        eprintln!(
            "removed the stale resources of dead {} (pid {:?})",
            d.name, d.pid
        );
    }
    match role.as_str() {
        "plant" => plant(&rig, steps, &followers),
        "ems" => ems(&rig),
        "recorder" => recorder(&rig),
        other => Err(format!("unknown role {other}").into()),
    }
}

fn plant(rig: &Rig, steps: u64, followers: &[u32]) -> Result<(), Box<dyn std::error::Error>> {
    let analog = rig.analog_publisher()?;
    let telemetry = rig.telemetry_publisher()?;
    let mut leader = LockstepLeader::new(rig, followers, STEP_NS)?;
    eprintln!(
        "plant: waiting for followers {followers:?} on {}",
        rig.instance()
    );
    leader.wait_for_followers(Duration::from_secs(60))?;
    let start = Instant::now();
    for k in 0..steps {
        let t_ns = k * u64::from(STEP_NS);
        let mut s = AnalogSample::zeroed(k, t_ns);
        s.gen_voltage_v = 270.0;
        s.gen_current_a = 300.0 + (k % 100) as f32;
        s.bus_voltage_v = 269.5;
        s.valid = AnalogSample::VALID_GEN | AnalogSample::VALID_BUS;
        analog.publish(&s)?;
        let power_kw = s.gen_voltage_v * s.gen_current_a / 1000.0;
        telemetry.publish(
            &TelemetryRecord::from_values(k, t_ns, &[power_kw]).map_err(|_| "too many values")?,
        )?;
        leader.step(t_ns, TIMEOUT)?;
    }
    leader.shutdown()?;
    let dt = start.elapsed();
    println!(
        "plant: {steps} steps in {dt:.2?} ({:.0} steps/s)",
        steps as f64 / dt.as_secs_f64()
    );
    Ok(())
}

fn ems(rig: &Rig) -> Result<(), Box<dyn std::error::Error>> {
    let analog = rig.analog_subscriber()?;
    let mut f = LockstepFollower::new(rig, node_ids::EMS)?;
    let mut peak_kw = 0.0f32;
    loop {
        match f.next_tick(Duration::from_secs(60))? {
            Tick::Step(tick) => {
                let t0 = Instant::now();
                let s = analog.try_recv()?.ok_or("no analog sample for the tick")?;
                if s.step != tick.step {
                    return Err(format!("analog step {} for tick {}", s.step, tick.step).into());
                }
                peak_kw = peak_kw.max(s.gen_voltage_v * s.gen_current_a / 1000.0);
                f.ack(t0.elapsed().as_nanos() as u64)?;
            }
            Tick::Shutdown { aborted } => {
                println!(
                    "ems: shutdown (aborted: {aborted}), peak generator power {peak_kw:.1} kW"
                );
                return Ok(());
            }
        }
    }
}

fn recorder(rig: &Rig) -> Result<(), Box<dyn std::error::Error>> {
    let mut telemetry = rig.telemetry_subscriber()?;
    eprintln!("recorder: waiting for the plant's telemetry publisher");
    if !telemetry.wait_for_publisher(Duration::from_secs(60))? {
        return Err("no telemetry publisher".into());
    }
    let mut f = LockstepFollower::new(rig, node_ids::RECORDER)?;
    let mut records = 0u64;
    loop {
        match f.next_tick(Duration::from_secs(60))? {
            Tick::Step(tick) => {
                // The plant published the record of this step before the tick.
                let mut got_this_step = false;
                telemetry.drain(|r| {
                    records += 1;
                    got_this_step |= r.step == tick.step;
                })?;
                if !got_this_step {
                    return Err(format!("no telemetry record for step {}", tick.step).into());
                }
                f.ack(0)?;
            }
            Tick::Shutdown { aborted } => {
                println!("recorder: shutdown (aborted: {aborted}), {records} records");
                return Ok(());
            }
        }
    }
}
