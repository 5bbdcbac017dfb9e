//! Where the probe's stylus dips into the mouth, and in what order: first the deepest
//! point of the estimated outline, then the point that would enter for the most hole
//! offsets still possible; after each dip that lands on the face, the offsets it would
//! have entered for are ruled out (the hole is not there).
//! Deepest-first alone left every one of the L's 16 dips on the face for a 4.9 mm, 2.5 mm
//! offset (seed 1, trials 10 and 21): the deep points crowd the arms' junction, which
//! that offset moves away.
//!
//! "Would enter" is the stylus's section below the face (the same [`MouthModel`]
//! section the fit uses) inside the offset hole outline by [`CLEARANCE_MM`] at every
//! section vertex, read from a signed distance field of the outline: exact for the
//! vertices, so a wall corner poking between two of them is missed; the dip itself
//! then finds out.

use nalgebra::Isometry3;

use super::mouth::MouthModel;
use crate::part::profile::segment_distance;
use crate::part::profile::{Point2, bounds, contains};

/// A dipped stylus counts as in when every vertex of its section clears the walls by
/// this much, mm: more than a fifth of the arm-to-stylus play of the narrowest part (the
/// L's), so that a planned dip does not graze.
const CLEARANCE_MM: f64 = 0.3;
/// Candidate dip points: a grid this fine (mm) over the outline grown by the box, kept
/// where the dip would enter for some offset (for a large offset the right dip is near
/// the estimated walls, or outside them).
const GRID_MM: f64 = 1.0;
/// Hole offsets considered: x-y steps (mm) and yaws per side of zero across the box.
const OFFSET_STEP_MM: f64 = 0.5;
const YAWS_PER_SIDE: f64 = 4.0;
/// The distance field's cell, mm.
const CELL_MM: f64 = 0.1;

/// Signed distance to a polygon's boundary (positive inside), sampled on a grid.
#[derive(Debug, Clone)]
struct DistanceField {
    origin: [f64; 2],
    size: [usize; 2],
    values: Vec<f32>,
}

impl DistanceField {
    fn new(outline: &[Point2]) -> Self {
        let (lo, hi) = bounds(outline);
        let origin = [lo[0] - 1.0, lo[1] - 1.0];
        let size = [
            ((hi[0] - lo[0] + 2.0) / CELL_MM).ceil() as usize + 1,
            ((hi[1] - lo[1] + 2.0) / CELL_MM).ceil() as usize + 1,
        ];
        let n = outline.len();
        let mut values = Vec::with_capacity(size[0] * size[1]);
        for j in 0..size[1] {
            for i in 0..size[0] {
                let p = [
                    origin[0] + i as f64 * CELL_MM,
                    origin[1] + j as f64 * CELL_MM,
                ];
                let d = (0..n)
                    .map(|k| segment_distance(outline[k], outline[(k + 1) % n], p))
                    .fold(f64::INFINITY, f64::min);
                values.push(if contains(outline, p) { d } else { -d } as f32);
            }
        }
        Self {
            origin,
            size,
            values,
        }
    }

    /// At the nearest sample; outside the grid, outside the polygon.
    fn at(&self, p: Point2) -> f64 {
        let i = ((p[0] - self.origin[0]) / CELL_MM).round();
        let j = ((p[1] - self.origin[1]) / CELL_MM).round();
        if i < 0.0 || j < 0.0 || i as usize >= self.size[0] || j as usize >= self.size[1] {
            return f64::NEG_INFINITY;
        }
        f64::from(self.values[j as usize * self.size[0] + i as usize])
    }
}

/// The dip points still to try and the hole offsets still possible.
#[derive(Debug, Clone)]
pub struct DipPlanner {
    outline: Vec<Point2>,
    /// Grid points with a non-empty stylus section, deepest in the estimated outline
    /// first, and those sections' vertices.
    candidates: Vec<[f64; 2]>,
    sections: Vec<Vec<Point2>>,
    /// The offsets as (x, y, sin yaw, cos yaw); index `zero` is the estimate right.
    offsets: Vec<(f64, f64, f64, f64)>,
    zero: usize,
    /// Whether the deepest point's dip enters with the estimate right (exact).
    deepest_enters: bool,
    /// `enters[c][o]`: candidate c's dip would enter with the hole at offset o; built
    /// when first needed (about a second for the gear; a first dip that enters, the
    /// common case, needs none of it).
    enters: Vec<Vec<bool>>,
    possible: Vec<bool>,
    tried: Vec<bool>,
}

impl DipPlanner {
    /// Candidates on a grid over the estimated outline grown by `box_`; offsets over
    /// `box_` (x mm, y mm, yaw deg of the true hole in the estimate's face frame);
    /// `stylus_in_face(p)` is the peg pose (face frame, mm) whose stylus is dipped at `p`.
    pub fn new(
        model: &MouthModel,
        outline: &[Point2],
        stylus_in_face: &dyn Fn([f64; 2]) -> Isometry3<f64>,
        box_: [f64; 3],
    ) -> Self {
        let steps = |half: f64, step: f64| -> Vec<f64> {
            let n = (half / step).floor() as i32;
            (-n..=n).map(|k| f64::from(k) * step).collect()
        };
        let mut offsets = Vec::new();
        for &yaw in &steps(box_[2], (box_[2] / YAWS_PER_SIDE).max(1e-9)) {
            let (s, c) = yaw.to_radians().sin_cos();
            for &x in &steps(box_[0], OFFSET_STEP_MM) {
                for &y in &steps(box_[1], OFFSET_STEP_MM) {
                    offsets.push((x, y, s, c));
                }
            }
        }
        let zero = offsets
            .iter()
            .position(|&(x, y, s, _)| x == 0.0 && y == 0.0 && s == 0.0)
            .unwrap_or(0);
        let n = outline.len();
        let depth = |p: Point2| {
            let d = (0..n)
                .map(|k| segment_distance(outline[k], outline[(k + 1) % n], p))
                .fold(f64::INFINITY, f64::min);
            if contains(outline, p) { d } else { -d }
        };
        let (lo, hi) = bounds(outline);
        let mut grid = Vec::new();
        let mut x = ((lo[0] - box_[0]) / GRID_MM).ceil() * GRID_MM;
        while x <= hi[0] + box_[0] {
            let mut y = ((lo[1] - box_[1]) / GRID_MM).ceil() * GRID_MM;
            while y <= hi[1] + box_[1] {
                grid.push((depth([x, y]), [x, y]));
                y += GRID_MM;
            }
            x += GRID_MM;
        }
        grid.sort_by(|a, b| {
            b.0.total_cmp(&a.0)
                .then(a.1[0].total_cmp(&b.1[0]))
                .then(a.1[1].total_cmp(&b.1[1]))
        });
        let (mut candidates, mut sections) = (Vec::new(), Vec::new());
        let mut deepest_enters = false;
        for (_, p) in grid {
            let section = model.section(&stylus_in_face(p));
            if section.is_empty() {
                continue;
            }
            if candidates.is_empty() {
                deepest_enters = model.clearance(&section, &[0.0; 3]) >= CLEARANCE_MM;
            }
            candidates.push(p);
            sections.push(section.vertices());
        }
        Self {
            outline: outline.to_vec(),
            tried: vec![false; candidates.len()],
            possible: vec![true; offsets.len()],
            candidates,
            sections,
            offsets,
            zero,
            deepest_enters,
            enters: Vec::new(),
        }
    }

    fn ensure_enters(&mut self) {
        if !self.enters.is_empty() {
            return;
        }
        let field = DistanceField::new(&self.outline);
        self.enters = self
            .sections
            .iter()
            .map(|vertices| {
                self.offsets
                    .iter()
                    .map(|&(tx, ty, s, c)| {
                        // The hole frame from the estimate's: p_hole = R(-yaw) (p - t).
                        vertices.iter().all(|v| {
                            let (dx, dy) = (v[0] - tx, v[1] - ty);
                            field.at([c * dx + s * dy, -s * dx + c * dy]) >= CLEARANCE_MM
                        })
                    })
                    .collect()
            })
            .collect();
    }

    /// First a point that enters if the estimate is right: the deepest inside the
    /// estimated outline when it does (what the search did before the planner), else the
    /// one of those that also enters for the most other offsets. Then the untried point
    /// that would enter for the most offsets still possible (ties: the deeper, then lower
    /// x, y).
    pub fn next_dip(&mut self) -> Option<[f64; 2]> {
        let first = !self.tried.iter().any(|t| *t);
        if first && self.deepest_enters {
            self.tried[0] = true;
            return Some(self.candidates[0]);
        }
        self.ensure_enters();
        let zero = self.zero;
        let at_zero = |k: usize| self.enters[k][zero];
        let any_at_zero = first && (0..self.candidates.len()).any(at_zero);
        let gain = |k: usize| {
            self.enters[k]
                .iter()
                .zip(&self.possible)
                .filter(|(e, p)| **e && **p)
                .count()
        };
        let best = (0..self.candidates.len())
            .filter(|&k| !self.tried[k] && (!any_at_zero || at_zero(k)))
            .map(|k| (k, gain(k)))
            .fold(None, |best: Option<(usize, usize)>, (k, g)| match best {
                Some((_, bg)) if bg >= g => best,
                _ => Some((k, g)),
            })?;
        self.tried[best.0] = true;
        Some(self.candidates[best.0])
    }

    /// The dip at `point` landed on the face: the hole is at none of the offsets for
    /// which it would have entered.
    pub fn landed_on_face(&mut self, point: [f64; 2]) {
        self.ensure_enters();
        if let Some(k) = self.candidates.iter().position(|c| *c == point) {
            for (possible, enters) in self.possible.iter_mut().zip(&self.enters[k]) {
                *possible &= !*enters;
            }
        }
    }

    /// Back to before the first dip (what is built is kept).
    pub fn restart(&mut self) {
        self.possible.iter_mut().for_each(|p| *p = true);
        self.tried.iter_mut().for_each(|t| *t = false);
    }

    /// Offsets not yet ruled out, of all considered.
    pub fn possible_share(&self) -> f64 {
        self.possible.iter().filter(|p| **p).count() as f64 / self.possible.len().max(1) as f64
    }
}
