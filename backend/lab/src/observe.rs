//! Identifying a robot from one of its trials, as it ran: the samples of
//! reference, position and force along the first normal, tick by tick.
//!
//! In a trial the robot is not free: a surface or a person pushes it, and
//! its impedance gives way by `e = x − xr`, `m·ë + v·c·ė + k·e = −(f − fd)`
//! (eq. 10, the session's target impedance). That part of the motion is
//! worked out from the measured force and taken off the position; what is
//! left is how the robot realises its reference (the loop's delay, its
//! position controller's lag), fitted as [`identify_response`] does. The
//! force sensor's noise is read from the force's tick-to-tick change
//! (robust to the contact's slower force); its bias cannot be told in a
//! trial (there is no moment at rest and out of contact the data can
//! vouch for), so it is left unknown.

use serde::Serialize;
use silc_learner::{TeachingSession, TrialSample};
use silc_sim::robot::ClosedLoopRobot;

use crate::identify::{NotIdentifiable, Response, Sensor, identify_response, predict};
use crate::tune::RobotModel;

/// The most points of the measured and modelled traces kept for a plot.
pub const TRACE_POINTS: usize = 600;

/// A robot identified from a trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observed {
    /// How it realises its reference, with the fit's quality.
    pub response: Response,
    /// The impedance law it realises.
    pub law: Law,
    /// The force sensor's noise (N, a standard deviation).
    pub noise_n: f64,
    /// The model the tuner is given: the response, the sensor's noise
    /// (its bias unknown, taken as none).
    pub model: RobotModel,
    /// The position along the first normal as measured and as the model
    /// gives it, at up to [`TRACE_POINTS`] instants.
    pub trace: Trace,
}

/// What a robot's target impedance gives way to: eq. (10)'s force error
/// `m·ë + v·c·ė + k·e = −(f − fd)`, as silc's simulated robots realise
/// it, or the measured force `… = −f`, as the bridge's protocol asks of a
/// driver (which is not told `fd`). The two differ by `fd/k` and the
/// transient of `fd`'s change; the learner learns either, and the
/// identification takes the one the robot shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    ForceError,
    Force,
}

/// The impedance's give `e` under the measured force at each sample, by
/// `law`: what is taken off the position to leave what the reference
/// made of it. It starts where the robot was: at rest, settled under the
/// first tick's force (a robot that settled in contact before the trial,
/// as a bridge robot does) or on its reference (as the simulator puts it),
/// whichever the first tick's position is nearer.
fn give(
    session: &TeachingSession,
    samples: &[TrialSample],
    dt: f64,
    law: Law,
) -> Result<Vec<f64>, NotIdentifiable> {
    let fd = session
        .desired_force_n
        .first()
        .filter(|_| law == Law::ForceError);
    let pushed = |s: &TrialSample| s.force_n[0] - fd.map_or(0.0, |f| f.eval(s.s_m));
    let mut give = ClosedLoopRobot::new(session.impedance, true, 1);
    give.reset([0.0]);
    // Settled under the first force by this law, or on its reference:
    // whichever is nearer what the first tick showed.
    let first = &samples[0];
    let shown = first.position_m[0] - first.reference_m[0];
    let settled = -pushed(first) / session.impedance.stiffness_n_m;
    if (shown - settled).abs() < shown.abs() {
        give.settle_at(0, settled);
    }
    let mut gave = Vec::with_capacity(samples.len());
    for (k, s) in samples.iter().enumerate() {
        gave.push(give.position(0));
        let error = pushed(s);
        if !error.is_finite() {
            return Err(NotIdentifiable::NotFinite(k));
        }
        give.step(&[0.0], &[error], s.speed_m_s, session.min_speed_m_s, dt);
    }
    Ok(gave)
}

/// The position measured and modelled, for a plot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    pub t_s: Vec<f64>,
    pub measured_m: Vec<f64>,
    pub modelled_m: Vec<f64>,
}

/// Identifies the robot that ran `samples` (a trial of `session`).
///
/// # Errors
/// What [`identify_response`] refuses (too short, too little excitation, a
/// poor fit, a value not finite), and samples not one tick apart.
pub fn identify_trial(
    session: &TeachingSession,
    samples: &[TrialSample],
) -> Result<Observed, NotIdentifiable> {
    let dt = match samples {
        [a, b, ..] => b.t_s - a.t_s,
        _ => return Err(NotIdentifiable::TooShort(samples.len(), 2)),
    };
    if !(dt.is_finite() && dt > 0.0) {
        return Err(NotIdentifiable::NotFinite(1));
    }
    let reference: Vec<f64> = samples.iter().map(|s| s.reference_m[0]).collect();
    // The give taken off the position, and what is left.
    let fit = |law: Law| -> Result<(Response, Vec<f64>, Vec<f64>), NotIdentifiable> {
        let gave = give(session, samples, dt, law)?;
        let free: Vec<f64> = samples
            .iter()
            .zip(&gave)
            .map(|(s, e)| s.position_m[0] - e)
            .collect();
        Ok((identify_response(dt, &reference, &free)?, gave, free))
    };
    // The law the robot realises is the one that explains its motion
    // better; eq. (10)'s where they explain it alike (fd = 0).
    let (law, (response, gave, free)) = match (fit(Law::ForceError), fit(Law::Force)) {
        (Ok(a), Ok(b)) if b.0.explained > a.0.explained => (Law::Force, b),
        (Ok(a), _) => (Law::ForceError, a),
        (Err(_), Ok(b)) => (Law::Force, b),
        (Err(e), Err(_)) => return Err(e),
    };
    let (noise_n, lowpass_hz) = tick_noise(samples, dt);
    let model = RobotModel {
        delay_s: response.delay_s,
        lag: response.lag,
        sensor: Some(Sensor {
            bias_n: 0.0,
            noise_n,
            drift_n: 0.0,
            lowpass_hz,
        }),
    };
    let modelled = predict(dt, &reference, &response);
    let offset = free.iter().zip(&modelled).map(|(x, m)| x - m).sum::<f64>() / free.len() as f64;
    let every = samples.len().div_ceil(TRACE_POINTS).max(1);
    let picked = (0..samples.len()).step_by(every);
    Ok(Observed {
        response,
        law,
        noise_n,
        model,
        trace: Trace {
            t_s: picked
                .clone()
                .map(|k| samples[k].t_s - samples[0].t_s)
                .collect(),
            measured_m: picked.clone().map(|k| samples[k].position_m[0]).collect(),
            modelled_m: picked.map(|k| modelled[k] + offset + gave[k]).collect(),
        },
    })
}

/// A world for a session on a robot that is not simulated: the surface
/// (or the person, as the spring they are about where they want the
/// robot) its trials showed ([`Estimate`](crate::Estimate), along the
/// first normal), at the session's planned pace or `speed_m_s` in every
/// trial; what the tuner simulates the robot's model in.
///
/// # Errors
/// The session and the estimate do not make a scenario (a bad pace, an
/// estimate on another grid).
pub fn world_of(
    session: &TeachingSession,
    estimate: &crate::Estimate,
    speed_m_s: f64,
) -> Result<silc_sim::ScenarioConfig, crate::LabError> {
    use silc_learner::{PlannedSpeed, SpatialFunction};
    let table = |values: &[f64]| SpatialFunction::Table {
        points: estimate
            .grid
            .node_positions()
            .zip(values.iter().copied())
            .collect(),
    };
    let mut session = session.clone();
    session.speed = session.speed.or(Some(PlannedSpeed::Constant { speed_m_s }));
    let world = silc_sim::WorldSpec {
        name: "estimated from the session's trials".into(),
        description: String::new(),
        environment: silc_sim::EnvironmentSpec::Surface {
            stiffness_n_m: table(&estimate.stiffness_n_m),
            rest_position_m: vec![table(&estimate.rest_m)],
            damping_n_s_m: 0.0,
        },
        iterations: 10,
        force_noise_n: 0.0,
        seed: 0,
        robot_impedance: None,
        rbfnn: silc_sim::RbfnnSpec::default(),
        realism: silc_sim::Realism::default(),
        pushes: Vec::new(),
        speed: None,
    };
    silc_sim::ScenarioConfig::from_parts(session, world)
        .map_err(|e| crate::LabError::invalid("estimate", e.to_string()))
}

/// The sensor's noise as the learner reads it (a standard deviation, N),
/// from the force's change from one tick to the next: a contact's force,
/// far slower than the noise, hardly changes in a tick. White noise of σ
/// changes by σ·√2, and one change is anti-correlated with the next by
/// −½; noise behind a sensor's low-pass (an AR(1) of coefficient `a`)
/// changes less, by `σ·√(2(1 − a))`, correlated by `−(1 − a)/2`, so that
/// `σ² = var(Δ)/(−4ρ)`, and the low-pass's gain a tick is `α = 1 − a =
/// −2ρ` (a cut-off of `α/((1 − α)·2π·dt)`; none where `α` is near 1: white
/// noise). The contact's slow change is taken off each change first, and
/// changes past 6 median deviations (a tap, a jump) are left out.
fn tick_noise(samples: &[TrialSample], dt: f64) -> (f64, Option<f64>) {
    let raw: Vec<f64> = samples
        .windows(2)
        .map(|w| w[1].force_n[0] - w[0].force_n[0])
        .collect();
    if raw.len() < 3 {
        return (0.0, None);
    }
    // The contact's own change, slow, is the local mean of the changes
    // (over ±TREND ticks): taken off, what is left is the noise's.
    const TREND: usize = 10;
    let mut sums = vec![0.0; raw.len() + 1];
    for (k, d) in raw.iter().enumerate() {
        sums[k + 1] = sums[k] + d;
    }
    let changes: Vec<f64> = (0..raw.len())
        .map(|k| {
            let (lo, hi) = (k.saturating_sub(TREND), (k + TREND + 1).min(raw.len()));
            raw[k] - (sums[hi] - sums[lo]) / (hi - lo) as f64
        })
        .collect();
    let mut spread: Vec<f64> = changes.iter().map(|d| d.abs()).collect();
    let mid = spread.len() / 2;
    let (_, median, _) = spread.select_nth_unstable_by(mid, f64::total_cmp);
    let cut = 6.0 * *median / 0.6745;
    let kept = |d: f64| d.abs() <= cut;
    let (mut var, mut cov, mut n) = (0.0, 0.0, 0usize);
    for w in changes.windows(2) {
        if kept(w[0]) && kept(w[1]) {
            var += w[0] * w[0];
            cov += w[0] * w[1];
            n += 1;
        }
    }
    if n == 0 || var <= 0.0 {
        return (0.0, None);
    }
    // The correlation lies in [−½, 0) for noise, white to slowly filtered;
    // a contact's slow change pulls it towards 0: held where it says a
    // filter slower than 0.05 of a tick's change.
    let rho = (cov / var).clamp(-0.5, -0.025);
    let alpha = -2.0 * rho;
    let lowpass_hz = (alpha < 0.8).then(|| alpha / ((1.0 - alpha) * std::f64::consts::TAU * dt));
    ((var / n as f64 / (-4.0 * rho)).sqrt(), lowpass_hz)
}

#[cfg(test)]
mod tests {
    use super::*;
    use silc_sim::{Method, RunOptions};

    /// A preset's first trial on a robot with `delay_s` and a critically
    /// damped controller of whole time constant `tau_s`, its sensor 0.5 N
    /// off and 0.3 N noisy.
    fn first_trial(preset: &str, delay_s: f64, tau_s: f64) -> (TeachingSession, Vec<TrialSample>) {
        first_trial_behind(preset, delay_s, tau_s, None)
    }

    /// [`first_trial`] with the sensor read through a low-pass of
    /// `lowpass_hz`.
    fn first_trial_behind(
        preset: &str,
        delay_s: f64,
        tau_s: f64,
        lowpass_hz: Option<f64>,
    ) -> (TeachingSession, Vec<TrialSample>) {
        let mut c = silc_sim::built_in(preset).unwrap();
        c.realism.force_lowpass_hz = lowpass_hz;
        c.realism.latency_s = delay_s;
        c.realism.controller_bandwidth_hz = Some(2.0 / tau_s / std::f64::consts::TAU);
        c.realism.force_bias_n = 0.5;
        c.force_noise_n = 0.3;
        let options = RunOptions {
            iterations: Some(1),
            record_every: Some(1),
            ..RunOptions::default()
        };
        let mut report = silc_sim::run(&c, Method::Silc, options).unwrap();
        (c.session(), report.iterations.remove(0).samples)
    }

    #[test]
    fn a_robot_in_contact_is_identified_from_its_first_trial() {
        for preset in ["teach-one-obstacle", "surface-fd1"] {
            for (delay, tau) in [(0.04, 0.03), (0.01, 0.01), (0.025, 0.06)] {
                let (session, samples) = first_trial(preset, delay, tau);
                let o = identify_trial(&session, &samples).unwrap();
                let r = &o.response;
                assert!(
                    (r.delay_s - delay).abs() <= 0.005,
                    "{preset} {delay} {tau}: {r:?}"
                );
                let lag = r.lag.time_constant_s();
                assert!(
                    (lag / tau - 1.0).abs() <= 0.2,
                    "{preset} {delay} {tau}: {r:?}"
                );
                assert!(
                    (o.noise_n - 0.3).abs() < 0.05,
                    "{preset}: noise {}",
                    o.noise_n
                );
                assert_eq!(o.model.sensor.unwrap().lowpass_hz, None, "white noise");
                assert!(o.trace.t_s.len() <= TRACE_POINTS && o.trace.t_s.len() > 100);
                let worst = o
                    .trace
                    .measured_m
                    .iter()
                    .zip(&o.trace.modelled_m)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                let (lo, hi) = o
                    .trace
                    .measured_m
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(*x), hi.max(*x)));
                assert!(
                    worst < 0.05 * (hi - lo),
                    "{preset}: the trace is off by {worst} m of {} m",
                    hi - lo
                );
            }
        }
    }

    #[test]
    fn the_noise_is_the_noise_the_learner_reads_behind_a_sensors_low_pass() {
        for preset in ["teach-one-obstacle", "surface-fd1"] {
            for hz in [30.0, 100.0] {
                let (session, samples) = first_trial_behind(preset, 0.04, 0.03, Some(hz));
                let o = identify_trial(&session, &samples).unwrap();
                // An AR(1) of a = τ/(τ + dt) passes σ·√((1 − a)/(1 + a)).
                let tau = 1.0 / (std::f64::consts::TAU * hz);
                let a = tau / (tau + 1e-3);
                let read = 0.3 * ((1.0 - a) / (1.0 + a)).sqrt();
                // A contact's slow change reads as a little more noise
                // behind a slow low-pass: within a quarter.
                assert!(
                    (o.noise_n / read - 1.0).abs() < 0.25,
                    "{preset} {hz} Hz: noise {} against {read}",
                    o.noise_n
                );
                let seen = o.model.sensor.and_then(|s| s.lowpass_hz).unwrap();
                assert!(
                    (seen / hz - 1.0).abs() < 0.3,
                    "{preset}: {seen} Hz for {hz}"
                );
            }
        }
    }

    #[test]
    fn a_trial_whose_reference_did_not_move_says_so() {
        // The realistic surface's first trial holds its reference (no
        // in-trial feedback, nothing learned yet).
        let (session, samples) = first_trial("surface-realistic", 0.02, 0.04);
        match identify_trial(&session, &samples) {
            Err(NotIdentifiable::TooLittleExcitation { .. }) => {}
            other => panic!("{other:?}"),
        }
    }
}
