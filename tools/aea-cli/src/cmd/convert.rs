//! `aea convert`: a candump log (`can.log`) as Vector BLF or ASC (`aea_logfiles` does it;
//! this parses the arguments).

use crate::error::CliError;
use aea_logfiles::{ConvertError, LogFormat};
use std::path::PathBuf;

/// A CAN log format on the command line.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormatArg {
    /// candump `-l` text.
    Candump,
    /// Vector BLF (binary, zlib-compressed containers).
    Blf,
    /// Vector ASC (text).
    Asc,
}

impl From<FormatArg> for LogFormat {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Candump => LogFormat::Candump,
            FormatArg::Blf => LogFormat::Blf,
            FormatArg::Asc => LogFormat::Asc,
        }
    }
}

/// Arguments of `aea convert`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The candump `-l` log to read (a run's `can.log`).
    pub input: PathBuf,
    /// The format to write.
    #[arg(long, value_enum)]
    pub to: FormatArg,
    /// The file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `aea convert`.
pub fn run(args: &Args) -> Result<(), CliError> {
    let n = aea_logfiles::convert(&args.input, args.to.into(), &args.out).map_err(|e| match e {
        ConvertError::Read(e) => CliError::bad_input(e.to_string()),
        w @ ConvertError::Write { .. } => CliError::Failed(anyhow::anyhow!(w)),
    })?;
    println!("aea convert: {n} frames -> {}", args.out.display());
    Ok(())
}
