//! safetensors files with string metadata, and content fingerprints for cache keys.
//! Used for manifold datasets and for projection-MLP weights.

use std::collections::BTreeMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors};
use serde::Serialize;

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{path}: {message}")]
    File { path: String, message: String },
    /// The file reads but its tensors are not what was written (flipped bytes, a file
    /// from elsewhere, one written before entries carried a content hash).
    #[error("{path}: corrupt: {message}")]
    Corrupt { path: String, message: String },
}

fn file_error(path: &Path, message: impl std::fmt::Display) -> StoreError {
    StoreError::File {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

/// The metadata key holding the content hash of an entry's tensors.
pub const CONTENT_HASH_KEY: &str = "content_hash";

/// A named tensor: shape and values.
#[derive(Debug, Clone, PartialEq)]
pub enum TensorData {
    F32(Vec<f32>),
    F64(Vec<f64>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    pub shape: Vec<usize>,
    pub data: TensorData,
}

impl TensorData {
    fn dtype(&self) -> &'static str {
        match self {
            Self::F32(_) => "F32",
            Self::F64(_) => "F64",
        }
    }

    fn le_bytes(&self) -> Vec<u8> {
        match self {
            Self::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Self::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
}

/// FNV-1a (64 bit) over every tensor's name, dtype, shape and bytes, in name order: any
/// flipped byte in the data changes it.
fn content_hash(tensors: &BTreeMap<String, Tensor>) -> String {
    let mut hash = Fnv1a::default();
    for (name, t) in tensors {
        hash.update(name.as_bytes());
        hash.update(t.data.dtype().as_bytes());
        for d in &t.shape {
            hash.update(&(*d as u64).to_le_bytes());
        }
        hash.update(&t.data.le_bytes());
    }
    format!("fnv1a64:{:016x}", hash.0)
}

struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    fn update(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// The safetensors bytes of `tensors` with `metadata` (plus the content hash): tensors in
/// name order, header keys sorted, so the same content always gives the same bytes.
fn encode(
    tensors: &BTreeMap<String, Tensor>,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, String> {
    let mut meta = metadata.clone();
    meta.insert(CONTENT_HASH_KEY.into(), content_hash(tensors));
    let mut header = serde_json::Map::new();
    header.insert("__metadata__".into(), serde_json::json!(meta));
    let mut data = Vec::new();
    for (name, t) in tensors {
        let bytes = t.data.le_bytes();
        let expected: usize =
            t.shape.iter().product::<usize>() * if t.data.dtype() == "F32" { 4 } else { 8 };
        if bytes.len() != expected {
            return Err(format!(
                "tensor {name}: {} bytes for shape {:?}",
                bytes.len(),
                t.shape
            ));
        }
        let begin = data.len();
        data.extend_from_slice(&bytes);
        header.insert(
            name.clone(),
            serde_json::json!({"dtype": t.data.dtype(), "shape": t.shape, "data_offsets": [begin, data.len()]}),
        );
    }
    let mut header =
        serde_json::to_vec(&serde_json::Value::Object(header)).map_err(|e| e.to_string())?;
    // The format pads the header with spaces to a multiple of 8 bytes.
    header.resize(header.len().div_ceil(8) * 8, b' ');
    let mut out = Vec::with_capacity(8 + header.len() + data.len());
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(&data);
    Ok(out)
}

/// Writes atomically: a temporary file of this process's own, then a rename, so an entry
/// is whole or absent and two writers of one entry never share a temporary file.
pub fn write(
    path: &Path,
    tensors: &BTreeMap<String, Tensor>,
    metadata: &BTreeMap<String, String>,
) -> Result<(), StoreError> {
    let bytes = encode(tensors, metadata).map_err(|e| file_error(path, e))?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| file_error(path, e))?;
    }
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let tmp = path.with_extension(format!("partial-{}-{nanos}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| file_error(path, e))?;
    std::fs::rename(&tmp, path).map_err(|e| file_error(path, e))
}

pub fn read(
    path: &Path,
) -> Result<(BTreeMap<String, Tensor>, BTreeMap<String, String>), StoreError> {
    let bytes = std::fs::read(path).map_err(|e| file_error(path, e))?;
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| file_error(path, e))?;
    let metadata: BTreeMap<String, String> = header
        .metadata()
        .clone()
        .unwrap_or_default()
        .into_iter()
        .collect();
    let st = SafeTensors::deserialize(&bytes).map_err(|e| file_error(path, e))?;
    let mut tensors = BTreeMap::new();
    for (name, view) in st.tensors() {
        let raw = view.data();
        let data = match view.dtype() {
            Dtype::F32 => TensorData::F32(
                raw.chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            ),
            Dtype::F64 => TensorData::F64(
                raw.chunks_exact(8)
                    .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                    .collect(),
            ),
            other => {
                return Err(file_error(
                    path,
                    format!("tensor {name}: unsupported dtype {other:?}"),
                ));
            }
        };
        tensors.insert(
            name,
            Tensor {
                shape: view.shape().to_vec(),
                data,
            },
        );
    }
    let corrupt = |message: String| StoreError::Corrupt {
        path: path.display().to_string(),
        message,
    };
    let recorded = metadata
        .get(CONTENT_HASH_KEY)
        .ok_or_else(|| corrupt("no content hash (written by an older harness)".into()))?;
    let actual = content_hash(&tensors);
    if *recorded != actual {
        return Err(corrupt(format!(
            "content hash {actual} does not match the recorded {recorded}"
        )));
    }
    Ok((tensors, metadata))
}

/// A stable 64-bit FNV-1a fingerprint (hex) of a value's JSON form: the cache key of
/// whatever the value determines. Only for plain data (structs of numbers, strings,
/// arrays and string-keyed maps), whose JSON form cannot fail; anything else is an error
/// rather than a shared default key.
pub fn fingerprint(value: &impl Serialize) -> Result<String, StoreError> {
    let json = serde_json::to_string(value).map_err(|e| StoreError::File {
        path: "<cache key>".into(),
        message: format!("the value cannot be fingerprinted: {e}"),
    })?;
    let mut hash = Fnv1a::default();
    hash.update(json.as_bytes());
    Ok(format!("{:016x}", hash.0))
}
