//! The environment as a session's trials show it: per grid cell, the force
//! against the position over the trials is a line, `f = ke·(x − x0)`. Two
//! trials along different paths fix it; more are fitted by least squares.
//! Cells where the trials ran too close together say little about the
//! slope: they are marked and take the median stiffness.

use serde::{Deserialize, Serialize};
use silc_learner::Grid;

use crate::LabError;

/// The least spread of positions over the trials (m) for a cell's slope to
/// be trusted.
pub const MIN_SPREAD_M: f64 = 1e-3;

/// One trial's samples along the path (one normal axis).
#[derive(Debug, Clone, Copy)]
pub struct TrialSamples<'a> {
    pub s_m: &'a [f64],
    pub x_m: &'a [f64],
    pub f_n: &'a [f64],
}

/// One trial's samples as owned columns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrialColumns {
    pub s_m: Vec<f64>,
    pub x_m: Vec<f64>,
    pub f_n: Vec<f64>,
}

impl TrialColumns {
    pub fn view(&self) -> TrialSamples<'_> {
        TrialSamples {
            s_m: &self.s_m,
            x_m: &self.x_m,
            f_n: &self.f_n,
        }
    }

    /// The first normal axis of a trial's samples (stored or simulated).
    pub fn from_samples(samples: &[silc_learner::TrialSample]) -> Self {
        Self {
            s_m: samples.iter().map(|r| r.s_m).collect(),
            x_m: samples.iter().map(|r| r.position_m[0]).collect(),
            f_n: samples.iter().map(|r| r.force_n[0]).collect(),
        }
    }
}

/// `ke(s)` and `x0(s)` per grid node, with how far each can be trusted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub grid: Grid,
    pub stiffness_n_m: Vec<f64>,
    pub rest_m: Vec<f64>,
    /// Whether the node's trials differed enough (≥ 1 mm of spread) to
    /// give its own stiffness; the others carry the median.
    pub confident: Vec<bool>,
    /// Trials that had samples.
    pub trials: usize,
    pub summary: EstimateSummary,
}

/// The estimate in a few numbers.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateSummary {
    /// Share of the nodes with their own stiffness (0–1).
    pub confident_fraction: f64,
    pub stiffness_median_n_m: f64,
    pub stiffness_min_n_m: f64,
    pub stiffness_max_n_m: f64,
    /// Root mean square of the fit's force residual (N), over confident
    /// nodes.
    pub residual_rms_n: f64,
}

impl Estimate {
    /// [`from_trials`](Self::from_trials) on owned columns.
    ///
    /// # Errors
    /// As `from_trials`.
    pub fn from_columns(grid: Grid, trials: &[TrialColumns]) -> Result<Self, LabError> {
        let views: Vec<TrialSamples<'_>> = trials.iter().map(TrialColumns::view).collect();
        Self::from_trials(grid, &views)
    }

    /// Fits the environment on `grid` from `trials`.
    ///
    /// # Errors
    /// Samples of different lengths or non-finite; fewer than two trials, or
    /// trials so alike that no cell has a slope.
    pub fn from_trials(grid: Grid, trials: &[TrialSamples<'_>]) -> Result<Self, LabError> {
        let n = grid.nodes();
        let (bins, used) = bin_trials(&grid, trials)?;
        if used < 2 {
            return Err(LabError::invalid(
                "trials",
                "the estimate needs at least two trials with samples",
            ));
        }
        let mut stiffness = vec![f64::NAN; n];
        let mut rest = vec![f64::NAN; n];
        let mut confident = vec![false; n];
        let mut means = vec![(f64::NAN, f64::NAN); n];
        let (mut res_sq, mut res_count) = (0.0, 0usize);
        for i in 0..n {
            let pts: Vec<(f64, f64)> = (0..trials.len())
                .filter_map(|k| {
                    let b = bins[k * n + i];
                    (b[2] > 0.0).then(|| (b[0] / b[2], b[1] / b[2]))
                })
                .collect();
            if pts.is_empty() {
                continue;
            }
            let m = pts.len() as f64;
            let mx = pts.iter().map(|p| p.0).sum::<f64>() / m;
            let mf = pts.iter().map(|p| p.1).sum::<f64>() / m;
            means[i] = (mx, mf);
            let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
            let sxf: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - mf)).sum();
            let spread = (sxx / m).sqrt();
            if pts.len() >= 2 && spread >= MIN_SPREAD_M {
                let ke = sxf / sxx;
                if ke.is_finite() && ke > 0.0 {
                    stiffness[i] = ke;
                    rest[i] = mx - mf / ke;
                    confident[i] = true;
                    for p in &pts {
                        res_sq += (p.1 - ke * (p.0 - rest[i])).powi(2);
                        res_count += 1;
                    }
                }
            }
        }
        let mut good: Vec<f64> = stiffness
            .iter()
            .copied()
            .filter(|k| k.is_finite())
            .collect();
        if good.is_empty() {
            return Err(LabError::invalid(
                "trials",
                format!(
                    "the trials ran along the same path (under {} mm apart everywhere): \
                     two trials along different paths are needed",
                    MIN_SPREAD_M * 1e3
                ),
            ));
        }
        good.sort_by(f64::total_cmp);
        let median = good[good.len() / 2];
        // Unmarked nodes: the median stiffness through their mean point;
        // nodes no trial reached: their neighbours' rest position.
        for i in 0..n {
            if !confident[i] {
                stiffness[i] = median;
                let (mx, mf) = means[i];
                rest[i] = if mx.is_finite() {
                    mx - mf / median
                } else {
                    f64::NAN
                };
            }
        }
        fill_gaps(&mut rest);
        let count = confident.iter().filter(|&&c| c).count();
        Ok(Self {
            grid,
            stiffness_n_m: stiffness,
            rest_m: rest,
            trials: used,
            summary: EstimateSummary {
                confident_fraction: count as f64 / n as f64,
                stiffness_median_n_m: median,
                stiffness_min_n_m: good[0],
                stiffness_max_n_m: good[good.len() - 1],
                residual_rms_n: if res_count > 0 {
                    (res_sq / res_count as f64).sqrt()
                } else {
                    0.0
                },
            },
            confident,
        })
    }
}

/// Replaces NaNs by linear interpolation between the nearest finite
/// neighbours (held at the ends).
fn fill_gaps(values: &mut [f64]) {
    let known: Vec<usize> = (0..values.len())
        .filter(|&i| values[i].is_finite())
        .collect();
    let (Some(&first), Some(&last)) = (known.first(), known.last()) else {
        values.fill(0.0);
        return;
    };
    for i in 0..values.len() {
        if values[i].is_finite() {
            continue;
        }
        values[i] = if i < first {
            values[first]
        } else if i > last {
            values[last]
        } else {
            let after = known[known.partition_point(|&k| k < i)];
            let before = known[known.partition_point(|&k| k < i) - 1];
            let w = (i - before) as f64 / (after - before) as f64;
            values[before] + w * (values[after] - values[before])
        };
    }
}

/// Each trial's samples binned by grid node: per trial and node, `[Σx, Σf,
/// count]` (trial-major), and how many trials had samples.
fn bin_trials(
    grid: &Grid,
    trials: &[TrialSamples<'_>],
) -> Result<(Vec<[f64; 3]>, usize), LabError> {
    let n = grid.nodes();
    // Per trial and node: Σx, Σf, count.
    let mut bins = vec![[0.0f64; 3]; n * trials.len()];
    let mut used = 0;
    for (k, t) in trials.iter().enumerate() {
        if t.s_m.len() != t.x_m.len() || t.s_m.len() != t.f_n.len() {
            return Err(LabError::invalid(
                format!("trials[{k}]"),
                "s, x and f must have one value per sample",
            ));
        }
        if t.s_m.is_empty() {
            continue;
        }
        used += 1;
        for ((&s, &x), &f) in t.s_m.iter().zip(t.x_m).zip(t.f_n) {
            if !(s.is_finite() && x.is_finite() && f.is_finite()) {
                return Err(LabError::invalid(
                    format!("trials[{k}]"),
                    "samples must be finite",
                ));
            }
            let i = (s / grid.cell).round().clamp(0.0, (n - 1) as f64) as usize;
            let b = &mut bins[k * n + i];
            b[0] += x;
            b[1] += f;
            b[2] += 1.0;
        }
    }
    Ok((bins, used))
}
