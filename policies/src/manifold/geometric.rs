//! The geometric sampler: exact contact poses from the part's convex pieces.
//!
//! At a uniform random depth, the aligned pose `a` (x = y = alpha = beta = gamma = 0) is
//! free: the clearance surrounds it. A ray from `a` (extended to the region's edge if its
//! end is free) crosses the contact boundary; bisection finds the crossing to 1e-5
//! (mm / deg), and the free end of the final bracket is kept, so every sample is within a
//! fraction of a micrometre of touching. Rays that stay free to the region's edge are
//! discarded.
//!
//! Ray directions ([`RayDirections`]) are drawn uniform in the region's box (`region`,
//! the default), or in proportion to the free space at the sample's depth
//! (`free_space`, [`FreeExtents`]): uniform in the box of how far the peg is free along
//! each offset alone. From the region's box (5 mm against 8 deg) nearly every ray meets
//! the +-0.3 mm translation wall at a fraction of a degree of tilt, so the boundary's
//! tilted corners, where a collection that swings the peg to both walls observes it,
//! hold few samples (docs/manifold.md measures both).
//!
//! The intersection test is [`PrismCollider`] (exact, in 2-D, for prisms); parry3d's
//! compounds give distances and are the reference the tests compare it with. Sampling
//! runs on every core: the poses come in chunks of [`CHUNK`], chunk `k` drawn from its
//! own ChaCha stream `k` of the spec's seed, so the manifold is the same whatever the
//! number of threads.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

use nalgebra::Isometry3;
use parry3d_f64::math::{Pose, Rot3, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::Compound;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{ManifoldError, ManifoldSpec, Pose6, RayDirections, Sampler};
use crate::part::Part;
use crate::part::collide::PrismCollider;
use crate::pose::PoseVec;

/// Bracket width at which bisection stops, in mm and deg.
const TOLERANCE: f64 = 1e-5;

/// Poses per chunk: the unit of work of one thread, and of one random stream.
pub const CHUNK: usize = 1000;

/// Depth step of the free-extent table, mm, and the bisection tolerance of its entries
/// (mm / deg): it scales ray directions only, so it need not be fine.
const EXTENT_STEP_MM: f64 = 0.25;
const EXTENT_TOLERANCE: f64 = 1e-3;

/// How far the aligned peg is free along each offset alone (x, y, alpha, beta, gamma;
/// mm and deg, at most the region's bounds), every [`EXTENT_STEP_MM`] of depth over the
/// region: with [`RayDirections::FreeSpace`] ray directions are drawn uniform in this box
/// at the sample's depth, so rays reach every side of the boundary, the tilted corners as
/// well as the translation walls.
/// A depth between two rows takes the larger entry of each pair, so a direction is never
/// narrower than the free space on either side of it.
#[derive(Debug)]
struct FreeExtents {
    top_z: f64,
    rows: Vec<[f64; 5]>,
}

impl FreeExtents {
    fn new(sampler: &GeometricSampler, region: &super::Region) -> Self {
        let top_z = region.min_depth_mm;
        let span = (region.max_depth_mm + region.min_depth_mm).max(0.0);
        let count = (span / EXTENT_STEP_MM).ceil() as usize + 1;
        let rows = (0..count)
            .map(|i| {
                let z = (top_z - i as f64 * EXTENT_STEP_MM).max(-region.max_depth_mm);
                let bounds = [
                    region.xy_mm,
                    region.xy_mm,
                    region.rotation_deg,
                    region.rotation_deg,
                    region.rotation_deg,
                ];
                std::array::from_fn(|j| sampler.free_extent(z, [0, 1, 3, 4, 5][j], bounds[j]))
            })
            .collect();
        Self { top_z, rows }
    }

    fn at(&self, z: f64) -> [f64; 5] {
        let position = ((self.top_z - z) / EXTENT_STEP_MM).max(0.0);
        let below = (position.floor() as usize).min(self.rows.len() - 1);
        let above = (position.ceil() as usize).min(self.rows.len() - 1);
        std::array::from_fn(|j| self.rows[below][j].max(self.rows[above][j]))
    }
}

#[derive(Debug)]
pub struct GeometricSampler {
    collider: PrismCollider,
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
            collider: PrismCollider::for_part(part),
            peg: part.peg_compound()?,
            hole: part.hole_compound()?,
        };
        let (peg, hole, at) = (&sampler.peg, &sampler.hole, Pose::IDENTITY);
        query::intersection_test(&at, peg, &at, hole)
            .and_then(|_| query::distance(&at, peg, &at, hole))
            .map_err(|e| ManifoldError::Sampling(format!("parry cannot query these parts: {e}")))?;
        Ok(sampler)
    }

    /// Whether peg and hole touch or overlap at `pose`.
    pub fn collides(&self, pose: &Pose6) -> bool {
        self.collider.intersects_at(pose)
    }

    /// The same test by parry3d's GJK on the convex polyhedra: the reference.
    pub fn collides_by_gjk(&self, pose: &Pose6) -> bool {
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

    /// How far the aligned pose at depth `z` is free along offset `k` alone (x, y, alpha,
    /// beta, gamma: pose index 0, 1, 3, 4, 5), up to `bound`.
    fn free_extent(&self, z: f64, k: usize, bound: f64) -> f64 {
        let at = |v: f64| -> Pose6 {
            std::array::from_fn(|i| {
                if i == 2 {
                    z
                } else if i == k {
                    v
                } else {
                    0.0
                }
            })
        };
        if !self.collides(&at(bound)) && !self.collides(&at(-bound)) {
            return bound;
        }
        // The smaller side: a ray's direction only needs the scale.
        let (mut free, mut hit) = (0.0, bound);
        while hit - free > EXTENT_TOLERANCE {
            let mid = 0.5 * (free + hit);
            if self.collides(&at(mid)) || self.collides(&at(-mid)) {
                hit = mid;
            } else {
                free = mid;
            }
        }
        hit
    }

    /// One contact pose from a random direction, or None if the ray stays free.
    fn try_sample(
        &self,
        rng: &mut ChaCha8Rng,
        spec: &ManifoldSpec,
        extents: Option<&FreeExtents>,
    ) -> Option<Pose6> {
        let r = &spec.region;
        let z = rng.random_range(-r.max_depth_mm..=r.min_depth_mm);
        let e = extents.map_or(
            [
                r.xy_mm,
                r.xy_mm,
                r.rotation_deg,
                r.rotation_deg,
                r.rotation_deg,
            ],
            |extents| extents.at(z),
        );
        let mut q: Pose6 = [0.0, 0.0, z, 0.0, 0.0, 0.0];
        for (k, extent) in [0, 1, 3, 4, 5].into_iter().zip(e) {
            q[k] = rng.random_range(-extent..=extent);
        }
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

impl GeometricSampler {
    /// Chunk `index`: `len` poses from stream `index` of `seed`, or None after too many
    /// free rays.
    fn chunk(
        &self,
        spec: &ManifoldSpec,
        extents: Option<&FreeExtents>,
        index: usize,
        len: usize,
    ) -> Option<Vec<Pose6>> {
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        rng.set_stream(index as u64);
        let mut poses = Vec::with_capacity(len);
        let mut misses = 0usize;
        while poses.len() < len {
            match self.try_sample(&mut rng, spec, extents) {
                Some(p) => poses.push(p),
                None => {
                    misses += 1;
                    if misses > 100 * len.max(100) {
                        return None;
                    }
                }
            }
        }
        Some(poses)
    }
}

impl Sampler for GeometricSampler {
    fn sample(
        &mut self,
        spec: &ManifoldSpec,
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Pose6>, ManifoldError> {
        let chunks = spec.count.div_ceil(CHUNK);
        let len = |k: usize| CHUNK.min(spec.count - k * CHUNK);
        let threads = std::thread::available_parallelism()
            .map_or(1, usize::from)
            .min(chunks)
            .max(1);
        let extents = match spec.rays {
            RayDirections::Region => None,
            RayDirections::FreeSpace => Some(FreeExtents::new(self, &spec.region)),
        };
        let extents = extents.as_ref();
        let next = AtomicUsize::new(0);
        let failed = AtomicBool::new(false);
        let mut done: Vec<Option<Vec<Pose6>>> = vec![None; chunks];
        let this = &*self;
        std::thread::scope(|scope| {
            let (sender, receiver) = mpsc::channel();
            for _ in 0..threads {
                let sender = sender.clone();
                let (next, failed) = (&next, &failed);
                scope.spawn(move || {
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        if k >= chunks || failed.load(Ordering::Relaxed) {
                            break;
                        }
                        let poses = this.chunk(spec, extents, k, len(k));
                        if poses.is_none() {
                            failed.store(true, Ordering::Relaxed);
                        }
                        if sender.send((k, poses)).is_err() {
                            break;
                        }
                    }
                });
            }
            drop(sender);
            let mut total = 0;
            for (k, poses) in receiver {
                total += poses.as_ref().map_or(0, Vec::len);
                done[k] = poses;
                progress(total);
            }
        });
        if failed.load(Ordering::Relaxed) {
            return Err(ManifoldError::Sampling(format!(
                "more than {} free rays for {CHUNK} contact poses: the region \
                 (manifold.region) never reaches the walls",
                100 * CHUNK
            )));
        }
        Ok(done.into_iter().flatten().flatten().collect())
    }
}
