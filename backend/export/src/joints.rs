//! Joint angles for an exported path: the built-in two-link arm (closed
//! form) and any arm from its URDF (`urdf-rs` and `k`, warm-started
//! numerical IK, checked by forward kinematics).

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
        self.joints_with_progress(samples, |_| {})
    }

    /// [`Self::joints`], telling `done` the share of samples solved.
    ///
    /// # Errors
    /// As [`Self::joints`].
    pub fn joints_with_progress(
        &self,
        samples: &[PathSample],
        done: impl Fn(f64),
    ) -> Result<Vec<Vec<f64>>, ExportError> {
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
        for (i, s) in samples.iter().enumerate() {
            if i % 64 == 0 {
                done(i as f64 / samples.len() as f64);
            }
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
