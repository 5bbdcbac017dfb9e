//! Runs one (trial, policy) task in an embedded interpreter: the trial, its MCAP log and
//! its timing. The same code runs in `harness run` (one process) and in each worker of
//! `harness run -j N` (`pool.rs`), so a trial's result does not depend on where it ran.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use policies::part::Part;
use policies::projection::Projection;
use reports::TrialRecord;
use serde::{Deserialize, Serialize};

use crate::log::{LogError, LogMeta, LoggedCell, TrialLog};
use crate::python::env::PyEnv;
use crate::scenario::{PolicyKind, Scenario};
use crate::trial::{TrialResult, nominal_hole, run_trial, trial_spec};

/// One unit of work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Task {
    pub trial: u32,
    pub policy: PolicyKind,
}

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
            scenario
                .policies
                .iter()
                .map(move |&policy| Task { trial, policy })
        })
        .collect()
}

pub struct TrialRunner {
    pub env: PyEnv,
    pub scenario: Scenario,
    pub part: Part,
    pub projection: Option<Box<dyn Projection>>,
    /// The effective scenario YAML and the versions, for each log's metadata.
    pub scenario_text: String,
    pub versions: BTreeMap<String, String>,
    /// The run directory (logs go to its `mcap/`).
    pub run_dir: PathBuf,
}

impl TrialRunner {
    pub fn log_path(&self, task: Task) -> PathBuf {
        self.run_dir.join("mcap").join(format!(
            "trial{:04}-{}.mcap",
            task.trial,
            task.policy.name()
        ))
    }

    /// Runs the task; a log that cannot be written is the only error (the trial's own
    /// failures are outcomes in its record).
    pub fn run(&mut self, task: Task) -> Result<Finished, LogError> {
        let started = Instant::now();
        let spec = trial_spec(&self.scenario, task.trial);
        let projection = self.projection.as_deref();
        let result = if self.scenario.log.mcap {
            let meta = LogMeta {
                scenario_text: self.scenario_text.clone(),
                scenario_name: self.scenario.name.clone(),
                trial: task.trial,
                seed: spec.seed,
                policy: task.policy.name().into(),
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
                    inner: &mut self.env,
                    log: &mut log,
                };
                run_trial(
                    &mut cell,
                    &self.scenario,
                    &self.part,
                    &spec,
                    task.policy,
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
                &mut self.env,
                &self.scenario,
                &self.part,
                &spec,
                task.policy,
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

/// `--shard K/N`: the trials whose hash of (scenario name, trial seed) falls in part K
/// of N, so any batch system can fan a run out and `harness report` merge the parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based.
    pub index: u32,
    pub count: u32,
}

impl Shard {
    pub fn parse(text: &str) -> Option<Self> {
        let (k, n) = text.split_once('/')?;
        let (index, count) = (k.trim().parse().ok()?, n.trim().parse().ok()?);
        (count >= 1 && (1..=count).contains(&index)).then_some(Self { index, count })
    }

    pub fn contains(&self, scenario: &Scenario, trial: u32) -> bool {
        let seed = trial_spec(scenario, trial).seed;
        let hash = policies::store::fingerprint(&(&scenario.name, seed));
        let value = u64::from_str_radix(&hash, 16).unwrap_or(0);
        value % u64::from(self.count) == u64::from(self.index - 1)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Versions recorded in every log: the engines', the harness's and the mcap crate's.
pub fn log_versions(engines: &[(String, String)]) -> BTreeMap<String, String> {
    let mut versions: BTreeMap<String, String> = engines.iter().cloned().collect();
    versions.insert("harness".into(), env!("CARGO_PKG_VERSION").into());
    versions.insert("mcap_crate".into(), "0.26".into());
    versions
}

impl std::fmt::Debug for TrialRunner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrialRunner")
            .field("scenario", &self.scenario.name)
            .field("run_dir", &self.run_dir)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_trials_deterministically() {
        let scenario = Scenario::parse(
            "name: s\ntrials: 200\npart: {kind: gear, clearance_mm: 0.3}\n",
            std::path::Path::new("s.yaml"),
        )
        .unwrap();
        let shards: Vec<Shard> = (1..=3).map(|k| Shard { index: k, count: 3 }).collect();
        let mut sizes = Vec::new();
        for trial in 0..200 {
            let owners: Vec<_> = shards
                .iter()
                .filter(|s| s.contains(&scenario, trial))
                .collect();
            assert_eq!(owners.len(), 1, "trial {trial} in {} shards", owners.len());
        }
        for s in &shards {
            sizes.push((0..200).filter(|&t| s.contains(&scenario, t)).count());
        }
        assert!(sizes.iter().all(|&n| n > 40), "{sizes:?}");
        assert_eq!(Shard::parse("2/3"), Some(shards[1]));
        for bad in ["0/3", "4/3", "1/0", "x/2", "3"] {
            assert_eq!(Shard::parse(bad), None, "{bad}");
        }
    }
}
