//! `aea`: the command line of the aea-hil rig.
//!
//! Exit status: 0 on success, 2 on bad input (one clear line on stderr:
//! file, field, what was expected), 1 on any other failure.

mod cmd;
mod error;

use clap::{Parser, Subcommand};

/// aea-hil: a hardware-in-the-loop rig for the EMS of an all-electric aircraft.
#[derive(Parser, Debug)]
#[command(name = "aea", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Worst-case bus load of the DBC's periodic traffic.
    Busload(cmd::busload::Args),
    /// The userspace CAN segment alone (a socketcand-protocol server).
    Hub(cmd::hub::Args),
    /// A whole HIL run: hub, plant and EMS as processes, recorder, report.
    Run(cmd::run::Args),
    /// The plant emulator as a process of the rig (leads the lock-step clock).
    Plant(cmd::plant::Args),
    /// The EMS firmware on a host board, as a process of the rig.
    Ems(cmd::ems::Args),
    /// Plant and firmware in one process, no transports (`--ems on|off`, `--solver fixed|ode23`).
    Simulate(cmd::simulate::Args),
    /// The plots and the one self-contained report.html of any run directory.
    Report(cmd::report::Args),
    /// A study: a grid and/or Latin hypercube over scenario keys, resumable, sharded
    /// (`--shard I/N`); `aea sweep merge DIR... --out DIR` joins shards.
    Sweep(cmd::sweep::Args),
    /// A candump log (`can.log`) as Vector BLF or ASC: `aea convert can.log --to blf --out can.blf`.
    Convert(cmd::convert::Args),
    /// The live view of a rig already running: a page for a browser (`--run-dir DIR` or
    /// `--shm NAME --can URL`, `--listen ADDR`).
    View(cmd::view::Args),
    /// The plant or the EMS as an FMI co-simulation FMU (`aea fmu export plant|ems
    /// --fmi 3|2 --out DIR`), and its variables (`aea fmu vars plant|ems`).
    Fmu(cmd::fmu::Args),
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap prints help/version to stdout with exit 0 and usage errors with exit 2.
            e.exit();
        }
    };
    let result = match cli.command {
        Command::Busload(args) => cmd::busload::run(&args),
        Command::Hub(args) => cmd::hub::run(&args),
        Command::Run(args) => cmd::run::run(&args),
        Command::Sweep(args) => cmd::sweep::run(&args),
        Command::Report(args) => cmd::report::run(&args),
        Command::Plant(args) => cmd::plant::run(&args),
        Command::Ems(args) => cmd::ems::run(&args),
        Command::Simulate(args) => cmd::simulate::run(&args),
        Command::Convert(args) => cmd::convert::run(&args),
        Command::View(args) => cmd::view::run(&args),
        Command::Fmu(args) => cmd::fmu::run(&args),
    };
    if let Err(e) = result {
        std::process::exit(e.report());
    }
}
