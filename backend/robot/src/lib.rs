//! Robots behind one interface ([`Robot`]): the simulated robot and the
//! two-link arm ([`SimRobot`]), and real robots through the network bridge
//! ([`BridgeRobot`], with [`driver`] as its robot side). [`Guarded`] puts
//! safety limits around any of them; [`Runner`] plays trials on a thread of
//! its own at the control rate.

pub mod adapter;
pub mod bridge;
pub mod driver;
pub mod error;
pub mod protocol;
pub mod realtime;
pub mod runner;
pub mod safety;
pub mod sim;

pub use adapter::{Clock, MAX_AXES, Robot, RobotInfo, RobotLimits, State, TrialPlan, Workspace};
pub use bridge::{BridgeConfig, BridgeListener, BridgeRobot};
pub use driver::{DriverOptions, DriverReport, drive};
pub use error::RobotError;
pub use runner::{
    AbortReason, Event, Outputs, Pace, Runner, TrialReport, TrialSample, TrialSpec, TrialStatus,
};
pub use safety::{Action, Guarded, Limit, LimitKind, SafetyConfig, Violation};
pub use sim::{HandInput, SimRobot};
