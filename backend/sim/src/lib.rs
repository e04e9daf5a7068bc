//! The simulator, a robot adapter: the closed loop of an impedance-controlled
//! robot, eq. (10), or the two-link arm, against a surface or a simulated
//! human teacher, as a [`Robot`](silc_robot::Robot) ([`SimRobot`]); the
//! paper's speed profiles, its baselines (time-based ILC, impedance control,
//! an RBF-network intention estimator, each a
//! [`Controller`](silc_learner::Controller)) and its set-ups as built-in
//! scenarios, played through the one trial runner with the safety limits
//! around the robot. Pure: no I/O.

pub mod arm;
pub mod environment;
pub mod error;
pub mod kinds;
pub mod method;
pub mod obstacle;
pub mod play;
pub mod presets;
pub mod realism;
pub mod robot;
pub mod scenario;
pub mod sim_robot;
pub mod speed;
pub mod teacher;
pub mod world;

pub use arm::{Arm, ArmPlant, ArmSpec};
pub use environment::{Environment, EnvironmentSpec};
pub use error::SimError;
pub use kinds::{ARM_KIND, SIM_KIND, SimulatedHandle, SimulatedKind};
pub use method::{Method, RbfnnSpec};
pub use obstacle::{Obstacle, Pass, Shape};
pub use play::{IterationReport, RunReport, play, run, trial_spec};
pub use presets::{BUILT_IN, PAPER, built_in, paper, paper_methods};
pub use realism::{Realism, ScriptedPush};
pub use scenario::{Prepared, RunOptions, ScenarioConfig, WORLD_FIELDS, WorldSpec};
pub use silc_robot::HandInput;
pub use sim_robot::SimRobot;
pub use speed::{HumanPace, SpeedPlan, SpeedProfile};
pub use teacher::TeacherSpec;
pub use world::{Command, Measured, Plant, World, WorldSetup};
