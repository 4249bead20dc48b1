//! `aea simulate`: plant and firmware linked in one process, no transports, with the
//! no-EMS baseline of the same scenario run first (once), so that the summary carries
//! the same keys, computed by the same code, as `aea run`'s.

use crate::HarnessError;
use crate::summary::{Summary, SummaryContext};
use aea_rig::inproc::{EmsNode, InProcessRig, firmware_config};
use aea_rig::plant_io::PlantContext;
use plant_emulator::ports::NoEms;
use plant_emulator::record::trace;
use plant_emulator::run::{RunError, RunOptions, RunResult, run_scenario};
use plant_emulator::scenario::Scenario;
use std::path::Path;

/// Options of [`simulate`].
#[derive(Debug, Clone, Default)]
pub struct SimulateOptions {
    /// The plant's run options (solver, init, end, progress).
    pub run: RunOptions,
    /// The firmware in the loop (`false`: the plant alone, commands at their defaults).
    pub ems: bool,
    /// Override of the scenario's strategy.
    pub strategy: Option<String>,
    /// A whole plant from this FMU in place of the built-in models (`--plant-fmu`).
    pub plant_fmu: Option<std::path::PathBuf>,
}

/// A simulated run: its summary and its trace.
#[derive(Debug, Clone)]
pub struct Simulated {
    /// `summary.json`.
    pub summary: Summary,
    /// The run itself.
    pub run: RunResult,
    /// The no-EMS baseline's trace (`trace_no_ems.csv`, grey on `cabin.png`).
    pub baseline_trace: Vec<trace::Row>,
}

fn run_error(e: RunError) -> HarnessError {
    match e {
        RunError::Until(_) | RunError::NoExternalHost | RunError::ExternalInstantiate(_) => {
            HarnessError::bad_input(e)
        }
        other => HarnessError::failed(other),
    }
}

/// The run options with the FMU host of `[[fmu]]` blocks, unless the caller gave one.
fn with_host(opts: &RunOptions) -> RunOptions {
    RunOptions {
        externals: opts.externals.or(Some(&aea_fmi_host::HOST)),
        ..*opts
    }
}

/// The no-EMS run of a scenario with the same options: the baseline of the summary.
pub fn baseline(scen: &Scenario, opts: &RunOptions) -> Result<RunResult, HarnessError> {
    let o = RunOptions {
        progress: false,
        ..with_host(opts)
    };
    run_scenario(scen, &mut NoEms, &o).map_err(run_error)
}

/// [`simulate`], then [`write`] into `dir`. When an FMU fails a step, the trace of the
/// run up to that frame is written to `dir/trace.csv` before the error is returned
/// (the summary needs the whole test phase and is not written).
pub fn simulate_into(
    dir: &Path,
    scen: &Scenario,
    opts: &SimulateOptions,
) -> Result<Simulated, HarnessError> {
    let opts = SimulateOptions {
        run: with_host(&opts.run),
        ..opts.clone()
    };
    let partial = |e: RunError| -> HarnessError {
        if let RunError::ExternalStep { error, partial } = &e {
            std::fs::create_dir_all(dir).ok();
            let tp = dir.join("trace.csv");
            return match trace::write_csv(&tp, &partial.trace) {
                Ok(()) => HarnessError::failed(format!(
                    "{error} (trace up to t = {:.3} s in {})",
                    partial.meta.test_end_s,
                    tp.display()
                )),
                Err(w) => {
                    HarnessError::failed(format!("{error}; {}: cannot write: {w}", tp.display()))
                }
            };
        }
        run_error(e)
    };
    let sim = simulate_with(scen, &opts, None, &partial)?;
    write(dir, &sim)?;
    Ok(sim)
}

/// Runs a scenario in one process (with the firmware when `opts.ems`), its no-EMS
/// baseline first.
pub fn simulate(scen: &Scenario, opts: &SimulateOptions) -> Result<Simulated, HarnessError> {
    simulate_against(scen, opts, None)
}

/// [`simulate`] against a baseline already run for the same plant configuration and run
/// options (a study runs it once per plant configuration, not once per run).
pub fn simulate_against(
    scen: &Scenario,
    opts: &SimulateOptions,
    base: Option<&RunResult>,
) -> Result<Simulated, HarnessError> {
    let opts = SimulateOptions {
        run: with_host(&opts.run),
        ..opts.clone()
    };
    simulate_with(scen, &opts, base, &run_error)
}

fn simulate_with(
    scen: &Scenario,
    opts: &SimulateOptions,
    base: Option<&RunResult>,
    run_error: &dyn Fn(RunError) -> HarnessError,
) -> Result<Simulated, HarnessError> {
    let strategy = opts
        .strategy
        .clone()
        .unwrap_or_else(|| scen.ems.strategy.clone());
    if opts.plant_fmu.is_some() && opts.run.init != plant_emulator::run::Init::Settle {
        return Err(HarnessError::bad_input(
            "--plant-fmu: expected --init settle (the plant FMU starts at t = 0)",
        ));
    }
    let run_scenario = |scen: &Scenario,
                        ctrl: &mut dyn plant_emulator::ports::Controller,
                        o: &RunOptions|
     -> Result<RunResult, RunError> {
        match &opts.plant_fmu {
            // the whole plant from an FMU in place of the built-in models
            Some(path) => {
                let mut p = aea_fmi_host::PlantFmu::open(path).map_err(|e| {
                    RunError::ExternalInstantiate(
                        plant_emulator::external::ExternalInstantiateError {
                            message: e.to_string(),
                        },
                    )
                })?;
                plant_emulator::run::run_with_plant(&mut p, scen, ctrl, o)
            }
            None => run_scenario(scen, ctrl, o),
        }
    };
    let (run, base) = if opts.ems {
        let cfg = firmware_config(&scen.ems, scen.epgs.rating_kw, opts.strategy.as_deref())
            .map_err(|e| HarnessError::bad_input(format!("{}: {e}", scen.name)))?;
        let node = EmsNode::new(cfg, EmsNode::DEFAULT_CONTROL_PERIOD_US)
            .map_err(|e| HarnessError::bad_input(format!("{}: {e}", scen.name)))?;
        let ctx = PlantContext {
            engine_failed: scen.epgs.engine_failed,
            test_start_s: scen.test_start_s(),
        };
        let base = match base {
            Some(b) => b.clone(),
            None => {
                let o = RunOptions {
                    progress: false,
                    ..opts.run
                };
                run_scenario(scen, &mut NoEms, &o).map_err(run_error)?
            }
        };
        let mut rig = InProcessRig::new(ctx, node);
        let run = run_scenario(scen, &mut rig, &opts.run).map_err(run_error)?;
        (run, base)
    } else {
        let run = run_scenario(scen, &mut NoEms, &opts.run).map_err(run_error)?;
        (run.clone(), run)
    };
    let ctx = SummaryContext {
        scenario: scen.name.clone(),
        mode: "simulate".into(),
        strategy: if opts.ems { strategy } else { "off".into() },
    };
    let summary = Summary::new(ctx, run.figures.clone(), &run.trace, &run.meta, &base);
    Ok(Simulated {
        summary,
        run,
        baseline_trace: base.trace,
    })
}

/// Writes `summary.json`, `trace.csv`, `trace_no_ems.csv` (the baseline's trace) and
/// `run.mf4` (no CAN group: no bus) of a simulated run into `dir`. A `run.mf4` that
/// cannot be written is one error line on stderr, the other files stay.
pub fn write(dir: &Path, sim: &Simulated) -> Result<(), HarnessError> {
    crate::report::write_json(&dir.join("summary.json"), &sim.summary)?;
    for (file, rows) in [
        ("trace.csv", &sim.run.trace),
        (crate::run_report::BASELINE_TRACE_FILE, &sim.baseline_trace),
    ] {
        let tp = dir.join(file);
        trace::write_csv(&tp, rows)
            .map_err(|e| HarnessError::failed(format!("{}: cannot write: {e}", tp.display())))?;
    }
    crate::mf4::write_run_mf4_or_report("aea simulate", dir, &sim.run.trace, None, "");
    Ok(())
}
