//! What the export tests (and the export benchmark) share: the shipped
//! arms as the server's library gives them, a taught path, an export's
//! `About`.
#![allow(dead_code)]

use silc_export::{About, ArmNotes, ExportError, NamedArm, StoredPath};
use silc_learner::{Grid, PathSpec, Profile};

/// The repository's URDF library.
pub const URDF_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/");

/// A shipped arm's URDF.
pub fn urdf(name: &str) -> String {
    std::fs::read_to_string(format!("{URDF_DIR}{name}.urdf")).unwrap()
}

/// A shipped arm as the server's library names it: its URDF and what its
/// `NAME.arm.json` says.
pub fn library(name: &str) -> Result<NamedArm, ExportError> {
    let notes = std::fs::read_to_string(format!("{URDF_DIR}{name}.arm.json"))
        .ok()
        .map(|t| ArmNotes::parse(&t).unwrap());
    Ok(NamedArm::new(urdf(name), notes.as_ref()))
}

/// A taught path: 0.4 m with a 9 cm detour over an obstacle, from x = 0.5 m
/// (teach-one-obstacle's shape).
pub fn taught() -> StoredPath {
    let grid = Grid::new(0.4, 0.002).unwrap();
    StoredPath {
        path: PathSpec::line(&[0.5, 0.0], &[0.9, 0.0]),
        profiles: vec![Profile::from_fn(grid, |s| {
            0.09 * (std::f64::consts::PI * s / 0.4).sin().powi(2)
        })],
    }
}

/// An export's description of session 1's accepted path v1.
pub fn about(session_name: &str) -> About {
    About {
        session_id: 1,
        session_name: session_name.into(),
        accepted_path_id: 1,
        version: 1,
        scenario: serde_json::Value::Null,
    }
}
