//! Inserting on the fit, or the spiral about the original estimate when a step fails.

use nalgebra::Isometry3;

use super::stylus::{CLEAR_MM, Prober};
use crate::pose::local_translation;
use crate::primitives::Oscillation;
use crate::primitives::{self, measured_rel};
use crate::search::SearchParams;
use crate::search::spiral::spiral_search;
use crate::session::{Session, Stop};

impl Prober<'_> {
    /// Lifts the stylus, stands the peg upright on the estimate's axis above the mouth,
    /// and lowers it in; a small spiral about the estimate if it does not drop.
    pub(super) fn insert(
        &mut self,
        session: &mut Session<'_>,
        face: &Isometry3<f64>,
        estimate: &Isometry3<f64>,
    ) -> Result<bool, Stop> {
        let p = self.params;
        let s = self.search;
        self.lift(session, face)?;
        let above = local_translation(0.0, 0.0, (CLEAR_MM + 1.0) * 1e-3);
        primitives::move_to(
            session,
            estimate,
            &above,
            p.move_speed_mm_s * 1e-3,
            p.upright_settle_s,
            s.stiffness,
        )?;
        let travel = above.translation.z + (s.engage_depth_mm + 2.0) * 1e-3;
        primitives::descend_until_contact(
            session,
            estimate,
            &above,
            s.approach_speed_mm_s * 1e-3,
            travel,
            s.stiffness,
        )?;
        let engage = s.engage_depth_mm * 1e-3;
        if measured_rel(session, estimate).translation.z < -engage {
            return Ok(true);
        }
        let remaining = self.deadline_s - session.time_s();
        if remaining <= 0.0 {
            return Ok(false);
        }
        let fine = SearchParams {
            pitch_mm: p.fine_pitch_mm,
            max_radius_mm: p.fine_radius_mm,
            speed_mm_s: FINE_SPEED_MM_S,
            oscillation: Oscillation {
                amplitude_deg: [0.0, 0.0, p.fine_yaw_deg],
                ..s.oscillation
            },
            max_time_s: remaining,
            ..s.clone()
        };
        spiral_search(session, estimate, &fine)
    }

    /// The spiral about the original estimate for what is left of the budget; lifted
    /// off the `face` first, once it is measured (a trace ends in the mouth, a failed dip
    /// on the face).
    pub(super) fn fall_back(
        &mut self,
        session: &mut Session<'_>,
        hole_estimate: &Isometry3<f64>,
        face: Option<&Isometry3<f64>>,
    ) -> Result<bool, Stop> {
        if let Some(face) = face {
            self.lift(session, face)?;
        }
        let remaining = self.deadline_s - session.time_s();
        if remaining <= 0.0 {
            return Ok(false);
        }
        let start = self.search.start_pose(hole_estimate);
        primitives::move_to(
            session,
            &Isometry3::identity(),
            &start,
            self.params.move_speed_mm_s * 1e-3,
            0.2,
            self.search.stiffness,
        )?;
        let rest = SearchParams {
            max_time_s: self.deadline_s - session.time_s(),
            ..self.search.clone()
        };
        crate::search::spiral::spiral_from_above(session, hole_estimate, &rest)
    }
}

/// Speed along the fine spiral, mm/s: it crosses the gear's 0.6 mm capture in 0.2 s.
const FINE_SPEED_MM_S: f64 = 3.0;
