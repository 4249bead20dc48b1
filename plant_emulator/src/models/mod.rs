//! The models of the on-board systems, one module each. Every model offers its
//! continuous derivatives (shared by the fixed-step engine, the ode23
//! reference and the trim) and its outputs; discrete logic (sequencers, mode
//! acceptance, SSPC protection) is called by the engine at frame boundaries.

pub mod cabin;
pub mod ecs;
pub mod ema;
pub mod epgs;
pub mod ips;
pub mod other;
pub mod sspc;
