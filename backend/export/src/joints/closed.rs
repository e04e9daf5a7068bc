//! The UR family's arms in closed form: the chain fitted to the URDF, the
//! tool's orientation along the path, every sample's branches and the
//! sequence over them that works (`crate::branches`).

use std::f64::consts::PI;

use super::{Aim, UrdfArm};
use crate::branches::{self, JointRange};
use crate::ur::UrKinematics;
use crate::{ExportError, PathSample};

impl UrdfArm {
    /// The arm's closed-form kinematics, where it is one of the UR family:
    /// fitted to the URDF and checked against it at many postures.
    pub fn closed_form(&self) -> Option<&UrKinematics> {
        self.ur.as_ref()
    }

    /// Fits the UR family's chain to this arm, if it has six joints.
    pub(super) fn fit_ur(&self) -> Option<UrKinematics> {
        if self.joint_names.len() != 6 {
            return None;
        }
        let ranges = self.ranges();
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut posture = || -> [f64; 6] {
            std::array::from_fn(|j| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                let (lo, hi) = (ranges[j].0.max(-PI), ranges[j].1.min(PI));
                lo + (hi - lo) * u
            })
        };
        let fit: Vec<[f64; 6]> = (0..12).map(|_| posture()).collect();
        let check: Vec<[f64; 6]> = (0..40).map(|_| posture()).collect();
        UrKinematics::fit(|q| self.pose_at(q).ok(), &fit, &check)
    }

    /// The tool's orientation at every sample: as given, or as the first
    /// sample's posture from the first start that reaches it has it.
    pub(super) fn rotations(
        &self,
        samples: &[PathSample],
        aim: Aim<'_>,
        seeds: &[Vec<f64>],
    ) -> Result<Vec<k::UnitQuaternion<f64>>, ExportError> {
        match aim {
            Aim::Given(q) => Ok(q
                .iter()
                .map(|q| {
                    k::UnitQuaternion::from_quaternion(k::nalgebra::Quaternion::new(
                        q[0], q[1], q[2], q[3],
                    ))
                })
                .collect()),
            _ => {
                let first = &samples[..samples.len().min(1)];
                let posture = seeds
                    .iter()
                    .find_map(|seed| {
                        // A seed already there keeps its own orientation.
                        self.track(first, seed, Aim::Free, true, &|_| {})
                            .ok()
                            .and_then(|q| q.into_iter().next())
                    })
                    .map_or_else(
                        || {
                            // No start reaches the first point: the solve
                            // over the whole path says where and why.
                            let last = seeds.last().map_or(&[][..], Vec::as_slice);
                            Err(self
                                .track(samples, last, Aim::Free, false, &|_| {})
                                .err()
                                .unwrap_or_else(|| {
                                    ExportError::invalid("frame", "the first point is out of reach")
                                }))
                        },
                        Ok,
                    )?;
                let r = self.pose_at(&posture)?.rotation;
                Ok(vec![r; samples.len()])
            }
        }
    }

    /// The first sample's branches as starts for a position-only solve:
    /// its pose as the numerical solve from `seed` finds it, solved in
    /// closed form.
    pub(super) fn branch_seeds(
        &self,
        ur: &UrKinematics,
        samples: &[PathSample],
        seed: &[f64],
    ) -> Vec<Vec<f64>> {
        let first = &samples[..samples.len().min(1)];
        let Some(q) = self
            .track(first, seed, Aim::Free, true, &|_| {})
            .ok()
            .and_then(|q| q.into_iter().next())
        else {
            return Vec::new();
        };
        let Ok(pose) = self.pose_at(&q) else {
            return Vec::new();
        };
        let ranges = self.ranges();
        ur.solutions(&pose, q[5])
            .into_iter()
            .map(|(_, s)| {
                s.iter()
                    .zip(&ranges)
                    .map(|(v, (lo, hi))| {
                        [*v, v - 2.0 * PI, v + 2.0 * PI]
                            .into_iter()
                            .find(|x| (*lo..=*hi).contains(x))
                            .unwrap_or(*v)
                    })
                    .collect()
            })
            .collect()
    }

    /// Joint angles for every sample in closed form, the tool turned by
    /// `rotations`: the branch sequence over the whole path that stays
    /// within the limits with no flip, beginning nearest `reference`.
    ///
    /// # Errors
    /// No such sequence: the points no branch reaches, and what became of
    /// each branch.
    pub(super) fn on_branches(
        &self,
        ur: &UrKinematics,
        samples: &[PathSample],
        rotations: &[k::UnitQuaternion<f64>],
        reference: &[f64],
    ) -> Result<Vec<Vec<f64>>, ExportError> {
        let solutions: Vec<_> = samples
            .iter()
            .zip(rotations)
            .map(|(s, r)| {
                let [x, y, z] = s.position_m;
                ur.solutions(
                    &k::Isometry3::from_parts(k::Translation3::new(x, y, z), *r),
                    reference[5],
                )
            })
            .collect();
        let joints: Vec<JointRange> = self
            .joint_names
            .iter()
            .zip(self.ranges())
            .map(|(name, (lo, hi))| JointRange {
                name: name.clone(),
                lo,
                hi,
            })
            .collect();
        branches::sequence(&solutions, &joints, reference, &|i| samples[i].s_m).map_err(|no| {
            let points: Vec<f64> = if no.unreachable.is_empty() {
                vec![samples[no.stuck_at.min(samples.len() - 1)].s_m]
            } else {
                no.unreachable.iter().map(|&i| samples[i].s_m).collect()
            };
            let message = if no.unreachable.is_empty() {
                format!(
                    "frame: no branch of {} follows the path within its joint limits without a flip, stuck at s = {:.4} m ({})",
                    self.robot_name,
                    points[0],
                    no.branches.join("; ")
                )
            } else {
                format!(
                    "frame: {} point(s) the URDF arm cannot reach within its joint limits on any branch, the first at s = {:.4} m ({})",
                    points.len(),
                    points[0],
                    no.branches.join("; ")
                )
            };
            ExportError::Unreachable {
                message,
                points_s_m: points,
            }
        })
    }
}
