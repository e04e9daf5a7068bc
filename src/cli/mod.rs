//! The command line: one subcommand a module.

mod reproduce;
mod simulate;

use clap::{Parser, Subcommand};

/// Spatial iterative learning control for robot teaching.
#[derive(Debug, Parser)]
#[command(name = "silc", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate a scenario trial by trial and print the figures of each trial.
    Simulate(simulate::Args),
    /// Run every paper scenario with every method the paper compares; write
    /// CSV files, plots and a summary beside the paper's figures.
    Reproduce(reproduce::Args),
}

/// Runs the chosen subcommand.
///
/// # Errors
/// Whatever the subcommand reports; printed by `main`.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Reproduce(args) => reproduce::run(args),
    }
}
