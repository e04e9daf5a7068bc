//! Identifying a robot from one of its trials, as it ran: the samples of
//! reference, position and force along the first normal, tick by tick.
//!
//! In a trial the robot is not free: a surface or a person pushes it, and
//! its impedance gives way by `e = x − xr`, `m·ë + v·c·ė + k·e = −(f − fd)`
//! (eq. 10, the session's target impedance). That part of the motion is
//! worked out from the measured force and taken off the position; what is
//! left is how the robot realises its reference (the loop's delay, its
//! position controller's lag), fitted as [`identify_response`](crate::identify::identify_response) does. The
//! force sensor's noise is read from the force's tick-to-tick change
//! (robust to the contact's slower force). Its bias can be told only
//! where the trial starts out of contact, nobody touching the robot (a
//! session that teaches, `fd = 0`): it is the force read over the first
//! ticks, before the robot has moved ([`Bias`], [`start_bias`]); a trial
//! that starts in contact cannot tell it.

use serde::Serialize;
use silc_learner::{Impedance, TeachingSession, TrialSample};

use crate::identify::{
    Bias, MIN_EXPLAINED, NotIdentifiable, Response, Sensor, fit_response, predict, start_bias,
};
pub use crate::realised::Law;
use crate::realised::{Told, give, identify_impedance_about, pushed};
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
    /// The impedance it realises (its `m, c, k`), or why the trial
    /// cannot tell.
    pub impedance: Told,
    /// The force sensor's noise (N, a standard deviation).
    pub noise_n: f64,
    /// The force sensor's bias, or why the trial cannot tell it.
    pub bias: Bias,
    /// The model the tuner is given: the response, the sensor's noise
    /// (its bias unknown, taken as none), the impedance where it is not
    /// the commanded one.
    pub model: RobotModel,
    /// The position along the first normal as measured and as the model
    /// gives it, at up to [`TRACE_POINTS`] instants.
    pub trace: Trace,
}

/// The most times the response and the impedance are fitted in turn.
const ALTERNATIONS: usize = 4;

/// Whether the impedance moved less than 2 % (each of `m, c, k`) between
/// two turns of the fit.
fn settled(a: &Impedance, b: &Impedance) -> bool {
    [
        a.mass_kg / b.mass_kg,
        a.damping_n_s_m / b.damping_n_s_m,
        a.stiffness_n_m / b.stiffness_n_m,
    ]
    .iter()
    .all(|r| (r - 1.0).abs() < 0.02)
}

/// The position measured and modelled, for a plot.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema), schema(as = ResponseTrace))]
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    pub t_s: Vec<f64>,
    pub measured_m: Vec<f64>,
    pub modelled_m: Vec<f64>,
}

/// Identifies the robot that ran `samples` (a trial of `session`).
///
/// # Errors
/// What [`identify_response`](crate::identify::identify_response) refuses (too short, too little excitation, a
/// poor fit, a value not finite), and samples not one tick apart.
pub fn identify_trial(
    session: &TeachingSession,
    samples: &[TrialSample],
) -> Result<Observed, NotIdentifiable> {
    identify_trial_near(session, samples, None)
}

/// [`identify_trial`] of a robot last found to realise `last` (an
/// impedance off the session's): its impedance is looked for about the
/// session's and about that one, and the fit that explains the motion
/// better is taken. A robot may realise an impedance of its own whatever
/// it is told, or one in proportion to what it is told: after the tuner
/// changed the session's damping, only one of the two searches reaches it.
///
/// # Errors
/// As [`identify_trial`], where neither search can tell.
pub fn identify_trial_near(
    session: &TeachingSession,
    samples: &[TrialSample],
    last: Option<Impedance>,
) -> Result<Observed, NotIdentifiable> {
    let own = identify_about(session, samples, session.impedance);
    let Some(last) = last.filter(|z| *z != session.impedance) else {
        return own;
    };
    match (own, identify_about(session, samples, last)) {
        (Ok(a), Ok(b)) if b.response.explained > a.response.explained => Ok(b),
        (Ok(a), _) => Ok(a),
        (Err(_), Ok(b)) => Ok(b),
        (Err(e), Err(_)) => Err(e),
    }
}

/// [`identify_trial`] with the impedance looked for about `about`.
fn identify_about(
    session: &TeachingSession,
    samples: &[TrialSample],
    about: Impedance,
) -> Result<Observed, NotIdentifiable> {
    let dt = match samples {
        [a, b, ..] => b.t_s - a.t_s,
        _ => return Err(NotIdentifiable::TooShort(samples.len(), 2)),
    };
    if !(dt.is_finite() && dt > 0.0) {
        return Err(NotIdentifiable::NotFinite(1));
    }
    let reference: Vec<f64> = samples.iter().map(|s| s.reference_m[0]).collect();
    // The motion less the give of `impedance` under the force, by `law`,
    // and the response fitted to it (however poorly).
    let force_error =
        pushed(session, samples, Law::ForceError).map_err(NotIdentifiable::NotFinite)?;
    let force = pushed(session, samples, Law::Force).map_err(NotIdentifiable::NotFinite)?;
    let pushed_by = |law: Law| match law {
        Law::ForceError => &force_error,
        Law::Force => &force,
    };
    let fit = |law: Law, impedance| -> Result<(Response, Vec<f64>, Vec<f64>), NotIdentifiable> {
        let gave = give(session, impedance, samples, pushed_by(law), dt);
        let free: Vec<f64> = samples
            .iter()
            .zip(&gave)
            .map(|(s, e)| s.position_m[0] - e)
            .collect();
        Ok((fit_response(dt, &reference, &free)?, gave, free))
    };
    // The law the robot realises is the one that explains its motion
    // better; eq. (10)'s where they explain it alike (fd = 0).
    let (law, (response, gave, free)) = match (fit(Law::ForceError, about), fit(Law::Force, about))
    {
        (Ok(a), Ok(b)) if b.0.explained > a.0.explained => (Law::Force, b),
        (Ok(a), _) => (Law::ForceError, a),
        (Err(_), Ok(b)) => (Law::Force, b),
        (Err(e), Err(_)) => return Err(e),
    };
    // What the reference does not explain of the motion is the give: the
    // impedance the robot realises. Where it is not the commanded one, the
    // response is fitted again on the motion less the give it showed.
    // The two are fitted in turn until the impedance settles (or comes
    // back within reach of the commanded one).
    let left_by = |response: &Response| -> Vec<f64> {
        let modelled = predict(dt, &reference, response);
        samples
            .iter()
            .zip(&modelled)
            .map(|(s, m)| s.position_m[0] - m)
            .collect()
    };
    let search =
        |left: &[f64]| identify_impedance_about(session, about, samples, pushed_by(law), dt, left);
    let mut impedance = search(&left_by(&response));
    let commanded_fit = (response, gave, free);
    let (mut response, mut gave, mut free) = commanded_fit.clone();
    let mut realised = None;
    for _ in 0..ALTERNATIONS {
        let now = match &impedance {
            Told::Identified(r) if r.material => r.impedance,
            _ => {
                // Back within reach of the commanded one: its fit stands.
                (response, gave, free) = commanded_fit;
                realised = None;
                break;
            }
        };
        if realised.is_some_and(|was: Impedance| settled(&was, &now)) {
            break;
        }
        realised = Some(now);
        (response, gave, free) = fit(law, now)?;
        impedance = search(&left_by(&response));
    }
    if response.explained < MIN_EXPLAINED {
        return Err(NotIdentifiable::PoorFit {
            explained: response.explained * 100.0,
            needed: MIN_EXPLAINED * 100.0,
        });
    }
    let (noise_n, lowpass_hz) = tick_noise(samples, dt);
    let bias = start_bias(session, samples, noise_n, lowpass_hz.map(|f| f * dt));
    // The bias is reported, not modelled: a session that teaches is tared
    // at each trial's start whatever it is (with it in the model, the
    // tuner's choices on the slow robot rose later, by up to a quarter of
    // trial 1, on five seeds of ten).
    let model = RobotModel {
        delay_s: response.delay_s,
        lag: response.lag,
        impedance: realised,
        sensor: Some(Sensor {
            bias_n: 0.0,
            noise_n,
            drift_n: 0.0,
            lowpass_hz,
        }),
    };
    let trace = trace_of(samples, &predict(dt, &reference, &response), &free, &gave);
    Ok(Observed {
        response,
        law,
        impedance,
        noise_n,
        bias,
        model,
        trace,
    })
}

/// The position measured and as the model gives it (`modelled` by the
/// response, with the offset that fits the `free` motion best, and the
/// give `gave`), at up to [`TRACE_POINTS`] instants.
fn trace_of(samples: &[TrialSample], modelled: &[f64], free: &[f64], gave: &[f64]) -> Trace {
    let offset = free.iter().zip(modelled).map(|(x, m)| x - m).sum::<f64>() / free.len() as f64;
    let every = samples.len().div_ceil(TRACE_POINTS).max(1);
    let picked = (0..samples.len()).step_by(every);
    Trace {
        t_s: picked
            .clone()
            .map(|k| samples[k].t_s - samples[0].t_s)
            .collect(),
        measured_m: picked.clone().map(|k| samples[k].position_m[0]).collect(),
        modelled_m: picked.map(|k| modelled[k] + offset + gave[k]).collect(),
    }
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
    use crate::identify::BIAS_MIN_SAMPLES;
    use crate::realised::identify_impedance;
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
        first_trial_of(preset, delay_s, tau_s, lowpass_hz, [1.0; 3])
    }

    /// [`first_trial_behind`] on a robot that realises the commanded
    /// impedance's `m, c, k` times `scales`.
    fn first_trial_of(
        preset: &str,
        delay_s: f64,
        tau_s: f64,
        lowpass_hz: Option<f64>,
        [sm, sc, sk]: [f64; 3],
    ) -> (TeachingSession, Vec<TrialSample>) {
        let mut c = silc_sim::built_in(preset).unwrap();
        if [sm, sc, sk] != [1.0; 3] {
            c.robot_impedance = Some(silc_learner::Impedance {
                mass_kg: c.impedance.mass_kg * sm,
                damping_n_s_m: c.impedance.damping_n_s_m * sc,
                stiffness_n_m: c.impedance.stiffness_n_m * sk,
            });
        }
        c.realism.force_lowpass_hz = lowpass_hz;
        c.realism.latency_s = delay_s;
        c.realism.controller_bandwidth_hz = Some(2.0 / tau_s / std::f64::consts::TAU);
        c.realism.force_bias_n = 0.5;
        c.force_noise_n = 0.3;
        trial_of(&c)
    }

    /// The first trial of `c`, every sample recorded.
    fn trial_of(c: &silc_sim::ScenarioConfig) -> (TeachingSession, Vec<TrialSample>) {
        let options = RunOptions {
            iterations: Some(1),
            record_every: Some(1),
            ..RunOptions::default()
        };
        let mut report = silc_sim::run(c, Method::Silc, options).unwrap();
        (c.session(), report.iterations.remove(0).samples)
    }

    /// A robot that realises an impedance of its own whatever it is told
    /// (twice the stiffness the person's session asked), after the tuner
    /// raised the session's damping 25-fold: about the session's, the
    /// robot cannot be told; about the impedance found before, it is, and
    /// its response as well.
    #[test]
    fn a_robot_found_before_is_looked_for_about_what_it_realised() {
        let mut c = silc_sim::built_in("teach-one-obstacle").unwrap();
        let own = Impedance {
            stiffness_n_m: 2.0 * c.impedance.stiffness_n_m,
            ..c.impedance
        };
        c.robot_impedance = Some(own);
        c.impedance.damping_n_s_m *= 25.0;
        c.realism.latency_s = 0.04;
        c.realism.controller_bandwidth_hz = Some(2.0 / 0.03 / std::f64::consts::TAU);
        c.force_noise_n = 0.3;
        let (session, samples) = trial_of(&c);
        let about_session = identify_trial(&session, &samples);
        let o = identify_trial_near(&session, &samples, Some(own)).unwrap();
        let Told::Identified(r) = &o.impedance else {
            panic!("{:?}", o.impedance);
        };
        let near = |got: f64, want: f64| (got / want - 1.0).abs() <= 0.1;
        assert!(near(r.impedance.stiffness_n_m, own.stiffness_n_m), "{r:?}");
        assert!(near(r.impedance.damping_n_s_m, own.damping_n_s_m), "{r:?}");
        assert_eq!(o.model.impedance, Some(r.impedance));
        assert!(
            (o.response.delay_s - 0.04).abs() <= 0.005,
            "{:?}",
            o.response
        );
        // About the session's alone the fit is worse, where it fits at all.
        if let Ok(a) = about_session {
            assert!(
                a.response.explained < o.response.explained,
                "{:?}",
                a.response
            );
        }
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

    /// A robot that realises another impedance than the session commands
    /// (its `m, c, k` scaled): the stiffness is recovered within 20 % on
    /// both presets, the mass and the damping within 20 % on the surface
    /// (on the person's soft session they move the robot little: within a
    /// half), the response as well as on a robot that realises what it is
    /// told on the surface, and the tuner's model given the impedance
    /// where it is not the commanded one.
    #[test]
    fn the_impedance_a_robot_realises_is_identified() {
        let cases: [(&str, [f64; 3]); 7] = [
            ("teach-one-obstacle", [1.0, 1.0, 1.0]),
            ("teach-one-obstacle", [1.0, 1.0, 2.0]),
            ("teach-one-obstacle", [1.0, 1.0, 0.5]),
            ("teach-one-obstacle", [2.0, 2.0, 2.0]),
            ("teach-one-obstacle", [1.0, 3.0, 1.0]),
            ("surface-fd1", [1.0, 1.0, 0.5]),
            ("surface-fd1", [2.0, 2.0, 2.0]),
        ];
        for (preset, [sm, sc, sk]) in cases {
            let (session, samples) = first_trial_of(preset, 0.04, 0.03, None, [sm, sc, sk]);
            let o = identify_trial(&session, &samples).unwrap();
            let what = format!("{preset} at {sm}, {sc}, {sk}: {:?}", o.impedance);
            let Told::Identified(r) = o.impedance else {
                panic!("{what}");
            };
            let near = |got: f64, want: f64, within: f64| (got / want - 1.0).abs() <= within;
            assert!(near(r.stiffness_scale, sk, 0.2), "{what}");
            let within = if preset == "surface-fd1" { 0.2 } else { 0.5 };
            assert!(near(r.damping_scale, sc, within), "{what}");
            assert!(near(r.mass_scale, sm, within), "{what}");
            assert_eq!(o.model.impedance.is_some(), r.material, "{what}");
            assert_eq!(r.material, [sm, sc, sk] != [1.0; 3], "{what}");
            // On the surface the response is told as well as on a robot
            // that realises the commanded impedance. On the person's soft
            // session a stiffer robot gives way less, and the fit trades
            // the delay against the lag: the sum within a third.
            let (delay, lag) = (o.response.delay_s, o.response.lag.time_constant_s());
            if preset == "surface-fd1" {
                assert!((delay - 0.04).abs() <= 0.005, "{what}: {:?}", o.response);
                assert!(near(lag, 0.03, 0.2), "{what}: {:?}", o.response);
            } else {
                assert!(near(delay + lag, 0.07, 0.34), "{what}: {:?}", o.response);
            }
        }
    }

    /// A teaching trial starts out of contact: its first ticks read the
    /// sensor's 0.5 N bias (within three standard errors of the 0.3 N
    /// noise over the ticks read, white or behind the realistic presets'
    /// 30 Hz low-pass); a trial that starts in contact cannot tell it.
    #[test]
    fn the_bias_is_read_where_the_trial_starts_out_of_contact() {
        for (delay, tau) in [(0.04, 0.03), (0.01, 0.01)] {
            let (session, samples) = first_trial("teach-one-obstacle", delay, tau);
            let o = identify_trial(&session, &samples).unwrap();
            let Bias::Identified {
                bias_n,
                uncertainty_n,
                samples: n,
            } = o.bias
            else {
                panic!("{:?}", o.bias);
            };
            assert!(n >= BIAS_MIN_SAMPLES, "{n}");
            assert!(
                (uncertainty_n - 0.3 / (n as f64).sqrt()).abs() < 0.05,
                "{uncertainty_n}"
            );
            assert!(
                (bias_n - 0.5).abs() < 3.0 * uncertainty_n,
                "{bias_n} ± {uncertainty_n}"
            );
            // Reported, not modelled: the session is tared.
            assert_eq!(o.model.sensor.unwrap().bias_n, 0.0);
        }
        // Behind a 30 Hz low-pass, as the realistic presets' sensor.
        for seed in 1..=6 {
            let mut c = silc_sim::built_in("teach-realistic").unwrap();
            c.seed = seed;
            let (session, samples) = trial_of(&c);
            let o = identify_trial(&session, &samples).unwrap();
            let Bias::Identified {
                bias_n,
                uncertainty_n,
                ..
            } = o.bias
            else {
                panic!("seed {seed}: {:?}", o.bias);
            };
            assert!(
                (bias_n - 0.5).abs() <= (3.0 * uncertainty_n).max(0.06),
                "seed {seed}: {bias_n} ± {uncertainty_n}"
            );
        }
        let (session, samples) = first_trial("surface-fd1", 0.04, 0.03);
        let o = identify_trial(&session, &samples).unwrap();
        assert!(matches!(o.bias, Bias::NotIdentified { .. }), "{:?}", o.bias);
        assert_eq!(o.model.sensor.unwrap().bias_n, 0.0);
    }

    /// Motion the force does not explain (here: a wobble unrelated to it)
    /// tells no impedance, and says why.
    #[test]
    fn motion_the_force_does_not_explain_tells_no_impedance() {
        let (session, samples) = first_trial("surface-fd1", 0.04, 0.03);
        let force = pushed(&session, &samples, Law::ForceError).unwrap();
        let wobble: Vec<f64> = (0..samples.len())
            .map(|k| 1e-3 * (k as f64 * 0.37).sin())
            .collect();
        match identify_impedance(&session, &samples, &force, 1e-3, &wobble) {
            Told::NotIdentified { reason } => {
                assert!(reason.contains("too little to tell"), "{reason}")
            }
            other => panic!("{other:?}"),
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
