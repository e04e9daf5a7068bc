//! `GET /urdfs/{name}/reach`: how much of an accepted path an arm reaches
//! where it is placed, and how close it comes to its joints' limits; each
//! shipped arm's comfortable place in `GET /urdfs`.

use serde_json::{Value, json};

mod support;
use support::*;

#[test]
fn an_arm_says_how_much_of_a_path_it_reaches_where_it_is_placed() {
    let dir = Dir::new("reach");
    let server = serve(&dir.0.join("silc.db"), &["--sim-time-scale", "max"]);
    let a = server.addr.as_str();
    let (_, s) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "reach", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = s["id"].as_i64().unwrap();
    for n in 1..=2 {
        assert_eq!(
            post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({})).0,
            202
        );
        wait_trial(a, id, n);
    }
    let (status, accepted) = post(a, &format!("/api/v1/sessions/{id}/accept"), &json!({}));
    assert_eq!(status, 201, "{accepted}");
    let pid = accepted["id"].as_i64().unwrap();

    // Every shipped arm states where a path is best centred.
    let (_, urdfs) = get(a, "/api/v1/urdfs");
    let ur5 = urdfs
        .as_array()
        .unwrap()
        .iter()
        .find(|u| u["name"] == "ur5")
        .unwrap()
        .clone();
    let c: Vec<f64> = serde_json::from_value(ur5["comfortable_center_m"].clone()).unwrap();
    assert!(
        urdfs
            .as_array()
            .unwrap()
            .iter()
            .all(|u| u["comfortable_center_m"].is_array()),
        "{urdfs}"
    );
    // The path (x 0.5…0.9, its detour up to ~9 cm) centred there: all of it.
    let at = |x: f64, y: f64, z: f64| {
        get(
            a,
            &format!("/api/v1/urdfs/ur5/reach?accepted_path={pid}&x_m={x}&y_m={y}&z_m={z}"),
        )
    };
    let (status, r) = at(c[0] - 0.7, c[1] - 0.045, c[2]);
    assert_eq!(status, 200, "{r}");
    assert_eq!(r["share"], 1.0, "{r}");
    assert_eq!(r["reachable"], r["samples"]);
    assert!(
        r["margin_rad"].as_f64().unwrap() > 0.0 && r["limiting_joint"].is_string(),
        "{r}"
    );
    // Far away: none of it, and why.
    let (status, far) = at(3.0, 0.0, 0.0);
    assert_eq!(status, 200);
    assert_eq!(
        (far["reachable"].as_i64(), far["share"].as_f64()),
        (Some(0), Some(0.0)),
        "{far}"
    );
    assert_eq!(far["first_unreachable_s_m"], 0.0);
    assert!(
        far["why"].as_str().unwrap().contains("cannot reach"),
        "{far}"
    );
    // Where the exact normal pose leaves a joint's limits, a tilt
    // tolerance reaches all of it, the tool leaning at most that far, and
    // says how far at every sample.
    let normal = |tilt: &str| {
        get(
            a,
            &format!(
                "/api/v1/urdfs/ur5/reach?accepted_path={pid}&x_m=-0.1&y_m=-0.3&z_m=0.3&orientation=normal{tilt}"
            ),
        )
    };
    let (status, exact) = normal("");
    assert_eq!(status, 200, "{exact}");
    assert!(exact["share"].as_f64().unwrap() < 1.0, "{exact}");
    assert!(exact["tilt_deg"].is_null(), "{exact}");
    let (status, leaned) = normal("&tilt_tolerance_deg=10");
    assert_eq!(status, 200, "{leaned}");
    assert_eq!(leaned["share"], 1.0, "{leaned}");
    let tilts: Vec<f64> = serde_json::from_value(leaned["tilt_deg"].clone()).unwrap();
    assert_eq!(tilts.len() as i64, leaned["samples"].as_i64().unwrap());
    let max = leaned["max_tilt_deg"].as_f64().unwrap();
    assert!(max > 0.0 && max <= 10.0 + 1e-9, "{max}");
    assert_eq!(tilts.iter().copied().fold(0.0, f64::max), max);
    // What it refuses, naming the field.
    for tilt in ["&tilt_tolerance_deg=90", "&tilt_tolerance_deg=0"] {
        let (status, e) = normal(tilt);
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (422, Some("tilt_tolerance_deg")),
            "{e}"
        );
    }
    let refused = |path: &str, code: u16, field: Option<&str>| {
        let (status, e): (u16, Value) = get(a, path);
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (code, field),
            "{path}: {e}"
        );
    };
    refused(
        &format!("/api/v1/urdfs/nope/reach?accepted_path={pid}"),
        422,
        Some("urdf_name"),
    );
    refused("/api/v1/urdfs/ur5/reach?accepted_path=999", 404, None);
    refused(
        &format!("/api/v1/urdfs/ur5/reach?accepted_path={pid}&orientation=sideways"),
        422,
        Some("orientation"),
    );
    refused(
        &format!("/api/v1/urdfs/ur5/reach?accepted_path={pid}&bogus=1"),
        422,
        Some("bogus"),
    );
    refused(
        &format!("/api/v1/urdfs/ur5/reach?accepted_path={pid}&x_m=NaN"),
        422,
        Some("x_m"),
    );
    // A value that does not parse names its parameter, on every route
    // that takes a query.
    for (path, field) in [
        (
            format!("/api/v1/urdfs/ur5/reach?accepted_path={pid}&tilt_tolerance_deg=abc"),
            "tilt_tolerance_deg",
        ),
        (
            format!("/api/v1/urdfs/ur5/reach?accepted_path={pid}&x_m=1&x_m=2"),
            "x_m",
        ),
        (
            format!("/api/v1/accepted-paths/{pid}/export?format=json&max_velocity_m_s=fast"),
            "max_velocity_m_s",
        ),
        ("/api/v1/sessions?limit=many".to_owned(), "limit"),
    ] {
        refused(&path, 422, Some(field));
    }
    // A tilt from the normal needs the tool along it.
    refused(
        &format!("/api/v1/urdfs/ur5/reach?accepted_path={pid}&tilt_tolerance_deg=5"),
        422,
        Some("tilt_tolerance_deg"),
    );
}
