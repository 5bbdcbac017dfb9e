//! A trial's identity: its seed and hole-error draw, derived from the run seed and the
//! trial's index only, and its record before it runs.

use nalgebra::{Isometry3, Translation3};
use policies::pose::{PoseVec, uniform_symmetric};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use reports::{TrialIdentity, TrialRecord};

use crate::scenario::Scenario;

/// One trial's identity: everything random about it follows from `seed`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSpec {
    pub index: u32,
    pub seed: u64,
    /// True hole pose relative to the nominal (believed) one.
    pub hole_error: PoseVec,
}

/// A 64-bit mix (SplitMix64's finaliser): derives independent seeds from indices.
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Trial `index` of the run seeded `scenario.seed`: independent of how many trials run.
pub fn trial_spec(scenario: &Scenario, index: u32) -> TrialSpec {
    let seed = splitmix64(scenario.seed ^ splitmix64(u64::from(index)));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (xy, rot) = (scenario.hole.error_xy_mm, scenario.hole.error_rotation_deg);
    let mut uniform = |half: f64| uniform_symmetric(&mut rng, half);
    let hole_error = PoseVec([
        uniform(xy),
        uniform(xy),
        0.0,
        uniform(rot),
        uniform(rot),
        uniform(rot),
    ]);
    TrialSpec {
        index,
        seed,
        hole_error,
    }
}

pub fn nominal_hole(scenario: &Scenario) -> Isometry3<f64> {
    let [x, y, z] = scenario.hole.position_m;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::identity(),
    )
}

/// A trial's record before it runs (see [`TrialRecord::unfinished`]): the nominal
/// estimate's error, nothing measured.
pub fn unfinished_record(scenario: &Scenario, spec: &TrialSpec, policy: &str) -> TrialRecord {
    let true_hole = nominal_hole(scenario) * spec.hole_error.to_isometry();
    let identity = TrialIdentity {
        scenario: scenario.name.clone(),
        part: scenario.part.kind.name().into(),
        clearance_mm: scenario.part.clearance_mm,
        backend: scenario.backend.name().into(),
        policy: policy.into(),
        pipeline: scenario.describe(policy),
        trial: spec.index,
        seed: spec.seed,
        hole_error: spec.hole_error.0,
    };
    let prior_error = PoseVec::from_isometry(&(true_hole.inverse() * nominal_hole(scenario))).0;
    TrialRecord::unfinished(identity, prior_error)
}
