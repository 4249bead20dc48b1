//! One module per subcommand.

pub mod busload;
pub mod hub;
