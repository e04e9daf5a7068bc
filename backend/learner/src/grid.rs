//! The spatial grid that a learned profile lives on, and the profile itself.
//!
//! Nodes sit at `s_i = i·Δs` for `i = 0 … n−1`, the last one at `L` (the last
//! cell may be shorter). Values between nodes are linear interpolations; a
//! read outside `[0, L]` is clamped to the nearest end.

use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, positive};

/// The most nodes a grid may have (10 million: 10 km at 1 mm).
pub const MAX_NODES: usize = 10_000_000;

/// A uniform grid over `[0, length]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// `L`: the extent of the indexed coordinate (metres along the path, or
    /// seconds for a time-indexed learner).
    pub length: f64,
    /// `Δs`: the distance between neighbouring nodes.
    pub cell: f64,
}

impl Grid {
    /// A validated grid.
    ///
    /// # Errors
    /// `length` or `cell` not finite or not positive, `cell > length`, or more
    /// than [`MAX_NODES`] nodes.
    pub fn new(length: f64, cell: f64) -> Result<Self, LearnerError> {
        let grid = Self { length, cell };
        grid.validate("grid")?;
        Ok(grid)
    }

    /// Checks the grid, naming fields under `field`.
    ///
    /// # Errors
    /// As [`Grid::new`].
    pub fn validate(&self, field: &str) -> Result<(), LearnerError> {
        positive(&format!("{field}.length"), self.length)?;
        positive(&format!("{field}.cell"), self.cell)?;
        if self.cell > self.length {
            return Err(LearnerError::out_of_range(
                format!("{field}.cell"),
                self.cell,
                "must not exceed grid.length",
            ));
        }
        let nodes = (self.length / self.cell).ceil() + 1.0;
        if nodes > MAX_NODES as f64 {
            return Err(LearnerError::out_of_range(
                format!("{field}.cell"),
                self.cell,
                &format!("gives {nodes} nodes, at most {MAX_NODES} allowed"),
            ));
        }
        Ok(())
    }

    /// The number of nodes.
    pub fn nodes(&self) -> usize {
        // A tiny relative slack keeps L = k·Δs from getting an extra node.
        ((self.length / self.cell) * (1.0 - 1e-12)).ceil() as usize + 1
    }

    /// The coordinate of node `i`.
    #[inline]
    pub fn node_s(&self, i: usize) -> f64 {
        // Through i64 (nodes are far fewer than 2⁶³): x86-64 converts a
        // signed integer in one instruction, an unsigned one in several.
        // A plain comparison rather than `f64::min`, whose NaN handling
        // costs six instructions: neither side is ever NaN (a grid's cell
        // and length are checked finite).
        let s = (i as i64) as f64 * self.cell;
        if s < self.length { s } else { self.length }
    }

    /// The coordinate of every node.
    pub fn node_positions(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.nodes()).map(|i| self.node_s(i))
    }
}

/// Values on the nodes of a [`Grid`]. Deserialising checks the grid, the
/// number of values and that each is finite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ProfileData", into = "ProfileData")]
pub struct Profile {
    grid: Grid,
    values: Vec<f64>,
    /// `1/Δs`, so that a lookup multiplies instead of dividing.
    inv_cell: f64,
}

/// The serialised form of a [`Profile`].
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProfileData {
    grid: Grid,
    values: Vec<f64>,
}

impl TryFrom<ProfileData> for Profile {
    type Error = LearnerError;

    fn try_from(data: ProfileData) -> Result<Self, Self::Error> {
        data.grid.validate("grid")?;
        Profile::from_values(data.grid, data.values)
    }
}

impl From<Profile> for ProfileData {
    fn from(p: Profile) -> Self {
        Self {
            grid: p.grid,
            values: p.values,
        }
    }
}

/// Where an `s` falls among a grid's nodes: on one, or between node `i`
/// and the next at weight `w` (0 at `i`, 1 at `i + 1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum At {
    Node(usize),
    Between(usize, f64),
}

impl At {
    /// The value here of `values`, one per node.
    #[inline(always)]
    pub fn of(self, values: &[f64]) -> f64 {
        match self {
            Self::Node(i) => values[i],
            Self::Between(i, w) => {
                let (a, b) = (values[i], values[i + 1]);
                a + w * (b - a)
            }
        }
    }
}

impl Profile {
    /// A profile equal to `value` everywhere.
    pub fn constant(grid: Grid, value: f64) -> Self {
        Self {
            grid,
            values: vec![value; grid.nodes()],
            inv_cell: 1.0 / grid.cell,
        }
    }

    /// A profile sampled from `f` at every node.
    pub fn from_fn(grid: Grid, f: impl Fn(f64) -> f64) -> Self {
        Self {
            grid,
            values: grid.node_positions().map(f).collect(),
            inv_cell: 1.0 / grid.cell,
        }
    }

    /// A profile from explicit node values.
    ///
    /// # Errors
    /// The wrong number of values, or a non-finite one.
    pub fn from_values(grid: Grid, values: Vec<f64>) -> Result<Self, LearnerError> {
        if values.len() != grid.nodes() {
            return Err(LearnerError::invalid(
                "values",
                format!(
                    "expected {} node values, got {}",
                    grid.nodes(),
                    values.len()
                ),
            ));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(LearnerError::NotFinite {
                field: format!("values[{i}]"),
                value: values[i],
            });
        }
        Ok(Self {
            grid,
            values,
            inv_cell: 1.0 / grid.cell,
        })
    }

    /// The grid the profile lives on.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The node values.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Where `s` falls among the nodes, clamped to `[0, L]`.
    #[inline(always)]
    pub fn locate(&self, s: f64) -> At {
        let n = self.values.len();
        if n == 1 || s <= 0.0 {
            return At::Node(0);
        }
        let x = s * self.inv_cell;
        // The floor for x ≥ 0 (saturating for huge values); through i64,
        // which x86-64 converts in one instruction.
        let floor = x as i64;
        let i = floor as usize;
        if i >= n - 1 {
            return At::Node(n - 1);
        }
        let w = if i + 2 == n {
            // The last cell may be shorter.
            let s0 = floor as f64 * self.grid.cell;
            ((s - s0) / (self.grid.length - s0)).min(1.0)
        } else {
            x - floor as f64
        };
        At::Between(i, w)
    }

    /// The value at `s` by linear interpolation, clamped to `[0, L]`.
    #[inline(always)]
    pub fn at(&self, s: f64) -> f64 {
        self.locate(s).of(&self.values)
    }

    /// Copies the values of `other` (same grid) into `self` without allocating.
    pub fn copy_from(&mut self, other: &Profile) {
        self.values.copy_from_slice(&other.values);
    }

    /// Root-mean-square difference to `other` over the nodes.
    pub fn rms_difference(&self, other: &Profile) -> f64 {
        let sum: f64 = self
            .values
            .iter()
            .zip(&other.values)
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        (sum / self.values.len() as f64).sqrt()
    }

    /// The profile as a table function of `s` (one point per node), as a
    /// scenario's `initial_path_m` takes it.
    pub fn to_function(&self) -> crate::SpatialFunction {
        crate::SpatialFunction::Table {
            points: self
                .grid
                .node_positions()
                .zip(self.values.iter().copied())
                .collect(),
        }
    }

    /// Writes the straight segment from `(s0, y0)` to `(s1, y1)` into every
    /// node it crosses. The segment is half-open at its start: a node exactly
    /// at `s0` is not written (it was written by the previous segment), one
    /// exactly at `s1` is. Works in both directions. Calls `visited` with each
    /// node index written.
    #[inline]
    pub fn write_segment(
        &mut self,
        (s0, y0): (f64, f64),
        (s1, y1): (f64, f64),
        mut visited: impl FnMut(usize),
    ) {
        let nodes = self.segment_nodes(s0, s1);
        if nodes.is_empty() {
            return;
        }
        let slope = (y1 - y0) / (s1 - s0);
        for i in nodes {
            self.values[i] = y0 + slope * (self.grid.node_s(i) - s0);
            visited(i);
        }
    }

    /// The nodes [`write_segment`](Self::write_segment) writes for the
    /// segment from `s0` to `s1`: `s0 < s_i ≤ s1` forward, `s1 ≤ s_i < s0`
    /// backward.
    #[inline(always)]
    pub fn segment_nodes(&self, s0: f64, s1: f64) -> std::ops::Range<usize> {
        if s1 == s0 {
            return 0..0;
        }
        let last = self.values.len() - 1;
        let (lo, hi) = if s0 < s1 { (s0, s1) } else { (s1, s0) };
        // Fast path (most ticks): both ends strictly between the nodes of
        // one uniform cell. The cell is a guess (`s / cell` rounds); the
        // test against the nodes' own `s` is exact, so a guess off by one
        // only sends the segment to the slow path.
        let x_lo = lo * self.inv_cell;
        if (0.0..9_007_199_254_740_992.0).contains(&x_lo) {
            let cell = x_lo as i64;
            if (cell as usize) < last
                && self.grid.node_s(cell as usize) < lo
                && hi < self.grid.node_s(cell as usize + 1)
            {
                return 0..0;
            }
        }
        self.nodes_crossed(s0, s1)
    }

    /// The open interval between the two nodes around `s` (a cell), for
    /// a caller that keeps it: a segment with both ends strictly inside it
    /// crosses no node. `(NaN, NaN)` (which holds nothing) past the last
    /// node or before the first. The cell is a guess from `s / cell`; the
    /// interval is always between consecutive nodes, so a test against it
    /// is exact.
    pub fn cell_around(&self, s: f64) -> (f64, f64) {
        let x = s * self.inv_cell;
        if (0.0..9_007_199_254_740_992.0).contains(&x) {
            let cell = x as i64 as usize;
            if cell + 1 < self.values.len() {
                return (self.grid.node_s(cell), self.grid.node_s(cell + 1));
            }
        }
        (f64::NAN, f64::NAN)
    }

    /// [`segment_nodes`](Self::segment_nodes) past its fast path. The
    /// nodes inside are consecutive (the nodes' `s` never decrease): the
    /// run is found from the cells of both ends, each corrected for the
    /// rounding, not by walking the nodes between them.
    #[inline(never)]
    fn nodes_crossed(&self, s0: f64, s1: f64) -> std::ops::Range<usize> {
        let n = self.values.len();
        let forward = s0 < s1;
        let (lo, hi) = if forward { (s0, s1) } else { (s1, s0) };
        let inside = |i: usize| {
            let si = self.grid.node_s(i);
            if forward {
                si > lo && si <= hi
            } else {
                si >= lo && si < hi
            }
        };
        let cell_of = |s: f64| (floor(s * self.inv_cell).max(0.0) as i64 as usize).min(n - 1);
        let mut first = cell_of(lo);
        while !inside(first) {
            if first + 1 == n || self.grid.node_s(first) > hi {
                return 0..0;
            }
            first += 1;
        }
        // `s / cell` and `i·cell` round once each, so the guess is at most
        // a node off: two steps either way reach the end (fixed steps, not
        // a loop to the end, which the compiler unrolls into a search).
        let mut end = (cell_of(hi) + 1).max(first + 1);
        for _ in 0..2 {
            if end > first + 1 && !inside(end - 1) {
                end -= 1;
            }
        }
        for _ in 0..2 {
            if end < n && inside(end) {
                end += 1;
            }
        }
        first..end
    }

    /// Writes `y` into the node at `s` if `s` is a node (within 1e-9 of a
    /// cell). Returns the index written.
    pub fn write_if_node(&mut self, s: f64, y: f64) -> Option<usize> {
        let i = self.node_at(s)?;
        self.values[i] = y;
        Some(i)
    }

    /// The node at `s`, if `s` is one (within 1e-9 of a cell).
    pub fn node_at(&self, s: f64) -> Option<usize> {
        let i = (s / self.grid.cell).round();
        if i < 0.0 || i as usize >= self.values.len() {
            return None;
        }
        let i = i as usize;
        ((self.grid.node_s(i) - s).abs() <= 1e-9 * self.grid.cell.max(1.0)).then_some(i)
    }
}

/// `x.floor()` without a call into libm where `x` is a non-negative number
/// below 2⁵³ (there truncation is the floor, and exact): x86-64's baseline
/// has no rounding instruction, and a tick floors twice.
#[inline]
pub fn floor(x: f64) -> f64 {
    if (0.0..9_007_199_254_740_992.0).contains(&x) {
        (x as i64) as f64
    } else {
        x.floor()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(length: f64, cell: f64) -> Grid {
        Grid::new(length, cell).unwrap()
    }

    #[test]
    fn node_count_includes_both_ends_and_a_short_last_cell() {
        assert_eq!(grid(1.0, 0.25).nodes(), 5);
        assert_eq!(grid(1.0, 0.3).nodes(), 5);
        assert_eq!(grid(1.0, 0.3).node_s(4), 1.0);
        assert_eq!(grid(0.3, 0.1).nodes(), 4);
    }

    #[test]
    fn interpolation_is_exact_at_nodes_and_clamped_at_the_ends() {
        let p = Profile::from_fn(grid(1.0, 0.3), |s| 2.0 * s);
        assert_eq!(p.at(-5.0), 0.0);
        assert_eq!(p.at(0.0), 0.0);
        assert!((p.at(0.15) - 0.3).abs() < 1e-12);
        // Inside the short last cell [0.9, 1.0].
        assert!((p.at(0.95) - 1.9).abs() < 1e-12);
        assert_eq!(p.at(1.0), 2.0);
        assert_eq!(p.at(7.0), 2.0);
        assert_eq!(p.at(f64::MAX), 2.0);
    }

    #[test]
    fn segment_writes_every_crossed_node_and_skipped_ones_are_interpolated() {
        let mut p = Profile::constant(grid(1.0, 0.1), -1.0);
        let mut seen = Vec::new();
        // One big step from 0.05 to 0.45 skips nodes 0.1 … 0.4.
        p.write_segment((0.05, 0.0), (0.45, 4.0), |i| seen.push(i));
        assert_eq!(seen, vec![1, 2, 3, 4]);
        for (i, want) in [(1, 0.5), (2, 1.5), (3, 2.5), (4, 3.5)] {
            assert!((p.values()[i] - want).abs() < 1e-12, "node {i}");
        }
        // Nodes never reached keep their value.
        assert_eq!(p.values()[0], -1.0);
        assert_eq!(p.values()[5], -1.0);
    }

    #[test]
    fn backward_segment_writes_the_same_nodes() {
        let mut p = Profile::constant(grid(1.0, 0.1), 0.0);
        let mut seen = Vec::new();
        p.write_segment((0.45, 4.0), (0.05, 0.0), |i| seen.push(i));
        assert_eq!(seen, vec![1, 2, 3, 4]);
        assert!((p.values()[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn consecutive_segments_write_a_shared_node_once() {
        let mut p = Profile::constant(grid(1.0, 0.1), 0.0);
        let mut seen = Vec::new();
        p.write_segment((0.0, 0.0), (0.1, 1.0), |i| seen.push(i));
        p.write_segment((0.1, 1.0), (0.2, 2.0), |i| seen.push(i));
        assert_eq!(seen, vec![1, 2]);
    }

    /// The nodes a segment writes are exactly those its definition names
    /// (every node tested), for segments short and long, either way, on
    /// and off the nodes, past the ends, on grids with a short last cell.
    #[test]
    fn segment_nodes_are_the_nodes_inside_the_segment() {
        use proptest::prelude::*;
        let segment = (
            1.0f64..7.0,
            1e-3f64..0.2,
            -0.5f64..7.5,
            -2.0f64..2.0,
            0u8..3,
        );
        proptest!(ProptestConfig::with_cases(4000), |((length, cell, s0, ds, snap) in segment)| {
            let p = Profile::constant(grid(length, cell), 0.0);
            let g = p.grid();
            // Ends on a node (the rounding's edge cases) a third of the time.
            let on_node = |s: f64| (s / cell).round() * cell;
            let (s0, s1) = match snap {
                0 => (s0, s0 + ds),
                1 => (on_node(s0), s0 + ds),
                _ => (s0, on_node(s0 + ds)),
            };
            let want: Vec<usize> = (0..g.nodes())
                .filter(|&i| {
                    let si = g.node_s(i);
                    if s0 < s1 { si > s0 && si <= s1 } else { si >= s1 && si < s0 }
                })
                .collect();
            let got: Vec<usize> = p.segment_nodes(s0, s1).collect();
            prop_assert_eq!(got, want, "{} → {} on {} / {}", s0, s1, length, cell);
        });
    }

    #[test]
    fn grid_refuses_bad_bounds_naming_the_field() {
        assert_eq!(Grid::new(0.0, 0.1).unwrap_err().field(), "grid.length");
        assert_eq!(Grid::new(1.0, -0.1).unwrap_err().field(), "grid.cell");
        assert_eq!(Grid::new(1.0, 2.0).unwrap_err().field(), "grid.cell");
        assert_eq!(Grid::new(1e9, 1e-6).unwrap_err().field(), "grid.cell");
        assert_eq!(Grid::new(f64::NAN, 0.1).unwrap_err().field(), "grid.length");
    }
}
