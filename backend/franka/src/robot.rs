//! One trial's [`Robot`] on a Franka arm: the plan checked and placed, the
//! arm's thread told to run it, its states read and references written.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use nalgebra::Matrix3;
use silc_robot::{Robot, RobotError, RobotInfo, State, TrialPlan};

use crate::kinematics::{Kinematics, READY};
use crate::link::{Command, Inner};
use crate::motion::{Msg, Setup};
use crate::placement::{PlacedPath, Placement};

/// How long the runner waits for the arm's next state before it calls the
/// link lost (the arm sends one every millisecond).
pub const LINK_TIMEOUT: Duration = Duration::from_millis(100);

/// How long the arm may take to reach the start pose and rest there.
pub const READY_TIMEOUT: Duration = Duration::from_secs(60);

/// One trial's robot on a Franka arm (its [`FrankaArm`] lends it).
pub struct FrankaRobot {
    pub(crate) arm: Arc<Inner>,
    pub(crate) rx: Option<Receiver<Msg>>,
    pub(crate) motion: u32,
    pub(crate) info: RobotInfo,
    /// This trial's states stopped coming: its end does not wait for the
    /// arm's (franka-rs finds the link dead only after its own 1 s).
    pub(crate) silent: bool,
}

impl Drop for FrankaRobot {
    fn drop(&mut self) {
        if let Some(rx) = self.rx.take() {
            *self.arm.messages.lock().expect("arm messages") = Some(rx);
        }
    }
}

impl std::fmt::Debug for FrankaRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrankaRobot")
            .field("address", &self.arm.address)
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

impl FrankaRobot {
    fn rx(&self) -> &Receiver<Msg> {
        self.rx.as_ref().expect("the receiver is held until drop")
    }

    /// The next message of this trial's motion before `deadline`.
    fn next(&self, deadline: Instant) -> Option<Msg> {
        loop {
            let wait = deadline.saturating_duration_since(Instant::now());
            match self.rx().recv_timeout(wait) {
                Ok(msg) => {
                    let motion = match &msg {
                        Msg::Reached { motion, .. }
                        | Msg::State { motion, .. }
                        | Msg::Failed { motion, .. }
                        | Msg::Finished { motion } => *motion,
                    };
                    if motion == self.motion {
                        return Some(msg);
                    }
                }
                Err(_) => return None,
            }
        }
    }

    /// The tool's orientation in every trial: as at the arm's ready pose
    /// (pointing down).
    fn tool_rotation(kinematics: &Kinematics) -> Matrix3<f64> {
        kinematics.pose(&READY).rotation
    }
}

impl Robot for FrankaRobot {
    fn info(&self) -> &RobotInfo {
        &self.info
    }

    fn start_trial(&mut self, plan: &TrialPlan) -> Result<(), RobotError> {
        let (path, impedance) = plan.path_and_impedance(self.info.axes)?;
        if let Some(v) = plan.speed_m_s
            && !(v.is_finite() && v > 0.0 && v <= self.info.limits.max_speed_m_s)
        {
            return Err(RobotError::invalid(
                "speed_m_s",
                format!(
                    "must be > 0 and at most {} m/s on the arm",
                    self.info.limits.max_speed_m_s
                ),
            ));
        }
        if plan.start_offsets.iter().any(|o| !o.is_finite()) {
            return Err(RobotError::invalid("start_offsets", "must be finite"));
        }
        let (placed, rotation, q_start) = start_of(&self.arm, plan, path)?;
        let axes = self.info.axes;
        self.motion = self.arm.motions.fetch_add(1, Ordering::SeqCst) + 1;
        let options = &self.arm.options;
        let driving = *self.arm.driving.lock().expect("arm driving");
        let setup = Setup {
            motion: self.motion,
            path: placed,
            axes,
            start_offsets: plan.start_offsets,
            speed_m_s: plan.speed_m_s,
            impedance,
            rotation,
            q_start,
            force_deadband_n: driving.force_deadband_n,
            gains: options.gains,
            approach_rad_s: options.approach_rad_s,
        };
        self.arm.shared.reset(&plan.start_offsets);
        self.silent = false;
        // What an earlier trial left behind is not this one's.
        while self.rx().try_recv().is_ok() {}
        self.arm
            .commands
            .lock()
            .expect("arm commands")
            .send(Command::Start(Box::new(setup)))
            .map_err(|_| RobotError::LinkLost("the arm's thread is gone".into()))?;
        match self.next(Instant::now() + READY_TIMEOUT) {
            Some(Msg::Reached { bias_n, .. }) => {
                tracing::debug!(?bias_n, "the arm rests at the start pose");
                Ok(())
            }
            Some(Msg::Failed { error, .. }) => Err(error),
            Some(Msg::Finished { .. }) => Err(RobotError::Fault(
                "the arm's motion ended before the start pose".into(),
            )),
            Some(Msg::State { .. }) | None => {
                self.arm.shared.request_end();
                Err(RobotError::LinkLost(format!(
                    "the arm did not reach the start pose within {} s",
                    READY_TIMEOUT.as_secs()
                )))
            }
        }
    }

    fn read_state(&mut self, state: &mut State) -> Result<(), RobotError> {
        match self.next(Instant::now() + LINK_TIMEOUT) {
            Some(Msg::State { state: s, .. }) => {
                *state = s;
                Ok(())
            }
            Some(Msg::Failed { error, .. }) => Err(error),
            Some(Msg::Finished { .. }) => Err(RobotError::Fault("the arm's motion ended".into())),
            Some(Msg::Reached { .. }) => Err(RobotError::Protocol("the arm started twice".into())),
            None => {
                self.silent = true;
                Err(RobotError::LinkLost(format!(
                    "no state from the arm for {} ms",
                    LINK_TIMEOUT.as_millis()
                )))
            }
        }
    }

    fn send_reference(&mut self, reference: &mut [f64]) -> Result<(), RobotError> {
        if reference.len() != self.info.axes || reference.iter().any(|r| !r.is_finite()) {
            return Err(RobotError::invalid(
                "reference",
                format!("needs {} finite offsets", self.info.axes),
            ));
        }
        self.arm.shared.set_reference(reference);
        Ok(())
    }

    fn hold(&mut self) -> Result<(), RobotError> {
        self.arm.shared.request_hold();
        Ok(())
    }

    fn end_trial(&mut self, _completed: bool) -> Result<(), RobotError> {
        self.arm.shared.request_end();
        let dropped = self.arm.shared.dropped.load(Ordering::Relaxed);
        if dropped > 0 {
            tracing::warn!(
                "{dropped} of the arm's states found the queue to the learner full and were dropped"
            );
        }
        // The motion ends at the arm's next cycle; wait for it so that the
        // next trial finds the arm free (a silent arm's ends when franka-rs
        // gives the link up; the next start waits for its reconnection).
        if self.silent {
            return Ok(());
        }
        let until = Instant::now() + Duration::from_secs(3);
        loop {
            match self.next(until) {
                Some(Msg::Finished { .. }) | None => return Ok(()),
                Some(_) => {}
            }
        }
    }
}

/// Where `plan`'s trial starts on the arm: its path placed in the base
/// frame, the tool's orientation, and the joints at the start pose.
///
/// # Errors
/// The arm is not connected or its model not loaded (link lost), or it
/// cannot reach the path (`path`, with the point and how far short).
pub(crate) fn start_of(
    arm: &Inner,
    plan: &TrialPlan,
    path: silc_learner::NominalPath,
) -> Result<(PlacedPath, Matrix3<f64>, [f64; 7]), RobotError> {
    let kinematics = {
        let status = arm.status.lock().expect("arm status");
        if !status.connected {
            return Err(RobotError::LinkLost(format!(
                "no connection to the arm at {}: {}",
                arm.address,
                status
                    .last_error
                    .clone()
                    .unwrap_or_else(|| "not yet".into())
            )));
        }
        status
            .kinematics
            .clone()
            .ok_or_else(|| RobotError::LinkLost("the arm's model is not loaded yet".into()))?
    };
    let placement = arm
        .driving
        .lock()
        .expect("arm driving")
        .placement
        .unwrap_or_else(|| Placement::centred(&path));
    let axes = path.normal_axes();
    let placed = PlacedPath::new(path, &placement);
    let rotation = FrankaRobot::tool_rotation(&kinematics);
    let q_start = kinematics
        .check_reach(
            &placed,
            &plan.start_offsets[..axes],
            &rotation,
            &READY,
            0.01,
        )
        .map_err(|m| RobotError::invalid("path", m))?;
    Ok((placed, rotation, q_start))
}
