//! Scenarios: a teaching session ([`TeachingSession`], the core's) and a
//! simulated world — what pushes on the robot, the speed profile, noise,
//! the robot's own model — as one flat JSON or TOML document; prepared for
//! a method.

use serde::{Deserialize, Serialize};
use silc_learner::{
    Controller, Demonstration, Impedance, Indexing, Learner, NominalPath, Profile, SpatialFunction,
    TeachingSession,
};

use crate::arm::{ArmPlant, ArmSpec};
use crate::environment::{Environment, EnvironmentSpec};
use crate::error::{SimError, non_negative};
use crate::method::{ConstantReference, Method, Rbfnn, RbfnnSpec};
use crate::realism::{Realism, ScriptedPush, validate_pushes};
use crate::robot::ClosedLoopRobot;
use crate::speed::{SpeedPlan, SpeedProfile};
use crate::world::{World, WorldSetup};

/// The fields of a simulated world, each defined once: [`WorldSpec`] is
/// made of them, and so is [`ScenarioConfig`] (with a session's). As
/// [`silc_learner::session_fields!`]: `world_fields!(then args…)` calls
/// `then! { args… { … } }`; `speed` is not among them.
macro_rules! world_fields {
    ($then:ident $($args:tt)*) => {
        $then! { $($args)* {
            /// The scenario's name (a preset's); a session's is its own.
            #[serde(default)]
            name: String,
            #[serde(default)]
            description: String,
            /// What the robot touches: a surface, or a person.
            environment: EnvironmentSpec,
            /// How many trials a run of the scenario has.
            #[serde(default = "defaults::iterations")]
            #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 1000))]
            iterations: usize,
            /// Standard deviation of the force sensor's noise (N).
            #[serde(default)]
            #[cfg_attr(feature = "openapi", schema(minimum = 0))]
            force_noise_n: f64,
            /// The seed of the sensor's noise.
            #[serde(default)]
            seed: u64,
            /// The simulated robot's own impedance, if it differs from the
            /// target.
            #[serde(default)]
            robot_impedance: Option<Impedance>,
            /// Parameters of the RBF-network baseline.
            #[serde(default)]
            rbfnn: RbfnnSpec,
            /// How real the simulated robot is: loop latency, the position
            /// controller's bandwidth, the force sensor's bias and low-pass.
            #[serde(default, skip_serializing_if = "Realism::is_ideal")]
            realism: Realism,
            /// Pushes a person gives during the trials (a tap, a long drag,
            /// a push the wrong way, a teacher who lets go).
            #[serde(default, skip_serializing_if = "Vec::is_empty")]
            pushes: Vec<ScriptedPush>,
        } }
    };
}

/// [`WorldSpec`] from [`world_fields!`] and a person's pace.
macro_rules! world_spec {
    ({ $( $(#[$m:meta])* $field:ident : $ty:ty, )* }) => {
        /// A simulated world that a scenario adds to a teaching session:
        /// what pushes on the robot, a person's pace, the sensor's noise,
        /// the simulated robot's own model, the baselines' parameters, the
        /// run's name and length. The fields of a scenario that are not the
        /// session's, under the same names.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
        #[serde(deny_unknown_fields)]
        pub struct WorldSpec {
            $( $(#[$m])* pub $field: $ty, )*
            /// A person's pace, where the world has one (`human_like`);
            /// absent: the session's plan.
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub speed: Option<SpeedProfile>,
        }

        /// The fields of a scenario that belong to its world alone
        /// (`speed` is the session's where it is a plan, the world's where
        /// it is a person's).
        pub const WORLD_FIELDS: &[&str] = &[$(stringify!($field),)*];
    };
}

world_fields!(world_spec);

/// [`ScenarioConfig`] from the world's fields and the session's, and the
/// split into its parts and the join back, field by field.
macro_rules! scenario_config {
    ({ $( $(#[$sm:meta])* $sf:ident : $st:ty, )* }
     { $( $(#[$wm:meta])* $wf:ident : $wt:ty, )* }) => {
        /// A whole simulated experiment, as a JSON or TOML file describes
        /// it: a world's fields and a teaching session's, flat, and the
        /// pace (a plan, or a person's).
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
        #[serde(deny_unknown_fields)]
        pub struct ScenarioConfig {
            $( $(#[$wm])* pub $wf: $wt, )*
            $( $(#[$sm])* pub $sf: $st, )*
            /// The speed along the path, trial by trial: the session's plan
            /// or a simulated person's pace.
            pub speed: SpeedProfile,
        }

        impl ScenarioConfig {
            /// The teaching session in this scenario: everything but the
            /// world (its fields copied, the world's left alone).
            pub fn session(&self) -> TeachingSession {
                TeachingSession {
                    $($sf: Clone::clone(&self.$sf),)*
                    speed: self.speed.planned().cloned(),
                }
            }

            /// The simulated world in this scenario: everything but the
            /// session. Its pace is the world's only where it is not a plan
            /// (a person's).
            pub fn world_spec(&self) -> WorldSpec {
                WorldSpec {
                    $($wf: Clone::clone(&self.$wf),)*
                    speed: self.speed.persons().map(|_| self.speed.clone()),
                }
            }

            /// The teaching session and the simulated world, apart.
            pub fn into_parts(self) -> (TeachingSession, WorldSpec) {
                let (planned, persons) = match self.speed {
                    SpeedProfile::Planned(p) => (Some(p), None),
                    h @ SpeedProfile::HumanLike(_) => (None, Some(h)),
                };
                (
                    TeachingSession { $($sf: self.$sf,)* speed: planned },
                    WorldSpec { $($wf: self.$wf,)* speed: persons },
                )
            }

            /// A session in a simulated world, as one scenario.
            ///
            /// # Errors
            /// Neither the session nor the world has a pace.
            pub fn from_parts(session: TeachingSession, world: WorldSpec) -> Result<Self, SimError> {
                let speed = match (world.speed, session.speed) {
                    (Some(s), _) => s,
                    (None, Some(p)) => SpeedProfile::Planned(p),
                    (None, None) => {
                        return Err(SimError::invalid(
                            "speed",
                            "a simulated world needs a pace: the session's plan or a person's",
                        ));
                    }
                };
                Ok(Self { $($wf: world.$wf,)* $($sf: session.$sf,)* speed })
            }
        }
    };
}

silc_learner::session_fields!(world_fields scenario_config);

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
        let session = self.session();
        session.check_rate()?;
        session.check_desired_forces()?;
        non_negative("force_noise_n", self.force_noise_n)?;
        self.speed.validate("speed")?;
        if let Some(plan) = self.speed.planned() {
            plan.check_learnable("speed", self.stop_speed_m_s)?;
        }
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
