//! Reduced Level 1 / Level 2 models of the all-electric aircraft's on-board
//! systems (paper, sections 2-3), the mission profile and the multi-rate
//! fixed-step engine of the aea-hil rig.
//!
//! - [`ports`]: what the EMS commands ([`ports::Commands`]), what the sensors give
//!   ([`ports::Measurements`]), and the [`ports::Controller`] trait.
//! - [`scenario`], [`mission`]: scenario TOML and mission CSV.
//! - [`models`]: one module per system.
//! - [`engine`]: [`engine::Plant`], the frame scheduler, the trim.
//! - [`ode23`]: the paper's variable-step reference solver.
//! - [`record`]: the one trace schema and the one accumulator of the test phase.
//! - [`run`]: whole runs in one process.
//! - [`external`]: slots for co-simulation units (FMUs) of a scenario's `[[fmu]]` blocks.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use plant_emulator::{ports::NoEms, run::{RunOptions, run_scenario}, scenario::Scenario};
//! let scen = Scenario::load("scenarios/paper.toml")?;
//! let res = run_scenario(&scen, &mut NoEms, &RunOptions::default())?;
//! println!("peak {:.1} kW", res.figures.peak_power_kw);
//! # Ok(()) }
//! ```

// Numerical code indexes several arrays by the same state index: ranges read clearer there.
#![allow(clippy::needless_range_loop)]

pub mod engine;
pub mod events;
pub mod external;
pub mod mission;
pub mod models;
pub mod ode23;
pub mod ports;
pub mod record;
pub mod run;
pub mod scenario;
