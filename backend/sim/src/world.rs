//! The simulated world of one trial: the robot's closed loop, what it
//! touches, its progress along the path and a noisy force sensor.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use silc_learner::{Impedance, NominalPath, Sample, SpatialFunction};

use crate::environment::Environment;
use crate::error::SimError;
use crate::realism::{Actuation, Realism, ScriptedPush};
use crate::robot::ClosedLoopRobot;
use crate::speed::SpeedPlan;

// The most axes of any robot: the learner's.
use silc_learner::config::MAX_AXES as AXES;

/// What a plant is told each control period.
#[derive(Debug, Clone, Copy)]
pub struct Command<'a> {
    /// Planned progress along the path and its rate.
    pub s_m: f64,
    pub speed_m_s: f64,
    /// The reference offset per normal axis.
    pub references: &'a [f64],
    /// The force the environment exerts along each normal (N), and `f − fd`.
    pub force: &'a [f64],
    pub force_error: &'a [f64],
    /// The lowest speed the damping is scaled with (eq. 10).
    pub min_speed_m_s: f64,
}

/// What a plant's sensors read: progress, speed, offsets and their rates.
#[derive(Debug, Clone, Copy, Default)]
pub struct Measured {
    pub s_m: f64,
    pub speed_m_s: f64,
    pub position: [f64; AXES],
    pub velocity: [f64; AXES],
}

/// A robot the world can move: the ideal closed loop eq. (10)
/// ([`ClosedLoopRobot`]) or the arm with full dynamics
/// (`ArmPlant`, in `arm`).
pub trait Plant {
    /// The ideal loop eq. (10), not a machine: its default limits only
    /// catch numbers running away, and one tripping is a verdict on the
    /// method.
    const IDEAL: bool = false;
    /// Puts the robot at rest at `s = 0` with the reference on `offsets`.
    ///
    /// # Errors
    /// The start pose cannot be reached.
    fn reset(&mut self, path: &NominalPath, offsets: &[f64]) -> Result<(), SimError>;
    /// Reads the sensors; `planned` is where the plan has the robot.
    fn measure(&self, path: &NominalPath, planned_s_m: f64, planned_speed_m_s: f64) -> Measured;
    /// Integrates one control period.
    ///
    /// # Errors
    /// The robot faulted (a joint limit, a singularity).
    fn step(
        &mut self,
        path: &NominalPath,
        command: &Command<'_>,
        dt_s: f64,
    ) -> Result<(), SimError>;
    /// Realises `target` along the normal from now on: the target
    /// impedance a trial's plan asks for (a bridge robot's TRIAL_START).
    fn realise(&mut self, target: Impedance);
}

impl Plant for ClosedLoopRobot {
    const IDEAL: bool = true;

    fn reset(&mut self, _path: &NominalPath, offsets: &[f64]) -> Result<(), SimError> {
        ClosedLoopRobot::reset(self, offsets.iter().copied());
        Ok(())
    }

    #[inline]
    fn measure(&self, _path: &NominalPath, s_m: f64, speed_m_s: f64) -> Measured {
        let mut m = Measured {
            s_m,
            speed_m_s,
            ..Measured::default()
        };
        for i in 0..self.axes() {
            m.position[i] = self.position(i);
            m.velocity[i] = self.velocity(i);
        }
        m
    }

    #[inline]
    fn step(&mut self, _path: &NominalPath, c: &Command<'_>, dt_s: f64) -> Result<(), SimError> {
        ClosedLoopRobot::step(
            self,
            c.references,
            c.force_error,
            c.speed_m_s,
            c.min_speed_m_s,
            dt_s,
        );
        Ok(())
    }

    fn realise(&mut self, target: Impedance) {
        ClosedLoopRobot::realise(self, target);
    }
}

/// The robot, the environment and the clock, stepped at the control rate:
/// [`sense`](Self::sense), let a controller decide, [`actuate`](Self::actuate).
#[derive(Debug, Clone)]
pub struct World<P = ClosedLoopRobot> {
    path: NominalPath,
    environment: Environment,
    robot: P,
    desired_force: Vec<SpatialFunction>,
    axes: usize,
    dt_s: f64,
    min_speed_m_s: f64,
    noise_n: f64,
    rng: ChaCha8Rng,
    plan: SpeedPlan,
    /// Time since the trial began (s).
    t_s: f64,
    /// Planned progress and speed.
    plan_s_m: f64,
    plan_speed_m_s: f64,
    /// Measured progress and speed.
    s_m: f64,
    speed_m_s: f64,
    /// Set once a tick has been taken at the end of the path.
    done: bool,
    /// The planned trial's end (s): a robot that lags the plan gets a
    /// second more to arrive.
    plan_end_s: f64,
    position: [f64; AXES],
    velocity: [f64; AXES],
    force: [f64; AXES],
    force_error: [f64; AXES],
    desired: [f64; AXES],
    target: [f64; AXES],
    /// A force from outside the scenario (a hand in the browser), and
    /// whether it replaces the environment's.
    external: [f64; AXES],
    external_replaces: bool,
    realism: Realism,
    actuation: Actuation,
    /// The force on the robot as it is, before the sensor (N), and the
    /// sensor's low-pass state.
    true_force: [f64; AXES],
    sensed: [f64; AXES],
    sensed_valid: bool,
    applied: [f64; AXES],
    pushes: Vec<ScriptedPush>,
    /// The trial running (from 1) and when each of its pushes began.
    trial: usize,
    push_began: Vec<Option<f64>>,
}

/// What [`World::new`] needs.
#[derive(Debug, Clone)]
pub struct WorldSetup<P = ClosedLoopRobot> {
    pub path: NominalPath,
    pub environment: Environment,
    pub robot: P,
    pub desired_force: Vec<SpatialFunction>,
    pub dt_s: f64,
    pub min_speed_m_s: f64,
    /// Standard deviation of the force sensor's white noise (N).
    pub noise_n: f64,
    pub seed: u64,
    /// What a real cell adds to the ideal loop.
    pub realism: Realism,
    /// Pushes a person gives, trial by trial.
    pub pushes: Vec<ScriptedPush>,
}

/// How close to the path's end (m) a lagging robot must come to finish.
const END_TOLERANCE_M: f64 = 1e-3;

impl<P: Plant> World<P> {
    pub fn new(setup: WorldSetup<P>) -> Self {
        let axes = setup.desired_force.len();
        Self {
            path: setup.path,
            environment: setup.environment,
            robot: setup.robot,
            desired_force: setup.desired_force,
            axes,
            dt_s: setup.dt_s,
            min_speed_m_s: setup.min_speed_m_s,
            noise_n: setup.noise_n,
            rng: ChaCha8Rng::seed_from_u64(setup.seed),
            plan: SpeedPlan::Constant(0.0),
            t_s: 0.0,
            plan_s_m: 0.0,
            plan_speed_m_s: 0.0,
            s_m: 0.0,
            speed_m_s: 0.0,
            done: false,
            plan_end_s: 0.0,
            position: [0.0; AXES],
            velocity: [0.0; AXES],
            force: [0.0; AXES],
            force_error: [0.0; AXES],
            desired: [0.0; AXES],
            target: [0.0; AXES],
            external: [0.0; AXES],
            external_replaces: false,
            actuation: Actuation::new(&setup.realism, setup.dt_s),
            realism: setup.realism,
            true_force: [0.0; AXES],
            sensed: [0.0; AXES],
            sensed_valid: false,
            applied: [0.0; AXES],
            push_began: vec![None; setup.pushes.len()],
            pushes: setup.pushes,
            trial: 0,
        }
    }

    /// A force on the robot from outside the scenario, per axis (N), on top
    /// of the environment's or (`replace`) instead of it, from the next
    /// [`sense`](Self::sense) on.
    pub fn set_external_force(&mut self, force: &[f64], replace: bool) {
        self.external = [0.0; AXES];
        for (e, f) in self.external.iter_mut().zip(force) {
            *e = *f;
        }
        self.external_replaces = replace;
    }

    /// The nominal path.
    pub fn path(&self) -> &NominalPath {
        &self.path
    }

    /// The environment.
    pub fn environment(&self) -> &Environment {
        &self.environment
    }

    /// The robot.
    pub fn robot(&self) -> &P {
        &self.robot
    }

    /// Has the robot realise `target` along the normal from now on.
    pub fn realise(&mut self, target: Impedance) {
        self.robot.realise(target);
    }

    /// Starts trial `trial` (from 1) at `s = 0`, the robot at rest at
    /// `start_offsets`.
    ///
    /// # Errors
    /// The robot cannot reach the start.
    pub fn begin_trial(
        &mut self,
        trial: usize,
        plan: SpeedPlan,
        start_offsets: &[f64],
    ) -> Result<(), SimError> {
        self.trial = trial;
        self.push_began.fill(None);
        self.plan_end_s = plan.duration(self.path.length());
        self.plan = plan;
        self.t_s = 0.0;
        self.plan_s_m = 0.0;
        self.done = false;
        self.plan_speed_m_s = self.plan.at(0.0);
        self.s_m = 0.0;
        self.speed_m_s = self.plan_speed_m_s;
        self.environment.reset();
        self.actuation.reset(start_offsets);
        self.sensed_valid = false;
        self.robot.reset(&self.path, start_offsets)
    }

    /// Whether the trial is over: the robot reached the end of the path and
    /// one tick was taken there.
    pub fn finished(&self) -> bool {
        self.done
    }

    /// Whether the tick just sensed is the trial's last: the plan is at the
    /// end of the path and the robot there too (or a second late).
    pub fn at_end(&self) -> bool {
        let length = self.path.length();
        self.plan_s_m >= length
            && (self.s_m >= length - END_TOLERANCE_M || self.t_s > self.plan_end_s + 1.0)
    }

    /// Stops the plan: from now the robot is told to stay where it is along
    /// the path.
    pub fn hold(&mut self) {
        self.plan = SpeedPlan::Constant(0.0);
        self.plan_speed_m_s = 0.0;
        self.plan_end_s = f64::INFINITY;
    }

    /// Time since the trial began (s).
    pub fn time(&self) -> f64 {
        self.t_s
    }

    /// Measures the state: position, velocity and the (noisy) force, which
    /// the environment produces over the coming step. Read it with
    /// [`sample`](Self::sample).
    #[inline]
    pub fn sense(&mut self) {
        match self.axes {
            1 => self.sense_axes::<1>(),
            _ => self.sense_axes::<AXES>(),
        }
    }

    /// [`sense`](Self::sense) compiled for `N` axes (the world's), so that
    /// its loops over them unroll.
    #[inline(always)]
    fn sense_axes<const N: usize>(&mut self) {
        let n = N;
        let m = self
            .robot
            .measure(&self.path, self.plan_s_m, self.plan_speed_m_s);
        self.s_m = m.s_m;
        self.speed_m_s = m.speed_m_s;
        self.position = m.position;
        self.velocity = m.velocity;
        for (d, f) in self.desired[..n].iter_mut().zip(&self.desired_force[..n]) {
            *d = f.eval(self.s_m);
        }
        self.environment.sense(
            self.s_m,
            self.speed_m_s,
            &self.position[..n],
            &self.velocity[..n],
            &self.desired[..n],
            self.dt_s,
            &mut self.force[..n],
            &mut self.target[..n],
        );
        let lowpass = self.realism.force_lowpass_hz.map(|f| {
            let tau = 1.0 / (std::f64::consts::TAU * f);
            self.dt_s / (tau + self.dt_s)
        });
        let (scripted, scripted_replaces) = self.scripted_push();
        for i in 0..n {
            if self.external_replaces {
                self.force[i] = self.external[i];
            } else {
                self.force[i] += self.external[i];
            }
            if i == 0
                && let Some(push) = scripted
            {
                // The sensor reads a push towards +normal as negative.
                if scripted_replaces {
                    self.force[0] = -push;
                } else {
                    self.force[0] -= push;
                }
            }
            self.true_force[i] = self.force[i];
            let mut reading = self.force[i] + self.realism.force_bias_n;
            if self.noise_n > 0.0 {
                reading += self.noise_n * gaussian(&mut self.rng);
            }
            self.force[i] = match lowpass {
                Some(a) if self.sensed_valid => self.sensed[i] + a * (reading - self.sensed[i]),
                _ => reading,
            };
            self.sensed[i] = self.force[i];
            self.force_error[i] = self.force[i] - self.desired[i];
        }
        self.sensed_valid = true;
    }

    /// The scripted push in force now along the first normal, and whether
    /// it replaces the environment's force.
    #[inline]
    fn scripted_push(&mut self) -> (Option<f64>, bool) {
        if self.pushes.is_empty() {
            return (None, false);
        }
        let (mut sum, mut replaces, mut any) = (0.0, false, false);
        for (p, began) in self.pushes.iter().zip(self.push_began.iter_mut()) {
            if p.trial != self.trial {
                continue;
            }
            if began.is_none() && self.s_m >= p.at_s_m {
                *began = Some(self.t_s);
            }
            if let Some(t0) = *began
                && self.t_s - t0 < p.duration_s
            {
                sum += p.force_n;
                replaces |= p.replace;
                any = true;
            }
        }
        (any.then_some(sum), replaces)
    }

    /// The force on the robot as it is, per axis, before the sensor's
    /// noise, bias and lag (N), at the last [`sense`](Self::sense).
    pub fn true_force(&self) -> &[f64] {
        &self.true_force[..self.axes]
    }

    /// The state measured by the last [`sense`](Self::sense).
    #[inline]
    pub fn sample(&self) -> Sample<'_> {
        let n = self.axes;
        Sample {
            t_s: self.t_s,
            s_m: self.s_m,
            speed_m_s: self.speed_m_s,
            position_m: &self.position[..n],
            velocity_m_s: &self.velocity[..n],
            force_n: &self.force[..n],
        }
    }

    /// The force error `f − fd` per axis at the last [`sense`](Self::sense).
    pub fn force_error(&self) -> &[f64] {
        &self.force_error[..self.axes]
    }

    /// The position per axis at the last [`sense`](Self::sense).
    pub fn position(&self) -> &[f64] {
        &self.position[..self.axes]
    }

    /// The measured force per axis at the last [`sense`](Self::sense).
    pub fn force(&self) -> &[f64] {
        &self.force[..self.axes]
    }

    /// `s` and the speed at the last [`sense`](Self::sense).
    pub fn progress(&self) -> (f64, f64) {
        (self.s_m, self.speed_m_s)
    }

    /// `xd` of axis `i` at the last [`sense`](Self::sense).
    pub fn target(&self, axis: usize) -> f64 {
        self.target[axis]
    }

    /// The last [`sense`](Self::sense)'s position, velocity, force, target
    /// and true force, each as the whole array of [`AXES`] (the axes past
    /// the world's 0): copied whole, not axis by axis through a slice.
    #[inline]
    pub fn axes_sensed(&self) -> [[f64; AXES]; 5] {
        // Past the world's axes every array is 0 (never written).
        [
            self.position,
            self.velocity,
            self.force,
            self.target,
            self.true_force,
        ]
    }

    /// `fd` of axis `i` at the last [`sense`](Self::sense).
    pub fn desired_force(&self, axis: usize) -> f64 {
        self.desired[axis]
    }

    /// Sends the references, integrates one control period, moves along the
    /// path.
    ///
    /// # Errors
    /// The robot faulted.
    #[inline]
    pub fn actuate(&mut self, references: &[f64]) -> Result<(), SimError> {
        match self.axes {
            1 => self.actuate_axes::<1>(references),
            _ => self.actuate_axes::<AXES>(references),
        }
    }

    /// [`actuate`](Self::actuate) compiled for `N` axes (the world's).
    #[inline(always)]
    fn actuate_axes<const N: usize>(&mut self, references: &[f64]) -> Result<(), SimError> {
        let n = N;
        let references = if self.realism.is_ideal() {
            references
        } else {
            self.actuation
                .apply(references, self.dt_s, &mut self.applied[..n]);
            &self.applied[..n]
        };
        self.robot.step(
            &self.path,
            &Command {
                s_m: self.plan_s_m,
                speed_m_s: self.plan_speed_m_s,
                references,
                force: &self.force[..n],
                force_error: &self.force_error[..n],
                min_speed_m_s: self.min_speed_m_s,
            },
            self.dt_s,
        )?;
        if self.at_end() {
            self.done = true;
        }
        let length = self.path.length();
        // Stop exactly at the end, so the last tick is taken at s = L.
        self.plan_s_m = (self.plan_s_m + self.plan_speed_m_s * self.dt_s).min(length);
        self.t_s += self.dt_s;
        self.plan_speed_m_s = self.plan.at(self.t_s);
        Ok(())
    }
}

/// A standard normal number (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
