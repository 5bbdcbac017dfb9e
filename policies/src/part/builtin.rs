//! The built-in profiles: the paper's three industrial parts, parameterised.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use super::profile::Point2;

/// A plus-shaped profile: two bars of `arm_width_mm` crossing at the centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrossSpec {
    /// Tip-to-tip size of each bar (the paper's cross is about 26 mm across).
    pub span_mm: f64,
    pub arm_width_mm: f64,
}

impl Default for CrossSpec {
    fn default() -> Self {
        Self {
            span_mm: 26.0,
            arm_width_mm: 8.0,
        }
    }
}

/// A spur-gear-like profile with trapezoidal teeth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GearSpec {
    pub teeth: u32,
    pub tip_diameter_mm: f64,
    pub root_diameter_mm: f64,
}

impl Default for GearSpec {
    fn default() -> Self {
        Self {
            teeth: 12,
            tip_diameter_mm: 24.0,
            root_diameter_mm: 19.0,
        }
    }
}

/// A square aluminium T-slot extrusion profile with one slot per side (centre bore
/// omitted: it never touches the hole).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExtrusionSpec {
    pub size_mm: f64,
    /// Width of the slot opening at the surface.
    pub slot_opening_mm: f64,
    /// Thickness of the lips either side of the opening.
    pub lip_mm: f64,
    /// Width and depth of the wide chamber behind the lips.
    pub chamber_width_mm: f64,
    pub chamber_depth_mm: f64,
}

impl Default for ExtrusionSpec {
    fn default() -> Self {
        Self {
            size_mm: 20.0,
            slot_opening_mm: 6.2,
            lip_mm: 1.8,
            chamber_width_mm: 9.0,
            chamber_depth_mm: 3.0,
        }
    }
}

pub fn cross(spec: &CrossSpec) -> Vec<Point2> {
    let (r, a) = (spec.span_mm / 2.0, spec.arm_width_mm / 2.0);
    vec![
        [r, -a],
        [r, a],
        [a, a],
        [a, r],
        [-a, r],
        [-a, a],
        [-r, a],
        [-r, -a],
        [-a, -a],
        [-a, -r],
        [a, -r],
        [a, -a],
    ]
}

pub fn gear(spec: &GearSpec) -> Vec<Point2> {
    let n = spec.teeth.max(1) as usize;
    let (rt, rr) = (spec.tip_diameter_mm / 2.0, spec.root_diameter_mm / 2.0);
    let pitch = 2.0 * PI / n as f64;
    // Fractions of one tooth pitch: root land, rising flank, tip land, falling flank.
    let (root, flank, tip) = (0.35, 0.15, 0.35);
    let polar = |r: f64, a: f64| [r * a.cos(), r * a.sin()];
    let mut pts = Vec::with_capacity(4 * n);
    for i in 0..n {
        let a0 = i as f64 * pitch - pitch * root / 2.0;
        pts.push(polar(rr, a0));
        pts.push(polar(rr, a0 + pitch * root));
        pts.push(polar(rt, a0 + pitch * (root + flank)));
        pts.push(polar(rt, a0 + pitch * (root + flank + tip)));
    }
    pts
}

pub fn extrusion(spec: &ExtrusionSpec) -> Vec<Point2> {
    let h = spec.size_mm / 2.0;
    let (o, c) = (spec.slot_opening_mm / 2.0, spec.chamber_width_mm / 2.0);
    let lip_in = h - spec.lip_mm;
    let bottom = lip_in - spec.chamber_depth_mm;
    // One side (the +x face, walked upwards), then rotated by 90 deg for the others.
    let side = [
        [h, -h],
        [h, -o],
        [lip_in, -o],
        [lip_in, -c],
        [bottom, -c],
        [bottom, c],
        [lip_in, c],
        [lip_in, o],
        [h, o],
    ];
    let mut pts = Vec::with_capacity(36);
    for k in 0..4 {
        let (s, co) = (k as f64 * PI / 2.0).sin_cos();
        for p in side {
            pts.push([co * p[0] - s * p[1], s * p[0] + co * p[1]]);
        }
    }
    pts
}
