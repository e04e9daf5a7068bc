//! The time law: how fast the target robot goes along the learned path.
//!
//! Two speed laws share one geometry and one resampler:
//! - velocity and acceleration limits only: the fastest profile under both
//!   (forward and backward passes, constant acceleration between samples);
//! - with a jerk limit too: Ruckig (the `rsruckig` port) plans the path
//!   parameter between knots where the speed cap changes, time-optimally
//!   from state to state, at rest at both ends.
//!
//! The budgets are split so that every limit holds for the Cartesian motion,
//! not just along the path: with `ṡ` the speed, `κ` the curvature,
//! `a = s̈·T + ṡ²κ·N` and `j = s⃛·T + 3ṡs̈κ·N + ṡ³(κ'·N − κ²·T)`; half of
//! each budget goes along the path, half across it.

use crate::{ExportError, Limits, PathSample};
use nalgebra::Vector3;
use rsruckig::prelude::*;

/// Planned a little inside the limits, so that resampling (a spline through
/// the samples, not the polyline) cannot step past them.
const MARGIN_V: f64 = 0.999;
const MARGIN_A: f64 = 0.98;
const MARGIN_J: f64 = 0.95;
/// Samples whose speed caps lie within this ratio share one Ruckig segment.
const SEGMENT_CAP_RATIO: f64 = 0.8;

/// The longest a timed path may take (s): what a request may make the
/// export compute is bounded.
pub const MAX_DURATION_S: f64 = 3600.0;
/// The most samples a timed path may have.
pub const MAX_TIMED_SAMPLES: usize = 1_000_000;

/// Refuses a plan whose duration or sample count is past the bounds, naming
/// the limit that makes it so.
pub(crate) fn check_size(duration_s: f64, dt: f64) -> Result<(), ExportError> {
    if duration_s.is_nan() || duration_s > MAX_DURATION_S {
        return Err(ExportError::invalid(
            "max_velocity_m_s",
            format!(
                "the path would take {duration_s:.3e} s at these limits; at most {MAX_DURATION_S} s: raise max_velocity_m_s or max_acceleration_m_s2"
            ),
        ));
    }
    let samples = duration_s / dt;
    if samples > MAX_TIMED_SAMPLES as f64 {
        return Err(ExportError::invalid(
            "sample_period_s",
            format!(
                "{samples:.3e} samples of {dt} s over {duration_s:.1} s; at most {MAX_TIMED_SAMPLES}: raise sample_period_s"
            ),
        ));
    }
    Ok(())
}

/// Times the path for `limits`: at rest at both ends, the speed along the
/// path at most `max_velocity`, the acceleration (along the path, and across
/// it on curves) at most `max_acceleration`, the jerk at most `max_jerk`
/// where one is given; resampled every `sample_period`.
///
/// # Errors
/// Invalid limits, a path of fewer than two distinct points.
pub fn time_path(samples: &[PathSample], limits: &Limits) -> Result<Vec<PathSample>, ExportError> {
    plan_path(samples, limits).map(|(_, _, timed)| timed)
}

/// [`time_path`], with the geometry and the speed law it planned.
pub(crate) fn plan_path(
    samples: &[PathSample],
    limits: &Limits,
) -> Result<(Geometry, SpeedLaw, Vec<PathSample>), ExportError> {
    limits.validate()?;
    let geo = Geometry::new(samples)?;
    let dt = limits.sample_period_s;
    let vmax = MARGIN_V * limits.max_velocity_m_s;
    let plan = |amax: f64, jmax: Option<f64>| -> Result<SpeedLaw, ExportError> {
        Ok(match jmax {
            None => SpeedLaw::Accel(AccelLaw::new(&geo, vmax, amax)),
            Some(j) => SpeedLaw::Jerk(JerkLaw::new(&geo, vmax, amax, j)?),
        })
    };
    // The budgets hold by construction, but for the worst case (full
    // acceleration along the path where it curves most, …): the motion
    // usually shows room. Re-plan with the budgets grown by the room it
    // shows, and keep a plan only where it is faster and every limit holds
    // at every exported sample and at every 2 ms between (so a coarse
    // period does not hide what the robot's own interpolation will meet).
    let fine = dt.min(FINE_PERIOD_S);
    // The exported samples and what they and the fine ones show.
    let measure = |law: &SpeedLaw| {
        let timed = resample(samples, &geo, law, dt);
        let mut m = Measured::of(&timed, dt);
        if fine < dt {
            let f = Measured::of(&resample(samples, &geo, law, fine), fine);
            m = Measured {
                speed: m.speed.max(f.speed),
                acceleration: m.acceleration.max(f.acceleration),
                jerk: m.jerk.max(f.jerk),
            };
        }
        (timed, m)
    };
    let (a_limit, j_limit) = (
        MARGIN_A * limits.max_acceleration_m_s2,
        limits.max_jerk_m_s3.map(|j| MARGIN_J * j),
    );
    let (mut a_budget, mut j_budget) = (a_limit, j_limit);
    let mut best = plan(a_budget, j_budget)?;
    check_size(best.duration(), dt)?;
    let (mut timed, mut seen) = measure(&best);
    for _ in 0..REFINE_ROUNDS {
        let grow_a = (a_limit / seen.acceleration).clamp(1.0, 4.0);
        let grow_j = j_limit.map_or(1.0, |j| (j / seen.jerk).clamp(1.0, 8.0));
        if grow_a < 1.02 && grow_j < 1.02 {
            break;
        }
        let (a2, j2) = (a_budget * grow_a, j_budget.map(|j| j * grow_j));
        let Ok(candidate) = plan(a2, j2) else { break };
        let (candidate_timed, c) = measure(&candidate);
        let fits =
            c.speed <= vmax && c.acceleration <= a_limit && j_limit.is_none_or(|j| c.jerk <= j);
        if !fits || candidate.duration() >= best.duration() {
            break;
        }
        (best, timed, seen) = (candidate, candidate_timed, c);
        (a_budget, j_budget) = (a2, j2);
    }
    Ok((geo, best, timed))
}

/// The period the motion is also checked at between exported samples (s).
const FINE_PERIOD_S: f64 = 0.002;
/// Re-plans with grown budgets at most this often.
const REFINE_ROUNDS: usize = 6;

/// The largest speed, acceleration and jerk of timed samples by first,
/// second and third differences, at rest before the start and after the
/// end.
struct Measured {
    speed: f64,
    acceleration: f64,
    jerk: f64,
}

impl Measured {
    fn of(timed: &[PathSample], dt: f64) -> Self {
        let pos: Vec<Vector3<f64>> = timed.iter().map(|s| Vector3::from(s.position_m)).collect();
        let n = pos.len();
        let mut m = Self {
            speed: 0.0,
            acceleration: 1e-12,
            jerk: 1e-12,
        };
        if n < 3 {
            return m;
        }
        for w in pos.windows(2) {
            m.speed = m.speed.max((w[1] - w[0]).norm() / dt);
        }
        let mut padded = vec![pos[0]; 3];
        padded.extend_from_slice(&pos);
        padded.extend_from_slice(&[pos[n - 1]; 3]);
        for w in padded.windows(3) {
            m.acceleration = m
                .acceleration
                .max((w[2] - 2.0 * w[1] + w[0]).norm() / (dt * dt));
        }
        for w in padded.windows(4) {
            m.jerk = m
                .jerk
                .max((w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]).norm() / dt.powi(3));
        }
        m
    }
}

/// The path as the time law sees it: a natural cubic spline through the
/// samples, parameterised by chord length, so position, tangent and
/// curvature are continuous everywhere (a polyline's corners would be
/// acceleration spikes, a C¹ spline's curvature steps jerk spikes).
pub(crate) struct Geometry {
    /// The samples kept (consecutive duplicates dropped).
    pub(crate) idx: Vec<usize>,
    pts: Vec<Vector3<f64>>,
    /// Chord length at each point.
    pub(crate) arc: Vec<f64>,
    /// The spline's second derivative at each point.
    m: Vec<Vector3<f64>>,
    /// The largest `|P'|` (chord length is a little shorter than the
    /// spline's own length), which scales every speed.
    pub(crate) stretch: f64,
    /// The largest `|P''|` (about the curvature) and `|P'''|` on the
    /// segments either side of each point.
    k2: Vec<f64>,
    k3: Vec<f64>,
}

impl Geometry {
    pub(crate) fn new(samples: &[PathSample]) -> Result<Self, ExportError> {
        let mut idx = Vec::with_capacity(samples.len());
        let mut pts: Vec<Vector3<f64>> = Vec::with_capacity(samples.len());
        for (i, s) in samples.iter().enumerate() {
            let p = Vector3::from(s.position_m);
            if pts.last().is_none_or(|q| (p - q).norm() > 1e-12) {
                idx.push(i);
                pts.push(p);
            }
        }
        let n = pts.len();
        if n < 2 {
            return Err(ExportError::invalid(
                "path",
                "needs at least two distinct points",
            ));
        }
        let mut arc = vec![0.0; n];
        for i in 1..n {
            arc[i] = arc[i - 1] + (pts[i] - pts[i - 1]).norm();
        }
        if arc[n - 1] <= 1e-9 {
            return Err(ExportError::invalid("path", "has no length"));
        }
        let m = natural_spline(&pts, &arc);
        let mut geo = Self {
            idx,
            pts,
            arc,
            m,
            stretch: 1.0,
            k2: Vec::new(),
            k3: Vec::new(),
        };
        let mut stretch = 1.0f64;
        for j in 1..n {
            for w in [0.0, 0.25, 0.5, 0.75, 1.0] {
                let l = geo.arc[j - 1] + w * (geo.arc[j] - geo.arc[j - 1]);
                stretch = stretch.max(geo.derivative(j, l).norm());
            }
        }
        let seg3 = |j: usize| (geo.m[j] - geo.m[j - 1]).norm() / (geo.arc[j] - geo.arc[j - 1]);
        let third: Vec<f64> = (0..n)
            .map(|i| {
                let before = if i > 0 { seg3(i) } else { 0.0 };
                let after = if i + 1 < n { seg3(i + 1) } else { 0.0 };
                before.max(after)
            })
            .collect();
        let second: Vec<f64> = geo.m.iter().map(|m| m.norm()).collect();
        // `P''` is linear within a segment and `P'''` constant, so their
        // largest on the segments either side of a point bound them wherever
        // the speed planned at that point applies.
        geo.k2 = (0..n)
            .map(|i| {
                second[i.saturating_sub(1)..(i + 2).min(n)]
                    .iter()
                    .fold(0.0f64, |m, &v| m.max(v))
            })
            .collect();
        geo.k3 = third;
        geo.stretch = stretch;
        Ok(geo)
    }

    pub(crate) fn len(&self) -> f64 {
        self.arc[self.arc.len() - 1]
    }

    /// The speed limit and the acceleration cap `|P''|·ṡ² ≤ a/2` at every
    /// point.
    fn accel_caps(&self, vmax: f64, amax: f64) -> Vec<f64> {
        let v = vmax / self.stretch;
        self.k2
            .iter()
            .map(|&k| {
                if k > 1e-9 {
                    v.min((0.5 * amax / k).sqrt())
                } else {
                    v
                }
            })
            .collect()
    }

    /// The segment (from point `j − 1` to `j`) that holds chord length `l`,
    /// searching on from segment `from`.
    fn locate(&self, l: f64, from: usize) -> usize {
        let n = self.arc.len();
        let mut j = from.max(1);
        while j < n - 1 && self.arc[j] < l {
            j += 1;
        }
        j
    }

    /// The spline at chord length `l` in segment `j`.
    fn point(&self, j: usize, l: f64) -> Vector3<f64> {
        let h = self.arc[j] - self.arc[j - 1];
        let (a, b) = (self.arc[j] - l, l - self.arc[j - 1]);
        let (m0, m1) = (self.m[j - 1], self.m[j]);
        m0 * (a * a * a / (6.0 * h))
            + m1 * (b * b * b / (6.0 * h))
            + (self.pts[j - 1] / h - m0 * (h / 6.0)) * a
            + (self.pts[j] / h - m1 * (h / 6.0)) * b
    }

    /// `P'` at chord length `l` in segment `j`.
    fn derivative(&self, j: usize, l: f64) -> Vector3<f64> {
        let h = self.arc[j] - self.arc[j - 1];
        let (a, b) = (self.arc[j] - l, l - self.arc[j - 1]);
        let (m0, m1) = (self.m[j - 1], self.m[j]);
        m1 * (b * b / (2.0 * h)) - m0 * (a * a / (2.0 * h)) + (self.pts[j] - self.pts[j - 1]) / h
            - (m1 - m0) * (h / 6.0)
    }
}

/// Second derivatives of the natural cubic spline through `pts` at chord
/// lengths `arc`: zero at both ends, the tridiagonal system solved by the
/// Thomas algorithm. `T`: a point (`Vector3`) or one coordinate (`f64`).
pub(crate) fn natural_spline<T>(pts: &[T], arc: &[f64]) -> Vec<T>
where
    T: Copy
        + std::ops::Add<Output = T>
        + std::ops::Sub<Output = T>
        + std::ops::Mul<f64, Output = T>
        + std::ops::Div<f64, Output = T>
        + std::ops::SubAssign,
{
    let n = pts.len();
    let zero = |p: T| p * 0.0;
    let Some(&first) = pts.first() else {
        return Vec::new();
    };
    let mut m = vec![zero(first); n];
    if n < 3 {
        return m;
    }
    let h = |i: usize| arc[i] - arc[i - 1];
    let mut diag = vec![0.0; n];
    let mut rhs = vec![zero(first); n];
    for i in 1..n - 1 {
        let (h0, h1) = (h(i), h(i + 1));
        diag[i] = 2.0 * (h0 + h1);
        rhs[i] = ((pts[i + 1] - pts[i]) / h1 - (pts[i] - pts[i - 1]) / h0) * 6.0;
        if i > 1 {
            let w = h0 / diag[i - 1];
            diag[i] -= w * h0;
            let prev = rhs[i - 1];
            rhs[i] -= prev * w;
        }
    }
    for i in (1..n - 1).rev() {
        let next = if i + 1 < n - 1 {
            m[i + 1] * h(i + 1)
        } else {
            zero(first)
        };
        m[i] = (rhs[i] - next) / diag[i];
    }
    m
}

pub(crate) enum SpeedLaw {
    Accel(AccelLaw),
    Jerk(JerkLaw),
}

impl SpeedLaw {
    pub(crate) fn duration(&self) -> f64 {
        match self {
            Self::Accel(l) => l.t[l.t.len() - 1],
            Self::Jerk(l) => l.starts.last().copied().unwrap_or(0.0),
        }
    }

    /// Arc length and speed at time `t`.
    pub(crate) fn at(&self, t: f64) -> (f64, f64) {
        match self {
            Self::Accel(l) => l.at(t),
            Self::Jerk(l) => l.at(t),
        }
    }
}

/// The fastest profile under v and a: constant acceleration between the
/// geometric samples.
pub(crate) struct AccelLaw {
    arc: Vec<f64>,
    v: Vec<f64>,
    t: Vec<f64>,
}

impl AccelLaw {
    fn new(geo: &Geometry, vmax: f64, amax: f64) -> Self {
        let arc = geo.arc.clone();
        let n = arc.len();
        let along = 0.5 * amax / geo.stretch;
        let mut v = geo.accel_caps(vmax, amax);
        v[0] = 0.0;
        v[n - 1] = 0.0;
        for i in 1..n {
            let ds = arc[i] - arc[i - 1];
            v[i] = v[i].min((v[i - 1] * v[i - 1] + 2.0 * along * ds).sqrt());
        }
        for i in (0..n - 1).rev() {
            let ds = arc[i + 1] - arc[i];
            v[i] = v[i].min((v[i + 1] * v[i + 1] + 2.0 * along * ds).sqrt());
        }
        Self::from_speeds(arc, v)
    }

    /// The law with speed `v[i]` at chord length `arc[i]`, the acceleration
    /// constant between.
    pub(crate) fn from_speeds(arc: Vec<f64>, v: Vec<f64>) -> Self {
        let n = arc.len();
        let mut t = vec![0.0; n];
        for i in 1..n {
            let vm = v[i] + v[i - 1];
            t[i] = t[i - 1]
                + if vm > 1e-12 {
                    2.0 * (arc[i] - arc[i - 1]) / vm
                } else {
                    0.0
                };
        }
        Self { arc, v, t }
    }

    fn at(&self, tk: f64) -> (f64, f64) {
        let n = self.t.len();
        let j = self.t[1..n - 1].partition_point(|&t| t < tk) + 1;
        let (t0, h) = (self.t[j - 1], self.t[j] - self.t[j - 1]);
        let tau = if h > 0.0 {
            (tk - t0).clamp(0.0, h)
        } else {
            0.0
        };
        let acc = if h > 0.0 {
            (self.v[j] - self.v[j - 1]) / h
        } else {
            0.0
        };
        let l = self.arc[j - 1] + self.v[j - 1] * tau + 0.5 * acc * tau * tau;
        (l.min(self.arc[j]), self.v[j - 1] + acc * tau)
    }
}

/// Ruckig segments between knots, at zero acceleration at every knot.
pub(crate) struct JerkLaw {
    /// Arc length at each knot.
    knots: Vec<f64>,
    /// Time at each knot.
    starts: Vec<f64>,
    segments: Vec<Trajectory<1>>,
}

impl JerkLaw {
    fn new(geo: &Geometry, vmax: f64, amax: f64, jmax: f64) -> Result<Self, ExportError> {
        let caps = jerk_caps(geo, &geo.accel_caps(vmax, amax), amax, jmax);
        // Knots where the cap leaves the band of the current segment.
        let mut knot_idx = vec![0usize];
        let mut seg_max: Vec<f64> = Vec::new();
        let (mut lo, mut hi) = (caps[0], caps[0]);
        for (i, &c) in caps.iter().enumerate().skip(1) {
            let (lo2, hi2) = (lo.min(c), hi.max(c));
            if lo2 < SEGMENT_CAP_RATIO * hi2 && i - knot_idx[knot_idx.len() - 1] > 1 {
                seg_max.push(lo);
                knot_idx.push(i - 1);
                (lo, hi) = (c.min(caps[i - 1]), c.max(caps[i - 1]));
            } else {
                (lo, hi) = (lo2, hi2);
            }
        }
        seg_max.push(lo);
        knot_idx.push(caps.len() - 1);
        let knots: Vec<f64> = knot_idx.iter().map(|&i| geo.arc[i]).collect();
        let k = knots.len();
        // What the curves of each segment leave of the budgets for the
        // motion along the path (at least half of each, by the caps).
        let (mut a_along, mut j_along) = (Vec::with_capacity(k - 1), Vec::with_capacity(k - 1));
        for (i, &v) in seg_max.iter().enumerate() {
            let span = knot_idx[i]..=knot_idx[i + 1];
            let k2 = geo.k2[span.clone()].iter().fold(0.0f64, |m, &x| m.max(x));
            let k3 = geo.k3[span].iter().fold(0.0f64, |m, &x| m.max(x));
            // Along: what the curve's `|P''|ṡ²` leaves of a, less where
            // `3|P''|ṡs̈` would take more than half of j.
            let mut a = amax - k2 * v * v;
            if 3.0 * v * a * k2 + v * v * v * k3 > 0.5 * jmax {
                a = a.min((0.5 * jmax - v * v * v * k3) / (3.0 * v * k2));
            }
            let j = jmax - (3.0 * v * a * k2 + v * v * v * k3);
            a_along.push(a / geo.stretch);
            j_along.push(j / geo.stretch);
        }
        // Speeds at the knots: at rest at the ends, each neighbour pair
        // reachable within its distance (forward and backward passes).
        let mut u = vec![0.0; k];
        for i in 1..k - 1 {
            u[i] = seg_max[i - 1].min(seg_max[i]);
        }
        for i in 1..k {
            let d = knots[i] - knots[i - 1];
            u[i] = u[i].min(reachable(u[i - 1], d, a_along[i - 1], j_along[i - 1]));
        }
        for i in (0..k - 1).rev() {
            let d = knots[i + 1] - knots[i];
            u[i] = u[i].min(reachable(u[i + 1], d, a_along[i], j_along[i]));
        }
        let mut otg = Ruckig::<1, ThrowErrorHandler>::new(None, 0.001);
        let mut starts = vec![0.0];
        let mut segments = Vec::with_capacity(k - 1);
        for i in 0..k - 1 {
            let mut input = InputParameter::new(None);
            input.current_velocity[0] = u[i];
            input.target_position[0] = knots[i + 1] - knots[i];
            input.target_velocity[0] = u[i + 1];
            input.max_velocity[0] = seg_max[i].max(u[i]).max(u[i + 1]);
            input.max_acceleration[0] = a_along[i];
            input.max_jerk[0] = j_along[i];
            input.min_velocity = Some(daov_stack![0.0]);
            let mut traj = Trajectory::new(None);
            otg.calculate(&input, &mut traj).map_err(|e| {
                ExportError::invalid(
                    "max_jerk_m_s3",
                    format!("no jerk-limited profile from s = {:.4} m: {e}", knots[i]),
                )
            })?;
            starts.push(starts[i] + traj.get_duration());
            segments.push(traj);
        }
        Ok(Self {
            knots,
            starts,
            segments,
        })
    }

    fn at(&self, t: f64) -> (f64, f64) {
        let k = self.segments.len();
        let i = self.starts[1..k].partition_point(|&s| s <= t);
        let mut pos = daov_stack![0.0];
        let mut vel = daov_stack![0.0];
        self.segments[i].at_time(
            (t - self.starts[i]).max(0.0),
            &mut Some(&mut pos),
            &mut Some(&mut vel),
            &mut None,
            &mut None,
            &mut None,
        );
        let d = self.knots[i + 1] - self.knots[i];
        (self.knots[i] + pos[0].clamp(0.0, d), vel[0].max(0.0))
    }
}

/// The jerk across the path, `|P'''|·ṡ³ + 3|P''|·ṡ·|s̈|`, kept to half of
/// j with `|s̈|` at least a tenth of a (a quarter of j for each term),
/// capped on top of `caps`.
fn jerk_caps(geo: &Geometry, caps: &[f64], amax: f64, jmax: f64) -> Vec<f64> {
    caps.iter()
        .enumerate()
        .map(|(i, &cap)| {
            let (k2, k3) = (geo.k2[i], geo.k3[i]);
            let fits = |v: f64| 0.3 * amax * v * k2 <= 0.25 * jmax && v * v * v * k3 <= 0.25 * jmax;
            if fits(cap) {
                return cap;
            }
            let (mut lo, mut hi) = (0.0, cap);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if fits(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        })
        .collect()
}

/// The distance to go from `v0` to `v1` with acceleration at most `a` and
/// jerk at most `j`, at zero acceleration at both ends (the profile is
/// point-symmetric, so the distance is the mean speed times the time).
fn change_distance(v0: f64, v1: f64, a: f64, j: f64) -> f64 {
    let dv = (v1 - v0).abs();
    let time = if dv >= a * a / j {
        dv / a + a / j
    } else {
        2.0 * (dv / j).sqrt()
    };
    0.5 * (v0 + v1) * time
}

/// The highest speed reachable from `v0` within distance `d`, a little
/// inside so that Ruckig finds the profile feasible.
fn reachable(v0: f64, d: f64, a: f64, j: f64) -> f64 {
    let mut hi = v0 + 1.0;
    while change_distance(v0, hi, a, j) < d {
        hi = v0 + 2.0 * (hi - v0);
    }
    let mut lo = v0;
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if change_distance(v0, mid, a, j) <= d {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    v0 + 0.995 * (lo - v0)
}

/// The samples every `dt`; the first at or after the motion's end is the
/// end point at rest, so every step is one period.
pub(crate) fn resample(
    samples: &[PathSample],
    geo: &Geometry,
    law: &SpeedLaw,
    dt: f64,
) -> Vec<PathSample> {
    let end = law.duration();
    let steps = (end / dt).ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(steps + 1);
    let mut j = 1;
    for k in 0..=steps {
        let tk = k as f64 * dt;
        let (l, speed) = if tk >= end {
            (geo.len(), 0.0)
        } else {
            law.at(tk)
        };
        j = geo.locate(l, j);
        let p = geo.point(j, l);
        let w = ((l - geo.arc[j - 1]) / (geo.arc[j] - geo.arc[j - 1])).clamp(0.0, 1.0);
        let (s0, s1) = (samples[geo.idx[j - 1]].s_m, samples[geo.idx[j]].s_m);
        out.push(PathSample {
            s_m: s0 + (s1 - s0) * w,
            position_m: [p.x, p.y, p.z],
            t_s: Some(tk),
            speed_m_s: Some(speed * geo.derivative(j, l).norm()),
        });
        if tk >= end {
            break;
        }
    }
    out
}
