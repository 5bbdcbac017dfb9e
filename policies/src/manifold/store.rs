//! Manifold datasets on disk: an `N x 6` f64 tensor `poses` (mm, deg) plus metadata.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{Manifold, ManifoldError, ManifoldMeta, ManifoldSpec};
use crate::part::PartSpec;
use crate::store::{self, Tensor, TensorData};

pub use crate::store::fingerprint;

/// Where the manifold made from `part` and `spec` is cached under `cache_dir`.
pub fn cache_path(
    cache_dir: &Path,
    part: &PartSpec,
    spec: &ManifoldSpec,
) -> Result<PathBuf, ManifoldError> {
    let key = fingerprint(&(part, spec, FORMAT_VERSION))
        .map_err(|e| ManifoldError::Store(e.to_string()))?;
    Ok(cache_dir.join(format!("manifold-{}-{key}.safetensors", part.kind.name())))
}

/// Bumped whenever a sampler changes what it produces or the file's layout changes, so
/// old caches are not reused. 2: entries carry a content hash. 3: the geometric sampler
/// draws in chunks, one random stream each (parallel).
const FORMAT_VERSION: u32 = 3;

pub fn save(path: &Path, manifold: &Manifold) -> Result<(), ManifoldError> {
    let flat: Vec<f64> = manifold.poses.iter().flatten().copied().collect();
    let tensors = BTreeMap::from([(
        "poses".to_owned(),
        Tensor {
            shape: vec![manifold.poses.len(), 6],
            data: TensorData::F64(flat),
        },
    )]);
    let m = &manifold.meta;
    let metadata = BTreeMap::from([
        ("part".to_owned(), m.part.clone()),
        ("part_hash".to_owned(), m.part_hash.clone()),
        ("clearance_mm".to_owned(), m.clearance_mm.to_string()),
        ("sampler".to_owned(), m.sampler.clone()),
        ("seed".to_owned(), m.seed.to_string()),
        ("count".to_owned(), m.count.to_string()),
        (
            "units".to_owned(),
            "x y z mm, alpha beta gamma deg, hole frame".to_owned(),
        ),
    ]);
    store::write(path, &tensors, &metadata).map_err(|e| ManifoldError::Store(e.to_string()))
}

pub fn load(path: &Path) -> Result<Manifold, ManifoldError> {
    let bad = |what: &str| ManifoldError::Store(format!("{}: {what}", path.display()));
    let (tensors, metadata) = store::read(path).map_err(|e| ManifoldError::Store(e.to_string()))?;
    let poses = match tensors.get("poses") {
        Some(Tensor {
            shape,
            data: TensorData::F64(v),
        }) if shape.len() == 2 && shape[1] == 6 => v
            .chunks_exact(6)
            .map(|c| [c[0], c[1], c[2], c[3], c[4], c[5]])
            .collect::<Vec<_>>(),
        _ => return Err(bad("no N x 6 f64 tensor `poses`")),
    };
    let field = |key: &str| {
        metadata
            .get(key)
            .cloned()
            .ok_or_else(|| bad(&format!("metadata `{key}` missing")))
    };
    let number = |key: &str| -> Result<f64, ManifoldError> {
        field(key)?
            .parse::<f64>()
            .map_err(|_| bad(&format!("metadata `{key}` is not a number")))
    };
    let meta = ManifoldMeta {
        part: field("part")?,
        part_hash: field("part_hash")?,
        clearance_mm: number("clearance_mm")?,
        sampler: field("sampler")?,
        seed: field("seed")?
            .parse()
            .map_err(|_| bad("metadata `seed` is not an integer"))?,
        count: field("count")?
            .parse()
            .map_err(|_| bad("metadata `count` is not an integer"))?,
    };
    if meta.count != poses.len() {
        return Err(bad("metadata count does not match the poses"));
    }
    Ok(Manifold { poses, meta })
}
