//! `silc db copy`: a station's history into the fleet's database.

use silc_storage::{Address, Storage};

use super::progress::Bar;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: DbCommand,
}

#[derive(Debug, clap::Subcommand)]
enum DbCommand {
    /// Copy every session (robots by name, obstacles, trials with every
    /// sample, profiles, accepted paths, events, sweeps) from one database
    /// into another, each session once: run it again and only what is new
    /// is copied. The source is only read.
    Copy {
        /// The database to copy from: a SQLite file (a path or
        /// sqlite:PATH) or postgres://…
        #[arg(long)]
        from: String,
        /// The database to copy into (created and migrated when missing).
        #[arg(long)]
        to: String,
    },
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let DbCommand::Copy { from, to } = args.command;
    let from = Address::parse(&from).map_err(|e| anyhow::anyhow!("--from: {e}"))?;
    let to = Address::parse(&to).map_err(|e| anyhow::anyhow!("--to: {e}"))?;
    if from == to {
        anyhow::bail!("--to: the same database as --from");
    }
    if let Address::Sqlite(path) = &from
        && !path.exists()
    {
        anyhow::bail!("--from: {} does not exist", path.display());
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let source = Storage::connect(&from)
            .await
            .map_err(|e| anyhow::anyhow!("--from {}: {e}", from.redacted()))?;
        let target = Storage::connect(&to)
            .await
            .map_err(|e| anyhow::anyhow!("--to {}: {e}", to.redacted()))?;
        let bar = Bar::new(source.sessions().await?.len() as u64, "copying sessions");
        let report = source.copy_into(&target, |_, _| bar.inc(1)).await?;
        bar.finish();
        eprintln!(
            "copied {} session(s) ({} trial(s), {} sample(s)) from {} to {}; {} copied before, skipped; {} robot(s) created",
            report.sessions,
            report.trials,
            report.samples,
            from.redacted(),
            to.redacted(),
            report.skipped,
            report.robots_created
        );
        Ok(())
    })
}
