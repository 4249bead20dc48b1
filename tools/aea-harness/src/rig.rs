//! `aea run`: a whole HIL run. Starts the userspace CAN segment (`aea hub`, recording
//! every frame), the firmware (`aea ems`) and the plant (`aea plant`) as separate
//! processes ([`crate::supervisor`]), records the iceoryx2 telemetry, shows a progress
//! line, takes test equipment's commands on standard input (`restart NAME`, `stop`),
//! stops everything cleanly (also on Ctrl-C or when a child dies), then writes the one
//! summary against the no-EMS baseline of the same scenario, run in-process, and its
//! plots and `report.html` ([`crate::run_report`]).

use crate::HarnessError;
use crate::recorder::{ClientRecorder, TelemetryRecorder};
use crate::report::{EmsReport, HubReport, PlantReport, read_json};
use crate::summary::{CanSummary, NodeExit, RecorderSummary, Summary, SummaryContext};
use crate::supervisor::{Control, Proc, RigInfo, control_channel, last_line};
use aea_shm::Rig;
use plant_emulator::engine::FRAME_S;
use plant_emulator::run::{Init, RunMeta, RunOptions};
use plant_emulator::scenario::Scenario;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How the processes advance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RigMode {
    /// On the iceoryx2 clock, as fast as they go, deterministic.
    Lockstep,
    /// On absolute 1 ms wall-clock deadlines.
    Realtime,
}

impl RigMode {
    /// `lockstep` or `realtime`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }
}

/// What `aea run` was asked for.
#[derive(Debug, Clone)]
pub struct RigConfig {
    /// The scenario file (handed to the nodes).
    pub scenario_path: PathBuf,
    /// The scenario, loaded and checked.
    pub scenario: Scenario,
    /// How the processes advance.
    pub mode: RigMode,
    /// Another bus instead of the embedded hub.
    pub can: Option<String>,
    /// The embedded hub's address (default `127.0.0.1:0`: an ephemeral port).
    pub listen: Option<String>,
    /// How the plant reaches the test start.
    pub init: Init,
    /// End of the test phase, absolute s.
    pub until_s: Option<f64>,
    /// Output directory.
    pub out: PathBuf,
    /// Strategy override.
    pub strategy: Option<String>,
    /// Bus physics of the embedded hub in real time, bit/s (0: off).
    pub bitrate: u32,
    /// `SCHED_FIFO` priority of the loops (0: normal scheduler).
    pub rt_priority: u8,
    /// CPU of the plant's loop.
    pub plant_cpu: Option<usize>,
    /// CPU of the EMS's loop.
    pub ems_cpu: Option<usize>,
    /// Run cyclictest alongside (real time).
    pub cyclictest: bool,
    /// cyclictest's priority.
    pub cyclictest_priority: Option<u8>,
    /// A node that ends during the run does not end the run (test equipment restarts it).
    pub keep_going: bool,
    /// Real time: the compute budget of both loops' 1 ms frames, us of CPU time.
    pub compute_budget_us: u64,
    /// Real time: both loops without their stall witness.
    pub no_stall_witness: bool,
    /// `can.log` is always written; BLF or ASC also writes `can.blf` / `can.asc` from it.
    pub can_log_format: aea_logfiles::LogFormat,
    /// Serve the live view on this address (`aea_view`), in threads of this process.
    pub view: Option<String>,
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

fn push(v: &mut Vec<String>, pairs: &[(&str, String)]) {
    for (k, val) in pairs {
        v.push((*k).to_string());
        v.push(val.clone());
    }
}

/// Real time: the options both loops (`aea plant`, `aea ems`) get from `aea run`.
fn rt_pass_on(v: &mut Vec<String>, cfg: &RigConfig) {
    push(
        v,
        &[("--compute-budget-us", cfg.compute_budget_us.to_string())],
    );
    if cfg.no_stall_witness {
        v.push("--no-stall-witness".into());
    }
}

/// How long a dead plant may wait for test equipment to restart it, with `keep_going`.
const PLANT_RESTART_WAIT: Duration = Duration::from_secs(30);

/// Runs the rig; returns the summary it wrote.
pub fn run(cfg: &RigConfig) -> Result<Summary, HarnessError> {
    let scen = &cfg.scenario;
    let test_start_s = scen.test_start_s();
    crate::rig_checks::check_config(cfg)?;
    let out = &cfg.out;
    crate::rig_checks::clear_stale(out)?;
    let shm = format!("run{}", std::process::id());
    let lockstep = cfg.mode == RigMode::Lockstep;
    // SAFETY: the handler only stores to an atomic (async-signal-safe).
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let wall = Instant::now();
    let mut procs: BTreeMap<&'static str, Proc> = BTreeMap::new();
    let mut info = RigInfo {
        schema_version: 1,
        can_url: String::new(),
        listen: None,
        channel: "vcan0".into(),
        shm: shm.clone(),
        mode: cfg.mode.name().into(),
        supervisor_pid: std::process::id(),
        processes: BTreeMap::new(),
    };

    // 1. The bus.
    match &cfg.can {
        Some(url) => {
            info.can_url = url.clone();
            info.channel = match url.parse::<aea_can::BackendUrl>() {
                Ok(aea_can::BackendUrl::SocketCan { iface }) => iface,
                _ => url.rsplit('/').next().unwrap_or("can0").to_string(),
            };
        }
        None => {
            let listen = cfg.listen.clone().unwrap_or_else(|| "127.0.0.1:0".into());
            let mut a: Vec<String> = vec!["hub".into()];
            push(
                &mut a,
                &[
                    ("--listen", listen),
                    ("--channel", info.channel.clone()),
                    ("--record", out.join("can.log").display().to_string()),
                    ("--stats-json", out.join("hub.json").display().to_string()),
                ],
            );
            if lockstep {
                push(&mut a, &[("--sim-clock", shm.clone())]);
            } else if cfg.bitrate > 0 {
                push(&mut a, &[("--bitrate", cfg.bitrate.to_string())]);
            }
            let (mut p, so) = Proc::spawn("hub", a, &out.join("hub.log"))?;
            let line = p.wait_ready(so, "aea hub: listening on ")?;
            let addr = line
                .split_whitespace()
                .nth(4)
                .ok_or_else(|| HarnessError::failed(format!("unexpected hub line: {line}")))?
                .to_string();
            if !lockstep && cfg.rt_priority > 1 {
                // The emulated bus is on the real-time path between plant and EMS:
                // below the loops, above everything else.
                let prio = cfg.rt_priority.saturating_sub(10).max(1);
                if let Err(e) = aea_rt::os::set_fifo_all_threads(p.pid(), prio) {
                    eprintln!(
                        "aea run: warning: hub not raised to SCHED_FIFO {prio} ({e}); the CAN path may be delayed by other load"
                    );
                }
            }
            info.can_url = format!("socketcand://{addr}/{}", info.channel);
            info.listen = Some(addr);
            println!("aea run: test equipment joins at {}", info.can_url);
            let _ = std::io::stdout().flush();
            info.set(&p, out);
            procs.insert("hub", p);
        }
    }
    let can_url = info.can_url.clone();
    // On an external bus, can.log comes from a client of that bus.
    let client_recorder = match &cfg.can {
        Some(url) => Some(
            ClientRecorder::start(
                url,
                &out.join("can.log"),
                lockstep.then_some(shm.as_str()),
                &info.channel,
            )
            .map_err(HarnessError::bad_input)?,
        ),
        None => None,
    };

    // 2. The telemetry recorder subscribes before the plant publishes anything.
    let rig =
        Rig::open(&shm, "recorder").map_err(|e| HarnessError::failed(format!("iceoryx2: {e}")))?;
    let mut telemetry = rig
        .telemetry_subscriber()
        .map_err(|e| HarnessError::failed(format!("telemetry: {e}")))?;
    let end_s = cfg
        .until_s
        .unwrap_or(scen.timing.end_s)
        .min(scen.timing.end_s);
    let hint = (end_s / scen.timing.trace_period_s.max(FRAME_S)) as usize + 16;

    // 3. The EMS, then the plant (which leads the clock and waits for the EMS to join).
    let mode = cfg.mode.name().to_string();
    let mut ems_args: Vec<String> = vec!["ems".into(), cfg.scenario_path.display().to_string()];
    push(
        &mut ems_args,
        &[
            ("--can", can_url.clone()),
            ("--shm", shm.clone()),
            ("--mode", mode.clone()),
        ],
    );
    if let Some(s) = &cfg.strategy {
        push(&mut ems_args, &[("--strategy", s.clone())]);
    }
    let cpus = aea_rt::os::available_cpus();
    if !lockstep {
        push(
            &mut ems_args,
            &[
                ("--out", out.display().to_string()),
                ("--rt-priority", cfg.rt_priority.to_string()),
                ("--cpu", cfg.ems_cpu.unwrap_or(0).to_string()),
            ],
        );
        rt_pass_on(&mut ems_args, cfg);
    }
    let (mut ems, so) = Proc::spawn("ems", ems_args, &out.join("ems.log"))?;
    ems.wait_ready(so, "aea ems: ready")?;
    info.set(&ems, out);
    procs.insert("ems", ems);

    let mut plant_args: Vec<String> = vec!["plant".into(), cfg.scenario_path.display().to_string()];
    let init = match cfg.init {
        Init::Settle => "settle",
        Init::Trim => "trim",
    };
    push(
        &mut plant_args,
        &[
            ("--can", can_url.clone()),
            ("--shm", shm.clone()),
            ("--mode", mode.clone()),
            ("--init", init.into()),
            ("--out", out.display().to_string()),
        ],
    );
    if let Some(u) = cfg.until_s {
        push(&mut plant_args, &[("--until", u.to_string())]);
    }
    if !lockstep {
        push(
            &mut plant_args,
            &[
                ("--rt-priority", cfg.rt_priority.to_string()),
                (
                    "--cpu",
                    cfg.plant_cpu.unwrap_or(cpus.saturating_sub(1)).to_string(),
                ),
            ],
        );
        rt_pass_on(&mut plant_args, cfg);
    }
    let (mut plant, so) = Proc::spawn("plant", plant_args, &out.join("plant.log"))?;
    plant.wait_ready(so, "aea plant: ready")?;
    info.set(&plant, out);
    procs.insert("plant", plant);
    let _ = telemetry.wait_for_publisher(Duration::from_secs(5));
    let recorder = TelemetryRecorder::start(telemetry, hint);
    info.write(out)?;
    // The live view: threads of this process that only read, never on the loops' path.
    let view = crate::view::start(cfg.view.as_deref(), scen, &shm, &can_url)?;
    println!("aea run: rig ready");
    let _ = std::io::stdout().flush();
    let control = control_channel();

    // The machine's own limit, measured alongside the rig.
    let ct_priority = cfg
        .cyclictest_priority
        .unwrap_or(cfg.rt_priority.saturating_add(1).clamp(1, 99));
    let cyclictest = if !lockstep && cfg.cyclictest {
        match aea_rt::cyclictest::Cyclictest::spawn(&aea_rt::cyclictest::CyclictestConfig {
            interval_us: 1000,
            priority: ct_priority,
            duration_s: None,
            histogram_us: 20_000,
        }) {
            Ok(c) => Some(c),
            Err(e) => {
                eprintln!("aea run: warning: {e}; timing.cyclictest_us will be null");
                None
            }
        }
    } else {
        None
    };

    // 4. Watch the children and show progress until the plant is done.
    let mut last_print = Instant::now() - Duration::from_secs(1);
    let mut failure: Option<String> = None;
    let mut node_exits: Vec<NodeExit> = Vec::new();
    let mut exited: BTreeMap<&'static str, Instant> = BTreeMap::new();
    let plant_status = 'watch: loop {
        if INTERRUPTED.load(Ordering::SeqCst) {
            if cfg.keep_going {
                break 'watch None; // test equipment ends a kept-going rig this way
            }
            failure = Some("interrupted".into());
            break None;
        }
        while let Ok(c) = control.try_recv() {
            match c {
                Ok(Control::Stop) => break 'watch None,
                Ok(Control::Restart(name)) => {
                    let Some((key, p)) = procs.iter_mut().find(|(k, _)| **k == name) else {
                        eprintln!("aea run: no process {name} to restart");
                        continue;
                    };
                    let key = *key;
                    if let Ok(None) = p.child.try_wait() {
                        p.signal(libc::SIGCONT);
                        p.signal(libc::SIGTERM);
                        p.reap(Duration::from_secs(2));
                    }
                    let prefix = format!("aea {key}: ");
                    let ready = if key == "hub" {
                        "aea hub: listening on ".to_string()
                    } else {
                        format!("{prefix}ready")
                    };
                    let (mut np, so) = Proc::spawn(key, p.argv.clone(), &p.log)?;
                    np.wait_ready(so, &ready)?;
                    // rig.json first: whoever reads the line finds the new pid there
                    info.set(&np, out);
                    info.write(out)?;
                    println!("aea run: restarted {key} pid {}", np.pid());
                    let _ = std::io::stdout().flush();
                    exited.remove(key);
                    // the old Proc is dropped here (already reaped)
                    procs.insert(key, np);
                }
                Err(e) => eprintln!("aea run: {e}"),
            }
        }
        for (name, p) in procs.iter_mut() {
            if exited.contains_key(name) {
                continue;
            }
            let Ok(Some(s)) = p.child.try_wait() else {
                continue;
            };
            if *name == "plant" && s.success() {
                break 'watch Some(s);
            }
            // A child that ends on its own with success is done (the EMS ends on the
            // plant's shutdown tick in lock-step); any other end is a failure of the run,
            // unless test equipment keeps the rig going.
            if s.success() && *name != "hub" {
                exited.insert(name, Instant::now());
                continue;
            }
            if cfg.keep_going {
                eprintln!("aea run: aea {name} ended during the run ({s}); keeping going");
                node_exits.push(NodeExit {
                    process: (*name).to_string(),
                    status: s.to_string(),
                    at_s: wall.elapsed().as_secs_f64(),
                });
                exited.insert(name, Instant::now());
            } else {
                failure = Some(format!("aea {name} died during the run ({s})"));
                break 'watch None;
            }
        }
        if let Some(t) = exited.get("plant")
            && t.elapsed() > PLANT_RESTART_WAIT
        {
            failure = Some(format!(
                "aea plant stayed down for {} s without a restart",
                PLANT_RESTART_WAIT.as_secs()
            ));
            break None;
        }
        if last_print.elapsed() >= Duration::from_millis(250) {
            last_print = Instant::now();
            let sim = recorder.live.sim_ms.load(Ordering::Relaxed) as f64 / 1000.0;
            let el = wall.elapsed().as_secs_f64();
            eprint!(
                "\raea run: t = {sim:7.1} / {end_s:.0} s  real-time factor {:6.1}  total power {:6.1} kW ",
                sim / el.max(1e-9),
                recorder.live.power_w.load(Ordering::Relaxed) as f64 / 1000.0
            );
            let _ = std::io::stderr().flush();
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    eprintln!();
    let cyclictest = cyclictest.map(|c| c.finish().map_err(|e| e.to_string()));
    if let Some(Err(e)) = &cyclictest {
        eprintln!("aea run: warning: {e}; timing.cyclictest_us will be null");
    }
    // Stop the plant first (it writes plant.json on SIGTERM), then the others.
    let mut statuses = Vec::new();
    for name in ["plant", "ems", "hub"] {
        let Some(mut p) = procs.remove(name) else {
            continue;
        };
        let alive = matches!(p.child.try_wait(), Ok(None));
        if alive && (name != "ems" || !lockstep || failure.is_some() || plant_status.is_none()) {
            p.signal(libc::SIGCONT);
            p.signal(libc::SIGTERM);
        }
        let s = p.reap(Duration::from_secs(5));
        statuses.push((name, s, exited.contains_key(name)));
    }
    let rows = recorder.finish().map_err(HarnessError::failed)?;
    if let Some(v) = view {
        v.stop();
    }
    let client_report = client_recorder.map(|r| r.finish());
    let _ = aea_shm::remove_stale_resources(&format!("{}/{shm}/", aea_shm::NAME_PREFIX));
    if let Some(f) = failure {
        // What was recorded up to the failure stays readable.
        let trace_path = out.join("trace.csv");
        let kept = match plant_emulator::record::trace::write_csv(&trace_path, &rows) {
            Ok(()) => format!("; trace so far in {}", trace_path.display()),
            Err(_) => String::new(),
        };
        let plant_line = last_line(&out.join("plant.log"));
        let plant_line = plant_line.trim_start_matches("aea: error: ");
        let why = if f.starts_with("aea plant") && !plant_line.is_empty() {
            format!(": {plant_line}")
        } else {
            String::new()
        };
        return Err(HarnessError::failed(format!(
            "{f}{why}{kept}; logs in {}",
            out.display()
        )));
    }
    for (name, s, known_exit) in &statuses {
        let clean = s.is_some_and(|s| s.success());
        // A node test equipment took down and left down is in node_exits already.
        let excused = cfg.keep_going && *known_exit;
        if !(clean || excused) {
            return Err(HarnessError::failed(format!(
                "aea {name} did not end cleanly ({s:?}): {}; see {}/{name}.log",
                last_line(&out.join(format!("{name}.log"))),
                out.display()
            )));
        }
    }

    // 5. The trace, the reports, the baseline, the summary.
    let trace_path = out.join("trace.csv");
    plant_emulator::record::trace::write_csv(&trace_path, &rows)
        .map_err(|e| HarnessError::failed(format!("{}: {e}", trace_path.display())))?;
    // From the finished trace.csv rows and can.log: a failure loses nothing recorded.
    let can_log = out.join("can.log");
    crate::mf4::write_run_mf4_or_report("aea run", out, &rows, Some(&can_log), &info.channel);
    if let Err(e) = crate::mf4::write_can_log_as(out, cfg.can_log_format) {
        eprintln!("aea run: error: {e} (can.log is kept)");
    }
    let plant: PlantReport = read_json(&out.join("plant.json"), "the plant's report")?;
    let hub: Option<HubReport> = match &client_report {
        None => Some(read_json(&out.join("hub.json"), "the hub's report")?),
        Some(r) => {
            if let Some(e) = &r.error {
                return Err(HarnessError::failed(format!("can.log recorder: {e}")));
            }
            None
        }
    };
    let ems_down = cfg.keep_going
        && statuses
            .iter()
            .any(|(n, s, _)| *n == "ems" && !s.is_some_and(|s| s.success()));
    let ems: Option<EmsReport> = if lockstep || ems_down {
        None
    } else {
        Some(read_json(&out.join("ems.json"), "the EMS's report")?)
    };
    let opts = RunOptions {
        init: cfg.init,
        until_s: cfg.until_s,
        ..RunOptions::default()
    };
    let base = crate::simulate::baseline(scen, &opts)?;
    let meta = RunMeta {
        solver: "fixed".into(),
        init: cfg.init,
        simulated_s: plant.sim_s,
        wall_s: wall.elapsed().as_secs_f64(),
        realtime_factor: plant.realtime_factor,
        cpu_s: None,
        realtime_factor_cpu: None,
        test_start_s,
        test_end_s: end_s,
        ode23_steps: [0; 3],
        trim_residual: plant.trim_residual,
    };
    let ctx = SummaryContext {
        scenario: scen.name.clone(),
        mode: cfg.mode.name().into(),
        strategy: cfg
            .strategy
            .clone()
            .unwrap_or_else(|| scen.ems.strategy.clone()),
    };
    let mut summary = Summary::new(ctx, plant.figures.clone(), &rows, &meta, &base);
    summary.recorder = Some(RecorderSummary {
        telemetry_records_sent: plant.telemetry_records,
        telemetry_records_recorded: rows.len() as u64,
        can_frames_on_bus: hub.as_ref().map(|h| h.frames),
        can_frames_recorded: hub
            .as_ref()
            .and_then(|h| h.recorded_frames)
            .or(client_report.as_ref().map(|r| r.frames)),
        can_client_drops: hub.as_ref().map(|h| h.client_drops),
    });
    summary.can = Some(CanSummary {
        plant_frames_sent: plant.frames_sent,
        commands_accepted: plant.commands_accepted,
        commands_rejected: plant.commands_rejected,
        ems_frames_missing: plant.ems_frames_missing,
        watchdog_trips: plant.watchdog_trips,
        commands_masquerades_detected: plant.commands_masquerades_detected,
    });
    summary.node_exits = node_exits;
    let ct = match &cyclictest {
        Some(Ok(r)) => Some(r),
        _ => None,
    };
    if !lockstep {
        // a missing or unreadable loop report fails the run
        let rt = crate::timing::RtReports::of(&plant, ems.as_ref())?;
        summary.timing = Some(rt.summary(ct, ct_priority));
        if let Some(ct) = ct {
            // timing.png draws its histogram (aea report reads it back)
            crate::report::write_json(&out.join(crate::run_report::CYCLICTEST_FILE), ct)?;
        }
    }
    let bp = out.join(crate::run_report::BASELINE_TRACE_FILE);
    plant_emulator::record::trace::write_csv(&bp, &base.trace)
        .map_err(|e| HarnessError::failed(format!("{}: {e}", bp.display())))?;
    crate::report::write_json(&out.join("summary.json"), &summary)?;
    // The plots and report.html, drawn once, from the files just written (as `aea report`).
    crate::run_report::write(out, None)?;
    Ok(summary)
}
