//! What a sweep simulates: one session's path, environment and learner, and
//! the variants of it.
//!
//! The session model is the simulator's surface experiment on one normal
//! axis, with every function tabulated on the learner's grid: the robot's
//! closed loop eq. (10), the environment `f = ke(s)·(x − x0(s))` (a surface,
//! or a teacher as the spring the estimate finds), the force filter eq. (15),
//! the learning law eq. (21) and the reference eq. (18), at the control rate,
//! one constant speed per trial.

use serde::{Deserialize, Serialize};
use silc_learner::{Grid, NominalPath, PlannedSpeed, Profile, Robustness, TeachingSession};
use silc_sim::{EnvironmentSpec, ScenarioConfig, SpeedProfile};

use crate::LabError;
use crate::estimate::Estimate;

/// The floor of the paper's speed profiles (m/s), as the simulator has it.
pub const MIN_TRIAL_SPEED_M_S: f64 = silc_sim::speed::PAPER_MIN_SPEED_M_S;

/// The session every variant is a variant of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionModel {
    pub grid: Grid,
    pub rate_hz: f64,
    pub min_speed_m_s: f64,
    pub reference_time_constant_s: f64,
    /// Trials per variant.
    pub trials: u32,
    /// A variant has converged at the first trial whose mean |f − fd| is
    /// below this (N): the session's accept threshold.
    pub threshold_n: f64,
    /// `ke(s)` (N/m), `x0(s)` (m), `fd(s)` (N) and the initial path (m),
    /// one value per grid node.
    pub stiffness_n_m: Vec<f64>,
    pub rest_m: Vec<f64>,
    pub desired_n: Vec<f64>,
    pub initial_m: Vec<f64>,
    /// The session's own parameters, the centre of a sweep.
    pub nominal: Variant,
    /// The learner's robustness tools, as the session has them (swept on
    /// the CPU path, which runs the learner itself).
    #[serde(default = "plain")]
    pub robustness: Robustness,
}

fn plain() -> Robustness {
    Robustness::PLAIN
}

/// One variant of the session: the learner's parameters, the environment's
/// scale, the speed of each trial and the sensor's noise.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// `λ` (m/N).
    pub learning_rate_m_n: f64,
    /// The target impedance `m, c, k` (filter and robot alike).
    pub mass_kg: f64,
    pub damping_n_s_m: f64,
    pub stiffness_n_m: f64,
    /// `ke(s)` and `x0(s)` of the session, scaled.
    pub environment_scale: f64,
    pub rest_scale: f64,
    /// Trial `j` (1, 2, …) runs at `max(speed + speed_change·j, 0.05)` m/s.
    pub speed_m_s: f64,
    pub speed_change_m_s: f64,
    /// Standard deviation of the force sensor's noise (N).
    pub noise_n: f64,
    pub seed: u32,
}

impl Variant {
    /// The speed of trial `j` (1-based).
    pub fn trial_speed(&self, j: u32) -> f64 {
        (self.speed_m_s + self.speed_change_m_s * f64::from(j)).max(MIN_TRIAL_SPEED_M_S)
    }

    /// Checks every number.
    ///
    /// # Errors
    /// The first field that is not finite and positive (non-negative for
    /// the noise, any finite speed change).
    pub fn validate(&self, field: &str) -> Result<(), LabError> {
        for (name, v) in [
            ("learning_rate_m_n", self.learning_rate_m_n),
            ("mass_kg", self.mass_kg),
            ("damping_n_s_m", self.damping_n_s_m),
            ("stiffness_n_m", self.stiffness_n_m),
            ("environment_scale", self.environment_scale),
            ("rest_scale", self.rest_scale),
            ("speed_m_s", self.speed_m_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(LabError::invalid(
                    format!("{field}.{name}"),
                    format!("must be finite and > 0, got {v}"),
                ));
            }
        }
        if !self.speed_change_m_s.is_finite() {
            return Err(LabError::invalid(
                format!("{field}.speed_change_m_s"),
                "must be finite",
            ));
        }
        if !(self.noise_n.is_finite() && self.noise_n >= 0.0) {
            return Err(LabError::invalid(
                format!("{field}.noise_n"),
                "must be finite and ≥ 0",
            ));
        }
        Ok(())
    }
}

impl SessionModel {
    /// The model of a scenario: its environment tabulated on its grid (or
    /// the estimate's, where one is given), its parameters as the nominal
    /// variant.
    ///
    /// # Errors
    /// A 3-D path (the lab models one normal axis), an invalid scenario.
    pub fn from_scenario(
        config: &ScenarioConfig,
        trials: u32,
        threshold_n: f64,
        estimate: Option<&Estimate>,
    ) -> Result<Self, LabError> {
        config.validate()?;
        let (path, grid) = one_axis_grid(&config.session())?;
        let nodes: Vec<f64> = grid.node_positions().collect();
        let (stiffness_n_m, rest_m) = match (estimate, &config.environment) {
            (Some(e), _) => {
                let t = estimated(e, grid)?;
                (t.stiffness_n_m, t.rest_m)
            }
            (
                None,
                EnvironmentSpec::Surface {
                    stiffness_n_m,
                    rest_position_m,
                    ..
                },
            ) => (
                nodes.iter().map(|&s| stiffness_n_m.eval(s)).collect(),
                nodes.iter().map(|&s| rest_position_m[0].eval(s)).collect(),
            ),
            (None, EnvironmentSpec::Teacher(spec)) => {
                // The teacher as the spring it is about where it wants the
                // robot (its damping and lag are not modelled).
                let teacher = silc_sim::teacher::Teacher::new(spec.clone(), &path, 1)?;
                (
                    vec![teacher.stiffness(); nodes.len()],
                    nodes.iter().map(|&s| teacher.wanted_at(s)).collect(),
                )
            }
        };
        let environment = Tables {
            stiffness_n_m,
            rest_m,
        };
        let pace = linear_speed(&config.speed, path.length());
        Self::on_grid(
            &config.session(),
            grid,
            pace,
            config.force_noise_n,
            (trials, threshold_n),
            environment,
        )
    }

    /// The model of a session on a robot with no simulated world: its
    /// environment as estimated from its trials, at `speed_m_s` (its
    /// planned pace's `a + b·j`, or the pace its trials went at).
    ///
    /// # Errors
    /// A 3-D path, an invalid session, an estimate on another grid.
    pub fn from_estimate(
        session: &TeachingSession,
        speed_m_s: (f64, f64),
        trials: u32,
        threshold_n: f64,
        estimate: &Estimate,
    ) -> Result<Self, LabError> {
        session.validate()?;
        let (_, grid) = one_axis_grid(session)?;
        let environment = estimated(estimate, grid)?;
        Self::on_grid(
            session,
            grid,
            speed_m_s,
            0.0,
            (trials, threshold_n),
            environment,
        )
    }

    /// The model of `session` on `grid` against `environment`, at the pace
    /// `a + b·j`, with sensor noise; `(trials, threshold)` per variant.
    fn on_grid(
        session: &TeachingSession,
        grid: Grid,
        (speed_m_s, speed_change_m_s): (f64, f64),
        noise_n: f64,
        (trials, threshold_n): (u32, f64),
        environment: Tables,
    ) -> Result<Self, LabError> {
        let nodes: Vec<f64> = grid.node_positions().collect();
        let fd = session.desired_forces(1).remove(0);
        let initial = session.initial_profiles(grid, 1)?.remove(0);
        Ok(Self {
            grid,
            rate_hz: session.rate_hz,
            min_speed_m_s: session.min_speed_m_s,
            reference_time_constant_s: session.reference_time_constant_s,
            trials,
            threshold_n,
            stiffness_n_m: environment.stiffness_n_m,
            rest_m: environment.rest_m,
            desired_n: nodes.iter().map(|&s| fd.eval(s)).collect(),
            initial_m: initial.values().to_vec(),
            nominal: Variant {
                learning_rate_m_n: session.learning_rate_m_n,
                mass_kg: session.impedance.mass_kg,
                damping_n_s_m: session.impedance.damping_n_s_m,
                stiffness_n_m: session.impedance.stiffness_n_m,
                environment_scale: 1.0,
                rest_scale: 1.0,
                speed_m_s,
                speed_change_m_s,
                noise_n,
                seed: 0,
            },
            robustness: session.robustness,
        })
    }

    /// Checks the model's numbers.
    ///
    /// # Errors
    /// Tables of the wrong length or with non-finite values, a
    /// non-positive stiffness, rate, threshold or trial count out of range.
    pub fn validate(&self) -> Result<(), LabError> {
        let n = self.grid.nodes();
        for (name, table) in [
            ("stiffness_n_m", &self.stiffness_n_m),
            ("rest_m", &self.rest_m),
            ("desired_n", &self.desired_n),
            ("initial_m", &self.initial_m),
        ] {
            if table.len() != n {
                return Err(LabError::invalid(
                    name,
                    format!("needs {n} values (one per grid node), got {}", table.len()),
                ));
            }
            if let Some(i) = table.iter().position(|v| !v.is_finite()) {
                return Err(LabError::invalid(format!("{name}[{i}]"), "must be finite"));
            }
        }
        if let Some(i) = self.stiffness_n_m.iter().position(|&k| k <= 0.0) {
            return Err(LabError::invalid(
                format!("stiffness_n_m[{i}]"),
                "must be > 0",
            ));
        }
        if !(1..=MAX_TRIALS).contains(&self.trials) {
            return Err(LabError::invalid(
                "trials",
                format!("must be 1 to {MAX_TRIALS}"),
            ));
        }
        for (name, v) in [
            ("rate_hz", self.rate_hz),
            ("min_speed_m_s", self.min_speed_m_s),
            ("reference_time_constant_s", self.reference_time_constant_s),
            ("threshold_n", self.threshold_n),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(LabError::invalid(
                    name,
                    format!("must be finite and > 0, got {v}"),
                ));
            }
        }
        self.robustness.validate("robustness")?;
        self.nominal.validate("nominal")
    }

    /// The ticks a variant's trials take in all: the work it is.
    pub fn ticks(&self, v: &Variant) -> f64 {
        (1..=self.trials)
            .map(|j| (self.grid.length / (v.trial_speed(j) / self.rate_hz)).ceil() + 1.0)
            .sum()
    }

    /// The tables as learner profiles (for the CPU path).
    pub(crate) fn profile(&self, values: &[f64]) -> Profile {
        Profile::from_values(self.grid, values.to_vec()).expect("validated tables")
    }
}

/// The most trials per variant.
pub const MAX_TRIALS: u32 = 50;

/// A session's path and grid, where the lab can model it (one normal axis).
fn one_axis_grid(session: &TeachingSession) -> Result<(NominalPath, Grid), LabError> {
    let path = NominalPath::new(&session.path)?;
    if path.normal_axes() != 1 {
        return Err(LabError::invalid(
            "scenario.path",
            "the tuning lab models 2-D paths (one normal axis)",
        ));
    }
    let grid = Grid::new(path.length(), session.grid_cell_m)?;
    Ok((path, grid))
}

/// An estimate's tables, where it lies on `grid`.
fn estimated(estimate: &Estimate, grid: Grid) -> Result<Tables, LabError> {
    if estimate.grid != grid {
        return Err(LabError::invalid(
            "estimate",
            "lies on a different grid than the session's",
        ));
    }
    Ok(Tables {
        stiffness_n_m: estimate.stiffness_n_m.clone(),
        rest_m: estimate.rest_m.clone(),
    })
}

/// The environment on the grid: `ke(s)` and `x0(s)` at each node.
struct Tables {
    stiffness_n_m: Vec<f64>,
    rest_m: Vec<f64>,
}

/// The session's speed profile as `a + b·j`: exact for the paper's linear
/// profiles, the mean speed (and no change) otherwise.
fn linear_speed(profile: &SpeedProfile, length_m: f64) -> (f64, f64) {
    match profile {
        SpeedProfile::Planned(PlannedSpeed::Linear { a_m_s, b_m_s }) => (*a_m_s, *b_m_s),
        SpeedProfile::Planned(PlannedSpeed::Constant { speed_m_s }) => (*speed_m_s, 0.0),
        SpeedProfile::Planned(PlannedSpeed::Table { speeds_m_s }) => (
            speeds_m_s.iter().sum::<f64>() / speeds_m_s.len() as f64,
            0.0,
        ),
        SpeedProfile::HumanLike(_) => (profile.plan(1, length_m).mean_speed(length_m), 0.0),
    }
}
