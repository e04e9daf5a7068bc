//! The command line: one subcommand a module.

mod db;
mod export;
mod fonts;
mod franka;
mod progress;
mod reproduce;
mod robot_sim;
mod serve;
mod simulate;
mod sweep;
mod teach;
mod tune;
mod user;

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
    /// The app: teaching sessions on robots, kept in SQLite (or a fleet's
    /// PostgreSQL), behind a REST API and a live WebSocket.
    Serve(serve::Args),
    /// Simulate a scenario trial by trial and print the figures of each trial.
    Simulate(simulate::Args),
    /// Export an accepted path for another robot (json, csv, ros2-path,
    /// urscript), placed in its base frame and timed for its limits.
    Export(export::Args),
    /// Run every paper scenario with every method the paper compares; write
    /// CSV files, plots and a summary beside the paper's figures.
    Reproduce(reproduce::Args),
    /// Run trials on a robot through the adapter interface: the simulated
    /// robot, the two-link arm, or a real robot over the bridge.
    Teach(teach::Args),
    /// The simulated robot or arm as a separate process on the robot bridge.
    RobotSim(robot_sim::Args),
    /// The tuning lab: thousands of variants of a scenario at once (GPU or
    /// CPU); sweep.csv, the heat map sweep.png and a recommended λ.
    Sweep(sweep::Args),
    /// The learner's parameters for a robot as it responds (delay, lag,
    /// force sensor): tried on the simulator's model of it and on models
    /// 30 % off; the recommendation beside the scenario's own.
    Tune(tune::Args),
    /// The database: copy a station's history into the fleet's.
    Db(db::Args),
    /// The people who may use the server: accounts, roles, passwords and
    /// API tokens.
    User(user::Args),
    /// Print the server's OpenAPI document (what /api/v1/openapi.json
    /// serves), e.g. to generate a client; the UI's TypeScript types are
    /// generated from it.
    Openapi,
}

/// Runs the chosen subcommand.
///
/// # Errors
/// Whatever the subcommand reports; printed by `main`.
/// The log filter the command line asks for, if any.
pub fn log_level(cli: &Cli) -> Option<&str> {
    match &cli.command {
        Command::Serve(args) => args.log_level(),
        _ => None,
    }
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Serve(args) => serve::run(args),
        Command::Export(args) => export::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Reproduce(args) => reproduce::run(args),
        Command::Teach(args) => teach::run(args),
        Command::RobotSim(args) => robot_sim::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Tune(args) => tune::run(args),
        Command::Db(args) => db::run(args),
        Command::User(args) => user::run(args),
        Command::Openapi => {
            println!("{}", silc_server::openapi::document_json());
            Ok(())
        }
    }
}
