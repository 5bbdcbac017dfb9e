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

/// The tip's x-y speed over this window tells a tip held back by the mouth from one
/// sliding behind the spiral on friction (which lags it by a steady `press * mu / k`, but
/// moves at the spiral's speed).
const STALL_WINDOW_S: f64 = 0.2;
/// Held back: the tip moved less than this share of the spiral's speed over the window.
const STALL_BELOW: f64 = 0.25;
/// Free again (another stall may start a dwell): the tip moves at this share or more.
const FREE_ABOVE: f64 = 0.5;

/// Whether the spiral waits where the mouth holds the tip back (`search.dwell_s`): a
/// caught tip near the axis enters only when the yaw sway passes the hole's yaw, and the
/// spiral's spring, moving on at the search speed, would pull it out of the catch first.
/// Blind: it reads only the measured and commanded tip.
#[derive(Debug, Clone)]
struct Dwell {
    duration_s: f64,
    window: std::collections::VecDeque<(f64, [f64; 2])>,
    until_s: f64,
    armed: bool,
}

impl Dwell {
    fn new(duration_s: f64) -> Self {
        Self {
            duration_s,
            window: std::collections::VecDeque::new(),
            until_s: f64::NEG_INFINITY,
            armed: true,
        }
    }

    /// Whether the spiral holds still this period, given the tip's x-y at time `t`.
    fn holds(&mut self, t: f64, tip: [f64; 2], spiral_speed: f64) -> bool {
        if self.duration_s <= 0.0 {
            return false;
        }
        self.window.push_back((t, tip));
        while self
            .window
            .front()
            .is_some_and(|(t0, _)| t - t0 > STALL_WINDOW_S)
        {
            self.window.pop_front();
        }
        if t < self.until_s {
            return true;
        }
        let Some(&(t0, first)) = self.window.front() else {
            return false;
        };
        let span = t - t0;
        if span < 0.9 * STALL_WINDOW_S {
            return false; // not a whole window yet
        }
        let speed = (tip[0] - first[0]).hypot(tip[1] - first[1]) / span;
        if self.armed && speed < STALL_BELOW * spiral_speed {
            self.armed = false;
            self.until_s = t + self.duration_s;
            return true;
        }
        if speed > FREE_ABOVE * spiral_speed {
            self.armed = true;
        }
        false
    }
}

/// Spiral in x, y (out and back, see [`spiral_radius`]) with oscillation in alpha, beta,
/// gamma, pressing along -z, until the tip sinks below the engage depth or `max_time_s`
/// passes; with `dwell_s`, the spiral waits that long wherever the tip is held back
/// ([`Dwell`]). Returns whether a partial insertion was reached.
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
    let mut dwell = Dwell::new(params.dwell_s);
    loop {
        let t = session.time_s() - t0;
        if t > params.max_time_s {
            return Ok(false);
        }
        let radius = spiral_radius(pitch * theta / TAU, params.max_radius_mm * 1e-3);
        let tip = measured_rel(session, frame).translation;
        if !dwell.holds(t, [tip.x, tip.y], speed) {
            // Constant speed along the spiral; near the centre limit the angular rate.
            theta += speed * session.control_period_s / radius.max(pitch / 2.0);
        }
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
    use super::{Dwell, STALL_WINDOW_S, spiral_radius};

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

    /// The tip's x-y at time t of a path: free at the spiral's speed, then held still
    /// from `caught_at`, then free again from `freed_at`.
    fn path(t: f64, caught_at: f64, freed_at: f64, speed: f64) -> [f64; 2] {
        let moving = t.min(caught_at) + (t - freed_at).max(0.0);
        [speed * moving, 0.0]
    }

    #[test]
    fn a_dwell_starts_where_the_tip_is_held_back_and_once_per_catch() {
        let (speed, dt) = (0.015, 0.004);
        let mut dwell = Dwell::new(1.0);
        // Caught at 1 s, free from 2.5 s, caught again (for good) at 8 s.
        let held: Vec<bool> = (0..3000)
            .map(|k| {
                let t = f64::from(k) * dt;
                dwell.holds(t, path(t.min(8.0), 1.0, 2.5, speed), speed)
            })
            .collect();
        let starts: Vec<usize> = (1..held.len())
            .filter(|&k| held[k] && !held[k - 1])
            .collect();
        // One dwell per catch: still held when the first dwell ends, no second one there.
        assert_eq!(starts.len(), 2, "{starts:?}");
        for (start, caught_at) in starts.iter().zip([1.0, 8.0]) {
            let t = *start as f64 * dt;
            // The window must empty of free motion: the stall shows within the window.
            assert!(t > caught_at && t <= caught_at + STALL_WINDOW_S, "{t}");
            let length = held[*start..].iter().take_while(|h| **h).count();
            assert!((length as f64 * dt - 1.0).abs() < 1.5 * dt, "{length}");
        }
    }

    #[test]
    fn a_tip_lagging_on_friction_at_the_spirals_speed_starts_no_dwell() {
        let (speed, dt) = (0.015, 0.004);
        let mut dwell = Dwell::new(1.0);
        for k in 0..2000 {
            let t = f64::from(k) * dt;
            // 1.5 mm behind the target, moving at its speed.
            assert!(!dwell.holds(t, [speed * t - 0.0015, 0.0], speed), "{t}");
        }
        let mut off = Dwell::new(0.0);
        assert!(!off.holds(1.0, [0.0, 0.0], speed) && !off.holds(2.0, [0.0, 0.0], speed));
    }
}
