//! How far a section is from the mouth's walls: the outline's edges bucketed on a grid,
//! placed at a hole pose, and the signed gap of each section vertex.

use super::Section;
use crate::part::profile::{Point2, bounds, contains_over, dist};

use crate::part::profile::{
    SQUARED_SCREEN, distance_to_boundary, inside_convex, segment_offset_at,
};

/// Clearances beyond this (mm) are not resolved: they count as this much, with their
/// sign. A wall farther than this from every section vertex is not looked at, which keeps
/// a candidate pose's cost to the few walls near each observation.
pub(super) const NEAR_MM: f64 = 2.0;

/// The hole outline's edges bucketed on a square grid in the hole frame: a section's
/// nearby walls come from the few cells under it instead of a test of every edge (the
/// gear's outline has hundreds, and the fit's grid asks for them 10^5 times).
#[derive(Debug, Clone)]
pub(super) struct EdgeGrid {
    pub(super) origin: Point2,
    pub(super) columns: usize,
    pub(super) rows: usize,
    /// Per cell (row-major), the edges (index of their first vertex) whose bounding box
    /// meets it, ascending.
    pub(super) cells: Vec<Vec<usize>>,
    /// Per row, every edge whose bounding box meets it, ascending: the only ones a
    /// horizontal ray through a point of that row can cross.
    pub(super) row_edges: Vec<Vec<usize>>,
    /// The outline itself, hole frame.
    pub(super) outline: Vec<Point2>,
    /// Half the longest edge: an edge whose box meets a region comes within this of it.
    pub(super) half_longest_mm: f64,
}

/// [`EdgeGrid`]'s cell side, mm.
pub(super) const EDGE_CELL_MM: f64 = 1.0;

impl EdgeGrid {
    pub(super) fn new(outline: &[Point2]) -> Self {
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
    pub(super) fn contains(&self, p: Point2) -> bool {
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
    pub(super) fn cell_range(&self, lo: Point2, hi: Point2) -> (usize, usize, usize, usize) {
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
    pub(super) vertices: Vec<Point2>,
    /// The placement: x, y (mm), sin and cos of the yaw.
    pub(super) hole: [f64; 4],
    pub(super) edges: &'a EdgeGrid,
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
    pub(super) fn contains_clear(&self, p: Point2) -> bool {
        self.edges.contains(self.to_hole(p))
    }

    /// A face-frame point in the hole frame (the placement's inverse).
    pub(super) fn to_hole(&self, p: Point2) -> Point2 {
        let [x, y, s, c] = self.hole;
        let (dx, dy) = (p[0] - x, p[1] - y);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// Into `near`, ascending: every edge whose face-frame bounding box meets the box
    /// `lo..hi` (face frame), as a test of every edge would find them. The box taken to the
    /// hole frame, grown by half the longest edge (and rounding), covers every such edge's
    /// segment; the exact test then keeps the same edges in the same order.
    pub(super) fn edges_meeting(&self, lo: Point2, hi: Point2, near: &mut Vec<usize>) {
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
pub(super) fn crosses(hull: &[Point2], outline: &[Point2], near: &[usize]) -> bool {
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
pub(super) fn signed_gap(placed: &PlacedOutline<'_>, near: &[usize], p: Point2) -> f64 {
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
pub(super) fn outside_at_nearest(outline: &[Point2], p: Point2, i: usize, s: f64) -> bool {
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
