//! The Franka adapter: silc's trials on a Franka arm (FR3; the FER too)
//! over the vendor's own protocol, FCI, through the pure-Rust `franka-rs`.
//!
//! [`FrankaArm`] holds the connection on a thread of its own; each trial
//! borrows a [`FrankaRobot`] from it, a [`silc_robot::Robot`] like any
//! other. A trial places the path in the arm's base frame ([`Placement`]),
//! checks that the arm reaches all of it, moves to the start pose with a
//! smooth joint motion, rests there while the force estimate's bias is
//! read, and then runs in torque mode at 1 kHz: the session's target
//! impedance along the path's normals, a stiff tracking of `s` along it,
//! the learner's reference taken each cycle (see [`motion`]). A reflex or a
//! lost connection ends the trial with the arm's own reason; the arm is
//! left holding.

// Joint- and axis-indexed arithmetic over parallel arrays (q, q_d, dq;
// normals, offsets, rates) reads as the equations do.
#![allow(clippy::needless_range_loop)]

pub mod arm;
pub mod kind;
pub mod kinematics;
pub mod law;
mod link;
pub mod motion;
pub mod options;
pub mod placement;
pub mod robot;

pub use arm::FrankaArm;
pub use kind::{FrankaKind, FrankaPatch, FrankaRegistration};
pub use law::Gains;
pub use link::Driving;
pub use options::{DEFAULT_PORT, FrankaOptions, parse_address};
pub use placement::{PlacedPath, Placement};
pub use robot::FrankaRobot;
