//! Safety limits as a decorator around any robot: every state read and
//! every reference sent passes them. Each limit clamps or aborts; an abort
//! holds the robot and says which limit, the value, the bound, and where.

use serde::{Deserialize, Serialize};
use silc_learner::NominalPath;

use crate::adapter::{MAX_AXES, Robot, RobotInfo, State, TrialPlan, Workspace};
use crate::error::RobotError;

/// What to do when a limit is exceeded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Keep the value within the bound and go on.
    Clamp,
    /// Hold the robot and end the trial.
    Abort,
}

/// One limit: a bound and what to do past it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limit {
    pub value: f64,
    pub action: Action,
}

impl Limit {
    pub const fn abort(value: f64) -> Self {
        Self {
            value,
            action: Action::Abort,
        }
    }
    pub const fn clamp(value: f64) -> Self {
        Self {
            value,
            action: Action::Clamp,
        }
    }
}

/// Which limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitKind {
    /// `|f|` over the normal axes (N).
    Force,
    /// How far the reference moves in one tick (m).
    ReferenceStep,
    /// The tool's speed, along the path and across it (m/s).
    Speed,
    /// The reference's or the tool's position against the workspace box:
    /// the value is the distance outside it (m).
    Workspace,
    /// The reference's or the tool's offset from the nominal path (m).
    Deviation,
}

impl LimitKind {
    pub const ALL: [LimitKind; 5] = [
        Self::Force,
        Self::ReferenceStep,
        Self::Speed,
        Self::Workspace,
        Self::Deviation,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Force => "force",
            Self::ReferenceStep => "reference_step",
            Self::Speed => "speed",
            Self::Workspace => "workspace",
            Self::Deviation => "deviation",
        }
    }

    fn unit(self) -> &'static str {
        match self {
            Self::Force => "N",
            Self::Speed => "m/s",
            _ => "m",
        }
    }
}

/// A limit exceeded with the action "abort".
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    pub limit: LimitKind,
    pub value: f64,
    pub bound: f64,
    pub s_m: f64,
    pub t_s: f64,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let u = self.limit.unit();
        write!(
            f,
            "{} limit exceeded: {:.4} {u} > {:.4} {u} at s = {:.4} m, t = {:.4} s",
            self.limit.name(),
            self.value,
            self.bound,
            self.s_m,
            self.t_s
        )
    }
}

/// Every limit. [`SafetyConfig::collaborative`] is safe for a small
/// collaborative arm; [`SafetyConfig::for_robot`] picks the defaults for a
/// robot and keeps within what the robot itself declares.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    pub force_n: Limit,
    pub reference_step_m: Limit,
    pub speed_m_s: Limit,
    /// `None`: the robot's declared workspace.
    pub workspace: Option<Workspace>,
    pub workspace_action: Action,
    pub deviation_m: Limit,
}

impl SafetyConfig {
    /// Defaults for a small collaborative arm next to a person: 40 N (below
    /// the quasi-static contact limits of ISO/TS 15066 for the hand and
    /// arm), 0.5 m/s, a reference step of at most 0.5 mm per tick, 0.3 m
    /// off the nominal path; every one aborts. (Clamping the reference
    /// inside the learning loop slows it down where the learner expects it
    /// to follow, which can make the loop oscillate: an abort says plainly
    /// what happened.)
    pub const fn collaborative() -> Self {
        Self {
            force_n: Limit::abort(40.0),
            reference_step_m: Limit::abort(5e-4),
            speed_m_s: Limit::abort(0.5),
            workspace: None,
            workspace_action: Action::Abort,
            deviation_m: Limit::abort(0.3),
        }
    }

    /// Defaults for the ideal simulated closed loop. It is not a machine:
    /// the paper's scenarios move it metres off the nominal, and the law
    /// eq. (21) moves its reference by `λ·ef` at once where a trial starts
    /// with a force error (tens of m/s at 1 kHz). Only runaway numbers trip.
    pub const fn simulation() -> Self {
        Self {
            force_n: Limit::abort(1e3),
            reference_step_m: Limit::clamp(1.0),
            speed_m_s: Limit::abort(1e3),
            workspace: None,
            workspace_action: Action::Abort,
            deviation_m: Limit::abort(10.0),
        }
    }

    /// The defaults for `info`'s kind of robot.
    pub fn for_robot(info: &RobotInfo) -> Self {
        if info.kind == "sim" {
            Self::simulation()
        } else {
            Self::collaborative()
        }
    }

    /// Checks the numbers.
    ///
    /// # Errors
    /// The first field that is not finite and positive, or a box turned
    /// inside out.
    pub fn validate(&self) -> Result<(), RobotError> {
        for (field, l) in [
            ("force_n", self.force_n),
            ("reference_step_m", self.reference_step_m),
            ("speed_m_s", self.speed_m_s),
            ("deviation_m", self.deviation_m),
        ] {
            if !(l.value.is_finite() && l.value > 0.0) {
                return Err(RobotError::invalid(
                    format!("safety.{field}.value"),
                    format!("must be finite and > 0, got {}", l.value),
                ));
            }
        }
        if let Some(w) = &self.workspace {
            for k in 0..3 {
                if !(w.min_m[k].is_finite() && w.max_m[k].is_finite() && w.min_m[k] <= w.max_m[k]) {
                    return Err(RobotError::invalid(
                        format!("safety.workspace.min_m[{k}]"),
                        "must be finite and not above max_m",
                    ));
                }
            }
        }
        Ok(())
    }

    /// These limits, tightened to what the robot declares it can take.
    pub fn within(mut self, info: &RobotInfo) -> Self {
        self.force_n.value = self.force_n.value.min(info.limits.max_force_n);
        self.speed_m_s.value = self.speed_m_s.value.min(info.limits.max_speed_m_s);
        let declared = info.limits.workspace;
        let w = self.workspace.unwrap_or(declared);
        let mut both = w;
        for k in 0..3 {
            both.min_m[k] = w.min_m[k].max(declared.min_m[k]);
            both.max_m[k] = w.max_m[k].min(declared.max_m[k]);
        }
        self.workspace = Some(both);
        self
    }
}

/// How often each limit clamped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Clamps {
    pub force: u64,
    pub reference_step: u64,
    pub speed: u64,
    pub workspace: u64,
    pub deviation: u64,
}

/// A robot behind safety limits.
#[derive(Debug)]
pub struct Guarded<R> {
    inner: R,
    config: SafetyConfig,
    workspace: Workspace,
    path: Option<NominalPath>,
    last: State,
    last_reference: [f64; MAX_AXES],
    clamps: Clamps,
}

impl<R: Robot> Guarded<R> {
    /// `robot` behind `config`, tightened to the robot's own limits.
    ///
    /// # Errors
    /// Invalid limits.
    pub fn new(robot: R, config: SafetyConfig) -> Result<Self, RobotError> {
        config.validate()?;
        let config = config.within(robot.info());
        let workspace = config.workspace.unwrap_or(robot.info().limits.workspace);
        Ok(Self {
            inner: robot,
            config,
            workspace,
            path: None,
            last: State::default(),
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

    fn point(&self, s: f64, offsets: &[f64]) -> Option<[f64; 3]> {
        self.path.as_ref().map(|p| {
            let c = p.to_cartesian(s, offsets);
            [c.x, c.y, c.z]
        })
    }

    /// How far `p` lies outside the workspace box (0 inside).
    fn outside(&self, p: &[f64; 3]) -> f64 {
        let w = &self.workspace;
        (0..3)
            .map(|k| (w.min_m[k] - p[k]).max(p[k] - w.max_m[k]).max(0.0))
            .fold(0.0_f64, |a, d| a.hypot(d))
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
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
        self.last_reference = plan.start_offsets;
        self.inner.start_trial(plan)
    }

    fn read_state(&mut self) -> Result<State, RobotError> {
        let mut state = self.inner.read_state()?;
        if !state.is_finite() {
            if let Err(e) = self.inner.hold() {
                tracing::warn!("hold after a non-finite state failed: {e}");
            }
            return Err(RobotError::Fault(format!(
                "non-finite state at s = {}, t = {}",
                state.s_m, state.t_s
            )));
        }
        self.last = state;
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
        let speed = state.speed_m_s.hypot(norm(&state.velocity_m_s[..n]));
        if speed > c.speed_m_s.value && c.speed_m_s.action == Action::Abort {
            return Err(self.abort(LimitKind::Speed, speed, c.speed_m_s.value));
        }
        // Where the tool is: with "abort" a position past the limit ends the
        // trial; with "clamp" only the reference is kept within (a person may
        // push a compliant robot past it).
        if c.workspace_action == Action::Abort
            && let Some(p) = self.point(state.s_m, &state.position_m[..n])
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
        self.last = state;
        Ok(state)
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
        let speed = self
            .last
            .speed_m_s
            .hypot(norm(&self.last.velocity_m_s[..n]));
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

        if let Some(p) = self.point(self.last.s_m, &r[..n]) {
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
                            let inside = self
                                .point(self.last.s_m, &trial)
                                .is_some_and(|p| self.outside(&p) == 0.0);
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
