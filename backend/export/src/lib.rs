//! Accepted paths for other robots: the path as Cartesian samples, placed in
//! the target robot's base frame, timed for its limits, and written in the
//! export formats. Pure: numbers in, text out.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use silc_learner::{NominalPath, PathSpec, Profile};

mod branches;
mod joint_timing;
mod joints;
pub mod mcap;
pub mod panda;
mod request;
pub mod rosbag;
mod solve;
mod timing;
pub mod ur;
mod writers;
pub use joint_timing::{DEFAULT_JOINT_PERIOD_S, JointLimit, JointTiming, TiltReport};
pub use joints::{
    Aim, ClosedForm, Joints, ORIENTATION_TOLERANCE_RAD, POSITION_MARGIN_RAD, Tilt, UrdfArm,
    two_link_joints,
};
pub use request::{
    ArmNotes, ExportRequest, NamedArm, ReachReport, Rendered, StoredPath, reach, render,
    render_with_progress, tool_along_normals,
};
pub use solve::{
    DEFAULT_JOINT_ACCELERATION_RAD_S2, TWO_LINK_MAX_ACCELERATION_RAD_S2,
    TWO_LINK_MAX_VELOCITY_RAD_S,
};

/// How far an export is (0–1), for whoever shows it: set by the pipeline
/// as it goes (sampling, timing, solving the joints sample by sample).
#[derive(Debug, Default)]
pub struct Progress(std::sync::atomic::AtomicU32);

impl Progress {
    const STEPS: f64 = 1e6;

    /// The share done.
    pub fn fraction(&self) -> f64 {
        f64::from(self.0.load(std::sync::atomic::Ordering::Relaxed)) / Self::STEPS
    }

    pub(crate) fn set(&self, fraction: f64) {
        let v = (fraction.clamp(0.0, 1.0) * Self::STEPS) as u32;
        self.0.fetch_max(v, std::sync::atomic::Ordering::Relaxed);
    }
}
pub use timing::time_path;
pub use writers::write;

/// The canonical JSON's format version.
pub const FORMAT_VERSION: u32 = 1;

/// Why an export cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    #[error("{count} point(s) outside the target's workspace, the first at s = {first_s_m:.4} m")]
    OutOfReach {
        count: usize,
        first_s_m: f64,
        /// Every sample outside, by `s` (m).
        points_s_m: Vec<f64>,
    },
    /// Points the arm cannot reach within its joint limits, every one by
    /// `s` (m); `message` says how many, the first and why.
    #[error("{message}")]
    Unreachable {
        message: String,
        points_s_m: Vec<f64>,
    },
}

impl ExportError {
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The field at fault, if any.
    /// Every point at fault by `s` (m), where the error is about points.
    pub fn points_s_m(&self) -> Option<&[f64]> {
        match self {
            Self::OutOfReach { points_s_m, .. } | Self::Unreachable { points_s_m, .. } => {
                Some(points_s_m)
            }
            Self::Invalid { .. } => None,
        }
    }

    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. } => Some(field),
            Self::OutOfReach { .. } | Self::Unreachable { .. } => Some("frame"),
        }
    }
}

/// A format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    Json,
    Csv,
    Ros2Path,
    Urscript,
    /// `trajectory_msgs/msg/JointTrajectory`: the built-in two-link arm's
    /// joint angles, or an arm's from its URDF.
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
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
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

/// The units an export's numbers are in: `m` and `s`, always.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
    for smp in samples.iter_mut() {
        let q = rot * Vector3::from(smp.position_m) + t;
        smp.position_m = [q.x, q.y, q.z];
    }
    match reach {
        Some(b) => within_reach(samples, b),
        None => Ok(()),
    }
}

/// Whether every sample lies in the target's reach box.
///
/// # Errors
/// The samples outside: how many, the first and every one by `s`.
pub fn within_reach(samples: &[PathSample], b: &Reach) -> Result<(), ExportError> {
    let outside: Vec<f64> = samples
        .iter()
        .filter(|s| (0..3).any(|k| s.position_m[k] < b.min_m[k] || s.position_m[k] > b.max_m[k]))
        .map(|s| s.s_m)
        .collect();
    if let Some(&first) = outside.first() {
        return Err(ExportError::OutOfReach {
            count: outside.len(),
            first_s_m: first,
            points_s_m: outside,
        });
    }
    Ok(())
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
    fn the_reach_is_counted_on_the_samples_exported() {
        let (path, offsets) = bump();
        let request = ExportRequest {
            format: "csv".into(),
            max_velocity_m_s: Some(0.2),
            max_acceleration_m_s2: Some(1.0),
            sample_period_s: Some(0.004),
            reach_m: Some("0,-1,-1,0.7,1,1".into()),
            ..ExportRequest::default()
        };
        let about = About {
            session_id: 1,
            session_name: "r".into(),
            accepted_path_id: 1,
            version: 1,
            scenario: serde_json::json!({}),
        };
        let stored = StoredPath {
            path: path.clone(),
            profiles: offsets.clone(),
        };
        let Err(ExportError::OutOfReach { count, .. }) =
            render(&request, stored, about, |_| unreachable!("no URDF"))
        else {
            panic!("not refused")
        };
        let mut timed = sample_path(&path, &offsets).unwrap();
        place(&mut timed, &Placement::default(), None).unwrap();
        let timed = time_path(&timed, &request.limits().unwrap().unwrap()).unwrap();
        let outside = timed.iter().filter(|s| s.position_m[0] > 0.7).count();
        assert_eq!(
            count, outside,
            "counted on the timed samples, not the grid's"
        );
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
            // Every step is one period, the last too (it ends at the end
            // point, at rest).
            let times: Vec<f64> = timed.iter().map(|s| s.t_s.unwrap()).collect();
            for w in times.windows(2) {
                assert!(
                    (w[1] - w[0] - dt).abs() < 1e-9,
                    "a step of {} s",
                    w[1] - w[0]
                );
            }
            // Acceleration and jerk by differences, at rest before the
            // start and after the end.
            let mut padded = vec![pos[0]; 3];
            padded.extend_from_slice(&pos);
            padded.extend_from_slice(&[pos[pos.len() - 1]; 3]);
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
            Err(ExportError::OutOfReach {
                count, first_s_m, ..
            }) => {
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
