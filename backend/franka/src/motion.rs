//! One trial on the arm as the FCI callback runs it, cycle by cycle: the
//! smooth joint motion to the start pose, a short rest there (the force
//! estimate's bias is read while nobody touches the arm), then the trial:
//! the target impedance along the path's normals realised as an admittance
//! (`m·ë + v·c·ė + k·e = −f`, `e = x − x_ref`, the bridge's law) whose
//! output a stiff Cartesian impedance follows, and `s` tracked along the
//! path. The learner's reference arrives through atomics; the states leave
//! through a bounded channel (`try_send`): nothing in a cycle allocates,
//! locks or waits (only the cycle that ends a trial for a reason formats
//! that reason, once).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;

use franka::{RobotState, Torques};
use nalgebra::{Matrix3, Vector3};
use silc_learner::{Impedance, SecondOrder};
use silc_robot::{MAX_AXES, RobotError, State};

use crate::kinematics::{Joints, Kinematics, Pose};
use crate::law::{self, Gains, Measured, Target};
use crate::placement::PlacedPath;

/// The speed below which eq. (10)'s damping stops scaling with it (m/s),
/// as the bridge has it.
pub const MIN_DAMPING_SPEED_M_S: f64 = 0.05;

/// The arm holds when the learner sent no new reference for this many
/// cycles (the bridge's 20 ms).
pub const HOLD_AFTER_CYCLES: u32 = 20;

/// How long the arm rests at the start pose at least (s); the force
/// estimate's bias is its mean over the last [`TARE_S`] of it (counted in
/// cycles at rest).
pub const REST_S: f64 = 0.3;
pub const TARE_S: f64 = 0.2;

/// The motion to the start pose pauses while the arm is further than this
/// behind it (rad).
pub const APPROACH_LAG_RAD: f64 = 0.05;
pub const APPROACH_PAUSE_LIMIT_S: f64 = 5.0;

/// At rest at the start pose: every joint within this of it (rad) and
/// slower than this (rad/s); the trial starts only then, or fails after
/// SETTLE_LIMIT_S.
pub const REST_JOINT_RAD: f64 = 0.01;
pub const REST_SPEED_RAD_S: f64 = 0.02;
pub const SETTLE_LIMIT_S: f64 = 5.0;

/// How fast the commanded torques may change (N·m/s): the arm's
/// 1000 N·m/s less a margin.
pub const MAX_TORQUE_RATE_NM_S: f64 = 900.0;

/// The most the force estimate may read at rest to be taken as its bias
/// (N), and the most it may wander meanwhile (N): beyond, someone is
/// touching the arm (or its load is set wrong), and the trial does not
/// start.
pub const MAX_REST_FORCE_N: f64 = 3.0;
pub const MAX_REST_SPREAD_N: f64 = 0.5;

/// The longest step the laws integrate over (s).
pub const MAX_STEP_S: f64 = 0.005;

/// Joints closer than this to a limit in a trial make the arm hold (rad).
pub const JOINT_MARGIN_RAD: f64 = 0.03;

/// What the runner and the callback share, lock-free.
#[derive(Debug, Default)]
pub struct Shared {
    reference: [AtomicU64; MAX_AXES],
    reference_seq: AtomicU32,
    hold: AtomicBool,
    end: AtomicBool,
    /// States the runner had not taken when the next came (channel full).
    pub dropped: AtomicU64,
}

impl Shared {
    pub fn set_reference(&self, offsets: &[f64]) {
        for (slot, v) in self.reference.iter().zip(offsets) {
            slot.store(v.to_bits(), Ordering::Relaxed);
        }
        self.reference_seq.fetch_add(1, Ordering::Release);
    }

    fn reference(&self, out: &mut [f64; MAX_AXES]) -> u32 {
        let seq = self.reference_seq.load(Ordering::Acquire);
        for (o, slot) in out.iter_mut().zip(&self.reference) {
            *o = f64::from_bits(slot.load(Ordering::Relaxed));
        }
        seq
    }

    pub fn request_hold(&self) {
        self.hold.store(true, Ordering::SeqCst);
    }

    pub fn request_end(&self) {
        self.end.store(true, Ordering::SeqCst);
    }

    /// A new trial: no reference, no requests.
    pub fn reset(&self, start: &[f64; MAX_AXES]) {
        for (slot, v) in self.reference.iter().zip(start) {
            slot.store(v.to_bits(), Ordering::Relaxed);
        }
        self.hold.store(false, Ordering::SeqCst);
        self.end.store(false, Ordering::SeqCst);
        self.dropped.store(0, Ordering::Relaxed);
    }
}

/// What the callback tells the runner, tagged with the motion it belongs to.
#[derive(Debug, Clone)]
pub enum Msg {
    /// At the start pose, at rest; the states follow.
    Reached {
        motion: u32,
        bias_n: [f64; 3],
    },
    State {
        motion: u32,
        state: State,
    },
    /// The trial cannot go on: the arm holds (or its motion ended).
    Failed {
        motion: u32,
        error: RobotError,
    },
    /// The arm's motion is over (its own controller holds it).
    Finished {
        motion: u32,
    },
}

/// Everything a trial's motion needs, made before it starts.
#[derive(Debug, Clone)]
pub struct Setup {
    pub motion: u32,
    pub path: PlacedPath,
    pub axes: usize,
    pub start_offsets: [f64; MAX_AXES],
    pub speed_m_s: Option<f64>,
    pub impedance: Impedance,
    pub rotation: Matrix3<f64>,
    pub q_start: Joints,
    /// Forces within this of zero do not move the admittance (N).
    pub force_deadband_n: f64,
    pub gains: Gains,
    /// The joint motion's speed limit (rad/s).
    pub approach_rad_s: f64,
}

enum Phase {
    Approach {
        from: Joints,
        duration_s: f64,
    },
    Rest {
        bias_sum: Vector3<f64>,
        /// The sum of |f|² over the same cycles (for the spread).
        square_sum: f64,
        samples: u32,
    },
    Run,
    Hold {
        position: Vector3<f64>,
    },
}

/// The callback's state.
pub struct Motion {
    setup: Setup,
    kinematics: Kinematics,
    shared: Arc<Shared>,
    out: SyncSender<Msg>,
    phase: Phase,
    /// Time in the phase (s, the arm's clock).
    phase_s: f64,
    trial_s: f64,
    bias: Vector3<f64>,
    s_ref: f64,
    errors: [SecondOrder; MAX_AXES],
    reference: [f64; MAX_AXES],
    last_seq: u32,
    cycles_without_reference: u32,
    ended_sent: bool,
    approach_paused_s: f64,
    /// The torques sent last (N·m): a motion starts from none.
    last_torques: Joints,
}

impl Motion {
    pub fn new(
        setup: Setup,
        kinematics: Kinematics,
        shared: Arc<Shared>,
        out: SyncSender<Msg>,
    ) -> Self {
        let reference = setup.start_offsets;
        Self {
            setup,
            kinematics,
            shared,
            out,
            phase: Phase::Approach {
                from: [0.0; 7],
                duration_s: -1.0,
            },
            phase_s: 0.0,
            trial_s: 0.0,
            bias: Vector3::zeros(),
            s_ref: 0.0,
            errors: [SecondOrder::default(); MAX_AXES],
            reference,
            last_seq: 0,
            cycles_without_reference: 0,
            ended_sent: false,
            approach_paused_s: 0.0,
            last_torques: [0.0; 7],
        }
    }

    fn send(&self, msg: Msg) {
        if self.out.try_send(msg).is_err() {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn fail(&mut self, error: RobotError, position: Vector3<f64>) {
        if !self.ended_sent {
            self.ended_sent = true;
            self.send(Msg::Failed {
                motion: self.setup.motion,
                error,
            });
        }
        self.enter(Phase::Hold { position });
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.phase_s = 0.0;
    }

    /// One cycle: the torques for this state, their rate within the arm's
    /// (1000 N·m/s, a margin kept) against the last ones sent. (Limited
    /// here, not by franka-rs's limiter: that one differences against the
    /// `tau_J_d` the arm reports, which a simulator may leave at zero.)
    pub fn step(&mut self, state: &RobotState, period_s: f64) -> Torques {
        let mut out = self.torques(state, period_s);
        let step = MAX_TORQUE_RATE_NM_S * period_s.clamp(1e-3, MAX_STEP_S);
        for j in 0..7 {
            let last = self.last_torques[j];
            out.tau_J[j] = out.tau_J[j].clamp(last - step, last + step);
        }
        self.last_torques = out.tau_J;
        out
    }

    fn torques(&mut self, state: &RobotState, period_s: f64) -> Torques {
        let model = Arc::clone(self.kinematics.model());
        // One cycle is 1 ms of the arm's time; a longer step (packets the
        // loop missed) is integrated as at most MAX_STEP_S, so that no
        // profile or filter jumps.
        let dt = period_s.clamp(0.0, MAX_STEP_S);
        self.phase_s += dt;
        let measured = Measured::of(&model, state);
        if self.shared.end.load(Ordering::SeqCst) {
            let tau = law::cartesian_torques(
                &model,
                state,
                &measured,
                &self.setup.gains,
                &Target::still(measured.pose.position, measured.pose.rotation),
                &state.q,
            );
            return franka::motion_finished(Torques::new(tau.unwrap_or([0.0; 7])));
        }
        // Stopped on the way to the start (the operator's stop, before the
        // runner has the arm): it holds where it is, now.
        if matches!(self.phase, Phase::Approach { .. } | Phase::Rest { .. })
            && self.shared.hold.load(Ordering::SeqCst)
        {
            self.fail(
                RobotError::Fault(
                    "stopped before the start pose: the arm holds where it is".into(),
                ),
                measured.pose.position,
            );
        }
        let tau = match self.phase {
            Phase::Approach { from, duration_s } => {
                self.approach(&model, state, &measured, dt, (from, duration_s))
            }
            Phase::Rest {
                bias_sum,
                square_sum,
                samples,
            } => self.rest(&model, state, &measured, (bias_sum, square_sum, samples)),
            Phase::Run => self.run(&model, state, &measured, dt),
            Phase::Hold { position } => self.hold_torques(&model, state, &measured, position),
        };
        match tau {
            Some(tau) => Torques::new(tau),
            None => {
                self.fail(
                    RobotError::Fault("the torque law gave a number that is not finite".into()),
                    measured.pose.position,
                );
                Torques::new(
                    law::joint_torques(&model, state, &state.q, &[0.0; 7]).unwrap_or([0.0; 7]),
                )
            }
        }
    }

    /// To the start pose: a minimum-jerk joint motion of `duration_s` from
    /// `from` (timed at the first cycle), which waits for an arm that falls
    /// behind it and gives up on one held back for too long.
    fn approach(
        &mut self,
        model: &franka::Model,
        state: &RobotState,
        measured: &Measured,
        dt: f64,
        (from, duration_s): (Joints, f64),
    ) -> Option<Joints> {
        let (from, duration_s) = if duration_s < 0.0 {
            let d = law::joint_motion_duration(
                &state.q,
                &self.setup.q_start,
                self.setup.approach_rad_s,
                1.0,
            );
            self.phase = Phase::Approach {
                from: state.q,
                duration_s: d,
            };
            (state.q, d)
        } else {
            (from, duration_s)
        };
        // The profile waits for an arm that falls behind it.
        let (x, _) = law::min_jerk(self.phase_s, duration_s);
        let behind = (0..7)
            .map(|j| (from[j] + (self.setup.q_start[j] - from[j]) * x - state.q[j]).abs())
            .fold(0.0, f64::max);
        let paused = behind > APPROACH_LAG_RAD;
        if paused {
            self.phase_s -= dt;
            self.approach_paused_s += dt;
            if self.approach_paused_s > APPROACH_PAUSE_LIMIT_S {
                let here = measured.pose.position;
                self.fail(
                    RobotError::Fault(format!(
                        "the arm does not follow its motion to the start pose ({behind:.3} rad behind for {APPROACH_PAUSE_LIMIT_S} s): is something holding it?"
                    )),
                    here,
                );
            }
        }
        // Paused, the profile stands still: its rate too.
        let (x, rate) = law::min_jerk(self.phase_s, duration_s);
        let rate = if paused { 0.0 } else { rate };
        let mut q_d = [0.0; 7];
        let mut dq_d = [0.0; 7];
        for j in 0..7 {
            let span = self.setup.q_start[j] - from[j];
            q_d[j] = from[j] + span * x;
            dq_d[j] = span * rate;
        }
        if self.phase_s >= duration_s && matches!(self.phase, Phase::Approach { .. }) {
            self.enter(Phase::Rest {
                bias_sum: Vector3::zeros(),
                square_sum: 0.0,
                samples: 0,
            });
        }
        law::joint_torques(model, state, &q_d, &dq_d)
    }

    /// At the start pose: still there and still for long enough, the force
    /// estimate's bias is read (refused where it says someone touches the
    /// arm) and the run begins; else, after a while, the trial does not.
    fn rest(
        &mut self,
        model: &franka::Model,
        state: &RobotState,
        measured: &Measured,
        accumulated: (Vector3<f64>, f64, u32),
    ) -> Option<Joints> {
        // At rest means at the start pose and still; the bias is
        // read over the last TARE_S of it.
        let (mut bias_sum, mut square_sum, mut samples) = accumulated;
        let off = (0..7)
            .map(|j| (state.q[j] - self.setup.q_start[j]).abs())
            .fold(0.0, f64::max);
        let moving = state.dq.iter().map(|v| v.abs()).fold(0.0, f64::max);
        if off > REST_JOINT_RAD || moving > REST_SPEED_RAD_S {
            bias_sum = Vector3::zeros();
            square_sum = 0.0;
            samples = 0;
        } else {
            let f = force_of(state);
            bias_sum += f;
            square_sum += f.norm_squared();
            samples += 1;
        }
        let (sum, squares, n) = (bias_sum, square_sum, samples);
        self.phase = Phase::Rest {
            bias_sum,
            square_sum,
            samples,
        };
        let tau = law::joint_torques(model, state, &self.setup.q_start, &[0.0; 7]);
        if self.phase_s >= REST_S && f64::from(n) * 1e-3 >= TARE_S {
            let mean = sum / f64::from(n);
            let spread = (squares / f64::from(n) - mean.norm_squared())
                .max(0.0)
                .sqrt();
            if mean.norm() > MAX_REST_FORCE_N || spread > MAX_REST_SPREAD_N {
                // Taken as the bias, a hand on the arm now would
                // read as a force the other way once it lets go.
                self.fail(
                    RobotError::Fault(format!(
                        "the arm's force estimate reads {:.1} N (±{spread:.1} N) at rest at the start pose, \
                         more than the {MAX_REST_FORCE_N} N (±{MAX_REST_SPREAD_N} N) a bias may be: \
                         is someone touching the arm, or is the tool's load in Desk wrong? The trial does not start",
                        mean.norm()
                    )),
                    measured.pose.position,
                );
                return tau;
            }
            self.bias = mean;
            self.send(Msg::Reached {
                motion: self.setup.motion,
                bias_n: self.bias.into(),
            });
            self.trial_s = 0.0;
            self.s_ref = 0.0;
            self.last_seq = self.shared.reference(&mut self.reference);
            self.enter(Phase::Run);
        } else if self.phase_s > SETTLE_LIMIT_S {
            // Still but off the pose: held there (a hand, a cable,
            // an obstacle); else still moving.
            let why = if moving <= REST_SPEED_RAD_S {
                format!(
                    "held {off:.3} rad off it, still, with {:.1} N on the arm: is something or someone holding it?",
                    force_of(state).norm()
                )
            } else {
                format!(
                    "{off:.3} rad off it, moving at {moving:.2} rad/s: is something pushing it?"
                )
            };
            self.fail(
                RobotError::Fault(format!(
                    "the arm did not come to rest at the start pose within {SETTLE_LIMIT_S} s ({why}). \
                     The trial does not start"
                )),
                measured.pose.position,
            );
        }
        tau
    }

    fn run(
        &mut self,
        model: &franka::Model,
        state: &RobotState,
        measured: &Measured,
        dt: f64,
    ) -> Option<Joints> {
        let here = measured.pose.position;
        if self.shared.hold.load(Ordering::SeqCst) {
            self.enter(Phase::Hold { position: here });
            return self.hold_torques(model, state, measured, here);
        }
        if let Some(j) = self.kinematics.near_limit(&state.q, JOINT_MARGIN_RAD) {
            self.fail(
                RobotError::Fault(format!(
                    "joint {} came within {:.1}° of its limit: the arm holds",
                    j + 1,
                    JOINT_MARGIN_RAD.to_degrees()
                )),
                here,
            );
            return self.hold_torques(model, state, measured, here);
        }
        let axes = self.setup.axes;
        let mut r = [0.0; MAX_AXES];
        let seq = self.shared.reference(&mut r);
        if seq == self.last_seq {
            self.cycles_without_reference += 1;
        } else {
            self.cycles_without_reference = 0;
        }
        self.last_seq = seq;
        let mut reference_rate = [0.0; MAX_AXES];
        if dt > 0.0 {
            for i in 0..axes {
                reference_rate[i] = (r[i] - self.reference[i]) / dt;
            }
        }
        self.reference = r;
        if self.cycles_without_reference > HOLD_AFTER_CYCLES {
            self.fail(
                RobotError::LinkLost(format!(
                    "no reference from the learner for {HOLD_AFTER_CYCLES} ms: the arm holds"
                )),
                here,
            );
            return self.hold_torques(model, state, measured, here);
        }
        // Where the arm is, in path coordinates.
        let length = self.setup.path.length();
        let (s_here, offsets) = self.setup.path.project(&here);
        let frame = self.setup.path.at(s_here);
        let force = force_of(state) - self.bias;
        // Along the path: planned, or the arm's own pace.
        let speed = match self.setup.speed_m_s {
            Some(v) => {
                self.s_ref = (self.s_ref + v * dt).min(length);
                v
            }
            None => {
                self.s_ref = s_here.clamp(self.s_ref, length);
                measured.velocity.dot(&frame.tangent).max(0.0)
            }
        };
        let scale = speed.abs().max(MIN_DAMPING_SPEED_M_S);
        let mut x = [0.0; MAX_AXES];
        let mut x_rate = [0.0; MAX_AXES];
        let mut sensed = [0.0; MAX_AXES];
        for i in 0..axes {
            // The force the learner is told is the force the admittance
            // yields to: its filter assumes exactly that impedance.
            let f = deadband(force.dot(&frame.normals[i]), self.setup.force_deadband_n);
            sensed[i] = f;
            if dt > 0.0 {
                self.errors[i].step(&self.setup.impedance, scale, -f, dt);
            }
            x[i] = self.reference[i] + self.errors[i].y;
            x_rate[i] = reference_rate[i] + self.errors[i].ydot;
        }
        // The target: the admittance's offsets at the reference's s (its
        // frame found once for the point and the velocity).
        let at = self.setup.path.at(self.s_ref);
        let mut target = at.point;
        let mut target_velocity = at.tangent * speed;
        for i in 0..axes {
            target += at.normals[i] * x[i];
            target_velocity += at.normals[i] * x_rate[i];
        }
        self.trial_s += dt;
        // The trial is over where its reference reaches the path's end (as
        // in the simulator): the arm holds there.
        if self.s_ref >= length {
            self.report(s_here, measured, &frame, &offsets, &sensed, true);
            self.ended_sent = true;
            self.enter(Phase::Hold { position: target });
            return self.hold_torques(model, state, measured, target);
        }
        self.report(s_here, measured, &frame, &offsets, &sensed, false);
        law::cartesian_torques(
            model,
            state,
            measured,
            &self.setup.gains,
            &Target {
                position: target,
                velocity: target_velocity,
                rotation: self.setup.rotation,
            },
            &self.setup.q_start,
        )
    }

    fn report(
        &self,
        s: f64,
        measured: &Measured,
        frame: &crate::placement::PathPoint,
        offsets: &[f64; 2],
        force: &[f64; MAX_AXES],
        at_end: bool,
    ) {
        let mut state = State {
            t_s: self.trial_s,
            s_m: s,
            speed_m_s: measured.velocity.dot(&frame.tangent),
            at_end,
            ..State::default()
        };
        for i in 0..self.setup.axes {
            state.position_m[i] = offsets[i];
            state.velocity_m_s[i] = measured.velocity.dot(&frame.normals[i]);
            state.force_n[i] = force[i];
        }
        self.send(Msg::State {
            motion: self.setup.motion,
            state,
        });
    }

    fn hold_torques(
        &self,
        model: &franka::Model,
        state: &RobotState,
        measured: &Measured,
        at: Vector3<f64>,
    ) -> Option<Joints> {
        law::cartesian_torques(
            model,
            state,
            measured,
            &self.setup.gains,
            &Target::still(at, self.setup.rotation),
            &self.setup.q_start,
        )
    }

    /// Where the end effector is to be at the trial's start.
    pub fn start_pose(setup: &Setup) -> Pose {
        Pose {
            position: setup.path.to_base(0.0, &setup.start_offsets[..setup.axes]),
            rotation: setup.rotation,
        }
    }
}

/// `f` less `band` towards zero; zero within it.
fn deadband(f: f64, band: f64) -> f64 {
    if f.abs() <= band {
        0.0
    } else {
        f - band.copysign(f)
    }
}

/// The force the arm applies to its environment at the stiffness frame,
/// base frame (N): the first three of `O_F_ext_hat_K` (libfranka's sign:
/// the robot pushing on the environment is positive), which is silc's sign
/// too (a force along a normal is positive when the robot presses along it).
pub fn force_of(state: &RobotState) -> Vector3<f64> {
    Vector3::new(
        state.O_F_ext_hat_K[0],
        state.O_F_ext_hat_K[1],
        state.O_F_ext_hat_K[2],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::placement::Placement;
    use silc_learner::{NominalPath, PathSpec};

    #[test]
    fn the_force_along_a_normal_has_silcs_sign() {
        // A hand pressing the flange down: the environment pushes the
        // robot along -z, which libfranka publishes as the robot's push on
        // the environment, +z.
        let state = RobotState {
            O_F_ext_hat_K: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0],
            ..RobotState::default()
        };
        let path = NominalPath::new(&PathSpec::line(&[0.5, 0.0], &[0.9, 0.0])).unwrap();
        let placed = PlacedPath::new(path.clone(), &Placement::centred(&path));
        // The planar path's normal points up there.
        let normal = placed.at(0.2).normals[0];
        assert!((normal - Vector3::z()).norm() < 1e-12);
        // Positive: the robot is above where the hand wants it, as on a
        // surface (f = k·(x − x0)); the admittance yields downwards.
        let f = force_of(&state).dot(&normal);
        assert_eq!(f, 5.0);
        let mut e = SecondOrder::default();
        e.step(&silc_learner::Impedance::PAPER_TEACHING, 1.0, -f, 1e-3);
        assert!(e.ydot < 0.0);
    }

    #[test]
    fn the_deadband_takes_its_width_off_and_keeps_the_sign() {
        assert_eq!(deadband(0.2, 0.3), 0.0);
        assert_eq!(deadband(-0.3, 0.3), 0.0);
        assert!((deadband(1.0, 0.3) - 0.7).abs() < 1e-15);
        assert!((deadband(-1.0, 0.3) + 0.7).abs() < 1e-15);
        assert_eq!(deadband(-1.0, 0.0), -1.0);
    }
}
