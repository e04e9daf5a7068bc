//! The methods compared: sILC and the paper's three baselines, behind one
//! trial interface.

use serde::{Deserialize, Serialize};
use silc_learner::{Impedance, Learner, LearnerError, Sample, SecondOrder};

use crate::error::{SimError, positive};

/// A method that turns the robot's state into references.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Spatial ILC: the learned profile is indexed by `s` (the method).
    Silc,
    /// The same law indexed by time since the trial began.
    TimeIlc,
    /// Impedance control eq. (32) with zero stiffness: no learning.
    Impedance,
    /// The RBF-network intention estimator updated in time (paper §V).
    Rbfnn,
    /// A demonstration: the robot follows the push with no learning, its
    /// reference a mass and damper without stiffness (zero-gravity guidance).
    Passive,
}

impl Method {
    /// Every method, in the paper's order.
    pub const ALL: [Method; 5] = [
        Method::Silc,
        Method::TimeIlc,
        Method::Impedance,
        Method::Rbfnn,
        Method::Passive,
    ];

    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::Silc => "silc",
            Self::TimeIlc => "time-ilc",
            Self::Impedance => "impedance",
            Self::Rbfnn => "rbfnn",
            Self::Passive => "passive",
        }
    }

    /// Parses a name as [`Method::name`] writes it.
    ///
    /// # Errors
    /// An unknown name.
    pub fn parse(name: &str) -> Result<Self, SimError> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| {
                SimError::invalid(
                    "method",
                    format!(
                        "unknown method {name:?}; known: silc, time-ilc, impedance, rbfnn, passive"
                    ),
                )
            })
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The RBF network of the intention-estimation baseline: the person's wanted
/// offset is estimated as `x̂h = Σ wᵢ·exp(−‖z − μᵢ‖²/η²)` with the input
/// `z = (x, ẋ)` of the axis, and the weights adapt in time as
/// `ẇᵢ = −α·Sᵢ(z)·ef`, so that the estimate moves against the push.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RbfnnSpec {
    #[serde(default = "rbf_defaults::nodes")]
    pub nodes: usize,
    #[serde(default)]
    pub centre: f64,
    #[serde(default = "rbf_defaults::width")]
    pub width: f64,
    /// `α`, the adaptation rate.
    #[serde(default = "rbf_defaults::rate")]
    pub adaptation_rate: f64,
}

mod rbf_defaults {
    pub fn nodes() -> usize {
        8
    }
    pub fn width() -> f64 {
        1.0
    }
    pub fn rate() -> f64 {
        0.005
    }
}

impl Default for RbfnnSpec {
    fn default() -> Self {
        Self {
            nodes: rbf_defaults::nodes(),
            centre: 0.0,
            width: rbf_defaults::width(),
            adaptation_rate: rbf_defaults::rate(),
        }
    }
}

impl RbfnnSpec {
    /// Checks the numbers.
    ///
    /// # Errors
    /// No nodes, more than 1024, a width or rate that is not positive.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        if self.nodes == 0 || self.nodes > 1024 {
            return Err(SimError::invalid(
                format!("{field}.nodes"),
                "must be between 1 and 1024",
            ));
        }
        silc_learner::error::finite(&format!("{field}.centre"), self.centre)?;
        positive(&format!("{field}.width"), self.width)?;
        positive(&format!("{field}.adaptation_rate"), self.adaptation_rate)?;
        Ok(())
    }
}

/// The running RBF estimator.
#[derive(Debug, Clone)]
pub struct Rbfnn {
    spec: RbfnnSpec,
    /// Weights, `nodes` per axis; kept from trial to trial (online learning).
    weights: Vec<Vec<f64>>,
    references: Vec<f64>,
}

impl Rbfnn {
    pub fn new(spec: RbfnnSpec, axes: usize) -> Self {
        Self {
            spec,
            weights: vec![vec![0.0; spec.nodes]; axes],
            references: vec![0.0; axes],
        }
    }

    fn tick(&mut self, sample: &Sample<'_>, force_error: &[f64], dt_s: f64) -> &[f64] {
        let spec = &self.spec;
        for (i, w) in self.weights.iter_mut().enumerate() {
            let z = [sample.position_m[i], sample.velocity_m_s[i]];
            let d2 = (z[0] - spec.centre).powi(2) + (z[1] - spec.centre).powi(2);
            // All centres coincide by default (μᵢ = 0), so every node sees the
            // same activation; they are kept separate to allow other centres.
            let activation = (-d2 / (spec.width * spec.width)).exp();
            let mut estimate = 0.0;
            for wk in w.iter_mut() {
                *wk -= spec.adaptation_rate * activation * force_error[i] * dt_s;
                estimate += *wk * activation;
            }
            self.references[i] = estimate;
        }
        &self.references
    }
}

/// One method's state over a run.
#[derive(Debug, Clone)]
pub enum Controller {
    /// sILC or time-based ILC: both are the learner, indexed differently.
    Learning(Box<Learner>),
    /// Impedance control: a constant reference (the initial path).
    Impedance {
        references: Vec<f64>,
    },
    Rbfnn(Rbfnn),
    /// A demonstration: per axis, the reference's start and its motion
    /// under `m·ÿ + c·ẏ = −ef`.
    Passive {
        model: Impedance,
        start: Vec<f64>,
        motion: Vec<SecondOrder>,
        references: Vec<f64>,
    },
}

impl Controller {
    /// A demonstration controller: the reference moves as a mass `m` with
    /// damping `c` (not scaled by the speed) under the push, no stiffness.
    pub fn passive(model: Impedance, axes: usize) -> Self {
        Self::Passive {
            model: Impedance {
                stiffness_n_m: 0.0,
                ..model
            },
            start: vec![0.0; axes],
            motion: vec![SecondOrder::default(); axes],
            references: vec![0.0; axes],
        }
    }

    /// Where the robot starts the next trial, per axis: the learned
    /// profile's start, the constant reference, or the nominal path.
    pub fn start_offsets(&self, axes: usize) -> Vec<f64> {
        match self {
            Self::Learning(l) => (0..axes).map(|i| l.start_offset(i, 0.0)).collect(),
            Self::Impedance { references } => references.clone(),
            Self::Passive { start, .. } => start.clone(),
            Self::Rbfnn(_) => vec![0.0; axes],
        }
    }

    /// Starts a trial at `t0_s`.
    pub fn begin_trial(&mut self, t0_s: f64) {
        match self {
            Self::Learning(l) => l.begin_trial(t0_s),
            Self::Passive {
                start,
                motion,
                references,
                ..
            } => {
                references.clone_from(start);
                motion.fill(SecondOrder::default());
            }
            _ => {}
        }
    }

    /// The references for this tick.
    ///
    /// # Errors
    /// A sample the learner refuses.
    #[inline]
    pub fn tick(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
        dt_s: f64,
    ) -> Result<&[f64], LearnerError> {
        match self {
            Self::Learning(l) => l.tick(sample),
            Self::Impedance { references } => Ok(references),
            Self::Rbfnn(n) => Ok(n.tick(sample, force_error, dt_s)),
            Self::Passive {
                model,
                start,
                motion,
                references,
            } => {
                for (i, m) in motion.iter_mut().enumerate() {
                    if !force_error[i].is_finite() {
                        return Err(LearnerError::NotFinite {
                            field: format!("force_n[{i}]"),
                            value: force_error[i],
                        });
                    }
                    m.step(model, 1.0, -force_error[i], dt_s);
                    references[i] = start[i] + m.y;
                }
                Ok(references)
            }
        }
    }

    /// Ends the trial.
    pub fn end_trial(&mut self) {
        if let Self::Learning(l) = self {
            l.end_trial();
        }
    }

    /// Ends a trial cut short: a learner forgets what it learned in it.
    pub fn abort_trial(&mut self) {
        if let Self::Learning(l) = self {
            l.discard_trial();
        }
    }

    /// The learner, for the learning methods.
    pub fn learner(&self) -> Option<&Learner> {
        match self {
            Self::Learning(l) => Some(l),
            _ => None,
        }
    }
}
