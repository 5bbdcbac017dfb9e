//! Learned projection: an MLP (candle) from a pose to its nearest manifold pose.
//!
//! As in the paper, training inputs are manifold poses composed with a bounded uniform
//! random offset (`T_input = T_M * dT`) and the targets are their exact nearest
//! neighbours (kd-tree). The network sees inputs standardised per dimension and predicts
//! the correction `target - input` (a residual form: the identity is free, so the
//! network's capacity goes to the correction); the output is still a pose.
//! Weights are initialised from a seeded ChaCha stream (candle's CPU RNG cannot be
//! seeded), so a training run is reproducible from its config.

mod config;
mod storage;
mod train;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::Module;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use config::{Activation, MlpConfig, OptimizerKind};
pub use train::TrainReport;

use super::{Projection, ProjectionError, SurfacePoint};
use crate::manifold::Pose6;

/// How far (mm + deg, in the pose metric's units) a query's projection may move from the
/// point its normal was differentiated at before it is differentiated again. The normal is the
/// surface's at the projection; within this the manifold's facets are flat to the
/// differences' own accuracy, and a registration's later iterations move far less, so
/// they pay one forward pass per query instead of seven.
pub const NORMAL_REUSE_MM_DEG: f64 = 0.05;

struct Layer {
    weight: Var,
    bias: Var,
}

pub struct MlpProjection {
    config: MlpConfig,
    layers: Vec<Layer>,
    /// Per-dimension standardisation of inputs and of the predicted correction.
    mean: [f64; 6],
    std: [f64; 6],
    device: Device,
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
    pub fn new(config: MlpConfig, mean: [f64; 6], std: [f64; 6]) -> Result<Self, ProjectionError> {
        config.validate()?;
        let device = Device::Cpu;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let mut dims = vec![6];
        dims.extend(std::iter::repeat_n(config.width, config.hidden_layers));
        dims.push(6);
        let mut layers = Vec::with_capacity(dims.len() - 1);
        for w in dims.windows(2) {
            let (fan_in, fan_out) = (w[0], w[1]);
            let bound = (6.0 / fan_in as f64).sqrt() as f32;
            let weights: Vec<f32> = (0..fan_in * fan_out)
                .map(|_| rng.random_range(-bound..=bound))
                .collect();
            let weight = Var::from_tensor(&Tensor::from_vec(weights, (fan_out, fan_in), &device)?)?;
            let bias = Var::from_tensor(&Tensor::zeros(fan_out, DType::F32, &device)?)?;
            layers.push(Layer { weight, bias });
        }
        Ok(Self {
            config,
            layers,
            mean,
            std,
            device,
        })
    }

    pub fn config(&self) -> &MlpConfig {
        &self.config
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor, ProjectionError> {
        let mut h = x.clone();
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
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
        let out = self
            .forward(&self.standardise(queries)?)?
            .to_vec2::<f32>()?;
        Ok(queries
            .iter()
            .zip(out)
            .map(|(q, d)| std::array::from_fn(|k| q[k] + f64::from(d[k]) * self.std[k]))
            .collect())
    }

    /// The projection from one forward pass; the normal is the previous evaluation's
    /// where the projection has moved less than [`NORMAL_REUSE_MM_DEG`], else
    /// differentiated afresh ([`Projection::project_onto_surface`]).
    fn project_onto_surface_near(
        &self,
        queries: &[Pose6],
        previous: &[SurfacePoint],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        if previous.len() != queries.len() {
            return self.project_onto_surface(queries);
        }
        let points = self.project(queries)?;
        // From where the kept normal was taken, so small moves do not add up.
        let moved = |i: usize| {
            (0..6)
                .map(|k| (points[i][k] - previous[i].normal_at[k]).abs())
                .sum::<f64>()
        };
        let stale: Vec<usize> = (0..queries.len())
            .filter(|&i| moved(i) > NORMAL_REUSE_MM_DEG)
            .collect();
        let stale_queries: Vec<Pose6> = stale.iter().map(|&i| queries[i]).collect();
        let mut fresh = self.project_onto_surface(&stale_queries)?.into_iter();
        let mut surface: Vec<SurfacePoint> = points
            .iter()
            .zip(previous)
            .map(|(point, before)| SurfacePoint {
                point: *point,
                normal: before.normal,
                normal_at: before.normal_at,
            })
            .collect();
        for &i in &stale {
            if let Some(differentiated) = fresh.next() {
                surface[i] = differentiated;
            }
        }
        Ok(surface)
    }

    fn name(&self) -> &'static str {
        "mlp"
    }
}
