//! Safety limits as a decorator around any robot: every state read and
//! every reference sent passes them. Each limit clamps or aborts; an abort
//! holds the robot and says which limit, the value, the bound, and where.

use serde::Serialize;
use silc_learner::NominalPath;
pub use silc_learner::limits::{Action, Limit, LimitKind, SafetyConfig, Violation};

use crate::adapter::{MAX_AXES, Robot, RobotInfo, State, TrialPlan, Workspace};
use crate::error::RobotError;

/// How often each limit clamped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Clamps {
    pub force: u64,
    pub reference_step: u64,
    pub speed: u64,
    pub workspace: u64,
    pub deviation: u64,
}

/// The nominal path's point and normals at one `s`.
#[derive(Debug, Clone, Copy)]
struct NominalAt {
    s_m: f64,
    point: nalgebra::Vector3<f64>,
    normals: [nalgebra::Vector3<f64>; 2],
}

/// A robot behind safety limits.
#[derive(Debug)]
pub struct Guarded<R> {
    inner: R,
    config: SafetyConfig,
    workspace: Workspace,
    path: Option<NominalPath>,
    /// The nominal point and normals at the last state's `s`: both checks
    /// of a tick (the tool's, the reference's) place offsets there.
    at: Option<NominalAt>,
    last: State,
    /// The state the last read refused (a limit it crossed).
    refused: Option<State>,
    last_reference: [f64; MAX_AXES],
    clamps: Clamps,
}

impl<R: Robot> Guarded<R> {
    /// How fast the commanded reference may move under these limits, at
    /// the robot's rate (`None`: no limit). The runner hands it to the
    /// controller, which keeps to it.
    pub fn reference_rate(&self) -> Option<silc_learner::RateLimit> {
        self.config.reference_rate_at(self.inner.info().rate_hz)
    }

    /// The state the last `read_state` refused because it crossed a limit:
    /// the trial keeps it among its samples, so that what ended it is in
    /// the data. `None` otherwise.
    pub fn refused_state(&self) -> Option<State> {
        self.refused
    }

    /// `robot` behind `config`, tightened to the robot's own limits.
    ///
    /// # Errors
    /// Invalid limits.
    pub fn new(robot: R, config: SafetyConfig) -> Result<Self, RobotError> {
        config.validate()?;
        let config = config.within(&robot.info().limits);
        let workspace = config.workspace.unwrap_or(robot.info().limits.workspace);
        Ok(Self {
            inner: robot,
            config,
            workspace,
            path: None,
            at: None,
            last: State::default(),
            refused: None,
            last_reference: [0.0; MAX_AXES],
            clamps: Clamps::default(),
        })
    }

    /// The limits in force.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// Clamps since the trial began.
    pub fn clamps(&self) -> Clamps {
        self.clamps
    }

    pub fn inner(&self) -> &R {
        &self.inner
    }

    pub fn inner_mut(&mut self) -> &mut R {
        &mut self.inner
    }

    /// The robot without its limits.
    pub fn into_inner(self) -> R {
        self.inner
    }

    fn axes(&self) -> usize {
        self.inner.info().axes
    }

    /// Holds the robot and reports the violation.
    fn abort(&mut self, limit: LimitKind, value: f64, bound: f64) -> RobotError {
        let v = Violation {
            limit,
            value,
            bound,
            s_m: self.last.s_m,
            t_s: self.last.t_s,
        };
        tracing::warn!(robot = %self.inner.info().name, "{v}; holding");
        if let Err(e) = self.inner.hold() {
            tracing::warn!("hold after a limit failed: {e}");
        }
        RobotError::LimitViolated(v)
    }

    /// Where the path's frame is at `s`, kept for the tick.
    fn locate(&mut self, s: f64) {
        if self.at.is_some_and(|a| a.s_m == s) {
            return;
        }
        self.at = self.path.as_ref().map(|p| {
            let (point, normals) = p.point_and_normals(s);
            NominalAt {
                s_m: s,
                point,
                normals,
            }
        });
    }

    /// The Cartesian point `offsets` off the nominal path at the located `s`
    /// (as [`NominalPath::to_cartesian`]).
    fn point(&self, offsets: &[f64]) -> Option<[f64; 3]> {
        self.at.map(|a| {
            let c = offsets
                .iter()
                .zip(a.normals.iter())
                .fold(a.point, |p, (o, n)| p + n * *o);
            [c.x, c.y, c.z]
        })
    }

    /// How far `p` lies outside the workspace box (0 inside).
    fn outside(&self, p: &[f64; 3]) -> f64 {
        let w = &self.workspace;
        if self.workspace.contains(p) {
            return 0.0;
        }
        (0..3)
            .map(|k| (w.min_m[k] - p[k]).max(p[k] - w.max_m[k]).max(0.0))
            .fold(0.0_f64, |a, d| a.hypot(d))
    }
}

#[inline]
fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The tool's speed: along the path and across it.
#[inline]
fn tool_speed(state: &State, axes: usize) -> f64 {
    state.velocity_m_s[..axes]
        .iter()
        .fold(state.speed_m_s * state.speed_m_s, |a, v| a + v * v)
        .sqrt()
}

impl<R: Robot> Guarded<R> {
    /// `state` within every limit (a force clamped where that is the
    /// action), or the limit it crosses (the robot then holds).
    fn check_state(&mut self, state: &mut State) -> Result<(), RobotError> {
        if !state.is_finite() {
            if let Err(e) = self.inner.hold() {
                tracing::warn!("hold after a non-finite state failed: {e}");
            }
            return Err(RobotError::Fault(format!(
                "non-finite state at s = {}, t = {}",
                state.s_m, state.t_s
            )));
        }
        self.last = *state;
        let n = self.axes();
        let force = norm(&state.force_n[..n]);
        let c = self.config;
        if force > c.force_n.value {
            match c.force_n.action {
                Action::Abort => return Err(self.abort(LimitKind::Force, force, c.force_n.value)),
                Action::Clamp => {
                    let k = c.force_n.value / force;
                    state.force_n.iter_mut().for_each(|f| *f *= k);
                    self.clamps.force += 1;
                }
            }
        }
        let speed = tool_speed(state, n);
        if speed > c.speed_m_s.value && c.speed_m_s.action == Action::Abort {
            return Err(self.abort(LimitKind::Speed, speed, c.speed_m_s.value));
        }
        // Where the tool is: with "abort" a position past the limit ends the
        // trial; with "clamp" only the reference is kept within (a person may
        // push a compliant robot past it).
        self.locate(state.s_m);
        if c.workspace_action == Action::Abort
            && let Some(p) = self.point(&state.position_m[..n])
        {
            let out = self.outside(&p);
            if out > 0.0 {
                return Err(self.abort(LimitKind::Workspace, out, 0.0));
            }
        }
        let deviation = norm(&state.position_m[..n]);
        if c.deviation_m.action == Action::Abort && deviation > c.deviation_m.value {
            return Err(self.abort(LimitKind::Deviation, deviation, c.deviation_m.value));
        }
        self.last = *state;
        Ok(())
    }
}

impl<R: Robot> Robot for Guarded<R> {
    fn info(&self) -> &RobotInfo {
        self.inner.info()
    }

    fn start_trial(&mut self, plan: &TrialPlan) -> Result<(), RobotError> {
        let path = NominalPath::new(&plan.path)
            .map_err(|e| RobotError::invalid(e.field().to_owned(), e.to_string()))?;
        let n = self.axes();
        let start = &plan.start_offsets[..n];
        self.last = State::default();
        self.clamps = Clamps::default();
        let deviation = norm(start);
        if deviation > self.config.deviation_m.value {
            return Err(RobotError::invalid(
                "start_offsets",
                format!(
                    "{deviation:.4} m off the nominal path, beyond the deviation limit {:.4} m",
                    self.config.deviation_m.value
                ),
            ));
        }
        for (k, p) in path.points().iter().enumerate() {
            let c = [p.x, p.y, p.z];
            if self.outside(&c) > 0.0 {
                return Err(RobotError::invalid(
                    format!("path.points[{k}]"),
                    "outside the workspace box",
                ));
            }
        }
        self.path = Some(path);
        self.at = None;
        self.refused = None;
        self.last_reference = plan.start_offsets;
        self.inner.start_trial(plan)
    }

    fn read_state(&mut self, state: &mut State) -> Result<(), RobotError> {
        self.refused = None;
        self.inner.read_state(state)?;
        // As the robot gave it: a clamped force is the limits' own.
        let measured_force = state.force_n;
        let checked = self.check_state(state);
        if matches!(checked, Err(RobotError::LimitViolated(_))) {
            state.force_n = measured_force;
            self.refused = Some(*state);
        }
        checked
    }

    fn send_reference(&mut self, reference: &mut [f64]) -> Result<(), RobotError> {
        let n = self.axes();
        if reference.len() != n || reference.iter().any(|r| !r.is_finite()) {
            if let Err(e) = self.inner.hold() {
                tracing::warn!("hold after a bad reference failed: {e}");
            }
            return Err(RobotError::invalid(
                "reference",
                format!("needs {n} finite offsets, got {reference:?}"),
            ));
        }
        let c = self.config;
        let mut r = [0.0; MAX_AXES];
        r[..n].copy_from_slice(reference);
        let last = self.last_reference;

        // Too fast: clamp means no further commanded motion this tick.
        let speed = tool_speed(&self.last, n);
        if speed > c.speed_m_s.value {
            r = last;
            self.clamps.speed += 1;
        }

        let deviation = norm(&r[..n]);
        if deviation > c.deviation_m.value {
            match c.deviation_m.action {
                Action::Abort => {
                    return Err(self.abort(LimitKind::Deviation, deviation, c.deviation_m.value));
                }
                Action::Clamp => {
                    let k = c.deviation_m.value / deviation;
                    r.iter_mut().for_each(|x| *x *= k);
                    self.clamps.deviation += 1;
                }
            }
        }

        let step: f64 = (0..n).map(|i| (r[i] - last[i]).powi(2)).sum::<f64>().sqrt();
        if step > c.reference_step_m.value {
            match c.reference_step_m.action {
                Action::Abort => {
                    return Err(self.abort(
                        LimitKind::ReferenceStep,
                        step,
                        c.reference_step_m.value,
                    ));
                }
                Action::Clamp => {
                    let k = c.reference_step_m.value / step;
                    for i in 0..n {
                        r[i] = last[i] + (r[i] - last[i]) * k;
                    }
                    self.clamps.reference_step += 1;
                }
            }
        }

        self.locate(self.last.s_m);
        if let Some(p) = self.point(&r[..n]) {
            let out = self.outside(&p);
            if out > 0.0 {
                match c.workspace_action {
                    Action::Abort => return Err(self.abort(LimitKind::Workspace, out, 0.0)),
                    Action::Clamp => {
                        // Pull the reference towards the nominal path (inside
                        // the box: the trial's start checked it) until it is in.
                        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
                        for _ in 0..40 {
                            let mid = 0.5 * (lo + hi);
                            let trial: Vec<f64> = r[..n].iter().map(|x| x * mid).collect();
                            let inside =
                                self.point(&trial).is_some_and(|p| self.outside(&p) == 0.0);
                            if inside { lo = mid } else { hi = mid }
                        }
                        r.iter_mut().for_each(|x| *x *= lo);
                        self.clamps.workspace += 1;
                    }
                }
            }
        }
        self.last_reference = r;
        reference.copy_from_slice(&r[..n]);
        self.inner.send_reference(reference)
    }

    fn hold(&mut self) -> Result<(), RobotError> {
        self.inner.hold()
    }

    fn end_trial(&mut self, completed: bool) -> Result<(), RobotError> {
        self.inner.end_trial(completed)
    }
}
