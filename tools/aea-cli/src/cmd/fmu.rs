//! `aea fmu export plant|ems --fmi 3|2 [--scenario FILE] --out DIR` and `aea fmu vars
//! plant|ems` (the variable table of `docs/fmi.md`); `aea_fmu` does the work.

use crate::error::CliError;
use aea_fmu::description::{FmiVersion, markdown_table};
use aea_fmu::export::{ExportOptions, FmuExportError, export, find_library};
use aea_fmu::vars::Fmu;
use std::path::PathBuf;

/// Which model.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmuArg {
    /// The plant emulator: commands in, measurements out.
    Plant,
    /// The EMS firmware with its CAN interfaces: measurements in, commands out.
    Ems,
}

impl From<FmuArg> for Fmu {
    fn from(a: FmuArg) -> Fmu {
        match a {
            FmuArg::Plant => Fmu::Plant,
            FmuArg::Ems => Fmu::Ems,
        }
    }
}

/// Arguments of `aea fmu`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    #[command(subcommand)]
    pub cmd: FmuCmd,
}

/// `aea fmu` subcommands.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum FmuCmd {
    /// Writes DIR/<modelIdentifier>.fmu, a co-simulation FMU.
    Export {
        /// The plant or the EMS.
        #[arg(value_enum)]
        which: FmuArg,
        /// FMI version: 3 (3.0) or 2 (2.0).
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
        fmi: u8,
        /// The scenario packed in resources/ (its values are the parameters' start values).
        #[arg(long, default_value = "scenarios/paper.toml")]
        scenario: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Prints the FMU's variables as the Markdown table of docs/fmi.md.
    Vars {
        /// The plant or the EMS.
        #[arg(value_enum)]
        which: FmuArg,
    },
}

/// Runs `aea fmu`.
pub fn run(args: &Args) -> Result<(), CliError> {
    match &args.cmd {
        FmuCmd::Vars { which } => {
            print!("{}", markdown_table((*which).into()));
            Ok(())
        }
        FmuCmd::Export {
            which,
            fmi,
            scenario,
            out,
        } => {
            let to_cli = |e: FmuExportError| match e {
                FmuExportError::Scenario(m) => CliError::bad_input(m),
                other => CliError::Failed(anyhow::anyhow!(other)),
            };
            let path = export(&ExportOptions {
                fmu: (*which).into(),
                fmi: if *fmi == 2 {
                    FmiVersion::V2
                } else {
                    FmiVersion::V3
                },
                scenario: scenario.clone(),
                out_dir: out.clone(),
                library: find_library().map_err(to_cli)?,
            })
            .map_err(to_cli)?;
            println!("{}", path.display());
            Ok(())
        }
    }
}
