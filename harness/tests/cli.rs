//! End to end through the built binary: exit codes, stdout/stderr, run directories.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The built binary, run from the checkout, with the caller's Python overrides removed.
fn harness_command(args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_harness"));
    command
        .args(args)
        .current_dir(root())
        .env_remove("HARNESS_PYTHON")
        .env_remove("VIRTUAL_ENV");
    command
}

fn harness(args: &[&str]) -> Output {
    harness_command(args).output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The single run directory a run wrote under `out`.
fn run_dir(out: &Path) -> PathBuf {
    let dirs: Vec<_> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs[0].clone()
}

#[test]
fn smoke_run_is_reproducible_from_scenario_and_seed() {
    let tmp = tempfile::tempdir().unwrap();
    let mut results = Vec::new();
    for k in 0..2 {
        let out = tmp.path().join(format!("out{k}"));
        let o = harness(&[
            "run",
            "scenarios/smoke.yaml",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "stderr: {}", text(&o.stderr));
        let stdout = text(&o.stdout);
        assert!(
            stdout.contains("gear") && stdout.contains("mujoco") && stdout.contains("direct"),
            "{stdout}"
        );
        let dir = run_dir(&out);
        for file in ["scenario.yaml", "run.json", "scene.json", "timing.jsonl"] {
            assert!(dir.join(file).is_file(), "{file} missing");
        }
        let jsonl = std::fs::read_to_string(dir.join("results.jsonl")).unwrap();
        let records: Vec<reports::TrialRecord> = jsonl
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(records.len(), 2);
        assert!(
            records
                .iter()
                .all(|r| r.part == "gear" && r.policy == "direct")
        );
        results.push(jsonl);
    }
    assert_eq!(
        results[0], results[1],
        "same scenario and seed, different results"
    );
}

#[test]
fn misspelt_key_is_rejected_with_file_line_and_suggestion() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("typo.yaml");
    std::fs::write(
        &path,
        "name: t\npart:\n  kind: gear\n  clearance_mm: 0.3\nsucess:\n  time_limit_s: 5\n",
    )
    .unwrap();
    let o = harness(&["run", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let stderr = text(&o.stderr);
    assert!(
        stderr.contains(&format!("{}:5:", path.display())),
        "{stderr}"
    );
    assert!(stderr.contains("did you mean `success`"), "{stderr}");
}

#[test]
fn bad_part_is_rejected_naming_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("bad.yaml");
    std::fs::write(
        &path,
        "name: t\npart:\n  kind: polygon\n  clearance_mm: 0.1\n  polygon: [[0, 0], [10, 10], [10, 0], [0, 5]]\n",
    )
    .unwrap();
    let o = harness(&["part", "show", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("part.polygon: the polygon is not simple"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn part_show_summarises_and_exports_meshes() {
    let tmp = tempfile::tempdir().unwrap();
    let o = harness(&[
        "part",
        "show",
        "scenarios/cross.yaml",
        "--export",
        tmp.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("clearance:   0.1 mm"), "{stdout}");
    assert!(stdout.contains("convex prisms"), "{stdout}");
    let peg = std::fs::read_to_string(tmp.path().join("cross_peg.obj")).unwrap();
    let hole = std::fs::read_to_string(tmp.path().join("cross_hole.obj")).unwrap();
    assert!(peg.lines().filter(|l| l.starts_with("o ")).count() >= 3);
    assert!(hole.lines().any(|l| l.starts_with("f ")));
    let o = harness(&[
        "part",
        "show",
        "scenarios/gear.yaml",
        "--export",
        tmp.path().to_str().unwrap(),
        "--format",
        "stl",
    ]);
    assert!(o.status.success());
    assert!(
        std::fs::read_to_string(tmp.path().join("gear_hole.stl"))
            .unwrap()
            .starts_with("solid hole")
    );
}

#[test]
fn python_without_the_engines_is_an_environment_error_with_a_fix() {
    let tmp = tempfile::tempdir().unwrap();
    let venv = tmp.path().join("bare");
    let made = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .unwrap();
    assert!(made.success());
    let out = tmp.path().join("out");
    let o = harness_command(&[
        "run",
        "scenarios/smoke.yaml",
        "--out",
        out.to_str().unwrap(),
    ])
    .env("HARNESS_PYTHON", venv.join("bin/python"))
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    let stderr = text(&o.stderr);
    assert!(stderr.contains("Python packages missing"), "{stderr}");
    assert!(stderr.contains("pip install -r"), "{stderr}");
}

#[test]
fn unknown_backend_flag_is_bad_input() {
    let o = harness(&["run", "scenarios/smoke.yaml", "--backend", "gazebo"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--backend gazebo"));
}

/// Runs two short gear trials with `extra` YAML appended; returns their records.
fn run_variant(extra: &str) -> (Output, Vec<reports::TrialRecord>) {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("variant.yaml");
    let base = "name: variant\nseed: 3\npart: {kind: gear, clearance_mm: 0.3, depth_mm: 8}\n\
                success: {time_limit_s: 10}\n";
    std::fs::write(&path, format!("{base}{extra}")).unwrap();
    let out = tmp.path().join("out");
    let o = harness(&[
        "run",
        path.to_str().unwrap(),
        "--trials",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let jsonl = std::fs::read_to_string(run_dir(&out).join("results.jsonl")).unwrap();
    let records = jsonl
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (o, records)
}

#[test]
fn unstable_simulation_is_recorded_as_sim_fault_and_the_run_goes_on() {
    // Any penetration at all counts as runaway here.
    let (o, records) = run_variant("physics:\n  max_penetration_mm: 0.0000001\n");
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(records.len(), 2, "both trials recorded");
    for r in &records {
        assert_eq!(r.outcome, reports::Outcome::SimFault, "{}", r.reason);
        assert!(r.reason.contains("penetration"), "{}", r.reason);
    }
}

#[test]
fn python_exception_is_recorded_as_error_with_its_traceback() {
    // A hole beyond the iiwa's reach: the env's IK raises at reset.
    let (o, records) = run_variant("hole:\n  position_m: [2.0, 0.0, 0.1]\n");
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(records.len(), 2);
    for r in &records {
        assert_eq!(r.outcome, reports::Outcome::Error);
        assert!(r.reason.contains("out of the iiwa's reach"), "{}", r.reason);
        assert!(
            r.reason.contains("Traceback") || r.reason.contains("File \""),
            "{}",
            r.reason
        );
    }
}

fn write_scenario(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("scenario.yaml");
    std::fs::write(&path, text).unwrap();
    path
}

fn harness_with_cache(args: &[&str], cache: &Path) -> Output {
    harness_command(args)
        .env("HARNESS_CACHE", cache)
        .output()
        .unwrap()
}

#[test]
fn manifold_build_caches_and_eval_reports_errors_and_times() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let scenario = write_scenario(
        tmp.path(),
        "name: m\npart: {kind: cross, clearance_mm: 0.1}\nmanifold: {count: 600}\n\
         projection: {mlp: {width: 32, hidden_layers: 2, epochs: 3, batch_size: 128}}\n",
    );
    let s = scenario.to_str().unwrap();
    let first = harness_with_cache(&["manifold", "build", s], &cache);
    assert!(first.status.success(), "{}", text(&first.stderr));
    assert!(
        text(&first.stdout).contains("600 poses (geometric sampler, seed 0), built"),
        "{}",
        text(&first.stdout)
    );
    let again = harness_with_cache(&["manifold", "build", s], &cache);
    assert!(
        text(&again.stdout).contains("reused from the cache"),
        "{}",
        text(&again.stdout)
    );
    let eval = harness_with_cache(&["manifold", "eval", s, "--queries", "200"], &cache);
    assert!(eval.status.success(), "{}", text(&eval.stderr));
    let out = text(&eval.stdout);
    assert!(out.contains("2 x 32") && out.contains("trained"), "{out}");
    assert!(
        out.contains("held-out queries: 200") && out.contains("time per 100 poses: kd-tree"),
        "{out}"
    );
    let files: Vec<String> = std::fs::read_dir(&cache)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        files
            .iter()
            .any(|f| f.starts_with("manifold-cross-") && f.ends_with(".safetensors")),
        "{files:?}"
    );
    assert!(
        files.iter().any(|f| f.starts_with("mlp-cross-")),
        "{files:?}"
    );
}

#[test]
fn manifold_policy_runs_paired_with_the_baseline_and_prints_table_one() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let scenario = write_scenario(
        tmp.path(),
        "name: paired\nseed: 3\ntrials: 2\npart: {kind: gear, clearance_mm: 0.3, depth_mm: 8}\n\
         hole: {error_xy_mm: 1.0, error_rotation_deg: 0.5}\npolicies: [direct, manifold]\n\
         manifold: {count: 3000}\nprojection: {kind: kdtree}\nsuccess: {time_limit_s: 40}\n",
    );
    let out = tmp.path().join("out");
    let o = harness_with_cache(
        &[
            "run",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &cache,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("Table I") && stdout.contains("Success, manifold [%]"),
        "{stdout}"
    );
    let dir = run_dir(&out);
    let jsonl = std::fs::read_to_string(dir.join("results.jsonl")).unwrap();
    let records: Vec<reports::TrialRecord> = jsonl
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 4);
    let manifold: Vec<_> = records.iter().filter(|r| r.policy == "manifold").collect();
    assert_eq!(manifold.len(), 2);
    // Same draws for both policies: a paired comparison.
    for m in &manifold {
        let d = records
            .iter()
            .find(|r| r.policy == "direct" && r.trial == m.trial)
            .unwrap();
        assert_eq!(d.hole_error, m.hole_error);
        if m.observations > 0 {
            assert!(m.registration_iterations >= 1);
            assert_ne!(
                m.estimate_error, d.estimate_error,
                "registration changed the estimate"
            );
        }
    }
    let timing = std::fs::read_to_string(dir.join("timing.jsonl")).unwrap();
    assert!(
        timing
            .lines()
            .any(|l| l.contains("\"registration_time_s\":") && !l.contains("null"))
            || manifold.iter().all(|m| m.observations == 0)
    );
}
