//! `aea simulate`: plant and firmware linked in one process, no transports, as
//! fast as the machine goes (`aea_harness::simulate` does it). Writes `summary.json`,
//! `trace.csv` and `trace_no_ems.csv` into the output directory (default
//! `runs/<scenario>/`); with `--report`, the plots and `report.html` too.

use crate::cmd::node::load_scenario;
use crate::error::CliError;
use aea_harness::simulate::{SimulateOptions, simulate_into};
use plant_emulator::engine::Solver;
use plant_emulator::run::{Init, RunOptions};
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
    /// Also draw the plots and write `report.html` (as `aea report OUT`).
    #[arg(long)]
    pub report: bool,
    /// A whole plant from this co-simulation FMU (FMI 2.0 or 3.0, the variables of
    /// `aea fmu vars plant`, e.g. `aea fmu export plant`'s) in place of the built-in
    /// models; the scenario still gives the EMS, the test phase and the trace period.
    #[arg(long, value_name = "FILE")]
    pub plant_fmu: Option<PathBuf>,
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
    let opts = SimulateOptions {
        run: RunOptions {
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
        },
        ems: args.ems == EmsArg::On,
        strategy: args.strategy.clone(),
        plant_fmu: args.plant_fmu.clone(),
    };
    aea_fmi_host::check(&scen)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", args.scenario.display())))?;
    let sim = simulate_into(&out, &scen, &opts).map_err(|e| match e {
        aea_harness::HarnessError::BadInput(m) => {
            CliError::bad_input(format!("{}: {m}", args.scenario.display()))
        }
        other => other.into(),
    })?;
    let (n, total_ns, max_ns) = aea_fmi_host::do_step_stats();
    if n > 0 {
        eprintln!(
            "aea simulate: FMU doStep: {n} calls, mean {:.2} us, max {:.1} us",
            total_ns as f64 / n as f64 * 1e-3,
            max_ns as f64 * 1e-3
        );
    }
    print!("aea simulate: ");
    sim.summary.print(&out);
    if args.report {
        let page = aea_harness::run_report::write(&out, None)?;
        println!("aea simulate: report {}", page.display());
    }
    Ok(())
}
