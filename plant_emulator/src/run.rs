//! Whole runs in one process: settle (or trim), then the test phase, with any
//! [`Controller`]; the one accumulator of the test phase ([`TestStats`]) and the one
//! trace schema ([`trace`]) of every mode.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use plant_emulator::{ports::NoEms, run::{RunOptions, run_scenario}, scenario::Scenario};
//! let scen = Scenario::load("scenarios/paper.toml")?;
//! let res = run_scenario(&scen, &mut NoEms, &RunOptions::default())?;
//! assert_eq!(res.figures.critical_loads_shed, 0);
//! # Ok(()) }
//! ```

use crate::engine::{FRAME_S, Plant, Solver, TrimError};
use crate::external::{ExternalHost, ExternalInstantiateError, ExternalStepError};
use crate::ports::{Commands, Controller, Measurements};
use crate::record::stats::{TestFigures, TestStats};
use crate::record::trace::{self, Row};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// How the run reaches the test start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// The paper's enabling sequence from t = 0 (Table 2).
    #[default]
    Settle,
    /// Numerical trim straight to equilibrium at the test start.
    Trim,
}

/// Options of a run.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Solver.
    pub solver: Solver,
    /// Initialisation.
    pub init: Init,
    /// End of the test phase (absolute s), earlier than the scenario's end.
    pub until_s: Option<f64>,
    /// Trace sample period, s (default: the scenario's).
    pub trace_period_s: Option<f64>,
    /// Progress line on stderr.
    pub progress: bool,
    /// ode23 (RelTol, AbsTol) instead of MATLAB's defaults (1e-3, 1e-6).
    pub ode_tolerances: Option<(f64, f64)>,
    /// What instantiates the scenario's `[[fmu]]` blocks (`aea_fmi_host::HOST`); a
    /// scenario with blocks and no host is refused ([`RunError::NoExternalHost`]).
    pub externals: Option<&'static dyn ExternalHost>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            solver: Solver::Fixed,
            init: Init::Settle,
            until_s: None,
            trace_period_s: None,
            progress: false,
            ode_tolerances: None,
            externals: None,
        }
    }
}

/// What a run measured about itself (not figures of the plant: they depend on the machine).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunMeta {
    /// `"fixed"` or `"ode23"`.
    pub solver: String,
    /// How the run reached the test start.
    pub init: Init,
    /// Simulated seconds (settle + test).
    pub simulated_s: f64,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// Simulated time / wall time of the whole run (settle + test).
    pub realtime_factor: f64,
    /// CPU seconds of the simulating thread (Linux `/proc/thread-self/schedstat`), if known.
    pub cpu_s: Option<f64>,
    /// Simulated time / CPU time of the simulating thread (load-independent), if known.
    pub realtime_factor_cpu: Option<f64>,
    /// Test start, s.
    pub test_start_s: f64,
    /// Test end, s.
    pub test_end_s: f64,
    /// ode23 accepted steps, rejected steps, right-hand-side evaluations (0 for fixed).
    pub ode23_steps: [u64; 3],
    /// Trim residual (infinity norm of the derivatives), if trimmed.
    pub trim_residual: Option<f64>,
}

/// A run's result.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The figures of the test phase ([`TestStats`], as every mode computes them).
    pub figures: TestFigures,
    /// Trace rows of the whole run ([`trace::COLUMNS`]), one per trace period.
    pub trace: Vec<Row>,
    /// The run's own figures.
    pub meta: RunMeta,
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The trim did not converge.
    #[error(transparent)]
    Trim(#[from] TrimError),
    /// `until_s` before the test start.
    #[error("--until {0} s: expected a time after the test start")]
    Until(f64),
    /// The scenario has `[[fmu]]` blocks and the caller gave no host to load them.
    #[error(
        "the scenario has [[fmu]] blocks: expected a tool that hosts FMUs (aea simulate, aea plant)"
    )]
    NoExternalHost,
    /// An external model could not be instantiated (before the run starts).
    #[error(transparent)]
    ExternalInstantiate(#[from] ExternalInstantiateError),
    /// An external model failed a step: the run ended there; `partial` holds the
    /// figures and the trace up to that frame.
    #[error("{error}")]
    ExternalStep {
        /// The model's error.
        error: ExternalStepError,
        /// The run up to the failed frame.
        partial: Box<RunResult>,
    },
}

/// Runs a scenario under `ctrl`; every 1 ms frame feeds the one accumulator of the
/// test phase ([`TestStats`]) and every trace period a row of the one trace schema, with
/// the measurements of the frame and the commands the plant applies to it (the order of
/// `aea plant`, so that a lock-step run and this in-process run give the same files).
pub fn run_scenario(
    scen: &Scenario,
    ctrl: &mut dyn Controller,
    opts: &RunOptions,
) -> Result<RunResult, RunError> {
    let start = Instant::now();
    let cpu0 = thread_cpu_s();
    let mut plant = Plant::with_solver(scen, opts.solver);
    if let Some((rel, abs)) = opts.ode_tolerances {
        plant.set_ode_tolerances(rel, abs);
    }
    let test_start = plant.test_start_s();
    let end = opts
        .until_s
        .unwrap_or(scen.timing.end_s)
        .min(scen.timing.end_s);
    if end <= test_start {
        return Err(RunError::Until(end));
    }
    let mut trim_residual = None;
    if opts.init == Init::Trim {
        trim_residual = Some(plant.trim()?);
    }
    if plant.external_slots() > 0 {
        plant.attach_externals(opts.externals.ok_or(RunError::NoExternalHost)?)?;
    }
    run_frames(&mut plant, scen, ctrl, opts, trim_residual, (start, cpu0))
}

/// A plant that runs in 1 ms frames: the built-in [`Plant`], or a whole plant from
/// elsewhere (an imported plant FMU, `aea simulate --plant-fmu`).
pub trait FramePlant {
    /// Frames completed.
    fn frame(&self) -> u64;
    /// Time at the end of the last frame, s.
    fn t_s(&self) -> f64;
    /// Measurements at the end of the last frame.
    fn measurements(&self) -> &Measurements;
    /// One 1 ms frame with `cmd`.
    fn step_frame(&mut self, cmd: &Commands);
    /// The first failed step, if any: the run ends there.
    fn step_error(&self) -> Option<&ExternalStepError>;
    /// ode23 (steps, rejected, evaluations), zero for a fixed-step plant.
    fn ode_stats(&self) -> (u64, u64, u64) {
        (0, 0, 0)
    }
}

impl FramePlant for Plant {
    fn frame(&self) -> u64 {
        Plant::frame(self)
    }
    fn t_s(&self) -> f64 {
        Plant::t_s(self)
    }
    fn measurements(&self) -> &Measurements {
        Plant::measurements(self)
    }
    fn step_frame(&mut self, cmd: &Commands) {
        Plant::step_frame(self, cmd)
    }
    fn step_error(&self) -> Option<&ExternalStepError> {
        self.external_error()
    }
    fn ode_stats(&self) -> (u64, u64, u64) {
        Plant::ode_stats(self)
    }
}

/// The test run of [`run_scenario`] on a plant already at its start: `ctrl` drives it
/// every frame until the scenario's end (or `opts.until_s`); the one accumulator of the
/// test phase and the trace record it.
pub fn run_with_plant(
    plant: &mut dyn FramePlant,
    scen: &Scenario,
    ctrl: &mut dyn Controller,
    opts: &RunOptions,
) -> Result<RunResult, RunError> {
    run_frames(
        plant,
        scen,
        ctrl,
        opts,
        None,
        (Instant::now(), thread_cpu_s()),
    )
}

/// [`run_with_plant`] with the wall and CPU clocks started at `started` (the run's
/// figures count the construction and the trim of a built-in plant too).
fn run_frames(
    plant: &mut dyn FramePlant,
    scen: &Scenario,
    ctrl: &mut dyn Controller,
    opts: &RunOptions,
    trim_residual: Option<f64>,
    started: (Instant, Option<f64>),
) -> Result<RunResult, RunError> {
    let (start, cpu0) = started;
    let test_start = scen.test_start_s();
    let end = opts
        .until_s
        .unwrap_or(scen.timing.end_s)
        .min(scen.timing.end_s);
    if end <= test_start {
        return Err(RunError::Until(end));
    }
    let t0 = plant.t_s();
    let period = opts.trace_period_s.unwrap_or(scen.timing.trace_period_s);
    let trace_every = ((period / FRAME_S).round() as u64).max(1);
    let end_frame = (end / FRAME_S).round() as u64;
    let first_frame = plant.frame();
    let total_frames = end_frame.saturating_sub(first_frame).max(1);
    let mut stats = TestStats::new(test_start, scen.ems.threshold_kw);
    stats.reserve(end - test_start);
    let mut cmd = Commands::default();
    let mut trace = Vec::with_capacity((total_frames / trace_every) as usize + 2);
    let mut next_progress = Instant::now();
    while plant.frame() < end_frame {
        let f = plant.frame();
        let t = plant.t_s();
        let m = plant.measurements();
        ctrl.on_frame(f, t, m, &mut cmd);
        stats.add(m, &cmd);
        if f.is_multiple_of(trace_every) {
            trace.push(trace::row(m, &cmd));
        }
        plant.step_frame(&cmd);
        if plant.step_error().is_some() {
            break;
        }
        if opts.progress && f.is_multiple_of(10_000) && Instant::now() >= next_progress {
            next_progress = Instant::now() + std::time::Duration::from_millis(250);
            let done = (f - first_frame) as f64 / total_frames as f64;
            eprint!(
                "\rsimulate: t = {:7.1} s of {:.0} s  [{:3.0} %]",
                t,
                end,
                100.0 * done
            );
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let cpu = match (cpu0, thread_cpu_s()) {
        (Some(a), Some(b)) if b > a => Some(b - a),
        _ => None,
    };
    if opts.progress {
        eprintln!(
            "\rsimulate: t = {:7.1} s of {:.0} s  [100 %]  {:.2} s wall",
            plant.t_s(),
            end,
            wall
        );
    }
    let sim = plant.t_s() - t0;
    let meta = RunMeta {
        solver: match opts.solver {
            Solver::Fixed => "fixed",
            Solver::Ode23 => "ode23",
        }
        .to_string(),
        init: opts.init,
        simulated_s: sim,
        wall_s: wall,
        realtime_factor: sim / wall.max(1e-9),
        cpu_s: cpu,
        realtime_factor_cpu: cpu.map(|c| sim / c),
        test_start_s: test_start,
        test_end_s: plant.t_s(),
        ode23_steps: {
            let (a, b, c) = plant.ode_stats();
            [a, b, c]
        },
        trim_residual,
    };
    let res = RunResult {
        figures: stats.figures(),
        trace,
        meta,
    };
    match plant.step_error() {
        Some(e) => Err(RunError::ExternalStep {
            error: e.clone(),
            partial: Box::new(res),
        }),
        None => Ok(res),
    }
}

/// CPU time of the calling thread, s (Linux only; `None` elsewhere).
pub fn thread_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}
