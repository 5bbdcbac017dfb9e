//! Outward offset of a profile by the clearance: the outline of the hole.
//!
//! Straight edges move outward exactly by the clearance. At a convex corner the true
//! offset is a circular arc; it is replaced by the polygon circumscribed about that arc
//! (its edges are tangent to the arc), so no point of the hole wall comes closer to the
//! peg than the clearance. At a concave corner the two offset edges meet at their
//! intersection, which is exactly the clearance from both edges.

use super::PartError;
use super::profile::{Point2, Profile, cross};

/// Largest angle (degrees) of arc replaced by one chord: the circumscribed polygon's
/// vertices lie at most `c / cos(5 deg) - c = 0.0038 c` beyond the arc.
pub const MAX_ARC_STEP_DEG: f64 = 10.0;

/// The profile offset outward by `clearance` mm.
pub fn offset_outward(profile: &Profile, clearance: f64) -> Result<Profile, PartError> {
    if !(clearance.is_finite() && clearance > 0.0) {
        return Err(PartError::ClearanceNotPositive { clearance });
    }
    let v = profile.vertices();
    let n = v.len();
    let normal = |i: usize| -> [f64; 2] {
        let a = v[i];
        let b = v[(i + 1) % n];
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        [dy / len, -dx / len]
    };
    // For each vertex, the offset points it contributes, in order.
    let mut per_vertex: Vec<Vec<Point2>> = Vec::with_capacity(n);
    for i in 0..n {
        let prev = (i + n - 1) % n;
        let n0 = normal(prev);
        let n1 = normal(i);
        let p = v[i];
        let turn = cross(v[prev], p, v[(i + 1) % n]);
        let dot = n0[0] * n1[0] + n0[1] * n1[1];
        let sin = n0[0] * n1[1] - n0[1] * n1[0];
        let at = |nx: f64, ny: f64, r: f64| [p[0] + r * nx, p[1] + r * ny];
        let mut pts = Vec::new();
        if turn > 0.0 && sin > 1e-12 {
            let theta = sin.atan2(dot);
            let steps = (theta.to_degrees() / MAX_ARC_STEP_DEG).ceil().max(1.0) as usize;
            let step = theta / steps as f64;
            let radius = clearance / (step / 2.0).cos();
            let a0 = n0[1].atan2(n0[0]);
            pts.push(at(n0[0], n0[1], clearance));
            for j in 0..steps {
                let a = a0 + (j as f64 + 0.5) * step;
                pts.push(at(a.cos(), a.sin(), radius));
            }
            pts.push(at(n1[0], n1[1], clearance));
        } else if turn < 0.0 && sin < -1e-12 {
            let k = clearance / (1.0 + dot);
            pts.push([p[0] + k * (n0[0] + n1[0]), p[1] + k * (n0[1] + n1[1])]);
        } else {
            pts.push(at(n0[0], n0[1], clearance));
        }
        per_vertex.push(pts);
    }
    // An edge whose offset runs backwards means the clearance swallowed a feature.
    for i in 0..n {
        let j = (i + 1) % n;
        let (a, b) = (v[i], v[j]);
        let (oa, ob) = match (per_vertex[i].last(), per_vertex[j].first()) {
            (Some(oa), Some(ob)) => (*oa, *ob),
            _ => continue,
        };
        let along = (ob[0] - oa[0]) * (b[0] - a[0]) + (ob[1] - oa[1]) * (b[1] - a[1]);
        if along <= 0.0 {
            return Err(PartError::ClearanceTooLarge { clearance, edge: i });
        }
    }
    let outline: Vec<Point2> = per_vertex.into_iter().flatten().collect();
    Profile::new(outline, "part.clearance_mm")
        .map_err(|_| PartError::ClearanceTooLarge { clearance, edge: 0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_grows_by_clearance_on_every_side() {
        let sq = Profile::new(
            vec![[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]],
            "t",
        )
        .unwrap();
        let off = offset_outward(&sq, 0.1).unwrap();
        let (lo, hi) = off.bounds();
        assert!((lo[0] + 1.1).abs() < 1e-12 && (hi[1] - 1.1).abs() < 1e-12);
        // Rounded corners: area between the exact offset and the circumscribed one.
        let exact = 4.0 + 4.0 * 2.0 * 0.1 + std::f64::consts::PI * 0.01;
        assert!(off.area() > exact && off.area() < exact + 1e-3);
    }
}
