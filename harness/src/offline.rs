//! The offline phase: sample (or reuse) the contact manifold, train (or reuse) the
//! projection MLP, and evaluate it against the exact kd-tree. Results are cached in the
//! cache directory under a fingerprint of everything that made them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Isometry3;
use policies::manifold::contact::ContactSampler;
use policies::manifold::geometric::GeometricSampler;
use policies::manifold::{Manifold, ManifoldMeta, Pose6, Sampler, SamplerKind, store};
use policies::part::Part;
use policies::projection::kdtree::KdProjection;
use policies::projection::mlp::{MlpProjection, TrainReport, offset_pose};
use policies::projection::{Projection, ProjectionError};
use policies::session::{Limits, Session};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::python::env::PyEnv;
use crate::scenario::Scenario;
use crate::scene::scene_config;
use crate::trial::nominal_hole;

#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    #[error(transparent)]
    Manifold(#[from] policies::manifold::ManifoldError),
    #[error(transparent)]
    Projection(#[from] ProjectionError),
    #[error(transparent)]
    Env(#[from] crate::python::env::EnvError),
    #[error("the contact sampler's robot: {0}")]
    Robot(#[from] policies::robot::RobotError),
}

/// A manifold and where it lives.
#[derive(Debug)]
pub struct BuiltManifold {
    pub manifold: Manifold,
    pub path: PathBuf,
    /// Whether it came from the cache.
    pub reused: bool,
    pub build_time_s: f64,
}

pub fn manifold(
    scenario: &Scenario,
    part: &Part,
    cache_dir: &Path,
    progress: &mut dyn FnMut(usize),
) -> Result<BuiltManifold, OfflineError> {
    let spec = &scenario.manifold;
    let path = store::cache_path(cache_dir, &part.spec, spec);
    if path.is_file() {
        return Ok(BuiltManifold {
            manifold: store::load(&path)?,
            path,
            reused: true,
            build_time_s: 0.0,
        });
    }
    let started = Instant::now();
    let poses = match spec.sampler {
        SamplerKind::Geometric => GeometricSampler::new(part)?.sample(spec, progress)?,
        SamplerKind::Contact => contact_sample(scenario, part, progress)?,
    };
    let manifold = Manifold {
        meta: ManifoldMeta {
            part: part.spec.kind.name().into(),
            part_hash: store::fingerprint(&part.spec),
            clearance_mm: part.spec.clearance_mm,
            sampler: spec.sampler.name().into(),
            seed: spec.seed,
            count: poses.len(),
        },
        poses,
    };
    store::save(&path, &manifold)?;
    Ok(BuiltManifold {
        manifold,
        path,
        reused: false,
        build_time_s: started.elapsed().as_secs_f64(),
    })
}

/// The paper's sampler, in the simulator: the hole at its nominal pose, known exactly.
fn contact_sample(
    scenario: &Scenario,
    part: &Part,
    progress: &mut dyn FnMut(usize),
) -> Result<Vec<Pose6>, OfflineError> {
    let mut env = PyEnv::new(&scene_config(scenario, part).to_string())?;
    let hole = nominal_hole(scenario);
    let start = hole * Isometry3::translation(0.0, 0.0, 3e-3);
    let initial = env.reset(scenario.manifold.seed, &hole, &start)?;
    let limits = Limits {
        jam_force_n: 10.0 * scenario.success.jam_force_n,
        time_limit_s: f64::INFINITY,
        jam_filter_s: scenario.success.jam_filter_s,
    };
    let mut session = Session::new(
        &mut env,
        limits,
        scenario.control.period_s,
        scenario.control.damping_ratio,
        initial,
    );
    let mut sampler = ContactSampler {
        session: &mut session,
        hole,
        params: scenario.manifold.contact.clone(),
    };
    Ok(sampler.sample(&scenario.manifold, progress)?)
}

pub fn mlp_cache_path(cache_dir: &Path, scenario: &Scenario, manifold_path: &Path) -> PathBuf {
    let key = store::fingerprint(&(
        manifold_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned()),
        &scenario.projection.mlp,
        &scenario.projection.scale,
    ));
    cache_dir.join(format!(
        "mlp-{}-{key}.safetensors",
        scenario.part.kind.name()
    ))
}

#[derive(Debug)]
pub struct TrainedMlp {
    pub mlp: MlpProjection,
    pub path: PathBuf,
    pub reused: bool,
    pub report: Option<TrainReport>,
    pub train_time_s: f64,
}

pub fn mlp(
    scenario: &Scenario,
    kd: &KdProjection,
    manifold_path: &Path,
    cache_dir: &Path,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<TrainedMlp, OfflineError> {
    let path = mlp_cache_path(cache_dir, scenario, manifold_path);
    if path.is_file() {
        let (mlp, _) = MlpProjection::load(&path)?;
        return Ok(TrainedMlp {
            mlp,
            path,
            reused: true,
            report: None,
            train_time_s: 0.0,
        });
    }
    let started = Instant::now();
    let (mlp, report) = MlpProjection::train(
        scenario.projection.mlp.clone(),
        kd,
        &scenario.projection.scale,
        progress,
    )?;
    let train_time_s = started.elapsed().as_secs_f64();
    let meta = BTreeMap::from([
        (
            "manifold".to_owned(),
            manifold_path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        ),
        ("part".to_owned(), scenario.part.kind.name().to_owned()),
        ("train_time_s".to_owned(), format!("{train_time_s:.3}")),
    ]);
    mlp.save(&path, &meta)?;
    Ok(TrainedMlp {
        mlp,
        path,
        reused: false,
        report: Some(report),
        train_time_s,
    })
}

/// Mean absolute error and its standard deviation, per pose, over x, y, z (mm) and over
/// alpha, beta, gamma (deg).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    pub translation_mae_mm: f64,
    pub translation_std_mm: f64,
    pub rotation_mae_deg: f64,
    pub rotation_std_deg: f64,
}

pub fn error_stats(estimates: &[Pose6], truths: &[Pose6]) -> ErrorStats {
    let per_dim = |range: std::ops::Range<usize>| -> (f64, f64) {
        let errs: Vec<f64> = estimates
            .iter()
            .zip(truths)
            .flat_map(|(e, t)| range.clone().map(move |k| (e[k] - t[k]).abs()))
            .collect();
        let n = errs.len().max(1) as f64;
        let mean = errs.iter().sum::<f64>() / n;
        let var = errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n;
        (mean, var.sqrt())
    };
    let (tm, ts) = per_dim(0..3);
    let (rm, rs) = per_dim(3..6);
    ErrorStats {
        translation_mae_mm: tm,
        translation_std_mm: ts,
        rotation_mae_deg: rm,
        rotation_std_deg: rs,
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    pub queries: usize,
    /// MLP output against the exact nearest neighbour.
    pub mlp_vs_kdtree: ErrorStats,
    /// Not projecting at all, for scale.
    pub identity_vs_kdtree: ErrorStats,
    pub kdtree_ms_per_100: f64,
    pub mlp_ms_per_100: f64,
}

/// Held-out inputs: manifold poses with fresh offsets (another seed than training's).
pub fn evaluate(
    scenario: &Scenario,
    kd: &KdProjection,
    mlp: &MlpProjection,
    count: usize,
) -> Result<Evaluation, OfflineError> {
    let cfg = &scenario.projection.mlp;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xE7A1_0000);
    let step = (kd.len() / count.max(1)).max(1);
    let queries: Vec<Pose6> = kd
        .poses()
        .iter()
        .step_by(step)
        .take(count)
        .map(|p| offset_pose(&mut rng, p, cfg.offset_mm, cfg.offset_deg))
        .collect();
    let exact = kd.project(&queries)?;
    let learned = mlp.project(&queries)?;
    let time_per_100 = |projection: &dyn Projection| -> Result<f64, ProjectionError> {
        let batch = &queries[..queries.len().min(100)];
        let reps = 20;
        let started = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(projection.project(batch)?);
        }
        Ok(started.elapsed().as_secs_f64() * 1e3 / reps as f64 * 100.0 / batch.len() as f64)
    };
    Ok(Evaluation {
        queries: queries.len(),
        mlp_vs_kdtree: error_stats(&learned, &exact),
        identity_vs_kdtree: error_stats(&queries, &exact),
        kdtree_ms_per_100: time_per_100(kd)?,
        mlp_ms_per_100: time_per_100(mlp)?,
    })
}
