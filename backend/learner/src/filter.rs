//! The target impedance `m·ÿ + v·c·ẏ + k·y = u` and its integrator.
//!
//! The same model describes the robot's closed loop, eq. (10)
//! (`y = e`, `u = −ef`), and the learner's force filter, eq. (15)
//! (`y = e0f`, `u = ef`). Integrating both with the same scheme keeps
//! `e = −e0f` exact when the robot matches the target impedance.

use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, positive};

/// The target impedance: mass, damping and stiffness of eq. (10).
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Impedance {
    /// `m` (kg).
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
    pub mass_kg: f64,
    /// `c` (N·s/m); eq. (10) scales it by the path speed `v`.
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
    pub damping_n_s_m: f64,
    /// `k` (N/m).
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
    pub stiffness_n_m: f64,
}

impl Impedance {
    /// The surface-exploration set-up of the paper: `m = 10, c = 16, k = 19`.
    pub const PAPER_SURFACE: Self = Self {
        mass_kg: 10.0,
        damping_n_s_m: 16.0,
        stiffness_n_m: 19.0,
    };

    /// The teaching set-up of the paper: `m = 1, c = 6, k = 9`.
    pub const PAPER_TEACHING: Self = Self {
        mass_kg: 1.0,
        damping_n_s_m: 6.0,
        stiffness_n_m: 9.0,
    };

    /// Checks `m, c, k > 0` and finite.
    ///
    /// # Errors
    /// The first field that is not finite and positive.
    pub fn validate(&self, field: &str) -> Result<(), LearnerError> {
        positive(&format!("{field}.mass_kg"), self.mass_kg)?;
        positive(&format!("{field}.damping_n_s_m"), self.damping_n_s_m)?;
        positive(&format!("{field}.stiffness_n_m"), self.stiffness_n_m)?;
        Ok(())
    }
}

/// The state `(y, ẏ)` of a second-order system, with the step's
/// coefficients cached for the last damping scale and period used (the speed
/// changes seldom from tick to tick, so the division is mostly saved).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SecondOrder {
    pub y: f64,
    pub ydot: f64,
    cache: CachedCoefficients,
}

/// The trapezoidal step's coefficients for one model, damping scale and
/// period: worked out once, shared by every state stepped with them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    a: f64,
    b: f64,
    inv_mass: f64,
    inv_det: f64,
    h: f64,
}

impl Coefficients {
    /// For `m·ÿ + damping_scale·c·ẏ + k·y = u` stepped by `dt_s`.
    pub fn new(model: &Impedance, damping_scale: f64, dt_s: f64) -> Self {
        let h = dt_s;
        let a = model.stiffness_n_m / model.mass_kg;
        let b = damping_scale * model.damping_n_s_m / model.mass_kg;
        Self {
            a,
            b,
            inv_mass: 1.0 / model.mass_kg,
            inv_det: 1.0 / (1.0 + 0.5 * h * b + 0.25 * h * h * a),
            h,
        }
    }
}

/// The [`Coefficients`] of the last model, damping scale and period asked
/// for, worked out again only when one of them changes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CachedCoefficients(Option<(f64, f64, Impedance, Coefficients)>);

impl CachedCoefficients {
    /// The coefficients for `model`, `damping_scale` and `dt_s`.
    #[inline]
    pub fn get(&mut self, model: &Impedance, damping_scale: f64, dt_s: f64) -> Coefficients {
        match self.0 {
            Some((scale, dt, m, c)) if scale == damping_scale && dt == dt_s && m == *model => c,
            _ => {
                let c = Coefficients::new(model, damping_scale, dt_s);
                self.0 = Some((damping_scale, dt_s, *model, c));
                c
            }
        }
    }
}

impl SecondOrder {
    /// A state at `y` with rate `ydot`.
    pub fn new(y: f64, ydot: f64) -> Self {
        Self {
            y,
            ydot,
            cache: CachedCoefficients::default(),
        }
    }

    /// Advances `m·ÿ + damping_scale·c·ẏ + k·y = u` by `dt_s` with `u` held over
    /// the step, by the trapezoidal rule: A-stable, so neither a stiff
    /// environment nor a vanishing damping makes it blow up.
    #[inline]
    pub fn step(&mut self, model: &Impedance, damping_scale: f64, u: f64, dt_s: f64) {
        let c = self.cache.get(model, damping_scale, dt_s);
        self.advance(&c, u);
    }

    /// [`step`](Self::step) with the coefficients at hand.
    #[inline]
    pub fn advance(&mut self, c: &Coefficients, u: f64) {
        let h = c.h;
        let r0 = self.y + 0.5 * h * self.ydot;
        let r1 = self.ydot + 0.5 * h * (-c.a * self.y - c.b * self.ydot) + h * u * c.inv_mass;
        self.y = (r0 * (1.0 + 0.5 * h * c.b) + 0.5 * h * r1) * c.inv_det;
        self.ydot = (r1 - 0.5 * h * c.a * r0) * c.inv_det;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit-step response of `m·ÿ + c·ẏ + k·y = 1` from rest (underdamped).
    fn analytic_step(model: &Impedance, speed: f64, t: f64) -> f64 {
        let wn = (model.stiffness_n_m / model.mass_kg).sqrt();
        let c = speed * model.damping_n_s_m;
        let zeta = c / (2.0 * (model.stiffness_n_m * model.mass_kg).sqrt());
        assert!(zeta < 1.0);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let decay = (-zeta * wn * t).exp();
        (1.0 - decay * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()))
            / model.stiffness_n_m
    }

    #[test]
    fn filter_matches_its_analytic_step_response() {
        // At v = 0.5 m/s both set-ups are underdamped (ζ = 0.29 and 0.5).
        let speed = 0.5;
        for model in [Impedance::PAPER_SURFACE, Impedance::PAPER_TEACHING] {
            let dt = 1e-3;
            let mut state = SecondOrder::default();
            let mut worst: f64 = 0.0;
            for n in 1..=40_000 {
                state.step(&model, speed, 1.0, dt);
                let err = (state.y - analytic_step(&model, speed, n as f64 * dt)).abs();
                worst = worst.max(err);
            }
            // Second-order accurate: the error is a few 1e-7 of the 1/k step.
            assert!(worst * model.stiffness_n_m < 2e-6, "worst error {worst}");
            assert!((state.y - 1.0 / model.stiffness_n_m).abs() < 1e-4);
        }
    }

    #[test]
    fn stays_bounded_without_damping_and_with_huge_stiffness() {
        let stiff = Impedance {
            mass_kg: 1.0,
            damping_n_s_m: 1.0,
            stiffness_n_m: 1e9,
        };
        let mut state = SecondOrder::new(1.0, 0.0);
        for _ in 0..100_000 {
            state.step(&stiff, 0.0, 0.0, 1e-3);
        }
        assert!(state.y.abs() <= 1.0 + 1e-9);
    }

    #[test]
    fn validate_names_the_bad_parameter() {
        let mut m = Impedance::PAPER_SURFACE;
        m.damping_n_s_m = -1.0;
        assert_eq!(
            m.validate("impedance").unwrap_err().field(),
            "impedance.damping_n_s_m"
        );
    }
}
