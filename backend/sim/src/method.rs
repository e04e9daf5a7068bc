//! The methods compared: sILC and the paper's three baselines, each a
//! [`Controller`] (the learner itself for sILC and the time-indexed ILC; the
//! impedance baseline and the RBF network here; the demonstration is the
//! core's [`Demonstration`](silc_learner::Demonstration)).

use serde::{Deserialize, Serialize};
use silc_learner::{Controller, LearnerError, Sample};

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
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RbfnnSpec {
    #[serde(default = "rbf_defaults::nodes")]
    #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 1024))]
    pub nodes: usize,
    #[serde(default)]
    pub centre: f64,
    #[serde(default = "rbf_defaults::width")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
    pub width: f64,
    /// `α`, the adaptation rate.
    #[serde(default = "rbf_defaults::rate")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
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

    fn estimate(&mut self, sample: &Sample<'_>, force_error: &[f64], dt_s: f64) -> &[f64] {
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

impl Controller for Rbfnn {
    fn start_offsets(&self, axes: usize) -> Vec<f64> {
        vec![0.0; axes]
    }

    fn begin_trial(&mut self, _t0_s: f64) {}

    fn tick(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
        dt_s: f64,
    ) -> Result<&[f64], LearnerError> {
        silc_learner::error::finite_forces(force_error)?;
        Ok(self.estimate(sample, force_error, dt_s))
    }

    fn end_trial(&mut self) {}

    fn abort_trial(&mut self) {}
}

/// Impedance control eq. (32): a constant reference (the initial path's
/// start), no learning.
#[derive(Debug, Clone)]
pub struct ConstantReference {
    pub references: Vec<f64>,
}

impl Controller for ConstantReference {
    fn start_offsets(&self, _axes: usize) -> Vec<f64> {
        self.references.clone()
    }

    fn begin_trial(&mut self, _t0_s: f64) {}

    fn tick(
        &mut self,
        _sample: &Sample<'_>,
        _force_error: &[f64],
        _dt_s: f64,
    ) -> Result<&[f64], LearnerError> {
        Ok(&self.references)
    }

    fn end_trial(&mut self) {}

    fn abort_trial(&mut self) {}
}
