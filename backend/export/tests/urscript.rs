//! URScript for a named arm: solved with the arm as the joint export is,
//! refused where it would be, and on the same branch (its first `movej` is
//! the joint export's first point).

use silc_export::{About, ExportRequest, StoredPath, render};
use silc_learner::{Grid, PathSpec, Profile};

fn stored() -> StoredPath {
    let grid = Grid::new(0.3, 0.002).unwrap();
    StoredPath {
        path: PathSpec::line(&[0.0, 0.0], &[0.3, 0.0]),
        profiles: vec![Profile::from_fn(grid, |s| {
            0.05 * (std::f64::consts::PI * s / 0.3).sin().powi(2)
        })],
    }
}

fn about() -> About {
    support::about("s")
}

fn request(format: &str, urdf: &str, x_m: f64, timed: bool) -> ExportRequest {
    ExportRequest {
        format: format.into(),
        urdf_name: Some(urdf.into()),
        x_m: Some(x_m),
        y_m: Some(0.2),
        z_m: Some(0.2),
        max_velocity_m_s: timed.then_some(0.1),
        max_acceleration_m_s2: timed.then_some(0.5),
        sample_period_s: timed.then_some(0.008),
        ..ExportRequest::default()
    }
}

mod support;
use support::library as arms;

/// The numbers in `[…]` after `prefix` on the first line that has it.
fn vector_after(text: &str, prefix: &str) -> Vec<f64> {
    let line = text.lines().find(|l| l.contains(prefix)).unwrap();
    let from = line.find(prefix).unwrap() + prefix.len();
    let inner = &line[from..line[from..].find(']').unwrap() + from];
    inner
        .split(',')
        .map(|v| v.trim().parse::<f64>().unwrap())
        .collect()
}

#[test]
fn urscript_for_an_arm_takes_the_joint_exports_branch() {
    for (arm, timed) in [
        ("ur5", false),
        ("ur5", true),
        ("ur10", true),
        ("ur5-joint-limited", false),
    ] {
        let (_, joints) = render(
            &request("ros2-joint-trajectory", arm, 0.3, timed),
            stored(),
            about(),
            arms,
        )
        .unwrap();
        let (_, script) = render(
            &request("urscript", arm, 0.3, timed),
            stored(),
            about(),
            arms,
        )
        .unwrap();
        let first = vector_after(&joints, "- positions: [");
        let movej = vector_after(&script, "movej([");
        assert_eq!(first.len(), 6, "{arm}");
        for (a, b) in first.iter().zip(&movej) {
            assert!((a - b).abs() <= 1e-9, "{arm}: movej {movej:?} vs {first:?}");
        }
        if timed {
            // Every servo target is the joint export's point.
            let points = joints.matches("- positions: [").count();
            assert_eq!(script.matches("servoj([").count(), points, "{arm}");
        } else {
            assert!(script.contains("movel(get_forward_kin(["), "{arm}");
        }
        assert!(
            !script.contains("get_inverse_kin"),
            "{arm}: the controller chooses no branch"
        );
    }
}

#[test]
fn urscript_for_an_arm_is_refused_where_its_joint_export_is() {
    // 3 m in front of a UR5: out of its reach, both refused the same way.
    let joints = render(
        &request("ros2-joint-trajectory", "ur5", 3.0, false),
        stored(),
        about(),
        arms,
    )
    .unwrap_err();
    let script = render(
        &request("urscript", "ur5", 3.0, false),
        stored(),
        about(),
        arms,
    )
    .unwrap_err();
    assert_eq!(script.field(), joints.field());
    assert_eq!(script.field(), Some("frame"));
    assert_eq!(script.to_string(), joints.to_string());
    assert!(script.points_s_m().is_some_and(|p| !p.is_empty()));
    // Without an arm, URScript is the controller's to solve, as before.
    let plain = ExportRequest {
        urdf_name: None,
        ..request("urscript", "ur5", 3.0, false)
    };
    let (_, text) = render(&plain, stored(), about(), arms).unwrap();
    assert!(text.contains("get_inverse_kin(p[3"));
    // A Panda is no UR controller's arm.
    let e = render(
        &request("urscript", "panda", 0.35, false),
        stored(),
        about(),
        arms,
    )
    .unwrap_err();
    assert_eq!(e.field(), Some("urdf_name"), "{e}");
}
