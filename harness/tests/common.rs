//! Shared by the integration tests: scenes of each built-in part on each backend.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::sync::Once;

use harness::python::bootstrap;
use harness::python::env::PyEnv;
use harness::scenario::{Backend, Scenario};
use harness::scene::scene_config;
use policies::part::Part;

pub const PARTS: [(&str, f64); 3] = [("cross", 0.1), ("gear", 0.3), ("extrusion", 1.0)];

pub fn root() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

static PYTHON: Once = Once::new();

/// Makes the engine packages importable (creating .venv on first use).
pub fn python() {
    PYTHON.call_once(|| {
        bootstrap::prepare(&root()).expect("Python environment");
    });
}

/// A 10 mm deep hole of `part` on `backend` (on PyBullet at the step the harness picks
/// for the part's clearance).
pub fn scenario(part: &str, clearance: f64, backend: Backend) -> Scenario {
    let text = format!(
        "name: test\nbackend: mujoco\npart: {{kind: {part}, clearance_mm: {clearance}, depth_mm: 10}}\n"
    );
    let mut scenario = Scenario::parse(&text, Path::new("test.yaml")).unwrap();
    scenario.backend = backend;
    scenario.validate(Path::new("test.yaml")).unwrap();
    scenario
}

pub fn cell(scenario: &Scenario) -> (PyEnv, Part) {
    python();
    let part = Part::build(&scenario.part).unwrap();
    let env = PyEnv::new(&scene_config(scenario, &part).to_json()).unwrap();
    (env, part)
}
