//! Exactness of the part geometry: decomposition, clearance and tilt limits (parry3d).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rot3, Vector};
use parry3d_f64::query;
use policies::part::decompose::is_convex;
use policies::part::profile::signed_area;
use policies::part::{Part, PartError, PartKind, PartSpec, Point2};

mod common;
use common::{all_parts, builtin, polygon_part};

/// Area of the intersection of two convex CCW polygons (Sutherland-Hodgman).
fn overlap_area(a: &[Point2], b: &[Point2]) -> f64 {
    let mut poly = a.to_vec();
    for i in 0..b.len() {
        let (p, q) = (b[i], b[(i + 1) % b.len()]);
        let side = |r: Point2| (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
        let mut next = Vec::new();
        for j in 0..poly.len() {
            let (s, e) = (poly[j], poly[(j + 1) % poly.len()]);
            let (ds, de) = (side(s), side(e));
            if ds >= 0.0 {
                next.push(s);
            }
            if (ds >= 0.0) != (de >= 0.0) {
                let t = ds / (ds - de);
                next.push([s[0] + t * (e[0] - s[0]), s[1] + t * (e[1] - s[1])]);
            }
        }
        poly = next;
        if poly.len() < 3 {
            return 0.0;
        }
    }
    signed_area(&poly).max(0.0)
}

fn assert_exact_partition(name: &str, pieces: &[Vec<Point2>], area: f64) {
    let total: f64 = pieces.iter().map(|p| signed_area(p)).sum();
    assert!(
        ((total - area) / area).abs() < 1e-9,
        "{name}: pieces cover {total} mm^2, region is {area} mm^2"
    );
    for (i, p) in pieces.iter().enumerate() {
        assert!(is_convex(p), "{name}: piece {i} is not convex: {p:?}");
        for q in &pieces[i + 1..] {
            let o = overlap_area(p, q);
            assert!(o < 1e-9 * area, "{name}: pieces overlap by {o} mm^2");
        }
    }
}

#[test]
fn pieces_partition_peg_profile_and_hole_block_exactly() {
    for (name, part) in all_parts() {
        assert_exact_partition(name, &part.peg_pieces, part.profile.area());
        let block_area = part.block_mm[0] * part.block_mm[1] - part.hole_outline.area();
        assert_exact_partition(name, &part.block_pieces, block_area);
        for piece in &part.peg_pieces {
            let c = policies::part::decompose::centroid(piece);
            assert!(
                part.profile.contains(c),
                "{name}: peg piece outside the profile"
            );
        }
        for piece in &part.block_pieces {
            let c = policies::part::decompose::centroid(piece);
            assert!(
                !part.hole_outline.contains(c),
                "{name}: block piece inside the hole"
            );
        }
    }
}

fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        Rot3::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

/// Minimum distance between peg at hole-frame pose `h_t_p` and the hole block (mm).
fn peg_hole_distance(part: &Part, h_t_p: &Isometry3<f64>) -> f64 {
    let (peg, hole) = (part.peg_compound().unwrap(), part.hole_compound().unwrap());
    query::distance(&to_pose(h_t_p), &peg, &Pose::IDENTITY, &hole)
        .unwrap()
        .distance
}

fn inserted(depth: f64) -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, -depth)
}

#[test]
fn centred_aligned_peg_is_exactly_the_clearance_from_the_walls() {
    for (name, part) in all_parts() {
        let c = part.spec.clearance_mm;
        for depth in [0.5, 5.0, part.spec.depth_mm - 2.0] {
            let d = peg_hole_distance(&part, &inserted(depth));
            assert!(
                (d - c).abs() < 1e-3,
                "{name} at depth {depth}: distance {d} mm, clearance {c} mm"
            );
        }
    }
}

#[test]
fn peg_moved_beyond_the_clearance_in_any_direction_collides() {
    for (name, part) in all_parts() {
        let shift = part.spec.clearance_mm + 0.01;
        for k in 0..16 {
            let a = k as f64 * std::f64::consts::PI / 8.0;
            let pose = Translation3::new(shift * a.cos(), shift * a.sin(), -5.0);
            let d = peg_hole_distance(
                &part,
                &Isometry3::from_parts(pose, UnitQuaternion::identity()),
            );
            assert_eq!(
                d,
                0.0,
                "{name}: moved {shift} mm at {} deg, still {d} mm free",
                k * 45 / 2
            );
        }
    }
}

/// Largest tilt about an in-plane axis through the tip centre, inserted to `depth`, for a
/// profile whose extreme in the tilt direction is a flat face at `half_width`.
/// The face line at the mouth moves out by `w / cos t + d tan t - w`; it reaches the wall
/// when that equals the clearance (solved by bisection, the left side grows with t).
fn tilt_limit(half_width: f64, depth: f64, clearance: f64) -> f64 {
    let excess = |t: f64| half_width / t.cos() + depth * t.tan() - half_width - clearance;
    let (mut lo, mut hi) = (0.0, 0.5);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if excess(mid) > 0.0 {
            hi = mid
        } else {
            lo = mid
        }
    }
    lo
}

fn tilted(depth: f64, axis: Vector3<f64>, angle: f64) -> Isometry3<f64> {
    inserted(depth) * UnitQuaternion::from_scaled_axis(axis * angle)
}

#[test]
fn tilt_beyond_the_geometric_limit_collides_and_below_it_does_not() {
    let depth = 5.0;
    for (part, half_width) in [
        (builtin(PartKind::Cross, 0.1), 13.0),
        (builtin(PartKind::Extrusion, 1.0), 10.0),
        (builtin(PartKind::Gear, 0.3), f64::NAN),
    ] {
        if half_width.is_nan() {
            continue; // the gear's extremes are tooth tips, not faces: no closed form
        }
        let limit = tilt_limit(half_width, depth, part.spec.clearance_mm);
        for axis in [Vector3::x(), Vector3::y()] {
            for sign in [1.0, -1.0] {
                let below = peg_hole_distance(&part, &tilted(depth, axis, sign * 0.97 * limit));
                let above = peg_hole_distance(&part, &tilted(depth, axis, sign * 1.03 * limit));
                assert!(
                    below > 0.0,
                    "{:?}: {:.4} deg should be free",
                    part.spec.kind,
                    0.97 * limit.to_degrees()
                );
                assert_eq!(
                    above,
                    0.0,
                    "{:?}: {:.4} deg should collide",
                    part.spec.kind,
                    1.03 * limit.to_degrees()
                );
            }
        }
    }
}

/// The cross's twist limit (rad): the arm-end corner (13, 4) swings into the wall
/// y = 4 + c, `13 sin g + 4 cos g = 4 + c` (bisection; the left side grows with g).
fn cross_twist_limit(clearance: f64) -> f64 {
    let excess = |g: f64| 13.0 * g.sin() + 4.0 * g.cos() - 4.0 - clearance;
    let (mut lo, mut hi) = (0.0, 0.3);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if excess(mid) > 0.0 {
            hi = mid
        } else {
            lo = mid
        }
    }
    lo
}

#[test]
fn cross_twist_limit_matches_the_arm_corner() {
    let part = builtin(PartKind::Cross, 0.1);
    let lo = cross_twist_limit(0.1);
    let below = peg_hole_distance(&part, &tilted(5.0, Vector3::z(), 0.97 * lo));
    let above = peg_hole_distance(&part, &tilted(5.0, Vector3::z(), 1.03 * lo));
    assert!(below > 0.0 && above == 0.0, "below {below}, above {above}");
}

#[test]
fn bad_profiles_are_rejected_with_their_field() {
    let bow = vec![[0.0, 0.0], [20.0, 20.0], [20.0, 0.0], [0.0, 10.0]];
    assert!(matches!(
        polygon_part(bow, 0.1),
        Err(PartError::SelfIntersecting { .. })
    ));
    let two = vec![[0.0, 0.0], [10.0, 0.0]];
    assert!(matches!(
        polygon_part(two, 0.1),
        Err(PartError::TooFewPoints { count: 2, .. })
    ));
    let line = vec![[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]];
    assert!(matches!(
        polygon_part(line, 0.1),
        Err(PartError::Degenerate { .. })
    ));
    // The T-slot opening is 6.2 mm: a 3.5 mm clearance closes it from both sides.
    let err = Part::build(&PartSpec::builtin(PartKind::Extrusion, 3.5)).unwrap_err();
    assert!(matches!(err, PartError::ClearanceTooLarge { .. }), "{err}");
    assert!(err.to_string().contains("part.clearance_mm"));
    let err = Part::build(&PartSpec::builtin(PartKind::Cross, -0.1)).unwrap_err();
    assert!(matches!(err, PartError::ClearanceNotPositive { .. }));
    let mut spec = PartSpec::builtin(PartKind::Cross, 0.1);
    spec.block_mm = Some([20.0, 40.0]);
    assert!(matches!(
        Part::build(&spec),
        Err(PartError::BlockTooSmall { .. })
    ));
    spec.block_mm = None;
    spec.polygon = Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
    assert!(matches!(
        Part::build(&spec),
        Err(PartError::WrongSection {
            field: "polygon",
            ..
        })
    ));
}

#[test]
fn capture_region_matches_the_closed_forms() {
    use policies::part::capture::capture_region;
    // At 1 mm depth (the search's engage depth) and at 5 mm.
    for depth in [1.0, 5.0] {
        for (part, half_width) in [
            (builtin(PartKind::Cross, 0.1), 13.0),
            (builtin(PartKind::Extrusion, 1.0), 10.0),
        ] {
            let c = part.spec.clearance_mm;
            let region = capture_region(&part, depth);
            let name = part.spec.kind.name();
            // A flat face each side: translation is free up to the clearance exactly.
            for (axis, value) in [("x", region.x_mm), ("y", region.y_mm)] {
                assert!(
                    (value - c).abs() < 1e-4,
                    "{name} {axis}: {value} mm, clearance {c}"
                );
            }
            // Tilt about the tip: the face line at the mouth reaches the wall.
            let limit = tilt_limit(half_width, depth, c).to_degrees();
            for (axis, value) in [("alpha", region.alpha_deg), ("beta", region.beta_deg)] {
                assert!(
                    (value - limit).abs() < 0.01 * limit,
                    "{name} {axis} at {depth} mm: {value} deg, closed form {limit}"
                );
            }
            // The translation section is about the disc of radius c (exactly, for a
            // convex peg; its corners' circumscribed arcs add a little).
            let disc = std::f64::consts::PI * c * c;
            assert!(
                region.xy_area_mm2 > 0.95 * disc && region.xy_area_mm2 < 1.2 * disc,
                "{name}: x-y area {} mm^2, disc {disc}",
                region.xy_area_mm2
            );
        }
    }
    // The cross's yaw window.
    let cross = builtin(PartKind::Cross, 0.1);
    let lo = cross_twist_limit(0.1);
    let yaw = policies::part::capture::capture_region(&cross, 1.0).yaw_deg;
    assert!(
        (yaw - lo.to_degrees()).abs() < 1e-3,
        "cross yaw capture {yaw} deg, closed form {}",
        lo.to_degrees()
    );
}
