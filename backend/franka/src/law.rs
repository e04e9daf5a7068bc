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
    /// Damped on the arm's own inertia at the flange (about 3 kg along the
    /// lightest direction, 0.07 kg·m² about the lightest rotation: links
    /// and rotors), a damping bandwidth `d / I` of at most about 60 rad/s,
    /// so that commands arriving late by up to
    /// [`TOLERATED_DELAY_S`] do not make it ring (a damping of 10 N·m·s/rad
    /// on 0.07 kg·m², 140 rad/s, did).
    fn default() -> Self {
        Self {
            translation_n_m: 3000.0,
            translation_n_s_m: 130.0,
            rotation_nm_rad: 50.0,
            rotation_nm_s_rad: 4.0,
            posture_nm_rad: 5.0,
            posture_nm_s_rad: 4.0,
        }
    }
}

/// How late a command may reach the arm, in effect, with every loop here
/// still stable and damped (s): the cycle's 1 ms many times over, for a
/// controller host (or a simulator) that is sometimes slow. A gain is only
/// as good as the delay it tolerates: the damping bandwidth `d / I` of
/// each loop stays well under `1 / delay`.
pub const TOLERATED_DELAY_S: f64 = 0.01;

/// The reflected inertia of each joint's rotor (kg·m²), as the simulated
/// arm has it: the model franka-rs builds from the arm's URDF has the
/// links' inertias only, and without it the wrist's joints look a
/// hundredth as heavy as they are.
pub const ROTOR_INERTIA_KG_M2: f64 = 0.1;

/// The motion to the start pose: the joints' error a critically damped
/// second order of this natural frequency (rad/s), through the arm's own
/// inertia. Through its inertia, not joint by joint: at the ready posture
/// joints 1 and 3 are aligned, and turning them against each other moves
/// almost nothing; gains per joint (libfranka's example's, 600 N·m/rad and
/// 50 N·m·s/rad) made that motion ring when commands came a few
/// milliseconds late.
pub const JOINT_BANDWIDTH_RAD_S: f64 = 20.0;

/// The arm's joint-space inertia, rotors included, from the model's mass
/// matrix (column-major).
fn joint_inertia(mass: &[f64; 49]) -> SMatrix<f64, 7, 7> {
    SMatrix::<f64, 7, 7>::from_column_slice(mass)
        + SMatrix::<f64, 7, 7>::identity() * ROTOR_INERTIA_KG_M2
}

/// The joints' acceleration that brings them to `q_d` moving at `dq_d`,
/// critically damped (rad/s²).
fn joint_servo(q: &Joints, dq: &Joints, q_d: &Joints, dq_d: &Joints) -> SVector<f64, 7> {
    let w = JOINT_BANDWIDTH_RAD_S;
    (joints(q_d) - joints(q)) * (w * w) + (joints(dq_d) - joints(dq)) * (2.0 * w)
}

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

/// Joint impedance towards `q_d` moving at `dq_d` through the arm's
/// inertia ([`JOINT_BANDWIDTH_RAD_S`]), with the Coriolis torques (the arm
/// compensates gravity itself).
pub fn joint_torques(
    model: &Model,
    state: &RobotState,
    q_d: &Joints,
    dq_d: &Joints,
) -> Option<Joints> {
    let inertia = joint_inertia(&model.mass(state));
    let servo = joint_servo(&state.q, &state.dq, q_d, dq_d);
    bounded(&(inertia * servo + joints(&model.coriolis(state))))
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

    type Matrix7 = SMatrix<f64, 7, 7>;

    /// The simulated FR3's joint-space inertia at the ready posture, rotors
    /// included (MuJoCo's, kg·m²): joints 1 and 3 aligned, their
    /// counter-rotation as light as 0.12 kg·m².
    #[rustfmt::skip]
    const READY_INERTIA: [f64; 49] = [
         1.3245, -0.0189,  1.1917, -0.0103,  0.0421, -0.0023,  0.0009,
        -0.0189,  2.6142, -0.0212, -1.137,  -0.0224, -0.0803, -0.0025,
         1.1917, -0.0212,  1.2917, -0.0103,  0.0421, -0.0023,  0.0009,
        -0.0103, -1.137,  -0.0103,  0.934,   0.0157,  0.0873,  0.0007,
         0.0421, -0.0224,  0.0421,  0.0157,  0.1275,  0.002,  -0.0001,
        -0.0023, -0.0803, -0.0023,  0.0873,  0.002,   0.1305,  0.0002,
         0.0009, -0.0025,  0.0009,  0.0007, -0.0001,  0.0002,  0.1001,
    ];

    /// Joints of inertia `inertia` driven by `law` (torques from the state
    /// `delay_s` old, once a millisecond), starting 0.1 rad off in every
    /// joint: how far off the furthest is after 3 s (infinite when it
    /// diverged).
    fn settles_with_delay<const N: usize>(
        inertia: &SMatrix<f64, N, N>,
        delay_s: f64,
        law: impl Fn(&SVector<f64, N>, &SVector<f64, N>) -> SVector<f64, N>,
    ) -> f64 {
        let lag = (delay_s / 1e-3).round() as usize;
        let inverse = inertia.try_inverse().unwrap();
        let mut x = SVector::<f64, N>::repeat(0.1);
        let mut v = SVector::<f64, N>::zeros();
        let mut seen = vec![(x, v); lag + 1];
        for cycle in 0..3000 {
            let (x_old, v_old) = seen[cycle % (lag + 1)];
            let tau = law(&x_old, &v_old);
            seen[cycle % (lag + 1)] = (x, v);
            for _ in 0..10 {
                v += inverse * tau * 1e-4;
                x += v * 1e-4;
            }
            if x.amax() > 1e3 || !x.amax().is_finite() {
                return f64::INFINITY;
            }
        }
        x.amax().max(v.amax() * 0.1)
    }

    #[test]
    fn every_loop_settles_with_its_commands_late() {
        let ready = Matrix7::from_column_slice(&READY_INERTIA);
        // What the law sees: the model's links (the arm's less its rotors)
        // and the rotors it adds back.
        let model = ready - Matrix7::identity() * ROTOR_INERTIA_KG_M2;
        let servo = |law_inertia: Matrix7| {
            move |x: &SVector<f64, 7>, v: &SVector<f64, 7>| {
                let mut mass = [0.0; 49];
                mass.copy_from_slice(law_inertia.as_slice());
                let zero = [0.0; 7];
                let q: Joints = x.as_slice().try_into().unwrap();
                let dq: Joints = v.as_slice().try_into().unwrap();
                joint_inertia(&mass) * joint_servo(&q, &dq, &zero, &zero)
            }
        };
        for delay_s in [0.0, 0.005, TOLERATED_DELAY_S] {
            // The arm heavier or lighter than the law takes it (a load, a
            // rotor that is not 0.1 kg·m²).
            for truth in [0.5, 1.0, 2.0] {
                let left = settles_with_delay(&(ready * truth), delay_s, servo(model));
                assert!(left < 1e-4, "joints ×{truth} at {delay_s} s: {left}");
            }
            // The Cartesian loop on the flange's lightest and heavier
            // directions, one axis at a time.
            let g = Gains::default();
            let translation = (g.translation_n_m, g.translation_n_s_m);
            let rotation = (g.rotation_nm_rad, g.rotation_nm_s_rad);
            for (inertia, (k, d)) in [
                (3.0, translation),
                (6.0, translation),
                (15.0, translation),
                (0.07, rotation),
                (0.13, rotation),
                (0.22, rotation),
            ] {
                let axis = SMatrix::<f64, 1, 1>::new(inertia);
                let spring = |x: &SVector<f64, 1>, v: &SVector<f64, 1>| -x * k - v * d;
                let left = settles_with_delay(&axis, delay_s, spring);
                assert!(
                    left < 1e-4,
                    "{k} and {d} on {inertia} at {delay_s} s: {left}"
                );
            }
        }
        // What the motion used before: libfranka's example gains, joint by
        // joint, ring on the ready posture's light modes with the
        // commands 5 ms late.
        let stiffness = joints(&[600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]);
        let damping = joints(&[50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0]);
        let per_joint = |x: &SVector<f64, 7>, v: &SVector<f64, 7>| {
            -x.component_mul(&stiffness) - v.component_mul(&damping)
        };
        assert!(settles_with_delay(&ready, 0.005, per_joint) > 1e-2);
    }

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
