//! A geometric stand-in robot: the part's exact prisms block the peg, so logic that
//! depends on the part's shape (the probe search's touches, traces and fit) can be tested
//! without a simulator. The point-like [`crate::standin::StandInRobot`] is for control
//! flow; this one is for geometry.
//!
//! The tip goes to the commanded target unless the straight path there (translation and
//! slerp) meets the block ([`PrismCollider`], exact); then it stops at the path's last
//! free pose. What stops it pushes back as the commanded impedance would: the sensed
//! force is the stiffness times how far the target lies beyond the reached pose (tool
//! frame), the torque zero. There is no friction, no sliding along a wall, no dynamics:
//! a peg in contact stays where it touched until its target moves away.

use nalgebra::{Isometry3, Vector3};

use crate::part::Part;
use crate::part::collide::PrismCollider;
use crate::robot::{Command, ControlMode, Robot, RobotError, RobotState};

/// Bisection steps along a blocked path: 2^-24 of a control period's motion.
const BISECTIONS: usize = 24;

#[derive(Debug, Clone)]
pub struct PrismStandIn {
    collider: PrismCollider,
    /// The true hole frame (base frame, m).
    pub hole: Isometry3<f64>,
    pub state: RobotState,
    /// The sensed force above which `contact` is set, N.
    pub contact_threshold_n: f64,
}

impl PrismStandIn {
    /// At rest with the tip at `start` (base frame), the block of `part` at `hole`.
    pub fn new(part: &Part, hole: Isometry3<f64>, start: Isometry3<f64>) -> Self {
        Self {
            collider: PrismCollider::for_part(part),
            hole,
            state: RobotState::at_rest(start),
            contact_threshold_n: 2.0,
        }
    }

    /// Whether the peg at `peg` (base frame) meets the block.
    fn blocked(&self, peg: &Isometry3<f64>) -> bool {
        let mut rel = self.hole.inverse() * peg;
        rel.translation.vector *= 1e3;
        self.collider.intersects(&rel)
    }
}

impl Robot for PrismStandIn {
    fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
        self.state.time_s += command.duration_s;
        let ControlMode::CartesianImpedance { target, stiffness } = &command.mode else {
            return Err(RobotError::Backend(
                "the prism stand-in tracks Cartesian impedance targets only".into(),
            ));
        };
        let from = self.state.peg;
        let reached = if self.blocked(target) {
            let (mut free, mut hit) = (0.0, 1.0);
            for _ in 0..BISECTIONS {
                let mid = 0.5 * (free + hit);
                if self.blocked(&from.lerp_slerp(target, mid)) {
                    hit = mid;
                } else {
                    free = mid;
                }
            }
            from.lerp_slerp(target, free)
        } else {
            *target
        };
        let lead_tool =
            reached.rotation.inverse() * (target.translation.vector - reached.translation.vector);
        let force = reached.rotation
            * Vector3::new(
                -stiffness[0] * lead_tool.x,
                -stiffness[1] * lead_tool.y,
                -stiffness[2] * lead_tool.z,
            );
        // Only a blocked path leaves a lead: a free target is reached exactly.
        let force = if reached == *target {
            Vector3::zeros()
        } else {
            force
        };
        self.state.peg = reached;
        self.state.flange = reached;
        self.state.wrench = [force.x, force.y, force.z, 0.0, 0.0, 0.0];
        self.state.contact = force.norm() > self.contact_threshold_n;
        Ok(self.state.clone())
    }
}
