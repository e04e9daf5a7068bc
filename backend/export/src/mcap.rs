//! Trials as MCAP, the recording format of `ros2 bag` and of Foxglove and
//! rerun: one channel per stream, Protobuf schemas those viewers decode —
//! Foxglove's well-known ones where one fits, messages of our own for the
//! plot fields.
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/silc/state` | `SilcState` (ours) | every sample: `trial`, `t_s`, `s_m`, `speed_m_s`, `x_m`, `x2_m`, `v_m_s`, `v2_m_s`, `f_n`, `f2_n`, `reference_m`, `reference2_m`, `ef_n`, `ef2_n` (the force error as the learner acted on it) |
//! | `/silc/robot` | `foxglove.PoseInFrame` | the robot's point in 3-D, every sample |
//! | `/silc/profile` | `SilcProfile` (ours) | the learned offsets after each trial, per grid node |
//! | `/silc/scene` | `foxglove.SceneUpdate` | the nominal, initial, learned and accepted paths, the obstacles |
//! | `/silc/events` | `foxglove.Log` | the session's events (created, parameters, reset, accepted, …) and each trial's end |
//!
//! Log times are the trial's robot clock from the trial's start (`t_s`),
//! placed at the trial's start time; `s_m` is a field, so Foxglove's XY
//! plot draws force against `s`.

use std::io::Cursor;

use foxglove::schemas::{
    Color, CubePrimitive, CylinderPrimitive, LinePrimitive, Log, Point3, Pose, PoseInFrame,
    Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector3, line_primitive, log,
};
use foxglove::{Context, McapWriter};
use silc_learner::{NominalPath, PathSpec, Profile, TrialSample};

use crate::ExportError;

/// One sample of a trial, as the plots read it.
#[derive(Debug, Clone, Copy, PartialEq, foxglove::Encode)]
pub struct SilcState {
    pub trial: u32,
    pub t_s: f64,
    pub s_m: f64,
    pub speed_m_s: f64,
    pub x_m: f64,
    pub x2_m: f64,
    pub v_m_s: f64,
    pub v2_m_s: f64,
    pub f_n: f64,
    pub f2_n: f64,
    pub reference_m: f64,
    pub reference2_m: f64,
    /// The force error as the learner acted on it (after its tare and
    /// dead band); NaN where it was not recorded.
    pub ef_n: f64,
    pub ef2_n: f64,
}

impl SilcState {
    fn of(trial: u32, s: &TrialSample) -> Self {
        Self {
            trial,
            t_s: s.t_s,
            s_m: s.s_m,
            speed_m_s: s.speed_m_s,
            x_m: s.position_m[0],
            x2_m: s.position_m[1],
            v_m_s: s.velocity_m_s[0],
            v2_m_s: s.velocity_m_s[1],
            f_n: s.force_n[0],
            f2_n: s.force_n[1],
            reference_m: s.reference_m[0],
            reference2_m: s.reference_m[1],
            ef_n: s.force_error_n[0],
            ef2_n: s.force_error_n[1],
        }
    }
}

/// The learned offsets after a trial, node by node.
#[derive(Debug, Clone, PartialEq, foxglove::Encode)]
pub struct SilcProfile {
    pub trial: u32,
    pub s_m: Vec<f64>,
    pub offset_m: Vec<f64>,
    /// The second normal's (3-D paths); empty in 2-D.
    pub offset2_m: Vec<f64>,
}

/// A solid in the scene (an obstacle), in the session's frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Solid {
    Box {
        center_m: [f64; 3],
        size_m: [f64; 3],
    },
    Cylinder {
        center_m: [f64; 3],
        radius_m: f64,
    },
}

/// One trial to record.
#[derive(Debug, Clone)]
pub struct TrialRecord<'a> {
    pub number: u32,
    /// When it started (ns since the Unix epoch).
    pub started_unix_ns: u64,
    /// `completed`, `aborted: …`, … (said in its end event).
    pub outcome: String,
    pub samples: &'a [TrialSample],
    /// The learned offsets after it, per normal axis.
    pub profile: Option<&'a [Profile]>,
}

/// A session event.
#[derive(Debug, Clone)]
pub struct EventRecord {
    pub unix_ns: u64,
    pub text: String,
}

/// What a recording holds.
#[derive(Debug, Clone)]
pub struct Recording<'a> {
    pub session_id: i64,
    pub session_name: &'a str,
    pub path: &'a PathSpec,
    /// The initial offsets per normal axis, if any.
    pub initial: Option<Vec<Profile>>,
    /// Accepted paths: version and offsets.
    pub accepted: Vec<(i64, Vec<Profile>)>,
    pub obstacles: Vec<Solid>,
    pub trials: Vec<TrialRecord<'a>>,
    pub events: Vec<EventRecord>,
}

/// The frame every pose and scene entity is in.
pub const FRAME: &str = "silc";

/// Writes `r` as an MCAP file.
///
/// # Errors
/// A path that cannot be built; the writer failing.
pub fn write_mcap(r: &Recording<'_>) -> Result<Vec<u8>, ExportError> {
    let path = NominalPath::new(r.path)
        .map_err(|e| ExportError::invalid(e.field().to_owned(), e.to_string()))?;
    let fail = |e: foxglove::FoxgloveError| ExportError::invalid("mcap", e.to_string());
    let ctx = Context::new();
    let writer = McapWriter::new()
        .context(&ctx)
        .create(Cursor::new(Vec::new()))
        .map_err(fail)?;
    let state = ctx.channel_builder("/silc/state").build::<SilcState>();
    let robot = ctx.channel_builder("/silc/robot").build::<PoseInFrame>();
    let profile = ctx.channel_builder("/silc/profile").build::<SilcProfile>();
    let scene = ctx.channel_builder("/silc/scene").build::<SceneUpdate>();
    let events = ctx.channel_builder("/silc/events").build::<Log>();

    let start = r
        .trials
        .iter()
        .map(|t| t.started_unix_ns)
        .chain(r.events.iter().map(|e| e.unix_ns))
        .min()
        .unwrap_or(0);
    let mut fixed = vec![line_entity(
        "nominal",
        &path,
        None,
        [0.6, 0.6, 0.6, 1.0],
        start,
    )];
    if let Some(initial) = &r.initial {
        fixed.push(line_entity(
            "initial",
            &path,
            Some(initial),
            [0.3, 0.5, 0.9, 1.0],
            start,
        ));
    }
    for (version, offsets) in &r.accepted {
        fixed.push(line_entity(
            &format!("accepted-v{version}"),
            &path,
            Some(offsets),
            [0.1, 0.7, 0.2, 1.0],
            start,
        ));
    }
    fixed.extend(
        r.obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| solid_entity(i, o, start)),
    );
    scene.log_with_time(
        &SceneUpdate {
            deletions: Vec::new(),
            entities: fixed,
        },
        start,
    );
    for e in &r.events {
        events.log_with_time(
            &log_message(e.unix_ns, &e.text, log::Level::Info),
            e.unix_ns,
        );
    }
    for t in &r.trials {
        let at = |t_s: f64| t.started_unix_ns + (t_s.max(0.0) * 1e9).round() as u64;
        for s in t.samples {
            let when = at(s.t_s);
            state.log_with_time(&SilcState::of(t.number, s), when);
            let p = path.to_cartesian(s.s_m, &s.position_m[..path.normal_axes()]);
            robot.log_with_time(
                &PoseInFrame {
                    timestamp: Some(timestamp(when)),
                    frame_id: FRAME.into(),
                    pose: Some(pose([p.x, p.y, p.z])),
                },
                when,
            );
        }
        let end = at(t.samples.last().map_or(0.0, |s| s.t_s));
        if let Some(learned) = t.profile {
            profile.log_with_time(&profile_message(t.number, learned), end);
            scene.log_with_time(
                &SceneUpdate {
                    deletions: Vec::new(),
                    entities: vec![line_entity(
                        "learned",
                        &path,
                        Some(learned),
                        [0.95, 0.5, 0.1, 1.0],
                        end,
                    )],
                },
                end,
            );
        }
        events.log_with_time(
            &log_message(
                end,
                &format!("trial {}: {}", t.number, t.outcome),
                log::Level::Info,
            ),
            end,
        );
    }
    let cursor = writer.close().map_err(fail)?;
    Ok(cursor.into_inner())
}

fn timestamp(unix_ns: u64) -> Timestamp {
    let sec = u32::try_from(unix_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (unix_ns % 1_000_000_000) as u32)
}

fn pose(p: [f64; 3]) -> Pose {
    Pose {
        position: Some(Vector3 {
            x: p[0],
            y: p[1],
            z: p[2],
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

fn color([r, g, b, a]: [f64; 4]) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn entity(id: &str, unix_ns: u64) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(unix_ns)),
        frame_id: FRAME.into(),
        id: id.into(),
        ..SceneEntity::default()
    }
}

/// The path with `offsets` (none: the nominal path) as a line strip.
fn line_entity(
    id: &str,
    path: &NominalPath,
    offsets: Option<&[Profile]>,
    rgba: [f64; 4],
    unix_ns: u64,
) -> SceneEntity {
    let n = ((path.length() / 1e-3).ceil() as usize).clamp(2, 2001);
    let points = (0..n)
        .map(|i| {
            let s = path.length() * i as f64 / (n - 1) as f64;
            let o: Vec<f64> = match offsets {
                Some(p) => p.iter().map(|p| p.at(s)).collect(),
                None => vec![0.0; path.normal_axes()],
            };
            let c = path.to_cartesian(s, &o);
            Point3 {
                x: c.x,
                y: c.y,
                z: c.z,
            }
        })
        .collect();
    SceneEntity {
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: Some(pose([0.0; 3])),
            thickness: 0.003,
            scale_invariant: false,
            points,
            color: color(rgba),
            colors: Vec::new(),
            indices: Vec::new(),
        }],
        ..entity(id, unix_ns)
    }
}

fn solid_entity(i: usize, solid: &Solid, unix_ns: u64) -> SceneEntity {
    let grey = color([0.5, 0.5, 0.55, 0.6]);
    let id = format!("obstacle-{}", i + 1);
    match solid {
        Solid::Box { center_m, size_m } => SceneEntity {
            cubes: vec![CubePrimitive {
                pose: Some(pose(*center_m)),
                size: Some(Vector3 {
                    x: size_m[0],
                    y: size_m[1],
                    z: size_m[2],
                }),
                color: grey,
            }],
            ..entity(&id, unix_ns)
        },
        Solid::Cylinder { center_m, radius_m } => SceneEntity {
            cylinders: vec![CylinderPrimitive {
                pose: Some(pose(*center_m)),
                size: Some(Vector3 {
                    x: 2.0 * radius_m,
                    y: 2.0 * radius_m,
                    z: 0.02,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: grey,
            }],
            ..entity(&id, unix_ns)
        },
    }
}

fn profile_message(trial: u32, offsets: &[Profile]) -> SilcProfile {
    let grid = offsets.first().map(|p| *p.grid());
    SilcProfile {
        trial,
        s_m: grid
            .map(|g| g.node_positions().collect())
            .unwrap_or_default(),
        offset_m: offsets
            .first()
            .map(|p| p.values().to_vec())
            .unwrap_or_default(),
        offset2_m: offsets
            .get(1)
            .map(|p| p.values().to_vec())
            .unwrap_or_default(),
    }
}

fn log_message(unix_ns: u64, text: &str, level: log::Level) -> Log {
    Log {
        timestamp: Some(timestamp(unix_ns)),
        level: level as i32,
        message: text.into(),
        name: "silc".into(),
        file: String::new(),
        line: 0,
    }
}
