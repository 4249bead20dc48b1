//! A whole run of the rig, as a library: what `aea simulate` and `aea run` ask for, so
//! that the command line only parses arguments and wires.
//!
//! - [`report`]: the typed reports each process writes (`plant.json`, `ems.json`,
//!   `hub.json`), shared by writer and reader; a missing or unreadable one is an error.
//! - [`summary`]: the one `summary.json` ([`summary::Summary`]) of every mode, built from
//!   the one accumulator of the test phase (`plant_emulator::record::stats`).
//! - [`simulate`]: plant and firmware in one process, with the no-EMS baseline.
//! - [`supervisor`]: the rig's processes (spawn, ready line, reap, restart), `rig.json`.
//! - [`recorder`]: the telemetry recorder (iceoryx2 -> trace rows) and the CAN log.
//! - [`rig`]: `aea run`: hub, EMS and plant as processes, recorded, summarised.
//! - [`mf4`]: `run.mf4` (trace and CAN bus for asammdf, CANape), `can.blf` / `can.asc`.
//! - [`plots`]: `power.png`, `cabin.png` of a run; [`timing`]: the real-time figures and `timing.png`.
//! - [`run_report`]: `aea report RUN_DIR`: the plots of any run directory and its one
//!   self-contained `report.html`; [`html`]: the pieces it shares with the study's page.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use aea_harness::simulate::{SimulateOptions, simulate};
//! let scen = plant_emulator::scenario::Scenario::load("scenarios/paper.toml")?;
//! let run = simulate(&scen, &SimulateOptions::default())?;
//! assert_eq!(run.summary.figures.critical_loads_shed, 0);
//! # Ok(()) }
//! ```

pub mod error;
pub mod html;
pub mod mf4;
pub mod plots;
pub mod recorder;
pub mod report;
pub mod rig;
mod rig_checks;
pub mod run_report;
pub mod simulate;
pub mod summary;
pub mod supervisor;
pub mod sweep;
pub mod timing;
pub mod view;

pub use error::HarnessError;
