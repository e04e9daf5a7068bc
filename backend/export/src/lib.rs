//! Accepted paths for other robots: the path as Cartesian samples, placed in
//! the target robot's base frame, timed for its limits, and written in the
//! export formats. Pure: numbers in, text out.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use silc_learner::{NominalPath, PathSpec, Profile};
use std::fmt::Write as _;

mod timing;
pub use timing::time_path;

/// The canonical JSON's format version.
pub const FORMAT_VERSION: u32 = 1;

/// Why an export cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    #[error("{count} point(s) outside the target's workspace, the first at s = {first_s_m:.4} m")]
    OutOfReach { count: usize, first_s_m: f64 },
}

impl ExportError {
    fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The field at fault, if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. } => Some(field),
            Self::OutOfReach { .. } => Some("frame"),
        }
    }
}

/// A format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    Json,
    Csv,
    Ros2Path,
    Urscript,
    /// `trajectory_msgs/msg/JointTrajectory` for the built-in two-link arm.
    Ros2JointTrajectory,
}

impl Format {
    pub const NAMES: [&str; 5] = [
        "json",
        "csv",
        "ros2-path",
        "urscript",
        "ros2-joint-trajectory",
    ];

    /// # Errors
    /// An unknown name (the message lists the known ones).
    pub fn parse(name: &str) -> Result<Self, ExportError> {
        match name {
            "json" => Ok(Self::Json),
            "csv" => Ok(Self::Csv),
            "ros2-path" => Ok(Self::Ros2Path),
            "urscript" => Ok(Self::Urscript),
            "ros2-joint-trajectory" => Ok(Self::Ros2JointTrajectory),
            other => Err(ExportError::invalid(
                "format",
                format!(
                    "unknown format {other:?}; known: {}",
                    Self::NAMES.join(", ")
                ),
            )),
        }
    }

    /// The media type of the result.
    pub fn media_type(self) -> &'static str {
        match self {
            Self::Json => "application/json",
            Self::Csv => "text/csv; charset=utf-8",
            Self::Ros2Path | Self::Ros2JointTrajectory => "application/yaml",
            Self::Urscript => "text/plain; charset=utf-8",
        }
    }
}

/// Where the target robot's base is: the path's point `p` goes to
/// `R·p + translation` (rotation as roll, pitch, yaw about x, y, z, rad).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    pub translation_m: [f64; 3],
    pub rotation_rpy_rad: [f64; 3],
}

/// An axis-aligned box the target can reach, in its base frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reach {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

/// The target robot's limits for the time law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    pub max_velocity_m_s: f64,
    pub max_acceleration_m_s2: f64,
    pub sample_period_s: f64,
    /// Jerk limit; without one the acceleration may step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_jerk_m_s3: Option<f64>,
}

impl Limits {
    /// # Errors
    /// A limit that is not finite and > 0 (the jerk limit where given), a
    /// period over a second.
    pub fn validate(&self) -> Result<(), ExportError> {
        for (field, v) in [
            ("max_velocity_m_s", self.max_velocity_m_s),
            ("max_acceleration_m_s2", self.max_acceleration_m_s2),
            ("sample_period_s", self.sample_period_s),
            ("max_jerk_m_s3", self.max_jerk_m_s3.unwrap_or(1.0)),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ExportError::invalid(
                    field,
                    format!("must be finite and > 0, got {v}"),
                ));
            }
        }
        if self.sample_period_s > 1.0 {
            return Err(ExportError::invalid("sample_period_s", "at most 1 s"));
        }
        Ok(())
    }
}

/// One point of the path, with its time where the path is timed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathSample {
    pub s_m: f64,
    pub position_m: [f64; 3],
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub t_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub speed_m_s: Option<f64>,
}

/// What an export describes besides the samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct About {
    pub session_id: i64,
    pub session_name: String,
    pub accepted_path_id: i64,
    pub version: i64,
    /// The session's scenario: path, learner parameters, desired force.
    pub scenario: serde_json::Value,
}

/// The canonical export (JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Canonical {
    pub format: String,
    pub format_version: u32,
    pub units: Units,
    /// The frame the positions are in.
    pub frame: Placement,
    pub about: About,
    /// The nominal path and the learned offsets per normal axis, as stored:
    /// enough to make the same path the initial path of a new session.
    pub nominal_path: PathSpec,
    pub offsets: Vec<Profile>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub limits: Option<Limits>,
    pub samples: Vec<PathSample>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Units {
    pub length: String,
    pub time: String,
}

/// The accepted path as Cartesian samples: one per grid node of the
/// learned profile, in the session's frame.
///
/// # Errors
/// A nominal path or profiles that do not fit each other.
pub fn sample_path(path: &PathSpec, offsets: &[Profile]) -> Result<Vec<PathSample>, ExportError> {
    let nominal = NominalPath::new(path)
        .map_err(|e| ExportError::invalid(e.field().to_owned(), e.to_string()))?;
    if offsets.len() != nominal.normal_axes() {
        return Err(ExportError::invalid(
            "profiles",
            format!(
                "{} offset profiles for a path with {} normal axes",
                offsets.len(),
                nominal.normal_axes()
            ),
        ));
    }
    let grid = *offsets[0].grid();
    if (grid.length - nominal.length()).abs() > 1e-6 * nominal.length().max(1.0) {
        return Err(ExportError::invalid(
            "profiles",
            "the profile's length is not the path's",
        ));
    }
    Ok(grid
        .node_positions()
        .map(|s| {
            let o: Vec<f64> = offsets.iter().map(|p| p.at(s)).collect();
            let c = nominal.to_cartesian(s, &o);
            PathSample {
                s_m: s,
                position_m: [c.x, c.y, c.z],
                t_s: None,
                speed_m_s: None,
            }
        })
        .collect())
}

/// Moves the samples into the target's base frame; checks the reach.
///
/// # Errors
/// Non-finite placement numbers; points outside `reach`.
pub fn place(
    samples: &mut [PathSample],
    placement: &Placement,
    reach: Option<&Reach>,
) -> Result<(), ExportError> {
    for (k, v) in placement
        .translation_m
        .iter()
        .chain(&placement.rotation_rpy_rad)
        .enumerate()
    {
        if !v.is_finite() {
            return Err(ExportError::invalid(
                if k < 3 {
                    "frame.translation_m"
                } else {
                    "frame.rotation_rpy_rad"
                },
                "must be finite",
            ));
        }
    }
    let [r, p, y] = placement.rotation_rpy_rad;
    let rot = Rotation3::from_euler_angles(r, p, y);
    let t = Vector3::from(placement.translation_m);
    let mut outside = Vec::new();
    for smp in samples.iter_mut() {
        let q = rot * Vector3::from(smp.position_m) + t;
        smp.position_m = [q.x, q.y, q.z];
        if let Some(b) = reach
            && (0..3).any(|k| q[k] < b.min_m[k] || q[k] > b.max_m[k])
        {
            outside.push(smp.s_m);
        }
    }
    if let Some(&first) = outside.first() {
        return Err(ExportError::OutOfReach {
            count: outside.len(),
            first_s_m: first,
        });
    }
    Ok(())
}

/// Joint angles of the built-in two-link arm (`silc teach --robot arm`) for
/// every sample, elbow up throughout (no branch flips), inside its joint
/// ranges and singularity margin.
///
/// # Errors
/// Points out of reach or past a joint limit, with how many and the first s;
/// a path off the arm's plane (z ≠ 0).
pub fn two_link_joints(
    samples: &[PathSample],
    arm: &silc_learner::kinematics::ArmSpec,
) -> Result<Vec<[f64; 2]>, ExportError> {
    let mut out = Vec::with_capacity(samples.len());
    let mut bad: Vec<(f64, String)> = Vec::new();
    for s in samples {
        let [x, y, z] = s.position_m;
        if z.abs() > 1e-9 {
            return Err(ExportError::invalid(
                "frame",
                "the two-link arm moves in its x-y plane: keep z = 0",
            ));
        }
        match arm.joints_at(nalgebra::Vector2::new(x, y)) {
            Ok(q) => out.push([q[0], q[1]]),
            Err(fault) => bad.push((s.s_m, fault.to_string())),
        }
    }
    if let Some((first, why)) = bad.first() {
        return Err(ExportError::Invalid {
            field: "frame".into(),
            message: format!(
                "{} point(s) the arm cannot reach, the first at s = {first:.4} m: {why}",
                bad.len()
            ),
        });
    }
    Ok(out)
}

/// A target arm from a URDF: its joints from the root to `end_joint`.
pub struct UrdfArm {
    arm: k::SerialChain<f64>,
    /// The same chain without joint limits: which limit stops a point.
    free: k::SerialChain<f64>,
    /// The URDF's robot name.
    pub robot_name: String,
    pub joint_names: Vec<String>,
}

impl UrdfArm {
    /// Parses `urdf` and takes the chain ending at `end_joint`, by default
    /// at the URDF's last movable joint.
    ///
    /// # Errors
    /// A malformed URDF, an unknown joint, a URDF without movable joints.
    pub fn new(urdf: &str, end_joint: Option<&str>) -> Result<Self, ExportError> {
        let robot = urdf_rs::read_from_string(urdf)
            .map_err(|e| ExportError::invalid("urdf", format!("not a valid URDF: {e}")))?;
        let chain: k::Chain<f64> = (&robot).into();
        let end_joint = match end_joint {
            Some(name) => name.to_owned(),
            None => chain
                .iter_joints()
                .filter(|j| j.is_movable())
                .last()
                .map(|j| j.name.clone())
                .ok_or_else(|| ExportError::invalid("urdf", "has no movable joint"))?,
        };
        let end = chain.find(&end_joint).ok_or_else(|| {
            ExportError::invalid("end_joint", format!("no joint {end_joint:?} in the URDF"))
        })?;
        let arm = k::SerialChain::from_end(end);
        let joint_names = arm.iter_joints().map(|j| j.name.clone()).collect();
        let mut unlimited = robot.clone();
        for j in &mut unlimited.joints {
            (j.limit.lower, j.limit.upper) = (-1e6, 1e6);
        }
        let free_chain: k::Chain<f64> = (&unlimited).into();
        let free = k::SerialChain::from_end(
            free_chain
                .find(&end_joint)
                .ok_or_else(|| ExportError::invalid("end_joint", "lost without limits"))?,
        );
        Ok(Self {
            arm,
            free,
            robot_name: robot.name.clone(),
            joint_names,
        })
    }

    /// Where the end of the chain is for joint angles `q` (m).
    ///
    /// # Errors
    /// `q` of the wrong length.
    pub fn forward(&self, q: &[f64]) -> Result<[f64; 3], ExportError> {
        self.arm
            .set_joint_positions(q)
            .map_err(|e| ExportError::invalid("joints", e.to_string()))?;
        let t = self.arm.end_transform().translation.vector;
        Ok([t.x, t.y, t.z])
    }

    /// Joint angles for every sample (position only: the tool's orientation
    /// is free), each solved from the previous one so that neighbouring
    /// samples never jump between branches; within the URDF's joint limits.
    ///
    /// # Errors
    /// Points the arm cannot reach, with how many and the first s.
    pub fn joints(&self, samples: &[PathSample]) -> Result<Vec<Vec<f64>>, ExportError> {
        // From far away (the first sample, or to be sure of a first miss)
        // it may take hundreds of steps; from the neighbouring sample's
        // posture a few.
        let cold = k::JacobianIkSolver::new(1e-8, 1.0, 0.5, 500);
        let warm = k::JacobianIkSolver::new(1e-8, 1.0, 0.5, 60);
        let constraints = k::Constraints {
            rotation_x: false,
            rotation_y: false,
            rotation_z: false,
            ..k::Constraints::default()
        };
        let mut out: Vec<Vec<f64>> = Vec::with_capacity(samples.len());
        let mut bad = Vec::new();
        let mut why = String::new();
        for s in samples {
            let [x, y, z] = s.position_m;
            let target = k::Isometry3::from_parts(
                k::Translation3::new(x, y, z),
                k::UnitQuaternion::identity(),
            );
            let solve = |solver: &k::JacobianIkSolver<f64>| {
                k::InverseKinematicsSolver::solve_with_constraints(
                    solver,
                    &self.arm,
                    &target,
                    &constraints,
                )
                .is_ok()
            };
            let reached = if out.is_empty() {
                solve(&cold)
            } else {
                solve(&warm) || (bad.is_empty() && solve(&cold))
            };
            let q = self.arm.joint_positions();
            // Checked again: within every joint's limits (the forward pass
            // refuses positions outside them) and on the point.
            let on_point = self.forward(&q).is_ok_and(|p| {
                ((p[0] - x).powi(2) + (p[1] - y).powi(2) + (p[2] - z).powi(2)).sqrt() <= 1e-6
            });
            if !reached || !on_point {
                if bad.is_empty() {
                    why = self.why_unreachable(out.last().unwrap_or(&q), &target, &constraints);
                }
                bad.push(s.s_m);
            }
            out.push(q);
        }
        if let Some(first) = bad.first() {
            return Err(ExportError::Invalid {
                field: "frame".into(),
                message: format!(
                    "{} point(s) the URDF arm cannot reach within its joint limits, the first at s = {first:.4} m ({why})",
                    bad.len()
                ),
            });
        }
        Ok(out)
    }
}

impl UrdfArm {
    /// Why a point is out of reach: solved again from `start` without the
    /// joint limits, either the joints that would leave their limits or
    /// beyond the arm's reach altogether.
    fn why_unreachable(
        &self,
        start: &[f64],
        target: &k::Isometry3<f64>,
        constraints: &k::Constraints,
    ) -> String {
        // A diagnosis, not a posture: a tenth of a millimetre will do, with
        // room to converge from far away.
        let solver = k::JacobianIkSolver::new(1e-4, 1.0, 0.5, 5000);
        if self.free.set_joint_positions(start).is_err()
            || k::InverseKinematicsSolver::solve_with_constraints(
                &solver,
                &self.free,
                target,
                constraints,
            )
            .is_err()
        {
            return "beyond the arm's reach".into();
        }
        let q = self.free.joint_positions();
        let past: Vec<String> = self
            .arm
            .iter_joints()
            .zip(&q)
            .filter_map(|(j, v)| {
                let r = j.limits.as_ref()?;
                (*v < r.min || *v > r.max).then(|| {
                    format!(
                        "{} would need {v:.3}, limits {:.3}…{:.3}",
                        j.name, r.min, r.max
                    )
                })
            })
            .collect();
        if past.is_empty() {
            "the solver found no posture within the limits".into()
        } else {
            past.join("; ")
        }
    }
}

/// Joint names and angles per sample, for the joint trajectory.
pub struct Joints<'a> {
    pub names: &'a [String],
    pub positions: &'a [Vec<f64>],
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
        Format::Urscript => urscript(c, blend_radius_m),
        Format::Ros2JointTrajectory => joints.map(|j| joint_trajectory(c, j)).unwrap_or_default(),
    }
}

/// `trajectory_msgs/msg/JointTrajectory` (YAML, as `ros2 topic pub` takes it).
fn joint_trajectory(c: &Canonical, joints: &Joints<'_>) -> String {
    let mut out = format!(
        "# trajectory_msgs/msg/JointTrajectory exported by silc (session {} \"{}\", accepted path v{})\njoint_names: [{}]\npoints:\n",
        c.about.session_id,
        c.about.session_name,
        c.about.version,
        joints.names.join(", ")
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
        c.about.session_id, c.about.session_name, c.about.version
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

/// A URScript program: `movel` through the points with a blend radius when
/// the path is not timed; a `servoj`-rate stream of `movel`-free poses when
/// it is (one target per sample period).
fn urscript(c: &Canonical, blend: f64) -> String {
    let mut out = format!(
        "# URScript exported by silc: session {} \"{}\", accepted path v{}\n# Positions in metres in the robot's base frame; the tool keeps its start orientation.\ndef silc_path():\n  start = get_actual_tcp_pose()\n",
        c.about.session_id, c.about.session_name, c.about.version
    );
    match (&c.limits, c.samples.first().and_then(|s| s.t_s)) {
        (Some(l), Some(_)) => {
            let _ = writeln!(
                out,
                "  # {} poses every {} s (servo stream)",
                c.samples.len(),
                l.sample_period_s
            );
            for s in &c.samples {
                let [x, y, z] = s.position_m;
                let _ = writeln!(
                    out,
                    "  servoj(get_inverse_kin(p[{x:.6}, {y:.6}, {z:.6}, start[3], start[4], start[5]]), t={}, lookahead_time=0.1, gain=300)",
                    l.sample_period_s
                );
            }
        }
        _ => {
            let step = (c.samples.len() / 200).max(1);
            let picked: Vec<_> = c
                .samples
                .iter()
                .step_by(step)
                .chain(c.samples.last())
                .collect();
            let _ = writeln!(
                out,
                "  # movel through {} points, blend radius {blend} m",
                picked.len()
            );
            for (i, s) in picked.iter().enumerate() {
                let [x, y, z] = s.position_m;
                let r = if i + 1 == picked.len() { 0.0 } else { blend };
                let _ = writeln!(
                    out,
                    "  movel(p[{x:.6}, {y:.6}, {z:.6}, start[3], start[4], start[5]], a=0.5, v=0.1, r={r})"
                );
            }
        }
    }
    out.push_str("end\nsilc_path()\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use silc_learner::Grid;

    fn bump() -> (PathSpec, Vec<Profile>) {
        let path = PathSpec::line(&[0.5, 0.0], &[0.9, 0.0]);
        let grid = Grid::new(0.4, 0.001).unwrap();
        let profile = Profile::from_fn(grid, |s| {
            0.08 * (std::f64::consts::PI * s / 0.4).sin().powi(2)
        });
        (path, vec![profile])
    }

    #[test]
    fn timed_path_keeps_every_limit_at_every_sample() {
        let (path, offsets) = bump();
        let samples = sample_path(&path, &offsets).unwrap();
        let limits = |v, a, dt, j| Limits {
            max_velocity_m_s: v,
            max_acceleration_m_s2: a,
            sample_period_s: dt,
            max_jerk_m_s3: j,
        };
        for limits in [
            limits(0.25, 1.0, 0.008, None),
            limits(1.0, 0.2, 0.002, None),
            limits(0.25, 1.0, 0.008, Some(5.0)),
            limits(0.25, 1.0, 0.002, Some(20.0)),
            limits(1.0, 0.2, 0.004, Some(0.5)),
            limits(0.5, 3.0, 0.004, Some(100.0)),
        ] {
            let timed = time_path(&samples, &limits).unwrap();
            assert_eq!(timed[0].speed_m_s, Some(0.0), "starts at rest");
            assert!(
                timed.last().unwrap().speed_m_s.unwrap() < 1e-9,
                "ends at rest"
            );
            let dt = limits.sample_period_s;
            let pos: Vec<Vector3<f64>> =
                timed.iter().map(|s| Vector3::from(s.position_m)).collect();
            for w in pos.windows(2) {
                let v = (w[1] - w[0]).norm() / dt;
                assert!(v <= limits.max_velocity_m_s, "v {v} for {limits:?}");
            }
            // Acceleration and jerk by differences (the last step may be
            // short); at rest before the start and after the end.
            let mut padded = vec![pos[0]; 3];
            padded.extend_from_slice(&pos[..pos.len() - 1]);
            padded.extend_from_slice(&[pos[pos.len() - 2]; 3]);
            for w in padded.windows(3) {
                let a = (w[2] - 2.0 * w[1] + w[0]).norm() / (dt * dt);
                assert!(a <= limits.max_acceleration_m_s2, "a {a} for {limits:?}");
            }
            if let Some(jmax) = limits.max_jerk_m_s3 {
                for w in padded.windows(4) {
                    let j = (w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]).norm() / dt.powi(3);
                    assert!(j <= jmax, "j {j} for {limits:?}");
                }
            }
            // The path is followed: the end is the end.
            let last = timed.last().unwrap().position_m;
            assert!((last[0] - 0.9).abs() < 1e-9 && last[1].abs() < 1e-9);
        }
    }

    #[test]
    fn a_jerk_limit_smooths_the_start_and_costs_time() {
        let (path, offsets) = bump();
        let samples = sample_path(&path, &offsets).unwrap();
        let mut limits = Limits {
            max_velocity_m_s: 0.25,
            max_acceleration_m_s2: 1.0,
            sample_period_s: 0.002,
            max_jerk_m_s3: None,
        };
        let free = time_path(&samples, &limits).unwrap();
        limits.max_jerk_m_s3 = Some(5.0);
        let smooth = time_path(&samples, &limits).unwrap();
        let (tf, ts) = (
            free.last().unwrap().t_s.unwrap(),
            smooth.last().unwrap().t_s.unwrap(),
        );
        assert!(ts > tf, "jerk-limited {ts} s, free {tf} s");
        // Not absurdly slow either: the jerk phases of a 0.4 m move.
        assert!(ts < 2.0 * tf, "jerk-limited {ts} s, free {tf} s");
    }

    #[test]
    fn placement_moves_and_reach_reports_where() {
        let (path, offsets) = bump();
        let mut samples = sample_path(&path, &offsets).unwrap();
        let placement = Placement {
            translation_m: [0.1, 0.0, 0.3],
            rotation_rpy_rad: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
        };
        place(&mut samples, &placement, None).unwrap();
        // (0.5, 0) turned a quarter about z is (0, 0.5), then moved.
        assert!((samples[0].position_m[0] - 0.1).abs() < 1e-12);
        assert!((samples[0].position_m[1] - 0.5).abs() < 1e-12);
        assert!((samples[0].position_m[2] - 0.3).abs() < 1e-12);
        let mut again = sample_path(&path, &offsets).unwrap();
        let reach = Reach {
            min_m: [0.0, -1.0, -1.0],
            max_m: [0.7, 1.0, 1.0],
        };
        match place(&mut again, &Placement::default(), Some(&reach)) {
            Err(ExportError::OutOfReach { count, first_s_m }) => {
                assert!(count > 0);
                assert!((first_s_m - 0.201).abs() < 1e-9, "{first_s_m}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn two_link_joints_reproduce_the_path_and_report_what_is_out_of_reach() {
        let (path, offsets) = bump();
        let samples = sample_path(&path, &offsets).unwrap();
        let arm = silc_learner::kinematics::ArmSpec::default();
        let q = two_link_joints(&samples, &arm).unwrap();
        for (s, q) in samples.iter().zip(&q) {
            let p = arm.forward_kinematics(&nalgebra::Vector2::new(q[0], q[1]));
            assert!((p.x - s.position_m[0]).abs() < 1e-6 && (p.y - s.position_m[1]).abs() < 1e-6);
        }
        // Elbow up throughout: no branch flips.
        assert!(q.iter().all(|q| q[1] < 0.0));
        for w in q.windows(2) {
            assert!((w[1][0] - w[0][0]).abs() < 0.05 && (w[1][1] - w[0][1]).abs() < 0.05);
        }
        let mut far = samples.clone();
        place(
            &mut far,
            &Placement {
                translation_m: [0.4, 0.0, 0.0],
                ..Placement::default()
            },
            None,
        )
        .unwrap();
        let e = two_link_joints(&far, &arm).unwrap_err().to_string();
        assert!(e.contains("cannot reach") && e.contains("s = "), "{e}");
    }

    #[test]
    fn bad_limits_and_formats_name_the_problem() {
        let l = Limits {
            max_velocity_m_s: -1.0,
            max_acceleration_m_s2: 1.0,
            sample_period_s: 0.01,
            max_jerk_m_s3: None,
        };
        assert_eq!(l.validate().unwrap_err().field(), Some("max_velocity_m_s"));
        let l = Limits {
            max_velocity_m_s: 1.0,
            max_acceleration_m_s2: f64::NAN,
            sample_period_s: 0.01,
            max_jerk_m_s3: None,
        };
        assert_eq!(
            l.validate().unwrap_err().field(),
            Some("max_acceleration_m_s2")
        );
        let l = Limits {
            max_jerk_m_s3: Some(0.0),
            ..l
        };
        let l = Limits {
            max_acceleration_m_s2: 1.0,
            ..l
        };
        assert_eq!(l.validate().unwrap_err().field(), Some("max_jerk_m_s3"));
        assert!(
            Format::parse("pdf")
                .unwrap_err()
                .to_string()
                .contains("known: json, csv")
        );
    }
}
