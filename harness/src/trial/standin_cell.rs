//! A trial cell around the stand-in robot (no simulator), for the harness's own tests.

use nalgebra::Isometry3;
use policies::robot::{Command, Robot, RobotError, RobotState};
use policies::standin::{StandInHole, StandInRobot};

use super::TrialCell;

#[derive(Debug)]
pub struct StandInCell {
    pub robot: StandInRobot,
    /// The hole's depth, mm (may differ from the scenario's, to make a peg stall).
    pub depth_mm: f64,
    /// `reset` fails with this backend error.
    pub fail_reset: Option<String>,
    saved: Vec<StandInRobot>,
}

impl StandInCell {
    pub fn new(depth_mm: f64) -> Self {
        let hole = StandInHole {
            pose: Isometry3::identity(),
            depth_mm,
            capture_mm: 0.3,
            clearance_mm: 0.3,
        };
        Self {
            robot: StandInRobot::new(hole, Isometry3::identity()),
            depth_mm,
            fail_reset: None,
            saved: Vec::new(),
        }
    }
}

impl Robot for StandInCell {
    fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
        self.robot.command(command)
    }
}

impl TrialCell for StandInCell {
    fn reset(
        &mut self,
        _seed: u64,
        hole: &Isometry3<f64>,
        peg_start: &Isometry3<f64>,
    ) -> Result<RobotState, RobotError> {
        if let Some(message) = &self.fail_reset {
            return Err(RobotError::Backend(message.clone()));
        }
        self.robot.hole.pose = *hole;
        self.robot.hole.depth_mm = self.depth_mm;
        self.saved.clear();
        Ok(self.robot.reset(*peg_start))
    }

    fn save(&mut self) -> Result<u64, RobotError> {
        self.saved.push(self.robot.clone());
        Ok(self.saved.len() as u64 - 1)
    }

    fn restore(&mut self, id: u64) -> Result<(), RobotError> {
        let saved = usize::try_from(id).ok().and_then(|i| self.saved.get(i));
        self.robot = saved
            .ok_or_else(|| RobotError::Backend(format!("no saved state {id}")))?
            .clone();
        Ok(())
    }
}
