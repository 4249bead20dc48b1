//! `aea plant`: the plant emulator as a process of the rig, on the CAN and iceoryx2
//! transports. It leads the lock-step clock; in real time it paces its 1 ms frames on
//! absolute deadlines.
//!
//! Per frame `k`: publish the analog sample of `k`; on a sync frame (every
//! [`aea_rig::SYNC_FRAMES`]) publish the clock tick (lock-step), send the frames due
//! at `k`, wait for the EMS's acknowledgement and its frames due at `k`; apply the
//! commands in force; publish telemetry every trace period; step the plant. This is the
//! same order as the in-process rig of `aea simulate --ems on`, so both give the same
//! trace.

use crate::cmd::node::{
    Mode, TransportArgs, load_scenario, open_can, ready, receive_expected, send_all,
};
use crate::cmd::rt::RtArgs;
use crate::error::CliError;
use aea_harness::report::PlantReport;
use aea_rig::inproc::PlantNode;
use aea_rig::plant_io::PlantContext;
use aea_rig::reaction::ReactionTracker;
use aea_shm::{AnalogSample, LockstepLeader, Rig, TelemetryRecord, node_ids};
use plant_emulator::engine::{FRAME_S, Plant};
use plant_emulator::ports::Commands;
use plant_emulator::record::{stats::TestStats, trace};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How the plant reaches the test start.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitArg {
    /// The paper's enabling sequence (Table 2), from t = 0.
    Settle,
    /// Numerical trim straight to the equilibrium at the test start.
    Trim,
}

/// Arguments of `aea plant`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The scenario file.
    #[arg(default_value = "scenarios/paper.toml")]
    pub scenario: PathBuf,
    #[command(flatten)]
    pub transport: TransportArgs,
    /// How the plant reaches the test start.
    #[arg(long, value_enum, default_value_t = InitArg::Settle)]
    pub init: InitArg,
    /// End the test phase at this absolute time, s.
    #[arg(long, value_name = "SECONDS")]
    pub until: Option<f64>,
    /// Directory for `plant.json` (the plant side's figures and counters).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// How long to wait for a silent peer before giving up, s.
    #[arg(long, default_value_t = 20.0)]
    pub peer_timeout: f64,
    /// Real-time options (`--mode realtime` only).
    #[command(flatten)]
    pub rt: RtArgs,
}

fn failed(what: &str) -> impl Fn(aea_shm::OpenError) -> CliError + '_ {
    move |e| CliError::Failed(anyhow::anyhow!("{what}: {e}"))
}

fn lockstep_err(e: aea_shm::LockstepError) -> CliError {
    CliError::Failed(anyhow::anyhow!("lock-step: {e}"))
}

/// A lock-step wait cut short by the signal of a stop (SIGTERM from `aea run`'s `stop`, or
/// SIGINT): the run ends there, as a real-time one does, instead of failing.
fn stopped_by_signal(e: &aea_shm::LockstepError) -> bool {
    matches!(
        e,
        aea_shm::LockstepError::Receive(aea_shm::ReceiveError::Interrupted { .. })
    ) && crate::cmd::node::stop_requested()
}

/// The analog sample of frame `k`.
pub fn analog_sample(k: u64, m: &plant_emulator::ports::Measurements) -> AnalogSample {
    let mut s = AnalogSample::zeroed(k, k * 1_000_000);
    s.gen_current_a = m.gen_current_a as f32;
    s.gen_voltage_v = m.gen_voltage_v as f32;
    s.bus_voltage_v = m.gen_voltage_v as f32;
    s.bus_current_a = m.channels.iter().map(|c| c.current_a).sum::<f64>() as f32;
    for (dst, c) in s.load_current_a.iter_mut().zip(m.channels.iter()) {
        *dst = c.current_a as f32;
    }
    s.valid = AnalogSample::VALID_GEN | AnalogSample::VALID_BUS | AnalogSample::VALID_LOADS;
    s
}

/// Runs the subcommand.
pub fn run(args: &Args) -> Result<(), CliError> {
    let scen = load_scenario(&args.scenario)?;
    if !(args.peer_timeout.is_finite() && args.peer_timeout > 0.0) {
        return Err(CliError::bad_input(
            "--peer-timeout: expected a time in s above 0",
        ));
    }
    let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
    let mut plant = Plant::new(&scen);
    let test_start_s = plant.test_start_s();
    let end_s = args
        .until
        .unwrap_or(scen.timing.end_s)
        .min(scen.timing.end_s);
    if let Some(u) = args.until
        && !(u.is_finite() && u > test_start_s)
    {
        return Err(CliError::bad_input(format!(
            "--until {u}: expected an absolute time after the test start ({test_start_s} s)"
        )));
    }
    let trim_residual = if args.init == InitArg::Trim {
        Some(
            plant
                .trim()
                .map_err(|e| CliError::Failed(anyhow::anyhow!("trim: {e}")))?,
        )
    } else {
        None
    };

    if plant.external_slots() > 0 {
        // The FMUs of `[[fmu]]`: checked and instantiated before the rig starts (exit 2).
        let bad = |e: String| CliError::bad_input(format!("{}: {e}", args.scenario.display()));
        aea_fmi_host::check(&scen).map_err(|e| bad(e.to_string()))?;
        plant
            .attach_externals(&aea_fmi_host::HOST)
            .map_err(|e| bad(e.to_string()))?;
    }
    let mut bus = open_can(&args.transport.can)?;
    let rig = Rig::open(&args.transport.shm, "plant").map_err(failed("iceoryx2"))?;
    let analog = rig.analog_publisher().map_err(failed("analog channel"))?;
    let telemetry = rig.telemetry_publisher().map_err(failed("telemetry"))?;
    let lockstep = args.transport.mode == Mode::Lockstep;
    let mut leader = if lockstep {
        Some(
            LockstepLeader::new(&rig, &[node_ids::EMS], 1_000_000)
                .map_err(failed("lock-step clock"))?,
        )
    } else {
        None
    };
    let ctx = PlantContext {
        engine_failed: scen.epgs.engine_failed,
        test_start_s,
    };
    let mut node = PlantNode::new(ctx);
    let mut stats = TestStats::new(test_start_s, scen.ems.threshold_kw);
    stats.reserve(end_s - test_start_s);
    let trace_every = ((scen.timing.trace_period_s / FRAME_S).round() as u64).max(1);
    let end_frame = (end_s / FRAME_S).round() as u64;
    ready(
        "plant",
        &format!(
            "scenario {} frames {}..{end_frame}",
            scen.name,
            plant.frame()
        ),
    );
    if let Some(l) = leader.as_mut() {
        l.wait_for_followers(peer_timeout).map_err(lockstep_err)?;
    }

    let mut out = Vec::with_capacity(64);
    let mut frames_sent = 0u64;
    let mut ems_frames_missing = 0u64;
    let mut records = 0u64;
    // Real time: the loop of aea-rt (absolute 1 ms deadlines, SCHED_FIFO, pinned,
    // memory locked), set up after every allocation of the set-up above.
    let mut tracker = (!lockstep)
        .then(ReactionTracker::new)
        .transpose()
        .map_err(|e| CliError::Failed(anyhow::anyhow!("reaction tracker: {e}")))?;
    // Real time: where a frame's time goes (wall clock per phase, vDSO clock reads only).
    let mut phases = (!lockstep).then(|| aea_rt::Phases::new(PHASES));
    let rt_setup = (!lockstep).then(|| args.rt.apply("plant"));
    let mut rt_loop = rt_setup.as_ref().map(|s| args.rt.periodic("plant", s));
    let wall = Instant::now();
    let first_frame = plant.frame();
    // Test equipment stopping a rig early (`stop` on aea run's stdin, SIGTERM) still gets
    // plant.json, in real time and in lock-step (where the leader's shutdown then ends the
    // EMS on its last tick).
    crate::cmd::node::install_stop_handler();
    while plant.frame() < end_frame && !crate::cmd::node::stop_requested() {
        let k = plant.frame();
        let m = *plant.measurements();
        let rt_frame = rt_loop.as_mut().map(|p| p.wait());
        start(&mut phases);
        if let Some(t) = tracker.as_mut() {
            let ns = aea_rt::os::monotonic_ns();
            t.published(k, ns, m.total_power_kw, scen.ems.threshold_kw);
        }
        analog
            .publish(&analog_sample(k, &m))
            .map_err(|e| CliError::Failed(anyhow::anyhow!("analog: {e}")))?;
        lap(&mut phases, ANALOG);
        if k.is_multiple_of(aea_rig::SYNC_FRAMES) {
            out.clear();
            node.publish(k, &m, &mut out);
            lap(&mut phases, ENCODE);
            frames_sent += out.len() as u64;
            if let Some(l) = leader.as_mut() {
                l.begin_step(k * 1_000_000, peer_timeout)
                    .map_err(lockstep_err)?;
                send_all(bus.as_mut(), &out)?;
                if let Err(e) = l.end_step(peer_timeout) {
                    if stopped_by_signal(&e) {
                        break; // test equipment's stop: the shutdown tick below ends the EMS
                    }
                    return Err(lockstep_err(e));
                }
                let expected = aea_rig::ems_ids_due(k);
                let missing =
                    receive_expected(bus.as_mut(), &expected, Duration::from_millis(200), |f| {
                        node.receive(k, f)
                    })?;
                ems_frames_missing += missing.len() as u64;
            } else {
                send_all(bus.as_mut(), &out)?;
            }
            lap(&mut phases, CAN_TX);
        }
        if !lockstep {
            let now_ns = aea_rt::os::monotonic_ns();
            crate::cmd::node::drain_stamped(bus.as_mut(), |f, t_us| {
                node.receive_at(k, t_us, f);
                if let Some(t) = tracker.as_mut() {
                    t.on_frame(f, now_ns);
                }
            })?;
            lap(&mut phases, CAN_RX);
        }
        let cmd: Commands = node.commands(k);
        stats.add(&m, &cmd);
        if k.is_multiple_of(trace_every) {
            let row = trace::row(&m, &cmd);
            let rec = TelemetryRecord::from_values(k, k * 1_000_000, &row).map_err(|_| {
                CliError::Failed(anyhow::anyhow!("telemetry record too small for the trace"))
            })?;
            telemetry
                .publish(&rec)
                .map_err(|e| CliError::Failed(anyhow::anyhow!("telemetry: {e}")))?;
            records += 1;
        }
        lap(&mut phases, TELEMETRY);
        plant.set_disturbances(&node.disturbances(k));
        plant.step_frame(&cmd);
        if let Some(p) = phases.as_mut() {
            p.lap_split(MODELS, FMU_DO_STEP, aea_fmi_host::take_do_step_ns());
        }
        if let Some(e) = plant.external_error() {
            // One line, exit 1; the telemetry recorded so far is the run's trace.
            if let Some(l) = leader.as_mut() {
                let _ = l.shutdown();
            }
            return Err(CliError::Failed(anyhow::anyhow!("{e}")));
        }
        if let (Some(p), Some(f)) = (rt_loop.as_mut(), rt_frame.as_ref()) {
            p.end(f);
        }
    }
    if let Some(l) = leader.as_mut() {
        l.shutdown().map_err(lockstep_err)?;
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let sim_s = (plant.frame() - first_frame) as f64 * FRAME_S;
    let stopped_early = plant.frame() < end_frame;
    let rx = node.rx_stats();
    // Real time: the typed reports of aea-rt (`timing`: the loop; `reaction`).
    let (timing, reaction) = match (rt_loop.as_ref(), rt_setup.as_ref(), tracker.as_mut()) {
        (Some(p), Some(s), Some(t)) => (
            Some(aea_rt::report::LoopReport::new(
                "plant",
                s,
                p,
                phases.as_ref().map(|ph| ph.report()),
            )),
            Some(t.finish()),
        ),
        _ => (None, None),
    };
    let report = PlantReport {
        scenario: scen.name.clone(),
        mode: args.transport.mode.name().to_string(),
        sim_s,
        stopped_early,
        wall_s,
        realtime_factor: sim_s / wall_s.max(1e-9),
        frames_sent,
        telemetry_records: records,
        ems_frames_missing,
        commands_accepted: rx.accepted,
        commands_rejected: rx.rejected,
        watchdog_trips: rx.watchdog_trips,
        commands_masquerades_detected: rx.masquerades_detected,
        figures: stats.figures(),
        trim_residual,
        timing,
        reaction,
    };
    if let Some(dir) = &args.out {
        aea_harness::report::write_json(&dir.join("plant.json"), &report)?;
    }
    Ok(())
}

/// The phases of a real-time plant frame, in order (`timing.plant.phases_us`): the
/// iceoryx2 analog sample (every frame); encoding the CAN frames due (every 10 ms);
/// handing them to the CAN backend (one batch); draining the frames received (every
/// frame); commands, statistics, the trace row and its telemetry record; the models'
/// frame (`Plant::step_frame`) without the FMUs' `doStep`s; the FMUs' `doStep`s (timed
/// by `aea-fmi-host`, on frames where one is due).
const PHASES: [&str; 7] = [
    "analog_publish",
    "can_encode",
    "can_send",
    "can_drain",
    "commands_stats_telemetry",
    "models",
    "fmu_do_step",
];
const ANALOG: usize = 0;
const ENCODE: usize = 1;
const CAN_TX: usize = 2;
const CAN_RX: usize = 3;
const TELEMETRY: usize = 4;
const MODELS: usize = 5;
const FMU_DO_STEP: usize = 6;

/// Starts a frame's phase breakdown (nothing without one: lock-step).
#[inline]
fn start(p: &mut Option<aea_rt::Phases<7>>) {
    if let Some(p) = p.as_mut() {
        p.start();
    }
}

/// Ends phase `i` of the breakdown, if any.
#[inline]
fn lap(p: &mut Option<aea_rt::Phases<7>>, i: usize) {
    if let Some(p) = p.as_mut() {
        p.lap(i);
    }
}
