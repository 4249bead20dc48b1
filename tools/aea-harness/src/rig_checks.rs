//! What `aea run` does before it starts a process: the options it refuses (exit 2), and a
//! run directory cleared of an earlier run's files (so nothing stale is read as this run's).

use crate::error::HarnessError;
use crate::rig::{RigConfig, RigMode};

/// The options `aea run` refuses before anything starts (exit 2).
pub(crate) fn check_config(cfg: &RigConfig) -> Result<(), HarnessError> {
    let test_start_s = cfg.scenario.test_start_s();
    if let Some(u) = cfg.until_s
        && !(u.is_finite() && u > test_start_s)
    {
        return Err(HarnessError::bad_input(format!(
            "--until {u}: expected an absolute time after the test start ({test_start_s} s)"
        )));
    }
    if let Some(s) = &cfg.strategy {
        aea_rig::inproc::firmware_config(&cfg.scenario.ems, cfg.scenario.epgs.rating_kw, Some(s))
            .map_err(|e| HarnessError::bad_input(format!("--strategy: {e}")))?;
    }
    if cfg.keep_going && cfg.mode == RigMode::Lockstep {
        return Err(HarnessError::bad_input(
            "--keep-going: expected --mode realtime (a lock-step rig stops with any of its nodes)",
        ));
    }
    crate::view::check_address(cfg.view.as_deref())?;
    Ok(())
}

/// The run directory, without the files of an earlier run in it.
pub(crate) fn clear_stale(out: &std::path::Path) -> Result<(), HarnessError> {
    std::fs::create_dir_all(out)
        .map_err(|e| HarnessError::failed(format!("{}: {e}", out.display())))?;
    for stale in [
        "summary.json",
        "plant.json",
        "hub.json",
        "ems.json",
        "rig.json",
        "trace.csv",
        "can.log",
        "can.blf",
        "can.asc",
        "run.mf4",
        "power.png",
        "cabin.png",
        "timing.png",
        crate::run_report::REPORT_FILE,
        crate::run_report::BASELINE_TRACE_FILE,
        crate::run_report::CYCLICTEST_FILE,
    ] {
        let _ = std::fs::remove_file(out.join(stale));
    }
    Ok(())
}
