//! The paper's method online: search to a partial insertion, collect contact
//! observations, register them to the manifold (Algorithm 1), align the peg with the
//! estimated hole axis and insert along it.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::{Belief, Finish, Policy};
use crate::collect::{self, CollectParams};
use crate::primitives::{self, PushParams};
use crate::projection::Projection;
use crate::registration::RegistrationParams;
use crate::search::Search;
use crate::session::{Session, Stop};

/// Scenario section `manifold_policy`: what the method does after the shared search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ManifoldPolicyParams {
    pub collect: CollectParams,
    pub registration: RegistrationParams,
    pub align_speed_mm_s: f64,
    pub insert_stiffness: [f64; 6],
    pub insert: PushParams,
}

impl Default for ManifoldPolicyParams {
    fn default() -> Self {
        Self {
            collect: CollectParams::default(),
            registration: RegistrationParams::default(),
            align_speed_mm_s: 5.0,
            insert_stiffness: [1000.0, 1000.0, 1000.0, 5.0, 5.0, 5.0],
            insert: PushParams::default(),
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub struct ManifoldPolicy<'a> {
    pub search: Search<'a>,
    pub params: &'a ManifoldPolicyParams,
    /// The projection onto the contact manifold (kd-tree or MLP).
    pub projection: &'a dyn Projection,
}

impl Policy for ManifoldPolicy<'_> {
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
            Some(self.projection),
            &self.params.registration,
            &mut belief.registration_time_s,
        )?
        else {
            return Ok(Finish::SearchFailed);
        };
        let observations =
            collect::downsample(&collection.contacts, self.params.collect.observations);
        belief.observations = observations.len();
        belief.observed.clone_from(&observations);
        belief.registered_at_s = session.time_s();
        if observations.is_empty() {
            return Ok(Finish::NoObservations);
        }
        // From the frame stage 2 moved about: with `measured` or `registered` it is closer to
        // the hole than the initial estimate, and Algorithm 1 only needs a starting point.
        let registered = collect::register_timed(
            &observations,
            &collection.centre,
            self.projection,
            &self.params.registration,
            &mut belief.registration_time_s,
        )?;
        let estimate = registered.estimate;
        belief.registration = Some(registered);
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
