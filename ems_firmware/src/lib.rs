//! The Energy Management System (EMS) of the all-electric aircraft as `no_std`
//! firmware: inputs and time in, commands out. No allocation, no clock, no
//! panics, fixed-size state.
//!
//! Each [`Ems::step`] runs four stages (one module each):
//! `monitor` (health of each input group, filtered total power and rate,
//! overload), `shedding` (high-frequency action on the SSPCs of
//! channels 0-6), `ecs` (low-frequency action, the ECS mode command) and the
//! status. `docs/ems.md` describes the state machine, the parameters and the
//! invariants.
//!
//! ```
//! use ems_firmware::{Channel, Ems, EmsConfig, EmsInputs, InputHealth, SspcCardHealth};
//! # fn main() -> Result<(), ems_firmware::ConfigValidateError> {
//! let mut ems = Ems::new(EmsConfig::default())?;
//! let mut inputs = EmsInputs::default();
//! inputs.generator.available = true;
//! inputs.generator.health = InputHealth::Ok;
//! inputs.sspc_health = SspcCardHealth::all(InputHealth::Ok);
//! inputs.ecs.health = InputHealth::Ok;
//! inputs.ecs.min_mode_allowed = ems_firmware::EcsMode::Min;
//! for load in inputs.loads.iter_mut() {
//!     load.state = ems_firmware::SspcState::On;
//! }
//! inputs.generator.voltage_v = 270.0;
//! inputs.generator.current_a = 450.0; // 121.5 kW: overload
//! let mut now_us = 0;
//! let mut out = ems.step(now_us, &inputs);
//! for _ in 0..50 {
//!     now_us += 10_000;
//!     inputs.generator.sample_time_us = now_us;
//!     out = ems.step(now_us, &inputs);
//! }
//! assert!(out.status.overload);
//! assert!(out.status.shed_level > 0);
//! assert_eq!(out.supply_fraction(Channel::Fcs).get(), 1.0); // never reduced
//! # Ok(()) }
//! ```
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(
    missing_docs,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    clippy::arithmetic_side_effects,
    clippy::unreachable,
    clippy::panic_in_result_fn,
    clippy::unwrap_in_result,
    clippy::exit,
    clippy::mem_forget,
    clippy::std_instead_of_core,
    clippy::alloc_instead_of_core,
    clippy::float_cmp_const
)]
// `!(x > 0.0)` is how this crate says "not a positive number, NaN included".
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![cfg_attr(
    test,
    allow(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::arithmetic_side_effects,
        clippy::float_cmp_const
    )
)]

mod board;
mod channels;
mod config;
mod ecs;
mod ems;
mod events;
mod fmath;
mod inputs;
mod monitor;
mod outputs;
mod shedding;

pub use board::Board;
pub use channels::{
    CHANNEL_COUNT, Channel, ChannelClass, CriticalChannel, ECS_MODE_COUNT, EcsMode,
    SHEDDABLE_COUNT, SheddableChannel, SspcCard, SspcState, SupplyFraction,
};
pub use config::{
    ConfigValidateError, EmsConfig, LimitRule, MAX_HORIZON_US, PAPER_LIMIT_FRACTION,
    PredictiveConfig, PriorityOrder, SSPC_MIN_TOGGLE_US, Strategy,
};
pub use ems::Ems;
pub use events::{EVENT_LOG_CAPACITY, EmsEvent, EventKind};
pub use inputs::{
    EcsInputs, EmsInputs, GenerationCapability, GeneratorInputs, InputHealth, LoadMeasurement,
    SspcCardHealth,
};
pub use outputs::{EmsOutputs, EmsState, EmsStatus, GroupHealth, InputGroup, SupplyCommands};
