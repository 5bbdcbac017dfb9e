//! Exact projection: onto the contact boundary itself, from the part's geometry
//! ([`PrismCollider`]), with no sampling.
//!
//! The kd-tree and the MLP project onto a sampled manifold; between samples the nearest
//! one lies about the sample spacing off the surface, and Algorithm 1 follows that
//! offset (measured in docs/manifold.md: registered from the true hole, simulated gear
//! observations ended 0.6-2 deg off with the kd-tree over 80,000 or 320,000 samples,
//! 0.07 deg with this projection). This is the limit those approximate: the manifold
//! policy with `projection: {kind: exact}` shows what the observations themselves allow.
//!
//! A pose `q` at depth `z` is projected along the ray from the aligned pose at that depth
//! (free: the clearance surrounds it), as the geometric sampler draws its samples: the
//! boundary point is where the ray first meets the block, found by bisection. That foot
//! is not the nearest boundary point in the metric, so use it with
//! [`crate::registration::Solver::PointToPlane`], which only needs a point on the surface
//! and the normal there: the normal is the gradient of the distance along the ray beyond
//! the boundary, by forward differences.

use super::{Projection, ProjectionError, SurfacePoint, map_on_cores};
use crate::manifold::Pose6;
use crate::part::Part;
use crate::part::collide::PrismCollider;

/// Bisection stops when the bracket is this short along the ray, mm + deg.
const TOLERANCE: f64 = 1e-6;
/// The same for a network's training targets: a ten-thousandth of the paper's accuracy,
/// seven fewer bisections than [`TOLERANCE`] per target.
const TARGET_TOLERANCE: f64 = 1e-4;
/// Forward-difference step of the normal, mm and deg.
const NORMAL_STEP: f64 = 1e-3;
/// A ray is followed out to this many times its length before it counts as free.
const MAX_REACH: f64 = 64.0;
/// Queries per thread below which a batch stays on one core.
const PER_THREAD_MIN: usize = 16;

#[derive(Debug, Clone)]
pub struct ExactProjection {
    collider: PrismCollider,
}

/// Where a ray meets the boundary: the point, and how far beyond it the query lies along
/// the ray (mm + deg; negative when the query is free, short of the boundary).
#[derive(Debug, Clone, Copy)]
struct Crossing {
    point: Pose6,
    beyond: f64,
    /// The crossing's parameter along the ray (query at 1), to start a nearby search.
    at: f64,
    /// Whether the ray meets the block at all (not on the axis, not free as far as it goes).
    met: bool,
}

impl ExactProjection {
    pub fn new(part: &Part) -> Self {
        Self {
            collider: PrismCollider::for_part(part),
        }
    }

    /// The first contact on the ray from the aligned pose at `q`'s depth through `q`,
    /// searched near the parameter `hint` first when given.
    fn crossing(&self, q: &Pose6, hint: Option<f64>) -> Crossing {
        self.crossing_within(q, hint, TOLERANCE)
    }

    /// [`Self::crossing`], bisected until the bracket is `tolerance` long.
    fn crossing_within(&self, q: &Pose6, hint: Option<f64>, tolerance: f64) -> Crossing {
        let anchor: Pose6 = [0.0, 0.0, q[2], 0.0, 0.0, 0.0];
        let at = |s: f64| -> Pose6 { std::array::from_fn(|i| anchor[i] + s * (q[i] - anchor[i])) };
        let length = (0..6)
            .map(|i| (q[i] - anchor[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        if length == 0.0 || self.collider.intersects_at(&anchor) {
            // On the axis (no ray) or below a blind hole's floor: the query stands for
            // its own projection.
            return Crossing {
                point: *q,
                beyond: 0.0,
                at: 1.0,
                met: false,
            };
        }
        let tolerance = tolerance / length;
        let bracket = hint.and_then(|h| {
            let (lo, hi) = (h * (1.0 - 1e-2), h * (1.0 + 1e-2));
            (!self.collider.intersects_at(&at(lo)) && self.collider.intersects_at(&at(hi)))
                .then_some((lo, hi))
        });
        let (mut free, mut hit) = match bracket {
            Some(b) => b,
            None => {
                let mut hit = 1.0;
                while !self.collider.intersects_at(&at(hit)) {
                    if hit >= MAX_REACH {
                        // Free as far as it goes (above the mouth, say): no boundary on
                        // this ray, so the query constrains nothing (a zero normal).
                        return Crossing {
                            point: *q,
                            beyond: 0.0,
                            at: 1.0,
                            met: false,
                        };
                    }
                    hit *= 2.0;
                }
                (0.0, hit)
            }
        };
        while hit - free > tolerance {
            let mid = 0.5 * (free + hit);
            if self.collider.intersects_at(&at(mid)) {
                hit = mid;
            } else {
                free = mid;
            }
        }
        Crossing {
            point: at(free),
            beyond: (1.0 - free) * length,
            at: free,
            met: true,
        }
    }

    /// How far from the aligned pose at each query's depth the boundary lies in the
    /// query's direction (mm + deg, every coordinate but z): `None` on the axis and where
    /// the ray never meets the block (above the mouth, say). What a ray-radius MLP learns.
    pub fn ray_radii(&self, queries: &[Pose6]) -> Vec<Option<f64>> {
        map_on_cores(queries, PER_THREAD_MIN, |q| {
            let crossing = self.crossing_within(q, None, TARGET_TOLERANCE);
            crossing.met.then(|| radial_length(q) * crossing.at)
        })
    }
    /// The crossing's ray parameter for `q` if its boundary point were `point`.
    fn parameter_of(q: &Pose6, point: &Pose6) -> Option<f64> {
        let along = |p: &Pose6| {
            (0..6)
                .filter(|&i| i != 2)
                .map(|i| p[i] * p[i])
                .sum::<f64>()
                .sqrt()
        };
        let length = along(q);
        (length > 0.0).then(|| along(point) / length)
    }

    fn surface_point(&self, q: &Pose6, hint: Option<f64>) -> SurfacePoint {
        let here = self.crossing(q, hint);
        let mut gradient = [0.0; 6];
        for (k, slope) in gradient.iter_mut().enumerate() {
            let mut moved = *q;
            moved[k] += NORMAL_STEP;
            *slope = (self.crossing(&moved, Some(here.at)).beyond - here.beyond) / NORMAL_STEP;
        }
        let norm = gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
        SurfacePoint::new(
            here.point,
            if norm > 0.0 {
                gradient.map(|g| g / norm)
            } else {
                [0.0; 6]
            },
        )
    }
}

/// A pose's distance from the aligned pose at its depth: every coordinate but z.
pub fn radial_length(q: &Pose6) -> f64 {
    (0..6)
        .filter(|&k| k != 2)
        .map(|k| q[k] * q[k])
        .sum::<f64>()
        .sqrt()
}

impl Projection for ExactProjection {
    fn project(&self, queries: &[Pose6]) -> Result<Vec<Pose6>, ProjectionError> {
        Ok(map_on_cores(queries, PER_THREAD_MIN, |q| {
            self.crossing(q, None).point
        }))
    }

    fn project_onto_surface(
        &self,
        queries: &[Pose6],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        Ok(map_on_cores(queries, PER_THREAD_MIN, |q| {
            self.surface_point(q, None)
        }))
    }

    /// Starts each crossing's search near the previous one's (the bracket is checked, so
    /// a hint that is off only costs the full search).
    fn project_onto_surface_near(
        &self,
        queries: &[Pose6],
        previous: &[SurfacePoint],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        if previous.len() != queries.len() {
            return self.project_onto_surface(queries);
        }
        let hinted: Vec<(Pose6, Option<f64>)> = queries
            .iter()
            .zip(previous)
            .map(|(q, p)| (*q, Self::parameter_of(q, &p.point)))
            .collect();
        Ok(map_on_cores(&hinted, PER_THREAD_MIN, |(q, hint)| {
            self.surface_point(q, *hint)
        }))
    }

    fn name(&self) -> &'static str {
        "exact"
    }
}
