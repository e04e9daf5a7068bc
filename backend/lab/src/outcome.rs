//! What a variant's trials came to: trials to converge, the peak force,
//! and whether learning oscillated or went unstable. The same rules for
//! both paths, applied to what each simulated.

use serde::{Deserialize, Serialize};

/// A force error past this (N) is a blow-up: the variant is stopped there.
pub const BLOW_UP_N: f64 = 1e6;

/// A rise of the mean force error from one trial to the next by more than
/// this fraction counts toward oscillation.
const RISE: f64 = 0.02;

/// The raw figures of one variant, per trial.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Mean |f − fd| of each trial simulated (N).
    pub mean_force_n: Vec<f64>,
    /// Largest |f − fd| of each trial (N).
    pub peak_force_n: Vec<f64>,
    /// The trial in which the force blew up, where it did.
    pub blew_up_at: Option<u32>,
}

impl Trace {
    pub(crate) fn push_trial(&mut self, sum: f64, count: u64, peak: f64) {
        self.mean_force_n
            .push(if count == 0 { peak } else { sum / count as f64 });
        self.peak_force_n.push(peak);
    }
}

/// How learning went.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema), schema(as = VariantStatus))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Below the threshold from some trial on, and stayed there.
    Converged,
    /// Falling, but not below the threshold within the trials.
    Slow,
    /// The error rose again, more than once, above the threshold.
    Oscillating,
    /// The force blew up or ended well above its best.
    Unstable,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::Slow => "slow",
            Self::Oscillating => "oscillating",
            Self::Unstable => "unstable",
        }
    }
}

/// One variant's result.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema), schema(as = VariantOutcome))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The first trial from which the mean force error stays below the
    /// threshold.
    #[cfg_attr(feature = "openapi", schema(required = true))]
    pub trials_to_converge: Option<u32>,
    /// The largest |f − fd| of all its trials (N).
    pub peak_force_n: f64,
    /// The last trial's mean |f − fd| (N).
    pub final_mean_force_n: f64,
    pub status: Status,
}

impl Outcome {
    /// Classifies `trace` against the session's `threshold_n`.
    pub fn of(trace: &Trace, threshold_n: f64) -> Self {
        let means = &trace.mean_force_n;
        let last = means.last().copied().unwrap_or(f64::NAN);
        let peak = trace.peak_force_n.iter().fold(0.0f64, |m, &p| {
            if p.is_nan() { f64::INFINITY } else { m.max(p) }
        });
        let best = means.iter().copied().fold(f64::INFINITY, f64::min);
        let trials_to_converge = (0..means.len())
            .find(|&i| means[i..].iter().all(|&m| m < threshold_n))
            .map(|i| i as u32 + 1);
        let rises = means
            .windows(2)
            .filter(|w| w[1] > w[0] * (1.0 + RISE) && w[1] >= threshold_n)
            .count();
        let status = if trace.blew_up_at.is_some()
            || !last.is_finite()
            || (means.len() >= 3 && last > 2.0 * best && last >= threshold_n)
        {
            Status::Unstable
        } else if rises >= 2 {
            Status::Oscillating
        } else if trials_to_converge.is_some() {
            Status::Converged
        } else {
            Status::Slow
        };
        Self {
            trials_to_converge,
            peak_force_n: peak,
            final_mean_force_n: last,
            status,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(means: &[f64]) -> Trace {
        Trace {
            mean_force_n: means.to_vec(),
            peak_force_n: means.iter().map(|m| 2.0 * m).collect(),
            blew_up_at: None,
        }
    }

    #[test]
    fn statuses() {
        let t = 0.05;
        let o = Outcome::of(&trace(&[1.0, 0.3, 0.04, 0.01]), t);
        assert_eq!(
            (o.status, o.trials_to_converge),
            (Status::Converged, Some(3))
        );
        assert_eq!(o.peak_force_n, 2.0);
        // Below once, then back above: not converged at 2.
        let o = Outcome::of(&trace(&[1.0, 0.04, 0.06, 0.03]), t);
        assert_eq!(o.trials_to_converge, Some(4));
        assert_eq!(
            Outcome::of(&trace(&[1.0, 0.5, 0.3, 0.2]), t).status,
            Status::Slow
        );
        assert_eq!(
            Outcome::of(&trace(&[1.0, 0.5, 0.8, 0.4, 0.7, 0.3]), t).status,
            Status::Oscillating
        );
        assert_eq!(
            Outcome::of(&trace(&[1.0, 0.5, 0.9, 1.5]), t).status,
            Status::Unstable
        );
        let mut blown = trace(&[1.0, 40.0]);
        blown.blew_up_at = Some(2);
        assert_eq!(Outcome::of(&blown, t).status, Status::Unstable);
    }
}
