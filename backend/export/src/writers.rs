//! The export formats as text: the canonical JSON, CSV, ROS 2 messages
//! (`nav_msgs/Path`, `trajectory_msgs/JointTrajectory`) and URScript.

use std::fmt::Write as _;

use crate::{Canonical, Format, Joints, PathSample};

/// The longest user text written into a comment of an exported file.
const MAX_COMMENT_CHARS: usize = 200;

/// User text (a session's name) as it may stand inside a one-line comment
/// of a robot program or a YAML file: control characters (a newline would
/// end the comment and start a statement), line and paragraph separators
/// and quotes escaped, at most [`MAX_COMMENT_CHARS`] characters.
pub fn comment_safe(text: &str) -> String {
    let mut out = String::new();
    for (i, c) in text.chars().enumerate() {
        if i == MAX_COMMENT_CHARS {
            out.push('…');
            break;
        }
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() || matches!(c, '\u{2028}' | '\u{2029}' | '\u{85}') => {
                out.extend(c.escape_unicode());
            }
            c => out.push(c),
        }
    }
    out
}

/// A joint name in a YAML flow list: as it is when it is a plain name
/// (letters, digits, `_ - . /`), else a double-quoted scalar, so that a name
/// from an uploaded URDF cannot close the list or start a key.
fn yaml_name(name: &str) -> String {
    let plain = !name.is_empty()
        && name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphanumeric() || c == '_')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'));
    if plain {
        name.to_owned()
    } else {
        serde_json::to_string(name).unwrap_or_default()
    }
}

/// Writes the export. `joints`: for the joint trajectory.
pub fn write(
    format: Format,
    c: &Canonical,
    blend_radius_m: f64,
    joints: Option<&Joints<'_>>,
) -> String {
    match format {
        Format::Json => serde_json::to_string_pretty(c).unwrap_or_default(),
        Format::Csv => csv(c),
        Format::Ros2Path => ros2_path(c),
        Format::Urscript => urscript(c, blend_radius_m, joints),
        Format::Ros2JointTrajectory => joints.map(|j| joint_trajectory(c, j)).unwrap_or_default(),
    }
}

/// Every point's tilt from the normal, where the export leaned the tool.
fn tilt_per_point(t: &crate::JointTiming) -> String {
    t.tilt
        .as_ref()
        .and_then(crate::TiltReport::per_point)
        .unwrap_or_default()
}

/// `trajectory_msgs/msg/JointTrajectory` (YAML, as `ros2 topic pub` takes it).
fn joint_trajectory(c: &Canonical, joints: &Joints<'_>) -> String {
    let timing = joints
        .timing
        .map(|t| format!("# {}\n{}", t.summary(), tilt_per_point(t)))
        .unwrap_or_default();
    let mut out = format!(
        "# trajectory_msgs/msg/JointTrajectory exported by silc (session {} \"{}\", accepted path v{})\n{timing}joint_names: [{}]\npoints:\n",
        c.about.session_id,
        comment_safe(&c.about.session_name),
        c.about.version,
        joints
            .names
            .iter()
            .map(|n| yaml_name(n))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for (s, q) in c.samples.iter().zip(joints.positions) {
        let t = s.t_s.unwrap_or(0.0);
        let sec = t.floor();
        let nanosec = ((t - sec) * 1e9).round() as u64;
        let list: Vec<String> = q.iter().map(f64::to_string).collect();
        let _ = writeln!(
            out,
            "- positions: [{}]\n  time_from_start: {{sec: {}, nanosec: {nanosec}}}",
            list.join(", "),
            sec as i64
        );
    }
    out
}

fn csv(c: &Canonical) -> String {
    let timed = c.samples.first().is_some_and(|s| s.t_s.is_some());
    let mut out = String::from(if timed {
        "t_s,s_m,x_m,y_m,z_m,speed_m_s\n"
    } else {
        "s_m,x_m,y_m,z_m\n"
    });
    for s in &c.samples {
        let [x, y, z] = s.position_m;
        if timed {
            let _ = writeln!(
                out,
                "{},{},{x},{y},{z},{}",
                s.t_s.unwrap_or(0.0),
                s.s_m,
                s.speed_m_s.unwrap_or(0.0)
            );
        } else {
            let _ = writeln!(out, "{},{x},{y},{z}", s.s_m);
        }
    }
    out
}

/// `nav_msgs/msg/Path` as `ros2 topic pub` takes it (YAML); poses with
/// their times when the path is timed, orientation identity.
fn ros2_path(c: &Canonical) -> String {
    let mut out = format!(
        "# nav_msgs/msg/Path exported by silc (session {} \"{}\", accepted path v{})\nheader:\n  frame_id: base_link\nposes:\n",
        c.about.session_id,
        comment_safe(&c.about.session_name),
        c.about.version
    );
    for s in &c.samples {
        let [x, y, z] = s.position_m;
        let t = s.t_s.unwrap_or(0.0);
        let sec = t.floor();
        let nanosec = ((t - sec) * 1e9).round() as u64;
        let _ = write!(
            out,
            "- header:\n    stamp: {{sec: {}, nanosec: {nanosec}}}\n    frame_id: base_link\n  pose:\n    position: {{x: {x}, y: {y}, z: {z}}}\n    orientation: {{x: 0.0, y: 0.0, z: 0.0, w: 1.0}}\n",
            sec as i64
        );
    }
    out
}

/// The joint speed and acceleration of the move to the first pose
/// (rad/s, rad/s²): slow enough for a person beside the arm.
const APPROACH_JOINT_SPEED: f64 = 0.25;
const APPROACH_JOINT_ACCELERATION: f64 = 0.5;
/// `movel`'s tool speed and acceleration when the export is not timed.
const MOVEL_SPEED_M_S: f64 = 0.1;
const MOVEL_ACCELERATION_M_S2: f64 = 0.5;
/// The most waypoints of an untimed `movel` program.
const MOVEL_WAYPOINTS: usize = 200;

/// A URScript program. It first moves the arm to the path's first pose
/// with a slow `movej`, then: a `servoj`-rate stream of poses when the path
/// is timed (one target per sample period, positions at full precision so
/// that their differences keep the limits), else `movel` through at most
/// 200 waypoints with blends that fit between them (each at most 0.4 of
/// the shorter neighbouring segment, none at the last).
///
/// With `joints` (the export named the arm: its URDF's solution, on the
/// branch the joint export takes) the program is that solution: the
/// `movej` goes to its first joint target, the stream is `servoj` of its
/// joint targets, and the `movel` waypoints are its poses
/// (`get_forward_kin`), so the controller cannot take another branch.
fn urscript(c: &Canonical, blend: f64, joints: Option<&Joints<'_>>) -> String {
    // The arm's solution, where the export named the arm: one joint target
    // per sample.
    let solved = joints.filter(|j| j.positions.len() == c.samples.len() && !j.positions.is_empty());
    let how = match solved {
        Some(j) => format!(
            "Joint targets (rad) of {}, solved for this arm on one branch; positions in metres in the robot's base frame.",
            comment_safe(&j.names.join(", "))
        ),
        None => {
            "Positions in metres in the robot's base frame; the tool keeps its start orientation."
                .to_owned()
        }
    };
    let timing = solved
        .and_then(|j| j.timing)
        .map(|t| format!("# {}\n{}", t.summary(), tilt_per_point(t)))
        .unwrap_or_default();
    let mut out = format!(
        "# URScript exported by silc: session {} \"{}\", accepted path v{}\n# {how}\n{timing}def silc_path():\n  start = get_actual_tcp_pose()\n",
        c.about.session_id,
        comment_safe(&c.about.session_name),
        c.about.version
    );
    let q = |i: usize| {
        let q = &solved.expect("joint targets").positions[i];
        format!(
            "[{}]",
            q.iter().map(f64::to_string).collect::<Vec<_>>().join(", ")
        )
    };
    // Sample `i`'s pose, and what a joint move to it is told.
    let pose = |i: usize| match solved {
        Some(_) => format!("get_forward_kin({})", q(i)),
        None => {
            let [x, y, z] = c.samples[i].position_m;
            format!("p[{x}, {y}, {z}, start[3], start[4], start[5]]")
        }
    };
    let target = |i: usize| match solved {
        Some(_) => q(i),
        None => format!("get_inverse_kin({})", pose(i)),
    };
    if !c.samples.is_empty() {
        let _ = writeln!(
            out,
            "  # to the first pose, slowly{}\n  movej({}, a={APPROACH_JOINT_ACCELERATION}, v={APPROACH_JOINT_SPEED})",
            if solved.is_some() {
                " (the joint target of the branch the joint export takes)"
            } else {
                ""
            },
            target(0)
        );
    }
    match (&c.limits, c.samples.first().and_then(|s| s.t_s)) {
        (Some(l), Some(_)) => {
            let _ = writeln!(
                out,
                "  # {} poses every {} s (servo stream)",
                c.samples.len(),
                l.sample_period_s
            );
            for i in 0..c.samples.len() {
                let _ = writeln!(
                    out,
                    "  servoj({}, t={}, lookahead_time=0.1, gain=300)",
                    target(i),
                    l.sample_period_s
                );
            }
        }
        _ => {
            let n = c.samples.len();
            let step = n.div_ceil(MOVEL_WAYPOINTS).max(1);
            let mut idx: Vec<usize> = (0..n).step_by(step).collect();
            if idx.last() != Some(&(n - 1)) {
                idx.push(n - 1);
            }
            let picked: Vec<&PathSample> = idx.iter().map(|&i| &c.samples[i]).collect();
            let gap = |i: usize, j: usize| {
                let (a, b) = (picked[i].position_m, picked[j].position_m);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            };
            let _ = writeln!(
                out,
                "  # movel through {} points, blend radius up to {blend} m",
                picked.len()
            );
            for (i, &sample) in idx.iter().enumerate() {
                // A blend may not reach past half of either segment it joins.
                let r = if i == 0 || i + 1 == picked.len() {
                    0.0
                } else {
                    blend.min(0.4 * gap(i - 1, i).min(gap(i, i + 1)))
                };
                let _ = writeln!(
                    out,
                    "  movel({}, a={MOVEL_ACCELERATION_M_S2}, v={MOVEL_SPEED_M_S}, r={r})",
                    pose(sample)
                );
            }
        }
    }
    out.push_str("end\nsilc_path()\n");
    out
}
