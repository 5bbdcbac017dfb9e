//! A trial cell that logs every command and the state it led to, into every log of the
//! strategies that share this part of the trial (a search is in each strategy's log).

use nalgebra::Isometry3;
use policies::robot::{Command, Robot, RobotError, RobotState};

use super::TrialLog;
use crate::trial::TrialCell;

#[derive(Debug)]
pub struct LoggedCell<'a, C: TrialCell + ?Sized> {
    pub inner: &'a mut C,
    pub logs: Vec<&'a mut TrialLog>,
}

impl<C: TrialCell + ?Sized> Robot for LoggedCell<'_, C> {
    fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
        let state = self.inner.command(command)?;
        for log in &mut self.logs {
            log.step(command, &state);
        }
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
        for log in &mut self.logs {
            log.state(&state);
        }
        Ok(state)
    }

    fn save(&mut self) -> Result<u64, RobotError> {
        self.inner.save()
    }

    fn restore(&mut self, id: u64) -> Result<(), RobotError> {
        self.inner.restore(id)
    }
}
