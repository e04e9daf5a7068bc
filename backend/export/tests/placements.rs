//! Each shipped arm's comfortable place (`urdf/NAME.arm.json`): a
//! session's path centred there exports as a timed joint trajectory, the
//! tool fixed and along the normal.

use silc_export::{ExportRequest, render};

mod support;
use support::taught;

/// Exports the taught path centred at `center` for `urdf`'s arm.
fn export_at(urdf: &str, center: [f64; 3], orientation: &str) -> Result<String, String> {
    // The path's own centre, (0.7, 0.045): the frame puts it at `center`.
    let r = ExportRequest {
        format: "ros2-joint-trajectory".into(),
        urdf: Some(urdf.to_owned()),
        x_m: Some(center[0] - 0.7),
        y_m: Some(center[1] - 0.045),
        z_m: Some(center[2]),
        orientation: Some(orientation.into()),
        max_velocity_m_s: Some(0.25),
        max_acceleration_m_s2: Some(1.0),
        sample_period_s: Some(0.008),
        ..ExportRequest::default()
    };
    render(&r, taught(), support::about("p"), |_| unreachable!())
        .map(|(_, text)| text)
        .map_err(|e| format!("{orientation}: {e}"))
}

#[test]
fn every_shipped_arm_takes_a_taught_path_at_its_comfortable_place() {
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf"));
    let mut arms = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "urdf") {
            continue;
        }
        let name = path.file_stem().unwrap().to_str().unwrap().to_owned();
        let placement = dir.join(format!("{name}.arm.json"));
        let text = std::fs::read_to_string(&placement)
            .unwrap_or_else(|_| panic!("{name} ships without {}", placement.display()));
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let center: [f64; 3] = serde_json::from_value(v["center_m"].clone()).unwrap();
        let why = v["why"].as_str().unwrap_or_default();
        let urdf = std::fs::read_to_string(&path).unwrap();
        export_at(&urdf, center, "fixed").unwrap_or_else(|e| panic!("{name} at {center:?}: {e}"));
        // Surface work too, where the placement says the arm can.
        if !why.contains("along the normal its") {
            export_at(&urdf, center, "normal")
                .unwrap_or_else(|e| panic!("{name} at {center:?}: {e}"));
        }
        arms += 1;
    }
    assert!(arms >= 5, "{arms} arms");
}

#[test]
fn the_reach_of_a_placement_says_how_much_and_how_close_to_the_limits() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/");
    let urdf = std::fs::read_to_string(format!("{dir}ur5.urdf")).unwrap();
    let at = |x: f64| ExportRequest {
        format: "ros2-joint-trajectory".into(),
        urdf: Some(urdf.clone()),
        x_m: Some(x - 0.7),
        y_m: Some(0.2 - 0.045),
        z_m: Some(0.3),
        ..ExportRequest::default()
    };
    // At its comfortable place: all of it, with room to every limit.
    let r = silc_export::reach(&at(0.4), taught(), |_| unreachable!()).unwrap();
    assert_eq!((r.reachable, r.share), (r.samples, 1.0));
    assert!(r.samples > 100);
    let margin = r.margin_rad.unwrap();
    assert!(
        margin > 0.0 && margin < 2.0 * std::f64::consts::PI,
        "{margin}"
    );
    assert!(r.limiting_joint.is_some() && r.why.is_none());
    // 3 m away: none of it, said why and where.
    let far = silc_export::reach(&at(3.4), taught(), |_| unreachable!()).unwrap();
    assert_eq!(far.reachable, 0);
    assert_eq!(far.share, 0.0);
    assert_eq!(far.first_unreachable_s_m, Some(0.0));
    assert!(
        far.why.as_deref().unwrap().contains("cannot reach"),
        "{far:?}"
    );
    assert!(far.margin_rad.is_none());
    // No arm: refused naming the field.
    let none = ExportRequest {
        urdf: None,
        ..at(0.4)
    };
    let e = silc_export::reach(&none, taught(), |_| unreachable!()).unwrap_err();
    assert_eq!(e.field(), Some("urdf_name"));
}
