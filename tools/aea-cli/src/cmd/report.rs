//! `aea report RUN_DIR [--out FILE]`: the plots and the one self-contained `report.html`
//! of any run directory (`aea_harness::run_report` does it; this parses the arguments).

use crate::error::CliError;
use std::path::PathBuf;

/// Arguments of `aea report`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The run directory (`aea simulate`, `aea run` in lock-step or real time, a fault
    /// campaign's rig): its `summary.json` and `trace.csv`.
    pub run_dir: PathBuf,
    /// Where the page goes (default `RUN_DIR/report.html`); the plots stay in `RUN_DIR`.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Runs `aea report`.
pub fn run(args: &Args) -> Result<(), CliError> {
    let page = aea_harness::run_report::write(&args.run_dir, args.out.as_deref())?;
    println!("aea report: {}", page.display());
    Ok(())
}
