//! A corpus of malformed scenarios and bad command lines, each run through the built
//! binary: every one must exit 2 (bad input) with a message naming the field, before any
//! Python starts (the interpreter is pointed at a path that does not exist, so reaching
//! it would exit 3), and without leaving a run directory behind.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::root;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BASE: &str = "name: t\nseed: 1\ntrials: 2\npart: {kind: gear, clearance_mm: 0.3}\n";

/// (what is wrong, the scenario text, what the message must name).
fn scenario_cases() -> Vec<(&'static str, String, &'static str)> {
    let with = |extra: &str| format!("{BASE}{extra}\n");
    let part = |spec: &str| format!("name: t\npart: {spec}\n");
    vec![
        ("empty file", String::new(), "the file is empty"),
        ("only a comment", "# nothing\n".into(), "the file is empty"),
        (
            "a list, not a mapping",
            "- a\n- b\n".into(),
            "expected `key: value`",
        ),
        ("missing part", "name: t\n".into(), "missing field `part`"),
        (
            "missing name",
            "part: {kind: gear, clearance_mm: 0.3}\n".into(),
            "missing field `name`",
        ),
        (
            "mis-indented key",
            "name: t\npart:\n  kind: gear\nclearance_mm: 0.3\n".into(),
            "indentation",
        ),
        (
            "duplicate key",
            "name: t\nname: u\npart: {kind: gear, clearance_mm: 0.3}\n".into(),
            "`name` appears twice",
        ),
        (
            "misspelt top key",
            with("trails: 3"),
            "did you mean `trials`",
        ),
        (
            "misspelt nested key",
            with("physics: {timestep: 0.001}"),
            "did you mean `timestep_s`",
        ),
        ("unknown backend", with("backend: gazebo"), "did you mean"),
        (
            "a string for a count",
            with("trials: abc").replace("trials: 2\n", ""),
            "`trials` must be a whole number, 0 or more (invalid u32); its range is between 1 and 1000000; the default is 30",
        ),
        (
            "a negative seed",
            with("seed: -1").replace("seed: 1\n", ""),
            "`seed` must be a whole number, 0 or more (invalid u64); the default is 0",
        ),
        (
            "a string for a float",
            with("physics: {timestep_s: fast}"),
            "`physics.timestep_s` must be a number (invalid floating point); its range is a positive number, at most 0.005; the default is 0.001",
        ),
        (
            "two numbers where three are due",
            with("physics: {friction: [1, 2]}"),
            "`physics.friction` must be a list of 3 values",
        ),
        (
            "a word for a flag",
            with("log: {mcap: 3}"),
            "`log.mcap` must be true or false (invalid boolean); the default is true",
        ),
        (
            "a deep nesting for a list of names",
            with(&format!("policies: {}{}", "[".repeat(200), "]".repeat(200))),
            "`policies[0]` must be a string",
        ),
        (
            "a list for the name",
            "name: [a]\npart: {kind: gear, clearance_mm: 0.3}\n".into(),
            "`name` must be a string (expected string scalar); it is required",
        ),
        (
            "part: null",
            "name: t\npart: null\n".into(),
            "`part` must be a section of `key: value` lines (its keys: block_mm, clearance_mm",
        ),
        (
            "unknown policy",
            with("policies: [direkt]"),
            "did you mean `direct`",
        ),
        (
            "unknown part kind",
            part("{kind: gaer, clearance_mm: 0.3}"),
            "did you mean `gear`",
        ),
        (
            "moved search key",
            with("direct: {search: {pitch_mm: 1}}"),
            "`search` has moved",
        ),
        (
            "the search's old oscillation key",
            with("search: {tilt_amplitude_deg: [1, 1, 1]}"),
            "`tilt_amplitude_deg` has moved: it is `search.oscillation.amplitude_deg`",
        ),
        (
            "the collection's old oscillation key",
            with("manifold_policy: {collect: {rotation_amplitude_deg: [3, 7]}}"),
            "`rotation_amplitude_deg` has moved: it is `manifold_policy.collect.oscillation`",
        ),
        (
            "the contact sampler's old oscillation key",
            with("manifold: {contact: {rotation_frequency_hz: [1, 1, 1]}}"),
            "`rotation_frequency_hz` has moved: it is `manifold.contact.oscillation`",
        ),
        (
            "the wiggle's old frequency key",
            with("direct: {wiggle: {frequency_hz: [1.1, 1.7, 0.8]}}"),
            "`frequency_hz` has moved: it is `direct.wiggle.oscillation.frequency_hz`",
        ),
        ("string for a number", with("trials: many"), "trials"),
        ("negative trials", with("trials: -1"), "trials"),
        ("zero trials", with("trials: 0"), "trials"),
        ("too many trials", with("trials: 2000000"), "trials"),
        (
            "empty name",
            "name: ''\npart: {kind: gear, clearance_mm: 0.3}\n".into(),
            "name",
        ),
        (
            "name escaping --out",
            "name: ../../escaped\npart: {kind: gear, clearance_mm: 0.3}\n".into(),
            "name",
        ),
        (
            "name with a slash",
            "name: a/b\npart: {kind: gear, clearance_mm: 0.3}\n".into(),
            "name",
        ),
        (
            "hidden name",
            "name: .hidden\npart: {kind: gear, clearance_mm: 0.3}\n".into(),
            "name",
        ),
        (
            "300-character name",
            format!(
                "name: {}\npart: {{kind: gear, clearance_mm: 0.3}}\n",
                "n".repeat(300)
            ),
            "name",
        ),
        (
            "duplicate policies",
            with("policies: [direct, direct]"),
            "policies",
        ),
        ("no policies", with("policies: []"), "policies"),
        (
            "negative clearance",
            part("{kind: gear, clearance_mm: -0.3}"),
            "part.clearance_mm",
        ),
        (
            "zero clearance",
            part("{kind: gear, clearance_mm: 0}"),
            "part.clearance_mm",
        ),
        (
            "NaN clearance",
            part("{kind: gear, clearance_mm: .nan}"),
            "part.clearance_mm",
        ),
        (
            "huge depth",
            part("{kind: gear, clearance_mm: 0.3, depth_mm: 1e308}"),
            "part.depth_mm",
        ),
        (
            "infinite peg",
            part("{kind: gear, clearance_mm: 0.3, peg_length_mm: .inf}"),
            "part.peg_length_mm",
        ),
        (
            "gear with 2 teeth",
            part("{kind: gear, clearance_mm: 0.3, gear: {teeth: 2}}"),
            "part.gear.teeth",
        ),
        (
            "polygon without points",
            part("{kind: polygon, clearance_mm: 0.1}"),
            "part.polygon",
        ),
        (
            "polygon of 2 points",
            part("{kind: polygon, clearance_mm: 0.1, polygon: [[0, 0], [1, 0]]}"),
            "part.polygon",
        ),
        (
            "collinear polygon",
            part("{kind: polygon, clearance_mm: 0.1, polygon: [[0, 0], [5, 0], [10, 0]]}"),
            "collinear",
        ),
        (
            "bow-tie polygon",
            part(
                "{kind: polygon, clearance_mm: 0.1, polygon: [[0, 0], [10, 10], [10, 0], [0, 10]]}",
            ),
            "not simple",
        ),
        (
            "polygon of 1000 points",
            part(&format!(
                "{{kind: polygon, clearance_mm: 0.1, polygon: [{}]}}",
                circle(1000)
            )),
            "at most 200",
        ),
        (
            "negative xy error",
            with("hole: {error_xy_mm: -1}"),
            "hole.error_xy_mm",
        ),
        (
            "NaN xy error",
            with("hole: {error_xy_mm: .nan}"),
            "hole.error_xy_mm",
        ),
        (
            "negative rotation error",
            with("hole: {error_rotation_deg: -0.5}"),
            "hole.error_rotation_deg",
        ),
        (
            "hole out of reach",
            with("hole: {position_m: [1.5, 0.0, 0.1]}"),
            "hole.position_m",
        ),
        (
            "tolerance deeper than the hole",
            with("success: {depth_tolerance_mm: 20}"),
            "success.depth_tolerance_mm",
        ),
        (
            "zero time limit",
            with("success: {time_limit_s: 0}"),
            "success.time_limit_s",
        ),
        (
            "negative jam force",
            with("success: {jam_force_n: -5}"),
            "success.jam_force_n",
        ),
        (
            "zero search pitch",
            with("search: {pitch_mm: 0}"),
            "search.pitch_mm",
        ),
        (
            "negative search stiffness",
            with("search: {stiffness: [1000, 1000, -1, 30, 30, 30]}"),
            "search.stiffness[2]",
        ),
        (
            "engage below the floor",
            with("search: {engage_depth_mm: 30}"),
            "search.engage_depth_mm",
        ),
        (
            "NaN tilt amplitude",
            with("search: {oscillation: {amplitude_deg: [2, .nan, 6], frequency_hz: [1, 1, 1]}}"),
            "search.oscillation.amplitude_deg[1]",
        ),
        (
            "zero push speed",
            with("direct: {push: {speed_mm_s: 0}}"),
            "direct.push.speed_mm_s",
        ),
        (
            "negative wiggle duration",
            with("direct: {wiggle: {duration_s: -1}}"),
            "direct.wiggle.duration_s",
        ),
        (
            "stage fraction above 1",
            with("manifold_policy: {collect: {first_stage_fraction: 1.5}}"),
            "first_stage_fraction",
        ),
        (
            "no observations",
            with("manifold_policy: {collect: {observations: 0}}"),
            "manifold_policy.collect.observations",
        ),
        (
            "observations below the manifold",
            with(
                "policies: [manifold]\nstrategies: {manifold: {projection: kdtree}}\n\
                 manifold_policy: {collect: {target_depth_mm: 14}}",
            ),
            "target_depth_mm",
        ),
        (
            "zero registration iterations",
            with("manifold_policy: {registration: {iterations: 0}}"),
            "registration.iterations",
        ),
        (
            "empty manifold",
            with("manifold: {count: 0}"),
            "manifold.count",
        ),
        (
            "inverted manifold region",
            with("manifold: {region: {min_depth_mm: -20}}"),
            "manifold.region.min_depth_mm",
        ),
        (
            "zero metric scale",
            with("projection: {scale: [1, 1, 0, 1, 1, 1]}"),
            "projection.scale[2]",
        ),
        (
            "zero MLP width",
            with("projection: {mlp: {width: 0}}"),
            "projection.mlp.width",
        ),
        (
            "negative learning rate",
            with("projection: {mlp: {learning_rate: -0.001}}"),
            "projection.mlp.learning_rate",
        ),
        (
            "one-second physics step",
            with("physics: {timestep_s: 1}\ncontrol: {period_s: 1}"),
            "physics.timestep_s",
        ),
        (
            "period shorter than the step",
            with("control: {period_s: 0.0005}"),
            "control.period_s",
        ),
        (
            "period not a multiple of the step",
            with("control: {period_s: 0.0045}"),
            "control.period_s",
        ),
        (
            "soft contacts below two steps",
            with("physics: {solref_timeconst_s: 0.001}"),
            "physics.solref_timeconst_s",
        ),
        (
            "solimp width of zero",
            with("physics: {solimp: [0.95, 0.99, 0, 0.5, 2]}"),
            "physics.solimp[2]",
        ),
        (
            "unknown friction cone",
            with("physics: {cone: conical}"),
            "did you mean",
        ),
        (
            "negative friction",
            with("physics: {friction: [-0.3, 0.005, 0.0001]}"),
            "physics.friction[0]",
        ),
        (
            "margin across the gap",
            with("physics: {margin_mm: 0.5}"),
            "physics.margin_mm",
        ),
        (
            "negative penetration limit",
            with("physics: {max_penetration_mm: -1}"),
            "physics.max_penetration_mm",
        ),
        (
            "PyBullet margin over half the clearance",
            with("pybullet: {collision_margin_mm: 0.2}"),
            "pybullet.collision_margin_mm",
        ),
        (
            "PyBullet margin with the separating-axis contacts",
            with("pybullet: {collision_margin_mm: 0.01}"),
            "pybullet.collision_margin_mm",
        ),
        (
            "PyBullet ERP above 1",
            with("pybullet: {erp: 2}"),
            "pybullet.erp",
        ),
        (
            "PyBullet step too coarse",
            "name: t\nbackend: pybullet\npart: {kind: cross, clearance_mm: 0.1}\n\
             pybullet: {timestep_s: 0.0005}\n"
                .into(),
            "pybullet.timestep_s",
        ),
        (
            "PyBullet step that does not divide the control period",
            with("pybullet: {timestep_s: 0.0003}"),
            "pybullet.timestep_s",
        ),
        (
            "negative joint damping",
            with("robot: {joint_damping: -0.5}"),
            "robot.joint_damping",
        ),
        (
            "negative joint friction",
            with("robot: {joint_friction_nm: -1}"),
            "robot.joint_friction_nm",
        ),
        (
            "zero joint stiffness",
            with("controller: {joint_stiffness: [800, 800, 500, 0, 200, 100, 50]}"),
            "controller.joint_stiffness[3]",
        ),
        (
            "negative force noise",
            with("sensor: {force_noise_std_n: -0.2}"),
            "sensor.force_noise_std_n",
        ),
        (
            "negative log rate",
            with("log: {rate_hz: -1}"),
            "log.rate_hz",
        ),
    ]
}

/// (what is wrong, arguments after the binary with SCENARIO standing for a valid file, what
/// the message must name).
fn command_line_cases() -> Vec<(&'static str, Vec<&'static str>, &'static str)> {
    vec![
        ("no subcommand", vec![], "Usage"),
        ("unknown subcommand", vec!["fly"], "unrecognized subcommand"),
        ("run without a scenario", vec!["run"], "SCENARIO"),
        (
            "missing scenario file",
            vec!["run", "scenarios/nope.yaml"],
            "nope.yaml",
        ),
        (
            "unknown flag",
            vec!["run", "SCENARIO", "--trails", "3"],
            "--trails",
        ),
        (
            "negative trials",
            vec!["run", "SCENARIO", "--trials", "-1"],
            "--trials",
        ),
        (
            "zero trials",
            vec!["run", "SCENARIO", "--trials", "0"],
            "trials",
        ),
        (
            "non-numeric seed",
            vec!["run", "SCENARIO", "--seed", "abc"],
            "--seed",
        ),
        (
            "unknown backend",
            vec!["run", "SCENARIO", "--backend", "gazebo"],
            "--backend",
        ),
        (
            "unknown policy",
            vec!["run", "SCENARIO", "--policies", "direct,psychic"],
            "--policies",
        ),
        (
            "duplicate policies",
            vec!["run", "SCENARIO", "--policies", "direct,direct"],
            "policies",
        ),
        ("zero workers", vec!["run", "SCENARIO", "-j", "0"], "--jobs"),
        (
            "retry without resume",
            vec!["run", "SCENARIO", "--retry-errors"],
            "--retry-errors",
        ),
        (
            "negative workers",
            vec!["run", "SCENARIO", "-j", "-2"],
            "--jobs",
        ),
        (
            "bad shard",
            vec!["run", "SCENARIO", "--shard", "4/3"],
            "--shard",
        ),
        (
            "shard and resume together",
            vec!["run", "--resume", "runs/x", "--shard", "1/2"],
            "--shard",
        ),
        (
            "resume of no run",
            vec!["run", "--resume", "/nonexistent/run"],
            "/nonexistent/run",
        ),
        (
            "report of no run",
            vec!["report", "/nonexistent/run"],
            "/nonexistent/run",
        ),
        (
            "part show of a bad scenario",
            vec!["part", "show", "BAD"],
            "part.clearance_mm",
        ),
        (
            "manifold build of a bad scenario",
            vec!["manifold", "build", "BAD"],
            "part.clearance_mm",
        ),
    ]
}

/// Points on a circle of radius 10 mm, as YAML.
fn circle(n: usize) -> String {
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            format!("[{:.6}, {:.6}]", 10.0 * a.cos(), 10.0 * a.sin())
        })
        .collect::<Vec<_>>()
        .join(", ")
}

struct Outcome {
    code: Option<i32>,
    stderr: String,
    seconds: f64,
}

/// Runs the binary with Python pointed nowhere; a hang past 60 s fails the case.
fn run(args: &[String], cwd: &Path) -> Outcome {
    let started = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(args)
        .current_dir(cwd)
        .env("HARNESS_PYTHON", "/nonexistent/python-for-bad-input-tests")
        .env_remove("VIRTUAL_ENV")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if started.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("{args:?} hung for more than 60 s");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let output = child.wait_with_output().unwrap();
    Outcome {
        code: output.status.code(),
        stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        seconds: started.elapsed().as_secs_f64(),
    }
}

fn assert_refused(label: &str, outcome: &Outcome, needle: &str) {
    assert_eq!(
        outcome.code,
        Some(2),
        "{label}: wanted exit 2 (bad input) before Python starts; stderr: {}",
        outcome.stderr
    );
    assert!(
        outcome.stderr.contains(needle),
        "{label}: wanted {needle:?} in: {}",
        outcome.stderr
    );
    assert!(
        !outcome.stderr.contains("panicked"),
        "{label}: {}",
        outcome.stderr
    );
}

#[test]
fn malformed_scenarios_are_refused_naming_their_field() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("runs");
    let cases = scenario_cases();
    assert!(cases.len() >= 60, "{} cases", cases.len());
    let mut slowest = (0.0, "");
    for (k, (label, text, needle)) in cases.iter().enumerate() {
        let file = tmp.path().join(format!("case{k}.yaml"));
        std::fs::write(&file, text).unwrap();
        let args = vec![
            "run".to_owned(),
            file.display().to_string(),
            "--out".to_owned(),
            out.display().to_string(),
        ];
        let outcome = run(&args, &root());
        assert_refused(label, &outcome, needle);
        if outcome.seconds > slowest.0 {
            slowest = (outcome.seconds, label);
        }
    }
    // Nothing was written: no run started, not even outside --out.
    assert!(!out.exists(), "a refused scenario left {}", out.display());
    assert!(!tmp.path().join("escaped").exists());
    eprintln!(
        "{} scenario cases; slowest {:.3} s ({})",
        cases.len(),
        slowest.0,
        slowest.1
    );
}

#[test]
fn bad_command_lines_are_refused_naming_the_argument() {
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good.yaml");
    std::fs::write(&good, BASE).unwrap();
    let bad = tmp.path().join("bad.yaml");
    std::fs::write(&bad, "name: t\npart: {kind: gear, clearance_mm: -1}\n").unwrap();
    let mut slowest = 0.0_f64;
    for (label, args, needle) in command_line_cases() {
        let args: Vec<String> = args
            .iter()
            .map(|a| match *a {
                "SCENARIO" => good.display().to_string(),
                "BAD" => bad.display().to_string(),
                other => other.to_owned(),
            })
            .collect();
        let outcome = run(&args, tmp.path());
        assert_refused(label, &outcome, needle);
        slowest = slowest.max(outcome.seconds);
    }
    assert!(!tmp.path().join("runs").exists());
    eprintln!(
        "{} command lines; slowest {slowest:.3} s",
        command_line_cases().len()
    );
}
