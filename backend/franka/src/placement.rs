//! Where the session's path lies in the arm's base frame.
//!
//! A path is given in path coordinates (metres, 2-D in the x-y plane or
//! 3-D). The placement puts its point `p` at `R·p + translation` in the
//! base frame, `R` from roll, pitch and yaw about x, y, z: the frame
//! parameters of `GET …/export` (`x_m`, …, `yaw_rad`), so an exported path
//! and a trial on the arm are where each other are.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use silc_learner::NominalPath;

/// The path frame in the arm's base frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Where the path's origin is (m, base frame), each within 10 m of
    /// the base.
    #[schema(min_items = 3, max_items = 3)]
    pub translation_m: [f64; 3],
    /// Roll, pitch, yaw about the base's x, y, z (rad): `R = Rz·Ry·Rx`,
    /// each within a turn (±2π).
    #[schema(min_items = 3, max_items = 3)]
    pub rotation_rpy_rad: [f64; 3],
}

/// Where [`Placement::centred`] puts the middle of a path: in front of the
/// arm at table height, where an FR3 with its tool pointing down reaches
/// about 25 cm every way.
pub const CENTRE_M: [f64; 3] = [0.45, 0.0, 0.35];

impl Placement {
    /// The default for a path: its x axis along the base's y (across the
    /// front of the arm), its y axis up (a 2-D path's normal, "above" an
    /// obstacle, is up), its z axis towards the arm's front; the middle of
    /// its bounding box at [`CENTRE_M`].
    pub fn centred(path: &NominalPath) -> Self {
        let rotation = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            0.0, 0.0, 1.0, //
            1.0, 0.0, 0.0, //
            0.0, 1.0, 0.0,
        ));
        let (lo, hi) = path.points().iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let middle = rotation * ((lo + hi) / 2.0);
        let (roll, pitch, yaw) = rotation.euler_angles();
        Self {
            translation_m: (Vector3::from(CENTRE_M) - middle).into(),
            rotation_rpy_rad: [roll, pitch, yaw],
        }
    }

    /// # Errors
    /// A number that is not finite, named by its field.
    pub fn validate(&self) -> Result<(), (String, String)> {
        for (name, values) in [
            ("translation_m", self.translation_m),
            ("rotation_rpy_rad", self.rotation_rpy_rad),
        ] {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err((format!("placement.{name}[{i}]"), "must be finite".into()));
            }
        }
        if let Some(i) = self.translation_m.iter().position(|v| v.abs() > 10.0) {
            return Err((
                format!("placement.translation_m[{i}]"),
                "more than 10 m from the arm's base".into(),
            ));
        }
        // An angle of more than a turn is a unit slip (degrees), not a pose.
        if let Some(i) = self
            .rotation_rpy_rad
            .iter()
            .position(|v| v.abs() > std::f64::consts::TAU)
        {
            return Err((
                format!("placement.rotation_rpy_rad[{i}]"),
                "more than a turn (2π rad): radians, not degrees".into(),
            ));
        }
        Ok(())
    }

    pub fn rotation(&self) -> Rotation3<f64> {
        let [r, p, y] = self.rotation_rpy_rad;
        Rotation3::from_euler_angles(r, p, y)
    }
}

/// The nominal path in the base frame.
#[derive(Debug, Clone)]
pub struct PlacedPath {
    path: NominalPath,
    rotation: Rotation3<f64>,
    translation: Vector3<f64>,
}

/// A point of the path in the base frame with its frame there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    pub point: Vector3<f64>,
    pub tangent: Vector3<f64>,
    pub normals: [Vector3<f64>; 2],
}

impl PlacedPath {
    pub fn new(path: NominalPath, placement: &Placement) -> Self {
        Self {
            path,
            rotation: placement.rotation(),
            translation: Vector3::from(placement.translation_m),
        }
    }

    pub fn length(&self) -> f64 {
        self.path.length()
    }

    pub fn normal_axes(&self) -> usize {
        self.path.normal_axes()
    }

    /// The nominal point at `s` and the frame there, in the base frame.
    pub fn at(&self, s: f64) -> PathPoint {
        let frame = self.path.frame_at(s);
        PathPoint {
            point: self.rotation * self.path.point_at(s) + self.translation,
            tangent: self.rotation * frame.tangent,
            normals: [
                self.rotation * frame.normals[0],
                self.rotation * frame.normals[1],
            ],
        }
    }

    /// The point at `s` displaced by `offsets` along the normals (base frame).
    pub fn to_base(&self, s: f64, offsets: &[f64]) -> Vector3<f64> {
        self.rotation * self.path.to_cartesian(s, offsets) + self.translation
    }

    /// Path coordinates of a point of the base frame: `s` of the nearest
    /// point of the path, the offsets along the normals there.
    pub fn project(&self, point: &Vector3<f64>) -> (f64, [f64; 2]) {
        let local = self.rotation.inverse() * (point - self.translation);
        self.path.project(&local)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use silc_learner::PathSpec;

    fn line() -> NominalPath {
        NominalPath::new(&PathSpec::line(&[0.5, 0.0], &[0.9, 0.0])).unwrap()
    }

    #[test]
    fn the_centred_placement_lays_a_planar_path_across_the_front_with_its_normal_up() {
        let path = line();
        let placement = Placement::centred(&path);
        let placed = PlacedPath::new(path, &placement);
        let start = placed.at(0.0);
        let middle = placed.at(0.2);
        assert!((middle.point - Vector3::from(CENTRE_M)).norm() < 1e-12);
        assert!((start.point - Vector3::new(0.45, -0.2, 0.35)).norm() < 1e-12);
        assert!((start.tangent - Vector3::y()).norm() < 1e-12);
        assert!((start.normals[0] - Vector3::z()).norm() < 1e-12);
        // The rpy it reports gives the same rotation back.
        let again = Placement {
            rotation_rpy_rad: placement.rotation_rpy_rad,
            ..placement
        };
        assert!((again.rotation().matrix() - placement.rotation().matrix()).norm() < 1e-12);
    }

    #[test]
    fn projection_inverts_the_offset_point() {
        let path = line();
        let placement = Placement {
            translation_m: [0.1, -0.3, 0.2],
            rotation_rpy_rad: [0.3, -0.2, 1.1],
        };
        let placed = PlacedPath::new(path, &placement);
        let p = placed.to_base(0.13, &[0.021]);
        let (s, offsets) = placed.project(&p);
        assert!((s - 0.13).abs() < 1e-12, "{s}");
        assert!((offsets[0] - 0.021).abs() < 1e-12);
    }

    #[test]
    fn a_placement_that_is_not_finite_names_its_field() {
        let p = Placement {
            translation_m: [0.0, f64::NAN, 0.0],
            rotation_rpy_rad: [0.0; 3],
        };
        assert_eq!(p.validate().unwrap_err().0, "placement.translation_m[1]");
        let far = Placement {
            translation_m: [0.0, 0.0, 11.0],
            rotation_rpy_rad: [0.0; 3],
        };
        assert_eq!(far.validate().unwrap_err().0, "placement.translation_m[2]");
        let degrees = Placement {
            translation_m: [0.5, 0.0, 0.3],
            rotation_rpy_rad: [0.0, 0.0, 90.0],
        };
        assert_eq!(
            degrees.validate().unwrap_err().0,
            "placement.rotation_rpy_rad[2]"
        );
    }
}
