//! What turns a robot's state into references: the [`Controller`] trait,
//! which the learner (sILC, and the time-indexed baseline) and every other
//! method implement, and [`Demonstration`], the passive controller with
//! which a teacher shows a path.

use crate::error::{LearnerError, finite_forces};
use crate::filter::{Impedance, SecondOrder};
use crate::grid::Profile;
use crate::learner::{Learner, Sample};
use crate::robust::RateLimit;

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
