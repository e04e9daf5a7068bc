//! The one interface every robot speaks: describe itself, start a trial,
//! report its state each tick, take a reference, hold, end the trial.

use serde::{Deserialize, Serialize};
use silc_learner::{NominalPath, PathSpec};

use crate::error::RobotError;

/// The most normal axes (a 3-D path has two).
pub use silc_learner::config::MAX_AXES;
pub use silc_learner::limits::{RobotLimits, Workspace};

/// Who keeps the control clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Clock {
    /// The trial runner paces the ticks (simulated robots).
    Runner,
    /// The robot does: [`Robot::read_state`] waits for its next state.
    Robot,
}

/// How a robot describes itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotInfo {
    pub name: String,
    /// `sim`, `arm` or `bridge`.
    pub kind: String,
    /// Normal axes it reports and takes references for.
    pub axes: usize,
    /// Control rate (Hz).
    pub rate_hz: f64,
    pub limits: RobotLimits,
    pub clock: Clock,
    /// A simulated robot (which may be pushed from the browser).
    pub simulated: bool,
}

/// What a trial asks of the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialPlan {
    /// 1 for the first trial of a session.
    pub trial: u32,
    pub path: PathSpec,
    /// The offset along each normal at `s = 0` (m): the start pose.
    pub start_offsets: [f64; MAX_AXES],
    /// The speed along the path (m/s); `None`: the robot's own pace (a
    /// simulated teacher's speed profile, a person moving it).
    pub speed_m_s: Option<f64>,
    /// The target impedance the robot is to realise along each normal (the
    /// session's: the learner's filter assumes it).
    pub impedance: Option<silc_learner::Impedance>,
}

impl TrialPlan {
    /// The plan's path for a robot with `axes` normal axes, and the target
    /// impedance it is to realise: what every real robot needs of a plan.
    ///
    /// # Errors
    /// A path that does not build, or has another number of normal axes;
    /// no impedance, or one that is not positive and finite.
    pub fn path_and_impedance(
        &self,
        axes: usize,
    ) -> Result<(NominalPath, silc_learner::Impedance), RobotError> {
        let path = NominalPath::new(&self.path)
            .map_err(|e| RobotError::invalid(e.field().to_owned(), e.to_string()))?;
        if path.normal_axes() != axes {
            return Err(RobotError::invalid(
                "path",
                format!(
                    "the robot has {axes} normal axes, the path {}",
                    path.normal_axes()
                ),
            ));
        }
        let Some(impedance) = self.impedance else {
            return Err(RobotError::invalid(
                "impedance",
                "a real robot is told the target impedance to realise",
            ));
        };
        impedance.validate("impedance")?;
        Ok((path, impedance))
    }
}

/// The robot's state at one tick, in path coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Time since the trial began (s).
    pub t_s: f64,
    pub s_m: f64,
    pub speed_m_s: f64,
    /// Offset from the nominal path along each normal (m), its rate (m/s),
    /// the measured force along it (N).
    pub position_m: [f64; MAX_AXES],
    pub velocity_m_s: [f64; MAX_AXES],
    pub force_n: [f64; MAX_AXES],
    /// The path that would give the desired force, where the robot knows it
    /// (simulators only; never shown to the learner).
    pub target_m: Option<[f64; MAX_AXES]>,
    /// The force on the robot as it is, before its sensor's noise, bias and
    /// lag, where the robot knows it (simulators only; never shown to the
    /// learner).
    pub true_force_n: Option<[f64; MAX_AXES]>,
    /// The robot has reached the end of the path: this is the last tick.
    pub at_end: bool,
}

impl State {
    /// Whether every number a trial of `N` axes reads is finite: the time,
    /// `s` and the speed, and the first `N` of each per-axis array (the
    /// others are not read, and a robot leaves them 0).
    #[inline]
    pub fn is_finite<const N: usize>(&self) -> bool {
        // A sum of the values is finite exactly when each is (a NaN or an
        // infinity survives any sum; finite values can only overflow it, so
        // that case looks again, value by value).
        let mut sum = self.t_s + self.s_m + self.speed_m_s;
        for i in 0..N {
            sum += self.position_m[i] + self.velocity_m_s[i] + self.force_n[i];
        }
        for a in [&self.target_m, &self.true_force_n].into_iter().flatten() {
            for v in &a[..N] {
                sum += v;
            }
        }
        sum.is_finite() || self.each_finite::<N>()
    }

    /// [`is_finite`](Self::is_finite) value by value (where the sum
    /// overflowed).
    #[cold]
    fn each_finite<const N: usize>(&self) -> bool {
        let arrays = [
            Some(&self.position_m),
            Some(&self.velocity_m_s),
            Some(&self.force_n),
            self.target_m.as_ref(),
            self.true_force_n.as_ref(),
        ];
        [self.t_s, self.s_m, self.speed_m_s]
            .iter()
            .chain(arrays.into_iter().flatten().flat_map(|a| &a[..N]))
            .all(|v| v.is_finite())
    }
}

/// Every robot: simulated, the arm, or a real one behind the bridge.
///
/// A trial is `start_trial`, then per tick `read_state` and
/// `send_reference`, until a state says `at_end`; then `end_trial`. `hold`
/// may come at any time in a trial: the robot stops where it is.
pub trait Robot: Send {
    fn info(&self) -> &RobotInfo;

    /// Moves to the start pose and gets ready to go along the path.
    ///
    /// # Errors
    /// A plan the robot cannot follow, a lost link, a fault.
    fn start_trial(&mut self, plan: &TrialPlan) -> Result<(), RobotError>;

    /// The state at the next tick, written into `state` (every field of
    /// it: the caller keeps one state for the whole trial, and nothing is
    /// moved between the layers).
    ///
    /// # Errors
    /// A lost link, a fault, a limit (behind the safety decorator).
    fn read_state(&mut self, state: &mut State) -> Result<(), RobotError>;

    /// The reference offset per normal axis for this tick (m). A safety
    /// decorator may clamp it in place: afterwards it holds what was sent.
    ///
    /// # Errors
    /// A lost link, a limit (behind the safety decorator).
    fn send_reference(&mut self, reference: &mut [f64]) -> Result<(), RobotError>;

    /// Stops where it is and stays there.
    ///
    /// # Errors
    /// A lost link.
    fn hold(&mut self) -> Result<(), RobotError>;

    /// The trial is over (`completed` or not).
    ///
    /// # Errors
    /// A lost link.
    fn end_trial(&mut self, completed: bool) -> Result<(), RobotError>;
}

impl<R: Robot + ?Sized> Robot for Box<R> {
    fn info(&self) -> &RobotInfo {
        (**self).info()
    }
    fn start_trial(&mut self, plan: &TrialPlan) -> Result<(), RobotError> {
        (**self).start_trial(plan)
    }
    fn read_state(&mut self, state: &mut State) -> Result<(), RobotError> {
        (**self).read_state(state)
    }
    fn send_reference(&mut self, reference: &mut [f64]) -> Result<(), RobotError> {
        (**self).send_reference(reference)
    }
    fn hold(&mut self) -> Result<(), RobotError> {
        (**self).hold()
    }
    fn end_trial(&mut self, completed: bool) -> Result<(), RobotError> {
        (**self).end_trial(completed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> TrialPlan {
        TrialPlan {
            trial: 1,
            path: PathSpec::line(&[0.0, 0.0], &[0.4, 0.0]),
            start_offsets: [0.0; MAX_AXES],
            speed_m_s: Some(0.1),
            impedance: Some(silc_learner::Impedance::PAPER_TEACHING),
        }
    }

    #[test]
    fn a_real_robot_takes_a_plan_with_its_axes_and_an_impedance() {
        let (path, impedance) = plan().path_and_impedance(1).unwrap();
        assert_eq!(path.normal_axes(), 1);
        assert_eq!(impedance, silc_learner::Impedance::PAPER_TEACHING);
        let field = |p: &TrialPlan, axes| match p.path_and_impedance(axes) {
            Err(RobotError::Invalid { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(field(&plan(), 2), "path");
        let none = TrialPlan {
            impedance: None,
            ..plan()
        };
        assert_eq!(field(&none, 1), "impedance");
        let mut soft = plan();
        soft.impedance.as_mut().unwrap().mass_kg = 0.0;
        assert_eq!(field(&soft, 1), "impedance.mass_kg");
    }

    /// A state is finite where a trial of its axes reads it: a NaN or an
    /// infinity anywhere there is caught (in the simulator's target and
    /// true force too), one past the trial's axes is not read; values that
    /// are each finite but whose sum overflows are finite.
    #[test]
    fn a_state_is_finite_where_a_trial_reads_it() {
        let base = State {
            t_s: 1.0,
            s_m: 0.2,
            speed_m_s: 0.1,
            target_m: Some([0.0; MAX_AXES]),
            true_force_n: Some([0.0; MAX_AXES]),
            ..State::default()
        };
        assert!(base.is_finite::<1>() && base.is_finite::<2>());
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let fields: [fn(&mut State, usize, f64); 5] = [
                |s, i, v| s.position_m[i] = v,
                |s, i, v| s.velocity_m_s[i] = v,
                |s, i, v| s.force_n[i] = v,
                |s, i, v| s.target_m.as_mut().unwrap()[i] = v,
                |s, i, v| s.true_force_n.as_mut().unwrap()[i] = v,
            ];
            for (k, set) in fields.iter().enumerate() {
                let mut first = base;
                set(&mut first, 0, bad);
                assert!(
                    !first.is_finite::<1>() && !first.is_finite::<2>(),
                    "field {k}"
                );
                let mut second = base;
                set(&mut second, 1, bad);
                assert!(
                    second.is_finite::<1>() && !second.is_finite::<2>(),
                    "field {k}"
                );
            }
            let mut t = base;
            t.t_s = bad;
            assert!(!t.is_finite::<1>());
        }
        let mut huge = base;
        huge.position_m = [f64::MAX; MAX_AXES];
        huge.force_n = [f64::MAX; MAX_AXES];
        assert!(huge.is_finite::<2>(), "each finite, their sum overflows");
    }
}
