//! A control for every estimator: the same search and observation collection as the
//! manifold policy, then insertion along the true hole axis. Its success from a partial
//! insertion is the ceiling an estimate can reach with this insertion; where it fails,
//! the insertion (stiffness, push, contact model), not the estimate, is what limits.
//!
//! The one policy given the truth: the harness passes it the true hole pose. It still
//! senses nothing else, and runs the same motions as the manifold policy until the
//! estimate, so the pair differs only in the estimate.

use nalgebra::Isometry3;

use super::manifold::ManifoldPolicyParams;
use super::{Belief, Finish, Policy};
use crate::collect;
use crate::primitives;
use crate::search::Search;
use crate::session::{Session, Stop};

#[derive(Debug, Clone, Copy)]
pub struct OraclePolicy<'a> {
    pub search: Search<'a>,
    pub params: &'a ManifoldPolicyParams,
    /// Needed only when the collection's stage 2 centres on a registration
    /// (`manifold_policy.collect.stage2_centre: registered`).
    pub projection: Option<&'a dyn crate::projection::Projection>,
    /// The true hole pose, base frame.
    pub true_hole: Isometry3<f64>,
}

impl Policy for OraclePolicy<'_> {
    fn run(
        &self,
        session: &mut Session<'_>,
        hole_estimate: &Isometry3<f64>,
        belief: &mut Belief,
    ) -> Result<Finish, Stop> {
        // The collection runs for its motions (the same as the manifold policy's, so the
        // pair differs only in the estimate); what it sensed is not used.
        let collected = collect::search_then_collect(
            session,
            hole_estimate,
            &self.search,
            &self.params.collect,
            self.projection,
            &self.params.registration,
            &mut belief.registration_time_s,
        )?;
        if collected.is_none() {
            return Ok(Finish::SearchFailed);
        }
        belief.estimate = Some(self.true_hole);
        let advanced_m = primitives::align_and_push(
            session,
            &self.true_hole,
            self.params.align_speed_mm_s * 1e-3,
            &self.params.insert,
            self.params.insert_stiffness,
        )?;
        Ok(Finish::Pushed { advanced_m })
    }
}
