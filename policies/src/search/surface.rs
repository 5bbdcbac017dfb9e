//! The surface probe: press the peg on the block's top face beside the hole and let the
//! sensed torque turn it flat; the flat peg's axis is the face's normal, and so the hole's
//! axis (the block's top face is square to its hole).
//!
//! Why: the hole's tilt is uncertain (±5° in the paper-style draws), and a peg held at the
//! estimate's tilt meets a tilted face on one rim point. Then the centre of pressure says
//! where that rim point is, not where the hole is, and a peg that is 1 mm "below the
//! estimated mouth" may still be on the face. Probing where the face surely is (between the
//! hole's farthest possible reach and the block's nearest possible edge) gives a frame
//! whose z is the true axis and whose mouth plane is the face itself.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::SearchParams;
use crate::part::Part;
use crate::pose::local_translation;
use crate::primitives::{self, measured_rel};
use crate::robot::RobotState;
use crate::session::{Session, Stop};

/// Scenario section `search.surface`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurfaceProbeParams {
    /// Whether the spiral pattern probes first (the scan pattern always does).
    pub probe: bool,
    /// Where to press, from the estimated hole centre along the estimate's x and y, mm.
    /// Default (`null`): the middle of the widest wall beside the hole, see
    /// [`probe_offset`].
    pub offset_mm: Option<[f64; 2]>,
    /// How fast the commanded tilt follows the sensed torque about the tip, rad/s per N m.
    pub admittance_rad_per_nm_s: f64,
    /// The fastest the commanded tilt turns, deg/s: faster than the wrist follows and the
    /// peg rocks from rim to rim instead of settling.
    pub max_rate_deg_s: f64,
    /// How long the pressed peg is turned towards flat, s.
    pub align_s: f64,
    /// The normal and the face's height are the mean over the last this long, s.
    pub average_s: f64,
    /// Speed of the moves to and from the probe point.
    pub move_speed_mm_s: f64,
    /// Impedance while pressed on the face: soft in tilt, so the press lays the peg flat
    /// and the admittance only has to take up what the spring still holds.
    pub stiffness: [f64; 6],
    pub press_force_n: f64,
}

impl Default for SurfaceProbeParams {
    fn default() -> Self {
        Self {
            probe: true,
            offset_mm: None,
            admittance_rad_per_nm_s: 1.0,
            max_rate_deg_s: 10.0,
            align_s: 2.5,
            average_s: 0.2,
            move_speed_mm_s: 25.0,
            stiffness: [1000.0, 1000.0, 1000.0, 3.0, 3.0, 30.0],
            press_force_n: 10.0,
        }
    }
}

/// The default probe point: the middle of the wall beside the hole, on the side (±x or ±y
/// of the estimate) where it is widest, and how far it stays from the hole's farthest
/// possible reach and the block's nearest possible edge under the hole-pose error
/// `error_xy_mm`, `error_rotation_deg` (both mm, per side). `None` when no side leaves
/// `min_margin_mm`.
pub fn probe_offset(
    part: &Part,
    error_xy_mm: f64,
    error_rotation_deg: f64,
    min_margin_mm: f64,
) -> Option<([f64; 2], f64)> {
    let half_block = [part.block_mm[0] / 2.0, part.block_mm[1] / 2.0];
    let rotation = error_rotation_deg.to_radians();
    let mut best: Option<([f64; 2], f64)> = None;
    for (axis, sign) in [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)] {
        // The hole's reach along this direction, turned by up to the rotation error.
        let reach = (0..=10)
            .map(|k| rotation * (f64::from(k) / 5.0 - 1.0))
            .map(|angle| {
                let (s, c) = angle.sin_cos();
                part.hole_outline
                    .vertices()
                    .iter()
                    .map(|&[x, y]| sign * [x * c - y * s, x * s + y * c][axis])
                    .fold(f64::MIN, f64::max)
            })
            .fold(f64::MIN, f64::max);
        let edge = half_block[axis];
        let distance = (reach + edge) / 2.0;
        let margin = (edge - reach) / 2.0 - error_xy_mm;
        let mut offset = [0.0; 2];
        offset[axis] = sign * distance;
        if margin >= min_margin_mm && best.is_none_or(|(_, m)| margin > m) {
            best = Some((offset, margin));
        }
    }
    best
}

/// The sensed contact torque about the peg tip (base frame), from the wrench about the
/// flange.
pub fn torque_about_tip(state: &RobotState) -> (Vector3<f64>, Vector3<f64>) {
    let [fx, fy, fz, tx, ty, tz] = state.wrench;
    let force = Vector3::new(fx, fy, fz);
    let lever = state.flange.translation.vector - state.peg.translation.vector;
    (force, Vector3::new(tx, ty, tz) + lever.cross(&force))
}

/// Probes the face beside the estimated hole and returns the surface frame: the
/// estimate's yaw, z along the measured normal, origin where the estimate's axis meets
/// the face. `None` when the peg met nothing at the probe point (no block there). Leaves
/// the tip `approach_height_mm` above the frame's origin.
pub fn probe(
    session: &mut Session<'_>,
    estimate: &Isometry3<f64>,
    search: &SearchParams,
) -> Result<Option<Isometry3<f64>>, Stop> {
    let params = &search.surface;
    let [dx, dy] = params.offset_mm.unwrap_or([0.0; 2]).map(|v| v * 1e-3);
    let height = search.approach_height_mm * 1e-3;
    let speed = params.move_speed_mm_s * 1e-3;
    let stiffness = search.stiffness;
    let above = local_translation(dx, dy, height);
    primitives::move_to(session, estimate, &above, speed, 0.0, stiffness)?;
    let travel = height + 3e-3 + search.engage_depth_mm * 1e-3;
    let touched = primitives::descend_until_contact(
        session,
        estimate,
        &above,
        search.approach_speed_mm_s * 1e-3,
        travel,
        stiffness,
    )?;
    if !touched {
        return Ok(None);
    }
    let contact = measured_rel(session, estimate).translation.vector;
    let press_stiffness = params.stiffness;
    let press = local_translation(
        contact.x,
        contact.y,
        contact.z - params.press_force_n / press_stiffness[2].max(1e-9),
    );
    let mut rotation = UnitQuaternion::identity();
    let periods = (params.align_s / session.control_period_s).ceil() as usize;
    let averaged = (params.average_s / session.control_period_s).ceil() as usize;
    let (mut normal_sum, mut point_sum) = (Vector3::zeros(), Vector3::zeros());
    for k in 0..periods {
        let target = estimate * press * Isometry3::from_parts(Translation3::identity(), rotation);
        session.impedance(target, press_stiffness)?;
        let (_, torque) = torque_about_tip(&session.state);
        // Turn the command the way the contact turns the peg, about axes across the peg:
        // the torque vanishes when the face bears the press evenly about the tip.
        let axis = session.state.peg.rotation * Vector3::z();
        let across = torque - axis * axis.dot(&torque);
        let mut turn = across * params.admittance_rad_per_nm_s;
        let max_rate = params.max_rate_deg_s.to_radians();
        if turn.norm() > max_rate {
            turn *= max_rate / turn.norm();
        }
        let local = estimate.rotation.inverse() * (turn * session.control_period_s);
        rotation = UnitQuaternion::from_scaled_axis(local) * rotation;
        if std::env::var_os("SEARCH_DEBUG").is_some() && k % 50 == 0 {
            let cmd = (estimate.rotation * rotation) * Vector3::z();
            eprintln!("  align k {k} torque {:.4?} axis-cmd {:.5?} f {:.2}", torque.as_slice(), (axis - cmd).as_slice(), session.state.wrench[2]);
        }
        if k + averaged >= periods {
            normal_sum += axis;
            point_sum += session.state.peg.translation.vector;
        }
    }
    let normal = normal_sum.normalize();
    let point = point_sum / averaged.max(1) as f64;
    let frame = surface_frame(estimate, &normal, &point);
    if std::env::var_os("SEARCH_DEBUG").is_some() {
        let rel = estimate.inverse() * frame;
        eprintln!(
            "probe: contact {:?} mm, frame {:?}",
            (contact * 1e3).as_slice(),
            crate::pose::PoseVec::from_isometry(&rel).0
        );
    }
    let lift = local_translation(contact.x, contact.y, height);
    primitives::move_to(session, estimate, &lift, speed, 0.0, stiffness)?;
    let start = local_translation(0.0, 0.0, height);
    primitives::move_to(session, &frame, &start, speed, 0.0, stiffness)?;
    Ok(Some(frame))
}

/// The frame with the estimate's yaw, z along `normal`, and origin where the estimate's
/// axis meets the plane through `point` (all base frame).
pub fn surface_frame(
    estimate: &Isometry3<f64>,
    normal: &Vector3<f64>,
    point: &Vector3<f64>,
) -> Isometry3<f64> {
    let axis = estimate.rotation * Vector3::z();
    let tilt = UnitQuaternion::rotation_between(&axis, normal).unwrap_or_default();
    let origin = estimate.translation.vector;
    let along = normal.dot(&(point - origin)) / normal.dot(&axis);
    Isometry3::from_parts(
        Translation3::from(origin + axis * along),
        tilt * estimate.rotation,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::part::{Part, PartKind, PartSpec};
    use crate::pose::PoseVec;

    #[test]
    fn the_surface_frame_lies_in_the_plane_along_the_normal() {
        let estimate = PoseVec([0.5, 0.1, 0.2, 0.0, 0.0, 20.0]).to_isometry();
        let truth = estimate * PoseVec([0.0, 0.0, 0.0, 3.0, -4.0, 0.0]).to_isometry();
        let normal = truth.rotation * Vector3::z();
        let point = (truth * local_translation(0.02, 0.0, 0.0)).translation.vector;
        let frame = surface_frame(&estimate, &normal, &point);
        assert!((frame.rotation * Vector3::z() - normal).norm() < 1e-12);
        // Its origin is on the plane and on the estimate's axis.
        let origin = frame.translation.vector;
        assert!(normal.dot(&(origin - point)).abs() < 1e-12);
        let axis = estimate.rotation * Vector3::z();
        let off_axis = (origin - estimate.translation.vector).cross(&axis);
        assert!(off_axis.norm() < 1e-12);
        // Yaw is kept: the frame's x stays in the plane spanned by the estimate's x and z.
        let x = frame.rotation * Vector3::x();
        let ex = estimate.rotation * Vector3::x();
        assert!(x.dot(&ex) > 0.99, "{x} {ex}");
    }

    #[test]
    fn the_probe_point_is_between_the_hole_and_the_edge_under_every_error() {
        let spec = PartSpec::builtin(PartKind::Gear, 0.3);
        let part = Part::build(&spec).unwrap();
        let (offset, margin) = probe_offset(&part, 5.0, 5.0, 1.0).unwrap();
        let distance = offset[0].hypot(offset[1]);
        // The gear hole reaches 12.3 mm; the block's half-width is that plus the wall.
        let half = part.block_mm[0] / 2.0;
        assert!(distance - 5.0 - margin >= 12.3 - 1e-9, "{distance} {margin}");
        assert!(distance + 5.0 + margin <= half + 1e-6, "{distance} {margin} {half}");
        assert!(margin > 1.0);
        // An error larger than the wall leaves no place to probe.
        assert!(probe_offset(&part, 9.0, 5.0, 1.0).is_none());
    }
}
