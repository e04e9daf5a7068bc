//! What the robot touches: a surface `f = ke(s)·(x − x0(s))`, or a person.

use serde::{Deserialize, Serialize};
use silc_learner::{NominalPath, SpatialFunction};

use crate::error::SimError;
use crate::teacher::{Teacher, TeacherSpec};

/// The simulated environment, as a scenario describes it.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EnvironmentSpec {
    /// A compliant surface: `f = ke(s)·(x − x0(s))` along each normal.
    Surface {
        /// `ke(s)` (N/m), must stay positive along the path.
        stiffness_n_m: SpatialFunction,
        /// `x0(s)` (m) per normal axis: the surface's rest position.
        rest_position_m: Vec<SpatialFunction>,
        /// The contact's damping `c` (N·s/m): `f` gains `c·(ẋ − ẋ0)`, as
        /// a physics engine's soft contact has. 0: a pure spring.
        #[serde(default, skip_serializing_if = "is_zero")]
        #[cfg_attr(feature = "openapi", schema(minimum = 0))]
        damping_n_s_m: f64,
    },
    /// A simulated human teacher.
    Teacher(TeacherSpec),
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The environment during a run.
#[derive(Debug, Clone)]
pub enum Environment {
    Surface {
        stiffness: SpatialFunction,
        rest: Vec<SpatialFunction>,
        damping: f64,
    },
    Teacher(Teacher),
}

impl Environment {
    /// Builds the environment for `path` with `axes` normal axes.
    ///
    /// # Errors
    /// Invalid parameters: a stiffness that is not positive along the path, a
    /// rest position per axis missing, bad obstacles.
    pub fn new(spec: &EnvironmentSpec, path: &NominalPath, axes: usize) -> Result<Self, SimError> {
        match spec {
            EnvironmentSpec::Surface {
                stiffness_n_m,
                rest_position_m,
                damping_n_s_m,
            } => {
                crate::error::non_negative("environment.damping_n_s_m", *damping_n_s_m)?;
                stiffness_n_m.validate("environment.stiffness_n_m")?;
                let min = stiffness_n_m.min_over(path.length(), 1001);
                if min.is_nan() || min <= 0.0 {
                    return Err(SimError::invalid(
                        "environment.stiffness_n_m",
                        format!("must be > 0 along the whole path (minimum {min})"),
                    ));
                }
                if rest_position_m.len() != axes {
                    return Err(SimError::invalid(
                        "environment.rest_position_m",
                        format!(
                            "needs one function per normal axis ({axes}), got {}",
                            rest_position_m.len()
                        ),
                    ));
                }
                for (i, f) in rest_position_m.iter().enumerate() {
                    f.validate(&format!("environment.rest_position_m[{i}]"))?;
                }
                Ok(Self::Surface {
                    stiffness: stiffness_n_m.clone(),
                    rest: rest_position_m.clone(),
                    damping: *damping_n_s_m,
                })
            }
            EnvironmentSpec::Teacher(spec) => {
                Ok(Self::Teacher(Teacher::new(spec.clone(), path, axes)?))
            }
        }
    }

    /// The person guides the robot (a demonstration, `true`) rather than
    /// correcting it; nothing for other environments.
    pub fn guiding(mut self, guiding: bool) -> Self {
        if let Self::Teacher(t) = &mut self {
            t.set_guiding(guiding);
        }
        self
    }

    /// A new trial begins.
    pub fn reset(&mut self) {
        if let Self::Teacher(t) = self {
            t.reset();
        }
    }

    /// The force on the robot along each normal after `dt_s` more time, and
    /// `xd(s)`, the offset per axis that would give the desired force `fd`:
    /// `x0 + fd/ke` (known to the simulator, never to the learner).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn sense(
        &mut self,
        s: f64,
        speed: f64,
        position: &[f64],
        velocity: &[f64],
        desired_force: &[f64],
        dt_s: f64,
        force: &mut [f64],
        target: &mut [f64],
    ) {
        match self {
            Self::Surface {
                stiffness,
                rest,
                damping,
            } => {
                let ke = stiffness.eval(s);
                for i in 0..force.len() {
                    let x0 = rest[i].eval(s);
                    force[i] = ke * (position[i] - x0);
                    if *damping > 0.0 {
                        let h = 1e-4;
                        let slope = (rest[i].eval(s + h) - rest[i].eval(s - h)) / (2.0 * h);
                        force[i] += *damping * (velocity[i] - slope * speed);
                    }
                    target[i] = x0 + desired_force[i] / ke;
                }
            }
            Self::Teacher(t) => {
                t.step(s, speed, position, velocity, dt_s, force);
                let wanted = t.wanted_at(s);
                for (i, x) in target.iter_mut().enumerate() {
                    let base = if i == 0 { wanted } else { 0.0 };
                    *x = base + desired_force[i] / t.stiffness();
                }
            }
        }
    }
}
