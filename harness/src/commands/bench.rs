//! `harness bench SCENARIO [--trials N] [--throughput-trials M]`: the hot paths, measured
//! in one run and printed as ratios a user can act on.
//!
//! 1. Per engine (the scenario's part, its direct policy, N trials in this process):
//!    physics steps per second, real-time factor, and the share of trial wall time spent
//!    crossing the Python boundary (call time seen from Rust minus time inside
//!    `Env.step`).
//!    Then, per engine, physics steps per second of `Env.step` against the engine alone
//!    (the same torques, the same state) in three canonical states: free motion, aligned
//!    in the hole on its floor, the peg face pressed on the block top.
//! 2. Trials per minute at -j 1 and -j 2 (M trials each, through the binary itself).
//! 3. Projection of 100 poses and registration (100 observations x 50 iterations) with
//!    the kd-tree over the scenario's manifold and with the MLP at the scenario's size.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use anyhow::Context as _;

use super::{Ctx, Failure, load};
use crate::cli::BenchArgs;
use crate::progress::OfflineBars;
use harness::offline;
use harness::python::{bootstrap, env::PyEnv};
use harness::runner::{Task, TrialRunner, log_versions};
use harness::scenario::{Backend, PolicyKind, Scenario};
use harness::scene::scene_config;
use policies::manifold::Pose6;
use policies::pose::{PoseVec, offset_pose};
use policies::projection::Projection;
use policies::projection::kdtree::KdProjection;
use policies::projection::mlp::MlpProjection;
use policies::registration::{RegistrationParams, register};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct EngineFigures {
    steps_per_s: f64,
    real_time_factor: f64,
    boundary_share: f64,
    wall_per_trial_s: f64,
}

pub fn run(ctx: &Ctx, args: &BenchArgs) -> Result<(), Failure> {
    let (scenario, part) = load(&args.scenario)?;
    bootstrap::prepare(&ctx.root).map_err(|e| Failure::Environment(e.into()))?;
    let tmp = std::env::temp_dir().join(format!("harness-bench-{}", std::process::id()));
    println!(
        "harness bench {} ({} trials per engine)",
        args.scenario.display(),
        args.trials
    );

    println!("\n1. engines ({}, direct policy)", part.spec.kind.name());
    println!(
        "{:<28} {:>14} {:>12} {:>18} {:>14}",
        "backend", "physics st/s", "real time x", "Python boundary %", "wall s/trial"
    );
    let mut figures = Vec::new();
    let mut state_rates = Vec::new();
    for backend in Backend::ALL {
        let mut on = scenario.clone();
        on.backend = backend;
        on.log.mcap = false;
        // At the step the harness would require for this part on that engine.
        let label =
            if backend == Backend::Pybullet && on.pybullet_timestep_s() < on.physics.timestep_s {
                on.physics.timestep_s = on.pybullet_timestep_s();
                format!("{} ({:.6} s step)", backend.name(), on.physics.timestep_s)
            } else {
                backend.name().to_owned()
            };
        if let Err(e) = on.validate(&args.scenario) {
            println!("{label:<28} refused: {e}");
            continue;
        }
        let (f, rates) = engine(&on, &part, args.trials, &tmp)?;
        state_rates.push((label.clone(), rates));
        println!(
            "{:<28} {:>14.0} {:>12.2} {:>18.2} {:>14.2}",
            label,
            f.steps_per_s,
            f.real_time_factor,
            100.0 * f.boundary_share,
            f.wall_per_trial_s
        );
        figures.push((backend, f));
    }
    println!(
        "\n   physics steps/s in three canonical states: Env.step against the engine alone \
         (the same torques), so the Python side's cost shows"
    );
    println!(
        "{:<28} {:<48} {:>8} {:>12} {:>12} {:>9}",
        "backend", "state", "contacts", "env st/s", "raw st/s", "raw / env"
    );
    for (backend, rows) in &state_rates {
        for (state, contacts, env_rate, raw_rate) in rows {
            println!(
                "{:<28} {state:<48} {contacts:>8} {env_rate:>12.0} {raw_rate:>12.0} {:>9.2}",
                backend,
                raw_rate / env_rate
            );
        }
    }
    if let [(a, fa), (b, fb)] = figures.as_slice() {
        println!(
            "ratio {} / {}: physics steps per second {:.2}, wall time per trial {:.2}",
            a.name(),
            b.name(),
            fa.steps_per_s / fb.steps_per_s,
            fa.wall_per_trial_s / fb.wall_per_trial_s
        );
    }

    println!(
        "\n2. throughput ({} trials, direct policy, {})",
        args.throughput_trials,
        scenario.backend.name()
    );
    let mut per_minute = Vec::new();
    for jobs in [1, 2] {
        let started = Instant::now();
        let out = tmp.join(format!("j{jobs}"));
        let status = Command::new(
            std::env::current_exe()
                .context("locating harness")
                .map_err(Failure::Runtime)?,
        )
        .args(["run"])
        .arg(&args.scenario)
        .args([
            "--policies",
            "direct",
            "--trials",
            &args.throughput_trials.to_string(),
        ])
        .args(["-j", &jobs.to_string(), "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .context("running the throughput trials")
        .map_err(Failure::Runtime)?;
        if !status.success() {
            return Err(Failure::Runtime(anyhow::anyhow!(
                "harness run -j {jobs} failed: {status}"
            )));
        }
        let rate = f64::from(args.throughput_trials) / started.elapsed().as_secs_f64() * 60.0;
        println!("-j {jobs}: {rate:.1} trials per minute");
        per_minute.push(rate);
    }
    println!(
        "ratio -j 2 / -j 1: {:.2} (cores: {})",
        per_minute[1] / per_minute[0],
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );

    println!("\n3. projection and registration (per trial: one registration)");
    projections(ctx, &scenario, &part)?;
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

/// (state, contacts, env steps/s, raw engine steps/s) per canonical state.
type StateRates = Vec<(String, u32, f64, f64)>;

fn engine(
    scenario: &Scenario,
    part: &policies::part::Part,
    trials: u32,
    tmp: &Path,
) -> Result<(EngineFigures, StateRates), Failure> {
    let env = PyEnv::new(&scene_config(scenario, part).to_json())
        .map_err(|e| Failure::Runtime(e.into()))?;
    let mut runner = TrialRunner {
        cell: env,
        scenario: scenario.clone(),
        part: part.clone(),
        projection: None,
        scenario_text: String::new(),
        versions: log_versions(&[]),
        run_dir: tmp.to_owned(),
    };
    let (mut wall, mut sim) = (0.0, 0.0);
    for trial in 0..trials {
        let done = runner
            .run(Task {
                trial,
                policy: PolicyKind::Direct,
            })
            .map_err(|e| Failure::Runtime(e.into()))?;
        wall += done.wall_time_s;
        sim += done.record.sim_time_s;
    }
    let stats = runner.cell.stats;
    let (lo, hi) = part.hole_outline.bounds();
    let mouth_half_width_m = 0.5 * (hi[0] - lo[0]) * 1e-3;
    let rates = runner
        .cell
        .state_rates(part.spec.depth_mm * 1e-3, mouth_half_width_m)
        .map_err(|e| Failure::Runtime(e.into()))?;
    Ok((
        EngineFigures {
            steps_per_s: stats.physics_steps as f64 / stats.inside_s.max(1e-9),
            real_time_factor: sim / wall.max(1e-9),
            boundary_share: (stats.call_s - stats.inside_s).max(0.0) / wall.max(1e-9),
            wall_per_trial_s: wall / f64::from(trials.max(1)),
        },
        rates,
    ))
}

fn mean_ms(repeats: u32, mut f: impl FnMut() -> Result<(), Failure>) -> Result<f64, Failure> {
    let started = Instant::now();
    for _ in 0..repeats {
        f()?;
    }
    Ok(started.elapsed().as_secs_f64() * 1e3 / f64::from(repeats))
}

fn projections(ctx: &Ctx, scenario: &Scenario, part: &policies::part::Part) -> Result<(), Failure> {
    let built = offline::built_manifold(
        scenario,
        part,
        &ctx.cache_dir,
        &mut OfflineBars::default(),
        &mut std::io::stderr(),
    )
    .map_err(|e| Failure::Runtime(e.into()))?;
    let poses = built.manifold.poses;
    let kd = KdProjection::new(poses.clone(), scenario.projection.scale)
        .map_err(|e| Failure::Runtime(e.into()))?;
    // Cost does not depend on the weights' values: an untrained MLP of the scenario's
    // size times the same as the trained one.
    let mlp = MlpProjection::new(scenario.projection.mlp.clone(), [0.0; 6], [1.0; 6])
        .map_err(|e| Failure::Runtime(e.into()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let step = (poses.len() / 100).max(1);
    let queries: Vec<Pose6> = poses
        .iter()
        .step_by(step)
        .take(100)
        .map(|p| offset_pose(&mut rng, p, 1.0, 1.0))
        .collect();
    let truth = nalgebra::Isometry3::translation(0.55, 0.0, 0.1);
    let observations: Vec<_> = queries
        .iter()
        .map(|p| truth * PoseVec(*p).to_isometry())
        .collect();
    let initial = truth * PoseVec([0.5, -0.3, 0.0, 0.5, 0.3, -0.4]).to_isometry();
    let params = RegistrationParams {
        convergence_mm_deg: 0.0,
        ..scenario.manifold_policy.registration.clone()
    };
    println!(
        "{:<24} {:>18} {:>30}",
        "projection",
        "100 poses, ms",
        format!("register 100 x {} iters, ms", params.iterations)
    );
    let mut times = Vec::new();
    for (name, projection) in [
        (
            format!("kd-tree ({} poses)", poses.len()),
            &kd as &dyn Projection,
        ),
        (
            format!(
                "mlp {} x {}",
                scenario.projection.mlp.hidden_layers, scenario.projection.mlp.width
            ),
            &mlp as &dyn Projection,
        ),
    ] {
        let project = mean_ms(20, || {
            projection
                .project(&queries)
                .map(drop)
                .map_err(|e| Failure::Runtime(e.into()))
        })?;
        let reg = mean_ms(3, || {
            register(&observations, &initial, projection, &params)
                .map(drop)
                .map_err(|e| Failure::Runtime(e.into()))
        })?;
        println!("{name:<24} {project:>18.3} {reg:>30.1}");
        times.push((project, reg));
    }
    println!(
        "ratio mlp / kd-tree: projection {:.2}, registration {:.2}",
        times[1].0 / times[0].0,
        times[1].1 / times[0].1
    );
    Ok(())
}
