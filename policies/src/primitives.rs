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
use crate::ranges::{
    AMPLITUDE_MM, DURATION_S, FORCE_N, FREQUENCY_HZ, Fields, Ranged, SPEED_MM_S, TILT_DEG, between,
    positive,
};
use crate::session::{Session, Stop};

/// A sinusoidal oscillation of the setpoint's alpha, beta and gamma (ZYX angles in the
/// task frame): `amplitude_deg[k] sin(2 pi frequency_hz[k] t)`. The search, the collection,
/// the contact sampler and the direct baseline's wiggle add it to their setpoints so the
/// peg meets the walls at changing tilts. Both fields are required where a scenario sets
/// one: an oscillation is only meaningful as a pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Oscillation {
    pub amplitude_deg: [f64; 3],
    pub frequency_hz: [f64; 3],
}

impl Oscillation {
    /// The same amplitude on all three axes.
    pub const fn uniform(amplitude_deg: f64, frequency_hz: [f64; 3]) -> Self {
        Self {
            amplitude_deg: [amplitude_deg; 3],
            frequency_hz,
        }
    }

    /// The angles (rad) at `t` seconds from the oscillation's start.
    pub fn angles_at(&self, t: f64) -> [f64; 3] {
        std::array::from_fn(|k| {
            self.amplitude_deg[k].to_radians() * (TAU * self.frequency_hz[k] * t).sin()
        })
    }

    /// The period of the slowest axis that oscillates, s (0 when none does).
    pub fn slowest_period_s(&self) -> f64 {
        let slowest = self
            .frequency_hz
            .iter()
            .copied()
            .filter(|f| *f > 0.0)
            .fold(f64::INFINITY, f64::min);
        1.0 / slowest
    }
}

impl Ranged for Oscillation {
    fn ranges(&self, f: &mut Fields) {
        f.many("amplitude_deg", &self.amplitude_deg, TILT_DEG);
        f.many("frequency_hz", &self.frequency_hz, FREQUENCY_HZ);
    }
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

/// How close the measured peg must stay to a free-space target to count as there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settled {
    pub position_m: f64,
    pub angle_rad: f64,
    /// For this long without a break, s: a swinging peg passes through its target.
    pub for_s: f64,
}

/// Holds the last target for at least `min_s` and then until the measured peg has stayed
/// within `settled` of it, or `max_s` have passed; whether it settled. The compliant arm
/// lags a fast move or turn by millimetres (PyBullet: 6 mm behind a 40 mm/s glide, and a
/// 90 deg turn about the tip swings it 7 mm aside), so a fixed hold before meeting the
/// part is either long or not enough.
pub fn settle(
    session: &mut Session<'_>,
    stiffness: [f64; 6],
    settled: Settled,
    min_s: f64,
    max_s: f64,
) -> Result<bool, Stop> {
    let target = session.target;
    let dt = session.control_period_s;
    let (mut held_s, mut within_s) = (0.0, 0.0);
    while held_s < max_s {
        let state = session.impedance(target, stiffness)?;
        held_s += dt;
        let error = target.inverse() * state.peg;
        let close = error.translation.vector.norm() <= settled.position_m
            && error.rotation.angle() <= settled.angle_rad;
        within_s = if close { within_s + dt } else { 0.0 };
        if held_s >= min_s && within_s >= settled.for_s {
            return Ok(true);
        }
    }
    Ok(false)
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
    /// Sway of the tip in x and y, mm: x at beta's frequency and y at alpha's.
    pub translation_amplitude_mm: f64,
    /// The tilt and yaw oscillation about the pose held at the start.
    pub oscillation: Oscillation,
    /// Fastest descent of the push target.
    pub max_speed_mm_s: f64,
}

impl Default for WiggleParams {
    fn default() -> Self {
        Self {
            duration_s: 10.0,
            push_force_n: 10.0,
            translation_amplitude_mm: 0.2,
            oscillation: Oscillation::uniform(1.0, [1.7, 1.1, 0.8]),
            max_speed_mm_s: 5.0,
        }
    }
}

impl Ranged for WiggleParams {
    fn ranges(&self, f: &mut Fields) {
        f.one("duration_s", self.duration_s, between(0.0, 3600.0));
        f.one("push_force_n", self.push_force_n, FORCE_N);
        f.one(
            "translation_amplitude_mm",
            self.translation_amplitude_mm,
            AMPLITUDE_MM,
        );
        f.section("oscillation", &self.oscillation);
        f.one("max_speed_mm_s", self.max_speed_mm_s, SPEED_MM_S);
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
    let f = params.oscillation.frequency_hz;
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
        let [alpha, beta, gamma] = params.oscillation.angles_at(t);
        let rel = Isometry3::from_parts(
            nalgebra::Translation3::new(
                base.translation.x + amp_t * (TAU * f[1] * t).sin(),
                base.translation.y + amp_t * (TAU * f[0] * t).sin(),
                z,
            ),
            base.rotation * UnitQuaternion::from_euler_angles(alpha, beta, gamma),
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

impl Ranged for PushParams {
    fn ranges(&self, f: &mut Fields) {
        f.one("speed_mm_s", self.speed_mm_s, SPEED_MM_S);
        f.one("max_lead_mm", self.max_lead_mm, between(0.0, 100.0));
        f.one("stall_progress_mm", self.stall_progress_mm, AMPLITUDE_MM);
        f.one("stall_time_s", self.stall_time_s, positive(60.0));
        f.one("max_time_s", self.max_time_s, DURATION_S);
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use nalgebra::{Isometry3, Translation3};

    use super::*;
    use crate::robot::{Command, ControlMode, Robot, RobotError, RobotState};
    use crate::session::Limits;

    const PERIOD_S: f64 = 0.004;

    /// A peg that closes `gain` of its distance to the target per command (a first-order
    /// lag), or none of it when `gain` is zero (held by something).
    struct LaggingArm {
        gain: f64,
        state: RobotState,
    }

    impl Robot for LaggingArm {
        fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
            let ControlMode::CartesianImpedance { target, .. } = &command.mode else {
                return Err(RobotError::Backend("impedance only".into()));
            };
            self.state.time_s += command.duration_s;
            self.state.peg = self.state.peg.lerp_slerp(target, self.gain);
            Ok(self.state.clone())
        }
    }

    fn arm(gain: f64) -> LaggingArm {
        LaggingArm {
            gain,
            state: RobotState::at_rest(Isometry3::identity()),
        }
    }

    const SETTLED: Settled = Settled {
        position_m: 2e-4,
        angle_rad: 0.01,
        for_s: 0.05,
    };

    /// Settles a peg 5 mm behind its target; `(settled, seconds held, final error m)`.
    fn settle_behind(gain: f64, min_s: f64, max_s: f64) -> (bool, f64, f64) {
        let mut robot = arm(gain);
        let initial = robot.state.clone();
        let mut session = Session::new(&mut robot, Limits::unlimited(), PERIOD_S, 1.0, initial);
        session.target =
            Isometry3::from_parts(Translation3::new(5e-3, 0.0, 0.0), Default::default());
        let settled = settle(&mut session, [1000.0; 6], SETTLED, min_s, max_s).unwrap();
        let error = (session.target.inverse() * session.state.peg)
            .translation
            .vector
            .norm();
        (settled, session.time_s(), error)
    }

    /// 5 mm x 0.9^k is within 0.2 mm from k = 31 on; then 13 periods (0.05 s) more.
    #[test]
    fn settling_holds_until_the_peg_has_stayed_at_its_target() {
        let (settled, held_s, error) = settle_behind(0.1, 0.0, 1.0);
        assert!(settled);
        let periods = (held_s / PERIOD_S).round() as usize;
        assert_eq!(periods, 31 + 13 - 1, "{held_s} s");
        assert!(error < 2e-4, "{error}");
        // A longer minimum is kept even when the peg is there sooner.
        let (settled, held_s, _) = settle_behind(0.1, 0.4, 1.0);
        assert!(settled && (held_s - 0.4).abs() < PERIOD_S, "{held_s}");
    }

    #[test]
    fn settling_gives_up_after_its_longest_hold_when_the_peg_cannot_get_there() {
        let (settled, held_s, error) = settle_behind(0.0, 0.0, 0.6);
        assert!(!settled);
        assert!((held_s - 0.6).abs() < PERIOD_S, "{held_s}");
        assert!((error - 5e-3).abs() < 1e-12);
    }
}
