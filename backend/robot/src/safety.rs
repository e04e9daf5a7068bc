//! Safety limits as a decorator around any robot: every state read and
//! every reference sent passes them. Each limit clamps or aborts; an abort
//! holds the robot and says which limit, the value, the bound, and where.

use serde::Serialize;
use silc_learner::NominalPath;
pub use silc_learner::limits::{Action, Limit, LimitKind, SafetyConfig, Violation};
use silc_learner::metrics::norm;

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

/// Of the last state read: where and when, and how fast the tool went.
#[derive(Debug, Clone, Copy, Default)]
struct Last {
    s_m: f64,
    t_s: f64,
    tool_speed_m_s: f64,
}

/// A robot behind safety limits.
#[derive(Debug)]
pub struct Guarded<R> {
    inner: R,
    /// The robot's normal axes.
    axes: usize,
    config: SafetyConfig,
    workspace: Workspace,
    path: Option<NominalPath>,
    /// The nominal point and normals at the last state's `s`: both checks
    /// of a tick (the tool's, the reference's) place offsets there.
    at: Option<NominalAt>,
    last: Last,
    /// How far inside the workspace box the trial's nominal path keeps at
    /// its closest (m, less a rounding margin): an offset shorter than this
    /// cannot leave the box, so no point is placed to check it.
    clear_m: f64,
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
            axes: robot.info().axes,
            inner: robot,
            config,
            workspace,
            path: None,
            at: None,
            last: Last::default(),
            clear_m: 0.0,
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
        self.axes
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

/// What rounding may move a placed point (m): the clearance is this much
/// smaller than the path keeps.
const CLEAR_MARGIN_M: f64 = 1e-9;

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
    #[inline(always)]
    fn check_state<const N: usize>(&mut self, state: &mut State) -> Result<(), RobotError> {
        if !state.is_finite::<N>() {
            if let Err(e) = self.inner.hold() {
                tracing::warn!("hold after a non-finite state failed: {e}");
            }
            return Err(RobotError::Fault(format!(
                "non-finite state at s = {}, t = {}",
                state.s_m, state.t_s
            )));
        }
        let n = N;
        let speed = tool_speed(state, n);
        self.last = Last {
            s_m: state.s_m,
            t_s: state.t_s,
            tool_speed_m_s: speed,
        };
        let force = norm(&state.force_n[..n]);
        let SafetyConfig {
            force_n,
            speed_m_s,
            deviation_m,
            workspace_action,
            ..
        } = self.config;
        if force > force_n.value {
            match force_n.action {
                Action::Abort => return Err(self.abort(LimitKind::Force, force, force_n.value)),
                Action::Clamp => {
                    let k = force_n.value / force;
                    state.force_n.iter_mut().for_each(|f| *f *= k);
                    self.clamps.force += 1;
                }
            }
        }
        if speed > speed_m_s.value && speed_m_s.action == Action::Abort {
            return Err(self.abort(LimitKind::Speed, speed, speed_m_s.value));
        }
        // Where the tool is: with "abort" a position past the limit ends the
        // trial; with "clamp" only the reference is kept within (a person may
        // push a compliant robot past it).
        let deviation = norm(&state.position_m[..n]);
        if workspace_action == Action::Abort && deviation >= self.clear_m {
            self.locate(state.s_m);
            if let Some(p) = self.point(&state.position_m[..n]) {
                let out = self.outside(&p);
                if out > 0.0 {
                    return Err(self.abort(LimitKind::Workspace, out, 0.0));
                }
            }
        }
        if deviation_m.action == Action::Abort && deviation > deviation_m.value {
            return Err(self.abort(LimitKind::Deviation, deviation, deviation_m.value));
        }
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
        self.last = Last::default();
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
        let mut clear = f64::INFINITY;
        for (k, p) in path.points().iter().enumerate() {
            let c = [p.x, p.y, p.z];
            if self.outside(&c) > 0.0 {
                return Err(RobotError::invalid(
                    format!("path.points[{k}]"),
                    "outside the workspace box",
                ));
            }
            let w = &self.workspace;
            clear = (0..3).fold(clear, |m, axis| {
                m.min(c[axis] - w.min_m[axis]).min(w.max_m[axis] - c[axis])
            });
        }
        // The nominal point lies on a segment between two points (no nearer
        // a face than the nearer of them), and offsets go along orthonormal
        // normals: an offset of length |o| moves the tool |o|.
        self.clear_m = (clear - CLEAR_MARGIN_M).max(0.0);
        self.path = Some(path);
        self.at = None;
        self.refused = None;
        self.last_reference = plan.start_offsets;
        self.inner.start_trial(plan)
    }

    #[inline(always)]
    fn read_state(&mut self, state: &mut State) -> Result<(), RobotError> {
        self.refused = None;
        self.inner.read_state(state)?;
        // As the robot gave it: a clamped force is the limits' own.
        let measured_force = state.force_n;
        // Compiled for the robot's axes, so that the loops unroll.
        let checked = match self.axes {
            1 => self.check_state::<1>(state),
            _ => self.check_state::<MAX_AXES>(state),
        };
        if matches!(checked, Err(RobotError::LimitViolated(_))) {
            state.force_n = measured_force;
            self.refused = Some(*state);
        }
        checked
    }

    #[inline(always)]
    fn send_reference(&mut self, reference: &mut [f64]) -> Result<(), RobotError> {
        match self.axes {
            1 => self.send::<1>(reference),
            _ => self.send::<MAX_AXES>(reference),
        }
    }

    fn hold(&mut self) -> Result<(), RobotError> {
        self.inner.hold()
    }

    fn end_trial(&mut self, completed: bool) -> Result<(), RobotError> {
        self.inner.end_trial(completed)
    }
}

impl<R: Robot> Guarded<R> {
    /// `reference` within every limit (clamped where that is the action),
    /// sent; or the limit it crosses (the robot then holds). Compiled for
    /// the robot's `N` axes.
    #[inline(always)]
    fn send<const N: usize>(&mut self, reference: &mut [f64]) -> Result<(), RobotError> {
        let n = N;
        if reference.len() != n || reference.iter().any(|r| !r.is_finite()) {
            if let Err(e) = self.inner.hold() {
                tracing::warn!("hold after a bad reference failed: {e}");
            }
            return Err(RobotError::invalid(
                "reference",
                format!("needs {n} finite offsets, got {reference:?}"),
            ));
        }
        let SafetyConfig {
            speed_m_s,
            deviation_m,
            reference_step_m,
            workspace_action,
            ..
        } = self.config;
        let mut r = silc_learner::axes_array(reference);
        let last = self.last_reference;

        // Too fast: clamp means no further commanded motion this tick.
        if self.last.tool_speed_m_s > speed_m_s.value {
            r = last;
            self.clamps.speed += 1;
        }

        let deviation = norm(&r[..n]);
        if deviation > deviation_m.value {
            match deviation_m.action {
                Action::Abort => {
                    return Err(self.abort(LimitKind::Deviation, deviation, deviation_m.value));
                }
                Action::Clamp => {
                    let k = deviation_m.value / deviation;
                    r.iter_mut().for_each(|x| *x *= k);
                    self.clamps.deviation += 1;
                }
            }
        }

        let step: f64 = (0..n).map(|i| (r[i] - last[i]).powi(2)).sum::<f64>().sqrt();
        if step > reference_step_m.value {
            match reference_step_m.action {
                Action::Abort => {
                    return Err(self.abort(LimitKind::ReferenceStep, step, reference_step_m.value));
                }
                Action::Clamp => {
                    let k = reference_step_m.value / step;
                    for i in 0..n {
                        r[i] = last[i] + (r[i] - last[i]) * k;
                    }
                    self.clamps.reference_step += 1;
                }
            }
        }

        let placed = if norm(&r[..n]) >= self.clear_m {
            self.locate(self.last.s_m);
            self.point(&r[..n])
        } else {
            None
        };
        if let Some(p) = placed {
            let out = self.outside(&p);
            if out > 0.0 {
                match workspace_action {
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
        silc_learner::copy_axes(reference, &r[..n]);
        self.inner.send_reference(reference)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adapter::{Clock, RobotLimits};
    use silc_learner::PathSpec;

    /// A robot that gives one scripted state and takes any reference.
    struct Scripted {
        info: RobotInfo,
        state: State,
    }

    impl Robot for Scripted {
        fn info(&self) -> &RobotInfo {
            &self.info
        }
        fn start_trial(&mut self, _plan: &TrialPlan) -> Result<(), RobotError> {
            Ok(())
        }
        fn read_state(&mut self, state: &mut State) -> Result<(), RobotError> {
            *state = self.state;
            Ok(())
        }
        fn send_reference(&mut self, _reference: &mut [f64]) -> Result<(), RobotError> {
            Ok(())
        }
        fn hold(&mut self) -> Result<(), RobotError> {
            Ok(())
        }
        fn end_trial(&mut self, _completed: bool) -> Result<(), RobotError> {
            Ok(())
        }
    }

    fn workspace_violated(r: Result<(), RobotError>) -> bool {
        match r {
            Ok(()) => false,
            Err(RobotError::LimitViolated(v)) => {
                assert_eq!(v.limit, LimitKind::Workspace, "{v}");
                true
            }
            Err(e) => panic!("{e}"),
        }
    }

    /// The clearance only spares placing a point that cannot be outside:
    /// on a path with a corner, 5 cm inside the box at its closest, every
    /// offset of a tool's state or of a reference trips the workspace limit
    /// exactly where the point it puts the tool at is outside the box.
    #[test]
    fn the_workspace_limit_trips_exactly_where_the_point_is_outside() {
        let spec = PathSpec {
            points: vec![vec![0.0, 0.0], vec![0.5, 0.0], vec![0.5, 0.4]],
        };
        let path = NominalPath::new(&spec).unwrap();
        let workspace = Workspace {
            min_m: [-0.05, -0.05, -1.0],
            max_m: [0.6, 0.45, 1.0],
        };
        let info = RobotInfo {
            name: "scripted".into(),
            kind: "sim".into(),
            axes: 1,
            rate_hz: 1000.0,
            limits: RobotLimits {
                max_force_n: 1e3,
                max_speed_m_s: 1e3,
                workspace,
            },
            clock: Clock::Robot,
            simulated: true,
        };
        let plan = TrialPlan {
            trial: 1,
            path: spec.clone(),
            start_offsets: [0.0; MAX_AXES],
            speed_m_s: None,
            impedance: None,
        };
        let config = SafetyConfig {
            reference_step_m: Limit::clamp(10.0),
            deviation_m: Limit::abort(10.0),
            ..SafetyConfig::simulation()
        };
        let (mut tripped, mut passed) = (0, 0);
        for i in 0..=90 {
            for j in 0..=60 {
                let s = path.length() * f64::from(i) / 90.0;
                let offset = -0.15 + 0.3 * f64::from(j) / 60.0;
                let p = path.to_cartesian(s, &[offset]);
                let outside = !workspace.contains(&[p.x, p.y, p.z]);
                let mut state = State {
                    s_m: s,
                    ..State::default()
                };
                state.position_m[0] = offset;
                let robot = Scripted {
                    info: info.clone(),
                    state,
                };
                let mut guarded = Guarded::new(robot, config).unwrap();
                guarded.start_trial(&plan).unwrap();
                assert!((guarded.clear_m - 0.05).abs() < 1e-8, "{}", guarded.clear_m);
                let mut read = State::default();
                assert_eq!(
                    workspace_violated(guarded.read_state(&mut read)),
                    outside,
                    "state at s = {s}, offset {offset}"
                );
                // The reference: read a state on the path, then send it.
                let robot = Scripted {
                    info: info.clone(),
                    state: State {
                        s_m: s,
                        ..State::default()
                    },
                };
                let mut guarded = Guarded::new(robot, config).unwrap();
                guarded.start_trial(&plan).unwrap();
                guarded.read_state(&mut read).unwrap();
                let violated = workspace_violated(guarded.send_reference(&mut [offset]));
                assert_eq!(violated, outside, "reference at s = {s}, offset {offset}");
                if outside { tripped += 1 } else { passed += 1 }
            }
        }
        assert!(
            tripped > 100 && passed > 100,
            "{tripped} outside, {passed} inside"
        );
    }
}
