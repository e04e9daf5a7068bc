//! A robot that replays a recorded run, shared by `benches/surface.rs`
//! and `examples/replay.rs`.

use silc_learner::NominalPath;
use silc_learner::TrialSample;
use silc_robot::{
    Clock, MAX_AXES, Robot, RobotError, RobotInfo, RobotLimits, State, TrialPlan, Workspace,
};

/// A robot that plays back recorded states, one per tick, and takes any
/// reference: it costs next to nothing.
pub struct Replayed<'a> {
    pub info: RobotInfo,
    pub trials: &'a [Vec<State>],
    pub trial: usize,
    pub tick: usize,
}

impl Robot for Replayed<'_> {
    fn info(&self) -> &RobotInfo {
        &self.info
    }

    fn start_trial(&mut self, plan: &TrialPlan) -> Result<(), RobotError> {
        self.trial = plan.trial as usize - 1;
        self.tick = 0;
        Ok(())
    }

    #[inline]
    fn read_state(&mut self, state: &mut State) -> Result<(), RobotError> {
        *state = self.trials[self.trial][self.tick];
        self.tick += 1;
        Ok(())
    }

    #[inline]
    fn send_reference(&mut self, _reference: &mut [f64]) -> Result<(), RobotError> {
        Ok(())
    }

    fn hold(&mut self) -> Result<(), RobotError> {
        Ok(())
    }

    fn end_trial(&mut self, _completed: bool) -> Result<(), RobotError> {
        Ok(())
    }
}

/// The recorded ticks as the states a robot gives, the last of each trial
/// at its end.
pub fn states(trials: &[Vec<TrialSample>], targets: &[Vec<[f64; MAX_AXES]>]) -> Vec<Vec<State>> {
    trials
        .iter()
        .zip(targets)
        .map(|(trial, targets)| {
            trial
                .iter()
                .zip(targets)
                .enumerate()
                .map(|(k, (t, target))| State {
                    t_s: t.t_s,
                    s_m: t.s_m,
                    speed_m_s: t.speed_m_s,
                    position_m: t.position_m,
                    velocity_m_s: t.velocity_m_s,
                    force_n: t.force_n,
                    target_m: Some(*target),
                    true_force_n: None,
                    at_end: k + 1 == trial.len(),
                })
                .collect()
        })
        .collect()
}

/// The replayed robot's description: the simulated one's, its clock its
/// own and its workspace wide about `path` (nothing to trip).
pub fn replayed_info(prepared: &silc_sim::Prepared, path: &NominalPath) -> RobotInfo {
    let sim = silc_sim::SimRobot::new(prepared, "sim").expect("the simulated robot");
    RobotInfo {
        name: "replayed".into(),
        kind: "sim".into(),
        limits: RobotLimits {
            workspace: Workspace::around(path.points().iter().map(|p| [p.x, p.y, p.z]), 10.0),
            ..sim.info().limits
        },
        clock: Clock::Robot,
        ..sim.info().clone()
    }
}
