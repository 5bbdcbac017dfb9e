//! Planar profiles: simple polygons in millimetres, counter-clockwise.

use super::PartError;

/// A point of a profile, `[x, y]` in mm.
pub type Point2 = [f64; 2];

/// A simple polygon, counter-clockwise, without repeated closing vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    vertices: Vec<Point2>,
}

/// Relative tolerance for "zero" areas and collinearity, scaled by the profile size.
const REL_EPS: f64 = 1e-12;

/// Whether every point lies on the line through the first point and the one farthest
/// from it.
fn collinear(vertices: &[Point2], scale: f64) -> bool {
    let p0 = vertices[0];
    let far = vertices.iter().copied().fold(p0, |best, p| {
        if dist(p0, p) > dist(p0, best) {
            p
        } else {
            best
        }
    });
    let d = [far[0] - p0[0], far[1] - p0[1]];
    let length = dist(p0, far).max(f64::MIN_POSITIVE);
    vertices
        .iter()
        .all(|p| ((p[0] - p0[0]) * d[1] - (p[1] - p0[1]) * d[0]).abs() / length <= scale * 1e-9)
}

impl Profile {
    /// Validates `vertices` as a simple polygon and orients it counter-clockwise.
    /// `field` names the scenario field the points came from, for error messages.
    pub fn new(vertices: Vec<Point2>, field: &str) -> Result<Self, PartError> {
        if vertices.len() < 3 {
            return Err(PartError::TooFewPoints {
                field: field.to_owned(),
                count: vertices.len(),
            });
        }
        if let Some(i) = vertices
            .iter()
            .position(|p| !p[0].is_finite() || !p[1].is_finite())
        {
            return Err(PartError::NonFinite {
                field: field.to_owned(),
                index: i,
            });
        }
        let scale = extent_scale(&vertices);
        for i in 0..vertices.len() {
            let j = (i + 1) % vertices.len();
            if dist(vertices[i], vertices[j]) <= scale * 1e-9 {
                return Err(PartError::RepeatedPoint {
                    field: field.to_owned(),
                    index: j,
                });
            }
        }
        let area = signed_area(&vertices);
        let crossing = first_self_intersection(&vertices);
        // Zero area is either collinear points or a figure whose lobes cancel (a symmetric
        // bow-tie): only the first is "collinear".
        if area.abs() <= scale * scale * 1e-9 && (crossing.is_none() || collinear(&vertices, scale))
        {
            return Err(PartError::Degenerate {
                field: field.to_owned(),
            });
        }
        if let Some((a, b)) = crossing {
            return Err(PartError::SelfIntersecting {
                field: field.to_owned(),
                edge_a: a,
                edge_b: b,
            });
        }
        let mut vertices = vertices;
        if area < 0.0 {
            vertices.reverse();
        }
        Ok(Self { vertices })
    }

    pub fn vertices(&self) -> &[Point2] {
        &self.vertices
    }

    /// Area in mm² (positive: the profile is counter-clockwise).
    pub fn area(&self) -> f64 {
        signed_area(&self.vertices)
    }

    /// Axis-aligned bounds `(min, max)` in mm.
    pub fn bounds(&self) -> (Point2, Point2) {
        bounds(&self.vertices)
    }

    /// Whether `p` lies strictly inside (even-odd rule; boundary points are unspecified).
    pub fn contains(&self, p: Point2) -> bool {
        contains(&self.vertices, p)
    }
}

pub fn signed_area(vertices: &[Point2]) -> f64 {
    let n = vertices.len();
    (0..n)
        .map(|i| {
            let a = vertices[i];
            let b = vertices[(i + 1) % n];
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        * 0.5
}

pub fn bounds(vertices: &[Point2]) -> (Point2, Point2) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in vertices {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

pub fn contains(vertices: &[Point2], p: Point2) -> bool {
    contains_over(vertices, 0..vertices.len(), p)
}

/// [`contains`]'s even-odd count over the edges `edges` only (edge i runs from vertex i
/// to i + 1): the full test when they hold every edge a horizontal ray from `p` crosses.
pub fn contains_over(
    vertices: &[Point2],
    edges: impl IntoIterator<Item = usize>,
    p: Point2,
) -> bool {
    let n = vertices.len();
    let mut inside = false;
    for i in edges {
        let a = vertices[i];
        let b = vertices[(i + 1) % n];
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

pub fn dist(a: Point2, b: Point2) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// `(b - a) x (c - a)`: positive when `a, b, c` turn left.
pub fn cross(a: Point2, b: Point2, c: Point2) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn extent_scale(vertices: &[Point2]) -> f64 {
    let (lo, hi) = bounds(vertices);
    (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE)
}

/// The first pair of non-adjacent edges `(i, j)` that touch or cross, if any.
/// Edge `i` runs from vertex `i` to vertex `i + 1`.
pub fn first_self_intersection(vertices: &[Point2]) -> Option<(usize, usize)> {
    let n = vertices.len();
    let eps = extent_scale(vertices).powi(2) * REL_EPS;
    for i in 0..n {
        for j in (i + 1)..n {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            let (a, b) = (vertices[i], vertices[(i + 1) % n]);
            let (c, d) = (vertices[j], vertices[(j + 1) % n]);
            if adjacent {
                // Adjacent edges may only share their common vertex: reject folding back.
                let shared_is_b = j == i + 1;
                let (p, q, r) = if shared_is_b { (a, b, d) } else { (b, a, c) };
                let folds = cross(p, q, r).abs() <= eps && dot_dir(p, q, r) < 0.0;
                if folds {
                    return Some((i, j));
                }
            } else if segments_touch(a, b, c, d, eps) {
                return Some((i, j));
            }
        }
    }
    None
}

/// Positive when the path `p -> q -> r` keeps its direction at `q`, negative when it
/// turns back.
fn dot_dir(p: Point2, q: Point2, r: Point2) -> f64 {
    (q[0] - p[0]) * (r[0] - q[0]) + (q[1] - p[1]) * (r[1] - q[1])
}

fn segments_touch(a: Point2, b: Point2, c: Point2, d: Point2, eps: f64) -> bool {
    let d1 = cross(c, d, a);
    let d2 = cross(c, d, b);
    let d3 = cross(a, b, c);
    let d4 = cross(a, b, d);
    if ((d1 > eps && d2 < -eps) || (d1 < -eps && d2 > eps))
        && ((d3 > eps && d4 < -eps) || (d3 < -eps && d4 > eps))
    {
        return true;
    }
    let on = |p: Point2, q: Point2, r: Point2, o: f64| {
        o.abs() <= eps
            && r[0] >= p[0].min(q[0]) - 1e-12
            && r[0] <= p[0].max(q[0]) + 1e-12
            && r[1] >= p[1].min(q[1]) - 1e-12
            && r[1] <= p[1].max(q[1]) + 1e-12
    };
    on(c, d, a, d1) || on(c, d, b, d2) || on(a, b, c, d3) || on(a, b, d, d4)
}

/// Distance from `p` to the nearest edge of the closed `polygon`, mm.
pub fn distance_to_boundary(polygon: &[Point2], p: Point2) -> f64 {
    let n = polygon.len();
    let (mut least, mut least_squared) = (f64::INFINITY, f64::INFINITY);
    for i in 0..n {
        let (offset, _) = segment_offset_at(polygon[i], polygon[(i + 1) % n], p);
        let squared = offset[0] * offset[0] + offset[1] * offset[1];
        if squared > least_squared * SQUARED_SCREEN {
            continue;
        }
        let d = offset[0].hypot(offset[1]);
        if d < least {
            (least, least_squared) = (d, squared);
        }
    }
    least
}

/// A segment whose squared distance exceeds the best one's by this factor is farther for
/// sure: `hypot` and the square root of the rounded sum of squares agree to a few ulps,
/// so screening on squares skips most `hypot` calls (the mouth fit's largest cost) and
/// leaves every result as the `hypot` comparisons alone give it.
pub const SQUARED_SCREEN: f64 = 1.0 + 1e-9;

/// Distance from `p` to the segment `a b`, mm.
pub fn segment_distance(a: Point2, b: Point2, p: Point2) -> f64 {
    let (offset, _) = segment_offset_at(a, b, p);
    offset[0].hypot(offset[1])
}

/// From the nearest point of the segment `a b` to `p`, and that point's parameter.
pub fn segment_offset_at(a: Point2, b: Point2, p: Point2) -> ([f64; 2], f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let s = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ([p[0] - a[0] - s * dx, p[1] - a[1] - s * dy], s)
}

/// Inside (or on) a counter-clockwise convex polygon.
pub fn inside_convex(hull: &[Point2], p: Point2) -> bool {
    let n = hull.len();
    n >= 3
        && (0..n).all(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clockwise_input_is_reoriented() {
        let cw = vec![[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]];
        let p = Profile::new(cw, "part.polygon").unwrap();
        assert!((p.area() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bow_tie_is_rejected() {
        let bow = vec![[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 1.0]];
        let err = Profile::new(bow, "part.polygon").unwrap_err();
        assert!(matches!(err, PartError::SelfIntersecting { .. }), "{err}");
    }
}
