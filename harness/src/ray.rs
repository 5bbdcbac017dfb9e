//! `harness run ... --ray ADDRESS`: the run's shards as Ray tasks.
//! `envs/insertion_envs/ray_launcher.py` submits `harness run --shard K/N` per task and
//! retries failed ones; `shard::merge` then folds their directories into the run.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};

#[derive(Debug, thiserror::Error)]
pub enum RayError {
    #[error("starting {python}: {source}")]
    Start {
        python: PathBuf,
        source: std::io::Error,
    },
    #[error("--ray needs the ray package: {} -m pip install -r envs/requirements-ray.txt", python.display())]
    MissingRay { python: PathBuf },
    #[error("the Ray launcher failed ({status}); the shards it finished are in {}/shards", run_dir.display())]
    Failed {
        status: ExitStatus,
        run_dir: PathBuf,
    },
}

/// Runs the launcher (its progress lines go straight to stderr) and waits for it.
pub fn launch(
    root: &Path,
    python: &Path,
    exe: &Path,
    run_dir: &Path,
    address: &str,
    shards: Option<u32>,
) -> Result<(), RayError> {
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
        .env("PYTHONPATH", root.join("envs"));
    if let Some(n) = shards {
        command.args(["--shards", &n.to_string()]);
    }
    let status = command.status().map_err(|source| RayError::Start {
        python: python.to_owned(),
        source,
    })?;
    match status.code() {
        Some(0) => Ok(()),
        // The launcher's exit code for a missing ray package.
        Some(3) => Err(RayError::MissingRay {
            python: python.to_owned(),
        }),
        _ => Err(RayError::Failed {
            status,
            run_dir: run_dir.to_owned(),
        }),
    }
}
