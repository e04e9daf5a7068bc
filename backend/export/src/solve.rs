//! The joints of an export: solved on the arm the request names (or the
//! built-in two-link arm) on one branch, then held within every joint's
//! velocity and acceleration limits (`joint_timing`).

use std::collections::BTreeMap;

use silc_learner::kinematics::ArmSpec;

use crate::joint_timing::{
    DEFAULT_JOINT_PERIOD_S, JointBounds, JointLimit, Solve, hold_joint_limits,
};
use silc_learner::PathSpec;

use crate::joint_timing::TiltReport;
use crate::{
    Aim, Canonical, ExportError, Format, JointTiming, PathSample, Placement, Tilt, UrdfArm,
    two_link_joints,
};

/// What the joint step takes of an export request.
#[derive(Debug, Clone, Default)]
pub(crate) struct JointRequest<'a> {
    pub end_joint: Option<&'a str>,
    /// `fixed`, `normal` or `free` (checked here).
    pub orientation: &'a str,
    pub start_rad: Option<Vec<f64>>,
    pub max_joint_acceleration_rad_s2: Option<&'a str>,
    pub min_velocity_m_s: Option<f64>,
    pub tilt_tolerance_rad: Option<f64>,
}

/// An arm's URDF for an export, the request's field that gave it, and the
/// arm's datasheet accelerations where its library has them.
pub(crate) struct ArmUrdf<'a> {
    pub text: std::borrow::Cow<'a, str>,
    pub field: &'static str,
    pub datasheet: Option<(std::collections::BTreeMap<String, f64>, String)>,
}

/// [`tool_along_normals`] of `samples` along `nominal`, placed by `frame`.
pub(crate) fn normals_of(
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

/// The most samples a joint trajectory is solved for (inverse kinematics
/// sample by sample).
pub const MAX_JOINT_SAMPLES: usize = 100_000;

/// The built-in two-link arm's joint velocity limit (rad/s): silc's own
/// simulated arm, about as fast as a Sawyer's shoulder (1.74 rad/s).
pub const TWO_LINK_MAX_VELOCITY_RAD_S: f64 = 1.7;
/// The built-in two-link arm's joint acceleration limit (rad/s²).
pub const TWO_LINK_MAX_ACCELERATION_RAD_S2: f64 = 5.0;
/// A joint's acceleration limit where neither the request nor the arm's
/// datasheet gives one (rad/s²): cautious, as MoveIt's time
/// parameterisation defaults to.
pub const DEFAULT_JOINT_ACCELERATION_RAD_S2: f64 = 1.0;

/// The joints solved for an export.
#[derive(Debug, Default)]
pub(crate) struct Solved {
    pub names: Vec<String>,
    pub positions: Vec<Vec<f64>>,
    /// The samples the joints are on, where holding the limits re-timed
    /// the path.
    pub samples: Option<Vec<PathSample>>,
    pub timing: Option<JointTiming>,
}

/// The tool's orientation along `samples` as `orientation` says: the path's
/// normals where it is `normal`.
fn normals_for(
    orientation: &str,
    c: &Canonical,
    samples: &[PathSample],
) -> Result<Option<Vec<[f64; 4]>>, ExportError> {
    match orientation {
        "normal" => normals_of(&c.nominal_path, &c.frame, samples).map(Some),
        _ => Ok(None),
    }
}

fn aim<'a>(orientation: &str, normals: Option<&'a [[f64; 4]]>) -> Aim<'a> {
    match (orientation, normals) {
        (_, Some(n)) => Aim::Given(n),
        ("free", None) => Aim::Free,
        _ => Aim::AsAtFirst,
    }
}

/// The joint names and positions of `canonical`'s samples on the arm of
/// `urdf`, on one branch from the request's start angles, the tool aimed
/// as the request says; a joint trajectory (and a timed URScript) held
/// within the joints' limits along `untimed`.
pub(crate) fn on_urdf_arm(
    request: &JointRequest<'_>,
    format: Format,
    urdf: &ArmUrdf<'_>,
    canonical: &Canonical,
    untimed: &[PathSample],
    progress: &crate::Progress,
) -> Result<Solved, ExportError> {
    let mut arm = UrdfArm::new(&urdf.text, request.end_joint)?;
    if format == Format::Urscript && arm.base_frame != "base" {
        return Err(ExportError::invalid(
            urdf.field,
            format!(
                "URScript runs on a Universal Robots controller: {} has no UR base frame (a link `base`)",
                arm.robot_name
            ),
        ));
    }
    if let Some(q) = request.start_rad.clone() {
        arm = arm.starting_at(q)?;
    }
    let orientation = request.orientation;
    if !matches!(orientation, "free" | "fixed" | "normal") {
        return Err(ExportError::invalid(
            "orientation",
            format!("{orientation:?} is none of free, fixed, normal"),
        ));
    }
    if request.tilt_tolerance_rad.is_some() && orientation != "normal" {
        return Err(ExportError::invalid(
            "tilt_tolerance_deg",
            "a tilt from the normal: give orientation=normal",
        ));
    }
    let exact = normals_for(orientation, canonical, &canonical.samples)?;
    let (tilt, positions) = match (request.tilt_tolerance_rad, &exact) {
        (Some(t), Some(n)) => arm.tilt_for(&canonical.samples, n, t)?,
        _ => (
            Tilt::NONE,
            arm.joints_aimed(
                &canonical.samples,
                aim(orientation, exact.as_deref()),
                |f| {
                    progress.set(0.2 + 0.7 * f);
                },
            )?,
        ),
    };
    let names = arm.joint_names.clone();
    // URScript's `movel` through poses is timed by the controller, for its
    // own limits.
    if format == Format::Urscript && canonical.limits.is_none() {
        if request.tilt_tolerance_rad.is_some() {
            return Err(ExportError::invalid(
                "tilt_tolerance_deg",
                "a tilted URScript is a timed one (max_velocity_m_s, max_acceleration_m_s2, sample_period_s), where the tilt is reported",
            ));
        }
        return Ok(Solved {
            names,
            positions,
            ..Solved::default()
        });
    }
    let joints = urdf_joint_limits(&arm, request, urdf)?;
    let first = positions.first().cloned().unwrap_or_default();
    let mut solve = |samples: &[PathSample]| {
        let normals =
            normals_for(orientation, canonical, samples)?.map(|n| tilt.apply(samples, &n));
        arm.joints_from(samples, &first, aim(orientation, normals.as_deref()))
    };
    let mut solved = held(
        request, canonical, untimed, names, positions, &joints, &mut solve,
    )?;
    if let (Some(t), Some(timing), Some(samples)) = (
        request.tilt_tolerance_rad,
        solved.timing.as_mut(),
        solved.samples.as_ref(),
    ) {
        let normals = normals_for(orientation, canonical, samples)?.unwrap_or_default();
        timing.tilt = Some(tilt_report(&arm, samples, &solved.positions, &normals, t)?);
    }
    Ok(solved)
}

/// How far the tool of `arm` at `positions` is tilted from `normals` along
/// `samples`.
///
/// # Errors
/// A posture forward kinematics cannot take.
pub(crate) fn tilt_report(
    arm: &UrdfArm,
    samples: &[PathSample],
    positions: &[Vec<f64>],
    normals: &[[f64; 4]],
    tolerance_rad: f64,
) -> Result<TiltReport, ExportError> {
    let z_of = |q: [f64; 4]| crate::joints::quaternion(q) * k::nalgebra::Vector3::z();
    let mut tilt_deg = Vec::with_capacity(samples.len());
    for (q, n) in positions.iter().zip(normals) {
        let (_, r) = arm.forward_pose(q)?;
        let cos = z_of(r).dot(&z_of(*n)).clamp(-1.0, 1.0);
        tilt_deg.push(cos.acos().to_degrees());
    }
    let (at, max) =
        tilt_deg.iter().enumerate().fold(
            (0, 0.0f64),
            |(i, m), (k, t)| if *t > m { (k, *t) } else { (i, m) },
        );
    Ok(TiltReport {
        // As asked (degrees to radians and back, without the round-off).
        tolerance_deg: (tolerance_rad.to_degrees() * 1e9).round() / 1e9,
        max_deg: max,
        at_s_m: samples.get(at).map_or(0.0, |s| s.s_m),
        // Leaning by what the per-point line shows (0.01°, rounded).
        tilted_samples: tilt_deg.iter().filter(|t| **t >= 0.005).count(),
        samples: samples.len(),
        tilt_deg,
    })
}

/// The two-link arm's joint angles of `canonical`'s samples, held within
/// its joints' limits along `untimed`.
pub(crate) fn on_two_link_arm(
    request: &JointRequest<'_>,
    canonical: &Canonical,
    untimed: &[PathSample],
) -> Result<Solved, ExportError> {
    let arm = ArmSpec::default();
    let angles = |samples: &[PathSample]| {
        two_link_joints(samples, &arm).map(|q| q.iter().map(|q| q.to_vec()).collect::<Vec<_>>())
    };
    let positions = angles(&canonical.samples)?;
    let names: Vec<String> = vec!["joint1".into(), "joint2".into()];
    let velocity = vec![TWO_LINK_MAX_VELOCITY_RAD_S; 2];
    let datasheet = (
        names
            .iter()
            .map(|n| (n.clone(), TWO_LINK_MAX_ACCELERATION_RAD_S2))
            .collect(),
        "the built-in two-link arm's own limits".to_owned(),
    );
    let joints = joint_limits(&names, &velocity, request, Some(&datasheet))?;
    let mut solve = |samples: &[PathSample]| angles(samples);
    held(
        request, canonical, untimed, names, positions, &joints, &mut solve,
    )
}

/// `positions` (solved on `canonical`'s samples) held within `joints`.
fn held(
    request: &JointRequest<'_>,
    canonical: &Canonical,
    untimed: &[PathSample],
    names: Vec<String>,
    positions: Vec<Vec<f64>>,
    joints: &(Vec<JointLimit>, String),
    solve: &mut Solve<'_>,
) -> Result<Solved, ExportError> {
    let timed = canonical
        .limits
        .as_ref()
        .filter(|_| canonical.samples.first().is_some_and(|s| s.t_s.is_some()))
        .map(|l| (canonical.samples.as_slice(), l));
    if let Some(floor) = request.min_velocity_m_s {
        if !(floor.is_finite() && floor > 0.0) {
            return Err(ExportError::invalid(
                "min_velocity_m_s",
                format!("must be finite and > 0, got {floor}"),
            ));
        }
        let Some((_, limits)) = timed else {
            return Err(ExportError::invalid(
                "min_velocity_m_s",
                "only for a timed path (with max_velocity_m_s, max_acceleration_m_s2 and sample_period_s)",
            ));
        };
        if floor > limits.max_velocity_m_s {
            return Err(ExportError::invalid(
                "min_velocity_m_s",
                format!(
                    "{floor} m/s is above max_velocity_m_s = {} m/s: the path never goes that fast",
                    limits.max_velocity_m_s
                ),
            ));
        }
    }
    let bounds = JointBounds {
        joints: &joints.0,
        acceleration_source: &joints.1,
        min_velocity_m_s: request.min_velocity_m_s,
        max_samples: MAX_JOINT_SAMPLES,
    };
    let held = hold_joint_limits(
        untimed,
        timed,
        positions,
        &bounds,
        DEFAULT_JOINT_PERIOD_S,
        solve,
    )?;
    Ok(Solved {
        names,
        positions: held.positions,
        samples: Some(held.samples),
        timing: Some(held.timing),
    })
}

/// The URDF arm's joint limits: its URDF's velocities, the accelerations
/// from the request, the datasheet or the cautious default.
fn urdf_joint_limits(
    arm: &UrdfArm,
    request: &JointRequest<'_>,
    urdf: &ArmUrdf<'_>,
) -> Result<(Vec<JointLimit>, String), ExportError> {
    for (name, v) in arm.joint_names.iter().zip(&arm.velocity_limits) {
        if !(v.is_finite() && *v > 0.0) {
            return Err(ExportError::invalid(
                urdf.field,
                format!(
                    "{name} has no velocity limit in the URDF (<limit velocity=\"…\">): a joint trajectory needs one"
                ),
            ));
        }
    }
    joint_limits(
        &arm.joint_names,
        &arm.velocity_limits,
        request,
        urdf.datasheet.as_ref(),
    )
}

/// Every joint's limits, and where the accelerations come from: the
/// request's `max_joint_acceleration_rad_s2` (one for all, or one per
/// joint), else the datasheet's by joint name, else
/// [`DEFAULT_JOINT_ACCELERATION_RAD_S2`].
fn joint_limits(
    names: &[String],
    velocity: &[f64],
    request: &JointRequest<'_>,
    datasheet: Option<&(BTreeMap<String, f64>, String)>,
) -> Result<(Vec<JointLimit>, String), ExportError> {
    const FIELD: &str = "max_joint_acceleration_rad_s2";
    let (accelerations, source): (Vec<f64>, String) = match request.max_joint_acceleration_rad_s2 {
        Some(text) => {
            let given: Vec<f64> = text
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .ok()
                .filter(|v: &Vec<f64>| v.iter().all(|a| a.is_finite() && *a > 0.0))
                .ok_or_else(|| {
                    ExportError::invalid(FIELD, "comma-separated finite numbers > 0 (rad/s²)")
                })?;
            let all = match given.len() {
                1 => vec![given[0]; names.len()],
                n if n == names.len() => given,
                n => {
                    return Err(ExportError::invalid(
                        FIELD,
                        format!(
                            "{n} accelerations for the {} joints of the chain: give one for all or one each",
                            names.len()
                        ),
                    ));
                }
            };
            (all, format!("the request's {FIELD}"))
        }
        None => {
            let mut defaulted = Vec::new();
            let all = names
                .iter()
                .map(|n| {
                    datasheet
                        .and_then(|(d, _)| d.get(n).copied())
                        .unwrap_or_else(|| {
                            defaulted.push(n.as_str());
                            DEFAULT_JOINT_ACCELERATION_RAD_S2
                        })
                })
                .collect();
            let source = match (datasheet, defaulted.is_empty()) {
                (Some((_, from)), true) => from.clone(),
                (_, false) => format!(
                    "a cautious {DEFAULT_JOINT_ACCELERATION_RAD_S2} rad/s^2 for {} (no datasheet: give {FIELD})",
                    defaulted.join(", ")
                ),
                (None, true) => String::new(),
            };
            (all, source)
        }
    };
    Ok((
        names
            .iter()
            .zip(velocity)
            .zip(accelerations)
            .map(|((name, &v), a)| JointLimit {
                name: name.clone(),
                max_velocity_rad_s: v,
                max_acceleration_rad_s2: a,
            })
            .collect(),
        source,
    ))
}
