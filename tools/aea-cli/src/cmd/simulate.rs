//! `aea simulate`: plant and firmware linked in one process, no transports, as
//! fast as the machine goes. Writes `summary.json` and `trace.csv` into the
//! output directory (default `runs/<scenario>/`).

use crate::cmd::node::load_scenario;
use crate::error::CliError;
use aea_rig::inproc::{EmsNode, InProcessRig, firmware_config};
use aea_rig::plant_io::PlantContext;
use aea_rig::record::{DynController, MemorySink, Recording};
use aea_rig::summary::FrameStats;
use plant_emulator::engine::Solver;
use plant_emulator::ports::{Controller, NoEms};
use plant_emulator::run::{Init, RunError, RunOptions, run_scenario};
use plant_emulator::scenario::{Level, Levels};
use std::path::PathBuf;

/// EMS in the loop or not.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum EmsArg {
    /// The firmware drives the plant through the in-process rig.
    On,
    /// The plant alone, all commands at their defaults.
    Off,
}

/// Integration method.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolverArg {
    /// Multi-rate fixed step (1 ms frame, 100 us sub-steps).
    Fixed,
    /// The paper's variable-step Bogacki-Shampine 2(3), RelTol 1e-3, AbsTol 1e-6.
    Ode23,
}

/// How the plant reaches the test start.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitArg {
    /// The paper's enabling sequence (Table 2), from t = 0.
    Settle,
    /// Numerical trim straight to the equilibrium at the test start.
    Trim,
}

/// Override of every system's modelling level.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum LevelArg {
    /// All Level 1 (architectural).
    Level1,
    /// All Level 2 (functional).
    Level2,
}

/// Arguments of `aea simulate`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The scenario file.
    #[arg(default_value = "scenarios/paper.toml")]
    pub scenario: PathBuf,
    /// EMS firmware in the loop.
    #[arg(long, value_enum, default_value_t = EmsArg::On)]
    pub ems: EmsArg,
    /// Solver.
    #[arg(long, value_enum, default_value_t = SolverArg::Fixed)]
    pub solver: SolverArg,
    /// How the plant reaches the test start.
    #[arg(long, value_enum, default_value_t = InitArg::Settle)]
    pub init: InitArg,
    /// Every system at this level instead of the scenario's choice.
    #[arg(long, value_enum)]
    pub level: Option<LevelArg>,
    /// End the test phase at this absolute time, s.
    #[arg(long, value_name = "SECONDS")]
    pub until: Option<f64>,
    /// Output directory (default `runs/<scenario>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override the scenario's EMS strategy: `paper` or `predictive`.
    #[arg(long)]
    pub strategy: Option<String>,
}

/// Runs `aea simulate`.
pub fn run(args: &Args) -> Result<(), CliError> {
    let mut scen = load_scenario(&args.scenario)?;
    if let Some(l) = args.level {
        scen.levels = Levels::all(match l {
            LevelArg::Level1 => Level::Level1,
            LevelArg::Level2 => Level::Level2,
        });
    }
    if let Some(u) = args.until
        && (u.is_nan() || u <= scen.test_start_s())
    {
        return Err(CliError::bad_input(format!(
            "--until {u}: expected a time after the test start ({} s)",
            scen.test_start_s()
        )));
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(&scen.name));
    let mut opts = RunOptions {
        solver: match args.solver {
            SolverArg::Fixed => Solver::Fixed,
            SolverArg::Ode23 => Solver::Ode23,
        },
        init: match args.init {
            InitArg::Settle => Init::Settle,
            InitArg::Trim => Init::Trim,
        },
        until_s: args.until,
        progress: true,
        ..RunOptions::default()
    };
    // The controller injection point: anything that implements `Controller`.
    let mut no_ems = NoEms;
    let mut rig;
    let ctrl: &mut dyn Controller = match args.ems {
        EmsArg::Off => &mut no_ems,
        EmsArg::On => {
            let cfg = firmware_config(&scen.ems, args.strategy.as_deref())
                .map_err(|e| CliError::bad_input(format!("{}: {e}", args.scenario.display())))?;
            let node = EmsNode::new(cfg, EmsNode::DEFAULT_CONTROL_PERIOD_US)
                .map_err(|e| CliError::bad_input(format!("{}: {e}", args.scenario.display())))?;
            let ctx = PlantContext {
                engine_failed: scen.epgs.engine_failed,
                test_start_s: scen.test_start_s(),
            };
            rig = InProcessRig::new(ctx, node);
            opts.compare_no_ems = true;
            opts.ems_label = "on";
            &mut rig
        }
    };
    // The rig's trace (the columns `aea run` records from the iceoryx2 telemetry), so that
    // a lock-step run and this in-process run can be compared file to file.
    let every =
        ((scen.timing.trace_period_s / plant_emulator::engine::FRAME_S).round() as u64).max(1);
    let mut rec = Recording::new(
        DynController(ctrl),
        MemorySink::default(),
        FrameStats::new(scen.test_start_s(), scen.ems.threshold_kw),
        every,
    );
    let res = run_scenario(&scen, &mut rec, &opts, Some(&out)).map_err(|e| match e {
        RunError::Until(_) => CliError::bad_input(e.to_string()),
        other => CliError::Failed(anyhow::anyhow!(other)),
    })?;
    let trace_path = out.join("trace.csv");
    aea_rig::trace::write_csv(&trace_path, &rec.sink.0)
        .map_err(|e| CliError::Failed(anyhow::anyhow!("{}: {e}", trace_path.display())))?;
    let s = &res.summary;
    let cross = s
        .first_threshold_crossing_s
        .map_or("never".to_string(), |t| format!("{t:.1} s"));
    println!(
        "{}: peak {:.1} kW (no EMS {:.1} kW), mean {:.1} kW, first > {:.0} kW at {cross}, cabin {:.2} degC / {:.1} mbar, {:.0}x real time -> {}",
        s.scenario,
        s.peak_power_kw,
        s.peak_power_no_ems_kw,
        s.mean_power_kw,
        s.threshold_kw,
        s.cabin_temp_max_dev_c,
        s.cabin_pressure_max_dev_mbar,
        s.realtime_factor,
        out.display()
    );
    Ok(())
}
