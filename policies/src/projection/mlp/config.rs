//! The MLP's shape and training settings (scenario `projection.mlp`).

use serde::{Deserialize, Serialize};

use crate::projection::ProjectionError;
use crate::ranges::{Fields, Ranged, TILT_DEG, between, positive};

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

/// What the network is trained to output for an input pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MlpTargets {
    /// The nearest of the sampled manifold's poses (kd-tree), as in the paper: between
    /// samples the target jumps from one to the next, so the network learns a step
    /// function's smoothing.
    #[default]
    NearestSample,
    /// The point of the exact contact boundary (the part's geometry) that the exact
    /// projection gives: a continuous function of the input, which a network can fit.
    Boundary,
}

impl MlpTargets {
    pub fn is_nearest_sample(&self) -> bool {
        *self == Self::NearestSample
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::NearestSample => "nearest_sample",
            Self::Boundary => "boundary",
        }
    }
}

/// What the network's output stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MlpHead {
    /// Six numbers, the correction from the input to its projection (the paper's
    /// pose-to-pose map, in residual form).
    #[default]
    Correction,
    /// One number from the query's direction and depth alone: how far from the aligned
    /// pose at that depth the boundary lies in that direction (mm + deg). The network sees
    /// the unit direction (every coordinate but z) and the depth, not the query's
    /// distance, so it learns the clearance region's shape, a function of five
    /// dimensions, and the projection scales the query's offset to it. Needs
    /// [`MlpTargets::Boundary`].
    RayRadius,
}

impl MlpHead {
    pub fn is_correction(&self) -> bool {
        *self == Self::Correction
    }

    /// The network's output width.
    pub fn outputs(self) -> usize {
        match self {
            Self::Correction => 6,
            Self::RayRadius => 1,
        }
    }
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
    /// What the network learns to output (the paper's nearest sample by default). Left
    /// out of the serialised config at its default, so networks trained before it existed
    /// keep their cache entries.
    #[serde(skip_serializing_if = "MlpTargets::is_nearest_sample")]
    pub targets: MlpTargets,
    /// What the output stands for (the paper's six-number correction by default).
    #[serde(skip_serializing_if = "MlpHead::is_correction")]
    pub head: MlpHead,
    /// The share of training inputs turned into tilts about a point of the peg's engaged
    /// length ([`pivoted`](crate::projection::mlp::pivoted)): a collection that swings
    /// the peg wall to wall observes two-point contacts, tilts about the middle of the
    /// engaged length, which lie beyond nearly every manifold sample at their depth
    /// (docs/manifold.md). 0 (the paper's inputs, and left out of the file) by default.
    #[serde(skip_serializing_if = "is_zero")]
    pub pivoted_share: f64,
}

fn is_zero(value: &f64) -> bool {
    *value == 0.0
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
            targets: MlpTargets::NearestSample,
            head: MlpHead::Correction,
            pivoted_share: 0.0,
        }
    }
}

impl Ranged for MlpConfig {
    fn ranges(&self, f: &mut Fields) {
        f.count("hidden_layers", self.hidden_layers, 0, 64);
        f.count("width", self.width, 1, 65_536);
        f.one("learning_rate", self.learning_rate, positive(1.0));
        f.count("batch_size", self.batch_size, 1, 10_000_000);
        f.count("epochs", self.epochs, 1, 100_000);
        f.one("offset_mm", self.offset_mm, between(0.0, 50.0));
        f.one("offset_deg", self.offset_deg, TILT_DEG);
        f.one("pivoted_share", self.pivoted_share, between(0.0, 1.0));
        f.count("normal_width", self.normal_width, 1, 65_536);
        f.count("normal_epochs", self.normal_epochs, 1, 100_000);
    }
}

impl MlpConfig {
    /// The boundary-trained network's defaults (`projection.mlp_boundary`): the ray-radius
    /// head on boundary targets, inputs within +-0.1 of the samples, half of them turned
    /// into two-point-contact tilts, 4 x 128 for 60 epochs, chosen on logged observations
    /// of the three parts (docs/manifold.md).
    pub fn boundary() -> Self {
        Self {
            targets: MlpTargets::Boundary,
            head: MlpHead::RayRadius,
            offset_mm: 0.1,
            offset_deg: 0.1,
            width: 128,
            epochs: 60,
            pivoted_share: 0.5,
            ..Self::default()
        }
    }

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
        if !self.head.is_correction() && self.targets != MlpTargets::Boundary {
            return bad(
                "head",
                "ray_radius needs `targets: boundary` (it learns where the exact \
                 projection's ray meets the boundary)",
            );
        }
        if !self.head.is_correction() && self.normals == NormalSource::Learned {
            return bad(
                "normals",
                "the ray-radius head's normal is its own radius's gradient: `normals: \
                 learned` is for the correction head",
            );
        }
        if !(0.0..=1.0).contains(&self.pivoted_share) {
            return bad("pivoted_share", "must be a share, from 0 to 1");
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
        dims.push(self.head.outputs());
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

    #[test]
    fn the_ray_radius_head_needs_boundary_targets_and_the_defaults_stay_out_of_the_file() {
        let head = MlpHead::RayRadius;
        let without = MlpConfig {
            head,
            ..MlpConfig::default()
        };
        match without.validate() {
            Err(ProjectionError::Config { field, .. }) => {
                assert_eq!(field, "projection.mlp.head");
            }
            other => panic!("{head:?} with nearest-sample targets: {other:?}"),
        }
        let with = MlpConfig {
            targets: MlpTargets::Boundary,
            ..without
        };
        assert!(with.validate().is_ok());
        let text = serde_json::to_string(&with).expect("serialises");
        let back: MlpConfig = serde_json::from_str(&text).expect("parses");
        assert_eq!(back, with);
        // The paper's settings serialise as they did before the two fields existed, so
        // the networks cached under their fingerprints are still found.
        let text = serde_json::to_string(&MlpConfig::default()).expect("serialises");
        assert!(
            !text.contains("targets") && !text.contains("head"),
            "{text}"
        );
        assert_eq!(
            MlpConfig {
                head: MlpHead::RayRadius,
                ..MlpConfig::default()
            }
            .parameters(),
            MlpConfig::default().parameters() - 5 * (256 + 1)
        );
    }
}
