//! `silc robot-sim`: the simulated robot or arm as a separate process that
//! speaks the robot bridge — the reference driver, and what the tests use.

use std::path::PathBuf;

use anyhow::bail;
use silc_robot::{DriverOptions, Lending, OpenEnv, drive};
use silc_sim::{Method, RunOptions};

use super::simulate::load_scenario;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The silc server's bridge address (`silc teach --robot bridge:ADDR`).
    #[arg(long)]
    connect: String,
    /// The world to simulate: a built-in scenario.
    #[arg(long, default_value = "teach-one-obstacle", conflicts_with = "config")]
    scenario: String,
    /// A scenario file in JSON or TOML instead.
    #[arg(long)]
    config: Option<PathBuf>,
    /// A simulated kind of robot: sim (the ideal closed loop) or arm (the
    /// two-link arm).
    #[arg(long, default_value = "sim")]
    robot: String,
    /// Control rate (Hz; default: the scenario's).
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Seed for the random parts of the simulation.
    #[arg(long)]
    seed: Option<u64>,
    /// Tick as soon as each reference arrives instead of in real time.
    #[arg(long)]
    lockstep: bool,
    /// Exit after this many trials.
    #[arg(long)]
    trials: Option<u32>,
    /// Print round-trip figures when done.
    #[arg(long)]
    stats: bool,
    /// The key to authenticate with: the server's token (also from
    /// `SILC_TOKEN`).
    #[arg(long, env = "SILC_TOKEN", hide_env_values = true)]
    key: Option<String>,
    /// Append what the driver sent and saw to this file, a line each
    /// (connect, trial start, every state's seq and time, trial end,
    /// close): what `scripts/soak.sh`'s checker compares with what the
    /// server stored.
    #[arg(long)]
    log: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let name = args.config.is_none().then_some(args.scenario.as_str());
    let scenario = load_scenario(name, args.config.as_deref())?;
    let options = RunOptions {
        rate_hz: args.rate_hz,
        seed: args.seed,
        ..RunOptions::default()
    };
    // The robot's side needs the world, not a controller.
    let prepared = scenario.prepare(Method::Silc, options)?;
    let driver = DriverOptions {
        real_time: !args.lockstep,
        max_trials: args.trials,
        key: args.key.unwrap_or_default(),
        log: args.log,
        ..DriverOptions::default()
    };
    let kinds = silc_server::kinds::registry(silc_franka::FrankaOptions::default());
    let kind = kinds
        .kind(&args.robot, "robot")
        .map_err(|e| anyhow::anyhow!("--robot: {e}"))?;
    if !kind.simulated() {
        bail!("--robot: {} is not a simulated robot", kind.name());
    }
    let document = serde_json::to_value(&prepared.config)?;
    let mut robot = kind
        .open("robot-sim", &serde_json::json!({}), &OpenEnv::default())
        .and_then(|handle| {
            handle.lend(&Lending {
                axes: prepared.axes,
                scenario: Some(&document),
                method: Method::Silc.name(),
                hand: None,
            })
        })
        .map_err(|e| anyhow::anyhow!("--robot: {e}"))?;
    let report = drive(&mut robot, args.connect.as_str(), driver)?;
    if args.stats {
        let q = |p| report.round_trip_quantile(p).unwrap_or(0);
        eprintln!(
            "trials {}  ticks {}  round trip p50 {} µs  p99 {} µs  max {} µs  missed {}  holds {}",
            report.trials,
            report.ticks,
            q(0.5),
            q(0.99),
            q(1.0),
            report.missed,
            report.holds
        );
    }
    Ok(())
}
