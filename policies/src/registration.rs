//! Contact-manifold registration (the paper's Algorithm 1).
//!
//! Observations are peg poses in the base frame, `A_T_p_i`, taken in contact. With the
//! hole estimate `A_T_h`, `q_i = A_T_h^-1 A_T_p_i` are the observations in the estimated
//! hole frame. Each iteration projects them onto the manifold, `m_i = F(q_i)`, turns each
//! pair into a misalignment, takes the SE(3) mean `U` of the misalignments, and updates
//! `A_T_h <- A_T_h U` and `q_i <- U^-1 q_i`.
//!
//! If the true hole is `H` and the estimate `H E`, then `q_i = E^-1 p_i` with `p_i` on the
//! manifold, and the update that recovers `H` is `U = E^-1 = q_i p_i^-1`. So the
//! frame-consistent misalignment is `q_i m_i^-1` ([`Composition::Consistent`]). The
//! paper writes `q_i^-1 m_i` ([`Composition::Paper`]); for contact poses near the
//! identity that is about `E`, the inverse of the correction, and applied as written it
//! moves the estimate away (the tests show it). Both are implemented so a run can report
//! which is more accurate.

use nalgebra::{Isometry3, Vector6};
use serde::{Deserialize, Serialize};

use crate::manifold::Pose6;
use crate::pose::PoseVec;
use crate::projection::{Projected, Projection, ProjectionError, SurfacePoint};
use crate::ranges::{Fields, NON_NEGATIVE, Ranged};
use crate::se3;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Composition {
    /// `Delta_i = q_i^-1 m_i`, as the paper writes it.
    Paper,
    /// `Delta_i = q_i m_i^-1`, the hole-frame correction.
    Consistent,
}

/// How each iteration turns the projections into an update of the estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// The paper's Algorithm 1: the SE(3) mean of the misalignments to the projections.
    Mean,
    /// Gauss-Newton on the distances along the manifold's normal at each projection
    /// (point-to-plane ICP): a misalignment along the manifold is not a residual. The
    /// mean pulls the estimate towards each observation's projection, also along the
    /// surface, where a projection's position is the sampling's, not the hole's: between
    /// samples it is off by about their spacing, unevenly where samples are uneven, and
    /// the estimate follows it (docs/manifold.md).
    PointToPlane,
}

impl Solver {
    pub fn name(self) -> &'static str {
        match self {
            Self::Mean => "mean",
            Self::PointToPlane => "point_to_plane",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RegistrationParams {
    pub iterations: usize,
    /// The strategy's choice (`strategies.NAME.solver`), not a scenario setting of its own.
    #[serde(skip)]
    pub solver: Solver,
    pub composition: Composition,
    /// Stop when the estimate has moved less than this (translation mm plus rotation
    /// deg) in each of the last `convergence_window` iterations; the mean solver also
    /// stops, at its best fit, when its mean residual has not fallen for
    /// `convergence_window` iterations. 0 runs every iteration.
    pub convergence_mm_deg: f64,
    pub convergence_window: usize,
    /// Besl and McKay's acceleration: when two successive moves of the estimate point the
    /// same way (within 25 deg) and shrink, jump ahead along the last one to where their
    /// geometric series would end (at most [`MAX_EXTRAPOLATION`] moves), then iterate on.
    /// The fixed point is the same; a smooth projection (the MLP) otherwise creeps to it
    /// at about a tenth of the remaining distance per iteration.
    pub accelerate: bool,
    /// Keep the estimate's base-frame height at the initial one: the hole's z is known
    /// (as in the paper), and the manifold is nearly invariant to sliding along the hole
    /// axis, so a free z drifts and drags the tilt estimate with it.
    pub known_z: bool,
}

impl Default for RegistrationParams {
    fn default() -> Self {
        Self {
            iterations: 50,
            solver: Solver::PointToPlane,
            composition: Composition::Consistent,
            // A thousandth of the paper's accuracy: stopping there moves the estimate
            // by less than the test's tolerance (tests/registration.rs).
            convergence_mm_deg: 1e-4,
            convergence_window: 3,
            accelerate: true,
            known_z: true,
        }
    }
}

impl Ranged for RegistrationParams {
    fn ranges(&self, f: &mut Fields) {
        f.count("iterations", self.iterations, 1, 10_000);
        f.one("convergence_mm_deg", self.convergence_mm_deg, NON_NEGATIVE);
        f.count("convergence_window", self.convergence_window, 1, 1_000);
    }
}

/// The longest jump [`RegistrationParams::accelerate`] takes, in last moves.
pub const MAX_EXTRAPOLATION: f64 = 10.0;

#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    pub estimate: Isometry3<f64>,
    pub iterations: usize,
    /// The estimate after each iteration (base frame), for logs.
    pub history: Vec<Isometry3<f64>>,
    /// Mean distance of the final observations to their projections (1 mm = 1 deg).
    pub residual: f64,
}

fn to_pose6(iso: &Isometry3<f64>) -> Pose6 {
    PoseVec::from_isometry(iso).0
}

pub fn register(
    observations: &[Isometry3<f64>],
    initial_estimate: &Isometry3<f64>,
    projection: &dyn Projection,
    params: &RegistrationParams,
) -> Result<Registration, ProjectionError> {
    if params.solver == Solver::PointToPlane {
        return register_point_to_plane(observations, initial_estimate, projection, params);
    }
    let mut estimate = *initial_estimate;
    let mut q: Vec<Isometry3<f64>> = observations
        .iter()
        .map(|a| estimate.inverse() * a)
        .collect();
    let mut history = Vec::with_capacity(params.iterations);
    let mut residual = f64::NAN;
    let mut iterations = 0;
    let mut projected: Vec<Projected> = Vec::new();
    // The lowest mean residual so far and its estimate, and the iterations since it.
    let mut best_fit = (f64::INFINITY, estimate);
    let mut since_best = 0;
    let mut still = 0; // consecutive iterations that moved the estimate less than the bound
    // The last move (mm, deg twist) while no jump has used it.
    let mut last_move: Option<Vector6<f64>> = None;
    let hold_z = |estimate: &mut Isometry3<f64>| {
        // A rotation a rounding error off unit length makes `estimate^-1 a` (a conjugate,
        // not an inverse) off by as much again, and the next update compounds it: the
        // drift doubles every iteration, from 1e-16 to a corrupted estimate in about 50.
        estimate.rotation.renormalize();
        if params.known_z {
            estimate.translation.vector.z = initial_estimate.translation.vector.z;
        }
    };
    for _ in 0..params.iterations {
        iterations += 1;
        let vecs: Vec<Pose6> = q.iter().map(to_pose6).collect();
        projected = projection.project_near(&vecs, &projected)?;
        let m: Vec<Isometry3<f64>> = projected
            .iter()
            .map(|p| PoseVec(p.point).to_isometry())
            .collect();
        residual = vecs
            .iter()
            .zip(&projected)
            .map(|(a, b)| {
                (0..6)
                    .map(|k| (a[k] - b.point[k]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .sum::<f64>()
            / vecs.len().max(1) as f64;
        // `residual` is the current estimate's: stop at the best one once the fit has not
        // improved for the window (a sampled or learned projection's bias along the
        // surface otherwise makes the mean creep on, away from the best fit).
        if params.convergence_mm_deg > 0.0 {
            if residual < best_fit.0 {
                best_fit = (residual, estimate);
                since_best = 0;
            } else {
                since_best += 1;
                if since_best >= params.convergence_window.max(1) {
                    (residual, estimate) = best_fit;
                    history.push(estimate);
                    break;
                }
            }
        }
        let deltas: Vec<Isometry3<f64>> = q
            .iter()
            .zip(&m)
            .map(|(qi, mi)| match params.composition {
                Composition::Paper => qi.inverse() * mi,
                Composition::Consistent => qi * mi.inverse(),
            })
            .collect();
        let update = se3::mean(&deltas, 1e-12, 20);
        let before = estimate;
        estimate *= update;
        hold_z(&mut estimate);
        // The move of the estimate itself, after the known-z reset: the update's own z
        // part is undone every time and would never fall below the bound.
        let twist = se3::log(&(before.inverse() * estimate));
        let scaled = Vector6::new(
            twist[0] * 1e3,
            twist[1] * 1e3,
            twist[2] * 1e3,
            twist[3].to_degrees(),
            twist[4].to_degrees(),
            twist[5].to_degrees(),
        );
        let size = scaled.fixed_rows::<3>(0).norm() + scaled.fixed_rows::<3>(3).norm();
        still = if size < params.convergence_mm_deg {
            still + 1
        } else {
            0
        };
        let converged = still >= params.convergence_window.max(1);
        if params.accelerate && !converged {
            last_move = match last_move {
                Some(previous) if previous.norm() > 0.0 && scaled.norm() > 0.0 => {
                    let ratio = scaled.norm() / previous.norm();
                    let cos = scaled.dot(&previous) / (scaled.norm() * previous.norm());
                    if ratio < 1.0 && cos > 25f64.to_radians().cos() {
                        let ahead = (ratio / (1.0 - ratio)).min(MAX_EXTRAPOLATION);
                        estimate *= se3::exp(&(twist * ahead));
                        hold_z(&mut estimate);
                        None
                    } else {
                        Some(scaled)
                    }
                }
                _ => Some(scaled),
            };
        }
        // q_i <- U^-1 q_i, recomputed from the estimate (the same when z is free).
        for (qi, a) in q.iter_mut().zip(observations) {
            *qi = estimate.inverse() * a;
        }
        history.push(estimate);
        if converged {
            break;
        }
    }
    Ok(Registration {
        estimate,
        iterations,
        history,
        residual,
    })
}

/// Finite-difference step of the point-to-plane Jacobian, mm and deg.
const JACOBIAN_STEP: f64 = 1e-4;
/// Levenberg-Marquardt damping, relative to the normal matrix's diagonal: its start,
/// bounds, and the factors it shrinks by at most after a step that lowers the cost (as
/// much as the linear model predicted; less, or it grows, for a smaller fall) and grows by
/// after one that does not. A direction the observations leave unconstrained (one-sided
/// tilt) then cannot run away, and the normals' jumps where the surface has a crease
/// (two walls touched at once) cannot make the steps cycle.
const DAMPING: (f64, f64, f64, f64, f64) = (1e-3, 1e-7, 1e7, 3.0, 4.0);
/// The least damping after a rejected step. Relative damping well below 1 barely shortens
/// the step, so growing from the small values a run of accepted steps leaves took up to
/// six full evaluations before a retry differed (the MLP's normals are seven forward
/// passes each); at 1 the retry is about half the rejected step.
const REJECTED_DAMPING_FLOOR: f64 = 1.0;
/// A rejected step is retried only while it is longer than this many convergence
/// tolerances (`convergence_mm_deg`): 1e-3 mm + deg by default, a hundredth of the paper's
/// accuracy.
const RETRIED_STEPS_MIN: f64 = 10.0;
/// The largest update one iteration takes, mm + deg: the planes are local.
const MAX_STEP: f64 = 1.0;

/// Observations in the frame `estimate`, as pose vectors, with their surface points
/// (searched near `previous`, the last evaluation's).
fn on_surface(
    observations: &[Isometry3<f64>],
    estimate: &Isometry3<f64>,
    projection: &dyn Projection,
    previous: &[SurfacePoint],
) -> Result<(Vec<Isometry3<f64>>, Vec<Pose6>, Vec<SurfacePoint>, f64), ProjectionError> {
    let q: Vec<Isometry3<f64>> = observations
        .iter()
        .map(|a| estimate.inverse() * a)
        .collect();
    let vecs: Vec<Pose6> = q.iter().map(to_pose6).collect();
    let surface = projection.project_onto_surface_near(&vecs, previous)?;
    let cost = plane_cost(&vecs, &surface);
    Ok((q, vecs, surface, cost))
}

/// The sum of squared distances of the observations `vecs` from their tangent planes.
fn plane_cost(vecs: &[Pose6], surface: &[SurfacePoint]) -> f64 {
    vecs.iter()
        .zip(surface)
        .map(|(v, s)| along_normal(v, s).powi(2))
        .sum()
}

/// The signed distance of `v` from the tangent plane at `s`.
fn along_normal(v: &Pose6, s: &SurfacePoint) -> f64 {
    Vector6::from(s.normal).dot(&(Vector6::from(*v) - Vector6::from(s.point)))
}

/// [`Solver::PointToPlane`]: Levenberg-Marquardt on the hole-frame correction `delta`
/// (x, y, z, alpha, beta, gamma; z fixed when `known_z`) that minimises the sum of squared
/// distances of the observations `v(delta^-1 q_i)` from the tangent planes at their
/// projections. An iteration is one linearisation; it stops once an accepted step is
/// shorter than `convergence_mm_deg`, a rejected one shorter than [`RETRIED_STEPS_MIN`]
/// times that, or no step lowers the cost.
fn register_point_to_plane(
    observations: &[Isometry3<f64>],
    initial_estimate: &Isometry3<f64>,
    projection: &dyn Projection,
    params: &RegistrationParams,
) -> Result<Registration, ProjectionError> {
    let free: Vec<usize> = (0..6).filter(|&k| !(params.known_z && k == 2)).collect();
    let dim = free.len();
    // The Jacobian's differences: each free coordinate's step, inverted, once.
    let steps_back: Vec<Isometry3<f64>> = free
        .iter()
        .map(|&k| {
            let mut step = [0.0; 6];
            step[k] = JACOBIAN_STEP;
            PoseVec(step).to_isometry().inverse()
        })
        .collect();
    let (start, lowest, highest, shrink, grow) = DAMPING;
    let mut damping = start;
    let mut estimate = *initial_estimate;
    let (mut q, mut vecs, mut surface, mut cost) =
        on_surface(observations, &estimate, projection, &[])?;
    let mut history = Vec::with_capacity(params.iterations);
    let mut iterations = 0;
    while iterations < params.iterations {
        iterations += 1;
        let mut normal_matrix = nalgebra::DMatrix::<f64>::zeros(dim, dim);
        let mut rhs = nalgebra::DVector::<f64>::zeros(dim);
        for ((qi, vi), s) in q.iter().zip(&vecs).zip(&surface) {
            let r = along_normal(vi, s);
            let row: Vec<f64> = steps_back
                .iter()
                .map(|back| {
                    let moved = to_pose6(&(back * qi));
                    (along_normal(&moved, s) - r) / JACOBIAN_STEP
                })
                .collect();
            for i in 0..dim {
                rhs[i] -= row[i] * r;
                for j in 0..dim {
                    normal_matrix[(i, j)] += row[i] * row[j];
                }
            }
        }
        let mut damped = normal_matrix.clone();
        for i in 0..dim {
            damped[(i, i)] += damping * normal_matrix[(i, i)] + 1e-12;
        }
        let Some(step) = damped.cholesky().map(|c| c.solve(&rhs)) else {
            break; // no observations, or none that constrain anything
        };
        let length = step.norm();
        let size = length.min(MAX_STEP);
        let step = step * (size / length.max(f64::MIN_POSITIVE));
        let mut correction = [0.0; 6];
        for (i, &k) in free.iter().enumerate() {
            correction[k] = step[i];
        }
        let mut candidate = estimate * PoseVec(correction).to_isometry();
        candidate.rotation.renormalize();
        if params.known_z {
            candidate.translation.vector.z = initial_estimate.translation.vector.z;
        }
        let next = on_surface(observations, &candidate, projection, &surface)?;
        if next.3 <= cost {
            // By how well the linear model predicted the fall (Nielsen's rule): a step
            // that fell as predicted shrinks the damping by `shrink`, one that fell by
            // half keeps it, one that barely fell grows it, so the next step is not
            // bolder than the model has earned (a third of the MLP's steps were rejected
            // after a bold shrink).
            let predicted = 2.0 * step.dot(&rhs) - step.dot(&(&normal_matrix * &step));
            let gain = (cost - next.3) / predicted.max(f64::MIN_POSITIVE);
            let factor = (1.0 - (2.0 * gain - 1.0).powi(3)).max(1.0 / shrink);
            damping = (damping * factor).clamp(lowest, highest);
            estimate = candidate;
            (q, vecs) = (next.0, next.1);
            surface = projection.refresh_normals(&vecs, next.2)?;
            cost = plane_cost(&vecs, &surface);
            history.push(estimate);
            if size < params.convergence_mm_deg {
                break;
            }
        } else {
            // Rejected: the estimate stays, and the history says so (one entry per
            // iteration, as the logs count them).
            history.push(estimate);
            // Converged as far as retries can tell: each retry, more damped, is at most
            // about half the step before it, so the retries together could move the
            // estimate by about this step's length, under RETRIED_STEPS_MIN tolerances.
            // Near the fit a sampled or learned projection's cost is its own roughness
            // (the MLP's float32), so retrying down to the tolerance took up to a dozen
            // more evaluations, none accepted.
            if size < RETRIED_STEPS_MIN * params.convergence_mm_deg {
                break;
            }
            damping = (damping * grow).max(REJECTED_DAMPING_FLOOR);
            if damping > highest {
                break;
            }
        }
    }
    let residual = vecs
        .iter()
        .zip(&surface)
        .map(|(v, s)| along_normal(v, s).abs())
        .sum::<f64>()
        / vecs.len().max(1) as f64;
    Ok(Registration {
        estimate,
        iterations,
        history,
        residual,
    })
}
