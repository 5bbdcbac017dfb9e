//! Motion primitives: setpoint streams in a task frame (the hole-pose estimate). The
//! search for a partial insertion built from them is `search.rs`.
//!
//! Each primitive streams one impedance setpoint per control period through a
//! [`Session`] and returns when its goal or its own time budget is reached. Poses `rel`
//! are the commanded peg-tip pose in the task frame; the base-frame target is
//! `frame * rel`.

use std::f64::consts::TAU;

use nalgebra::{Isometry3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::pose::{local_rotation, local_translation};
use crate::session::{Session, Stop};

/// Angles (rad) of a sinusoidal oscillation in alpha, beta, gamma at time `t`:
/// `amplitude[k] sin(2 pi frequency[k] t)`. Searching and probing add it to their setpoints
/// so the peg meets the walls at changing tilts.
pub fn oscillation(amplitude_rad: [f64; 3], frequency_hz: [f64; 3], t: f64) -> [f64; 3] {
    std::array::from_fn(|k| amplitude_rad[k] * (TAU * frequency_hz[k] * t).sin())
}

/// The task-frame setpoint with translation `xyz` (m) and ZYX angles `angles` (rad) in
/// that frame.
pub fn setpoint(xyz: [f64; 3], angles: [f64; 3]) -> Isometry3<f64> {
    local_translation(xyz[0], xyz[1], xyz[2]) * local_rotation(angles[0], angles[1], angles[2])
}

/// The peg tip's pose in the task frame, as measured.
pub fn measured_rel(session: &Session<'_>, frame: &Isometry3<f64>) -> Isometry3<f64> {
    frame.inverse() * session.state.peg
}

/// Moves the target in a straight line (slerp for orientation) to `goal_rel` at
/// `speed_mps`, then holds for `settle_s`.
pub fn move_to(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    goal_rel: &Isometry3<f64>,
    speed_mps: f64,
    settle_s: f64,
    stiffness: [f64; 6],
) -> Result<(), Stop> {
    let start = frame.inverse() * session.target;
    let distance = (goal_rel.translation.vector - start.translation.vector).norm();
    let steps = ((distance / speed_mps) / session.control_period_s)
        .ceil()
        .max(1.0) as usize;
    for k in 1..=steps {
        let s = k as f64 / steps as f64;
        let rel = start.lerp_slerp(goal_rel, s);
        session.impedance(frame * rel, stiffness)?;
    }
    let settle = (settle_s / session.control_period_s).ceil() as usize;
    for _ in 0..settle {
        session.impedance(frame * goal_rel, stiffness)?;
    }
    Ok(())
}

/// Lowers the target along the task frame's -z from `start_rel` until the contact flag
/// rises or `max_travel_m` is covered. Returns whether contact was made.
pub fn descend_until_contact(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    start_rel: &Isometry3<f64>,
    speed_mps: f64,
    max_travel_m: f64,
    stiffness: [f64; 6],
) -> Result<bool, Stop> {
    let dz = speed_mps * session.control_period_s;
    let steps = (max_travel_m / dz).ceil() as usize;
    for k in 1..=steps {
        let rel = local_translation(0.0, 0.0, -(k as f64) * dz) * start_rel;
        if session.impedance(frame * rel, stiffness)?.contact {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Parameters of the oscillating push that follows the search in the direct baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WiggleParams {
    pub duration_s: f64,
    pub push_force_n: f64,
    pub translation_amplitude_mm: f64,
    pub rotation_amplitude_deg: f64,
    pub frequency_hz: [f64; 3],
    /// Fastest descent of the push target.
    pub max_speed_mm_s: f64,
}

impl Default for WiggleParams {
    fn default() -> Self {
        Self {
            duration_s: 10.0,
            push_force_n: 10.0,
            translation_amplitude_mm: 0.2,
            rotation_amplitude_deg: 1.0,
            frequency_hz: [1.1, 1.7, 0.8],
            max_speed_mm_s: 5.0,
        }
    }
}

/// Oscillates about the pose held at its start while pushing along the task frame's -z.
pub fn wiggle_push(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    params: &WiggleParams,
    stiffness: [f64; 6],
) -> Result<(), Stop> {
    let base = measured_rel(session, frame);
    let amp_t = params.translation_amplitude_mm * 1e-3;
    let amp_r = params.rotation_amplitude_deg.to_radians();
    let f = params.frequency_hz;
    let t0 = session.time_s();
    let lead = params.push_force_n / stiffness[2].max(1e-9);
    let step = params.max_speed_mm_s * 1e-3 * session.control_period_s;
    let mut z = base.translation.z;
    while session.time_s() - t0 < params.duration_s {
        let t = session.time_s() - t0;
        // The push target leads the tip by a fixed offset (a constant push force) but
        // descends no faster than max_speed, so a peg that comes free does not fall
        // onto the floor.
        let tip_z = measured_rel(session, frame).translation.z;
        z = (z - step).max(tip_z - lead);
        let rel = Isometry3::from_parts(
            nalgebra::Translation3::new(
                base.translation.x + amp_t * (TAU * f[0] * t).sin(),
                base.translation.y + amp_t * (TAU * f[1] * t).sin(),
                z,
            ),
            base.rotation
                * UnitQuaternion::from_euler_angles(
                    amp_r * (TAU * f[1] * t).sin(),
                    amp_r * (TAU * f[0] * t).sin(),
                    amp_r * (TAU * f[2] * t).sin(),
                ),
        );
        session.impedance(frame * rel, stiffness)?;
    }
    Ok(())
}

/// Parameters of a straight push along the peg's axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushParams {
    pub speed_mm_s: f64,
    /// How far the target may lead the tip: caps the push force at `k_z * lead`.
    pub max_lead_mm: f64,
    /// The push ends when the tip has advanced less than this ...
    pub stall_progress_mm: f64,
    /// ... over this long.
    pub stall_time_s: f64,
    pub max_time_s: f64,
}

impl Default for PushParams {
    fn default() -> Self {
        Self {
            speed_mm_s: 10.0,
            max_lead_mm: 15.0,
            stall_progress_mm: 0.05,
            stall_time_s: 1.0,
            max_time_s: 10.0,
        }
    }
}

/// Pushes along the axis `axis_frame`'s -z (a pose whose z is the insertion direction)
/// until the tip stops advancing. Returns the distance advanced, metres.
pub fn push_along_axis(
    session: &mut Session<'_>,
    axis_frame: &Isometry3<f64>,
    params: &PushParams,
    stiffness: [f64; 6],
) -> Result<f64, Stop> {
    let start = measured_rel(session, axis_frame).translation.z;
    let t0 = session.time_s();
    let mut window = (t0, start);
    let lead = params.max_lead_mm * 1e-3;
    let speed = params.speed_mm_s * 1e-3;
    loop {
        let t = session.time_s() - t0;
        let tip = measured_rel(session, axis_frame).translation.z;
        let z = (start - speed * t).max(tip - lead);
        let rel = local_translation(0.0, 0.0, z);
        session.impedance(axis_frame * rel, stiffness)?;
        let now = session.time_s();
        let tip = measured_rel(session, axis_frame).translation.z;
        if now - window.0 >= params.stall_time_s {
            if window.1 - tip < params.stall_progress_mm * 1e-3 {
                return Ok(start - tip);
            }
            window = (now, tip);
        }
        if t > params.max_time_s {
            return Ok(start - tip);
        }
    }
}

/// Aligns the tip with `estimate`'s axis at its current depth, then pushes along that
/// axis until it stops advancing (see [`push_along_axis`]). Returns the distance advanced,
/// metres. Every policy that ends on a hole estimate inserts this way.
pub fn align_and_push(
    session: &mut Session<'_>,
    estimate: &Isometry3<f64>,
    align_speed_mps: f64,
    push: &PushParams,
    stiffness: [f64; 6],
) -> Result<f64, Stop> {
    let depth = measured_rel(session, estimate).translation.z;
    let aligned = local_translation(0.0, 0.0, depth);
    move_to(session, estimate, &aligned, align_speed_mps, 0.3, stiffness)?;
    push_along_axis(session, estimate, push, stiffness)
}
