//! `aea run`: a whole HIL run (`aea_harness::rig` does it; this parses the arguments).

use crate::cmd::node::{Mode, load_scenario};
use crate::cmd::plant::InitArg;
use crate::error::CliError;
use aea_harness::rig::{RigConfig, RigMode};
use plant_emulator::run::Init;
use std::path::PathBuf;

/// Arguments of `aea run`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The scenario file.
    #[arg(default_value = "scenarios/paper.toml")]
    pub scenario: PathBuf,
    /// How the processes advance.
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    pub mode: Mode,
    /// Use this CAN bus instead of the embedded hub (`socketcan:IFACE` or
    /// `socketcand://HOST:PORT/CHANNEL`); can.log is then recorded by a client of that bus.
    #[arg(long)]
    pub can: Option<String>,
    /// How the plant reaches the test start.
    #[arg(long, value_enum, default_value_t = InitArg::Settle)]
    pub init: InitArg,
    /// End the test phase at this absolute time, s.
    #[arg(long, value_name = "SECONDS")]
    pub until: Option<f64>,
    /// Output directory (default `runs/<scenario>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Address of the embedded hub, where test equipment joins the bus (default
    /// `127.0.0.1:0`: a free port, printed on the first line and written to `rig.json`).
    #[arg(long, value_name = "ADDR", conflicts_with = "can")]
    pub listen: Option<String>,
    /// Real time: a node that ends during the run (killed by test equipment) does not end
    /// the run; it is listed in `summary.json` `node_exits` and may be started again with
    /// `restart NAME` on standard input.
    #[arg(long)]
    pub keep_going: bool,
    /// Override the scenario's EMS strategy: `paper` or `predictive`.
    #[arg(long)]
    pub strategy: Option<String>,
    /// Bus physics of the embedded hub in real time, bit/s (0: off). Lock-step runs
    /// carry frames within the frame they are sent in (zero bus delay in simulated time).
    #[arg(long, default_value_t = 500_000)]
    pub bitrate: u32,
    /// Real time: `SCHED_FIFO` priority of the plant's and the EMS's loops (0: the
    /// normal scheduler).
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(u8).range(0..=99))]
    pub rt_priority: u8,
    /// Real time: the CPU the plant's loop is pinned to (default: the last CPU).
    #[arg(long)]
    pub plant_cpu: Option<usize>,
    /// Real time: the CPU the EMS's loop is pinned to (default: CPU 0).
    #[arg(long)]
    pub ems_cpu: Option<usize>,
    /// Real time: run `cyclictest` (Debian rt-tests) during the run, same 1 ms period,
    /// one thread per CPU, as the machine's own limit (`timing.cyclictest_us`).
    #[arg(long, value_enum, default_value_t = CyclictestArg::During)]
    pub cyclictest: CyclictestArg,
    /// Real time: cyclictest's priority (default: one above `--rt-priority`, so that
    /// the loops' compute cannot show up as cyclictest latency, and one below the
    /// stall witness; see docs/realtime.md).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    pub cyclictest_priority: Option<u8>,
    /// Real time: the compute budget of a 1 ms frame for both loops, us of CPU time
    /// (default 20 % of the frame; passed on to `aea plant` and `aea ems`).
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub compute_budget_us: u64,
    /// Real time: run both loops without their stall witness (passed on).
    #[arg(long)]
    pub no_stall_witness: bool,
    /// CAN log format: `can.log` (candump `-l`) is always written; `blf` or `asc` also
    /// writes `can.blf` / `can.asc` from it when the run ends.
    #[arg(long, value_enum, default_value_t = crate::cmd::convert::FormatArg::Candump)]
    pub can_log_format: crate::cmd::convert::FormatArg,
    /// Serve the live view (a page for a browser) on this address while the rig runs
    /// (`--view` alone: 127.0.0.1:8080; port 0: a free port, printed on stdout as
    /// `aea run: live view at http://ADDR/`). Loopback only unless another address is given.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
    pub view: Option<String>,
}

/// Whether `aea run --mode realtime` measures the machine with cyclictest.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum CyclictestArg {
    /// Alongside the rig, for the whole run.
    During,
    /// Not at all.
    Off,
}

/// Runs the subcommand.
pub fn run(args: &Args) -> Result<(), CliError> {
    let scen = load_scenario(&args.scenario)?;
    // The FMUs of `[[fmu]]` blocks: checked before any process starts (exit 2).
    aea_fmi_host::check(&scen)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", args.scenario.display())))?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(&scen.name));
    let cfg = RigConfig {
        scenario_path: args.scenario.clone(),
        scenario: scen,
        mode: match args.mode {
            Mode::Lockstep => RigMode::Lockstep,
            Mode::Realtime => RigMode::Realtime,
        },
        can: args.can.clone(),
        listen: args.listen.clone(),
        init: match args.init {
            InitArg::Settle => Init::Settle,
            InitArg::Trim => Init::Trim,
        },
        until_s: args.until,
        out: out.clone(),
        strategy: args.strategy.clone(),
        bitrate: args.bitrate,
        rt_priority: args.rt_priority,
        plant_cpu: args.plant_cpu,
        ems_cpu: args.ems_cpu,
        cyclictest: args.cyclictest == CyclictestArg::During,
        cyclictest_priority: args.cyclictest_priority,
        keep_going: args.keep_going,
        compute_budget_us: args.compute_budget_us,
        no_stall_witness: args.no_stall_witness,
        can_log_format: args.can_log_format.into(),
        view: args.view.clone(),
    };
    let summary = aea_harness::rig::run(&cfg)?;
    print!("aea run: ");
    summary.print(&out);
    if let Some(t) = &summary.timing {
        aea_harness::timing::print(t);
    }
    println!(
        "aea run: report {}",
        out.join(aea_harness::run_report::REPORT_FILE).display()
    );
    Ok(())
}
