//! An MCAP recording read back with the `mcap` crate's reader: every
//! sample is there, bit for bit, on channels with Protobuf schemas.

use std::collections::BTreeMap;

use silc_export::mcap::{EventRecord, Recording, Solid, TrialRecord, write_mcap};
use silc_learner::{Grid, PathSpec, Profile, TrialSample};

/// `SilcState` as Protobuf (its fields in order, numbered from 1).
#[derive(Clone, PartialEq, prost::Message)]
struct State {
    #[prost(uint32, tag = "1")]
    trial: u32,
    #[prost(double, tag = "2")]
    t_s: f64,
    #[prost(double, tag = "3")]
    s_m: f64,
    #[prost(double, tag = "4")]
    speed_m_s: f64,
    #[prost(double, tag = "5")]
    x_m: f64,
    #[prost(double, tag = "6")]
    x2_m: f64,
    #[prost(double, tag = "7")]
    v_m_s: f64,
    #[prost(double, tag = "8")]
    v2_m_s: f64,
    #[prost(double, tag = "9")]
    f_n: f64,
    #[prost(double, tag = "10")]
    f2_n: f64,
    #[prost(double, tag = "11")]
    reference_m: f64,
    #[prost(double, tag = "12")]
    reference2_m: f64,
    #[prost(double, tag = "13")]
    ef_n: f64,
    #[prost(double, tag = "14")]
    ef2_n: f64,
}

fn samples(n: usize, k: f64) -> Vec<TrialSample> {
    (0..n)
        .map(|i| {
            let t = i as f64 * 1e-3;
            TrialSample {
                t_s: t,
                s_m: 0.1 * t,
                speed_m_s: 0.1,
                position_m: [k * (t * 7.0).sin() * 1e-3, 0.0],
                velocity_m_s: [k * 1e-17 * i as f64, -0.0],
                force_n: [-(t * 3.0).cos() / 3.0, 0.0],
                reference_m: [f64::MIN_POSITIVE * i as f64, 0.0],
                force_error_n: [(t * 5.0).sin() / 5.0, f64::NAN],
            }
        })
        .collect()
}

#[test]
fn every_sample_comes_back_bit_for_bit() {
    let path = PathSpec::line(&[0.5, 0.0], &[0.9, 0.0]);
    let grid = Grid::new(0.4, 0.001).unwrap();
    let learned = vec![Profile::from_fn(grid, |s| 0.01 * s)];
    let (a, b) = (samples(1500, 1.0), samples(900, -2.0));
    let recording = Recording {
        session_id: 4,
        session_name: "mcap",
        path: &path,
        initial: None,
        accepted: vec![(1, learned.clone())],
        obstacles: vec![Solid::Box {
            center_m: [0.7, 0.05, 0.0],
            size_m: [0.08, 0.1, 0.05],
        }],
        trials: vec![
            TrialRecord {
                number: 1,
                started_unix_ns: 1_800_000_000_000_000_000,
                outcome: "completed".into(),
                samples: &a,
                profile: Some(&learned),
            },
            TrialRecord {
                number: 2,
                started_unix_ns: 1_800_000_010_000_000_000,
                outcome: "aborted: stopped by the operator".into(),
                samples: &b,
                profile: None,
            },
        ],
        events: vec![EventRecord {
            unix_ns: 1_799_999_999_000_000_000,
            text: "created".into(),
        }],
    };
    let bytes = write_mcap(&recording).unwrap();
    let mut by_topic: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let mut schemas = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, "protobuf", "{}", m.channel.topic);
        assert_eq!(m.channel.message_encoding, "protobuf");
        schemas.insert(m.channel.topic.clone(), schema.name.clone());
        by_topic
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.to_vec()));
    }
    assert_eq!(schemas["/silc/robot"], "foxglove.PoseInFrame");
    assert_eq!(schemas["/silc/scene"], "foxglove.SceneUpdate");
    assert_eq!(schemas["/silc/events"], "foxglove.Log");
    assert!(schemas["/silc/state"].ends_with("SilcState"), "{schemas:?}");
    let states = &by_topic["/silc/state"];
    assert_eq!(states.len(), a.len() + b.len());
    assert_eq!(by_topic["/silc/robot"].len(), a.len() + b.len());
    assert_eq!(by_topic["/silc/profile"].len(), 1);
    assert_eq!(by_topic["/silc/events"].len(), 3);
    let expected = a
        .iter()
        .map(|s| (1, s, 1_800_000_000_000_000_000u64))
        .chain(b.iter().map(|s| (2, s, 1_800_000_010_000_000_000)));
    for ((time, data), (trial, s, start)) in states.iter().zip(expected) {
        let got = <State as prost::Message>::decode(&data[..]).unwrap();
        assert_eq!(got.trial, trial);
        for (g, w) in [
            (got.t_s, s.t_s),
            (got.s_m, s.s_m),
            (got.speed_m_s, s.speed_m_s),
            (got.x_m, s.position_m[0]),
            (got.x2_m, s.position_m[1]),
            (got.v_m_s, s.velocity_m_s[0]),
            (got.v2_m_s, s.velocity_m_s[1]),
            (got.f_n, s.force_n[0]),
            (got.f2_n, s.force_n[1]),
            (got.reference_m, s.reference_m[0]),
            (got.reference2_m, s.reference_m[1]),
            (got.ef_n, s.force_error_n[0]),
            (got.ef2_n, s.force_error_n[1]),
        ] {
            assert_eq!(g.to_bits(), w.to_bits(), "trial {trial} at {}", s.t_s);
        }
        // The robot's clock, from the trial's start.
        assert_eq!(*time, start + (s.t_s * 1e9).round() as u64);
    }
}
