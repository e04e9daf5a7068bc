//! The torque laws the callback runs: a joint impedance for the motion to
//! the start pose, and the Cartesian impedance that follows the trial's
//! target with the posture held in the null space. Everything is on the
//! stack (fixed-size matrices): nothing here allocates.

use franka::{Frame, Model, RobotState};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::kinematics::{Joints, MAX_TORQUE_NM, Pose, orientation_error};

/// The inner loop's gains: stiff enough that the end effector is where the
/// target impedance puts it (3 kN/m: under 1 mm at 2 N), damped, the posture
/// softly held. (An operational-space loop through the arm's mass matrix
/// was tried and rang on the simulated arm, whose joints carry rotor
/// inertia the model served by the arm does not have.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    pub translation_n_m: f64,
    pub translation_n_s_m: f64,
    pub rotation_nm_rad: f64,
    pub rotation_nm_s_rad: f64,
    pub posture_nm_rad: f64,
    pub posture_nm_s_rad: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            translation_n_m: 3000.0,
            translation_n_s_m: 130.0,
            rotation_nm_rad: 50.0,
            rotation_nm_s_rad: 10.0,
            posture_nm_rad: 5.0,
            posture_nm_s_rad: 4.0,
        }
    }
}

/// libfranka's joint impedance example gains (N·m/rad, N·m·s/rad).
const JOINT_STIFFNESS: Joints = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0];
const JOINT_DAMPING: Joints = [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0];

fn joints(v: &[f64; 7]) -> SVector<f64, 7> {
    SVector::<f64, 7>::from_column_slice(v)
}

/// Torques within the arm's limits; `None` when one is not finite.
fn bounded(tau: &SVector<f64, 7>) -> Option<Joints> {
    let mut out = [0.0; 7];
    for j in 0..7 {
        if !tau[j].is_finite() {
            return None;
        }
        out[j] = tau[j].clamp(-MAX_TORQUE_NM[j], MAX_TORQUE_NM[j]);
    }
    Some(out)
}

/// Joint impedance towards `q_d` moving at `dq_d`, with the Coriolis
/// torques (the arm compensates gravity itself).
pub fn joint_torques(
    model: &Model,
    state: &RobotState,
    q_d: &Joints,
    dq_d: &Joints,
) -> Option<Joints> {
    let coriolis = joints(&model.coriolis(state));
    let mut tau = coriolis;
    for j in 0..7 {
        tau[j] +=
            JOINT_STIFFNESS[j] * (q_d[j] - state.q[j]) + JOINT_DAMPING[j] * (dq_d[j] - state.dq[j]);
    }
    bounded(&tau)
}

/// The end effector's measured motion at this state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    pub pose: Pose,
    /// Linear velocity (m/s, base frame).
    pub velocity: Vector3<f64>,
    jacobian: SMatrix<f64, 6, 7>,
    twist: SVector<f64, 6>,
}

impl Measured {
    pub fn of(model: &Model, state: &RobotState) -> Self {
        let jacobian = SMatrix::<f64, 6, 7>::from_column_slice(
            &model.zero_jacobian(Frame::EndEffector, state),
        );
        let twist = jacobian * joints(&state.dq);
        Self {
            pose: Pose::from_transform(&state.O_T_EE),
            velocity: twist.fixed_rows::<3>(0).into_owned(),
            jacobian,
            twist,
        }
    }
}

/// Where the end effector is to be: position and velocity (base frame),
/// and the tool's orientation (held still).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub rotation: Matrix3<f64>,
}

impl Target {
    /// Still at `position` with the tool at `rotation`.
    pub fn still(position: Vector3<f64>, rotation: Matrix3<f64>) -> Self {
        Self {
            position,
            velocity: Vector3::zeros(),
            rotation,
        }
    }
}

/// Cartesian impedance towards `target`, `τ = Jᵀ·(K·e + D·ė)`, the
/// posture pulled towards `posture` in the null space of the task, with
/// the Coriolis torques (the arm compensates gravity itself).
pub fn cartesian_torques(
    model: &Model,
    state: &RobotState,
    measured: &Measured,
    gains: &Gains,
    target: &Target,
    posture: &Joints,
) -> Option<Joints> {
    let j = &measured.jacobian;
    let mut force = SVector::<f64, 6>::zeros();
    let dp = target.position - measured.pose.position;
    let dr = orientation_error(&measured.pose.rotation, &target.rotation);
    let dv = target.velocity - measured.twist.fixed_rows::<3>(0);
    let dw = -measured.twist.fixed_rows::<3>(3);
    force
        .fixed_rows_mut::<3>(0)
        .copy_from(&(dp * gains.translation_n_m + dv * gains.translation_n_s_m));
    force
        .fixed_rows_mut::<3>(3)
        .copy_from(&(dr * gains.rotation_nm_rad + dw * gains.rotation_nm_s_rad));
    let task = j.transpose() * force;
    // Null space of the task: I − Jᵀ·(J·Jᵀ)⁻¹·J, damped near singularities.
    let jjt = j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * 1e-4;
    let null = match jjt.try_inverse() {
        Some(inv) => SMatrix::<f64, 7, 7>::identity() - j.transpose() * inv * j,
        None => SMatrix::<f64, 7, 7>::zeros(),
    };
    let q = joints(&state.q);
    let dq = joints(&state.dq);
    let pull = (joints(posture) - q) * gains.posture_nm_rad - dq * gains.posture_nm_s_rad;
    let tau = task + null * pull + joints(&model.coriolis(state));
    bounded(&tau)
}

/// A minimum-jerk profile over `[0, 1]`: its value and rate at `t / T`
/// (rate per second, for a duration `duration_s`).
pub fn min_jerk(t_s: f64, duration_s: f64) -> (f64, f64) {
    if duration_s <= 0.0 || t_s >= duration_s {
        return (1.0, 0.0);
    }
    let x = (t_s / duration_s).max(0.0);
    let value = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
    let rate = 30.0 * x * x * (1.0 - x) * (1.0 - x) / duration_s;
    (value, rate)
}

/// How long a minimum-jerk joint motion over `from → to` takes so that no
/// joint moves faster than `max_rad_s` (at least `min_s`).
pub fn joint_motion_duration(from: &Joints, to: &Joints, max_rad_s: f64, min_s: f64) -> f64 {
    let largest = (0..7).map(|j| (to[j] - from[j]).abs()).fold(0.0, f64::max);
    // The profile's peak rate is 15/8 of the mean.
    (1.875 * largest / max_rad_s).max(min_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_minimum_jerk_profile_starts_and_ends_at_rest() {
        assert_eq!(min_jerk(0.0, 2.0), (0.0, 0.0));
        assert_eq!(min_jerk(2.0, 2.0), (1.0, 0.0));
        let (half, peak) = min_jerk(1.0, 2.0);
        assert!((half - 0.5).abs() < 1e-12);
        assert!((peak - 1.875 / 2.0).abs() < 1e-12);
        // Its rate integrates to its value.
        let n = 20_000;
        let sum: f64 = (0..n)
            .map(|i| min_jerk((i as f64 + 0.5) * 2.0 / n as f64, 2.0).1 * 2.0 / n as f64)
            .sum();
        assert!((sum - 1.0).abs() < 1e-6, "{sum}");
    }

    #[test]
    fn a_joint_motion_keeps_under_its_speed() {
        let from = [0.0; 7];
        let mut to = [0.0; 7];
        to[3] = -1.0;
        let t = joint_motion_duration(&from, &to, 0.5, 1.0);
        assert!((t - 3.75).abs() < 1e-12);
        let peak = min_jerk(t / 2.0, t).1 * 1.0;
        assert!(peak <= 0.5 + 1e-12);
        assert_eq!(joint_motion_duration(&from, &from, 0.5, 1.0), 1.0);
    }
}
