//! Projection of 100 poses: exact kd-tree against the MLP at the default width and at the
//! paper's 4096. Cost does not depend on the weights' values, so the MLPs are freshly
//! initialised rather than trained. Also Algorithm 1 at 100 observations x 50 iterations
//! with each projection. Run: `cargo bench -p policies --bench projection`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use policies::manifold::geometric::GeometricSampler;
use policies::manifold::{ManifoldSpec, Pose6, Sampler};
use policies::part::{Part, PartKind, PartSpec};
use policies::pose::PoseVec;
use policies::pose::offset_pose;
use policies::projection::kdtree::KdProjection;
use policies::projection::mlp::{MlpConfig, MlpProjection};
use policies::projection::{MetricScale, Projection};
use policies::registration::{RegistrationParams, register};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn projection(c: &mut Criterion) {
    let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).expect("gear");
    let spec = ManifoldSpec {
        count: 10_000,
        ..ManifoldSpec::default()
    };
    let poses = GeometricSampler::new(&part)
        .expect("sampler")
        .sample(&spec, &mut |_| {})
        .expect("manifold");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let queries: Vec<Pose6> = poses
        .iter()
        .step_by(97)
        .take(100)
        .map(|p| offset_pose(&mut rng, p, 1.0, 1.0))
        .collect();
    let kd = KdProjection::new(poses, MetricScale::default()).expect("kd-tree");
    let mut group = c.benchmark_group("project_100_poses");
    group.bench_function("kdtree_10k", |b| {
        b.iter(|| kd.project(&queries).expect("kd"))
    });
    for width in [MlpConfig::default().width, 4096] {
        let config = MlpConfig {
            width,
            ..MlpConfig::default()
        };
        let mlp =
            MlpProjection::new(config, [0.0; 6], [1.0; 6], MetricScale::default()).expect("mlp");
        group.bench_function(format!("mlp_4x{width}"), |b| {
            b.iter(|| mlp.project(&queries).expect("mlp"))
        });
    }
    group.finish();

    // Algorithm 1 with 100 observations and exactly 50 iterations (no early stop).
    let truth = nalgebra::Isometry3::translation(0.55, 0.0, 0.1);
    let observations: Vec<_> = kd
        .poses()
        .iter()
        .step_by(97)
        .take(100)
        .map(|p| truth * PoseVec(*p).to_isometry())
        .collect();
    let initial = truth * PoseVec([0.5, -0.3, 0.0, 0.5, 0.3, -0.4]).to_isometry();
    let params = RegistrationParams {
        convergence_mm_deg: 0.0,
        ..RegistrationParams::default()
    };
    let mut group = c.benchmark_group("register_100_obs_50_iterations");
    group.bench_function("kdtree_10k", |b| {
        b.iter(|| register(&observations, &initial, &kd, &params).expect("kd"))
    });
    let mlp = MlpProjection::new(
        MlpConfig::default(),
        [0.0; 6],
        [1.0; 6],
        MetricScale::default(),
    )
    .expect("mlp");
    group.bench_function(format!("mlp_4x{}", MlpConfig::default().width), |b| {
        b.iter(|| register(&observations, &initial, &mlp, &params).expect("mlp"))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = projection
}
criterion_main!(benches);
