//! The simulated robot: its closed loop under impedance control.

use silc_learner::config::MAX_AXES;
use silc_learner::{Coefficients, Impedance, SecondOrder};

/// The closed loop of an impedance-controlled robot along each normal,
/// eq. (10): `m·ë + v·c·ė + k·e = −ef` with `e = x − xr`. With the reference's
/// rate and acceleration fed forward (controller eq. 8), the error obeys the
/// target impedance exactly, whatever the reference does.
///
/// With `speed_scaled_damping = false` and `k = 0` it is the plain impedance
/// model eq. (32), `m·ẍ + c·ẋ = −ef`, which follows the push passively.
#[derive(Debug, Clone)]
pub struct ClosedLoopRobot {
    model: Impedance,
    speed_scaled_damping: bool,
    axes: usize,
    /// Per axis (the first `axes`): the reference in force, its rate, and
    /// the error state.
    reference: [f64; MAX_AXES],
    reference_rate: [f64; MAX_AXES],
    error: [SecondOrder; MAX_AXES],
    /// The integrator's coefficients for the model, the last damping scale
    /// and period (the same for every axis): worked out again when the
    /// scale or the period changes, forgotten when the model does.
    coefficients: Option<(f64, f64, Coefficients)>,
}

impl ClosedLoopRobot {
    /// A robot with `axes` normal axes (1 or 2).
    pub fn new(model: Impedance, speed_scaled_damping: bool, axes: usize) -> Self {
        Self {
            model,
            speed_scaled_damping,
            axes: axes.clamp(1, MAX_AXES),
            reference: [0.0; MAX_AXES],
            reference_rate: [0.0; MAX_AXES],
            error: [SecondOrder::default(); MAX_AXES],
            coefficients: None,
        }
    }

    /// Realises `target` from now on. The plain impedance model eq. (32)
    /// (no speed-scaled damping) keeps its shape: no stiffness.
    pub fn realise(&mut self, target: Impedance) {
        self.coefficients = None;
        self.model = if self.speed_scaled_damping {
            target
        } else {
            Impedance {
                stiffness_n_m: 0.0,
                ..target
            }
        };
    }

    /// Holds axis `i` at rest with its error `e = x − xr` at `error_m`: a
    /// robot that settled under a force before it was started.
    pub fn settle_at(&mut self, i: usize, error_m: f64) {
        self.error[i].y = error_m;
        self.error[i].ydot = 0.0;
    }

    /// Puts the robot at rest at `offsets` with the reference on it.
    pub fn reset(&mut self, offsets: impl IntoIterator<Item = f64>) {
        for (i, o) in offsets.into_iter().enumerate().take(self.axes) {
            self.reference[i] = o;
            self.reference_rate[i] = 0.0;
            self.error[i] = SecondOrder::default();
        }
    }

    /// How many normal axes.
    pub fn axes(&self) -> usize {
        self.axes
    }

    /// The offset `x` of axis `i` (m).
    #[inline]
    pub fn position(&self, i: usize) -> f64 {
        self.reference[i] + self.error[i].y
    }

    /// The rate `ẋ` of axis `i` (m/s).
    #[inline]
    pub fn velocity(&self, i: usize) -> f64 {
        self.reference_rate[i] + self.error[i].ydot
    }

    /// Takes the new references and integrates the closed loop over `dt_s`
    /// with the force error `ef` held over the step.
    #[inline]
    pub fn step(
        &mut self,
        references: &[f64],
        force_error: &[f64],
        speed_m_s: f64,
        min_speed_m_s: f64,
        dt_s: f64,
    ) {
        let scale = if self.speed_scaled_damping {
            speed_m_s.abs().max(min_speed_m_s)
        } else {
            1.0
        };
        let c = match self.coefficients {
            Some((s, dt, c)) if s == scale && dt == dt_s => c,
            _ => {
                let c = Coefficients::new(&self.model, scale, dt_s);
                self.coefficients = Some((scale, dt_s, c));
                c
            }
        };
        let n = references.len().min(force_error.len()).min(MAX_AXES);
        for i in 0..n {
            let xr = references[i];
            self.reference_rate[i] = (xr - self.reference[i]) / dt_s;
            self.reference[i] = xr;
            self.error[i].advance(&c, -force_error[i]);
        }
    }
}
