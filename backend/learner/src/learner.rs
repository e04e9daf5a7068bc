//! The spatial iterative learning law: samples in, references out.

use crate::axis::{AxisState, Steady, Tick};
use crate::config::{Indexing, LearnerConfig, MAX_AXES};
use crate::error::LearnerError;
use crate::filter::{Coefficients, SecondOrder};
use crate::grid::Profile;
use crate::metrics::{ErrorStats, TrialMetrics, norm};
use crate::robust::RateLimiter;
use std::collections::VecDeque;

/// One measurement of the robot, in path coordinates. The slices hold one
/// value per normal axis.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Time (s); only checked to be finite and non-decreasing.
    pub t_s: f64,
    /// Progress along the path (m).
    pub s_m: f64,
    /// `v = ds/dt` (m/s); negative on a return pass.
    pub speed_m_s: f64,
    /// Offset of the robot from the nominal path along each normal (m).
    pub position_m: &'a [f64],
    /// Rate of that offset (m/s).
    pub velocity_m_s: &'a [f64],
    /// Measured force along each normal (N).
    pub force_n: &'a [f64],
}

/// The sILC learner for one session: owns the learned profile of every axis.
///
/// Call [`begin_trial`](Self::begin_trial), then [`tick`](Self::tick) at the
/// control rate, then [`end_trial`](Self::end_trial). Between ticks nothing is
/// allocated.
#[derive(Debug, Clone)]
pub struct Learner {
    config: LearnerConfig,
    axes: Vec<AxisState>,
    /// The per-axis values of a tick, in place (the axes past the
    /// configuration's stay 0): no length to check, no pointer to follow.
    references: [f64; MAX_AXES],
    /// The last tick's `ef` per axis as eq. (21) took it: after the tare
    /// and the dead band (0 while taring). The learner's figures are of it.
    learned_errors: [f64; MAX_AXES],
    /// The last tick was within the tare window.
    taring: bool,
    in_trial: bool,
    trial_t0: f64,
    last_t: f64,
    direction: i8,
    visited: Vec<bool>,
    visited_count: usize,
    stats: ErrorStats,
    /// Path travelled in this trial (m), for the soft start.
    travelled_m: f64,
    last_s: Option<f64>,
    /// Reused by the Q-filter.
    scratch: Vec<f64>,
    /// `fd` of each axis where it is a constant (most sessions): read
    /// rather than evaluated each tick.
    fd_constant: [Option<f64>; MAX_AXES],
    /// The force tare: the sum and count of the force errors seen within
    /// the tare window, per axis, and the bias once it is over.
    tare: [(f64, u32); MAX_AXES],
    bias: Option<[f64; MAX_AXES]>,
    /// Trials kept since the learning began (for the gain's decay).
    trials_learned: u32,
    /// What every tick of this trial takes from the configuration.
    steady: Steady,
    /// The force filter's coefficients at the speed `v_eff` of the last
    /// tick (the same for every axis). The impedance and the period are
    /// the configuration's, fixed for the learner's life: the speed is the
    /// key (NaN before the first tick: equal to no speed).
    coefficients: (f64, Coefficients),
}

impl Learner {
    /// A learner whose initial path is the nominal path itself (zero offset).
    ///
    /// # Errors
    /// An invalid configuration.
    pub fn new(config: LearnerConfig) -> Result<Self, LearnerError> {
        config.validate()?;
        let initial = vec![Profile::constant(config.grid, 0.0); config.axes.len()];
        Self::with_initial(config, initial)
    }

    /// A learner starting from given profiles (an accepted path, a recorded
    /// demonstration), one per axis, on the configured grid.
    ///
    /// # Errors
    /// An invalid configuration, or profiles that do not match it.
    pub fn with_initial(
        config: LearnerConfig,
        initial: Vec<Profile>,
    ) -> Result<Self, LearnerError> {
        config.validate()?;
        if initial.len() != config.axes.len() {
            return Err(LearnerError::invalid(
                "initial_path",
                format!("needs {} axes, got {}", config.axes.len(), initial.len()),
            ));
        }
        if let Some(i) = initial.iter().position(|p| *p.grid() != config.grid) {
            return Err(LearnerError::invalid(
                format!("initial_path[{i}]"),
                "lies on a different grid than the learner's",
            ));
        }
        let lead_ticks = config.lead_ticks();
        let axes = initial
            .into_iter()
            .map(|p| AxisState {
                current: p.clone(),
                at_trial_start: p.clone(),
                previous: p,
                filter: SecondOrder::default(),
                held: None,
                last_point: None,
                cell: (f64::NAN, f64::NAN),
                smoothed: None,
                limiter: RateLimiter::default(),
                behind: VecDeque::with_capacity(lead_ticks + 1),
                lead_point: None,
                last_learn: 0.0,
            })
            .collect::<Vec<_>>();
        Ok(Self {
            visited: vec![false; config.grid.nodes()],
            axes,
            references: [0.0; MAX_AXES],
            learned_errors: [0.0; MAX_AXES],
            taring: false,
            in_trial: false,
            trial_t0: 0.0,
            last_t: f64::NEG_INFINITY,
            direction: 0,
            visited_count: 0,
            stats: ErrorStats::default(),
            travelled_m: 0.0,
            last_s: None,
            scratch: Vec::new(),
            tare: [(0.0, 0); MAX_AXES],
            fd_constant: std::array::from_fn(|i| {
                config
                    .axes
                    .get(i)
                    .and_then(|axis| axis.desired_force_n.as_constant())
            }),
            bias: None,
            trials_learned: 0,
            steady: Steady::new(&config, 1.0),
            coefficients: (
                f64::NAN,
                Coefficients::new(&config.impedance, 1.0, config.control_period_s),
            ),
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LearnerConfig {
        &self.config
    }

    /// The number of normal axes.
    pub fn axes(&self) -> usize {
        self.axes.len()
    }

    /// The learned profile of each axis: after [`end_trial`](Self::end_trial),
    /// the result of that trial; during a trial, what has been written so far.
    pub fn profiles(&self) -> impl Iterator<Item = &Profile> {
        self.axes.iter().map(|a| &a.current)
    }

    /// The learned profile of axis `i`.
    pub fn profile(&self, i: usize) -> &Profile {
        &self.axes[i].current
    }

    /// Whether a trial is running.
    pub fn in_trial(&self) -> bool {
        self.in_trial
    }

    /// Starts a trial at time `t0_s`: the robot is at rest at its start pose
    /// on the current profile, the filter is reset.
    pub fn begin_trial(&mut self, t0_s: f64) {
        for axis in &mut self.axes {
            axis.filter = SecondOrder::default();
            axis.held = None;
            axis.last_point = None;
            axis.smoothed = None;
            axis.limiter.reset();
            axis.behind.clear();
            axis.lead_point = None;
            axis.last_learn = 0.0;
            axis.previous.copy_from(&axis.current);
            axis.at_trial_start.copy_from(&axis.current);
        }
        self.visited.fill(false);
        self.visited_count = 0;
        self.stats = ErrorStats::default();
        self.direction = 0;
        self.travelled_m = 0.0;
        self.last_s = None;
        self.tare.fill((0.0, 0));
        self.bias = None;
        self.taring = self.config.robustness.force_tare_s.is_some();
        self.trial_t0 = t0_s;
        self.last_t = f64::NEG_INFINITY;
        let gain = self
            .config
            .robustness
            .gain_factor(self.trials_learned.saturating_add(1));
        self.steady = Steady::new(&self.config, gain);
        self.in_trial = true;
    }

    /// The offset (per axis) of the start pose: the current profile at `s`.
    pub fn start_offset(&self, axis: usize, s_m: f64) -> f64 {
        self.axes[axis]
            .current
            .at(self.index_of(s_m, self.trial_t0))
    }

    fn index_of(&self, s_m: f64, t_s: f64) -> f64 {
        match self.config.indexing {
            Indexing::Space => s_m,
            Indexing::Time => t_s - self.trial_t0,
        }
    }

    /// One control tick: takes the measured state, updates the profile
    /// (eq. 21), and returns the reference offset per axis (eq. 18).
    ///
    /// # Errors
    /// A sample with the wrong number of axes, a non-finite value or a time
    /// running backwards is refused, and nothing in the learner changes.
    /// Calling it outside a trial is refused too.
    pub fn tick(&mut self, sample: &Sample<'_>) -> Result<&[f64], LearnerError> {
        self.tick_inner(sample, None)
    }

    /// [`tick`](Self::tick) with the force error `f − fd(s)` per axis
    /// already known (the trial runner computes it once for every
    /// controller): `fd` is not evaluated again.
    ///
    /// # Errors
    /// As [`tick`](Self::tick), and a force error of the wrong length or
    /// not finite.
    #[inline]
    pub fn tick_with_force_error(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
    ) -> Result<&[f64], LearnerError> {
        if force_error.len() != self.axes.len() {
            return Err(LearnerError::invalid(
                "force_error",
                format!(
                    "expected {} axes, got {}",
                    self.axes.len(),
                    force_error.len()
                ),
            ));
        }
        self.tick_inner(sample, Some(force_error))
    }

    /// [`tick_with_force_error`](Self::tick_with_force_error), and the
    /// `ef` it learned from per axis into `learned` (what
    /// [`learned_force_error`](Self::learned_force_error) says after it).
    ///
    /// # Errors
    /// As `tick_with_force_error`; `learned` is then left as it was.
    #[inline(always)]
    pub fn tick_learning_from(
        &mut self,
        sample: &Sample<'_>,
        force_error: &[f64],
        learned: &mut [f64],
    ) -> Result<&[f64], LearnerError> {
        let n = self.axes.len();
        self.tick_with_force_error(sample, force_error)?;
        crate::copy_axes(learned, &self.learned_errors[..n]);
        Ok(&self.references[..n])
    }

    /// The force error `f − fd` per axis (`measured`) as the last tick's
    /// eq. (21) takes it, into `out`: less the tare's bias and within the
    /// dead band, 0 while taring. After a tick with the same `measured`,
    /// the `ef` that tick learned from; before a trial's first tick, as
    /// its start (0 where the session tares).
    pub fn learned_force_error(&self, measured: &[f64], out: &mut [f64]) {
        let robust = &self.config.robustness;
        for (i, (o, m)) in out.iter_mut().zip(measured).enumerate() {
            *o = learned_error(robust, self.taring, self.bias.as_ref(), i, *m);
        }
    }

    /// The tick, compiled for the number of axes (1 or 2), so that every
    /// loop over them unrolls.
    #[inline]
    fn tick_inner(
        &mut self,
        sample: &Sample<'_>,
        force_error: Option<&[f64]>,
    ) -> Result<&[f64], LearnerError> {
        match self.axes.len() {
            1 => self.tick_axes::<1>(sample, force_error),
            _ => self.tick_axes::<MAX_AXES>(sample, force_error),
        }
    }

    fn tick_axes<const N: usize>(
        &mut self,
        sample: &Sample<'_>,
        force_error: Option<&[f64]>,
    ) -> Result<&[f64], LearnerError> {
        if !self.takes::<N>(sample, force_error) {
            return Err(self.refusal(sample, force_error));
        }
        let cfg = &self.config;
        let moving = sample.speed_m_s.abs() >= cfg.stop_speed_m_s;
        if moving && cfg.indexing == Indexing::Space {
            self.follow_direction(sample.speed_m_s);
        }
        // The path travelled is the soft start's only.
        if let Some(last) = self.last_s
            && self.config.robustness.soft_start_m.is_some()
        {
            self.travelled_m += (sample.s_m - last).abs();
        }
        self.last_s = Some(sample.s_m);
        let taring = self.tare_window(sample.t_s);
        let tick = Tick::new(
            &self.steady,
            &self.config.robustness,
            sample.speed_m_s,
            self.index_of(sample.s_m, sample.t_s),
            self.travelled_m,
        );
        if self.coefficients.0 != tick.v_eff {
            coefficients_at(&mut self.coefficients, &self.config, tick.v_eff);
        }
        let c = &self.coefficients.1;
        let cfg = &self.config;
        let robust = &cfg.robustness;
        let visited = &mut self.visited;
        let visited_count = &mut self.visited_count;
        // N of each: the configuration's axes (checked: the sample's too).
        let axes: &mut [AxisState; N] = as_axes(&mut self.axes);
        let learned_errors = &mut self.learned_errors;
        let references = &mut self.references;
        let tare = &mut self.tare;
        for (i, axis) in axes.iter_mut().enumerate() {
            let measured = match force_error {
                Some(e) => e[i],
                None => {
                    sample.force_n[i]
                        - match self.fd_constant[i] {
                            Some(fd) => fd,
                            None => cfg.axes[i].desired_force_n.eval(sample.s_m),
                        }
                }
            };
            if taring {
                let t = &mut tare[i];
                t.0 += measured;
                t.1 += 1;
            }
            // While taring nothing is learned; afterwards the bias is taken off.
            let ef = learned_error(robust, taring, self.bias.as_ref(), i, measured);
            learned_errors[i] = ef;
            // ev = ė, estimated by the filter: when the robot matches the
            // target impedance e = −e0f, so ė = −ė0f. Measuring ė = ẋ − ẋr
            // instead would differentiate the reference and feed it back at
            // 1/(v·dt): a robot that lags or sticks would make the reference
            // run away. The estimate has no such loop.
            let ev = -axis.filter.ydot;
            // eq. (15): m·ë0f + v·c·ė0f + k·e0f = ef
            axis.filter.advance(c, ef);
            let start = if robust.max_change_per_trial_m.is_some() {
                axis.at_trial_start.at(tick.index)
            } else {
                0.0
            };
            let mut xd_hat = axis.learn(&tick, robust, start, ef, ev);
            references[i] = axis.command(&tick, robust, cfg, start, &mut xd_hat);
            if tick.moving {
                let mut mark = |node: usize| {
                    if i == 0 && !visited[node] {
                        visited[node] = true;
                        *visited_count += 1;
                    }
                };
                axis.write(&tick, robust, xd_hat, &mut mark);
            }
        }
        self.taring = taring;
        self.stats.push(norm(&self.learned_errors[..N]));
        self.last_t = sample.t_s;
        Ok(&self.references[..N])
    }

    /// Moving along the path: a reversal starts a new pass, which learns
    /// from the last one.
    #[inline]
    fn follow_direction(&mut self, speed_m_s: f64) {
        let direction = if speed_m_s > 0.0 { 1 } else { -1 };
        if direction != self.direction {
            if self.direction != 0 {
                self.reverse();
            }
            self.direction = direction;
        }
    }

    /// A reversal: the pass ends, and the next reads what it wrote.
    #[cold]
    #[inline(never)]
    fn reverse(&mut self) {
        let robust = self.config.robustness;
        for axis in &mut self.axes {
            axis.finish_lead(&robust);
            axis.previous.copy_from(&axis.current);
            axis.last_point = None;
        }
    }

    /// Whether `t_s` lies within the force tare's window; the bias is taken
    /// at the window's end.
    fn tare_window(&mut self, t_s: f64) -> bool {
        let window = self.config.robustness.force_tare_s;
        let taring = window.is_some_and(|w| t_s - self.trial_t0 < w);
        if !taring && window.is_some() && self.bias.is_none() {
            self.bias = Some(
                self.tare
                    .map(|(sum, n)| if n > 0 { sum / f64::from(n) } else { 0.0 }),
            );
        }
        taring
    }

    /// Whether the learner takes `sample`: in a trial, of the
    /// configuration's axes, every value finite, the time not running
    /// backwards. One test of all of it each tick; why a sample is refused
    /// is worked out only for one refused ([`refusal`](Self::refusal)).
    #[inline]
    fn takes<const N: usize>(&self, sample: &Sample<'_>, force_error: Option<&[f64]>) -> bool {
        let axes = |values| <&[f64; N]>::try_from(values);
        let (Ok(p), Ok(v), Ok(f)) = (
            axes(sample.position_m),
            axes(sample.velocity_m_s),
            axes(sample.force_n),
        ) else {
            return false;
        };
        // A sum is finite where every value is (a NaN or an infinity
        // anywhere makes it NaN or infinite): one test for all of them, and
        // only a sum of finite values that overflowed looks at each.
        let mut sum = sample.t_s + sample.s_m + sample.speed_m_s;
        for i in 0..N {
            sum += p[i] + v[i] + f[i];
        }
        if let Some(e) = force_error {
            let Ok(e) = axes(e) else { return false };
            sum += e.iter().sum::<f64>();
        }
        self.in_trial
            && sample.t_s >= self.last_t
            && (sum.is_finite() || each_finite(sample, force_error))
    }

    /// Why [`takes`](Self::takes) refuses `sample`: the first of its faults.
    #[cold]
    #[inline(never)]
    fn refusal(&self, sample: &Sample<'_>, force_error: Option<&[f64]>) -> LearnerError {
        // A force error handed in is looked at first (the runner's `f − fd`:
        // a non-finite one is the force's).
        if let Some(Err(e)) = force_error.map(crate::error::finite_forces) {
            return e;
        }
        if !self.in_trial {
            return LearnerError::invalid("trial", "no trial is running");
        }
        let n = self.axes.len();
        for (field, len) in [
            ("position_m", sample.position_m.len()),
            ("velocity_m_s", sample.velocity_m_s.len()),
            ("force_n", sample.force_n.len()),
        ] {
            if len != n {
                return LearnerError::invalid(field, format!("expected {n} axes, got {len}"));
            }
        }
        for (field, value) in [
            ("t_s", sample.t_s),
            ("s_m", sample.s_m),
            ("speed_m_s", sample.speed_m_s),
        ] {
            if !value.is_finite() {
                return LearnerError::NotFinite {
                    field: field.to_owned(),
                    value,
                };
            }
        }
        for (field, values) in [
            ("position_m", sample.position_m),
            ("velocity_m_s", sample.velocity_m_s),
            ("force_n", sample.force_n),
        ] {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return LearnerError::NotFinite {
                    field: format!("{field}[{i}]"),
                    value: values[i],
                };
            }
        }
        match self.check_time(sample.t_s) {
            Err(e) => e,
            Ok(()) => LearnerError::invalid("sample", "refused"),
        }
    }

    fn check_time(&self, t_s: f64) -> Result<(), LearnerError> {
        if t_s < self.last_t {
            return Err(LearnerError::out_of_range(
                "t_s",
                t_s,
                "time must not run backwards within a trial",
            ));
        }
        Ok(())
    }

    /// Ends the trial and keeps what it learned (through the Q-filter,
    /// where the session has one).
    pub fn end_trial(&mut self) -> TrialMetrics {
        let robust = self.config.robustness;
        for axis in &mut self.axes {
            axis.finish_lead(&robust);
            robust.filter_update(&axis.at_trial_start, &mut axis.current, &mut self.scratch);
        }
        let metrics = self.metrics();
        for axis in &mut self.axes {
            axis.previous.copy_from(&axis.current);
            axis.at_trial_start.copy_from(&axis.current);
        }
        self.in_trial = false;
        self.trials_learned = self.trials_learned.saturating_add(1);
        metrics
    }

    /// Ends the trial and throws away what it learned (the profile returns to
    /// what it was when the trial began). Returns the figures of the part run.
    pub fn discard_trial(&mut self) -> TrialMetrics {
        let metrics = self.metrics();
        for axis in &mut self.axes {
            axis.current.copy_from(&axis.at_trial_start);
            axis.previous.copy_from(&axis.at_trial_start);
        }
        self.in_trial = false;
        metrics
    }

    /// The figures of the trial so far, of the force error as the learner
    /// took it (after the tare and the dead band).
    pub fn metrics(&self) -> TrialMetrics {
        let change_sq: f64 = self
            .axes
            .iter()
            .map(|a| a.current.rms_difference(&a.at_trial_start).powi(2))
            .sum::<f64>()
            / self.axes.len() as f64;
        TrialMetrics {
            samples: self.stats.count(),
            mean_abs_force_error_n: self.stats.mean_abs(),
            rms_force_error_n: self.stats.rms(),
            max_abs_force_error_n: self.stats.max_abs(),
            profile_change_rms_m: change_sq.sqrt(),
            coverage: self.visited_count as f64 / self.visited.len() as f64,
        }
    }

    /// Keeps the commanded reference within `limit` (the robot's rate
    /// limit) from the next tick on; `None` lifts it. A limit that is not
    /// finite and positive is ignored (the robot layer checked it).
    pub fn set_reference_rate(&mut self, limit: Option<crate::RateLimit>) {
        if limit.is_none_or(|l| l.validate("reference_rate").is_ok()) {
            self.config.reference_rate = limit;
        }
    }

    /// How many trials have been kept since the learning began (the
    /// session's start, its last reset or change of parameters or
    /// obstacles): the gain's decay counts from it. A learner built for one
    /// trial is told it; one kept across trials counts itself.
    pub fn set_trials_learned(&mut self, trials: u32) {
        self.trials_learned = trials;
    }

    /// The trials kept since the learning began.
    pub fn trials_learned(&self) -> u32 {
        self.trials_learned
    }

    /// Replaces the learned profiles (a reset to the initial path, or an
    /// imported one). Refused during a trial.
    ///
    /// # Errors
    /// During a trial, or profiles that do not match the configuration.
    pub fn set_profiles(&mut self, profiles: Vec<Profile>) -> Result<(), LearnerError> {
        if self.in_trial {
            return Err(LearnerError::invalid("trial", "a trial is running"));
        }
        let fresh = Self::with_initial(self.config.clone(), profiles)?;
        self.axes = fresh.axes;
        Ok(())
    }
}

#[cfg(test)]
#[path = "learner_tests.rs"]
mod tests;

/// The force filter's coefficients at `v_eff`, kept in `cache` for the
/// ticks after (out of the tick's line: at a steady speed it is seldom
/// called).
#[inline(never)]
fn coefficients_at(cache: &mut (f64, Coefficients), cfg: &LearnerConfig, v_eff: f64) {
    *cache = (
        v_eff,
        Coefficients::new(&cfg.impedance, v_eff, cfg.control_period_s),
    );
}

/// Whether every value of `sample` is finite, one by one.
#[cold]
#[inline(never)]
fn each_finite(sample: &Sample<'_>, force_error: Option<&[f64]>) -> bool {
    [sample.t_s, sample.s_m, sample.speed_m_s]
        .iter()
        .chain(sample.position_m)
        .chain(sample.velocity_m_s)
        .chain(sample.force_n)
        .chain(force_error.unwrap_or_default())
        .all(|x| x.is_finite())
}

/// `values`, one per axis, as the array of the `N` axes they are.
#[inline]
fn as_axes<T, const N: usize>(values: &mut [T]) -> &mut [T; N] {
    values
        .try_into()
        .expect("one value per axis of the configuration")
}

/// eq. (21)'s `ef` on axis `i` from the measured `f − fd`: 0 while taring,
/// else less the tare's bias (where there is one) and within the dead band.
#[inline]
fn learned_error(
    robust: &crate::Robustness,
    taring: bool,
    bias: Option<&[f64; MAX_AXES]>,
    i: usize,
    measured: f64,
) -> f64 {
    if taring {
        0.0
    } else {
        robust.deadband(measured - bias.map_or(0.0, |b| b[i]))
    }
}
