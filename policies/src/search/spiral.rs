//! The `spiral` search, the paper's oscillatory search primitive: descend onto the
//! estimated mouth until contact, then spiral in x, y (out to `max_radius_mm` and back)
//! with oscillation in alpha, beta, gamma while pressing, until the tip sinks
//! `engage_depth_mm` below the estimated mouth. It knows no part: only its measured pose
//! and the initial estimate.

use std::f64::consts::TAU;

use nalgebra::Isometry3;

use super::SearchParams;
use crate::pose::local_translation;
use crate::primitives::{self, measured_rel};
use crate::session::{Session, Stop};

/// Descends onto the estimated mouth, then spirals (the `spiral` search).
pub(super) fn spiral_from_above(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    params: &SearchParams,
) -> Result<bool, Stop> {
    let start_rel = local_translation(0.0, 0.0, params.approach_height_mm * 1e-3);
    let engage = params.engage_depth_mm * 1e-3;
    // Past the mouth by the engage depth: an aligned peg slides in without touching.
    let travel = (params.approach_height_mm + params.engage_depth_mm) * 1e-3 + 2e-3;
    let touched = primitives::descend_until_contact(
        session,
        hole_estimate,
        &start_rel,
        params.approach_speed_mm_s * 1e-3,
        travel,
        params.stiffness,
    )?;
    if measured_rel(session, hole_estimate).translation.z < -engage {
        return Ok(true);
    }
    if !touched {
        return Ok(false);
    }
    spiral_search(session, hole_estimate, params)
}

/// The spiral's radius after `unrolled` of outward growth: out to `max_radius`, back in to
/// the centre, out again. A pass over the hole finds it only if the oscillating yaw and
/// tilt line up as the tip crosses it, so later passes (at other phases) are new chances
/// within the same time budget.
fn spiral_radius(unrolled: f64, max_radius: f64) -> f64 {
    if max_radius <= 0.0 {
        return 0.0;
    }
    let r = unrolled.rem_euclid(2.0 * max_radius);
    if r > max_radius {
        2.0 * max_radius - r
    } else {
        r
    }
}

/// Spiral in x, y (out and back, see [`spiral_radius`]) with oscillation in alpha, beta,
/// gamma, pressing along -z, until the tip sinks below the engage depth or `max_time_s`
/// passes. Returns whether a partial insertion was reached.
pub(super) fn spiral_search(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    params: &SearchParams,
) -> Result<bool, Stop> {
    let stiffness = params.stiffness;
    let surface_z = measured_rel(session, frame).translation.z;
    let press_z = surface_z - params.press_force_n / stiffness[2].max(1e-9);
    let pitch = params.pitch_mm * 1e-3;
    let speed = params.speed_mm_s * 1e-3;
    let t0 = session.time_s();
    let mut theta: f64 = 0.0;
    loop {
        let t = session.time_s() - t0;
        if t > params.max_time_s {
            return Ok(false);
        }
        let radius = spiral_radius(pitch * theta / TAU, params.max_radius_mm * 1e-3);
        // Constant speed along the spiral; near the centre limit the angular rate.
        theta += speed * session.control_period_s / radius.max(pitch / 2.0);
        let rel = primitives::setpoint(
            [radius * theta.cos(), radius * theta.sin(), press_z],
            params.oscillation.angles_at(t),
        );
        session.impedance(frame * rel, stiffness)?;
        if measured_rel(session, frame).translation.z < -params.engage_depth_mm * 1e-3 {
            return Ok(true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::spiral_radius;

    #[test]
    fn the_spiral_goes_out_and_back() {
        let max = 8.0;
        for (unrolled, radius) in [
            (0.0, 0.0),
            (3.0, 3.0),
            (8.0, 8.0),
            (11.0, 5.0),
            (16.0, 0.0),
            (19.0, 3.0),
        ] {
            assert!(
                (spiral_radius(unrolled, max) - radius).abs() < 1e-12,
                "{unrolled}"
            );
        }
        assert_eq!(spiral_radius(5.0, 0.0), 0.0);
    }
}
