//! Exact peg-against-block intersection for prisms, in 2-D.
//!
//! Every block piece is a vertical prism `P x [z0, z1]` in the hole frame. A convex peg
//! piece `A` (any pose) meets it exactly when the xy-projection of `A ∩ {z0 <= z <= z1}`
//! meets `P`: a point of `A` inside the slab whose xy lies in `P` is a point of both, and
//! conversely. That projection is the convex hull of `A`'s vertices inside the slab and of
//! its edges' crossings of the slab's two planes. So one peg piece costs one small hull
//! per slab (the walls and, for a blind hole, the floor), and each block piece near it one
//! 2-D separating-axis test: about 13 times faster per core than GJK on the same convex
//! polyhedra (parry3d), which stays the reference in the tests and for distances.
//!
//! Touching counts as intersecting, as it does for parry's `intersection_test`.

use nalgebra::{Isometry3, Point3};

use super::Part;
use super::profile::Point2;
use super::solid::Prism;
use crate::pose::PoseVec;

/// A convex polygon with its edge normals (not normalised: a separating-axis test
/// compares projections on one axis at a time, so the scale does not matter) and bounds.
#[derive(Debug, Clone)]
struct Polygon {
    vertices: Vec<Point2>,
    normals: Vec<Point2>,
    lo: Point2,
    hi: Point2,
}

impl Polygon {
    fn new(vertices: Vec<Point2>) -> Self {
        let normals = edge_normals(&vertices).collect();
        let (lo, hi) = bounds(&vertices);
        Self {
            vertices,
            normals,
            lo,
            hi,
        }
    }
}

/// The block pieces that share one z range.
#[derive(Debug, Clone)]
struct Slab {
    z_min: f64,
    z_max: f64,
    pieces: Vec<Polygon>,
}

/// The peg's prisms (peg frame) against the block's vertical prisms (hole frame), mm.
#[derive(Debug, Clone)]
pub struct PrismCollider {
    peg: Vec<Prism>,
    slabs: Vec<Slab>,
}

impl PrismCollider {
    pub fn for_part(part: &Part) -> Self {
        Self::new(part.peg_prisms(), &part.hole_prisms())
    }

    pub fn new(peg: Vec<Prism>, block: &[Prism]) -> Self {
        let mut slabs: Vec<Slab> = Vec::new();
        for prism in block {
            let polygon = Polygon::new(prism.outline.clone());
            match slabs
                .iter_mut()
                .find(|s| s.z_min == prism.z_min && s.z_max == prism.z_max)
            {
                Some(slab) => slab.pieces.push(polygon),
                None => slabs.push(Slab {
                    z_min: prism.z_min,
                    z_max: prism.z_max,
                    pieces: vec![polygon],
                }),
            }
        }
        Self { peg, slabs }
    }

    /// [`Self::intersects`] at a pose vector `[x, y, z, alpha, beta, gamma]` (mm, deg; the
    /// manifold's form).
    pub fn intersects_at(&self, pose: &[f64; 6]) -> bool {
        let mut peg_in_hole = PoseVec(*pose).to_isometry();
        peg_in_hole.translation.vector *= 1e3; // the pose vector's isometry is in metres
        self.intersects(&peg_in_hole)
    }

    /// Whether the peg, at `peg_in_hole` (the peg frame in the hole frame, mm), touches or
    /// overlaps the block.
    pub fn intersects(&self, peg_in_hole: &Isometry3<f64>) -> bool {
        let mut corners: Vec<Point3<f64>> = Vec::with_capacity(32);
        let mut section: Vec<Point2> = Vec::with_capacity(64);
        let mut hull: Vec<Point2> = Vec::with_capacity(64);
        for prism in &self.peg {
            corners.clear();
            for z in [prism.z_min, prism.z_max] {
                corners.extend(
                    prism
                        .outline
                        .iter()
                        .map(|p| peg_in_hole * Point3::new(p[0], p[1], z)),
                );
            }
            let (z_lo, z_hi) = corners
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
                    (lo.min(c.z), hi.max(c.z))
                });
            for slab in &self.slabs {
                if z_hi < slab.z_min || z_lo > slab.z_max {
                    continue;
                }
                projected_section(&corners, slab.z_min, slab.z_max, &mut section);
                if section.is_empty() {
                    continue;
                }
                convex_hull(&mut section, &mut hull);
                let (lo, hi) = bounds(&hull);
                for piece in &slab.pieces {
                    let disjoint_bounds = hi[0] < piece.lo[0]
                        || piece.hi[0] < lo[0]
                        || hi[1] < piece.lo[1]
                        || piece.hi[1] < lo[1];
                    if !disjoint_bounds && !separated(&hull, piece) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// The xy of the prism's part between the planes `z_min` and `z_max`: its corners inside
/// the slab and its edges' crossings of the planes. `corners` is the bottom ring, then the
/// top ring, as [`Prism::vertices`] orders them.
pub(crate) fn projected_section(
    corners: &[Point3<f64>],
    z_min: f64,
    z_max: f64,
    out: &mut Vec<Point2>,
) {
    out.clear();
    let n = corners.len() / 2;
    out.extend(
        corners
            .iter()
            .filter(|c| c.z >= z_min && c.z <= z_max)
            .map(|c| [c.x, c.y]),
    );
    let edges = (0..n).flat_map(|i| {
        let j = (i + 1) % n;
        [(i, j), (n + i, n + j), (i, n + i)]
    });
    for (a, b) in edges {
        let (a, b) = (&corners[a], &corners[b]);
        for plane in [z_min, z_max] {
            // Strictly on opposite sides, so `b.z != a.z`.
            if (a.z - plane) * (b.z - plane) < 0.0 {
                let s = (plane - a.z) / (b.z - a.z);
                out.push([a.x + s * (b.x - a.x), a.y + s * (b.y - a.y)]);
            }
        }
    }
}

/// Andrew's monotone chain; `hull` gets the counter-clockwise hull of `points` (one point
/// or two for degenerate input). Sorts `points`.
pub(crate) fn convex_hull(points: &mut [Point2], hull: &mut Vec<Point2>) {
    hull.clear();
    points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    if points.len() < 3 {
        hull.extend_from_slice(points);
        return;
    }
    let turn = |o: &Point2, a: &Point2, b: &Point2| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    for p in points.iter() {
        while hull.len() >= 2 && turn(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(*p);
    }
    let lower = hull.len() + 1;
    for p in points.iter().rev().skip(1) {
        while hull.len() >= lower && turn(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(*p);
    }
    hull.pop(); // the first point again
}

fn edge_normals(vertices: &[Point2]) -> impl Iterator<Item = Point2> + '_ {
    let n = vertices.len();
    (0..n).map(move |i| {
        let (a, b) = (vertices[i], vertices[(i + 1) % n]);
        [b[1] - a[1], a[0] - b[0]]
    })
}

fn bounds(points: &[Point2]) -> (Point2, Point2) {
    points.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    )
}

/// Whether an axis separates the convex hull `hull` from `piece` (strictly: touching is
/// not separated).
fn separated(hull: &[Point2], piece: &Polygon) -> bool {
    let extent = |points: &[Point2], axis: &Point2| {
        points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                let d = p[0] * axis[0] + p[1] * axis[1];
                (lo.min(d), hi.max(d))
            })
    };
    let apart = |axis: Point2| {
        let (a_lo, a_hi) = extent(hull, &axis);
        let (b_lo, b_hi) = extent(&piece.vertices, &axis);
        a_hi < b_lo || b_hi < a_lo
    };
    piece.normals.iter().any(|axis| apart(*axis))
        || (hull.len() >= 2 && edge_normals(hull).any(apart))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_inner_and_repeated_points() {
        let mut points = vec![
            [0.0, 0.0],
            [1.0, 0.0],
            [0.5, 0.5],
            [1.0, 1.0],
            [0.0, 1.0],
            [1.0, 0.0],
            [0.5, 0.0],
        ];
        let mut hull = Vec::new();
        convex_hull(&mut points, &mut hull);
        assert_eq!(hull, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    }

    fn unit_cube_block() -> PrismCollider {
        let square = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let peg = vec![Prism {
            outline: square.clone(),
            z_min: 0.0,
            z_max: 1.0,
        }];
        let block = [Prism {
            outline: square,
            z_min: -1.0,
            z_max: 0.0,
        }];
        PrismCollider::new(peg, &block)
    }

    #[test]
    fn cube_on_cube_touches_above_is_free_and_below_overlaps() {
        let c = unit_cube_block();
        assert!(c.intersects(&Isometry3::translation(0.0, 0.0, 0.0)));
        assert!(!c.intersects(&Isometry3::translation(0.0, 0.0, 1e-9)));
        assert!(c.intersects(&Isometry3::translation(0.5, 0.5, -0.5)));
        assert!(!c.intersects(&Isometry3::translation(1.0 + 1e-9, 0.0, -0.5)));
        assert!(c.intersects(&Isometry3::translation(1.0, 0.0, -0.5)));
    }

    #[test]
    fn a_tilted_corner_dipping_below_the_top_face_is_caught() {
        let c = unit_cube_block();
        // Rotated 45 deg about the x axis through the origin, the peg's edge y = 0, z = 0
        // stays on the top face; lifted by 0.1 it clears it; sunk 0.05 it cuts into the
        // block near its far edge y = 1, and clears that edge once moved past it.
        let tilt =
            nalgebra::UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_4, 0.0, 0.0);
        let at = |x: f64, y: f64, z: f64| {
            Isometry3::from_parts(nalgebra::Translation3::new(x, y, z), tilt)
        };
        assert!(c.intersects(&at(0.0, 0.0, 0.0)));
        assert!(!c.intersects(&at(0.0, 0.0, 0.1)));
        assert!(c.intersects(&at(0.0, 0.9, -0.05)));
        assert!(!c.intersects(&at(0.0, 1.1, -0.05)));
    }
}
