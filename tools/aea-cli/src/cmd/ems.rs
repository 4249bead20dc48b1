//! `aea ems`: the firmware on a host "board", on the CAN and iceoryx2 transports.
//!
//! Lock-step: wait for the plant's tick `k`, take the analog samples up to `k`, wait
//! for the plant's frames due at `k`, run the control task (every control period) and
//! send the frames due, acknowledge `k`. Real time: a 1 ms loop on absolute deadlines
//! whose board time is the sample time of the newest analog sample, so the firmware
//! runs on the plant's clock.

use crate::cmd::node::{
    Mode, TransportArgs, drain_stamped, load_scenario, open_can, ready, receive_expected, send_all,
};
use crate::cmd::rt::RtArgs;
use crate::error::CliError;
use aea_rig::inproc::{EmsNode, firmware_config};
use aea_shm::{LockstepFollower, Rig, Tick, node_ids};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Arguments of `aea ems`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The scenario file (its `[ems]` table configures the firmware).
    #[arg(default_value = "scenarios/paper.toml")]
    pub scenario: PathBuf,
    #[command(flatten)]
    pub transport: TransportArgs,
    /// Override the scenario's strategy: `paper` or `predictive`.
    #[arg(long)]
    pub strategy: Option<String>,
    /// Control period of the firmware, ms (a multiple of 10).
    #[arg(long, default_value_t = 10)]
    pub control_period_ms: u64,
    /// How long to wait for a silent peer before giving up, s.
    #[arg(long, default_value_t = 20.0)]
    pub peer_timeout: f64,
    /// Directory for `ems.json` (the real-time loop's figures; `--mode realtime`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Real-time options (`--mode realtime` only).
    #[command(flatten)]
    pub rt: RtArgs,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> Result<(), CliError> {
    let scen = load_scenario(&args.scenario)?;
    let cfg = firmware_config(&scen.ems, scen.epgs.rating_kw, args.strategy.as_deref())
        .map_err(|e| CliError::bad_input(format!("{}: {e}", args.scenario.display())))?;
    if args.control_period_ms == 0 || !args.control_period_ms.is_multiple_of(aea_rig::SYNC_FRAMES) {
        return Err(CliError::bad_input(format!(
            "--control-period-ms {}: expected a positive multiple of {} ms",
            args.control_period_ms,
            aea_rig::SYNC_FRAMES
        )));
    }
    if !(args.peer_timeout.is_finite() && args.peer_timeout > 0.0) {
        return Err(CliError::bad_input(
            "--peer-timeout: expected a time in s above 0",
        ));
    }
    let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
    let mut node = EmsNode::new(cfg, args.control_period_ms * 1000)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", args.scenario.display())))?;
    let mut bus = open_can(&args.transport.can)?;
    let rig = Rig::open(&args.transport.shm, "ems")
        .map_err(|e| CliError::Failed(anyhow::anyhow!("iceoryx2: {e}")))?;
    let analog = rig
        .analog_subscriber()
        .map_err(|e| CliError::Failed(anyhow::anyhow!("analog channel: {e}")))?;
    let mut out = Vec::with_capacity(16);
    crate::cmd::node::install_stop_handler();

    match args.transport.mode {
        Mode::Lockstep => {
            let mut follower = LockstepFollower::new(&rig, node_ids::EMS)
                .map_err(|e| CliError::Failed(anyhow::anyhow!("lock-step clock: {e}")))?;
            ready("ems", "lockstep");
            let mut missing_total = 0u64;
            loop {
                let tick = follower
                    .next_tick(peer_timeout)
                    .map_err(|e| CliError::Failed(anyhow::anyhow!("lock-step: {e}")))?;
                let tick = match tick {
                    Tick::Step(t) => t,
                    Tick::Shutdown { aborted: false } => break,
                    Tick::Shutdown { aborted: true } => {
                        return Err(CliError::Failed(anyhow::anyhow!(
                            "the plant aborted the run"
                        )));
                    }
                };
                let started = Instant::now();
                let k = tick.sim_time_ns / 1_000_000;
                let now_us = k * 1000;
                analog
                    .drain(|s| {
                        node.on_analog(s.sim_time_ns / 1000, s.gen_current_a, s.gen_voltage_v)
                    })
                    .map_err(|e| CliError::Failed(anyhow::anyhow!("analog channel: {e}")))?;
                let expected = aea_rig::plant_ids_due(k);
                let missing =
                    receive_expected(bus.as_mut(), &expected, Duration::from_millis(200), |f| {
                        node.on_frame(now_us, f)
                    })?;
                missing_total += missing.len() as u64;
                out.clear();
                node.tick(now_us, &mut out);
                send_all(bus.as_mut(), &out)?;
                follower
                    .ack(started.elapsed().as_nanos() as u64)
                    .map_err(|e| CliError::Failed(anyhow::anyhow!("lock-step: {e}")))?;
            }
            eprintln!(
                "aea ems: lock-step run over; frames accepted {} rejected {}, plant frames missing {missing_total}",
                node.rx_stats().accepted,
                node.rx_stats().rejected
            );
        }
        Mode::Realtime => {
            ready("ems", "realtime");
            // The loop of aea-rt: absolute 1 ms deadlines, SCHED_FIFO, pinned, memory
            // locked (after the set-up's allocations).
            let setup = args.rt.apply("ems");
            let mut rt_loop = args.rt.periodic("ems", &setup);
            let mut board_us: Option<u64> = None;
            // Where the EMS's frame goes (analog drain, CAN drain, control ticks and their sends).
            let mut phases = aea_rt::Phases::new(["analog_drain", "can_drain", "control_and_send"]);
            while !crate::cmd::node::stop_requested() {
                let frame = rt_loop.wait();
                phases.start();
                'frame: {
                    let mut newest = None;
                    analog
                        .drain(|s| {
                            node.on_analog(s.sim_time_ns / 1000, s.gen_current_a, s.gen_voltage_v);
                            newest = Some(s.sim_time_ns / 1000);
                        })
                        .map_err(|e| CliError::Failed(anyhow::anyhow!("analog channel: {e}")))?;
                    phases.lap(0);
                    let Some(now_us) = newest.or(board_us) else {
                        break 'frame;
                    };
                    drain_stamped(bus.as_mut(), |f, t_us| node.on_frame_at(now_us, t_us, f))?;
                    phases.lap(1);
                    // Every whole ms of board time since the last pass gets its tick.
                    let from = board_us.map_or(now_us, |b| b + 1000);
                    let mut t = from;
                    while t <= now_us {
                        out.clear();
                        node.tick(t, &mut out);
                        send_all(bus.as_mut(), &out)?;
                        t += 1000;
                    }
                    phases.lap(2);
                    board_us = Some(now_us);
                }
                rt_loop.end(&frame);
            }
            if let Some(dir) = &args.out {
                let report = aea_harness::report::EmsReport {
                    board_time_s: board_us.map(|b| b as f64 / 1e6),
                    frames_accepted: node.rx_stats().accepted,
                    frames_rejected: node.rx_stats().rejected,
                    timing: Some(aea_rt::report::LoopReport::new(
                        "ems",
                        &setup,
                        &rt_loop,
                        Some(phases.report()),
                    )),
                };
                aea_harness::report::write_json(&dir.join("ems.json"), &report)?;
            }
        }
    }
    // The firmware's event log (the last entries), for the run's ems.log.
    for ev in node.firmware().events() {
        eprintln!(
            "aea ems: event t={:.3} s {:?}",
            ev.time_us as f64 / 1e6,
            ev.kind
        );
    }
    Ok(())
}
