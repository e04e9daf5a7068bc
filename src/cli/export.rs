//! `silc export`: an accepted path for another robot, from the database.

use std::path::PathBuf;

use anyhow::Context;
use silc_export::{About, ExportRequest, StoredPath};
use silc_storage::Storage;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The database of `silc serve`: its SQLite file, or the fleet's
    /// postgres://… URL.
    #[arg(long, env = "SILC_DB", default_value = "./silc.db")]
    db: String,
    /// The accepted path's id (`GET /api/v1/sessions/{id}/accepted-paths`).
    #[arg(long, required_unless_present = "session", conflicts_with = "session")]
    accepted_path: Option<i64>,
    /// With --format mcap or rosbag2: the session whose trials to record (all of them,
    /// or --trial's).
    #[arg(long)]
    session: Option<i64>,
    /// With --session: only this trial.
    #[arg(long, requires = "session")]
    trial: Option<i64>,
    /// json, csv, ros2-path, urscript or ros2-joint-trajectory (joint
    /// angles: the built-in two-link arm's, or an arm's from --urdf) for an
    /// accepted path; mcap (Foxglove, rerun) or rosbag2 (ros2 bag play; a
    /// folder at --out, else a tar of it) for a session's trials.
    #[arg(long, default_value = "json")]
    format: String,
    /// Time the path for the target: all three together.
    #[arg(long)]
    max_velocity_m_s: Option<f64>,
    #[arg(long)]
    max_acceleration_m_s2: Option<f64>,
    #[arg(long)]
    sample_period_s: Option<f64>,
    /// With the three above: limit the jerk too.
    #[arg(long)]
    max_jerk_m_s3: Option<f64>,
    /// The target's base frame: translation (m) and roll, pitch, yaw (rad).
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true)]
    translation_m: Option<Vec<f64>>,
    #[arg(long, num_args = 3, value_names = ["ROLL", "PITCH", "YAW"], allow_negative_numbers = true)]
    rotation_rpy_rad: Option<Vec<f64>>,
    /// URScript's movel blend radius (m).
    #[arg(long)]
    blend_radius_m: Option<f64>,
    /// The target's reach, `xmin,ymin,zmin,xmax,ymax,zmax` (m): points
    /// outside are reported.
    #[arg(long, allow_hyphen_values = true)]
    reach_m: Option<String>,
    /// For ros2-joint-trajectory on another arm: its URDF file, or the name
    /// of one in --urdf-dir (default: the built-in two-link arm).
    #[arg(long, conflicts_with = "urdf_name")]
    urdf: Option<PathBuf>,
    /// The name of a URDF in --urdf-dir (NAME.urdf).
    #[arg(long)]
    urdf_name: Option<String>,
    /// Where --urdf-name looks (NAME.urdf).
    #[arg(long, default_value = "urdf")]
    urdf_dir: PathBuf,
    /// Where the URDF's chain ends: any joint or link (default: the tool
    /// frame — tool0, a TCP, a flange — else the last movable joint).
    #[arg(long)]
    end_joint: Option<String>,
    /// How the tool is turned along the path: fixed (default: as at the
    /// first point), normal (into the path's normal: surface work) or free
    /// (position only).
    #[arg(long, value_parser = ["fixed", "normal", "free"])]
    orientation: Option<String>,
    /// Where the arm is now: one angle per movable joint of the chain
    /// (rad, comma-separated); the solve starts there first.
    #[arg(long, allow_hyphen_values = true)]
    start_rad: Option<String>,
    /// For a joint trajectory: every joint's acceleration limit (rad/s²),
    /// one for all or one per joint, comma-separated (default: the arm's
    /// datasheet in --urdf-dir's NAME.arm.json, else 1 rad/s²).
    #[arg(long)]
    max_joint_acceleration_rad_s2: Option<String>,
    /// For a timed joint trajectory: the slowest the tool may be made (m/s)
    /// where a joint's limit asks for slowing; below it the export is
    /// refused.
    #[arg(long)]
    min_velocity_m_s: Option<f64>,
    /// With --orientation normal, on an arm solved in closed form (the UR
    /// family, the Panda): how far the tool may tilt from the normal (deg)
    /// where the exact pose is out of reach or past a limit.
    #[arg(long)]
    tilt_tolerance_deg: Option<f64>,
    /// Write here instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let db = silc_storage::Address::parse(&args.db).map_err(|e| anyhow::anyhow!("--db: {e}"))?;
    if let silc_storage::Address::Sqlite(path) = &db
        && !path.exists()
    {
        anyhow::bail!("--db: {} does not exist", path.display());
    }
    let accepted_path = match (args.accepted_path, args.session, args.format.as_str()) {
        (None, Some(session), "mcap" | "rosbag2") => return record(&args, session),
        (_, Some(_), other) => {
            anyhow::bail!("--format: {other:?}; a session's trials are written as mcap or rosbag2")
        }
        (Some(_), None, "mcap" | "rosbag2") => {
            anyhow::bail!("--format mcap and rosbag2 record a session's trials: give --session")
        }
        (Some(id), None, _) => id,
        (None, None, _) => {
            anyhow::bail!("give --accepted-path (or --session with --format mcap or rosbag2)")
        }
    };
    let t = args.translation_m.unwrap_or_else(|| vec![0.0; 3]);
    let r = args.rotation_rpy_rad.unwrap_or_else(|| vec![0.0; 3]);
    let q = ExportRequest {
        format: args.format,
        max_velocity_m_s: args.max_velocity_m_s,
        max_acceleration_m_s2: args.max_acceleration_m_s2,
        sample_period_s: args.sample_period_s,
        max_jerk_m_s3: args.max_jerk_m_s3,
        x_m: Some(t[0]),
        y_m: Some(t[1]),
        z_m: Some(t[2]),
        roll_rad: Some(r[0]),
        pitch_rad: Some(r[1]),
        yaw_rad: Some(r[2]),
        blend_radius_m: args.blend_radius_m,
        reach_m: args.reach_m,
        // `--urdf` is a file, or the name of one in --urdf-dir.
        urdf: match &args.urdf {
            Some(p) if p.is_file() || p.components().count() > 1 => Some(
                std::fs::read_to_string(p)
                    .with_context(|| format!("--urdf: reading {}", p.display()))?,
            ),
            _ => None,
        },
        urdf_name: args.urdf_name.or_else(|| {
            args.urdf
                .as_ref()
                .filter(|p| !p.is_file() && p.components().count() == 1)
                .map(|p| p.display().to_string())
        }),
        end_joint: args.end_joint.clone(),
        orientation: args.orientation.clone(),
        start_rad: args.start_rad.clone(),
        max_joint_acceleration_rad_s2: args.max_joint_acceleration_rad_s2.clone(),
        min_velocity_m_s: args.min_velocity_m_s,
        tilt_tolerance_deg: args.tilt_tolerance_deg,
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let (a, session) = runtime.block_on(async {
        let storage = Storage::connect(&database(&args.db)?).await?;
        let a = storage.accepted_path(accepted_path).await?;
        let session = storage.session(a.session_id).await?;
        let scenario = silc_server::model::stored_document(&storage, &session)
            .await
            .map_err(|e| anyhow::anyhow!("session {}: {}", session.id, e.message))?;
        anyhow::Ok((a, (session, scenario)))
    })?;
    let (session, scenario) = session;
    let stored: StoredPath = serde_json::from_value(a.path)
        .with_context(|| format!("accepted path {}: stored path unreadable", a.id))?;
    let about = About {
        session_id: session.id,
        session_name: session.name.clone(),
        accepted_path_id: a.id,
        version: a.version,
        scenario,
    };
    let urdfs = silc_server::urdf::UrdfLibrary::new(Some(args.urdf_dir.clone()));
    let progress = silc_export::Progress::default();
    let rendered = super::progress::follow(
        "export",
        || progress.fraction(),
        || urdfs.render(&q, stored, about, &progress),
    )
    .map_err(|e| match &e {
        silc_export::ExportError::Invalid { field, message } => {
            anyhow::anyhow!("{}: {}", flag(field), in_flags(message))
        }
        silc_export::ExportError::OutOfReach { .. }
        | silc_export::ExportError::Unreachable { .. } => {
            let text = e.to_string();
            anyhow::anyhow!(
                "--translation-m/--rotation-rpy-rad: {}",
                text.trim_start_matches("frame: ")
            )
        }
    })?;
    let [x0, y0, z0, x1, y1, z1] = rendered.bounds_m;
    eprintln!(
        "the path lies in x {x0:.3}…{x1:.3}, y {y0:.3}…{y1:.3}, z {z0:.3}…{z1:.3} m of the target frame"
    );
    if let Some(t) = &rendered.joint_timing {
        eprintln!("{}", t.summary());
    }
    let text = rendered.text;
    match &args.out {
        Some(p) => std::fs::write(p, text).with_context(|| format!("writing {}", p.display()))?,
        None => print!("{text}"),
    }
    Ok(())
}

/// The flag of `silc export` that sets an export field (the API's name).
fn flag(field: &str) -> String {
    let base = field.split(['.', '[']).next().unwrap_or(field);
    match base {
        "x_m" | "y_m" | "z_m" => "--translation-m".into(),
        "roll_rad" | "pitch_rad" | "yaw_rad" => "--rotation-rpy-rad".into(),
        "frame" => "--translation-m/--rotation-rpy-rad".into(),
        "urdf_name" => "--urdf".into(),
        other => format!("--{}", other.replace('_', "-")),
    }
}

/// `text` with the API's field names said as this command's flags.
fn in_flags(text: &str) -> String {
    const FIELDS: [&str; 14] = [
        "start_rad",
        "tilt_tolerance_deg",
        "max_joint_acceleration_rad_s2",
        "min_velocity_m_s",
        "max_velocity_m_s",
        "max_acceleration_m_s2",
        "sample_period_s",
        "max_jerk_m_s3",
        "blend_radius_m",
        "urdf_name",
        "end_joint",
        "reach_m",
        "x_m",
        "roll_rad",
    ];
    FIELDS
        .iter()
        .fold(text.to_owned(), |t, f| t.replace(f, &flag(f)))
}

/// `--format mcap` or `rosbag2`: session `id`'s trials (or `--trial`'s)
/// as a recording; a rosbag2 bag is written as its folder at `--out`, or
/// as a tar of it to stdout.
fn record(args: &Args, id: i64) -> anyhow::Result<()> {
    let format = silc_server::recordings::RecordingFormat::parse(&args.format)
        .map_err(|e| anyhow::anyhow!("--format: {}", e.message))?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let stem = match args.trial {
        Some(n) => format!("silc-session{id}-trial{n}"),
        None => format!("silc-session{id}"),
    };
    let collected = runtime.block_on(async {
        let storage = Storage::connect(&database(&args.db)?).await?;
        silc_server::recordings::recording(&storage, id, args.trial)
            .await
            .map_err(|e| anyhow::anyhow!("{}", in_flags(&e.message)))
    })?;
    let failed = |e: silc_server::error::ApiError| anyhow::anyhow!("{}", e.message);
    match (format, &args.out) {
        (silc_server::recordings::RecordingFormat::Rosbag2, Some(dir)) => {
            let bag = collected
                .written(|r| silc_export::rosbag::write_rosbag2(r, &stem))
                .map_err(failed)?;
            if dir.exists() {
                anyhow::bail!(
                    "--out: {} exists; a bag is written as a new folder",
                    dir.display()
                );
            }
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            std::fs::write(dir.join("metadata.yaml"), &bag.metadata_yaml)?;
            std::fs::write(dir.join(&bag.mcap_name), &bag.mcap)?;
            eprintln!("{}: a rosbag2 folder ({})", dir.display(), bag.mcap_name);
        }
        (_, out) => {
            let bytes = collected.encode(format, &stem).map_err(failed)?;
            match out {
                Some(p) => {
                    std::fs::write(p, bytes).with_context(|| format!("writing {}", p.display()))?;
                }
                None => {
                    use std::io::Write as _;
                    std::io::stdout().write_all(&bytes)?;
                }
            }
        }
    }
    Ok(())
}

/// `--db` as an address (checked once in `run`).
fn database(text: &str) -> anyhow::Result<silc_storage::Address> {
    silc_storage::Address::parse(text).map_err(|e| anyhow::anyhow!("--db: {e}"))
}
