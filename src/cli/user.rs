//! `silc user`: the people who may use a station or a fleet, their roles,
//! passwords and tokens, in the server's database (`--db`, as `silc serve`
//! takes it: every server of a fleet sees them at once).

use std::io::{BufRead, IsTerminal};

use silc_server::accounts;
use silc_storage::{Address, Role, Storage};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The database: a SQLite file (a path or sqlite:PATH) or postgres://…
    #[arg(long, env = "SILC_DB", default_value = "./silc.db", global = true)]
    db: String,
    #[command(subcommand)]
    command: UserCommand,
}

#[derive(Debug, clap::Subcommand)]
enum UserCommand {
    /// Add a person: the password is asked on the terminal (twice, not
    /// shown), or read as one line from standard input.
    Add {
        name: String,
        /// viewer (reads), operator (also runs, stops, pushes, discards
        /// trials), engineer (also changes sessions and obstacles, accepts,
        /// exports, runs sweeps), admin (also registers robots).
        #[arg(long, value_parser = parse_role)]
        role: Role,
    },
    /// Every person: name, role, since when, disabled or not.
    List,
    /// A new password for a person (asked as for `add`); their logins end
    /// (their API tokens stay: revoke them apart).
    Passwd { name: String },
    /// A new role for a person.
    Role {
        name: String,
        #[arg(value_parser = parse_role)]
        role: Role,
    },
    /// Disable a person: their logins end and their tokens stop working at
    /// once, on every server.
    Disable { name: String },
    /// Enable a disabled person again (their tokens work again; their old
    /// logins stay ended).
    Enable { name: String },
    /// A new API token for a person's scripts, printed once (only its hash
    /// is kept): send it as `Authorization: Bearer …`.
    Token {
        name: String,
        /// What the token is for (shown by `tokens`).
        #[arg(long, default_value = "script")]
        label: String,
    },
    /// A person's tokens (never their secrets).
    Tokens { name: String },
    /// Revoke one of a person's tokens (refused from now on, everywhere).
    Revoke {
        name: String,
        /// The token's id, as `tokens` lists it.
        id: i64,
    },
}

fn parse_role(text: &str) -> Result<Role, String> {
    Role::parse(text).map_err(|e| e.to_string())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let address = Address::parse(&args.db).map_err(|e| anyhow::anyhow!("--db: {e}"))?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let db = Storage::connect(&address)
            .await
            .map_err(|e| anyhow::anyhow!("--db {}: {e}", address.redacted()))?;
        command(&db, args.command).await
    })
}

async fn command(db: &Storage, command: UserCommand) -> anyhow::Result<()> {
    match command {
        UserCommand::Add { name, role } => {
            accounts::check_name(&name).map_err(|e| anyhow::anyhow!("NAME: {e}"))?;
            let hash = accounts::hash_password(&password(&name)?)?;
            let u = db.add_user(&name, role, &hash).await?;
            eprintln!("added {} ({})", u.name, u.role);
        }
        UserCommand::List => {
            for u in db.users().await? {
                let state = u
                    .disabled_at
                    .map_or_else(String::new, |at| format!("  disabled {at}"));
                println!(
                    "{:<24} {:<9} since {}{state}",
                    u.name,
                    u.role.as_str(),
                    u.created_at
                );
            }
        }
        UserCommand::Passwd { name } => {
            db.user(&name).await?;
            let hash = accounts::hash_password(&password(&name)?)?;
            db.set_password(&name, &hash).await?;
            eprintln!("{name}'s password changed; their logins ended");
        }
        UserCommand::Role { name, role } => {
            let u = db.set_role(&name, role).await?;
            eprintln!("{} is now {}", u.name, u.role);
        }
        UserCommand::Disable { name } => {
            db.set_disabled(&name, true).await?;
            eprintln!("{name} disabled: their logins and tokens are refused from now on");
        }
        UserCommand::Enable { name } => {
            db.set_disabled(&name, false).await?;
            eprintln!("{name} enabled");
        }
        UserCommand::Token { name, label } => {
            if label.is_empty() || label.len() > 100 {
                anyhow::bail!("--label: 1 to 100 characters");
            }
            let secret = accounts::new_secret(accounts::TOKEN_PREFIX);
            let t = db
                .add_token(&name, &accounts::secret_hash(&secret), &label)
                .await?;
            eprintln!(
                "token {} for {name} ({label}); shown this once, keep it (revoke: silc user revoke {name} {}):",
                t.id, t.id
            );
            println!("{secret}");
        }
        UserCommand::Tokens { name } => {
            for t in db.tokens(&name).await? {
                let state = t
                    .revoked_at
                    .map_or_else(String::new, |at| format!("  revoked {at}"));
                println!("{:<6} {:<24} since {}{state}", t.id, t.label, t.created_at);
            }
        }
        UserCommand::Revoke { name, id } => {
            let before = db.tokens(&name).await?;
            let t = db.revoke_token(&name, id).await?;
            match before
                .iter()
                .find(|b| b.id == id)
                .and_then(|b| b.revoked_at.clone())
            {
                Some(at) => eprintln!("token {id} of {name} was revoked already, at {at}"),
                None => eprintln!(
                    "token {id} of {name} revoked at {}",
                    t.revoked_at.unwrap_or_default()
                ),
            }
        }
    }
    Ok(())
}

/// The password: asked twice on a terminal (not shown), or one line of
/// standard input.
fn password(name: &str) -> anyhow::Result<String> {
    if std::io::stdin().is_terminal() {
        let first = rpassword::prompt_password(format!("{name}'s password: "))?;
        let again = rpassword::prompt_password("again: ")?;
        if first != again {
            anyhow::bail!("the two passwords differ");
        }
        return Ok(first);
    }
    let mut line = String::new();
    std::io::stdin().lock().read_line(&mut line)?;
    let line = line.trim_end_matches(['\n', '\r']).to_owned();
    if line.is_empty() {
        anyhow::bail!("no password on standard input");
    }
    Ok(line)
}
