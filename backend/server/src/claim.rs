//! A robot claimed for one trial: the claim is taken before anything of
//! the trial is stored, and let go when the trial's pipeline has joined
//! every stage (or the start failed), whatever way it ends.

use std::sync::Arc;

use crate::error::ApiError;
use crate::state::{AppState, Running};

/// A robot claimed for one trial: while it lives, the robot answers 409 to
/// any other start. Dropping it releases the robot, whatever way the start
/// or the trial ends (an error, a failed thread spawn, the writer's end).
pub struct RobotClaim {
    state: Arc<AppState>,
    robot_id: i64,
}

impl RobotClaim {
    /// Claims `robot_id` for a trial of `session_id`.
    ///
    /// # Errors
    /// 409 when a trial is already running on the robot: `trial_running`
    /// where it is of the same session, `robot_busy` where of another.
    pub fn take(state: &Arc<AppState>, robot_id: i64, running: Running) -> Result<Self, ApiError> {
        let mut all = state.running.lock().expect("running lock");
        if let Some(other) = all.get(&robot_id) {
            return Err(if other.session_id == running.session_id {
                ApiError::conflict(
                    "trial_running",
                    "a trial of this session is running: stop it, or wait for its end",
                )
            } else {
                ApiError::conflict(
                    "robot_busy",
                    format!(
                        "the robot runs a trial of session {}: stop it, or wait for its end",
                        other.session_id
                    ),
                )
            });
        }
        all.insert(robot_id, running);
        Ok(Self {
            state: Arc::clone(state),
            robot_id,
        })
    }

    /// Records the trial's number once its row exists, and tells every
    /// live client that the robot runs it.
    pub(crate) fn set_trial(&self, number: i64) {
        let session = self
            .state
            .running
            .lock()
            .expect("running lock")
            .get_mut(&self.robot_id)
            .map(|r| {
                r.trial = number;
                r.session_id
            });
        if let Some(session_id) = session {
            self.state
                .tell_robot(self.robot_id, session_id, number, true);
        }
    }
}

impl Drop for RobotClaim {
    fn drop(&mut self) {
        let ended = self
            .state
            .running
            .lock()
            .ok()
            .and_then(|mut running| running.remove(&self.robot_id));
        // A trial that had its row: every client learns the robot is free.
        if let Some(r) = ended.filter(|r| r.trial > 0) {
            self.state
                .tell_robot(self.robot_id, r.session_id, r.trial, false);
        }
    }
}
