//! `harness run SCENARIO [--trials N] [--seed S] [--backend NAME] [--policies A,B] [--out DIR]`
//! and `harness run --resume RUN_DIR`.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;

use super::{Ctx, Failure, load};
use crate::cli::RunArgs;
use harness::log::{LogMeta, LoggedCell, TrialLog};
use harness::python::{bootstrap, env::PyEnv};
use harness::rundir::{RunDir, TrialTiming, utc_stamp};
use harness::scenario::Backend;
use harness::scenario::{PolicyKind, ProjectionKind, Scenario};
use harness::scene::scene_config;
use harness::trial::TrialResult;
use harness::trial::{nominal_hole, run_trial, trial_spec};
use policies::part::Part;
use policies::projection::Projection;
use policies::projection::kdtree::KdProjection;

pub fn run(ctx: &Ctx, args: &RunArgs) -> Result<(), Failure> {
    let (scenario, part, resume) = match &args.resume {
        Some(dir) => {
            let (scenario, part) = load(&dir.join("scenario.yaml"))?;
            (scenario, part, Some(dir.clone()))
        }
        None => {
            let path = args.scenario.as_ref().ok_or_else(|| {
                Failure::Input(anyhow::anyhow!("name a scenario file, or --resume RUN_DIR"))
            })?;
            let (mut scenario, part) = load(path)?;
            apply_overrides(&mut scenario, args)?;
            scenario
                .validate(path)
                .map_err(|e| Failure::Input(e.into()))?;
            (scenario, part, None)
        }
    };

    let python = bootstrap::prepare(&ctx.root).map_err(|e| Failure::Environment(e.into()))?;
    let projection = if scenario.policies.contains(&PolicyKind::Manifold) {
        Some(projection(ctx, &scenario, &part)?)
    } else {
        None
    };
    let config = scene_config(&scenario, &part).to_string();
    let mut env = PyEnv::new(&config).map_err(|e| Failure::Runtime(e.into()))?;
    let versions = PyEnv::versions().map_err(|e| Failure::Runtime(e.into()))?;
    let effective = serde_saphyr::to_string(&scenario)
        .context("serialising the scenario")
        .map_err(Failure::Runtime)?;

    let (mut run_dir, mut records) = match resume {
        Some(dir) => RunDir::reopen(dir).map_err(Failure::Input)?,
        None => (
            new_run_dir(args, &scenario, &effective, &config, &python, &versions)?,
            Vec::new(),
        ),
    };
    eprintln!("harness: run directory {}", run_dir.path.display());
    let finished: BTreeSet<(u32, String)> = records
        .iter()
        .map(|r| (r.trial, r.policy.clone()))
        .collect();
    if !finished.is_empty() {
        eprintln!(
            "harness: resuming: {} finished trials are kept",
            finished.len()
        );
    }
    let mut log_versions: BTreeMap<String, String> = versions.iter().cloned().collect();
    log_versions.insert("harness".into(), env!("CARGO_PKG_VERSION").into());
    log_versions.insert("mcap_crate".into(), "0.26".into());

    let total = u64::from(scenario.trials) * scenario.policies.len() as u64;
    let progress = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    progress.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials  {elapsed} (eta {eta})  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress.inc(finished.len() as u64);
    let mut registration_s: BTreeMap<String, Vec<f64>> = Default::default();
    for index in 0..scenario.trials {
        let spec = trial_spec(&scenario, index);
        for &policy in &scenario.policies {
            if finished.contains(&(index, policy.name().to_owned())) {
                continue;
            }
            let started = Instant::now();
            let meta = LogMeta {
                scenario_text: effective.clone(),
                scenario_name: scenario.name.clone(),
                trial: index,
                seed: spec.seed,
                policy: policy.name().into(),
                backend: scenario.backend.name().into(),
                versions: log_versions.clone(),
            };
            let result = if scenario.log.mcap {
                logged_trial(
                    &mut env,
                    &scenario,
                    &part,
                    &spec,
                    policy,
                    projection.as_deref(),
                    &run_dir.log_path(index, policy.name()),
                    &meta,
                )?
            } else {
                run_trial(
                    &mut env,
                    &scenario,
                    &part,
                    &spec,
                    policy,
                    projection.as_deref(),
                )
            };
            let TrialResult {
                record,
                registration_time_s,
                ..
            } = result;
            let timing = TrialTiming {
                trial: index,
                policy: policy.name(),
                wall_time_s: started.elapsed().as_secs_f64(),
                sim_time_s: record.sim_time_s,
                registration_time_s,
            };
            run_dir.append(&record, &timing).map_err(Failure::Runtime)?;
            if let Some(t) = registration_time_s {
                registration_s
                    .entry(record.part.clone())
                    .or_default()
                    .push(t);
            }
            progress.set_message(format!(
                "trial {index} {}: {}",
                policy.name(),
                record.outcome.name()
            ));
            progress.inc(1);
            records.push(record);
        }
    }
    progress.finish_and_clear();
    records.sort_by(|a, b| (a.trial, &a.policy).cmp(&(b.trial, &b.policy)));
    print!("{}", reports::summary::table(&records));
    print!("{}", reports::table_one::table(&records, &registration_s));
    eprintln!(
        "harness: results in {}/results.jsonl",
        run_dir.path.display()
    );
    Ok(())
}

fn apply_overrides(scenario: &mut Scenario, args: &RunArgs) -> Result<(), Failure> {
    if let Some(n) = args.trials {
        scenario.trials = n;
    }
    if let Some(seed) = args.seed {
        scenario.seed = seed;
    }
    if let Some(name) = &args.backend {
        scenario.backend = Backend::parse(name).ok_or_else(|| {
            let valid: Vec<_> = Backend::ALL.iter().map(|b| b.name()).collect();
            Failure::Input(anyhow::anyhow!(
                "--backend {name}: unknown backend; valid: {}",
                valid.join(", ")
            ))
        })?;
    }
    if let Some(names) = &args.policies {
        scenario.policies = names
            .iter()
            .map(|name| {
                PolicyKind::parse(name).ok_or_else(|| {
                    let valid: Vec<_> = PolicyKind::ALL.iter().map(|p| p.name()).collect();
                    Failure::Input(anyhow::anyhow!(
                        "--policies {name}: unknown policy; valid: {}",
                        valid.join(", ")
                    ))
                })
            })
            .collect::<Result<_, _>>()?;
    }
    if let Some(out) = &args.out {
        scenario.out = out.clone();
    }
    Ok(())
}

fn new_run_dir(
    args: &RunArgs,
    scenario: &Scenario,
    effective: &str,
    config: &str,
    python: &impl serde::Serialize,
    versions: &[(String, String)],
) -> Result<RunDir, Failure> {
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let dir = scenario.out.join(format!(
        "{}-{}-{}",
        scenario.name,
        scenario.backend.name(),
        utc_stamp(now)
    ));
    let info = json!({
        "scenario_file": args.scenario,
        "seed": scenario.seed,
        "trials": scenario.trials,
        "backend": scenario.backend.name(),
        "harness_version": env!("CARGO_PKG_VERSION"),
        "python": python,
        "packages": versions.iter().cloned().collect::<BTreeMap<_, _>>(),
    });
    let run_dir = RunDir::create(dir, effective, &info).map_err(Failure::Runtime)?;
    // The exact scene the engine got: rebuild it in Python with make_env(json.load(f)).
    std::fs::write(run_dir.path.join("scene.json"), config)
        .context("writing scene.json")
        .map_err(Failure::Runtime)?;
    Ok(run_dir)
}

/// One trial with its MCAP log; a log that cannot be written stops the run (the disk is
/// the problem, and every earlier trial is already on it).
#[allow(clippy::too_many_arguments)]
fn logged_trial(
    env: &mut PyEnv,
    scenario: &Scenario,
    part: &Part,
    spec: &harness::trial::TrialSpec,
    policy: PolicyKind,
    projection: Option<&dyn Projection>,
    path: &std::path::Path,
    meta: &LogMeta,
) -> Result<TrialResult, Failure> {
    let log_failure =
        |e: harness::log::LogError| Failure::Runtime(anyhow::anyhow!("trial log: {e}"));
    let mut log = TrialLog::create(path, meta, scenario.log.rate_hz, scenario.log.compression)
        .map_err(log_failure)?;
    log.scene(
        part,
        &(nominal_hole(scenario) * spec.hole_error.to_isometry()),
    );
    let result = {
        let mut cell = LoggedCell {
            inner: env,
            log: &mut log,
        };
        run_trial(&mut cell, scenario, part, spec, policy, projection)
    };
    let belief = &result.belief;
    if !belief.observed.is_empty() {
        log.observations(belief.registered_at_s, &belief.observed);
    }
    if let Some(registration) = &belief.registration {
        log.registration(belief.registered_at_s, registration);
    }
    log.finish(result.record.sim_time_s, &result.record)
        .map_err(log_failure)?;
    Ok(result)
}

/// The manifold policy's projection, built or taken from the cache (summaries on stderr:
/// stdout is for the results table).
fn projection(ctx: &Ctx, scenario: &Scenario, part: &Part) -> Result<Box<dyn Projection>, Failure> {
    let mut log = std::io::stderr();
    Ok(match scenario.projection.kind {
        ProjectionKind::Kdtree => {
            let built = super::manifold::build(ctx, scenario, part, &mut log)?;
            Box::new(
                KdProjection::new(built.manifold.poses, scenario.projection.scale)
                    .map_err(|e| Failure::Runtime(e.into()))?,
            )
        }
        ProjectionKind::Mlp => {
            Box::new(super::manifold::train(ctx, scenario, part, &mut log)?.1.mlp)
        }
    })
}
