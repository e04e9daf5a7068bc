//! The identification motion: what an identification trial makes a
//! robot's reference do along the first normal (a step, then a chirp),
//! sized to the limits the robot runs under, for
//! [`identify_response`](crate::identify::identify_response) to tell its
//! delay and lag from.

use serde::Serialize;
use silc_learner::{Impedance, TeachingSession};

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
/// response needs to be told ([`MIN_EXCITATION_M`](crate::identify::MIN_EXCITATION_M), a range of twice it).
pub const MOTION_MIN_AMPLITUDE_M: f64 = 0.001;
/// Its chirp's frequencies (Hz): from, and up to where the limits allow.
pub const MOTION_CHIRP_FROM_HZ: f64 = 0.5;
pub const MOTION_CHIRP_TO_HZ: f64 = 5.0;
/// Its chirp's lowest top frequency (Hz).
pub const MOTION_CHIRP_TO_MIN_HZ: f64 = 1.0;
/// Its chirp's length (s), where the trial is long enough.
pub const MOTION_CHIRP_S: f64 = 3.0;
/// Its chirp's least length (s), in a short trial.
pub const MOTION_CHIRP_MIN_S: f64 = 1.0;
/// The motion less its chirp (s): at rest, the step held, back, at rest.
const MOTION_FRAME_S: f64 = 0.25 + 1.0 + 0.5 + 0.25;
/// The time a trial goes on at rest after the motion, at the least (s):
/// the path's end is planned, not certain.
const MOTION_MARGIN_S: f64 = 0.5;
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
    /// rate, never at once. Its chirp is [`MOTION_CHIRP_S`] long where the
    /// trial, planned to take `planned_s`, is long enough, shorter where
    /// not (down to [`MOTION_CHIRP_MIN_S`]), so that the motion ends before
    /// the path does.
    ///
    /// # Errors
    /// A rate or a planned time that is not finite and positive (the field
    /// `rate_hz` or `planned_s`).
    pub fn within(
        safety: &silc_learner::SafetyConfig,
        rate_hz: f64,
        planned_s: f64,
    ) -> Result<Self, silc_learner::LearnerError> {
        for (field, v) in [("rate_hz", rate_hz), ("planned_s", planned_s)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(silc_learner::LearnerError::invalid(
                    field,
                    format!("must be finite and > 0, got {v}"),
                ));
            }
        }
        let chirp_s = (planned_s - MOTION_FRAME_S - MOTION_MARGIN_S)
            .clamp(MOTION_CHIRP_MIN_S, MOTION_CHIRP_S);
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
        let offsets: Vec<f64> = motion(amplitude, f1, chirp_s, dt)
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
    /// The motion of identification trial `index` of `session`, along a
    /// path `length_m` long planned at `speed_m_s` (where the robot keeps
    /// its own pace, `None`: [`identification_pace`]), for a robot at
    /// `rate_hz` under `safety`: [`within`](Self::within) for the time the
    /// trial is planned to take.
    ///
    /// # Errors
    /// As [`within`](Self::within).
    pub fn for_trial(
        session: &TeachingSession,
        index: usize,
        length_m: f64,
        speed_m_s: Option<f64>,
        safety: &silc_learner::SafetyConfig,
        rate_hz: f64,
    ) -> Result<Self, silc_learner::LearnerError> {
        let pace = speed_m_s.unwrap_or_else(|| identification_pace(session, index));
        Self::within(safety, rate_hz, length_m / pace)
    }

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

/// The least damping ratio of an identification trial's target impedance
/// at its pace.
pub const MOTION_DAMPING_RATIO: f64 = 1.0;

/// The target impedance identification trial `index` of `session` has the
/// robot realise (eq. 10, `m·ë + v·c·ė + k·e`): the session's, its damping
/// raised where the impedance's mode would be damped less than
/// [`MOTION_DAMPING_RATIO`] at the trial's planned pace (the slowest its
/// damping is scaled by, `min_speed_m_s`, where none is planned). On a
/// soft teaching impedance a robot late on its force swings against a
/// person's hand or a contact by itself, and the motion sets it going;
/// the delay and the lag it is run for do not depend on the impedance (its
/// give is taken off before they are fitted).
pub fn identification_impedance(session: &TeachingSession, index: usize) -> Impedance {
    let pace = identification_pace(session, index);
    let z = session.impedance;
    let critical = 2.0 * MOTION_DAMPING_RATIO * (z.stiffness_n_m * z.mass_kg).sqrt() / pace;
    Impedance {
        damping_n_s_m: z.damping_n_s_m.max(critical),
        ..z
    }
}

/// The pace identification trial `index` of `session` is planned at
/// (m/s): the session's planned pace for it, or the slowest its damping is
/// scaled by (`min_speed_m_s`) where none is planned.
pub fn identification_pace(session: &TeachingSession, index: usize) -> f64 {
    session
        .speed
        .as_ref()
        .map_or(session.min_speed_m_s, |p| p.speed(index))
        .max(session.min_speed_m_s)
}

/// `session` as its identification trial `index` runs: under
/// [`identification_impedance`].
pub fn as_identified(session: &TeachingSession, index: usize) -> TeachingSession {
    TeachingSession {
        impedance: identification_impedance(session, index),
        ..session.clone()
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
            "the reference moves {:.1} mm along the first normal and back (a step held for 1 s), then a chirp of {:.1} mm from {MOTION_CHIRP_FROM_HZ} to {:.1} Hz: over the first {:.1} s of the trial, at most {:.0} mm/s. Then it holds its start to the path's end. Should the robot move along the normal faster than {MOTION_RINGING} times that (ringing against something), the motion stops there, the reference back at its start",
            1e3 * self.amplitude_m,
            1e3 * self.amplitude_m,
            self.chirp_to_hz,
            self.duration_s,
            1e3 * self.speed_m_s
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_a_short_trial_the_motion_is_shorter_and_ends_before_the_path() {
        let safety = silc_learner::SafetyConfig::collaborative();
        let long = IdentificationMotion::within(&safety, 1000.0, 20.0).unwrap();
        assert!((long.duration_s - (MOTION_FRAME_S + MOTION_CHIRP_S)).abs() < 1e-9);
        // teach-realistic: 0.4 m at 0.1 m/s.
        let short = IdentificationMotion::within(&safety, 1000.0, 4.0).unwrap();
        assert!(short.duration_s <= 4.0 - MOTION_MARGIN_S + 1e-9, "{short}");
        assert!(short.offsets_m.last().unwrap().abs() < 1e-9);
        assert_eq!(short.chirp_to_hz, long.chirp_to_hz);
        let shortest = IdentificationMotion::within(&safety, 1000.0, 1.0).unwrap();
        assert!((shortest.duration_s - (MOTION_FRAME_S + MOTION_CHIRP_MIN_S)).abs() < 1e-9);
        assert!(IdentificationMotion::within(&safety, 1000.0, 0.0).is_err());
    }

    #[test]
    fn an_identification_runs_damped_at_least_critically_at_its_pace() {
        let mut session = silc_sim::built_in("teach-one-obstacle").unwrap().session();
        session.speed = Some(silc_learner::PlannedSpeed::Constant { speed_m_s: 0.1 });
        // 9 N/m, 1 kg, 6 N·s/m: at 0.1 m/s, 0.6 N·s/m against 6 critical.
        let z = identification_impedance(&session, 1);
        assert!((z.damping_n_s_m - 60.0).abs() < 1e-9, "{z:?}");
        assert_eq!(
            (z.mass_kg, z.stiffness_n_m),
            (session.impedance.mass_kg, session.impedance.stiffness_n_m)
        );
        assert_eq!(as_identified(&session, 1).impedance, z);
        // Damped enough already: kept.
        session.impedance.damping_n_s_m = 300.0;
        assert_eq!(identification_impedance(&session, 1), session.impedance);
        // No planned pace: the slowest the damping is scaled by.
        session.impedance.damping_n_s_m = 6.0;
        session.speed = None;
        let z = identification_impedance(&session, 1);
        assert!(
            (z.damping_n_s_m - 6.0 / session.min_speed_m_s).abs() < 1e-9,
            "{z:?}"
        );
    }
    use crate::identify::tests::robot;
    use crate::identify::{Lag, MIN_EXCITATION_M, identify_response};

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
            let m = IdentificationMotion::within(&safety, rate_hz, 20.0).unwrap();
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
        assert!(IdentificationMotion::within(&collaborative, 0.0, 20.0).is_err());
        assert!(IdentificationMotion::within(&collaborative, f64::NAN, 20.0).is_err());
        let said = IdentificationMotion::within(&collaborative, 1000.0, 20.0)
            .unwrap()
            .to_string();
        assert!(said.contains("4.0 mm") && said.contains("5.0 Hz"), "{said}");
    }
}
