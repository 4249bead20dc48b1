//! One module per subcommand.

pub mod busload;
