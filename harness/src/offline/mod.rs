//! The offline phase: sample (or reuse) the contact manifold, train (or reuse) the
//! projection MLP, evaluate it against the exact kd-tree, and hand the online phase its
//! projection. Products are cached in the cache directory under a fingerprint of
//! everything that made them ([`cache`]); every command that needs a projection gets it
//! from [`projection`].

mod cache;
mod eval;
mod lock;
pub mod replay;

use std::io::Write;
use std::path::Path;

use policies::part::Part;
use policies::projection::kdtree::KdProjection;
use policies::projection::mlp::MlpConfig;
use policies::projection::{Projection, ProjectionError};

pub use cache::{BuiltManifold, TrainedMlp, manifold, mlp, mlp_cache_path};
pub use eval::{ErrorStats, Evaluation, error_stats, evaluate};

use crate::scenario::{ProjectionKind, Scenario};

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
    #[error("cache entry {path}: {source}")]
    Cache {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}

/// Where the offline phase reports how far it got (the CLI draws progress lines).
pub trait Progress {
    /// `done` of `total` manifold poses sampled.
    fn poses(&mut self, done: usize, total: usize);
    /// Training finished `epoch` of `total` at this mean loss.
    fn epoch(&mut self, epoch: usize, total: usize, loss: f64);
    /// The phase in progress ended.
    fn finish(&mut self);
    /// Something the user should know (a cache entry rebuilt, a wait for another build).
    fn notice(&mut self, message: &str);
}

/// Reports nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl Progress for Silent {
    fn poses(&mut self, _: usize, _: usize) {}
    fn epoch(&mut self, _: usize, _: usize, _: f64) {}
    fn finish(&mut self) {}
    fn notice(&mut self, _: &str) {}
}

/// Builds or reuses the manifold; its one-line summary goes to `summary`.
pub fn built_manifold(
    scenario: &Scenario,
    part: &Part,
    cache_dir: &Path,
    progress: &mut dyn Progress,
    summary: &mut dyn Write,
) -> Result<BuiltManifold, OfflineError> {
    let built = manifold(scenario, part, cache_dir, progress);
    progress.finish();
    let built = built?;
    let _ = writeln!(
        summary,
        "manifold: {} poses ({} sampler, seed {}), {} in {:.1} s: {}",
        built.manifold.poses.len(),
        built.manifold.meta.sampler,
        built.manifold.meta.seed,
        if built.reused {
            "reused from the cache"
        } else {
            "built"
        },
        built.build_time_s,
        built.path.display()
    );
    Ok(built)
}

/// Builds or reuses the manifold and the network `network` (one of the scenario's
/// `projection` sections) trained on it; summaries go to `summary`.
pub fn trained_mlp(
    scenario: &Scenario,
    network: &MlpConfig,
    part: &Part,
    cache_dir: &Path,
    progress: &mut dyn Progress,
    summary: &mut dyn Write,
) -> Result<(KdProjection, TrainedMlp), OfflineError> {
    let built = built_manifold(scenario, part, cache_dir, progress, summary)?;
    let kd = KdProjection::new(built.manifold.poses, scenario.projection.scale)?;
    let cfg = network;
    let trained = mlp(
        scenario,
        network,
        part,
        &kd,
        &built.path,
        cache_dir,
        progress,
    );
    progress.finish();
    let trained = trained?;
    let _ = writeln!(
        summary,
        "mlp: {} x {} {:?}, {} parameters, {} in {:.1} s{}: {}",
        cfg.hidden_layers,
        cfg.width,
        cfg.activation,
        cfg.parameters(),
        if trained.reused {
            "reused from the cache"
        } else {
            "trained"
        },
        trained.train_time_s,
        trained
            .report
            .as_ref()
            .map(|r| {
                let normals = r
                    .normal_loss
                    .map(|loss| format!(", learned normals' loss {loss:.4}"))
                    .unwrap_or_default();
                format!(
                    " ({} steps, final loss {:.5}{normals})",
                    r.steps, r.final_loss
                )
            })
            .unwrap_or_default(),
        trained.path.display()
    );
    Ok((kd, trained))
}

/// The projection `kind` with the scenario's settings, built or taken from the cache.
pub fn projection(
    scenario: &Scenario,
    kind: ProjectionKind,
    part: &Part,
    cache_dir: &Path,
    progress: &mut dyn Progress,
    summary: &mut dyn Write,
) -> Result<Box<dyn Projection>, OfflineError> {
    Ok(match kind {
        ProjectionKind::Kdtree => {
            let built = built_manifold(scenario, part, cache_dir, progress, summary)?;
            Box::new(KdProjection::new(
                built.manifold.poses,
                scenario.projection.scale,
            )?)
        }
        ProjectionKind::Exact => Box::new(policies::projection::exact::ExactProjection::new(part)),
        ProjectionKind::Mlp | ProjectionKind::MlpBoundary => {
            let network = scenario
                .projection
                .mlp_config(kind)
                .unwrap_or(&scenario.projection.mlp);
            Box::new(
                trained_mlp(scenario, network, part, cache_dir, progress, summary)?
                    .1
                    .mlp,
            )
        }
    })
}
