//! The two-link planar arm's geometry (the built-in arm of `silc teach
//! --robot arm` and of the joint-trajectory export): forward and inverse
//! kinematics, the Jacobian, joint ranges and the singularity margin. Its
//! dynamics live with the simulator.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, finite, non_negative, positive};

/// The arm's build and the tangent tracker's tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSpec {
    /// Upper arm and forearm-with-tool lengths (m), like the Sawyer's J1–J3
    /// and J3–tool segments.
    pub link_lengths_m: [f64; 2],
    /// Link masses (kg), centres of mass at mid-link, slender-rod inertia.
    pub link_masses_kg: [f64; 2],
    /// Where the shoulder sits in the path's plane (m).
    pub base_m: [f64; 2],
    /// Joint ranges (rad): `[[q1_min, q1_max], [q2_min, q2_max]]`.
    pub joint_limits_rad: [[f64; 2]; 2],
    /// Gravity along −y (m/s²).
    pub gravity_m_s2: f64,
    /// Bandwidth of the tracker along the path (Hz).
    pub tangent_bandwidth_hz: f64,
    /// Refuse to drive the arm where `|sin q2|` (how far from stretched or
    /// folded) is below this.
    pub singularity_margin: f64,
}

impl Default for ArmSpec {
    fn default() -> Self {
        Self {
            link_lengths_m: [0.4, 0.5],
            link_masses_kg: [5.0, 4.0],
            base_m: [0.2, -0.35],
            joint_limits_rad: [[-3.05, 3.05], [-2.9, -0.02]],
            gravity_m_s2: 9.81,
            tangent_bandwidth_hz: 5.0,
            singularity_margin: 0.05,
        }
    }
}

impl ArmSpec {
    /// Checks the numbers.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self, field: &str) -> Result<(), LearnerError> {
        for (i, l) in self.link_lengths_m.iter().enumerate() {
            positive(&format!("{field}.link_lengths_m[{i}]"), *l)?;
        }
        for (i, m) in self.link_masses_kg.iter().enumerate() {
            positive(&format!("{field}.link_masses_kg[{i}]"), *m)?;
        }
        for (i, b) in self.base_m.iter().enumerate() {
            finite(&format!("{field}.base_m[{i}]"), *b)?;
        }
        for (j, [lo, hi]) in self.joint_limits_rad.iter().enumerate() {
            let name = format!("{field}.joint_limits_rad[{j}]");
            finite(&name, *lo)?;
            finite(&name, *hi)?;
            if lo >= hi {
                return Err(LearnerError::invalid(
                    name,
                    "the minimum must be below the maximum",
                ));
            }
        }
        non_negative(&format!("{field}.gravity_m_s2"), self.gravity_m_s2)?;
        positive(
            &format!("{field}.tangent_bandwidth_hz"),
            self.tangent_bandwidth_hz,
        )?;
        positive(
            &format!("{field}.singularity_margin"),
            self.singularity_margin,
        )?;
        if self.singularity_margin >= 1.0 {
            return Err(LearnerError::invalid(
                format!("{field}.singularity_margin"),
                "must be below 1",
            ));
        }
        Ok(())
    }
}

/// Why the arm cannot go on.
#[derive(Debug, Clone, PartialEq)]
pub enum ArmFault {
    /// The point is out of reach (m from the shoulder).
    OutOfReach { distance_m: f64 },
    /// A joint left its range.
    JointLimit { joint: usize, angle_rad: f64 },
    /// Too close to a stretched or folded arm, where the Jacobian is singular.
    Singular { sin_q2: f64 },
}

impl std::fmt::Display for ArmFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::OutOfReach { distance_m } => {
                write!(
                    f,
                    "point out of reach ({distance_m:.3} m from the shoulder)"
                )
            }
            Self::JointLimit { joint, angle_rad } => {
                write!(
                    f,
                    "joint {} at {angle_rad:.3} rad, outside its range",
                    joint + 1
                )
            }
            Self::Singular { sin_q2 } => {
                write!(f, "near a singularity (|sin q2| = {:.3})", sin_q2.abs())
            }
        }
    }
}

impl ArmSpec {
    /// Tool position for joint angles `q`.
    pub fn forward_kinematics(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let [l1, l2] = self.link_lengths_m;
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        Vector2::new(
            self.base_m[0] + l1 * c1 + l2 * c12,
            self.base_m[1] + l1 * s1 + l2 * s12,
        )
    }

    /// `J(q) = ∂X/∂q`.
    pub fn jacobian(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let [l1, l2] = self.link_lengths_m;
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        Matrix2::new(-l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12)
    }

    /// `J̇(q, q̇)`.
    pub fn jacobian_rate(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        let [l1, l2] = self.link_lengths_m;
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let w12 = qd[0] + qd[1];
        Matrix2::new(
            -l1 * c1 * qd[0] - l2 * c12 * w12,
            -l2 * c12 * w12,
            -l1 * s1 * qd[0] - l2 * s12 * w12,
            -l2 * s12 * w12,
        )
    }

    /// Joint angles (elbow up: `q2 < 0`) that put the tool at `p`.
    ///
    /// # Errors
    /// Out of reach, or outside the joint ranges.
    pub fn inverse_kinematics(&self, p: Vector2<f64>) -> Result<Vector2<f64>, ArmFault> {
        let [l1, l2] = self.link_lengths_m;
        let d = p - Vector2::new(self.base_m[0], self.base_m[1]);
        let r2 = d.norm_squared();
        let c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if !(-1.0..=1.0).contains(&c2) || !c2.is_finite() {
            return Err(ArmFault::OutOfReach {
                distance_m: r2.sqrt(),
            });
        }
        let q2 = -c2.acos();
        let q1 = d.y.atan2(d.x) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        Ok(Vector2::new(q1, q2))
    }

    /// Whether joint angles `q` lie in the joint ranges and away from the
    /// stretched or folded arm.
    ///
    /// # Errors
    /// The first one violated.
    pub fn check_joints(&self, q: &Vector2<f64>) -> Result<(), ArmFault> {
        for j in 0..2 {
            let [lo, hi] = self.joint_limits_rad[j];
            if !(lo..=hi).contains(&q[j]) || !q[j].is_finite() {
                return Err(ArmFault::JointLimit {
                    joint: j,
                    angle_rad: q[j],
                });
            }
        }
        let sin_q2 = q[1].sin();
        if sin_q2.abs() < self.singularity_margin {
            return Err(ArmFault::Singular { sin_q2 });
        }
        Ok(())
    }

    /// The joint angles (elbow up) that put the tool at `tool_m`, checked
    /// against the joint ranges and the singularity margin.
    ///
    /// # Errors
    /// Out of reach, past a joint limit, near a singularity.
    pub fn joints_at(&self, tool_m: Vector2<f64>) -> Result<Vector2<f64>, ArmFault> {
        let q = self.inverse_kinematics(tool_m)?;
        self.check_joints(&q)?;
        Ok(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_kinematics_inverts_forward_kinematics() {
        let spec = ArmSpec::default();
        let q = spec.joints_at(Vector2::new(0.7, 0.0)).unwrap();
        assert!((spec.forward_kinematics(&q) - Vector2::new(0.7, 0.0)).norm() < 1e-12);
        assert!(q[1] < 0.0, "elbow up");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let spec = ArmSpec::default();
        let q = Vector2::new(0.3, -1.2);
        let j = spec.jacobian(&q);
        let h = 1e-7;
        for k in 0..2 {
            let mut dq = Vector2::zeros();
            dq[k] = h;
            let col = (spec.forward_kinematics(&(q + dq)) - spec.forward_kinematics(&(q - dq)))
                / (2.0 * h);
            assert!((col - j.column(k)).norm() < 1e-6);
        }
        let qd = Vector2::new(0.4, -0.7);
        let jd = spec.jacobian_rate(&q, &qd);
        let fd = (spec.jacobian(&(q + qd * h)) - spec.jacobian(&(q - qd * h))) / (2.0 * h);
        assert!((jd - fd).norm() < 1e-6);
    }

    #[test]
    fn limits_and_singularities_are_faults() {
        let spec = ArmSpec::default();
        assert!(matches!(
            spec.joints_at(Vector2::new(2.0, 0.0)),
            Err(ArmFault::OutOfReach { .. })
        ));
        // Almost stretched: reachable but singular.
        let reach = spec.link_lengths_m[0] + spec.link_lengths_m[1] - 1e-4;
        let p = Vector2::new(spec.base_m[0] + reach, spec.base_m[1]);
        assert!(matches!(spec.joints_at(p), Err(ArmFault::Singular { .. })));
    }
}
