//! Joint angles for an exported path: the built-in two-link arm (closed
//! form) and any arm from its URDF (`urdf-rs` and `k`, warm-started
//! numerical IK, checked by forward kinematics; the UR family in closed
//! form, on the branch sequence that works over the whole path).

mod closed;
mod tilt;

pub use closed::ClosedForm;
pub use tilt::Tilt;

use std::f64::consts::PI;

use crate::{ExportError, PathSample};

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

/// How the tool is turned along the path.
#[derive(Debug, Clone, Copy)]
pub enum Aim<'a> {
    /// Any way: position only.
    Free,
    /// As it is at the first point, all along.
    AsAtFirst,
    /// Sample by sample, as quaternions `[w, x, y, z]` in the target frame.
    Given(&'a [[f64; 4]]),
}

/// How far off its orientation an aimed pose may be (rad).
pub const ORIENTATION_TOLERANCE_RAD: f64 = 1e-6;

/// A target arm from a URDF: its joints from the root to `end_joint`.
pub struct UrdfArm {
    arm: k::SerialChain<f64>,
    /// The same chain without joint limits: which limit stops a point.
    free: k::SerialChain<f64>,
    /// The URDF's robot name.
    pub robot_name: String,
    pub joint_names: Vec<String>,
    /// The joint the chain ends at (a fixed one where the tool frame is).
    pub end_joint: String,
    /// Every link of the URDF: each may end the chain (`end_joint`).
    pub links: Vec<String>,
    /// The frame targets are given in, relative to the chain's root: a
    /// Universal Robots URDF's `base` link (the controller's base frame,
    /// turned 180° about z from ROS's `base_link`), so that one placement
    /// puts a URDF joint trajectory and a URScript program in the same
    /// place; the root itself otherwise.
    base: k::Isometry3<f64>,
    /// The name of that frame.
    pub base_frame: String,
    /// Where the arm is now, if the request says: the first start.
    start: Option<Vec<f64>>,
    /// Every joint's position limits as the URDF gives them (the solve keeps
    /// [`POSITION_MARGIN_RAD`] inside them), none for a continuous joint.
    limits: Vec<Option<(f64, f64)>>,
    /// Every joint's velocity limit from the URDF (rad/s; 0 where it gives
    /// none).
    pub velocity_limits: Vec<f64>,
    /// The arm's closed-form kinematics, where it has one.
    closed: Option<ClosedForm>,
}

/// An orientation as the exports write it (`[w, x, y, z]`).
pub(crate) fn quaternion(q: [f64; 4]) -> k::UnitQuaternion<f64> {
    k::UnitQuaternion::from_quaternion(k::nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// How far inside its URDF's position limits a solved joint stays (rad): a
/// trajectory never starts or runs on a limit, where the arm's own limit
/// supervision would stop it.
pub const POSITION_MARGIN_RAD: f64 = 0.01;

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
        let end_joint = end_of_chain(&robot, end_joint)?;
        let end = chain.find(&end_joint).ok_or_else(|| {
            ExportError::invalid("end_joint", format!("no joint {end_joint:?} in the URDF"))
        })?;
        let full = k::SerialChain::from_end(end);
        let joint_names: Vec<String> = full.iter_joints().map(|j| j.name.clone()).collect();
        let limits: Vec<Option<(f64, f64)>> = full
            .iter_joints()
            .map(|j| j.limits.as_ref().map(|r| (r.min, r.max)))
            .collect();
        let velocity_limits = joint_names
            .iter()
            .map(|name| {
                robot
                    .joints
                    .iter()
                    .find(|j| &j.name == name)
                    .map_or(0.0, |j| j.limit.velocity)
            })
            .collect();
        // The chain the solve uses keeps inside every position limit.
        let mut kept = robot.clone();
        for j in &mut kept.joints {
            let range = j.limit.upper - j.limit.lower;
            if matches!(j.joint_type, urdf_rs::JointType::Revolute)
                && range > 4.0 * POSITION_MARGIN_RAD
            {
                j.limit.lower += POSITION_MARGIN_RAD;
                j.limit.upper -= POSITION_MARGIN_RAD;
            }
        }
        let kept_chain: k::Chain<f64> = (&kept).into();
        let arm = k::SerialChain::from_end(
            kept_chain
                .find(&end_joint)
                .ok_or_else(|| ExportError::invalid("end_joint", "lost inside the limits"))?,
        );
        let (base, base_frame) = controller_base(&robot);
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
        let mut arm = Self {
            arm,
            free,
            robot_name: robot.name.clone(),
            joint_names,
            end_joint,
            links: robot.links.iter().map(|l| l.name.clone()).collect(),
            base,
            base_frame,
            start: None,
            limits,
            velocity_limits,
            closed: None,
        };
        arm.closed = arm.fit_closed_form();
        Ok(arm)
    }

    /// Every joint's range as the solve keeps it (the margin inside the
    /// URDF's limits; a turn either way for a continuous joint).
    fn ranges(&self) -> Vec<(f64, f64)> {
        self.arm
            .iter_joints()
            .map(|j| match &j.limits {
                Some(r) => (r.min, r.max),
                None => (-PI, PI),
            })
            .collect()
    }

    /// The same arm, its solve starting from `q` (where the arm is now: one
    /// angle per movable joint of the chain, within its limits) before the
    /// other starts.
    ///
    /// # Errors
    /// The wrong number of angles, or one outside its joint's limits.
    pub fn starting_at(mut self, q: Vec<f64>) -> Result<Self, ExportError> {
        let joints: Vec<_> = self.joint_names.iter().zip(&self.limits).collect();
        if q.len() != joints.len() {
            return Err(ExportError::invalid(
                "start_rad",
                format!(
                    "{} angles for the {} joints of the chain",
                    q.len(),
                    joints.len()
                ),
            ));
        }
        for ((name, limits), v) in joints.iter().zip(&q) {
            if let Some((lo, hi)) = limits
                && !(lo..=hi).contains(&v)
            {
                return Err(ExportError::invalid(
                    "start_rad",
                    format!("{name} at {v:.4} rad is outside its limits {lo:.4}…{hi:.4}"),
                ));
            }
        }
        self.start = Some(q);
        Ok(self)
    }

    /// The end of the chain in the targets' frame for joint angles `q`.
    fn pose_at(&self, q: &[f64]) -> Result<k::Isometry3<f64>, ExportError> {
        self.arm
            .set_joint_positions(q)
            .map_err(|e| ExportError::invalid("joints", e.to_string()))?;
        Ok(self.base.inverse() * self.arm.end_transform())
    }

    /// Where the end of the chain is for joint angles `q` (m), within the
    /// joints' limits or not.
    ///
    /// # Errors
    /// `q` of the wrong length.
    pub fn forward(&self, q: &[f64]) -> Result<[f64; 3], ExportError> {
        let t = self.any_pose_at(q)?.translation.vector;
        Ok([t.x, t.y, t.z])
    }

    /// The end of the chain in the targets' frame for any joint angles `q`
    /// (the limits not checked).
    fn any_pose_at(&self, q: &[f64]) -> Result<k::Isometry3<f64>, ExportError> {
        self.free
            .set_joint_positions(q)
            .map_err(|e| ExportError::invalid("joints", e.to_string()))?;
        Ok(self.base.inverse() * self.free.end_transform())
    }

    /// Where the end of the chain is and how it is turned (a quaternion
    /// `[w, x, y, z]`) for joint angles `q`, within the joints' limits or
    /// not.
    ///
    /// # Errors
    /// `q` of the wrong length.
    pub fn forward_pose(&self, q: &[f64]) -> Result<([f64; 3], [f64; 4]), ExportError> {
        let pose = self.any_pose_at(q)?;
        let (t, r) = (pose.translation.vector, pose.rotation);
        Ok(([t.x, t.y, t.z], [r.w, r.i, r.j, r.k]))
    }

    /// Joint angles for every sample (position only: the tool's orientation
    /// is free), each solved from the previous one so that neighbouring
    /// samples never jump between branches; within the URDF's joint limits.
    ///
    /// # Errors
    /// Points the arm cannot reach, with how many and the first s.
    pub fn joints(&self, samples: &[PathSample]) -> Result<Vec<Vec<f64>>, ExportError> {
        self.joints_with_progress(samples, |_| {})
    }

    /// [`Self::joints_with_progress`] position only.
    ///
    /// # Errors
    /// As [`Self::joints`].
    pub fn joints_with_progress(
        &self,
        samples: &[PathSample],
        done: impl Fn(f64),
    ) -> Result<Vec<Vec<f64>>, ExportError> {
        self.joints_aimed(samples, Aim::Free, done)
    }

    /// Joint angles for every sample with the tool turned as `aim` says,
    /// telling `done` the share of samples solved.
    ///
    /// # Errors
    /// As [`Self::joints`]: a point counts as reached only in its pose.
    pub fn joints_aimed(
        &self,
        samples: &[PathSample],
        aim: Aim<'_>,
        done: impl Fn(f64),
    ) -> Result<Vec<Vec<f64>>, ExportError> {
        let mut seeds = self.seeds();
        // The closed form's refusal, where the numerical solve is tried
        // after it (the Panda's seventh joint held at one angle may not
        // follow a path the numerical solve, turning it, does).
        let mut closed_refusal = None;
        if let Some(closed) = &self.closed {
            match aim {
                // The tool turned as the path says: every sample's branches
                // in closed form, and the sequence over them that works.
                Aim::Given(_) | Aim::AsAtFirst => {
                    let rotations = self.rotations(samples, aim, &seeds)?;
                    match (
                        self.on_branches(closed, samples, &rotations, &seeds[0]),
                        closed,
                    ) {
                        (Ok(q), _) => return Ok(q),
                        (Err(e), ClosedForm::Ur(_)) => return Err(e),
                        (Err(e), ClosedForm::Panda(_)) => closed_refusal = Some(e),
                    }
                }
                // Position only: every branch of the first sample's pose is
                // a start of its own.
                Aim::Free => seeds.extend(self.branch_seeds(closed, samples, &seeds[0])),
            }
        }
        // Several starts (the arm's posture branches: elbow up or down, the
        // shoulder turned either way); a path is refused only when it fails
        // from every one, with the last start's full count and reason.
        let last = seeds.len() - 1;
        let mut refused = ExportError::invalid("frame", "no posture found");
        for (k, seed) in seeds.iter().enumerate() {
            let share = |f: f64| done((k as f64 + f) / seeds.len() as f64);
            match self.track(samples, seed, aim, k < last, &share) {
                Ok(q) => return Ok(q),
                // The last start's answer counts every point and says why.
                Err(e) if k == last => refused = e,
                Err(_) => {}
            }
        }
        Err(closed_refusal.unwrap_or(refused))
    }

    /// The least distance of any joint to its position limits over `q`
    /// (one posture per sample), in rad, and that joint's name; none where
    /// no joint has limits.
    pub fn limit_margin(&self, q: &[Vec<f64>]) -> Option<(f64, String)> {
        let mut least: Option<(f64, String)> = None;
        for posture in q {
            for ((name, range), v) in self.joint_names.iter().zip(&self.limits).zip(posture) {
                let Some((lo, hi)) = range else { continue };
                let m = (v - lo).min(hi - v);
                if least.as_ref().is_none_or(|(l, _)| m < *l) {
                    least = Some((m, (*name).clone()));
                }
            }
        }
        least
    }

    /// Where the first sample's solve may start: the middle of every
    /// joint's range (a bent, ready posture, not the stretched zero of
    /// many arms), zero where it is within the limits, and the middle with
    /// the joints turned a quarter of their range each way, alternately.
    fn seeds(&self) -> Vec<Vec<f64>> {
        let ranges = self.ranges();
        let mid: Vec<f64> = ranges.iter().map(|(a, b)| 0.5 * (a + b)).collect();
        let mut seeds: Vec<Vec<f64>> = self.start.iter().cloned().collect();
        seeds.push(mid.clone());
        let zero: Vec<f64> = ranges.iter().map(|(a, b)| 0.0_f64.clamp(*a, *b)).collect();
        if zero != mid {
            seeds.push(zero);
        }
        for sign in [1.0, -1.0] {
            for phase in 0..2 {
                seeds.push(
                    ranges
                        .iter()
                        .zip(&mid)
                        .enumerate()
                        .map(|(i, ((a, b), m))| {
                            let turn = if (i + phase) % 2 == 0 { sign } else { -sign };
                            m + turn * 0.25 * (b - a).min(2.0 * std::f64::consts::PI)
                        })
                        .collect(),
                );
            }
        }
        seeds
    }

    /// Joint angles for every sample, the first solved from `seed` (a
    /// posture of the same path: the branch it is on is kept), each next one
    /// from the previous, the tool turned as `aim` says.
    ///
    /// # Errors
    /// As [`Self::joints`].
    pub fn joints_from(
        &self,
        samples: &[PathSample],
        seed: &[f64],
        aim: Aim<'_>,
    ) -> Result<Vec<Vec<f64>>, ExportError> {
        match (&self.closed, aim) {
            // The UR family's branch is the seed's, in closed form. (A
            // Panda is tracked numerically from the seed: its seventh joint
            // may be held or turning, and the tracking keeps either the same
            // on every set of samples of the path.)
            (Some(closed @ ClosedForm::Ur(_)), Aim::Given(_) | Aim::AsAtFirst) => {
                let rotations = self.rotations(samples, aim, &[seed.to_vec()])?;
                self.on_branches(closed, samples, &rotations, seed)
            }
            _ => self.track(samples, seed, aim, false, &|_| {}),
        }
    }

    /// Tracks the samples from `seed`, each solved from the previous one;
    /// `quick`: give up at the first point it misses.
    fn track(
        &self,
        samples: &[PathSample],
        seed: &[f64],
        aim: Aim<'_>,
        quick: bool,
        done: &dyn Fn(f64),
    ) -> Result<Vec<Vec<f64>>, ExportError> {
        self.arm.set_joint_positions_clamped(seed);
        // From far away (the first sample, or to be sure of a first miss)
        // it may take hundreds of damped steps; from the neighbouring
        // sample's posture a few full Gauss–Newton steps (a damped step
        // there took ten times as many: the Panda's 60 s export 1.05 s →
        // 0.13 s).
        let cold = k::JacobianIkSolver::new(1e-8, 1.0, 0.5, 500);
        let warm = k::JacobianIkSolver::new(1e-8, 1.0, 1.0, 60);
        let position_only = k::Constraints {
            rotation_x: false,
            rotation_y: false,
            rotation_z: false,
            ..k::Constraints::default()
        };
        let full = k::Constraints::default();
        // `fixed`: the orientation the tool has at the first point.
        let mut held: Option<k::UnitQuaternion<f64>> = None;
        let mut out: Vec<Vec<f64>> = Vec::with_capacity(samples.len());
        let mut bad = Vec::new();
        let mut why = String::new();
        for (i, s) in samples.iter().enumerate() {
            if i % 64 == 0 {
                done(i as f64 / samples.len() as f64);
            }
            let [x, y, z] = s.position_m;
            let wanted = match aim {
                Aim::Free => None,
                Aim::AsAtFirst => held,
                Aim::Given(q) => q.get(i).map(|q| quaternion(*q)),
            };
            let constraints = if wanted.is_some() {
                &full
            } else {
                &position_only
            };
            let target = self.base
                * k::Isometry3::from_parts(
                    k::Translation3::new(x, y, z),
                    wanted.unwrap_or_else(k::UnitQuaternion::identity),
                );
            let solve = |solver: &k::JacobianIkSolver<f64>| {
                k::InverseKinematicsSolver::solve_with_constraints(
                    solver,
                    &self.arm,
                    &target,
                    constraints,
                )
                .is_ok()
            };
            // A posture already on the target within the solver's own
            // tolerance (the seed a re-timed path starts from) is kept as
            // it is: the solver would step from it all the same.
            let there = self.pose_at(&self.arm.joint_positions()).is_ok_and(|pose| {
                let p = pose.translation.vector;
                ((p.x - x).powi(2) + (p.y - y).powi(2) + (p.z - z).powi(2)).sqrt() < 1e-8
                    && wanted
                        .is_none_or(|w| pose.rotation.angle_to(&w) <= ORIENTATION_TOLERANCE_RAD)
            });
            let reached = there
                || if out.is_empty() {
                    solve(&cold)
                } else {
                    solve(&warm) || (bad.is_empty() && solve(&cold))
                };
            let q = self.arm.joint_positions();
            // Checked again: within every joint's limits (the forward pass
            // refuses positions outside them), on the point and, aimed, in
            // the pose.
            let pose = self.pose_at(&q).ok();
            let on_point = pose.is_some_and(|pose| {
                let p = pose.translation.vector;
                ((p.x - x).powi(2) + (p.y - y).powi(2) + (p.z - z).powi(2)).sqrt() <= 1e-6
                    && wanted
                        .is_none_or(|w| pose.rotation.angle_to(&w) <= ORIENTATION_TOLERANCE_RAD)
            });
            if matches!(aim, Aim::AsAtFirst) && held.is_none() && reached && on_point {
                held = pose.map(|pose| pose.rotation);
            }
            if !reached || !on_point {
                if quick {
                    return Err(ExportError::invalid(
                        "frame",
                        format!("missed at s = {:.4} m", s.s_m),
                    ));
                }
                if bad.is_empty() {
                    why = self.why_unreachable(out.last().unwrap_or(&q), &target, constraints);
                }
                bad.push(s.s_m);
            }
            out.push(q);
        }
        if let Some(first) = bad.first() {
            return Err(ExportError::Unreachable {
                message: format!(
                    "frame: {} point(s) the URDF arm cannot reach within its joint limits, the first at s = {first:.4} m ({why})",
                    bad.len()
                ),
                points_s_m: bad,
            });
        }
        Ok(out)
    }
}

/// The frame an export's targets are in: a link named `base` fixed to the
/// URDF's root (the Universal Robots convention: the controller's base
/// frame, where URScript poses are), else the root.
fn controller_base(robot: &urdf_rs::Robot) -> (k::Isometry3<f64>, String) {
    let parent_joint = |link: &str| robot.joints.iter().find(|j| j.child.link == link);
    let origin = |j: &urdf_rs::Joint| {
        let [x, y, z] = *j.origin.xyz;
        let [r, p, yaw] = *j.origin.rpy;
        k::Isometry3::from_parts(
            k::Translation3::new(x, y, z),
            k::UnitQuaternion::from_euler_angles(r, p, yaw),
        )
    };
    // From `base` up to the root, through fixed joints only.
    if robot.links.iter().any(|l| l.name == "base") {
        let mut pose = k::Isometry3::identity();
        let mut link = "base".to_owned();
        loop {
            let Some(j) = parent_joint(&link) else {
                return (pose, "base".into());
            };
            if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                break;
            }
            pose = origin(j) * pose;
            link.clone_from(&j.parent.link);
        }
    }
    let mut root = robot
        .links
        .first()
        .map(|l| l.name.clone())
        .unwrap_or_default();
    while let Some(j) = parent_joint(&root) {
        root.clone_from(&j.parent.link);
    }
    (k::Isometry3::identity(), root)
}

/// The joint the chain ends at: `asked` names a joint or a link (the end
/// is the joint whose child it is, fixed joints too); by default the tool
/// frame a user would pick — `tool0`, a TCP, a flange — where the URDF has
/// one, else its last movable joint that is not a gripper's finger.
///
/// # Errors
/// A name that is neither a joint nor a link of the URDF (the links are
/// listed); a URDF without a movable joint.
fn end_of_chain(robot: &urdf_rs::Robot, asked: Option<&str>) -> Result<String, ExportError> {
    let joint_to = |link: &str| {
        robot
            .joints
            .iter()
            .find(|j| j.child.link == link)
            .map(|j| j.name.clone())
    };
    if let Some(name) = asked {
        if robot.joints.iter().any(|j| j.name == name) {
            return Ok(name.to_owned());
        }
        return joint_to(name).ok_or_else(|| {
            let links: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
            ExportError::invalid(
                "end_joint",
                format!(
                    "no joint or link {name:?} in the URDF; its links: {}",
                    links.join(", ")
                ),
            )
        });
    }
    const TOOL_LINKS: [&str; 5] = ["tool0", "tcp", "flange", "ee_link", "tool"];
    for wanted in TOOL_LINKS {
        if let Some(j) = robot
            .links
            .iter()
            .find(|l| l.name == wanted || l.name.ends_with(&format!("_{wanted}")))
            .and_then(|l| joint_to(&l.name))
        {
            return Ok(j);
        }
    }
    let gripper = |name: &str| {
        let n = name.to_ascii_lowercase();
        n.contains("finger") || n.contains("gripper")
    };
    robot
        .joints
        .iter()
        .rfind(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed) && !gripper(&j.name))
        .map(|j| j.name.clone())
        .ok_or_else(|| ExportError::invalid("urdf", "has no movable joint"))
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
                    let over = if *v > r.max { v - r.max } else { r.min - v };
                    format!(
                        "{} would need {v:.4} rad, {over:.2e} rad past its limits {:.4}…{:.4}",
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

/// Joint names and angles per sample, for the joint trajectory, and how
/// its timing holds the joints' limits.
pub struct Joints<'a> {
    pub names: &'a [String],
    pub positions: &'a [Vec<f64>],
    pub timing: Option<&'a crate::JointTiming>,
}
