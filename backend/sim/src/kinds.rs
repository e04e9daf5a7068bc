//! The simulated kinds of robot as the registry knows them: `sim`, the
//! ideal closed loop eq. (10), and what every simulated kind shares — a
//! robot lent from the session's scenario, pushed by the operator's hand.

use std::sync::Arc;

use serde_json::{Value, json};
use silc_learner::SafetyConfig;
use silc_robot::{
    HandInput, KindError, Lending, Link, LinkState, OpenEnv, Robot, RobotError, RobotHandle,
    RobotKind,
};

use crate::arm::ArmSpec;
use crate::method::Method;
use crate::scenario::{Prepared, RunOptions, ScenarioConfig};
use crate::sim_robot::SimRobot;

/// The options of a kind that takes none: an empty object.
pub fn no_options_schema() -> Value {
    json!({"type": "object", "properties": {}, "additionalProperties": false})
}

/// Options checked to be none.
///
/// # Errors
/// Any field, named.
pub fn check_no_options(options: &Value) -> Result<Value, KindError> {
    match options.as_object() {
        Some(m) if m.is_empty() => Ok(json!({})),
        Some(m) => {
            let field = m.keys().next().cloned().unwrap_or_default();
            let message = format!("unknown field `{field}`: a simulated robot takes no options");
            Err(KindError::invalid(field, message))
        }
        None => Err(KindError::invalid("options", "must be an object")),
    }
}

/// How a simulated kind builds its robot from a prepared scenario (named,
/// pushed by the hand where there is one).
pub type BuildSimulated =
    fn(&Prepared, &str, Option<Arc<HandInput>>) -> Result<Box<dyn Robot + Send>, RobotError>;

/// An opened simulated robot: always there, lent from each trial's scenario.
pub struct SimulatedHandle {
    name: String,
    build: BuildSimulated,
}

impl SimulatedHandle {
    /// A robot named `name`, built by `build`.
    pub fn new(name: &str, build: BuildSimulated) -> Self {
        Self {
            name: name.to_owned(),
            build,
        }
    }
}

impl RobotHandle for SimulatedHandle {
    fn link(&self) -> Link {
        Link {
            text: "simulated".into(),
            state: LinkState::Connected,
            title: "A simulated robot: always there".into(),
        }
    }
    fn ready(&self) -> Result<Option<f64>, KindError> {
        Ok(None)
    }
    fn lend(&self, lending: &Lending<'_>) -> Result<Box<dyn Robot + Send>, KindError> {
        let doc = lending.scenario.ok_or_else(|| {
            KindError::Failed("a session on a simulated robot has no simulated world".into())
        })?;
        built(
            self.build,
            &self.name,
            doc,
            lending.method,
            lending.hand.cloned(),
        )
        .map_err(|e| KindError::Refused(e.to_string()))
    }
}

/// The robot `build` makes of scenario document `doc` for `method` (as
/// scenario files name it).
fn built(
    build: BuildSimulated,
    name: &str,
    doc: &Value,
    method: &str,
    hand: Option<Arc<HandInput>>,
) -> Result<Box<dyn Robot + Send>, KindError> {
    let scenario: ScenarioConfig = serde_json::from_value(doc.clone())
        .map_err(|e| KindError::invalid("scenario", e.to_string()))?;
    // A demonstration's person guides the robot; the impedance
    // baseline's robot has no stiffness.
    let method: Method = serde_json::from_value(Value::String(method.to_owned()))
        .map_err(|e| KindError::invalid("method", e.to_string()))?;
    let prepared = scenario
        .prepare(method, RunOptions::default())
        .map_err(|e| KindError::invalid("scenario", e.to_string()))?;
    Ok(build(&prepared, name, hand)?)
}

/// A simulated kind: its name and summary, its default limits, how its
/// robot is built from a trial's prepared scenario.
#[derive(Debug, Clone, Copy)]
pub struct SimulatedKind {
    name: &'static str,
    summary: &'static str,
    safety: fn() -> SafetyConfig,
    build: BuildSimulated,
}

/// The `sim` kind: the ideal closed loop eq. (10), the robot matching the
/// target impedance exactly. Not a machine: its limits only catch numbers
/// running away.
pub const SIM_KIND: SimulatedKind = SimulatedKind {
    name: "sim",
    summary: "The ideal simulated robot.",
    safety: SafetyConfig::simulation,
    build: |prepared, name, hand| Ok(Box::new(handed(SimRobot::new(prepared, name)?, hand))),
};

/// The `arm` kind: the simulated two-link arm driven by controller eq. (8);
/// a machine with its joints' limits, a collaborative arm's defaults.
pub const ARM_KIND: SimulatedKind = SimulatedKind {
    name: "arm",
    summary: "The simulated two-link arm.",
    safety: SafetyConfig::collaborative,
    build: |prepared, name, hand| {
        let arm = SimRobot::arm(prepared, ArmSpec::default(), name)?;
        Ok(Box::new(handed(arm, hand)))
    },
};

/// `robot`, pushed by `hand` where there is one.
fn handed<P: crate::world::Plant>(robot: SimRobot<P>, hand: Option<Arc<HandInput>>) -> SimRobot<P> {
    match hand {
        Some(h) => robot.with_hand(h),
        None => robot,
    }
}

impl RobotKind for SimulatedKind {
    fn name(&self) -> &'static str {
        self.name
    }
    fn summary(&self) -> &'static str {
        self.summary
    }
    fn simulated(&self) -> bool {
        true
    }
    fn options_schema(&self) -> Value {
        no_options_schema()
    }
    fn check_options(&self, options: &Value) -> Result<Value, KindError> {
        check_no_options(options)
    }
    /// The robot a learning trial would be lent, built and dropped: a
    /// path out of the arm's reach is refused now, not at the first start.
    fn check_scenario(&self, scenario: &Value) -> Result<(), KindError> {
        built(self.build, self.name, scenario, "silc", None).map(drop)
    }
    fn safety(&self) -> SafetyConfig {
        (self.safety)()
    }
    fn open(&self, name: &str, _: &Value, _: &OpenEnv) -> Result<Box<dyn RobotHandle>, KindError> {
        Ok(Box::new(SimulatedHandle::new(name, self.build)))
    }
}
