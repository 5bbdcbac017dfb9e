//! What a trial's MCAP log costs: the part meshes, 16 s of sim time at the 250 Hz
//! control rate (4,000 commands) sampled at the default 50 Hz and at every period, and
//! the finish. Compare with a trial's wall time (about 5 s on MuJoCo, timing.jsonl).
//! Run: `cargo bench -p harness --bench trial_log`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;

use criterion::{Criterion, criterion_group, criterion_main};
use harness::log::{LogMeta, TrialLog};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use policies::part::{Part, PartKind, PartSpec};
use policies::robot::{Command, ControlMode, RobotState};

fn one_trial(dir: &std::path::Path, part: &Part, rate_hz: f64) {
    let meta = LogMeta {
        scenario_text: "name: bench\n".into(),
        scenario_name: "bench".into(),
        trial: 0,
        seed: 1,
        policy: "direct".into(),
        backend: "mujoco".into(),
        versions: BTreeMap::new(),
    };
    let mut log = TrialLog::create(&dir.join("t.mcap"), &meta, rate_hz, true).unwrap();
    let hole = Isometry3::from_parts(
        Translation3::new(0.55, 0.0, 0.1),
        UnitQuaternion::identity(),
    );
    log.scene(part, &hole);
    for k in 0..4000 {
        let t = 0.004 * f64::from(k);
        let peg = hole * Isometry3::translation(1e-4 * t.sin(), 0.0, 0.02 - 1e-3 * t);
        let command = Command {
            mode: ControlMode::CartesianImpedance {
                target: peg,
                stiffness: [1000.0; 6],
            },
            damping_ratio: 1.0,
            duration_s: 0.004,
        };
        let state = RobotState {
            time_s: t,
            q: [0.1; 7],
            flange: peg,
            peg,
            wrench: [1.0, -2.0, 3.0 + t, 0.01, 0.02, 0.0],
            contact: k % 3 == 0,
            penetration_m: 1e-6,
        };
        log.step(&command, &state);
    }
    let record = serde_json::from_str(include_str!("trial_record.json")).unwrap();
    log.finish(16.0, &record).unwrap();
}

fn trial_log(c: &mut Criterion) {
    let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("trial_log");
    group.sample_size(10);
    group.bench_function("gear_16s_at_50hz", |b| {
        b.iter(|| one_trial(dir.path(), &part, 50.0))
    });
    group.bench_function("gear_16s_every_period", |b| {
        b.iter(|| one_trial(dir.path(), &part, 0.0))
    });
    group.finish();
}

criterion_group!(benches, trial_log);
criterion_main!(benches);
