//! An export as a client asks for it (the API's query or body, `silc
//! export`'s flags): the format, the target's frame and reach, the limits
//! to time the path for, the arm for joint trajectories; checked field by
//! field, then run through the pipeline (sample → place → time → solve the
//! joints → write).

use serde::Deserialize;
use silc_learner::kinematics::ArmSpec;
use silc_learner::{PathSpec, Profile};

use crate::{
    About, Canonical, ExportError, FORMAT_VERSION, Format, Joints, Limits, Placement, Reach, Units,
    UrdfArm, joints::Aim, place, sample_path, time_path, two_link_joints, within_reach, write,
};

/// The default URScript `movel` blend radius (m).
pub const DEFAULT_BLEND_RADIUS_M: f64 = 0.005;
/// The largest URDF an export takes (bytes).
pub const MAX_URDF_BYTES: usize = 512 * 1024;
/// The most samples a joint trajectory is solved for (inverse kinematics
/// sample by sample).
pub const MAX_JOINT_SAMPLES: usize = 100_000;

/// What to export, as a client says it. Every field but `format` may be
/// left out.
#[derive(Debug, Default, Clone, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::IntoParams, utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", into_params(parameter_in = Query))]
#[serde(deny_unknown_fields)]
pub struct ExportRequest {
    /// `json`, `csv`, `ros2-path`, `urscript` or `ros2-joint-trajectory`
    /// (joint angles: the built-in two-link arm's in its plane, or an
    /// arm's from its URDF).
    #[cfg_attr(feature = "openapi", param(value_type = crate::Format), schema(value_type = crate::Format))]
    pub format: String,
    /// With all three, the path is timed for the target robot.
    #[cfg_attr(
        feature = "openapi",
        param(exclusive_minimum = 0),
        schema(exclusive_minimum = 0)
    )]
    pub max_velocity_m_s: Option<f64>,
    #[cfg_attr(
        feature = "openapi",
        param(exclusive_minimum = 0),
        schema(exclusive_minimum = 0)
    )]
    pub max_acceleration_m_s2: Option<f64>,
    #[cfg_attr(
        feature = "openapi",
        param(exclusive_minimum = 0),
        schema(exclusive_minimum = 0)
    )]
    pub sample_period_s: Option<f64>,
    /// With the three above: the jerk limit too (Ruckig on the path).
    #[cfg_attr(
        feature = "openapi",
        param(exclusive_minimum = 0),
        schema(exclusive_minimum = 0)
    )]
    pub max_jerk_m_s3: Option<f64>,
    /// The target's base frame: translation (m) and roll/pitch/yaw (rad).
    pub x_m: Option<f64>,
    pub y_m: Option<f64>,
    pub z_m: Option<f64>,
    pub roll_rad: Option<f64>,
    pub pitch_rad: Option<f64>,
    pub yaw_rad: Option<f64>,
    /// URScript's movel blend radius (m), default 0.005.
    pub blend_radius_m: Option<f64>,
    /// The target's reach as a box in its base frame:
    /// `xmin,ymin,zmin,xmax,ymax,zmax` (m); points outside are reported.
    pub reach_m: Option<String>,
    /// For `ros2-joint-trajectory` on another arm: its URDF (POST), or the
    /// name of one the server has (`GET /api/v1/urdfs`), and the last joint
    /// of the chain (default: the last movable one); without either, the
    /// built-in two-link arm. For `urscript`, a Universal Robots arm's: the
    /// program is then solved with it as the joint export is (refused
    /// where that would be), its joint targets on the same branch (`movej`
    /// to the first, `servoj` through them when timed, else `movel` through
    /// their poses); without one, the controller solves the poses.
    pub urdf: Option<String>,
    pub urdf_name: Option<String>,
    pub end_joint: Option<String>,
    /// How the tool is turned along the path, for an arm from a URDF:
    /// `fixed` (default: the orientation it has at the first point, all
    /// along), `normal` (its z axis into the path's normal, its x axis
    /// along the path: surface work) or `free` (position only: the tool
    /// turns as the solver likes).
    #[cfg_attr(
        feature = "openapi",
        param(pattern = "^(free|fixed|normal)$"),
        schema(pattern = "^(free|fixed|normal)$")
    )]
    pub orientation: Option<String>,
    /// Where the arm is now, for an arm from a URDF: one angle per movable
    /// joint of the chain (rad, comma-separated); the solve starts there
    /// first, then from the arm's ready posture and its other branches.
    pub start_rad: Option<String>,
}

/// An accepted path as stored: the nominal path and the learned offsets
/// per normal axis.
#[derive(Debug, Clone, Deserialize)]
pub struct StoredPath {
    pub path: PathSpec,
    pub profiles: Vec<Profile>,
}

impl ExportRequest {
    /// The target's base frame.
    pub fn placement(&self) -> Placement {
        Placement {
            translation_m: [
                self.x_m.unwrap_or(0.0),
                self.y_m.unwrap_or(0.0),
                self.z_m.unwrap_or(0.0),
            ],
            rotation_rpy_rad: [
                self.roll_rad.unwrap_or(0.0),
                self.pitch_rad.unwrap_or(0.0),
                self.yaw_rad.unwrap_or(0.0),
            ],
        }
    }

    /// The reach box, if given.
    ///
    /// # Errors
    /// Not six finite numbers with each minimum at most its maximum.
    pub fn reach(&self) -> Result<Option<Reach>, ExportError> {
        let Some(text) = &self.reach_m else {
            return Ok(None);
        };
        let v: Vec<f64> = text
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| {
                ExportError::invalid("reach_m", "six numbers: xmin,ymin,zmin,xmax,ymax,zmax")
            })?;
        if v.len() != 6 || v.iter().any(|x| !x.is_finite()) || (0..3).any(|k| v[k] > v[k + 3]) {
            return Err(ExportError::invalid(
                "reach_m",
                "six finite numbers, each minimum at most its maximum",
            ));
        }
        Ok(Some(Reach {
            min_m: [v[0], v[1], v[2]],
            max_m: [v[3], v[4], v[5]],
        }))
    }

    /// The limits to time the path for, if given.
    ///
    /// # Errors
    /// Only some of velocity, acceleration and period; a jerk limit
    /// without them.
    pub fn limits(&self) -> Result<Option<Limits>, ExportError> {
        let limits = match (
            self.max_velocity_m_s,
            self.max_acceleration_m_s2,
            self.sample_period_s,
        ) {
            (None, None, None) => None,
            (Some(v), Some(a), Some(dt)) => Some(Limits {
                max_velocity_m_s: v,
                max_acceleration_m_s2: a,
                sample_period_s: dt,
                max_jerk_m_s3: self.max_jerk_m_s3,
            }),
            _ => {
                return Err(ExportError::invalid(
                    "max_velocity_m_s",
                    "give max_velocity_m_s, max_acceleration_m_s2 and sample_period_s together",
                ));
            }
        };
        if limits.is_none() && self.max_jerk_m_s3.is_some() {
            return Err(ExportError::invalid(
                "max_jerk_m_s3",
                "a jerk limit needs max_velocity_m_s, max_acceleration_m_s2 and sample_period_s",
            ));
        }
        Ok(limits)
    }

    /// Where the arm is now (`start_rad`), if given.
    ///
    /// # Errors
    /// Not comma-separated finite angles.
    pub fn start_angles(&self) -> Result<Option<Vec<f64>>, ExportError> {
        let Some(text) = &self.start_rad else {
            return Ok(None);
        };
        text.split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<Vec<_>, _>>()
            .ok()
            .filter(|q| q.iter().all(|v| v.is_finite()))
            .map(Some)
            .ok_or_else(|| ExportError::invalid("start_rad", "comma-separated finite angles (rad)"))
    }

    /// The URScript blend radius.
    ///
    /// # Errors
    /// Negative or not finite.
    pub fn blend_radius(&self) -> Result<f64, ExportError> {
        let blend = self.blend_radius_m.unwrap_or(DEFAULT_BLEND_RADIUS_M);
        if !(blend.is_finite() && blend >= 0.0) {
            return Err(ExportError::invalid(
                "blend_radius_m",
                "must be finite and ≥ 0",
            ));
        }
        Ok(blend)
    }
}

/// Exports `stored` as `request` asks. `named_urdf` finds a URDF by name
/// (the server's library, `silc export --urdf-dir`).
///
/// # Errors
/// The first option out of range, naming the field; a path the target
/// cannot reach or follow within its limits.
pub fn render(
    request: &ExportRequest,
    stored: StoredPath,
    about: About,
    named_urdf: impl FnOnce(&str) -> Result<String, ExportError>,
) -> Result<(Format, String), ExportError> {
    render_with_progress(
        request,
        stored,
        about,
        named_urdf,
        &crate::Progress::default(),
    )
    .map(|r| (r.format, r.text))
}

/// An export, and where its path lies.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub format: Format,
    pub text: String,
    /// The path's bounding box in the target's frame, `[xmin, ymin, zmin,
    /// xmax, ymax, zmax]` (m): a placement can be checked against it.
    pub bounds_m: [f64; 6],
}

/// [`render`], saying how far it is in `progress`.
///
/// # Errors
/// As [`render`].
pub fn render_with_progress(
    request: &ExportRequest,
    stored: StoredPath,
    about: About,
    named_urdf: impl FnOnce(&str) -> Result<String, ExportError>,
    progress: &crate::Progress,
) -> Result<Rendered, ExportError> {
    let format = Format::parse(&request.format)?;
    let mut samples = sample_path(&stored.path, &stored.profiles)?;
    let placement = request.placement();
    let reach = request.reach()?;
    place(&mut samples, &placement, None)?;
    let limits = request.limits()?;
    progress.set(0.05);
    if let Some(l) = &limits {
        samples = time_path(&samples, l)?;
    }
    progress.set(0.2);
    // The reach is checked on the samples exported (timed, when timed), as
    // the joints are solved: the counts agree.
    if let Some(reach) = &reach {
        within_reach(&samples, reach)?;
    }
    let blend = request.blend_radius()?;
    let canonical = Canonical {
        format: "silc-path".into(),
        format_version: FORMAT_VERSION,
        units: Units {
            length: "m".into(),
            time: "s".into(),
        },
        frame: placement,
        about,
        nominal_path: stored.path,
        offsets: stored.profiles,
        limits,
        samples,
    };
    let urdf = request_urdf(request, named_urdf)?;
    let solving =
        format == Format::Ros2JointTrajectory || (format == Format::Urscript && urdf.is_some());
    if solving && canonical.samples.len() > MAX_JOINT_SAMPLES {
        return Err(ExportError::invalid(
            "sample_period_s",
            format!(
                "a joint trajectory of {} samples; at most {MAX_JOINT_SAMPLES}: raise sample_period_s",
                canonical.samples.len()
            ),
        ));
    }
    if (request.orientation.is_some() || request.start_rad.is_some()) && urdf.is_none() {
        return Err(ExportError::invalid(
            "orientation",
            "only for an arm from a URDF (urdf or urdf_name): the built-in arm has two joints",
        ));
    }
    if request.end_joint.is_some() && urdf.is_none() {
        return Err(ExportError::invalid(
            "end_joint",
            "only for an arm from a URDF (urdf or urdf_name)",
        ));
    }
    let (names, positions) = match (format, &urdf) {
        // An arm named: its joints solved on one branch, for the joint
        // trajectory and for URScript alike (refused where either would be).
        (Format::Ros2JointTrajectory | Format::Urscript, Some(urdf)) => {
            solve_on_arm(request, format, urdf, &canonical, progress)?
        }
        (Format::Ros2JointTrajectory, None) => {
            let q2 = two_link_joints(&canonical.samples, &ArmSpec::default())?;
            (
                vec!["joint1".into(), "joint2".into()],
                q2.iter().map(|q| q.to_vec()).collect(),
            )
        }
        _ => (Vec::new(), Vec::new()),
    };
    let joints = Joints {
        names: &names,
        positions: &positions,
    };
    let text = write(format, &canonical, blend, Some(&joints));
    progress.set(1.0);
    Ok(Rendered {
        format,
        text,
        bounds_m: bounds_of(&canonical.samples),
    })
}

/// The arm's URDF a request gives (its text, or the name of one), within
/// the size bound, and the field that gave it.
fn request_urdf(
    request: &ExportRequest,
    named_urdf: impl FnOnce(&str) -> Result<String, ExportError>,
) -> Result<Option<ArmUrdf<'_>>, ExportError> {
    let (text, field): (std::borrow::Cow<'_, str>, _) = match (&request.urdf, &request.urdf_name) {
        (Some(_), Some(_)) => {
            return Err(ExportError::invalid(
                "urdf_name",
                "give a URDF or the name of one, not both",
            ));
        }
        (Some(text), None) => (text.as_str().into(), "urdf"),
        (None, Some(name)) => (named_urdf(name)?.into(), "urdf_name"),
        (None, None) => return Ok(None),
    };
    if text.len() > MAX_URDF_BYTES {
        return Err(ExportError::invalid(
            field,
            format!("the URDF is over {} KiB", MAX_URDF_BYTES / 1024),
        ));
    }
    Ok(Some(ArmUrdf { text, field }))
}

/// An arm's URDF for an export, and the request's field that gave it.
struct ArmUrdf<'a> {
    text: std::borrow::Cow<'a, str>,
    field: &'static str,
}

/// The joint names and positions of `canonical`'s samples on the arm of
/// `urdf`, on one branch from the request's start angles, the tool aimed
/// as the request says.
fn solve_on_arm(
    request: &ExportRequest,
    format: Format,
    urdf: &ArmUrdf<'_>,
    canonical: &Canonical,
    progress: &crate::Progress,
) -> Result<(Vec<String>, Vec<Vec<f64>>), ExportError> {
    let mut arm = UrdfArm::new(&urdf.text, request.end_joint.as_deref())?;
    if format == Format::Urscript && arm.base_frame != "base" {
        return Err(ExportError::invalid(
            urdf.field,
            format!(
                "URScript runs on a Universal Robots controller: {} has no UR base frame (a link `base`)",
                arm.robot_name
            ),
        ));
    }
    if let Some(q) = request.start_angles()? {
        arm = arm.starting_at(q)?;
    }
    let normals;
    let aim = match request.orientation.as_deref().unwrap_or("fixed") {
        "free" => Aim::Free,
        "fixed" => Aim::AsAtFirst,
        "normal" => {
            normals = tool_along_normals(canonical)?;
            Aim::Given(&normals)
        }
        other => {
            return Err(ExportError::invalid(
                "orientation",
                format!("{other:?} is none of free, fixed, normal"),
            ));
        }
    };
    let positions = arm.joints_aimed(&canonical.samples, aim, |f| {
        progress.set(0.2 + 0.75 * f);
    })?;
    Ok((arm.joint_names.clone(), positions))
}

/// The box the samples span: `[min x, y, z, max x, y, z]` (m).
fn bounds_of(samples: &[crate::PathSample]) -> [f64; 6] {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for s in samples {
        for k in 0..3 {
            lo[k] = lo[k].min(s.position_m[k]);
            hi[k] = hi[k].max(s.position_m[k]);
        }
    }
    [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]]
}

/// The tool's orientation at every sample with its z axis into the path's
/// normal (against the first normal: pressing on the surface) and its x
/// axis along the nominal path, in the target's frame.
pub fn tool_along_normals(c: &Canonical) -> Result<Vec<[f64; 4]>, ExportError> {
    normals_of(&c.nominal_path, &c.frame, &c.samples)
}

/// [`tool_along_normals`] of `samples` along `nominal`, placed by `frame`.
fn normals_of(
    nominal: &PathSpec,
    frame: &Placement,
    samples: &[crate::PathSample],
) -> Result<Vec<[f64; 4]>, ExportError> {
    let path = silc_learner::NominalPath::new(nominal)
        .map_err(|e| ExportError::invalid(e.field().to_owned(), e.to_string()))?;
    let [r, p, y] = frame.rotation_rpy_rad;
    let rot = nalgebra::Rotation3::from_euler_angles(r, p, y);
    Ok(samples
        .iter()
        .map(|s| {
            let f = path.frame_at(s.s_m);
            let x = rot * f.tangent;
            let z = -(rot * f.normals[0]);
            let y = z.cross(&x);
            let q = nalgebra::UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]),
            );
            [q.w, q.i, q.j, q.k]
        })
        .collect())
}

/// How much of a path an arm reaches where it is placed, and how close it
/// comes to its joints' limits: what an operator wants to see while the
/// target frame is edited.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ReachReport {
    /// The path's samples (every grid cell, untimed).
    pub samples: usize,
    /// Those the arm reaches within its joint limits.
    pub reachable: usize,
    /// `reachable / samples` (0–1).
    pub share: f64,
    /// The first sample it cannot reach (`s`, m), and why.
    pub first_unreachable_s_m: Option<f64>,
    pub why: Option<String>,
    /// Where every sample is reached: the least distance of a joint to its
    /// position limits over the path (rad), and which joint.
    pub margin_rad: Option<f64>,
    pub limiting_joint: Option<String>,
}

/// How much of `stored` the arm of `request` (`urdf` or `urdf_name`, its
/// end joint, orientation and start) reaches at `request`'s placement.
///
/// # Errors
/// No arm named; any field out of range, naming it (as [`render`]).
pub fn reach(
    request: &ExportRequest,
    stored: StoredPath,
    named_urdf: impl FnOnce(&str) -> Result<String, ExportError>,
) -> Result<ReachReport, ExportError> {
    let urdf = match (&request.urdf, &request.urdf_name) {
        (Some(text), None) => text.clone(),
        (None, Some(name)) => named_urdf(name)?,
        (Some(_), Some(_)) => {
            return Err(ExportError::invalid(
                "urdf_name",
                "give a URDF or the name of one, not both",
            ));
        }
        (None, None) => return Err(ExportError::invalid("urdf_name", "name the arm")),
    };
    if urdf.len() > MAX_URDF_BYTES {
        return Err(ExportError::invalid(
            "urdf",
            format!("the URDF is over {} KiB", MAX_URDF_BYTES / 1024),
        ));
    }
    let path = stored.path.clone();
    let mut samples = sample_path(&stored.path, &stored.profiles)?;
    if samples.len() > MAX_JOINT_SAMPLES {
        return Err(ExportError::invalid(
            "accepted_path",
            "a path of more samples than an arm is solved for",
        ));
    }
    place(&mut samples, &request.placement(), None)?;
    let mut arm = UrdfArm::new(&urdf, request.end_joint.as_deref())?;
    if let Some(q) = request.start_angles()? {
        arm = arm.starting_at(q)?;
    }
    let canonical_normals;
    let aim = match request.orientation.as_deref().unwrap_or("fixed") {
        "free" => Aim::Free,
        "fixed" => Aim::AsAtFirst,
        "normal" => {
            canonical_normals = normals_of(&path, &request.placement(), &samples)?;
            Aim::Given(&canonical_normals)
        }
        other => {
            return Err(ExportError::invalid(
                "orientation",
                format!("{other:?} is none of free, fixed, normal"),
            ));
        }
    };
    let n = samples.len();
    Ok(match arm.joints_aimed(&samples, aim, |_| {}) {
        Ok(q) => {
            let margin = arm.limit_margin(&q);
            ReachReport {
                samples: n,
                reachable: n,
                share: 1.0,
                first_unreachable_s_m: None,
                why: None,
                margin_rad: margin.as_ref().map(|(m, _)| *m),
                limiting_joint: margin.map(|(_, j)| j),
            }
        }
        Err(ExportError::Unreachable {
            message,
            points_s_m,
        }) => {
            let reachable = n.saturating_sub(points_s_m.len());
            ReachReport {
                samples: n,
                reachable,
                share: reachable as f64 / n.max(1) as f64,
                first_unreachable_s_m: points_s_m.first().copied(),
                why: Some(message),
                margin_rad: None,
                limiting_joint: None,
            }
        }
        Err(e) => return Err(e),
    })
}
