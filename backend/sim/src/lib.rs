//! The simulator: the closed loop of an impedance-controlled robot, eq. (10),
//! against a surface or a simulated human teacher, with the paper's speed
//! profiles, its baselines (time-based ILC, impedance control, an RBF-network
//! intention estimator) and its set-ups as built-in scenarios. Pure: no I/O.

pub mod arm;
pub mod environment;
pub mod error;
pub mod method;
pub mod obstacle;
pub mod robot;
pub mod scenario;
pub mod speed;
pub mod teacher;
pub mod world;

pub use arm::{Arm, ArmPlant, ArmSpec};
pub use environment::{Environment, EnvironmentSpec};
pub use error::SimError;
pub use method::{Method, RbfnnSpec};
pub use obstacle::{Obstacle, Pass, Shape};
pub use scenario::{
    BUILT_IN, IterationReport, Prepared, Recorded, RunOptions, RunReport, ScenarioConfig, built_in,
    paper_methods, play, run,
};
pub use speed::{SpeedPlan, SpeedProfile};
pub use teacher::TeacherSpec;
pub use world::{Command, Measured, Plant, World, WorldSetup};
