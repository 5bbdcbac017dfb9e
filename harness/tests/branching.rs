//! Strategies that share a search branch from one run of it (`TrialRunner::run_trial`):
//! on each engine, a branched trial's records and logs equal each strategy run alone,
//! to the bit, so paired strategies start from the identical partial insertion.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::Path;

use harness::python::env::PyEnv;
use harness::runner::{Projections, Task, TrialRunner, log_versions};
use harness::scenario::{Backend, Scenario};
use harness::scene::scene_config;
use policies::part::Part;

fn runner(backend: Backend, run_dir: &Path) -> TrialRunner<PyEnv> {
    runner_for("scenarios/smoke.yaml", backend, run_dir, |_| {})
}

/// A runner of the scenario at `path` (from the repository root) on `backend`, with
/// `adjust` applied before it is validated.
fn runner_for(
    path: &str,
    backend: Backend,
    run_dir: &Path,
    adjust: impl FnOnce(&mut Scenario),
) -> TrialRunner<PyEnv> {
    common::python();
    let path = common::root().join(path);
    let mut scenario = Scenario::load(&path).unwrap();
    scenario.backend = backend;
    adjust(&mut scenario);
    scenario.validate(&path).unwrap();
    let part = Part::build(&scenario.part).unwrap();
    let env = PyEnv::new(&scene_config(&scenario, &part).to_json()).unwrap();
    TrialRunner {
        cell: env,
        scenario_text: serde_saphyr::to_string(&scenario).unwrap(),
        scenario,
        part,
        projections: Projections::new(),
        versions: log_versions(&[]),
        run_dir: run_dir.to_owned(),
        users: harness::user::UserPolicies::default(),
    }
}

#[test]
fn a_branched_trial_equals_each_strategy_run_alone_on_each_engine() {
    // The second goes on after the first has run from the same saved state.
    let policies: Vec<String> = ["direct", "oracle"].map(String::from).to_vec();
    // Trial 1 of the smoke scenario: the spiral reaches a partial insertion early.
    let trial = 1;
    for backend in Backend::ALL {
        let branched_dir = tempfile::tempdir().unwrap();
        let mut branched_runner = runner(backend, branched_dir.path());
        let mut branched = Vec::new();
        branched_runner
            .run_trial(trial, &policies, &mut |task, done| {
                branched.push((task, done.record))
            })
            .unwrap();
        let alone_dir = tempfile::tempdir().unwrap();
        let mut alone_runner = runner(backend, alone_dir.path());
        for (task, record) in &branched {
            let alone = alone_runner.run(task).unwrap();
            assert_eq!(
                serde_json::to_string(&alone.record).unwrap(),
                serde_json::to_string(record).unwrap(),
                "{backend:?} {}: branched differs from alone",
                task.policy
            );
            let log = |runner: &TrialRunner<PyEnv>, task: &Task| {
                std::fs::read(runner.log_path(task)).unwrap()
            };
            assert!(
                log(&branched_runner, task) == log(&alone_runner, task),
                "{backend:?} {}: the logs differ",
                task.policy
            );
        }
        let records: Vec<_> = branched.iter().map(|(_, r)| r).collect();
        assert!(
            records.iter().all(|r| r.partial_insertion),
            "{backend:?}: the search reached a partial insertion"
        );
        // From there each went its own way: no estimate, then the truth.
        assert!(!records[0].estimated && records[1].estimated, "{backend:?}");
        assert_ne!(records[0].sim_time_s, records[1].sim_time_s, "{backend:?}");
        eprintln!(
            "{backend:?}: {}",
            records
                .iter()
                .map(|r| format!("{} {} {:.3} s", r.policy, r.outcome.name(), r.sim_time_s))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
}

#[test]
fn a_trial_is_the_same_whatever_trial_ran_before_it_on_each_engine() {
    // A worker runs many trials in one process; each must be what it would be alone.
    // PyBullet kept its broadphase and contact-manifold order across a reset until the
    // world was rebuilt on every reset: these draws (cross, seed 31, trial 27 after 20)
    // parted in the 1e-7 mm within 3 s, and a whole search reached at 28.3 s after
    // trial 20 against 57.0 s alone.
    let policies: Vec<String> = vec!["direct".to_owned()];
    let cross = |backend: Backend, dir: &Path| {
        runner_for("scenarios/cross-beyond.yaml", backend, dir, |scenario| {
            scenario.seed = 31;
            scenario.success.time_limit_s = 3.0;
        })
    };
    for backend in Backend::ALL {
        let after_dir = tempfile::tempdir().unwrap();
        let mut after_runner = cross(backend, after_dir.path());
        let mut after = Vec::new();
        for trial in [20, 27] {
            after_runner
                .run_trial(trial, &policies, &mut |_, done| after.push(done.record))
                .unwrap();
        }
        let alone_dir = tempfile::tempdir().unwrap();
        let mut alone = Vec::new();
        cross(backend, alone_dir.path())
            .run_trial(27, &policies, &mut |_, done| alone.push(done.record))
            .unwrap();
        assert!(after[1].trial == 27 && alone[0].trial == 27, "{backend:?}");
        assert!(
            alone[0].peak_force_n > 1.0,
            "{backend:?}: the peg touched the block within the 3 s"
        );
        assert_eq!(
            serde_json::to_string(&after[1]).unwrap(),
            serde_json::to_string(&alone[0]).unwrap(),
            "{backend:?}: trial 27 after trial 20 differs from trial 27 alone"
        );
    }
}
