//! An export as a client asks for it (the API's query or body, `silc
//! export`'s flags): the format, the target's frame and reach, the limits
//! to time the path for, the arm for joint trajectories; checked field by
//! field, then run through the pipeline (sample → place → time → solve the
//! joints → write).

use serde::Deserialize;
use silc_learner::{PathSpec, Profile};

use crate::{
    About, Canonical, ExportError, FORMAT_VERSION, Format, Joints, Limits, Placement, Reach, Units,
    UrdfArm, joints::Aim, place, sample_path, time_path, within_reach, write,
};

/// The default URScript `movel` blend radius (m).
pub const DEFAULT_BLEND_RADIUS_M: f64 = 0.005;
/// The largest URDF an export takes (bytes).
pub const MAX_URDF_BYTES: usize = 512 * 1024;
pub use crate::solve::MAX_JOINT_SAMPLES;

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
    /// For a joint trajectory: every joint's acceleration limit (rad/s²),
    /// one number for all or one per movable joint of the chain
    /// (comma-separated). Default: the arm's datasheet where the server's
    /// library has one (`urdf/NAME.arm.json`), else a cautious
    /// 1 rad/s². The velocity limits are the URDF's.
    pub max_joint_acceleration_rad_s2: Option<String>,
    /// For a joint trajectory of a timed path: the slowest the tool may be
    /// made (m/s) where the Cartesian plan goes faster, when a joint's
    /// limit asks for slowing; below it the export is refused.
    #[cfg_attr(
        feature = "openapi",
        param(exclusive_minimum = 0),
        schema(exclusive_minimum = 0)
    )]
    pub min_velocity_m_s: Option<f64>,
    /// With `orientation=normal`, for an arm solved in closed form (the UR
    /// family, the Panda): how far the tool may tilt from the normal (deg,
    /// a cone about it) where the exact pose is out of reach or past a
    /// limit; the export reports the tilt it used, the largest and where.
    #[cfg_attr(
        feature = "openapi",
        param(exclusive_minimum = 0, maximum = 45),
        schema(exclusive_minimum = 0, maximum = 45)
    )]
    pub tilt_tolerance_deg: Option<f64>,
}

/// An arm's URDF from a library by name, with what a URDF does not say.
#[derive(Debug, Clone, Default)]
pub struct NamedArm {
    pub urdf: String,
    /// The joints' acceleration limits from the arm's datasheet (rad/s², by
    /// joint name), and where they are from.
    pub acceleration: Option<(std::collections::BTreeMap<String, f64>, String)>,
}

impl NamedArm {
    /// The arm of `urdf` with what its `NAME.arm.json` (`notes`) says.
    pub fn new(urdf: String, notes: Option<&ArmNotes>) -> Self {
        let acceleration = notes
            .filter(|n| !n.max_joint_acceleration_rad_s2.is_empty())
            .map(|n| {
                (
                    n.max_joint_acceleration_rad_s2.clone(),
                    n.acceleration_source
                        .clone()
                        .unwrap_or_else(|| "the arm's notes".into()),
                )
            });
        Self { urdf, acceleration }
    }
}

/// `NAME.arm.json` beside a library's URDF: what a URDF does not say about
/// its arm — where a taught path is best centred (in the export's base
/// frame, m, and why), and the joints' acceleration limits from its
/// datasheet (rad/s², by joint name) with where they are from.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmNotes {
    pub center_m: Option<[f64; 3]>,
    pub why: Option<String>,
    #[serde(default)]
    pub max_joint_acceleration_rad_s2: std::collections::BTreeMap<String, f64>,
    pub acceleration_source: Option<String>,
}

impl ArmNotes {
    /// # Errors
    /// Not the file's JSON; a centre that is not three finite numbers
    /// within 100 m, an acceleration that is not finite and > 0.
    pub fn parse(text: &str) -> Result<Self, String> {
        let notes: Self = serde_json::from_str(text).map_err(|e| e.to_string())?;
        if let Some(c) = notes.center_m
            && !c.iter().all(|v| v.is_finite() && v.abs() < 100.0)
        {
            return Err("center_m: three finite numbers within 100 m".into());
        }
        if let Some((joint, _)) = notes
            .max_joint_acceleration_rad_s2
            .iter()
            .find(|(_, a)| !(a.is_finite() && **a > 0.0))
        {
            return Err(format!(
                "max_joint_acceleration_rad_s2.{joint}: must be finite and > 0 (rad/s²)"
            ));
        }
        Ok(notes)
    }
}

/// An accepted path as stored: the nominal path and the learned offsets
/// per normal axis.
#[derive(Debug, Clone, Deserialize)]
pub struct StoredPath {
    pub path: PathSpec,
    pub profiles: Vec<Profile>,
}

impl ExportRequest {
    /// The target's base frame, each number checked under its query
    /// name.
    ///
    /// # Errors
    /// An offset that is not finite or lies beyond 1000 m, an angle that
    /// is not finite.
    pub fn placement(&self) -> Result<Placement, ExportError> {
        let offset = |name: &str, v: Option<f64>| {
            let v = v.unwrap_or(0.0);
            if v.is_finite() && v.abs() <= silc_learner::error::MAX_EXTENT_M {
                Ok(v)
            } else {
                Err(ExportError::invalid(
                    name,
                    format!("must be a finite offset within ±1000 m, got {v}"),
                ))
            }
        };
        let angle = |name: &str, v: Option<f64>| {
            let v = v.unwrap_or(0.0);
            if v.is_finite() {
                Ok(v)
            } else {
                Err(ExportError::invalid(
                    name,
                    format!("must be a finite angle, got {v}"),
                ))
            }
        };
        Ok(Placement {
            translation_m: [
                offset("x_m", self.x_m)?,
                offset("y_m", self.y_m)?,
                offset("z_m", self.z_m)?,
            ],
            rotation_rpy_rad: [
                angle("roll_rad", self.roll_rad)?,
                angle("pitch_rad", self.pitch_rad)?,
                angle("yaw_rad", self.yaw_rad)?,
            ],
        })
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

    /// The tilt tolerance (rad), if given.
    ///
    /// # Errors
    /// Not finite, not above 0 or above 45°.
    pub fn tilt_tolerance(&self) -> Result<Option<f64>, ExportError> {
        match self.tilt_tolerance_deg {
            None => Ok(None),
            Some(t) if t.is_finite() && t > 0.0 && t <= 45.0 => Ok(Some(t.to_radians())),
            Some(t) => Err(ExportError::invalid(
                "tilt_tolerance_deg",
                format!("degrees, above 0 and at most 45, got {t}"),
            )),
        }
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
    named_urdf: impl FnOnce(&str) -> Result<NamedArm, ExportError>,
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
    /// For a joint trajectory: how the joints' limits are held.
    pub joint_timing: Option<crate::JointTiming>,
}

/// [`render`], saying how far it is in `progress`.
///
/// # Errors
/// As [`render`].
pub fn render_with_progress(
    request: &ExportRequest,
    stored: StoredPath,
    about: About,
    named_urdf: impl FnOnce(&str) -> Result<NamedArm, ExportError>,
    progress: &crate::Progress,
) -> Result<Rendered, ExportError> {
    let format = Format::parse(&request.format)?;
    let mut samples = sample_path(&stored.path, &stored.profiles)?;
    let placement = request.placement()?;
    let reach = request.reach()?;
    place(&mut samples, &placement, None)?;
    let limits = request.limits()?;
    progress.set(0.05);
    // The path's own samples, placed: what a joint trajectory is re-timed
    // along.
    let untimed = samples.clone();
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
    let mut canonical = Canonical {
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
    // Each named as the request has it.
    for (field, given) in [
        ("orientation", request.orientation.is_some()),
        ("start_rad", request.start_rad.is_some()),
    ] {
        if given && urdf.is_none() {
            return Err(ExportError::invalid(
                field,
                "only for an arm from a URDF (urdf or urdf_name): the built-in arm has two joints",
            ));
        }
    }
    if request.end_joint.is_some() && urdf.is_none() {
        return Err(ExportError::invalid(
            "end_joint",
            "only for an arm from a URDF (urdf or urdf_name)",
        ));
    }
    // Checked whatever the format; taken only where joints are solved.
    if request.tilt_tolerance()?.is_some() && !(solving && urdf.is_some()) {
        return Err(ExportError::invalid(
            "tilt_tolerance_deg",
            "only where an arm from a URDF (urdf or urdf_name) is solved along the normal: format ros2-joint-trajectory or urscript, orientation=normal",
        ));
    }
    let solved = match (format, &urdf) {
        // An arm named: its joints solved on one branch, for the joint
        // trajectory and for URScript alike (refused where either would be).
        (Format::Ros2JointTrajectory | Format::Urscript, Some(urdf)) => {
            Some(crate::solve::on_urdf_arm(
                &joint_request(request)?,
                format,
                urdf,
                &canonical,
                &untimed,
                progress,
            )?)
        }
        (Format::Ros2JointTrajectory, None) => Some(crate::solve::on_two_link_arm(
            &joint_request(request)?,
            &canonical,
            &untimed,
        )?),
        _ => None,
    }
    .unwrap_or_default();
    if let Some(samples) = solved.samples {
        canonical.samples = samples;
    }
    let joints = Joints {
        names: &solved.names,
        positions: &solved.positions,
        timing: solved.timing.as_ref(),
    };
    let text = write(format, &canonical, blend, Some(&joints));
    progress.set(1.0);
    Ok(Rendered {
        format,
        text,
        bounds_m: bounds_of(&canonical.samples),
        joint_timing: solved.timing,
    })
}

/// The arm's URDF a request gives (its text, or the name of one), within
/// the size bound, and the field that gave it.
fn request_urdf(
    request: &ExportRequest,
    named_urdf: impl FnOnce(&str) -> Result<NamedArm, ExportError>,
) -> Result<Option<crate::solve::ArmUrdf<'_>>, ExportError> {
    let (text, field, datasheet): (std::borrow::Cow<'_, str>, _, _) =
        match (&request.urdf, &request.urdf_name) {
            (Some(_), Some(_)) => {
                return Err(ExportError::invalid(
                    "urdf_name",
                    "give a URDF or the name of one, not both",
                ));
            }
            (Some(text), None) => (text.as_str().into(), "urdf", None),
            (None, Some(name)) => {
                let named = named_urdf(name)?;
                (named.urdf.into(), "urdf_name", named.acceleration)
            }
            (None, None) => return Ok(None),
        };
    if text.len() > MAX_URDF_BYTES {
        return Err(ExportError::invalid(
            field,
            format!("the URDF is over {} KiB", MAX_URDF_BYTES / 1024),
        ));
    }
    Ok(Some(crate::solve::ArmUrdf {
        text,
        field,
        datasheet,
    }))
}

/// What the joint step takes of a request.
fn joint_request(request: &ExportRequest) -> Result<crate::solve::JointRequest<'_>, ExportError> {
    Ok(crate::solve::JointRequest {
        end_joint: request.end_joint.as_deref(),
        orientation: request.orientation.as_deref().unwrap_or("fixed"),
        start_rad: request.start_angles()?,
        max_joint_acceleration_rad_s2: request.max_joint_acceleration_rad_s2.as_deref(),
        min_velocity_m_s: request.min_velocity_m_s,
        tilt_tolerance_rad: request.tilt_tolerance()?,
    })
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
    crate::solve::normals_of(&c.nominal_path, &c.frame, &c.samples)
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
    /// With a tilt tolerance, where every sample is reached: the tool's
    /// tilt from the normal at every sample (deg), the largest and where.
    pub tilt_deg: Option<Vec<f64>>,
    pub max_tilt_deg: Option<f64>,
    pub max_tilt_at_s_m: Option<f64>,
}

/// How much of `stored` the arm of `request` (`urdf` or `urdf_name`, its
/// end joint, orientation and start) reaches at `request`'s placement.
///
/// # Errors
/// No arm named; any field out of range, naming it (as [`render`]).
pub fn reach(
    request: &ExportRequest,
    stored: StoredPath,
    named_urdf: impl FnOnce(&str) -> Result<NamedArm, ExportError>,
) -> Result<ReachReport, ExportError> {
    // The arm as an export takes it (its text or name, within the bound).
    let urdf = request_urdf(request, named_urdf)?
        .ok_or_else(|| ExportError::invalid("urdf_name", "name the arm"))?;
    let path = stored.path.clone();
    let mut samples = sample_path(&stored.path, &stored.profiles)?;
    if samples.len() > MAX_JOINT_SAMPLES {
        return Err(ExportError::invalid(
            "accepted_path",
            "a path of more samples than an arm is solved for",
        ));
    }
    place(&mut samples, &request.placement()?, None)?;
    let mut arm = UrdfArm::new(&urdf.text, request.end_joint.as_deref())?;
    if let Some(q) = request.start_angles()? {
        arm = arm.starting_at(q)?;
    }
    let tolerance = request.tilt_tolerance()?;
    if tolerance.is_some() && request.orientation.as_deref() != Some("normal") {
        return Err(ExportError::invalid(
            "tilt_tolerance_deg",
            "a tilt from the normal: give orientation=normal",
        ));
    }
    let canonical_normals;
    let aim = match request.orientation.as_deref().unwrap_or("fixed") {
        "free" => Aim::Free,
        "fixed" => Aim::AsAtFirst,
        "normal" => {
            canonical_normals = crate::solve::normals_of(&path, &request.placement()?, &samples)?;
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
    let solved = match (tolerance, aim) {
        (Some(t), Aim::Given(normals)) => arm.tilt_for(&samples, normals, t).map(|(_, q)| q),
        _ => arm.joints_aimed(&samples, aim, |_| {}),
    };
    Ok(match solved {
        Ok(q) => {
            let margin = arm.limit_margin(&q);
            let tilt = match (tolerance, aim) {
                (Some(t), Aim::Given(normals)) => {
                    Some(crate::solve::tilt_report(&arm, &samples, &q, normals, t)?)
                }
                _ => None,
            };
            ReachReport {
                max_tilt_deg: tilt.as_ref().map(|t| t.max_deg),
                max_tilt_at_s_m: tilt.as_ref().map(|t| t.at_s_m),
                tilt_deg: tilt.map(|t| t.tilt_deg),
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
                tilt_deg: None,
                max_tilt_deg: None,
                max_tilt_at_s_m: None,
            }
        }
        Err(e) => return Err(e),
    })
}
