//! `harness run ... --ray ADDRESS`: the run's shards as Ray tasks
//! (envs/insertion_envs/ray_launcher.py submits them and retries failed ones), then their
//! files merged into the run directory in canonical order, as if run here.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use anyhow::Context as _;
use reports::TrialRecord;
use reports::report::{TrialTiming, read_jsonl};

use super::{Ctx, Failure};
use harness::runner::{Finished, Task};

/// Runs the launcher; its progress lines go straight to stderr.
pub fn run(
    ctx: &Ctx,
    python: &Path,
    exe: &Path,
    run_dir: &Path,
    address: &str,
    shards: Option<u32>,
) -> Result<(), Failure> {
    let mut command = Command::new(python);
    command
        .args([
            "-m",
            "insertion_envs.ray_launcher",
            "--address",
            address,
            "--harness",
        ])
        .arg(exe)
        .arg("--run-dir")
        .arg(run_dir)
        .env("PYTHONPATH", ctx.root.join("envs"));
    if let Some(n) = shards {
        command.args(["--shards", &n.to_string()]);
    }
    let status = command
        .status()
        .with_context(|| format!("starting {}", python.display()))
        .map_err(Failure::Runtime)?;
    match status.code() {
        Some(0) => Ok(()),
        Some(3) => Err(Failure::Environment(anyhow::anyhow!(
            "--ray needs the ray package: {} -m pip install -r envs/requirements-ray.txt",
            python.display()
        ))),
        _ => Err(Failure::Runtime(anyhow::anyhow!(
            "the Ray launcher failed ({status}); the shards it finished are in {}/shards",
            run_dir.display()
        ))),
    }
}

/// Every shard's finished tasks, in the order of `tasks`; their logs moved to `mcap/`.
pub fn collect(run_dir: &Path, tasks: &[Task]) -> anyhow::Result<Vec<(Task, Finished)>> {
    let shards = run_dir.join("shards");
    let mut records: BTreeMap<(u32, String), TrialRecord> = BTreeMap::new();
    let mut timings: BTreeMap<(u32, String), TrialTiming> = BTreeMap::new();
    std::fs::create_dir_all(run_dir.join("mcap"))?;
    for entry in
        std::fs::read_dir(&shards).with_context(|| format!("reading {}", shards.display()))?
    {
        let dir = entry?.path();
        for r in read_jsonl::<TrialRecord>(&dir.join("results.jsonl"))? {
            records.insert((r.trial, r.policy.clone()), r);
        }
        for t in read_jsonl::<TrialTiming>(&dir.join("timing.jsonl"))? {
            timings.insert((t.trial, t.policy.clone()), t);
        }
        if let Ok(logs) = std::fs::read_dir(dir.join("mcap")) {
            for log in logs {
                let log = log?.path();
                if let Some(name) = log.file_name() {
                    std::fs::rename(&log, run_dir.join("mcap").join(name))?;
                }
            }
        }
    }
    let mut merged = Vec::with_capacity(tasks.len());
    for &task in tasks {
        let key = (task.trial, task.policy.name().to_owned());
        let record = records.remove(&key).with_context(|| {
            format!(
                "no shard returned trial {} {}",
                task.trial,
                task.policy.name()
            )
        })?;
        let timing = timings.remove(&key);
        merged.push((
            task,
            Finished {
                record,
                wall_time_s: timing.as_ref().map_or(0.0, |t| t.wall_time_s),
                registration_time_s: timing.and_then(|t| t.registration_time_s),
            },
        ));
    }
    std::fs::remove_dir_all(&shards).with_context(|| format!("removing {}", shards.display()))?;
    Ok(merged)
}
