//! `harness run -j N`: N worker processes (`harness worker RUN_DIR`), each with its own
//! interpreter and engine, fed one trial at a time (all of that trial's strategies, so
//! those with one search share it: `TrialRunner::run_trial`) so a slow trial never holds
//! up the rest. Protocol, JSON lines: the parent writes the trial's [`Task`]s as one JSON
//! array to the worker's stdin; the worker answers each task as it finishes, on stdout,
//! with a line starting [`RESULT_PREFIX`] holding an [`Answer`] (anything else on stdout,
//! such as an engine's banner, is ignored).
//!
//! A worker that dies takes only its current trial's unfinished tasks with it: they are
//! recorded as `error` with the exit status, a fresh worker takes its place, and the run
//! goes on. A worker that answers with a failure (a trial log could not be written, an
//! answer that does not parse) loses its trial's unfinished tasks the same way and takes
//! the next trial.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;

use serde::{Deserialize, Serialize};

use crate::runner::{Finished, Task};
use crate::scenario::Scenario;
use crate::trial::{trial_spec, unfinished_record};

pub const RESULT_PREFIX: &str = "HARNESS-RESULT ";

#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    #[error("starting worker {exe}: {source}")]
    Spawn {
        exe: PathBuf,
        source: std::io::Error,
    },
    #[error("every worker failed to start a trial; the last said: {0}")]
    AllFailed(String),
}

/// A worker's answer for one finished task.
#[derive(Debug, Serialize, Deserialize)]
pub struct Answer {
    pub task: Task,
    pub finished: Finished,
}

enum Event {
    Done(usize, Box<Answer>),
    Failed(usize, String),
    Exited(usize, String),
}

struct Worker {
    child: Child,
    stdin: ChildStdin,
    /// The tasks (indices) of its trial not yet answered.
    busy: Vec<usize>,
}

fn spawn(
    exe: &Path,
    run_dir: &Path,
    id: usize,
    events: &mpsc::Sender<Event>,
) -> Result<Worker, PoolError> {
    let mut command = Command::new(exe);
    // One BLAS thread per worker: numpy's small solves gain nothing from threads, and N
    // workers each starting one per core oversubscribe the machine (measured, gear,
    // 8 trials on 2 cores: -j 2 / -j 1 went from 1.52 to 1.80). The same for rayon, which
    // candle's matrix products use: a product split over two threads waits for the one
    // the other worker's physics holds off its core. (envs/insertion_envs/ray_launcher.py
    // sets the same list for its tasks.)
    for var in [
        "OPENBLAS_NUM_THREADS",
        "OMP_NUM_THREADS",
        "MKL_NUM_THREADS",
        "RAYON_NUM_THREADS",
    ] {
        if std::env::var_os(var).is_none() {
            command.env(var, "1");
        }
    }
    let mut child = command
        .arg("worker")
        .arg(run_dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|source| PoolError::Spawn {
            exe: exe.to_owned(),
            source,
        })?;
    let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
        return Err(PoolError::Spawn {
            exe: exe.to_owned(),
            source: std::io::Error::other("no pipes to the worker"),
        });
    };
    let events = events.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            let Some(json) = line.strip_prefix(RESULT_PREFIX) else {
                continue;
            };
            let event = match serde_json::from_str::<Result<Answer, String>>(json) {
                Ok(Ok(done)) => Event::Done(id, Box::new(done)),
                Ok(Err(message)) => Event::Failed(id, message),
                Err(e) => Event::Failed(id, format!("unreadable worker answer: {e}")),
            };
            if events.send(event).is_err() {
                return;
            }
        }
        let _ = events.send(Event::Exited(id, "its output ended".into()));
    });
    Ok(Worker {
        child,
        stdin,
        busy: Vec::new(),
    })
}

/// The `error` record of a trial its worker could not report: `why` says what happened.
fn lost_trial(scenario: &Scenario, task: &Task, why: String) -> Finished {
    let spec = trial_spec(scenario, task.trial);
    let mut record = unfinished_record(scenario, &spec, &task.policy);
    record.reason = why;
    Finished {
        record,
        wall_time_s: 0.0,
        registration_time_s: None,
    }
}

/// Runs `tasks` on `jobs` workers; `done` gets each finished task as soon as it finishes,
/// in whatever order the workers finish them (the run directory journals it at once and
/// keeps results.jsonl in canonical order).
pub fn run(
    exe: &Path,
    run_dir: &Path,
    scenario: &Scenario,
    jobs: usize,
    tasks: &[Task],
    mut done: impl FnMut(Task, Finished) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let (tx, rx) = mpsc::channel();
    // One unit of work per trial: its tasks, consecutive in `tasks` (canonical order).
    let mut units: Vec<Vec<usize>> = Vec::new();
    for (i, task) in tasks.iter().enumerate() {
        match units.last_mut() {
            Some(unit) if tasks[unit[0]].trial == task.trial => unit.push(i),
            _ => units.push(vec![i]),
        }
    }
    let mut workers: Vec<Option<Worker>> = Vec::new();
    for id in 0..jobs.min(units.len()).max(1) {
        workers.push(Some(spawn(exe, run_dir, id, &tx)?));
    }
    let mut next = 0; // next unit to hand out
    let mut flushed = 0; // tasks passed to `done`
    let mut consecutive_deaths = 0;
    let assign = |worker: &mut Worker, next: &mut usize| -> bool {
        let Some(unit) = units.get(*next) else {
            return false;
        };
        let unit_tasks: Vec<&Task> = unit.iter().map(|&i| &tasks[i]).collect();
        let line = match serde_json::to_string(&unit_tasks) {
            Ok(line) => line,
            Err(_) => return false,
        };
        if writeln!(worker.stdin, "{line}")
            .and_then(|()| worker.stdin.flush())
            .is_err()
        {
            return false;
        }
        worker.busy.clone_from(unit);
        *next += 1;
        true
    };
    for worker in workers.iter_mut().flatten() {
        assign(worker, &mut next);
    }
    while flushed < tasks.len() {
        let event = rx.recv()?;
        match event {
            Event::Done(id, answer) => {
                consecutive_deaths = 0;
                let Some(worker) = workers[id].as_mut() else {
                    continue;
                };
                let Some(at) = worker.busy.iter().position(|&i| tasks[i] == answer.task) else {
                    anyhow::bail!(
                        "worker {id} answered trial {} {}, which it was not running",
                        answer.task.trial,
                        answer.task.policy
                    );
                };
                let task = worker.busy.remove(at);
                done(tasks[task].clone(), answer.finished)?;
                flushed += 1;
                if worker.busy.is_empty() {
                    assign(worker, &mut next);
                }
            }
            // The worker lives on; only its trial's unanswered tasks are lost (recorded,
            // not dropped).
            Event::Failed(id, message) => {
                let Some(worker) = workers[id].as_mut() else {
                    continue;
                };
                if worker.busy.is_empty() {
                    anyhow::bail!("worker {id}: {message}");
                }
                for task in std::mem::take(&mut worker.busy) {
                    let why = format!("worker {id} could not report the trial: {message}");
                    done(tasks[task].clone(), lost_trial(scenario, &tasks[task], why))?;
                    flushed += 1;
                }
                assign(worker, &mut next);
            }
            Event::Exited(id, why) => {
                let Some(mut dead) = workers[id].take() else {
                    continue;
                };
                let status = dead.child.wait().map(|s| s.to_string()).unwrap_or(why);
                if !dead.busy.is_empty() {
                    for task in std::mem::take(&mut dead.busy) {
                        let why = format!("worker process died during the trial: {status}");
                        done(tasks[task].clone(), lost_trial(scenario, &tasks[task], why))?;
                        flushed += 1;
                    }
                    consecutive_deaths += 1;
                    if consecutive_deaths > 2 * jobs {
                        return Err(PoolError::AllFailed(status).into());
                    }
                }
                if next < units.len() {
                    let mut fresh = spawn(exe, run_dir, id, &tx)?;
                    assign(&mut fresh, &mut next);
                    workers[id] = Some(fresh);
                }
            }
        }
    }
    // Closing stdin ends each worker's loop.
    for mut worker in workers.into_iter().flatten() {
        drop(worker.stdin);
        let _ = worker.child.wait();
    }
    Ok(())
}
