//! The hole's mouth in the plane of the block's top face, for the probe search
//! ([`super::probe`]): which part of the peg is below that face at a measured pose, how
//! far it is from the mouth's walls for a given hole pose in the face, and the hole pose
//! that best explains a set of such poses, some touching the walls and some free.
//!
//! The walls are vertical prisms below the face (z = 0 in the face frame), so a peg whose
//! part below the face is shallower than the hole touches them exactly when the
//! xy-projection of that part meets the block's cross-section outside the hole outline
//! (the argument of [`crate::part::collide`]). The projection is a set of convex hulls,
//! one per peg piece, computed once per observation in the face frame; a candidate hole
//! pose `(x, y, yaw)` in the face only moves the outline. All lengths are mm.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::part::Part;
use crate::part::collide::{convex_hull, projected_section};
use crate::part::profile::{Point2, bounds, contains_over, dist};
use crate::part::solid::Prism;

/// The peg's part below the top face at one pose, projected onto the face (face frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    hulls: Vec<Vec<Point2>>,
}

impl Section {
    pub fn is_empty(&self) -> bool {
        self.hulls.is_empty()
    }

    /// Every hull's vertices (face frame, mm).
    pub fn vertices(&self) -> Vec<Point2> {
        self.hulls.iter().flatten().copied().collect()
    }
}

/// One pose of the probe, as the fit reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct MouthObservation {
    pub section: Section,
    /// Pressed against a wall (clearance zero), or moving freely (clearance at least zero).
    pub touching: bool,
}

/// A hole pose in the face frame: x, y (mm) and yaw (deg) about the face normal.
pub type FacePose = [f64; 3];

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MouthFit {
    pub hole_in_face: FacePose,
    /// Root mean square of the residuals at the fit, mm.
    pub rms_mm: f64,
    /// Candidate poses evaluated (grid and refinement).
    pub evaluations: usize,
    /// Touching observations left out as outliers, and those kept.
    pub dropped: usize,
    pub kept: usize,
    /// The best distinct other minimum and its residual (mm): when that is as small as
    /// the best's, the observations do not tell the two apart.
    pub runner_up: Option<(FacePose, f64)>,
}

impl MouthFit {
    /// Whether another pose explains the observations about as well (within `rms_mm`).
    pub fn ambiguous(&self, rms_mm: f64) -> bool {
        self.runner_up.is_some_and(|(_, rms)| rms <= rms_mm)
    }
}

#[derive(Debug, Clone)]
pub struct MouthModel {
    peg: Vec<Prism>,
    /// The hole's cross-section (hole frame, counter-clockwise) with its edges bucketed.
    edges: EdgeGrid,
    depth_mm: f64,
}

impl MouthModel {
    pub fn new(part: &Part) -> Self {
        Self {
            peg: part.peg_prisms(),
            edges: EdgeGrid::new(part.hole_outline.vertices()),
            depth_mm: part.spec.depth_mm,
        }
    }

    /// The part of the peg at `peg_in_face` (peg frame in the face frame, mm) below the
    /// face and above the hole's floor, projected onto the face.
    pub fn section(&self, peg_in_face: &Isometry3<f64>) -> Section {
        let mut hulls = Vec::new();
        let mut points = Vec::new();
        for prism in &self.peg {
            let corners: Vec<Point3<f64>> = [prism.z_min, prism.z_max]
                .into_iter()
                .flat_map(|z| {
                    prism
                        .outline
                        .iter()
                        .map(move |p| peg_in_face * Point3::new(p[0], p[1], z))
                })
                .collect();
            projected_section(&corners, -self.depth_mm, 0.0, &mut points);
            if points.is_empty() {
                continue;
            }
            let mut hull = Vec::new();
            convex_hull(&mut points, &mut hull);
            hulls.push(hull);
        }
        Section { hulls }
    }

    /// The hole outline placed at `hole` in the face frame (for [`clearance_to`] over
    /// many sections at one pose).
    pub fn placed_outline(&self, hole: &FacePose) -> PlacedOutline<'_> {
        let (s, c) = hole[2].to_radians().sin_cos();
        PlacedOutline {
            vertices: self
                .edges
                .outline
                .iter()
                .map(|p| [hole[0] + c * p[0] - s * p[1], hole[1] + s * p[0] + c * p[1]])
                .collect(),
            hole: [hole[0], hole[1], s, c],
            edges: &self.edges,
        }
    }

    /// How far the section is from the walls with the hole at `hole` (face frame): the
    /// gap when it lies inside the outline, minus the depth of the deepest vertex when it
    /// overlaps them (a vertex-edge measure: the closest features of two polygons are a
    /// vertex of one and an edge of the other). An empty section is free (infinity).
    pub fn clearance(&self, section: &Section, hole: &FacePose) -> f64 {
        clearance_to(&self.placed_outline(hole), section)
    }

    /// [`Self::cost`] over `observations` (a touching one's clearance, a free one's
    /// overlap), the same sum in the same order, or infinity once the running sum
    /// exceeds `limit` (the terms are not negative, so the rest cannot bring it back).
    fn cost_below<'o>(
        &self,
        observations: impl IntoIterator<Item = &'o MouthObservation>,
        hole: &FacePose,
        limit: f64,
    ) -> f64 {
        let outline = self.placed_outline(hole);
        let mut sum = 0.0;
        for o in observations {
            let c = clearance_to(&outline, &o.section);
            let r = if o.touching { c } else { c.min(0.0) };
            sum += if r.is_finite() { r * r } else { 0.0 };
            if sum > limit {
                return f64::INFINITY;
            }
        }
        sum
    }

    /// The refinement's seeds on the grid `poses` ([`seeds_in_order`] of the touching
    /// observations' costs). The seeds depend only on the grid's order up to the last
    /// seed, so costs above the last seed's need not be known: the sums stop at the last
    /// seed's cost on the `sample` of the grid. That is exact whenever the full grid then
    /// finds its seeds below the bound (checked; otherwise every cost is summed in full).
    fn grid_seeds(
        &self,
        touching: &[&MouthObservation],
        poses: &[FacePose],
        sample: &[usize],
        step: FacePose,
    ) -> Vec<(f64, usize)> {
        let costs_below = |limit: f64, of: &mut dyn Iterator<Item = usize>| -> Vec<(f64, usize)> {
            of.map(|k| {
                (
                    self.cost_below(touching.iter().copied(), &poses[k], limit),
                    k,
                )
            })
            .collect()
        };
        let bound = seeds_in_order(
            costs_below(f64::INFINITY, &mut sample.iter().copied()),
            poses,
            step,
        )
        .filter(|found| found.len() == REFINED_SEEDS)
        .and_then(|found| found.last().map(|&(cost, _)| cost))
        .unwrap_or(f64::INFINITY);
        seeds_in_order(costs_below(bound, &mut (0..poses.len())), poses, step)
            .or_else(|| {
                seeds_in_order(
                    costs_below(f64::INFINITY, &mut (0..poses.len())),
                    poses,
                    step,
                )
            })
            .unwrap_or_default()
    }

    /// Sum of squared residuals: a touching observation's clearance, a free one's
    /// overlap (free ones only when `with_free`).
    fn cost(&self, observations: &[MouthObservation], hole: &FacePose, with_free: bool) -> f64 {
        let counted = observations.iter().filter(|o| with_free || o.touching);
        self.cost_below(counted, hole, f64::INFINITY)
    }

    /// The hole pose in the face that explains `observations` best, searched over
    /// `start ± half_range` on a grid of `step` (mm, mm, deg) against the touching ones,
    /// the best few grid points refined by Nelder-Mead against all.
    pub fn fit(
        &self,
        observations: &[MouthObservation],
        start: FacePose,
        half_range: FacePose,
        step: FacePose,
    ) -> MouthFit {
        let (poses, sample) = grid_poses(start, half_range, step);
        let touching: Vec<&MouthObservation> = observations.iter().filter(|o| o.touching).collect();
        let seeds = self.grid_seeds(&touching, &poses, &sample, step);
        let seeds: Vec<FacePose> = seeds.into_iter().map(|(_, k)| poses[k]).collect();
        let mut evaluations = poses.len();
        let mut refined: Vec<(f64, FacePose)> = Vec::new();
        for seed in &seeds {
            let (cost, pose, used) = nelder_mead(
                |p, limit| self.cost_below(observations, p, limit),
                *seed,
                step,
                REFINE_TOLERANCE,
            );
            evaluations += used;
            refined.push((cost, pose));
        }
        refined.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best = refined.first().copied().unwrap_or((f64::INFINITY, start));
        // The best other explanation: a minimum away from the best by more than
        // `DISTINCT` (mm, mm, deg) in some coordinate.
        let runner_up = refined
            .iter()
            .find(|(_, pose)| (0..3).any(|k| (pose[k] - best.1[k]).abs() > DISTINCT[k]))
            .map(|(_, pose)| *pose);
        // Outliers (a contact the walls cannot explain: the peg caught on something the
        // model leaves out) are dropped one at a time, worst first, and the rest refitted.
        let mut kept: Vec<MouthObservation> = observations.to_vec();
        let mut dropped = 0;
        let touching_total = observations.iter().filter(|o| o.touching).count();
        loop {
            let residuals: Vec<(usize, f64)> = kept
                .iter()
                .enumerate()
                .filter(|(_, o)| o.touching)
                .map(|(i, o)| (i, self.clearance(&o.section, &best.1)))
                .filter(|(_, c)| c.is_finite())
                .collect();
            let n = residuals.len().max(1) as f64;
            let Some(&(worst, c)) = residuals
                .iter()
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            else {
                break;
            };
            let rest =
                (residuals.iter().map(|r| r.1 * r.1).sum::<f64>() - c * c) / (n - 1.0).max(1.0);
            let limit = (OUTLIER_FACTOR * rest.sqrt()).max(OUTLIER_MIN_MM);
            if c.abs() <= limit || (dropped + 1) as f64 > MAX_DROPPED_SHARE * touching_total as f64
            {
                break;
            }
            kept.remove(worst);
            dropped += 1;
            let (cost, pose, used) = nelder_mead(
                |p, limit| self.cost_below(&kept, p, limit),
                best.1,
                step,
                REFINE_TOLERANCE,
            );
            evaluations += used;
            best = (cost, pose);
        }
        let kept_touching = kept.iter().filter(|o| o.touching).count();
        let touching = kept_touching.max(1);
        let rms = |pose: &FacePose| (self.cost(&kept, pose, true) / touching as f64).sqrt();
        MouthFit {
            hole_in_face: best.1,
            rms_mm: rms(&best.1),
            runner_up: runner_up.map(|pose| (pose, rms(&pose))),
            evaluations,
            dropped,
            kept: kept_touching,
        }
    }
}

/// The peg's corner to trace with when tilted towards a direction within `window_deg` of
/// `around_deg` (peg frame): the direction, in whole degrees, whose lowest corner has the
/// nearest other vertices within `cap_mm` of it along the direction closest (a sharp,
/// lone corner), the first on ties. Returns the direction and the corner (mm).
pub fn stylus(
    profile: &[Point2],
    cap_mm: f64,
    around_deg: f64,
    window_deg: f64,
) -> (Vector3<f64>, Point2) {
    let mut best: Option<(f64, Vector3<f64>, Point2)> = None;
    let steps = (2.0 * window_deg).round().max(0.0) as usize;
    for step in 0..=steps {
        let a = (around_deg - window_deg + step as f64).to_radians();
        let d = [a.cos(), a.sin()];
        let along = |v: &Point2| v[0] * d[0] + v[1] * d[1];
        let (corner, reach) =
            profile
                .iter()
                .map(|v| (*v, along(v)))
                .fold(([0.0, 0.0], f64::NEG_INFINITY), |b, c| {
                    if c.1 > b.1 { c } else { b }
                });
        // The cap's spread: how far the vertices within the cap lie from the corner.
        let spread = profile
            .iter()
            .filter(|v| along(v) > reach - cap_mm)
            .map(|v| (v[0] - corner[0]).hypot(v[1] - corner[1]))
            .fold(0.0, f64::max);
        if best.as_ref().is_none_or(|b| spread < b.0 - 1e-9) {
            best = Some((spread, Vector3::new(d[0], d[1], 0.0), corner));
        }
    }
    let (_, d, corner) = best.unwrap_or((0.0, Vector3::x(), [0.0, 0.0]));
    (d, corner)
}

/// The cap spread of the corner leading towards `degrees` (see [`stylus`]).
fn cap_spread(profile: &[Point2], cap_mm: f64, degrees: f64) -> f64 {
    let a = degrees.to_radians();
    let along = |v: &Point2| v[0] * a.cos() + v[1] * a.sin();
    let Some(corner) = profile.iter().max_by(|p, q| along(p).total_cmp(&along(q))) else {
        return 0.0;
    };
    let reach = along(corner);
    profile
        .iter()
        .filter(|v| along(v) > reach - cap_mm)
        .map(|v| (v[0] - corner[0]).hypot(v[1] - corner[1]))
        .fold(0.0, f64::max)
}

/// Trace directions for a part (deg, peg frame): four spread round the part whose
/// leading corners are sharpest (smallest cap spread first, each at least 70 deg from
/// those taken, 45 if that leaves fewer than four), and four more at least 30 deg from
/// all of those, for when the first leave the fit ambiguous.
pub fn trace_directions(profile: &[Point2], cap_mm: f64) -> (Vec<f64>, Vec<f64>) {
    let mut candidates: Vec<(f64, f64)> = (0..360)
        .map(|d| (cap_spread(profile, cap_mm, f64::from(d)), f64::from(d)))
        .collect();
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let apart = |a: f64, b: f64| {
        let d = (a - b).rem_euclid(360.0);
        d.min(360.0 - d)
    };
    let pick = |taken: &[f64], avoid: &[f64], separation: f64| -> Vec<f64> {
        let mut chosen: Vec<f64> = Vec::new();
        for (_, d) in &candidates {
            if chosen.len() == 4 {
                break;
            }
            if chosen
                .iter()
                .chain(taken)
                .all(|c| apart(*c, *d) >= separation)
                && avoid.iter().all(|c| apart(*c, *d) >= 30.0)
            {
                chosen.push(*d);
            }
        }
        chosen
    };
    let mut first = pick(&[], &[], 70.0);
    if first.len() < 4 {
        first = pick(&[], &[], 45.0);
    }
    let extra = pick(&[], &first, 45.0);
    (first, extra)
}

/// The fit's grid, `start ± half_range` at `step` (a coordinate whose step is not
/// positive stays at its start), with every third point in each direction (indices into
/// it): a sample whose own seeds bound the cost the full grid's seeds need to be known to.
fn grid_poses(
    start: FacePose,
    half_range: FacePose,
    step: FacePose,
) -> (Vec<FacePose>, Vec<usize>) {
    let counts: [usize; 3] = std::array::from_fn(|k| {
        if step[k] > 0.0 {
            (half_range[k] / step[k]).floor() as usize
        } else {
            0
        }
    });
    let axis = |k: usize, i: usize| start[k] + (i as f64 - counts[k] as f64) * step[k];
    let (mut poses, mut sample) = (Vec::new(), Vec::new());
    for i in 0..=2 * counts[0] {
        for j in 0..=2 * counts[1] {
            for l in 0..=2 * counts[2] {
                if i % 3 == 0 && j % 3 == 0 && l % 3 == 0 {
                    sample.push(poses.len());
                }
                poses.push([axis(0, i), axis(1, j), axis(2, l)]);
            }
        }
    }
    (poses, sample)
}

/// The refinement's seeds from grid costs `(cost, pose index)`: in order of cost (ties in
/// grid order), each pose not within two steps of a better seed (the same basin), up to
/// [`REFINED_SEEDS`]. `None` when an infinite cost (one summed only as far as a bound)
/// would be reached before they are all found, since its place in the order is unknown.
fn seeds_in_order(
    mut costs: Vec<(f64, usize)>,
    poses: &[FacePose],
    step: FacePose,
) -> Option<Vec<(f64, usize)>> {
    costs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut seeds: Vec<(f64, usize)> = Vec::new();
    for &(cost, k) in &costs {
        if seeds.len() == REFINED_SEEDS {
            break;
        }
        if cost == f64::INFINITY {
            return None;
        }
        let pose = poses[k];
        let near = |&(_, s): &(f64, usize)| {
            (0..3).all(|i| (poses[s][i] - pose[i]).abs() <= 2.0 * step[i] + 1e-9)
        };
        if !seeds.iter().any(near) {
            seeds.push((cost, k));
        }
    }
    Some(seeds)
}

/// Grid points refined: the cost has local minima a grid step apart where a contact can
/// be explained by a neighbouring wall.
const REFINED_SEEDS: usize = 6;
/// Minima farther apart than this (mm, mm, deg) are distinct explanations.
const DISTINCT: FacePose = [0.2, 0.2, 0.5];
/// A touching observation is an outlier when its residual exceeds this many times the
/// others' root mean square, and this much (mm) ...
const OUTLIER_FACTOR: f64 = 4.0;
const OUTLIER_MIN_MM: f64 = 0.02;
/// ... and at most this share of them is dropped.
const MAX_DROPPED_SHARE: f64 = 0.25;
/// Refinement stops when the simplex's costs agree to this (mm squared).
const REFINE_TOLERANCE: f64 = 1e-12;

/// Clearances beyond this (mm) are not resolved: they count as this much, with their
/// sign. A wall farther than this from every section vertex is not looked at, which keeps
/// a candidate pose's cost to the few walls near each observation.
const NEAR_MM: f64 = 2.0;

/// The hole outline's edges bucketed on a square grid in the hole frame: a section's
/// nearby walls come from the few cells under it instead of a test of every edge (the
/// gear's outline has hundreds, and the fit's grid asks for them 10^5 times).
#[derive(Debug, Clone)]
struct EdgeGrid {
    origin: Point2,
    columns: usize,
    rows: usize,
    /// Per cell (row-major), the edges (index of their first vertex) whose bounding box
    /// meets it, ascending.
    cells: Vec<Vec<usize>>,
    /// Per row, every edge whose bounding box meets it, ascending: the only ones a
    /// horizontal ray through a point of that row can cross.
    row_edges: Vec<Vec<usize>>,
    /// The outline itself, hole frame.
    outline: Vec<Point2>,
    /// Half the longest edge: an edge whose box meets a region comes within this of it.
    half_longest_mm: f64,
}

/// [`EdgeGrid`]'s cell side, mm.
const EDGE_CELL_MM: f64 = 1.0;

impl EdgeGrid {
    fn new(outline: &[Point2]) -> Self {
        let n = outline.len();
        let (lo, hi) = bounds(outline);
        let span = |k: usize| ((hi[k] - lo[k]) / EDGE_CELL_MM).floor() as usize + 1;
        let (columns, rows) = if n == 0 { (0, 0) } else { (span(0), span(1)) };
        let mut grid = Self {
            origin: lo,
            columns,
            rows,
            cells: vec![Vec::new(); columns * rows],
            row_edges: vec![Vec::new(); rows],
            outline: outline.to_vec(),
            half_longest_mm: 0.0,
        };
        for i in 0..n {
            let (a, b) = (outline[i], outline[(i + 1) % n]);
            grid.half_longest_mm = grid.half_longest_mm.max(0.5 * dist(a, b));
            let (c0, c1, r0, r1) = grid.cell_range(
                [a[0].min(b[0]), a[1].min(b[1])],
                [a[0].max(b[0]), a[1].max(b[1])],
            );
            for r in r0..=r1 {
                grid.row_edges[r].push(i);
                for c in c0..=c1 {
                    grid.cells[r * columns + c].push(i);
                }
            }
        }
        grid
    }

    /// Whether `p` (hole frame) is inside the outline, by the even-odd rule over the
    /// edges of its row only ([`crate::part::profile::contains`]'s test on the edges a horizontal ray through
    /// `p` can cross). For a point clear of every edge this is the answer of the full
    /// test in any frame.
    fn contains(&self, p: Point2) -> bool {
        if self.rows == 0 || p[1] < self.origin[1] {
            return false;
        }
        let row = ((p[1] - self.origin[1]) / EDGE_CELL_MM).floor() as usize;
        let Some(edges) = self.row_edges.get(row) else {
            return false;
        };
        contains_over(&self.outline, edges.iter().copied(), p)
    }

    /// The cells (columns `c0..=c1`, rows `r0..=r1`) that the box `lo..hi` (hole frame)
    /// meets, clamped to the grid.
    fn cell_range(&self, lo: Point2, hi: Point2) -> (usize, usize, usize, usize) {
        let index = |v: f64, k: usize, count: usize| {
            (((v - self.origin[k]) / EDGE_CELL_MM).floor().max(0.0) as usize).min(count - 1)
        };
        (
            index(lo[0], 0, self.columns),
            index(hi[0], 0, self.columns),
            index(lo[1], 1, self.rows),
            index(hi[1], 1, self.rows),
        )
    }
}

/// The hole outline placed at a hole pose in the face frame ([`MouthModel::placed_outline`]).
#[derive(Debug, Clone)]
pub struct PlacedOutline<'a> {
    vertices: Vec<Point2>,
    /// The placement: x, y (mm), sin and cos of the yaw.
    hole: [f64; 4],
    edges: &'a EdgeGrid,
}

impl PlacedOutline<'_> {
    /// The vertices, face frame, counter-clockwise.
    pub fn vertices(&self) -> &[Point2] {
        &self.vertices
    }

    /// Whether `p` (face frame), at least [`NEAR_MM`] from every edge, is inside the
    /// outline: tested in the hole frame against the edges of its row, which for a point
    /// that clear of the boundary is the full test's answer (the even-odd count does
    /// not depend on the ray, and no rounding brings an edge within reach of the point).
    fn contains_clear(&self, p: Point2) -> bool {
        self.edges.contains(self.to_hole(p))
    }

    /// A face-frame point in the hole frame (the placement's inverse).
    fn to_hole(&self, p: Point2) -> Point2 {
        let [x, y, s, c] = self.hole;
        let (dx, dy) = (p[0] - x, p[1] - y);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// Into `near`, ascending: every edge whose face-frame bounding box meets the box
    /// `lo..hi` (face frame), as a test of every edge would find them. The box taken to the
    /// hole frame, grown by half the longest edge (and rounding), covers every such edge's
    /// segment; the exact test then keeps the same edges in the same order.
    fn edges_meeting(&self, lo: Point2, hi: Point2, near: &mut Vec<usize>) {
        near.clear();
        let grid = self.edges;
        if grid.cells.is_empty() {
            return;
        }
        let (mut hole_lo, mut hole_hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for corner in [
            [lo[0], lo[1]],
            [hi[0], lo[1]],
            [lo[0], hi[1]],
            [hi[0], hi[1]],
        ] {
            let in_hole = self.to_hole(corner);
            for k in 0..2 {
                hole_lo[k] = hole_lo[k].min(in_hole[k]);
                hole_hi[k] = hole_hi[k].max(in_hole[k]);
            }
        }
        let grow = grid.half_longest_mm + 1e-6;
        if hole_hi[0] + grow < grid.origin[0]
            || hole_hi[1] + grow < grid.origin[1]
            || hole_lo[0] - grow > grid.origin[0] + grid.columns as f64 * EDGE_CELL_MM
            || hole_lo[1] - grow > grid.origin[1] + grid.rows as f64 * EDGE_CELL_MM
        {
            return;
        }
        let (c0, c1, r0, r1) = grid.cell_range(
            [hole_lo[0] - grow, hole_lo[1] - grow],
            [hole_hi[0] + grow, hole_hi[1] + grow],
        );
        for r in r0..=r1 {
            for cell in &grid.cells[r * grid.columns + c0..=r * grid.columns + c1] {
                near.extend_from_slice(cell);
            }
        }
        near.sort_unstable();
        near.dedup();
        let (outline, n) = (&self.vertices, self.vertices.len());
        near.retain(|&i| {
            let (a, b) = (outline[i], outline[(i + 1) % n]);
            a[0].max(b[0]) >= lo[0]
                && a[0].min(b[0]) <= hi[0]
                && a[1].max(b[1]) >= lo[1]
                && a[1].min(b[1]) <= hi[1]
        });
    }
}

/// [`MouthModel::clearance`] against an outline already placed.
pub fn clearance_to(placed: &PlacedOutline<'_>, section: &Section) -> f64 {
    let outline = placed.vertices();
    let mut least = f64::INFINITY;
    let mut near: Vec<usize> = Vec::with_capacity(32);
    for hull in &section.hulls {
        let (mut lo, mut hi) = bounds(hull);
        for k in 0..2 {
            lo[k] -= NEAR_MM;
            hi[k] += NEAR_MM;
        }
        placed.edges_meeting(lo, hi, &mut near);
        for v in hull {
            least = least.min(signed_gap(placed, &near, *v));
        }
        // A corner of the walls poking into the hull (the section can straddle it with
        // every vertex inside the outline).
        for &i in &near {
            let u = outline[i];
            if u[0] < lo[0] || u[0] > hi[0] || u[1] < lo[1] || u[1] > hi[1] {
                continue;
            }
            let d = distance_to_boundary(hull, u).min(NEAR_MM);
            least = least.min(if inside_convex(hull, u) { -d } else { d });
        }
        // A wall crossed with no vertex of either inside the other (a hull across a
        // tooth): deep, whatever the vertices say.
        if least > 0.0 && crosses(hull, outline, &near) {
            least = -NEAR_MM;
        }
    }
    least
}

/// Whether an edge of `hull` properly crosses one of the outline's edges `near`.
fn crosses(hull: &[Point2], outline: &[Point2], near: &[usize]) -> bool {
    let (m, n) = (hull.len(), outline.len());
    let side = |a: Point2, b: Point2, p: Point2| {
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
    };
    (0..m).any(|j| {
        let (a, b) = (hull[j], hull[(j + 1) % m]);
        near.iter().any(|&i| {
            let (c, d) = (outline[i], outline[(i + 1) % n]);
            side(a, b, c) * side(a, b, d) < 0.0 && side(c, d, a) * side(c, d, b) < 0.0
        })
    })
}

/// Distance from `p` to the outline's boundary, positive inside the outline, looking only
/// at the edges `near` (indices of their first vertex): beyond [`NEAR_MM`] it is
/// `NEAR_MM` with the sign of a full inside test. Near the boundary the sign is the
/// nearest edge's side; at a vertex, outside means outside either edge of a convex
/// vertex, or both edges of a reflex one (the outline is counter-clockwise).
fn signed_gap(placed: &PlacedOutline<'_>, near: &[usize], p: Point2) -> f64 {
    let outline = placed.vertices();
    let n = outline.len();
    let mut best = (f64::INFINITY, 0usize, 0.0);
    let mut best_squared = f64::INFINITY;
    for &i in near {
        let (a, b) = (outline[i], outline[(i + 1) % n]);
        let (offset, s) = segment_offset_at(a, b, p);
        let squared = offset[0] * offset[0] + offset[1] * offset[1];
        if squared > best_squared * SQUARED_SCREEN {
            continue; // farther than the best for sure: its hypot cannot be less
        }
        let d = offset[0].hypot(offset[1]);
        if d < best.0 {
            best = (d, i, s);
            best_squared = squared;
        }
    }
    let (d, i, s) = best;
    if d >= NEAR_MM {
        // Every edge is at least this far: those not `near` lie beyond the box around
        // the hull that `near` covers.
        return if placed.contains_clear(p) {
            NEAR_MM
        } else {
            -NEAR_MM
        };
    }
    if outside_at_nearest(outline, p, i, s) {
        -d
    } else {
        d
    }
}

/// Whether `p` is outside the counter-clockwise `outline`, given its nearest edge `i` and
/// the parameter `s` of the nearest point on it: the edge's side, or at a vertex, outside
/// either edge of a convex vertex or both edges of a reflex one.
fn outside_at_nearest(outline: &[Point2], p: Point2, i: usize, s: f64) -> bool {
    let n = outline.len();
    let right_of = |j: usize| {
        let (a, b) = (outline[j % n], outline[(j + 1) % n]);
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) < 0.0
    };
    if s > 0.0 && s < 1.0 {
        return right_of(i);
    }
    // The nearest point is vertex `v`, between edges `v - 1` and `v`.
    let v = if s <= 0.0 { i } else { (i + 1) % n };
    let before = (v + n - 1) % n;
    let (a, o, b) = (outline[before], outline[v], outline[(v + 1) % n]);
    let convex = (o[0] - a[0]) * (b[1] - o[1]) - (o[1] - a[1]) * (b[0] - o[0]) > 0.0;
    if convex {
        right_of(before) || right_of(v)
    } else {
        right_of(before) && right_of(v)
    }
}

fn distance_to_boundary(polygon: &[Point2], p: Point2) -> f64 {
    let n = polygon.len();
    let (mut least, mut least_squared) = (f64::INFINITY, f64::INFINITY);
    for i in 0..n {
        let (offset, _) = segment_offset_at(polygon[i], polygon[(i + 1) % n], p);
        let squared = offset[0] * offset[0] + offset[1] * offset[1];
        if squared > least_squared * SQUARED_SCREEN {
            continue;
        }
        let d = offset[0].hypot(offset[1]);
        if d < least {
            (least, least_squared) = (d, squared);
        }
    }
    least
}

/// A segment whose squared distance exceeds the best one's by this factor is farther for
/// sure: `hypot` and the square root of the rounded sum of squares agree to a few ulps,
/// so screening on squares skips most `hypot` calls (the mouth fit's largest cost) and
/// leaves every result as the `hypot` comparisons alone give it.
const SQUARED_SCREEN: f64 = 1.0 + 1e-9;

/// Distance from `p` to the segment `a b`, mm.
pub(crate) fn segment_distance(a: Point2, b: Point2, p: Point2) -> f64 {
    let (offset, _) = segment_offset_at(a, b, p);
    offset[0].hypot(offset[1])
}

/// From the nearest point of the segment `a b` to `p`, and that point's parameter.
fn segment_offset_at(a: Point2, b: Point2, p: Point2) -> ([f64; 2], f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let s = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ([p[0] - a[0] - s * dx, p[1] - a[1] - s * dy], s)
}

/// Inside (or on) a counter-clockwise convex polygon.
fn inside_convex(hull: &[Point2], p: Point2) -> bool {
    let n = hull.len();
    n >= 3
        && (0..n).all(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
        })
}

/// Minimises `f` from `start` with an initial simplex of `scale` per coordinate; returns
/// the cost, the point and the evaluations used. `f(p, limit)` is the cost at `p`, or
/// any value above `limit` when the cost is: each trial point is only compared with one
/// simplex cost unless it is below it, so its sum can stop there, and the steps are the
/// ones exact costs give.
fn nelder_mead(
    f: impl Fn(&FacePose, f64) -> f64,
    start: FacePose,
    scale: FacePose,
    tolerance: f64,
) -> (f64, FacePose, usize) {
    const MAX_EVALUATIONS: usize = 600;
    let mut simplex: Vec<(f64, FacePose)> = (0..4)
        .map(|k| {
            let mut p = start;
            if k > 0 {
                p[k - 1] += scale[k - 1] * 0.5;
            }
            (f(&p, f64::INFINITY), p)
        })
        .collect();
    let mut used = 4;
    let towards = |a: &FacePose, b: &FacePose, t: f64| -> FacePose {
        std::array::from_fn(|i| a[i] + t * (b[i] - a[i]))
    };
    while used < MAX_EVALUATIONS {
        simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
        if simplex[3].0 - simplex[0].0 <= tolerance {
            break;
        }
        let centroid: FacePose =
            std::array::from_fn(|i| (simplex[0].1[i] + simplex[1].1[i] + simplex[2].1[i]) / 3.0);
        let worst = simplex[3];
        let reflected = towards(&centroid, &worst.1, -1.0);
        let fr = f(&reflected, simplex[2].0);
        used += 1;
        if fr < simplex[0].0 {
            let expanded = towards(&centroid, &worst.1, -2.0);
            let fe = f(&expanded, fr);
            used += 1;
            simplex[3] = if fe < fr {
                (fe, expanded)
            } else {
                (fr, reflected)
            };
        } else if fr < simplex[2].0 {
            simplex[3] = (fr, reflected);
        } else {
            let contracted = towards(&centroid, &worst.1, 0.5);
            let fc = f(&contracted, worst.0);
            used += 1;
            if fc < worst.0 {
                simplex[3] = (fc, contracted);
            } else {
                let best = simplex[0].1;
                for vertex in simplex.iter_mut().skip(1) {
                    let p = towards(&best, &vertex.1, 0.5);
                    *vertex = (f(&p, f64::INFINITY), p);
                    used += 1;
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
    (simplex[0].0, simplex[0].1, used)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::part::collide::PrismCollider;
    use crate::part::{PartKind, PartSpec};

    /// The built-in parts at their default clearances (mm).
    const BUILTIN_PARTS: [(PartKind, f64); 3] = [
        (PartKind::Cross, 0.1),
        (PartKind::Gear, 0.3),
        (PartKind::Extrusion, 1.0),
    ];

    fn part(kind: PartKind, clearance_mm: f64) -> Part {
        Part::build(&PartSpec::builtin(kind, clearance_mm)).unwrap()
    }

    /// A tilted peg whose lowest corner is near the mouth's edge, at a random place.
    fn peg_near_the_mouth(rng: &mut ChaCha8Rng) -> Isometry3<f64> {
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), rng.random_range(0.25..0.4))
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rng.random_range(-0.1..0.1));
        let corner = tilt * Vector3::new(13.0, 0.0, 0.0);
        let at = Vector3::new(
            rng.random_range(-15.0..15.0),
            rng.random_range(-15.0..15.0),
            rng.random_range(-1.5..0.5),
        );
        Isometry3::from_parts(Translation3::from(at - corner), tilt)
    }

    /// The 2-D clearance agrees in sign with the exact 3-D collider (an independent
    /// implementation), for the hole at a pose in the face, on every built-in part.
    #[test]
    fn the_clearance_says_what_the_collider_says() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for (kind, clearance) in BUILTIN_PARTS {
            let part = part(kind, clearance);
            let model = MouthModel::new(&part);
            let collider = PrismCollider::for_part(&part);
            let hole: FacePose = [0.7, -1.3, 2.5];
            let hole_iso = Isometry3::from_parts(
                Translation3::new(hole[0], hole[1], 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), hole[2].to_radians()),
            );
            let (mut free, mut touching, mut decided) = (0, 0, 0);
            for _ in 0..3000 {
                let peg_in_face = peg_near_the_mouth(&mut rng);
                let section = model.section(&peg_in_face);
                if section.is_empty() {
                    continue;
                }
                let c = model.clearance(&section, &hole);
                if c.abs() < 1e-6 {
                    continue; // touching to rounding: either answer is right
                }
                let hit = collider.intersects(&(hole_iso.inverse() * peg_in_face));
                assert_eq!(
                    hit,
                    c < 0.0,
                    "{kind:?}: clearance {c} but collider says {hit}"
                );
                decided += 1;
                if hit { touching += 1 } else { free += 1 }
            }
            // Both answers occur, so the check is not one-sided.
            assert!(
                free > 50 && touching > 50 && decided > 1000,
                "{kind:?}: {free} free, {touching} touching"
            );
        }
    }

    /// [`clearance_to`] as it was before the edge grid: every edge's box tested, the
    /// nearest edge by `hypot` alone, the full even-odd test for a point clear of the
    /// walls. The fast paths must give the same number to the bit.
    fn clearance_by_every_edge(outline: &[Point2], section: &Section) -> f64 {
        let n = outline.len();
        let mut least = f64::INFINITY;
        for hull in &section.hulls {
            let (mut lo, mut hi) = bounds(hull);
            for k in 0..2 {
                lo[k] -= NEAR_MM;
                hi[k] += NEAR_MM;
            }
            let near: Vec<usize> = (0..n)
                .filter(|&i| {
                    let (a, b) = (outline[i], outline[(i + 1) % n]);
                    a[0].max(b[0]) >= lo[0]
                        && a[0].min(b[0]) <= hi[0]
                        && a[1].max(b[1]) >= lo[1]
                        && a[1].min(b[1]) <= hi[1]
                })
                .collect();
            for &p in hull {
                let mut best = (f64::INFINITY, 0usize, 0.0);
                for &i in &near {
                    let (o, s) = segment_offset_at(outline[i], outline[(i + 1) % n], p);
                    let d = o[0].hypot(o[1]);
                    if d < best.0 {
                        best = (d, i, s);
                    }
                }
                let (d, i, s) = best;
                let gap = if d >= NEAR_MM {
                    if crate::part::profile::contains(outline, p) {
                        NEAR_MM
                    } else {
                        -NEAR_MM
                    }
                } else if outside_at_nearest(outline, p, i, s) {
                    -d
                } else {
                    d
                };
                least = least.min(gap);
            }
            for &i in &near {
                let u = outline[i];
                if u[0] < lo[0] || u[0] > hi[0] || u[1] < lo[1] || u[1] > hi[1] {
                    continue;
                }
                let d = (0..hull.len())
                    .map(|k| segment_distance(hull[k], hull[(k + 1) % hull.len()], u))
                    .fold(f64::INFINITY, f64::min)
                    .min(NEAR_MM);
                least = least.min(if inside_convex(hull, u) { -d } else { d });
            }
            if least > 0.0 && crosses(hull, outline, &near) {
                least = -NEAR_MM;
            }
        }
        least
    }

    /// The edge grid, the squared-distance screen and the row-only inside test change
    /// the cost of a clearance, not its value: the same bits as testing every edge, for
    /// random peg sections and hole poses over the fit's range, on every built-in part.
    #[test]
    fn the_clearance_is_the_every_edge_clearance_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for (kind, clearance) in BUILTIN_PARTS {
            let part = part(kind, clearance);
            let model = MouthModel::new(&part);
            let (mut walls, mut clear) = (0, 0);
            for _ in 0..2000 {
                let section = model.section(&peg_near_the_mouth(&mut rng));
                if section.is_empty() {
                    continue;
                }
                let hole: FacePose = std::array::from_fn(|_| rng.random_range(-7.0..7.0));
                let placed = model.placed_outline(&hole);
                let fast = clearance_to(&placed, &section);
                let every = clearance_by_every_edge(placed.vertices(), &section);
                assert_eq!(
                    fast.to_bits(),
                    every.to_bits(),
                    "{kind:?} at {hole:?}: {fast} vs {every}"
                );
                if fast.abs() < NEAR_MM {
                    walls += 1
                } else {
                    clear += 1
                }
            }
            // Both the near-wall path and the clear one (the row test) were compared.
            assert!(
                walls > 100 && clear > 100,
                "{kind:?}: {walls} near walls, {clear} clear"
            );
        }
    }

    /// Poses found touching the exact walls (bisection with the collider along random
    /// moves) give back the hole pose they were made with; the grid's bounded sums pick
    /// the seeds the full sums pick.
    #[test]
    fn the_fit_recovers_the_hole_from_exact_contacts() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for (kind, clearance) in BUILTIN_PARTS {
            let part = part(kind, clearance);
            let model = MouthModel::new(&part);
            let collider = PrismCollider::for_part(&part);
            let truth: FacePose = [
                rng.random_range(-4.0..4.0),
                rng.random_range(-4.0..4.0),
                rng.random_range(-4.0..4.0),
            ];
            let hole_iso = Isometry3::from_parts(
                Translation3::new(truth[0], truth[1], 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), truth[2].to_radians()),
            );
            let mut observations = Vec::new();
            let (direction, corner) = stylus(part.profile.vertices(), 2.0, 0.0, 180.0);
            let axis = nalgebra::Unit::new_normalize(Vector3::z().cross(&direction));
            let tilt = UnitQuaternion::from_axis_angle(&axis, 0.35);
            let corner = tilt * Vector3::new(corner[0], corner[1], 0.0);
            for k in 0..12 {
                // From the mouth's centre outwards until the peg meets a wall.
                let a = f64::from(k) * 30f64.to_radians();
                let direction = Vector3::new(a.cos(), a.sin(), 0.0);
                let start = hole_iso * nalgebra::Point3::new(0.0, 0.0, -0.6);
                let at = |s: f64| {
                    Isometry3::from_parts(
                        Translation3::from(start.coords + direction * s - corner),
                        tilt,
                    )
                };
                let (mut lo, mut hi) = (0.0, 30.0);
                assert!(!collider.intersects(&(hole_iso.inverse() * at(lo))));
                for _ in 0..50 {
                    let mid = 0.5 * (lo + hi);
                    if collider.intersects(&(hole_iso.inverse() * at(mid))) {
                        hi = mid
                    } else {
                        lo = mid
                    }
                }
                observations.push(MouthObservation {
                    section: model.section(&at(lo)),
                    touching: true,
                });
            }
            let step = [0.5, 0.5, 1.0];
            let fit = model.fit(&observations, [0.0; 3], [7.0, 7.0, 7.0], step);
            let [x, y, yaw] = fit.hole_in_face;
            // The seeds: as the full sums over the whole grid order them.
            let (poses, sample) = grid_poses([0.0; 3], [7.0, 7.0, 7.0], step);
            assert_eq!(poses.len(), 29 * 29 * 15);
            let touching: Vec<&MouthObservation> = observations.iter().collect();
            let full: Vec<(f64, usize)> = (0..poses.len())
                .map(|k| (model.cost(&observations, &poses[k], false), k))
                .collect();
            let expected = seeds_in_order(full, &poses, step).unwrap();
            assert_eq!(expected.len(), REFINED_SEEDS);
            assert_eq!(
                model.grid_seeds(&touching, &poses, &sample, step),
                expected,
                "{kind:?}"
            );
            // ... while most sums stopped early at the sample's bound.
            let bound = seeds_in_order(
                sample
                    .iter()
                    .map(|&k| (model.cost(&observations, &poses[k], false), k))
                    .collect(),
                &poses,
                step,
            )
            .unwrap()
            .last()
            .unwrap()
            .0;
            let stopped = poses
                .iter()
                .filter(|p| {
                    model
                        .cost_below(touching.iter().copied(), p, bound)
                        .is_infinite()
                })
                .count();
            assert!(
                stopped > poses.len() / 2,
                "{kind:?}: {stopped} of {} sums stopped",
                poses.len()
            );
            assert!(
                (x - truth[0]).abs() < 0.01 && (y - truth[1]).abs() < 0.01,
                "{kind:?}: {fit:?} vs {truth:?}"
            );
            assert!(
                (yaw - truth[2]).abs() < 0.05,
                "{kind:?}: {fit:?} vs {truth:?}"
            );
            assert!(fit.rms_mm < 0.005, "{kind:?}: {fit:?}");
        }
    }
}
