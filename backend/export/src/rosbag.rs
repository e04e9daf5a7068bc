//! Trials as a ROS 2 bag: a rosbag2 folder (`metadata.yaml` and one MCAP
//! file) whose messages are CDR-encoded standard ROS 2 messages with their
//! `ros2msg` schemas, so that `ros2 bag play`, `ros2 bag info` and the
//! PyPI `rosbags` reader take it. The Protobuf MCAP (`write_mcap`) stays the
//! file for Foxglove and rerun.
//!
//! | topic | type | what |
//! |---|---|---|
//! | `/silc/force` | `geometry_msgs/msg/WrenchStamped` | every sample: the measured force, x along the first normal, y the second |
//! | `/silc/pose` | `geometry_msgs/msg/PoseStamped` | every sample: the robot's point in 3-D (m) |
//! | `/silc/state` | `std_msgs/msg/Float64MultiArray` | every sample: the plot fields of `SilcState`, named in the layout's dimension labels |
//! | `/silc/learned_path` | `nav_msgs/msg/Path` | after each trial: the learned path, one pose per grid node |
//!
//! Stamps and log times are the trial's robot clock from its start, placed
//! at the trial's start time (as in the MCAP recording) — or, where the
//! previous trial's clock ran past that (a simulation faster than real
//! time), 1 ms after the previous trial's last message, so that a bag plays
//! its trials one after the other.

use std::collections::BTreeMap;
use std::io::Cursor;

use silc_learner::{NominalPath, TrialSample};

use crate::ExportError;
use crate::mcap::{FRAME, Recording};

/// The labels of `/silc/state`'s values, in order: the trial, then the
/// sample's columns (`TrialSample::COLUMNS`).
pub fn state_labels() -> String {
    std::iter::once("trial")
        .chain(TrialSample::COLUMNS)
        .collect::<Vec<_>>()
        .join(",")
}

/// A rosbag2 folder's files: `metadata.yaml` and the MCAP file, by name.
#[derive(Debug, Clone)]
pub struct Bag {
    /// The folder's name (and the MCAP file's stem).
    pub name: String,
    pub metadata_yaml: String,
    pub mcap_name: String,
    pub mcap: Vec<u8>,
}

const SEPARATOR: &str =
    "================================================================================\n";
const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
const POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE: &str = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n";
const POSE_STAMPED: &str = "MSG: geometry_msgs/PoseStamped\nstd_msgs/Header header\nPose pose\n";

/// A message type's `ros2msg` definition: its own fields, then every type
/// it uses, each after a separator line and its `MSG:` name.
fn definition(own: &str, uses: &[&str]) -> String {
    let mut out = own.to_owned();
    for u in uses {
        out.push_str(SEPARATOR);
        out.push_str(u);
    }
    out
}

/// The topics: name, type and `ros2msg` definition.
fn topics() -> [(&'static str, &'static str, String); 4] {
    [
        (
            "/silc/force",
            "geometry_msgs/msg/WrenchStamped",
            definition(
                "std_msgs/Header header\nWrench wrench\n",
                &[
                    HEADER,
                    TIME,
                    "MSG: geometry_msgs/Wrench\nVector3  force\nVector3  torque\n",
                    VECTOR3,
                ],
            ),
        ),
        (
            "/silc/pose",
            "geometry_msgs/msg/PoseStamped",
            definition(
                "std_msgs/Header header\nPose pose\n",
                &[HEADER, TIME, POSE, POINT, QUATERNION],
            ),
        ),
        (
            "/silc/state",
            "std_msgs/msg/Float64MultiArray",
            definition(
                "MultiArrayLayout  layout\nfloat64[]         data\n",
                &[
                    "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n",
                    "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n",
                ],
            ),
        ),
        (
            "/silc/learned_path",
            "nav_msgs/msg/Path",
            definition(
                "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
                &[HEADER, TIME, POSE_STAMPED, POSE, POINT, QUATERNION],
            ),
        ),
    ]
}

/// A CDR (XCDR1, little endian) message being written: every primitive
/// aligned to its size from the start of the data, after the four-byte
/// encapsulation header.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Self {
        Self(vec![0x00, 0x01, 0x00, 0x00])
    }

    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    fn string(&mut self, s: &str) {
        self.u32(u32::try_from(s.len() + 1).unwrap_or(u32::MAX));
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }

    fn header(&mut self, unix_ns: u64) {
        self.i32(i32::try_from(unix_ns / 1_000_000_000).unwrap_or(i32::MAX));
        self.u32((unix_ns % 1_000_000_000) as u32);
        self.string(FRAME);
    }

    fn pose(&mut self, p: [f64; 3]) {
        for v in p {
            self.f64(v);
        }
        for v in [0.0, 0.0, 0.0, 1.0] {
            self.f64(v);
        }
    }
}

fn wrench_stamped(unix_ns: u64, s: &TrialSample) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(unix_ns);
    for v in [s.force_n[0], s.force_n[1], 0.0, 0.0, 0.0, 0.0] {
        c.f64(v);
    }
    c.0
}

fn pose_stamped(unix_ns: u64, p: [f64; 3]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(unix_ns);
    c.pose(p);
    c.0
}

fn state(trial: u32, s: &TrialSample, labels: &str) -> Vec<u8> {
    let values: Vec<f64> = std::iter::once(f64::from(trial))
        .chain(s.to_array())
        .collect();
    let n = u32::try_from(values.len()).unwrap_or(u32::MAX);
    let mut c = Cdr::new();
    c.u32(1);
    c.string(labels);
    c.u32(n);
    c.u32(n);
    c.u32(0);
    c.u32(n);
    for v in values {
        c.f64(v);
    }
    c.0
}

fn path_message(unix_ns: u64, points: &[[f64; 3]]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(unix_ns);
    c.u32(u32::try_from(points.len()).unwrap_or(u32::MAX));
    for p in points {
        c.header(unix_ns);
        c.pose(*p);
    }
    c.0
}

/// Writes `r` as a rosbag2 folder named `name`.
///
/// # Errors
/// A path that cannot be built; the writer failing.
pub fn write_rosbag2(r: &Recording<'_>, name: &str) -> Result<Bag, ExportError> {
    let path = NominalPath::new(r.path)
        .map_err(|e| ExportError::invalid(e.field().to_owned(), e.to_string()))?;
    let fail = |e: mcap::McapError| ExportError::invalid("rosbag2", e.to_string());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(None)
        .create(Cursor::new(Vec::new()))
        .map_err(fail)?;
    let mut channels = Vec::new();
    for (topic, kind, def) in topics() {
        let schema = w
            .add_schema(kind, "ros2msg", def.as_bytes())
            .map_err(fail)?;
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_owned(), String::new());
        channels.push(w.add_channel(schema, topic, "cdr", &meta).map_err(fail)?);
    }
    let mut counts = [0u64; 4];
    let (mut first, mut last) = (u64::MAX, 0u64);
    let mut put = |w: &mut mcap::Writer<Cursor<Vec<u8>>>, k: usize, at: u64, data: &[u8]| {
        counts[k] += 1;
        (first, last) = (first.min(at), last.max(at));
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channels[k],
                sequence: u32::try_from(counts[k]).unwrap_or(u32::MAX),
                log_time: at,
                publish_time: at,
            },
            data,
        )
    };
    let labels = state_labels();
    let mut previous_end: Option<u64> = None;
    for t in &r.trials {
        let base = previous_end.map_or(t.started_unix_ns, |end| {
            t.started_unix_ns.max(end + 1_000_000)
        });
        let at = |t_s: f64| base + (t_s.max(0.0) * 1e9).round() as u64;
        previous_end = Some(at(t.samples.last().map_or(0.0, |s| s.t_s)));
        for s in t.samples {
            let when = at(s.t_s);
            let p = path.to_cartesian(s.s_m, &s.position_m[..path.normal_axes()]);
            put(&mut w, 0, when, &wrench_stamped(when, s)).map_err(fail)?;
            put(&mut w, 1, when, &pose_stamped(when, [p.x, p.y, p.z])).map_err(fail)?;
            put(&mut w, 2, when, &state(t.number, s, &labels)).map_err(fail)?;
        }
        if let Some(learned) = t.profile {
            let end = at(t.samples.last().map_or(0.0, |s| s.t_s));
            let points: Vec<[f64; 3]> = learned
                .first()
                .map(|p| {
                    p.grid()
                        .node_positions()
                        .map(|s| {
                            let o: Vec<f64> = learned.iter().map(|p| p.at(s)).collect();
                            let c = path.to_cartesian(s, &o);
                            [c.x, c.y, c.z]
                        })
                        .collect()
                })
                .unwrap_or_default();
            put(&mut w, 3, end, &path_message(end, &points)).map_err(fail)?;
        }
    }
    w.finish().map_err(fail)?;
    let mcap = w.into_inner().into_inner();
    let mcap_name = format!("{name}_0.mcap");
    let first = if first == u64::MAX { 0 } else { first };
    let metadata_yaml = metadata(&mcap_name, first, last - first.min(last), &counts);
    Ok(Bag {
        name: name.to_owned(),
        metadata_yaml,
        mcap_name,
        mcap,
    })
}

/// rosbag2's `metadata.yaml` (version 5, which every reader since Humble
/// takes) for one MCAP file.
fn metadata(file: &str, start_ns: u64, duration_ns: u64, counts: &[u64; 4]) -> String {
    let total: u64 = counts.iter().sum();
    let mut listed = String::new();
    for ((topic, kind, _), n) in topics().iter().zip(counts) {
        listed.push_str(&format!(
            "    - topic_metadata:\n        name: {topic}\n        type: {kind}\n        serialization_format: cdr\n        offered_qos_profiles: \"\"\n      message_count: {n}\n"
        ));
    }
    format!(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  duration:\n    nanoseconds: {duration_ns}\n  starting_time:\n    nanoseconds_since_epoch: {start_ns}\n  message_count: {total}\n  topics_with_message_count:\n{listed}  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {file}\n  files:\n    - path: {file}\n      starting_time:\n        nanoseconds_since_epoch: {start_ns}\n      duration:\n        nanoseconds: {duration_ns}\n      message_count: {total}\n"
    )
}

/// The bag as one tar archive: `NAME/metadata.yaml` and `NAME/NAME_0.mcap`
/// (for an HTTP response; `tar xf` gives the folder `ros2 bag` reads).
///
/// # Errors
/// The archive writer failing.
pub fn tar(bag: &Bag) -> Result<Vec<u8>, ExportError> {
    let fail = |e: std::io::Error| ExportError::invalid("rosbag2", e.to_string());
    let mut builder = tar::Builder::new(Vec::new());
    for (file, data) in [
        ("metadata.yaml", bag.metadata_yaml.as_bytes()),
        (bag.mcap_name.as_str(), bag.mcap.as_slice()),
    ] {
        let mut header = tar::Header::new_gnu();
        header.set_size(data.len() as u64);
        header.set_mode(0o644);
        header.set_cksum();
        builder
            .append_data(&mut header, format!("{}/{file}", bag.name), data)
            .map_err(fail)?;
    }
    builder.into_inner().map_err(fail)
}
