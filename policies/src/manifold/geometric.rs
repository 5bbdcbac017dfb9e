//! The geometric sampler: exact contact poses from the part's convex pieces.
//!
//! For a uniform random pose `q` in the region, the aligned pose `a` at the same depth
//! (x = y = alpha = beta = gamma = 0) is free: the clearance surrounds it. The segment
//! from `a` towards `q` (extended to the region's edge if `q` is free) crosses the
//! contact boundary; bisection finds the crossing to 1e-5 (mm / deg), and the free end of
//! the final bracket is kept, so every sample is within a fraction of a micrometre of
//! touching. Rays that stay free to the region's edge are discarded.

use nalgebra::Isometry3;
use parry3d_f64::math::{Pose, Rot3, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::Compound;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{ManifoldError, ManifoldSpec, Pose6, Sampler};
use crate::part::Part;
use crate::pose::PoseVec;

/// Bracket width at which bisection stops, in mm and deg.
const TOLERANCE: f64 = 1e-5;

#[derive(Debug)]
pub struct GeometricSampler {
    peg: Compound,
    hole: Compound,
}

/// parry pose (mm) of a pose vector (mm, deg).
pub fn parry_pose(pose: &Pose6) -> Pose {
    let iso: Isometry3<f64> = PoseVec(*pose).to_isometry();
    let t = iso.translation.vector * 1e3;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        Rot3::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

impl GeometricSampler {
    /// Both parts as parry compounds, after one query of each kind: parry answers
    /// `Unsupported` only for a pair of shape types it has no algorithm for, which depends
    /// on the types alone, so if these succeed every later query does.
    pub fn new(part: &Part) -> Result<Self, ManifoldError> {
        let sampler = Self {
            peg: part.peg_compound()?,
            hole: part.hole_compound()?,
        };
        let (peg, hole, at) = (&sampler.peg, &sampler.hole, Pose::IDENTITY);
        query::intersection_test(&at, peg, &at, hole)
            .and_then(|_| query::distance(&at, peg, &at, hole))
            .map_err(|e| ManifoldError::Sampling(format!("parry cannot query these parts: {e}")))?;
        Ok(sampler)
    }

    pub fn collides(&self, pose: &Pose6) -> bool {
        // Unreachable `Err` (checked in `new`); counting it as a collision keeps the
        // bisection conservative.
        query::intersection_test(&parry_pose(pose), &self.peg, &Pose::IDENTITY, &self.hole)
            .map(|hit| hit.intersecting)
            .unwrap_or(true)
    }

    /// Distance between peg and hole at `pose`, mm (0 when touching or overlapping).
    pub fn distance(&self, pose: &Pose6) -> f64 {
        // Unreachable `Err`, as in `collides`.
        query::distance(&parry_pose(pose), &self.peg, &Pose::IDENTITY, &self.hole)
            .map(|d| d.distance)
            .unwrap_or(0.0)
    }

    /// The free end of the bracket around the first collision on `from -> to`.
    fn boundary(&self, from: &Pose6, to: &Pose6) -> Pose6 {
        let at = |s: f64| -> Pose6 { std::array::from_fn(|k| from[k] + s * (to[k] - from[k])) };
        let length = (0..6)
            .map(|k| (to[k] - from[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let (mut free, mut hit) = (0.0, 1.0);
        while (hit - free) * length > TOLERANCE {
            let mid = 0.5 * (free + hit);
            if self.collides(&at(mid)) {
                hit = mid;
            } else {
                free = mid;
            }
        }
        at(free)
    }

    /// One contact pose from a random direction, or None if the ray stays free.
    fn try_sample(&self, rng: &mut ChaCha8Rng, spec: &ManifoldSpec) -> Option<Pose6> {
        let r = &spec.region;
        let z = rng.random_range(-r.max_depth_mm..=r.min_depth_mm);
        let q: Pose6 = [
            rng.random_range(-r.xy_mm..=r.xy_mm),
            rng.random_range(-r.xy_mm..=r.xy_mm),
            z,
            rng.random_range(-r.rotation_deg..=r.rotation_deg),
            rng.random_range(-r.rotation_deg..=r.rotation_deg),
            rng.random_range(-r.rotation_deg..=r.rotation_deg),
        ];
        let anchor: Pose6 = [0.0, 0.0, z, 0.0, 0.0, 0.0];
        if self.collides(&anchor) {
            return None; // only below the floor of a blind hole
        }
        let end = if self.collides(&q) {
            q
        } else {
            // Extend the ray to the region's box edge: a free q may still lie inside.
            let scale = (0..6)
                .filter(|&k| k != 2)
                .map(|k| {
                    let bound = if k < 2 { r.xy_mm } else { r.rotation_deg };
                    if q[k].abs() > 0.0 {
                        bound / q[k].abs()
                    } else {
                        f64::INFINITY
                    }
                })
                .fold(f64::INFINITY, f64::min);
            let far: Pose6 = std::array::from_fn(|k| if k == 2 { z } else { q[k] * scale });
            if !self.collides(&far) {
                return None;
            }
            far
        };
        Some(self.boundary(&anchor, &end))
    }
}

impl Sampler for GeometricSampler {
    fn sample(
        &mut self,
        spec: &ManifoldSpec,
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Pose6>, ManifoldError> {
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let mut poses = Vec::with_capacity(spec.count);
        let mut misses = 0usize;
        while poses.len() < spec.count {
            match self.try_sample(&mut rng, spec) {
                Some(p) => {
                    poses.push(p);
                    if poses.len() % 1000 == 0 {
                        progress(poses.len());
                    }
                }
                None => {
                    misses += 1;
                    if misses > 100 * spec.count.max(100) {
                        return Err(ManifoldError::Sampling(format!(
                            "only {} contact poses after {misses} free rays: the region \
                             (manifold.region) never reaches the walls",
                            poses.len()
                        )));
                    }
                }
            }
        }
        progress(poses.len());
        Ok(poses)
    }
}
