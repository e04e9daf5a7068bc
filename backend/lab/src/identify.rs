//! Identifying how a robot realises its reference: from the reference it
//! was sent and the position it reached, tick by tick, the loop's delay
//! and the position controller's lag (a first-order response, or a
//! critically damped second-order one), with the fit's quality; and from
//! the force it read at rest, the sensor's bias and noise. What the tuner
//! (issue 29's second step) puts into the lab's model of the robot.
//!
//! The response is fitted as a simulation of the whole record (an
//! output-error fit, which tells a delay from a lag where a one-step
//! prediction does not): the reference, delayed by `d` samples, through a
//! first-order lag `τ` or two first-order stages `τ₁ ≥ τ₂` (a critically
//! damped controller when equal), plus a constant offset, against the
//! position reached. Every delay up to [`MAX_DELAY_S`] is tried (coarse,
//! then around the best), each lag by a golden-section search of its time
//! constant; the least squared error wins (a second order must leave at
//! most [`ORDER_GAIN`] of the first order's error to be taken). Data that
//! cannot tell — a reference that hardly moved, a fit no better than none
//! — is refused, saying what is missing.

use serde::{Deserialize, Serialize};
use silc_learner::{TeachingSession, TrialSample};

/// The longest loop delay looked for (s).
pub const MAX_DELAY_S: f64 = 0.2;
/// The reference must move at least this much (m, its range over the
/// data) for the response to be told from the noise.
pub const MIN_EXCITATION_M: f64 = 2e-4;
/// The share of the position's variance the fit must explain.
pub const MIN_EXPLAINED: f64 = 0.9;
/// A second-order fit is taken over a first-order one when it leaves at
/// most this share of the first's residual.
pub const ORDER_GAIN: f64 = 0.7;

/// How the robot's position follows its reference.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "order", rename_all = "snake_case")]
pub enum Lag {
    /// At once (within a tick).
    None,
    /// `τ·ẋ = u − x`.
    First { tau_s: f64 },
    /// Two real poles (critically damped when equal): the position
    /// controller's bandwidth as one time constant each, `τ₁`, `τ₂`.
    Second { tau1_s: f64, tau2_s: f64 },
}

impl Lag {
    /// The lag's whole time constant (s): the time from a step of the
    /// reference to the position's centre of mass of the response (`τ`;
    /// `τ₁ + τ₂`).
    pub fn time_constant_s(&self) -> f64 {
        match *self {
            Self::None => 0.0,
            Self::First { tau_s } => tau_s,
            Self::Second { tau1_s, tau2_s } => tau1_s + tau2_s,
        }
    }
}

/// The identified response, with how well it fits.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Response {
    /// The loop's delay (s).
    pub delay_s: f64,
    pub lag: Lag,
    /// The root mean square of the one-step prediction's residual (m).
    pub residual_m: f64,
    /// The share of the position's variance (around the delayed
    /// reference) the fit explains, 0 to 1.
    pub explained: f64,
    /// The samples fitted.
    pub samples: usize,
}

/// Why a response cannot be identified from the data.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NotIdentifiable {
    #[error("{0} samples: at least {1} are needed (about a second)")]
    TooShort(usize, usize),
    #[error(
        "too little excitation: the reference moved {moved_m:.2e} m over the data; the robot's response needs a step or a chirp of at least {needed_m:.1e} m (an identification trial makes one, `kind: identification`, the Identify button; or a trial that moves the reference)"
    )]
    TooLittleExcitation { moved_m: f64, needed_m: f64 },
    #[error(
        "the fit explains only {explained:.0} % of the position's motion (at least {needed:.0} % needed): the robot does not follow its reference in a way a delay and a lag describe (a contact, a push, a fault, or an impedance far from the one looked about)"
    )]
    PoorFit { explained: f64, needed: f64 },
    #[error("the reference and the position differ in length ({0} and {1} samples)")]
    Lengths(usize, usize),
    #[error("a sample is not a finite number (at {0})")]
    NotFinite(usize),
}

/// The response of a robot sent `reference` and reaching `position`, one
/// sample per `dt_s`.
///
/// # Errors
/// Too few samples, a reference that hardly moved, a poor fit, unequal or
/// non-finite inputs.
pub fn identify_response(
    dt_s: f64,
    reference: &[f64],
    position: &[f64],
) -> Result<Response, NotIdentifiable> {
    let response = fit_response(dt_s, reference, position)?;
    if response.explained < MIN_EXPLAINED {
        return Err(NotIdentifiable::PoorFit {
            explained: response.explained * 100.0,
            needed: MIN_EXPLAINED * 100.0,
        });
    }
    Ok(response)
}

/// [`identify_response`]'s best fit, however little it explains (a first
/// guess to improve on: the trial's impedance taken off, then fitted
/// again).
///
/// # Errors
/// As [`identify_response`], but a poor fit.
pub fn fit_response(
    dt_s: f64,
    reference: &[f64],
    position: &[f64],
) -> Result<Response, NotIdentifiable> {
    if reference.len() != position.len() {
        return Err(NotIdentifiable::Lengths(reference.len(), position.len()));
    }
    if let Some(k) = reference
        .iter()
        .chain(position)
        .position(|v| !v.is_finite())
    {
        return Err(NotIdentifiable::NotFinite(k % reference.len().max(1)));
    }
    let max_d = (MAX_DELAY_S / dt_s).round() as usize;
    let needed = max_d + 3 + (0.5 / dt_s) as usize;
    if reference.len() < needed {
        return Err(NotIdentifiable::TooShort(reference.len(), needed));
    }
    let (lo, hi) = reference
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
            (lo.min(r), hi.max(r))
        });
    if hi - lo < MIN_EXCITATION_M {
        return Err(NotIdentifiable::TooLittleExcitation {
            moved_m: hi - lo,
            needed_m: MIN_EXCITATION_M,
        });
    }
    let coarse = ((2e-3 / dt_s).round() as usize).max(1);
    let search = |order: Order| {
        let at = |d: usize| order.best(reference, position, d, dt_s);
        let mut best = (0..=max_d)
            .step_by(coarse)
            .map(at)
            .min_by(|a, b| a.sse.total_cmp(&b.sse))
            .expect("a delay");
        let (lo, hi) = (best.d.saturating_sub(coarse), (best.d + coarse).min(max_d));
        for d in lo..=hi {
            let f = at(d);
            if f.sse < best.sse {
                best = f;
            }
        }
        best
    };
    let first = search(Order::First);
    let second = search(Order::Second);
    let chosen = if second.sse <= ORDER_GAIN * first.sse {
        second
    } else {
        first
    };
    let n = position.len();
    let mean = position.iter().sum::<f64>() / n as f64;
    let total = position
        .iter()
        .map(|x| (x - mean).powi(2))
        .sum::<f64>()
        .max(f64::MIN_POSITIVE);
    let explained = (1.0 - chosen.sse / total).clamp(0.0, 1.0);
    Ok(Response {
        delay_s: chosen.d as f64 * dt_s,
        lag: chosen.lag,
        residual_m: (chosen.sse / n as f64).sqrt(),
        explained,
        samples: n,
    })
}

/// The model's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    First,
    Second,
}

/// The best fit of one order at one delay.
#[derive(Debug, Clone, Copy)]
struct Fit {
    d: usize,
    lag: Lag,
    sse: f64,
}

/// The second order's stages, `τ₂ = ρ·τ₁`, tried at these ratios (1: a
/// critically damped controller).
const RATIOS: [f64; 4] = [0.1, 0.3, 0.6, 1.0];

impl Order {
    /// The lag of this order that fits best at delay `d` samples.
    fn best(self, r: &[f64], x: &[f64], d: usize, dt: f64) -> Fit {
        let lag_of = |tau: f64, ratio: f64| match self {
            Order::First => Lag::First { tau_s: tau },
            Order::Second => Lag::Second {
                tau1_s: tau / (1.0 + ratio),
                tau2_s: tau * ratio / (1.0 + ratio),
            },
        };
        let ratios: &[f64] = match self {
            Order::First => &[0.0],
            Order::Second => &RATIOS,
        };
        let mut best = Fit {
            d,
            lag: Lag::None,
            sse: sse(r, x, d, dt, Lag::None),
        };
        for &ratio in ratios {
            // The whole time constant, from a quarter tick to a second.
            let (tau, s) = golden_log((dt / 4.0, 1.0), 40, |tau| {
                sse(r, x, d, dt, lag_of(tau, ratio))
            });
            if s < best.sse {
                best = Fit {
                    d,
                    lag: lag_of(tau, ratio),
                    sse: s,
                };
            }
        }
        if best.lag.time_constant_s() < dt / 2.0 {
            best.lag = Lag::None;
        }
        best
    }
}

/// The scale in `range` (searched on a log scale, `iterations` steps of a
/// golden section) where `f` is least, and `f` there.
pub(crate) fn golden_log(
    (lo, hi): (f64, f64),
    iterations: usize,
    f: impl Fn(f64) -> f64,
) -> (f64, f64) {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (lo.ln(), hi.ln());
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c.exp()), f(d.exp()));
    for _ in 0..iterations {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c.exp());
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d.exp());
        }
    }
    if fc < fd {
        (c.exp(), fc)
    } else {
        (d.exp(), fd)
    }
}

/// The model of the response stepped one sample at a time: the reference
/// delayed by `d` samples through the lag's stages, from rest at `r[0]`.
struct Model<'a> {
    r: &'a [f64],
    d: usize,
    a1: f64,
    a2: f64,
    two: bool,
    y: f64,
    z: f64,
}

impl<'a> Model<'a> {
    fn new(r: &'a [f64], d: usize, dt: f64, lag: Lag) -> Self {
        let stage = |tau: f64| if tau <= 0.0 { 0.0 } else { (-dt / tau).exp() };
        let (a1, a2, two) = match lag {
            Lag::None => (0.0, 0.0, false),
            Lag::First { tau_s } => (stage(tau_s), 0.0, false),
            Lag::Second { tau1_s, tau2_s } => (stage(tau1_s), stage(tau2_s), true),
        };
        Self {
            r,
            d,
            a1,
            a2,
            two,
            y: r[0],
            z: r[0],
        }
    }

    /// The modelled position at sample `k` (called for k = 0, 1, 2, …).
    #[inline]
    fn at(&mut self, k: usize) -> f64 {
        let u = self.r[k.saturating_sub(self.d)];
        self.y = self.a1 * self.y + (1.0 - self.a1) * u;
        if self.two {
            self.z = self.a2 * self.z + (1.0 - self.a2) * self.y;
            self.z
        } else {
            self.y
        }
    }
}

/// The position `response` predicts for `reference` (one value per
/// `dt_s`), before the offset the fit adds.
pub fn predict(dt_s: f64, reference: &[f64], response: &Response) -> Vec<f64> {
    if reference.is_empty() {
        return Vec::new();
    }
    let d = (response.delay_s / dt_s).round() as usize;
    let mut model = Model::new(reference, d, dt_s, response.lag);
    (0..reference.len()).map(|k| model.at(k)).collect()
}

/// The squared error of the model (`d` samples of delay, then `lag`, plus
/// the offset that fits best) against the position, over the record.
fn sse(r: &[f64], x: &[f64], d: usize, dt: f64, lag: Lag) -> f64 {
    let mut model = Model::new(r, d, dt, lag);
    // Sums for the offset c = mean(x − m) and the error Σ(x − m − c)².
    let (mut sum, mut sum2) = (0.0, 0.0);
    for (k, x) in x.iter().enumerate() {
        let e = x - model.at(k);
        sum += e;
        sum2 += e * e;
    }
    sum2 - sum * sum / x.len() as f64
}

/// A force sensor as read at rest, out of contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sensor {
    /// Its mean (N): the bias to tare.
    pub bias_n: f64,
    /// Its standard deviation (N): the noise a dead band should cover.
    pub noise_n: f64,
    /// How far its mean moved from the first half to the second (N): a
    /// drift a dead band should cover too.
    pub drift_n: f64,
    /// The first-order low-pass its readings show (Hz), where they show
    /// one: `noise_n` is the noise behind it, as the learner reads it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lowpass_hz: Option<f64>,
}

impl Sensor {
    /// The white noise (N) that reads as `noise_n` behind the sensor's
    /// low-pass at `rate_hz`: what a simulator adds before its low-pass.
    /// A first-order low-pass of gain `α = dt/(τ + dt)` a tick passes
    /// `σ·√(α/(2 − α))`.
    pub fn white_noise_n(&self, rate_hz: f64) -> f64 {
        let Some(hz) = self.lowpass_hz else {
            return self.noise_n;
        };
        let dt = 1.0 / rate_hz;
        let tau = 1.0 / (std::f64::consts::TAU * hz);
        let alpha = dt / (tau + dt);
        self.noise_n * ((2.0 - alpha) / alpha).sqrt()
    }
}

/// The bias, noise and drift of a force sensor read at rest.
///
/// # Errors
/// Fewer than 20 samples, or one not finite.
pub fn identify_sensor(force_n: &[f64]) -> Result<Sensor, NotIdentifiable> {
    if force_n.len() < 20 {
        return Err(NotIdentifiable::TooShort(force_n.len(), 20));
    }
    if let Some(k) = force_n.iter().position(|v| !v.is_finite()) {
        return Err(NotIdentifiable::NotFinite(k));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let bias = mean(force_n);
    let var = force_n.iter().map(|f| (f - bias).powi(2)).sum::<f64>() / (force_n.len() - 1) as f64;
    let (a, b) = force_n.split_at(force_n.len() / 2);
    Ok(Sensor {
        bias_n: bias,
        noise_n: var.sqrt(),
        drift_n: (mean(b) - mean(a)).abs(),
        lowpass_hz: None,
    })
}

/// The force sensor's bias as a trial's first ticks read it.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Bias {
    Identified {
        /// The mean force read (N).
        bias_n: f64,
        /// Its standard error (N): the noise over the ticks read.
        uncertainty_n: f64,
        /// The ticks read.
        samples: usize,
    },
    NotIdentified {
        reason: String,
    },
}

impl std::fmt::Display for Bias {
    /// In words, as `silc teach` and a tuning's report say it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Identified {
                bias_n,
                uncertainty_n,
                samples,
            } => write!(
                f,
                "the sensor's bias {bias_n:.2} ± {uncertainty_n:.2} N, read over the trial's first {samples} ticks, before the robot moved"
            ),
            Self::NotIdentified { reason } => {
                write!(f, "the sensor's bias is not identified: {reason}")
            }
        }
    }
}

/// The ticks of a trial's start the bias is read over: up to
/// [`BIAS_WINDOW_S`], while the robot is within [`BIAS_STILL_M`] of where
/// it started (a person's push, or the robot giving way under the bias
/// itself, follows its motion).
pub const BIAS_WINDOW_S: f64 = 0.1;
pub const BIAS_STILL_M: f64 = 5e-4;
/// The fewest ticks a bias is read from.
pub const BIAS_MIN_SAMPLES: usize = 10;

/// The sensor's bias from the first ticks of a trial of `session` that
/// starts out of contact (a session that teaches): the force read while
/// the robot has not yet moved. Its uncertainty is the standard error of
/// a mean of `noise_n` (as the learner reads it) over the ticks read,
/// fewer in effect behind the sensor's low-pass (`lowpass` its cut-off
/// times the tick: the readings an AR(1) of `a`, their mean's variance
/// `(1 + a)/(1 − a)` times that of independent ones).
pub fn start_bias(
    session: &TeachingSession,
    samples: &[TrialSample],
    noise_n: f64,
    lowpass: Option<f64>,
) -> Bias {
    if !session.teaches() {
        return Bias::NotIdentified {
            reason: "the trial starts in contact (fd is not 0): the force at its start is the contact's as much as the sensor's".into(),
        };
    }
    let Some(first) = samples.first() else {
        return Bias::NotIdentified {
            reason: "no samples".into(),
        };
    };
    // Behind a low-pass the first readings are its start, not yet the
    // sensor's: three time constants are left out.
    let settle = lowpass.map_or(0, |w| (3.0 / (std::f64::consts::TAU * w)).ceil() as usize);
    let still: Vec<f64> = samples
        .iter()
        .take_while(|s| {
            s.t_s - first.t_s < BIAS_WINDOW_S
                && (s.position_m[0] - first.position_m[0]).abs() < BIAS_STILL_M
        })
        .skip(settle)
        .map(|s| s.force_n[0])
        .collect();
    let n = still.len();
    if n < BIAS_MIN_SAMPLES {
        return Bias::NotIdentified {
            reason: format!(
                "the robot moved {} mm within {} ticks of the start: at least {} before it moves are needed",
                BIAS_STILL_M * 1e3,
                n + settle,
                BIAS_MIN_SAMPLES + settle
            ),
        };
    }
    let mean = still.iter().sum::<f64>() / n as f64;
    let a = lowpass.map_or(0.0, |w| {
        let alpha = std::f64::consts::TAU * w / (1.0 + std::f64::consts::TAU * w);
        1.0 - alpha
    });
    Bias::Identified {
        bias_n: mean,
        uncertainty_n: noise_n * ((1.0 + a) / ((1.0 - a) * n as f64)).sqrt(),
        samples: n,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::motion::identification_motion;

    /// A robot of its own, written apart from the simulator's: `delay_s`,
    /// then a first-order lag `tau_s` or two equal poles of
    /// `bandwidth_hz`, Euler sub-steps; position noise `noise_m`.
    pub(crate) fn robot(
        r: &[f64],
        dt: f64,
        delay_s: f64,
        lag: Lag,
        noise_m: f64,
        seed: u32,
    ) -> Vec<f64> {
        let d = (delay_s / dt).round() as usize;
        let (mut x, mut y) = (0.0f64, 0.0f64);
        let steps = 20;
        let h = dt / steps as f64;
        r.iter()
            .enumerate()
            .map(|(k, _)| {
                let u = if k >= d { r[k - d] } else { 0.0 };
                for _ in 0..steps {
                    match lag {
                        Lag::None => x = u,
                        Lag::First { tau_s } => x += h * (u - x) / tau_s,
                        Lag::Second { tau1_s, tau2_s } => {
                            // Two first-order stages in a row.
                            y += h * (u - y) / tau1_s;
                            x += h * (y - x) / tau2_s;
                        }
                    }
                }
                x + noise_m * crate::rng::gaussian(seed, 0, k as u32)
            })
            .collect()
    }

    #[test]
    fn the_delay_and_the_lag_of_a_grid_of_robots_are_recovered() {
        let dt = 1e-3;
        let r = identification_motion(0.005, 3.0, dt);
        let mut worst = (0.0f64, 0.0f64);
        for delay_ms in [0.0, 4.0, 10.0, 20.0, 40.0, 80.0] {
            for lag in [
                Lag::First { tau_s: 0.01 },
                Lag::First { tau_s: 0.03 },
                Lag::First { tau_s: 0.08 },
                // Critically damped, 4 Hz and 10 Hz: 1/ω each.
                Lag::Second {
                    tau1_s: 0.0398,
                    tau2_s: 0.0398,
                },
                Lag::Second {
                    tau1_s: 0.0159,
                    tau2_s: 0.0159,
                },
            ] {
                let x = robot(&r, dt, delay_ms * 1e-3, lag, 2e-6, 7);
                let got = identify_response(dt, &r, &x)
                    .unwrap_or_else(|e| panic!("delay {delay_ms} ms, {lag:?}: {e}"));
                let delay_err = (got.delay_s - delay_ms * 1e-3).abs();
                let lag_err = (got.lag.time_constant_s() / lag.time_constant_s() - 1.0).abs();
                assert!(
                    delay_err <= 5e-3,
                    "delay {delay_ms} ms, {lag:?}: found {:.1} ms ({got:?})",
                    got.delay_s * 1e3
                );
                assert!(
                    lag_err <= 0.2,
                    "delay {delay_ms} ms, {lag:?}: lag {:.4} s ({got:?})",
                    got.lag.time_constant_s()
                );
                assert!(got.explained > 0.9, "{got:?}");
                worst = (worst.0.max(delay_err), worst.1.max(lag_err));
            }
        }
        eprintln!(
            "identification over the grid: delay within {:.1} ms, lag within {:.0} %",
            worst.0 * 1e3,
            worst.1 * 100.0
        );
    }

    #[test]
    fn a_reference_that_hardly_moves_is_refused_saying_so() {
        let dt = 1e-3;
        let r = identification_motion(5e-5, 3.0, dt);
        let x = robot(&r, dt, 0.02, Lag::First { tau_s: 0.03 }, 1e-6, 1);
        match identify_response(dt, &r, &x) {
            Err(NotIdentifiable::TooLittleExcitation { moved_m, .. }) => {
                assert!(moved_m < MIN_EXCITATION_M);
            }
            other => panic!("{other:?}"),
        }
        let e = identify_response(dt, &r, &x).unwrap_err().to_string();
        assert!(
            e.contains("too little excitation") && e.contains("step or a chirp"),
            "{e}"
        );
        // Too short, unequal, not finite.
        assert!(matches!(
            identify_response(dt, &r[..100], &x[..100]),
            Err(NotIdentifiable::TooShort(100, _))
        ));
        assert!(matches!(
            identify_response(dt, &r, &x[1..]),
            Err(NotIdentifiable::Lengths(..))
        ));
        let mut bad = x.clone();
        bad[7] = f64::NAN;
        assert!(matches!(
            identify_response(dt, &r, &bad),
            Err(NotIdentifiable::NotFinite(_))
        ));
    }

    #[test]
    fn a_robot_that_does_not_follow_its_reference_is_a_poor_fit() {
        let dt = 1e-3;
        let r = identification_motion(0.005, 3.0, dt);
        // Pushed about by a hand: the position wanders on its own.
        let mut w = 0.0;
        let x: Vec<f64> = (0..r.len())
            .map(|k| {
                w += 1e-3 * crate::rng::gaussian(3, 0, k as u32);
                w
            })
            .collect();
        assert!(matches!(
            identify_response(dt, &r, &x),
            Err(NotIdentifiable::PoorFit { .. })
        ));
    }

    #[test]
    fn the_sensor_at_rest_gives_its_bias_noise_and_drift() {
        let f: Vec<f64> = (0..2000)
            .map(|k| 0.5 + 0.3 * crate::rng::gaussian(11, 0, k) + 1e-4 * f64::from(k))
            .collect();
        let s = identify_sensor(&f).unwrap();
        assert!((s.bias_n - 0.6).abs() < 0.03, "{s:?}");
        assert!((s.noise_n - 0.3).abs() < 0.05, "{s:?}");
        assert!((s.drift_n - 0.1).abs() < 0.04, "{s:?}");
        assert!(identify_sensor(&f[..5]).is_err());
    }
}
