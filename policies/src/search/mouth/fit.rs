//! The hole pose in the face that best explains the observations: the costs over a grid,
//! the best distinct minima refined by Nelder-Mead, outliers dropped.

use super::{FacePose, MouthFit, MouthModel, MouthObservation, clearance_to};
use crate::optimise::nelder_mead;

impl MouthModel {
    /// [`Self::cost`] over `observations` (a touching one's clearance, a free one's
    /// overlap), the same sum in the same order, or infinity once the running sum
    /// exceeds `limit` (the terms are not negative, so the rest cannot bring it back).
    pub(super) fn cost_below<'o>(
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
    pub(super) fn grid_seeds(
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
    pub(super) fn cost(
        &self,
        observations: &[MouthObservation],
        hole: &FacePose,
        with_free: bool,
    ) -> f64 {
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

/// The fit's grid, `start ± half_range` at `step` (a coordinate whose step is not
/// positive stays at its start), with every third point in each direction (indices into
/// it): a sample whose own seeds bound the cost the full grid's seeds need to be known to.
pub(super) fn grid_poses(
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
pub(super) fn seeds_in_order(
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
pub(super) const REFINED_SEEDS: usize = 6;
/// Minima farther apart than this (mm, mm, deg) are distinct explanations.
pub(super) const DISTINCT: FacePose = [0.2, 0.2, 0.5];
/// A touching observation is an outlier when its residual exceeds this many times the
/// others' root mean square, and this much (mm) ...
pub(super) const OUTLIER_FACTOR: f64 = 4.0;
pub(super) const OUTLIER_MIN_MM: f64 = 0.02;
/// ... and at most this share of them is dropped.
pub(super) const MAX_DROPPED_SHARE: f64 = 0.25;
/// Refinement stops when the simplex's costs agree to this (mm squared).
pub(super) const REFINE_TOLERANCE: f64 = 1e-12;
