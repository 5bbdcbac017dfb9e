//! The search for a partial insertion, shared by every policy: from the start pose above
//! the estimated mouth, bring the peg tip `engage_depth_mm` into the hole (the paper's
//! "partial insertion state", from which its Table I compares policies).
//!
//! Two patterns, chosen by `search.pattern`; every policy runs the same one:
//! - [`guided`] (the default): probe the block's top face beside the hole to learn its
//!   tilt and height ([`surface`]), then walk the pressed peg towards the hole by the
//!   sensed wrench (the block holds the peg where it overlaps it, so the centre of
//!   pressure lies on the side away from the hole) with a shrinking step, and sweep yaw
//!   where the walk has converged. It needs no pattern finer than the capture region,
//!   because the wrench says where the hole is.
//! - [`spiral`]: the paper-style blind search, an Archimedean spiral with tilt and yaw
//!   oscillation. It finds the hole only when a pass happens to line up with the capture
//!   region in every dimension at once; kept to compare against.
//!
//! The policy knows only its measured pose and wrench, so "partial insertion" is judged
//! against what it measured (the estimate, or the probed surface); whether it was a real
//! one the trial classifies against the true hole.

pub mod scan;
pub mod spiral;
pub mod surface;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::pose::local_translation;
use crate::primitives::{self, measured_rel};
use crate::session::{Session, Stop};

pub use scan::ScanParams;
pub use spiral::SpiralParams;
pub use surface::SurfaceProbeParams;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SearchPattern {
    Scan,
    Spiral,
}

/// Scenario section `search`: the approach and the pattern, one set for every policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SearchParams {
    pub pattern: SearchPattern,
    /// Height of the tip above the estimated mouth at the start of a trial.
    pub approach_height_mm: f64,
    pub approach_speed_mm_s: f64,
    /// Impedance while approaching and searching: `[kx, ky, kz]` N/m, `[ka, kb, kg]`
    /// N m/rad (tool frame).
    pub stiffness: [f64; 6],
    /// Force pressing the peg onto the surface while searching.
    pub press_force_n: f64,
    /// The search succeeds once the tip is this far below the mouth (the estimated one, or
    /// the probed surface when the search probed it).
    pub engage_depth_mm: f64,
    /// Sim time the search may take, from the first contact.
    pub max_time_s: f64,
    pub surface: SurfaceProbeParams,
    pub scan: ScanParams,
    pub spiral: SpiralParams,
}

impl Default for SearchParams {
    fn default() -> Self {
        Self {
            pattern: SearchPattern::Scan,
            approach_height_mm: 5.0,
            approach_speed_mm_s: 10.0,
            stiffness: [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0],
            press_force_n: 5.0,
            engage_depth_mm: 1.0,
            max_time_s: 20.0,
            surface: SurfaceProbeParams::default(),
            scan: ScanParams::default(),
            spiral: SpiralParams::default(),
        }
    }
}

impl SearchParams {
    /// Where a trial starts the peg tip: above the estimated mouth, aligned with it.
    pub fn start_pose(&self, hole_estimate: &Isometry3<f64>) -> Isometry3<f64> {
        hole_estimate * local_translation(0.0, 0.0, self.approach_height_mm * 1e-3)
    }
}

/// Where and how long the search ran, for the trial's record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchOutcome {
    /// Sim time the search took (to the partial insertion, or until it gave up), s.
    pub duration_s: f64,
    /// The peg tip (base frame) when the search declared a partial insertion.
    pub engaged_at: Option<Isometry3<f64>>,
}

/// Approach and search for a partial insertion; records the outcome in `session.search`.
/// Every policy starts with this and continues from the state it leaves.
pub fn reach_partial_insertion(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    params: &SearchParams,
) -> Result<bool, Stop> {
    let started = session.time_s();
    let result = search(session, hole_estimate, params);
    let reached = matches!(result, Ok(true));
    session.search = Some(SearchOutcome {
        duration_s: session.time_s() - started,
        engaged_at: reached.then_some(session.state.peg),
    });
    if reached {
        session.partial_insertion_at_s = Some(session.time_s());
    }
    result
}

fn search(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    params: &SearchParams,
) -> Result<bool, Stop> {
    match params.pattern {
        SearchPattern::Spiral => {
            let frame = if params.surface.probe {
                match surface::probe(session, hole_estimate, params)? {
                    Some(frame) => frame,
                    None => return Ok(false),
                }
            } else {
                *hole_estimate
            };
            if !descend_onto_estimate(session, &frame, params)? {
                return Ok(engaged(session, &frame, params));
            }
            if engaged(session, &frame, params) {
                return Ok(true);
            }
            spiral::spiral_search(session, &frame, params)
        }
        SearchPattern::Scan => {
            let Some(surface) = surface::probe(session, hole_estimate, params)? else {
                return Ok(false);
            };
            scan::scan_search(session, &surface, params)
        }
    }
}

/// Lowers the tip from the start pose onto the estimated mouth until contact. Returns
/// whether contact was made.
fn descend_onto_estimate(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    params: &SearchParams,
) -> Result<bool, Stop> {
    let start_rel = local_translation(0.0, 0.0, params.approach_height_mm * 1e-3);
    // Past the mouth by the engage depth: an aligned peg slides in without touching.
    let travel = (params.approach_height_mm + params.engage_depth_mm) * 1e-3 + 2e-3;
    primitives::descend_until_contact(
        session,
        hole_estimate,
        &start_rel,
        params.approach_speed_mm_s * 1e-3,
        travel,
        params.stiffness,
    )
}

/// Whether the tip is `engage_depth_mm` below `frame`'s mouth plane.
fn engaged(session: &Session<'_>, frame: &Isometry3<f64>, params: &SearchParams) -> bool {
    measured_rel(session, frame).translation.z < -params.engage_depth_mm * 1e-3
}
