//! Each format for one fixed path, as snapshots (`cargo insta review` to
//! accept a deliberate change).

use silc_export::{
    About, Canonical, Format, Limits, Placement, Units, place, sample_path, time_path,
    two_link_joints, write,
};
use silc_learner::{Grid, PathSpec, Profile};

/// A 4 cm bump on a 10 cm path, coarse so the snapshots stay short.
fn fixture(timed: bool) -> Canonical {
    fixture_timed(timed.then_some(Limits {
        max_velocity_m_s: 0.2,
        max_acceleration_m_s2: 2.0,
        sample_period_s: 0.1,
        max_jerk_m_s3: None,
    }))
}

fn fixture_timed(limits: Option<Limits>) -> Canonical {
    let path = PathSpec::line(&[0.6, 0.0], &[0.7, 0.0]);
    let grid = Grid::new(0.1, 0.02).unwrap();
    let offsets = vec![Profile::from_fn(grid, |s| {
        0.04 * (std::f64::consts::PI * s / 0.1).sin().powi(2)
    })];
    let mut samples = sample_path(&path, &offsets).unwrap();
    place(&mut samples, &Placement::default(), None).unwrap();
    if let Some(l) = &limits {
        samples = time_path(&samples, l).unwrap();
    }
    Canonical {
        format: "silc-path".into(),
        format_version: silc_export::FORMAT_VERSION,
        units: Units {
            length: "m".into(),
            time: "s".into(),
        },
        frame: Placement::default(),
        about: About {
            session_id: 7,
            session_name: "snapshot".into(),
            accepted_path_id: 3,
            version: 2,
            scenario: serde_json::json!({"name": "teach-one-obstacle"}),
        },
        nominal_path: path,
        offsets,
        limits,
        samples,
    }
}

/// Numbers rounded to 9 digits, so that the last bits of a platform's
/// floating point do not change a snapshot.
fn rounded(text: &str) -> String {
    let mut out = String::new();
    let mut num = String::new();
    let flush = |num: &mut String, out: &mut String| {
        if !num.is_empty() {
            match num.parse::<f64>() {
                Ok(v) if num.contains('.') || num.contains('e') => {
                    let fixed = format!("{v:.9}");
                    out.push_str(fixed.trim_end_matches('0').trim_end_matches('.'));
                }
                _ => out.push_str(num),
            }
            num.clear();
        }
    };
    for c in text.chars() {
        if c.is_ascii_digit() || c == '.' || ((c == 'e' || c == '-') && !num.is_empty()) {
            num.push(c);
        } else {
            flush(&mut num, &mut out);
            out.push(c);
        }
    }
    flush(&mut num, &mut out);
    out
}

#[test]
fn json() {
    insta::assert_snapshot!(rounded(&write(Format::Json, &fixture(false), 0.005, None)));
}

#[test]
fn csv_timed() {
    insta::assert_snapshot!(rounded(&write(Format::Csv, &fixture(true), 0.005, None)));
}

#[test]
fn csv_jerk_limited() {
    let c = fixture_timed(Some(Limits {
        max_velocity_m_s: 0.2,
        max_acceleration_m_s2: 2.0,
        sample_period_s: 0.1,
        max_jerk_m_s3: Some(10.0),
    }));
    insta::assert_snapshot!(rounded(&write(Format::Csv, &c, 0.005, None)));
}

#[test]
fn ros2_path_timed() {
    insta::assert_snapshot!(rounded(&write(
        Format::Ros2Path,
        &fixture(true),
        0.005,
        None
    )));
}

#[test]
fn urscript_movel_and_servoj() {
    insta::assert_snapshot!(
        "urscript_movel",
        rounded(&write(Format::Urscript, &fixture(false), 0.005, None))
    );
    insta::assert_snapshot!(
        "urscript_servoj",
        rounded(&write(Format::Urscript, &fixture(true), 0.005, None))
    );
}

/// The built-in two-link arm's joint angles for every sample of `c`.
fn two_link_positions(c: &Canonical) -> Vec<Vec<f64>> {
    two_link_joints(&c.samples, &silc_learner::kinematics::ArmSpec::default())
        .unwrap()
        .iter()
        .map(|q| q.to_vec())
        .collect()
}

#[test]
fn ros2_joint_trajectory_timed() {
    let c = fixture(true);
    let q = two_link_positions(&c);
    let names = ["joint1".to_owned(), "joint2".to_owned()];
    let joints = silc_export::Joints {
        names: &names,
        positions: &q,
    };
    insta::assert_snapshot!(rounded(&write(
        Format::Ros2JointTrajectory,
        &c,
        0.005,
        Some(&joints)
    )));
}

/// A session name that would be statements if it left its comment.
const HOSTILE: &str = "x\"\nsocket_open(\"10.0.0.1\", 30002)\n#\r\nevil: 1\u{2028}halt\\";

#[test]
fn a_hostile_session_name_stays_inside_its_comment_in_every_format() {
    for timed in [false, true] {
        let mut c = fixture(timed);
        c.about.session_name = HOSTILE.into();
        let q = two_link_positions(&c);
        let names = vec!["joint1".to_owned(), "joint2".to_owned()];
        let joints = silc_export::Joints {
            names: &names,
            positions: &q,
        };
        for format in [
            Format::Json,
            Format::Csv,
            Format::Ros2Path,
            Format::Urscript,
            Format::Ros2JointTrajectory,
        ] {
            let text = write(format, &c, 0.005, Some(&joints));
            for line in text.lines() {
                let t = line.trim_start();
                assert!(
                    !t.starts_with("socket_open")
                        && !t.starts_with("evil")
                        && !t.starts_with("halt"),
                    "{format:?} (timed {timed}): the name became a line: {line:?}"
                );
            }
            // JSON carries the name exactly, as a JSON string (where a line
            // separator is only data); every other format is text a robot
            // or a YAML parser reads line by line.
            if format != Format::Json {
                assert!(
                    !text.contains('\u{2028}'),
                    "{format:?}: a raw line separator"
                );
            }
            if format == Format::Json {
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                assert_eq!(
                    v["about"]["session_name"], HOSTILE,
                    "JSON keeps the name exactly"
                );
            } else if text.contains("exported by silc") {
                let header = text
                    .lines()
                    .find(|l| l.contains("exported by silc"))
                    .unwrap();
                assert!(header.contains("socket_open"), "{format:?}: {header}");
            }
        }
    }
}

#[test]
fn a_hostile_joint_name_stays_a_name_in_the_yaml() {
    let c = fixture(true);
    let q = two_link_positions(&c);
    let names = vec!["shoulder_pan_joint".to_owned(), "j2]\nevil: [1".to_owned()];
    let joints = silc_export::Joints {
        names: &names,
        positions: &q,
    };
    let text = write(Format::Ros2JointTrajectory, &c, 0.005, Some(&joints));
    assert!(
        text.contains(r#"joint_names: [shoulder_pan_joint, "j2]\nevil: [1"]"#),
        "{text}"
    );
    assert!(!text.lines().any(|l| l.starts_with("evil")), "{text}");
}
