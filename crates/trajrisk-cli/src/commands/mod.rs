//! One module per subcommand.

mod baseline;
mod demo;
mod prepare;
mod risk;

use crate::cli::Command;

/// Runs one subcommand.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Prepare(args) => prepare::run(&args),
        Command::Baseline(args) => baseline::run(&args),
        Command::Risk(args) => risk::run(&args),
        Command::Demo(args) => demo::run(&args),
    }
}
