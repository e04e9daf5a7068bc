//! The UR family's closed-form inverse kinematics: fitted to the shipped
//! URDFs, every solution reproduces the URDF's pose, all eight branches are
//! found, and a path is exported on the branch sequence that works — the
//! joint-limited UR5 behind its base, where one shoulder branch passes the
//! pan joint's limit and the other does not.

use std::f64::consts::PI;

use silc_export::{About, ClosedForm, ExportRequest, StoredPath, UrdfArm, render};
use silc_learner::{Grid, PathSpec, Profile};

mod support;
use support::urdf;

/// A deterministic stream of numbers in [0, 1).
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn wrapped_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}

#[test]
fn every_solution_reproduces_the_urdfs_pose_and_all_eight_branches_are_found() {
    for name in ["ur5", "ur10", "ur5-joint-limited"] {
        let arm = UrdfArm::new(&urdf(name), None).unwrap();
        let Some(ClosedForm::Ur(ur)) = arm.closed_form() else {
            panic!("{name}: no closed form of the UR family");
        };
        let mut rng = Stream(0x9e37_79b9_7f4a_7c15);
        let mut eight = 0;
        for _ in 0..1000 {
            // Postures away from the wrist's and the elbow's stretched
            // singularities, where branches coincide.
            let q: [f64; 6] = std::array::from_fn(|j| match j {
                2 => (0.2 + 2.7 * rng.next()) * if rng.next() < 0.5 { 1.0 } else { -1.0 },
                4 => (0.2 + 2.7 * rng.next()) * if rng.next() < 0.5 { 1.0 } else { -1.0 },
                _ => -3.0 + 6.0 * rng.next(),
            });
            let (p, r) = arm.forward_pose(&q).unwrap();
            let pose = pose_of(p, r);
            let solutions = ur.solutions(&pose, q[5]);
            let labels: std::collections::BTreeSet<u8> =
                solutions.iter().map(|(l, _)| *l).collect();
            if labels.len() == 8 {
                eight += 1;
            }
            for (label, s) in &solutions {
                let (sp, sr) = arm.forward_pose(s).unwrap();
                let dp = (0..3).map(|k| (sp[k] - p[k]).powi(2)).sum::<f64>().sqrt();
                // The quaternions equal up to sign: half the angle between.
                let apart = |sign: f64| {
                    (0..4)
                        .map(|k| (sr[k] - sign * r[k]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                };
                let turned = 2.0 * apart(1.0).min(apart(-1.0));
                assert!(dp <= 1e-9, "{name} branch {label}: {dp:e} m off");
                assert!(
                    turned <= 1e-9,
                    "{name} branch {label}: turned {turned:e} rad"
                );
            }
            assert!(
                solutions.iter().any(|(_, s)| s
                    .iter()
                    .zip(&q)
                    .all(|(a, b)| wrapped_distance(*a, *b) < 1e-7)),
                "{name}: the posture {q:?} is not among its pose's solutions"
            );
        }
        assert!(
            eight > 700,
            "{name}: eight branches at only {eight} of 1000 postures"
        );
    }
}

/// Every solution a numerical solver finds from many starts (the URDF's
/// own chain, its limits lifted) is among the closed form's: the branches
/// missing at a pose do not exist there.
#[test]
fn no_branch_exists_that_the_closed_form_misses() {
    for name in ["ur5", "ur10"] {
        let text = urdf(name);
        let arm = UrdfArm::new(&text, None).unwrap();
        let Some(ClosedForm::Ur(ur)) = arm.closed_form() else {
            panic!("{name}: no closed form");
        };
        let mut robot = urdf_rs::read_from_string(&text).unwrap();
        for j in &mut robot.joints {
            (j.limit.lower, j.limit.upper) = (-1e6, 1e6);
        }
        let chain: k::Chain<f64> = (&robot).into();
        let serial = k::SerialChain::from_end(chain.find(&arm.end_joint).unwrap());
        let solver = k::JacobianIkSolver::new(1e-11, 1e-11, 0.5, 400);
        let mut rng = Stream(0x51ed_270b_2731_9c3d);
        let mut fewer = 0;
        for _ in 0..40 {
            let q: Vec<f64> = (0..6).map(|_| -3.0 + 6.0 * rng.next()).collect();
            serial.set_joint_positions(&q).unwrap();
            let target = serial.end_transform();
            let (p, r) = arm.forward_pose(&q).unwrap();
            let pose = pose_of(p, r);
            let closed = ur.solutions(&pose, q[5]);
            if closed.len() < 8 {
                fewer += 1;
            }
            for _ in 0..48 {
                let seed: Vec<f64> = (0..6).map(|_| -PI + 2.0 * PI * rng.next()).collect();
                serial.set_joint_positions(&seed).unwrap();
                if k::InverseKinematicsSolver::solve(&solver, &serial, &target).is_err() {
                    continue;
                }
                let found = serial.joint_positions();
                assert!(
                    closed.iter().any(|(_, c)| c
                        .iter()
                        .zip(&found)
                        .all(|(a, b)| wrapped_distance(*a, *b) < 1e-5)),
                    "{name}: the numerical solution {found:?} of {q:?} is no closed-form branch"
                );
            }
        }
        assert!(fewer > 0, "{name}: some poses should have fewer than eight");
    }
}

#[test]
fn an_arm_of_neither_family_keeps_the_numerical_solver() {
    let arm = UrdfArm::new(&urdf("six-joint-demo"), None).unwrap();
    assert!(arm.closed_form().is_none());
}

fn pose_of(p: [f64; 3], r: [f64; 4]) -> k::Isometry3<f64> {
    k::Isometry3::from_parts(
        k::Translation3::new(p[0], p[1], p[2]),
        k::UnitQuaternion::from_quaternion(k::nalgebra::Quaternion::new(r[0], r[1], r[2], r[3])),
    )
}

#[test]
fn the_pandas_solutions_over_its_seventh_joint_reproduce_the_urdfs_pose() {
    let arm = UrdfArm::new(&urdf("panda"), None).unwrap();
    let Some(ClosedForm::Panda(panda)) = arm.closed_form() else {
        panic!("the Panda has no closed form");
    };
    let (lo, hi) = (
        [
            -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
        ],
        [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    );
    let mut rng = Stream(0x0123_4567_89ab_cdef);
    let mut four = 0;
    for _ in 0..1000 {
        // The elbow bent past 0.467 rad short of stretched: the closed form's
        // elbow (its mirror, q4 in −0.467…−0.07 rad, is left to the
        // numerical solve).
        let mut q: [f64; 7] = std::array::from_fn(|j| lo[j] + (hi[j] - lo[j]) * rng.next());
        q[3] = lo[3] + (-0.47 - lo[3]) * rng.next();
        let (p, r) = arm.forward_pose(&q).unwrap();
        let pose = pose_of(p, r);
        let solutions = panda.solutions(&pose, q[6], q[0]);
        if solutions.len() == 4 {
            four += 1;
        }
        for (label, s) in &solutions {
            let (sp, sr) = arm.forward_pose(s).unwrap();
            let dp = (0..3).map(|k| (sp[k] - p[k]).powi(2)).sum::<f64>().sqrt();
            assert!(dp <= 1e-9, "branch {label}: {dp:e} m off");
            assert!(pose_of(sp, sr).rotation.angle_to(&pose.rotation) <= 1e-8);
            assert_eq!(s[6], q[6], "the seventh joint as given");
        }
        assert!(
            solutions.iter().any(|(_, s)| s
                .iter()
                .zip(&q)
                .all(|(a, b)| wrapped_distance(*a, *b) < 1e-7)),
            "the posture {q:?} is not among its pose's solutions"
        );
        // Over the seventh joint: every solution found at another angle is
        // the same pose too.
        for q7 in [-2.5, -1.0, 0.0, 1.0, 2.5] {
            for (_, s) in panda.solutions(&pose, q7, q[0]) {
                let (sp, _) = arm.forward_pose(&s).unwrap();
                let dp = (0..3).map(|k| (sp[k] - p[k]).powi(2)).sum::<f64>().sqrt();
                assert!(dp <= 1e-9, "q7 {q7}: {dp:e} m off");
            }
        }
    }
    assert!(four > 500, "four branches at only {four} of 1000 postures");
}

/// A tangential path behind the UR5's `base_link` (azimuths `from`…`to` in
/// degrees, 0.45 m out, 0.3 m up), as an accepted path placed in the
/// controller's `base` frame (turned 180° from `base_link`).
fn behind(from_deg: f64, to_deg: f64) -> (StoredPath, ExportRequest) {
    let at = |deg: f64| {
        // base_link azimuth θ is θ − 180° in `base`.
        let a = (deg - 180.0).to_radians();
        [0.45 * a.cos(), 0.45 * a.sin()]
    };
    let (a, b) = (at(from_deg), at(to_deg));
    let length = (b[0] - a[0]).hypot(b[1] - a[1]);
    let stored = StoredPath {
        path: PathSpec::line(&a, &b),
        profiles: vec![Profile::constant(Grid::new(length, 0.002).unwrap(), 0.0)],
    };
    let request = ExportRequest {
        format: "ros2-joint-trajectory".into(),
        urdf: Some(urdf("ur5-joint-limited")),
        z_m: Some(0.3),
        ..ExportRequest::default()
    };
    (stored, request)
}

fn about() -> About {
    support::about("behind")
}

#[test]
fn the_limited_ur5_behind_its_base_is_exported_on_the_branch_that_works() {
    for (from, to) in [(180.0, 200.0), (190.0, 195.0), (185.0, 200.0)] {
        for orientation in ["free", "fixed", "normal"] {
            let (stored, mut request) = behind(from, to);
            request.orientation = Some(orientation.into());
            let (_, yaml) = render(&request, stored, about(), |_| unreachable!())
                .unwrap_or_else(|e| panic!("{from}–{to}°, {orientation}: {e}"));
            let mut last: Option<Vec<f64>> = None;
            for line in yaml
                .lines()
                .filter_map(|l| l.strip_prefix("- positions: ["))
            {
                let q: Vec<f64> = line
                    .trim_end_matches(']')
                    .split(", ")
                    .map(|v| v.parse().unwrap())
                    .collect();
                for v in &q {
                    assert!(v.abs() <= PI - 0.0099, "{from}–{to}°, {orientation}: {q:?}");
                }
                if let Some(p) = &last {
                    let step = p
                        .iter()
                        .zip(&q)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    assert!(
                        step < 0.05,
                        "{from}–{to}°, {orientation}: a flip of {step} rad"
                    );
                }
                last = Some(q);
            }
            assert!(last.is_some());
        }
    }
}

#[test]
fn a_path_no_branch_follows_is_refused_saying_what_became_of_each() {
    // From within reach out beyond it: every branch leaves the reach.
    let stored = StoredPath {
        path: PathSpec::line(&[0.45, 0.1], &[1.45, 0.1]),
        profiles: vec![Profile::constant(Grid::new(1.0, 0.005).unwrap(), 0.0)],
    };
    let request = ExportRequest {
        format: "ros2-joint-trajectory".into(),
        urdf: Some(urdf("ur5")),
        z_m: Some(0.3),
        orientation: Some("fixed".into()),
        ..ExportRequest::default()
    };
    let e = render(&request, stored, about(), |_| unreachable!()).unwrap_err();
    assert_eq!(e.field(), Some("frame"));
    let text = e.to_string();
    assert!(
        text.contains("cannot reach within its joint limits on any branch"),
        "{text}"
    );
    for shoulder in ["left", "right"] {
        for wrist in ["up", "down"] {
            for elbow in ["up", "down"] {
                let branch = format!("shoulder {shoulder}, wrist {wrist}, elbow {elbow}: ");
                assert!(text.contains(&branch), "{branch} in {text}");
            }
        }
    }
    assert!(text.contains("out of reach at s = "), "{text}");
    assert!(!e.points_s_m().unwrap().is_empty());
}
