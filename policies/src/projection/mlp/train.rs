//! Training on kd-tree targets: manifold poses with bounded random offsets as inputs,
//! their exact nearest neighbours as targets, a metric-weighted squared error on the
//! standardised correction, cosine learning-rate decay.

use candle_core::{Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, SGD};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{MlpConfig, MlpHead, MlpProjection, MlpTargets, NormalSource, OptimizerKind};
use crate::manifold::Pose6;
use crate::pose::offset_pose;
use crate::projection::exact::ExactProjection;
use crate::projection::kdtree::KdProjection;
use crate::projection::{MetricScale, Projection, ProjectionError};

/// How many epochs' inputs and boundary targets are drawn; later epochs reuse them.
/// Each costs 80,000 bisections on the default manifold (about as long as an epoch's
/// training); two keep the inputs varied at a fraction of fifteen's cost.
const BOUNDARY_POOLS: usize = 2;

/// An epoch's targets and its inputs, each paired with the manifold pose it was offset
/// from.
type Epoch = (Targets, Vec<(Pose6, Pose6)>);

/// An epoch's training targets, one per input.
enum Targets {
    /// The projections themselves (the correction head learns `target - input`).
    Poses(Vec<Pose6>),
    /// The boundary's distance in each input's direction, `None` where its ray never
    /// meets the block (left out of the loss; the ray-radius head).
    Radii(Vec<Option<f64>>),
}

/// Training statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    pub steps: usize,
    /// Mean squared error (scaled metric units) of the last epoch.
    pub final_loss: f64,
    /// The learned normal network's last-epoch mean squared error (unit normals), if it
    /// has one.
    pub normal_loss: Option<f64>,
}

impl MlpProjection {
    /// Standardised corrections `(target - input) / std`.
    fn corrections(&self, inputs: &[Pose6], targets: &[Pose6]) -> Result<Tensor, ProjectionError> {
        let flat: Vec<f32> = inputs
            .iter()
            .zip(targets)
            .flat_map(|(i, t)| (0..6).map(move |k| ((t[k] - i[k]) / self.std[k]) as f32))
            .collect();
        Ok(Tensor::from_vec(flat, (inputs.len(), 6), &self.device)?)
    }

    /// Trains on `kd`'s manifold (its samples are the inputs' centres); the targets are
    /// `kd`'s nearest samples or, with [`MlpTargets::Boundary`], `boundary`'s points.
    /// `progress(epoch, loss)` after each epoch.
    pub fn train(
        config: MlpConfig,
        kd: &KdProjection,
        boundary: Option<&ExactProjection>,
        scale: &MetricScale,
        progress: &mut dyn FnMut(usize, f64),
    ) -> Result<(Self, TrainReport), ProjectionError> {
        let target_map: &(dyn Fn(&[(Pose6, Pose6)]) -> Result<Targets, ProjectionError> + Sync) =
            match (config.targets, config.head, boundary) {
                (MlpTargets::NearestSample, _, _) => {
                    &|pairs| Ok(Targets::Poses(kd.nearest_all(pairs)))
                }
                (MlpTargets::Boundary, head, Some(exact)) => &move |pairs| {
                    let inputs: Vec<Pose6> = pairs.iter().map(|(input, _)| *input).collect();
                    Ok(match head {
                        MlpHead::Correction => Targets::Poses(exact.project(&inputs)?),
                        MlpHead::RayRadius => Targets::Radii(exact.ray_radii(&inputs)),
                    })
                },
                (MlpTargets::Boundary, _, None) => {
                    return Err(ProjectionError::Config {
                        field: "projection.mlp.targets".into(),
                        message: "boundary targets need the part's geometry (internal error: \
                                  no exact projection was given to the training)"
                            .into(),
                    });
                }
            };
        let poses = kd.poses();
        let n = poses.len() as f64;
        let mean: [f64; 6] = std::array::from_fn(|k| poses.iter().map(|p| p[k]).sum::<f64>() / n);
        let std: [f64; 6] = std::array::from_fn(|k| {
            let var = poses.iter().map(|p| (p[k] - mean[k]).powi(2)).sum::<f64>() / n;
            var.sqrt().max(1e-3)
        });
        let model = Self::new(config.clone(), mean, std, *scale)?;
        let vars: Vec<Var> = model
            .layers
            .iter()
            .flat_map(|l| [l.weight.clone(), l.bias.clone()])
            .collect();
        let mut optimizer = optimiser(&config, vars)?;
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
        // Inputs and their pairing with the manifold pose each was offset from (which
        // bounds the kd-tree search).
        let draw = |rng: &mut ChaCha8Rng| -> Vec<(Pose6, Pose6)> {
            poses
                .iter()
                .map(|p| {
                    let input = offset_pose(rng, p, config.offset_mm, config.offset_deg);
                    let input =
                        if config.pivoted_share > 0.0 && rng.random_bool(config.pivoted_share) {
                            super::pivoted(&input, rng.random_range(0.0..=1.0))
                        } else {
                            input
                        };
                    (input, *p)
                })
                .collect()
        };
        // Boundary targets cost bisections each: the first BOUNDARY_POOLS epochs' inputs
        // and targets are kept and the later epochs go round them again.
        let fresh =
            |epoch: usize| config.targets == MlpTargets::NearestSample || epoch < BOUNDARY_POOLS;
        let mut pools: Vec<std::sync::Arc<Epoch>> = Vec::new();
        let first = draw(&mut rng);
        let mut next_epoch = Some(std::sync::Arc::new((target_map(&first)?, first)));
        for epoch in 0..config.epochs {
            let Some(this_epoch) = next_epoch.take() else {
                break;
            };
            if fresh(epoch) && config.targets == MlpTargets::Boundary {
                pools.push(this_epoch.clone());
            }
            let (targets, pairs) = &*this_epoch;
            let mut order: Vec<usize> = (0..pairs.len()).collect();
            order.shuffle(&mut rng);
            // The next epoch's targets are searched while this one trains; the random
            // stream is drawn in the same order as a sequential loop would.
            let following = (epoch + 1 < config.epochs && fresh(epoch + 1)).then(|| draw(&mut rng));
            let (epoch_loss, found) = std::thread::scope(|scope| {
                let search = following.map(|next| scope.spawn(move || (target_map(&next), next)));
                let (mut loss_sum, mut count) = (0.0, 0usize);
                let mut train = || -> Result<f64, ProjectionError> {
                    for chunk in order.chunks(config.batch_size) {
                        let batch_in: Vec<Pose6> = chunk.iter().map(|&i| pairs[i].0).collect();
                        let x = model.standardise(&batch_in)?;
                        let err = match targets {
                            Targets::Poses(targets) => {
                                let batch_target: Vec<Pose6> =
                                    chunk.iter().map(|&i| targets[i]).collect();
                                let y = model.corrections(&batch_in, &batch_target)?;
                                (model.forward(&x)? - y)?.sqr()?.broadcast_mul(&weight)?
                            }
                            Targets::Radii(radii) => {
                                let (y, mask): (Vec<f32>, Vec<f32>) = chunk
                                    .iter()
                                    .map(|&i| radii[i].map_or((0.0, 0.0), |r| (r as f32, 1.0)))
                                    .unzip();
                                let kept = mask.iter().sum::<f32>().max(1.0);
                                let rows = chunk.len();
                                let y = Tensor::from_vec(y, (rows, 1), &model.device)?;
                                let mask = Tensor::from_vec(mask, (rows, 1), &model.device)?;
                                // Scaled so the mean below is over the rays that meet.
                                ((model.forward(&x)? - y)?.sqr()? * mask)?
                                    .affine(f64::from(rows as f32 / kept), 0.0)?
                            }
                        };
                        let loss = err.sum(1)?.mean_all()?;
                        optimizer(&loss, cosine_rate(config.learning_rate, step, total_steps))?;
                        loss_sum += f64::from(loss.to_scalar::<f32>()?) * chunk.len() as f64;
                        count += chunk.len();
                        step += 1;
                    }
                    Ok(loss_sum / count.max(1) as f64)
                };
                let epoch_loss = train();
                let found = search.map(|handle| match handle.join() {
                    Ok(found) => found,
                    Err(panic) => std::panic::resume_unwind(panic),
                });
                (epoch_loss, found)
            });
            final_loss = epoch_loss?;
            next_epoch = match found {
                Some((targets, next)) => Some(std::sync::Arc::new((targets?, next))),
                None => pools.get((epoch + 1) % pools.len().max(1)).cloned(),
            };
            progress(epoch + 1, final_loss);
        }
        let normal_loss = match config.normals {
            NormalSource::Learned => Some(model.train_normals(kd, &config)?),
            NormalSource::Jacobian => None,
        };
        Ok((
            model,
            TrainReport {
                steps: step,
                final_loss,
                normal_loss,
            },
        ))
    }

    /// Trains the normal network on inputs drawn as the projection's are (their own
    /// stream): the target is the unit normal (pose coordinates) of the kd-tree's plane at
    /// each input's nearest sample, turned to face away from the aligned pose at its depth
    /// (the contact boundary is met along rays from there, so the sign is the same on
    /// both sides of the surface and along it). Returns the last epoch's mean squared
    /// error.
    fn train_normals(&self, kd: &KdProjection, config: &MlpConfig) -> Result<f64, ProjectionError> {
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed.wrapping_add(3));
        let inputs: Vec<Pose6> = kd
            .poses()
            .iter()
            .map(|p| offset_pose(&mut rng, p, config.offset_mm, config.offset_deg))
            .collect();
        let targets: Vec<[f64; 6]> = kd
            .project_onto_surface(&inputs)?
            .iter()
            .map(|s| outward(s.normal, &s.point))
            .collect();
        let vars: Vec<Var> = self
            .normal_layers
            .iter()
            .flat_map(|l| [l.weight.clone(), l.bias.clone()])
            .collect();
        let mut optimizer = optimiser(config, vars)?;
        let mut order: Vec<usize> = (0..inputs.len()).collect();
        let total_steps = (inputs.len().div_ceil(config.batch_size) * config.normal_epochs).max(1);
        let mut step = 0;
        let mut last_loss = f64::NAN;
        for _ in 0..config.normal_epochs {
            order.shuffle(&mut rng);
            let (mut loss_sum, mut count) = (0.0, 0usize);
            for chunk in order.chunks(config.batch_size) {
                let batch: Vec<Pose6> = chunk.iter().map(|&i| inputs[i]).collect();
                let target: Vec<f32> = chunk
                    .iter()
                    .flat_map(|&i| targets[i].map(|v| v as f32))
                    .collect();
                let target = Tensor::from_vec(target, (chunk.len(), 6), &self.device)?;
                let err = (self.normal_forward(&self.standardise(&batch)?)? - target)?;
                let loss = err.sqr()?.sum(1)?.mean_all()?;
                optimizer(&loss, cosine_rate(config.learning_rate, step, total_steps))?;
                loss_sum += f64::from(loss.to_scalar::<f32>()?) * chunk.len() as f64;
                count += chunk.len();
                step += 1;
            }
            last_loss = loss_sum / count.max(1) as f64;
        }
        Ok(last_loss)
    }
}

/// One optimisation step on a loss at a learning rate.
type Step = Box<dyn FnMut(&Tensor, f64) -> candle_core::Result<()>>;

/// The configured optimiser (Adam as AdamW without weight decay, or SGD) over `vars`.
fn optimiser(config: &MlpConfig, vars: Vec<Var>) -> Result<Step, ProjectionError> {
    Ok(match config.optimizer {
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
    })
}

/// The learning rate at `step` of `total`: cosine decay from `base` to a tenth of it.
fn cosine_rate(base: f64, step: usize, total: usize) -> f64 {
    let progress = step as f64 / total.max(1) as f64;
    base * (0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos()))
}

/// `normal` (at the surface point `at`) with the sign that faces away from the aligned
/// pose at `at`'s depth: positive along `at`'s offset from it in every coordinate but z.
fn outward(normal: [f64; 6], at: &Pose6) -> [f64; 6] {
    let along: f64 = (0..6).filter(|&k| k != 2).map(|k| normal[k] * at[k]).sum();
    if along < 0.0 {
        normal.map(|x| -x)
    } else {
        normal
    }
}
