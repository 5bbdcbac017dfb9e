//! `harness worker RUN_DIR` (hidden): one worker of `harness run -j N` (harness/src/pool.rs
//! has the protocol). Runs the run directory's scenario.yaml; one task per stdin line.

use std::io::{BufRead, Write};

use super::{Ctx, Failure, load, projection_if_needed};
use crate::cli::WorkerArgs;
use harness::pool::RESULT_PREFIX;
use harness::python::{bootstrap, env::PyEnv};
use harness::runner::{Finished, Task, TrialRunner, log_versions};
use harness::scene::scene_config;

pub fn run(ctx: &Ctx, args: &WorkerArgs) -> Result<(), Failure> {
    let (scenario, part) = load(&args.run_dir.join("scenario.yaml"))?;
    bootstrap::prepare(&ctx.root).map_err(|e| Failure::Environment(e.into()))?;
    let projection = projection_if_needed(ctx, &scenario, &part)?;
    let env = PyEnv::new(&scene_config(&scenario, &part).to_json())
        .map_err(|e| Failure::Runtime(e.into()))?;
    let versions = PyEnv::versions().map_err(|e| Failure::Runtime(e.into()))?;
    let scenario_text = std::fs::read_to_string(args.run_dir.join("scenario.yaml"))
        .map_err(|e| Failure::Runtime(e.into()))?;
    let mut runner = TrialRunner {
        cell: env,
        scenario,
        part,
        projections: projection,
        scenario_text,
        versions: log_versions(&versions),
        run_dir: args.run_dir.clone(),
    };
    // Tasks arrive on a reader thread: when stdin closes (the run finished, or its
    // process died) the worker exits at once rather than finish a trial nobody will
    // collect and whose log would race a resumed run.
    let (tasks, incoming) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tasks.send(line).is_err() {
                return;
            }
        }
        std::process::exit(0);
    });
    let mut stdout = std::io::stdout();
    for line in incoming {
        let answer: Result<Finished, String> = match serde_json::from_str::<Task>(&line) {
            Ok(task) => runner.run(&task).map_err(|e| format!("trial log: {e}")),
            Err(e) => Err(format!("bad task line {line:?}: {e}")),
        };
        let json = serde_json::to_string(&answer).map_err(|e| Failure::Runtime(e.into()))?;
        writeln!(stdout, "{RESULT_PREFIX}{json}")
            .and_then(|()| stdout.flush())
            .map_err(|e| Failure::Runtime(e.into()))?;
    }
    Ok(())
}
