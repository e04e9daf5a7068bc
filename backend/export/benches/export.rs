//! A 60 s accepted path exported at 125 Hz (7 500 samples) as a joint
//! trajectory for the UR5 (closed form) and the Panda (numerical solve),
//! timed, the tool fixed: the whole export — sampling, Cartesian timing,
//! inverse kinematics, the joint limits held, the YAML written.

use criterion::{Criterion, criterion_group, criterion_main};
use silc_export::{About, ExportRequest, render};
use std::hint::black_box;

#[path = "../tests/support/mod.rs"]
mod support;
use support::{library, taught};

fn about() -> About {
    support::about("bench")
}

fn export(c: &mut Criterion) {
    let mut group = c.benchmark_group("export_60s_125hz");
    group.sample_size(10);
    for arm in ["ur5", "panda"] {
        // At its comfortable place; slow enough to take 60 s.
        let request = ExportRequest {
            format: "ros2-joint-trajectory".into(),
            urdf_name: Some(arm.into()),
            x_m: Some(0.4 - 0.7),
            y_m: Some(0.2 - 0.045),
            z_m: Some(0.3),
            max_velocity_m_s: Some(0.0075),
            max_acceleration_m_s2: Some(0.05),
            sample_period_s: Some(0.008),
            ..ExportRequest::default()
        };
        let done = silc_export::render_with_progress(
            &request,
            taught(),
            about(),
            library,
            &silc_export::Progress::default(),
        )
        .unwrap();
        let points = done.text.matches("- positions:").count();
        let timing = done.joint_timing.map(|t| t.summary()).unwrap_or_default();
        eprintln!(
            "{arm}: {points} points ({:.1} s); {timing}",
            points as f64 * 0.008
        );
        group.bench_function(arm, |b| {
            b.iter(|| black_box(render(&request, taught(), about(), library).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, export);
criterion_main!(benches);
