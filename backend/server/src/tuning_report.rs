//! What a tuning reports, as one type: the tuner writes it, the OpenAPI
//! document describes it (the UI's types are generated from that), and a
//! report stored by an earlier version still reads as it was stored (its
//! fields added since are the ones marked optional).

use serde::Serialize;
use serde_json::Value;
use silc_lab::identify::{Bias, Response};
use silc_lab::observe::Trace;
use silc_lab::realised::{Law, Told};
use silc_lab::tune::Scored;
use utoipa::ToSchema;

use crate::json::FieldChange;

/// A settled tuning's report: the robot as identified from the trial, and
/// the parameters recommended for it (or, in `auto`'s re-check, that the
/// robot responds as before).
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct TuningReport {
    /// The trial (its number) the robot was identified from.
    pub trial: i64,
    pub identified: Identified,
    /// The position measured over the trial and as the identified response
    /// models it, for a plot.
    pub trace: Trace,
    /// The session's parameters as they are, judged on the same models
    /// (absent in a re-check that tuned nothing).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub current: Option<Scored>,
    /// The recommended parameters, and how they did; `null` where no
    /// candidate learned on every model without ringing or a limit, and in
    /// a re-check that tuned nothing.
    #[schema(required = true)]
    pub recommended: Option<Scored>,
    /// How many candidates were tried (absent in a re-check).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub candidates: Option<usize>,
    /// The trials the candidates were judged over (absent in a report
    /// stored before it was said: from trial 1).
    #[serde(default)]
    pub judged: Option<Judged>,
    /// Each field applying the recommendation changes, from → to.
    pub changes: Vec<FieldChange>,
    /// What applying it merges into the session's parameters (`null`:
    /// nothing to apply).
    #[schema(value_type = Option<Object>, required = true)]
    pub overrides: Option<Value>,
    /// `auto`'s re-check found the robot responding as before: nothing
    /// tuned (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unchanged: Option<Unchanged>,
}

/// The robot as one trial showed it.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Identified {
    /// How its position follows its reference: delay, lag, the fit's
    /// residual and the share of the motion it explains.
    pub response: Response,
    /// The force sensor's noise (N), as the learner reads it: after the
    /// sensor's own filter, where it has one (a low-pass of 30 Hz at 1 kHz
    /// reads 0.3 N of noise as about 0.09 N).
    pub noise_n: f64,
    /// What the robot's impedance gives way to (absent in a report stored
    /// before it was identified).
    #[serde(default)]
    pub law: Option<Law>,
    /// The impedance the robot realises, against the session's (absent in
    /// a report stored before it was identified).
    #[serde(default)]
    pub impedance: Option<Told>,
    /// The sensor's bias read over the trial's first ticks before the
    /// robot moved (a session that teaches); `null` where the trial
    /// cannot tell (`bias` says why).
    #[schema(required = true)]
    pub bias_n: Option<f64>,
    /// The bias in words: its uncertainty and the ticks read, or why it is
    /// not identified (absent in a report stored before it was read).
    #[serde(default)]
    pub bias_note: Option<String>,
    /// The bias as found, or why it is not (absent in a report stored
    /// before it was read).
    #[serde(default)]
    pub bias: Option<Bias>,
}

/// The trials a tuning's candidates were judged over, each at the pace
/// the session plans for it.
#[derive(Debug, Clone, Copy, Serialize, ToSchema)]
pub struct Judged {
    pub from_trial: usize,
    pub trials: usize,
}

impl Judged {
    /// [`silc_lab::tune::TRIALS`] trials from `from`.
    pub fn from(from: usize) -> Self {
        Self {
            from_trial: from,
            trials: silc_lab::tune::TRIALS,
        }
    }
}

/// A re-check that found the robot as the tuning of `since_trial` did.
#[derive(Debug, Clone, Copy, Serialize, ToSchema)]
pub struct Unchanged {
    pub since_trial: i64,
    /// The response that tuning identified.
    pub response: Response,
}

impl Identified {
    /// What `observed` found.
    pub fn of(observed: &silc_lab::observe::Observed) -> Self {
        Self {
            response: observed.response,
            noise_n: observed.noise_n,
            law: Some(observed.law),
            impedance: Some(observed.impedance.clone()),
            bias_n: match observed.bias {
                Bias::Identified { bias_n, .. } => Some(bias_n),
                Bias::NotIdentified { .. } => None,
            },
            bias_note: Some(observed.bias.to_string()),
            bias: Some(observed.bias.clone()),
        }
    }
}

/// A ready tuning with changes nobody applied: advised before the session
/// was set to `auto`, which tunes again from its next trial and applies.
pub(crate) fn unapplied(t: &silc_storage::TuningRow) -> bool {
    t.status == "ready"
        && t.applied_at.is_none()
        && t.report
            .as_deref()
            .and_then(|r| serde_json::from_str::<serde_json::Value>(r).ok())
            .and_then(|r| r["changes"].as_array().map(|c| !c.is_empty()))
            .unwrap_or(false)
}
