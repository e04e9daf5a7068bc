//! Per-trial figures: how large the force error was, how much the profile moved.

use serde::{Deserialize, Serialize};

/// Running statistics of the force-error magnitude `|ef|` (the Euclidean norm
/// over the normal axes). Shared by the learner and the simulator so every
/// method is measured the same way.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ErrorStats {
    count: u64,
    sum_abs: f64,
    sum_sq: f64,
    max_abs: f64,
}

impl ErrorStats {
    /// Adds one sample of the error magnitude.
    #[inline]
    pub fn push(&mut self, magnitude: f64) {
        let a = magnitude.abs();
        self.count += 1;
        self.sum_abs += a;
        self.sum_sq += a * a;
        if a > self.max_abs {
            self.max_abs = a;
        }
    }

    /// The number of samples pushed.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Mean magnitude; 0 with no samples.
    pub fn mean_abs(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_abs / self.count as f64
        }
    }

    /// Root mean square; 0 with no samples.
    pub fn rms(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            (self.sum_sq / self.count as f64).sqrt()
        }
    }

    /// Largest magnitude seen; 0 with no samples.
    pub fn max_abs(&self) -> f64 {
        self.max_abs
    }
}

/// The norm of a small vector of per-axis values.
#[inline]
pub fn norm(values: &[f64]) -> f64 {
    match values {
        [a] => a.abs(),
        _ => values.iter().map(|v| v * v).sum::<f64>().sqrt(),
    }
}

/// What one trial achieved, as the learner saw it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrialMetrics {
    /// Ticks in the trial.
    pub samples: u64,
    /// Mean of `|f − fd|` over the trial (N).
    pub mean_abs_force_error_n: f64,
    /// Root mean square of `|f − fd|` (N).
    pub rms_force_error_n: f64,
    /// Largest `|f − fd|` (N).
    pub max_abs_force_error_n: f64,
    /// RMS over the grid nodes (and axes) of the change of the learned profile
    /// from the previous trial (m).
    pub profile_change_rms_m: f64,
    /// Fraction of grid nodes the trial wrote (0–1).
    pub coverage: f64,
}
