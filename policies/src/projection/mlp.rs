//! Learned projection: an MLP (candle) from a pose to its nearest manifold pose.
//!
//! As in the paper, training inputs are manifold poses composed with a bounded uniform
//! random offset (`T_input = T_M * dT`) and the targets are their exact nearest
//! neighbours (kd-tree). The network sees inputs standardised per dimension and predicts
//! the correction `target - input` (a residual form: the identity is free, so the
//! network's capacity goes to the correction); the output is still a pose.
//! Weights are initialised from a seeded ChaCha stream (candle's CPU RNG cannot be
//! seeded), so a training run is reproducible from its config.

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Module, Optimizer, ParamsAdamW, SGD};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::kdtree::KdProjection;
use super::{MetricScale, Projection, ProjectionError};
use crate::manifold::Pose6;
use crate::pose::PoseVec;
use crate::store::{self, TensorData};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    Relu,
    Gelu,
    Tanh,
    Silu,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OptimizerKind {
    /// Adam (AdamW with zero weight decay), as in the paper.
    Adam,
    Sgd,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MlpConfig {
    pub hidden_layers: usize,
    pub width: usize,
    pub activation: Activation,
    pub optimizer: OptimizerKind,
    pub learning_rate: f64,
    pub batch_size: usize,
    pub epochs: usize,
    /// Bound of the uniform training-input offset: translation (mm) and rotation (deg).
    pub offset_mm: f64,
    pub offset_deg: f64,
    pub seed: u64,
}

impl Default for MlpConfig {
    fn default() -> Self {
        Self {
            hidden_layers: 4,
            width: 256,
            activation: Activation::Relu,
            optimizer: OptimizerKind::Adam,
            learning_rate: 1e-3,
            batch_size: 1024,
            epochs: 30,
            offset_mm: 1.0,
            offset_deg: 1.0,
            seed: 0,
        }
    }
}

impl MlpConfig {
    pub fn validate(&self) -> Result<(), ProjectionError> {
        let bad = |field: &str, message: &str| {
            Err(ProjectionError::Config {
                field: format!("projection.mlp.{field}"),
                message: message.into(),
            })
        };
        if self.width == 0 {
            return bad("width", "must be at least 1");
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1");
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad("learning_rate", "must be a positive number");
        }
        if !(self.offset_mm >= 0.0 && self.offset_deg >= 0.0) {
            return bad("offset_mm", "offsets must be non-negative");
        }
        Ok(())
    }

    /// Number of trainable parameters.
    pub fn parameters(&self) -> usize {
        let mut dims = vec![6];
        dims.extend(std::iter::repeat_n(self.width, self.hidden_layers));
        dims.push(6);
        dims.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }
}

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

/// Training statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    pub steps: usize,
    /// Mean squared error (scaled metric units) of the last epoch.
    pub final_loss: f64,
}

/// `pose * offset` for a uniform random offset within the bounds.
pub fn offset_pose(rng: &mut ChaCha8Rng, pose: &Pose6, offset_mm: f64, offset_deg: f64) -> Pose6 {
    let mut u = |b: f64| {
        if b > 0.0 {
            rng.random_range(-b..=b)
        } else {
            0.0
        }
    };
    let delta = PoseVec([
        u(offset_mm),
        u(offset_mm),
        u(offset_mm),
        u(offset_deg),
        u(offset_deg),
        u(offset_deg),
    ]);
    PoseVec::from_isometry(&(PoseVec(*pose).to_isometry() * delta.to_isometry())).0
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

    /// Standardised corrections `(target - input) / std`.
    fn corrections(&self, inputs: &[Pose6], targets: &[Pose6]) -> Result<Tensor, ProjectionError> {
        let flat: Vec<f32> = inputs
            .iter()
            .zip(targets)
            .flat_map(|(i, t)| (0..6).map(move |k| ((t[k] - i[k]) / self.std[k]) as f32))
            .collect();
        Ok(Tensor::from_vec(flat, (inputs.len(), 6), &self.device)?)
    }

    /// Trains on `kd`'s manifold; `progress(epoch, loss)` after each epoch.
    pub fn train(
        config: MlpConfig,
        kd: &KdProjection,
        scale: &MetricScale,
        progress: &mut dyn FnMut(usize, f64),
    ) -> Result<(Self, TrainReport), ProjectionError> {
        let poses = kd.poses();
        let n = poses.len() as f64;
        let mean: [f64; 6] = std::array::from_fn(|k| poses.iter().map(|p| p[k]).sum::<f64>() / n);
        let std: [f64; 6] = std::array::from_fn(|k| {
            let var = poses.iter().map(|p| (p[k] - mean[k]).powi(2)).sum::<f64>() / n;
            var.sqrt().max(1e-3)
        });
        let model = Self::new(config.clone(), mean, std)?;
        let vars: Vec<Var> = model
            .layers
            .iter()
            .flat_map(|l| [l.weight.clone(), l.bias.clone()])
            .collect();
        let mut optimizer: Box<dyn FnMut(&Tensor, f64) -> candle_core::Result<()>> =
            match config.optimizer {
                OptimizerKind::Adam => {
                    let mut opt = AdamW::new(
                        vars,
                        ParamsAdamW {
                            lr: config.learning_rate,
                            weight_decay: 0.0,
                            ..ParamsAdamW::default()
                        },
                    )?;
                    Box::new(move |loss, lr| {
                        opt.set_learning_rate(lr);
                        opt.backward_step(loss)
                    })
                }
                OptimizerKind::Sgd => {
                    let mut opt = SGD::new(vars, config.learning_rate)?;
                    Box::new(move |loss, lr| {
                        opt.set_learning_rate(lr);
                        opt.backward_step(loss)
                    })
                }
            };
        // The loss weights each dimension by the metric scale, in standardised units.
        let weight: Vec<f32> = (0..6)
            .map(|k| (scale.0[k] * std[k]).powi(2) as f32)
            .collect();
        let weight = Tensor::from_vec(weight, (1, 6), &model.device)?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed.wrapping_add(1));
        let batches_per_epoch = poses.len().div_ceil(config.batch_size);
        let total_steps = (batches_per_epoch * config.epochs).max(1);
        let mut step = 0;
        let mut final_loss = f64::NAN;
        for epoch in 0..config.epochs {
            let inputs: Vec<Pose6> = poses
                .iter()
                .map(|p| offset_pose(&mut rng, p, config.offset_mm, config.offset_deg))
                .collect();
            let targets: Vec<Pose6> = inputs.iter().map(|q| kd.nearest(q)).collect();
            let mut order: Vec<usize> = (0..inputs.len()).collect();
            order.shuffle(&mut rng);
            let (mut loss_sum, mut count) = (0.0, 0usize);
            for chunk in order.chunks(config.batch_size) {
                let batch_in: Vec<Pose6> = chunk.iter().map(|&i| inputs[i]).collect();
                let batch_target: Vec<Pose6> = chunk.iter().map(|&i| targets[i]).collect();
                let x = model.standardise(&batch_in)?;
                let y = model.corrections(&batch_in, &batch_target)?;
                let err = (model.forward(&x)? - y)?;
                let loss = err.sqr()?.broadcast_mul(&weight)?.sum(1)?.mean_all()?;
                // Cosine decay to a tenth of the initial rate.
                let progress_frac = step as f64 / total_steps as f64;
                let lr = config.learning_rate
                    * (0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * progress_frac).cos()));
                optimizer(&loss, lr)?;
                loss_sum += f64::from(loss.to_scalar::<f32>()?) * chunk.len() as f64;
                count += chunk.len();
                step += 1;
            }
            final_loss = loss_sum / count.max(1) as f64;
            progress(epoch + 1, final_loss);
        }
        Ok((
            model,
            TrainReport {
                steps: step,
                final_loss,
            },
        ))
    }

    pub fn save(
        &self,
        path: &Path,
        extra: &BTreeMap<String, String>,
    ) -> Result<(), ProjectionError> {
        let mut tensors = BTreeMap::new();
        for (i, layer) in self.layers.iter().enumerate() {
            for (name, var) in [("weight", &layer.weight), ("bias", &layer.bias)] {
                let t = var.as_tensor();
                tensors.insert(
                    format!("layer{i}.{name}"),
                    store::Tensor {
                        shape: t.dims().to_vec(),
                        data: TensorData::F32(t.flatten_all()?.to_vec1::<f32>()?),
                    },
                );
            }
        }
        for (name, values) in [("norm.mean", self.mean), ("norm.std", self.std)] {
            tensors.insert(
                name.into(),
                store::Tensor {
                    shape: vec![6],
                    data: TensorData::F64(values.to_vec()),
                },
            );
        }
        let mut metadata = extra.clone();
        metadata.insert(
            "config".into(),
            serde_json::to_string(&self.config).map_err(|e| ProjectionError::Mlp(e.to_string()))?,
        );
        store::write(path, &tensors, &metadata).map_err(|e| ProjectionError::Mlp(e.to_string()))
    }

    /// Builds the model from the file's config, then loads its weights into it.
    pub fn load(path: &Path) -> Result<(Self, BTreeMap<String, String>), ProjectionError> {
        let (tensors, metadata) =
            store::read(path).map_err(|e| ProjectionError::Mlp(e.to_string()))?;
        let bad = |what: String| ProjectionError::Mlp(format!("{}: {what}", path.display()));
        let config: MlpConfig = serde_json::from_str(
            metadata
                .get("config")
                .ok_or_else(|| bad("no config".into()))?,
        )
        .map_err(|e| bad(format!("config: {e}")))?;
        let norm = |name: &str| -> Result<[f64; 6], ProjectionError> {
            match tensors.get(name) {
                Some(store::Tensor {
                    data: TensorData::F64(v),
                    ..
                }) if v.len() == 6 => Ok([v[0], v[1], v[2], v[3], v[4], v[5]]),
                _ => Err(bad(format!("missing {name}"))),
            }
        };
        let model = Self::new(config, norm("norm.mean")?, norm("norm.std")?)?;
        for (i, layer) in model.layers.iter().enumerate() {
            for (name, var) in [("weight", &layer.weight), ("bias", &layer.bias)] {
                let key = format!("layer{i}.{name}");
                match tensors.get(&key) {
                    Some(store::Tensor {
                        shape,
                        data: TensorData::F32(v),
                    }) if shape.as_slice() == var.dims() => {
                        var.set(&Tensor::from_vec(
                            v.clone(),
                            shape.as_slice(),
                            &model.device,
                        )?)?;
                    }
                    _ => {
                        return Err(bad(format!(
                            "{key} missing or of the wrong shape for the config"
                        )));
                    }
                }
            }
        }
        Ok((model, metadata))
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

    fn name(&self) -> &'static str {
        "mlp"
    }
}
