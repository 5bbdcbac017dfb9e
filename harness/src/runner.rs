//! Runs one (trial, policy) task in a trial cell (the embedded interpreter's env, or any
//! other [`TrialCell`]): the trial, its MCAP log and its timing. The same code runs in
//! `harness run` (one process), in each worker of `harness run -j N` (`pool.rs`) and in
//! each shard, so a trial's result does not depend on where it ran.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use policies::part::Part;
use policies::projection::Projection;
use reports::TrialRecord;
use serde::{Deserialize, Serialize};

use crate::log::{LogError, LogMeta, LoggedCell, TrialLog};
use crate::scenario::{ProjectionKind, Scenario};
use crate::trial::{TrialCell, TrialResult, nominal_hole, run_trial, trial_spec};

/// One unit of work.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Task {
    pub trial: u32,
    /// The strategy's name (`Scenario::policies`).
    pub policy: String,
}

/// The projections a run's strategies register with, each built once.
pub type Projections = BTreeMap<ProjectionKind, Box<dyn Projection>>;

/// A finished task: the reproducible record and the wall-clock facts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finished {
    pub record: TrialRecord,
    #[serde(deserialize_with = "reports::record::nullable::number")]
    pub wall_time_s: f64,
    pub registration_time_s: Option<f64>,
}

/// Every (trial, policy) of a scenario in canonical order (the order of results.jsonl),
/// restricted to the trials `keep` accepts.
pub fn tasks(scenario: &Scenario, keep: impl Fn(u32) -> bool) -> Vec<Task> {
    (0..scenario.trials)
        .filter(|&t| keep(t))
        .flat_map(|trial| {
            scenario.policies.iter().map(move |policy| Task {
                trial,
                policy: policy.clone(),
            })
        })
        .collect()
}

pub struct TrialRunner<C: TrialCell> {
    /// The simulated cell the trials run in (`PyEnv` in the harness).
    pub cell: C,
    pub scenario: Scenario,
    pub part: Part,
    pub projections: Projections,
    /// The effective scenario YAML and the versions, for each log's metadata.
    pub scenario_text: String,
    pub versions: BTreeMap<String, String>,
    /// The run directory (logs go to its `mcap/`).
    pub run_dir: PathBuf,
}

impl<C: TrialCell> TrialRunner<C> {
    pub fn log_path(&self, task: &Task) -> PathBuf {
        self.run_dir
            .join("mcap")
            .join(format!("trial{:04}-{}.mcap", task.trial, task.policy))
    }

    /// Runs the task; a log that cannot be written is the only error (the trial's own
    /// failures are outcomes in its record).
    pub fn run(&mut self, task: &Task) -> Result<Finished, LogError> {
        let started = Instant::now();
        let spec = trial_spec(&self.scenario, task.trial);
        let projection = projection_for(&self.scenario, &self.projections, &task.policy);
        let result = if self.scenario.log.mcap {
            let meta = LogMeta {
                scenario_text: self.scenario_text.clone(),
                scenario_name: self.scenario.name.clone(),
                trial: task.trial,
                seed: spec.seed,
                policy: task.policy.clone(),
                backend: self.scenario.backend.name().into(),
                versions: self.versions.clone(),
            };
            let log_cfg = &self.scenario.log;
            let mut log = TrialLog::create(
                &self.log_path(task),
                &meta,
                log_cfg.rate_hz,
                log_cfg.compression,
            )?;
            log.scene(
                &self.part,
                &(nominal_hole(&self.scenario) * spec.hole_error.to_isometry()),
            );
            let result = {
                let mut cell = LoggedCell {
                    inner: &mut self.cell,
                    log: &mut log,
                };
                run_trial(
                    &mut cell,
                    &self.scenario,
                    &self.part,
                    &spec,
                    &task.policy,
                    projection,
                )
            };
            let belief = &result.belief;
            if !belief.observed.is_empty() {
                log.observations(belief.registered_at_s, &belief.observed);
            }
            if let Some(registration) = &belief.registration {
                log.registration(belief.registered_at_s, registration);
            }
            log.finish(result.record.sim_time_s, &result.record)?;
            result
        } else {
            run_trial(
                &mut self.cell,
                &self.scenario,
                &self.part,
                &spec,
                &task.policy,
                projection,
            )
        };
        let TrialResult {
            record,
            registration_time_s,
            ..
        } = result;
        Ok(Finished {
            record,
            wall_time_s: started.elapsed().as_secs_f64(),
            registration_time_s,
        })
    }
}

/// The projection the strategy `name` registers with, if it has one.
pub fn projection_for<'a>(
    scenario: &Scenario,
    projections: &'a Projections,
    name: &str,
) -> Option<&'a dyn Projection> {
    let kind = scenario.pipeline(name).ok()?.projection;
    projections.get(&kind).map(|p| p.as_ref())
}

/// Versions recorded in every log: the engines', the harness's and the mcap crate's.
pub fn log_versions(engines: &[(String, String)]) -> BTreeMap<String, String> {
    let mut versions: BTreeMap<String, String> = engines.iter().cloned().collect();
    versions.insert("harness".into(), crate::VERSION.into());
    versions.insert("mcap_crate".into(), crate::log::MCAP_CRATE_VERSION.into());
    versions
}

impl<C: TrialCell> std::fmt::Debug for TrialRunner<C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrialRunner")
            .field("scenario", &self.scenario.name)
            .field("run_dir", &self.run_dir)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use reports::Outcome;

    use super::*;
    use crate::trial::standin_cell::StandInCell;

    fn runner(cell: StandInCell, run_dir: &std::path::Path) -> TrialRunner<StandInCell> {
        // No hole error: the believed hole is the true one.
        let scenario = Scenario::parse(
            "name: stand-in\npart: {kind: gear, clearance_mm: 0.3}\n\
             hole: {error_xy_mm: 0, error_rotation_deg: 0}\n",
            std::path::Path::new("stand-in.yaml"),
        )
        .unwrap();
        let part = Part::build(&scenario.part).unwrap();
        TrialRunner {
            cell,
            scenario,
            part,
            projections: Projections::new(),
            scenario_text: String::new(),
            versions: log_versions(&[]),
            run_dir: run_dir.to_owned(),
        }
    }

    #[test]
    fn the_runner_runs_a_trial_and_its_log_in_any_cell() {
        let dir = tempfile::tempdir().unwrap();
        let mut runner = runner(StandInCell::new(15.0), dir.path());
        let task = Task {
            trial: 0,
            policy: "direct".into(),
        };
        let done = runner.run(&task).unwrap();
        let r = &done.record;
        assert_eq!(r.outcome, Outcome::Inserted, "{}", r.reason);
        assert!(r.partial_insertion);
        assert!(runner.log_path(&task).is_file());
        assert!(done.wall_time_s > 0.0);
    }

    #[test]
    fn a_cell_that_cannot_reset_gives_an_error_record_and_a_log() {
        let dir = tempfile::tempdir().unwrap();
        let mut cell = StandInCell::new(15.0);
        cell.fail_reset = Some("no scene".into());
        let mut runner = runner(cell, dir.path());
        let task = Task {
            trial: 1,
            policy: "direct".into(),
        };
        let done = runner.run(&task).unwrap();
        assert_eq!(done.record.outcome, Outcome::Error);
        assert_eq!(done.record.reason, "no scene");
        assert!(
            runner.log_path(&task).is_file(),
            "the log holds the failed result"
        );
    }
}
