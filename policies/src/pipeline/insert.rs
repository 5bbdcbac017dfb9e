//! The insertion stage.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::PipelinePolicy;
use crate::primitives;
use crate::session::{Session, Stop};

/// How a strategy inserts from its partial insertion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InsertKind {
    /// The paper's baseline: a 10 s oscillating motion primitive pushing down about the
    /// estimate (the initial one when there is none), then a straight push along the
    /// peg's own z (settings: section `direct`).
    WigglePush,
    /// Align the peg with the estimated hole axis at its depth, then push along that
    /// axis (settings: `manifold_policy.align_speed_mm_s`, `insert_stiffness`, `insert`).
    /// With no estimate (an untrusted probe fit), the push along the peg's own z alone.
    AlignPush,
}

impl InsertKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::WigglePush => "wiggle_push",
            Self::AlignPush => "align_push",
        }
    }
}

/// Runs the pipeline's insertion; returns how far the final push advanced, m.
pub(super) fn insert(
    policy: &PipelinePolicy<'_>,
    session: &mut Session<'_>,
    initial: &Isometry3<f64>,
    estimate: Option<&Isometry3<f64>>,
) -> Result<f64, Stop> {
    match policy.pipeline.insert {
        InsertKind::WigglePush => {
            let params = policy.wiggle_push;
            let stiffness = params.insert_stiffness;
            primitives::wiggle_push(
                session,
                estimate.unwrap_or(initial),
                &params.wiggle,
                stiffness,
            )?;
            let peg_axis = session.state.peg;
            primitives::push_along_axis(session, &peg_axis, &params.push, stiffness)
        }
        InsertKind::AlignPush => {
            let params = policy.collecting;
            let stiffness = params.insert_stiffness;
            match estimate {
                Some(estimate) => primitives::align_and_push(
                    session,
                    estimate,
                    params.align_speed_mm_s * 1e-3,
                    &params.insert,
                    stiffness,
                ),
                None => {
                    let peg_axis = session.state.peg;
                    primitives::push_along_axis(session, &peg_axis, &params.insert, stiffness)
                }
            }
        }
    }
}
