//! Every joint trajectory holds every joint's velocity and acceleration
//! limit (by finite differences of what is exported) and keeps off the
//! position limits: every shipped arm, the tool fixed, along the normal and
//! free, timed and untimed, at placements in front of each arm, the two a
//! scripting user found breaking the limits and near the wrist
//! singularities; what cannot be met is refused naming the field and the
//! joint.

use silc_export::{ExportRequest, StoredPath, render_with_progress};
use silc_learner::{Grid, PathSpec, Profile};

mod support;
use support::{assert_within, export, library, points, request};

#[test]
fn where_a_joint_would_pass_its_limit_the_path_is_slowed_to_it() {
    // The UR5 over its base, its wrist turning fast near the wrist
    // singularity; the UR10 near its own.
    for (arm, at, orientation) in [
        ("ur5", [-0.5, 0.1, 0.5], "fixed"),
        ("ur10", [-0.2, 0.2, 0.2], "fixed"),
    ] {
        let r = export(&request(arm, at, orientation, true)).unwrap();
        let (v, a) = assert_within(arm, &r.text, arm);
        let t = r
            .joint_timing
            .expect("a joint trajectory says how it is timed");
        assert!(t.retimed, "{arm}: {t:?}");
        assert!(t.least_speed_share.unwrap() < 0.8, "{arm}: {t:?}");
        assert!(t.duration_s > 2.1, "{arm}: {t:?}");
        assert!(
            (t.peak_velocity_share - v).abs() < 1e-9
                && (t.peak_acceleration_share - a).abs() < 1e-9,
            "{arm}: {t:?} vs {v} {a}"
        );
        assert!(
            r.text.contains(&format!(
                "# joint limits held, re-timed in joint space: {} at",
                t.limiting_joint
            )),
            "{arm}"
        );
        let source = if arm == "panda" {
            "Franka"
        } else {
            "ur_moveit_config"
        };
        assert!(t.acceleration_source.contains(source), "{arm}: {t:?}");
    }
    // The Panda at (−0.2, −0.15, 0.3), where a scripting user saw joints 5
    // and 7 at 7.8–8 rad/s against 2.61 and joint 6 on its limit: along the
    // normal solved in closed form (its seventh joint held), within every
    // limit; the tool fixed as at the first point, it would have to run its
    // first joint within the margin of its limit on the one branch that
    // gets that far: refused, saying what became of each branch.
    let r = export(&request("panda", [-0.2, -0.15, 0.3], "normal", true)).unwrap();
    assert_within("panda", &r.text, "panda along the normal");
    let e = export(&request("panda", [-0.2, -0.15, 0.3], "fixed", true)).unwrap_err();
    assert_eq!(e.field(), Some("frame"));
    let text = e.to_string();
    assert!(
        text.contains("joint 6's second solution, shoulder forward: panda_joint1 would need"),
        "{text}"
    );
    assert!(
        text.contains("the seventh joint tried at every 0.05 rad"),
        "{text}"
    );
}

#[test]
fn a_path_within_the_joint_limits_keeps_its_cartesian_plan() {
    let r = export(&request("ur10", [-0.3, 0.2, 0.3], "fixed", true)).unwrap();
    let t = r.joint_timing.unwrap();
    assert!(!t.retimed, "{t:?}");
    assert!(r.text.contains("joint limits held by the Cartesian plan"));
    assert_within("ur10", &r.text, "ur10");
}

#[test]
fn every_shipped_arm_holds_its_joint_limits_wherever_it_follows_the_path() {
    let arms = [
        "panda",
        "ur5",
        "ur10",
        "ur5-joint-limited",
        "six-joint-demo",
    ];
    let placements = [
        [-0.2, -0.15, 0.3],
        [-0.2, 0.2, 0.2],
        [-0.3, 0.2, 0.3],
        [-0.4, -0.3, 0.1],
        // Straight over the base: the UR wrist singularities.
        [-0.7, -0.045, 0.4],
        [-0.5, 0.1, 0.5],
    ];
    let mut followed = 0;
    for arm in arms {
        for at in placements {
            for orientation in ["fixed", "normal", "free"] {
                for timed in [true, false] {
                    let what = format!("{arm} at {at:?}, {orientation}, timed {timed}");
                    match export(&request(arm, at, orientation, timed)) {
                        Ok(r) => {
                            assert_within(arm, &r.text, &what);
                            followed += 1;
                        }
                        // Out of reach or past a limit: said, naming the field.
                        Err(e) => assert!(
                            matches!(e.field(), Some("frame" | "min_velocity_m_s")),
                            "{what}: {e}"
                        ),
                    }
                }
            }
        }
    }
    assert!(followed >= 60, "only {followed} of the exports were made");
}

#[test]
fn a_slowing_below_the_requested_floor_is_refused_naming_the_joint() {
    let mut r = request("ur5", [-0.5, 0.1, 0.5], "fixed", true);
    r.min_velocity_m_s = Some(0.2);
    let e = export(&r).unwrap_err();
    assert_eq!(e.field(), Some("min_velocity_m_s"), "{e}");
    assert!(e.to_string().contains("_joint's"), "which joint: {e}");
    // A floor the joints allow: exported.
    r.min_velocity_m_s = Some(0.001);
    export(&r).unwrap();
    // Above the plan's own top speed: it never goes that fast.
    r.min_velocity_m_s = Some(0.3);
    assert_eq!(export(&r).unwrap_err().field(), Some("min_velocity_m_s"));
    // Without timing there is no plan to keep up with.
    let mut untimed = request("ur5", [-0.5, 0.1, 0.5], "fixed", false);
    untimed.min_velocity_m_s = Some(0.1);
    assert_eq!(
        export(&untimed).unwrap_err().field(),
        Some("min_velocity_m_s")
    );
}

#[test]
fn the_joint_accelerations_come_from_the_request_the_datasheet_or_a_cautious_default() {
    let mut r = request("ur5", [-0.3, 0.2, 0.3], "fixed", false);
    let datasheet = export(&r).unwrap();
    r.max_joint_acceleration_rad_s2 = Some("1.5".into());
    let slower = export(&r).unwrap();
    let (t0, t1) = (
        datasheet.joint_timing.unwrap(),
        slower.joint_timing.unwrap(),
    );
    assert!(t1.duration_s > t0.duration_s, "{t0:?} {t1:?}");
    assert!(
        t1.acceleration_source
            .contains("max_joint_acceleration_rad_s2")
    );
    for bad in ["0", "-1", "nan", "1,2", "x"] {
        r.max_joint_acceleration_rad_s2 = Some(bad.into());
        let e = export(&r).unwrap_err();
        assert_eq!(
            e.field(),
            Some("max_joint_acceleration_rad_s2"),
            "{bad}: {e}"
        );
    }
    r.max_joint_acceleration_rad_s2 = Some("5,5,5,5,5,2".into());
    export(&r).unwrap();
    // A URDF posted without a datasheet: the cautious default, said.
    let posted = ExportRequest {
        urdf: Some(library("ur5").unwrap().urdf),
        urdf_name: None,
        max_joint_acceleration_rad_s2: None,
        ..r
    };
    let t = export(&posted).unwrap().joint_timing.unwrap();
    assert!(t.acceleration_source.contains("cautious"), "{t:?}");
}

#[test]
fn the_built_in_arm_is_timed_within_its_joint_limits_too() {
    let r = ExportRequest {
        format: "ros2-joint-trajectory".into(),
        ..ExportRequest::default()
    };
    let path = StoredPath {
        path: PathSpec::line(&[0.3, 0.2], &[0.6, 0.3]),
        profiles: vec![Profile::from_fn(
            Grid::new(0.1f64.hypot(0.3), 0.002).unwrap(),
            |_| 0.0,
        )],
    };
    let done = render_with_progress(
        &r,
        path,
        support::about("limits"),
        library,
        &silc_export::Progress::default(),
    )
    .unwrap();
    let (names, pts) = points(&done.text);
    assert_eq!(names, ["joint1", "joint2"]);
    let dt = pts[1].0;
    assert!(dt > 0.0);
    for w in pts.windows(2) {
        for j in 0..2 {
            let v = (w[1].1[j] - w[0].1[j]).abs() / dt;
            assert!(v <= silc_export::TWO_LINK_MAX_VELOCITY_RAD_S * (1.0 + 1e-9));
        }
    }
}

#[test]
fn small_joint_accelerations_slow_the_path_until_they_hold() {
    // Found by an independent check: 0.05 rad/s² gave up at 101 % (the
    // samples at rest at both ends cannot be slowed locally).
    for a in ["0.05", "0.01"] {
        let mut r = request("ur5", [-0.2, -0.15, 0.3], "free", true);
        r.max_joint_acceleration_rad_s2 = Some(a.into());
        let done = export(&r).unwrap_or_else(|e| panic!("{a}: {e}"));
        let (names, pts) = points(&done.text);
        let amax: f64 = a.parse().unwrap();
        let dt = pts[1].0 - pts[0].0;
        let n = pts.len() as isize;
        let at = |k: isize| &pts[k.clamp(0, n - 1) as usize].1;
        for (j, name) in names.iter().enumerate() {
            for k in 0..n {
                let acc = (at(k + 1)[j] - 2.0 * at(k)[j] + at(k - 1)[j]).abs() / (dt * dt);
                assert!(
                    acc <= amax * (1.0 + 1e-9),
                    "{a}: {name} at {acc} (point {k})"
                );
            }
        }
    }
    // So small that the path would take over an hour: refused naming the
    // joints' accelerations, not the Cartesian limits.
    let mut r = request("ur5", [-0.2, -0.15, 0.3], "free", true);
    r.max_joint_acceleration_rad_s2 = Some("1e-9".into());
    let e = export(&r).unwrap_err();
    assert_eq!(e.field(), Some("max_joint_acceleration_rad_s2"), "{e}");
}
