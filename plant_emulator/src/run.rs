//! Whole runs: settle (or trim), then the test phase, with any [`Controller`];
//! figures of `summary.json` and the `trace.csv` of the test phase.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use plant_emulator::{ports::NoEms, run::{RunOptions, run_scenario}, scenario::Scenario};
//! let scen = Scenario::load("scenarios/paper.toml")?;
//! let res = run_scenario(&scen, &mut NoEms, &RunOptions::default(), Some("runs/paper".as_ref()))?;
//! assert_eq!(res.summary.critical_loads_shed, 0);
//! # Ok(()) }
//! ```

use crate::engine::{Breakdown, FRAME_S, Plant, Solver, TrimError};
use crate::ports::{Commands, Controller, Measurements, NoEms, SspcState, ch};
use crate::scenario::Scenario;
use serde::Serialize;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// How the run reaches the test start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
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
    /// Also run the plant without EMS first, for `peak_power_no_ems_kw`.
    pub compare_no_ems: bool,
    /// Progress line on stderr.
    pub progress: bool,
    /// Name of the controller for the summary (`"off"` for no EMS).
    pub ems_label: &'static str,
    /// ode23 (RelTol, AbsTol) instead of MATLAB's defaults (1e-3, 1e-6).
    pub ode_tolerances: Option<(f64, f64)>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            solver: Solver::Fixed,
            init: Init::Settle,
            until_s: None,
            trace_period_s: None,
            compare_no_ems: false,
            progress: false,
            ems_label: "off",
            ode_tolerances: None,
        }
    }
}

/// Continuous (median of 100 ms means over the test) and peak (largest 100 ms mean) power of a system.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SystemPower {
    /// System.
    pub system: &'static str,
    /// Continuous power, kW.
    pub continuous_kw: f64,
    /// Peak power, kW.
    pub peak_kw: f64,
    /// Mean power, kW.
    pub mean_kw: f64,
    /// Table 3 continuous, kW (0 where the table has none).
    pub table3_continuous_kw: f64,
    /// Table 3 peak, kW.
    pub table3_peak_kw: f64,
}

/// The figures of `summary.json` (names of design.md).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// `"simulate"`.
    pub mode: &'static str,
    /// EMS label (`"off"` or the controller's name).
    pub ems: &'static str,
    /// `"fixed"` or `"ode23"`.
    pub solver: &'static str,
    /// `"settle"` or `"trim"`.
    pub init: Init,
    /// Largest total power of the test phase (1 ms samples), kW.
    pub peak_power_kw: f64,
    /// Mean total power of the test phase, kW.
    pub mean_power_kw: f64,
    /// Peak of the same scenario without EMS, kW.
    pub peak_power_no_ems_kw: f64,
    /// `100 (no-EMS peak - peak) / no-EMS peak`.
    pub peak_reduction_pct: f64,
    /// EMS threshold of the scenario, kW.
    pub threshold_kw: f64,
    /// First time (absolute) the total power exceeds the threshold in the test phase, s.
    pub first_threshold_crossing_s: Option<f64>,
    /// Critical channels (ECS by SSPC, FCS, LGS, avionics) that were ever not fully supplied in the test.
    pub critical_loads_shed: u32,
    /// Largest |cabin temperature - reference| in the test, degC.
    pub cabin_temp_max_dev_c: f64,
    /// Largest |cabin pressure - the pressure controller's set point| in the test, mbar.
    pub cabin_pressure_max_dev_mbar: f64,
    /// Simulated time / wall time of the whole run (settle + test).
    pub realtime_factor: f64,
    /// Simulated seconds (settle + test).
    pub simulated_s: f64,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// CPU seconds of the simulating thread (Linux `/proc/thread-self/schedstat`), if known.
    pub cpu_s: Option<f64>,
    /// Simulated time / CPU time of the simulating thread (load-independent), if known.
    pub realtime_factor_cpu: Option<f64>,
    /// Test start, s.
    pub test_start_s: f64,
    /// Test end, s.
    pub test_end_s: f64,
    /// Per-system power in the test vs Table 3.
    pub systems: Vec<SystemPower>,
    /// Lock-step/real-time timing does not apply to `aea simulate`.
    pub timing: serde_json::Map<String, serde_json::Value>,
    /// ode23 accepted steps, rejected steps, right-hand-side evaluations (0 for fixed).
    pub ode23_steps: [u64; 3],
    /// Trim residual (infinity norm of the derivatives), if trimmed.
    pub trim_residual: Option<f64>,
}

/// Column names of `trace.csv` (units in the names).
pub const TRACE_COLUMNS: [&str; 35] = [
    "t_s",
    "total_power_kw",
    "gen_voltage_v",
    "gen_current_a",
    "epgs_loss_kw",
    "equip_power_kw",
    "lights_power_kw",
    "ife_power_kw",
    "ips_power_kw",
    "ecs_power_kw",
    "fcs_power_kw",
    "lgs_power_kw",
    "avionics_power_kw",
    "equip_voltage_v",
    "lights_voltage_v",
    "ife_voltage_v",
    "ips_voltage_v",
    "ips_zones_mask",
    "ecs_mode",
    "ecs_min_mode_allowed",
    "ecs_stall_margin_low",
    "ecs_cabin_temp_oor",
    "ecs_flow_kg_s",
    "ecs_outlet_temp_c",
    "ecs_target_temp_c",
    "cabin_temp_c",
    "cockpit_temp_c",
    "cabin_temp_ref_c",
    "cabin_pressure_mbar",
    "cabin_pressure_setpoint_mbar",
    "altitude_m",
    "tas_mps",
    "oat_k",
    "icing_level",
    "gear_down_cmd",
];

/// One trace row.
pub type TraceRow = [f64; TRACE_COLUMNS.len()];

/// A run's result.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The summary.
    pub summary: Summary,
    /// Trace rows of the test phase.
    pub trace: Vec<TraceRow>,
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The trim did not converge.
    #[error(transparent)]
    Trim(#[from] TrimError),
    /// Writing the outputs failed.
    #[error("{file}: cannot write: {source}")]
    Write {
        /// File.
        file: String,
        /// Cause.
        source: std::io::Error,
    },
    /// `until_s` before the test start.
    #[error("--until {0} s: expected a time after the test start")]
    Until(f64),
}

/// Samples a trace row from the measurements.
pub fn trace_row(m: &Measurements) -> TraceRow {
    let c = &m.channels;
    let b = |v: bool| if v { 1.0 } else { 0.0 };
    [
        m.t_s,
        m.total_power_kw,
        m.gen_voltage_v,
        m.gen_current_a,
        m.epgs_loss_kw,
        c[ch::EQUIP_FURN].power_kw,
        c[ch::INT_LIGHTS].power_kw,
        c[ch::IFE].power_kw,
        m.ips.power_kw,
        c[ch::ECS].power_kw,
        c[ch::FCS].power_kw,
        c[ch::LGS].power_kw,
        c[ch::AVIONICS].power_kw,
        c[ch::EQUIP_FURN].voltage_v,
        c[ch::INT_LIGHTS].voltage_v,
        c[ch::IFE].voltage_v,
        c[ch::IPS_PARTING].voltage_v,
        f64::from(m.ips.active_zones),
        f64::from(m.ecs.actual_mode),
        f64::from(m.ecs.min_mode_allowed),
        b(m.ecs.stall_margin_low),
        b(m.ecs.cabin_temp_oor),
        m.ecs.outlet_mass_flow_kg_s,
        m.ecs.outlet_temp_c,
        m.ecs.target_temp_c,
        m.cabin.cabin_temp_c,
        m.cabin.cockpit_temp_c,
        m.cabin.temp_ref_c,
        m.cabin.pressure_mbar,
        m.cabin.pressure_setpoint_mbar,
        m.flight.altitude_m,
        m.flight.tas_mps,
        m.flight.oat_k,
        f64::from(m.ips.icing_level),
        b(m.flight.gear_down_cmd),
    ]
}

const SYSTEMS: [(&str, f64, f64); 9] = [
    ("equipment_furnishing", 3.0, 3.0),
    ("internal_lights", 2.0, 2.0),
    ("entertainment", 1.0, 1.0),
    ("ips", 35.0, 50.0),
    ("ecs", 75.0, 75.0),
    ("epgs_loss", 1.0, 2.0),
    ("fcs", 4.0, 20.0),
    ("lgs", 0.0, 3.0),
    ("avionics_ext_lights", 2.0, 2.0),
];

fn breakdown_arr(b: &Breakdown) -> [f64; 9] {
    [
        b.equip_kw,
        b.lights_kw,
        b.ife_kw,
        b.ips_kw,
        b.ecs_kw,
        b.epgs_loss_kw,
        b.fcs_kw,
        b.lgs_kw,
        b.avionics_kw,
    ]
}

/// Runs a scenario under `ctrl`; writes `summary.json` and `trace.csv` into `out_dir` if given.
pub fn run_scenario(
    scen: &Scenario,
    ctrl: &mut dyn Controller,
    opts: &RunOptions,
    out_dir: Option<&Path>,
) -> Result<RunResult, RunError> {
    let no_ems_peak = if opts.compare_no_ems {
        let o = RunOptions {
            compare_no_ems: false,
            progress: false,
            ems_label: "off",
            ..*opts
        };
        Some(run_inner(scen, &mut NoEms, &o)?.summary.peak_power_kw)
    } else {
        None
    };
    let mut res = run_inner(scen, ctrl, opts)?;
    let s = &mut res.summary;
    s.peak_power_no_ems_kw = no_ems_peak.unwrap_or(s.peak_power_kw);
    s.peak_reduction_pct =
        100.0 * (s.peak_power_no_ems_kw - s.peak_power_kw) / s.peak_power_no_ems_kw;
    if let Some(dir) = out_dir {
        write_outputs(dir, &res)?;
    }
    Ok(res)
}

fn run_inner(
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
    let t0 = plant.t_s();
    let period = opts.trace_period_s.unwrap_or(scen.timing.trace_period_s);
    let trace_every = ((period / FRAME_S).round() as u64).max(1);
    let end_frame = (end / FRAME_S).round() as u64;
    let start_frame = (test_start / FRAME_S).round() as u64;
    let total_frames = end_frame.saturating_sub(plant.frame()).max(1);
    let mut cmd = Commands::default();
    let mut trace = Vec::with_capacity(((end - test_start) / period) as usize + 2);
    let mut peak: f64 = 0.0;
    let mut sum = 0.0;
    let mut n_test = 0u64;
    let mut first_cross = None;
    let mut critical = [false; 4];
    let mut tdev: f64 = 0.0;
    let mut pdev: f64 = 0.0;
    let mut bins: Vec<[f64; 9]> = Vec::with_capacity(((end - test_start) / 0.1) as usize + 2);
    let mut bin_acc = [0.0f64; 9];
    let mut bin_n = 0u32;
    let mut run_len = 0u32;
    let mut trace_countdown = 0u64;
    let mut last_version = u64::MAX;
    let mut last_b = [0.0f64; 9];
    let mut next_progress = Instant::now();
    let first_frame = plant.frame();
    if plant.frame() >= start_frame {
        trace.push(trace_row(plant.measurements()));
        trace_countdown = trace_every - 1;
    }
    while plant.frame() < end_frame {
        let f = plant.frame();
        let t = plant.t_s();
        ctrl.on_frame(f, t, plant.measurements(), &mut cmd);
        plant.step_frame(&cmd);
        let m = plant.measurements();
        if plant.frame() > start_frame {
            let p = m.total_power_kw;
            peak = peak.max(p);
            sum += p;
            n_test += 1;
            if first_cross.is_none() && p > scen.ems.threshold_kw {
                first_cross = Some(m.t_s);
            }
            let version = plant.measurement_version();
            if version != last_version {
                last_version = version;
                for (k, c) in [ch::ECS, ch::FCS, ch::LGS, ch::AVIONICS].iter().enumerate() {
                    critical[k] |= m.channels[*c].state != SspcState::On;
                }
                tdev = tdev.max((m.cabin.cabin_temp_c - m.cabin.temp_ref_c).abs());
                pdev = pdev.max((m.cabin.pressure_mbar - m.cabin.pressure_setpoint_mbar).abs());
                // flush the frames of the previous measurement into the 100 ms bin
                let w = f64::from(run_len);
                for k in 0..9 {
                    bin_acc[k] += w * last_b[k];
                }
                run_len = 0;
                last_b = breakdown_arr(&plant.breakdown());
            }
            run_len += 1;
            bin_n += 1;
            if bin_n == 100 {
                let w = f64::from(run_len);
                bins.push(std::array::from_fn(|k| {
                    (bin_acc[k] + w * last_b[k]) / 100.0
                }));
                bin_acc = [0.0; 9];
                run_len = 0;
                bin_n = 0;
            }
        }
        if plant.frame() >= start_frame {
            if trace_countdown == 0 {
                trace.push(trace_row(m));
                trace_countdown = trace_every;
            }
            trace_countdown -= 1;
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
    let systems = SYSTEMS
        .iter()
        .enumerate()
        .map(|(k, (name, c3, p3))| {
            let mut v: Vec<f64> = bins.iter().map(|b| b[k]).collect();
            v.sort_by(f64::total_cmp);
            let med = if v.is_empty() { 0.0 } else { v[v.len() / 2] };
            let pk = v.last().copied().unwrap_or(0.0);
            let mean = if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            };
            SystemPower {
                system: name,
                continuous_kw: med,
                peak_kw: pk,
                mean_kw: mean,
                table3_continuous_kw: *c3,
                table3_peak_kw: *p3,
            }
        })
        .collect();
    let sim = plant.t_s() - t0;
    let summary = Summary {
        scenario: scen.name.clone(),
        mode: "simulate",
        ems: opts.ems_label,
        solver: match opts.solver {
            Solver::Fixed => "fixed",
            Solver::Ode23 => "ode23",
        },
        init: opts.init,
        peak_power_kw: peak,
        mean_power_kw: if n_test > 0 { sum / n_test as f64 } else { 0.0 },
        peak_power_no_ems_kw: peak,
        peak_reduction_pct: 0.0,
        threshold_kw: scen.ems.threshold_kw,
        first_threshold_crossing_s: first_cross,
        critical_loads_shed: critical.iter().filter(|c| **c).count() as u32,
        cabin_temp_max_dev_c: tdev,
        cabin_pressure_max_dev_mbar: pdev,
        realtime_factor: sim / wall.max(1e-9),
        simulated_s: sim,
        wall_s: wall,
        cpu_s: cpu,
        realtime_factor_cpu: cpu.map(|c| sim / c),
        test_start_s: test_start,
        test_end_s: plant.t_s(),
        systems,
        timing: serde_json::Map::new(),
        ode23_steps: {
            let (a, b, c) = plant.ode_stats();
            [a, b, c]
        },
        trim_residual,
    };
    Ok(RunResult { summary, trace })
}

/// CPU time of the calling thread, s (Linux only; `None` elsewhere).
pub fn thread_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// Writes a trace as CSV (header of [`TRACE_COLUMNS`]).
pub fn write_trace(w: &mut dyn Write, rows: &[TraceRow]) -> std::io::Result<()> {
    writeln!(w, "{}", TRACE_COLUMNS.join(","))?;
    for r in rows {
        let mut first = true;
        for v in r {
            if !first {
                w.write_all(b",")?;
            }
            first = false;
            write!(w, "{}", fmt_num(*v))?;
        }
        w.write_all(b"\n")?;
    }
    Ok(())
}

/// Six significant digits, no exponent for ordinary values.
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor() as i32;
    let dec = (5 - mag).clamp(0, 9) as usize;
    let s = format!("{v:.dec$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn write_outputs(dir: &Path, res: &RunResult) -> Result<(), RunError> {
    let werr = |file: &Path| {
        let file = file.display().to_string();
        move |source| RunError::Write { file, source }
    };
    std::fs::create_dir_all(dir).map_err(werr(dir))?;
    let sp = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&res.summary).map_err(|e| RunError::Write {
        file: sp.display().to_string(),
        source: std::io::Error::other(e),
    })?;
    std::fs::write(&sp, json + "\n").map_err(werr(&sp))?;
    let tp = dir.join("trace.csv");
    let f = std::fs::File::create(&tp).map_err(werr(&tp))?;
    let mut w = std::io::BufWriter::new(f);
    write_trace(&mut w, &res.trace)
        .and_then(|_| w.flush())
        .map_err(werr(&tp))?;
    Ok(())
}
