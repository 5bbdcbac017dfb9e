#![allow(clippy::unwrap_used)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::clearance::{NEAR_MM, crosses, outside_at_nearest};
use super::fit::{REFINED_SEEDS, grid_poses, seeds_in_order};
use super::*;
use crate::part::collide::PrismCollider;
use crate::part::profile::{bounds, inside_convex, segment_distance, segment_offset_at};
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
