//! Weights, standardisation and config in one safetensors file (the cache entry).

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::Tensor;

use super::{MlpConfig, MlpProjection};
use crate::projection::{MetricScale, ProjectionError};
use crate::store::{self, TensorData};

impl MlpProjection {
    pub fn save(
        &self,
        path: &Path,
        extra: &BTreeMap<String, String>,
    ) -> Result<(), ProjectionError> {
        let mut tensors = BTreeMap::new();
        for (prefix, layers) in [("layer", &self.layers), ("normal", &self.normal_layers)] {
            for (i, layer) in layers.iter().enumerate() {
                for (name, var) in [("weight", &layer.weight), ("bias", &layer.bias)] {
                    let t = var.as_tensor();
                    tensors.insert(
                        format!("{prefix}{i}.{name}"),
                        store::Tensor {
                            shape: t.dims().to_vec(),
                            data: TensorData::F32(t.flatten_all()?.to_vec1::<f32>()?),
                        },
                    );
                }
            }
        }
        for (name, values) in [
            ("norm.mean", self.mean),
            ("norm.std", self.std),
            ("metric.scale", self.scale.0),
        ] {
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
        // The metric the targets were nearest in (written since the normals use it;
        // an older file is refused, and the harness's cache retrains it).
        let scale = MetricScale(norm("metric.scale")?);
        let model = Self::new(config, norm("norm.mean")?, norm("norm.std")?, scale)?;
        let all = [("layer", &model.layers), ("normal", &model.normal_layers)];
        for (prefix, i, layer) in all.iter().flat_map(|(prefix, layers)| {
            layers.iter().enumerate().map(move |(i, l)| (prefix, i, l))
        }) {
            for (name, var) in [("weight", &layer.weight), ("bias", &layer.bias)] {
                let key = format!("{prefix}{i}.{name}");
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
