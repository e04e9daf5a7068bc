//! A two-link planar arm with full rigid-body dynamics,
//! `M(q)·q̈ + C(q, q̇)·q̇ + G(q) = τ − Jᵀ·F`, in a vertical plane, driven
//! through the operational space by the paper's controller eq. (8).
//!
//! Eq. (8), `u = M·Ẍr + C·Ẋr + (1 − v)·C·Ė + G − K·E + Fd`, gives the closed
//! loop eq. (9), `M(q)·Ë + v·C(q, q̇)·Ė + K·E = −Ef`: its inertia and damping
//! are the arm's own, and change with the pose and the speed. To give the
//! normal axis the session's target impedance `m, c, k` (eq. 10), the
//! controller here shapes the inertia with the measured force,
//!
//! `u = Mx·(Ẍr − Md⁻¹·(D·Ė + K·E + Ef)) + Cx·Ẋ + Gx + F`,
//!
//! which is eq. (8) exactly when `Md = Mx(q)` and `D = v·Cx(q, q̇)` (see
//! [`Arm::paper_eq8`] and its test). Along the path's tangent the target is a
//! stiff, critically damped tracker of the planned progress.

use nalgebra::{Matrix2, Vector2};

use silc_learner::{Impedance, NominalPath};

pub use silc_learner::kinematics::{ArmFault, ArmSpec};

use crate::error::SimError;
use crate::world::{Command, Measured, Plant};

/// The operational-space dynamics at one state: `Mx·Ẍ + Cx·Ẋ + Gx = u − F`.
#[derive(Debug, Clone, Copy)]
pub struct OperationalSpace {
    pub inertia: Matrix2<f64>,
    pub coriolis: Matrix2<f64>,
    pub gravity: Vector2<f64>,
}

/// The target impedance in the base frame, and the reference it holds to.
#[derive(Debug, Clone, Copy)]
pub struct Target {
    pub inertia: Matrix2<f64>,
    pub damping: Matrix2<f64>,
    pub stiffness: Matrix2<f64>,
    /// `Xr`, `Ẋr`, `Ẍr`.
    pub position: Vector2<f64>,
    pub velocity: Vector2<f64>,
    pub acceleration: Vector2<f64>,
    /// `Fd` in the base frame.
    pub desired_force: Vector2<f64>,
}

/// The arm: its build and its joint state.
#[derive(Debug, Clone)]
pub struct Arm {
    spec: ArmSpec,
    q: Vector2<f64>,
    qd: Vector2<f64>,
}

impl Arm {
    /// An arm at rest with its tool at `tool_m`.
    ///
    /// # Errors
    /// The point cannot be reached with the elbow up inside the joint ranges.
    pub fn at(spec: ArmSpec, tool_m: Vector2<f64>) -> Result<Self, ArmFault> {
        let q = spec.joints_at(tool_m)?;
        Ok(Self {
            spec,
            q,
            qd: Vector2::zeros(),
        })
    }

    pub fn spec(&self) -> &ArmSpec {
        &self.spec
    }

    pub fn joints(&self) -> (Vector2<f64>, Vector2<f64>) {
        (self.q, self.qd)
    }

    /// Tool position (m).
    pub fn tool(&self) -> Vector2<f64> {
        self.spec.forward_kinematics(&self.q)
    }

    /// Tool velocity (m/s).
    pub fn tool_velocity(&self) -> Vector2<f64> {
        self.spec.jacobian(&self.q) * self.qd
    }

    /// Joint ranges and the singularity margin.
    ///
    /// # Errors
    /// The first one violated.
    pub fn check(&self) -> Result<(), ArmFault> {
        self.spec.check_joints(&self.q)
    }

    /// The operational-space dynamics at the present state.
    pub fn operational_space(&self) -> OperationalSpace {
        let s = &self.spec;
        let (m, c, g) = joint_dynamics(s, &self.q, &self.qd);
        let j = s.jacobian(&self.q);
        let j_inv = j.try_inverse().unwrap_or_else(Matrix2::zeros);
        let j_inv_t = j_inv.transpose();
        let jd = s.jacobian_rate(&self.q, &self.qd);
        OperationalSpace {
            inertia: j_inv_t * m * j_inv,
            coriolis: j_inv_t * (c - m * j_inv * jd) * j_inv,
            gravity: j_inv_t * g,
        }
    }

    /// The operational-space force of the impedance controller with shaped
    /// inertia: `u = Mx·(Ẍr − Md⁻¹·(D·Ė + K·E + Ef)) + Cx·Ẋ + Gx + F`, where
    /// `force` is the measured `F` (what the environment takes from the tool).
    pub fn impedance_control(&self, target: &Target, force: &Vector2<f64>) -> Vector2<f64> {
        let os = self.operational_space();
        let x = self.tool();
        let xd = self.tool_velocity();
        let e = x - target.position;
        let ed = xd - target.velocity;
        let ef = force - target.desired_force;
        let md_inv = target
            .inertia
            .try_inverse()
            .unwrap_or_else(Matrix2::identity);
        let a = target.acceleration - md_inv * (target.damping * ed + target.stiffness * e + ef);
        os.inertia * a + os.coriolis * xd + os.gravity + force
    }

    /// The paper's eq. (8) as printed:
    /// `u = M·Ẍr + C·Ẋr + (1 − v)·C·Ė + G − K·E + Fd`, with the arm's own
    /// operational-space `M`, `C`, `G`.
    pub fn paper_eq8(&self, target: &Target, speed: f64) -> Vector2<f64> {
        let os = self.operational_space();
        let e = self.tool() - target.position;
        let ed = self.tool_velocity() - target.velocity;
        os.inertia * target.acceleration
            + os.coriolis * target.velocity
            + (1.0 - speed) * os.coriolis * ed
            + os.gravity
            - target.stiffness * e
            + target.desired_force
    }

    /// Applies the operational-space force `u` (as joint torques `Jᵀ·u`)
    /// with the environment taking `force` from the tool, both held over
    /// `dt_s`; integrates the rigid-body dynamics with RK4.
    ///
    /// # Errors
    /// A joint range or the singularity margin left during the step.
    pub fn step(
        &mut self,
        u: &Vector2<f64>,
        force: &Vector2<f64>,
        dt_s: f64,
    ) -> Result<(), ArmFault> {
        let spec = &self.spec;
        let tau = spec.jacobian(&self.q).transpose() * u;
        let accel = |q: &Vector2<f64>, qd: &Vector2<f64>| -> Vector2<f64> {
            let (m, c, g) = joint_dynamics(spec, q, qd);
            let rhs = tau - spec.jacobian(q).transpose() * force - c * qd - g;
            m.try_inverse().map_or_else(Vector2::zeros, |mi| mi * rhs)
        };
        let (q0, v0) = (self.q, self.qd);
        let k1v = accel(&q0, &v0);
        let k1q = v0;
        let k2v = accel(&(q0 + k1q * (dt_s / 2.0)), &(v0 + k1v * (dt_s / 2.0)));
        let k2q = v0 + k1v * (dt_s / 2.0);
        let k3v = accel(&(q0 + k2q * (dt_s / 2.0)), &(v0 + k2v * (dt_s / 2.0)));
        let k3q = v0 + k2v * (dt_s / 2.0);
        let k4v = accel(&(q0 + k3q * dt_s), &(v0 + k3v * dt_s));
        let k4q = v0 + k3v * dt_s;
        self.q = q0 + (k1q + 2.0 * k2q + 2.0 * k3q + k4q) * (dt_s / 6.0);
        self.qd = v0 + (k1v + 2.0 * k2v + 2.0 * k3v + k4v) * (dt_s / 6.0);
        self.check()
    }
}

/// `M(q)`, `C(q, q̇)` (with `C·q̇` the Coriolis and centrifugal torques)
/// and `G(q)` in joint space.
pub fn joint_dynamics(
    spec: &ArmSpec,
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
) -> (Matrix2<f64>, Matrix2<f64>, Vector2<f64>) {
    let [l1, l2] = spec.link_lengths_m;
    let [m1, m2] = spec.link_masses_kg;
    let (r1, r2) = (l1 / 2.0, l2 / 2.0);
    let (i1, i2) = (m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0);
    let (s2, c2) = q[1].sin_cos();
    let m11 = m1 * r1 * r1 + i1 + m2 * (l1 * l1 + r2 * r2 + 2.0 * l1 * r2 * c2) + i2;
    let m12 = m2 * (r2 * r2 + l1 * r2 * c2) + i2;
    let m22 = m2 * r2 * r2 + i2;
    let h = m2 * l1 * r2 * s2;
    let c = Matrix2::new(-h * qd[1], -h * (qd[0] + qd[1]), h * qd[0], 0.0);
    let g = spec.gravity_m_s2;
    let c1 = q[0].cos();
    let c12 = (q[0] + q[1]).cos();
    let gv = Vector2::new(
        (m1 * r1 + m2 * l1) * g * c1 + m2 * r2 * g * c12,
        m2 * r2 * g * c12,
    );
    (Matrix2::new(m11, m12, m12, m22), c, gv)
}

/// The arm as a [`Plant`] of the simulated world, on a 2-D path: the tool
/// tracks the planned progress along the tangent and has the target
/// impedance eq. (10) along the normal. The reference's rate and
/// acceleration come from its differences tick to tick.
#[derive(Debug, Clone)]
pub struct ArmPlant {
    spec: ArmSpec,
    model: Impedance,
    arm: Option<Arm>,
    /// The last reference point and its rate, to difference.
    last: Option<(Vector2<f64>, Vector2<f64>)>,
}

impl ArmPlant {
    /// An arm with the target impedance `model` along the normal.
    ///
    /// # Errors
    /// Invalid arm parameters.
    pub fn new(spec: ArmSpec, model: Impedance) -> Result<Self, SimError> {
        spec.validate("arm")?;
        Ok(Self {
            spec,
            model,
            arm: None,
            last: None,
        })
    }

    /// The arm, once a trial has begun.
    pub fn arm(&self) -> Option<&Arm> {
        self.arm.as_ref()
    }

    /// Checks that the arm can follow `path` with offsets within
    /// `±margin_m`, sampling it every centimetre.
    ///
    /// # Errors
    /// The first place out of reach, past a joint limit or near a singularity.
    pub fn check_reach(&self, path: &NominalPath, margin_m: f64) -> Result<(), SimError> {
        if path.dims() != 2 {
            return Err(SimError::invalid(
                "path.points",
                "the arm moves in a plane: use a 2-D path",
            ));
        }
        let steps = (path.length() / 0.01).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let s = path.length() * k as f64 / steps as f64;
            for offset in [-margin_m, 0.0, margin_m] {
                let p = path.to_cartesian(s, &[offset]);
                Arm::at(self.spec.clone(), Vector2::new(p.x, p.y)).map_err(|fault| {
                    SimError::invalid(
                        "path.points",
                        format!("the arm cannot follow the path at s = {s:.3} m, offset {offset:+.3} m: {fault}"),
                    )
                })?;
            }
        }
        Ok(())
    }
}

fn frame_2d(path: &NominalPath, s: f64) -> (Vector2<f64>, Vector2<f64>) {
    let f = path.frame_at(s);
    (
        Vector2::new(f.tangent.x, f.tangent.y),
        Vector2::new(f.normals[0].x, f.normals[0].y),
    )
}

impl Plant for ArmPlant {
    fn reset(&mut self, path: &NominalPath, offsets: &[f64]) -> Result<(), SimError> {
        let p = path.to_cartesian(0.0, offsets);
        let arm = Arm::at(self.spec.clone(), Vector2::new(p.x, p.y))
            .map_err(|f| SimError::invalid("path.points[0]", format!("start pose: {f}")))?;
        self.arm = Some(arm);
        self.last = None;
        Ok(())
    }

    fn measure(&self, path: &NominalPath, planned_s_m: f64, planned_speed_m_s: f64) -> Measured {
        let Some(arm) = &self.arm else {
            return Measured {
                s_m: planned_s_m,
                speed_m_s: planned_speed_m_s,
                ..Measured::default()
            };
        };
        let p = arm.tool();
        let v = arm.tool_velocity();
        let (s, offsets) = path.project(&nalgebra::Vector3::new(p.x, p.y, 0.0));
        let (t, n) = frame_2d(path, s);
        let mut m = Measured {
            s_m: s,
            speed_m_s: v.dot(&t),
            ..Measured::default()
        };
        m.position[0] = offsets[0];
        m.velocity[0] = v.dot(&n);
        m
    }

    fn realise(&mut self, target: Impedance) {
        self.model = target;
    }

    fn step(&mut self, path: &NominalPath, c: &Command<'_>, dt_s: f64) -> Result<(), SimError> {
        let arm = self
            .arm
            .as_mut()
            .ok_or_else(|| SimError::invalid("trial", "the arm has not been started"))?;
        let p = path.to_cartesian(c.s_m, c.references);
        let xr = Vector2::new(p.x, p.y);
        let (t, n) = frame_2d(path, c.s_m);
        let (xr_rate, xr_accel) = match self.last {
            Some((x0, v0)) => {
                let v = (xr - x0) / dt_s;
                (v, (v - v0) / dt_s)
            }
            // The first tick: the plan's velocity, so that its step from
            // rest is not differenced into an acceleration spike; the
            // tracker takes the tool up to speed.
            None => (t * c.speed_m_s, Vector2::zeros()),
        };
        self.last = Some((xr, xr_rate));
        let rot = Matrix2::from_columns(&[t, n]);
        let in_base = |tangent: f64, normal: f64| {
            rot * Matrix2::new(tangent, 0.0, 0.0, normal) * rot.transpose()
        };
        let m = self.model.mass_kg;
        let wt = std::f64::consts::TAU * self.spec.tangent_bandwidth_hz;
        let scale = c.speed_m_s.abs().max(c.min_speed_m_s);
        let fd = c.force[0] - c.force_error[0];
        let target = Target {
            inertia: in_base(m, m),
            damping: in_base(2.0 * m * wt, scale * self.model.damping_n_s_m),
            stiffness: in_base(m * wt * wt, self.model.stiffness_n_m),
            position: xr,
            velocity: xr_rate,
            acceleration: xr_accel,
            desired_force: n * fd,
        };
        let force = n * c.force[0];
        let u = arm.impedance_control(&target, &force);
        arm.step(&u, &force, dt_s)
            .map_err(|f| SimError::invalid("arm", f.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> Arm {
        Arm::at(ArmSpec::default(), Vector2::new(0.7, 0.0)).unwrap()
    }

    #[test]
    fn unforced_arm_conserves_energy() {
        // No gravity, no torque: kinetic energy ½·q̇ᵀMq̇ must stay put.
        let spec = ArmSpec {
            gravity_m_s2: 0.0,
            ..ArmSpec::default()
        };
        let mut a = Arm::at(spec, Vector2::new(0.7, 0.0)).unwrap();
        a.qd = Vector2::new(0.5, -0.3);
        let energy = |a: &Arm| {
            let (m, _, _) = joint_dynamics(&a.spec, &a.q, &a.qd);
            0.5 * (a.qd.transpose() * m * a.qd)[0]
        };
        let e0 = energy(&a);
        for _ in 0..500 {
            a.step(&Vector2::zeros(), &Vector2::zeros(), 1e-3).unwrap();
        }
        assert!(
            (energy(&a) - e0).abs() < 1e-6 * e0.max(1.0),
            "{} vs {e0}",
            energy(&a)
        );
    }

    #[test]
    fn shaped_controller_is_eq8_when_the_target_is_the_arms_own_dynamics() {
        let mut a = arm();
        a.qd = Vector2::new(0.2, -0.4);
        let os = a.operational_space();
        let v = 0.3;
        let target = Target {
            inertia: os.inertia,
            damping: v * os.coriolis,
            stiffness: Matrix2::new(300.0, 0.0, 0.0, 9.0),
            position: Vector2::new(0.69, 0.01),
            velocity: Vector2::new(0.3, 0.02),
            acceleration: Vector2::new(0.1, -0.2),
            desired_force: Vector2::new(0.0, 1.0),
        };
        let force = Vector2::new(0.4, -2.0);
        let shaped = a.impedance_control(&target, &force);
        let paper = a.paper_eq8(&target, v);
        assert!((shaped - paper).norm() < 1e-9, "{shaped} vs {paper}");
    }

    /// Drives the arm along a straight path at `speed` with the reference on
    /// the nominal and a force step along the normal; fits `m, c·v, k` of
    /// `m·ë + c·v·ė + k·e = −ef` back from the response by least squares.
    fn fit_normal_impedance(model: Impedance, speed: f64, step_n: f64) -> (f64, f64, f64) {
        use silc_learner::PathSpec;
        let path = NominalPath::new(&PathSpec::line(&[0.5, 0.0], &[0.9, 0.0])).unwrap();
        let mut plant = ArmPlant::new(ArmSpec::default(), model).unwrap();
        plant.reset(&path, &[0.0]).unwrap();
        let dt = 1e-3;
        let mut e = Vec::new();
        let mut f = Vec::new();
        for k in 0..1500 {
            let t = k as f64 * dt;
            let m = plant.measure(&path, speed * t, speed);
            e.push(m.position[0]);
            let force = if t >= 0.1 { step_n } else { 0.0 };
            f.push(force);
            let c = Command {
                s_m: speed * t,
                speed_m_s: speed,
                references: &[0.0],
                force: &[force],
                force_error: &[force],
                min_speed_m_s: 0.05,
            };
            plant.step(&path, &c, dt).unwrap();
        }
        // Normal equations for θ = (m, c_eff, k) from a·θ = −ef, using
        // central differences after the step.
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut atb = nalgebra::Vector3::<f64>::zeros();
        for k in 110..e.len() - 1 {
            let acc = (e[k + 1] - 2.0 * e[k] + e[k - 1]) / (dt * dt);
            let vel = (e[k + 1] - e[k - 1]) / (2.0 * dt);
            let row = nalgebra::Vector3::new(acc, vel, e[k]);
            ata += row * row.transpose();
            atb += row * -f[k];
        }
        let theta = ata.try_inverse().unwrap() * atb;
        (theta[0], theta[1], theta[2])
    }

    #[test]
    fn closed_loop_of_the_arm_is_eq9_with_the_target_impedance() {
        for (model, speed) in [
            (Impedance::PAPER_TEACHING, 0.2),
            (Impedance::PAPER_SURFACE, 0.1),
            (Impedance::PAPER_TEACHING, 0.02),
        ] {
            let (m, c, k) = fit_normal_impedance(model, speed, 2.0);
            let c_expected = model.damping_n_s_m * speed.max(0.05);
            let close = |got: f64, want: f64| (got - want).abs() <= 0.05 * want;
            assert!(close(m, model.mass_kg), "m {m} vs {}", model.mass_kg);
            assert!(close(c, c_expected), "c·v {c} vs {c_expected}");
            assert!(
                close(k, model.stiffness_n_m),
                "k {k} vs {}",
                model.stiffness_n_m
            );
        }
    }
}
