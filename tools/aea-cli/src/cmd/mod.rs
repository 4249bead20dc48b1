//! One module per subcommand.

pub mod busload;
pub mod convert;
pub mod ems;
pub mod fmu;
pub mod hub;
pub mod node;
pub mod plant;
pub mod report;
pub mod rt;
pub mod run;
pub mod simulate;
pub mod sweep;
pub mod view;
