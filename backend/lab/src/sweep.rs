//! A sweep: variants of a session on a grid of λ against the speed change
//! from trial to trial (the paper's speed-up/speed-down comparison,
//! generalised), each cell with replicates that jitter the impedance, the
//! environment and the noise; its heat map and the λ it recommends.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use silc_learner::Robustness;

use crate::LabError;
use crate::model::{MAX_TRIALS, SessionModel, Variant};
use crate::outcome::{Outcome, Status, Trace};

/// The most variants one sweep may have.
pub const MAX_VARIANTS: usize = 100_000;
/// The most control ticks one sweep may simulate in all (a sweep of
/// 10 000 variants × 10 trials of `surface-fd0` is about 8·10⁹).
pub const MAX_TICKS: f64 = 2e10;

/// What to sweep. Every field has a default from the session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepSpec {
    /// Variants in all (rounded down to whole replicates of the grid).
    pub variants: usize,
    /// Trials per variant; the session's trial count if absent.
    pub trials: Option<u32>,
    /// λ from, to (m/N), log-spaced; a tenth to a hundred times the
    /// session's.
    pub learning_rate_range_m_n: Option<[f64; 2]>,
    /// Speed change per trial from, to (m/s); by default symmetric, wide
    /// enough for the session's own change and for half its speed over the
    /// trials.
    pub speed_change_range_m_s: Option<[f64; 2]>,
    pub learning_rate_steps: usize,
    pub speed_change_steps: usize,
    /// Replicates beyond the first jitter `m, c, k` by up to this fraction,
    /// the environment's stiffness and rest path by up to
    /// `environment_spread`, and add noise up to `noise_n`.
    pub impedance_spread: f64,
    pub environment_spread: f64,
    pub noise_n: f64,
    pub seed: u64,
    /// The learner's robustness tools for every variant; `None`: the
    /// session's. (Variants with tools run on the CPU path.)
    pub robustness: Option<Robustness>,
}

impl Default for SweepSpec {
    fn default() -> Self {
        Self {
            variants: 2000,
            trials: None,
            learning_rate_range_m_n: None,
            speed_change_range_m_s: None,
            learning_rate_steps: 25,
            speed_change_steps: 20,
            impedance_spread: 0.1,
            environment_spread: 0.2,
            noise_n: 0.0,
            seed: 1,
            robustness: None,
        }
    }
}

/// A sweep ready to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub model: SessionModel,
    pub learning_rates: Vec<f64>,
    pub speed_changes: Vec<f64>,
    pub replicates: usize,
    /// Row-major over (speed change, λ, replicate); the last one is the
    /// session's own parameters.
    pub variants: Vec<Variant>,
}

/// The map's size checked: its steps, the variants (at least one per
/// cell), the spreads; the number of cells.
fn check_counts(spec: &SweepSpec) -> Result<usize, LabError> {
    let (nl, nb) = (spec.learning_rate_steps, spec.speed_change_steps);
    for (field, n) in [("learning_rate_steps", nl), ("speed_change_steps", nb)] {
        if !(1..=200).contains(&n) {
            return Err(LabError::invalid(field, "must be 1 to 200"));
        }
    }
    let cells = nl * nb;
    if spec.variants < cells || spec.variants > MAX_VARIANTS {
        return Err(LabError::invalid(
            "variants",
            format!(
                "must be {cells} (learning_rate_steps × speed_change_steps) to {MAX_VARIANTS}, got {}",
                spec.variants
            ),
        ));
    }
    for (field, v, max) in [
        ("impedance_spread", spec.impedance_spread, 0.9),
        ("environment_spread", spec.environment_spread, 0.9),
        ("noise_n", spec.noise_n, 1e3),
    ] {
        if !(v.is_finite() && (0.0..=max).contains(&v)) {
            return Err(LabError::invalid(field, format!("must be 0 to {max}")));
        }
    }
    Ok(cells)
}

/// The ranges of λ and of the speed change the map spans: the spec's, or
/// around the session's own.
fn ranges(
    spec: &SweepSpec,
    nominal: &Variant,
    trials: f64,
) -> Result<([f64; 2], [f64; 2]), LabError> {
    // A range is the same range whichever end comes first.
    let ordered = |[a, b]: [f64; 2]| if b < a { [b, a] } else { [a, b] };
    let lr = match spec.learning_rate_range_m_n {
        Some(r) => ordered(r),
        None => [
            nominal.learning_rate_m_n / 10.0,
            nominal.learning_rate_m_n * 100.0,
        ],
    };
    if !(lr[0].is_finite() && lr[1].is_finite() && lr[0] > 0.0 && lr[1] >= lr[0]) {
        return Err(LabError::invalid(
            "learning_rate_range_m_n",
            "needs two finite numbers > 0",
        ));
    }
    let sc = match spec.speed_change_range_m_s {
        Some(r) => ordered(r),
        None => {
            let w = (2.0 * nominal.speed_change_m_s.abs()).max(0.5 * nominal.speed_m_s / trials);
            [-w, w]
        }
    };
    if !(sc[0].is_finite() && sc[1].is_finite() && sc[1] >= sc[0]) {
        return Err(LabError::invalid(
            "speed_change_range_m_s",
            "needs two finite numbers",
        ));
    }
    Ok((lr, sc))
}

/// Every cell's replicates (the first as the session is, the others with
/// its impedance, environment and noise jittered), then the session itself.
fn variants_of(
    spec: &SweepSpec,
    nominal: &Variant,
    learning_rates: &[f64],
    speed_changes: &[f64],
    replicates: usize,
) -> Vec<Variant> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut jitter = |spread: f64| {
        if spread > 0.0 {
            1.0 + spread * (2.0 * rng.random::<f64>() - 1.0)
        } else {
            1.0
        }
    };
    let mut variants =
        Vec::with_capacity(learning_rates.len() * speed_changes.len() * replicates + 1);
    for &b in speed_changes {
        for &l in learning_rates {
            for r in 0..replicates {
                let mut v = Variant {
                    learning_rate_m_n: l,
                    speed_change_m_s: b,
                    seed: variants.len() as u32,
                    ..*nominal
                };
                if r > 0 {
                    v.mass_kg *= jitter(spec.impedance_spread);
                    v.damping_n_s_m *= jitter(spec.impedance_spread);
                    v.stiffness_n_m *= jitter(spec.impedance_spread);
                    v.environment_scale *= jitter(spec.environment_spread);
                    v.rest_scale *= jitter(spec.environment_spread);
                    v.noise_n += spec.noise_n * (jitter(1.0) - 1.0).abs();
                }
                variants.push(v);
            }
        }
    }
    variants.push(Variant {
        seed: variants.len() as u32,
        ..*nominal
    });
    variants
}

impl Sweep {
    /// The variants of `model` that `spec` asks for.
    ///
    /// # Errors
    /// A field out of range (named), or more work than [`MAX_TICKS`].
    pub fn new(mut model: SessionModel, spec: &SweepSpec) -> Result<Self, LabError> {
        if let Some(t) = spec.trials {
            if !(1..=MAX_TRIALS).contains(&t) {
                return Err(LabError::invalid(
                    "trials",
                    format!("must be 1 to {MAX_TRIALS}"),
                ));
            }
            model.trials = t;
        }
        if let Some(r) = spec.robustness {
            model.robustness = r;
        }
        model.validate()?;
        let nominal = model.nominal;
        let cells = check_counts(spec)?;
        let (lr, sc) = ranges(spec, &nominal, f64::from(model.trials))?;
        let learning_rates: Vec<f64> = spaced(spec.learning_rate_steps, lr[0].ln(), lr[1].ln())
            .map(f64::exp)
            .collect();
        let speed_changes: Vec<f64> = spaced(spec.speed_change_steps, sc[0], sc[1]).collect();
        let replicates = spec.variants / cells;
        let variants = variants_of(spec, &nominal, &learning_rates, &speed_changes, replicates);
        let ticks: f64 = variants.iter().map(|v| model.ticks(v)).sum();
        if ticks > MAX_TICKS {
            return Err(LabError::invalid(
                "variants",
                format!(
                    "{ticks:.2e} control ticks in all, at most {MAX_TICKS:.0e}: fewer variants, trials, or faster trials"
                ),
            ));
        }
        Ok(Self {
            model,
            learning_rates,
            speed_changes,
            replicates,
            variants,
        })
    }

    /// The heat map, the per-variant outcomes and the recommendation from
    /// what the variants did.
    pub fn report(&self, traces: &[Trace]) -> SweepReport {
        let threshold = self.model.threshold_n;
        let trials = self.model.trials;
        let outcomes: Vec<Outcome> = traces.iter().map(|t| Outcome::of(t, threshold)).collect();
        let (nl, nb, r) = (
            self.learning_rates.len(),
            self.speed_changes.len(),
            self.replicates,
        );
        let of_cell = |ib: usize, il: usize| &outcomes[(ib * nl + il) * r..(ib * nl + il + 1) * r];
        let mut cells = Vec::with_capacity(nb * nl);
        for ib in 0..nb {
            for il in 0..nl {
                cells.push(Cell::of(of_cell(ib, il), trials));
            }
        }
        // Per λ: every speed change and replicate.
        let columns: Vec<Column> = (0..nl)
            .map(|il| {
                let all: Vec<&Outcome> = (0..nb).flat_map(|ib| of_cell(ib, il)).collect();
                Column::of(self.learning_rates[il], &all, trials)
            })
            .collect();
        let recommended = recommend(&columns);
        let mut counts = Counts::default();
        for o in &outcomes[..outcomes.len() - 1] {
            counts.add(o.status);
        }
        SweepReport {
            learning_rates_m_n: self.learning_rates.clone(),
            speed_changes_m_s: self.speed_changes.clone(),
            replicates: r,
            trials,
            threshold_n: threshold,
            cells,
            nominal: NominalResult {
                variant: self.variants[self.variants.len() - 1],
                outcome: outcomes[outcomes.len() - 1].clone(),
                mean_force_n: traces[traces.len() - 1].mean_force_n.clone(),
            },
            counts,
            recommended,
            robustness: self.model.robustness,
        }
    }

    /// The variants and their outcomes as CSV: a row per variant, its
    /// parameters, its results, its mean force per trial.
    pub fn csv(&self, traces: &[Trace]) -> String {
        use std::fmt::Write as _;
        let threshold = self.model.threshold_n;
        let mut out = String::from(
            "variant,learning_rate_m_n,mass_kg,damping_n_s_m,stiffness_n_m,environment_scale,rest_scale,\
             speed_m_s,speed_change_m_s,noise_n,trials_to_converge,peak_force_n,final_mean_force_n,status",
        );
        for j in 1..=self.model.trials {
            let _ = write!(out, ",mean_force_trial_{j}_n");
        }
        out.push('\n');
        for (i, (v, t)) in self.variants.iter().zip(traces).enumerate() {
            let o = Outcome::of(t, threshold);
            let _ = write!(
                out,
                "{i},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                v.learning_rate_m_n,
                v.mass_kg,
                v.damping_n_s_m,
                v.stiffness_n_m,
                v.environment_scale,
                v.rest_scale,
                v.speed_m_s,
                v.speed_change_m_s,
                v.noise_n,
                o.trials_to_converge
                    .map_or(String::new(), |n| n.to_string()),
                o.peak_force_n,
                o.final_mean_force_n,
                o.status.as_str()
            );
            for j in 0..self.model.trials as usize {
                match t.mean_force_n.get(j) {
                    Some(m) => {
                        let _ = write!(out, ",{m}");
                    }
                    None => out.push(','),
                }
            }
            out.push('\n');
        }
        out
    }
}

/// One cell of the heat map: a λ at a speed change, over its replicates.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema), schema(as = SweepCell))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The median trials to converge, where at least half converged.
    #[cfg_attr(feature = "openapi", schema(required = true))]
    pub median_trials: Option<f64>,
    pub converged_fraction: f64,
    pub oscillating_fraction: f64,
    pub unstable_fraction: f64,
    /// The largest |f − fd| among the replicates (N).
    pub peak_force_n: f64,
}

impl Cell {
    fn of(outcomes: &[Outcome], trials: u32) -> Self {
        let n = outcomes.len() as f64;
        let frac = |s: Status| outcomes.iter().filter(|o| o.status == s).count() as f64 / n;
        let t = trials_needed(outcomes.iter(), trials);
        let median = t[(t.len() - 1) / 2];
        Self {
            median_trials: (median <= trials).then_some(f64::from(median)),
            converged_fraction: frac(Status::Converged),
            oscillating_fraction: frac(Status::Oscillating),
            unstable_fraction: frac(Status::Unstable),
            peak_force_n: outcomes.iter().map(|o| o.peak_force_n).fold(0.0, f64::max),
        }
    }
}

/// `n` values evenly from `from` to `to` (the middle for one).
fn spaced(n: usize, from: f64, to: f64) -> impl Iterator<Item = f64> {
    (0..n).map(move |i| {
        let w = if n > 1 {
            i as f64 / (n - 1) as f64
        } else {
            0.5
        };
        from + w * (to - from)
    })
}

/// The trials each outcome took to converge, sorted; one more than the
/// trials for those that did not.
fn trials_needed<'a>(outcomes: impl Iterator<Item = &'a Outcome>, trials: u32) -> Vec<u32> {
    let mut t: Vec<u32> = outcomes
        .map(|o| match o.status {
            Status::Converged => o.trials_to_converge.unwrap_or(trials + 1),
            _ => trials + 1,
        })
        .collect();
    t.sort_unstable();
    t
}

/// How one λ did over every speed change and replicate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Column {
    pub learning_rate_m_n: f64,
    /// Oscillating or unstable (0–1).
    pub flagged_fraction: f64,
    pub converged_fraction: f64,
    /// 90th percentile of the trials to converge (unconverged count as one
    /// more than the trials).
    pub trials_p90: u32,
}

impl Column {
    fn of(lr: f64, outcomes: &[&Outcome], trials: u32) -> Self {
        let n = outcomes.len() as f64;
        let flagged = outcomes
            .iter()
            .filter(|o| matches!(o.status, Status::Oscillating | Status::Unstable))
            .count() as f64;
        let t = trials_needed(outcomes.iter().copied(), trials);
        let p90 = t[((t.len() as f64 * 0.9).ceil() as usize).clamp(1, t.len()) - 1];
        Self {
            learning_rate_m_n: lr,
            flagged_fraction: flagged / n,
            converged_fraction: outcomes
                .iter()
                .filter(|o| o.status == Status::Converged)
                .count() as f64
                / n,
            trials_p90: p90,
        }
    }
}

/// The λ to use, and why.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema), schema(as = SweepRecommendation))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recommendation {
    pub learning_rate_m_n: f64,
    /// Over every speed change and replicate at that λ.
    pub trials_p90: u32,
    pub converged_fraction: f64,
    pub flagged_fraction: f64,
    /// The largest λ swept that nothing oscillated or went unstable at.
    #[cfg_attr(feature = "openapi", schema(required = true))]
    pub largest_safe_m_n: Option<f64>,
    pub reason: String,
}

/// The fastest λ (by the 90th percentile of trials to converge) at which no
/// variant oscillated or went unstable, and none at the next larger λ
/// either (a step of margin against a stiffer environment than estimated);
/// the smaller λ on a tie. Where every λ had some, the one with the fewest.
fn recommend(columns: &[Column]) -> Option<Recommendation> {
    let clean = |c: &Column| c.flagged_fraction == 0.0;
    let largest_safe = columns
        .iter()
        .filter(|c| clean(c))
        .map(|c| c.learning_rate_m_n)
        .fold(None, |m: Option<f64>, l| Some(m.map_or(l, |m| m.max(l))));
    let safe: Vec<&Column> = columns
        .iter()
        .enumerate()
        .filter(|(i, c)| clean(c) && columns.get(i + 1).is_none_or(clean))
        .map(|(_, c)| c)
        .collect();
    let (best, reason) = if safe.is_empty() {
        let best = columns.iter().min_by(|a, b| {
            a.flagged_fraction
                .total_cmp(&b.flagged_fraction)
                .then(a.trials_p90.cmp(&b.trials_p90))
        })?;
        (
            best,
            format!(
                "no λ in the range was free of oscillation or instability; this one had the fewest ({:.0} %)",
                100.0 * best.flagged_fraction
            ),
        )
    } else {
        let best = safe
            .iter()
            .min_by(|a, b| {
                a.trials_p90
                    .cmp(&b.trials_p90)
                    .then(a.learning_rate_m_n.total_cmp(&b.learning_rate_m_n))
            })
            .copied()?;
        let top = columns
            .last()
            .is_some_and(|c| c.learning_rate_m_n == best.learning_rate_m_n);
        (
            best,
            format!(
                "the fastest λ with no variant oscillating or unstable, at it or the next λ up: 90 % converge within {} trial(s){}",
                best.trials_p90,
                if top {
                    " (the top of the range swept: a wider range may allow more)"
                } else {
                    ""
                }
            ),
        )
    };
    Some(Recommendation {
        learning_rate_m_n: best.learning_rate_m_n,
        trials_p90: best.trials_p90,
        converged_fraction: best.converged_fraction,
        flagged_fraction: best.flagged_fraction,
        largest_safe_m_n: largest_safe,
        reason,
    })
}

/// Variants by status.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema), schema(as = SweepCounts))]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    pub converged: usize,
    pub slow: usize,
    pub oscillating: usize,
    pub unstable: usize,
}

impl Counts {
    fn add(&mut self, s: Status) {
        match s {
            Status::Converged => self.converged += 1,
            Status::Slow => self.slow += 1,
            Status::Oscillating => self.oscillating += 1,
            Status::Unstable => self.unstable += 1,
        }
    }
}

/// The session's own parameters and what they did.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema), schema(as = SweepNominal))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NominalResult {
    pub variant: Variant,
    pub outcome: Outcome,
    pub mean_force_n: Vec<f64>,
}

/// What a sweep found.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepReport {
    /// The heat map's axes: λ (columns) and speed change per trial (rows).
    pub learning_rates_m_n: Vec<f64>,
    pub speed_changes_m_s: Vec<f64>,
    pub replicates: usize,
    pub trials: u32,
    pub threshold_n: f64,
    /// Row-major: `cells[row · columns + column]`.
    pub cells: Vec<Cell>,
    pub nominal: NominalResult,
    pub counts: Counts,
    #[cfg_attr(feature = "openapi", schema(required = true))]
    pub recommended: Option<Recommendation>,
    /// The robustness tools every variant learned with.
    pub robustness: Robustness,
}
