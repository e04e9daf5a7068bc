//! The kinds of robot, in one registry: each adapter crate says what its
//! kind is called, what it is registered with (one options type, with its
//! JSON Schema), how its address is checked, how one robot of it opens and
//! is lent to a trial, and whether it is simulated. The server, the command
//! line and the UI know kinds only through a [`Registry`]: adding a kind is
//! its crate plus one registration line.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;
use silc_learner::SafetyConfig;

use crate::adapter::{MAX_AXES, Robot, RobotLimits, TrialPlan};

/// Why a kind refused: a field of the options at fault, the robot not able
/// to now (its driver not connected, its arm not answering), or its own
/// failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KindError {
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    #[error("{0}")]
    Refused(String),
    #[error("{0}")]
    Failed(String),
}

impl KindError {
    /// A field of the options at fault.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl From<crate::error::RobotError> for KindError {
    /// A robot's refusal of a field stays one; its faults refuse the
    /// request (409).
    fn from(e: crate::error::RobotError) -> Self {
        match e {
            crate::error::RobotError::Invalid { field, message } => {
                Self::Invalid { field, message }
            }
            other => Self::Refused(other.to_string()),
        }
    }
}

/// What a program gives every robot it opens.
#[derive(Debug, Clone, Default)]
pub struct OpenEnv {
    /// The key a bridge's driver must present (the server's token).
    pub key: Option<String>,
}

/// What a robot's link looks like to the operator: the chip's text and
/// colour, and a sentence on hovering.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct Link {
    pub text: String,
    /// `connected`, `warning` (it answers, but needs something first) or
    /// `disconnected`.
    pub state: LinkState,
    pub title: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum LinkState {
    Connected,
    Warning,
    Disconnected,
}

/// A kind of robot.
pub trait RobotKind: Send + Sync {
    /// Its name (`sim`, `bridge`, …): the `kind` of `POST /robots` and of
    /// a stored robot, the `--robot` prefix.
    fn name(&self) -> &'static str;
    /// One sentence saying what it is (the API's documentation).
    fn summary(&self) -> &'static str;
    /// Simulated in-process: its sessions carry a simulated world, and the
    /// operator's browser may push it.
    fn simulated(&self) -> bool {
        false
    }
    /// Whether its robots take surface tasks (a force held on a surface);
    /// a kind whose start pose would be reached stiffly, inside the
    /// surface, says not yet, and the operator's page picks a teaching
    /// preset for it.
    fn surface_tasks(&self) -> bool {
        true
    }
    /// The JSON Schema of its options: an object schema whose properties
    /// sit beside `name` and `kind` in `POST /robots`.
    fn options_schema(&self) -> Value;
    /// The JSON Schema of what `PATCH /robots/{id}` may change (its own
    /// options' fields), where anything may.
    fn patch_schema(&self) -> Option<Value> {
        None
    }
    /// `--robot KIND[:ADDRESS]` as its options (`address`: what followed
    /// the colon).
    ///
    /// # Errors
    /// An address where the kind takes none, or none where it needs one.
    fn options_from_cli(&self, address: Option<&str>) -> Result<Value, KindError> {
        match address {
            None => Ok(Value::Object(serde_json::Map::new())),
            Some(_) => Err(KindError::invalid(
                "address",
                format!("{} has no address", a_robot_of(self.name())),
            )),
        }
    }
    /// The options checked and completed (defaults filled in, an address
    /// in its canonical form), or the field at fault.
    ///
    /// # Errors
    /// 422 naming the field.
    fn check_options(&self, options: &Value) -> Result<Value, KindError>;
    /// Refuses a session its robots could never run, before it is stored:
    /// what a trial's start would refuse of its scenario (a simulated
    /// arm's reach), said when the session is created or changed.
    /// `scenario`: the session's whole scenario document, as
    /// [`Lending::scenario`] has it.
    ///
    /// # Errors
    /// 422 naming the field (a scenario's, `path.points`).
    fn check_scenario(&self, _scenario: &Value) -> Result<(), KindError> {
        Ok(())
    }
    /// Whether robots of this kind at addresses `a` and `b` are one device
    /// (two registrations of it would take it from each other).
    fn same_device(&self, _a: &str, _b: &str) -> bool {
        false
    }
    /// Its safety limits where a session sets none, and the most a session
    /// may allow.
    fn safety(&self) -> SafetyConfig {
        SafetyConfig::collaborative()
    }
    /// How long a program that needs it at once waits for it to answer
    /// (none: as long as it takes, as for a driver to connect).
    fn connect_timeout(&self) -> Option<Duration> {
        None
    }
    /// Opens one robot named `name` with checked `options`: from now on it
    /// is reached (a bridge listens, an arm is connected to).
    ///
    /// # Errors
    /// An address that cannot be bound or reached, a thread that cannot
    /// start.
    fn open(
        &self,
        name: &str,
        options: &Value,
        env: &OpenEnv,
    ) -> Result<Box<dyn RobotHandle>, KindError>;
}

/// "a sim robot", "an arm robot": a robot of kind `kind`, in words.
pub fn a_robot_of(kind: &str) -> String {
    let an = kind
        .chars()
        .next()
        .is_some_and(|c| "aeiouAEIOU".contains(c));
    format!("{} {kind} robot", if an { "an" } else { "a" })
}

/// What a robot needs to be lent: the trial's axes, and for a simulated
/// kind the scenario it simulates and the method its world runs for.
#[derive(Debug, Clone, Copy)]
pub struct Lending<'a> {
    /// The trial's normal axes.
    pub axes: usize,
    /// A simulated robot's world: the session's whole scenario document,
    /// its options applied (`silc simulate --print-config`'s fields).
    pub scenario: Option<&'a Value>,
    /// The method the trial runs, as scenario files name it (`silc`;
    /// `passive`: a demonstration, a simulated person guides the robot;
    /// `impedance`: the robot's own model without stiffness).
    pub method: &'a str,
    /// The operator's hand, for a simulated robot.
    pub hand: Option<&'a Arc<HandInput>>,
}

/// One opened robot.
pub trait RobotHandle: Send + Sync {
    /// Where it is reached (a bridge's bound address, an arm's FCI).
    fn address(&self) -> Option<String> {
        None
    }
    /// Its options as they stand: stored with it, to open it again the
    /// same way.
    fn options(&self) -> Value {
        Value::Object(serde_json::Map::new())
    }
    /// It answers (a driver connected, an arm reached; simulated: always).
    fn connected(&self) -> bool {
        true
    }
    /// What it says of itself (an arm's mode, or why it does not answer).
    fn status(&self) -> Option<String> {
        None
    }
    /// Its link as the operator's page shows it.
    fn link(&self) -> Link;
    /// What a program waiting for it to answer says (where a bridge
    /// listens for its driver, which arm it connects to).
    fn waiting(&self) -> Option<String> {
        None
    }
    /// The limits it declares of itself (a connected driver's), which a
    /// session's limits are kept within.
    fn declared_limits(&self) -> Option<RobotLimits> {
        None
    }
    /// Stops it at once, whatever holds it (an arm on its way to the start
    /// pose, before the trial's runner has it); the runner's own stop
    /// follows at its next tick.
    fn request_stop(&self) {}
    /// `patch` (RFC 7396) applied to its options, checked: what they would
    /// be. Nothing changes until [`apply`](Self::apply).
    ///
    /// # Errors
    /// 422 naming the field; a kind with nothing to change refuses its
    /// first field.
    fn plan_change(&self, patch: &Value) -> Result<Value, KindError> {
        let field = patch
            .as_object()
            .and_then(|m| m.keys().next().cloned())
            .unwrap_or_default();
        Err(KindError::invalid(
            field,
            "this robot has no option to change",
        ))
    }
    /// Puts options that [`plan_change`](Self::plan_change) gave in force,
    /// from the next trial on.
    ///
    /// # Errors
    /// As [`plan_change`](Self::plan_change).
    fn apply(&self, _options: &Value) -> Result<(), KindError> {
        Ok(())
    }
    /// Whether a trial may start now: the control rate a real robot runs
    /// at (its learner runs at it), none for a simulated one (the
    /// session's own).
    ///
    /// # Errors
    /// It cannot run one now (409: no driver, an arm that does not answer).
    fn ready(&self) -> Result<Option<f64>, KindError>;
    /// A trial's plan checked before it is stored (an arm that cannot
    /// reach the path where it is placed).
    ///
    /// # Errors
    /// 409 saying why.
    fn check_plan(&self, _plan: &TrialPlan, _axes: usize) -> Result<(), KindError> {
        Ok(())
    }
    /// The robot for one trial; dropping it gives it back.
    ///
    /// # Errors
    /// It cannot be lent now, or the scenario refuses it.
    fn lend(&self, lending: &Lending<'_>) -> Result<Box<dyn Robot + Send>, KindError>;
}

/// A robot to open, as the command line or a stored row says it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotRequest {
    /// Its kind's name.
    pub kind: String,
    /// Its options, unchecked.
    pub options: Value,
    /// `--robot` gave an address: robots of the kind are numbered
    /// (`bridge-1`), not named after it.
    pub numbered: bool,
}

/// The kinds a program knows.
#[derive(Clone, Default)]
pub struct Registry {
    kinds: Vec<Arc<dyn RobotKind>>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.names()).finish()
    }
}

impl Registry {
    /// No kinds yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// With `kind` too (a later one of the same name replaces it).
    #[must_use]
    pub fn with(mut self, kind: impl RobotKind + 'static) -> Self {
        self.kinds.retain(|k| k.name() != kind.name());
        self.kinds.push(Arc::new(kind));
        self
    }

    /// The kind named `name`.
    pub fn get(&self, name: &str) -> Option<&Arc<dyn RobotKind>> {
        self.kinds.iter().find(|k| k.name() == name)
    }

    /// The kind named `name`, or an error naming the kinds there are.
    ///
    /// # Errors
    /// No such kind (naming `field`).
    pub fn kind(&self, name: &str, field: &str) -> Result<&Arc<dyn RobotKind>, KindError> {
        self.get(name).ok_or_else(|| {
            KindError::invalid(
                field,
                format!("{name:?} is none of {}", self.names().join(", ")),
            )
        })
    }

    /// Every kind, in the order registered.
    pub fn kinds(&self) -> impl Iterator<Item = &Arc<dyn RobotKind>> {
        self.kinds.iter()
    }

    /// Every kind's name.
    pub fn names(&self) -> Vec<&'static str> {
        self.kinds.iter().map(|k| k.name()).collect()
    }

    /// Whether robots of kind `name` are simulated (an unknown kind is not).
    pub fn simulated(&self, name: &str) -> bool {
        self.get(name).is_some_and(|k| k.simulated())
    }

    /// [`RobotKind::check_scenario`] of kind `name` (none for an unknown
    /// kind: its trials are refused as it is).
    ///
    /// # Errors
    /// As [`RobotKind::check_scenario`].
    pub fn check_scenario(&self, name: &str, scenario: &Value) -> Result<(), KindError> {
        self.get(name)
            .map_or(Ok(()), |k| k.check_scenario(scenario))
    }

    /// A kind's safety limits (the collaborative ones for an unknown kind:
    /// a stored robot of a kind this program lacks).
    pub fn safety(&self, name: &str) -> SafetyConfig {
        self.get(name)
            .map_or_else(SafetyConfig::collaborative, |k| k.safety())
    }

    /// Parses `--robot`: `KIND` or `KIND:ADDRESS`.
    ///
    /// # Errors
    /// An unknown kind, an address where it takes none (or none where it
    /// needs one).
    pub fn parse_cli(&self, text: &str) -> Result<RobotRequest, String> {
        let (name, address) = match text.split_once(':') {
            Some((name, address)) => (name, Some(address)),
            None => (text, None),
        };
        let usage = || {
            let forms: Vec<String> = self
                .kinds
                .iter()
                .map(|k| match k.options_from_cli(None) {
                    Ok(_) => k.name().to_owned(),
                    Err(_) => format!("{}:ADDRESS", k.name()),
                })
                .collect();
            format!("{text:?} is none of {}", forms.join(", "))
        };
        let kind = self.get(name).ok_or_else(usage)?;
        if address.is_some_and(str::is_empty) {
            return Err(usage());
        }
        let options = kind.options_from_cli(address).map_err(|e| match e {
            KindError::Invalid { message, .. } => format!("{text:?}: {message}"),
            other => other.to_string(),
        })?;
        Ok(RobotRequest {
            kind: name.to_owned(),
            options,
            numbered: address.is_some(),
        })
    }
}

/// Options that are an object of the kind's own fields, read as `T`
/// (its `deny_unknown_fields` naming a stray field).
///
/// # Errors
/// 422 naming the field at fault, down to the leaf (`placement.translation_m`).
pub fn options_of<T: serde::de::DeserializeOwned>(options: &Value) -> Result<T, KindError> {
    if !options.is_object() {
        return Err(KindError::invalid("options", "must be an object"));
    }
    serde_path_to_error::deserialize(options).map_err(|e| {
        let message = e.inner().to_string();
        let mut field = e.path().to_string();
        if field == "." {
            field.clear();
        }
        // A missing field is reported at the object that lacks it: serde
        // names it in backquotes.
        if message.starts_with("missing field")
            && let Some(name) = message.split('`').nth(1)
        {
            field = if field.is_empty() {
                name.to_owned()
            } else {
                format!("{field}.{name}")
            };
        }
        if field.is_empty() {
            field = "options".into();
        }
        KindError::invalid(field, message)
    })
}

/// `--robot KIND:ADDRESS` for a kind reached at an address: its options
/// `{"address": ADDRESS}`; without one, refused with `usage`.
///
/// # Errors
/// No address.
pub fn address_options(address: Option<&str>, usage: &str) -> Result<Value, KindError> {
    match address {
        Some(a) => Ok(serde_json::json!({ "address": a })),
        None => Err(KindError::invalid("address", usage)),
    }
}

/// The JSON Schema of `T` (a kind's options), inlined.
pub fn schema_of<T: utoipa::ToSchema>() -> Value {
    serde_json::to_value(T::schema()).unwrap_or(Value::Null)
}

/// A hand pushing a simulated robot from outside (the operator's browser):
/// the latest push per axis, which lapses when not renewed.
#[derive(Debug, Default)]
pub struct HandInput {
    push: Mutex<Option<HandPush>>,
}

/// A push: the force per normal axis (N), on top of the environment or
/// instead of it, and when it was given.
#[derive(Debug, Clone, Copy)]
pub struct HandPush {
    pub force_n: [f64; MAX_AXES],
    pub replace: bool,
    at: Instant,
}

/// A push lapses this long after it was given.
pub const HAND_HOLD: Duration = Duration::from_millis(250);

impl HandInput {
    /// Pushes with `force_n` per axis (already checked and clamped by the
    /// caller), on top of the scenario's environment or instead of it.
    pub fn push(&self, force_n: [f64; MAX_AXES], replace: bool) {
        if let Ok(mut p) = self.push.lock() {
            *p = Some(HandPush {
                force_n,
                replace,
                at: Instant::now(),
            });
        }
    }

    /// The push in force now, if any.
    pub fn current(&self) -> Option<HandPush> {
        let p = (*self.push.lock().ok()?)?;
        (p.at.elapsed() <= HAND_HOLD).then_some(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_of_a_kind_is_said_with_its_article() {
        assert_eq!(a_robot_of("arm"), "an arm robot");
        assert_eq!(a_robot_of("sim"), "a sim robot");
        assert_eq!(a_robot_of("franka"), "a franka robot");
    }

    struct Plain;
    impl RobotKind for Plain {
        fn name(&self) -> &'static str {
            "plain"
        }
        fn summary(&self) -> &'static str {
            "A test kind."
        }
        fn options_schema(&self) -> Value {
            serde_json::json!({"type": "object"})
        }
        fn check_options(&self, options: &Value) -> Result<Value, KindError> {
            Ok(options.clone())
        }
        fn open(&self, _: &str, _: &Value, _: &OpenEnv) -> Result<Box<dyn RobotHandle>, KindError> {
            Err(KindError::Failed("not in a test".into()))
        }
    }

    #[test]
    fn the_command_line_names_a_kind_and_its_address() {
        let r = Registry::new().with(Plain);
        assert_eq!(
            r.parse_cli("plain").unwrap(),
            RobotRequest {
                kind: "plain".into(),
                options: serde_json::json!({}),
                numbered: false
            }
        );
        let e = r.parse_cli("plain:1.2.3.4:5").unwrap_err();
        assert!(e.contains("has no address"), "{e}");
        let e = r.parse_cli("other").unwrap_err();
        assert!(e.contains("none of plain"), "{e}");
        assert!(r.parse_cli("plain:").is_err());
        assert!(!r.simulated("plain") && r.names() == ["plain"]);
    }

    #[test]
    fn options_name_the_field_at_fault() {
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct O {
            address: String,
        }
        let e = options_of::<O>(&serde_json::json!({"adress": "x"})).unwrap_err();
        assert!(
            matches!(&e, KindError::Invalid { field, .. } if field == "adress"),
            "{e:?}"
        );
        let e = options_of::<O>(&serde_json::json!({})).unwrap_err();
        assert!(
            matches!(&e, KindError::Invalid { field, .. } if field == "address"),
            "{e:?}"
        );
        assert!(options_of::<O>(&serde_json::json!([])).is_err());
    }
}
