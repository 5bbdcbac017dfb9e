//! Parts shared by the integration tests: the paper's three and two held-out user
//! polygons (a convex hexagon and a non-convex L).

#![allow(dead_code, clippy::unwrap_used)]

use policies::part::{Part, PartError, PartKind, PartSpec, Point2};

pub fn builtin(kind: PartKind, clearance: f64) -> Part {
    Part::build(&PartSpec::builtin(kind, clearance)).unwrap()
}

pub fn polygon_part(points: Vec<Point2>, clearance: f64) -> Result<Part, PartError> {
    let mut spec = PartSpec::builtin(PartKind::Polygon, clearance);
    spec.polygon = Some(points);
    Part::build(&spec)
}

/// The cross, gear and extrusion at the paper's clearances, the hexagon (r 12 mm, 0.2 mm)
/// and the L (20 mm, 8 mm arms, 0.5 mm).
pub fn all_parts() -> Vec<(&'static str, Part)> {
    let hexagon: Vec<Point2> = (0..6)
        .map(|k| {
            let a = f64::from(k) * std::f64::consts::PI / 3.0;
            [12.0 * a.cos(), 12.0 * a.sin()]
        })
        .collect();
    let ell = vec![
        [-10.0, -10.0],
        [10.0, -10.0],
        [10.0, -2.0],
        [-2.0, -2.0],
        [-2.0, 10.0],
        [-10.0, 10.0],
    ];
    vec![
        ("cross", builtin(PartKind::Cross, 0.1)),
        ("gear", builtin(PartKind::Gear, 0.3)),
        ("extrusion", builtin(PartKind::Extrusion, 1.0)),
        ("hexagon", polygon_part(hexagon, 0.2).unwrap()),
        ("ell", polygon_part(ell, 0.5).unwrap()),
    ]
}
