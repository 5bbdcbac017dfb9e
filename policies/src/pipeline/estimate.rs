//! The estimate stage: from the collection (manifold, measured, oracle) or from the
//! search alone (none, the probe's fit).

use nalgebra::Isometry3;

use super::{EstimateKind, PipelinePolicy};
use crate::collect::{self, Collection};
use crate::policy::Belief;
use crate::registration::RegistrationParams;
use crate::session::{Session, Stop};

/// The estimate of a collecting pipeline; `None` when it registers and the collection
/// sensed no contact (nothing to register).
pub(super) fn from_collection(
    policy: &PipelinePolicy<'_>,
    registration: &RegistrationParams,
    collection: &Collection,
    session: &Session<'_>,
    belief: &mut Belief,
) -> Result<Option<Isometry3<f64>>, Stop> {
    match policy.pipeline.estimate {
        EstimateKind::Manifold => {
            let observations =
                collect::downsample(&collection.contacts, policy.collecting.collect.observations);
            belief.observations = observations.len();
            belief.observed.clone_from(&observations);
            belief.registered_at_s = session.time_s();
            if observations.is_empty() {
                return Ok(None);
            }
            let Some(projection) = policy.projection else {
                return Err(Stop::Robot(crate::robot::RobotError::Backend(
                    "the manifold estimate needs the manifold's projection (internal error)".into(),
                )));
            };
            // From the frame stage 2 moved about: closer to the hole than the initial
            // estimate when it is measured or registered; Algorithm 1 only needs a start.
            let registered = collect::register_timed(
                &observations,
                &collection.centre,
                projection,
                registration,
                &mut belief.registration_time_s,
            )?;
            let estimate = registered.estimate;
            belief.registration = Some(registered);
            belief.registration_start = Some(collection.centre);
            Ok(Some(estimate))
        }
        EstimateKind::Measured => Ok(Some(collection.measured)),
        // The collection ran for its motions (the same as the manifold's, so the pair
        // differs only in the estimate); what it sensed is not used.
        EstimateKind::Oracle => Ok(policy.true_hole),
        EstimateKind::None | EstimateKind::ProbeFit => Ok(None),
    }
}

/// The estimate of a pipeline that does not collect.
pub(super) fn without_collection(
    estimate: EstimateKind,
    search: &crate::search::SearchOutcome,
) -> Option<Isometry3<f64>> {
    match estimate {
        EstimateKind::ProbeFit => search
            .probe
            .as_ref()
            .filter(|report| report.trusted)
            .and_then(|report| report.hole_estimate),
        _ => None,
    }
}
