//! The capture region: the offsets of the peg from the hole axis at which it is free at
//! a given depth below the mouth, so that a peg pressed onto the block there can drop to
//! that depth. A search finds the hole only if its pattern visits this region; its size
//! sets the pattern's step (spiral pitch, yaw step).
//!
//! Computed on the exact pieces with [`PrismCollider`]: along each offset alone (the
//! others zero) by bisection, and the x-y section at zero rotation by a grid.

use super::Part;
use super::collide::PrismCollider;

/// Offsets are found to this width (mm or deg).
const TOLERANCE: f64 = 1e-5;
/// Cells per axis of the x-y grid.
const GRID: usize = 201;

/// The capture region at one depth: half-widths of the free interval along each offset
/// alone (the free interval is symmetric for symmetric parts; the smaller side is
/// reported otherwise), and the x-y section's area at zero rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureRegion {
    pub depth_mm: f64,
    pub x_mm: f64,
    pub y_mm: f64,
    pub yaw_deg: f64,
    pub alpha_deg: f64,
    pub beta_deg: f64,
    /// Free area in x-y at zero rotation, mm^2 (grid estimate, to a cell).
    pub xy_area_mm2: f64,
}

impl CaptureRegion {
    /// The radius of a disc with the x-y section's area.
    pub fn xy_disc_radius_mm(&self) -> f64 {
        (self.xy_area_mm2 / std::f64::consts::PI).sqrt()
    }
}

/// The capture region of `part` with the tip `depth_mm` below the mouth.
pub fn capture_region(part: &Part, depth_mm: f64) -> CaptureRegion {
    let collider = PrismCollider::for_part(part);
    let free = |offset: [f64; 6]| !collider.intersects_at(&offset);
    // Along axis `k` in direction `sign`: the largest free offset, searching out to
    // `reach` (mm or deg). Zero if the aligned pose is not free (deeper than the hole).
    let along = |k: usize, sign: f64, reach: f64| -> f64 {
        let at = |s: f64| {
            let mut offset = [0.0, 0.0, -depth_mm, 0.0, 0.0, 0.0];
            offset[k] = sign * s;
            offset
        };
        if !free(at(0.0)) {
            return 0.0;
        }
        let (mut lo, mut hi) = (0.0, reach);
        if free(at(hi)) {
            return reach;
        }
        while hi - lo > TOLERANCE {
            let mid = 0.5 * (lo + hi);
            if free(at(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    };
    let c = part.spec.clearance_mm;
    let half_width = |k: usize, reach: f64| along(k, 1.0, reach).min(along(k, -1.0, reach));
    let (x_mm, y_mm) = (half_width(0, 10.0 * c), half_width(1, 10.0 * c));
    // Twice the axes' reach: a section that bulges along a diagonal is not cut off.
    let extent = 2.0 * x_mm.max(y_mm).max(TOLERANCE);
    let step = 2.0 * extent / (GRID - 1) as f64;
    let cells = (0..GRID)
        .flat_map(|i| (0..GRID).map(move |j| (i, j)))
        .filter(|&(i, j)| {
            let x = -extent + i as f64 * step;
            let y = -extent + j as f64 * step;
            free([x, y, -depth_mm, 0.0, 0.0, 0.0])
        })
        .count();
    CaptureRegion {
        depth_mm,
        x_mm,
        y_mm,
        yaw_deg: half_width(5, 45.0),
        alpha_deg: half_width(3, 45.0),
        beta_deg: half_width(4, 45.0),
        xy_area_mm2: cells as f64 * step * step,
    }
}
