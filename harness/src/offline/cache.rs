//! Build-or-reuse of the offline products, keyed by a fingerprint of everything that
//! made them: the manifold (geometric or contact sampler) and the projection MLP.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Isometry3;
use policies::manifold::contact::ContactSampler;
use policies::manifold::geometric::GeometricSampler;
use policies::manifold::{Manifold, ManifoldMeta, Pose6, Sampler, SamplerKind, store};
use policies::part::Part;
use policies::projection::exact::ExactProjection;
use policies::projection::kdtree::KdProjection;
use policies::projection::mlp::{MlpConfig, MlpProjection, TrainReport};
use policies::session::{Limits, Session};

use super::lock::{self, EntryLock};
use super::{OfflineError, Progress};
use crate::python::env::PyEnv;
use crate::scenario::Scenario;
use crate::scene::scene_config;
use crate::trial::nominal_hole;

/// A manifold and where it lives.
#[derive(Debug)]
pub struct BuiltManifold {
    pub manifold: Manifold,
    pub path: PathBuf,
    /// Whether it came from the cache.
    pub reused: bool,
    pub build_time_s: f64,
}

/// How often an entry that fails to load (corrupt, truncated) is rebuilt before giving up.
const REBUILDS: usize = 2;

/// What the cache has for an entry.
enum Cached<T> {
    /// A sound entry, loaded.
    Reused(T),
    /// Nothing usable: this process builds it, holding the entry's lock.
    Build(EntryLock),
}

/// `load(path)` when the cache holds a sound entry; otherwise the lock for building it.
/// A corrupt or truncated entry is reported through `progress`, removed and rebuilt;
/// another process building the same entry is waited for.
fn reuse_or_lock<T>(
    path: &Path,
    load: impl Fn(&Path) -> Result<T, OfflineError>,
    progress: &mut dyn Progress,
) -> Result<Cached<T>, OfflineError> {
    for _ in 0..=REBUILDS {
        if path.is_file() {
            match load(path) {
                Ok(value) => return Ok(Cached::Reused(value)),
                Err(e) => {
                    progress.notice(&format!("cache entry unusable, rebuilding it: {e}"));
                    std::fs::remove_file(path).map_err(|e| OfflineError::Cache {
                        path: path.to_owned(),
                        source: e,
                    })?;
                }
            }
        }
        let lock =
            lock::acquire(path, &mut |m| progress.notice(m)).map_err(|e| OfflineError::Cache {
                path: path.to_owned(),
                source: e,
            })?;
        if let Some(lock) = lock {
            return Ok(Cached::Build(lock));
        }
    }
    Err(OfflineError::Cache {
        path: path.to_owned(),
        source: std::io::Error::other(format!(
            "rebuilt {REBUILDS} times and still unreadable; remove it and the .cache directory's \
             other entries for this part, then run again"
        )),
    })
}

pub fn manifold(
    scenario: &Scenario,
    part: &Part,
    cache_dir: &Path,
    progress: &mut dyn Progress,
) -> Result<BuiltManifold, OfflineError> {
    let spec = &scenario.manifold;
    let path = store::cache_path(cache_dir, &part.spec, spec)?;
    let _lock = match reuse_or_lock(&path, |p| Ok(store::load(p)?), progress)? {
        Cached::Reused(manifold) => {
            return Ok(BuiltManifold {
                manifold,
                path,
                reused: true,
                build_time_s: 0.0,
            });
        }
        Cached::Build(lock) => lock,
    };
    let started = Instant::now();
    let total = spec.count;
    let progress = &mut |n| progress.poses(n, total);
    let poses = match spec.sampler {
        SamplerKind::Geometric => GeometricSampler::new(part)?.sample(spec, progress)?,
        SamplerKind::Contact => contact_sample(scenario, part, progress)?,
    };
    let manifold = Manifold {
        meta: ManifoldMeta {
            part: part.spec.kind.name().into(),
            part_hash: store::fingerprint(&part.spec)
                .map_err(|e| policies::manifold::ManifoldError::Store(e.to_string()))?,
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
    let mut env = PyEnv::new(&scene_config(scenario, part).to_json())?;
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

/// Bumped whenever training or the file layout changes, so old weights are not reused.
/// 1: entries carry a content hash. 2: the metric scale is stored with the weights.
const MLP_FORMAT_VERSION: u32 = 2;

pub fn mlp_cache_path(
    cache_dir: &Path,
    scenario: &Scenario,
    network: &MlpConfig,
    manifold_path: &Path,
) -> Result<PathBuf, OfflineError> {
    let key = store::fingerprint(&(
        manifold_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned()),
        network,
        &scenario.projection.scale,
        MLP_FORMAT_VERSION,
    ))
    .map_err(|e| policies::manifold::ManifoldError::Store(e.to_string()))?;
    Ok(cache_dir.join(format!(
        "mlp-{}-{key}.safetensors",
        scenario.part.kind.name()
    )))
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
    network: &MlpConfig,
    part: &Part,
    kd: &KdProjection,
    manifold_path: &Path,
    cache_dir: &Path,
    progress: &mut dyn Progress,
) -> Result<TrainedMlp, OfflineError> {
    let path = mlp_cache_path(cache_dir, scenario, network, manifold_path)?;
    let _lock = match reuse_or_lock(&path, |p| Ok(MlpProjection::load(p)?.0), progress)? {
        Cached::Reused(mlp) => {
            return Ok(TrainedMlp {
                mlp,
                path,
                reused: true,
                report: None,
                train_time_s: 0.0,
            });
        }
        Cached::Build(lock) => lock,
    };
    let started = Instant::now();
    let epochs = network.epochs;
    let boundary = ExactProjection::new(part);
    let (mlp, report) = MlpProjection::train(
        network.clone(),
        kd,
        Some(&boundary),
        &scenario.projection.scale,
        &mut |epoch, loss| progress.epoch(epoch, epochs, loss),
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
        // No wall time here: the same training gives the same bytes.
        ("part".to_owned(), scenario.part.kind.name().to_owned()),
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
