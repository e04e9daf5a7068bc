//! The arm: one thread that holds the FCI connection (and makes it again
//! when it is lost), runs each trial's torque loop, and between trials
//! reads the arm's state; it lends each trial a [`FrankaRobot`].

use std::sync::atomic::AtomicU32;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

use franka::{FrankaError, RealtimeConfig, RobotMode, RobotOptions, VersionPolicy};
use silc_robot::{Clock, MAX_AXES, RobotError, RobotInfo, RobotLimits, Workspace};

use crate::kinematics::{Joints, Kinematics};
use crate::link::{Command, Inner, Status};
use crate::motion::{Motion, Msg, Shared};
use crate::options::{FrankaOptions, parse_address};
use crate::robot::FrankaRobot;

/// A Franka arm on the network. Cheap to share; one trial at a time runs
/// on it ([`FrankaArm::robot`]).
#[derive(Clone)]
pub struct FrankaArm {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for FrankaArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrankaArm")
            .field("address", &self.inner.address)
            .finish_non_exhaustive()
    }
}

/// States the trial's runner may fall behind by before they are dropped.
const STATE_QUEUE: usize = 256;

impl FrankaArm {
    /// Starts the arm's thread, which connects to `address` (`HOST[:PORT]`)
    /// and keeps trying every second until it can.
    ///
    /// # Errors
    /// A bad address or option; no thread.
    pub fn open(address: &str, options: FrankaOptions) -> Result<Self, RobotError> {
        let address = parse_address(address).map_err(|m| RobotError::invalid("address", m))?;
        options.validate()?;
        let (cmd_tx, cmd_rx) = mpsc::channel();
        let (msg_tx, msg_rx) = mpsc::sync_channel(STATE_QUEUE);
        let driving = Mutex::new(crate::Driving {
            placement: options.placement,
            force_deadband_n: options.force_deadband_n,
        });
        let inner = Arc::new(Inner {
            address,
            options,
            driving,
            status: Mutex::new(Status::default()),
            commands: Mutex::new(cmd_tx),
            messages: Mutex::new(Some(msg_rx)),
            shared: Arc::new(Shared::default()),
            motions: AtomicU32::new(0),
        });
        let weak = Arc::downgrade(&inner);
        std::thread::Builder::new()
            .name("silc-franka".into())
            .spawn(move || arm_thread(&weak, &cmd_rx, &msg_tx))
            .map_err(|e| RobotError::Fault(format!("no thread for the arm: {e}")))?;
        Ok(Self { inner })
    }

    pub fn address(&self) -> &str {
        &self.inner.address
    }

    pub fn options(&self) -> &FrankaOptions {
        &self.inner.options
    }

    /// Where paths lie and how forces are read now.
    pub fn driving(&self) -> crate::Driving {
        *self.inner.driving.lock().expect("arm driving")
    }

    /// Places paths elsewhere or reads forces otherwise from the next trial
    /// on, the arm staying connected.
    ///
    /// # Errors
    /// A placement or dead band out of range, named (nothing changes).
    pub fn set_driving(&self, driving: crate::Driving) -> Result<(), RobotError> {
        self.check_driving(driving)?;
        *self.inner.driving.lock().expect("arm driving") = driving;
        Ok(())
    }

    /// Whether [`FrankaArm::set_driving`] would take `driving`.
    ///
    /// # Errors
    /// A placement or dead band out of range, named.
    pub fn check_driving(&self, driving: crate::Driving) -> Result<(), RobotError> {
        FrankaOptions {
            placement: driving.placement,
            force_deadband_n: driving.force_deadband_n,
            ..self.inner.options.clone()
        }
        .validate()
    }

    /// Whether the FCI connection is up.
    pub fn connected(&self) -> bool {
        self.inner.status.lock().expect("arm status").connected
    }

    /// Why the arm is not connected, or what last went wrong.
    pub fn last_error(&self) -> Option<String> {
        self.inner
            .status
            .lock()
            .expect("arm status")
            .last_error
            .clone()
    }

    /// The arm's mode as it last reported it (`Idle`, `Move`, `Reflex`, …).
    pub fn mode(&self) -> Option<String> {
        self.inner.status.lock().expect("arm status").mode.clone()
    }

    /// The joint angles as last read.
    pub fn joints(&self) -> Option<Joints> {
        self.inner.status.lock().expect("arm status").q
    }

    /// Waits until the arm is connected.
    ///
    /// # Errors
    /// Not within `timeout`: why not.
    pub fn wait_connected(&self, timeout: Duration) -> Result<(), RobotError> {
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            if self.connected() {
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Err(RobotError::LinkLost(format!(
            "no connection to the arm at {}: {}",
            self.inner.address,
            self.last_error().unwrap_or_else(|| "no answer".into())
        )))
    }

    /// Stops the arm's trial where it is, whatever it is doing: on its way
    /// to the start pose too, where the trial's runner has no say yet (the
    /// operator's stop). The arm holds.
    pub fn request_stop(&self) {
        self.inner.shared.request_hold();
    }

    /// Whether the arm can take `plan` for a robot of `axes` normal axes
    /// (connected, its model loaded, the path within reach from the start
    /// pose on, as the trial's start checks it), before anything is lent
    /// or moves.
    ///
    /// # Errors
    /// As [`FrankaRobot`]'s start would refuse it: `path` out of reach
    /// (the point, how far short), the link.
    pub fn check_start(&self, plan: &silc_robot::TrialPlan, axes: usize) -> Result<(), RobotError> {
        let (path, _) = plan.path_and_impedance(axes)?;
        crate::robot::start_of(&self.inner, plan, path).map(|_| ())
    }

    /// A robot for one trial with `axes` normal axes.
    ///
    /// # Errors
    /// Another trial has the arm now.
    pub fn robot(&self, name: &str, axes: usize) -> Result<FrankaRobot, RobotError> {
        if !(1..=MAX_AXES).contains(&axes) {
            return Err(RobotError::invalid("axes", "1 or 2 normal axes"));
        }
        let rx = self
            .inner
            .messages
            .lock()
            .expect("arm messages")
            .take()
            .ok_or_else(|| RobotError::invalid("robot", "a trial runs on this arm"))?;
        let f = self.inner.options.reflex_force_n;
        Ok(FrankaRobot {
            arm: Arc::clone(&self.inner),
            rx: Some(rx),
            motion: 0,
            silent: false,
            info: RobotInfo {
                name: name.to_owned(),
                kind: "franka".into(),
                axes,
                rate_hz: 1000.0,
                limits: RobotLimits {
                    max_force_n: f[0].min(f[1]).min(f[2]),
                    // The FR3's Cartesian limit is 3 m/s; a taught path
                    // has no business near it.
                    max_speed_m_s: 1.0,
                    // In path coordinates, which the arm does not know
                    // before the path is placed: the placement's 10 m
                    // bound. Its reach is checked on the placed path, joint
                    // by joint, when a trial starts.
                    workspace: Workspace {
                        min_m: [-10.0; 3],
                        max_m: [10.0; 3],
                    },
                },
                clock: Clock::Robot,
                simulated: false,
            },
        })
    }
}

fn map_error(address: &str, e: FrankaError) -> RobotError {
    match e {
        FrankaError::Network(m) => RobotError::LinkLost(format!("the arm at {address}: {m}")),
        FrankaError::Control(c) => RobotError::Fault(format!(
            "the arm stopped: {}",
            c.message.lines().next().unwrap_or("").trim()
        )),
        other => RobotError::Fault(format!("the arm: {other}")),
    }
}

/// Why the arm at `address` cannot be reached, in an operator's words
/// first: a refused connection is as likely a wrong address or an arm
/// that is off (or a simulator not started) as FCI not active, which is
/// all libfranka's text says.
fn connect_error(address: &str, e: &FrankaError) -> String {
    match e {
        FrankaError::Network(m) if m.contains("refused") => format!(
            "nothing accepts a connection at {address}: is the arm on, is this its control \
             unit's address, is FCI active in Desk? ({m})"
        ),
        FrankaError::Network(m) if m.contains("timeout") => format!(
            "no answer from {address} within 1 s: is the workstation on the arm's network \
             (a cable to the control unit, an address on its subnet)? ({m})"
        ),
        other => other.to_string(),
    }
}

fn is_network(e: &FrankaError) -> bool {
    matches!(e, FrankaError::Network(_))
}

fn set_status(weak: &Weak<Inner>, f: impl FnOnce(&mut Status)) -> bool {
    match weak.upgrade() {
        Some(inner) => {
            f(&mut inner.status.lock().expect("arm status"));
            true
        }
        None => false,
    }
}

/// The arm's thread: connects, serves trials, reconnects; ends when the
/// arm's last handle is gone.
fn arm_thread(weak: &Weak<Inner>, commands: &Receiver<Command>, out: &SyncSender<Msg>) {
    // The torque loop runs on this thread: real-time priority where the
    // system grants it (libfranka asks for SCHED_FIFO too).
    if let Err(e) = silc_robot::realtime::promote_current_thread(80) {
        tracing::debug!("the arm's control thread keeps normal priority: {e}");
    }
    let Some((address, options, shared)) = weak
        .upgrade()
        .map(|i| (i.address.clone(), i.options.clone(), Arc::clone(&i.shared)))
    else {
        return;
    };
    loop {
        let robot = match connect(&address, &options) {
            Ok(r) => r,
            Err(e) => {
                let reason = connect_error(&address, &e);
                if !set_status(weak, |s| {
                    s.connected = false;
                    s.last_error = Some(reason.clone());
                }) {
                    return;
                }
                // Refuse what comes meanwhile, and try again in a second.
                match commands.recv_timeout(Duration::from_secs(1)) {
                    Ok(Command::Start(setup)) => {
                        let _ = out.try_send(Msg::Failed {
                            motion: setup.motion,
                            error: RobotError::LinkLost(format!(
                                "no connection to the arm at {address}: {reason}"
                            )),
                        });
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => return,
                }
                continue;
            }
        };
        tracing::info!(%address, "connected to the arm");
        if !serve(weak, &robot, &address, commands, out, &shared) {
            return;
        }
    }
}

fn connect(
    address: &str,
    options: &FrankaOptions,
) -> Result<(franka::Robot, Kinematics, franka::RobotState), FrankaError> {
    let realtime = if options.realtime {
        RealtimeConfig::Enforce
    } else {
        RealtimeConfig::Ignore
    };
    let robot = franka::Robot::with_options(
        address,
        RobotOptions::new(realtime).with_version(VersionPolicy::Auto),
    )?;
    robot.set_collision_behavior_simple(
        options.contact_torque_nm,
        options.reflex_torque_nm,
        options.contact_force_n,
        options.reflex_force_n,
    )?;
    let model = Arc::new(robot.load_model()?);
    let state = robot.read_once()?;
    let kinematics = Kinematics::new(model, robot.fci_version(), state.F_T_EE, state.EE_T_K);
    Ok((robot, kinematics, state))
}

/// Serves trials on a connected arm; `false` when the arm's handles are
/// all gone, `true` when the connection is lost (to make it again).
fn serve(
    weak: &Weak<Inner>,
    (robot, kinematics, state): &(franka::Robot, Kinematics, franka::RobotState),
    address: &str,
    commands: &Receiver<Command>,
    out: &SyncSender<Msg>,
    shared: &Arc<Shared>,
) -> bool {
    let record = |state: &franka::RobotState| {
        set_status(weak, |s| {
            s.connected = true;
            s.last_error = None;
            s.kinematics = Some(kinematics.clone());
            s.q = Some(state.q);
            s.mode = Some(format!("{:?}", state.robot_mode));
        })
    };
    if !record(state) {
        return false;
    }
    let mut mode = state.robot_mode;
    loop {
        match commands.recv_timeout(Duration::from_millis(200)) {
            Ok(Command::Start(setup)) => {
                let motion = setup.motion;
                if mode == RobotMode::Reflex {
                    tracing::info!("the arm is in a reflex: recovering before the trial");
                    if let Err(e) = robot.automatic_error_recovery() {
                        let _ = out.try_send(Msg::Failed {
                            motion,
                            error: map_error(address, e),
                        });
                        continue;
                    }
                }
                set_status(weak, |s| s.mode = Some("Move".into()));
                let mut callback =
                    Motion::new(*setup, kinematics.clone(), Arc::clone(shared), out.clone());
                // franka-rs's limiter and low-pass both difference against
                // the tau_J_d the arm reports (franka-sim reports zero: they
                // would clip every command to 1 N·m); the callback limits
                // the rate itself, against what it sent.
                let result = robot.control_torques(
                    |state, period| callback.step(state, period.as_secs_f64()),
                    false,
                    franka::MAX_CUTOFF_FREQUENCY,
                );
                drop(callback);
                let lost = match result {
                    Ok(()) => false,
                    Err(e) => {
                        let lost = is_network(&e);
                        let error = map_error(address, e);
                        tracing::warn!("the arm's motion ended: {error}");
                        set_status(weak, |s| s.last_error = Some(error.to_string()));
                        let _ = out.try_send(Msg::Failed { motion, error });
                        lost
                    }
                };
                let _ = out.try_send(Msg::Finished { motion });
                if lost {
                    set_status(weak, |s| s.connected = false);
                    return true;
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return false,
        }
        match robot.read_once() {
            Ok(state) => {
                mode = state.robot_mode;
                if !record(&state) {
                    return false;
                }
            }
            Err(e) => {
                let lost = is_network(&e);
                let reason = map_error(address, e).to_string();
                set_status(weak, |s| {
                    s.connected = !lost;
                    s.last_error = Some(reason);
                });
                if lost {
                    return true;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use silc_robot::{Robot, TrialPlan};

    #[test]
    fn an_arm_that_does_not_answer_says_so() {
        // Nothing listens on this port: the thread keeps trying and says why.
        let arm = FrankaArm::open("127.0.0.1:1", FrankaOptions::default()).unwrap();
        let e = arm.wait_connected(Duration::from_millis(1500)).unwrap_err();
        assert!(matches!(e, RobotError::LinkLost(_)), "{e}");
        assert!(!arm.connected());
        // In an operator's words first, libfranka's after.
        let why = arm.last_error().unwrap();
        assert!(
            why.starts_with("nothing accepts a connection at 127.0.0.1:1: is the arm on")
                && why.contains("libfranka: Connection to FCI refused"),
            "{why}"
        );
        let mut robot = arm.robot("franka", 1).unwrap();
        // One trial at a time.
        assert!(arm.robot("franka", 1).is_err());
        let plan = TrialPlan {
            trial: 1,
            path: silc_learner::PathSpec::line(&[0.5, 0.0], &[0.9, 0.0]),
            start_offsets: [0.0; 2],
            speed_m_s: Some(0.1),
            impedance: Some(silc_learner::Impedance::PAPER_TEACHING),
        };
        let e = robot.start_trial(&plan).unwrap_err();
        assert!(matches!(e, RobotError::LinkLost(_)), "{e}");
        drop(robot);
        assert!(arm.robot("franka", 1).is_ok());
    }
}
