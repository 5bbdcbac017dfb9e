//! One simulated robot cell: an `insertion_envs.Env` behind the `Robot` trait.

use nalgebra::Isometry3;
use policies::pose::{from_wxyz, to_wxyz};
use policies::robot::{Command, ControlMode, Robot, RobotError, RobotState};
use pyo3::prelude::*;

use super::describe;

#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("the scene could not be built: {0}")]
    Build(String),
}

/// Where a cell's wall time went, summed over its `step` calls (for `harness bench`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepStats {
    pub calls: u64,
    /// Wall time of the calls as seen from Rust: conversion, the call, the state back.
    pub call_s: f64,
    /// Of that, the time inside `Env.step` (engine and control law).
    pub inside_s: f64,
    /// Physics steps taken.
    pub physics_steps: u64,
}

#[derive(Debug)]
pub struct PyEnv {
    env: Py<PyAny>,
    unstable: Py<PyAny>,
    pub stats: StepStats,
    steps_since_reset: u64,
    /// `steps_since_reset` at each saved state, so the step count stays right.
    saved_steps: std::collections::BTreeMap<u64, u64>,
}

impl PyEnv {
    /// Builds the scene from its config (JSON text; see `scene::scene_config`).
    pub fn new(scene_config_json: &str) -> Result<Self, EnvError> {
        Python::attach(|py| {
            let build = || -> PyResult<(Py<PyAny>, Py<PyAny>)> {
                let config = py
                    .import("json")?
                    .call_method1("loads", (scene_config_json,))?;
                let module = py.import("insertion_envs")?;
                let env = module.call_method1("make_env", (config,))?;
                Ok((env.unbind(), module.getattr("SimulatorUnstable")?.unbind()))
            };
            build()
                .map(|(env, unstable)| Self {
                    env,
                    unstable,
                    stats: StepStats::default(),
                    steps_since_reset: 0,
                    saved_steps: Default::default(),
                })
                .map_err(|e| EnvError::Build(describe(py, &e)))
        })
    }

    /// Places the hole block and the robot (peg tip at `peg_start`, at rest).
    pub fn reset(
        &mut self,
        seed: u64,
        hole: &Isometry3<f64>,
        peg_start: &Isometry3<f64>,
    ) -> Result<RobotState, RobotError> {
        self.steps_since_reset = 0;
        self.saved_steps.clear();
        Python::attach(|py| {
            let result = self.env.bind(py).call_method1(
                "reset",
                (seed, to_wxyz(hole).to_vec(), to_wxyz(peg_start).to_vec()),
            );
            self.state_from(py, result)
        })
    }

    /// Engine and package versions, for the run's metadata.
    /// Saves the env's whole state ([`crate::trial::TrialCell::save`]).
    pub fn save(&mut self) -> Result<u64, RobotError> {
        Python::attach(|py| {
            self.env
                .bind(py)
                .call_method0("save")
                .and_then(|id| id.extract::<u64>())
                .map_err(|e| RobotError::Backend(describe(py, &e)))
        })
        .inspect(|id| {
            self.saved_steps.insert(*id, self.steps_since_reset);
        })
    }

    /// Back to a saved state ([`crate::trial::TrialCell::restore`]).
    pub fn restore(&mut self, id: u64) -> Result<(), RobotError> {
        Python::attach(|py| {
            self.env
                .bind(py)
                .call_method1("restore", (id,))
                .map(|_| ())
                .map_err(|e| RobotError::Backend(describe(py, &e)))
        })?;
        if let Some(steps) = self.saved_steps.get(&id) {
            self.steps_since_reset = *steps;
        }
        Ok(())
    }

    pub fn versions() -> Result<Vec<(String, String)>, EnvError> {
        Python::attach(|py| {
            let get = || -> PyResult<Vec<(String, String)>> {
                py.import("insertion_envs")?
                    .call_method0("versions")?
                    .call_method0("items")?
                    .try_iter()?
                    .map(|item| item?.extract::<(String, String)>())
                    .collect()
            };
            get().map_err(|e| EnvError::Build(describe(py, &e)))
        })
    }

    /// Physics steps per second of `Env.step` and of the engine alone in the canonical
    /// states (`insertion_envs.bench`): (state, contacts, env, raw) per state.
    pub fn state_rates(
        &self,
        depth_m: f64,
        mouth_half_width_m: f64,
    ) -> Result<Vec<(String, u32, f64, f64)>, EnvError> {
        Python::attach(|py| {
            let rates = || -> PyResult<Vec<(String, u32, f64, f64)>> {
                py.import("insertion_envs.bench")?
                    .call_method1(
                        "state_rates",
                        (self.env.bind(py), depth_m, mouth_half_width_m),
                    )?
                    .extract()
            };
            rates().map_err(|e| EnvError::Build(describe(py, &e)))
        })
    }

    /// How far the peg's tilt follows a commanded sinusoid (`insertion_envs.bench.tilt_response`):
    /// (gain, lag ms, min deg, max deg, peak force N).
    pub fn tilt_response(
        &self,
        z_m: f64,
        translation_stiffness: [f64; 3],
        rotation_stiffness: f64,
        frequency_hz: f64,
        amplitude_deg: f64,
    ) -> Result<(f64, f64, f64, f64, f64), EnvError> {
        Python::attach(|py| {
            let response = || -> PyResult<(f64, f64, f64, f64, f64)> {
                py.import("insertion_envs.bench")?
                    .call_method1(
                        "tilt_response",
                        (
                            self.env.bind(py),
                            z_m,
                            translation_stiffness.to_vec(),
                            rotation_stiffness,
                            frequency_hz,
                            amplitude_deg,
                        ),
                    )?
                    .extract()
            };
            response().map_err(|e| EnvError::Build(describe(py, &e)))
        })
    }

    fn state_from(
        &self,
        py: Python<'_>,
        result: PyResult<Bound<'_, PyAny>>,
    ) -> Result<RobotState, RobotError> {
        let map_err = |e: PyErr| {
            if e.is_instance(py, self.unstable.bind(py)) {
                RobotError::Unstable(e.value(py).to_string())
            } else {
                RobotError::Backend(describe(py, &e))
            }
        };
        let state = result.map_err(map_err)?;
        let read = || -> PyResult<RobotState> {
            let pose = |key: &str| -> PyResult<Isometry3<f64>> {
                Ok(from_wxyz(&state.get_item(key)?.extract::<[f64; 7]>()?))
            };
            Ok(RobotState {
                time_s: state.get_item("time")?.extract()?,
                q: state.get_item("q")?.extract()?,
                flange: pose("flange_pose")?,
                peg: pose("peg_pose")?,
                wrench: state.get_item("wrench")?.extract()?,
                contact: state.get_item("contact")?.extract()?,
                penetration_m: state.get_item("penetration")?.extract()?,
            })
        };
        read().map_err(|e| RobotError::Backend(describe(py, &e)))
    }
}

impl crate::trial::TrialCell for PyEnv {
    fn reset(
        &mut self,
        seed: u64,
        hole: &Isometry3<f64>,
        peg_start: &Isometry3<f64>,
    ) -> Result<RobotState, RobotError> {
        PyEnv::reset(self, seed, hole, peg_start)
    }

    fn save(&mut self) -> Result<u64, RobotError> {
        PyEnv::save(self)
    }

    fn restore(&mut self, id: u64) -> Result<(), RobotError> {
        PyEnv::restore(self, id)
    }
}

impl Robot for PyEnv {
    fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
        let started = std::time::Instant::now();
        let state = Python::attach(|py| {
            let env = self.env.bind(py);
            let result = match &command.mode {
                ControlMode::CartesianImpedance { target, stiffness } => env.call_method1(
                    "step",
                    (
                        "cartesian_impedance",
                        to_wxyz(target).to_vec(),
                        stiffness.to_vec(),
                        command.damping_ratio,
                        command.duration_s,
                    ),
                ),
                ControlMode::JointPosition { q } => env.call_method1(
                    "step",
                    (
                        "joint_position",
                        q.to_vec(),
                        Vec::<f64>::new(),
                        command.damping_ratio,
                        command.duration_s,
                    ),
                ),
            };
            if let Ok(state) = &result {
                let read = |key: &str| state.get_item(key).and_then(|v| v.extract::<f64>());
                self.stats.inside_s += read("step_wall_s").unwrap_or(0.0);
                // Cumulative since the reset; the difference is this call's.
                let total = read("physics_steps").unwrap_or(0.0) as u64;
                self.stats.physics_steps += total.saturating_sub(self.steps_since_reset);
                self.steps_since_reset = total;
            }
            self.state_from(py, result)
        });
        self.stats.calls += 1;
        self.stats.call_s += started.elapsed().as_secs_f64();
        state
    }
}
