//! The run directory through the built binary, with no Python: each case is refused (or
//! repaired) before an interpreter starts, so Python is pointed at a path that does not
//! exist, and reaching it would exit 3. The run directories are made with the harness
//! library as a run makes them.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use harness::rundir::{RunDir, TrialTiming, identity};
use harness::scenario::Scenario;
use reports::{Outcome, TrialIdentity, TrialRecord};

const SCENARIO: &str = "name: fake\nseed: 3\ntrials: 4\npolicies: [direct]\npart: {kind: gear, \
                        clearance_mm: 0.3}\n";

fn harness(args: &[&str], python: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(args)
        .env("HARNESS_PYTHON", python)
        .env_remove("VIRTUAL_ENV")
        .env_remove("PYTHONHOME")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap()
}

const NO_PYTHON: &str = "/nonexistent/python-for-run-dir-tests";

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A run directory of [`SCENARIO`] as a run interrupted after trials 0 (an `error`) and 2
/// (in the journal only, as trial 1 had not finished) leaves it.
fn interrupted_run(parent: &Path) -> PathBuf {
    let scenario = Scenario::parse(SCENARIO, Path::new("fake.yaml")).unwrap();
    let part = policies::part::Part::build(&scenario.part).unwrap();
    let config = harness::scene::scene_config(&scenario, &part).to_json();
    let mut info = serde_json::json!({"seed": 3, "trials": 4, "backend": "mujoco", "shard": null});
    for (key, value) in identity::fields(&scenario).unwrap() {
        info[key] = value;
    }
    let info = serde_json::to_string_pretty(&info).unwrap();
    let effective = serde_saphyr::to_string(&scenario).unwrap();
    let mut run = RunDir::create(
        parent,
        "fake",
        &[
            ("scene.json", config.as_bytes()),
            ("run.json", info.as_bytes()),
            ("scenario.yaml", effective.as_bytes()),
        ],
    )
    .unwrap();
    run.plan((0..4).map(|t| (t, "direct".to_owned())).collect())
        .unwrap();
    for (trial, outcome) in [(0, Outcome::Error), (2, Outcome::Inserted)] {
        let record = TrialRecord {
            outcome,
            ..TrialRecord::unfinished(TrialIdentity::example(trial, "direct"), [0.0; 6])
        };
        let timing = TrialTiming {
            trial,
            policy: "direct",
            wall_time_s: 1.0,
            sim_time_s: 2.0,
            registration_time_s: None,
        };
        run.append(&record, &timing).unwrap();
    }
    run.path.clone()
}

/// `harness run --resume DIR [extra]` with no Python.
fn resume(dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["run", "--resume", dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    harness(&args, NO_PYTHON)
}

fn assert_exit(o: &Output, code: i32, needles: &[&str]) {
    let text = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{text}");
    for needle in needles {
        assert!(text.contains(needle), "wanted {needle:?} in: {text}");
    }
    assert!(!text.contains("panicked"), "{text}");
}

#[test]
fn a_journal_with_a_bad_byte_is_refused_as_a_file_error_and_kept_with_or_without_retry() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = interrupted_run(tmp.path());
    let journal = dir.join("journal.jsonl");
    let mut bytes = std::fs::read(&journal).unwrap();
    bytes.insert(20, 0xff);
    std::fs::write(&journal, &bytes).unwrap();
    for extra in [&[][..], &["--retry-errors", "-j", "1"][..]] {
        let o = resume(&dir, extra);
        assert_exit(&o, 1, &["journal.jsonl", "not UTF-8"]);
        assert_eq!(std::fs::read(&journal).unwrap(), bytes, "{extra:?}");
    }
    // A report reads it the same way: refused, not read as empty.
    let o = harness(&["report", dir.to_str().unwrap()], NO_PYTHON);
    assert_exit(&o, 1, &["journal.jsonl"]);
    assert!(!dir.join("report").exists());
}

#[test]
fn a_corrupt_results_file_or_a_journal_that_is_a_directory_is_a_file_error() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = interrupted_run(tmp.path());
    let results = dir.join("results.jsonl");
    let text = std::fs::read_to_string(&results).unwrap();
    std::fs::write(&results, text.replacen("\"error\"", "\"inserted\"", 1)).unwrap();
    assert_exit(
        &resume(&dir, &[]),
        1,
        &["results.jsonl:1", "differs from its line in the journal"],
    );
    std::fs::write(&results, text).unwrap();
    let journal = dir.join("journal.jsonl");
    let saved = std::fs::read(&journal).unwrap();
    std::fs::remove_file(&journal).unwrap();
    std::fs::create_dir(&journal).unwrap();
    assert_exit(&resume(&dir, &[]), 1, &["journal.jsonl"]);
    std::fs::remove_dir(&journal).unwrap();
    std::fs::write(&journal, saved).unwrap();
    // Intact again: it gets as far as Python (exit 3), having kept both trials.
    let o = resume(&dir, &[]);
    assert_exit(&o, 3, &[NO_PYTHON]);
}

#[test]
fn a_resume_of_an_edited_scenario_is_refused_naming_each_changed_key() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = interrupted_run(tmp.path());
    let path = dir.join("scenario.yaml");
    let text = std::fs::read_to_string(&path).unwrap();
    let edited = text
        .replace("seed: 3", "seed: 4")
        .replace("trials: 4", "trials: 2")
        .replace("clearance_mm: 0.3", "clearance_mm: 0.5");
    assert_ne!(edited, text);
    std::fs::write(&path, &edited).unwrap();
    let o = resume(&dir, &[]);
    assert_exit(
        &o,
        2,
        &[
            "`seed`: 3 → 4",
            "`trials`: 4 → 2",
            "`part.clearance_mm`: 0.3 → 0.5",
        ],
    );
    let journal = std::fs::read_to_string(dir.join("journal.jsonl")).unwrap();
    assert_eq!(journal.lines().count(), 2, "nothing was written");
}

#[test]
fn a_scene_file_cut_short_is_written_again_when_the_run_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = interrupted_run(tmp.path());
    let scene = dir.join("scene.json");
    let whole = std::fs::read(&scene).unwrap();
    std::fs::write(&scene, &whole[..whole.len() / 2]).unwrap();
    let o = resume(&dir, &[]);
    assert_exit(&o, 3, &["repaired", "scene.json"]);
    assert_eq!(std::fs::read(&scene).unwrap(), whole);
    serde_json::from_slice::<serde_json::Value>(&whole).unwrap();
}

#[test]
fn a_second_resume_of_a_running_directory_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = interrupted_run(tmp.path());
    // The first resume holds the directory while its "Python" takes its time to answer.
    let slow_python = tmp.path().join("slow-python");
    std::fs::write(&slow_python, "#!/bin/sh\nsleep 30\n").unwrap();
    std::process::Command::new("chmod")
        .args(["+x", slow_python.to_str().unwrap()])
        .status()
        .unwrap();
    let mut first = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(["run", "--resume", dir.to_str().unwrap()])
        .env("HARNESS_PYTHON", &slow_python)
        .env_remove("VIRTUAL_ENV")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let lock = dir.join("run.lock");
    let started = std::time::Instant::now();
    while !lock.exists() {
        assert!(
            started.elapsed().as_secs() < 30,
            "the first resume never took the lock"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let second = resume(&dir, &[]);
    first.kill().unwrap();
    first.wait().unwrap();
    assert_exit(
        &second,
        1,
        &[
            &format!("process {}", first.id()),
            "run.lock",
            "one run at a time",
        ],
    );
    // The killed run's lock is stale: the next resume takes it over and says so.
    let third = resume(&dir, &[]);
    assert_exit(&third, 3, &["is gone; taking it over"]);
}

#[test]
fn python_environment_faults_exit_3_with_one_clear_message() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = tmp.path().join("s.yaml");
    std::fs::write(&scenario, SCENARIO).unwrap();
    let out = tmp.path().join("runs");
    let args = [
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let o = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(args)
        .env("PYTHONHOME", "/nonexistent")
        .env_remove("HARNESS_PYTHON")
        .env_remove("VIRTUAL_ENV")
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert_exit(&o, 3, &["PYTHONHOME=/nonexistent", "unset PYTHONHOME"]);
    assert!(!stderr(&o).contains("Fatal Python error"), "{}", stderr(&o));
    let o = harness(&args, "/bin/true");
    assert_exit(
        &o,
        3,
        &["/bin/true printed \"\"", "not a Python interpreter"],
    );
    assert!(!stderr(&o).contains("is Python ,"), "{}", stderr(&o));
    let o = harness(&args, NO_PYTHON);
    assert_exit(&o, 3, &["No such file or directory"]);
    assert_eq!(
        stderr(&o).matches("No such file or directory").count(),
        1,
        "the OS error is said once: {}",
        stderr(&o)
    );
    assert!(!out.exists(), "no run directory before Python is ready");
}
