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
        timing: None,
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
            timing: None,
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
        timing: None,
    };
    let text = write(Format::Ros2JointTrajectory, &c, 0.005, Some(&joints));
    assert!(
        text.contains(r#"joint_names: [shoulder_pan_joint, "j2]\nevil: [1"]"#),
        "{text}"
    );
    assert!(!text.lines().any(|l| l.starts_with("evil")), "{text}");
}

/// The positions of a URScript program's `movej`/`servoj`/`movel` lines.
fn poses(program: &str, command: &str) -> Vec<[f64; 3]> {
    program
        .lines()
        .filter_map(|l| l.trim().strip_prefix(command))
        .map(|rest| {
            let inside = &rest[rest.find("p[").expect("a pose") + 2..];
            let v: Vec<f64> = inside
                .split(',')
                .take(3)
                .map(|x| x.trim().parse().expect("a number"))
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

#[test]
fn a_urscript_program_goes_to_the_first_pose_and_streams_within_the_limits() {
    let limits = Limits {
        max_velocity_m_s: 0.25,
        max_acceleration_m_s2: 1.0,
        sample_period_s: 0.008,
        max_jerk_m_s3: Some(20.0),
    };
    let c = fixture_timed(Some(limits));
    let program = write(Format::Urscript, &c, 0.005, None);
    // A slow joint move to where the stream begins, before the stream.
    let first_servo = program.find("servoj(").unwrap();
    let approach = program.find("movej(").unwrap();
    assert!(approach < first_servo, "{program}");
    assert_eq!(
        poses(&program, "movej(get_inverse_kin("),
        vec![c.samples[0].position_m]
    );
    // The streamed positions are the samples to the bit, and keep v, a and
    // j by differences at the sample period, at rest before and after.
    let streamed = poses(&program, "servoj(get_inverse_kin(");
    let exact: Vec<[f64; 3]> = c.samples.iter().map(|s| s.position_m).collect();
    assert_eq!(streamed, exact);
    let dt = limits.sample_period_s;
    let mut p = vec![streamed[0]; 3];
    p.extend_from_slice(&streamed);
    p.extend_from_slice(&[*streamed.last().unwrap(); 3]);
    let d = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    for w in p.windows(4) {
        let v = norm(d(w[1], w[0])) / dt;
        let a1 = d(d(w[2], w[1]), d(w[1], w[0]));
        let j = d(d(d(w[3], w[2]), d(w[2], w[1])), a1);
        assert!(v <= limits.max_velocity_m_s, "v {v}");
        assert!(norm(a1) / dt.powi(2) <= limits.max_acceleration_m_s2, "a");
        assert!(norm(j) / dt.powi(3) <= 20.0, "j {}", norm(j) / dt.powi(3));
    }
    // Untimed: movel with blends that fit between the waypoints, no point twice.
    let program = write(Format::Urscript, &fixture(false), 0.05, None);
    let waypoints = poses(&program, "movel(");
    for w in waypoints.windows(2) {
        assert_ne!(w[0], w[1], "a repeated waypoint");
    }
    for (line, i) in program.lines().filter(|l| l.contains("movel(")).zip(0..) {
        let r: f64 = line
            .rsplit("r=")
            .next()
            .unwrap()
            .trim_end_matches(')')
            .parse()
            .unwrap();
        if i > 0 && i + 1 < waypoints.len() {
            let gap = |a: [f64; 3], b: [f64; 3]| norm(d(a, b));
            let room = gap(waypoints[i - 1], waypoints[i]).min(gap(waypoints[i], waypoints[i + 1]));
            assert!(r <= 0.5 * room, "blend {r} over a {room} m segment");
        }
    }
}
