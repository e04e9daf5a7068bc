//! Inverse kinematics from a URDF: a six-joint arm written for the tests.

use silc_export::{Placement, UrdfArm, place, sample_path};
use silc_learner::{Grid, PathSpec, Profile};

const URDF: &str = include_str!("../../../urdf/six-joint-demo.urdf");

/// In front of the arm at table height (0.3 m up).
fn at_table_height(samples: &mut [silc_export::PathSample]) {
    place(
        samples,
        &Placement {
            translation_m: [0.0, 0.0, 0.3],
            ..Placement::default()
        },
        None,
    )
    .unwrap();
}

/// The distance between two points (m).
fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The largest change of any joint between neighbouring samples (rad).
fn largest_step(q: &[Vec<f64>]) -> f64 {
    q.windows(2)
        .flat_map(|w| w[0].iter().zip(&w[1]).map(|(a, b)| (a - b).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn joints_reproduce_the_path_without_branch_flips() {
    let arm = UrdfArm::new(URDF, Some("j6")).unwrap();
    assert_eq!(arm.joint_names, ["j1", "j2", "j3", "j4", "j5", "j6"]);
    let path = PathSpec::line(&[0.5, 0.0], &[0.7, 0.0]);
    let grid = Grid::new(0.2, 0.005).unwrap();
    let offsets = vec![Profile::from_fn(grid, |s| {
        0.05 * (std::f64::consts::PI * s / 0.2).sin()
    })];
    let mut samples = sample_path(&path, &offsets).unwrap();
    at_table_height(&mut samples);
    let q = arm.joints(&samples).unwrap();
    for (s, q) in samples.iter().zip(&q) {
        let err = distance(arm.forward(q).unwrap(), s.position_m);
        assert!(err < 1e-6, "FK error {err} at s = {}", s.s_m);
    }
    let jump = largest_step(&q);
    assert!(jump < 0.2, "a branch flip: {jump} rad between neighbours");
}

#[test]
fn out_of_reach_and_malformed_urdf_are_reported() {
    let arm = UrdfArm::new(URDF, Some("j6")).unwrap();
    let path = PathSpec::line(&[2.0, 0.0], &[2.2, 0.0]);
    let grid = Grid::new(0.2, 0.05).unwrap();
    let samples = sample_path(&path, &[Profile::constant(grid, 0.0)]).unwrap();
    let e = arm.joints(&samples).unwrap_err().to_string();
    assert!(
        e.contains("cannot reach")
            && e.contains("s = 0.0000")
            && e.contains("beyond the arm's reach"),
        "{e}"
    );
    assert_eq!(
        UrdfArm::new("<robot", Some("j6")).err().unwrap().field(),
        Some("urdf")
    );
    assert_eq!(
        UrdfArm::new(URDF, Some("j9")).err().unwrap().field(),
        Some("end_joint")
    );
}

#[test]
fn joint_limits_are_kept() {
    // The same arm with its base yaw limited to ±0.1 rad: a path off to the
    // side needs more, and is reported.
    let tight = URDF.replacen(
        r#"lower="-3.1" upper="3.1""#,
        r#"lower="-0.1" upper="0.1""#,
        1,
    );
    // By default the chain ends at the last movable joint.
    let arm = UrdfArm::new(&tight, None).unwrap();
    assert_eq!(arm.joint_names.last().map(String::as_str), Some("j6"));
    let path = PathSpec::line(&[0.3, 0.3], &[0.3, 0.5]);
    let grid = Grid::new(0.2, 0.05).unwrap();
    let mut samples = sample_path(&path, &[Profile::constant(grid, 0.0)]).unwrap();
    at_table_height(&mut samples);
    let e = arm.joints(&samples).unwrap_err().to_string();
    assert!(e.contains("within its joint limits"), "{e}");
    assert!(e.contains("j1 would need"), "which joint limits it: {e}");
}

/// A 5 cm bump on a 30 cm path, placed at `translation` (m) in front of an
/// arm, and the joint angles of every 2 mm.
fn shipped(
    urdf: &str,
    translation_m: [f64; 3],
    roll_rad: f64,
) -> (UrdfArm, Vec<silc_export::PathSample>) {
    let arm = UrdfArm::new(urdf, None).unwrap();
    let path = PathSpec::line(&[0.0, 0.0], &[0.3, 0.0]);
    let grid = Grid::new(0.3, 0.002).unwrap();
    let offsets = vec![Profile::from_fn(grid, |s| {
        0.05 * (std::f64::consts::PI * s / 0.3).sin().powi(2)
    })];
    let mut samples = sample_path(&path, &offsets).unwrap();
    place(
        &mut samples,
        &Placement {
            translation_m,
            rotation_rpy_rad: [roll_rad, 0.0, 0.0],
        },
        None,
    )
    .unwrap();
    (arm, samples)
}

#[test]
fn the_shipped_arms_follow_paths_in_front_of_them() {
    let panda = include_str!("../../../urdf/panda.urdf");
    let ur5 = include_str!("../../../urdf/ur5.urdf");
    let ur10 = include_str!("../../../urdf/ur10.urdf");
    let limited = include_str!("../../../urdf/ur5-joint-limited.urdf");
    let half_pi = std::f64::consts::FRAC_PI_2;
    for (name, urdf, end, at, roll) in [
        // Behind its base, where the limited shoulder (±π) is at the end of
        // its range on one branch: the other branch follows the path.
        (
            "ur5-joint-limited",
            limited,
            "wrist_3_link-tool0_fixed_joint",
            [-0.55, -0.1, 0.2],
            0.0,
        ),
        (
            "ur5-joint-limited",
            limited,
            "wrist_3_link-tool0_fixed_joint",
            [-0.55, 0.1, 0.2],
            0.0,
        ),
        (
            "ur5-joint-limited",
            limited,
            "wrist_3_link-tool0_fixed_joint",
            [0.3, 0.2, 0.2],
            0.0,
        ),
        // Horizontal, on a table in front; vertical, the bump up.
        (
            "panda",
            panda,
            "panda_hand_tcp_joint",
            [0.35, -0.15, 0.3],
            0.0,
        ),
        (
            "panda",
            panda,
            "panda_hand_tcp_joint",
            [0.45, -0.15, 0.3],
            half_pi,
        ),
        (
            "ur5",
            ur5,
            "wrist_3_link-tool0_fixed_joint",
            [0.3, 0.2, 0.2],
            0.0,
        ),
        (
            "ur5",
            ur5,
            "wrist_3_link-tool0_fixed_joint",
            [0.4, 0.2, 0.3],
            half_pi,
        ),
        (
            "ur10",
            ur10,
            "wrist_3_link-tool0_fixed_joint",
            [0.5, 0.3, 0.2],
            0.0,
        ),
        (
            "ur10",
            ur10,
            "wrist_3_link-tool0_fixed_joint",
            [0.6, 0.3, 0.3],
            half_pi,
        ),
    ] {
        let (arm, samples) = shipped(urdf, at, roll);
        // Timed for the target as an export times it: every step within v
        // and a by differences, and the joints solved for those samples.
        let limits = silc_export::Limits {
            max_velocity_m_s: 0.25,
            max_acceleration_m_s2: 1.0,
            sample_period_s: 0.008,
            max_jerk_m_s3: Some(20.0),
        };
        let samples = silc_export::time_path(&samples, &limits).unwrap();
        let dt = limits.sample_period_s;
        let mut padded = vec![samples[0].position_m; 3];
        padded.extend(samples.iter().map(|s| s.position_m));
        padded.extend([samples[samples.len() - 1].position_m; 3]);
        let d = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        for w in padded.windows(4) {
            let a = d(d(w[2], w[1]), d(w[1], w[0]));
            let j = d(d(d(w[3], w[2]), d(w[2], w[1])), a);
            assert!(
                n(d(w[1], w[0])) / dt <= limits.max_velocity_m_s,
                "{name}: v"
            );
            assert!(
                n(a) / dt.powi(2) <= limits.max_acceleration_m_s2,
                "{name}: a"
            );
            assert!(n(j) / dt.powi(3) <= 20.0, "{name}: j");
        }
        assert_eq!(arm.end_joint, end, "{name}: the tool frame by default");
        // A UR's targets are in the controller's `base` frame (URScript's),
        // not ROS's `base_link`, turned 180° from it.
        let frame = if name == "panda" {
            "panda_link0"
        } else {
            "base"
        };
        assert_eq!(arm.base_frame, frame, "{name}");
        let q = arm
            .joints(&samples)
            .unwrap_or_else(|e| panic!("{name} at {at:?}: {e}"));
        for (s, q) in samples.iter().zip(&q) {
            let err = distance(arm.forward(q).unwrap(), s.position_m);
            assert!(err < 1e-6, "{name}: FK error {err} at s = {}", s.s_m);
        }
        let step = largest_step(&q);
        assert!(step <= 0.05, "{name}: a joint step of {step} rad");
    }
}

/// The angle between two quaternions `[w, x, y, z]` (rad).
fn angle(a: [f64; 4], b: [f64; 4]) -> f64 {
    let dot = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])
        .abs()
        .min(1.0);
    2.0 * dot.acos()
}

#[test]
fn the_tool_keeps_its_orientation_or_follows_the_normal() {
    use silc_export::{Aim, Canonical, ORIENTATION_TOLERANCE_RAD, tool_along_normals};
    let panda = include_str!("../../../urdf/panda.urdf");
    let ur5 = include_str!("../../../urdf/ur5.urdf");
    let half_pi = std::f64::consts::FRAC_PI_2;
    for (name, urdf, at) in [
        ("panda", panda, [0.45, -0.15, 0.3]),
        ("ur5", ur5, [0.4, 0.2, 0.3]),
    ] {
        // A vertical path, its normal up: `normal` turns the tool down onto it.
        let (arm, samples) = shipped(urdf, at, half_pi);
        let canonical = Canonical {
            format: "silc-path".into(),
            format_version: silc_export::FORMAT_VERSION,
            units: silc_export::Units {
                length: "m".into(),
                time: "s".into(),
            },
            frame: Placement {
                translation_m: at,
                rotation_rpy_rad: [half_pi, 0.0, 0.0],
            },
            about: silc_export::About {
                session_id: 1,
                session_name: "t".into(),
                accepted_path_id: 1,
                version: 1,
                scenario: serde_json::json!({}),
            },
            nominal_path: PathSpec::line(&[0.0, 0.0], &[0.3, 0.0]),
            offsets: Vec::new(),
            limits: None,
            samples: samples.clone(),
        };
        let normals = tool_along_normals(&canonical).unwrap();
        // The tool's z axis points down: the normal (+y of the path) is up.
        let down = normals[0];
        let z_axis_z = 1.0 - 2.0 * (down[1] * down[1] + down[2] * down[2]);
        assert!((z_axis_z + 1.0).abs() < 1e-9, "{name}: tool z {z_axis_z}");
        for (aim, what) in [(Aim::AsAtFirst, "fixed"), (Aim::Given(&normals), "normal")] {
            let q = arm
                .joints_aimed(&samples, aim, |_| {})
                .unwrap_or_else(|e| panic!("{name} {what}: {e}"));
            let (_, first) = arm.forward_pose(&q[0]).unwrap();
            for (i, (s, q)) in samples.iter().zip(&q).enumerate() {
                let (p, r) = arm.forward_pose(q).unwrap();
                let err = distance(p, s.position_m);
                assert!(err < 1e-6, "{name} {what}: FK error {err}");
                let want = match aim {
                    Aim::Given(n) => n[i],
                    _ => first,
                };
                let off = angle(r, want);
                assert!(
                    off <= 2.0 * ORIENTATION_TOLERANCE_RAD,
                    "{name} {what}: {off} rad off"
                );
            }
            let step = largest_step(&q);
            assert!(step <= 0.05, "{name} {what}: a joint step of {step} rad");
        }
    }
}

#[test]
fn the_solve_starts_where_the_arm_is_when_told() {
    let ur5 = include_str!("../../../urdf/ur5.urdf");
    let (arm, samples) = shipped(ur5, [0.3, 0.2, 0.2], 0.0);
    let free = arm.joints(&samples).unwrap();
    let e = UrdfArm::new(ur5, None)
        .unwrap()
        .starting_at(vec![0.0; 3])
        .err()
        .unwrap();
    assert!(e.to_string().contains("3 angles for the 6 joints"), "{e}");
    let started = UrdfArm::new(ur5, None)
        .unwrap()
        .starting_at(free[0].clone())
        .unwrap();
    let q = started.joints(&samples).unwrap();
    for (a, b) in q[0].iter().zip(&free[0]) {
        assert!((a - b).abs() < 1e-6, "from where it was told: {a} vs {b}");
    }
    let e = UrdfArm::new(ur5, None)
        .unwrap()
        .starting_at(vec![9.0; 6])
        .err()
        .unwrap();
    assert!(e.to_string().contains("outside its limits"), "{e}");
}
