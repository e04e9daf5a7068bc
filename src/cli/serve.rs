//! `silc serve`: the app. Teaching sessions on robots, kept in SQLite,
//! behind the REST API and the live WebSocket.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use silc_server::{Server, ServerConfig};

use super::teach::parse_pace;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Where to listen. Anything but loopback needs --token.
    #[arg(long, env = "SILC_ADDR", default_value = "127.0.0.1:8080")]
    addr: SocketAddr,
    /// The database: a SQLite file (a path or sqlite:PATH; created and
    /// migrated at start) or a fleet's PostgreSQL (postgres://USER@HOST/DB;
    /// the database is created when missing).
    #[arg(long, env = "SILC_DB", default_value = "./silc.db")]
    db: String,
    /// How long a running trial waits for a database that does not answer
    /// (its samples kept in memory) before it is stopped, `storage
    /// unavailable` (s, 1 to 600).
    #[arg(long, env = "SILC_STORAGE_OUTAGE_S", default_value = "30")]
    storage_outage_s: f64,
    /// This station's teaching cell, in a fleet (one database, one server
    /// per cell): its robots are named CELL/sim, CELL/bridge-1, …
    #[arg(long, env = "SILC_CELL")]
    cell: Option<String>,
    /// Robots to register: sim (a simulated robot with the simulated
    /// teacher or surface of each session), arm (the two-link arm),
    /// bridge:LISTEN_ADDR (a real robot's driver connects there), or
    /// franka:HOST[:PORT] (a Franka arm's FCI, port 1337 by default).
    /// Repeat, or separate with commas.
    #[arg(
        long,
        env = "SILC_ROBOTS",
        value_delimiter = ',',
        default_value = "sim"
    )]
    robot: Vec<String>,
    /// Token required on every request of the API, reads and the live
    /// stream too (Authorization: Bearer TOKEN, or the UI's login), and as
    /// every bridge driver's HELLO key.
    #[arg(long, env = "SILC_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// How fast simulated robots run: 1 is real time, a factor, or max.
    #[arg(long, env = "SILC_SIM_TIME_SCALE", default_value = "1")]
    sim_time_scale: String,
    /// The built operator UI to serve at `/`.
    #[arg(long, env = "SILC_UI", default_value = "frontend/dist")]
    ui: PathBuf,
    /// Named URDFs for joint-space exports: every NAME.urdf here.
    #[arg(long, env = "SILC_URDF_DIR", default_value = "urdf")]
    urdf_dir: PathBuf,
    /// Log filter: error, warn, info, debug, trace (or a tracing filter).
    /// Also SILC_LOG.
    #[arg(long)]
    log_level: Option<String>,
    #[command(flatten)]
    franka: super::franka::FrankaArgs,
}

impl Args {
    /// The log filter asked for, if any.
    pub fn log_level(&self) -> Option<&str> {
        self.log_level.as_deref()
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let kinds = silc_server::kinds::registry(args.franka.options()?);
    let robots = args
        .robot
        .iter()
        .map(|r| {
            kinds
                .parse_cli(r)
                .map_err(|e| anyhow::anyhow!("--robot: {e}"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let pace = parse_pace(&args.sim_time_scale).context("--sim-time-scale")?;
    let db = silc_storage::Address::parse(&args.db).map_err(|e| anyhow::anyhow!("--db: {e}"))?;
    if !(1.0..=600.0).contains(&args.storage_outage_s) {
        anyhow::bail!(
            "--storage-outage-s: from 1 to 600 s, got {}",
            args.storage_outage_s
        );
    }
    if let Some(cell) = &args.cell
        && (cell.is_empty()
            || cell.len() > 64
            || !cell
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)))
    {
        anyhow::bail!("--cell: 1 to 64 letters, digits, '-', '_' or '.', got {cell:?}");
    }
    if args.token.as_deref().is_some_and(str::is_empty) {
        anyhow::bail!("--token: must not be empty");
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let server = Server::start(ServerConfig {
            addr: args.addr,
            db: db.clone(),
            cell: args.cell.clone(),
            storage_outage_bound: std::time::Duration::from_secs_f64(args.storage_outage_s),
            robots,
            token: args.token,
            pace,
            ui: Some(args.ui.clone()),
            urdf_dir: Some(args.urdf_dir.clone()),
            kinds,
        })
        .await?;
        eprintln!(
            "silc listening on http://{} (database {})",
            server.addr,
            db.redacted()
        );
        // Where each robot that has an address is reached (a bridge's
        // port 0 is chosen now): a driver is pointed at it.
        for r in server.state.storage.robots().await? {
            let address = server
                .state
                .robots
                .lock()
                .expect("robots lock")
                .get(&r.id)
                .and_then(|slot| slot.handle.address());
            if let Some(address) = address {
                eprintln!("robot {} ({}) at {address}", r.name, r.kind);
            }
        }
        // The arms are read from a folder relative to where silc runs:
        // said at once where it finds none.
        let arms = std::fs::read_dir(&args.urdf_dir).map_or(0, |entries| {
            entries
                .filter_map(Result::ok)
                .filter(|e| e.path().extension().is_some_and(|x| x == "urdf"))
                .count()
        });
        if arms == 0 {
            eprintln!(
                "note: {} holds no .urdf file: no arm to solve joint trajectories for (--urdf-dir)",
                args.urdf_dir.display()
            );
        }
        server
            .run(async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await?;
        Ok(())
    })
}
