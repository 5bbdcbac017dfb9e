//! Learned projection: an MLP (candle) from a pose to its nearest manifold pose.
//!
//! As in the paper, training inputs are manifold poses composed with a bounded uniform
//! random offset (`T_input = T_M * dT`) and the targets are their exact nearest
//! neighbours (kd-tree). The network sees inputs standardised per dimension and predicts
//! the correction `target - input` (a residual form: the identity is free, so the
//! network's capacity goes to the correction); the output is still a pose.
//! Weights are initialised from a seeded ChaCha stream (candle's CPU RNG cannot be
//! seeded), so a training run is reproducible from its config. The point-to-plane
//! solver's normals come from the network's Jacobian, or optionally from a second, small
//! network trained on the kd-tree's planes ([`NormalSource`]).

mod config;
mod storage;
mod train;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::Module;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use config::{Activation, MlpConfig, MlpHead, MlpTargets, NormalSource, OptimizerKind};
pub use train::TrainReport;

use super::exact::radial_length;
use super::{
    DIFFERENCE_STEP, MetricScale, Projection, ProjectionError, SurfacePoint,
    normals_by_differences, surface_by_differences,
};
use crate::manifold::Pose6;

/// How far (mm + deg, in the pose metric's units) a query's projection may move from the
/// point its normal was taken at before it is taken again. The normal is the surface's at
/// the projection; the trained networks' normals are a weak guide anyway (a median
/// 50-60 deg from the kd-tree's planes), so taking them again within this bought no
/// accuracy on sixteen synthetic registrations per part and cost a pass per query each
/// time (0.05 took 2,300-2,600 network rows a registration where 0.2 takes 2,100-2,600,
/// docs/results.md, 2026-12-21).
pub const NORMAL_REUSE_MM_DEG: f64 = 0.2;

/// The least cosine between a normal guess `n` and one power step from it, `(I - J) n`,
/// for the step to be taken as the normal here. For a projection onto a flat facet the
/// step is the facet's normal scaled by its cosine with `n`; below this the guess lies too
/// near the tangent space (the projection crossed onto another facet, or the guess is no
/// normal at all) and the normal is differentiated in full. The direction is what is
/// tested, not the step's length: a trained network's `I - J` shrinks the normal by its
/// own factor (0.3-0.5 on the extrusion), where a length test refused every step.
pub const POWER_STEP_MIN_COSINE: f64 = 0.5;

/// The least length of a power step `(I - J) n` from a unit guess `n` for its direction
/// to be trusted: a shorter step is the differences' rounding (a guess in the tangent
/// space, or a zero one).
pub const POWER_STEP_MIN_LENGTH: f64 = 0.1;

/// How far a ray-radius projection may move, relative to its distance from the axis,
/// before its normal is taken again: 2 %, about a degree of the ray's direction. On the
/// cross's seed-11 logs, with a network of the tuning, point-to-plane ended 0.163 / 0.175 /
/// 0.193 deg off at 1 / 3 / 10 %, the time falling with it (95 / 82 / 47 ms with candle's
/// default threads); 2 % is between the first two.
pub const RAY_NORMAL_REUSE: f64 = 0.02;

/// `q`'s tilt turned about a point of the peg's axis `fraction` of the engaged length
/// `-z` above the tip: the tip's offset becomes the one that rotation gives it (for a
/// small tilt, x = -h beta and y = h alpha, radians), the depth, tilt and yaw stay. At half
/// the engaged length this is the two-point contact, the tip on one wall and the peg at
/// the mouth on the other.
pub fn pivoted(q: &Pose6, fraction: f64) -> Pose6 {
    let height = fraction * (-q[2]).max(0.0);
    let mut turned = *q;
    turned[0] = -height * q[4].to_radians();
    turned[1] = height * q[3].to_radians();
    turned
}

/// `q` moved back by `distance` (mm + deg) along the ray from the aligned pose at its
/// depth through it (toward that pose for a positive distance); `q` itself on the axis.
pub(crate) fn back_along_ray(q: &Pose6, distance: f64) -> Pose6 {
    let length = radial_length(q);
    if length == 0.0 {
        return *q;
    }
    let keep = 1.0 - distance / length;
    std::array::from_fn(|k| if k == 2 { q[k] } else { q[k] * keep })
}

/// Where this network's surface normals come from, fixed by its config: the ray-radius
/// head's own gradient, the learned normal network, or the projection's Jacobian.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Normals {
    RayGradient,
    Learned,
    Jacobian,
}

struct Layer {
    weight: Var,
    bias: Var,
}

/// Layers of the sizes `dims` (input first), He-uniform weights from a ChaCha stream
/// seeded `seed`, zero biases.
fn initialised(dims: &[usize], seed: u64, device: &Device) -> Result<Vec<Layer>, ProjectionError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    dims.windows(2)
        .map(|w| {
            let (fan_in, fan_out) = (w[0], w[1]);
            let bound = (6.0 / fan_in as f64).sqrt() as f32;
            let weights: Vec<f32> = (0..fan_in * fan_out)
                .map(|_| rng.random_range(-bound..=bound))
                .collect();
            let weight = Var::from_tensor(&Tensor::from_vec(weights, (fan_out, fan_in), device)?)?;
            let bias = Var::from_tensor(&Tensor::zeros(fan_out, DType::F32, device)?)?;
            Ok(Layer { weight, bias })
        })
        .collect()
}

pub struct MlpProjection {
    config: MlpConfig,
    layers: Vec<Layer>,
    /// The learned normal network (empty with [`NormalSource::Jacobian`]): from the
    /// standardised query to the manifold's unit normal (pose coordinates) at its
    /// projection.
    normal_layers: Vec<Layer>,
    /// Per-dimension standardisation of inputs and of the predicted correction.
    mean: [f64; 6],
    std: [f64; 6],
    /// The metric the targets are nearest in: the normals are taken in its coordinates,
    /// where the nearest-point map's Jacobian is symmetric.
    scale: MetricScale,
    device: Device,
    /// Rows (poses) through the network since construction: a registration's cost
    /// independent of the machine's speed.
    rows_evaluated: std::sync::atomic::AtomicUsize,
}

impl std::fmt::Debug for MlpProjection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MlpProjection")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl MlpProjection {
    /// A freshly initialised network (He-uniform weights from `config.seed`).
    pub fn new(
        config: MlpConfig,
        mean: [f64; 6],
        std: [f64; 6],
        scale: MetricScale,
    ) -> Result<Self, ProjectionError> {
        if let Some(k) = (0..6).find(|&k| !(scale.0[k].is_finite() && scale.0[k] > 0.0)) {
            return Err(ProjectionError::Config {
                field: format!("projection.scale[{k}]"),
                message: format!("must be finite and positive, got {}", scale.0[k]),
            });
        }
        config.validate()?;
        let device = Device::Cpu;
        let mut dims = vec![6];
        dims.extend(std::iter::repeat_n(config.width, config.hidden_layers));
        dims.push(config.head.outputs());
        let layers = initialised(&dims, config.seed, &device)?;
        // Its own stream, so the projection network starts as it did before there was one.
        let normal_layers = match config.normals {
            NormalSource::Learned => {
                initialised(&config.normal_dims(), config.seed.wrapping_add(7), &device)?
            }
            NormalSource::Jacobian => Vec::new(),
        };
        Ok(Self {
            config,
            layers,
            normal_layers,
            mean,
            std,
            scale,
            device,
            rows_evaluated: std::sync::atomic::AtomicUsize::new(0),
        })
    }

    pub fn config(&self) -> &MlpConfig {
        &self.config
    }

    fn normals(&self) -> Normals {
        match (self.config.head, self.config.normals) {
            (MlpHead::RayRadius, _) => Normals::RayGradient,
            (MlpHead::Correction, NormalSource::Learned) => Normals::Learned,
            (MlpHead::Correction, NormalSource::Jacobian) => Normals::Jacobian,
        }
    }

    pub fn scale(&self) -> MetricScale {
        self.scale
    }

    /// Poses through the projection network since construction (every
    /// [`Projection::project`] row, the Jacobian's normals' included; the learned normal
    /// network's passes are not counted).
    pub fn rows_evaluated(&self) -> usize {
        self.rows_evaluated
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    /// One power step of `I - J` from each guess of the normal (unit, in the scaled
    /// metric; one pass per query): for a nearest-point map `I - J` is the projector onto
    /// the normal, so one step turns a normal taken nearby, or any direction within 60 deg
    /// of it, into the one here. `None` where the step turns more than
    /// [`POWER_STEP_MIN_COSINE`] allows or is shorter than [`POWER_STEP_MIN_LENGTH`] (the
    /// guess is no guide; differentiate in full).
    fn normals_stepped(
        &self,
        queries: &[Pose6],
        points: &[Pose6],
        guesses: &[nalgebra::Vector6<f64>],
    ) -> Result<Vec<Option<[f64; 6]>>, ProjectionError> {
        let s = self.scale.0;
        let moved: Vec<Pose6> = queries
            .iter()
            .zip(guesses)
            .map(|(q, w)| std::array::from_fn(|k| q[k] + DIFFERENCE_STEP * w[k] / s[k]))
            .collect();
        let projected = self.project(&moved)?;
        Ok(projected
            .iter()
            .zip(points)
            .zip(guesses)
            .map(|((row, p), w)| {
                let along =
                    nalgebra::Vector6::from_fn(|i, _| s[i] * (row[i] - p[i]) / DIFFERENCE_STEP);
                let stepped = w - along;
                let length = stepped.norm();
                (length >= POWER_STEP_MIN_LENGTH
                    && stepped.dot(w) >= POWER_STEP_MIN_COSINE * length)
                    .then(|| self.scale.pose_normal((stepped / length).into()))
            })
            .collect())
    }

    /// A pose-coordinate normal `S n_s` back to the scaled metric's unit `n_s`.
    fn scaled_normal(&self, normal: &[f64; 6]) -> nalgebra::Vector6<f64> {
        let w = nalgebra::Vector6::from_fn(|i, _| normal[i] / self.scale.0[i]);
        w / w.norm().max(f64::MIN_POSITIVE)
    }

    /// The direction from a projection to its query in the scaled metric, unit (zero for
    /// a query on the surface): for a nearest-point map it is the normal there, so it is
    /// the first evaluation's guess.
    fn residual_direction(&self, query: &Pose6, point: &Pose6) -> nalgebra::Vector6<f64> {
        let d = nalgebra::Vector6::from_fn(|i, _| self.scale.0[i] * (query[i] - point[i]));
        let length = d.norm();
        if length > 0.0 { d / length } else { d }
    }

    /// `points` (the projections of `queries`) as surface points: those at `which` with
    /// a normal by one power step from `guesses` (one per `which`), or differentiated in
    /// full where the step refuses; the others `kept` as they are.
    fn normals_from_guesses(
        &self,
        queries: &[Pose6],
        points: &[Pose6],
        which: &[usize],
        guesses: &[nalgebra::Vector6<f64>],
        mut kept: Vec<Option<SurfacePoint>>,
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        let pick =
            |from: &[Pose6], at: &[usize]| -> Vec<Pose6> { at.iter().map(|&i| from[i]).collect() };
        let stepped = self.normals_stepped(&pick(queries, which), &pick(points, which), guesses)?;
        let mut lost = Vec::new();
        for (&i, normal) in which.iter().zip(stepped) {
            match normal {
                Some(normal) => kept[i] = Some(SurfacePoint::new(points[i], normal)),
                None => lost.push(i),
            }
        }
        let differentiated = normals_by_differences(
            |batch| self.project(batch),
            &pick(queries, &lost),
            &pick(points, &lost),
            &self.scale,
        )?;
        for (&i, normal) in lost.iter().zip(differentiated) {
            kept[i] = Some(SurfacePoint::new(points[i], normal));
        }
        kept.into_iter()
            .map(|s| s.ok_or_else(|| ProjectionError::Mlp("a normal left untaken".into())))
            .collect()
    }

    /// The ray-radius head's projections with the normal there: the gradient, in pose
    /// coordinates, of the query's distance beyond the learned boundary along its ray,
    /// `F(q) = radial_length(q) - R(u, z)`, as the exact projection takes its own. The ray
    /// foot is not a nearest-point map, so the Jacobian test of [`normals_by_differences`]
    /// does not apply to it. `R`'s gradient in the network's inputs comes from one
    /// backward pass (exact for the piecewise-linear network, and a third of the cost of
    /// differences); the inputs are the direction `u = q_r / |q_r|` and the standardised
    /// depth, so `dF/dq_r = u - (g_u - (g_u . u) u) / |q_r|` and `dF/dz = -g_z / std_z`.
    fn ray_surface(&self, queries: &[Pose6]) -> Result<Vec<SurfacePoint>, ProjectionError> {
        if queries.is_empty() {
            return Ok(Vec::new());
        }
        self.rows_evaluated
            .fetch_add(queries.len(), std::sync::atomic::Ordering::Relaxed);
        let x = Var::from_tensor(&self.standardise(queries)?)?;
        let radius = self.run_on(&self.layers, x.as_tensor(), true)?;
        let gradients = radius.sum_all()?.backward()?;
        let slopes = gradients
            .get(x.as_tensor())
            .ok_or_else(|| ProjectionError::Mlp("no gradient reached the network's input".into()))?
            .to_vec2::<f32>()?;
        let radii = radius.to_vec2::<f32>()?;
        Ok(queries
            .iter()
            .zip(radii.iter().zip(&slopes))
            .map(|(q, (r, g))| {
                let length = radial_length(q);
                if length == 0.0 {
                    return SurfacePoint::new(*q, [0.0; 6]);
                }
                let radial = [0usize, 1, 3, 4, 5];
                let u = radial.map(|k| q[k] / length);
                let g_u = radial.map(|k| f64::from(g[k]));
                let along: f64 = u.iter().zip(&g_u).map(|(a, b)| a * b).sum();
                let mut gradient = [0.0; 6];
                for (i, &k) in radial.iter().enumerate() {
                    gradient[k] = u[i] - (g_u[i] - along * u[i]) / length;
                }
                gradient[2] = -f64::from(g[2]) / self.std[2];
                let norm = gradient.iter().map(|v| v * v).sum::<f64>().sqrt();
                SurfacePoint::new(
                    back_along_ray(q, length - f64::from(r[0])),
                    if norm > 0.0 {
                        gradient.map(|v| v / norm)
                    } else {
                        [0.0; 6]
                    },
                )
            })
            .collect())
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor, ProjectionError> {
        self.run(&self.layers, x)
    }

    /// The learned normal network's raw output for standardised queries.
    fn normal_forward(&self, x: &Tensor) -> Result<Tensor, ProjectionError> {
        self.run(&self.normal_layers, x)
    }

    /// The learned unit normals (pose coordinates) at the queries' projections.
    fn learned_normals(&self, queries: &[Pose6]) -> Result<Vec<[f64; 6]>, ProjectionError> {
        if queries.is_empty() {
            return Ok(Vec::new());
        }
        let out = self
            .normal_forward(&self.standardise(queries)?)?
            .to_vec2::<f32>()?;
        Ok(out
            .iter()
            .map(|row| {
                let v = nalgebra::Vector6::from_fn(|k, _| f64::from(row[k]));
                (v / v.norm().max(f64::MIN_POSITIVE)).into()
            })
            .collect())
    }

    fn run(&self, layers: &[Layer], x: &Tensor) -> Result<Tensor, ProjectionError> {
        self.run_on(layers, x, false)
    }

    /// `layers` on `x`; `detached`, the weights are constants to autograd, so a backward
    /// pass reaches the input alone.
    fn run_on(
        &self,
        layers: &[Layer],
        x: &Tensor,
        detached: bool,
    ) -> Result<Tensor, ProjectionError> {
        let mut h = x.clone();
        let last = layers.len().saturating_sub(1);
        let constant = |v: &Var| {
            if detached {
                v.as_tensor().detach()
            } else {
                v.as_tensor().clone()
            }
        };
        for (i, layer) in layers.iter().enumerate() {
            let linear =
                candle_nn::Linear::new(constant(&layer.weight), Some(constant(&layer.bias)));
            h = linear.forward(&h)?;
            if i < last {
                h = match self.config.activation {
                    Activation::Relu => h.relu()?,
                    Activation::Gelu => h.gelu()?,
                    Activation::Tanh => h.tanh()?,
                    Activation::Silu => h.silu()?,
                };
            }
        }
        Ok(h)
    }

    /// The network's inputs: each pose standardised per dimension, or for the ray-radius
    /// head its unit direction from the aligned pose (every coordinate but z) and its
    /// standardised depth.
    fn standardise(&self, poses: &[Pose6]) -> Result<Tensor, ProjectionError> {
        let radius_head = self.config.head == MlpHead::RayRadius;
        let flat: Vec<f32> = poses
            .iter()
            .flat_map(|p| {
                let length = radial_length(p);
                (0..6).map(move |k| {
                    let standardised = (p[k] - self.mean[k]) / self.std[k];
                    let value = match (radius_head, k) {
                        (false, _) | (true, 2) => standardised,
                        (true, _) if length > 0.0 => p[k] / length,
                        (true, _) => 0.0,
                    };
                    value as f32
                })
            })
            .collect();
        Ok(Tensor::from_vec(flat, (poses.len(), 6), &self.device)?)
    }
}

impl Projection for MlpProjection {
    fn project(&self, queries: &[Pose6]) -> Result<Vec<Pose6>, ProjectionError> {
        if queries.is_empty() {
            return Ok(Vec::new());
        }
        self.rows_evaluated
            .fetch_add(queries.len(), std::sync::atomic::Ordering::Relaxed);
        let out = self
            .forward(&self.standardise(queries)?)?
            .to_vec2::<f32>()?;
        Ok(match self.config.head {
            MlpHead::Correction => queries
                .iter()
                .zip(out)
                .map(|(q, d)| std::array::from_fn(|k| q[k] + f64::from(d[k]) * self.std[k]))
                .collect(),
            MlpHead::RayRadius => queries
                .iter()
                .zip(out)
                .map(|(q, r)| {
                    let length = radial_length(q);
                    if length == 0.0 {
                        return *q;
                    }
                    back_along_ray(q, length - f64::from(r[0]))
                })
                .collect(),
        })
    }

    /// The projection and the learned normal (a pass of each network), or with
    /// [`NormalSource::Jacobian`] the normal by differences of the projection (the
    /// ray-radius head: of its distance along the ray, [`Self::ray_surface`]).
    fn project_onto_surface(
        &self,
        queries: &[Pose6],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        match self.normals() {
            Normals::RayGradient => self.ray_surface(queries),
            Normals::Learned => Ok(self
                .project(queries)?
                .into_iter()
                .zip(self.learned_normals(queries)?)
                .map(|(point, normal)| SurfacePoint::new(point, normal))
                .collect()),
            Normals::Jacobian => {
                surface_by_differences(|batch| self.project(batch), queries, &self.scale)
            }
        }
    }

    /// With learned normals, [`Self::project_onto_surface`]. With the Jacobian's: the
    /// projection from one forward pass, and the previous evaluation's normal kept as it
    /// is (brought up to date by [`Self::refresh_normals`] once a registration accepts the
    /// step). With no previous evaluation the normal is taken by one power step from the
    /// direction between the projection and its query (for a nearest-point map the
    /// normal; a registration's start is off the surface by its error), differentiated in
    /// full where that direction is no guide: two passes a query where it holds, not
    /// seven.
    fn project_onto_surface_near(
        &self,
        queries: &[Pose6],
        previous: &[SurfacePoint],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        let kept = previous.len() == queries.len();
        if let (Normals::Learned, _) | (Normals::RayGradient, false) = (self.normals(), kept) {
            return self.project_onto_surface(queries);
        }
        let points = self.project(queries)?;
        if kept {
            return Ok(points
                .iter()
                .zip(previous)
                .map(|(point, before)| SurfacePoint {
                    point: *point,
                    search: None,
                    ..*before
                })
                .collect());
        }
        let guesses: Vec<nalgebra::Vector6<f64>> = queries
            .iter()
            .zip(&points)
            .map(|(q, p)| self.residual_direction(q, p))
            .collect();
        let all: Vec<usize> = (0..queries.len()).collect();
        self.normals_from_guesses(queries, &points, &all, &guesses, vec![None; queries.len()])
    }

    /// The ray-radius head takes a normal again, from its gradient, once its foot has moved
    /// [`RAY_NORMAL_REUSE`] of its distance from the axis. Otherwise a kept normal is kept
    /// while its projection stays within [`NORMAL_REUSE_MM_DEG`] of where it was taken; beyond that it is taken by one power step from the kept one
    /// (one more pass), or, where the step says the kept normal is no guide, in full.
    fn refresh_normals(
        &self,
        queries: &[Pose6],
        surface: Vec<SurfacePoint>,
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        if self.normals() == Normals::Learned || surface.len() != queries.len() {
            return Ok(surface);
        }
        if self.normals() == Normals::RayGradient {
            // The ray head's normal turns with the ray's direction: taken again once the
            // point has moved a fraction of its distance from the axis.
            let stale: Vec<usize> = surface
                .iter()
                .enumerate()
                .filter(|(_, s)| {
                    let moved = (0..6)
                        .map(|k| (s.point[k] - s.normal_at[k]).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    moved > RAY_NORMAL_REUSE * radial_length(&s.point)
                })
                .map(|(i, _)| i)
                .collect();
            let queries_stale: Vec<Pose6> = stale.iter().map(|&i| queries[i]).collect();
            let fresh = self.ray_surface(&queries_stale)?;
            let mut surface = surface;
            for (&i, point) in stale.iter().zip(fresh) {
                surface[i] = point;
            }
            return Ok(surface);
        }
        // From where the kept normal was taken, so small moves do not add up.
        let stale: Vec<usize> = surface
            .iter()
            .enumerate()
            .filter(|(_, s)| {
                (0..6)
                    .map(|k| (s.point[k] - s.normal_at[k]).abs())
                    .sum::<f64>()
                    > NORMAL_REUSE_MM_DEG
            })
            .map(|(i, _)| i)
            .collect();
        let guesses: Vec<nalgebra::Vector6<f64>> = stale
            .iter()
            .map(|&i| self.scaled_normal(&surface[i].normal))
            .collect();
        let points: Vec<Pose6> = surface.iter().map(|s| s.point).collect();
        let kept = surface.into_iter().map(Some).collect();
        self.normals_from_guesses(queries, &points, &stale, &guesses, kept)
    }

    fn name(&self) -> &'static str {
        "mlp"
    }

    /// The training metric, stored with the weights.
    fn metric(&self) -> MetricScale {
        self.scale
    }
}

#[cfg(test)]
mod tests;
