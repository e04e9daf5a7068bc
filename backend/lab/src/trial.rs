//! What both of the CPU path's kernels share: the model's tables as
//! profiles, and a trial's clock.

use silc_learner::Profile;

use crate::model::SessionModel;

/// The environment and desired force as profiles, shared by all variants.
pub(crate) struct Tables {
    pub(crate) stiffness: Profile,
    pub(crate) rest: Profile,
    pub(crate) desired: Profile,
    pub(crate) initial: Profile,
}

impl Tables {
    pub(crate) fn new(model: &SessionModel) -> Self {
        Self {
            stiffness: model.profile(&model.stiffness_n_m),
            rest: model.profile(&model.rest_m),
            desired: model.profile(&model.desired_n),
            initial: model.profile(&model.initial_m),
        }
    }
}

/// A trial's progress along the path at one speed, tick by tick, and the
/// time limit that ends it (both paths step it the same).
pub(crate) struct TrialClock {
    length: f64,
    speed: f64,
    dt: f64,
    limit: f64,
    /// Where the plan is (m), the time (s) and the tick (from 0).
    pub(crate) s: f64,
    pub(crate) time: f64,
    pub(crate) tick: u32,
}

impl TrialClock {
    /// Trial of `model` at `speed`, from its start.
    pub(crate) fn new(model: &SessionModel, speed: f64) -> Self {
        let length = model.grid.length;
        Self {
            length,
            speed,
            dt: 1.0 / model.rate_hz,
            limit: silc_learner::trial_time_limit_s(length / speed),
            s: 0.0,
            time: 0.0,
            tick: 0,
        }
    }

    /// On to the next tick; `false` where the one just taken was the
    /// trial's last (at the path's end, or at the time limit).
    #[inline(always)]
    pub(crate) fn advance(&mut self) -> bool {
        let at_end = self.s >= self.length;
        self.s = (self.s + self.speed * self.dt).min(self.length);
        self.time += self.dt;
        self.tick += 1;
        !(at_end || self.time >= self.limit)
    }
}
