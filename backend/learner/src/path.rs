//! The nominal path: a polyline in 2-D or 3-D, parameterised by arc length,
//! with a smooth frame of normals along it. The learner works in path
//! coordinates `(s, offsets)`; this module converts to and from Cartesian.

use nalgebra::{Rotation3, Unit, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, within_cell};

/// A tangent and the normals at one place on the path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub tangent: Vector3<f64>,
    /// In 2-D only `normals[0]` is used: the tangent turned 90° to the left
    /// in the x-y plane. In 3-D both, with `normals[1] = tangent × normals[0]`.
    pub normals: [Vector3<f64>; 2],
}

/// The serialisable description of a nominal path.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSpec {
    /// Vertices in the robot's base frame (m): `[x, y]` for a 2-D path,
    /// `[x, y, z]` for a 3-D one; all of the same length, each coordinate
    /// within ±1000 m.
    pub points: Vec<Vec<f64>>,
}

impl PathSpec {
    /// A straight segment.
    pub fn line(start: &[f64], end: &[f64]) -> Self {
        Self {
            points: vec![start.to_vec(), end.to_vec()],
        }
    }
}

/// A validated nominal path.
#[derive(Debug, Clone, PartialEq)]
pub struct NominalPath {
    dims: usize,
    points: Vec<Vector3<f64>>,
    cumulative: Vec<f64>,
    /// One frame per segment, and one per vertex blending its two segments.
    segment_frames: Vec<Frame>,
    frames: Vec<Frame>,
}

/// The fraction of a segment's length at each end over which its frame blends
/// into the vertex's.
const BLEND: f64 = 0.25;

impl NominalPath {
    /// Builds the path and its frames.
    ///
    /// # Errors
    /// Fewer than two points, points of mixed or unsupported dimension,
    /// non-finite coordinates, or two consecutive points closer than 1 µm.
    pub fn new(spec: &PathSpec) -> Result<Self, LearnerError> {
        if spec.points.len() < 2 {
            return Err(LearnerError::invalid(
                "path.points",
                "needs at least two points",
            ));
        }
        let dims = spec.points[0].len();
        if dims != 2 && dims != 3 {
            return Err(LearnerError::invalid(
                "path.points[0]",
                format!("a point has 2 (x, y) or 3 (x, y, z) coordinates, got {dims}"),
            ));
        }
        let mut points = Vec::with_capacity(spec.points.len());
        for (i, p) in spec.points.iter().enumerate() {
            if p.len() != dims {
                return Err(LearnerError::invalid(
                    format!("path.points[{i}]"),
                    format!("has {} coordinates, the first point has {dims}", p.len()),
                ));
            }
            for (k, c) in p.iter().enumerate() {
                within_cell(&format!("path.points[{i}][{k}]"), *c)?;
            }
            points.push(Vector3::new(p[0], p[1], if dims == 3 { p[2] } else { 0.0 }));
        }
        let mut cumulative = vec![0.0];
        for i in 1..points.len() {
            let len = (points[i] - points[i - 1]).norm();
            if len < 1e-6 {
                return Err(LearnerError::invalid(
                    format!("path.points[{i}]"),
                    "is closer than 1 µm to the point before it",
                ));
            }
            cumulative.push(cumulative[i - 1] + len);
        }
        let (segment_frames, frames) = frames_along(&points, dims);
        Ok(Self {
            dims,
            points,
            cumulative,
            segment_frames,
            frames,
        })
    }

    /// 2 or 3.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// The number of normal axes: 1 in 2-D, 2 in 3-D.
    pub fn normal_axes(&self) -> usize {
        self.dims - 1
    }

    /// Total arc length `L` (m).
    pub fn length(&self) -> f64 {
        *self.cumulative.last().unwrap_or(&0.0)
    }

    /// The vertices.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    fn locate(&self, s: f64) -> (usize, f64) {
        let s = s.clamp(0.0, self.length());
        let seg = self
            .cumulative
            .partition_point(|c| *c <= s)
            .saturating_sub(1)
            .min(self.points.len() - 2);
        let len = self.cumulative[seg + 1] - self.cumulative[seg];
        (seg, ((s - self.cumulative[seg]) / len).clamp(0.0, 1.0))
    }

    /// The nominal point at `s` (clamped to `[0, L]`).
    pub fn point_at(&self, s: f64) -> Vector3<f64> {
        let (i, w) = self.locate(s);
        self.points[i].lerp(&self.points[i + 1], w)
    }

    /// The frame at `s`. On the middle of a segment it is the segment's own
    /// frame; within a quarter of the segment's length of a vertex it blends
    /// into the vertex's frame, so that an offset path stays continuous
    /// through corners.
    pub fn frame_at(&self, s: f64) -> Frame {
        let (i, w) = self.locate(s);
        self.frame_on(i, w)
    }

    /// The frame at fraction `w` of segment `i`.
    fn frame_on(&self, i: usize, w: f64) -> Frame {
        let segment = &self.segment_frames[i];
        let (vertex, weight) = if w < BLEND {
            (&self.frames[i], 1.0 - w / BLEND)
        } else if w > 1.0 - BLEND {
            (&self.frames[i + 1], 1.0 - (1.0 - w) / BLEND)
        } else {
            return *segment;
        };
        let tangent = segment.tangent.lerp(&vertex.tangent, weight).normalize();
        if self.dims == 2 {
            return planar_frame(tangent);
        }
        let n0 = segment.normals[0].lerp(&vertex.normals[0], weight);
        let n0 = (n0 - tangent * tangent.dot(&n0)).normalize();
        Frame {
            tangent,
            normals: [n0, tangent.cross(&n0)],
        }
    }

    /// The nominal point and the normals at `s`, found once.
    pub fn point_and_normals(&self, s: f64) -> (Vector3<f64>, [Vector3<f64>; 2]) {
        let (i, w) = self.locate(s);
        (
            self.points[i].lerp(&self.points[i + 1], w),
            self.frame_on(i, w).normals,
        )
    }

    /// The Cartesian point at `s` displaced by `offsets` along the normals.
    pub fn to_cartesian(&self, s: f64, offsets: &[f64]) -> Vector3<f64> {
        let (point, normals) = self.point_and_normals(s);
        offsets
            .iter()
            .zip(normals.iter())
            .fold(point, |p, (o, n)| p + n * *o)
    }

    /// Path coordinates of a Cartesian point: `s` of the nearest point of the
    /// polyline, and the offsets of `p` along the normals there. Exact on
    /// straight stretches; near corners of the polyline the blended normals
    /// make it an approximation of [`to_cartesian`](Self::to_cartesian)'s
    /// inverse.
    pub fn project(&self, p: &Vector3<f64>) -> (f64, [f64; 2]) {
        let mut best = (f64::INFINITY, 0.0);
        for i in 0..self.points.len() - 1 {
            let a = self.points[i];
            let ab = self.points[i + 1] - a;
            let w = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            let d = (a + ab * w - p).norm_squared();
            if d < best.0 {
                let s = self.cumulative[i] + w * (self.cumulative[i + 1] - self.cumulative[i]);
                best = (d, s);
            }
        }
        let s = best.1;
        let frame = self.frame_at(s);
        let d = p - self.point_at(s);
        (
            s,
            [
                d.dot(&frame.normals[0]),
                if self.dims == 3 {
                    d.dot(&frame.normals[1])
                } else {
                    0.0
                },
            ],
        )
    }
}

fn planar_frame(tangent: Vector3<f64>) -> Frame {
    Frame {
        tangent,
        normals: [Vector3::new(-tangent.y, tangent.x, 0.0), Vector3::z()],
    }
}

/// The frame of each segment and of each vertex. In 3-D the first normal is
/// carried from segment to segment by the rotation between their directions
/// (a rotation-minimising frame), starting from the world "up" projected off
/// the first segment; a vertex's frame is the mean of its two segments'.
fn frames_along(points: &[Vector3<f64>], dims: usize) -> (Vec<Frame>, Vec<Frame>) {
    let segments: Vec<Vector3<f64>> = points
        .windows(2)
        .map(|w| (w[1] - w[0]).normalize())
        .collect();
    let mut segment_frames = Vec::with_capacity(segments.len());
    let t0 = segments[0];
    let up = if t0.z.abs() < 0.99 {
        Vector3::z()
    } else {
        Vector3::x()
    };
    let mut n0 = (up - t0 * t0.dot(&up)).normalize();
    for (i, t) in segments.iter().enumerate() {
        if dims == 2 {
            segment_frames.push(planar_frame(*t));
            continue;
        }
        if i > 0 {
            let rotation = Rotation3::rotation_between(&segments[i - 1], t).unwrap_or_else(|| {
                // A full reversal: turn half a circle about the current normal.
                Rotation3::from_axis_angle(&Unit::new_normalize(n0), std::f64::consts::PI)
            });
            n0 = rotation * n0;
            n0 = (n0 - t * t.dot(&n0)).normalize();
        }
        segment_frames.push(Frame {
            tangent: *t,
            normals: [n0, t.cross(&n0)],
        });
    }
    let last = segment_frames.len() - 1;
    let vertex_frames = (0..points.len())
        .map(|i| {
            if i == 0 {
                return segment_frames[0];
            }
            if i > last {
                return segment_frames[last];
            }
            let (a, b) = (&segment_frames[i - 1], &segment_frames[i]);
            let sum = a.tangent + b.tangent;
            let tangent = if sum.norm() < 1e-9 {
                b.tangent
            } else {
                sum.normalize()
            };
            if dims == 2 {
                return planar_frame(tangent);
            }
            let n = a.normals[0] + b.normals[0];
            let n = n - tangent * tangent.dot(&n);
            let n0 = if n.norm() < 1e-9 {
                b.normals[0]
            } else {
                n.normalize()
            };
            Frame {
                tangent,
                normals: [n0, tangent.cross(&n0)],
            }
        })
        .collect();
    (segment_frames, vertex_frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_2d_path_has_the_left_normal() {
        let path = NominalPath::new(&PathSpec::line(&[0.5, 0.0], &[0.9, 0.0])).unwrap();
        assert!((path.length() - 0.4).abs() < 1e-12);
        let p = path.to_cartesian(0.1, &[0.2]);
        assert!((p - Vector3::new(0.6, 0.2, 0.0)).norm() < 1e-12);
        let (s, o) = path.project(&p);
        assert!((s - 0.1).abs() < 1e-12 && (o[0] - 0.2).abs() < 1e-12);
    }

    #[test]
    fn offset_path_is_continuous_through_a_corner() {
        let spec = PathSpec {
            points: vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![1.0, 1.0]],
        };
        let path = NominalPath::new(&spec).unwrap();
        let mut prev = path.to_cartesian(0.0, &[0.05]);
        for i in 1..=2000 {
            let p = path.to_cartesian(2.0 * i as f64 / 2000.0, &[0.05]);
            assert!((p - prev).norm() < 5e-3, "jump at step {i}");
            prev = p;
        }
    }

    #[test]
    fn frames_in_3d_are_orthonormal_and_projection_inverts_on_straight_parts() {
        let spec = PathSpec {
            points: vec![
                vec![0.0, 0.0, 0.0],
                vec![1.0, 0.0, 0.0],
                vec![1.0, 1.0, 0.5],
            ],
        };
        let path = NominalPath::new(&spec).unwrap();
        assert_eq!(path.normal_axes(), 2);
        for i in 0..=20 {
            let f = path.frame_at(path.length() * i as f64 / 20.0);
            assert!((f.tangent.norm() - 1.0).abs() < 1e-9);
            assert!(f.tangent.dot(&f.normals[0]).abs() < 1e-9);
            assert!(f.tangent.dot(&f.normals[1]).abs() < 1e-9);
            assert!(f.normals[0].dot(&f.normals[1]).abs() < 1e-9);
        }
        // On the second segment, far from its corner.
        let s = 1.0 + 0.5 * (1.25f64).sqrt();
        let p = path.to_cartesian(s, &[0.01, -0.02]);
        let (s2, o) = path.project(&p);
        assert!((s2 - s).abs() < 1e-9);
        assert!((o[0] - 0.01).abs() < 1e-9 && (o[1] + 0.02).abs() < 1e-9);
    }

    #[test]
    fn bad_paths_are_refused_naming_the_point() {
        let one = PathSpec {
            points: vec![vec![0.0, 0.0]],
        };
        assert_eq!(NominalPath::new(&one).unwrap_err().field(), "path.points");
        let mixed = PathSpec {
            points: vec![vec![0.0, 0.0], vec![1.0, 0.0, 0.0]],
        };
        assert_eq!(
            NominalPath::new(&mixed).unwrap_err().field(),
            "path.points[1]"
        );
        let nan = PathSpec {
            points: vec![vec![0.0, 0.0], vec![f64::NAN, 0.0]],
        };
        assert_eq!(
            NominalPath::new(&nan).unwrap_err().field(),
            "path.points[1][0]"
        );
        let dup = PathSpec {
            points: vec![vec![0.0, 0.0], vec![0.0, 0.0]],
        };
        assert_eq!(
            NominalPath::new(&dup).unwrap_err().field(),
            "path.points[1]"
        );
    }
}
