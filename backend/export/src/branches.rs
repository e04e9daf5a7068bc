//! A branch sequence over a whole path for an arm with closed-form inverse
//! kinematics: at every sample its solutions (one per branch), and the
//! sequence that stays within the joint limits with no flip — a shortest
//! path over the samples' solutions, starting on the branch nearest where
//! the arm is (or its ready posture) — refused only where no sequence
//! exists, saying what became of each branch.

use std::f64::consts::PI;

use crate::ur::wrap;

/// The largest joint step between neighbouring samples that is not a flip
/// to another branch (rad).
pub const FLIP_RAD: f64 = 0.25;

/// A joint as the sequence holds it: its range (kept inside by the
/// solver's margin) and whether it turns more than a full turn (then an
/// angle and the same angle a turn away are one posture, unwrapped along
/// the path).
#[derive(Debug, Clone)]
pub struct JointRange {
    pub name: String,
    pub lo: f64,
    pub hi: f64,
}

impl JointRange {
    fn wide(&self) -> bool {
        self.hi - self.lo >= 2.0 * PI
    }

    /// `v` (in (−π, π]) as this joint holds it: itself where the joint is
    /// wide, else the one angle a whole number of turns away within the
    /// range, if any.
    pub fn held(&self, v: f64) -> Option<f64> {
        if self.wide() {
            return Some(v);
        }
        [v, v - 2.0 * PI, v + 2.0 * PI]
            .into_iter()
            .find(|x| (self.lo..=self.hi).contains(x))
    }

    fn step(&self, a: f64, b: f64) -> f64 {
        if self.wide() {
            wrap(b - a).abs()
        } else {
            (b - a).abs()
        }
    }
}

/// The names of the UR family's eight branches, by label.
pub fn ur_branch(label: u8) -> String {
    format!(
        "shoulder {}, wrist {}, elbow {}",
        if label & 4 == 0 { "left" } else { "right" },
        if label & 2 == 0 { "up" } else { "down" },
        if label & 1 == 0 { "up" } else { "down" }
    )
}

/// An arm's branches: how many labels, and each one's name.
pub struct Branches<'a> {
    pub count: u8,
    pub name: &'a dyn Fn(u8) -> String,
}

/// The names of the Panda's four branches (for one seventh joint), by
/// label.
pub fn panda_branch(label: u8) -> String {
    format!(
        "joint 6's {} solution, shoulder {}",
        if label & 2 == 0 { "first" } else { "second" },
        if label & 1 == 0 {
            "forward"
        } else {
            "turned over"
        }
    )
}

/// Why a sequence could not be made: what became of each branch, and the
/// samples (by index) no branch reaches within the limits.
#[derive(Debug, Clone)]
pub struct NoSequence {
    pub branches: Vec<String>,
    pub unreachable: Vec<usize>,
    /// The first sample where every sequence so far had to stop.
    pub stuck_at: usize,
}

/// The sequence over `solutions` (per sample, each solution with its
/// branch label) within `joints`, beginning nearest `reference`: the
/// joint angles per sample, the wide joints unwrapped and put a whole
/// number of turns where they stay within their ranges.
///
/// # Errors
/// No sequence: per branch, where it fails and why; `s` names each sample.
pub fn sequence<const N: usize>(
    solutions: &[Vec<(u8, [f64; N])>],
    joints: &[JointRange],
    reference: &[f64],
    branches: &Branches<'_>,
    s: &dyn Fn(usize) -> f64,
) -> Result<Vec<Vec<f64>>, NoSequence> {
    // The candidates: solutions every joint can hold.
    let held: Vec<Vec<(u8, [f64; N])>> = solutions
        .iter()
        .map(|sols| {
            sols.iter()
                .filter_map(|(label, q)| {
                    let mut h = [0.0; N];
                    for (j, r) in joints.iter().enumerate() {
                        h[j] = r.held(q[j])?;
                    }
                    Some((*label, h))
                })
                .collect()
        })
        .collect();
    let step = |a: &[f64; N], b: &[f64; N]| {
        joints
            .iter()
            .enumerate()
            .map(|(j, r)| r.step(a[j], b[j]))
            .fold(0.0f64, f64::max)
    };
    let n = held.len();
    // cost[i][c]: the least summed step to candidate c of sample i; from:
    // the candidate before it.
    let mut cost: Vec<Vec<f64>> = Vec::with_capacity(n);
    let mut from: Vec<Vec<usize>> = Vec::with_capacity(n);
    let start: Vec<f64> = held.first().map_or_else(Vec::new, |c| {
        c.iter()
            .map(|(_, q)| {
                joints
                    .iter()
                    .enumerate()
                    .map(|(j, r)| r.step(reference[j], q[j]))
                    .sum::<f64>()
            })
            .collect()
    });
    cost.push(start);
    from.push(vec![0; held.first().map_or(0, Vec::len)]);
    for i in 1..n {
        let mut c_i = vec![f64::INFINITY; held[i].len()];
        let mut f_i = vec![0; held[i].len()];
        for (c, (_, q)) in held[i].iter().enumerate() {
            for (p, (_, prev)) in held[i - 1].iter().enumerate() {
                let d = step(prev, q);
                if d <= FLIP_RAD && cost[i - 1][p] + d < c_i[c] {
                    (c_i[c], f_i[c]) = (cost[i - 1][p] + d, p);
                }
            }
        }
        if c_i.iter().all(|c| c.is_infinite()) {
            return Err(diagnose(solutions, &held, joints, branches, s, i));
        }
        cost.push(c_i);
        from.push(f_i);
    }
    if n == 0 || held[0].is_empty() {
        return Err(diagnose(solutions, &held, joints, branches, s, 0));
    }
    // Back from the cheapest end.
    let mut c = (0..cost[n - 1].len())
        .min_by(|&a, &b| cost[n - 1][a].total_cmp(&cost[n - 1][b]))
        .unwrap_or(0);
    let mut picked = vec![[0.0; N]; n];
    for i in (0..n).rev() {
        picked[i] = held[i][c].1;
        c = from[i][c];
    }
    unwrap_within(&mut picked, joints, reference).map_err(|joint| NoSequence {
        branches: vec![format!(
            "{joint} turns through more than its range along the path"
        )],
        unreachable: Vec::new(),
        stuck_at: 0,
    })?;
    Ok(picked.iter().map(|q| q.to_vec()).collect())
}

/// Unwraps the wide joints along the path and puts each a whole number of
/// turns where all its samples are within its range, the first nearest
/// `reference`.
///
/// # Errors
/// The name of a joint no number of turns puts within its range.
fn unwrap_within<const N: usize>(
    q: &mut [[f64; N]],
    joints: &[JointRange],
    reference: &[f64],
) -> Result<(), String> {
    for (j, r) in joints.iter().enumerate() {
        if !r.wide() {
            continue;
        }
        for i in 1..q.len() {
            q[i][j] = q[i - 1][j] + wrap(q[i][j] - q[i - 1][j]);
        }
        let (lo, hi) = q
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p[j]), b.max(p[j]))
            });
        let best = (-3..=3)
            .map(|k| f64::from(k) * 2.0 * PI)
            .filter(|t| lo + t >= r.lo && hi + t <= r.hi)
            .min_by(|a, b| {
                ((q[0][j] + a) - reference[j])
                    .abs()
                    .total_cmp(&((q[0][j] + b) - reference[j]).abs())
            })
            .ok_or_else(|| r.name.clone())?;
        for p in q.iter_mut() {
            p[j] += best;
        }
    }
    Ok(())
}

/// What became of each branch followed on its own from the first sample:
/// where it leaves the arm's reach, passes a limit or flips.
fn diagnose<const N: usize>(
    solutions: &[Vec<(u8, [f64; N])>],
    held: &[Vec<(u8, [f64; N])>],
    joints: &[JointRange],
    names: &Branches<'_>,
    s: &dyn Fn(usize) -> f64,
    stuck_at: usize,
) -> NoSequence {
    let unreachable: Vec<usize> = (0..held.len()).filter(|&i| held[i].is_empty()).collect();
    let mut branches = Vec::new();
    for label in 0..names.count {
        let mut prev: Option<[f64; N]> = None;
        let mut why = None;
        for (i, sols) in solutions.iter().enumerate() {
            let Some((_, q)) = sols.iter().find(|(l, _)| *l == label) else {
                why = Some(format!("out of reach at s = {:.4} m", s(i)));
                break;
            };
            if let Some((j, r)) = joints
                .iter()
                .enumerate()
                .find(|(j, r)| r.held(q[*j]).is_none())
            {
                why = Some(format!(
                    "{} would need {:.4} rad at s = {:.4} m, outside {:.4}…{:.4}",
                    r.name,
                    q[j],
                    s(i),
                    r.lo,
                    r.hi
                ));
                break;
            }
            let h: [f64; N] = std::array::from_fn(|j| joints[j].held(q[j]).unwrap_or(q[j]));
            if let Some(p) = prev
                && let Some((j, r)) = joints
                    .iter()
                    .enumerate()
                    .find(|(j, r)| r.step(p[*j], h[*j]) > FLIP_RAD)
            {
                why = Some(format!(
                    "{} would flip by {:.3} rad at s = {:.4} m",
                    r.name,
                    r.step(p[j], h[j]),
                    s(i)
                ));
                break;
            }
            prev = Some(h);
        }
        branches.push(format!(
            "{}: {}",
            (names.name)(label),
            why.unwrap_or_else(|| "follows the path".into())
        ));
    }
    NoSequence {
        branches,
        unreachable,
        stuck_at,
    }
}
