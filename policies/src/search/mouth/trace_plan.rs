//! Which corner of the tilted peg traces the mouth, and in which directions.

use nalgebra::Vector3;

use crate::part::profile::Point2;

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
pub(super) fn cap_spread(profile: &[Point2], cap_mm: f64, degrees: f64) -> f64 {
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
