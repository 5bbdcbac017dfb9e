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
//! 3. Projection of 100 poses (1 mm / 1 deg off the manifold) and registration of 100
//!    observations (contact poses, an initial error of 0.5 mm / 0.5 deg; every one of the
//!    scenario's iterations, and with its convergence stop) with the kd-tree over the
//!    scenario's manifold and with the MLP at the scenario's size (both with the paper's
//!    mean solver), and with the exact projection (point-to-plane).
//! 5. Shared search: four strategies of one search (`direct`, `manifold`, `measured`,
//!    `oracle`) on the same N trials, each trial's search run once and branched from
//!    (`TrialRunner::run_trial`), against each strategy run alone; wall time and ratio,
//!    on the scenario's engine, in this process, back to back.
//! 4. Tilt response, per engine: the setpoint turned about x in a sinusoid, the peg's
//!    measured tilt's gain, lag and range, free and aligned in the hole, over a grid of
//!    rotational stiffness and frequency. A collection or search oscillation faster than
//!    the compliant wrist can follow never reaches the far wall (issue 18).

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use anyhow::Context as _;

use super::{Ctx, Failure, load, outln};
use crate::cli::{BenchArgs, BenchSection, TiltGrid};
use crate::progress::OfflineBars;
use harness::offline;
use harness::python::{bootstrap, env::PyEnv};
use harness::runner::{Task, TrialRunner, log_versions};
use harness::scenario::{Backend, Scenario};
use harness::scene::scene_config;
use policies::manifold::Pose6;
use policies::pose::{PoseVec, offset_pose};
use policies::projection::Projection;
use policies::projection::exact::ExactProjection;
use policies::projection::kdtree::KdProjection;
use policies::registration::{RegistrationParams, Solver, register};
use rand::{Rng, SeedableRng};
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
    outln!(
        "harness bench {} ({} trials per engine)",
        args.scenario.display(),
        args.trials
    );

    let wanted = |section: BenchSection| args.only.is_empty() || args.only.contains(&section);
    if wanted(BenchSection::Engines) {
        engines(args, &scenario, &part, &tmp)?;
    }
    if wanted(BenchSection::Throughput) {
        throughput(args, &scenario, &tmp)?;
    }
    if wanted(BenchSection::Projection) {
        outln!("\n3. projection and registration (per trial: one registration)");
        projections(ctx, &scenario, &part)?;
    }
    if wanted(BenchSection::Tilt) {
        tilt(&args.scenario, &scenario, &part, args.tilt_grid)?;
    }
    if wanted(BenchSection::SharedSearch) {
        shared_search(ctx, args, &scenario, &part, &tmp)?;
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

fn engines(
    args: &BenchArgs,
    scenario: &Scenario,
    part: &policies::part::Part,
    tmp: &Path,
) -> Result<(), Failure> {
    outln!("\n1. engines ({}, direct policy)", part.spec.kind.name());
    outln!(
        "{:<28} {:>14} {:>12} {:>18} {:>14}",
        "backend",
        "physics st/s",
        "real time x",
        "Python boundary %",
        "wall s/trial"
    );
    let mut figures = Vec::new();
    let mut state_rates = Vec::new();
    for backend in Backend::ALL {
        let Some((on, label)) = on_engine(&args.scenario, scenario, backend)? else {
            continue;
        };
        let (f, rates) = engine(&on, part, args.trials, tmp)?;
        state_rates.push((label.clone(), rates));
        outln!(
            "{:<28} {:>14.0} {:>12.2} {:>18.2} {:>14.2}",
            label,
            f.steps_per_s,
            f.real_time_factor,
            100.0 * f.boundary_share,
            f.wall_per_trial_s
        );
        figures.push((backend, f));
    }
    outln!(
        "\n   physics steps/s in three canonical states: Env.step against the engine alone \
         (the same torques), so the Python side's cost shows"
    );
    outln!(
        "{:<28} {:<48} {:>8} {:>12} {:>12} {:>9}",
        "backend",
        "state",
        "contacts",
        "env st/s",
        "raw st/s",
        "raw / env"
    );
    for (backend, rows) in &state_rates {
        for (state, contacts, env_rate, raw_rate) in rows {
            outln!(
                "{:<28} {state:<48} {contacts:>8} {env_rate:>12.0} {raw_rate:>12.0} {:>9.2}",
                backend,
                raw_rate / env_rate
            );
        }
    }
    if let [(a, fa), (b, fb)] = figures.as_slice() {
        outln!(
            "ratio {} / {}: physics steps per second {:.2}, wall time per trial {:.2}",
            a.name(),
            b.name(),
            fa.steps_per_s / fb.steps_per_s,
            fa.wall_per_trial_s / fb.wall_per_trial_s
        );
    }
    Ok(())
}

/// The scenario on `backend` (on PyBullet at the step the harness picks for its part),
/// with a label naming both; `None` (said on stdout) where validation refuses it.
fn on_engine(
    path: &Path,
    scenario: &Scenario,
    backend: Backend,
) -> Result<Option<(Scenario, String)>, Failure> {
    let mut on = scenario.clone();
    on.backend = backend;
    on.log.mcap = false;
    let label = if backend == Backend::Pybullet && on.pybullet_timestep_s() < on.physics.timestep_s
    {
        format!(
            "{} ({:.6} s step)",
            backend.name(),
            on.pybullet_timestep_s()
        )
    } else {
        backend.name().to_owned()
    };
    match on.validate(path) {
        Ok(()) => Ok(Some((on, label))),
        Err(e) => {
            outln!("{label:<28} refused: {e}");
            Ok(None)
        }
    }
}

/// Rotational stiffnesses (N m/rad) and frequencies (Hz) of the tilt-response grid; the
/// collection's own stage-2 setting is added to both.
const TILT_STIFFNESS: [f64; 3] = [3.0, 15.0, 30.0];
const TILT_FREQUENCY_HZ: [f64; 4] = [0.25, 0.5, 0.9, 1.3];

/// Commanded against measured tilt about x (stage 2's amplitude, translation stiffness and
/// depth), free 20 mm above the block and aligned in the hole: where the peg's wrist cannot
/// follow an oscillation, a collection that relies on it never reaches the far wall.
fn tilt(
    path: &Path,
    scenario: &Scenario,
    part: &policies::part::Part,
    grid: TiltGrid,
) -> Result<(), Failure> {
    let collect = &scenario.manifold_policy.collect;
    let stage2 = collect.stiffness[1];
    let amplitude_deg = collect.oscillation[1].amplitude_deg[0];
    let own = (stage2[3], collect.oscillation[1].frequency_hz[0]);
    let depth_mm =
        (scenario.search.engage_depth_mm + collect.target_depth_mm).min(part.spec.depth_mm - 1.0);
    outln!(
        "\n4. tilt response: setpoint turned {amplitude_deg} deg x sin(2 pi f t) about x at the \
         tip; translation stiffness {:?} N/m; in the hole at {depth_mm} mm, aligned; * marks \
         the collection's stage 2 (alpha)",
        [stage2[0], stage2[1], stage2[2]]
    );
    outln!(
        "{:<28} {:<12} {:>10} {:>6} {:>6} {:>8} {:>18} {:>8}",
        "backend",
        "where",
        "k N m/rad",
        "f Hz",
        "gain",
        "lag ms",
        "tilt range deg",
        "peak N"
    );
    let with_own = |points: &[f64], value: f64| {
        if grid == TiltGrid::Own {
            return vec![value];
        }
        let mut all = points.to_vec();
        if !all.iter().any(|g| (g - value).abs() < 1e-9) {
            all.push(value);
            all.sort_by(f64::total_cmp);
        }
        all
    };
    let stiffnesses = with_own(&TILT_STIFFNESS, own.0);
    let frequencies = with_own(&TILT_FREQUENCY_HZ, own.1);
    for backend in Backend::ALL {
        let Some((on, label)) = on_engine(path, scenario, backend)? else {
            continue;
        };
        let env = PyEnv::new(&scene_config(&on, part).to_json())
            .map_err(|e| Failure::Runtime(e.into()))?;
        for (place, z_m) in [("free", 0.02), ("in the hole", -depth_mm * 1e-3)] {
            for &k in &stiffnesses {
                for &f in &frequencies {
                    let (gain, lag_ms, lo, hi, peak) = env
                        .tilt_response(z_m, [stage2[0], stage2[1], stage2[2]], k, f, amplitude_deg)
                        .map_err(|e| Failure::Runtime(e.into()))?;
                    let mark = if (k, f) == own { "*" } else { "" };
                    outln!(
                        "{label:<28} {place:<12} {k:>10.1} {f:>6.2} {gain:>6.2} {lag_ms:>8.0} \
                         {:>18} {peak:>8.1}{mark}",
                        format!("[{lo:+.2}, {hi:+.2}]")
                    );
                }
            }
        }
    }
    Ok(())
}

fn throughput(args: &BenchArgs, scenario: &Scenario, tmp: &Path) -> Result<(), Failure> {
    outln!(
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
        outln!("-j {jobs}: {rate:.1} trials per minute");
        per_minute.push(rate);
    }
    outln!(
        "ratio -j 2 / -j 1: {:.2} (cores: {})",
        per_minute[1] / per_minute[0],
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    Ok(())
}

/// Section 5: one search branched to four strategies against each run alone.
fn shared_search(
    ctx: &Ctx,
    args: &BenchArgs,
    scenario: &Scenario,
    part: &policies::part::Part,
    tmp: &Path,
) -> Result<(), Failure> {
    let policies: Vec<String> = ["direct", "manifold", "measured", "oracle"]
        .map(String::from)
        .to_vec();
    let mut scenario = scenario.clone();
    scenario.policies.clone_from(&policies);
    scenario.log.mcap = false;
    outln!(
        "\n5. shared search ({} trials x {} strategies, {}, logs off)",
        args.trials,
        policies.len(),
        scenario.backend.name()
    );
    let projections = super::projection_if_needed(ctx, &scenario, part)?;
    let env = PyEnv::new(&scene_config(&scenario, part).to_json())
        .map_err(|e| Failure::Runtime(e.into()))?;
    let mut runner = TrialRunner {
        cell: env,
        scenario: scenario.clone(),
        part: part.clone(),
        projections,
        scenario_text: String::new(),
        versions: log_versions(&[]),
        run_dir: tmp.join("shared-search"),
    };
    let log_error = |e: harness::log::LogError| Failure::Runtime(e.into());
    let started = Instant::now();
    let mut branched = Vec::new();
    for trial in 0..args.trials {
        runner
            .run_trial(trial, &policies, &mut |_, done| branched.push(done.record))
            .map_err(log_error)?;
    }
    let branched_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let mut alone = Vec::new();
    for trial in 0..args.trials {
        for policy in &policies {
            let task = Task {
                trial,
                policy: policy.clone(),
            };
            alone.push(runner.run(&task).map_err(log_error)?.record);
        }
    }
    let alone_s = started.elapsed().as_secs_f64();
    let same = branched.len() == alone.len()
        && branched
            .iter()
            .zip(&alone)
            .all(|(b, a)| serde_json::to_string(b).ok() == serde_json::to_string(a).ok());
    let searched = branched.iter().filter(|r| r.partial_insertion).count();
    outln!("each strategy alone: {alone_s:.1} s");
    outln!("one search, branched: {branched_s:.1} s");
    outln!(
        "ratio alone / branched: {:.2} ({searched} of {} records from a partial insertion; \
         records {})",
        alone_s / branched_s,
        branched.len(),
        if same { "identical" } else { "DIFFER" }
    );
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
        projections: harness::runner::Projections::new(),
        scenario_text: String::new(),
        versions: log_versions(&[]),
        run_dir: tmp.to_owned(),
    };
    let (mut wall, mut sim) = (0.0, 0.0);
    for trial in 0..trials {
        let done = runner
            .run(&Task {
                trial,
                policy: "direct".into(),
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

/// The median time of `repeats` calls of `f`, ms: a shared machine's stalls hit single
/// calls, and a median of a few is steadier than their mean.
fn median_ms(repeats: u32, mut f: impl FnMut() -> Result<(), Failure>) -> Result<f64, Failure> {
    let mut times = Vec::with_capacity(repeats as usize);
    for _ in 0..repeats.max(1) {
        let started = Instant::now();
        f()?;
        times.push(started.elapsed().as_secs_f64() * 1e3);
    }
    Ok(median(times))
}

/// The middle value (the upper one of an even count); NaN for none.
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Registrations timed per row of the projection table (the median is reported).
const REGISTER_REPEATS: u32 = 5;

/// Issue 14's yardstick for registration times: this many nearest-neighbour queries on
/// [`YARDSTICK_POINTS`] points, both uniform in the unit 6-cube, took
/// [`YARDSTICK_FILED_MS`] on this machine when the issue set its targets. Timed beside
/// each registration, the ratio to it is what the machine's drifting speed does not move.
const YARDSTICK_QUERIES: usize = 5_000;
const YARDSTICK_POINTS: usize = 100_000;
const YARDSTICK_FILED_MS: f64 = 22.0;
/// The MLP's registration of 100 observations through all 50 iterations of the mean
/// when the issue set its targets (docs/results.md then): the MLP target's yardstick.
const MLP_FILED_MS_LOW: f64 = 44.0;
const MLP_FILED_MS_HIGH: f64 = 59.0;

struct Yardstick {
    kd: KdProjection,
    queries: Vec<Pose6>,
}

impl Yardstick {
    fn new() -> Result<Self, Failure> {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let mut uniform = |n: usize| -> Vec<Pose6> {
            (0..n)
                .map(|_| std::array::from_fn(|_| rng.random::<f64>()))
                .collect()
        };
        let points = uniform(YARDSTICK_POINTS);
        let queries = uniform(YARDSTICK_QUERIES);
        let kd = KdProjection::new(points, policies::projection::MetricScale::default())
            .map_err(|e| Failure::Runtime(e.into()))?;
        Ok(Self { kd, queries })
    }

    fn ms(&self) -> Result<f64, Failure> {
        median_ms(REGISTER_REPEATS, || {
            for q in &self.queries {
                std::hint::black_box(self.kd.nearest(q));
            }
            Ok(())
        })
    }
}

fn projections(ctx: &Ctx, scenario: &Scenario, part: &policies::part::Part) -> Result<(), Failure> {
    // The trained MLP (trained now if not cached): the time per pass does not depend on
    // the weights, but the number of iterations to convergence does.
    let (kd, trained) = offline::trained_mlp(
        scenario,
        &scenario.projection.mlp,
        part,
        &ctx.cache_dir,
        &mut OfflineBars::default(),
        &mut std::io::stderr(),
    )
    .map_err(|e| Failure::Runtime(e.into()))?;
    let mlp = trained.mlp;
    let poses = kd.poses().to_vec();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let step = (poses.len() / 100).max(1);
    let queries: Vec<Pose6> = poses
        .iter()
        .step_by(step)
        .take(100)
        .map(|p| offset_pose(&mut rng, p, 1.0, 1.0))
        .collect();
    // Observations as a trial senses them: contact poses, so on the manifold up to the
    // engine's compliance (0.02 mm / deg here), seen through the true hole.
    let truth = nalgebra::Isometry3::translation(0.55, 0.0, 0.1);
    let observations: Vec<_> = poses
        .iter()
        .step_by(step)
        .take(100)
        .map(|p| truth * PoseVec(offset_pose(&mut rng, p, 0.02, 0.02)).to_isometry())
        .collect();
    let initial = truth * PoseVec([0.5, -0.3, 0.0, 0.5, 0.3, -0.4]).to_isometry();
    // The sampled projections with the paper's solver (the figures issue 14 set targets
    // for), the exact one with the solver it needs.
    let mean = RegistrationParams {
        solver: Solver::Mean,
        ..scenario.manifold_policy.registration.clone()
    };
    let point_to_plane = RegistrationParams {
        solver: Solver::PointToPlane,
        ..mean.clone()
    };
    let every = |params: &RegistrationParams| RegistrationParams {
        convergence_mm_deg: 0.0,
        ..params.clone()
    };
    let exact = ExactProjection::new(part);
    let yardstick = Yardstick::new()?;
    outln!(
        "{:<38} {:>14} {:>24} {:>30} {:>16}",
        "projection, solver",
        "100 poses, ms",
        format!("register x {} iters, ms", mean.iterations),
        "register, convergence stop, ms",
        "stop / yardstick"
    );
    // Each sampled projection with the paper's solver and with the default one (the
    // policy's, point-to-plane), so the table shows what a trial pays.
    let kd_name = format!("kd-tree ({} poses)", poses.len());
    let mlp_name = format!(
        "mlp {} x {}",
        scenario.projection.mlp.hidden_layers, scenario.projection.mlp.width
    );
    let mut times = Vec::new();
    let mut yardsticks = Vec::new();
    for (name, projection, params) in [
        (format!("{kd_name}, mean"), &kd as &dyn Projection, &mean),
        (format!("{mlp_name}, mean"), &mlp as &dyn Projection, &mean),
        (
            format!("{kd_name}, point-to-plane"),
            &kd as &dyn Projection,
            &point_to_plane,
        ),
        (
            format!("{mlp_name}, point-to-plane"),
            &mlp as &dyn Projection,
            &point_to_plane,
        ),
        (
            "exact, point-to-plane".to_owned(),
            &exact as &dyn Projection,
            &point_to_plane,
        ),
    ] {
        let project = median_ms(20, || {
            projection
                .project(&queries)
                .map(drop)
                .map_err(|e| Failure::Runtime(e.into()))
        })?;
        let register_ms = |params: &RegistrationParams| {
            let mut iterations = 0;
            let ms = median_ms(REGISTER_REPEATS, || {
                register(&observations, &initial, projection, params)
                    .map(|r| iterations = r.iterations)
                    .map_err(|e| Failure::Runtime(e.into()))
            })?;
            Ok::<_, Failure>((ms, iterations))
        };
        let (all, _) = register_ms(&every(params))?;
        let (rows_before, searches_before) = (mlp.rows_evaluated(), kd.searches());
        let (stopped, iterations) = register_ms(params)?;
        let beside = yardstick.ms()?;
        yardsticks.push(beside);
        // The sampled projections' costs per registration, which no machine's speed
        // moves: the MLP's network rows, the kd-tree's searches.
        let per = |count: usize| count / REGISTER_REPEATS as usize;
        let rows = match (
            mlp.rows_evaluated() - rows_before,
            kd.searches() - searches_before,
        ) {
            (0, 0) => String::new(),
            (0, searches) => format!(", {} searches", per(searches)),
            (rows, _) => format!(", {} rows", per(rows)),
        };
        outln!(
            "{name:<38} {project:>14.3} {all:>24.1} {:>30} {:>16.3}",
            format!("{stopped:.1} ({iterations} iters{rows})"),
            stopped / beside
        );
        times.push((project, all, stopped));
    }
    // The rows above reuse the kd-tree's planes from their first registration; a worker's
    // first trial fits them as it meets them.
    let fresh =
        KdProjection::new(poses.clone(), kd.scale()).map_err(|e| Failure::Runtime(e.into()))?;
    let started = std::time::Instant::now();
    register(&observations, &initial, &fresh, &point_to_plane)
        .map_err(|e| Failure::Runtime(e.into()))?;
    outln!(
        "{:<38} {:>14} {:>24} {:>30.1}",
        format!("{kd_name}, p-t-p, planes unfitted"),
        "",
        "",
        started.elapsed().as_secs_f64() * 1e3
    );
    let median_yardstick = median(yardsticks);
    outln!(
        "yardstick: {YARDSTICK_QUERIES} kd-tree queries on {YARDSTICK_POINTS} uniform points: \
         {median_yardstick:.1} ms (the median beside the rows); when the targets were set \
         (issue fourteen): {YARDSTICK_FILED_MS} ms; the targets in yardsticks: kd-tree {:.2}, MLP {:.2}",
        10.0 / YARDSTICK_FILED_MS,
        30.0 / YARDSTICK_FILED_MS
    );
    // The MLP's own yardstick: the issue measured its 50 iterations of the mean (5,000
    // network rows) at 44-59 ms when it set 30 ms, so network passes timed in this run
    // carry the target where the kd-tree's queries (memory-bound where the network is
    // compute-bound) drift apart from them.
    let mlp_all_mean = times[1].1;
    outln!(
        "mlp against its own {} iterations of the mean ({mlp_all_mean:.1} ms here; \
         {MLP_FILED_MS_LOW} to {MLP_FILED_MS_HIGH} ms when the targets were set, the 30 ms target {:.2} to {:.2} of it): \
         mean {:.2}, point-to-plane {:.2} (stopped)",
        mean.iterations,
        30.0 / MLP_FILED_MS_HIGH,
        30.0 / MLP_FILED_MS_LOW,
        times[1].2 / mlp_all_mean,
        times[3].2 / mlp_all_mean
    );
    outln!(
        "ratio mlp / kd-tree: projection {:.2}, registration {:.2} with the mean, {:.2} \
         point-to-plane (100 observations, {} iterations each)",
        times[1].0 / times[0].0,
        times[1].1 / times[0].1,
        times[3].1 / times[2].1,
        mean.iterations
    );
    Ok(())
}
