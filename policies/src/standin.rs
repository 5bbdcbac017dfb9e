//! A stand-in robot: deterministic, instant, no simulator. It lets the policy logic
//! (session, primitives, search, policies, outcome classification) be tested on its own,
//! and shows what a real robot client must provide behind [`Robot`].
//!
//! The model is a point-like round peg over a block with a round blind hole, in the hole
//! frame `hole`:
//! - the tip goes where it is commanded in x, y and orientation, and in z down to what
//!   holds it: the block's top face (z = 0), or the hole's floor (z = -depth) once the tip
//!   is within `capture_mm` of the hole's axis;
//! - inside the hole the walls keep the tip within `clearance_mm` of the axis;
//! - what holds the tip pushes back like the commanded impedance would: the sensed force
//!   is `k` times how far the target lies beyond the surface, along the surface's normal.
//!
//! - optionally a catch ([`Catch`]): a point of the face that holds the tip back, as a
//!   mouth's edge holds a tilted peg, until the target pulls far enough away.
//!
//! Yaw and tilt do not matter to it, so it says nothing about part geometry; it is for
//! the control flow, not for physics claims.

use nalgebra::{Isometry3, Vector3};

use crate::robot::{Command, ControlMode, Robot, RobotError, RobotState};

/// The block and hole the stand-in's peg meets.
#[derive(Debug, Clone, PartialEq)]
pub struct StandInHole {
    /// The true hole frame (base frame): origin at the mouth centre, +z out of the hole.
    pub pose: Isometry3<f64>,
    pub depth_mm: f64,
    /// How close to the axis the tip must come to drop in.
    pub capture_mm: f64,
    /// How far from the axis the walls let the tip move once inside.
    pub clearance_mm: f64,
}

/// A point on the face (hole frame, mm) that holds the tip's x-y once the target comes
/// within `grab_mm` of it, until the target lies more than `release_mm` from it.
#[derive(Debug, Clone, PartialEq)]
pub struct Catch {
    pub at_mm: [f64; 2],
    pub grab_mm: f64,
    pub release_mm: f64,
}

#[derive(Debug, Clone)]
pub struct StandInRobot {
    pub hole: StandInHole,
    pub state: RobotState,
    /// The sensed force above which `contact` is set, N.
    pub contact_threshold_n: f64,
    /// Report the simulator as unstable from this time on (to test `sim_fault`).
    pub unstable_from_s: Option<f64>,
    pub catch: Option<Catch>,
    /// Whether the catch holds the tip now, and for how long it has held it in all, s.
    caught: bool,
    pub caught_s: f64,
}

impl StandInRobot {
    /// At rest with the tip at `start` (base frame).
    pub fn new(hole: StandInHole, start: Isometry3<f64>) -> Self {
        Self {
            hole,
            state: RobotState::at_rest(start),
            contact_threshold_n: 2.0,
            unstable_from_s: None,
            catch: None,
            caught: false,
            caught_s: 0.0,
        }
    }

    /// Places the tip at `start`, at rest, at time 0; the hole and the test settings
    /// (contact threshold, fault injection) stay.
    pub fn reset(&mut self, start: Isometry3<f64>) -> RobotState {
        *self = Self {
            unstable_from_s: self.unstable_from_s,
            contact_threshold_n: self.contact_threshold_n,
            catch: self.catch.clone(),
            ..Self::new(self.hole.clone(), start)
        };
        self.state.clone()
    }

    /// Where the tip ends up for `target` (both hole frame, m), and the force (hole frame,
    /// N) that holds it there.
    fn settle(
        &mut self,
        current: &Isometry3<f64>,
        target: &Isometry3<f64>,
        k: &[f64; 6],
    ) -> (Isometry3<f64>, Vector3<f64>) {
        let h = &self.hole;
        let (capture, clearance) = (h.capture_mm * 1e-3, h.clearance_mm * 1e-3);
        let mut tip = *target;
        let mut force = Vector3::zeros();
        let inside = current.translation.z < -1e-9;
        let xy = target.translation.vector.xy();
        if inside {
            // The walls: the tip stays within the clearance of the axis.
            let r = xy.norm();
            if r > clearance {
                let wall = xy * (clearance / r);
                tip.translation.x = wall.x;
                tip.translation.y = wall.y;
                let excess = xy - wall;
                force.x = -k[0] * excess.x;
                force.y = -k[1] * excess.y;
            }
        }
        if let Some(catch) = self.catch.as_ref().filter(|_| !inside) {
            let at = nalgebra::Vector2::new(catch.at_mm[0], catch.at_mm[1]) * 1e-3;
            let pull = (xy - at).norm();
            self.caught = if self.caught {
                pull <= catch.release_mm * 1e-3
            } else {
                pull <= catch.grab_mm * 1e-3
            };
            if self.caught {
                tip.translation.x = at.x;
                tip.translation.y = at.y;
                force.x = -k[0] * (xy.x - at.x);
                force.y = -k[1] * (xy.y - at.y);
            }
        }
        let over_hole = inside || (!self.caught && xy.norm() <= capture);
        let floor = if over_hole { -h.depth_mm * 1e-3 } else { 0.0 };
        if target.translation.z < floor {
            force.z = k[2] * (floor - target.translation.z);
            tip.translation.z = floor;
        }
        (tip, force)
    }
}

impl Robot for StandInRobot {
    fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
        self.state.time_s += command.duration_s;
        if let Some(t) = self.unstable_from_s
            && self.state.time_s >= t
        {
            return Err(RobotError::Unstable(format!(
                "stand-in made unstable at t={:.3} s",
                self.state.time_s
            )));
        }
        if let ControlMode::CartesianImpedance { target, stiffness } = &command.mode {
            let hole = self.hole.pose;
            let current = hole.inverse() * self.state.peg;
            let (tip, force) = self.settle(&current, &(hole.inverse() * target), stiffness);
            if self.caught {
                self.caught_s += command.duration_s;
            }
            let peg = hole * tip;
            let f = hole.rotation * force;
            self.state.peg = peg;
            self.state.flange = peg;
            self.state.wrench = [f.x, f.y, f.z, 0.0, 0.0, 0.0];
            self.state.contact = f.norm() > self.contact_threshold_n;
        }
        Ok(self.state.clone())
    }
}
