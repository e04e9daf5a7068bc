//! The arms with closed-form kinematics — the UR family, the Panda — the
//! chain fitted to the URDF, the tool's orientation along the path, every
//! sample's branches and the sequence over them that works
//! (`crate::branches`); for the Panda, the seventh joint held at one angle
//! over the path, scanned from where the arm is.

use std::f64::consts::PI;

use super::{Aim, UrdfArm};
use crate::branches::{self, Branches, JointRange, NoSequence};
use crate::panda::PandaKinematics;
use crate::ur::UrKinematics;
use crate::{ExportError, PathSample};

/// An arm's closed-form kinematics, where it has one.
#[derive(Debug, Clone, PartialEq)]
pub enum ClosedForm {
    /// The UR family: eight branches.
    Ur(UrKinematics),
    /// The Panda (FR3): four branches for each angle of its seventh joint.
    Panda(PandaKinematics),
}

/// The step between the seventh joint's angles the Panda's solve scans (rad).
const Q7_STEP_RAD: f64 = 0.05;

/// A Panda sequence whose joints turn at most this fast along the path
/// (rad/m) is taken at once; else the seventh joint's other angles are
/// tried and the smoothest kept.
const SMOOTH_RAD_PER_M: f64 = 20.0;

/// The fastest any joint of `q` turns per metre of the path (`samples`):
/// the largest step between neighbours over the path between them (at
/// least 0.1 mm, so that samples at rest do not count).
fn turn_rate(q: &[Vec<f64>], samples: &[PathSample]) -> f64 {
    q.windows(2)
        .zip(samples.windows(2))
        .map(|(w, s)| {
            let step = w[0]
                .iter()
                .zip(&w[1])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f64, f64::max);
            step / (s[1].s_m - s[0].s_m).abs().max(1e-4)
        })
        .fold(0.0, f64::max)
}

/// Deterministic postures spread over `ranges` (within a turn).
fn postures<const N: usize>(ranges: &[(f64, f64)], count: usize, seed: u64) -> Vec<[f64; N]> {
    let mut state = seed;
    (0..count)
        .map(|_| {
            std::array::from_fn(|j| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                let (lo, hi) = (ranges[j].0.max(-PI), ranges[j].1.min(PI));
                lo + (hi - lo) * u
            })
        })
        .collect()
}

impl UrdfArm {
    /// The arm's closed-form kinematics, where it is one of the UR family
    /// or a Panda: fitted to the URDF and checked against it at many
    /// postures.
    pub fn closed_form(&self) -> Option<&ClosedForm> {
        self.closed.as_ref()
    }

    /// Fits the UR family's chain (six joints) or the Panda's (seven).
    pub(super) fn fit_closed_form(&self) -> Option<ClosedForm> {
        let ranges = self.ranges();
        match self.joint_names.len() {
            6 => UrKinematics::fit(
                |q| self.pose_at(q).ok(),
                &postures(&ranges, 12, 0x2545_f491_4f6c_dd1d),
                &postures(&ranges, 40, 0x9e37_79b9_7f4a_7c15),
            )
            .map(ClosedForm::Ur),
            7 => PandaKinematics::fit(
                |q| self.pose_at(q).ok(),
                &postures(&ranges, 40, 0x2545_f491_4f6c_dd1d),
            )
            .map(ClosedForm::Panda),
            _ => None,
        }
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
            Aim::Given(q) => Ok(q.iter().map(|q| super::quaternion(*q)).collect()),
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
        closed: &ClosedForm,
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
        let joints = self.joint_ranges();
        let solutions: Vec<Vec<f64>> = match closed {
            ClosedForm::Ur(ur) => ur
                .solutions(&pose, q[5])
                .into_iter()
                .map(|(_, s)| s.to_vec())
                .collect(),
            ClosedForm::Panda(panda) => panda
                .solutions(&pose, q[6], q[0])
                .into_iter()
                .map(|(_, s)| s.to_vec())
                .collect(),
        };
        // Each as the joints hold it (a turn either way into a narrow
        // joint's range, where one does).
        solutions
            .into_iter()
            .map(|s| {
                s.iter()
                    .zip(&joints)
                    .map(|(v, r)| r.held(*v).unwrap_or(*v))
                    .collect()
            })
            .collect()
    }

    /// Every joint's range as the branch sequence holds it.
    fn joint_ranges(&self) -> Vec<JointRange> {
        self.joint_names
            .iter()
            .zip(self.ranges())
            .map(|(name, (lo, hi))| JointRange {
                name: name.clone(),
                lo,
                hi,
            })
            .collect()
    }

    /// Joint angles for every sample in closed form, the tool turned by
    /// `rotations`: the branch sequence over the whole path that stays
    /// within the limits with no flip, beginning nearest `reference`; for
    /// the Panda with its seventh joint at one angle over the path, the
    /// angles scanned from `reference`'s outwards.
    ///
    /// # Errors
    /// No such sequence: the points no branch reaches, and what became of
    /// each branch (for the Panda, at the seventh joint's angle nearest
    /// `reference`'s).
    pub(super) fn on_branches(
        &self,
        closed: &ClosedForm,
        samples: &[PathSample],
        rotations: &[k::UnitQuaternion<f64>],
        reference: &[f64],
    ) -> Result<Vec<Vec<f64>>, ExportError> {
        if samples.is_empty() {
            return Ok(Vec::new());
        }
        let joints = self.joint_ranges();
        let pose = |i: usize| {
            let [x, y, z] = samples[i].position_m;
            k::Isometry3::from_parts(k::Translation3::new(x, y, z), rotations[i])
        };
        let s = |i: usize| samples[i].s_m;
        let refused = match closed {
            ClosedForm::Ur(ur) => {
                let solutions: Vec<_> = (0..samples.len())
                    .map(|i| ur.solutions(&pose(i), reference[5]))
                    .collect();
                let names = Branches {
                    count: 8,
                    name: &branches::ur_branch,
                };
                match branches::sequence(&solutions, &joints, reference, &names, &s) {
                    Ok(q) => return Ok(q),
                    Err(no) => (no, String::new()),
                }
            }
            ClosedForm::Panda(panda) => {
                let (lo, hi) = (joints[6].lo, joints[6].hi);
                let steps = ((hi - lo) / Q7_STEP_RAD).floor() as usize;
                let mut angles: Vec<f64> = (0..=steps)
                    .map(|k| lo + k as f64 * Q7_STEP_RAD)
                    .chain([reference[6].clamp(lo, hi)])
                    .collect();
                angles.sort_by(|a, b| {
                    (a - reference[6])
                        .abs()
                        .total_cmp(&(b - reference[6]).abs())
                });
                let names = Branches {
                    count: 4,
                    name: &branches::panda_branch,
                };
                let mut first: Option<NoSequence> = None;
                // The smoothest sequence found, by its fastest turn per metre.
                let mut best: Option<(f64, Vec<Vec<f64>>)> = None;
                for q7 in &angles {
                    // A quick look at every 32nd sample before them all.
                    let coarse = (0..samples.len())
                        .step_by(32)
                        .all(|i| !panda.solutions(&pose(i), *q7, reference[0]).is_empty());
                    if !coarse && first.is_some() {
                        continue;
                    }
                    let solutions: Vec<_> = (0..samples.len())
                        .map(|i| panda.solutions(&pose(i), *q7, reference[0]))
                        .collect();
                    match branches::sequence(&solutions, &joints, reference, &names, &s) {
                        Ok(q) => {
                            let rate = turn_rate(&q, samples);
                            if rate <= SMOOTH_RAD_PER_M {
                                return Ok(q);
                            }
                            if best.as_ref().is_none_or(|(r, _)| rate < *r) {
                                best = Some((rate, q));
                            }
                        }
                        Err(no) => {
                            first.get_or_insert(no);
                        }
                    }
                }
                if let Some((_, q)) = best {
                    return Ok(q);
                }
                let no = first.expect("at least one angle of the seventh joint");
                let nearest = angles.first().copied().unwrap_or(reference[6]);
                (
                    no,
                    format!(
                        "; the seventh joint tried at every {Q7_STEP_RAD} rad of its range, the branches said at {nearest:.3} rad"
                    ),
                )
            }
        };
        Err(self.no_sequence(refused.0, &refused.1, samples))
    }

    /// A branch sequence's refusal as an export's: the points no branch
    /// reaches (or where every sequence stops), and what became of each.
    fn no_sequence(&self, no: NoSequence, also: &str, samples: &[PathSample]) -> ExportError {
        let points: Vec<f64> = if no.unreachable.is_empty() {
            vec![samples[no.stuck_at.min(samples.len() - 1)].s_m]
        } else {
            no.unreachable.iter().map(|&i| samples[i].s_m).collect()
        };
        let message = if no.unreachable.is_empty() {
            format!(
                "frame: no branch of {} follows the path within its joint limits without a flip, stuck at s = {:.4} m ({}{also})",
                self.robot_name,
                points[0],
                no.branches.join("; ")
            )
        } else {
            format!(
                "frame: {} point(s) the URDF arm cannot reach within its joint limits on any branch, the first at s = {:.4} m ({}{also})",
                points.len(),
                points[0],
                no.branches.join("; ")
            )
        };
        ExportError::Unreachable {
            message,
            points_s_m: points,
        }
    }
}
