//! Tuning a session for the robot as identified ([`crate::identify`]):
//! its delay, its position controller's lag and its force sensor put into
//! the simulator's model of a real cell (`Realism`), the learner's
//! parameters that matter for them — λ, the phase lead, the in-trial
//! share, the dead band, the gain decay (and a tare of a biased sensor) —
//! tried on a grid, each on the
//! model and on models ±30 % off in delay and lag; the recommendation is
//! the set whose true force error falls furthest fastest with none of those
//! models oscillating, diverging or tripping a limit. The second step of
//! auto-tuning (the session's option and its UI are the third).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use silc_sim::{Method, Realism, RunOptions, ScenarioConfig};

use crate::LabError;
use crate::identify::{Lag, Response, Sensor};

/// Trials each candidate is judged over on the model.
pub const TRIALS: usize = 8;

/// `auto` checks the robot again this many trials after its last tuning.
pub const RECHECK_EVERY: usize = 3;

/// The robot as identified: what the tuner's model of it is made of.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotModel {
    pub delay_s: f64,
    pub lag: Lag,
    /// The force sensor at rest, where it was read.
    pub sensor: Option<Sensor>,
    /// The impedance the robot realises where it is not the commanded
    /// one (identified from a trial); `None`: the commanded.
    #[serde(default)]
    pub impedance: Option<silc_learner::Impedance>,
}

impl RobotModel {
    /// The simulator's real cell for this robot, its delay and lag scaled
    /// (a model error), on top of `base` (its sensor's low-pass kept where
    /// the robot's readings showed none). The
    /// lag becomes the simulator's critically damped controller with the
    /// same whole time constant (`2/ω`). The delay is held to the
    /// simulator's bound.
    fn realism(&self, base: &Realism, delay_scale: f64, lag_scale: f64) -> Realism {
        let lag = self.lag.time_constant_s() * lag_scale;
        Realism {
            latency_s: (self.delay_s * delay_scale).min(silc_sim::realism::MAX_LATENCY_S),
            controller_bandwidth_hz: (lag > 0.0).then(|| 2.0 / lag / std::f64::consts::TAU),
            force_bias_n: self.sensor.map_or(base.force_bias_n, |s| s.bias_n),
            force_lowpass_hz: self
                .sensor
                .and_then(|s| s.lowpass_hz)
                .or(base.force_lowpass_hz),
        }
    }
}

/// One set of the learner's parameters the tuner tries.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub learning_rate_m_n: f64,
    /// The target impedance's damping (N·s/m): through a delay, a soft
    /// impedance's own mode rings unless damped.
    pub damping_n_s_m: f64,
    pub learning_lead_s: Option<f64>,
    pub in_trial_feedback: Option<f64>,
    pub force_deadband_n: Option<f64>,
    pub gain_decay_after_trials: Option<f64>,
    /// The sensor tared at each trial's start (s of it), where the robot
    /// showed a bias at rest.
    pub force_tare_s: Option<f64>,
}

impl Candidate {
    /// `config` with this candidate's parameters.
    pub fn apply(&self, config: &ScenarioConfig) -> ScenarioConfig {
        let mut c = config.clone();
        c.learning_rate_m_n = self.learning_rate_m_n;
        c.impedance.damping_n_s_m = self.damping_n_s_m;
        c.robustness.learning_lead_s = self.learning_lead_s;
        c.robustness.in_trial_feedback = self.in_trial_feedback;
        c.robustness.force_deadband_n = self.force_deadband_n;
        c.robustness.gain_decay_after_trials = self.gain_decay_after_trials;
        c.robustness.force_tare_s = self.force_tare_s;
        c
    }
}

/// How one candidate did on the model and on the models off by ±30 %.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scored {
    pub candidate: Candidate,
    /// The true mean |f − fd| of each trial on the model itself (N).
    pub true_error_n: Vec<f64>,
    /// The worst, over the models, of trial `k`'s error over trial 1's.
    pub worst_ratio: Vec<f64>,
    /// Whether every model learned without oscillating, diverging or
    /// stopping at a limit.
    pub safe: bool,
    /// Why not, where it is not.
    pub why_not: Option<String>,
}

/// What the tuner found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneReport {
    pub model: RobotModel,
    /// The recommended set, and how it did; `None` where no candidate was
    /// safe on every model.
    pub recommended: Option<Scored>,
    /// The session's own parameters on the same models.
    pub current: Scored,
    /// Every candidate tried.
    pub candidates: usize,
}

/// The models a candidate must learn on: the identified one, and its delay
/// and lag each 30 % short and long.
const MODEL_ERRORS: [(f64, f64); 5] = [(1.0, 1.0), (0.7, 1.0), (1.3, 1.0), (1.0, 0.7), (1.0, 1.3)];

/// A bias at rest above this (N) is tared at each trial's start: learned
/// from, it would be pushed against for ever.
const TARE_ABOVE_N: f64 = 0.05;

/// A trial's error may rise above the last by this share at most, past
/// the first trials, before the learning counts as oscillating.
const RISE: f64 = 0.1;

impl Candidate {
    /// This candidate as the fields of a session it changes, in the
    /// session's JSON (a merge into it, `null` turning a tool off): what
    /// applying it to a stored session sends, as [`apply`](Self::apply)
    /// does to a scenario.
    pub fn overrides(&self) -> serde_json::Value {
        serde_json::json!({
            "learning_rate_m_n": self.learning_rate_m_n,
            "impedance": {"damping_n_s_m": self.damping_n_s_m},
            "robustness": {
                "learning_lead_s": self.learning_lead_s,
                "in_trial_feedback": self.in_trial_feedback,
                "force_deadband_n": self.force_deadband_n,
                "gain_decay_after_trials": self.gain_decay_after_trials,
                "force_tare_s": self.force_tare_s,
            },
        })
    }
}

/// The session's own parameters, as a candidate.
pub fn current(config: &ScenarioConfig) -> Candidate {
    let r = &config.robustness;
    Candidate {
        learning_rate_m_n: config.learning_rate_m_n,
        damping_n_s_m: config.impedance.damping_n_s_m,
        learning_lead_s: r.learning_lead_s,
        in_trial_feedback: r.in_trial_feedback,
        force_deadband_n: r.force_deadband_n,
        gain_decay_after_trials: r.gain_decay_after_trials,
        force_tare_s: r.force_tare_s,
    }
}

/// The damping ratios of the target impedance the first stage tries
/// beside the session's own: critically damped, and over-damped three and
/// ten times. Through a delay an under-damped soft impedance rings; past
/// ten, guiding the tool is a push against treacle, and a robot's own
/// controller cannot realise it.
const DAMPING_RATIOS: [f64; 3] = [1.0, 3.0, 10.0];

/// The impedance's damping (N·s/m, the session's `c` of eq. 10, which the
/// speed along the path multiplies) that gives it damping ratio `zeta` at
/// the mean speed of the session's first trial.
fn damping_for(config: &ScenarioConfig, zeta: f64) -> f64 {
    let imp = &config.impedance;
    let length = silc_learner::NominalPath::new(&config.path).map_or(1.0, |p| p.length());
    let speed = config
        .speed
        .plan(1, length)
        .mean_speed(length)
        .max(config.min_speed_m_s);
    zeta * 2.0 * (imp.mass_kg * imp.stiffness_n_m).sqrt() / speed
}

/// The first stage's candidates: λ a quarter to four times the session's,
/// the damping the session's or one of [`DAMPING_RATIOS`] (absolute, so
/// that tuning a tuned session again does not compound it), the session's
/// robustness with the sensor tared where it showed a bias or the session
/// teaches, and a dead band
/// that covers its noise ([`dead_band`]).
pub fn stage_one(config: &ScenarioConfig, model: &RobotModel) -> Vec<Candidate> {
    let biased = model.sensor.is_some_and(|s| s.bias_n.abs() > TARE_ABOVE_N);
    // A session that teaches (fd = 0 everywhere) starts out of contact,
    // nobody touching the robot: its sensor is tared there, whatever bias
    // it has — a trial cannot tell one, and one learned from moves the
    // path for ever.
    let biased = biased || config.session().teaches();
    let own = current(config);
    let tare = own
        .force_tare_s
        .or(biased.then_some(silc_learner::Robustness::TARE_S));
    let band = dead_band(config, model);
    let mut dampings = vec![own.damping_n_s_m];
    for zeta in DAMPING_RATIOS {
        let c = damping_for(config, zeta);
        if !dampings.iter().any(|d| (d / c - 1.0).abs() < 0.05) {
            dampings.push(c);
        }
    }
    let mut out = Vec::new();
    for scale in [0.25, 0.5, 1.0, 2.0, 4.0] {
        for &damping in &dampings {
            out.push(Candidate {
                learning_rate_m_n: own.learning_rate_m_n * scale,
                damping_n_s_m: damping,
                force_tare_s: tare,
                force_deadband_n: band,
                ..own
            });
        }
    }
    out
}

/// The dead band a session on a robot with `model`'s sensor needs: the
/// session's, or where that is narrower than the sensor's noise and drift
/// (2.5 σ of the noise as the learner reads it), one that covers them — a
/// band inside the noise learns the noise, trial after trial.
fn dead_band(config: &ScenarioConfig, model: &RobotModel) -> Option<f64> {
    let own = config.robustness.force_deadband_n;
    // Up to the next 0.01 N: a noise identified again a little apart is
    // no change to make.
    let noise = model
        .sensor
        .map(|s| ((2.5 * s.noise_n + s.drift_n) * 100.0 - 1e-9).ceil() / 100.0)
        .filter(|b| *b > own.unwrap_or(0.0));
    noise.or(own)
}

/// Whether the session's trials repeat one task over `trials` trials: the
/// same planned pace in each (a person's pace varies around one nominal,
/// and counts). A gain decay assumes so: it averages out what differs from
/// one trial to the next, and a pace that rises trial by trial differs in
/// each, which a decayed gain no longer follows.
fn repeats(config: &ScenarioConfig, trials: usize) -> bool {
    paces_judged(config, 1, 1, 1..=trials.max(2))
}

/// The second stage's, around `best` of the first: λ half to twice it;
/// the lead none or the robot's delay and lag; the in-trial share the
/// paper's, half, or none; the dead band one that covers the sensor's
/// noise ([`dead_band`]); the gain decay off or, where the trials repeat
/// one task ([`repeats`]) over `trials`, after 5 trials.
pub fn stage_two(
    config: &ScenarioConfig,
    model: &RobotModel,
    best: &Candidate,
    trials: usize,
) -> Vec<Candidate> {
    // To the millisecond (the identification's own accuracy is 5 ms).
    let lead = ((model.delay_s + model.lag.time_constant_s()) * 1e3).round() / 1e3;
    let leads = [None, (lead > 0.0).then_some(lead.min(1.0))];
    let band = dead_band(config, model);
    let decays: &[Option<f64>] = if repeats(config, trials) {
        &[None, Some(5.0)]
    } else {
        &[None]
    };
    let mut out = Vec::new();
    for scale in [0.5, 1.0, 2.0] {
        for lead in leads {
            for share in [None, Some(0.5), Some(0.0)] {
                for &decay in decays {
                    let c = Candidate {
                        learning_rate_m_n: best.learning_rate_m_n * scale,
                        learning_lead_s: lead,
                        in_trial_feedback: share,
                        force_deadband_n: band,
                        gain_decay_after_trials: decay,
                        ..*best
                    };
                    if !out.contains(&c) {
                        out.push(c);
                    }
                }
            }
        }
    }
    out
}

/// Tunes `config` (a session's scenario: its world, path and parameters)
/// for the robot `model`, judged over `trials` trials at the paces the
/// session plans for its trials from `from_trial` on (the next to run):
/// a pace that rises trial by trial damps the impedance's mode more
/// (`v·c`, eq. 10) and asks the learner to follow a task that changes, so
/// the parameters that hold at trial 1's pace may not at trial 12's.
///
/// # Errors
/// The scenario cannot be run.
pub fn tune(
    config: &ScenarioConfig,
    model: &RobotModel,
    from_trial: usize,
    trials: usize,
) -> Result<TuneReport, LabError> {
    let ahead = ScenarioConfig {
        speed: config.speed.from_trial(from_trial),
        ..config.clone()
    };
    let config = &ahead;
    // The limits' warnings of the variants tried are not the robot's.
    let quiet = |c: &Candidate| {
        tracing::subscriber::with_default(tracing::subscriber::NoSubscriber::default(), || {
            score(config, model, c, from_trial, trials)
        })
    };
    let run = |all: &[Candidate]| -> Result<Vec<Scored>, LabError> {
        all.par_iter().map(quiet).collect()
    };
    let best = |scored: &[Scored]| {
        scored
            .iter()
            .filter(|s| s.safe)
            .min_by(|a, b| rank(a).total_cmp(&rank(b)))
            .cloned()
    };
    // λ and the damping first, then the robustness tools around the best.
    let first = run(&stage_one(config, model))?;
    let own = current(config);
    let around = best(&first).map_or(own, |s| s.candidate);
    let second = run(&stage_two(config, model, &around, trials))?;
    let candidates = first.len() + second.len();
    let mut all = first;
    all.extend(second);
    Ok(TuneReport {
        model: *model,
        recommended: best(&all),
        current: quiet(&own)?,
        candidates,
    })
}

/// Whether the session's trials `ahead` are planned to go at paces within
/// those of the trials a tuning judged (`trials` from `judged_from`, see
/// [`tune`]): where they are not, the tuning is to be made again at the
/// paces ahead. A person's pace, and a plan of one pace, always are.
pub fn paces_judged(
    config: &ScenarioConfig,
    judged_from: usize,
    trials: usize,
    ahead: std::ops::RangeInclusive<usize>,
) -> bool {
    let Some(plan) = config.speed.planned() else {
        return true;
    };
    let (lo, hi) = (judged_from..judged_from + trials.max(1))
        .map(|j| plan.speed(j))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    ahead
        .map(|j| plan.speed(j))
        .all(|v| v >= lo - 1e-9 && v <= hi + 1e-9)
}

/// A response identified again differs from an earlier one by more than
/// this delay (s) or this share of its lag: the robot drifted, and is tuned
/// for again. The identification's own accuracy on a trial.
pub const DRIFT_DELAY_S: f64 = 0.005;
pub const DRIFT_LAG: f64 = 0.2;

/// Whether the robot's response `now` drifted from `before`.
pub fn drifted(before: &Response, now: &Response) -> bool {
    let (a, b) = (before.lag.time_constant_s(), now.lag.time_constant_s());
    (now.delay_s - before.delay_s).abs() > DRIFT_DELAY_S
        || (a.max(b) > 0.0 && ((b - a).abs() / a.max(1e-3)) > DRIFT_LAG)
}

/// What the tuner found last: the robot's response, and the first of the
/// [`TRIALS`] trials it judged the parameters over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Last {
    pub response: Response,
    pub judged_from: usize,
    /// The impedance the robot was found to realise, where it was not the
    /// session's (the next identification looks about it too).
    pub impedance: Option<silc_learner::Impedance>,
}

/// Why a check tunes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Why {
    /// Nothing was tuned before.
    First,
    /// The robot's response drifted from the last tuning's
    /// ([`drifted`]).
    Drifted,
    /// The robot responds as before, and the trials until the next check
    /// go at paces the last tuning did not judge ([`paces_judged`]).
    NewPaces,
}

/// Whether the check after trial `n`, the robot responding `now`, tunes
/// (and why), given what the tuner found `last`; `None`: the robot
/// responds as then and the trials until the next check go at paces it
/// judged, so nothing is tuned.
pub fn why_tune(
    config: &ScenarioConfig,
    last: Option<&Last>,
    now: &Response,
    n: usize,
) -> Option<Why> {
    let Some(last) = last else {
        return Some(Why::First);
    };
    if drifted(&last.response, now) {
        Some(Why::Drifted)
    } else if !paces_judged(config, last.judged_from, TRIALS, n + 1..=n + RECHECK_EVERY) {
        Some(Why::NewPaces)
    } else {
        None
    }
}

/// How good a safe candidate is (lower is better): the sum of the worst
/// model's error ratio over the trials after the first — fast and far.
fn rank(s: &Scored) -> f64 {
    s.worst_ratio.iter().skip(1).sum()
}

/// `candidate` on every model, over `trials` trials from the session's
/// `from_trial` (`config`'s pace already from it; what is said of a trial
/// names the session's).
fn score(
    config: &ScenarioConfig,
    model: &RobotModel,
    candidate: &Candidate,
    from_trial: usize,
    trials: usize,
) -> Result<Scored, LabError> {
    let session_trial = |j: usize| j + from_trial.max(1) - 1;
    let mut true_error_n = Vec::new();
    let mut worst_ratio = vec![0.0f64; trials];
    let mut why_not = None;
    // A robot found to realise another impedance is modelled with it, and
    // with the commanded one too: each is a model error the other may be.
    let impedances: &[Option<silc_learner::Impedance>] = match model.impedance {
        Some(z) => &[Some(z), None],
        None => &[None],
    };
    let models = impedances
        .iter()
        .flat_map(|z| MODEL_ERRORS.iter().map(move |&(d, l)| (d, l, *z)));
    for (k, (delay, lag, impedance)) in models.enumerate() {
        let mut c = candidate.apply(config);
        c.realism = model.realism(&config.realism, delay, lag);
        c.robot_impedance = impedance.or(c.robot_impedance);
        let which = if model.impedance.is_some() && impedance.is_none() {
            " and the session's impedance"
        } else {
            ""
        };
        if let Some(s) = model.sensor {
            c.force_noise_n = s.white_noise_n(c.rate_hz);
        }
        let report = silc_sim::run(
            &c,
            Method::Silc,
            RunOptions {
                iterations: Some(trials),
                ..RunOptions::default()
            },
        )?;
        let errors: Vec<f64> = report
            .iterations
            .iter()
            .map(|i| i.true_mean_abs_force_error_n)
            .collect();
        if let Some(i) = report.iterations.iter().find(|i| i.status != "completed") {
            why_not.get_or_insert_with(|| {
                format!(
                    "trial {} {} on the model with {:.0} % of the delay and {:.0} % of the lag{which}: {}",
                    session_trial(i.iteration),
                    i.status,
                    delay * 100.0,
                    lag * 100.0,
                    i.abort_reason.as_deref().unwrap_or("")
                )
            });
        }
        if let Some(j) = rises(&errors) {
            why_not.get_or_insert_with(|| {
                format!(
                    "the error rose again at trial {} on the model with {:.0} % of the delay and {:.0} % of the lag{which}",
                    session_trial(j),
                    delay * 100.0,
                    lag * 100.0
                )
            });
        }
        let first = errors.first().copied().unwrap_or(f64::NAN).max(1e-12);
        for (w, e) in worst_ratio.iter_mut().zip(&errors) {
            *w = w.max(e / first);
        }
        if k == 0 {
            true_error_n = errors;
        }
    }
    Ok(Scored {
        candidate: *candidate,
        true_error_n,
        worst_ratio,
        safe: why_not.is_none(),
        why_not,
    })
}

/// The first trial (from 1) whose error rose above the one before by more
/// than [`RISE`] of trial 1's, past the first two: learning that rings.
fn rises(errors: &[f64]) -> Option<usize> {
    let first = *errors.first()?;
    errors
        .windows(2)
        .enumerate()
        .skip(1)
        .find(|(_, w)| !w[1].is_finite() || w[1] - w[0] > RISE * first)
        .map(|(j, _)| j + 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rise_past_the_start_counts_and_a_fall_does_not() {
        assert_eq!(rises(&[1.0, 0.5, 0.3, 0.2]), None);
        assert_eq!(rises(&[1.0, 0.5, 0.7, 0.2]), Some(3));
        assert_eq!(rises(&[1.0, 0.5, 0.55, 0.2]), None);
        assert_eq!(rises(&[1.0, 0.5, f64::NAN]), Some(3));
    }

    #[test]
    fn a_drift_is_a_change_past_the_identifications_own_accuracy() {
        let r = |delay_s, tau_s| Response {
            delay_s,
            lag: crate::identify::Lag::First { tau_s },
            residual_m: 0.0,
            explained: 1.0,
            samples: 1000,
        };
        assert!(!drifted(&r(0.040, 0.030), &r(0.043, 0.034)));
        assert!(
            drifted(&r(0.040, 0.030), &r(0.047, 0.030)),
            "a delay 7 ms longer"
        );
        assert!(
            drifted(&r(0.040, 0.030), &r(0.040, 0.040)),
            "a lag a third longer"
        );
        assert!(!drifted(&r(0.0, 0.0), &r(0.0, 0.0)));
    }

    #[test]
    fn a_pace_that_rises_past_the_trials_judged_asks_for_a_tuning_again() {
        // teach-one-obstacle: 0.1 + 0.01·j m/s.
        let rising = silc_sim::built_in("teach-one-obstacle").unwrap();
        // Judged over trials 3–10: trials 6–8 go at paces among them, 9–11 not.
        assert!(paces_judged(&rising, 3, 8, 6..=8));
        assert!(paces_judged(&rising, 3, 8, 8..=10));
        assert!(!paces_judged(&rising, 3, 8, 9..=11));
        // So a check after trial 5 tunes nothing, one after trial 8 again.
        let r = Response {
            delay_s: 0.04,
            lag: Lag::First { tau_s: 0.03 },
            residual_m: 0.0,
            explained: 1.0,
            samples: 1000,
        };
        let last = Last {
            response: r,
            judged_from: 3,
            impedance: None,
        };
        assert_eq!(why_tune(&rising, None, &r, 2), Some(Why::First));
        assert_eq!(why_tune(&rising, Some(&last), &r, 5), None);
        assert_eq!(why_tune(&rising, Some(&last), &r, 8), Some(Why::NewPaces));
        let slower = Response { delay_s: 0.05, ..r };
        assert_eq!(
            why_tune(&rising, Some(&last), &slower, 5),
            Some(Why::Drifted)
        );
        // One pace in every trial, or a person's: always judged.
        let mut steady = rising.clone();
        steady.speed = silc_sim::SpeedProfile::Planned(silc_learner::PlannedSpeed::Constant {
            speed_m_s: 0.1,
        });
        assert!(paces_judged(&steady, 3, 8, 30..=40));
        let mut person = rising;
        person.speed = silc_sim::SpeedProfile::HumanLike(
            serde_json::from_value(serde_json::json!({"nominal_m_s": 0.1})).unwrap(),
        );
        assert!(paces_judged(&person, 3, 8, 30..=40));
    }

    #[test]
    fn the_candidates_cover_the_robot_and_none_twice() {
        let config = silc_sim::built_in("teach-one-obstacle").unwrap();
        let model = RobotModel {
            delay_s: 0.04,
            lag: Lag::First { tau_s: 0.03 },
            sensor: Some(Sensor {
                bias_n: 0.5,
                noise_n: 0.3,
                drift_n: 0.0,
                lowpass_hz: None,
            }),
            impedance: None,
        };
        let one = stage_one(&config, &model);
        // The paper's 6 N·s/m at its first trial's 0.11 m/s (ζ 0.11), and
        // ζ 1, 3 and 10.
        assert_eq!(one.len(), 20);
        assert!(
            one.iter().all(|c| c.force_tare_s == Some(0.2)),
            "a bias is tared"
        );
        let dampings = |one: &[Candidate]| {
            let mut d: Vec<f64> = one.iter().map(|c| c.damping_n_s_m).collect();
            d.sort_by(f64::total_cmp);
            d.dedup();
            d
        };
        let critical = 2.0 * (1.0f64 * 9.0).sqrt() / 0.11;
        let expected = [6.0, critical, 3.0 * critical, 10.0 * critical];
        for (d, e) in dampings(&one).iter().zip(expected) {
            assert!((d - e).abs() < 1e-9, "{:?}", dampings(&one));
        }
        // Tuned again from the most damped, the grid stays where it was.
        let mut tuned = config.clone();
        tuned.impedance.damping_n_s_m = 10.0 * critical;
        assert_eq!(dampings(&stage_one(&tuned, &model)), dampings(&one)[1..]);
        // teach-one-obstacle's pace rises trial by trial: no gain decay.
        let two = stage_two(&config, &model, &one[7], 8);
        assert!(two.len() >= 18, "{}", two.len());
        assert!(two.iter().all(|c| c.gain_decay_after_trials.is_none()));
        let mut steady = config.clone();
        steady.speed = silc_sim::SpeedProfile::Planned(silc_learner::PlannedSpeed::Constant {
            speed_m_s: 0.1,
        });
        let decays = stage_two(&steady, &model, &one[7], 8);
        assert!(
            decays
                .iter()
                .any(|c| c.gain_decay_after_trials == Some(5.0))
        );
        assert!(two.iter().any(|c| c.learning_lead_s == Some(0.07)));
        assert!(two.iter().any(|c| c.force_deadband_n == Some(0.75)));
        assert!(two.iter().all(|c| c.damping_n_s_m == one[7].damping_n_s_m));
        for (i, a) in two.iter().enumerate() {
            assert!(!two[i + 1..].contains(a));
        }
        let r = model.realism(&config.realism, 1.3, 1.0);
        assert!(
            (r.latency_s - 0.05).abs() < 1e-12,
            "held to the simulator's bound"
        );
        // The same whole time constant: 2/ω = 30 ms.
        let w = std::f64::consts::TAU * r.controller_bandwidth_hz.unwrap();
        assert!((2.0 / w - 0.03).abs() < 1e-12);
        assert_eq!(r.force_bias_n, 0.5);
    }
}
