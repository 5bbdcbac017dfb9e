//! A control for the paper's method: the same search and observation collection as the
//! manifold policy, then insertion along the axis the walls have held the peg at (its mean
//! measured pose over the collection's last oscillation period, at least a second), with no manifold and no
//! registration. Paired with the manifold policy on the same draws, it measures what
//! registering the observations adds over trusting the peg's own pose.

use nalgebra::Isometry3;

use super::manifold::ManifoldPolicyParams;
use super::{Belief, Finish, Policy};
use crate::collect;
use crate::primitives;
use crate::search::Search;
use crate::session::{Session, Stop};

/// Its settings are the manifold policy's (`manifold_policy`), so the two differ only in
/// the estimate.
#[derive(Debug, Clone, Copy)]
pub struct MeasuredPolicy<'a> {
    pub search: Search<'a>,
    pub params: &'a ManifoldPolicyParams,
    /// Needed only when the collection's stage 2 centres on a registration
    /// (`manifold_policy.collect.stage2_centre: registered`).
    pub projection: Option<&'a dyn crate::projection::Projection>,
}

impl Policy for MeasuredPolicy<'_> {
    fn run(
        &self,
        session: &mut Session<'_>,
        hole_estimate: &Isometry3<f64>,
        belief: &mut Belief,
    ) -> Result<Finish, Stop> {
        let Some(collection) = collect::search_then_collect(
            session,
            hole_estimate,
            &self.search,
            &self.params.collect,
            self.projection,
            &self.params.registration,
            &mut belief.registration_time_s,
        )?
        else {
            return Ok(Finish::SearchFailed);
        };
        let estimate = collection.measured;
        belief.estimate = Some(estimate);
        let advanced_m = primitives::align_and_push(
            session,
            &estimate,
            self.params.align_speed_mm_s * 1e-3,
            &self.params.insert,
            self.params.insert_stiffness,
        )?;
        Ok(Finish::Pushed { advanced_m })
    }
}
