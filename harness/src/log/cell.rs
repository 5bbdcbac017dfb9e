//! A trial cell that logs every command and the state it led to.

use nalgebra::Isometry3;
use policies::robot::{Command, Robot, RobotError, RobotState};

use super::TrialLog;
use crate::trial::TrialCell;

#[derive(Debug)]
pub struct LoggedCell<'a, C: TrialCell + ?Sized> {
    pub inner: &'a mut C,
    pub log: &'a mut TrialLog,
}

impl<C: TrialCell + ?Sized> Robot for LoggedCell<'_, C> {
    fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
        let state = self.inner.command(command)?;
        self.log.step(command, &state);
        Ok(state)
    }
}

impl<C: TrialCell + ?Sized> TrialCell for LoggedCell<'_, C> {
    fn reset(
        &mut self,
        seed: u64,
        hole: &Isometry3<f64>,
        peg_start: &Isometry3<f64>,
    ) -> Result<RobotState, RobotError> {
        let state = self.inner.reset(seed, hole, peg_start)?;
        self.log.state(&state);
        Ok(state)
    }
}
