//! The robot kinds this server knows: one line each. A kind is its own
//! crate's (its name, options, checks, how it opens and is lent); the rest
//! of the server knows kinds only through this registry.

use serde_json::Value;
use silc_learner::SafetyConfig;
use silc_learner::kinematics::ArmSpec;
use silc_robot::{KindError, OpenEnv, Registry, RobotHandle, RobotKind};
use silc_sim::{SimRobot, SimulatedHandle};

/// Every kind, Franka arms driven by `franka` where their own options do
/// not say otherwise.
pub fn registry(franka: silc_franka::FrankaOptions) -> Registry {
    Registry::new()
        .with(silc_sim::SimKind)
        .with(ArmKind)
        .with(silc_robot::BridgeKind)
        .with(silc_franka::FrankaKind::new(franka))
}

/// The `arm` kind: the simulated two-link arm driven by controller eq. (8).
#[derive(Debug, Clone, Copy, Default)]
pub struct ArmKind;

impl RobotKind for ArmKind {
    fn name(&self) -> &'static str {
        "arm"
    }
    fn summary(&self) -> &'static str {
        "The simulated two-link arm."
    }
    fn simulated(&self) -> bool {
        true
    }
    fn options_schema(&self) -> Value {
        silc_sim::kinds::no_options_schema()
    }
    fn check_options(&self, options: &Value) -> Result<Value, KindError> {
        silc_sim::kinds::check_no_options(options)
    }
    /// A machine with its joints' limits: a collaborative arm's defaults.
    fn safety(&self) -> SafetyConfig {
        SafetyConfig::collaborative()
    }
    fn open(&self, name: &str, _: &Value, _: &OpenEnv) -> Result<Box<dyn RobotHandle>, KindError> {
        Ok(Box::new(SimulatedHandle::new(
            name,
            |prepared, name, hand| {
                let mut robot = SimRobot::arm(prepared, ArmSpec::default(), name)?;
                if let Some(h) = hand {
                    robot = robot.with_hand(h);
                }
                Ok(Box::new(robot))
            },
        )))
    }
}
