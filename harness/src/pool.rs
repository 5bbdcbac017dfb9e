//! `harness run -j N`: N worker processes (`harness worker RUN_DIR`), each with its own
//! interpreter and engine, fed one task at a time so a slow trial never holds up the
//! rest. Protocol, one JSON line each way: the parent writes a [`Task`] to the worker's
//! stdin; the worker answers on stdout with a line starting [`RESULT_PREFIX`] (anything
//! else on stdout, such as an engine's banner, is ignored).
//!
//! A worker that dies takes only its current trial with it: that trial is recorded as
//! `error` with the exit status, a fresh worker takes its place, and the run goes on. A
//! worker that answers with a failure (its trial log could not be written, an answer
//! that does not parse) loses that trial the same way and takes the next task.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;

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

enum Event {
    Done(usize, Box<Finished>),
    Failed(usize, String),
    Exited(usize, String),
}

struct Worker {
    child: Child,
    stdin: ChildStdin,
    busy: Option<usize>,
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
            let event = match serde_json::from_str::<Result<Finished, String>>(json) {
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
        busy: None,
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
    let mut workers: Vec<Option<Worker>> = Vec::new();
    for id in 0..jobs.min(tasks.len()).max(1) {
        workers.push(Some(spawn(exe, run_dir, id, &tx)?));
    }
    let mut next = 0; // next task to hand out
    let mut flushed = 0; // tasks passed to `done`
    let mut consecutive_deaths = 0;
    let assign = |worker: &mut Worker, next: &mut usize| -> bool {
        if *next >= tasks.len() {
            return false;
        }
        let line = match serde_json::to_string(&tasks[*next]) {
            Ok(line) => line,
            Err(_) => return false,
        };
        if writeln!(worker.stdin, "{line}")
            .and_then(|()| worker.stdin.flush())
            .is_err()
        {
            return false;
        }
        worker.busy = Some(*next);
        *next += 1;
        true
    };
    for worker in workers.iter_mut().flatten() {
        assign(worker, &mut next);
    }
    while flushed < tasks.len() {
        let event = rx.recv()?;
        let (id, finished) = match event {
            Event::Done(id, finished) => {
                consecutive_deaths = 0;
                (id, Some(*finished))
            }
            // The worker lives on; only its trial is lost (recorded, not dropped).
            Event::Failed(id, message) => {
                let Some(task) = workers[id].as_mut().and_then(|w| w.busy) else {
                    anyhow::bail!("worker {id}: {message}");
                };
                (
                    id,
                    Some(lost_trial(
                        scenario,
                        &tasks[task],
                        format!("worker {id} could not report the trial: {message}"),
                    )),
                )
            }
            Event::Exited(id, why) => {
                let Some(mut dead) = workers[id].take() else {
                    continue;
                };
                let status = dead.child.wait().map(|s| s.to_string()).unwrap_or(why);
                if let Some(task) = dead.busy {
                    let why = format!("worker process died during the trial: {status}");
                    done(tasks[task].clone(), lost_trial(scenario, &tasks[task], why))?;
                    flushed += 1;
                    consecutive_deaths += 1;
                    if consecutive_deaths > 2 * jobs {
                        return Err(PoolError::AllFailed(status).into());
                    }
                }
                if next < tasks.len() {
                    let mut fresh = spawn(exe, run_dir, id, &tx)?;
                    assign(&mut fresh, &mut next);
                    workers[id] = Some(fresh);
                }
                (id, None)
            }
        };
        if let (Some(finished), Some(worker)) = (finished, workers[id].as_mut()) {
            if let Some(task) = worker.busy.take() {
                done(tasks[task].clone(), finished)?;
                flushed += 1;
            }
            assign(worker, &mut next);
        }
    }
    // Closing stdin ends each worker's loop.
    for mut worker in workers.into_iter().flatten() {
        drop(worker.stdin);
        let _ = worker.child.wait();
    }
    Ok(())
}
