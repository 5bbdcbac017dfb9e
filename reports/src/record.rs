//! One line of `results.jsonl`: everything about a trial that follows from the scenario
//! and its seed (wall-clock times live in `timing.jsonl`, so that results are
//! byte-identical between runs).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Full depth within tolerance, inside the time limit, below the jam force.
    Inserted,
    /// Stopped by the jam force, or the peg stopped advancing short of full depth.
    Jammed,
    /// Time limit, or the search found no partial insertion in its budget.
    Timeout,
    /// The simulator went unstable (NaN, runaway penetration, engine warning).
    SimFault,
    /// Anything else (a Python exception, an unreachable pose).
    Error,
}

impl Outcome {
    pub const ALL: [Outcome; 5] = [
        Outcome::Inserted,
        Outcome::Jammed,
        Outcome::Timeout,
        Outcome::SimFault,
        Outcome::Error,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Inserted => "inserted",
            Self::Jammed => "jammed",
            Self::Timeout => "timeout",
            Self::SimFault => "sim_fault",
            Self::Error => "error",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    pub scenario: String,
    pub part: String,
    pub clearance_mm: f64,
    pub backend: String,
    pub policy: String,
    pub trial: u32,
    pub seed: u64,
    pub outcome: Outcome,
    /// Why, in words (the stop condition, the exception).
    pub reason: String,
    /// True hole pose relative to the nominal one: `[x, y, z]` mm, `[alpha, beta, gamma]` deg.
    pub hole_error: [f64; 6],
    /// The policy's final hole estimate relative to the truth (the baseline keeps the
    /// nominal pose, so this is minus the draw in effect).
    pub estimate_error: [f64; 6],
    /// Tip depth below the true mouth at the end, mm.
    pub depth_mm: f64,
    pub peak_force_n: f64,
    pub max_penetration_mm: f64,
    pub sim_time_s: f64,
    /// Contact observations registered (manifold policy; 0 otherwise).
    #[serde(default)]
    pub observations: usize,
    /// Registration iterations run (manifold policy; 0 otherwise).
    #[serde(default)]
    pub registration_iterations: usize,
}

#[cfg(test)]
impl TrialRecord {
    /// A gear record with zero errors, for tests.
    pub(crate) fn for_test(trial: u32, policy: &str, outcome: Outcome) -> Self {
        Self {
            scenario: "s".into(),
            part: "gear".into(),
            clearance_mm: 0.3,
            backend: "mujoco".into(),
            policy: policy.into(),
            trial,
            seed: 0,
            outcome,
            reason: String::new(),
            hole_error: [0.0; 6],
            estimate_error: [0.0; 6],
            depth_mm: 0.0,
            peak_force_n: 0.0,
            max_penetration_mm: 0.0,
            sim_time_s: 0.0,
            observations: 0,
            registration_iterations: 0,
        }
    }
}
