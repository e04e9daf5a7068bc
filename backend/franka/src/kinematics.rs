//! The arm's kinematics from its own model (the URDF the arm serves):
//! poses, an inverse kinematics for the start pose, and the reach check
//! that refuses a path the arm cannot follow before it moves.

use std::sync::Arc;

use franka::{FciVersion, Frame, Model};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::placement::PlacedPath;

pub type Joints = [f64; 7];

/// The arm's ready posture (FR3 and FER): elbow up, the tool pointing down.
pub const READY: Joints = [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785];

/// How far inside its position limits a joint stays in a solution (rad).
pub const LIMIT_INSET_RAD: f64 = 0.05;

/// The most torque each joint may be commanded (N·m): the FR3's and FER's
/// limits (87 on the four big joints, 12 on the wrist).
pub const MAX_TORQUE_NM: Joints = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// A pose: position and orientation of the end effector in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub position: Vector3<f64>,
    pub rotation: Matrix3<f64>,
}

impl Pose {
    /// From a column-major 4x4 transform (`O_T_EE`).
    pub fn from_transform(t: &[f64; 16]) -> Self {
        Self {
            position: Vector3::new(t[12], t[13], t[14]),
            rotation: Matrix3::new(t[0], t[4], t[8], t[1], t[5], t[9], t[2], t[6], t[10]),
        }
    }
}

/// The rotation that takes `rotation` to `target`, as a rotation vector in
/// the base frame (small-angle: exact in direction, `sin θ` in size).
pub fn orientation_error(rotation: &Matrix3<f64>, target: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * (0..3).fold(Vector3::zeros(), |e, i| {
        e + rotation.column(i).cross(&target.column(i))
    })
}

/// The arm's model and limits.
#[derive(Clone)]
pub struct Kinematics {
    model: Arc<Model>,
    /// Flange to end effector and end effector to stiffness frame, as the
    /// arm reports them (set in Desk for the mounted tool).
    f_t_ee: [f64; 16],
    ee_t_k: [f64; 16],
    /// Joint position limits (rad), lower and upper.
    pub limits: (Joints, Joints),
}

impl std::fmt::Debug for Kinematics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Kinematics")
            .field("limits", &self.limits)
            .finish_non_exhaustive()
    }
}

/// Why a pose has no joint solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Unreachable {
    /// How far from the pose the best solution ended (m, rad).
    pub position_error_m: f64,
    pub orientation_error_rad: f64,
}

impl Kinematics {
    pub fn new(
        model: Arc<Model>,
        version: FciVersion,
        f_t_ee: [f64; 16],
        ee_t_k: [f64; 16],
    ) -> Self {
        let limits = match version {
            FciVersion::V5 => franka::rate_limiting::fer::JOINT_POSITION_LIMITS,
            FciVersion::V10 => franka::rate_limiting::JOINT_POSITION_LIMITS,
        };
        Self {
            model,
            f_t_ee,
            ee_t_k,
            limits,
        }
    }

    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The end effector's pose at `q`.
    pub fn pose(&self, q: &Joints) -> Pose {
        Pose::from_transform(
            &self
                .model
                .pose_q(Frame::EndEffector, q, &self.f_t_ee, &self.ee_t_k),
        )
    }

    fn jacobian(&self, q: &Joints) -> SMatrix<f64, 6, 7> {
        SMatrix::<f64, 6, 7>::from_column_slice(&self.model.zero_jacobian_q(
            Frame::EndEffector,
            q,
            &self.f_t_ee,
            &self.ee_t_k,
        ))
    }

    /// The first joint that is within `margin` of a limit at `q`.
    pub fn near_limit(&self, q: &Joints, margin: f64) -> Option<usize> {
        (0..7).find(|&j| q[j] < self.limits.0[j] + margin || q[j] > self.limits.1[j] - margin)
    }

    /// Joint angles that put the end effector at `target`, from `seed`, by
    /// damped least squares with the posture pulled towards `seed` in the
    /// null space; inside the limits by [`LIMIT_INSET_RAD`].
    ///
    /// # Errors
    /// No solution within 0.5 mm and 5 mrad.
    pub fn solve(&self, target: &Pose, seed: &Joints) -> Result<Joints, Unreachable> {
        const DAMPING: f64 = 0.02;
        let mut q = *seed;
        let clamp = |q: &mut Joints| {
            for j in 0..7 {
                q[j] = q[j].clamp(
                    self.limits.0[j] + LIMIT_INSET_RAD,
                    self.limits.1[j] - LIMIT_INSET_RAD,
                );
            }
        };
        clamp(&mut q);
        let seed_v = SVector::<f64, 7>::from_column_slice(seed);
        let mut best = Unreachable {
            position_error_m: f64::INFINITY,
            orientation_error_rad: f64::INFINITY,
        };
        for _ in 0..400 {
            let pose = self.pose(&q);
            let dp = target.position - pose.position;
            let dr = orientation_error(&pose.rotation, &target.rotation);
            best = Unreachable {
                position_error_m: dp.norm(),
                orientation_error_rad: dr.norm(),
            };
            if best.position_error_m < 5e-4 && best.orientation_error_rad < 5e-3 {
                // Polish: a few more steps cost nothing and leave micrometres.
                if best.position_error_m < 1e-6 && best.orientation_error_rad < 1e-5 {
                    return Ok(q);
                }
            }
            let mut e = SVector::<f64, 6>::zeros();
            e.fixed_rows_mut::<3>(0).copy_from(&dp);
            e.fixed_rows_mut::<3>(3).copy_from(&dr);
            let j = self.jacobian(&q);
            let jjt = j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * DAMPING * DAMPING;
            let Some(inv) = jjt.try_inverse() else {
                break;
            };
            let pinv = j.transpose() * inv;
            let qv = SVector::<f64, 7>::from_column_slice(&q);
            let null = (SMatrix::<f64, 7, 7>::identity() - pinv * j) * (seed_v - qv) * 0.1;
            let mut dq = pinv * e + null;
            let largest = dq.amax();
            if largest > 0.2 {
                dq *= 0.2 / largest;
            }
            for k in 0..7 {
                q[k] += dq[k];
            }
            clamp(&mut q);
        }
        if best.position_error_m < 5e-4 && best.orientation_error_rad < 5e-3 {
            return Ok(q);
        }
        Err(best)
    }

    /// Checks that the end effector can follow `path` displaced by
    /// `offsets` with the orientation `rotation`, point by point every
    /// `step_m`; returns the joints at its start.
    ///
    /// # Errors
    /// The first place it cannot reach: `s` and the base-frame point.
    pub fn check_reach(
        &self,
        path: &PlacedPath,
        offsets: &[f64],
        rotation: &Matrix3<f64>,
        seed: &Joints,
        step_m: f64,
    ) -> Result<Joints, String> {
        let steps = (path.length() / step_m).ceil().max(1.0) as usize;
        let mut q = *seed;
        let mut start = None;
        for i in 0..=steps {
            let s = path.length() * i as f64 / steps as f64;
            let target = Pose {
                position: path.to_base(s, offsets),
                rotation: *rotation,
            };
            q = self.solve(&target, &q).map_err(|u| {
                let p = target.position;
                format!(
                    "the arm cannot reach the path at s = {s:.3} m (base frame ({:.3}, {:.3}, {:.3}) m; {:.1} mm short)",
                    p.x,
                    p.y,
                    p.z,
                    u.position_error_m * 1e3
                )
            })?;
            start.get_or_insert(q);
        }
        Ok(start.unwrap_or(q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_orientation_error_is_the_rotation_between_two_frames() {
        let a = Matrix3::identity();
        let b = *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.1).matrix();
        let e = orientation_error(&a, &b);
        assert!(
            (e - Vector3::new(0.0, 0.0, 0.1_f64.sin())).norm() < 1e-12,
            "{e}"
        );
        assert!(orientation_error(&b, &b).norm() < 1e-15);
    }

    #[test]
    fn a_transform_reads_column_major() {
        let mut t = [0.0; 16];
        // Rotation: 90° about z (x -> y), translation (1, 2, 3).
        t[1] = 1.0;
        t[4] = -1.0;
        t[10] = 1.0;
        t[12] = 1.0;
        t[13] = 2.0;
        t[14] = 3.0;
        t[15] = 1.0;
        let p = Pose::from_transform(&t);
        assert_eq!(p.position, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(p.rotation * Vector3::x(), Vector3::y());
    }
}
