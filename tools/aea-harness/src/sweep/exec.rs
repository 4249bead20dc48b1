//! Running a study's runs: resumable (a run is complete when its `summary.json` exists,
//! written last, by rename), sharded (`--shard I/N` takes every N-th run from the I-th of
//! the runs sorted by id), on `jobs` worker threads, with a progress line.

use super::results;
use super::spec::{RunSpec, StudyMode, StudySpec};
use crate::HarnessError;
use crate::report::write_json;
use crate::simulate::{SimulateOptions, baseline, simulate_against};
use plant_emulator::run::{RunOptions, RunResult};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

/// How a study runs here.
#[derive(Debug, Clone)]
pub struct ExecOptions {
    /// The study's output directory.
    pub out: PathBuf,
    /// Worker threads (runs at once).
    pub jobs: usize,
    /// This shard (I, N): runs whose index in id order is I modulo N.
    pub shard: Option<(usize, usize)>,
    /// A progress line on stderr.
    pub progress: bool,
}

impl ExecOptions {
    /// One job, every run, with progress.
    pub fn new(out: PathBuf) -> Self {
        Self {
            out,
            jobs: 1,
            shard: None,
            progress: true,
        }
    }
}

/// What a study did here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StudyReport {
    /// Runs of this shard.
    pub runs: usize,
    /// Already complete before (resumed).
    pub skipped: usize,
    /// Run now.
    pub done: usize,
    /// Failed now (see `runs/<id>/error.txt`).
    pub failed: usize,
    /// No-EMS baselines computed.
    pub baselines: usize,
    /// Wall-clock seconds.
    pub wall_s: f64,
}

/// The runs of shard `I` of `N` (every run when `None`).
pub fn shard_of(runs: Vec<RunSpec>, shard: Option<(usize, usize)>) -> Vec<RunSpec> {
    match shard {
        None => runs,
        Some((i, n)) => runs
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % n == i)
            .map(|(_, r)| r)
            .collect(),
    }
}

type BaselineCell = Arc<OnceLock<Result<Arc<RunResult>, String>>>;

/// The baseline's identity: the scenario as the plant sees it (without the `[ems]`
/// table, which only the firmware reads) plus the threshold its crossing figures use.
fn baseline_key(run: &RunSpec) -> u64 {
    let mut t: toml::Table = run.scenario_toml.parse().unwrap_or_default();
    t.remove("ems");
    let text = format!(
        "{}|threshold={}",
        toml::to_string(&t).unwrap_or_default(),
        run.scenario.ems.threshold_kw
    );
    super::fnv1a64(text.as_bytes())
}

fn run_one(
    spec: &StudySpec,
    run: &RunSpec,
    dir: &Path,
    baselines: &Mutex<HashMap<u64, BaselineCell>>,
    computed: &AtomicUsize,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let params: serde_json::Map<String, serde_json::Value> = run
        .params
        .iter()
        .map(|(k, v)| (k.clone(), toml_to_json(v)))
        .collect();
    write_json(
        &dir.join("params.json"),
        &serde_json::json!({
            "id": run.id,
            "study": spec.name,
            "scenario": run.scenario_file.display().to_string(),
            "params": params,
        }),
    )
    .map_err(|e| e.to_string())?;
    let scen_path = dir.join("scenario.toml");
    std::fs::write(&scen_path, &run.scenario_toml)
        .map_err(|e| format!("{}: {e}", scen_path.display()))?;
    match spec.mode {
        StudyMode::Simulate => {
            let opts = SimulateOptions {
                run: RunOptions::default(),
                ems: true,
                strategy: None,
                plant_fmu: None,
            };
            let cell = {
                let mut m = baselines.lock().map_err(|_| "baseline cache poisoned")?;
                m.entry(baseline_key(run)).or_default().clone()
            };
            let base = cell
                .get_or_init(|| {
                    computed.fetch_add(1, Ordering::Relaxed);
                    baseline(&run.scenario, &opts.run)
                        .map(Arc::new)
                        .map_err(|e| e.to_string())
                })
                .clone()?;
            let sim =
                simulate_against(&run.scenario, &opts, Some(&base)).map_err(|e| e.to_string())?;
            write_json(&dir.join("summary.json"), &sim.summary).map_err(|e| e.to_string())
        }
        StudyMode::Lockstep => {
            let exe =
                std::env::current_exe().map_err(|e| format!("cannot find the aea binary: {e}"))?;
            let out = std::process::Command::new(exe)
                .arg("run")
                .arg(&scen_path)
                .arg("--out")
                .arg(dir)
                .stdin(std::process::Stdio::null())
                .output()
                .map_err(|e| format!("cannot start aea run: {e}"))?;
            if out.status.success() {
                Ok(())
            } else {
                let err = String::from_utf8_lossy(&out.stderr);
                Err(format!(
                    "aea run failed ({}): {}",
                    out.status,
                    err.lines()
                        .rev()
                        .find(|l| !l.trim().is_empty())
                        .unwrap_or("")
                ))
            }
        }
    }
}

/// A TOML value as JSON.
pub fn toml_to_json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// Runs a study (this shard of it), resuming what is complete, then writes
/// `results.csv` and `timing.csv` of what `out` holds.
pub fn run_study(spec: &StudySpec, opts: &ExecOptions) -> Result<StudyReport, HarnessError> {
    let all = spec.runs().map_err(HarnessError::bad_input)?;
    let runs = shard_of(all, opts.shard);
    let runs_dir = opts.out.join("runs");
    std::fs::create_dir_all(&runs_dir)
        .map_err(|e| HarnessError::failed(format!("{}: {e}", runs_dir.display())))?;
    let todo: Vec<&RunSpec> = runs
        .iter()
        .filter(|r| !runs_dir.join(&r.id).join("summary.json").exists())
        .collect();
    let skipped = runs.len() - todo.len();
    let wall = Instant::now();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let computed = AtomicUsize::new(0);
    let baselines: Mutex<HashMap<u64, BaselineCell>> = Mutex::new(HashMap::new());
    let jobs = opts.jobs.max(1).min(todo.len().max(1));
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(run) = todo.get(k) else { break };
                    let dir = runs_dir.join(&run.id);
                    match run_one(spec, run, &dir, &baselines, &computed) {
                        Ok(()) => {
                            let _ = std::fs::remove_file(dir.join("error.txt"));
                            done.fetch_add(1, Ordering::SeqCst);
                        }
                        Err(e) => {
                            let _ = std::fs::write(dir.join("error.txt"), format!("{e}\n"));
                            eprintln!("\naea sweep: run {} failed: {e}", run.id);
                            failed.fetch_add(1, Ordering::SeqCst);
                        }
                    }
                }
            });
        }
        if opts.progress {
            use std::io::IsTerminal;
            let total = todo.len();
            // On a terminal the line is rewritten twice a second; into a log, every 10 s.
            let tty = std::io::stderr().is_terminal();
            let (end, every) = if tty { ("\r", 500) } else { ("\n", 10_000) };
            let mut last = Instant::now() - std::time::Duration::from_secs(3600);
            loop {
                let (d, f) = (done.load(Ordering::SeqCst), failed.load(Ordering::SeqCst));
                let el = wall.elapsed().as_secs_f64();
                let rate = (d + f) as f64 / el.max(1e-9);
                let left = if rate > 0.0 {
                    (total - d - f) as f64 / rate
                } else {
                    f64::NAN
                };
                let finished = d + f >= total;
                if finished || last.elapsed().as_millis() >= every {
                    last = Instant::now();
                    eprint!(
                        "{}aea sweep {}: {d} done, {f} failed, {skipped} already complete, of {} runs; {:.0} runs/h, {left:.0} s left   ",
                        if tty { "\r" } else { "" },
                        spec.name,
                        runs.len(),
                        rate * 3600.0
                    );
                    if !tty {
                        eprint!("{end}");
                    }
                    let _ = std::io::stderr().flush();
                }
                if finished {
                    if tty {
                        eprintln!();
                    }
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
        }
    });
    results::write(&opts.out, std::slice::from_ref(&opts.out))?;
    let params: Vec<String> = spec
        .grid
        .iter()
        .map(|g| g.0.clone())
        .chain(
            spec.sample
                .iter()
                .flat_map(|s| s.ranges.iter().map(|r| r.0.clone())),
        )
        .collect();
    super::report::write(&opts.out, &spec.name, &params)?;
    Ok(StudyReport {
        runs: runs.len(),
        skipped,
        done: done.into_inner(),
        failed: failed.into_inner(),
        baselines: computed.into_inner(),
        wall_s: wall.elapsed().as_secs_f64(),
    })
}
