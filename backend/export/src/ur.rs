//! Closed-form inverse kinematics of the Universal Robots family: the
//! standard Denavit–Hartenberg chain (α = π/2, 0, 0, π/2, −π/2, 0) with its
//! six lengths, whose eight solutions (shoulder left or right, wrist up or
//! down, elbow up or down) follow from geometry (Hawkins 2013).
//!
//! The lengths are not read from joint names: they are fitted to the URDF's
//! own forward kinematics (a tool's position is linear in the lengths and
//! the tool's offset once the joint angles are fixed), and the fit is kept
//! only where the chain it describes reproduces the URDF's pose — position
//! and orientation — at many postures to 1e-9. Any other arm keeps the
//! numerical solver.

use std::f64::consts::{FRAC_PI_2, PI};

use k::nalgebra as na;

/// The UR family's link twists.
const ALPHA: [f64; 6] = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
/// How closely the fitted chain must reproduce the URDF (m, rad).
const FIT_TOLERANCE: f64 = 1e-9;

type Pose = na::Isometry3<f64>;

/// A UR arm's closed-form kinematics: the chain's lengths and the tool's
/// pose on the flange.
#[derive(Debug, Clone, PartialEq)]
pub struct UrKinematics {
    /// `d1, a2, a3, d4, d5, d6` (m).
    pub d: [f64; 4],
    pub a: [f64; 2],
    /// The end of the chain on the flange (frame 6).
    pub tool: Pose,
}

/// One link's transform: `Rz(θ)·Tz(d)·Tx(a)·Rx(α)`.
fn link(theta: f64, d: f64, a: f64, alpha: f64) -> Pose {
    na::Isometry3::from_parts(
        na::Translation3::new(a * theta.cos(), a * theta.sin(), d),
        na::UnitQuaternion::from_axis_angle(&na::Vector3::z_axis(), theta)
            * na::UnitQuaternion::from_axis_angle(&na::Vector3::x_axis(), alpha),
    )
}

impl UrKinematics {
    fn lengths(&self) -> ([f64; 6], [f64; 6]) {
        let [d1, d4, d5, d6] = self.d;
        let [a2, a3] = self.a;
        ([d1, 0.0, 0.0, d4, d5, d6], [0.0, a2, a3, 0.0, 0.0, 0.0])
    }

    /// The flange (frame 6) for joint angles `q`.
    pub fn flange(&self, q: &[f64; 6]) -> Pose {
        let (d, a) = self.lengths();
        (0..6).fold(Pose::identity(), |t, i| {
            t * link(q[i], d[i], a[i], ALPHA[i])
        })
    }

    /// The end of the chain for joint angles `q`.
    pub fn forward(&self, q: &[f64; 6]) -> Pose {
        self.flange(q) * self.tool
    }

    /// Fits the chain to `pose_at` (the URDF's forward kinematics of the
    /// six joints, in the frame targets are given in) at `postures`, and
    /// keeps it where it reproduces every one of `checks` to 1e-9.
    pub fn fit(
        pose_at: impl Fn(&[f64; 6]) -> Option<Pose>,
        postures: &[[f64; 6]],
        checks: &[[f64; 6]],
    ) -> Option<Self> {
        // p(q) = Σ dᵢ·z_{i−1} + Σ aᵢ·x_i + R₀₆·e: linear in the nine unknowns
        // (d1, d4, d5, d6, a2, a3, e) once the angles are fixed.
        let rows = 3 * postures.len();
        let mut m = na::DMatrix::<f64>::zeros(rows, 9);
        let mut b = na::DVector::<f64>::zeros(rows);
        for (k, q) in postures.iter().enumerate() {
            let target = pose_at(q)?;
            let mut frame = Pose::identity();
            let mut columns = [na::Vector3::zeros(); 9];
            for i in 0..6 {
                let z_before = frame.rotation * na::Vector3::z();
                frame *= link(q[i], 0.0, 0.0, ALPHA[i]);
                let x_after = frame.rotation * na::Vector3::x();
                match i {
                    0 => columns[0] = z_before,
                    3..=5 => columns[i - 2] = z_before,
                    _ => columns[3 + i] = x_after,
                }
            }
            for (c, axis) in [na::Vector3::x(), na::Vector3::y(), na::Vector3::z()]
                .iter()
                .enumerate()
            {
                columns[6 + c] = frame.rotation * axis;
            }
            for r in 0..3 {
                for (c, col) in columns.iter().enumerate() {
                    m[(3 * k + r, c)] = col[r];
                }
                b[3 * k + r] = target.translation.vector[r];
            }
        }
        let x = m.svd(true, true).solve(&b, 1e-12).ok()?;
        let mut ur = Self {
            d: [x[0], x[1], x[2], x[3]],
            a: [x[4], x[5]],
            tool: Pose::identity(),
        };
        let first = postures.first()?;
        let flange = ur.flange(first);
        let target = pose_at(first)?;
        ur.tool = na::Isometry3::from_parts(
            na::Translation3::new(x[6], x[7], x[8]),
            flange.rotation.inverse() * target.rotation,
        );
        let fits = checks.iter().all(|q| {
            pose_at(q).is_some_and(|t| {
                let f = ur.forward(q);
                (f.translation.vector - t.translation.vector).norm() <= FIT_TOLERANCE
                    && f.rotation.angle_to(&t.rotation) <= FIT_TOLERANCE
            })
        });
        (fits && ur.a[0].abs() > 1e-3 && ur.a[1].abs() > 1e-3 && ur.d[3].abs() > 1e-6).then_some(ur)
    }

    /// Every solution for the end of the chain at `target`: up to eight,
    /// each with its branch (bit 2: the shoulder's second solution, bit 1:
    /// the wrist's, bit 0: the elbow's), each angle in (−π, π], each
    /// checked by forward kinematics. Where the wrist is stretched (θ5 = 0)
    /// its first and last joints share one rotation: the last takes
    /// `wrist_hint`; where the elbow is stretched two branches coincide.
    pub fn solutions(&self, target: &Pose, wrist_hint: f64) -> Vec<(u8, [f64; 6])> {
        let t06 = target * self.tool.inverse();
        let [d1, d4, _, d6] = self.d;
        let [a2, a3] = self.a;
        let r06 = t06.rotation.to_rotation_matrix();
        let (x6, y6, z6) = (
            r06.matrix().column(0).into_owned(),
            r06.matrix().column(1).into_owned(),
            r06.matrix().column(2).into_owned(),
        );
        let p = t06.translation.vector;
        let p5 = p - d6 * z6;
        let r = p5.x.hypot(p5.y);
        let mut out = Vec::with_capacity(8);
        if r < d4.abs() {
            return out;
        }
        let (phi, s) = (p5.y.atan2(p5.x), (d4 / r).asin());
        for (shoulder, q1) in [phi + s, phi + PI - s].into_iter().enumerate() {
            let z1 = na::Vector3::new(q1.sin(), -q1.cos(), 0.0);
            let c5 = (p.dot(&z1) - d4) / d6;
            if c5.abs() > 1.0 + 1e-12 {
                continue;
            }
            let acos5 = c5.clamp(-1.0, 1.0).acos();
            for (wrist, q5) in [acos5, -acos5].into_iter().enumerate() {
                let s5 = q5.sin();
                let q6 = if s5.abs() < 1e-10 {
                    wrist_hint
                } else {
                    (-y6.dot(&z1) / s5).atan2(x6.dot(&z1) / s5)
                };
                let t14 = link(q1, d1, 0.0, ALPHA[0]).inverse()
                    * t06
                    * link(q6, d6, 0.0, ALPHA[5]).inverse()
                    * link(q5, self.d[2], 0.0, ALPHA[4]).inverse();
                let (px, py) = (t14.translation.x, t14.translation.y);
                let c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
                if c3.abs() > 1.0 + 1e-12 {
                    continue;
                }
                let acos3 = c3.clamp(-1.0, 1.0).acos();
                let r14 = t14.rotation.to_rotation_matrix();
                let q234 = r14[(1, 0)].atan2(r14[(0, 0)]);
                for (elbow, q3) in [acos3, -acos3].into_iter().enumerate() {
                    let q2 = py.atan2(px) - (a3 * q3.sin()).atan2(a2 + a3 * q3.cos());
                    let q = [q1, q2, q3, q234 - q2 - q3, q5, q6].map(wrap);
                    let f = self.forward(&q);
                    if (f.translation.vector - target.translation.vector).norm() <= 1e-9
                        && f.rotation.angle_to(&target.rotation) <= 1e-9
                    {
                        let label = (shoulder << 2 | wrist << 1 | elbow) as u8;
                        out.push((label, q));
                    }
                }
            }
        }
        out
    }
}

/// An angle in (−π, π].
pub fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}
