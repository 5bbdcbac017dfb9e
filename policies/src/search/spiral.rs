//! The paper-style blind search: an Archimedean spiral in x, y with oscillation in alpha,
//! beta, gamma while pressing, out to `max_radius_mm` and back, until the tip sinks below
//! the engage depth. A pass over the hole finds it only if the oscillating yaw and tilt
//! line up with the capture region as the tip crosses it (`harness part capture`), so it
//! is kept as the baseline the scan search is measured against.

use std::f64::consts::TAU;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::{SearchParams, engaged};
use crate::primitives::{self, measured_rel};
use crate::session::{Session, Stop};

/// Scenario section `search.spiral`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpiralParams {
    /// Radial growth of the spiral per turn.
    pub pitch_mm: f64,
    /// Speed along the spiral.
    pub speed_mm_s: f64,
    /// The spiral turns back inward here (and outward again at the centre) until the
    /// search's `max_time_s`.
    pub max_radius_mm: f64,
    /// Oscillation amplitudes of alpha, beta and gamma while searching; gamma's should
    /// exceed the yaw uncertainty, so the sweep passes through the true yaw.
    pub tilt_amplitude_deg: [f64; 3],
    /// Frequencies of the alpha, beta, gamma oscillations.
    pub tilt_frequency_hz: [f64; 3],
    /// A constant tilt (alpha, beta) the oscillation is about, so one rim point leads.
    pub lead_tilt_deg: [f64; 2],
}

impl Default for SpiralParams {
    fn default() -> Self {
        Self {
            pitch_mm: 1.0,
            speed_mm_s: 15.0,
            max_radius_mm: 8.0,
            tilt_amplitude_deg: [2.0, 2.0, 6.5],
            tilt_frequency_hz: [0.9, 1.3, 0.7],
            lead_tilt_deg: [0.0, 0.0],
        }
    }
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
/// gamma, pressing along -z, until the tip sinks below the engage depth or the search's
/// `max_time_s` passes. Returns whether a partial insertion was reached.
pub(super) fn spiral_search(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    search: &SearchParams,
) -> Result<bool, Stop> {
    let params = &search.spiral;
    let stiffness = search.stiffness;
    let surface_z = measured_rel(session, frame).translation.z;
    let press_z = surface_z - search.press_force_n / stiffness[2].max(1e-9);
    let pitch = params.pitch_mm * 1e-3;
    let speed = params.speed_mm_s * 1e-3;
    let amplitude = params.tilt_amplitude_deg.map(f64::to_radians);
    let lead = params.lead_tilt_deg.map(f64::to_radians);
    let t0 = session.time_s();
    let mut theta: f64 = 0.0;
    loop {
        let t = session.time_s() - t0;
        if t > search.max_time_s {
            return Ok(false);
        }
        let radius = spiral_radius(pitch * theta / TAU, params.max_radius_mm * 1e-3);
        // Constant speed along the spiral; near the centre limit the angular rate.
        theta += speed * session.control_period_s / radius.max(pitch / 2.0);
        let mut angles = primitives::oscillation(amplitude, params.tilt_frequency_hz, t);
        angles[0] += lead[0];
        angles[1] += lead[1];
        let rel = primitives::setpoint(
            [radius * theta.cos(), radius * theta.sin(), press_z],
            angles,
        );
        session.impedance(frame * rel, stiffness)?;
        if engaged(session, frame, search) {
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
