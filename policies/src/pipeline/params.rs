//! The settings of the stages after the search, one struct per scenario section.

use serde::{Deserialize, Serialize};

use crate::collect::CollectParams;
use crate::primitives::{PushParams, WiggleParams};
use crate::ranges::{Fields, POSITIVE, Ranged, SPEED_MM_S};
use crate::registration::RegistrationParams;

/// Scenario section `direct`: the wiggle-and-push insertion ([`super::InsertKind::WigglePush`],
/// the paper's baseline's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WigglePushParams {
    /// Impedance for the motion primitive and the final push.
    pub insert_stiffness: [f64; 6],
    pub wiggle: WiggleParams,
    pub push: PushParams,
}

impl Default for WigglePushParams {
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

impl Ranged for WigglePushParams {
    fn ranges(&self, f: &mut Fields) {
        f.many("insert_stiffness", &self.insert_stiffness, POSITIVE);
        f.section("wiggle", &self.wiggle);
        f.section("push", &self.push);
    }
}

/// Scenario section `manifold_policy`: the observation collection, Algorithm 1 (its
/// solver is the strategy's) and the align-and-push insertion
/// ([`super::InsertKind::AlignPush`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollectingParams {
    pub collect: CollectParams,
    pub registration: RegistrationParams,
    pub align_speed_mm_s: f64,
    pub insert_stiffness: [f64; 6],
    pub insert: PushParams,
}

impl Default for CollectingParams {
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

impl Ranged for CollectingParams {
    fn ranges(&self, f: &mut Fields) {
        f.section("collect", &self.collect);
        f.section("registration", &self.registration);
        f.one("align_speed_mm_s", self.align_speed_mm_s, SPEED_MM_S);
        f.many("insert_stiffness", &self.insert_stiffness, POSITIVE);
        f.section("insert", &self.insert);
    }
}
