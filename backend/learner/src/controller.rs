//! What turns a robot's state into references: the [`Controller`] trait,
//! which the learner (sILC, and the time-indexed baseline) and every other
//! method implement, [`Demonstration`], the passive controller with which
//! a teacher shows a path, and [`Identification`], the reference program
//! the tuner identifies a robot from.

use crate::error::{LearnerError, finite_forces};
use crate::filter::{Impedance, SecondOrder};
use crate::grid::Profile;
use crate::learner::{Learner, Sample};
use crate::robust::{RateLimit, RateLimiter};

/// A method that turns the robot's state into references, trial by trial.
///
/// A trial is [`begin_trial`](Self::begin_trial), [`tick`](Self::tick) at
/// the control rate, then [`end_trial`](Self::end_trial) when the robot
/// reached the end or [`abort_trial`](Self::abort_trial) when the trial was
/// cut short (what it learned in it is forgotten).
pub trait Controller: Send + CloneController {
    /// Where the robot starts the next trial: the offset per normal axis
    /// (`axes` of them).
    fn start_offsets(&self, axes: usize) -> Vec<f64>;

    /// Starts a trial at `t0_s` on the robot's clock.
    fn begin_trial(&mut self, t0_s: f64);

    /// The reference offsets for this tick, one per axis. `force_error` is
    /// `f − fd(s)` per axis.
    ///
    /// # Errors
    /// A sample the controller refuses (non-finite, wrong axes, time running
    /// backwards); nothing in the controller changes then.
    fn tick(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
        dt_s: f64,
    ) -> Result<&[f64], LearnerError>;

    /// [`tick`](Self::tick), with the force error as it acted on it in
    /// that tick written into `acted` ([`acted_force_error`](Self::acted_force_error)
    /// after it): the control loop's one call a tick. The default asks
    /// `acted_force_error` first, which is the same for a method that acts
    /// on the measured error; one whose acted error the tick changes (the
    /// learner's tare) says it after.
    ///
    /// # Errors
    /// As `tick`.
    #[inline]
    fn tick_acting(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
        dt_s: f64,
        acted: &mut [f64],
    ) -> Result<&[f64], LearnerError> {
        self.acted_force_error(force_error, acted);
        self.tick(sample, force_error, dt_s)
    }

    /// The force error `f − fd` per axis (`force_error`) as this method
    /// acts on it now, into `out`: for the learner eq. (21)'s `ef`, after
    /// its tare and dead band; for the others `force_error` itself. The
    /// trial's headline figures are of it, the measured force beside them.
    fn acted_force_error(&self, force_error: &[f64], out: &mut [f64]) {
        out.copy_from_slice(force_error);
    }

    /// The trial reached the end of the path: keep what it learned.
    fn end_trial(&mut self);

    /// The trial was cut short: forget what it learned.
    fn abort_trial(&mut self);

    /// What it learned so far, one profile per axis: the learning methods'
    /// result (none for a method that learns nothing).
    fn learned_profiles(&self) -> Option<Vec<Profile>> {
        None
    }

    /// Goes on from what was learned before (stored profiles, and the
    /// trials kept since the learning began, for the gain's decay); a
    /// method that learns nothing has nothing to go on from.
    ///
    /// # Errors
    /// Profiles that do not fit (another grid, other axes).
    fn resume(
        &mut self,
        _profiles: Vec<Profile>,
        _trials_learned: u32,
    ) -> Result<(), LearnerError> {
        Ok(())
    }

    /// Keeps the commanded reference within `limit` from the next trial on
    /// (the robot's limits in force); a controller that cannot does nothing.
    fn limit_reference_rate(&mut self, _limit: Option<RateLimit>) {}
}

/// Lets a boxed controller be cloned (a session's controller is copied for
/// each trial's thread).
pub trait CloneController {
    fn clone_box(&self) -> Box<dyn Controller>;
}

impl<T: Controller + Clone + 'static> CloneController for T {
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn Controller> {
    fn clone(&self) -> Self {
        (**self).clone_box()
    }
}

impl Controller for Learner {
    fn start_offsets(&self, axes: usize) -> Vec<f64> {
        (0..axes).map(|i| self.start_offset(i, 0.0)).collect()
    }

    fn begin_trial(&mut self, t0_s: f64) {
        Learner::begin_trial(self, t0_s);
    }

    #[inline]
    fn tick(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
        _dt_s: f64,
    ) -> Result<&[f64], LearnerError> {
        self.tick_with_force_error(sample, force_error)
    }

    #[inline]
    fn tick_acting(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
        _dt_s: f64,
        acted: &mut [f64],
    ) -> Result<&[f64], LearnerError> {
        self.tick_learning_from(sample, force_error, acted)
    }

    #[inline]
    fn acted_force_error(&self, force_error: &[f64], out: &mut [f64]) {
        self.learned_force_error(force_error, out);
    }

    fn end_trial(&mut self) {
        Learner::end_trial(self);
    }

    fn abort_trial(&mut self) {
        self.discard_trial();
    }

    fn learned_profiles(&self) -> Option<Vec<Profile>> {
        Some(self.profiles().cloned().collect())
    }

    fn resume(&mut self, profiles: Vec<Profile>, trials_learned: u32) -> Result<(), LearnerError> {
        self.set_profiles(profiles)?;
        self.set_trials_learned(trials_learned);
        Ok(())
    }

    fn limit_reference_rate(&mut self, limit: Option<RateLimit>) {
        self.set_reference_rate(limit);
    }
}

/// A demonstration's guidance: the mass the person feels (kg). Light, so
/// that the robot follows a push within [`GUIDANCE_MASS_KG`] /
/// [`GUIDANCE_DAMPING_N_S_M`] = 50 ms, well inside a person's reaction.
pub const GUIDANCE_MASS_KG: f64 = 0.1;
/// A demonstration's guidance: its damping (N·s/m). A push of 1 N moves the
/// robot at 0.5 m/s; a soft grip (30 N/m) guiding it along a path as steep
/// as it is long at 0.1 m/s lags by under a centimetre.
pub const GUIDANCE_DAMPING_N_S_M: f64 = 2.0;

/// A demonstration: the robot follows the push with no learning, as a light
/// mass and a damper without stiffness (zero-gravity guidance, `M·ÿ + D·ẏ =
/// −ef` per axis from where the trial starts, [`GUIDANCE_MASS_KG`],
/// [`GUIDANCE_DAMPING_N_S_M`]). The reference also carries the robot's own
/// deflection under the push, cancelled as eq. (18) does (`e0f`, through the
/// target impedance eq. (10) the robot realises): so the robot's spring and
/// its speed-scaled damping (`v·c`, light at a person's pace) do not ring,
/// and the robot goes where the guidance takes it, `x = y`.
#[derive(Debug, Clone)]
pub struct Demonstration {
    /// The guidance: a mass and a damper.
    model: Impedance,
    /// The target impedance the robot realises (eq. 10), and the speed its
    /// damping is scaled with at the least.
    robot: Impedance,
    min_speed_m_s: f64,
    start: Vec<f64>,
    motion: Vec<SecondOrder>,
    /// eq. (15): the robot's deflection under the push, per axis.
    deflection: Vec<SecondOrder>,
    references: Vec<f64>,
}

impl Demonstration {
    /// A demonstration on a robot that realises `robot` (eq. 10, its
    /// damping scaled by the speed, at least `min_speed_m_s`).
    pub fn new(robot: Impedance, axes: usize, min_speed_m_s: f64) -> Self {
        Self {
            model: Impedance {
                mass_kg: GUIDANCE_MASS_KG,
                damping_n_s_m: GUIDANCE_DAMPING_N_S_M,
                stiffness_n_m: 0.0,
            },
            robot,
            min_speed_m_s,
            start: vec![0.0; axes],
            motion: vec![SecondOrder::default(); axes],
            deflection: vec![SecondOrder::default(); axes],
            references: vec![0.0; axes],
        }
    }

    /// Starts the next demonstrations from `start` (per axis).
    pub fn starting_at(mut self, start: Vec<f64>) -> Self {
        self.start = start;
        self
    }
}

impl Controller for Demonstration {
    fn start_offsets(&self, _axes: usize) -> Vec<f64> {
        self.start.clone()
    }

    fn begin_trial(&mut self, _t0_s: f64) {
        self.references.clone_from(&self.start);
        self.motion.fill(SecondOrder::default());
        self.deflection.fill(SecondOrder::default());
    }

    fn tick(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
        dt_s: f64,
    ) -> Result<&[f64], LearnerError> {
        finite_forces(force_error)?;
        if !sample.speed_m_s.is_finite() {
            return Err(LearnerError::invalid("speed_m_s", "must be finite"));
        }
        let v = sample.speed_m_s.abs().max(self.min_speed_m_s);
        for (i, (m, d)) in self.motion.iter_mut().zip(&mut self.deflection).enumerate() {
            m.step(&self.model, 1.0, -force_error[i], dt_s);
            // eq. (15): m·ë0f + v·c·ė0f + k·e0f = ef
            d.step(&self.robot, v, force_error[i], dt_s);
            // eq. (18)'s cancellation: xr = y + e0f, so that x = y.
            self.references[i] = self.start[i] + m.y + d.y;
        }
        Ok(&self.references)
    }

    fn end_trial(&mut self) {}

    fn abort_trial(&mut self) {}
}

/// An identification trial: the reference holds the trial's start offsets
/// but for the first normal, which makes a given motion about its start
/// (one offset per tick, held at its last value after its end), never
/// faster than its own rate limit nor the robot's. Nothing is learned; the
/// tuner identifies from the trial's samples how the robot follows its
/// reference. Where the robot moves along that normal faster than
/// `ringing_m_s` — faster than the motion asks: it rings against
/// something, a person's hand or a contact the motion excites — the
/// motion ends there, the reference going back to its start at its rate.
#[derive(Debug, Clone)]
pub struct Identification {
    start: Vec<f64>,
    motion: Vec<f64>,
    /// The motion's own rate limit, and the robot's where it has one.
    own: RateLimit,
    limit: RateLimit,
    ringing_m_s: f64,
    /// The ticks of this trial so far.
    ticks: usize,
    /// The tick the motion was ended at, where it rang.
    ended_at: Option<usize>,
    limiter: RateLimiter,
    references: Vec<f64>,
}

impl Identification {
    /// The `motion` (m along the first normal, per tick) from `start` (per
    /// axis), kept to `limit`, ended where the robot moves along the first
    /// normal faster than `ringing_m_s`.
    pub fn new(start: Vec<f64>, motion: Vec<f64>, limit: RateLimit, ringing_m_s: f64) -> Self {
        Self {
            references: start.clone(),
            start,
            motion,
            own: limit,
            limit,
            ringing_m_s,
            ticks: 0,
            ended_at: None,
            limiter: RateLimiter::default(),
        }
    }

    /// The tick of the last trial its motion was ended at (the robot rang),
    /// if it was.
    pub fn ended_at(&self) -> Option<usize> {
        self.ended_at
    }

    /// The motion's offset at tick `k` (its last after its end, and none
    /// once ended; none of an empty motion).
    fn motion_at(&self, k: usize) -> f64 {
        if self.ended_at.is_some() {
            return 0.0;
        }
        self.motion
            .get(k)
            .or(self.motion.last())
            .copied()
            .unwrap_or(0.0)
    }
}

impl Controller for Identification {
    fn start_offsets(&self, _axes: usize) -> Vec<f64> {
        self.start.clone()
    }

    fn begin_trial(&mut self, _t0_s: f64) {
        self.ticks = 0;
        self.ended_at = None;
        self.references.clone_from(&self.start);
        if let Some(x) = self.start.first() {
            self.limiter.start_at(*x);
        }
    }

    fn tick(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
        dt_s: f64,
    ) -> Result<&[f64], LearnerError> {
        finite_forces(force_error)?;
        if sample.position_m.len() != self.start.len()
            || sample.velocity_m_s.len() != self.start.len()
        {
            return Err(LearnerError::invalid(
                "position_m",
                format!(
                    "{} axes, the trial has {}",
                    sample.position_m.len(),
                    self.start.len()
                ),
            ));
        }
        if let (Some(start), Some(v)) = (self.start.first(), sample.velocity_m_s.first()) {
            if !v.is_finite() {
                return Err(LearnerError::invalid("velocity_m_s", "must be finite"));
            }
            if self.ended_at.is_none() && v.abs() > self.ringing_m_s {
                self.ended_at = Some(self.ticks);
            }
            let target = start + self.motion_at(self.ticks);
            self.references[0] = self.limiter.step(&self.limit, target, dt_s).0;
        }
        self.ticks += 1;
        Ok(&self.references)
    }

    fn end_trial(&mut self) {}

    fn abort_trial(&mut self) {}

    fn limit_reference_rate(&mut self, limit: Option<RateLimit>) {
        self.limit = limit.map_or(self.own, |l| l.tighter(self.own));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(c: &mut dyn Controller, k: usize) -> Vec<f64> {
        let zero = [0.0; 2];
        let sample = Sample {
            t_s: k as f64 * 1e-3,
            s_m: 0.0,
            speed_m_s: 0.1,
            position_m: &zero,
            velocity_m_s: &zero,
            force_n: &zero,
        };
        c.tick(&sample, &zero, 1e-3).unwrap().to_vec()
    }

    #[test]
    fn an_identification_makes_its_motion_on_the_first_normal_from_the_start_and_learns_nothing() {
        let motion = vec![0.0, 1e-4, 2e-4, 1e-4];
        let free = RateLimit {
            speed_m_s: 1.0,
            accel_m_s2: 1e4,
        };
        let mut c = Identification::new(vec![0.01, -0.02], motion.clone(), free, 1.0);
        assert_eq!(c.start_offsets(2), vec![0.01, -0.02]);
        for trial in 0..2 {
            c.begin_trial(0.0);
            let got: Vec<Vec<f64>> = (0..6).map(|k| tick(&mut c, k)).collect();
            for (k, r) in got.iter().enumerate() {
                let m = motion[k.min(motion.len() - 1)];
                assert!(
                    (r[0] - (0.01 + m)).abs() < 1e-15,
                    "trial {trial}, tick {k}: {r:?}"
                );
                assert_eq!(r[1], -0.02);
            }
            c.end_trial();
        }
        assert!(c.learned_profiles().is_none());
        // A non-finite force is refused, as every controller refuses it.
        let zero = [0.0; 2];
        let sample = Sample {
            t_s: 0.0,
            s_m: 0.0,
            speed_m_s: 0.1,
            position_m: &zero,
            velocity_m_s: &zero,
            force_n: &zero,
        };
        assert!(c.tick(&sample, &[f64::NAN, 0.0], 1e-3).is_err());
    }

    #[test]
    fn an_identification_keeps_to_the_robots_reference_rate() {
        let own = RateLimit {
            speed_m_s: 1.0,
            accel_m_s2: 1e4,
        };
        let mut c = Identification::new(vec![0.0], vec![0.0, 0.01, 0.01, 0.01], own, 1.0);
        c.limit_reference_rate(Some(RateLimit {
            speed_m_s: 0.25,
            accel_m_s2: 25.0,
        }));
        c.begin_trial(0.0);
        let zero = [0.0];
        let mut last = 0.0;
        for k in 0..4 {
            let sample = Sample {
                t_s: k as f64 * 1e-3,
                s_m: 0.0,
                speed_m_s: 0.1,
                position_m: &zero,
                velocity_m_s: &zero,
                force_n: &zero,
            };
            let r = c.tick(&sample, &zero, 1e-3).unwrap()[0];
            assert!((r - last).abs() <= 0.25e-3 + 1e-15, "tick {k}: {r}");
            last = r;
        }
        assert!(last < 0.01);
    }

    #[test]
    fn an_identification_that_rings_ends_its_motion_and_goes_back_to_its_start() {
        let limit = RateLimit {
            speed_m_s: 0.1,
            accel_m_s2: 100.0,
        };
        let mut c = Identification::new(vec![0.0], vec![0.001; 100], limit, 0.05);
        c.begin_trial(0.0);
        let zero = [0.0];
        let mut r = 0.0;
        for k in 0..60 {
            // The robot moves faster than the motion asks from tick 20 on.
            let v = [if k >= 20 { 0.2 } else { 0.0 }];
            let sample = Sample {
                t_s: k as f64 * 1e-3,
                s_m: 0.0,
                speed_m_s: 0.1,
                position_m: &zero,
                velocity_m_s: &v,
                force_n: &zero,
            };
            let next = c.tick(&sample, &zero, 1e-3).unwrap()[0];
            assert!(
                (next - r).abs() <= 0.1e-3 + 1e-15,
                "tick {k}: within its rate"
            );
            r = next;
            if k == 19 {
                assert!(r > 0.0009, "the motion made: {r}");
            }
        }
        assert_eq!(c.ended_at(), Some(20));
        assert!(r.abs() < 1e-12, "back at its start: {r}");
        // The next trial makes its motion again.
        c.begin_trial(0.0);
        assert_eq!(c.ended_at(), None);
    }
}
