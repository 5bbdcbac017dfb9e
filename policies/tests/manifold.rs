//! The contact manifold and its projections: geometric samples touch, the kd-tree is
//! exact, a small MLP learns the projection, files round-trip.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Isometry3, Point3};
use policies::manifold::geometric::GeometricSampler;
use policies::manifold::{
    Manifold, ManifoldMeta, ManifoldSpec, Pose6, RayDirections, Region, Sampler, store,
};
use policies::part::{Part, PartKind, PartSpec, Prism};
use policies::pose::{PoseVec, offset_pose};
use policies::projection::exact::{ExactProjection, radial_length};
use policies::projection::kdtree::KdProjection;
use policies::projection::mlp::{MlpConfig, MlpHead, MlpProjection, MlpTargets, NormalSource};
use policies::projection::{
    MetricScale, Projected, Projection, SEARCH_CANDIDATES, SampleSearch, SurfacePoint,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The built-in parts at their default clearances (mm).
const BUILTIN_PARTS: [(PartKind, f64); 3] = [
    (PartKind::Cross, 0.1),
    (PartKind::Gear, 0.3),
    (PartKind::Extrusion, 1.0),
];

fn sample(kind: PartKind, clearance: f64, count: usize, seed: u64) -> Vec<Pose6> {
    sample_with_rays(kind, clearance, count, seed, ManifoldSpec::default().rays)
}

fn sample_with_rays(
    kind: PartKind,
    clearance: f64,
    count: usize,
    seed: u64,
    rays: RayDirections,
) -> Vec<Pose6> {
    let part = Part::build(&PartSpec::builtin(kind, clearance)).unwrap();
    let mut sampler = GeometricSampler::new(&part).unwrap();
    let spec = ManifoldSpec {
        count,
        seed,
        region: Region::default(),
        rays,
        ..ManifoldSpec::default()
    };
    sampler.sample(&spec, &mut |_| {}).unwrap()
}

/// Whether a point of one part's prism edges lies inside the other part (closed prisms):
/// an exact witness of a collision, independent of both intersection tests.
fn witness(part: &Part, peg_in_hole: &Isometry3<f64>) -> bool {
    let inside = |prisms: &[Prism], p: &Point3<f64>| {
        prisms.iter().any(|prism| {
            let n = prism.outline.len();
            p.z >= prism.z_min
                && p.z <= prism.z_max
                && (0..n).all(|i| {
                    let (a, b) = (prism.outline[i], prism.outline[(i + 1) % n]);
                    (b[0] - a[0]) * (p.y - a[1]) - (b[1] - a[1]) * (p.x - a[0]) >= 0.0
                })
        })
    };
    let edge_points = |prisms: &[Prism]| -> Vec<Point3<f64>> {
        let mut points = Vec::new();
        for prism in prisms {
            let v = prism.vertices();
            let n = prism.outline.len();
            for i in 0..n {
                let j = (i + 1) % n;
                for (a, b) in [(i, j), (n + i, n + j), (i, n + i)] {
                    for s in 0..=400 {
                        let s = f64::from(s) / 400.0;
                        points.push(Point3::from(std::array::from_fn(|k| {
                            v[a][k] + s * (v[b][k] - v[a][k])
                        })));
                    }
                }
            }
        }
        points
    };
    let (peg, block) = (part.peg_prisms(), part.hole_prisms());
    edge_points(&peg)
        .iter()
        .any(|p| inside(&block, &(peg_in_hole * p)))
        || edge_points(&block)
            .iter()
            .any(|p| inside(&peg, &(peg_in_hole.inverse() * p)))
}

/// The 2-D prism test against parry's GJK on random poses around the boundary of every
/// part. Where they differ, GJK is the one that is wrong: an edge point of one part lies
/// inside the other (parry misjudges the thin triangles next to the clearance arcs by up
/// to about 8 µm).
#[test]
fn prism_collider_agrees_with_gjk_or_has_a_witness() {
    for (kind, clearance) in BUILTIN_PARTS {
        let part = Part::build(&PartSpec::builtin(kind, clearance)).unwrap();
        let sampler = GeometricSampler::new(&part).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut hits, mut free, mut gjk_wrong) = (0, 0, 0);
        for _ in 0..2000 {
            let (t, r) = (1.5 * clearance, 3.0 * clearance);
            let q: Pose6 = [
                rng.random_range(-t..t),
                rng.random_range(-t..t),
                rng.random_range(-14.0..1.0),
                rng.random_range(-r..r),
                rng.random_range(-r..r),
                rng.random_range(-r..r),
            ];
            let (ours, gjk) = (sampler.collides(&q), sampler.collides_by_gjk(&q));
            if ours != gjk {
                let mut at = PoseVec(q).to_isometry();
                at.translation.vector *= 1e3;
                assert!(
                    ours && witness(&part, &at),
                    "{kind:?} at {q:?}: 2-D test {ours}, GJK {gjk}, no witness"
                );
                gjk_wrong += 1;
            }
            if ours { hits += 1 } else { free += 1 }
        }
        eprintln!("{kind:?}: {hits} colliding, {free} free, GJK wrong on {gjk_wrong}");
        assert!(
            hits > 150 && free > 150,
            "{kind:?}: {hits} colliding, {free} free"
        );
        assert!(gjk_wrong < 40, "{kind:?}: {gjk_wrong} of 2000 differ");
    }
}

/// The manifold does not depend on how many threads drew it: a count that is not a
/// multiple of the chunk is the start of a longer run, and the same seed gives the same
/// poses twice.
#[test]
fn geometric_sampling_is_chunked_and_reproducible() {
    let a = sample(PartKind::Gear, 0.3, 1500, 9);
    let b = sample(PartKind::Gear, 0.3, 2000, 9);
    assert_eq!(a.len(), 1500);
    // Chunk 1 is stream 1 in both: its first 500 poses are the same.
    assert_eq!(a[..], b[..1500]);
    assert_ne!(a[..], sample(PartKind::Gear, 0.3, 1500, 10)[..]);
    assert_eq!(a, sample(PartKind::Gear, 0.3, 1500, 9));
}

#[test]
fn geometric_samples_touch_without_penetrating() {
    for (kind, clearance) in BUILTIN_PARTS {
        let part = Part::build(&PartSpec::builtin(kind, clearance)).unwrap();
        let sampler = GeometricSampler::new(&part).unwrap();
        let poses = sample(kind, clearance, 200, 5);
        assert_eq!(poses.len(), 200);
        for p in &poses {
            assert!(!sampler.collides(p), "{kind:?}: sample penetrates: {p:?}");
            // The ray runs from the aligned pose at p's depth through p; 1 µm (or
            // millidegree) further along it the peg is in contact.
            let length = (0..6)
                .filter(|&j| j != 2)
                .map(|j| p[j] * p[j])
                .sum::<f64>()
                .sqrt();
            let beyond: Pose6 = std::array::from_fn(|k| {
                if k == 2 {
                    p[2]
                } else {
                    p[k] * (1.0 + 1e-3 / length)
                }
            });
            assert!(
                sampler.collides(&beyond),
                "{kind:?}: sample not at contact: {p:?}"
            );
            let region = Region::default();
            assert!(
                p[2] <= 1e-9 && p[2] >= -region.max_depth_mm - 1e-9,
                "outside the region's depths: {p:?}"
            );
        }
        // Contacts spread over the region, not a single wall.
        let spread = |k: usize| {
            poses.iter().map(|p| p[k]).fold(f64::MIN, f64::max)
                - poses.iter().map(|p| p[k]).fold(f64::MAX, f64::min)
        };
        assert!(
            spread(0) > 0.1 && spread(5) > 0.5,
            "{kind:?}: x spread {}, gamma spread {}",
            spread(0),
            spread(5)
        );
    }
}

#[test]
fn same_seed_same_manifold() {
    assert_eq!(
        sample(PartKind::Gear, 0.3, 50, 9),
        sample(PartKind::Gear, 0.3, 50, 9)
    );
    assert_ne!(
        sample(PartKind::Gear, 0.3, 50, 9),
        sample(PartKind::Gear, 0.3, 50, 10)
    );
}

#[test]
fn kd_tree_equals_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let poses: Vec<Pose6> = (0..2000)
        .map(|_| std::array::from_fn(|_| rng.random_range(-5.0..5.0)))
        .collect();
    for scale in [
        MetricScale::default(),
        MetricScale([1.0, 1.0, 2.0, 0.5, 0.5, 3.0]),
    ] {
        let kd = KdProjection::new(poses.clone(), scale).unwrap();
        for _ in 0..300 {
            let q: Pose6 = std::array::from_fn(|_| rng.random_range(-6.0..6.0));
            let brute = poses
                .iter()
                .min_by(|a, b| scale.distance(a, &q).total_cmp(&scale.distance(b, &q)))
                .unwrap();
            assert_eq!(kd.nearest(&q), *brute);
            // The bounded search finds the same from any manifold pose, near or far.
            let known = poses[rng.random_range(0..poses.len())];
            assert_eq!(kd.nearest_near(&q, &known), *brute);
            assert_eq!(kd.nearest_near(&q, brute), *brute);
        }
        let queries: Vec<(Pose6, Pose6)> = (0..9000)
            .map(|i| {
                (
                    std::array::from_fn(|_| rng.random_range(-6.0..6.0)),
                    poses[i % 2000],
                )
            })
            .collect();
        let all = kd.nearest_all(&queries);
        assert_eq!(all.len(), queries.len());
        for ((q, _), found) in queries.iter().zip(&all).step_by(97) {
            assert_eq!(kd.nearest(q), *found);
        }
    }
}

fn mae(a: &[Pose6], b: &[Pose6]) -> (f64, f64) {
    let n = a.len() as f64;
    let t = a
        .iter()
        .zip(b)
        .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).sum::<f64>() / 3.0)
        .sum::<f64>()
        / n;
    let r = a
        .iter()
        .zip(b)
        .map(|(p, q)| (3..6).map(|k| (p[k] - q[k]).abs()).sum::<f64>() / 3.0)
        .sum::<f64>()
        / n;
    (t, r)
}

/// Every `step`-th of `poses`, each offset by up to `mm` / `deg` (uniform, seeded): held-out
/// queries near the manifold.
fn offset_every(poses: &[Pose6], step: usize, mm: f64, deg: f64, seed: u64) -> Vec<Pose6> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    poses
        .iter()
        .step_by(step)
        .map(|p| offset_pose(&mut rng, p, mm, deg))
        .collect()
}

/// A 3,000-pose gear manifold from box rays and its kd-tree (1 mm = 1 deg). Box rays: the
/// MLP test's bound is stated for their manifold. With free-space rays 3000 poses spread
/// over the tilted corners too, and the nearest sample is as far in tilt as the query's
/// own offset (identity and MLP both about 0.26 deg there).
fn small_gear_kd() -> (KdProjection, MetricScale) {
    let poses = sample_with_rays(PartKind::Gear, 0.3, 3000, 1, RayDirections::Region);
    let scale = MetricScale::default();
    (KdProjection::new(poses, scale).unwrap(), scale)
}

/// A network small enough to train in seconds on [`small_gear_kd`].
fn small_mlp() -> MlpConfig {
    MlpConfig {
        hidden_layers: 3,
        width: 64,
        batch_size: 256,
        ..MlpConfig::default()
    }
}

#[test]
fn small_mlp_learns_the_projection_and_round_trips() {
    let (kd, scale) = small_gear_kd();
    let config = MlpConfig {
        epochs: 40,
        learning_rate: 3e-3,
        // The paper's offsets, which the held-out inputs below are drawn with.
        offset_mm: 1.0,
        offset_deg: 1.0,
        // The normals kept and stepped below are the Jacobian's.
        normals: NormalSource::Jacobian,
        ..small_mlp()
    };
    let (mlp, report) =
        MlpProjection::train(config.clone(), &kd, None, &scale, &mut |_, _| {}).unwrap();
    assert!(report.final_loss.is_finite());

    // Held-out inputs: manifold poses with fresh offsets.
    let queries = offset_every(kd.poses(), 5, 1.0, 1.0, 77);
    let exact = kd.project(&queries).unwrap();
    let learned = mlp.project(&queries).unwrap();
    let (identity_t, identity_r) = mae(&queries, &exact);
    let (t, r) = mae(&learned, &exact);
    eprintln!("identity MAE {identity_t:.4} mm {identity_r:.4} deg; MLP MAE {t:.4} mm {r:.4} deg");
    // Stated bound for this small (3000-pose) manifold: at most 0.2 mm / 0.2 deg from
    // the exact nearest neighbour, and clearly better than not projecting at all.
    assert!(t < 0.2 && r < 0.2, "MLP MAE {t} mm, {r} deg");
    assert!(
        t < 0.6 * identity_t && r < 0.8 * identity_r,
        "identity {identity_t} mm {identity_r} deg"
    );

    // A registration's next evaluation keeps every normal while a step is tried; once the
    // step is accepted a normal is kept while the projection stays within
    // NORMAL_REUSE_MM_DEG of where it was taken, and taken afresh after.
    let some = &queries[..30];
    let surface = mlp.project_onto_surface(some).unwrap();
    let again = mlp.project_onto_surface_near(some, &surface).unwrap();
    for (a, s) in again.iter().zip(&surface) {
        assert_eq!(a.normal, s.normal);
        assert_eq!(a.normal_at, s.normal_at);
    }
    let points: Vec<Pose6> = again.iter().map(|a| a.point).collect();
    assert_eq!(points, mlp.project(some).unwrap());
    assert_eq!(mlp.refresh_normals(some, again.clone()).unwrap(), again);
    let moved: Vec<Pose6> = some
        .iter()
        .map(|q| [q[0] + 0.5, q[1], q[2], q[3], q[4], q[5]])
        .collect();
    let tried = mlp.project_onto_surface_near(&moved, &surface).unwrap();
    for ((t, s), point) in tried.iter().zip(&surface).zip(mlp.project(&moved).unwrap()) {
        assert_eq!(t.point, point);
        assert_eq!((t.normal, t.normal_at), (s.normal, s.normal_at));
    }
    let near = mlp.refresh_normals(&moved, tried.clone()).unwrap();
    let mut kept = 0;
    for ((n, s), t) in near.iter().zip(&surface).zip(&tried) {
        assert_eq!(n.point, t.point);
        let from_before: f64 = (0..6).map(|k| (n.point[k] - s.normal_at[k]).abs()).sum();
        if from_before > policies::projection::mlp::NORMAL_REUSE_MM_DEG {
            // Taken afresh here (by a power step or in full: the known-plane test below
            // checks which and that either is the surface's normal).
            assert_eq!(n.normal_at, n.point);
            let length: f64 = n.normal.iter().map(|x| x * x).sum();
            assert!((length - 1.0).abs() < 1e-9, "normal of length^2 {length}");
        } else {
            assert_eq!(n.normal, s.normal);
            kept += 1;
        }
    }
    // 0.5 mm sideways moves most projections (the identity's share of the move).
    assert!(kept < 15, "{kept} of 30 normals kept after a 0.5 mm move");

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mlp.safetensors");
    mlp.save(&path, &Default::default()).unwrap();
    let (loaded, _) = MlpProjection::load(&path).unwrap();
    assert_eq!(loaded.config(), &config);
    assert_eq!(loaded.scale(), scale);
    assert_eq!(
        loaded.project(&queries).unwrap(),
        learned,
        "reloaded weights differ"
    );

    // Seeded initialisation and shuffling: the same config trains the same network, up
    // to the summation order of candle's multi-threaded reductions (not bit-exact).
    let (again, _) = MlpProjection::train(config, &kd, None, &scale, &mut |_, _| {}).unwrap();
    let diff = again
        .project(&queries[..20])
        .unwrap()
        .iter()
        .zip(&learned[..20])
        .flat_map(|(a, b)| (0..6).map(move |k| (a[k] - b[k]).abs()))
        .fold(0.0, f64::max);
    assert!(diff < 1e-4, "retrained network differs by {diff}");
}

#[test]
fn the_exact_ray_radius_is_the_boundarys_distance_in_each_direction() {
    let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).unwrap();
    let exact = ExactProjection::new(&part);
    // Contact poses lie on the boundary: the radius in their direction is their own
    // distance from the aligned pose, and the same from any query along that direction.
    let contacts = sample(PartKind::Gear, 0.3, 200, 4);
    let radii = exact.ray_radii(&contacts);
    let farther: Vec<Pose6> = contacts
        .iter()
        .map(|p| std::array::from_fn(|k| if k == 2 { p[k] } else { 1.7 * p[k] }))
        .collect();
    let farther_radii = exact.ray_radii(&farther);
    for ((p, r), far) in contacts.iter().zip(&radii).zip(&farther_radii) {
        let r = r.expect("a contact pose's ray meets the block");
        let far = far.expect("so does the same ray farther out");
        assert!((r - radial_length(p)).abs() < 2e-3, "{p:?}: radius {r}");
        // Each bisected to the training targets' 1e-4 mm + deg.
        assert!((far - r).abs() < 2e-4, "{p:?}: {far} against {r}");
    }
    // No ray on the axis, and none that meets the block above the mouth.
    assert_eq!(
        exact.ray_radii(&[[0.0, 0.0, -5.0, 0.0, 0.0, 0.0]]),
        vec![None]
    );
    assert_eq!(
        exact.ray_radii(&[[0.2, 0.0, 40.0, 0.0, 0.0, 0.0]]),
        vec![None]
    );
}

#[test]
fn a_ray_radius_network_on_boundary_targets_is_nearer_the_boundary_than_the_papers() {
    // The paper's network learns the nearest of the samples, a step function of the
    // query; the ray-radius network learns the boundary's distance in each direction,
    // a smooth one. Against the exact boundary on held-out queries near it the second
    // must be clearly nearer, and survive a save and load.
    let (kd, scale) = small_gear_kd();
    let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).unwrap();
    let exact = ExactProjection::new(&part);
    let papers = MlpConfig {
        epochs: 20,
        ..small_mlp()
    };
    let radius = MlpConfig {
        targets: MlpTargets::Boundary,
        head: MlpHead::RayRadius,
        ..papers.clone()
    };
    let (papers_mlp, _) = MlpProjection::train(papers, &kd, None, &scale, &mut |_, _| {}).unwrap();
    let (radius_mlp, report) =
        MlpProjection::train(radius.clone(), &kd, Some(&exact), &scale, &mut |_, _| {}).unwrap();
    assert!(report.final_loss.is_finite());
    let queries = offset_every(kd.poses(), 10, 0.3, 0.3, 79);
    let boundary = exact.project(&queries).unwrap();
    let (papers_t, papers_r) = mae(&papers_mlp.project(&queries).unwrap(), &boundary);
    let learned = radius_mlp.project(&queries).unwrap();
    let (radius_t, radius_r) = mae(&learned, &boundary);
    eprintln!(
        "against the boundary: paper's {papers_t:.4} mm {papers_r:.4} deg, \
         ray radius {radius_t:.4} mm {radius_r:.4} deg"
    );
    assert!(
        radius_t < 0.6 * papers_t && radius_r < 0.6 * papers_r,
        "ray radius {radius_t} mm {radius_r} deg against the paper's {papers_t} mm {papers_r} deg"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("radius.safetensors");
    radius_mlp.save(&path, &Default::default()).unwrap();
    let (loaded, _) = MlpProjection::load(&path).unwrap();
    assert_eq!(loaded.config(), &radius);
    assert_eq!(loaded.project(&queries).unwrap(), learned);
    // Boundary targets need the part's geometry.
    assert!(MlpProjection::train(radius, &kd, None, &scale, &mut |_, _| {}).is_err());
}

#[test]
fn the_learned_normal_follows_the_kd_trees_planes_better_than_the_jacobian() {
    // The normal network learns the kd-tree's plane normal at each training input's
    // nearest sample; on held-out queries near the manifold it must be nearer those
    // planes than the projection network's own Jacobian, cost one pass of each network
    // per evaluation, and survive a save and load.
    let (kd, scale) = small_gear_kd();
    let config = MlpConfig {
        epochs: 20,
        normals: NormalSource::Learned,
        normal_width: 32,
        normal_epochs: 30,
        ..small_mlp()
    };
    let (mlp, report) =
        MlpProjection::train(config.clone(), &kd, None, &scale, &mut |_, _| {}).unwrap();
    let normal_loss = report.normal_loss.expect("learned normals trained");
    assert!(
        normal_loss.is_finite() && normal_loss < 1.0,
        "{normal_loss}"
    );
    let queries = offset_every(kd.poses(), 10, 0.05, 0.05, 78);
    let planes = kd.project_onto_surface(&queries).unwrap();
    let rows = mlp.rows_evaluated();
    let surface = mlp.project_onto_surface(&queries).unwrap();
    assert_eq!(
        mlp.rows_evaluated() - rows,
        queries.len(),
        "one projection pass"
    );
    let points: Vec<Pose6> = surface.iter().map(|s| s.point).collect();
    let jacobian = policies::projection::normals_by_differences(
        |batch| mlp.project(batch),
        &queries,
        &points,
        &scale,
    )
    .unwrap();
    let angle = |a: &[f64; 6], b: &[f64; 6]| -> f64 {
        let cos: f64 = (0..6).map(|k| a[k] * b[k]).sum();
        cos.abs().min(1.0).acos().to_degrees()
    };
    let median = |mut v: Vec<f64>| -> f64 {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let learned = median(
        planes
            .iter()
            .zip(&surface)
            .map(|(p, s)| angle(&p.normal, &s.normal))
            .collect(),
    );
    let differentiated = median(
        planes
            .iter()
            .zip(&jacobian)
            .map(|(p, j)| angle(&p.normal, j))
            .collect(),
    );
    eprintln!(
        "median angle to the planes: learned {learned:.1} deg, Jacobian {differentiated:.1} deg"
    );
    // On this small manifold the planes themselves are noisy (24 neighbours among 3,000
    // samples), and a random direction in 6-D lies a median 72 deg from any: the learned
    // normal must beat the Jacobian clearly, and chance by a margin.
    assert!(
        learned < 0.85 * differentiated,
        "learned {learned} deg, Jacobian {differentiated} deg"
    );
    assert!(learned < 65.0, "learned {learned} deg");
    // A later evaluation asks again: nothing kept, one pass.
    let again = mlp.project_onto_surface_near(&queries, &surface).unwrap();
    assert_eq!(again, surface);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mlp.safetensors");
    mlp.save(&path, &Default::default()).unwrap();
    let (loaded, _) = MlpProjection::load(&path).unwrap();
    assert_eq!(loaded.config(), &config);
    assert_eq!(loaded.project_onto_surface(&queries).unwrap(), surface);
}

/// A one-hidden-layer ReLU network that moves a query the share `gain` of the way to its
/// nearest point, in the metric `scale`, on the hyperplane `n_s . S q = c` (`n_s` a unit
/// vector of the scaled metric): `p = q - gain S^-1 n_s (n_s . S q - c)`, from two hidden
/// units `relu(+-(a . q - c))` with `a = S n_s`; with `gain` 1 the exact nearest-point
/// projection. Written as the file format `MlpProjection::load` reads.
fn plane_projection_file(
    path: &std::path::Path,
    n_s: [f64; 6],
    c: f64,
    scale: MetricScale,
    gain: f64,
) -> MlpProjection {
    use policies::store::{self as tensors, TensorData};
    let s = scale.0;
    let a: Vec<f32> = (0..6).map(|k| (s[k] * n_s[k]) as f32).collect();
    let b: Vec<f32> = (0..6).map(|k| (gain * n_s[k] / s[k]) as f32).collect();
    let config = MlpConfig {
        hidden_layers: 1,
        width: 2,
        normals: NormalSource::Jacobian,
        ..MlpConfig::default()
    };
    let f32s = |shape: Vec<usize>, data: Vec<f32>| tensors::Tensor {
        shape,
        data: TensorData::F32(data),
    };
    let f64s = |data: [f64; 6]| tensors::Tensor {
        shape: vec![6],
        data: TensorData::F64(data.to_vec()),
    };
    let w1: Vec<f32> = a.iter().copied().chain(a.iter().map(|x| -x)).collect();
    let w2: Vec<f32> = b.iter().flat_map(|&bk| [-bk, bk]).collect();
    let mut all = std::collections::BTreeMap::new();
    all.insert("layer0.weight".to_owned(), f32s(vec![2, 6], w1));
    all.insert(
        "layer0.bias".to_owned(),
        f32s(vec![2], vec![-c as f32, c as f32]),
    );
    all.insert("layer1.weight".to_owned(), f32s(vec![6, 2], w2));
    all.insert("layer1.bias".to_owned(), f32s(vec![6], vec![0.0; 6]));
    all.insert("norm.mean".to_owned(), f64s([0.0; 6]));
    all.insert("norm.std".to_owned(), f64s([1.0; 6]));
    all.insert("metric.scale".to_owned(), f64s(s));
    let metadata = std::collections::BTreeMap::from([(
        "config".to_owned(),
        serde_json::to_string(&config).unwrap(),
    )]);
    tensors::write(path, &all, &metadata).unwrap();
    MlpProjection::load(path).unwrap().0
}

#[test]
fn the_mlp_normal_is_the_planes_by_one_power_step_from_a_kept_normal_or_in_full() {
    // A metric that weighs degrees twice: the normal in pose coordinates is S n_s, not n_s.
    let scale = MetricScale([1.0, 1.0, 1.0, 2.0, 2.0, 2.0]);
    let raw = [0.6, -0.2, 0.1, 0.5, 0.3, -0.4];
    let norm = raw.iter().map(|x: &f64| x * x).sum::<f64>().sqrt();
    let n_s: [f64; 6] = raw.map(|x| x / norm);
    let dir = tempfile::tempdir().unwrap();
    let mlp = plane_projection_file(&dir.path().join("plane.safetensors"), n_s, 0.3, scale, 1.0);
    let pose_normal = {
        let v: Vec<f64> = (0..6).map(|k| scale.0[k] * n_s[k]).collect();
        let length = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        std::array::from_fn::<f64, 6, _>(|k| v[k] / length)
    };
    let parallel = |n: &[f64; 6]| (0..6).map(|k| n[k] * pose_normal[k]).sum::<f64>().abs();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let queries: Vec<Pose6> = (0..20)
        .map(|_| std::array::from_fn(|_| rng.random_range(-2.0..2.0)))
        .collect();

    // In full: one pass for the points, six for the normals.
    let before = mlp.rows_evaluated();
    let full = mlp.project_onto_surface(&queries).unwrap();
    assert_eq!(mlp.rows_evaluated() - before, 7 * queries.len());
    for (q, s) in queries.iter().zip(&full) {
        let on_plane: f64 = (0..6)
            .map(|k| n_s[k] * scale.0[k] * s.point[k])
            .sum::<f64>()
            - 0.3;
        assert!(
            on_plane.abs() < 1e-5,
            "{q:?} projected {on_plane} off the plane"
        );
        assert!(parallel(&s.normal) > 1.0 - 1e-6, "normal {:?}", s.normal);
    }

    // A previous evaluation elsewhere whose normal is the plane's turned by `turn` in the
    // scaled metric (towards a tangent direction t).
    let tangent = {
        let e = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        let along: f64 = (0..6).map(|k| e[k] * n_s[k]).sum();
        let t: Vec<f64> = (0..6).map(|k| e[k] - along * n_s[k]).collect();
        let length = t.iter().map(|x| x * x).sum::<f64>().sqrt();
        std::array::from_fn::<f64, 6, _>(|k| t[k] / length)
    };
    let previous_turned = |turn_deg: f64| -> Vec<policies::projection::SurfacePoint> {
        let (sin, cos) = turn_deg.to_radians().sin_cos();
        let scaled: [f64; 6] = std::array::from_fn(|k| cos * n_s[k] + sin * tangent[k]);
        let v: [f64; 6] = std::array::from_fn(|k| scale.0[k] * scaled[k]);
        let length = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        full.iter()
            .map(|s| policies::projection::SurfacePoint {
                point: s.point,
                normal: v.map(|x| x / length),
                normal_at: [9.0; 6],
                search: None,
            })
            .collect()
    };
    // A tried step keeps the previous normals as they are, one pass per query; the
    // normals are brought up to date once it is accepted.
    let tried = |previous: &[policies::projection::SurfacePoint]| {
        let before = mlp.rows_evaluated();
        let near = mlp.project_onto_surface_near(&queries, previous).unwrap();
        assert_eq!(mlp.rows_evaluated() - before, queries.len());
        for (n, p) in near.iter().zip(previous) {
            assert_eq!((n.normal, n.normal_at), (p.normal, p.normal_at));
        }
        near
    };
    // 40 deg off (cosine 0.77): one power step, one more pass per query, and the plane's
    // normal again.
    let before = mlp.rows_evaluated();
    let stepped = mlp
        .refresh_normals(&queries, tried(&previous_turned(40.0)))
        .unwrap();
    assert_eq!(mlp.rows_evaluated() - before, 2 * queries.len());
    for (s, f) in stepped.iter().zip(&full) {
        assert!(
            parallel(&s.normal) > 1.0 - 1e-6,
            "stepped normal {:?}",
            s.normal
        );
        assert_eq!(s.normal_at, s.point);
        assert_eq!(s.point, f.point);
    }
    // 80 deg off (cosine 0.17, below POWER_STEP_MIN_COSINE): the step is no guide and
    // the normal is differentiated in full.
    assert!(80f64.to_radians().cos() < policies::projection::mlp::POWER_STEP_MIN_COSINE);
    let before = mlp.rows_evaluated();
    let redone = mlp
        .refresh_normals(&queries, tried(&previous_turned(80.0)))
        .unwrap();
    assert_eq!(mlp.rows_evaluated() - before, 8 * queries.len());
    for s in &redone {
        assert!(
            parallel(&s.normal) > 1.0 - 1e-6,
            "redone normal {:?}",
            s.normal
        );
    }
    // Where the projection has not moved from where the normal was taken: kept as it
    // is (even a wrong one), one pass per query.
    let mut here = previous_turned(80.0);
    for s in &mut here {
        s.normal_at = s.point;
    }
    let before = mlp.rows_evaluated();
    let kept = mlp.refresh_normals(&queries, tried(&here)).unwrap();
    assert_eq!(mlp.rows_evaluated() - before, queries.len());
    for (k, h) in kept.iter().zip(&here) {
        assert_eq!(k.normal, h.normal);
    }

    // A first evaluation: off the plane the direction from the projection to the query is
    // the normal, so one power step from it (two passes per query) gives the plane's; on
    // the plane (the origin, on the plane through it, where the network's correction is
    // zero to the bit) there is no direction, and the normal is differentiated in full.
    let before = mlp.rows_evaluated();
    let first = mlp.project_onto_surface_near(&queries, &[]).unwrap();
    assert_eq!(mlp.rows_evaluated() - before, 2 * queries.len());
    for (s, f) in first.iter().zip(&full) {
        assert!(
            parallel(&s.normal) > 1.0 - 1e-6,
            "first normal {:?}",
            s.normal
        );
        assert_eq!((s.point, s.normal_at), (f.point, f.point));
    }
    let through_origin =
        plane_projection_file(&dir.path().join("origin.safetensors"), n_s, 0.0, scale, 1.0);
    let origin = [[0.0; 6]];
    let before = through_origin.rows_evaluated();
    let first = through_origin
        .project_onto_surface_near(&origin, &[])
        .unwrap();
    assert_eq!(through_origin.rows_evaluated() - before, 8);
    assert_eq!(first[0].point, [0.0; 6]);
    assert!(
        parallel(&first[0].normal) > 1.0 - 1e-6,
        "{:?}",
        first[0].normal
    );

    // A network that moves queries only half way to the plane (`I - J` is half the
    // projector onto the normal, as a trained network's shrinks it): the step from a normal
    // 40 deg off is half as long, but its direction is the plane's normal, and it is taken.
    let half = plane_projection_file(&dir.path().join("half.safetensors"), n_s, 0.3, scale, 0.5);
    let half_full = half.project_onto_surface(&queries).unwrap();
    for s in &half_full {
        assert!(
            parallel(&s.normal) > 1.0 - 1e-6,
            "half-way normal {:?}",
            s.normal
        );
    }
    let turned = previous_turned(40.0);
    let half_tried = half.project_onto_surface_near(&queries, &turned).unwrap();
    let before = half.rows_evaluated();
    let half_stepped = half.refresh_normals(&queries, half_tried).unwrap();
    assert_eq!(
        half.rows_evaluated() - before,
        queries.len(),
        "one power step each"
    );
    for s in &half_stepped {
        assert!(
            parallel(&s.normal) > 1.0 - 1e-6,
            "half-way stepped {:?}",
            s.normal
        );
    }

    // A file from before the metric was stored is refused, naming what is missing.
    let (mut all, metadata) = policies::store::read(&dir.path().join("plane.safetensors")).unwrap();
    all.remove("metric.scale");
    let old = dir.path().join("old.safetensors");
    policies::store::write(&old, &all, &metadata).unwrap();
    let refused = MlpProjection::load(&old).unwrap_err().to_string();
    assert!(refused.contains("metric.scale"), "{refused}");
}

#[test]
fn manifold_file_round_trips_with_metadata() {
    let poses = sample(PartKind::Cross, 0.1, 100, 2);
    let spec = PartSpec::builtin(PartKind::Cross, 0.1);
    let manifold = Manifold {
        meta: ManifoldMeta {
            part: "cross".into(),
            part_hash: store::fingerprint(&spec).unwrap(),
            clearance_mm: 0.1,
            sampler: "geometric".into(),
            seed: u64::MAX - 3,
            count: poses.len(),
        },
        poses,
    };
    let dir = tempfile::tempdir().unwrap();
    let path = store::cache_path(dir.path(), &spec, &ManifoldSpec::default()).unwrap();
    store::save(&path, &manifold).unwrap();
    assert_eq!(store::load(&path).unwrap(), manifold);
    // The same content gives the same bytes (sorted header, no wall time in it).
    let first = std::fs::read(&path).unwrap();
    store::save(&path, &manifold).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), first);
    // Nothing but the entry is left behind (no temporary file).
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    // A flipped byte in the data is caught by the content hash ...
    let mut flipped = first.clone();
    let last = flipped.len() - 3;
    flipped[last] ^= 0x10;
    std::fs::write(&path, &flipped).unwrap();
    let err = store::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("corrupt") && err.contains("content hash"),
        "{err}"
    );
    // ... and a truncated file does not read at all.
    std::fs::write(&path, &first[..first.len() / 2]).unwrap();
    assert!(store::load(&path).is_err());
    // Another spec, another cache entry.
    let other = ManifoldSpec {
        seed: 1,
        ..ManifoldSpec::default()
    };
    assert_ne!(store::cache_path(dir.path(), &spec, &other).unwrap(), path);
}

#[test]
fn the_manifold_covers_the_tilted_corners_of_the_boundary() {
    // A collection that swings the peg against both walls observes it tilted to the
    // limit, the tip pressed the other way: contact poses with a large alpha or beta and
    // an x or y near the clearance. Rays drawn uniform in the region's box (5 mm against
    // 8 deg) met the translation wall at a fraction of a degree, and these corners held
    // few samples. Exact contact poses there, found independently of the sampler, must
    // have a sample nearby with rays drawn in proportion to the free space (with 20,000
    // samples the mean distance to the nearest was 1.10 mm + deg from the region's box,
    // 0.50 in proportion to the free space).
    let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).unwrap();
    let sampler = GeometricSampler::new(&part).unwrap();
    let exact = policies::projection::exact::ExactProjection::new(&part);
    let kd_with = |rays: RayDirections| {
        let spec = ManifoldSpec {
            count: 20_000,
            seed: 3,
            rays,
            ..ManifoldSpec::default()
        };
        let poses = GeometricSampler::new(&part)
            .unwrap()
            .sample(&spec, &mut |_| {})
            .unwrap();
        KdProjection::new(poses, MetricScale::default()).unwrap()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut corners = Vec::new();
    while corners.len() < 200 {
        let z = rng.random_range(-10.0..-6.0);
        // Mostly tilt (up to 8 deg per axis), a little translation (up to 0.3 mm).
        let direction = [
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-8.0..8.0),
            rng.random_range(-8.0..8.0),
            rng.random_range(-0.5..0.5),
        ];
        let q: Pose6 = [
            direction[0],
            direction[1],
            z,
            direction[2],
            direction[3],
            direction[4],
        ];
        if !sampler.collides(&q) {
            continue; // free to the end of the ray
        }
        // Where the ray from the aligned pose through `q` meets the block.
        let pose = exact.project(&[q]).unwrap()[0];
        if pose[3].abs().max(pose[4].abs()) > 2.0 {
            corners.push(pose);
        }
    }
    let distance = |a: &Pose6, b: &Pose6| (0..6).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    let mean_distance = |rays: RayDirections| {
        let nearest = kd_with(rays).project(&corners).unwrap();
        corners
            .iter()
            .zip(&nearest)
            .map(|(a, b)| distance(a, b))
            .sum::<f64>()
            / corners.len() as f64
    };
    let (region, free_space) = (
        mean_distance(RayDirections::Region),
        mean_distance(RayDirections::FreeSpace),
    );
    eprintln!(
        "200 tilted-corner contact poses, mean distance to the nearest sample: rays from the region's box {region:.3}, in proportion to the free space {free_space:.3}"
    );
    assert!(
        free_space < 0.7,
        "tilted corners are sparsely sampled: {free_space:.3} (mm + deg)"
    );
    assert!(
        region > 1.5 * free_space,
        "{region:.3} against {free_space:.3}"
    );
}

#[test]
fn the_exact_projection_keeps_contact_poses_and_points_its_normal_outward() {
    // Every geometric sample is on the boundary, so the exact projection leaves it where
    // it is, and a pose pushed further along its ray (into the block) comes back to it.
    // The normal points out of the free space: along the ray, not against it.
    for (kind, clearance) in BUILTIN_PARTS {
        let part = Part::build(&PartSpec::builtin(kind, clearance)).unwrap();
        let exact = policies::projection::exact::ExactProjection::new(&part);
        let samples = sample(kind, clearance, 50, 8);
        let pushed: Vec<Pose6> = samples
            .iter()
            .map(|p| std::array::from_fn(|k| if k == 2 { p[2] } else { p[k] * 1.02 }))
            .collect();
        let surface = exact.project_onto_surface(&pushed).unwrap();
        for ((p, s), q) in samples.iter().zip(&surface).zip(&pushed) {
            let off = (0..6)
                .map(|k| (s.point[k] - p[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(off < 1e-4, "{kind:?}: {p:?} projected to {:?}", s.point);
            let outward: f64 = (0..6).map(|k| s.normal[k] * (q[k] - p[k])).sum();
            let norm: f64 = s.normal.iter().map(|n| n * n).sum::<f64>().sqrt();
            assert!(
                (norm - 1.0).abs() < 1e-9 && outward > 0.0,
                "{kind:?}: normal {:?}",
                s.normal
            );
        }
        assert_eq!(exact.project(&samples).unwrap().len(), samples.len());
    }
}

#[test]
fn the_kd_tree_surface_is_the_plane_through_its_nearest_samples() {
    // Samples on the hyperplane x + alpha = 1 (mm + deg): a query off it projects onto
    // the plane, not onto a sample, with the plane's normal (either sign).
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let poses: Vec<Pose6> = (0..4000)
        .map(|_| {
            let x = rng.random_range(-2.0..2.0);
            [
                x,
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                1.0 - x,
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
            ]
        })
        .collect();
    let kd = KdProjection::new(poses, MetricScale::default()).unwrap();
    let query: Pose6 = [0.3, 0.1, -0.2, 0.9, 0.0, 0.4]; // x + alpha = 1.2
    let s = kd.project_onto_surface(&[query]).unwrap()[0];
    let on_plane = s.point[0] + s.point[3];
    assert!((on_plane - 1.0).abs() < 1e-6, "{:?}", s.point);
    // The foot of the perpendicular: 0.1 back along the normal in x and alpha.
    assert!(
        (s.point[0] - 0.2).abs() < 1e-6 && (s.point[3] - 0.8).abs() < 1e-6,
        "{:?}",
        s.point
    );
    let expected = 1.0 / 2f64.sqrt();
    assert!(
        (s.normal[0].abs() - expected).abs() < 1e-6 && (s.normal[3] - s.normal[0]).abs() < 1e-6,
        "{:?}",
        s.normal
    );
    // The nearest sample itself is somewhere else on the plane.
    assert!(kd.nearest(&query) != s.point);
}

#[test]
fn the_kd_tree_fits_each_samples_plane_once_and_answers_the_same_in_any_order() {
    // The planes are cached per sample: a query's surface point may not depend on which
    // queries came before it (a worker's registrations share one projection).
    let poses = sample_with_rays(PartKind::Gear, 0.3, 3000, 1, RayDirections::Region);
    let queries = offset_every(&poses, 30, 0.3, 0.3, 5);
    let first = KdProjection::new(poses.clone(), MetricScale::default()).unwrap();
    let forward = first.project_onto_surface(&queries).unwrap();
    let again = first.project_onto_surface(&queries).unwrap();
    assert_eq!(forward, again);
    let second = KdProjection::new(poses, MetricScale::default()).unwrap();
    let mut reversed = queries.clone();
    reversed.reverse();
    let mut backward = second.project_onto_surface(&reversed).unwrap();
    backward.reverse();
    assert_eq!(forward, backward);
    // Each point lies on a plane through samples near it: within the offset of the query.
    for (s, q) in forward.iter().zip(&queries) {
        let norm: f64 = s.normal.iter().map(|n| n * n).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-9, "{:?}", s.normal);
        let moved: f64 = (0..6)
            .map(|k| (s.point[k] - q[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(moved < 1.0, "{moved}");
    }
}

#[test]
fn the_kd_tree_finds_a_nearby_querys_surface_among_the_kept_samples_exactly() {
    // A registration's next evaluation looks for each nearest sample among the samples
    // kept from the last search (point-to-plane's surface points and the mean's nearest
    // samples), then within the distance of the nearest of them: the answer must be the
    // tree's to the bit at every distance, the kept samples must serve most queries that
    // moved little, and a query that moved far must be searched afresh.
    let poses = sample_with_rays(PartKind::Cross, 0.1, 6000, 3, RayDirections::Region);
    // The same stream moves the queries below.
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let queries: Vec<Pose6> = poses
        .iter()
        .step_by(40)
        .map(|p| offset_pose(&mut rng, p, 0.05, 0.05))
        .collect();
    let kd = KdProjection::new(poses, MetricScale([1.0, 1.0, 1.0, 0.5, 0.5, 2.0])).unwrap();
    let scaled = |q: &Pose6| -> Pose6 { kd.scale().apply(q) };
    // The first evaluation has nothing before it and keeps its nearest sample alone (every
    // other sample is at least as far); the second keeps what it searched.
    let first = kd.project_onto_surface_near(&queries, &[]).unwrap();
    let first_nearest = kd.project_near(&queries, &[]).unwrap();
    for ((s, n), q) in first.iter().zip(&first_nearest).zip(&queries) {
        let nearest = kd.nearest(q);
        assert_eq!(n.point, nearest);
        for alone in [s.search, n.search].map(|search| search.expect("the nearest kept")) {
            assert_eq!(alone.from, scaled(q));
            assert!(
                alone
                    .candidates
                    .iter()
                    .all(|&c| kd.poses()[c as usize] == nearest)
            );
            let distance = kd.scale().distance(q, &nearest);
            assert!((alone.radius - distance).abs() < 1e-12 * (1.0 + distance));
        }
    }
    let searched = kd.project_onto_surface_near(&queries, &first).unwrap();
    assert_eq!(searched, {
        let mut plain = kd.project_onto_surface(&queries).unwrap();
        for (p, s) in plain.iter_mut().zip(&searched) {
            p.search = s.search;
        }
        plain
    });
    let previous_nearest = kd.project_near(&queries, &first_nearest).unwrap();
    for (n, q) in previous_nearest.iter().zip(&queries) {
        assert_eq!(n.point, kd.nearest(q));
        assert_eq!(n.search.expect("kept").from, scaled(q));
    }
    for (s, q) in searched.iter().zip(&queries) {
        let kept = s.search.expect("a search near the last keeps its samples");
        assert_eq!(kept.from, scaled(q));
        assert!(kd.poses().contains(&kd.nearest(q)));
    }
    // The eight samples nearest to each query by brute force, kept as a search would:
    // the shortcut's own case, a query that moved less than the kept radius allows.
    let wide: Vec<SampleSearch> = queries
        .iter()
        .map(|q| {
            let mut by_distance: Vec<(u32, f64)> = (0..kd.len() as u32)
                .map(|i| (i, kd.scale().distance(q, &kd.poses()[i as usize])))
                .collect();
            by_distance.sort_by(|a, b| a.1.total_cmp(&b.1));
            SampleSearch {
                from: scaled(q),
                candidates: std::array::from_fn(|i| by_distance[i].0),
                radius: by_distance[SEARCH_CANDIDATES - 1].1,
            }
        })
        .collect();
    let with_wide = |previous: &[SurfacePoint]| -> Vec<SurfacePoint> {
        previous
            .iter()
            .zip(&wide)
            .map(|(s, w)| SurfacePoint {
                search: Some(*w),
                ..*s
            })
            .collect()
    };
    let wide_surface = with_wide(&searched);
    let wide_nearest: Vec<Projected> = previous_nearest
        .iter()
        .zip(&wide)
        .map(|(n, w)| Projected {
            search: Some(*w),
            ..*n
        })
        .collect();
    for (step, least_kept, most_kept) in [(1e-4, 0.99, 1.0), (0.05, 0.0, 1.0), (3.0, 0.0, 0.0)] {
        let moved: Vec<Pose6> = queries
            .iter()
            .map(|q| std::array::from_fn(|k| q[k] + step * rng.random_range(-1.0..1.0)))
            .collect();
        let plain = kd.project_onto_surface(&moved).unwrap();
        // From the projection's own searches and from the wide ones: the tree's answer
        // either way; what is not kept is searched afresh from the query.
        for (previous, wide) in [(&searched, false), (&wide_surface, true)] {
            let near = kd.project_onto_surface_near(&moved, previous).unwrap();
            let mut kept = 0;
            for (((n, p), before), q) in near.iter().zip(&plain).zip(previous).zip(&moved) {
                assert_eq!((n.point, n.normal), (p.point, p.normal), "moved {step}");
                let search = n.search.expect("kept or searched afresh");
                if search == before.search.expect("searched") {
                    kept += 1;
                } else {
                    assert_eq!(search.from, scaled(q), "a fresh search is from the query");
                }
            }
            let share = f64::from(kept) / moved.len() as f64;
            let expected = if wide {
                least_kept..=most_kept
            } else {
                0.0..=most_kept
            };
            assert!(
                expected.contains(&share),
                "moved {step}: {share} of the searches kept (wide: {wide})"
            );
        }
        // The mean's projections keep theirs the same way.
        for (previous, wide) in [(&previous_nearest, false), (&wide_nearest, true)] {
            let nearest = kd.project_near(&moved, previous).unwrap();
            let mut kept = 0;
            for ((n, before), q) in nearest.iter().zip(previous).zip(&moved) {
                assert_eq!(n.point, kd.nearest(q), "moved {step}");
                if n.search == before.search {
                    kept += 1;
                }
            }
            let share = f64::from(kept) / moved.len() as f64;
            let expected = if wide {
                least_kept..=most_kept
            } else {
                0.0..=most_kept
            };
            assert!(
                expected.contains(&share),
                "moved {step}: {share} of the mean's searches kept (wide: {wide})"
            );
        }
    }
}

#[test]
fn a_ray_that_meets_nothing_leaves_the_query_where_it_is_with_no_normal() {
    // 20 mm above the mouth the peg touches nothing along any small offset: the exact
    // projection has no boundary to offer, and a zero normal keeps the query out of the
    // registration's sums.
    let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).unwrap();
    let exact = policies::projection::exact::ExactProjection::new(&part);
    let above: Pose6 = [0.2, -0.1, 20.0, 1.0, 0.5, 0.0];
    let s = exact.project_onto_surface(&[above]).unwrap()[0];
    assert_eq!(s.point, above);
    assert_eq!(s.normal, [0.0; 6]);
}
