//! The simulated robots as adapters: the ideal closed loop eq. (10) and the
//! two-link arm, each with the scenario's surface or simulated teacher.

use silc_learner::{NominalPath, PathSpec};
use silc_robot::{
    Clock, HandInput, Robot, RobotError, RobotInfo, RobotLimits, State, TrialPlan, Workspace,
};

use crate::arm::{Arm, ArmPlant, ArmSpec};
use crate::scenario::Prepared;
use crate::speed::{SpeedPlan, SpeedProfile};
use crate::world::{Plant, World};

/// A simulated robot in a simulated world.
#[derive(Debug)]
pub struct SimRobot<P = crate::robot::ClosedLoopRobot> {
    info: RobotInfo,
    world: World<P>,
    speed: SpeedProfile,
    path: PathSpec,
    length_m: f64,
    axes: usize,
    in_trial: bool,
    hand: Option<std::sync::Arc<HandInput>>,
    /// Whether it realises the impedance a trial's plan asks for: unless
    /// the scenario gives the robot one of its own (`robot_impedance`, a
    /// robot that does not realise what it is told, on purpose).
    realises_plan: bool,
}

impl SimRobot {
    /// The ideal closed loop of the scenario (the method's robot model).
    ///
    /// # Errors
    /// An invalid environment.
    pub fn new(prepared: &Prepared, name: impl Into<String>) -> Result<Self, RobotError> {
        let world = prepared.world().map_err(sim_error)?;
        // The ideal closed loop is not a machine: its limits only catch
        // numbers running away.
        let limits = RobotLimits {
            max_force_n: 1e6,
            max_speed_m_s: 1e6,
            workspace: Workspace::around(path_points(&prepared.path), 10.0),
        };
        Ok(Self::with_world(
            prepared,
            world,
            name.into(),
            "sim",
            limits,
        ))
    }
}

impl SimRobot<ArmPlant> {
    /// The two-link arm driven by controller eq. (8).
    ///
    /// # Errors
    /// A path the arm cannot follow, an invalid environment.
    pub fn arm(
        prepared: &Prepared,
        spec: ArmSpec,
        name: impl Into<String>,
    ) -> Result<Self, RobotError> {
        let reach = spec.link_lengths_m[0] + spec.link_lengths_m[1];
        let base = spec.base_m;
        let world = prepared.arm_world(spec).map_err(sim_error)?;
        let limits = RobotLimits {
            max_force_n: 50.0,
            max_speed_m_s: 1.0,
            workspace: Workspace {
                min_m: [base[0] - reach, base[1] - reach, 0.0],
                max_m: [base[0] + reach, base[1] + reach, 0.0],
            },
        };
        Ok(Self::with_world(
            prepared,
            world,
            name.into(),
            "arm",
            limits,
        ))
    }

    /// The arm's joint angles and rates.
    pub fn joints(&self) -> Option<(nalgebra::Vector2<f64>, nalgebra::Vector2<f64>)> {
        self.world.robot().arm().map(Arm::joints)
    }
}

/// A simulator error as the robot's: a fault of the arm, or a bad request.
fn sim_error(e: crate::SimError) -> RobotError {
    match (e.field(), &e) {
        (Some("arm"), _) | (None, _) => RobotError::Fault(e.to_string()),
        // The field once: a refusal's own message does not repeat it.
        (Some(field), crate::SimError::Invalid { message, .. }) => {
            RobotError::invalid(field, message.clone())
        }
        (Some(field), _) => RobotError::invalid(field, e.to_string()),
    }
}

fn path_points(path: &NominalPath) -> impl Iterator<Item = [f64; 3]> + '_ {
    path.points().iter().map(|p| [p.x, p.y, p.z])
}

impl<P: Plant> SimRobot<P> {
    fn with_world(
        prepared: &Prepared,
        world: World<P>,
        name: String,
        kind: &str,
        limits: RobotLimits,
    ) -> Self {
        Self {
            info: RobotInfo {
                name,
                kind: kind.into(),
                axes: prepared.axes,
                rate_hz: prepared.config.rate_hz,
                limits,
                clock: Clock::Runner,
                simulated: true,
            },
            world,
            speed: prepared.config.speed.clone(),
            path: prepared.config.path.clone(),
            length_m: prepared.path.length(),
            axes: prepared.axes,
            in_trial: false,
            hand: None,
            realises_plan: prepared.config.robot_impedance.is_none(),
        }
    }

    /// Lets `hand` push the robot.
    pub fn with_hand(mut self, hand: std::sync::Arc<HandInput>) -> Self {
        self.hand = Some(hand);
        self
    }

    /// The simulated world.
    pub fn world(&self) -> &World<P> {
        &self.world
    }
}

impl<P: Plant + Send> Robot for SimRobot<P> {
    fn info(&self) -> &RobotInfo {
        &self.info
    }

    fn start_trial(&mut self, plan: &TrialPlan) -> Result<(), RobotError> {
        if plan.path != self.path {
            return Err(RobotError::invalid(
                "path",
                "the simulated world is built around its scenario's path; this plan has another",
            ));
        }
        if plan.trial == 0 {
            return Err(RobotError::invalid("trial", "trials are numbered from 1"));
        }
        let speed = match plan.speed_m_s {
            Some(v) if v.is_finite() && v > 0.0 => SpeedPlan::Constant(v),
            Some(v) => {
                return Err(RobotError::invalid(
                    "speed_m_s",
                    format!("must be finite and > 0, got {v}"),
                ));
            }
            None => self.speed.plan(plan.trial as usize, self.length_m),
        };
        if self.realises_plan
            && let Some(target) = plan.impedance
        {
            target
                .validate("impedance")
                .map_err(|e| RobotError::invalid(e.field().to_owned(), e.to_string()))?;
            self.world.realise(target);
        }
        self.world
            .begin_trial(plan.trial as usize, speed, &plan.start_offsets[..self.axes])
            .map_err(sim_error)?;
        self.in_trial = true;
        Ok(())
    }

    #[inline(always)]
    fn read_state(&mut self, state: &mut State) -> Result<(), RobotError> {
        if !self.in_trial {
            return Err(RobotError::invalid("trial", "no trial is running"));
        }
        if let Some(hand) = &self.hand {
            match hand.current() {
                Some(p) => self
                    .world
                    .set_external_force(&p.force_n[..self.axes], p.replace),
                None => self.world.set_external_force(&[], false),
            }
        }
        self.world.sense();
        let (s_m, speed_m_s) = self.world.progress();
        let [position, velocity, force, target, true_force] = self.world.axes_sensed();
        // Every field written in place: the state is the runner's, reused.
        state.t_s = self.world.time();
        state.s_m = s_m;
        state.speed_m_s = speed_m_s;
        state.at_end = self.world.at_end();
        state.position_m = position;
        state.velocity_m_s = velocity;
        state.force_n = force;
        state.target_m = Some(target);
        state.true_force_n = Some(true_force);
        Ok(())
    }

    #[inline(always)]
    fn send_reference(&mut self, reference: &mut [f64]) -> Result<(), RobotError> {
        if reference.len() != self.axes {
            return Err(RobotError::invalid(
                "reference",
                format!("expected {} axes, got {}", self.axes, reference.len()),
            ));
        }
        self.world.actuate(reference).map_err(sim_error)?;
        Ok(())
    }

    fn hold(&mut self) -> Result<(), RobotError> {
        self.world.hold();
        Ok(())
    }

    fn end_trial(&mut self, _completed: bool) -> Result<(), RobotError> {
        self.in_trial = false;
        Ok(())
    }
}
