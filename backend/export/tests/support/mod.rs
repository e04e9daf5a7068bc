//! What the export tests (and the export benchmark) share: the shipped
//! arms as the server's library gives them, a taught path, an export's
//! `About`.
#![allow(dead_code)]

use std::collections::BTreeMap;

use silc_export::{
    About, ArmNotes, ExportError, ExportRequest, NamedArm, POSITION_MARGIN_RAD, Rendered,
    StoredPath, render_with_progress,
};
use silc_learner::{Grid, PathSpec, Profile};

/// The repository's URDF library.
pub const URDF_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/");

/// A shipped arm's URDF.
pub fn urdf(name: &str) -> String {
    std::fs::read_to_string(format!("{URDF_DIR}{name}.urdf")).unwrap()
}

/// A shipped arm as the server's library names it: its URDF and what its
/// `NAME.arm.json` says.
pub fn library(name: &str) -> Result<NamedArm, ExportError> {
    let notes = std::fs::read_to_string(format!("{URDF_DIR}{name}.arm.json"))
        .ok()
        .map(|t| ArmNotes::parse(&t).unwrap());
    Ok(NamedArm::new(urdf(name), notes.as_ref()))
}

/// A taught path: 0.4 m with a 9 cm detour over an obstacle, from x = 0.5 m
/// (teach-one-obstacle's shape).
pub fn taught() -> StoredPath {
    let grid = Grid::new(0.4, 0.002).unwrap();
    StoredPath {
        path: PathSpec::line(&[0.5, 0.0], &[0.9, 0.0]),
        profiles: vec![Profile::from_fn(grid, |s| {
            0.09 * (std::f64::consts::PI * s / 0.4).sin().powi(2)
        })],
    }
}

/// An export's description of session 1's accepted path v1.
pub fn about(session_name: &str) -> About {
    About {
        session_id: 1,
        session_name: session_name.into(),
        accepted_path_id: 1,
        version: 1,
        scenario: serde_json::Value::Null,
    }
}

/// An arm's joints as the URDF and its notes give their limits: position
/// range (none for a continuous joint), velocity, acceleration.
pub struct ArmLimits {
    pub range: BTreeMap<String, Option<(f64, f64)>>,
    pub velocity: BTreeMap<String, f64>,
    pub acceleration: BTreeMap<String, f64>,
}

pub fn limits_of(name: &str) -> ArmLimits {
    let robot = urdf_rs::read_from_string(
        &std::fs::read_to_string(format!("{URDF_DIR}{name}.urdf")).unwrap(),
    )
    .unwrap();
    let notes = library(name).unwrap();
    let mut l = ArmLimits {
        range: BTreeMap::new(),
        velocity: BTreeMap::new(),
        acceleration: notes.acceleration.map(|(a, _)| a).unwrap_or_default(),
    };
    for j in &robot.joints {
        let range = match j.joint_type {
            urdf_rs::JointType::Revolute => Some((j.limit.lower, j.limit.upper)),
            _ => None,
        };
        l.range.insert(j.name.clone(), range);
        l.velocity.insert(j.name.clone(), j.limit.velocity);
    }
    l
}

/// The joint trajectory's names, and its points: time and positions.
pub fn points(yaml: &str) -> (Vec<String>, Vec<(f64, Vec<f64>)>) {
    let names_line = yaml
        .lines()
        .find(|l| l.starts_with("joint_names: ["))
        .unwrap();
    let names = names_line["joint_names: [".len()..names_line.len() - 1]
        .split(", ")
        .map(str::to_owned)
        .collect();
    let mut out = Vec::new();
    let mut lines = yaml.lines();
    while let Some(line) = lines.next() {
        let Some(rest) = line.strip_prefix("- positions: [") else {
            continue;
        };
        let q = rest
            .trim_end_matches(']')
            .split(", ")
            .map(|v| v.parse::<f64>().unwrap())
            .collect();
        let t = lines.next().unwrap();
        let sec: f64 = t
            .split("sec: ")
            .nth(1)
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        let nanosec: f64 = t
            .split("nanosec: ")
            .nth(1)
            .unwrap()
            .trim_end_matches('}')
            .parse()
            .unwrap();
        out.push((sec + nanosec * 1e-9, q));
    }
    (names, out)
}

/// Checks an exported joint trajectory against the arm's limits: timed,
/// at rest before and after, every joint within its velocity and
/// acceleration limit by finite differences, never within the margin of
/// a position limit. Returns the largest shares seen.
pub fn assert_within(arm: &str, yaml: &str, what: &str) -> (f64, f64) {
    let limits = limits_of(arm);
    let (names, pts) = points(yaml);
    assert!(pts.len() > 2, "{what}: {} points", pts.len());
    assert_eq!(pts[0].0, 0.0, "{what}");
    let dt = pts[1].0 - pts[0].0;
    assert!(dt > 0.0, "{what}: a joint trajectory is timed");
    for w in pts.windows(2) {
        assert!(((w[1].0 - w[0].0) - dt).abs() < 1e-6, "{what}: one period");
    }
    let n = pts.len();
    let at = |k: isize| &pts[k.clamp(0, n as isize - 1) as usize].1;
    let (mut peak_v, mut peak_a) = (0.0f64, 0.0f64);
    for (j, name) in names.iter().enumerate() {
        let vmax = limits.velocity[name];
        let amax = limits.acceleration.get(name).copied().unwrap_or(1.0);
        if let Some((lo, hi)) = limits.range[name] {
            for (k, (_, q)) in pts.iter().enumerate() {
                let margin = (q[j] - lo).min(hi - q[j]);
                assert!(
                    margin >= 0.99 * POSITION_MARGIN_RAD,
                    "{what}: {name} at {} rad, {margin:.2e} rad from its limits {lo}…{hi} (point {k})",
                    q[j]
                );
            }
        }
        for k in 0..n as isize {
            let v = (at(k + 1)[j] - at(k)[j]).abs() / dt;
            let a = (at(k + 1)[j] - 2.0 * at(k)[j] + at(k - 1)[j]).abs() / (dt * dt);
            assert!(
                v <= vmax * (1.0 + 1e-9),
                "{what}: {name} at {v} rad/s, limit {vmax} (point {k})"
            );
            assert!(
                a <= amax * (1.0 + 1e-9),
                "{what}: {name} at {a} rad/s², limit {amax} (point {k})"
            );
            peak_v = peak_v.max(v / vmax);
            peak_a = peak_a.max(a / amax);
        }
    }
    (peak_v, peak_a)
}

/// A joint trajectory of the taught path for a shipped arm placed `at`,
/// timed (0.25 m/s, 1 m/s², every 8 ms) or not.
pub fn request(arm: &str, at: [f64; 3], orientation: &str, timed: bool) -> ExportRequest {
    ExportRequest {
        format: "ros2-joint-trajectory".into(),
        urdf_name: Some(arm.into()),
        x_m: Some(at[0]),
        y_m: Some(at[1]),
        z_m: Some(at[2]),
        orientation: Some(orientation.into()),
        max_velocity_m_s: timed.then_some(0.25),
        max_acceleration_m_s2: timed.then_some(1.0),
        sample_period_s: timed.then_some(0.008),
        ..ExportRequest::default()
    }
}

/// The export of the taught path as `r` asks.
pub fn export(r: &ExportRequest) -> Result<Rendered, ExportError> {
    render_with_progress(
        r,
        taught(),
        about("limits"),
        library,
        &silc_export::Progress::default(),
    )
}
