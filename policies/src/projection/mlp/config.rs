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

/// Where the MLP's normals come from (for the point-to-plane solver).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NormalSource {
    /// A second, small network trained on the kd-tree's plane normal at each training
    /// input's nearest sample: one pass beside the projection's.
    Learned,
    /// The projection network's own Jacobian (`I - sym(J)`), by forward differences:
    /// six more passes per normal, and on a network whose Jacobian is not a
    /// projection's (the extrusion's) a poor guide (docs/manifold.md).
    Jacobian,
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
    /// The normals' source, and the learned normal network's width (two hidden layers)
    /// and training epochs.
    pub normals: NormalSource,
    pub normal_width: usize,
    pub normal_epochs: usize,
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
            // The learned normals take half the network rows or less, but in trials their
            // registrations were less accurate (docs/manifold.md).
            normals: NormalSource::Jacobian,
            normal_width: 64,
            normal_epochs: 20,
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
        if self.normals == NormalSource::Learned && self.normal_width == 0 {
            return bad("normal_width", "must be at least 1 with learned normals");
        }
        Ok(())
    }

    /// Number of trainable parameters.
    pub fn parameters(&self) -> usize {
        let mut dims = vec![6];
        dims.extend(std::iter::repeat_n(self.width, self.hidden_layers));
        dims.push(6);
        let count = |dims: &[usize]| -> usize { dims.windows(2).map(|w| w[0] * w[1] + w[1]).sum() };
        count(&dims)
            + match self.normals {
                NormalSource::Learned => count(&self.normal_dims()),
                NormalSource::Jacobian => 0,
            }
    }

    /// The learned normal network's layer sizes, input first: two hidden layers.
    pub(crate) fn normal_dims(&self) -> Vec<usize> {
        vec![6, self.normal_width, self.normal_width, 6]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normals_settings_round_trip_and_a_file_without_them_reads_as_the_jacobian() {
        let learned = MlpConfig {
            normals: NormalSource::Learned,
            normal_width: 32,
            ..MlpConfig::default()
        };
        let text = serde_json::to_string(&learned).expect("serialises");
        assert!(text.contains("\"normals\":\"learned\"") && text.contains("\"normal_width\":32"));
        let back: MlpConfig = serde_json::from_str(&text).expect("parses");
        assert_eq!(back, learned);
        // A network stored before the settings existed.
        let older: MlpConfig = serde_json::from_str(r#"{"width": 256}"#).expect("parses");
        assert_eq!(older.normals, NormalSource::Jacobian);
    }
}
