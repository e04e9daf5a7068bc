//! One normal axis of the learner: its profiles, filter and reference,
//! and the steps of one tick of the law on it (eq. 21's update, eq. 18's
//! reference, the profile written), with what a tick shares across axes.

use std::collections::VecDeque;

use crate::config::LearnerConfig;
use crate::filter::SecondOrder;
use crate::grid::Profile;
use crate::robust::RateLimiter;

#[derive(Debug, Clone)]
pub(crate) struct AxisState {
    /// `x̂d_{j−1}`: the profile the current pass reads.
    pub(crate) previous: Profile,
    /// `x̂d_j`: the profile the current pass writes.
    pub(crate) current: Profile,
    /// The profile when the trial began, for the trial's change metric.
    pub(crate) at_trial_start: Profile,
    /// `e0f` and its rate: the force filter, eq. (15).
    pub(crate) filter: SecondOrder,
    /// The last value of `x̂d_j` computed while moving: held while stopped.
    pub(crate) held: Option<f64>,
    /// The last point written in this pass, `(index, value)`.
    pub(crate) last_point: Option<(f64, f64)>,
    /// The cell (between two nodes, open) the last point lay in: a segment
    /// from it that stays inside writes no node, and is not looked at.
    pub(crate) cell: (f64, f64),
    /// The learned value as the reference follows it (first-order smoothed).
    pub(crate) smoothed: Option<f64>,
    /// The rate limit of the commanded reference.
    pub(crate) limiter: RateLimiter,
    /// With a phase lead: the points the robot passed within the lead,
    /// `(index, value written)`, oldest first; the last point the update
    /// wrote behind the robot; and the last update, for the points left
    /// at the pass's end.
    pub(crate) behind: VecDeque<(f64, f64)>,
    pub(crate) lead_point: Option<(f64, f64)>,
    pub(crate) last_learn: f64,
}

/// What one tick of the law needs, the same for every axis: where it is,
/// and the trial's [`Steady`] part (borrowed, not copied, every tick).
pub(crate) struct Tick<'a> {
    /// Where on the profile the tick is: `s` (or the time since the start).
    pub(crate) index: f64,
    pub(crate) moving: bool,
    /// `max(|v|, v_min)`: the speed the filter and `ev/v` use.
    pub(crate) v_eff: f64,
    /// The weight of `ev/v`: the decay, the in-trial feedback's share and
    /// the soft start.
    pub(crate) kick: f64,
    pub(crate) steady: &'a Steady,
}

/// What a tick takes from the configuration and the trial's gain, worked
/// out once a trial (a division, a rounding) rather than every tick.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Steady {
    pub(crate) dt: f64,
    stop_speed: f64,
    min_speed: f64,
    /// `λ` of this trial (the learning rate times its decay).
    pub(crate) lambda: f64,
    gain_share: f64,
    /// The in-trial feedback's share of `e0f` in the reference.
    pub(crate) share: f64,
    /// The reference's first-order lag, per tick.
    pub(crate) follow: f64,
    /// With a phase lead: how many moving ticks behind the update goes.
    pub(crate) lead: Option<usize>,
}

impl Steady {
    /// For a trial of `cfg` at learning-rate factor `gain`.
    pub(crate) fn new(cfg: &LearnerConfig, gain: f64) -> Self {
        let robust = &cfg.robustness;
        let dt = cfg.control_period_s;
        let share = robust.feedback_share();
        Self {
            dt,
            stop_speed: cfg.stop_speed_m_s,
            min_speed: cfg.min_speed_m_s,
            lambda: cfg.learning_rate_m_n * gain,
            gain_share: gain * share,
            share,
            follow: dt / (cfg.reference_time_constant_s + dt),
            lead: robust.learning_lead_s.map(|_| cfg.lead_ticks()),
        }
    }
}

impl<'a> Tick<'a> {
    #[inline]
    pub(crate) fn new(
        steady: &'a Steady,
        robust: &crate::Robustness,
        speed_m_s: f64,
        index: f64,
        travelled_m: f64,
    ) -> Self {
        Self {
            index,
            moving: speed_m_s.abs() >= steady.stop_speed,
            // Not `f64::max` (its NaN handling): the speed is checked finite.
            v_eff: if speed_m_s.abs() > steady.min_speed {
                speed_m_s.abs()
            } else {
                steady.min_speed
            },
            kick: steady.gain_share * robust.start_weight(travelled_m),
            steady,
        }
    }
}

impl AxisState {
    /// eq. (21): `x̂d_j(s) = x̂d_{j−1}(s) − λ·ef(s) + ev(s)/v`, the `ev/v`
    /// term (the kick from rest) eased in at the start, the whole within
    /// the per-trial bound from `start`. Stopped: no update, the value of
    /// the previous moment is kept.
    #[inline(always)]
    pub(crate) fn learn(
        &mut self,
        tick: &Tick,
        robust: &crate::Robustness,
        start: f64,
        ef: f64,
        ev: f64,
    ) -> f64 {
        if !tick.moving {
            return *self
                .held
                .get_or_insert_with(|| self.previous.at(tick.index));
        }
        // Within the deadband nothing is learned, the ev/v term neither: it
        // carries the noise the deadband holds back (its derivative, 1/v).
        let quiet = ef == 0.0 && robust.force_deadband_n.is_some();
        let (learn, kick) = if quiet {
            (0.0, 0.0)
        } else {
            (-tick.steady.lambda * ef, tick.kick * ev / tick.v_eff)
        };
        if tick.steady.lead.is_some() {
            // The learning term goes behind the robot (in `write`, once
            // this tick's point is written).
            self.last_learn = learn;
            robust.bound(start, self.previous.at(tick.index) + kick)
        } else {
            robust.bound(start, self.previous.at(tick.index) + learn + kick)
        }
    }

    /// eq. (18): `xr = e0f + x̂d_j(s)`, the reference following `x̂d`
    /// through a first-order lag and within the rate limit. Where the limit
    /// holds it back, `xd_hat` becomes what was commanded (anti-windup).
    #[inline(always)]
    pub(crate) fn command(
        &mut self,
        tick: &Tick,
        robust: &crate::Robustness,
        cfg: &LearnerConfig,
        start: f64,
        xd_hat: &mut f64,
    ) -> f64 {
        // The lag: x̂d depends on ef, which depends on where the robot is,
        // which is x̂d. In continuous time the robot's dynamics resolve that
        // loop; at a tick rate it needs λ·ke < 2τ/dt + 1 to stay stable.
        let share = tick.steady.share;
        let last = match self.smoothed {
            Some(last) => last,
            None => self.start_smoothed(tick.index, share),
        };
        let smoothed = last + tick.steady.follow * (*xd_hat - last);
        self.smoothed = Some(smoothed);
        let reference = share * self.filter.y + smoothed;
        let Some(limit) = &cfg.reference_rate else {
            return reference;
        };
        let (commanded, held_back) = self.limiter.step(limit, reference, tick.steady.dt);
        if held_back {
            // Learn the learned part actually commanded, and follow on from it.
            let learned = commanded - share * self.filter.y;
            self.smoothed = Some(learned);
            if tick.moving {
                *xd_hat = robust.bound(start, learned);
            }
        }
        commanded
    }

    /// The trial's first tick: the reference starts where the robot is.
    #[cold]
    #[inline(never)]
    fn start_smoothed(&mut self, index: f64, share: f64) -> f64 {
        let at = self.previous.at(index);
        self.limiter.start_at(at + share * self.filter.y);
        self.smoothed = Some(at);
        at
    }

    /// Writes `x̂d_j` at this tick's point (the segment from the last one,
    /// marking the nodes it covers); with a phase lead, the learning term
    /// onto the point passed a lead ago.
    #[inline(always)]
    pub(crate) fn write(
        &mut self,
        tick: &Tick,
        robust: &crate::Robustness,
        xd_hat: f64,
        mark: &mut impl FnMut(usize),
    ) {
        let index = tick.index;
        match self.last_point {
            Some((from, _)) if within(self.cell, from, index) => {}
            Some(from) => {
                self.current
                    .write_segment(from, (index, xd_hat), &mut *mark);
                self.cell = self.current.cell_around(index);
            }
            None => {
                if let Some(node) = self.current.write_if_node(index, xd_hat) {
                    mark(node);
                }
                self.cell = self.current.cell_around(index);
            }
        }
        self.last_point = Some((index, xd_hat));
        self.held = Some(xd_hat);
        if let Some(lead) = tick.steady.lead {
            self.behind.push_back((index, xd_hat));
            if self.behind.len() > lead
                && let Some(point) = self.behind.pop_front()
            {
                self.learn_behind(robust, point, self.last_learn);
            }
        }
    }

    /// With a phase lead, the stretch between the last point written behind
    /// the robot and where the pass ended takes the last update (no error
    /// was measured a lead after it).
    pub(crate) fn finish_lead(&mut self, robust: &crate::Robustness) {
        while let Some(point) = self.behind.pop_front() {
            self.learn_behind(robust, point, self.last_learn);
        }
        self.lead_point = None;
    }

    /// Writes `learn` onto the point `(index, value)` the robot passed a
    /// lead ago (the value written there then), within the per-trial bound.
    pub(crate) fn learn_behind(
        &mut self,
        robust: &crate::Robustness,
        (index, value): (f64, f64),
        learn: f64,
    ) {
        let at = robust.bound(self.at_trial_start.at(index), value + learn);
        match self.lead_point {
            Some(from) => self.current.write_segment(from, (index, at), |_| {}),
            None => {
                self.current.write_if_node(index, at);
            }
        }
        self.lead_point = Some((index, at));
    }
}

/// Whether the segment from `a` to `b` lies strictly inside the open
/// interval `cell` (plain comparisons: no value is NaN but an empty cell's).
#[inline(always)]
fn within(cell: (f64, f64), a: f64, b: f64) -> bool {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    cell.0 < lo && hi < cell.1
}
