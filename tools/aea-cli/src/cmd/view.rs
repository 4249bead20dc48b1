//! `aea view`: the live view of a rig that is already running (`aea_view` does it; this
//! finds the rig from its `rig.json` or from `--shm`/`--can`, and waits).

use crate::error::CliError;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Arguments of `aea view`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The running rig's directory (`runs/<name>/`): its `rig.json` gives the
    /// shared-memory name, the bus and the scenario.
    #[arg(long, value_name = "DIR", conflicts_with = "shm")]
    pub run_dir: Option<PathBuf>,
    /// The rig's iceoryx2 instance (`rig.json` `shm`), without a run directory.
    #[arg(long, value_name = "NAME")]
    pub shm: Option<String>,
    /// The rig's bus (`socketcand://HOST:PORT/CHANNEL` or `socketcan:IFACE`), without a
    /// run directory; without it, no bus figures and no fault injection.
    #[arg(long, value_name = "URL", conflicts_with = "run_dir")]
    pub can: Option<String>,
    /// The scenario, for its threshold and name (default: the one in `rig.json`).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Where to serve the page (loopback unless another address is given; port 0: a free one).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:8080")]
    pub listen: String,
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

fn alive(pid: u32) -> bool {
    std::path::Path::new(&format!("/proc/{pid}")).exists()
}

/// Runs the subcommand until Ctrl-C, SIGTERM or (with `--run-dir`) the rig's end.
pub fn run(args: &Args) -> Result<(), CliError> {
    let (shm, can, mut scenario, supervisor) = match &args.run_dir {
        Some(dir) => {
            let path = dir.join("rig.json");
            let info: aea_harness::supervisor::RigInfo =
                aea_harness::report::read_json(&path, "the rig's description").map_err(|e| {
                    CliError::bad_input(format!("--run-dir: {e} (is the rig running?)"))
                })?;
            // `aea plant SCENARIO ...`: the scenario is the plant's first argument.
            let scen = info
                .processes
                .get("plant")
                .and_then(|p| p.argv.get(2))
                .map(PathBuf::from);
            (
                Some(info.shm),
                Some(info.can_url),
                scen,
                Some(info.supervisor_pid),
            )
        }
        None => {
            if args.shm.is_none() && args.can.is_none() {
                return Err(CliError::bad_input(
                    "aea view: expected --run-dir DIR, or --shm NAME and/or --can URL",
                ));
            }
            (args.shm.clone(), args.can.clone(), None, None)
        }
    };
    let scen = match &args.scenario {
        Some(path) => Some(crate::cmd::node::load_scenario(path)?),
        // rig.json's path is relative to where `aea run` was started: only a title and a
        // threshold line depend on it, so a view started elsewhere goes on without them.
        None => scenario.take().and_then(|p| {
            crate::cmd::node::load_scenario(&p)
                .map_err(|e| {
                    eprintln!("aea view: warning: {e}; no threshold line (give --scenario)")
                })
                .ok()
        }),
    };
    let view = aea_view::LiveView::start(&aea_view::ViewConfig {
        listen: args.listen.clone(),
        shm,
        can_url: can,
        threshold_kw: scen.as_ref().map(|s| s.ems.threshold_kw),
        title: scen.map_or_else(|| "rig".to_string(), |s| s.name),
    })
    .map_err(|e| {
        if e.is_bad_input() {
            CliError::bad_input(e.to_string())
        } else {
            CliError::Failed(anyhow::anyhow!("{e}"))
        }
    })?;
    println!("aea view: live view at http://{}/", view.addr());
    // SAFETY: the handler only stores to an atomic (async-signal-safe).
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    while !INTERRUPTED.load(Ordering::SeqCst) && supervisor.is_none_or(alive) {
        std::thread::sleep(Duration::from_millis(100));
    }
    view.stop();
    Ok(())
}
