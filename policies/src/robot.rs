//! The robot as policies see it: send a setpoint in a control mode for a duration, read
//! back the measured state. Any simulator (or a real iiwa client) implements [`Robot`];
//! policies know nothing else about where the state comes from.

use nalgebra::Isometry3;

/// How the robot's own controller tracks the setpoint.
#[derive(Debug, Clone, PartialEq)]
pub enum ControlMode {
    /// Joint angles (rad), tracked by the robot's joint PD with gravity compensation.
    JointPosition { q: [f64; 7] },
    /// Peg-tip pose in the base frame, with stiffness in the tool frame:
    /// `[kx, ky, kz]` N/m, then `[ka, kb, kg]` N m/rad.
    CartesianImpedance {
        target: Isometry3<f64>,
        stiffness: [f64; 6],
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    pub mode: ControlMode,
    /// Damping as a ratio of critical damping, per axis.
    pub damping_ratio: f64,
    /// Sim time to track this setpoint before the next one, seconds.
    pub duration_s: f64,
}

/// What the robot measures after a command.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    pub time_s: f64,
    pub q: [f64; 7],
    pub flange: Isometry3<f64>,
    /// Peg-tip frame in the base frame.
    pub peg: Isometry3<f64>,
    /// External force (N) and torque about the flange (N m), base frame, as sensed.
    pub wrench: [f64; 6],
    /// Whether the sensed force exceeds the contact threshold.
    pub contact: bool,
    /// Deepest peg/hole interpenetration during the command, metres (simulators only).
    pub penetration_m: f64,
}

impl RobotState {
    /// At rest at time zero with the peg (and flange) at `peg`, nothing sensed: where a
    /// stand-in robot starts.
    pub fn at_rest(peg: Isometry3<f64>) -> Self {
        Self {
            time_s: 0.0,
            q: [0.0; 7],
            flange: peg,
            peg,
            wrench: [0.0; 6],
            contact: false,
            penetration_m: 0.0,
        }
    }

    pub fn force_norm(&self) -> f64 {
        let [fx, fy, fz, ..] = self.wrench;
        (fx * fx + fy * fy + fz * fz).sqrt()
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// The simulator left its valid regime; the trial is a `sim_fault`.
    #[error("simulator unstable: {0}")]
    Unstable(String),
    /// Anything else that went wrong in the backend (with its traceback, if any).
    #[error("backend error: {0}")]
    Backend(String),
}

pub trait Robot {
    fn command(&mut self, command: &Command) -> Result<RobotState, RobotError>;
}
