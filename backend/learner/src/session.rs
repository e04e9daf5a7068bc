//! The teaching session model: what a session asks of the learner and the
//! robot — the nominal path, the target impedance, `λ`, the speed handling,
//! the grid, `fd(s)`, the initial path, the control rate and the safety
//! limits — and nothing of a simulated world. A scenario of the simulator is
//! a session plus a world; a session on a real robot is this alone.

use serde::{Deserialize, Serialize};

use crate::config::{
    AxisConfig, DEFAULT_MIN_SPEED_M_S, DEFAULT_REFERENCE_TIME_CONSTANT_S, DEFAULT_STOP_SPEED_M_S,
    Indexing, LearnerConfig,
};
use crate::controller::{Controller, Demonstration};
use crate::error::{LearnerError, positive};
use crate::filter::Impedance;
use crate::function::SpatialFunction;
use crate::grid::{Grid, Profile};
use crate::learner::Learner;
use crate::pace::PlannedSpeed;
use crate::path::{NominalPath, PathSpec};
use crate::robust::Robustness;

/// The default `Δs` of the learned profile (m).
pub const DEFAULT_GRID_CELL_M: f64 = 1e-3;
/// The default control rate (Hz).
pub const DEFAULT_RATE_HZ: f64 = 1000.0;
/// The control rates a session accepts (Hz).
pub const RATE_RANGE_HZ: (f64, f64) = (10.0, 100_000.0);

/// The defaults of a session's fields left out of its JSON.
pub mod defaults {
    pub fn min_speed() -> f64 {
        super::DEFAULT_MIN_SPEED_M_S
    }
    pub fn stop_speed() -> f64 {
        super::DEFAULT_STOP_SPEED_M_S
    }
    pub fn reference_time_constant() -> f64 {
        super::DEFAULT_REFERENCE_TIME_CONSTANT_S
    }
    pub fn grid_cell() -> f64 {
        super::DEFAULT_GRID_CELL_M
    }
    pub fn rate() -> f64 {
        super::DEFAULT_RATE_HZ
    }
}

/// The fields of a teaching session, each defined once (its doc, its
/// type, its default): [`TeachingSession`] is made of them, and so is every
/// flat document that carries a session beside other fields (a simulator's
/// scenario). `session_fields!(then args…)` calls `then! { args… { … } }`
/// with the fields as `name: Type` under their attributes; `speed` is not
/// among them (each document says what its pace is).
#[macro_export]
macro_rules! session_fields {
    ($then:ident $($args:tt)*) => {
        $then! { $($args)* {
            /// The nominal path (2-D: one normal axis; 3-D: two).
            path: $crate::PathSpec,
            /// The target impedance and force filter `m, c, k`.
            impedance: $crate::Impedance,
            /// `λ` (m/N), the learning rate of eq. (21).
            #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
            learning_rate_m_n: f64,
            /// `v_min` (m/s): `1/v` and the damping `v·c` use
            /// `max(|v|, v_min)`.
            #[serde(default = "silc_learner::session::defaults::min_speed")]
            #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
            min_speed_m_s: f64,
            /// Below this `|v|` (m/s) the robot counts as stopped: no
            /// update, the previous value is held.
            #[serde(default = "silc_learner::session::defaults::stop_speed")]
            #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
            stop_speed_m_s: f64,
            /// How quickly the reference follows the learned profile (s).
            #[serde(default = "silc_learner::session::defaults::reference_time_constant")]
            #[cfg_attr(feature = "openapi", schema(minimum = 0, maximum = 10))]
            reference_time_constant_s: f64,
            /// `Δs` of the learned profile (m).
            #[serde(default = "silc_learner::session::defaults::grid_cell")]
            #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
            grid_cell_m: f64,
            /// `fd(s)` per normal axis (N); missing axes get 0.
            #[serde(default)]
            desired_force_n: Vec<$crate::SpatialFunction>,
            /// The initial path as an offset from the nominal per axis (m);
            /// a straight line (zero) when absent.
            #[serde(default)]
            initial_path_m: Option<Vec<$crate::SpatialFunction>>,
            /// The control rate (Hz); a real robot's own rate replaces it.
            #[serde(default = "silc_learner::session::defaults::rate")]
            #[cfg_attr(feature = "openapi", schema(minimum = 10, maximum = 100000))]
            rate_hz: f64,
            /// The limits around the robot; absent: the defaults for its
            /// kind.
            #[serde(default, skip_serializing_if = "Option::is_none")]
            safety: Option<$crate::SafetyConfig>,
            /// The robustness tools of the learner (Q-filter, per-trial
            /// bound, deadband, soft start); left out: the recommended
            /// ones; `Robustness::PLAIN` is the paper's law.
            #[serde(default)]
            robustness: $crate::Robustness,
            /// Whether the session tunes itself to its robot after a trial
            /// (`advise`: recommends, `auto`: applies, `off`); left out:
            /// the preset's (`off` for the paper's, `advise` for the
            /// others), `advise` without a preset.
            #[serde(default)]
            tuning: $crate::Tuning,
        } }
    };
}

/// [`TeachingSession`] from [`session_fields!`] and a planned pace.
macro_rules! teaching_session {
    ({ $( $(#[$m:meta])* $field:ident : $ty:ty, )* }) => {
        /// A teaching session's model, in SI units; a field left out of
        /// its JSON takes the default a scenario would.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
        #[serde(deny_unknown_fields)]
        pub struct TeachingSession {
            $( $(#[$m])* pub $field: $ty, )*
            /// The pace planned for each trial, told to a robot that moves
            /// along the path by itself; absent: the robot's (or the
            /// person's) own.
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub speed: Option<PlannedSpeed>,
        }

        /// The names of a session's fields in its JSON, `speed` with them.
        pub const SESSION_FIELDS: &[&str] = &[$(stringify!($field),)* "speed"];
    };
}

session_fields!(teaching_session);

impl TeachingSession {
    /// A session along `path` with the paper's speed handling, a 1 mm grid
    /// at 1 kHz, no desired force, a straight initial path.
    pub fn new(path: PathSpec, impedance: Impedance, learning_rate_m_n: f64) -> Self {
        Self {
            path,
            impedance,
            learning_rate_m_n,
            min_speed_m_s: DEFAULT_MIN_SPEED_M_S,
            stop_speed_m_s: DEFAULT_STOP_SPEED_M_S,
            reference_time_constant_s: DEFAULT_REFERENCE_TIME_CONSTANT_S,
            grid_cell_m: DEFAULT_GRID_CELL_M,
            desired_force_n: Vec::new(),
            initial_path_m: None,
            rate_hz: DEFAULT_RATE_HZ,
            safety: None,
            robustness: Robustness::RECOMMENDED,
            tuning: crate::Tuning::default(),
            speed: None,
        }
    }

    /// Whether the session teaches: no desired force anywhere (`fd = 0`).
    /// Its trials start out of contact, nobody touching the robot — where
    /// the force tare reads the sensor's bias.
    pub fn teaches(&self) -> bool {
        self.desired_force_n
            .iter()
            .all(|f| matches!(f, crate::SpatialFunction::Constant { value } if *value == 0.0))
    }

    /// Checks everything a trial would refuse: the rate, the path, the
    /// learner's parameters, the initial path, the limits, the pace.
    ///
    /// # Errors
    /// The first field at fault.
    pub fn validate(&self) -> Result<(), LearnerError> {
        self.check_desired_forces()?;
        self.controller(false)?;
        if let Some(safety) = &self.safety {
            safety.validate()?;
        }
        self.robustness.validate("robustness")?;
        if let Some(speed) = &self.speed {
            speed.validate("speed")?;
            speed.check_learnable("speed", self.stop_speed_m_s)?;
        }
        Ok(())
    }

    /// Each desired force checked, named as the session has it
    /// (`desired_force_n[0]…`; the learner's configuration holds them per
    /// axis, under other names).
    ///
    /// # Errors
    /// The first function at fault.
    pub fn check_desired_forces(&self) -> Result<(), LearnerError> {
        for (i, f) in self.desired_force_n.iter().enumerate() {
            f.validate(&format!("desired_force_n[{i}]"))?;
        }
        Ok(())
    }

    /// The control rate, checked.
    ///
    /// # Errors
    /// Not within [`RATE_RANGE_HZ`].
    pub fn check_rate(&self) -> Result<(), LearnerError> {
        positive("rate_hz", self.rate_hz)?;
        if !(RATE_RANGE_HZ.0..=RATE_RANGE_HZ.1).contains(&self.rate_hz) {
            return Err(LearnerError::out_of_range(
                "rate_hz",
                self.rate_hz,
                &format!(
                    "must be between {} and {} Hz",
                    RATE_RANGE_HZ.0, RATE_RANGE_HZ.1
                ),
            ));
        }
        Ok(())
    }

    /// The number of normal axes along `path`.
    ///
    /// # Errors
    /// More desired forces than the path has normal axes.
    pub fn axes(&self, path: &NominalPath) -> Result<usize, LearnerError> {
        let axes = path.normal_axes();
        if self.desired_force_n.len() > axes {
            return Err(LearnerError::invalid(
                "desired_force_n",
                format!(
                    "has {} entries, the path has {axes} normal axes",
                    self.desired_force_n.len()
                ),
            ));
        }
        Ok(axes)
    }

    /// `fd(s)` per axis (the missing ones zero).
    pub fn desired_forces(&self, axes: usize) -> Vec<SpatialFunction> {
        (0..axes)
            .map(|i| self.desired_force_n.get(i).cloned().unwrap_or_default())
            .collect()
    }

    /// The learner configuration, indexed by space (sILC) or by time (the
    /// baseline; `time_span` is then the longest trial (s) and the first
    /// trial's mean speed, for the time grid).
    ///
    /// # Errors
    /// Invalid learner parameters.
    pub fn learner_config(
        &self,
        path: &NominalPath,
        indexing: Indexing,
        time_span: Option<(f64, f64)>,
    ) -> Result<LearnerConfig, LearnerError> {
        let axes = self.axes(path)?;
        let grid = match (indexing, time_span) {
            (Indexing::Time, Some((span_s, mean_speed))) => {
                let cell = (self.grid_cell_m / mean_speed).max(1.0 / self.rate_hz);
                Grid::new(span_s, cell.min(span_s))?
            }
            _ => self.space_grid(path)?,
        };
        let config = LearnerConfig {
            impedance: self.impedance,
            learning_rate_m_n: self.learning_rate_m_n,
            min_speed_m_s: self.min_speed_m_s,
            stop_speed_m_s: self.stop_speed_m_s,
            reference_time_constant_s: self.reference_time_constant_s,
            control_period_s: 1.0 / self.rate_hz,
            grid,
            indexing,
            axes: self
                .desired_forces(axes)
                .into_iter()
                .map(|desired_force_n| AxisConfig { desired_force_n })
                .collect(),
            // The lengths of the tools are along the path: the time-indexed
            // baseline runs the plain law.
            robustness: match indexing {
                Indexing::Space => self.robustness,
                Indexing::Time => Robustness::PLAIN,
            },
            reference_rate: None,
        };
        config.validate()?;
        Ok(config)
    }

    /// The grid of the learned profile along `path`.
    ///
    /// # Errors
    /// A cell that is not positive or longer than the path.
    pub fn space_grid(&self, path: &NominalPath) -> Result<Grid, LearnerError> {
        let grid = Grid {
            length: path.length(),
            cell: self.grid_cell_m,
        };
        // The path's length is checked with the path: what is left is the cell.
        grid.validate("grid")
            .map_err(|e| e.with_field("grid_cell_m"))?;
        Ok(grid)
    }

    /// The initial profiles on `grid`.
    ///
    /// # Errors
    /// An initial path with the wrong number of axes or bad numbers.
    pub fn initial_profiles(&self, grid: Grid, axes: usize) -> Result<Vec<Profile>, LearnerError> {
        match &self.initial_path_m {
            None => Ok(vec![Profile::constant(grid, 0.0); axes]),
            Some(functions) => {
                if functions.len() != axes {
                    return Err(LearnerError::invalid(
                        "initial_path_m",
                        format!(
                            "needs one function per normal axis ({axes}), got {}",
                            functions.len()
                        ),
                    ));
                }
                functions
                    .iter()
                    .enumerate()
                    .map(|(i, f)| {
                        f.validate(&format!("initial_path_m[{i}]"))?;
                        Ok(Profile::from_fn(grid, |s| f.eval(s)))
                    })
                    .collect()
            }
        }
    }

    /// The controller of a learning trial (sILC from the initial path) or
    /// of a demonstration, for a robot with no simulated world behind it.
    ///
    /// # Errors
    /// An invalid session.
    pub fn controller(&self, demonstration: bool) -> Result<Box<dyn Controller>, LearnerError> {
        self.check_rate()?;
        let path = NominalPath::new(&self.path)?;
        let axes = self.axes(&path)?;
        let config = self.learner_config(&path, Indexing::Space, None)?;
        if demonstration {
            return Ok(Box::new(Demonstration::new(
                self.impedance,
                axes,
                self.min_speed_m_s,
            )));
        }
        let initial = self.initial_profiles(self.space_grid(&path)?, axes)?;
        Ok(Box::new(Learner::with_initial(config, initial)?))
    }
}
