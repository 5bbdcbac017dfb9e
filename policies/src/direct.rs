//! The paper's direct-insertion baseline: no state estimation. From the initial hole
//! estimate it searches for a partial insertion, runs a 10 s oscillating motion
//! primitive to advance, then pushes straight along the peg's own z axis under
//! impedance (paper, Results: "Insertion Success Trials").

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::pose::local_translation;
use crate::primitives::{self, PushParams, SearchParams, WiggleParams};
use crate::session::{Session, Stop};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DirectParams {
    /// Height of the tip above the estimated mouth at the start of a trial.
    pub approach_height_mm: f64,
    pub approach_speed_mm_s: f64,
    /// Impedance while searching: `[kx, ky, kz]` N/m, `[ka, kb, kg]` N m/rad (tool frame).
    pub search_stiffness: [f64; 6],
    /// Impedance for the motion primitive and the final push.
    pub insert_stiffness: [f64; 6],
    pub search: SearchParams,
    pub wiggle: WiggleParams,
    pub push: PushParams,
}

impl Default for DirectParams {
    fn default() -> Self {
        Self {
            approach_height_mm: 5.0,
            approach_speed_mm_s: 10.0,
            search_stiffness: [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0],
            // Tuned, as the paper tuned its baseline: from a partial insertion the gear went
            // in 8 of 11 times at 30 N m/rad and 11 of 11 at 5.
            insert_stiffness: [1000.0, 1000.0, 1000.0, 5.0, 5.0, 5.0],
            search: SearchParams::default(),
            wiggle: WiggleParams::default(),
            push: PushParams::default(),
        }
    }
}

impl DirectParams {
    /// Where the trial starts the peg tip: above the estimated mouth, aligned with it.
    pub fn start_pose(&self, hole_estimate: &Isometry3<f64>) -> Isometry3<f64> {
        hole_estimate * local_translation(0.0, 0.0, self.approach_height_mm * 1e-3)
    }
}

/// How a policy ended when no limit stopped it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Finish {
    /// The final push ran until the peg stopped advancing.
    Pushed { advanced_m: f64 },
    /// The search found no partial insertion within its budget.
    SearchFailed,
}

/// Approach and search for a partial insertion; records when it was reached in
/// `session.partial_insertion_at_s`. Shared by both policies: each continues from here
/// with its own phase.
pub fn reach_partial_insertion(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    params: &DirectParams,
) -> Result<bool, Stop> {
    let reached = search_partial_insertion(session, hole_estimate, params)?;
    if reached {
        session.partial_insertion_at_s = Some(session.time_s());
    }
    Ok(reached)
}

fn search_partial_insertion(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    params: &DirectParams,
) -> Result<bool, Stop> {
    let start_rel = local_translation(0.0, 0.0, params.approach_height_mm * 1e-3);
    let engage = params.search.engage_depth_mm * 1e-3;
    // Past the mouth by the engage depth: an aligned peg slides in without touching.
    let travel = (params.approach_height_mm + params.search.engage_depth_mm) * 1e-3 + 2e-3;
    let touched = primitives::descend_until_contact(
        session,
        hole_estimate,
        &start_rel,
        params.approach_speed_mm_s * 1e-3,
        travel,
        params.search_stiffness,
    )?;
    if primitives::measured_rel(session, hole_estimate)
        .translation
        .z
        < -engage
    {
        return Ok(true);
    }
    if !touched {
        return Ok(false);
    }
    primitives::spiral_search(
        session,
        hole_estimate,
        &params.search,
        params.search_stiffness,
    )
}

pub fn run(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    params: &DirectParams,
) -> Result<Finish, Stop> {
    if !reach_partial_insertion(session, hole_estimate, params)? {
        return Ok(Finish::SearchFailed);
    }
    primitives::wiggle_push(
        session,
        hole_estimate,
        &params.wiggle,
        params.insert_stiffness,
    )?;
    let peg_axis = session.state.peg;
    let advanced_m =
        primitives::push_along_axis(session, &peg_axis, &params.push, params.insert_stiffness)?;
    Ok(Finish::Pushed { advanced_m })
}
