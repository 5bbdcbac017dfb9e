//! Registering logged observations again (`harness manifold replay`): every trial's
//! `/observations` (the contact poses and the estimate Algorithm 1 started from) and its
//! true hole (`/tf` `base -> hole`) read back from its MCAP log, so another projection or
//! solver can be measured on the same observations without running the simulator.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde_json::Value;

/// One trial's registration inputs, read from its log.
#[derive(Debug, Clone)]
pub struct LoggedObservations {
    pub log: PathBuf,
    /// The trial's true hole (base frame).
    pub true_hole: Isometry3<f64>,
    /// The estimate the logged registration started from (base frame).
    pub start: Isometry3<f64>,
    /// The contact poses that were registered (base frame).
    pub observations: Vec<Isometry3<f64>>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a readable MCAP file: {message}")]
    Mcap { path: PathBuf, message: String },
    #[error("{path}: {topic} message: {message}")]
    Message {
        path: PathBuf,
        topic: &'static str,
        message: String,
    },
    #[error(
        "{path}: its /observations message has no `start` (written by an older harness); \
         run the scenario again to replay it"
    )]
    NoStart { path: PathBuf },
}

/// The logs of strategy `policy` in `run_dir/mcap`, in trial order.
pub fn logs_of(run_dir: &Path, policy: &str) -> Result<Vec<PathBuf>, ReplayError> {
    let dir = run_dir.join("mcap");
    let entries = std::fs::read_dir(&dir).map_err(|source| ReplayError::Read {
        path: dir.clone(),
        source,
    })?;
    let suffix = format!("-{policy}.mcap");
    let mut logs: Vec<PathBuf> = entries
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|path| {
            path.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("trial") && n.ends_with(&suffix))
        })
        .collect();
    logs.sort();
    Ok(logs)
}

/// The registration inputs of the trial logged at `path`; `None` when it registered
/// nothing (no partial insertion, no contact, or a strategy that does not register).
pub fn read(path: &Path) -> Result<Option<LoggedObservations>, ReplayError> {
    let bytes = std::fs::read(path).map_err(|source| ReplayError::Read {
        path: path.to_owned(),
        source,
    })?;
    let mcap_error = |e: mcap::McapError| ReplayError::Mcap {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let mut true_hole = None;
    let mut observed = None;
    for message in mcap::MessageStream::new(&bytes).map_err(mcap_error)? {
        let message = message.map_err(mcap_error)?;
        let topic = match message.channel.topic.as_str() {
            "/tf" if true_hole.is_none() => "/tf",
            "/observations" => "/observations",
            _ => continue,
        };
        let bad = |message: String| ReplayError::Message {
            path: path.to_owned(),
            topic,
            message,
        };
        let value: Value = serde_json::from_slice(&message.data).map_err(|e| bad(e.to_string()))?;
        if topic == "/tf" {
            if value["child_frame_id"] == "hole" {
                true_hole = Some(transform(&value).ok_or_else(|| bad("no pose".into()))?);
            }
        } else {
            observed = Some(value);
        }
    }
    let (Some(true_hole), Some(observed)) = (true_hole, observed) else {
        return Ok(None);
    };
    let bad = |message: &str| ReplayError::Message {
        path: path.to_owned(),
        topic: "/observations",
        message: message.into(),
    };
    let observations = observed["poses"]
        .as_array()
        .ok_or_else(|| bad("no poses"))?
        .iter()
        .map(|p| pose(p).ok_or_else(|| bad("a pose without position and orientation")))
        .collect::<Result<Vec<_>, _>>()?;
    if observations.is_empty() {
        return Ok(None);
    }
    let start = match observed.get("start") {
        Some(start) => {
            pose(start).ok_or_else(|| bad("a start without position and orientation"))?
        }
        None => {
            return Err(ReplayError::NoStart {
                path: path.to_owned(),
            });
        }
    };
    Ok(Some(LoggedObservations {
        log: path.to_owned(),
        true_hole,
        start,
        observations,
    }))
}

fn isometry(position: &Value, orientation: &Value) -> Option<Isometry3<f64>> {
    let n = |v: &Value, k: &str| v.get(k).and_then(Value::as_f64);
    Some(Isometry3::from_parts(
        Translation3::new(n(position, "x")?, n(position, "y")?, n(position, "z")?),
        UnitQuaternion::from_quaternion(Quaternion::new(
            n(orientation, "w")?,
            n(orientation, "x")?,
            n(orientation, "y")?,
            n(orientation, "z")?,
        )),
    ))
}

/// A logged `{position, orientation}`.
fn pose(value: &Value) -> Option<Isometry3<f64>> {
    isometry(value.get("position")?, value.get("orientation")?)
}

/// A logged `foxglove.FrameTransform`'s pose.
fn transform(value: &Value) -> Option<Isometry3<f64>> {
    isometry(value.get("translation")?, value.get("rotation")?)
}
