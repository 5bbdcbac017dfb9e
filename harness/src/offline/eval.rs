//! How well a network projects: held-out queries against what it was trained to give
//! (the kd-tree's nearest sample for the paper's network, the exact boundary for the
//! boundary-trained one), and the time each takes per 100 poses (`harness manifold eval`).

use std::time::Instant;

use policies::manifold::Pose6;
use policies::pose::offset_pose;
use policies::projection::kdtree::KdProjection;
use policies::projection::mlp::MlpProjection;
use policies::projection::{Projection, ProjectionError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::OfflineError;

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
    /// The network's output against its reference's.
    pub mlp_vs_reference: ErrorStats,
    /// Not projecting at all, for scale.
    pub identity_vs_reference: ErrorStats,
    pub reference_ms_per_100: f64,
    pub mlp_ms_per_100: f64,
}

/// Held-out inputs: manifold poses with fresh offsets drawn as `mlp`'s training drew
/// them (another seed), projected by the network and by `reference`.
pub fn evaluate(
    kd: &KdProjection,
    reference: &dyn Projection,
    mlp: &MlpProjection,
    count: usize,
) -> Result<Evaluation, OfflineError> {
    let cfg = mlp.config();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xE7A1_0000);
    let step = (kd.len() / count.max(1)).max(1);
    let queries: Vec<Pose6> = kd
        .poses()
        .iter()
        .step_by(step)
        .take(count)
        .map(|p| offset_pose(&mut rng, p, cfg.offset_mm, cfg.offset_deg))
        .collect();
    let exact = reference.project(&queries)?;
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
        mlp_vs_reference: error_stats(&learned, &exact),
        identity_vs_reference: error_stats(&queries, &exact),
        reference_ms_per_100: time_per_100(reference)?,
        mlp_ms_per_100: time_per_100(mlp)?,
    })
}
