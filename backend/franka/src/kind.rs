//! The `franka` kind as the registry knows it: an arm at its FCI address,
//! checked (one registration per arm, whatever name its host goes by),
//! connected to from its registration on, its placement and force dead
//! band changed between trials.

use std::net::{SocketAddr, ToSocketAddrs};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use silc_robot::kind::{address_options, options_of, schema_of};
use silc_robot::{
    KindError, Lending, Link, LinkState, OpenEnv, Robot, RobotError, RobotHandle, RobotKind,
    TrialPlan,
};

use crate::{Driving, FrankaArm, FrankaOptions, Placement, parse_address};

/// A Franka arm's options (`POST /robots`, stored with it).
#[derive(Debug, Clone, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FrankaRegistration {
    /// The arm's FCI address, `HOST` or `HOST:PORT` (port 1337 when none
    /// is given).
    #[schema(min_length = 1, max_length = 255, pattern = r"^[^\s/]+$")]
    pub address: String,
    /// Where session paths lie in the arm's base frame; default: each path
    /// centred in front of the arm, its normal up.
    #[serde(default)]
    #[schema(inline)]
    pub placement: Option<Placement>,
    /// Forces within this of zero count as none (N, 0 to 20; default 0.3):
    /// the arm's estimate is noisy.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 20)]
    pub force_deadband_n: Option<f64>,
}

/// What `PATCH /robots/{id}` changes of an arm, from its next trial on: a
/// field left out stays; `"placement": null` centres each path again.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FrankaPatch {
    /// The path frame in the arm's base frame; null: each path centred in
    /// front of the arm, its normal up.
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<Placement>, nullable, inline)]
    pub placement: Option<Option<Placement>>,
    /// Forces within this of zero count as none (N, 0 to 20).
    #[schema(minimum = 0, maximum = 20)]
    pub force_deadband_n: Option<f64>,
}

/// A field that is there (`null` included) as `Some`, one left out as `None`.
fn present<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    T::deserialize(d).map(Some)
}

/// The `franka` kind, with how arms registered without options of their
/// own are driven (the command line's `--franka-…` flags).
#[derive(Debug, Clone, Default)]
pub struct FrankaKind {
    pub defaults: FrankaOptions,
}

impl FrankaKind {
    /// Its arms driven by `defaults` where their options do not say.
    pub fn new(defaults: FrankaOptions) -> Self {
        Self { defaults }
    }

    fn options(&self, r: &FrankaRegistration) -> FrankaOptions {
        FrankaOptions {
            placement: r.placement,
            force_deadband_n: r.force_deadband_n.unwrap_or(self.defaults.force_deadband_n),
            ..self.defaults.clone()
        }
    }
}

impl RobotKind for FrankaKind {
    fn name(&self) -> &'static str {
        "franka"
    }
    fn summary(&self) -> &'static str {
        "A Franka arm (FR3, FER) over its own protocol, FCI: the server connects to it (and again whenever the connection is lost)."
    }
    /// Not yet: the arm reaches a surface task's start stiffly, inside the
    /// surface (docs/src/franka.md).
    fn surface_tasks(&self) -> bool {
        false
    }
    fn options_schema(&self) -> Value {
        schema_of::<FrankaRegistration>()
    }
    fn patch_schema(&self) -> Option<Value> {
        Some(schema_of::<FrankaPatch>())
    }
    fn options_from_cli(&self, address: Option<&str>) -> Result<Value, KindError> {
        address_options(
            address,
            "an arm is reached at its FCI address: franka:HOST[:PORT]",
        )
    }
    fn check_options(&self, options: &Value) -> Result<Value, KindError> {
        let mut r: FrankaRegistration = options_of(options)?;
        r.address = parse_address(&r.address).map_err(|m| KindError::invalid("address", m))?;
        resolve(&r.address)?;
        let options = self.options(&r);
        options.validate()?;
        r.force_deadband_n = Some(options.force_deadband_n);
        Ok(serde_json::to_value(r).unwrap_or(Value::Null))
    }
    /// The same arm by another name (`localhost` and `127.0.0.1`):
    /// compared where they lead.
    fn same_device(&self, a: &str, b: &str) -> bool {
        a == b
            || match (resolve(a), resolve(b)) {
                (Ok(ours), Ok(theirs)) => same_arm(&ours, &theirs),
                _ => false,
            }
    }
    fn connect_timeout(&self) -> Option<Duration> {
        Some(Duration::from_secs(30))
    }
    fn open(
        &self,
        _: &str,
        options: &Value,
        _: &OpenEnv,
    ) -> Result<Box<dyn RobotHandle>, KindError> {
        let r: FrankaRegistration = options_of(options)?;
        let arm = FrankaArm::open(&r.address, self.options(&r))?;
        Ok(Box::new(FrankaHandle { arm }))
    }
}

/// An arm registered: its connection, kept by a thread of its own.
struct FrankaHandle {
    arm: FrankaArm,
}

impl FrankaHandle {
    fn registration(&self, d: Driving) -> Value {
        serde_json::to_value(FrankaRegistration {
            address: self.arm.address().to_owned(),
            placement: d.placement,
            force_deadband_n: Some(d.force_deadband_n),
        })
        .unwrap_or(Value::Null)
    }
}

impl RobotHandle for FrankaHandle {
    fn address(&self) -> Option<String> {
        Some(self.arm.address().to_owned())
    }
    fn options(&self) -> Value {
        self.registration(self.arm.driving())
    }
    fn connected(&self) -> bool {
        self.arm.connected()
    }
    fn status(&self) -> Option<String> {
        if self.arm.connected() {
            self.arm.mode()
        } else {
            self.arm.last_error()
        }
    }
    fn link(&self) -> Link {
        arm_link(self.arm.address(), self.arm.connected(), self.status())
    }
    fn waiting(&self) -> Option<String> {
        Some(format!("connecting to the arm at {}", self.arm.address()))
    }
    fn request_stop(&self) {
        self.arm.request_stop();
    }
    fn plan_change(&self, patch: &Value) -> Result<Value, KindError> {
        let p: FrankaPatch = options_of(patch)?;
        let now = self.arm.driving();
        let next = Driving {
            placement: p.placement.unwrap_or(now.placement),
            force_deadband_n: p.force_deadband_n.unwrap_or(now.force_deadband_n),
        };
        self.arm.check_driving(next)?;
        Ok(self.registration(next))
    }
    fn apply(&self, options: &Value) -> Result<(), KindError> {
        let r: FrankaRegistration = options_of(options)?;
        let now = self.arm.driving();
        self.arm.set_driving(Driving {
            placement: r.placement,
            force_deadband_n: r.force_deadband_n.unwrap_or(now.force_deadband_n),
        })?;
        Ok(())
    }
    fn ready(&self) -> Result<Option<f64>, KindError> {
        if !self.arm.connected() {
            return Err(KindError::Refused(format!(
                "the arm at {} does not answer: {}",
                self.arm.address(),
                self.arm
                    .last_error()
                    .unwrap_or_else(|| "not connected yet".into())
            )));
        }
        // The arm's control loop runs at 1 kHz: its learner too.
        Ok(Some(1000.0))
    }
    /// An arm that cannot reach the path refuses it now, before a trial is
    /// stored (its start would refuse it the same way, nothing moved).
    fn check_plan(&self, plan: &TrialPlan, axes: usize) -> Result<(), KindError> {
        self.arm.check_start(plan, axes).map_err(|e| match e {
            RobotError::Invalid { message, .. } => KindError::Refused(format!(
                "the arm cannot take this session's path where it is placed: {message}"
            )),
            other => KindError::Refused(other.to_string()),
        })
    }
    fn lend(&self, lending: &Lending<'_>) -> Result<Box<dyn Robot + Send>, KindError> {
        let robot = self
            .arm
            .robot(&format!("franka at {}", self.arm.address()), lending.axes)
            .map_err(|e| KindError::Refused(e.to_string()))?;
        Ok(Box::new(robot))
    }
}

/// An arm's link as the operator reads it: answering (its mode), stopped
/// in a reflex (the next trial recovers it), or not answering (why).
fn arm_link(at: &str, connected: bool, status: Option<String>) -> Link {
    if connected && status.as_deref() == Some("Reflex") {
        return Link {
            text: "arm in a reflex".into(),
            state: LinkState::Warning,
            title: format!(
                "The Franka arm at {at} stopped in a reflex (a contact above its thresholds); the next trial recovers it first"
            ),
        };
    }
    if connected {
        let mode = status.map(|m| format!(" (mode {m})")).unwrap_or_default();
        return Link {
            text: "arm connected".into(),
            state: LinkState::Connected,
            title: format!("The Franka arm at {at} answers{mode}"),
        };
    }
    let why = status
        .map(|s| format!(": {}", s.trim_end_matches('.')))
        .unwrap_or_default();
    Link {
        text: "arm not answering".into(),
        state: LinkState::Disconnected,
        title: format!(
            "The Franka arm at {at} does not answer{why}. silc tries again every second."
        ),
    }
}

/// How long an arm's host name may take to resolve.
const RESOLVE_TIMEOUT: Duration = Duration::from_secs(3);

/// Where an arm's `HOST:PORT` leads (the host name looked up, within
/// [`RESOLVE_TIMEOUT`]).
///
/// # Errors
/// It does not resolve, or not in time (naming `address`).
fn resolve(address: &str) -> Result<Vec<SocketAddr>, KindError> {
    let (tx, rx) = std::sync::mpsc::channel();
    let host = address.to_owned();
    // The system's resolver has no timeout of its own: it runs aside, and
    // a late answer is dropped.
    std::thread::Builder::new()
        .name("silc-resolve".into())
        .spawn(move || {
            let _ = tx.send(host.to_socket_addrs().map(Iterator::collect::<Vec<_>>));
        })
        .map_err(|e| KindError::Failed(e.to_string()))?;
    match rx.recv_timeout(RESOLVE_TIMEOUT) {
        Ok(Ok(found)) => Ok(found),
        Ok(Err(e)) => Err(KindError::invalid(
            "address",
            format!("{address} does not resolve: {e}"),
        )),
        Err(_) => Err(KindError::invalid(
            "address",
            format!(
                "{address} did not resolve within {} s",
                RESOLVE_TIMEOUT.as_secs()
            ),
        )),
    }
}

/// Whether two arms' resolved addresses lead to one arm: an address in
/// common, or this machine's loopback at one port (`127.0.0.1`, `[::1]`,
/// `127.0.0.2`: a simulator; a real arm is never on loopback).
fn same_arm(ours: &[SocketAddr], theirs: &[SocketAddr]) -> bool {
    ours.iter().any(|a| {
        theirs.iter().any(|b| {
            a == b || (a.ip().is_loopback() && b.ip().is_loopback() && a.port() == b.port())
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_link_says_how_the_arm_answers() {
        let idle = arm_link("172.16.0.2:1337", true, Some("Idle".into()));
        assert_eq!(
            (idle.text.as_str(), idle.state),
            ("arm connected", LinkState::Connected)
        );
        assert!(idle.title.contains("172.16.0.2:1337") && idle.title.contains("mode Idle"));
        let reflex = arm_link("a:1", true, Some("Reflex".into()));
        assert_eq!(reflex.state, LinkState::Warning);
        assert!(reflex.title.contains("the next trial recovers it"));
        let lost = arm_link(
            "a:1",
            false,
            Some("the arm at a:1: UDP receive: Timeout.".into()),
        );
        assert_eq!(
            (lost.text.as_str(), lost.state),
            ("arm not answering", LinkState::Disconnected)
        );
        assert!(
            lost.title.contains("UDP receive: Timeout. silc"),
            "{}",
            lost.title
        );
    }

    #[test]
    fn arms_on_loopback_at_one_port_are_one_arm() {
        let at = |s: &str| s.parse::<SocketAddr>().unwrap();
        assert!(same_arm(&[at("127.0.0.1:1")], &[at("[::1]:1")]));
        assert!(!same_arm(&[at("127.0.0.1:1")], &[at("127.0.0.1:2")]));
        assert!(same_arm(&[at("10.0.0.2:1337")], &[at("10.0.0.2:1337")]));
        assert!(!same_arm(&[at("10.0.0.2:1337")], &[at("10.0.0.3:1337")]));
    }

    #[test]
    fn options_are_checked_and_completed() {
        let kind = FrankaKind::default();
        let o = kind
            .check_options(&serde_json::json!({"address": "127.0.0.1"}))
            .unwrap();
        assert_eq!(o["address"], "127.0.0.1:1337");
        assert_eq!(o["force_deadband_n"], kind.defaults.force_deadband_n);
        for (options, field) in [
            (serde_json::json!({"address": "http://a"}), "address"),
            (
                serde_json::json!({"address": "127.0.0.1", "force_deadband_n": -1}),
                "force_deadband_n",
            ),
            (
                serde_json::json!({"address": "127.0.0.1", "placement": {"translation_m": [0, 0]}}),
                "placement.translation_m",
            ),
            (serde_json::json!({"adress": "127.0.0.1"}), "adress"),
        ] {
            match kind.check_options(&options) {
                Err(KindError::Invalid { field: f, .. }) => assert_eq!(f, field, "{options}"),
                other => panic!("{options}: {other:?}"),
            }
        }
    }
}
