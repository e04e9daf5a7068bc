//! Scenarios: a teaching session ([`TeachingSession`], the core's) and a
//! simulated world — what pushes on the robot, the speed profile, noise,
//! the robot's own model — as one flat JSON or TOML document; prepared for
//! a method.

use serde::{Deserialize, Serialize};
use silc_learner::{
    Controller, Demonstration, Impedance, Indexing, Learner, NominalPath, PathSpec, Profile,
    Robustness, SafetyConfig, SpatialFunction, TeachingSession,
};

use crate::arm::{ArmPlant, ArmSpec};
use crate::environment::{Environment, EnvironmentSpec};
use crate::error::{SimError, non_negative};
use crate::method::{ConstantReference, Method, Rbfnn, RbfnnSpec};
use crate::realism::{Realism, ScriptedPush, validate_pushes};
use crate::robot::ClosedLoopRobot;
use crate::speed::{SpeedPlan, SpeedProfile};
use crate::world::{World, WorldSetup};

/// A whole simulated experiment, as a JSON or TOML file describes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// The nominal path (2-D: one normal axis; 3-D: two).
    pub path: PathSpec,
    /// The target impedance and force filter `m, c, k`.
    pub impedance: Impedance,
    /// `λ` (m/N).
    pub learning_rate_m_n: f64,
    #[serde(default = "defaults::min_speed")]
    pub min_speed_m_s: f64,
    #[serde(default = "defaults::stop_speed")]
    pub stop_speed_m_s: f64,
    /// How quickly the reference follows the learned profile (s).
    #[serde(default = "defaults::reference_time_constant")]
    pub reference_time_constant_s: f64,
    /// `Δs` of the learned profile (m).
    #[serde(default = "defaults::grid_cell")]
    pub grid_cell_m: f64,
    /// `fd(s)` per normal axis (N); missing axes get 0.
    #[serde(default)]
    pub desired_force_n: Vec<SpatialFunction>,
    /// The initial path as an offset from the nominal per axis (m); a
    /// straight line (zero) when absent.
    #[serde(default)]
    pub initial_path_m: Option<Vec<SpatialFunction>>,
    pub environment: EnvironmentSpec,
    pub speed: SpeedProfile,
    #[serde(default = "defaults::iterations")]
    pub iterations: usize,
    #[serde(default = "defaults::rate")]
    pub rate_hz: f64,
    /// Standard deviation of the force sensor's noise (N).
    #[serde(default)]
    pub force_noise_n: f64,
    #[serde(default)]
    pub seed: u64,
    /// The simulated robot's own impedance, if it differs from the target.
    #[serde(default)]
    pub robot_impedance: Option<Impedance>,
    /// Parameters of the RBF-network baseline.
    #[serde(default)]
    pub rbfnn: RbfnnSpec,
    /// The session's safety limits around the simulated robot; absent: the
    /// defaults for the robot's kind.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<SafetyConfig>,
    /// The learner's robustness tools; left out: the recommended ones
    /// (the paper's presets set them off: the plain law).
    #[serde(default)]
    pub robustness: Robustness,
    /// How real the simulated robot is: loop latency, the position
    /// controller's bandwidth, the force sensor's bias and low-pass.
    #[serde(default, skip_serializing_if = "Realism::is_ideal")]
    pub realism: Realism,
    /// Pushes a person gives during the trials (a tap, a long drag, a push
    /// the wrong way, a teacher who lets go).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pushes: Vec<ScriptedPush>,
}

/// A simulated world that a scenario adds to a teaching session: what
/// pushes on the robot, a person's pace, the sensor's noise, the simulated
/// robot's own model, the baselines' parameters. The fields of a scenario
/// that are not the session's, under the same names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    /// The scenario the world comes from.
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub environment: EnvironmentSpec,
    /// A person's pace, where the world has one; absent: the session's plan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<SpeedProfile>,
    #[serde(default = "defaults::iterations")]
    pub iterations: usize,
    #[serde(default)]
    pub force_noise_n: f64,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub robot_impedance: Option<Impedance>,
    #[serde(default)]
    pub rbfnn: RbfnnSpec,
    #[serde(default, skip_serializing_if = "Realism::is_ideal")]
    pub realism: Realism,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pushes: Vec<ScriptedPush>,
}

/// The fields of a scenario that belong to its world alone (`speed` is
/// the session's where it is a plan, the world's where it is a person's).
pub const WORLD_FIELDS: [&str; 10] = [
    "name",
    "description",
    "environment",
    "iterations",
    "force_noise_n",
    "seed",
    "robot_impedance",
    "rbfnn",
    "realism",
    "pushes",
];

pub(crate) mod defaults {
    pub use silc_learner::session::defaults::*;

    pub fn iterations() -> usize {
        10
    }
}

/// The most iterations one run may have.
pub const MAX_ITERATIONS: usize = 1000;

impl ScenarioConfig {
    /// Checks everything that does not need the path built.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self) -> Result<(), SimError> {
        if self.iterations == 0 || self.iterations > MAX_ITERATIONS {
            return Err(SimError::invalid(
                "iterations",
                format!("must be between 1 and {MAX_ITERATIONS}"),
            ));
        }
        self.session().check_rate()?;
        non_negative("force_noise_n", self.force_noise_n)?;
        self.speed.validate("speed")?;
        self.rbfnn.validate("rbfnn")?;
        if let Some(r) = &self.robot_impedance {
            r.validate("robot_impedance")?;
        }
        if let Some(safety) = &self.safety {
            safety.validate()?;
        }
        self.robustness.validate("robustness")?;
        self.realism.validate("realism")?;
        validate_pushes(&self.pushes, "pushes")?;
        Ok(())
    }

    /// The teaching session in this scenario: everything but the world.
    pub fn session(&self) -> TeachingSession {
        TeachingSession {
            path: self.path.clone(),
            impedance: self.impedance,
            learning_rate_m_n: self.learning_rate_m_n,
            min_speed_m_s: self.min_speed_m_s,
            stop_speed_m_s: self.stop_speed_m_s,
            reference_time_constant_s: self.reference_time_constant_s,
            grid_cell_m: self.grid_cell_m,
            desired_force_n: self.desired_force_n.clone(),
            initial_path_m: self.initial_path_m.clone(),
            rate_hz: self.rate_hz,
            safety: self.safety,
            robustness: self.robustness,
            speed: self.speed.planned(),
        }
    }

    /// The simulated world in this scenario: everything but the session.
    /// Its pace is the world's only where it is not a plan (a person's).
    pub fn world_spec(&self) -> WorldSpec {
        WorldSpec {
            name: self.name.clone(),
            description: self.description.clone(),
            environment: self.environment.clone(),
            speed: self.speed.planned().is_none().then(|| self.speed.clone()),
            iterations: self.iterations,
            force_noise_n: self.force_noise_n,
            seed: self.seed,
            robot_impedance: self.robot_impedance,
            rbfnn: self.rbfnn,
            realism: self.realism,
            pushes: self.pushes.clone(),
        }
    }

    /// A session in a simulated world, as one scenario.
    ///
    /// # Errors
    /// Neither the session nor the world has a pace.
    pub fn from_parts(session: TeachingSession, world: WorldSpec) -> Result<Self, SimError> {
        let speed = match (world.speed, session.speed) {
            (Some(s), _) => s,
            (None, Some(p)) => p.into(),
            (None, None) => {
                return Err(SimError::invalid(
                    "speed",
                    "a simulated world needs a pace: the session's plan or a person's",
                ));
            }
        };
        Ok(Self {
            name: world.name,
            description: world.description,
            path: session.path,
            impedance: session.impedance,
            learning_rate_m_n: session.learning_rate_m_n,
            min_speed_m_s: session.min_speed_m_s,
            stop_speed_m_s: session.stop_speed_m_s,
            reference_time_constant_s: session.reference_time_constant_s,
            grid_cell_m: session.grid_cell_m,
            desired_force_n: session.desired_force_n,
            initial_path_m: session.initial_path_m,
            environment: world.environment,
            speed,
            iterations: world.iterations,
            rate_hz: session.rate_hz,
            force_noise_n: world.force_noise_n,
            seed: world.seed,
            robot_impedance: world.robot_impedance,
            rbfnn: world.rbfnn,
            safety: session.safety,
            robustness: session.robustness,
            realism: world.realism,
            pushes: world.pushes,
        })
    }

    /// `fd(s)` per axis (the missing ones zero).
    pub fn desired_forces(&self, axes: usize) -> Vec<SpatialFunction> {
        self.session().desired_forces(axes)
    }
}

/// What to change of a scenario for one run.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    pub iterations: Option<usize>,
    pub rate_hz: Option<f64>,
    pub seed: Option<u64>,
    /// Record every n-th tick of each trial (`None`: record nothing).
    pub record_every: Option<usize>,
}

/// A scenario ready to play: the options applied and checked, the path
/// built, a speed plan per trial, the method's controller.
#[derive(Clone)]
pub struct Prepared {
    pub config: ScenarioConfig,
    pub method: Method,
    pub path: NominalPath,
    pub axes: usize,
    pub plans: Vec<SpeedPlan>,
    pub controller: Box<dyn Controller>,
}

impl ScenarioConfig {
    /// Applies `options`, checks everything and builds the controller.
    ///
    /// # Errors
    /// An invalid scenario.
    pub fn prepare(&self, method: Method, options: RunOptions) -> Result<Prepared, SimError> {
        let mut config = self.clone();
        if let Some(n) = options.iterations {
            config.iterations = n;
        }
        if let Some(r) = options.rate_hz {
            config.rate_hz = r;
        }
        if let Some(s) = options.seed {
            config.seed = s;
        }
        config.validate()?;
        let session = config.session();
        let path = NominalPath::new(&config.path)?;
        let axes = session.axes(&path)?;
        let length = path.length();
        let plans: Vec<_> = (1..=config.iterations)
            .map(|j| config.speed.plan(j, length))
            .collect();
        let longest = plans.iter().map(|p| p.duration(length)).fold(0.0, f64::max);
        let time_span = (1.1 * longest + 1.0, plans[0].mean_speed(length));

        let initial = session.initial_profiles(session.space_grid(&path)?, axes)?;
        let controller: Box<dyn Controller> = match method {
            Method::Silc => {
                let cfg = session.learner_config(&path, Indexing::Space, None)?;
                Box::new(Learner::with_initial(cfg, initial.clone())?)
            }
            Method::TimeIlc => {
                let cfg = session.learner_config(&path, Indexing::Time, Some(time_span))?;
                // In time, the initial path is the spatial one at the first trial's pace.
                let v0 = time_span.1;
                let profiles = initial
                    .iter()
                    .map(|p| Profile::from_fn(cfg.grid, |t| p.at(t * v0)))
                    .collect();
                Box::new(Learner::with_initial(cfg, profiles)?)
            }
            Method::Impedance => {
                session.learner_config(&path, Indexing::Space, None)?;
                Box::new(ConstantReference {
                    references: initial.iter().map(|p| p.at(0.0)).collect(),
                })
            }
            Method::Rbfnn => {
                session.learner_config(&path, Indexing::Space, None)?;
                Box::new(Rbfnn::new(config.rbfnn, axes))
            }
            Method::Passive => {
                session.learner_config(&path, Indexing::Space, None)?;
                Box::new(Demonstration::new(
                    config.impedance,
                    axes,
                    config.min_speed_m_s,
                ))
            }
        };
        Ok(Prepared {
            config,
            method,
            path,
            axes,
            plans,
            controller,
        })
    }
}

impl Prepared {
    fn setup<P>(&self, robot: P) -> Result<WorldSetup<P>, SimError> {
        Ok(WorldSetup {
            path: self.path.clone(),
            environment: Environment::new(&self.config.environment, &self.path, self.axes)?
                // A demonstration: the person guides the robot along the path
                // they want, rather than correcting a robot that moves itself.
                .guiding(self.method == Method::Passive),
            robot,
            desired_force: self.config.desired_forces(self.axes),
            dt_s: 1.0 / self.config.rate_hz,
            min_speed_m_s: self.config.min_speed_m_s,
            noise_n: self.config.force_noise_n,
            seed: self.config.seed,
            realism: self.config.realism,
            pushes: self.config.pushes.clone(),
        })
    }

    /// The simulated world with the ideal closed loop eq. (10) as the robot.
    ///
    /// # Errors
    /// An invalid environment.
    pub fn world(&self) -> Result<World, SimError> {
        let model = self.config.robot_impedance.unwrap_or(self.config.impedance);
        let robot = match self.method {
            // eq. (32): m·ẍ + c·ẋ = ke·(x0 − x), no stiffness, damping not scaled by v.
            Method::Impedance => ClosedLoopRobot::new(
                Impedance {
                    stiffness_n_m: 0.0,
                    ..model
                },
                false,
                self.axes,
            ),
            _ => ClosedLoopRobot::new(model, true, self.axes),
        };
        Ok(World::new(self.setup(robot)?))
    }

    /// The simulated world with the two-link arm as the robot.
    ///
    /// # Errors
    /// A 3-D path, a path out of the arm's reach, an invalid environment.
    pub fn arm_world(&self, spec: ArmSpec) -> Result<World<ArmPlant>, SimError> {
        let model = self.config.robot_impedance.unwrap_or(self.config.impedance);
        let plant = ArmPlant::new(spec, model)?;
        plant.check_reach(&self.path, ARM_REACH_MARGIN_M)?;
        Ok(World::new(self.setup(plant)?))
    }

    /// Where the robot starts the next trial.
    pub fn start_offsets(&self) -> Vec<f64> {
        self.controller.start_offsets(self.axes)
    }
}

/// How far off the nominal path the arm must be able to reach (m).
const ARM_REACH_MARGIN_M: f64 = 0.15;
