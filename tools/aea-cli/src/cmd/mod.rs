//! One module per subcommand.

pub mod busload;
pub mod ems;
pub mod fmu;
pub mod hub;
pub mod node;
pub mod plant;
pub mod rt;
pub mod run;
pub mod simulate;
pub mod sweep;
