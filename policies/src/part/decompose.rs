//! Exact convex decomposition of a polygonal region (an outline minus holes).
//!
//! A constrained Delaunay triangulation (spade) of the boundary edges covers the region
//! exactly; triangles are then merged across interior diagonals while the union stays
//! convex (Hertel-Mehlhorn). No vertex is moved and nothing is approximated, so the
//! pieces' union is the region itself and the clearance survives.

use std::collections::HashSet;

use spade::{ConstrainedDelaunayTriangulation, Point2 as SpadePoint, Triangulation};

use super::PartError;
use super::profile::{Point2, contains, cross, signed_area};

/// A convex polygon, counter-clockwise, in mm.
pub type ConvexPiece = Vec<Point2>;

/// Decomposes `outline` minus the (disjoint, nested) `holes` into convex pieces.
pub fn convex_decomposition(
    outline: &[Point2],
    holes: &[&[Point2]],
) -> Result<Vec<ConvexPiece>, PartError> {
    let mut cdt = ConstrainedDelaunayTriangulation::<SpadePoint<f64>>::new();
    let mut constraints = HashSet::new();
    for ring in std::iter::once(outline).chain(holes.iter().copied()) {
        let mut handles = Vec::with_capacity(ring.len());
        for p in ring {
            let h = cdt
                .insert(SpadePoint::new(p[0], p[1]))
                .map_err(|e| PartError::Decomposition(format!("{e:?}")))?;
            handles.push(h);
        }
        for i in 0..handles.len() {
            let (a, b) = (handles[i], handles[(i + 1) % handles.len()]);
            if cdt.can_add_constraint(a, b) {
                cdt.add_constraint(a, b);
            } else {
                return Err(PartError::Decomposition(
                    "boundary edges cross each other".into(),
                ));
            }
            constraints.insert(edge_key(a.index(), b.index()));
        }
    }
    let positions: Vec<Point2> = cdt
        .vertices()
        .map(|v| [v.position().x, v.position().y])
        .collect();
    let inside = |p: Point2| contains(outline, p) && holes.iter().all(|h| !contains(h, p));
    let mut pieces: Vec<Vec<usize>> = cdt
        .inner_faces()
        .map(|f| f.vertices().map(|v| v.fix().index()).to_vec())
        .filter(|tri| {
            let c = centroid(&tri.iter().map(|&i| positions[i]).collect::<Vec<_>>());
            inside(c)
        })
        .collect();
    merge_while_convex(&mut pieces, &positions, &constraints);
    // Rounding in the input can leave zero-area slivers along straight edges: they carry
    // no area, and no convex hull, so they go.
    let sliver_area = 1e-12
        * positions
            .iter()
            .map(|p| p[0].abs().max(p[1].abs()))
            .fold(1.0, f64::max)
            .powi(2);
    Ok(pieces
        .into_iter()
        .map(|piece| drop_collinear(piece.iter().map(|&i| positions[i]).collect()))
        .filter(|piece| piece.len() >= 3 && signed_area(piece) > sliver_area)
        .collect())
}

fn edge_key(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

pub fn centroid(poly: &[Point2]) -> Point2 {
    let n = poly.len() as f64;
    let s = poly
        .iter()
        .fold([0.0, 0.0], |acc, p| [acc[0] + p[0], acc[1] + p[1]]);
    [s[0] / n, s[1] / n]
}

/// Hertel-Mehlhorn: remove interior diagonals whose removal keeps both sides convex.
fn merge_while_convex(
    pieces: &mut Vec<Vec<usize>>,
    positions: &[Point2],
    constraints: &HashSet<(usize, usize)>,
) {
    loop {
        let mut merged_any = false;
        'search: for i in 0..pieces.len() {
            for j in (i + 1)..pieces.len() {
                if let Some(merged) = try_merge(&pieces[i], &pieces[j], positions, constraints) {
                    pieces[i] = merged;
                    pieces.swap_remove(j);
                    merged_any = true;
                    break 'search;
                }
            }
        }
        if !merged_any {
            return;
        }
    }
}

/// The union of two CCW polygons sharing one non-constraint edge, if it is convex.
fn try_merge(
    p: &[usize],
    q: &[usize],
    positions: &[Point2],
    constraints: &HashSet<(usize, usize)>,
) -> Option<Vec<usize>> {
    let (np, nq) = (p.len(), q.len());
    for ip in 0..np {
        let (a, b) = (p[ip], p[(ip + 1) % np]);
        if constraints.contains(&edge_key(a, b)) {
            continue;
        }
        // The neighbour walks the shared edge the other way: b -> a.
        let Some(iq) = (0..nq).find(|&k| q[k] == b && q[(k + 1) % nq] == a) else {
            continue;
        };
        let mut merged = Vec::with_capacity(np + nq - 2);
        // p from b round to a, then q's vertices strictly between a and b.
        for k in 0..np {
            merged.push(p[(ip + 1 + k) % np]);
        }
        for k in 2..nq {
            merged.push(q[(iq + k) % nq]);
        }
        if is_convex(&merged.iter().map(|&i| positions[i]).collect::<Vec<_>>()) {
            return Some(merged);
        }
        return None;
    }
    None
}

/// Convex and counter-clockwise; collinear vertices are allowed.
pub fn is_convex(poly: &[Point2]) -> bool {
    let n = poly.len();
    let scale = poly
        .iter()
        .map(|p| p[0].abs().max(p[1].abs()))
        .fold(1.0, f64::max);
    let eps = 1e-12 * scale * scale;
    let turns_left = (0..n).all(|i| cross(poly[i], poly[(i + 1) % n], poly[(i + 2) % n]) >= -eps);
    // Left turns alone admit a path that winds twice or doubles back; a convex polygon
    // turns exactly once around.
    let turning: f64 = (0..n)
        .map(|i| {
            let (a, b, c) = (poly[i], poly[(i + 1) % n], poly[(i + 2) % n]);
            let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
            (u[0] * v[1] - u[1] * v[0]).atan2(u[0] * v[0] + u[1] * v[1])
        })
        .sum();
    signed_area(poly) > 0.0 && turns_left && (turning - std::f64::consts::TAU).abs() < 1e-6
}

fn drop_collinear(poly: Vec<Point2>) -> Vec<Point2> {
    let n = poly.len();
    let scale = poly
        .iter()
        .map(|p| p[0].abs().max(p[1].abs()))
        .fold(1.0, f64::max);
    let eps = 1e-12 * scale * scale;
    (0..n)
        .filter(|&i| cross(poly[(i + n - 1) % n], poly[i], poly[(i + 1) % n]).abs() > eps)
        .map(|i| poly[i])
        .collect()
}
