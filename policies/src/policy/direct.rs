//! The paper's direct-insertion baseline: no state estimation. From the initial hole
//! estimate it searches for a partial insertion, runs a 10 s oscillating motion
//! primitive to advance, then pushes straight along the peg's own z axis under
//! impedance (paper, Results: "Insertion Success Trials").

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::{Belief, Finish, Policy};
use crate::primitives::{self, PushParams, WiggleParams};
use crate::search::{self, Search};
use crate::session::{Session, Stop};

/// Scenario section `direct`: what the baseline does after the shared search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DirectParams {
    /// Impedance for the motion primitive and the final push.
    pub insert_stiffness: [f64; 6],
    pub wiggle: WiggleParams,
    pub push: PushParams,
}

impl Default for DirectParams {
    fn default() -> Self {
        Self {
            // Tuned, as the paper tuned its baseline: from a partial insertion the gear went
            // in 8 of 11 times at 30 N m/rad and 11 of 11 at 5.
            insert_stiffness: [1000.0, 1000.0, 1000.0, 5.0, 5.0, 5.0],
            wiggle: WiggleParams::default(),
            push: PushParams::default(),
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub struct DirectPolicy<'a> {
    pub search: Search<'a>,
    pub params: &'a DirectParams,
}

impl Policy for DirectPolicy<'_> {
    fn run(
        &self,
        session: &mut Session<'_>,
        hole_estimate: &Isometry3<f64>,
        _belief: &mut Belief,
    ) -> Result<Finish, Stop> {
        if !search::reach_partial_insertion(session, hole_estimate, &self.search)? {
            return Ok(Finish::SearchFailed);
        }
        let stiffness = self.params.insert_stiffness;
        primitives::wiggle_push(session, hole_estimate, &self.params.wiggle, stiffness)?;
        let peg_axis = session.state.peg;
        let advanced_m =
            primitives::push_along_axis(session, &peg_axis, &self.params.push, stiffness)?;
        Ok(Finish::Pushed { advanced_m })
    }
}
