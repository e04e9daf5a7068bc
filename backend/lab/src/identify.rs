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

/// The identification motion: the reference's offset along the normal
/// (m), one value per `dt_s`: at rest for a quarter second, a step of
/// `amplitude_m`, held for a second, back, then a chirp of the same
/// amplitude from 0.5 to 5 Hz over `chirp_s`, and at rest again. Within
/// `amplitude_m` of where it starts, always.
pub fn identification_motion(amplitude_m: f64, chirp_s: f64, dt_s: f64) -> Vec<f64> {
    motion(amplitude_m, MOTION_CHIRP_TO_HZ, chirp_s, dt_s)
}

/// [`identification_motion`] with its chirp up to `f1_hz`.
fn motion(amplitude_m: f64, f1_hz: f64, chirp_s: f64, dt_s: f64) -> Vec<f64> {
    let n = |s: f64| (s / dt_s).round() as usize;
    let mut r = vec![0.0; n(0.25)];
    r.extend(std::iter::repeat_n(amplitude_m, n(1.0)));
    r.extend(std::iter::repeat_n(0.0, n(0.5)));
    let f0 = MOTION_CHIRP_FROM_HZ;
    let k = (f1_hz - f0) / chirp_s;
    for i in 0..n(chirp_s) {
        let t = i as f64 * dt_s;
        let phase = std::f64::consts::TAU * (f0 * t + 0.5 * k * t * t);
        r.push(amplitude_m * phase.sin());
    }
    r.extend(std::iter::repeat_n(0.0, n(0.25)));
    r
}

/// The identification motion's amplitude where the limits allow it (m).
pub const MOTION_AMPLITUDE_M: f64 = 0.004;
/// The least amplitude it keeps to (m), lowering its chirp's top
/// frequency instead where the limits are tighter: five times what the
/// response needs to be told ([`MIN_EXCITATION_M`], a range of twice it).
pub const MOTION_MIN_AMPLITUDE_M: f64 = 0.001;
/// Its chirp's frequencies (Hz): from, and up to where the limits allow.
pub const MOTION_CHIRP_FROM_HZ: f64 = 0.5;
pub const MOTION_CHIRP_TO_HZ: f64 = 5.0;
/// Its chirp's lowest top frequency (Hz).
pub const MOTION_CHIRP_TO_MIN_HZ: f64 = 1.0;
/// Its chirp's length (s).
pub const MOTION_CHIRP_S: f64 = 3.0;
/// The share of each limit on the reference's rate (and per-tick step)
/// it uses at most.
pub const MOTION_LIMIT_SHARE: f64 = 0.5;
/// The reference's acceleration it keeps to where the session sets no
/// rate limit (m/s²).
pub const MOTION_ACCEL_M_S2: f64 = 10.0;

/// The identification motion as a robot makes it, sized to the limits it
/// runs under: what an identification trial sends along the first normal,
/// about where the trial starts.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IdentificationMotion {
    /// The step's height and the chirp's amplitude (m).
    pub amplitude_m: f64,
    /// The chirp's top frequency (Hz), from [`MOTION_CHIRP_FROM_HZ`].
    pub chirp_to_hz: f64,
    /// The highest rate of the reference it makes (m/s) and its highest
    /// acceleration (m/s²), each within its limit's share.
    pub speed_m_s: f64,
    pub accel_m_s2: f64,
    /// How long it takes (s); the trial goes on along the path after it,
    /// the reference at its start offset.
    pub duration_s: f64,
    /// The rate limit it keeps to (its limits' share).
    #[serde(skip)]
    pub limit: silc_learner::RateLimit,
    /// The reference's offset along the first normal, one per tick (m).
    #[serde(skip)]
    pub offsets_m: Vec<f64>,
}

impl IdentificationMotion {
    /// The motion for a robot at `rate_hz` under `safety`: at most
    /// [`MOTION_LIMIT_SHARE`] of the reference's rate limit (speed and
    /// acceleration, where the session sets one), of the per-tick step
    /// limit and of the speed limit; [`MOTION_AMPLITUDE_M`] and a chirp to
    /// [`MOTION_CHIRP_TO_HZ`] where that allows, otherwise a lower chirp
    /// first, then a smaller amplitude. The step is taken at the limits'
    /// rate, never at once.
    ///
    /// # Errors
    /// A rate that is not finite and positive (a field `rate_hz`).
    pub fn within(
        safety: &silc_learner::SafetyConfig,
        rate_hz: f64,
    ) -> Result<Self, silc_learner::LearnerError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(silc_learner::LearnerError::invalid(
                "rate_hz",
                format!("must be finite and > 0, got {rate_hz}"),
            ));
        }
        let share = MOTION_LIMIT_SHARE;
        let mut speed = (safety.reference_step_m.value * rate_hz).min(safety.speed_m_s.value);
        let mut accel = MOTION_ACCEL_M_S2;
        if let Some(r) = &safety.reference_rate {
            speed = speed.min(r.speed_m_s);
            accel = r.accel_m_s2;
        }
        let (speed, accel) = (share * speed, share * accel);
        let w = |f: f64| std::f64::consts::TAU * f;
        // The largest amplitude a chirp to `f` allows.
        let amplitude_to = |f: f64| (speed / w(f)).min(accel / (w(f) * w(f)));
        let mut f1 = MOTION_CHIRP_TO_HZ;
        if amplitude_to(f1) < MOTION_MIN_AMPLITUDE_M {
            // The top frequency at which the least amplitude still fits.
            let a = MOTION_MIN_AMPLITUDE_M;
            f1 = (speed / a / w(1.0))
                .min((accel / a).sqrt() / w(1.0))
                .max(MOTION_CHIRP_TO_MIN_HZ);
        }
        let amplitude = amplitude_to(f1).min(MOTION_AMPLITUDE_M);
        let dt = 1.0 / rate_hz;
        let limit = silc_learner::RateLimit {
            speed_m_s: speed,
            accel_m_s2: accel,
        };
        let mut limiter = silc_learner::RateLimiter::default();
        limiter.start_at(0.0);
        let offsets: Vec<f64> = motion(amplitude, f1, MOTION_CHIRP_S, dt)
            .into_iter()
            .map(|r| limiter.step(&limit, r, dt).0)
            .collect();
        let rates: Vec<f64> = offsets.windows(2).map(|w| (w[1] - w[0]) / dt).collect();
        let peak = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0f64, |m, x| m.max(x.abs()));
        Ok(Self {
            limit,
            amplitude_m: amplitude,
            chirp_to_hz: f1,
            speed_m_s: peak(&mut rates.iter().copied()),
            accel_m_s2: peak(&mut rates.windows(2).map(|w| (w[1] - w[0]) / dt)),
            duration_s: offsets.len() as f64 * dt,
            offsets_m: offsets,
        })
    }
}

impl IdentificationMotion {
    /// The robot's speed along the first normal above which it rings
    /// against something (m/s): [`MOTION_RINGING`] times the motion's own
    /// highest rate. The motion ends there.
    pub fn ringing_m_s(&self) -> f64 {
        MOTION_RINGING * self.speed_m_s
    }

    /// The controller of an identification trial that makes this motion
    /// from `start` (per axis).
    pub fn controller(self, start: Vec<f64>) -> silc_learner::Identification {
        let ringing = self.ringing_m_s();
        // Its own rates with a margin, so that the motion passes as made
        // (a limiter on its very limit would chase it, rounding by
        // rounding, and overshoot); a return to the start at them.
        let limit = silc_learner::RateLimit {
            speed_m_s: 1.05 * self.limit.speed_m_s,
            accel_m_s2: 1.05 * self.limit.accel_m_s2,
        };
        silc_learner::Identification::new(start, self.offsets_m, limit, ringing)
    }
}

/// How many times the motion's own highest rate the robot may move along
/// the normal before the motion is ended as ringing: a robot that follows
/// its reference with a lag never moves faster than it; one a person's
/// hand or a contact sets swinging does.
pub const MOTION_RINGING: f64 = 1.5;

impl std::fmt::Display for IdentificationMotion {
    /// In words, as the UI and `silc teach` say what the robot will do.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the reference moves {:.1} mm along the first normal and back (a step held for 1 s), then a chirp of {:.1} mm from {MOTION_CHIRP_FROM_HZ} to {:.1} Hz: {:.1} s in all, at most {:.0} mm/s, ended early (the reference back at its start) where the robot moves along the normal more than {MOTION_RINGING} times as fast (it rings against something)",
            1e3 * self.amplitude_m,
            1e3 * self.amplitude_m,
            self.chirp_to_hz,
            self.duration_s,
            1e3 * self.speed_m_s
        )
    }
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
mod tests {
    use super::*;

    /// A robot of its own, written apart from the simulator's: `delay_s`,
    /// then a first-order lag `tau_s` or two equal poles of
    /// `bandwidth_hz`, Euler sub-steps; position noise `noise_m`.
    fn robot(r: &[f64], dt: f64, delay_s: f64, lag: Lag, noise_m: f64, seed: u32) -> Vec<f64> {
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

    #[test]
    fn the_motion_stays_within_its_amplitude_and_moves_enough() {
        let r = identification_motion(0.004, 3.0, 1e-3);
        assert!(r.iter().all(|v| v.abs() <= 0.004 + 1e-15));
        assert_eq!(r[0], 0.0);
        assert_eq!(*r.last().unwrap(), 0.0);
        assert!(r.len() > 4000);
    }

    #[test]
    fn the_motion_a_robot_makes_keeps_within_its_limits_and_still_tells_its_response() {
        let collaborative = silc_learner::SafetyConfig::collaborative();
        let mut no_rate = collaborative;
        no_rate.reference_rate = None;
        let mut tight = collaborative;
        tight.reference_step_m.value = 1e-4;
        for (safety, rate_hz) in [
            (collaborative, 1000.0),
            (collaborative, 500.0),
            (collaborative, 100.0),
            (no_rate, 1000.0),
            (no_rate, 50.0),
            (tight, 100.0),
        ] {
            let m = IdentificationMotion::within(&safety, rate_hz).unwrap();
            let dt = 1.0 / rate_hz;
            if let Some(r) = &safety.reference_rate {
                assert!(m.speed_m_s <= MOTION_LIMIT_SHARE * r.speed_m_s + 1e-9);
                assert!(m.accel_m_s2 <= MOTION_LIMIT_SHARE * r.accel_m_s2 + 1e-6);
            }
            assert!(m.speed_m_s > 0.0 && m.accel_m_s2 > 0.0);
            let said = format!("{rate_hz} Hz, {safety:?}: {m}");
            assert!(m.amplitude_m <= MOTION_AMPLITUDE_M, "{said}");
            assert!(
                m.amplitude_m >= MOTION_MIN_AMPLITUDE_M || m.chirp_to_hz <= MOTION_CHIRP_TO_MIN_HZ,
                "{said}"
            );
            assert!(m.amplitude_m >= 2.0 * MIN_EXCITATION_M, "{said}");
            assert_eq!(m.offsets_m[0], 0.0, "{said}");
            let most = m.offsets_m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            // The rate limiter brakes onto the step within a tick at its
            // rate.
            assert!(
                most <= m.amplitude_m + m.speed_m_s * dt,
                "{said}: reaches {most}"
            );
            assert!(m.offsets_m.last().unwrap().abs() < 1e-9, "{said}");
            assert!((m.duration_s - m.offsets_m.len() as f64 * dt).abs() < 1e-9);
            let mut rate_was = 0.0;
            for w in m.offsets_m.windows(2) {
                let step = (w[1] - w[0]).abs();
                assert!(
                    step <= MOTION_LIMIT_SHARE * safety.reference_step_m.value + 1e-12,
                    "{said}: a step of {step}"
                );
                let rate = (w[1] - w[0]) / dt;
                assert!(rate.abs() <= safety.speed_m_s.value, "{said}");
                if let Some(r) = &safety.reference_rate {
                    assert!(
                        rate.abs() <= MOTION_LIMIT_SHARE * r.speed_m_s + 1e-9,
                        "{said}"
                    );
                    assert!(
                        (rate - rate_was).abs() / dt <= MOTION_LIMIT_SHARE * r.accel_m_s2 + 1e-6,
                        "{said}"
                    );
                }
                rate_was = rate;
            }
            // The trial's controller makes it as made, under the robot's
            // rate limit (the session's, at its rate).
            let mut c = m.clone().controller(vec![0.0]);
            silc_learner::Controller::limit_reference_rate(
                &mut c,
                safety.reference_rate_at(rate_hz),
            );
            silc_learner::Controller::begin_trial(&mut c, 0.0);
            let zero = [0.0];
            for (k, want) in m.offsets_m.iter().enumerate() {
                let sample = silc_learner::Sample {
                    t_s: k as f64 * dt,
                    s_m: 0.0,
                    speed_m_s: 0.1,
                    position_m: &zero,
                    velocity_m_s: &zero,
                    force_n: &zero,
                };
                let got = silc_learner::Controller::tick(&mut c, &sample, &zero, dt).unwrap()[0];
                assert!(
                    (got - want).abs() < 1e-12,
                    "{said}: tick {k}: {got} for {want}"
                );
            }
            // A robot 40 ms late behind a 30 ms lag is told from it.
            let x = robot(&m.offsets_m, dt, 0.04, Lag::First { tau_s: 0.03 }, 2e-6, 5);
            let got =
                identify_response(dt, &m.offsets_m, &x).unwrap_or_else(|e| panic!("{said}: {e}"));
            assert!((got.delay_s - 0.04).abs() <= 5e-3 + dt, "{said}: {got:?}");
            assert!(
                (got.lag.time_constant_s() / 0.03 - 1.0).abs() <= 0.2,
                "{said}: {got:?}"
            );
        }
        assert!(IdentificationMotion::within(&collaborative, 0.0).is_err());
        assert!(IdentificationMotion::within(&collaborative, f64::NAN).is_err());
        let said = IdentificationMotion::within(&collaborative, 1000.0)
            .unwrap()
            .to_string();
        assert!(said.contains("4.0 mm") && said.contains("5.0 Hz"), "{said}");
    }
}
