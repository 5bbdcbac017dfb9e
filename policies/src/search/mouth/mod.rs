//! The hole's mouth in the plane of the block's top face, for the probe search
//! ([`super::probe`]): which part of the peg is below that face at a measured pose, how
//! far it is from the mouth's walls for a given hole pose in the face, and the hole pose
//! that best explains a set of such poses, some touching the walls and some free.
//!
//! The walls are vertical prisms below the face (z = 0 in the face frame), so a peg whose
//! part below the face is shallower than the hole touches them exactly when the
//! xy-projection of that part meets the block's cross-section outside the hole outline
//! (the argument of [`crate::part::collide`]). The projection is a set of convex hulls,
//! one per peg piece, computed once per observation in the face frame; a candidate hole
//! pose `(x, y, yaw)` in the face only moves the outline. All lengths are mm.
//!
//! The files: [`fit`] (the hole pose from observations: the grid of costs and its
//! refinement), `clearance` (a section's distance to the placed outline's walls),
//! `trace_plan` (which corner traces and in which directions).

mod clearance;
mod fit;
#[cfg(test)]
mod tests;
mod trace_plan;

use nalgebra::{Isometry3, Point3};

use crate::part::Part;
use crate::part::collide::{convex_hull, projected_section};
use crate::part::profile::Point2;
use crate::part::solid::Prism;

use clearance::EdgeGrid;
pub use clearance::{PlacedOutline, clearance_to};
pub use trace_plan::{stylus, trace_directions};

/// The peg's part below the top face at one pose, projected onto the face (face frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    hulls: Vec<Vec<Point2>>,
}

impl Section {
    pub fn is_empty(&self) -> bool {
        self.hulls.is_empty()
    }

    /// Every hull's vertices (face frame, mm).
    pub fn vertices(&self) -> Vec<Point2> {
        self.hulls.iter().flatten().copied().collect()
    }
}

/// One pose of the probe, as the fit reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct MouthObservation {
    pub section: Section,
    /// Pressed against a wall (clearance zero), or moving freely (clearance at least zero).
    pub touching: bool,
}

/// A hole pose in the face frame: x, y (mm) and yaw (deg) about the face normal.
pub type FacePose = [f64; 3];

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MouthFit {
    pub hole_in_face: FacePose,
    /// Root mean square of the residuals at the fit, mm.
    pub rms_mm: f64,
    /// Candidate poses evaluated (grid and refinement).
    pub evaluations: usize,
    /// Touching observations left out as outliers, and those kept.
    pub dropped: usize,
    pub kept: usize,
    /// The best distinct other minimum and its residual (mm): when that is as small as
    /// the best's, the observations do not tell the two apart.
    pub runner_up: Option<(FacePose, f64)>,
}

impl MouthFit {
    /// Whether another pose explains the observations about as well (within `rms_mm`).
    pub fn ambiguous(&self, rms_mm: f64) -> bool {
        self.runner_up.is_some_and(|(_, rms)| rms <= rms_mm)
    }
}

#[derive(Debug, Clone)]
pub struct MouthModel {
    peg: Vec<Prism>,
    /// The hole's cross-section (hole frame, counter-clockwise) with its edges bucketed.
    edges: EdgeGrid,
    depth_mm: f64,
}

impl MouthModel {
    pub fn new(part: &Part) -> Self {
        Self {
            peg: part.peg_prisms(),
            edges: EdgeGrid::new(part.hole_outline.vertices()),
            depth_mm: part.spec.depth_mm,
        }
    }

    /// The part of the peg at `peg_in_face` (peg frame in the face frame, mm) below the
    /// face and above the hole's floor, projected onto the face.
    pub fn section(&self, peg_in_face: &Isometry3<f64>) -> Section {
        let mut hulls = Vec::new();
        let mut points = Vec::new();
        for prism in &self.peg {
            let corners: Vec<Point3<f64>> = [prism.z_min, prism.z_max]
                .into_iter()
                .flat_map(|z| {
                    prism
                        .outline
                        .iter()
                        .map(move |p| peg_in_face * Point3::new(p[0], p[1], z))
                })
                .collect();
            projected_section(&corners, -self.depth_mm, 0.0, &mut points);
            if points.is_empty() {
                continue;
            }
            let mut hull = Vec::new();
            convex_hull(&mut points, &mut hull);
            hulls.push(hull);
        }
        Section { hulls }
    }

    /// The hole outline placed at `hole` in the face frame (for [`clearance_to`] over
    /// many sections at one pose).
    pub fn placed_outline(&self, hole: &FacePose) -> PlacedOutline<'_> {
        let (s, c) = hole[2].to_radians().sin_cos();
        PlacedOutline {
            vertices: self
                .edges
                .outline
                .iter()
                .map(|p| [hole[0] + c * p[0] - s * p[1], hole[1] + s * p[0] + c * p[1]])
                .collect(),
            hole: [hole[0], hole[1], s, c],
            edges: &self.edges,
        }
    }

    /// How far the section is from the walls with the hole at `hole` (face frame): the
    /// gap when it lies inside the outline, minus the depth of the deepest vertex when it
    /// overlaps them (a vertex-edge measure: the closest features of two polygons are a
    /// vertex of one and an edge of the other). An empty section is free (infinity).
    pub fn clearance(&self, section: &Section, hole: &FacePose) -> f64 {
        clearance_to(&self.placed_outline(hole), section)
    }
}
