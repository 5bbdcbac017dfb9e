//! One MCAP file per trial and policy, for Foxglove: the peg, the true hole and every
//! hole estimate as `foxglove.FrameTransform`s, the part as a `foxglove.SceneUpdate`, and
//! the sensed wrench, contact flag, setpoints, observations, registration iterations and
//! result as JSON messages. Log time is sim time.
//!
//! Files are written to `<name>.mcap.partial` and renamed when finished, so every
//! `.mcap` in a run directory is complete and readable even if the run was killed.
//! Write errors are kept and reported by [`TrialLog::finish`]: a policy step never
//! fails because of the log.

mod cell;
pub mod schemas;

pub use cell::LoggedCell;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use policies::part::{Part, Prism};
use policies::registration::Registration;
use policies::robot::{Command, ControlMode, RobotState};
use reports::TrialRecord;
use serde_json::{Value, json};

use schemas::*;

/// The mcap crate's version (Cargo.toml pins 0.26), recorded in every log.
pub const MCAP_CRATE_VERSION: &str = "0.26";

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: MCAP: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("{path}: encoding a message: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{path}: no channel for topic {topic} (not in log::TOPICS)")]
    UnknownTopic { path: PathBuf, topic: String },
}

/// What a trial's log says about where it came from (MCAP metadata records).
#[derive(Debug, Clone)]
pub struct LogMeta {
    pub scenario_text: String,
    pub scenario_name: String,
    pub trial: u32,
    pub seed: u64,
    pub policy: String,
    pub backend: String,
    /// Harness, crate and engine versions.
    pub versions: BTreeMap<String, String>,
}

const TOPICS: [(&str, &str); 9] = [
    ("/tf", FRAME_TRANSFORM),
    ("/scene", SCENE_UPDATE),
    ("/wrench", WRENCH),
    ("/contact", CONTACT),
    ("/command", COMMAND),
    ("/observations", OBSERVATIONS),
    ("/registration", REGISTRATION),
    ("/result", RESULT),
    ("/tf_estimate", FRAME_TRANSFORM),
];

pub struct TrialLog {
    path: PathBuf,
    partial: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    /// Minimum sim time between two samples of the high-rate topics.
    sample_period_s: f64,
    next_sample_s: f64,
    true_hole: Isometry3<f64>,
    error: Option<LogError>,
}

fn stamp(t: f64) -> Value {
    let ns = (t.max(0.0) * 1e9).round() as u64;
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn pose_json(pose: &Isometry3<f64>) -> Value {
    let p = pose.translation.vector;
    let q = pose.rotation.quaternion();
    json!({"position": {"x": p.x, "y": p.y, "z": p.z},
           "orientation": {"x": q.i, "y": q.j, "z": q.k, "w": q.w}})
}

fn transform(t: f64, parent: &str, child: &str, pose: &Isometry3<f64>) -> Value {
    let p = pose.translation.vector;
    let q = pose.rotation.quaternion();
    json!({"timestamp": stamp(t), "parent_frame_id": parent, "child_frame_id": child,
           "translation": {"x": p.x, "y": p.y, "z": p.z},
           "rotation": {"x": q.i, "y": q.j, "z": q.k, "w": q.w}})
}

/// One entity of triangles (metres) for a set of prisms, in `frame`.
fn mesh_entity(id: &str, frame: &str, prisms: &[Prism], rgba: [f64; 4]) -> Value {
    let mut points = Vec::new();
    for prism in prisms {
        let vertices = prism.vertices();
        for tri in prism.triangles() {
            for i in tri {
                let [x, y, z] = vertices[i];
                points.push(json!({"x": x * 1e-3, "y": y * 1e-3, "z": z * 1e-3}));
            }
        }
    }
    let [r, g, b, a] = rgba;
    json!({
        "timestamp": stamp(0.0), "frame_id": frame, "id": id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [], "texts": [], "models": [],
        "triangles": [{
            "pose": pose_json(&Isometry3::identity()), "points": points,
            "color": {"r": r, "g": g, "b": b, "a": a}, "colors": [], "indices": [],
        }],
    })
}

/// Translation (mm) and rotation (deg) between two poses.
fn distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = a.inverse() * b;
    (
        d.translation.vector.norm() * 1e3,
        d.rotation.angle().to_degrees(),
    )
}

impl std::fmt::Debug for TrialLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrialLog")
            .field("path", &self.path)
            .field("messages", &self.sequence)
            .finish()
    }
}

impl TrialLog {
    /// Starts `path` (written as `path.partial` until [`TrialLog::finish`]).
    pub fn create(
        path: &Path,
        meta: &LogMeta,
        rate_hz: f64,
        compression: bool,
    ) -> Result<Self, LogError> {
        let partial = path.with_extension("mcap.partial");
        let io = |source| LogError::Io {
            path: partial.clone(),
            source,
        };
        let mc = |source| LogError::Mcap {
            path: partial.clone(),
            source,
        };
        if let Some(dir) = partial.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = File::create(&partial).map_err(io)?;
        let options = mcap::WriteOptions::new()
            .compression(compression.then_some(mcap::Compression::Zstd))
            .profile("")
            .library(format!(
                "harness {} (mcap {MCAP_CRATE_VERSION})",
                crate::VERSION
            ));
        let mut writer = options.create(BufWriter::new(file)).map_err(mc)?;
        let mut schema_ids = BTreeMap::new();
        let mut channels = BTreeMap::new();
        for (topic, name) in TOPICS {
            let id = match schema_ids.get(name) {
                Some(&id) => id,
                None => {
                    let id = writer
                        .add_schema(name, "jsonschema", schema(name).as_bytes())
                        .map_err(mc)?;
                    schema_ids.insert(name, id);
                    id
                }
            };
            let channel = writer
                .add_channel(id, topic, "json", &BTreeMap::new())
                .map_err(mc)?;
            channels.insert(topic, channel);
        }
        let records: [(&str, BTreeMap<String, String>); 3] = [
            (
                "scenario",
                BTreeMap::from([
                    ("name".into(), meta.scenario_name.clone()),
                    ("yaml".into(), meta.scenario_text.clone()),
                ]),
            ),
            (
                "trial",
                BTreeMap::from([
                    ("index".into(), meta.trial.to_string()),
                    ("seed".into(), meta.seed.to_string()),
                    ("policy".into(), meta.policy.clone()),
                    ("backend".into(), meta.backend.clone()),
                ]),
            ),
            ("versions", meta.versions.clone()),
        ];
        for (name, metadata) in records {
            writer
                .write_metadata(&mcap::records::Metadata {
                    name: name.into(),
                    metadata,
                })
                .map_err(mc)?;
        }
        Ok(Self {
            path: path.to_owned(),
            partial,
            writer: Some(writer),
            channels,
            sequence: 0,
            sample_period_s: if rate_hz > 0.0 { 1.0 / rate_hz } else { 0.0 },
            next_sample_s: 0.0,
            true_hole: Isometry3::identity(),
            error: None,
        })
    }

    fn write(&mut self, topic: &str, t: f64, message: &Value) {
        if self.error.is_some() {
            return;
        }
        let Some(writer) = self.writer.as_mut() else {
            return; // finished: nothing more belongs in the file
        };
        let Some(&channel_id) = self.channels.get(topic) else {
            // A topic missing from TOPICS is a bug here, not a message to drop quietly:
            // the log's `finish` reports it and the trial's log counts as failed.
            self.error = Some(LogError::UnknownTopic {
                path: self.partial.clone(),
                topic: topic.to_owned(),
            });
            return;
        };
        let data = match serde_json::to_vec(message) {
            Ok(data) => data,
            Err(source) => {
                self.error = Some(LogError::Json {
                    path: self.partial.clone(),
                    source,
                });
                return;
            }
        };
        self.sequence += 1;
        let ns = (t.max(0.0) * 1e9).round() as u64;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        if let Err(source) = writer.write_to_known_channel(&header, &data) {
            self.error = Some(LogError::Mcap {
                path: self.partial.clone(),
                source,
            });
        }
    }

    /// The part meshes and the true hole, at the start of the trial.
    pub fn scene(&mut self, part: &Part, true_hole: &Isometry3<f64>) {
        self.true_hole = *true_hole;
        self.write("/tf", 0.0, &transform(0.0, "base", "hole", true_hole));
        let update = json!({"deletions": [], "entities": [
            mesh_entity("peg", "peg", &part.peg_prisms(), [0.85, 0.6, 0.2, 1.0]),
            mesh_entity("hole_block", "hole", &part.hole_prisms(), [0.55, 0.55, 0.6, 0.5]),
        ]});
        self.write("/scene", 0.0, &update);
    }

    /// A command and the state it led to; high-rate topics are sampled at the log rate.
    pub fn step(&mut self, command: &Command, state: &RobotState) {
        let t = state.time_s;
        if t + 1e-9 < self.next_sample_s {
            return;
        }
        self.next_sample_s = t + self.sample_period_s;
        self.state(state);
        let mut message = json!({"timestamp": stamp(t), "damping_ratio": command.damping_ratio,
                                 "duration_s": command.duration_s});
        match &command.mode {
            ControlMode::JointPosition { q } => {
                message["mode"] = json!("joint_position");
                message["joints"] = json!(q);
            }
            ControlMode::CartesianImpedance { target, stiffness } => {
                message["mode"] = json!("cartesian_impedance");
                message["target"] = pose_json(target);
                message["stiffness"] = json!(stiffness);
            }
        }
        self.write("/command", t, &message);
    }

    /// The measured state (peg frame, wrench, contact), unsampled.
    pub fn state(&mut self, state: &RobotState) {
        let t = state.time_s;
        self.write("/tf", t, &transform(t, "base", "peg", &state.peg));
        // The hole does not move, but a viewer joining mid-file needs it too.
        let hole = self.true_hole;
        self.write("/tf", t, &transform(t, "base", "hole", &hole));
        let [fx, fy, fz, tx, ty, tz] = state.wrench;
        self.write(
            "/wrench",
            t,
            &json!({"timestamp": stamp(t),
            "force": {"x": fx, "y": fy, "z": fz}, "torque": {"x": tx, "y": ty, "z": tz},
            "force_norm": state.force_norm()}),
        );
        self.write(
            "/contact",
            t,
            &json!({"timestamp": stamp(t), "contact": state.contact,
            "penetration_mm": state.penetration_m * 1e3}),
        );
    }

    /// The registered observations, with the estimate registration started from (when
    /// it ran), so `harness manifold replay` can register them again.
    pub fn observations(
        &mut self,
        t: f64,
        poses: &[Isometry3<f64>],
        start: Option<&Isometry3<f64>>,
    ) {
        let poses: Vec<Value> = poses.iter().map(pose_json).collect();
        let mut message = json!({"timestamp": stamp(t), "count": poses.len(), "poses": poses});
        if let (Some(start), Some(fields)) = (start, message.as_object_mut()) {
            fields.insert("start".into(), pose_json(start));
        }
        self.write("/observations", t, &message);
    }

    /// Every iteration's estimate, as `base -> hole_estimate` and as a message with its
    /// distance to the truth, spread 1 ms apart after `t` so a viewer can step through.
    pub fn registration(&mut self, t: f64, registration: &Registration) {
        for (k, estimate) in registration.history.iter().enumerate() {
            let at = t + 1e-3 * k as f64;
            let (mm, deg) = distance(&self.true_hole, estimate);
            self.write(
                "/tf_estimate",
                at,
                &transform(at, "base", "hole_estimate", estimate),
            );
            self.write("/registration", at, &json!({"timestamp": stamp(at), "iteration": k + 1,
                "estimate": pose_json(estimate), "error_to_truth_mm": mm, "error_to_truth_deg": deg}));
        }
    }

    /// The trial's result, then the file is finished and renamed to its final name.
    pub fn finish(mut self, t: f64, record: &TrialRecord) -> Result<PathBuf, LogError> {
        match serde_json::to_value(record) {
            Ok(value) => self.write(
                "/result",
                t,
                &json!({"timestamp": stamp(t), "record": value}),
            ),
            Err(source) => {
                return Err(LogError::Json {
                    path: self.partial.clone(),
                    source,
                });
            }
        }
        if let Some(error) = self.error.take() {
            return Err(error);
        }
        let mut writer = self.writer.take().ok_or_else(|| LogError::Io {
            path: self.partial.clone(),
            source: std::io::Error::other("log already finished"),
        })?;
        // Finished explicitly: the writer's Drop would swallow these errors.
        writer.finish().map_err(|source| LogError::Mcap {
            path: self.partial.clone(),
            source,
        })?;
        let file = writer.into_inner();
        file.into_inner()
            .map_err(|e| e.into_error())
            .and_then(|f| f.sync_all())
            .map_err(|source| LogError::Io {
                path: self.partial.clone(),
                source,
            })?;
        std::fs::rename(&self.partial, &self.path).map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.path.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_for_an_unknown_topic_fails_the_log_instead_of_vanishing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trial0000-direct.mcap");
        let meta = LogMeta {
            scenario_text: String::new(),
            scenario_name: "s".into(),
            trial: 0,
            seed: 1,
            policy: "direct".into(),
            backend: "mujoco".into(),
            versions: BTreeMap::new(),
        };
        let mut log = TrialLog::create(&path, &meta, 0.0, false).unwrap();
        log.write("/no_such_topic", 0.0, &json!({}));
        let record = reports::TrialRecord::unfinished(
            reports::TrialIdentity::example(0, "direct"),
            [0.0; 6],
        );
        let err = log.finish(0.0, &record).unwrap_err().to_string();
        assert!(err.contains("/no_such_topic"), "{err}");
        assert!(!path.exists(), "a failed log is not renamed into place");
    }
}
