//! Closed-form inverse kinematics of the Franka Emika Panda (and FR3): with
//! the seventh joint as the redundancy parameter, the other six follow from
//! geometry in up to four solutions (He & Liu 2021, ported from the
//! authors' Apache-2.0 `franka_analytical_ik`, here on the flange so that
//! any tool frame the URDF ends at is carried as a fixed transform).
//!
//! As for the UR family, the chain (Franka's modified Denavit–Hartenberg
//! parameters) is kept only where it reproduces the URDF's own pose at many
//! postures to 1e-9; any other seven-joint arm keeps the numerical solver.

use std::f64::consts::{FRAC_PI_2, PI};

use k::nalgebra as na;

use crate::ur::wrap;

type Pose = na::Isometry3<f64>;

/// Franka's modified DH parameters: `a_{i−1}`, `d_i`, `α_{i−1}`, and the
/// flange's offset along joint 7's axis (m).
const A: [f64; 7] = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088];
const D: [f64; 7] = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0];
const ALPHA: [f64; 7] = [
    0.0, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2,
];
const FLANGE: f64 = 0.107;
/// How closely the chain must reproduce the URDF (m, rad).
const FIT_TOLERANCE: f64 = 1e-9;

/// The Panda's closed-form kinematics: the tool's pose on the flange.
#[derive(Debug, Clone, PartialEq)]
pub struct PandaKinematics {
    pub tool: Pose,
}

fn link(alpha: f64, a: f64, theta: f64, d: f64) -> Pose {
    na::Isometry3::from_parts(
        na::Translation3::new(a, 0.0, 0.0),
        na::UnitQuaternion::from_axis_angle(&na::Vector3::x_axis(), alpha),
    ) * na::Isometry3::from_parts(
        na::Translation3::new(0.0, 0.0, d),
        na::UnitQuaternion::from_axis_angle(&na::Vector3::z_axis(), theta),
    )
}

/// The flange for joint angles `q`.
pub fn flange(q: &[f64; 7]) -> Pose {
    (0..7).fold(Pose::identity(), |t, i| {
        t * link(ALPHA[i], A[i], q[i], D[i])
    }) * na::Translation3::new(0.0, 0.0, FLANGE)
}

impl PandaKinematics {
    /// The end of the chain for joint angles `q`.
    pub fn forward(&self, q: &[f64; 7]) -> Pose {
        flange(q) * self.tool
    }

    /// The chain with the tool `pose_at` (the URDF's forward kinematics)
    /// shows at the first of `checks`, kept where it reproduces every one.
    pub fn fit(pose_at: impl Fn(&[f64; 7]) -> Option<Pose>, checks: &[[f64; 7]]) -> Option<Self> {
        let first = checks.first()?;
        let panda = Self {
            tool: flange(first).inverse() * pose_at(first)?,
        };
        checks
            .iter()
            .all(|q| {
                pose_at(q).is_some_and(|t| {
                    let f = panda.forward(q);
                    (f.translation.vector - t.translation.vector).norm() <= FIT_TOLERANCE
                        && f.rotation.angle_to(&t.rotation) <= FIT_TOLERANCE
                })
            })
            .then_some(panda)
    }

    /// Every solution for the end of the chain at `target` with the seventh
    /// joint at `q7`: up to four, each with its branch (bit 1: joint 6's
    /// second solution, bit 0: the shoulder turned over), each checked by
    /// forward kinematics. Where the shoulder points straight up, joint 1
    /// takes `q1_hint`.
    pub fn solutions(&self, target: &Pose, q7: f64, q1_hint: f64) -> Vec<(u8, [f64; 7])> {
        let (d1, d3, d5, a4, a7) = (D[0], D[2], D[4], A[3], A[6]);
        let (ll24, ll46) = (a4 * a4 + d3 * d3, a4 * a4 + d5 * d5);
        let (l24, l46) = (ll24.sqrt(), ll46.sqrt());
        let theta_h46 = (d5 / a4).atan();
        let theta_342 = (d3 / a4).atan();
        let theta_46h = (a4 / d5).atan();
        let t = target * self.tool.inverse();
        let r = t.rotation.to_rotation_matrix().into_inner();
        let z_ee: na::Vector3<f64> = r.column(2).into_owned();
        let p7 = t.translation.vector - FLANGE * z_ee;
        let x6 = (r * na::Vector3::new(q7.cos(), -q7.sin(), 0.0)).normalize();
        let p6 = p7 - a7 * x6;
        let p2 = na::Vector3::new(0.0, 0.0, d1);
        let v26 = p6 - p2;
        let ll26 = v26.norm_squared();
        let l26 = ll26.sqrt();
        let mut out = Vec::with_capacity(4);
        if l24 + l46 < l26 || l24 + l26 < l46 || l26 + l46 < l24 {
            return out;
        }
        let theta246 = ((ll24 + ll46 - ll26) / 2.0 / l24 / l46)
            .clamp(-1.0, 1.0)
            .acos();
        let q4 = theta246 + theta_h46 + theta_342 - 2.0 * PI;
        let theta462 = ((ll26 + ll46 - ll24) / 2.0 / l26 / l46)
            .clamp(-1.0, 1.0)
            .acos();
        let theta26h = theta_46h + theta462;
        let d26 = -l26 * theta26h.cos();
        let z6 = z_ee.cross(&x6).normalize();
        let y6 = z6.cross(&x6).normalize();
        let r6 = na::Matrix3::from_columns(&[x6, y6, z6]);
        let v_6_62 = r6.transpose() * (-v26);
        let phi6 = v_6_62.y.atan2(v_6_62.x);
        let sin_theta6 = d26 / v_6_62.x.hypot(v_6_62.y);
        if sin_theta6.abs() > 1.0 {
            return out;
        }
        let theta6 = sin_theta6.asin();
        let theta_p26 = 3.0 * FRAC_PI_2 - theta462 - theta246 - theta_342;
        let theta_p = PI - theta_p26 - theta26h;
        let lp6 = l26 * theta_p26.sin() / theta_p.sin();
        for (i, q6) in [PI - theta6 - phi6, theta6 - phi6].into_iter().enumerate() {
            let z5 = r6 * na::Vector3::new(q6.sin(), q6.cos(), 0.0);
            let v2p = p6 - lp6 * z5 - p2;
            let l2p = v2p.norm();
            // Straight up (or down) the first joint is free; anywhere else
            // it follows (the original snaps within 0.045 rad of upright,
            // which forward kinematics does not reproduce).
            let shoulders = if v2p.x.hypot(v2p.y) <= 1e-12 * l2p {
                vec![(q1_hint, 0.0)]
            } else {
                let (q1, q2) = (v2p.y.atan2(v2p.x), (v2p.z / l2p).acos());
                vec![(q1, q2), (if q1 < 0.0 { q1 + PI } else { q1 - PI }, -q2)]
            };
            for (j, (q1, q2)) in shoulders.into_iter().enumerate() {
                let z3 = v2p / l2p;
                let y3 = (-v26.cross(&v2p)).normalize();
                let x3 = y3.cross(&z3);
                let (c1, s1, c2, s2) = (q1.cos(), q1.sin(), q2.cos(), q2.sin());
                let r1 = na::Matrix3::new(c1, -s1, 0.0, s1, c1, 0.0, 0.0, 0.0, 1.0);
                let r12 = na::Matrix3::new(c2, -s2, 0.0, 0.0, 0.0, 1.0, -s2, -c2, 0.0);
                let x_2_3 = (r1 * r12).transpose() * x3;
                let q3 = x_2_3.z.atan2(x_2_3.x);
                let vh4 = p2 + d3 * z3 + a4 * x3 - p6 + d5 * z5;
                let (c6, s6) = (q6.cos(), q6.sin());
                let r56 = na::Matrix3::new(c6, -s6, 0.0, 0.0, 0.0, -1.0, s6, c6, 0.0);
                let v_5_h4 = (r6 * r56.transpose()).transpose() * vh4;
                let q5 = -v_5_h4.y.atan2(v_5_h4.x);
                let q = [q1, q2, q3, q4, q5, wrap(q6), q7];
                let f = self.forward(&q);
                if (f.translation.vector - target.translation.vector).norm() <= 1e-9
                    && f.rotation.angle_to(&target.rotation) <= 1e-9
                {
                    out.push(((i << 1 | j) as u8, q));
                }
            }
        }
        out
    }
}
