//! A tolerance on the tool's tilt from the normal: where the exact normal
//! pose leaves a joint's limits, the tool leans within the cone (every
//! exported posture checked by forward kinematics against the path's own
//! normal), the joints held within their limits, the tilt reported; where
//! the exact pose works, nothing is tilted.

use silc_export::{ExportRequest, UrdfArm};
use silc_learner::NominalPath;

mod support;
use support::{assert_within, export, points, taught, urdf};

fn request(arm: &str, at: [f64; 3], tolerance: Option<f64>) -> ExportRequest {
    ExportRequest {
        tilt_tolerance_deg: tolerance,
        ..support::request(arm, at, "normal", true)
    }
}

/// The tool's tilt (deg) from the taught path's normal at every point of
/// a joint trajectory, by the URDF's forward kinematics. The path is a
/// straight line in an unrotated frame, so its normal is one direction:
/// the tool's z is minus the path frame's first normal.
fn tilts(arm: &str, yaml: &str) -> Vec<f64> {
    let solver = UrdfArm::new(&urdf(arm), None).unwrap();
    let frame = NominalPath::new(&taught().path).unwrap().frame_at(0.1);
    let normal = -frame.normals[0];
    points(yaml)
        .1
        .iter()
        .map(|(_, q)| {
            let (_, r) = solver.forward_pose(q).unwrap();
            let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                r[0], r[1], r[2], r[3],
            ));
            (r * nalgebra::Vector3::z())
                .dot(&normal)
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees()
        })
        .collect()
}

#[test]
fn where_the_exact_normal_leaves_a_limit_the_tool_leans_within_the_cone() {
    // Placements where the exact normal pose is refused (a joint past its
    // limits, or out of reach, on every branch) and a lean of up to 10°
    // is not.
    for (arm, at) in [
        ("ur5", [-0.1, -0.3, 0.3]),
        ("ur5-joint-limited", [-0.3, 0.1, 0.6]),
        ("panda", [-0.3, 0.3, 0.3]),
    ] {
        let exact = export(&request(arm, at, None)).unwrap_err();
        assert_eq!(exact.field(), Some("frame"), "{arm}: {exact}");
        let r = export(&request(arm, at, Some(10.0)))
            .unwrap_or_else(|e| panic!("{arm} at {at:?} with 10°: {e}"));
        assert_within(arm, &r.text, arm);
        let timing = r.joint_timing.as_ref().unwrap();
        let report = timing.tilt.as_ref().expect("the tilt is reported");
        let measured = tilts(arm, &r.text);
        let max = measured.iter().copied().fold(0.0, f64::max);
        assert!(max <= 10.0 + 1e-6, "{arm}: {max}° past the cone");
        assert!(max > 0.1, "{arm}: it had to lean, {max}°");
        assert!(
            (report.max_deg - max).abs() < 1e-6,
            "{arm}: reported {} vs {max} by FK",
            report.max_deg
        );
        assert_eq!(report.samples, measured.len(), "{arm}");
        assert_eq!(report.tilt_deg.len(), measured.len(), "{arm}");
        for (a, b) in report.tilt_deg.iter().zip(&measured) {
            assert!((a - b).abs() < 1e-6, "{arm}: {a} vs {b}");
        }
        assert!(
            r.text
                .contains(&format!("at most {:.2}° (of 10°)", report.max_deg)),
            "{arm}: {}",
            &r.text[..400]
        );
        // Every point's tilt, in the file itself.
        let line = r
            .text
            .lines()
            .find_map(|l| l.strip_prefix("# tilt from the normal at each point (deg): "))
            .expect("the tilt per point");
        let listed: Vec<f64> = line.split(", ").map(|v| v.parse().unwrap()).collect();
        assert_eq!(listed.len(), measured.len(), "{arm}");
        for (a, b) in listed.iter().zip(&measured) {
            assert!((a - b).abs() <= 0.005 + 1e-9, "{arm}: listed {a} vs {b}");
        }
    }
}

#[test]
fn the_lean_is_the_least_that_works_whatever_the_tolerance() {
    let lean = |t: f64| {
        let r = export(&request("ur5", [-0.1, -0.3, 0.3], Some(t))).unwrap();
        r.joint_timing.unwrap().tilt.unwrap().max_deg
    };
    let (ten, wide) = (lean(10.0), lean(45.0));
    assert!(
        (ten - wide).abs() < 1e-9,
        "{ten}° with 10°, {wide}° with 45°"
    );
    assert!(ten <= 2.5 + 1e-6, "{ten}");
}

#[test]
fn where_the_exact_normal_works_nothing_leans() {
    let exact = export(&request("ur10", [-0.3, 0.2, 0.3], None)).unwrap();
    let r = export(&request("ur10", [-0.3, 0.2, 0.3], Some(10.0))).unwrap();
    let report = r.joint_timing.as_ref().unwrap().tilt.clone().unwrap();
    assert_eq!(report.tilted_samples, 0, "{report:?}");
    assert!(report.max_deg < 1e-4, "{report:?}");
    assert_eq!(points(&exact.text), points(&r.text));
    assert!(!r.text.contains("# tilt from the normal at each point"));
    assert!(
        r.text.contains(
            "the tool along the exact normal at every point (a tilt of up to 10° allowed)"
        ),
        "{}",
        &r.text[..400]
    );
}

#[test]
fn a_tilt_beyond_what_helps_is_refused_saying_so() {
    // Far out of the UR5's reach: no lean helps.
    let e = export(&request("ur5", [3.0, 0.0, 0.3], Some(10.0))).unwrap_err();
    assert_eq!(e.field(), Some("frame"));
    assert!(e.to_string().contains("no tilt within 10°"), "{e}");
    // Checked whatever the format, taken only where an arm is solved.
    for (format, arm) in [
        ("json", Some("ur5")),
        ("csv", None),
        ("ros2-path", None),
        ("ros2-joint-trajectory", None),
    ] {
        for tolerance in [10.0, f64::NAN, -5.0] {
            let r = ExportRequest {
                format: format.into(),
                urdf_name: arm.map(Into::into),
                ..request("ur5", [-0.3, 0.2, 0.3], Some(tolerance))
            };
            let r = ExportRequest {
                orientation: arm.map(|_| "normal".into()),
                ..r
            };
            let e = export(&r).unwrap_err();
            assert_eq!(
                e.field(),
                Some("tilt_tolerance_deg"),
                "{format} {tolerance}: {e}"
            );
        }
    }
    for (orientation, tolerance, field) in [
        ("fixed", 10.0, "tilt_tolerance_deg"),
        ("normal", 0.0, "tilt_tolerance_deg"),
        ("normal", 46.0, "tilt_tolerance_deg"),
        ("normal", f64::NAN, "tilt_tolerance_deg"),
    ] {
        let mut r = request("ur5", [-0.3, 0.2, 0.3], Some(tolerance));
        r.orientation = Some(orientation.into());
        let e = export(&r).unwrap_err();
        assert_eq!(e.field(), Some(field), "{orientation} {tolerance}: {e}");
    }
}
