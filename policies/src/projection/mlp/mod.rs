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

pub use config::{Activation, MlpConfig, NormalSource, OptimizerKind};
pub use train::TrainReport;

use super::{
    DIFFERENCE_STEP, MetricScale, Projection, ProjectionError, SurfacePoint,
    normals_by_differences, surface_by_differences,
};
use crate::manifold::Pose6;

/// How far (mm + deg, in the pose metric's units) a query's projection may move from the
/// point its normal was differentiated at before it is differentiated again. The normal is the
/// surface's at the projection; within this the manifold's facets are flat to the
/// differences' own accuracy, and a registration's later iterations move far less, so
/// they pay one forward pass per query instead of seven.
pub const NORMAL_REUSE_MM_DEG: f64 = 0.05;

/// The least `|(I - J) n|` for which one power step from a kept normal `n` is taken as
/// the new normal. For a projection onto a flat facet `(I - J) n` is the new normal
/// scaled by its cosine with `n`; below this the kept normal lies too near the new
/// tangent space (the projection crossed onto another facet) and the normal is
/// differentiated in full.
pub const POWER_STEP_MIN_COSINE: f64 = 0.5;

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
        dims.push(6);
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

    /// One power step of `I - J` from each kept normal (one pass per query): for a
    /// nearest-point map `I - J` is the projector onto the normal, so one step turns a
    /// normal taken nearby into the one here. `None` where the step is shorter than
    /// [`POWER_STEP_MIN_COSINE`] (the kept normal is no guide; differentiate in full).
    fn normals_stepped(
        &self,
        queries: &[Pose6],
        points: &[Pose6],
        kept: &[[f64; 6]],
    ) -> Result<Vec<Option<[f64; 6]>>, ProjectionError> {
        let s = self.scale.0;
        let starts: Vec<nalgebra::Vector6<f64>> = kept
            .iter()
            .map(|n| {
                // A pose-coordinate normal S n_s back to the scaled metric's n_s.
                let w = nalgebra::Vector6::from_fn(|i, _| n[i] / s[i]);
                w / w.norm().max(f64::MIN_POSITIVE)
            })
            .collect();
        let moved: Vec<Pose6> = queries
            .iter()
            .zip(&starts)
            .map(|(q, w)| std::array::from_fn(|k| q[k] + DIFFERENCE_STEP * w[k] / s[k]))
            .collect();
        let projected = self.project(&moved)?;
        Ok(projected
            .iter()
            .zip(points)
            .zip(&starts)
            .map(|((row, p), w)| {
                let along =
                    nalgebra::Vector6::from_fn(|i, _| s[i] * (row[i] - p[i]) / DIFFERENCE_STEP);
                let stepped = w - along;
                let length = stepped.norm();
                (length >= POWER_STEP_MIN_COSINE)
                    .then(|| self.scale.pose_normal((stepped / length).into()))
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
        let mut h = x.clone();
        let last = layers.len().saturating_sub(1);
        for (i, layer) in layers.iter().enumerate() {
            let linear = candle_nn::Linear::new(
                layer.weight.as_tensor().clone(),
                Some(layer.bias.as_tensor().clone()),
            );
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

    fn standardise(&self, poses: &[Pose6]) -> Result<Tensor, ProjectionError> {
        let flat: Vec<f32> = poses
            .iter()
            .flat_map(|p| (0..6).map(move |k| ((p[k] - self.mean[k]) / self.std[k]) as f32))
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
        Ok(queries
            .iter()
            .zip(out)
            .map(|(q, d)| std::array::from_fn(|k| q[k] + f64::from(d[k]) * self.std[k]))
            .collect())
    }

    /// The projection and the learned normal (a pass of each network), or with
    /// [`NormalSource::Jacobian`] the normal by differences of the projection.
    fn project_onto_surface(
        &self,
        queries: &[Pose6],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        match self.config.normals {
            NormalSource::Learned => Ok(self
                .project(queries)?
                .into_iter()
                .zip(self.learned_normals(queries)?)
                .map(|(point, normal)| SurfacePoint::new(point, normal))
                .collect()),
            NormalSource::Jacobian => {
                surface_by_differences(|batch| self.project(batch), queries, &self.scale)
            }
        }
    }

    /// With learned normals, [`Self::project_onto_surface`]. With the Jacobian's: the
    /// projection from one forward pass; the normal is the previous evaluation's where the
    /// projection has moved less than [`NORMAL_REUSE_MM_DEG`] from where that normal was
    /// taken, else one power step from it (one more pass), else, where the step says the
    /// previous normal is no guide, differentiated in full.
    fn project_onto_surface_near(
        &self,
        queries: &[Pose6],
        previous: &[SurfacePoint],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        if self.config.normals == NormalSource::Learned || previous.len() != queries.len() {
            return self.project_onto_surface(queries);
        }
        let points = self.project(queries)?;
        // From where the kept normal was taken, so small moves do not add up.
        let moved = |i: usize| {
            (0..6)
                .map(|k| (points[i][k] - previous[i].normal_at[k]).abs())
                .sum::<f64>()
        };
        let mut surface: Vec<SurfacePoint> = points
            .iter()
            .zip(previous)
            .map(|(point, before)| SurfacePoint {
                point: *point,
                normal: before.normal,
                normal_at: before.normal_at,
                search: None,
            })
            .collect();
        let stale: Vec<usize> = (0..queries.len())
            .filter(|&i| moved(i) > NORMAL_REUSE_MM_DEG)
            .collect();
        let pick = |from: &[Pose6], which: &[usize]| -> Vec<Pose6> {
            which.iter().map(|&i| from[i]).collect()
        };
        let kept: Vec<[f64; 6]> = stale.iter().map(|&i| previous[i].normal).collect();
        let stepped =
            self.normals_stepped(&pick(queries, &stale), &pick(&points, &stale), &kept)?;
        let mut lost = Vec::new();
        for (&i, normal) in stale.iter().zip(stepped) {
            match normal {
                Some(normal) => surface[i] = SurfacePoint::new(points[i], normal),
                None => lost.push(i),
            }
        }
        let differentiated = normals_by_differences(
            |batch| self.project(batch),
            &pick(queries, &lost),
            &pick(&points, &lost),
            &self.scale,
        )?;
        for (&i, normal) in lost.iter().zip(differentiated) {
            surface[i] = SurfacePoint::new(points[i], normal);
        }
        Ok(surface)
    }

    fn name(&self) -> &'static str {
        "mlp"
    }

    /// The training metric, stored with the weights.
    fn metric(&self) -> MetricScale {
        self.scale
    }
}
