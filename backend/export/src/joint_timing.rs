//! Joint trajectories that hold the arm's joint limits.
//!
//! The Cartesian time law holds velocity, acceleration and jerk along the
//! path; nothing there holds the joints, and near a wrist singularity a
//! slow tool can mean a fast joint. Here the joints solved along the path
//! are measured (finite differences at the exported period, at rest before
//! and after); where any joint would pass its velocity or acceleration
//! limit, the path is re-timed in joint space: time-optimal path
//! parameterisation by reachability analysis (TOPP-RA, Pham & Pham 2018)
//! over the path's chord length `l`, with `x = l̇²` and `u = l̈`:
//!
//! - every joint `j`: `|q'ⱼ|·√x ≤ vⱼ` and `|q'ⱼ·u + q''ⱼ·x| ≤ aⱼ`, with `q'`,
//!   `q''` from a natural cubic spline of the joint through the path's
//!   samples;
//! - where the path was timed, never faster than that plan (`x ≤ x_plan`),
//!   and the acceleration along the path within the plan's budget; the
//!   jerk limit holds only where the plan is kept;
//! - at rest at both ends.
//!
//! A backward pass finds at every sample the largest `x` from which the
//! end can still be reached at rest; a forward pass then takes the largest
//! admissible `u` that stays within it. The exported samples are resampled
//! from that law, the joints solved again on them (one branch, from the
//! same first posture) and measured again; a plan the discretisation
//! pushes past a limit is made again a little inside it.

use serde::Serialize;

use crate::timing::{
    AccelLaw, Geometry, SpeedLaw, check_size, natural_spline, plan_path, resample,
};
use crate::{ExportError, Limits, PathSample};

/// A joint's limits, as a joint trajectory holds them.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLimit {
    pub name: String,
    pub max_velocity_rad_s: f64,
    pub max_acceleration_rad_s2: f64,
}

/// The period a joint trajectory is sampled at when the request names
/// none (s): a Universal Robots controller's 125 Hz.
pub const DEFAULT_JOINT_PERIOD_S: f64 = 0.008;

/// The share of every joint limit a re-timed plan is first made for: the
/// rest is room for what lies between the samples.
const FIRST_SHARE: f64 = 0.95;
/// Plans made at most, each slower than the last where the samples before
/// showed a joint past a limit (and, after the first few, everywhere a
/// little).
const PLAN_ROUNDS: usize = 16;
/// Below this `|q'|` (rad/m) a joint does not bound the speed through its
/// velocity limit.
const STILL: f64 = 1e-9;

/// What holding the joint limits did to a joint trajectory, as an export
/// reports it.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct JointTiming {
    /// Whether the trajectory was timed in joint space: the Cartesian plan
    /// slowed where a joint would have passed a limit, or an untimed path
    /// timed for the arm's limits; false where the Cartesian plan already
    /// held every joint limit and is exported as planned.
    pub retimed: bool,
    /// The joint that comes closest to one of its limits, which limit
    /// (`velocity` or `acceleration`), and where along the path (m).
    pub limiting_joint: String,
    pub limit: String,
    pub at_s_m: f64,
    /// The largest share of any joint's velocity limit the exported samples
    /// use, and of any joint's acceleration limit (finite differences at
    /// the exported period, at rest before and after).
    pub peak_velocity_share: f64,
    pub peak_acceleration_share: f64,
    /// Where a timed path was slowed: the least share of the plan's speed
    /// kept, and where (m along the path).
    pub least_speed_share: Option<f64>,
    pub slowest_at_s_m: Option<f64>,
    /// The trajectory's duration (s) and sample period (s).
    pub duration_s: f64,
    pub sample_period_s: f64,
    /// Where the joints' acceleration limits come from.
    pub acceleration_source: String,
    /// With a tilt tolerance: how far the tool was tilted from the normal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tilt: Option<TiltReport>,
}

/// How far the tool was tilted from the path's normal (a tilt tolerance).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct TiltReport {
    /// The tolerance asked for (deg).
    pub tolerance_deg: f64,
    /// The largest tilt used (deg) and where (m along the path).
    pub max_deg: f64,
    pub at_s_m: f64,
    /// Samples tilted at all, of all.
    pub tilted_samples: usize,
    pub samples: usize,
    /// The tilt at every sample (deg).
    #[serde(skip)]
    pub tilt_deg: Vec<f64>,
}

impl TiltReport {
    /// A comment line with every point's tilt (deg, to 0.01°), where any
    /// point is tilted.
    pub fn per_point(&self) -> Option<String> {
        (self.tilted_samples > 0).then(|| {
            let list: Vec<String> = self.tilt_deg.iter().map(|t| format!("{t:.2}")).collect();
            format!(
                "# tilt from the normal at each point (deg): {}\n",
                list.join(", ")
            )
        })
    }
}

impl JointTiming {
    /// One line for a comment in the exported file.
    pub fn summary(&self) -> String {
        let slowed = match (self.least_speed_share, self.slowest_at_s_m) {
            (Some(k), Some(s)) if self.retimed && k < 1.0 => format!(
                "; slowed to {:.0} % of the Cartesian plan at s = {s:.4} m",
                100.0 * k
            ),
            _ => String::new(),
        };
        let tilted = self.tilt.as_ref().map_or(String::new(), |t| {
            if t.tilted_samples == 0 {
                format!(
                    "; the tool along the exact normal at every point (a tilt of up to {}° allowed)",
                    t.tolerance_deg
                )
            } else {
                format!(
                    "; the tool tilted from the normal at {} of {} samples, at most {:.2}° (of {}°) at s = {:.4} m",
                    t.tilted_samples, t.samples, t.max_deg, t.tolerance_deg, t.at_s_m
                )
            }
        });
        format!(
            "joint limits held{}: {} at {:.0} % of its {} limit at s = {:.4} m (peaks: velocity {:.0} %, acceleration {:.0} %){slowed}{tilted}; accelerations from {}",
            if self.retimed {
                ", re-timed in joint space"
            } else {
                " by the Cartesian plan"
            },
            crate::writers::comment_safe(&self.limiting_joint),
            100.0 * self.peak_velocity_share.max(self.peak_acceleration_share),
            self.limit,
            self.at_s_m,
            100.0 * self.peak_velocity_share,
            100.0 * self.peak_acceleration_share,
            crate::writers::comment_safe(&self.acceleration_source)
        )
    }
}

/// The joints solved on samples: one branch, from the first sample's
/// posture on.
pub(crate) type Solve<'a> = dyn FnMut(&[PathSample]) -> Result<Vec<Vec<f64>>, ExportError> + 'a;

/// What a joint trajectory is to hold.
pub(crate) struct JointBounds<'a> {
    pub joints: &'a [JointLimit],
    pub acceleration_source: &'a str,
    /// The slowest the tool may be made where the plan goes faster (m/s).
    pub min_velocity_m_s: Option<f64>,
    /// The most samples the joints may be solved for.
    pub max_samples: usize,
}

/// A joint trajectory within every joint's limits: the samples, one
/// posture per sample, and the report.
pub(crate) struct HeldTrajectory {
    pub samples: Vec<PathSample>,
    pub positions: Vec<Vec<f64>>,
    pub timing: JointTiming,
}

/// The trajectory along `untimed` (the path's samples, placed) that holds
/// `bounds`: the Cartesian plan (`timed`, with its limits, and `q` solved
/// on it) where it already does, else re-timed in joint space; an untimed
/// path (`q` solved on `untimed`) timed for the joints' limits at `dt`.
///
/// # Errors
/// A path the arm can only follow slower than `min_velocity_m_s`, or not at
/// all within the limits (naming the joint); a duration past the bounds.
pub(crate) fn hold_joint_limits(
    untimed: &[PathSample],
    timed: Option<(&[PathSample], &Limits)>,
    q: Vec<Vec<f64>>,
    bounds: &JointBounds<'_>,
    dt: f64,
    solve: &mut Solve<'_>,
) -> Result<HeldTrajectory, ExportError> {
    let dt = timed.map_or(dt, |(_, l)| l.sample_period_s);
    if let Some((samples, _)) = timed {
        let peaks = Peaks::of(&shares(&q, dt, bounds.joints));
        if peaks.within() {
            return Ok(HeldTrajectory {
                timing: peaks.report(samples, bounds, false, None, dt),
                samples: samples.to_vec(),
                positions: q,
            });
        }
    }
    let q_path = match timed {
        Some(_) => solve(untimed)?,
        None => q,
    };
    let geo = Geometry::new(untimed)?;
    let channels = Channels::new(&geo, &q_path, bounds.joints)?;
    let plan = match timed {
        Some((_, limits)) => Some(Plan::of(untimed, limits, &geo)?),
        None => None,
    };
    // Where the exported samples show a joint past a limit (the path's
    // samples too far apart for how fast a joint turns there, near a
    // singularity), the speed there is capped further, round by round.
    let knot_s: Vec<f64> = geo.idx.iter().map(|&i| untimed[i].s_m).collect();
    let mut extra = vec![f64::INFINITY; knot_s.len()];
    let mut share = FIRST_SHARE;
    let mut last = None;
    for round in 0..PLAN_ROUNDS {
        let v = channels.fastest(&geo, share, plan.as_ref(), &extra);
        if let (Some(floor), Some(p)) = (bounds.min_velocity_m_s, plan.as_ref())
            && let Some((i, planned, speed)) = p.below(&v, floor, &geo)
        {
            let (j, limit) = channels.binding(i, v[i] * v[i]);
            return Err(ExportError::invalid(
                "min_velocity_m_s",
                format!(
                    "at s = {:.4} m the joints' limits allow only {speed:.4} m/s where the plan goes {planned:.4} m/s ({}'s {limit} limit), below min_velocity_m_s = {floor}",
                    untimed[geo.idx[i]].s_m, bounds.joints[j].name
                ),
            ));
        }
        let slowest = plan.as_ref().map(|p| p.slowest(&v, untimed, &geo));
        let slowest = slowest.map(|(kept, at, speed, _)| (kept, at, speed));
        let law = crawl_checked(&geo, v.clone(), untimed, &channels, bounds.joints)?;
        check_size(law.duration(), dt).map_err(|e| match e {
            // Slow because of the joints, not of the Cartesian limits.
            ExportError::Invalid { field, message } if field == "max_velocity_m_s" => {
                ExportError::invalid(
                    "max_joint_acceleration_rad_s2",
                    format!(
                        "held within the joints' limits (their velocities from the URDF, accelerations from {}), {}",
                        bounds.acceleration_source,
                        message.split("; ").next().unwrap_or(&message)
                    ),
                )
            }
            other => other,
        })?;
        let samples = resample(untimed, &geo, &law, dt);
        if samples.len() > bounds.max_samples {
            return Err(ExportError::invalid(
                "sample_period_s",
                format!(
                    "held within the joints' limits the trajectory has {} samples; at most {}: raise sample_period_s",
                    samples.len(),
                    bounds.max_samples
                ),
            ));
        }
        let positions = solve(&samples)?;
        let shares = shares(&positions, dt, bounds.joints);
        let peaks = Peaks::of(&shares);
        if peaks.within() {
            return Ok(HeldTrajectory {
                timing: peaks.report(&samples, bounds, true, slowest, dt),
                samples,
                positions,
            });
        }
        for (k, (sv, sa)) in shares.iter().enumerate() {
            let over = (sv.0 * sv.0).max(sa.0);
            if over > 0.98 {
                let i = knot_s
                    .partition_point(|&s| s < samples[k].s_m)
                    .min(v.len() - 1);
                for j in i.saturating_sub(1)..=(i + 1).min(v.len() - 1) {
                    extra[j] = extra[j].min(v[j] * v[j] * 0.95 / over);
                }
            }
        }
        // Where capping locally is not enough (at the ends, at rest, it
        // cannot slow anything), every limit a little further inside.
        if round >= 2 {
            share *= (0.97 / peaks.worst()).clamp(0.5, 0.97);
        }
        last = Some((peaks, samples));
    }
    let (peaks, samples) = last.expect("at least one plan");
    let t = peaks.report(&samples, bounds, true, None, dt);
    Err(ExportError::invalid(
        "frame",
        format!(
            "the arm cannot follow the path within its joint limits: {} would reach {:.0} % of its {} limit at s = {:.4} m",
            t.limiting_joint,
            100.0 * peaks.worst(),
            t.limit,
            t.at_s_m
        ),
    ))
}

/// The speed law of `v` at the path's samples, refused where it stops on
/// the way (two samples at rest in a row) naming the joint that stops it.
fn crawl_checked(
    geo: &Geometry,
    v: Vec<f64>,
    untimed: &[PathSample],
    channels: &Channels,
    joints: &[JointLimit],
) -> Result<SpeedLaw, ExportError> {
    let n = v.len();
    if let Some(i) = (1..n.saturating_sub(2)).find(|&i| v[i] + v[i + 1] < 1e-9) {
        let j = channels.steepest(i);
        return Err(ExportError::invalid(
            "frame",
            format!(
                "the arm cannot move through s = {:.4} m within its joint limits: {} would have to turn without bound there (a singularity)",
                untimed[geo.idx[i]].s_m, joints[j].name
            ),
        ));
    }
    Ok(SpeedLaw::Accel(AccelLaw::from_speeds(geo.arc.clone(), v)))
}

/// The joints as functions of chord length: at every sample of the path,
/// each joint's value and its first and second derivatives (spline).
struct Channels {
    d1: Vec<Vec<f64>>,
    d2: Vec<Vec<f64>>,
    velocity: Vec<f64>,
    acceleration: Vec<f64>,
}

impl Channels {
    fn new(geo: &Geometry, q: &[Vec<f64>], joints: &[JointLimit]) -> Result<Self, ExportError> {
        let n = geo.arc.len();
        let mut d1 = vec![vec![0.0; joints.len()]; n];
        let mut d2 = vec![vec![0.0; joints.len()]; n];
        for j in 0..joints.len() {
            let knots: Vec<f64> = geo
                .idx
                .iter()
                .map(|&i| q.get(i).and_then(|p| p.get(j)).copied())
                .collect::<Option<_>>()
                .ok_or_else(|| ExportError::invalid("joints", "one posture per sample"))?;
            let m = natural_spline(&knots, &geo.arc);
            for i in 0..n {
                // The spline's slope at sample i, from the segment after it
                // (before it, at the last).
                let (a, b) = if i + 1 < n { (i, i + 1) } else { (i - 1, i) };
                let h = geo.arc[b] - geo.arc[a];
                let chord = (knots[b] - knots[a]) / h;
                d1[i][j] = if i + 1 < n {
                    chord - h * (2.0 * m[a] + m[b]) / 6.0
                } else {
                    chord + h * (m[a] + 2.0 * m[b]) / 6.0
                };
                d2[i][j] = m[i];
            }
        }
        Ok(Self {
            d1,
            d2,
            velocity: joints.iter().map(|j| j.max_velocity_rad_s).collect(),
            acceleration: joints.iter().map(|j| j.max_acceleration_rad_s2).collect(),
        })
    }

    /// The joint that turns most per metre at sample `i`.
    fn steepest(&self, i: usize) -> usize {
        let row = &self.d1[i];
        (0..row.len())
            .max_by(|&a, &b| {
                (row[a].abs() / self.velocity[a]).total_cmp(&(row[b].abs() / self.velocity[b]))
            })
            .unwrap_or(0)
    }

    /// The joint whose limit binds at sample `i` at `x`, and which limit: the
    /// one whose velocity comes closest to its limit, where one comes close;
    /// else the one whose acceleration across the path does.
    fn binding(&self, i: usize, x: f64) -> (usize, &'static str) {
        let n = self.velocity.len();
        let share = |j: usize| self.d1[i][j].abs() * x.sqrt() / self.velocity[j];
        let fast = (0..n).max_by(|&a, &b| share(a).total_cmp(&share(b)));
        match fast {
            Some(j) if share(j) >= 0.9 => (j, "velocity"),
            _ => {
                let turn = |j: usize| self.d2[i][j].abs() * x / self.acceleration[j];
                let j = (0..n).max_by(|&a, &b| turn(a).total_cmp(&turn(b)));
                (j.unwrap_or(0), "acceleration")
            }
        }
    }

    /// The largest `x = l̇²` at sample `i` that every joint's velocity limit
    /// (and, where a joint's slope vanishes, its acceleration limit) allows.
    fn speed_cap(&self, i: usize, share: f64) -> f64 {
        let mut cap = f64::INFINITY;
        for j in 0..self.velocity.len() {
            let (d1, d2) = (self.d1[i][j].abs(), self.d2[i][j].abs());
            if d1 > STILL {
                cap = cap.min((share * self.velocity[j] / d1).powi(2));
            } else if d2 > STILL {
                cap = cap.min(share * self.acceleration[j] / d2);
            }
        }
        cap
    }

    /// The admissible `u = l̈` at sample `i` and `x`: every joint's
    /// acceleration within its limit.
    fn accel_bounds(&self, i: usize, x: f64, share: f64) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for j in 0..self.velocity.len() {
            let d1 = self.d1[i][j];
            if d1.abs() <= STILL {
                continue;
            }
            let (a, c) = (share * self.acceleration[j], self.d2[i][j] * x);
            let (u1, u2) = ((-a - c) / d1, (a - c) / d1);
            lo = lo.max(u1.min(u2));
            hi = hi.min(u1.max(u2));
        }
        (lo, hi)
    }

    /// The fastest speed (chord length per second) at every sample under
    /// the joints' limits at `share` and the plan's, at rest at both ends:
    /// TOPP-RA's backward (controllable sets) and forward passes.
    fn fastest(&self, geo: &Geometry, share: f64, plan: Option<&Plan>, extra: &[f64]) -> Vec<f64> {
        let n = geo.arc.len();
        // Without a plan, a bound on x all the same (100 m/s): the speed is
        // the joints' to set; `extra`: caps of the rounds before.
        let cap = |i: usize| {
            let c = self.speed_cap(i, share).min(1e4).min(extra[i]);
            plan.map_or(c, |p| c.min(p.x[i]))
        };
        let bounds = |i: usize, x: f64| {
            let (lo, hi) = self.accel_bounds(i, x, share);
            match plan {
                Some(p) => (lo.max(-p.along), hi.min(p.along)),
                None => (lo, hi),
            }
        };
        let mut kmax = vec![0.0; n];
        for i in (0..n - 1).rev() {
            let step = 2.0 * (geo.arc[i + 1] - geo.arc[i]);
            let next = kmax[i + 1];
            let feasible = |x: f64| {
                let (lo, hi) = bounds(i, x);
                hi.min((next - x) / step) >= lo.max(-x / step) - 1e-12
            };
            let top = cap(i);
            kmax[i] = if feasible(top) {
                top
            } else {
                // The feasible x form an interval from 0 (the admissible set
                // is convex): its upper end by bisection.
                let (mut ok, mut bad) = (0.0, top);
                for _ in 0..60 {
                    let mid = 0.5 * (ok + bad);
                    if feasible(mid) { ok = mid } else { bad = mid }
                }
                ok
            };
        }
        let mut x = vec![0.0; n];
        for i in 0..n - 1 {
            let step = 2.0 * (geo.arc[i + 1] - geo.arc[i]);
            let (lo, hi) = bounds(i, x[i]);
            let u = hi.min((kmax[i + 1] - x[i]) / step).max(lo.min(0.0));
            x[i + 1] = (x[i] + step * u).clamp(0.0, kmax[i + 1]);
        }
        x.iter().map(|v| v.sqrt()).collect()
    }
}

/// The Cartesian plan a re-timing may slow but not pass: its speed at every
/// sample and its budget for acceleration along the path.
struct Plan {
    /// `x = l̇²` of the plan at every sample.
    x: Vec<f64>,
    along: f64,
}

impl Plan {
    fn of(untimed: &[PathSample], limits: &Limits, geo: &Geometry) -> Result<Self, ExportError> {
        let (_, law, _) = plan_path(untimed, limits)?;
        // The plan's speed where it passes each sample: the law walked in
        // small steps, the speed between two steps interpolated.
        let n = geo.arc.len();
        let end = law.duration();
        let steps = (8 * n).max(64);
        let mut x = vec![0.0; n];
        let (mut prev_l, mut prev_v) = (0.0, 0.0);
        let mut i = 1;
        for k in 1..=steps {
            let (l, v) = law.at(end * k as f64 / steps as f64);
            while i < n - 1 && geo.arc[i] <= l {
                let w = if l > prev_l {
                    (geo.arc[i] - prev_l) / (l - prev_l)
                } else {
                    1.0
                };
                x[i] = (prev_v + w * (v - prev_v)).powi(2);
                i += 1;
            }
            (prev_l, prev_v) = (l, v);
        }
        Ok(Self {
            x,
            along: 0.5 * limits.max_acceleration_m_s2 / geo.stretch,
        })
    }

    /// The first sample where the plan goes at least `floor` (m/s) and `v`
    /// slower: its index, the plan's speed and `v`'s there (m/s).
    fn below(&self, v: &[f64], floor: f64, geo: &Geometry) -> Option<(usize, f64, f64)> {
        self.x.iter().zip(v).enumerate().find_map(|(i, (&x, &vi))| {
            let (planned, speed) = (x.sqrt() * geo.stretch, vi * geo.stretch);
            (planned >= floor && speed < floor * (1.0 - 1e-9)).then_some((i, planned, speed))
        })
    }

    /// Where `v` keeps least of the plan's speed (away from the ends, where
    /// both are at rest): the share kept, `s` there, the speed (m/s) and the
    /// sample's index.
    fn slowest(&self, v: &[f64], untimed: &[PathSample], geo: &Geometry) -> (f64, f64, f64, usize) {
        let top = self.x.iter().fold(0.0f64, |m, &x| m.max(x)).sqrt();
        let mut least = (1.0, untimed[0].s_m, top, 0);
        for (i, (&x, &vi)) in self.x.iter().zip(v).enumerate() {
            let planned = x.sqrt();
            if planned > 0.1 * top {
                let kept = (vi / planned).min(1.0);
                if kept < least.0 {
                    least = (kept, untimed[geo.idx[i]].s_m, vi * geo.stretch, i);
                }
            }
        }
        least
    }
}

/// A sample's largest share of a joint's velocity limit and of its
/// acceleration limit, each with the joint's index.
type SampleShare = ((f64, usize), (f64, usize));

/// At every sample of the postures `q`, every `dt`, the largest share of a
/// joint's velocity limit (the step to the next sample) and of its
/// acceleration limit, each with its joint: by finite differences, at rest
/// before the first and after the last.
fn shares(q: &[Vec<f64>], dt: f64, joints: &[JointLimit]) -> Vec<SampleShare> {
    let n = q.len();
    let at = |k: isize| &q[k.clamp(0, n as isize - 1) as usize];
    (0..n as isize)
        .map(|k| {
            let (mut v, mut a) = ((0.0, 0), (0.0, 0));
            for (j, limit) in joints.iter().enumerate() {
                let vj = (at(k + 1)[j] - at(k)[j]).abs() / dt / limit.max_velocity_rad_s;
                let aj = (at(k + 1)[j] - 2.0 * at(k)[j] + at(k - 1)[j]).abs()
                    / (dt * dt)
                    / limit.max_acceleration_rad_s2;
                if vj > v.0 {
                    v = (vj, j);
                }
                if aj > a.0 {
                    a = (aj, j);
                }
            }
            (v, a)
        })
        .collect()
}

/// The largest share of each limit over the samples, where and which joint.
struct Peaks {
    velocity: Peak,
    acceleration: Peak,
}

#[derive(Clone, Copy)]
struct Peak {
    share: f64,
    joint: usize,
    sample: usize,
}

impl Peaks {
    fn of(shares: &[SampleShare]) -> Self {
        let mut velocity = Peak {
            share: 0.0,
            joint: 0,
            sample: 0,
        };
        let mut acceleration = velocity;
        for (k, ((v, jv), (a, ja))) in shares.iter().enumerate() {
            if *v > velocity.share {
                velocity = Peak {
                    share: *v,
                    joint: *jv,
                    sample: k,
                };
            }
            if *a > acceleration.share {
                acceleration = Peak {
                    share: *a,
                    joint: *ja,
                    sample: k,
                };
            }
        }
        Self {
            velocity,
            acceleration,
        }
    }

    fn worst(&self) -> f64 {
        self.velocity.share.max(self.acceleration.share)
    }

    fn within(&self) -> bool {
        self.worst() <= 1.0
    }

    fn report(
        &self,
        samples: &[PathSample],
        bounds: &JointBounds<'_>,
        retimed: bool,
        slowest: Option<(f64, f64, f64)>,
        dt: f64,
    ) -> JointTiming {
        let (peak, limit) = if self.velocity.share >= self.acceleration.share {
            (self.velocity, "velocity")
        } else {
            (self.acceleration, "acceleration")
        };
        JointTiming {
            retimed,
            limiting_joint: bounds.joints[peak.joint].name.clone(),
            limit: limit.into(),
            at_s_m: samples.get(peak.sample).map_or(0.0, |s| s.s_m),
            peak_velocity_share: self.velocity.share,
            peak_acceleration_share: self.acceleration.share,
            least_speed_share: slowest.map(|(k, _, _)| k),
            slowest_at_s_m: slowest.map(|(_, s, _)| s),
            duration_s: samples.last().and_then(|s| s.t_s).unwrap_or(0.0),
            sample_period_s: dt,
            acceleration_source: bounds.acceleration_source.to_owned(),
            tilt: None,
        }
    }
}
