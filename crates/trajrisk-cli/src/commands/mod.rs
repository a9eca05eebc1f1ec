//! One module per subcommand.

mod assess;
mod baseline;
mod bench;
mod calibrate;
mod demo;
mod eval;
mod experiment;
mod prepare;
mod replay;
mod risk;
mod scenes;
mod screen;
mod train;

use crate::cli::Command;

/// Runs one subcommand.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Prepare(args) => prepare::run(&args),
        Command::Baseline(args) => baseline::run(&args),
        Command::Risk(args) => risk::run(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Scenes(args) => scenes::run(&args),
        Command::Experiment(args) => experiment::run(&args),
        Command::Assess(args) => assess::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Screen(args) => screen::run(&args),
    }
}
