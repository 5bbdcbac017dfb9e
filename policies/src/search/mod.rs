//! The search for a partial insertion, shared by every policy: start above the estimated
//! mouth, descend until contact, then spiral in x, y with oscillation in alpha, beta,
//! gamma while pressing, until the tip sinks `engage_depth_mm` below the estimated mouth
//! (the paper's "partial insertion state", from which its Table I compares policies).
//!
//! The policy knows only its measured pose and wrench, so "partial insertion" is judged in
//! the estimate's frame; whether it was a real one is for the trial to classify against
//! the true hole.

use std::f64::consts::TAU;

pub mod dips;
pub mod mouth;
pub mod probe;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::part::Part;
use crate::pose::local_translation;
use crate::primitives::{self, measured_rel};
use crate::session::{Session, Stop};

/// Scenario section `search`: the approach, the spiral and the probe, one set for every
/// strategy (each strategy picks its [`SearchKind`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SearchParams {
    /// Height of the tip above the estimated mouth at the start of a trial.
    pub approach_height_mm: f64,
    pub approach_speed_mm_s: f64,
    /// Impedance while approaching and searching: `[kx, ky, kz]` N/m, `[ka, kb, kg]`
    /// N m/rad (tool frame).
    pub stiffness: [f64; 6],
    /// Radial growth of the Archimedean spiral per turn.
    pub pitch_mm: f64,
    /// Speed along the spiral.
    pub speed_mm_s: f64,
    /// The spiral turns back inward here (and outward again at the centre) until
    /// `max_time_s`.
    pub max_radius_mm: f64,
    /// Force pressing the peg onto the surface while searching.
    pub press_force_n: f64,
    /// Oscillation amplitudes of alpha, beta and gamma while searching; gamma's should
    /// exceed the yaw uncertainty, so the sweep passes through the true yaw.
    pub tilt_amplitude_deg: [f64; 3],
    /// Frequencies of the alpha, beta, gamma oscillations.
    pub tilt_frequency_hz: [f64; 3],
    /// The search succeeds once the tip is this far below the mouth (task frame).
    pub engage_depth_mm: f64,
    pub max_time_s: f64,
    /// The probe search's settings (`kind: probe`).
    pub probe: probe::ProbeParams,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchKind {
    /// Measure the face, trace the mouth with a corner of the tilted peg, fit the hole
    /// pose to the traces, insert there ([`probe`]).
    Probe,
    /// Descend and spiral with oscillating tilt and yaw until the peg drops in.
    Spiral,
}

impl SearchKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Probe => "probe",
            Self::Spiral => "spiral",
        }
    }
}

/// A search as a policy runs it: which one (the strategy's choice), its settings and the
/// part it looks for.
#[derive(Debug, Clone, Copy)]
pub struct Search<'a> {
    pub kind: SearchKind,
    pub params: &'a SearchParams,
    pub part: &'a Part,
}

impl Default for SearchParams {
    fn default() -> Self {
        Self {
            approach_height_mm: 5.0,
            approach_speed_mm_s: 10.0,
            stiffness: [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0],
            pitch_mm: 1.0,
            speed_mm_s: 15.0,
            max_radius_mm: 8.0,
            press_force_n: 5.0,
            tilt_amplitude_deg: [2.0, 2.0, 6.5],
            tilt_frequency_hz: [0.9, 1.3, 0.7],
            engage_depth_mm: 1.0,
            max_time_s: 60.0,
            probe: probe::ProbeParams::default(),
        }
    }
}

impl SearchParams {
    /// Where a trial starts the peg tip: above the estimated mouth, aligned with it.
    pub fn start_pose(&self, hole_estimate: &Isometry3<f64>) -> Isometry3<f64> {
        hole_estimate * local_translation(0.0, 0.0, self.approach_height_mm * 1e-3)
    }
}

/// How the search went, for the trial's record.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchOutcome {
    /// Sim time the search took: to the partial insertion, or until it gave up, s.
    pub duration_s: f64,
    /// The peg tip (base frame) when the search declared a partial insertion: the trial
    /// checks it against the true hole (a false detection is one the truth does not bear
    /// out).
    pub engaged_at: Option<Isometry3<f64>>,
    /// What the probe search measured, when it ran.
    pub probe: Option<probe::ProbeReport>,
    /// Deepest peg/hole interpenetration from the trial's start to the search's end, m
    /// (the search is a trial's first phase).
    pub max_penetration_m: f64,
}

/// Approach and search for a partial insertion; records how it went in `session.search`
/// and when it was reached in `session.partial_insertion_at_s`. Every policy starts with
/// this and continues from the state it leaves.
pub fn reach_partial_insertion(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    search: &Search<'_>,
) -> Result<bool, Stop> {
    let started = session.time_s();
    let params = search.params;
    let mut probe_report = None;
    let reached = match search.kind {
        SearchKind::Spiral => spiral_from_above(session, hole_estimate, params)?,
        SearchKind::Probe => {
            let mut report = probe::ProbeReport::default();
            let reached =
                probe::probe_search(session, hole_estimate, params, search.part, &mut report);
            probe_report = Some(report);
            reached?
        }
    };
    session.search = Some(SearchOutcome {
        duration_s: session.time_s() - started,
        engaged_at: reached.then_some(session.state.peg),
        probe: probe_report,
        max_penetration_m: session.peak_penetration_m,
    });
    if reached {
        session.partial_insertion_at_s = Some(session.time_s());
    }
    Ok(reached)
}

/// Descends onto the estimated mouth, then spirals (the `spiral` search).
fn spiral_from_above(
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
fn spiral_search(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    params: &SearchParams,
) -> Result<bool, Stop> {
    let stiffness = params.stiffness;
    let surface_z = measured_rel(session, frame).translation.z;
    let press_z = surface_z - params.press_force_n / stiffness[2].max(1e-9);
    let pitch = params.pitch_mm * 1e-3;
    let speed = params.speed_mm_s * 1e-3;
    let amplitude = params.tilt_amplitude_deg.map(f64::to_radians);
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
            primitives::oscillation(amplitude, params.tilt_frequency_hz, t),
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
