//! The MLP's shape and training settings (scenario `projection.mlp`).

use serde::{Deserialize, Serialize};

use crate::projection::ProjectionError;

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
            // 15 epochs at 3e-3 match 30 at 1e-3 on held-out error (docs/manifold.md) in
            // half the time.
            learning_rate: 3e-3,
            batch_size: 1024,
            epochs: 15,
            // Registration queries lie within the observations' scatter about M; inputs
            // within +-0.5 of it fit better there than +-1 (docs/manifold.md).
            offset_mm: 0.5,
            offset_deg: 0.5,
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
