//! Algorithm 1 on synthetic data: observations drawn from a known manifold, moved by a
//! known hole error, registered back.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Isometry3;
use policies::manifold::geometric::GeometricSampler;
use policies::manifold::{ManifoldSpec, Pose6, Sampler};
use policies::part::{Part, PartKind, PartSpec};
use policies::pose::PoseVec;
use policies::projection::kdtree::KdProjection;
use policies::projection::{MetricScale, Projection, ProjectionError, SurfacePoint};
use policies::registration::{Composition, RegistrationParams, Solver, register};

/// The defaults with the paper's solver (the SE(3) mean of the misalignments), which
/// these tests are about unless they say otherwise.
fn mean_solver() -> RegistrationParams {
    RegistrationParams {
        solver: Solver::Mean,
        ..Default::default()
    }
}

fn gear_manifold(count: usize) -> Vec<Pose6> {
    let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).unwrap();
    let spec = ManifoldSpec {
        count,
        seed: 4,
        ..ManifoldSpec::default()
    };
    GeometricSampler::new(&part)
        .unwrap()
        .sample(&spec, &mut |_| {})
        .unwrap()
}

/// (translation error mm, rotation error deg) of `estimate` against `truth`.
fn error(estimate: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let e = truth.inverse() * estimate;
    (
        e.translation.vector.norm() * 1e3,
        e.rotation.angle().to_degrees(),
    )
}

struct Case {
    truth: Isometry3<f64>,
    initial: Isometry3<f64>,
    observations: Vec<Isometry3<f64>>,
}

fn case(manifold: &[Pose6], hole_error: PoseVec) -> Case {
    let truth = Isometry3::translation(0.55, 0.02, 0.10)
        * PoseVec([0.0, 0.0, 0.0, 1.0, -2.0, 3.0]).to_isometry();
    // Contact poses on the manifold, seen from the base frame through the true hole.
    let observations = manifold
        .iter()
        .step_by(manifold.len() / 100)
        .take(100)
        .map(|p| truth * PoseVec(*p).to_isometry())
        .collect();
    Case {
        truth,
        initial: truth * hole_error.to_isometry(),
        observations,
    }
}

/// Hole errors of about 0.6-0.7 mm and 0.9-1 deg, in different directions.
const HOLE_ERRORS: [PoseVec; 2] = [
    PoseVec([0.6, -0.4, 0.0, 0.5, -0.3, 0.8]),
    PoseVec([-0.3, 0.5, 0.0, -0.6, 0.4, -0.5]),
];

#[test]
fn consistent_composition_recovers_the_hole_and_the_paper_form_does_not() {
    let manifold = gear_manifold(20_000);
    let kd = KdProjection::new(manifold.clone(), MetricScale::default()).unwrap();
    for hole_error in HOLE_ERRORS {
        let c = case(&manifold, hole_error);
        let initial = error(&c.initial, &c.truth);
        // The registration with `composition`, stopped by the defaults or (0) run to the end;
        // with the history's length checked, and its error from the truth.
        let run = |composition, convergence_mm_deg| {
            let params = RegistrationParams {
                composition,
                convergence_mm_deg,
                ..mean_solver()
            };
            let r = register(&c.observations, &c.initial, &kd, &params).unwrap();
            assert_eq!(r.history.len(), r.iterations);
            (r.iterations, error(&r.estimate, &c.truth))
        };
        let stop = mean_solver().convergence_mm_deg;
        let (iterations, (t, rot)) = run(Composition::Consistent, stop);
        eprintln!(
            "{hole_error:?}: initial {initial:?}, consistent -> {t:.4} mm {rot:.4} deg in {iterations} iterations"
        );
        assert!(t < 0.05 && rot < 0.05, "consistent: {t} mm, {rot} deg");

        // Run to the end, the paper's form as written moves away; with the residual stop
        // it ends at its best fit, which still is not the hole.
        let (_, (t, rot)) = run(Composition::Paper, 0.0);
        eprintln!("  paper's q^-1 m -> {t:.4} mm {rot:.4} deg");
        assert!(
            t > initial.0 || rot > initial.1,
            "the paper's form as written should move away"
        );
        let (_, (t, rot)) = run(Composition::Paper, stop);
        assert!(
            t > 0.05 || rot > 0.05,
            "the paper's form should not recover the hole: {t} mm, {rot} deg from {initial:?}"
        );
    }
}

#[test]
fn zero_error_stays_put() {
    let manifold = gear_manifold(5_000);
    let kd = KdProjection::new(manifold.clone(), MetricScale::default()).unwrap();
    let c = case(&manifold, PoseVec([0.0; 6]));
    let r = register(&c.observations, &c.initial, &kd, &mean_solver()).unwrap();
    let (t, rot) = error(&r.estimate, &c.truth);
    assert!(t < 1e-9 && rot < 1e-9, "{t} {rot}");
    // Still from the first iteration: it stops after the window's worth.
    assert_eq!(
        r.iterations,
        mean_solver().convergence_window,
        "converged at once"
    );
}

#[test]
fn long_runs_keep_the_estimate_a_rigid_motion() {
    // Rounding puts a composed rotation 1e-16 off unit length; unless renormalised, the
    // next iteration's `estimate^-1 a` doubles that, and by 60 iterations the estimate
    // was NaN (seen in a 400-iteration run).
    let manifold = gear_manifold(5_000);
    let kd = KdProjection::new(manifold.clone(), MetricScale::default()).unwrap();
    let c = case(&manifold, PoseVec([0.6, -0.4, 0.0, 0.5, -0.3, 0.8]));
    let params = RegistrationParams {
        iterations: 300,
        convergence_mm_deg: 0.0,
        ..mean_solver()
    };
    let r = register(&c.observations, &c.initial, &kd, &params).unwrap();
    assert_eq!(r.iterations, 300);
    for estimate in &r.history {
        let norm = estimate.rotation.quaternion().norm();
        assert!((norm - 1.0).abs() < 1e-12, "rotation norm {norm}");
    }
    let (t, rot) = error(&r.estimate, &c.truth);
    assert!(t < 0.05 && rot < 0.05, "{t} mm, {rot} deg");
}

#[test]
fn tilt_needs_observations_from_both_sides_of_the_tilt_range() {
    // Why the collection's stage 2 moves about the measured pose (docs/manifold.md): deep
    // in the hole every simulated gear observation sat in one corner (x < 0, beta > 0,
    // alpha < 0). Exact manifold poses from that corner alone leave about a degree of
    // tilt error; poses from all sides recover the hole.
    let manifold = gear_manifold(40_000);
    let kd = KdProjection::new(manifold.clone(), MetricScale::default()).unwrap();
    let truth = Isometry3::translation(0.55, 0.0, 0.10)
        * PoseVec([1.0, -1.0, 0.0, 3.0, -3.0, 2.0]).to_isometry();
    let initial = Isometry3::translation(0.55, 0.0, 0.10);
    let register_from = |keep: &dyn Fn(&Pose6) -> bool| {
        let chosen: Vec<&Pose6> = manifold.iter().filter(|p| keep(p)).collect();
        assert!(chosen.len() >= 100, "{} poses", chosen.len());
        let observations: Vec<Isometry3<f64>> = chosen
            .iter()
            .step_by(chosen.len() / 100)
            .take(100)
            .map(|p| truth * PoseVec(**p).to_isometry())
            .collect();
        let r = register(&observations, &initial, &kd, &mean_solver()).unwrap();
        PoseVec::from_isometry(&(truth.inverse() * r.estimate)).0
    };
    let all_sides =
        register_from(&|p| p[2] < -3.0 && p[3].abs() < 4.0 && p[4].abs() < 4.0 && p[5].abs() < 2.0);
    let one_corner = register_from(&|p| {
        p[2] < -3.0 && p[0] < 0.0 && p[3] < 0.0 && p[4] > 0.5 && p[5].abs() < 2.0
    });
    eprintln!("all sides {all_sides:?}\none corner {one_corner:?}");
    let tilt = |e: &Pose6| e[3].abs().max(e[4].abs());
    assert!(tilt(&all_sides) < 0.05, "{all_sides:?}");
    assert!(tilt(&one_corner) > 0.3, "{one_corner:?}");
    // x and y stay pinned either way: the walls fix the tip's position.
    assert!(
        one_corner[0].abs() < 0.15 && one_corner[1].abs() < 0.15,
        "{one_corner:?}"
    );
}

#[test]
fn convergence_stop_stops_early_where_more_iterations_change_nothing() {
    let manifold = gear_manifold(20_000);
    let kd = KdProjection::new(manifold.clone(), MetricScale::default()).unwrap();
    for hole_error in HOLE_ERRORS {
        let c = case(&manifold, hole_error);
        let stopped = register(&c.observations, &c.initial, &kd, &mean_solver()).unwrap();
        let all = RegistrationParams {
            convergence_mm_deg: 0.0,
            ..mean_solver()
        };
        let full = register(&c.observations, &c.initial, &kd, &all).unwrap();
        assert_eq!(full.iterations, 50);
        assert!(
            stopped.iterations < 25,
            "{hole_error:?}: ran {} iterations",
            stopped.iterations
        );
        let (t, rot) = error(&stopped.estimate, &full.estimate);
        assert!(
            t < 1e-3 && rot < 1e-3,
            "{hole_error:?}: {t} mm, {rot} deg from 50 iterations"
        );
    }
}

/// A smooth projection that creeps: it moves each query only `rate` of the way to its
/// nearest manifold pose, so Algorithm 1 keeps the same fixed point and approaches it
/// by `1 - rate` per iteration, as it does with the MLP.
struct Creeping<'a> {
    kd: &'a KdProjection,
    rate: f64,
}

impl Projection for Creeping<'_> {
    fn project(&self, queries: &[Pose6]) -> Result<Vec<Pose6>, ProjectionError> {
        Ok(queries
            .iter()
            .map(|q| {
                let m = self.kd.nearest(q);
                std::array::from_fn(|k| q[k] + self.rate * (m[k] - q[k]))
            })
            .collect())
    }

    fn name(&self) -> &'static str {
        "creeping"
    }
}

/// The nearest manifold pose moved by an offset that grows with every call: a projection
/// whose bias the estimate follows, so its fit keeps getting worse, as the MLP's does when
/// Algorithm 1 creeps along its biased surface.
struct Drifting<'a> {
    kd: &'a KdProjection,
    drift_per_call: Pose6,
    calls: std::cell::Cell<f64>,
}

impl Projection for Drifting<'_> {
    fn project(&self, queries: &[Pose6]) -> Result<Vec<Pose6>, ProjectionError> {
        let calls = self.calls.get() + 1.0;
        self.calls.set(calls);
        Ok(queries
            .iter()
            .map(|q| {
                let m = self.kd.nearest(q);
                std::array::from_fn(|k| m[k] + calls * self.drift_per_call[k])
            })
            .collect())
    }

    fn name(&self) -> &'static str {
        "drifting"
    }
}

#[test]
fn a_drifting_projection_stops_at_its_best_fit_instead_of_following_it() {
    let manifold = gear_manifold(20_000);
    let kd = KdProjection::new(manifold.clone(), MetricScale::default()).unwrap();
    let drifting = || Drifting {
        kd: &kd,
        drift_per_call: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0],
        calls: std::cell::Cell::new(0.0),
    };
    let c = case(&manifold, PoseVec([0.3, -0.2, 0.0, 0.3, -0.2, 0.3]));
    let stopped = register(&c.observations, &c.initial, &drifting(), &mean_solver()).unwrap();
    let all = RegistrationParams {
        convergence_mm_deg: 0.0,
        ..mean_solver()
    };
    let full = register(&c.observations, &c.initial, &drifting(), &all).unwrap();
    let (t_stopped, rot_stopped) = error(&stopped.estimate, &c.truth);
    let (t_full, rot_full) = error(&full.estimate, &c.truth);
    eprintln!(
        "stopped after {} iterations: {t_stopped:.4} mm {rot_stopped:.4} deg, residual {:.4}; \
         all 50: {t_full:.4} mm {rot_full:.4} deg, residual {:.4}",
        stopped.iterations, stopped.residual, full.residual
    );
    assert!(
        stopped.iterations < 25,
        "ran {} iterations",
        stopped.iterations
    );
    assert_eq!(stopped.history.len(), stopped.iterations);
    assert_eq!(stopped.history.last(), Some(&stopped.estimate));
    assert!(
        stopped.residual < full.residual,
        "the stop kept a worse fit"
    );
    assert!(
        t_stopped + rot_stopped < t_full + rot_full,
        "stopping at the best fit should leave the estimate nearer the hole"
    );
}

#[test]
fn acceleration_reaches_the_same_estimate_in_fewer_iterations() {
    let manifold = gear_manifold(20_000);
    let kd = KdProjection::new(manifold.clone(), MetricScale::default()).unwrap();
    let creeping = Creeping {
        kd: &kd,
        rate: 0.15,
    };
    let c = case(&manifold, PoseVec([0.6, -0.4, 0.0, 0.5, -0.3, 0.8]));
    let run = |accelerate: bool| {
        let params = RegistrationParams {
            iterations: 400,
            accelerate,
            ..mean_solver()
        };
        register(&c.observations, &c.initial, &creeping, &params).unwrap()
    };
    let (plain, fast) = (run(false), run(true));
    eprintln!(
        "plain {} iterations, accelerated {}",
        plain.iterations, fast.iterations
    );
    assert!(
        plain.iterations < 400,
        "the plain iteration did not converge"
    );
    assert!(
        2 * fast.iterations < plain.iterations,
        "accelerated {} vs plain {}",
        fast.iterations,
        plain.iterations
    );
    let (t, rot) = error(&fast.estimate, &plain.estimate);
    assert!(t < 2e-3 && rot < 2e-3, "{t} mm, {rot} deg apart");
    let (t, rot) = error(&fast.estimate, &c.truth);
    assert!(t < 0.05 && rot < 0.05, "{t} mm, {rot} deg from the truth");
}

/// 100 exact gear contact poses at the collection's depths (4-10 mm), mostly tilted (up
/// to 8 deg per axis, 0.3 mm across), from every side: where random rays from the aligned
/// pose meet the block (the exact projection's bisection on the collider), not manifold
/// samples, seen from the base frame through `truth`.
fn contact_poses_off_the_samples(truth: &Isometry3<f64>, seed: u64) -> Vec<Isometry3<f64>> {
    use rand::{Rng, SeedableRng};
    let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).unwrap();
    let sampler = GeometricSampler::new(&part).unwrap();
    let exact = policies::projection::exact::ExactProjection::new(&part);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut observations = Vec::new();
    while observations.len() < 100 {
        let z = rng.random_range(-10.0..-4.0);
        let d: [f64; 5] = [
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-8.0..8.0),
            rng.random_range(-8.0..8.0),
            rng.random_range(-1.0..1.0),
        ];
        let q: Pose6 = [d[0], d[1], z, d[2], d[3], d[4]];
        if !sampler.collides(&q) {
            continue; // free to the end of the ray
        }
        // Where the ray from the aligned pose through `q` meets the block.
        let contact = exact.project(&[q]).unwrap()[0];
        observations.push(truth * PoseVec(contact).to_isometry());
    }
    observations
}

fn tilted_truth() -> Isometry3<f64> {
    Isometry3::translation(0.55, 0.02, 0.10)
        * PoseVec([0.0, 0.0, 0.0, 1.0, -2.0, 3.0]).to_isometry()
}

#[test]
fn contact_poses_off_the_samples_register_near_the_truth() {
    // Real observations are contact poses, not manifold samples: each lies some way from
    // its nearest sample, and the registration's bias comes from there. From a start
    // 0.5 mm / 0.5 deg off, the paper's mean over the nearest samples.
    let kd = KdProjection::new(gear_manifold(40_000), MetricScale::default()).unwrap();
    let truth = tilted_truth();
    let observations = contact_poses_off_the_samples(&truth, 5);
    let initial = truth * PoseVec([0.5, -0.5, 0.0, 0.5, -0.5, 0.5]).to_isometry();
    let r = register(&observations, &initial, &kd, &mean_solver()).unwrap();
    let e = PoseVec::from_isometry(&(truth.inverse() * r.estimate)).0;
    eprintln!("estimate error {e:?} after {} iterations", r.iterations);
    let tilt = e[3].abs().max(e[4].abs());
    assert!(
        e[0].abs().max(e[1].abs()) < 0.05 && tilt < 0.3 && e[5].abs() < 0.2,
        "{e:?}"
    );
}

#[test]
fn the_exact_surface_and_point_to_plane_recover_the_hole_from_contact_poses() {
    // No samples: the observations' distances from the boundary itself, minimised by
    // Levenberg-Marquardt, from starts up to 2 deg off. The mean over nearest samples
    // (above) leaves a tenth of a degree; this leaves the bisection's tolerance.
    let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).unwrap();
    let exact = policies::projection::exact::ExactProjection::new(&part);
    let truth = tilted_truth();
    let observations = contact_poses_off_the_samples(&truth, 6);
    let params = RegistrationParams {
        solver: Solver::PointToPlane,
        ..mean_solver()
    };
    for start in [
        [0.0; 6],
        [0.5, -0.5, 0.0, 0.5, -0.5, 0.5],
        [-0.3, 0.2, 0.0, -2.0, 1.5, -1.0],
    ] {
        let initial = truth * PoseVec(start).to_isometry();
        let r = register(&observations, &initial, &exact, &params).unwrap();
        let e = PoseVec::from_isometry(&(truth.inverse() * r.estimate)).0;
        eprintln!(
            "from {start:?}: error {e:?} after {} iterations",
            r.iterations
        );
        assert!(e[0].abs().max(e[1].abs()) < 0.005, "{start:?}: {e:?}");
        assert!(
            e[3].abs().max(e[4].abs()).max(e[5].abs()) < 0.02,
            "{start:?}: {e:?}"
        );
        assert!(r.residual < 1e-3, "{start:?}: residual {}", r.residual);
        assert_eq!(
            r.history.len(),
            r.iterations,
            "one logged estimate per iteration"
        );
    }
}

/// The kd-tree with nothing kept between evaluations: every nearest sample from the tree.
struct Forgetful<'a>(&'a KdProjection);

impl Projection for Forgetful<'_> {
    fn project(&self, queries: &[Pose6]) -> Result<Vec<Pose6>, ProjectionError> {
        self.0.project(queries)
    }
    fn project_onto_surface(
        &self,
        queries: &[Pose6],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        self.0.project_onto_surface(queries)
    }
    fn name(&self) -> &'static str {
        "forgetful kd-tree"
    }
    fn metric(&self) -> MetricScale {
        self.0.scale()
    }
}

#[test]
fn registration_on_the_kd_tree_gives_the_trees_answer_from_its_kept_samples_and_grid() {
    // Each evaluation looks for its nearest samples among those the last one kept, then
    // in the grid's box within the distance of the nearest of them, or in the grid's
    // shells: both solvers' registrations must be the ones a tree asked afresh every
    // time gives, to the bit.
    let kd = KdProjection::new(
        gear_manifold(20_000),
        MetricScale([1.0, 1.0, 1.0, 0.5, 0.5, 2.0]),
    )
    .unwrap();
    let observations = contact_poses_off_the_samples(&tilted_truth(), 7);
    for solver in [Solver::PointToPlane, Solver::Mean] {
        let params = RegistrationParams {
            solver,
            ..Default::default()
        };
        for hole_error in HOLE_ERRORS {
            let initial = tilted_truth() * hole_error.to_isometry();
            let before = kd.searches();
            let kept = register(&observations, &initial, &kd, &params).unwrap();
            let searches = kd.searches() - before;
            let afresh = register(&observations, &initial, &Forgetful(&kd), &params).unwrap();
            assert_eq!(kept, afresh, "{solver:?} from {hole_error:?}");
            // Every observation is searched in the first evaluation; the kept samples
            // answer some of the later ones.
            let evaluations = kept.iterations + usize::from(solver == Solver::PointToPlane);
            eprintln!("{solver:?}: {searches} searches in {evaluations} evaluations");
            assert!(
                kept.iterations > 3,
                "{solver:?}: {} iterations",
                kept.iterations
            );
            assert!(
                (100..100 * evaluations).contains(&searches),
                "{solver:?}: {searches} searches in {evaluations} evaluations"
            );
        }
    }
}

/// The plane `x = shift 3^k` at its `k`-th evaluation, its normal along x: the plane
/// recedes faster than a step can follow it, so every step is rejected.
struct Receding {
    shift: f64,
    calls: std::cell::Cell<i32>,
}

impl Projection for Receding {
    fn project(&self, queries: &[Pose6]) -> Result<Vec<Pose6>, ProjectionError> {
        self.calls.set(self.calls.get() + 1);
        let x = self.shift * 3f64.powi(self.calls.get());
        Ok(queries
            .iter()
            .map(|q| [x, q[1], q[2], q[3], q[4], q[5]])
            .collect())
    }
    fn project_onto_surface(
        &self,
        queries: &[Pose6],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        Ok(self
            .project(queries)?
            .into_iter()
            .map(|p| SurfacePoint::new(p, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .collect())
    }
    fn name(&self) -> &'static str {
        "receding plane"
    }
}

#[test]
fn point_to_plane_stops_at_a_rejected_step_shorter_than_ten_tolerances() {
    // A rejected step shorter than ten convergence tolerances (1e-3 mm + deg) ends the
    // registration: each retry, more damped, is at most about half the one before, so
    // the retries together could move the estimate by about that much. (Near its fit a
    // float32 network's cost is its own roughness; growing the damping until it gave up
    // took a dozen more evaluations.) Observations on x = 0, the estimate at the truth:
    // the first step follows the plane by 3 shifts.
    let params = RegistrationParams {
        solver: Solver::PointToPlane,
        ..Default::default()
    };
    assert_eq!(params.convergence_mm_deg, 1e-4);
    let observations: Vec<Isometry3<f64>> = (0..20)
        .map(|i| {
            let t = f64::from(i);
            PoseVec([0.0, 0.1 * t, -0.2 * t, 0.3 * t.sin(), 0.2 * t.cos(), 0.1]).to_isometry()
        })
        .collect();
    let start = Isometry3::identity();
    let register_receding = |shift: f64| {
        let plane = Receding {
            shift,
            calls: std::cell::Cell::new(0),
        };
        let r = register(&observations, &start, &plane, &params).unwrap();
        (r, plane.calls.get())
    };
    // A first step of 6e-4 mm, rejected: done, the estimate where it started, after two
    // evaluations (the start's and the step's).
    let (short, evaluations) = register_receding(2e-4);
    assert_eq!((short.iterations, evaluations), (1, 2));
    assert_eq!(short.estimate, start);
    // A first step of 1.5e-3 mm, rejected: retried.
    let (just_over, _) = register_receding(5e-4);
    assert!(
        just_over.iterations >= 2,
        "{} iterations",
        just_over.iterations
    );
    // A first step of 3e-2 mm, rejected: retried, shorter each time, until a retry is
    // shorter than ten tolerances, well before the damping's limit.
    let (long, evaluations) = register_receding(1e-2);
    assert!(
        (3..=8).contains(&long.iterations),
        "{} iterations",
        long.iterations
    );
    assert_eq!(evaluations as usize, long.iterations + 1);
    assert_eq!(long.estimate, start);
}

/// Contact poses of `kind` at `clearance` in the frame `truth`: rays from the aligned pose
/// 4-10 mm deep, in directions spread over the part's clearance, to where they meet the
/// block.
fn contact_poses_of(
    kind: PartKind,
    clearance: f64,
    truth: &Isometry3<f64>,
    seed: u64,
) -> Vec<Isometry3<f64>> {
    use rand::{Rng, SeedableRng};
    let part = Part::build(&PartSpec::builtin(kind, clearance)).unwrap();
    let sampler = GeometricSampler::new(&part).unwrap();
    let exact = policies::projection::exact::ExactProjection::new(&part);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mm, deg) = (clearance, 8.0 * clearance / 0.3);
    let mut observations = Vec::new();
    while observations.len() < 100 {
        let q: Pose6 = [
            rng.random_range(-mm..mm),
            rng.random_range(-mm..mm),
            rng.random_range(-10.0..-4.0),
            rng.random_range(-deg..deg),
            rng.random_range(-deg..deg),
            rng.random_range(-1.0..1.0),
        ];
        if sampler.collides(&q) {
            let contact = exact.project(&[q]).unwrap()[0];
            observations.push(truth * PoseVec(contact).to_isometry());
        }
    }
    observations
}

#[test]
fn the_boundary_trained_network_moves_both_solvers_toward_the_truth_on_every_part() {
    // Algorithm 1's mean and point-to-plane with a small boundary-trained ray-radius
    // network (3,000 samples), from a start 1 mm / 1 deg off (a blind search's): on every
    // part the estimate must end nearer the truth than it started, in translation and in
    // rotation; and from the truth (a start as good as the probe's fit) the mean must
    // stay near it. Point-to-plane takes the network's normal from its own gradient.
    use policies::projection::exact::ExactProjection;
    use policies::projection::mlp::{MlpConfig, MlpProjection};
    let truth = tilted_truth();
    let start = PoseVec([1.0, -0.7, 0.0, 1.0, -0.7, 0.5]);
    let initial = truth * start.to_isometry();
    for (kind, clearance) in [
        (PartKind::Cross, 0.1),
        (PartKind::Gear, 0.3),
        (PartKind::Extrusion, 1.0),
    ] {
        let part = Part::build(&PartSpec::builtin(kind, clearance)).unwrap();
        let spec = ManifoldSpec {
            count: 3000,
            seed: 4,
            ..ManifoldSpec::default()
        };
        let samples = GeometricSampler::new(&part)
            .unwrap()
            .sample(&spec, &mut |_| {})
            .unwrap();
        let kd = KdProjection::new(samples, MetricScale::default()).unwrap();
        // The paper's input distribution: these observations are drawn uniform in a box
        // about the aligned pose, not at the two-point contacts a collection observes.
        let config = MlpConfig {
            hidden_layers: 3,
            width: 64,
            batch_size: 256,
            epochs: 30,
            pivoted_share: 0.0,
            ..MlpConfig::boundary()
        };
        let exact = ExactProjection::new(&part);
        let (network, _) = MlpProjection::train(
            config,
            &kd,
            Some(&exact),
            &MetricScale::default(),
            &mut |_, _| {},
        )
        .unwrap();
        let observations = contact_poses_of(kind, clearance, &truth, 7);
        let point_to_plane = RegistrationParams {
            solver: Solver::PointToPlane,
            ..mean_solver()
        };
        for params in [mean_solver(), point_to_plane] {
            let solver = params.solver;
            let r = register(&observations, &initial, &network, &params).unwrap();
            let (start_mm, start_deg) = error(&initial, &truth);
            let (mm, deg) = error(&r.estimate, &truth);
            eprintln!(
                "{kind:?}, {solver:?}: from {start_mm:.3} mm / {start_deg:.3} deg to {mm:.3} mm \
                 / {deg:.3} deg in {} iterations",
                r.iterations
            );
            assert!(
                mm < 0.5 * start_mm && deg < 0.7 * start_deg,
                "{kind:?}, {solver:?}: from {start_mm} mm / {start_deg} deg to {mm} mm / {deg} deg"
            );
        }
        // From a start as good as the probe search's fit (the truth itself), the mean
        // may be moved by the network's bias, but not as far as a blind start's error.
        // (Point-to-plane is not held to it: this small network's gradient at these
        // box-drawn contacts moved it 0.27 mm / 0.64 deg away on the extrusion, where
        // the mean moved 0.02 mm / 0.27 deg; the trials' network is measured on logged
        // observations instead, `harness manifold replay`, docs/manifold.md.)
        let kept = register(&observations, &truth, &network, &mean_solver()).unwrap();
        let (mm, deg) = error(&kept.estimate, &truth);
        eprintln!("{kind:?}: the mean from the truth to {mm:.3} mm / {deg:.3} deg");
        assert!(
            mm < 0.1 && deg < 0.5,
            "{kind:?}: the mean from the truth to {mm} mm / {deg} deg"
        );
    }
}
