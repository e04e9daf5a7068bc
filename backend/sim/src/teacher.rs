//! A simulated human teacher: a person holding the robot's tool who wants it
//! on a path that clears the obstacles, and pushes when it is not.

use serde::{Deserialize, Serialize};
use silc_learner::{Grid, NominalPath, Profile};

use crate::error::{SimError, non_negative, positive};
use crate::obstacle::{Obstacle, Pass};

/// How the simulated person behaves.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeacherSpec {
    /// What to steer around, in the path's plane.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// How far the person keeps the tool from an obstacle (m).
    #[serde(default = "defaults::clearance")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0))]
    pub clearance_m: f64,
    /// Length over which the person eases onto and off a detour (m).
    #[serde(default = "defaults::ramp")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
    pub ramp_length_m: f64,
    /// Arm stiffness: push per metre off the wanted path (N/m).
    #[serde(default = "defaults::stiffness")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0))]
    pub stiffness_n_m: f64,
    /// Arm damping against the relative velocity (N·s/m).
    #[serde(default = "defaults::damping")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0))]
    pub damping_n_s_m: f64,
    /// Reaction time constant: the push follows the intention with this lag (s).
    #[serde(default = "defaults::lag")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0))]
    pub reaction_lag_s: f64,
    /// Closer than this to the wanted path, the person stops pushing (m).
    #[serde(default = "defaults::dead_band")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0))]
    pub dead_band_m: f64,
}

mod defaults {
    pub fn clearance() -> f64 {
        0.02
    }
    pub fn ramp() -> f64 {
        0.08
    }
    pub fn stiffness() -> f64 {
        30.0
    }
    pub fn damping() -> f64 {
        1.0
    }
    pub fn lag() -> f64 {
        0.1
    }
    pub fn dead_band() -> f64 {
        0.002
    }
}

impl Default for TeacherSpec {
    fn default() -> Self {
        Self {
            obstacles: Vec::new(),
            clearance_m: defaults::clearance(),
            ramp_length_m: defaults::ramp(),
            stiffness_n_m: defaults::stiffness(),
            damping_n_s_m: defaults::damping(),
            reaction_lag_s: defaults::lag(),
            dead_band_m: defaults::dead_band(),
        }
    }
}

/// The resolution of the teacher's wanted path (m).
const WANTED_PATH_CELL_M: f64 = 5e-4;

impl TeacherSpec {
    /// Checks the numbers.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        for (i, o) in self.obstacles.iter().enumerate() {
            o.shape.validate(&format!("{field}.obstacles[{i}].shape"))?;
        }
        non_negative(&format!("{field}.clearance_m"), self.clearance_m)?;
        positive(&format!("{field}.ramp_length_m"), self.ramp_length_m)?;
        positive(&format!("{field}.stiffness_n_m"), self.stiffness_n_m)?;
        non_negative(&format!("{field}.damping_n_s_m"), self.damping_n_s_m)?;
        non_negative(&format!("{field}.reaction_lag_s"), self.reaction_lag_s)?;
        non_negative(&format!("{field}.dead_band_m"), self.dead_band_m)?;
        Ok(())
    }

    /// The path the person wants, as an offset along the path's normal, on a
    /// fine grid: zero (the nominal path) except where an obstacle must be
    /// cleared, with smooth raised-cosine ramps onto and off each detour.
    ///
    /// # Errors
    /// A 3-D path (obstacles live in a plane), or obstacles that leave no
    /// passage (one must be passed above and another below at the same place).
    pub fn wanted_path(&self, path: &NominalPath) -> Result<Profile, SimError> {
        if path.dims() != 2 && !self.obstacles.is_empty() {
            return Err(SimError::invalid(
                "environment.obstacles",
                "obstacles need a 2-D path",
            ));
        }
        let grid = Grid::new(path.length(), WANTED_PATH_CELL_M.min(path.length()))?;
        let n = grid.nodes();
        // The hard constraints: lowest offset allowed (passing above) and
        // highest (passing below), per node.
        let mut lower = vec![0.0_f64; n];
        let mut upper = vec![0.0_f64; n];
        let mut bound_lo = vec![f64::NEG_INFINITY; n];
        let mut bound_hi = vec![f64::INFINITY; n];
        for (i, s) in grid.node_positions().enumerate() {
            let origin = path.point_at(s);
            let normal = path.frame_at(s).normals[0];
            for o in &self.obstacles {
                if let Some((lo, hi)) = o.shape.inflated(self.clearance_m).chord(&origin, &normal) {
                    match o.pass {
                        Pass::Above => {
                            lower[i] = lower[i].max(hi);
                            bound_lo[i] = bound_lo[i].max(hi);
                        }
                        Pass::Below => {
                            upper[i] = upper[i].min(lo);
                            bound_hi[i] = bound_hi[i].min(lo);
                        }
                    }
                }
            }
        }
        // Ease onto each detour: the wanted offset at s is the largest
        // requirement nearby, weighted by a raised cosine of the distance.
        let reach = (self.ramp_length_m / grid.cell).ceil() as usize;
        let weight =
            |d: usize| 0.5 * (1.0 + (std::f64::consts::PI * d as f64 / reach as f64).cos());
        let mut wanted = vec![0.0; n];
        for (i, w) in wanted.iter_mut().enumerate() {
            let from = i.saturating_sub(reach);
            let to = (i + reach).min(n - 1);
            let mut up: f64 = 0.0;
            let mut down: f64 = 0.0;
            for k in from..=to {
                let wk = weight(i.abs_diff(k));
                up = up.max(lower[k] * wk);
                down = down.min(upper[k] * wk);
            }
            *w = up + down;
        }
        for (i, s) in grid.node_positions().enumerate() {
            if bound_lo[i] > bound_hi[i]
                || wanted[i] < bound_lo[i] - 1e-9
                || wanted[i] > bound_hi[i] + 1e-9
            {
                return Err(SimError::invalid(
                    "environment.obstacles",
                    format!(
                        "leave no smooth passage at s = {s:.3} m (one is passed above, another below)"
                    ),
                ));
            }
        }
        Ok(Profile::from_values(grid, wanted)?)
    }
}

/// The teacher while a trial runs.
#[derive(Debug, Clone)]
pub struct Teacher {
    spec: TeacherSpec,
    wanted: Profile,
    /// The push the person applies now, per axis (N).
    push: Vec<f64>,
    /// The person guides the robot (a demonstration): they lead, aiming at
    /// where they want it a reaction time ahead, as a person moving a
    /// robot's handle along a path they have in mind does; else they
    /// correct a robot that moves along the path by itself, a reaction time
    /// late.
    guiding: bool,
}

impl Teacher {
    /// A teacher for `path` with `axes` normal axes; the person pushes along
    /// the first normal only.
    ///
    /// # Errors
    /// Invalid parameters or obstacles (see [`TeacherSpec::wanted_path`]).
    pub fn new(spec: TeacherSpec, path: &NominalPath, axes: usize) -> Result<Self, SimError> {
        spec.validate("environment")?;
        let wanted = spec.wanted_path(path)?;
        Ok(Self {
            spec,
            wanted,
            push: vec![0.0; axes],
            guiding: false,
        })
    }

    /// See [`Teacher::guiding`](Self): a demonstration's person leads.
    pub fn set_guiding(&mut self, guiding: bool) {
        self.guiding = guiding;
    }

    /// The wanted offset at `s` (the unknown target `xd` for `fd = 0`).
    pub fn wanted_at(&self, s: f64) -> f64 {
        self.wanted.at(s)
    }

    /// The wanted path on its grid.
    pub fn wanted_path(&self) -> &Profile {
        &self.wanted
    }

    /// The arm stiffness (N/m).
    pub fn stiffness(&self) -> f64 {
        self.spec.stiffness_n_m
    }

    /// A new trial: the person has not pushed yet.
    pub fn reset(&mut self) {
        self.push.fill(0.0);
    }

    /// Advances by `dt_s` and returns the force on the robot along each
    /// normal (positive when the robot is on the positive side of where the
    /// person wants it, as for a surface: `f = k·(x − x0)`).
    pub fn step(
        &mut self,
        s: f64,
        speed: f64,
        position: &[f64],
        velocity: &[f64],
        dt_s: f64,
        out: &mut [f64],
    ) {
        let spec = &self.spec;
        // Guiding, the person aims where the path goes a reaction ahead.
        let aim = if self.guiding {
            s + speed * spec.reaction_lag_s
        } else {
            s
        };
        for (i, push) in self.push.iter_mut().enumerate() {
            let (target, target_rate) = if i == 0 {
                let h = 1e-3;
                let slope = (self.wanted.at(aim + h) - self.wanted.at(aim - h)) / (2.0 * h);
                (self.wanted.at(aim), slope * speed)
            } else {
                (0.0, 0.0)
            };
            let off = position[i] - target;
            let beyond = (off.abs() - spec.dead_band_m).max(0.0).copysign(off);
            let intention = if beyond == 0.0 {
                0.0
            } else {
                spec.stiffness_n_m * beyond + spec.damping_n_s_m * (velocity[i] - target_rate)
            };
            if spec.reaction_lag_s > 0.0 {
                *push += (intention - *push) * (dt_s / (spec.reaction_lag_s + dt_s));
            } else {
                *push = intention;
            }
            out[i] = *push;
        }
    }
}
