//! Robots behind one interface ([`Robot`]), and real robots through the
//! network bridge ([`BridgeRobot`], with [`driver`] as its robot side).
//! [`Guarded`] puts safety limits around any robot; [`Runner`] plays trials
//! at the control rate, every tick to a [`Sink`]. The simulated robots are
//! adapters of their own (`silc-sim`): nothing here depends on them.

pub mod adapter;
pub mod bridge;
pub mod bridge_kind;
pub mod driver;
pub mod error;
pub mod kind;
pub mod protocol;
pub mod realtime;
pub mod report;
pub mod runner;
pub mod safety;
pub mod sink;

pub use adapter::{Clock, MAX_AXES, Robot, RobotInfo, RobotLimits, State, TrialPlan, Workspace};
pub use bridge::{BridgeConfig, BridgeListener, BridgeRobot};
pub use bridge_kind::{BridgeKind, BridgeOptions, DEFAULT_BRIDGE_ADDRESS};
pub use driver::{DriverError, DriverLog, DriverOptions, DriverReport, drive};
pub use error::RobotError;
pub use kind::{
    HandInput, HandPush, KindError, Lending, Link, LinkState, OpenEnv, Registry, RobotHandle,
    RobotKind, RobotRequest, a_robot_of,
};
pub use runner::{
    AbortReason, ChannelSink, Event, MemorySink, Pace, Runner, Sink, SinkCounts, Tick, TrialReport,
    TrialSample, TrialSpec, TrialStatus, unix_ms,
};
pub use safety::{Action, Guarded, Limit, LimitKind, SafetyConfig, Violation};
