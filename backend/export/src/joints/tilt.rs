//! A tolerance on the tool's tilt from the path's normal: where the exact
//! normal pose is out of reach or past a joint limit, the tool may lean by
//! up to the tolerance (a cone about the normal). The lean is one
//! direction and angle, ramped in and out smoothly along the path around
//! where the exact pose fails (or held over the whole path where that is
//! what works), so that the joints stay as smooth as the path: a tilt that
//! changed from sample to sample would make the joints jump.

use std::f64::consts::PI;

use super::{Aim, UrdfArm};
use crate::{ExportError, PathSample};

/// How far beyond the points the exact pose fails the full tilt is kept (m).
const HELD_BEYOND_M: f64 = 0.01;

/// Over how much of the path the tilt ramps in and out (m): 10° over 5 cm
/// turns the wrist at 3.5 rad per metre of path.
const RAMP_M: f64 = 0.05;

/// The tilt's magnitudes tried (deg), smallest first, up to the
/// tolerance (and the tolerance itself): the lean is the least of these
/// that works, whatever the tolerance.
const ANGLES_DEG: [f64; 9] = [1.0, 2.5, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 45.0];

/// The magnitudes tried for `tolerance_rad` (rad), smallest first.
fn magnitudes(tolerance_rad: f64) -> Vec<f64> {
    let mut out: Vec<f64> = ANGLES_DEG
        .iter()
        .map(|d| d.to_radians())
        .filter(|a| *a < tolerance_rad - 1e-12)
        .collect();
    out.push(tolerance_rad);
    out
}

/// The directions tried in the tool's plane (every 45°).
const DIRECTIONS: usize = 8;

/// How the tool leans from the normal along the path: about the axis at
/// `azimuth_rad` in the tool's x–y plane, by `angle_rad` where `region`
/// says (all the path where it is none), ramped in and out around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tilt {
    pub azimuth_rad: f64,
    pub angle_rad: f64,
    /// Where along the path (m) the full tilt holds; none: all of it.
    pub region: Option<(f64, f64)>,
}

impl Tilt {
    /// No tilt: the exact normal.
    pub const NONE: Self = Self {
        azimuth_rad: 0.0,
        angle_rad: 0.0,
        region: None,
    };

    /// The share of the full tilt at `s` (m): 1 in the region, a cosine
    /// ramp to 0 over [`RAMP_M`] either side (smooth in s).
    pub fn weight(&self, s: f64) -> f64 {
        let Some((lo, hi)) = self.region else {
            return 1.0;
        };
        let d = if s < lo {
            lo - s
        } else if s > hi {
            s - hi
        } else {
            0.0
        };
        if d >= RAMP_M {
            0.0
        } else {
            0.5 * (1.0 + (PI * d / RAMP_M).cos())
        }
    }

    /// The tilt at `s` (rad).
    pub fn angle_at(&self, s: f64) -> f64 {
        self.angle_rad * self.weight(s)
    }

    /// `normals` (w, x, y, z: the tool's orientation at each of `samples`)
    /// leaned as this tilt says.
    pub fn apply(&self, samples: &[PathSample], normals: &[[f64; 4]]) -> Vec<[f64; 4]> {
        if self.angle_rad == 0.0 {
            return normals.to_vec();
        }
        let axis = k::nalgebra::Unit::new_normalize(k::nalgebra::Vector3::new(
            self.azimuth_rad.cos(),
            self.azimuth_rad.sin(),
            0.0,
        ));
        samples
            .iter()
            .zip(normals)
            .map(|(s, q)| {
                let t = super::quaternion(*q)
                    * k::UnitQuaternion::from_axis_angle(&axis, self.angle_at(s.s_m));
                [t.w, t.i, t.j, t.k]
            })
            .collect()
    }
}

impl UrdfArm {
    /// The least tilt within `tolerance_rad` with which the arm follows
    /// `samples` with the tool along `normals`, and the joints on it: none where the exact pose
    /// works; else the smallest lean (a quarter of the tolerance at a time,
    /// eight directions) ramped in around where the exact pose fails, or,
    /// where a local lean does not do, held over the whole path.
    ///
    /// # Errors
    /// The exact pose's refusal where no tilt within the tolerance helps
    /// (saying so), or where the arm has no closed-form kinematics to
    /// search the tilts with (`tilt_tolerance_deg`).
    pub fn tilt_for(
        &self,
        samples: &[PathSample],
        normals: &[[f64; 4]],
        tolerance_rad: f64,
    ) -> Result<(Tilt, Vec<Vec<f64>>), ExportError> {
        let refused = match self.joints_aimed(samples, Aim::Given(normals), |_| {}) {
            Ok(q) => return Ok((Tilt::NONE, q)),
            Err(e @ ExportError::Invalid { .. }) => return Err(e),
            Err(e) => e,
        };
        let Some(closed) = &self.closed else {
            return Err(ExportError::invalid(
                "tilt_tolerance_deg",
                format!(
                    "a tilt is searched on arms solved in closed form (the UR family, the Panda); {} is solved numerically, and the exact normal pose fails: {refused}",
                    self.robot_name
                ),
            ));
        };
        let points = refused.points_s_m().unwrap_or_default();
        let local = points
            .iter()
            .fold(None, |r: Option<(f64, f64)>, &s| {
                Some(r.map_or((s, s), |(lo, hi)| (lo.min(s), hi.max(s))))
            })
            .map(|(lo, hi)| (lo - HELD_BEYOND_M, hi + HELD_BEYOND_M));
        let reference = self.seeds().swap_remove(0);
        let regions: Vec<Option<(f64, f64)>> = local.map(Some).into_iter().chain([None]).collect();
        for angle_rad in magnitudes(tolerance_rad) {
            for d in 0..DIRECTIONS {
                for &region in &regions {
                    let tilt = Tilt {
                        azimuth_rad: 2.0 * PI * d as f64 / DIRECTIONS as f64,
                        angle_rad,
                        region,
                    };
                    let leaned = tilt.apply(samples, normals);
                    let rotations = self.rotations(samples, Aim::Given(&leaned), &[])?;
                    if let Ok(q) = self.on_branches(closed, samples, &rotations, &reference) {
                        return Ok((tilt, q));
                    }
                }
            }
        }
        let also = format!(
            "; no tilt within {}° of the normal ({} directions, ramped in where the pose fails or held over the path) holds it either",
            (tolerance_rad.to_degrees() * 1e6).round() / 1e6,
            DIRECTIONS
        );
        Err(match refused {
            ExportError::Unreachable {
                message,
                points_s_m,
            } => ExportError::Unreachable {
                message: message + &also,
                points_s_m,
            },
            other => other,
        })
    }
}
