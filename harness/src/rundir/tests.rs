//! The run directory's promises, by example and as properties: a run interrupted at any
//! write and resumed equals an uninterrupted one byte for byte, and a journal or results
//! file with any truncation or changed byte is either resumed to that same result or
//! refused, naming the file, with nothing deleted.

use rand::{Rng as _, SeedableRng as _};
use reports::{Outcome, TrialIdentity};

use super::*;

fn record(trial: u32, policy: &str, outcome: Outcome) -> TrialRecord {
    TrialRecord {
        outcome,
        ..TrialRecord::unfinished(TrialIdentity::example(trial, policy), [0.0; 6])
    }
}

fn timing(trial: u32, policy: &str) -> TrialTiming<'_> {
    TrialTiming {
        trial,
        policy,
        wall_time_s: 1.0 + f64::from(trial),
        sim_time_s: 2.0,
        registration_time_s: None,
    }
}

fn append(run: &mut RunDir, trial: u32, policy: &str, outcome: Outcome) {
    run.append(&record(trial, policy, outcome), &timing(trial, policy))
        .unwrap();
}

fn trials_in(path: &Path) -> Vec<(u32, String)> {
    read_records(path)
        .unwrap()
        .into_iter()
        .map(|r| (r.trial, r.policy))
        .collect()
}

fn key(trial: u32, policy: &str) -> (u32, String) {
    (trial, policy.to_owned())
}

const FILES: [(&str, &[u8]); 3] = [
    ("scene.json", b"{\"scene\": 1}\n"),
    ("run.json", b"{}\n"),
    ("scenario.yaml", b"name: r\n"),
];

fn rank(trial: u32, policy: &str) -> usize {
    trial as usize * 2 + usize::from(policy == "manifold")
}

#[test]
fn results_stay_canonical_while_the_journal_keeps_every_finished_trial() {
    let dir = tempfile::tempdir().unwrap();
    let mut run = RunDir::create(dir.path(), "r", &FILES).unwrap();
    let results = run.path.join("results.jsonl");
    let order = vec![
        key(0, "direct"),
        key(0, "manifold"),
        key(1, "direct"),
        key(1, "manifold"),
    ];
    run.plan(order.clone()).unwrap();
    // Trials end out of order (workers): results.jsonl holds only a canonical prefix.
    append(&mut run, 1, "direct", Outcome::Inserted);
    append(&mut run, 0, "manifold", Outcome::Jammed);
    assert!(trials_in(&results).is_empty());
    append(&mut run, 0, "direct", Outcome::Inserted);
    assert_eq!(trials_in(&results), order[..3]);
    // Killed here: a reopened run has all three, from results and journal alike.
    let path = run.path.clone();
    drop(run);
    let reopened = RunDir::reopen(path, &FILES).unwrap();
    assert!(reopened.notices.is_empty(), "{:?}", reopened.notices);
    assert_eq!(
        reopened.records.len(),
        3,
        "one record per trial, from results and journal alike"
    );
    let mut run = reopened.run;
    run.plan(order.clone()).unwrap();
    append(&mut run, 1, "manifold", Outcome::Error);
    assert_eq!(trials_in(&results), order);
    // A retried trial's newer line replaces its old one when the run finishes.
    append(&mut run, 1, "manifold", Outcome::Inserted);
    let path = run.finish(&rank).unwrap();
    let finished = read_records(&results).unwrap();
    assert_eq!(finished.len(), 4);
    assert_eq!(finished[3].outcome, Outcome::Inserted);
    assert!(!path.join(JOURNAL).exists());
    assert!(verify_finished(&path).unwrap());
    let timing = std::fs::read_to_string(path.join("timing.jsonl")).unwrap();
    assert_eq!(timing.lines().count(), 4);
    // A finished run reopened (to retry its errors) keeps every trial.
    let reopened = RunDir::reopen(path.clone(), &FILES).unwrap();
    assert_eq!(reopened.records.len(), 4);
    let path = reopened.run.finish(&rank).unwrap();
    assert_eq!(read_records(&results).unwrap(), finished);
    assert!(verify_finished(&path).unwrap());
}

#[test]
fn a_journal_that_cannot_be_read_is_refused_and_kept_never_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let mut run = RunDir::create(dir.path(), "r", &FILES).unwrap();
    run.plan(vec![key(0, "direct"), key(1, "direct")]).unwrap();
    // Trial 1 finishes first: it is in the journal only.
    append(&mut run, 1, "direct", Outcome::Inserted);
    let path = run.path.clone();
    drop(run);
    let journal = path.join(JOURNAL);
    let mut bytes = std::fs::read(&journal).unwrap();
    bytes.insert(10, 0xff);
    std::fs::write(&journal, &bytes).unwrap();
    let err = RunDir::reopen(path.clone(), &FILES)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("journal.jsonl") && err.contains("not UTF-8"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&journal).unwrap(),
        bytes,
        "the journal is kept"
    );
    std::fs::write(&journal, "no tab here\n").unwrap();
    let err = RunDir::reopen(path, &FILES).unwrap_err().to_string();
    assert!(
        err.contains("journal.jsonl:1") && err.contains("not a journal line"),
        "{err}"
    );
    assert!(journal.is_file());
}

#[test]
fn an_unfinished_run_reads_with_its_journal_and_a_finished_one_without() {
    let dir = tempfile::tempdir().unwrap();
    let mut run = RunDir::create(dir.path(), "r", &FILES).unwrap();
    run.plan(vec![key(0, "direct"), key(1, "direct")]).unwrap();
    // Trial 1 first: in the journal only, not yet in results.jsonl.
    append(&mut run, 1, "direct", Outcome::Inserted);
    let read = journaled_run(&run.path).unwrap().unwrap();
    assert_eq!(read.records.len(), 1);
    assert_eq!((read.records[0].trial, read.timings.len()), (1, 1));
    append(&mut run, 0, "direct", Outcome::Jammed);
    let read = journaled_run(&run.path).unwrap().unwrap();
    assert_eq!(
        read.records.len(),
        2,
        "one per trial, results and journal merged"
    );
    let path = run.finish(&|t, _| t as usize).unwrap();
    assert!(journaled_run(&path).unwrap().is_none());
    // A finished run's files are checked against their digest.
    let results = path.join("results.jsonl");
    let text = std::fs::read_to_string(&results).unwrap();
    std::fs::write(&results, text.replace("jammed", "inserted")).unwrap();
    let err = verify_finished(&path).unwrap_err().to_string();
    assert!(err.contains("results.sha256"), "{err}");
}

#[test]
fn a_second_writer_of_a_run_directory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::create(dir.path(), "r", &FILES).unwrap();
    let err = RunDir::reopen(run.path.clone(), &FILES)
        .unwrap_err()
        .to_string();
    assert!(err.contains("run.lock"), "{err}");
    let path = run.path.clone();
    drop(run);
    assert!(RunDir::reopen(path, &FILES).is_ok());
}

#[test]
fn a_derived_file_cut_short_is_written_again_on_resume() {
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::create(dir.path(), "r", &FILES).unwrap();
    let path = run.path.clone();
    drop(run);
    // Left by a run that failed on a full disk before files were written atomically.
    std::fs::write(path.join("scene.json"), b"{\"sce").unwrap();
    let reopened = RunDir::reopen(path.clone(), &FILES).unwrap();
    assert_eq!(std::fs::read(path.join("scene.json")).unwrap(), FILES[0].1);
    assert!(
        reopened.notices.iter().any(|n| n.contains("scene.json")),
        "{:?}",
        reopened.notices
    );
}

#[test]
fn a_run_directory_that_cannot_be_completed_is_removed() {
    let dir = tempfile::tempdir().unwrap();
    // A write that fails for good (not a crash: the process lives on to clean up).
    std::fs::create_dir_all(dir.path().join("r")).unwrap();
    let blocked = tempfile::tempdir().unwrap();
    std::fs::write(blocked.path().join("parent-is-a-file"), b"").unwrap();
    assert!(RunDir::create(&blocked.path().join("parent-is-a-file"), "r", &FILES).is_err());
    // A crash mid-way leaves no complete scenario.yaml (written last), so nothing
    // resumes it as a run.
    for at in 0..6 {
        let made = RunDir::create_with(dir.path(), "c", &FILES, Writes::crashing_at(at, 0.5));
        assert!(made.is_err(), "write {at}");
    }
    for entry in std::fs::read_dir(dir.path()).unwrap().flatten() {
        let scenario = entry.path().join("scenario.yaml");
        if scenario.exists() {
            assert_eq!(std::fs::read(&scenario).unwrap(), FILES[2].1);
        }
    }
}

#[test]
fn run_directories_are_created_exclusively() {
    let dir = tempfile::tempdir().unwrap();
    let a = RunDir::create(dir.path(), "same", &FILES).unwrap();
    let b = RunDir::create(dir.path(), "same", &FILES).unwrap();
    assert_ne!(a.path, b.path);
    assert_eq!(b.path.file_name().unwrap(), "same-2");
    for bad in ["../escaped", ".hidden", "a/b", ""] {
        assert!(RunDir::create(dir.path(), bad, &FILES).is_err(), "{bad}");
    }
    assert!(!dir.path().parent().unwrap().join("escaped").exists());
}

#[test]
fn utc_stamp_matches_known_dates() {
    assert_eq!(super::utc_stamp(0), "19700101T000000Z");
    assert_eq!(super::utc_stamp(951_782_400), "20000229T000000Z");
    assert_eq!(super::utc_stamp(1_797_170_400), "20261213T140000Z");
}

// ---- properties ----

/// The property runs' trials, in canonical order, and the order they finish in (as
/// workers would end them).
const POLICIES: [&str; 2] = ["direct", "manifold"];
const FINISH_ORDER: [(u32, usize); 8] = [
    (1, 0),
    (0, 1),
    (0, 0),
    (2, 1),
    (1, 1),
    (3, 0),
    (2, 0),
    (3, 1),
];

fn plan() -> Vec<Key> {
    (0..4)
        .flat_map(|t| POLICIES.iter().map(move |p| key(t, p)))
        .collect()
}

fn outcome(trial: u32, policy: &str) -> Outcome {
    match (trial + u32::from(policy == "manifold")) % 3 {
        0 => Outcome::Inserted,
        1 => Outcome::Jammed,
        _ => Outcome::Timeout,
    }
}

/// What a run leaves that must not depend on how it got there.
fn finished_files(path: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(path)
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_file())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

/// Runs (or goes on with) the property run in `run` until it finishes or a write fails.
fn go_on(mut run: RunDir, done: &[TrialRecord]) -> anyhow::Result<PathBuf> {
    run.plan(plan())?;
    for (trial, p) in FINISH_ORDER {
        let policy = POLICIES[p];
        if done.iter().any(|r| r.trial == trial && r.policy == policy) {
            continue;
        }
        // A worker killed mid-log leaves its partial log behind.
        std::fs::create_dir_all(run.path.join("mcap"))?;
        let log = run.log_path(trial, policy);
        std::fs::write(log.with_extension("mcap.partial"), b"partial")?;
        std::fs::rename(log.with_extension("mcap.partial"), &log)?;
        run.append(
            &record(trial, policy, outcome(trial, policy)),
            &timing(trial, policy),
        )?;
    }
    run.finish(&rank)
}

/// One uninterrupted run: its finished files and how many writes it made.
fn uninterrupted(parent: &Path) -> (Vec<(String, Vec<u8>)>, usize) {
    let run = RunDir::create(parent, "whole", &FILES).unwrap();
    let path = run.path.clone();
    // Count the writes: the same run through a counter that never crashes.
    let counted = RunDir::create_with(
        parent,
        "counted",
        &FILES,
        Writes::crashing_at(usize::MAX, 1.0),
    )
    .unwrap();
    let counted_path = counted.path.clone();
    go_on(run, &[]).unwrap();
    let count = {
        let mut run = counted;
        run.plan(plan()).unwrap();
        for (trial, p) in FINISH_ORDER {
            let policy = POLICIES[p];
            run.append(
                &record(trial, policy, outcome(trial, policy)),
                &timing(trial, policy),
            )
            .unwrap();
        }
        // Finish's writes (no partial logs here): 3 files x 2 + the journal's removal.
        run.writes.count() + 7
    };
    std::fs::remove_dir_all(counted_path).unwrap();
    (finished_files(&path), count)
}

/// Resumes `path` until it finishes, the way `harness run --resume` would (each resume
/// may crash again at `second_crash`).
fn resume(path: &Path, second_crash: Option<(usize, f64)>) -> anyhow::Result<PathBuf> {
    let writes = second_crash.map_or_else(Writes::default, |(at, f)| Writes::crashing_at(at, f));
    let first =
        RunDir::reopen_with(path.to_owned(), &FILES, writes).and_then(|r| go_on(r.run, &r.records));
    if first.is_ok() {
        return first;
    }
    let reopened = RunDir::reopen(path.to_owned(), &FILES)?;
    go_on(reopened.run, &reopened.records)
}

#[test]
fn a_run_interrupted_at_any_write_resumes_to_the_uninterrupted_result() {
    let parent = tempfile::tempdir().unwrap();
    let (whole, writes) = uninterrupted(parent.path());
    assert!(writes >= 20, "only {writes} write points");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut points = 0;
    for at in 0..writes {
        for fraction in [0.0, 0.5, 1.0] {
            let name = format!("crash-{at}-{fraction}");
            let crashed = RunDir::create_with(
                parent.path(),
                &name,
                &FILES,
                Writes::crashing_at(at, fraction),
            )
            .and_then(|run| go_on(run, &[]));
            assert!(crashed.is_err(), "write {at} did not stop the run");
            let path = parent.path().join(&name);
            if !path.join("scenario.yaml").exists() {
                // Stopped before the directory was a run: it is started again.
                assert!(!path.join("results.jsonl").exists());
                continue;
            }
            // Half the resumes are interrupted again, somewhere.
            let second = rng
                .random_bool(0.5)
                .then(|| (rng.random_range(0..writes), 0.5));
            let path = resume(&path, second).unwrap_or_else(|e| panic!("{name}: {e:#}"));
            let files = finished_files(&path);
            assert_eq!(
                files.iter().map(|f| &f.0).collect::<Vec<_>>(),
                whole.iter().map(|f| &f.0).collect::<Vec<_>>(),
                "{name}"
            );
            assert!(
                files == whole,
                "{name}: the files differ from the uninterrupted run's"
            );
            let logs = std::fs::read_dir(path.join("mcap")).unwrap().count();
            assert_eq!(logs, 8, "{name}: one finished log per trial, none partial");
            points += 1;
        }
    }
    eprintln!("{points} interruptions of {writes} write points resumed");
    assert!(points >= 60, "{points} interruptions resumed");
}

#[test]
fn a_corrupted_journal_or_results_file_is_resumed_whole_or_refused_never_lost() {
    let parent = tempfile::tempdir().unwrap();
    let (whole, writes) = uninterrupted(parent.path());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (mut resumed, mut refused) = (0, 0);
    for case in 0..120 {
        let name = format!("case-{case}");
        // Stopped somewhere after a few trials (in progress), or finished.
        let finished = case % 4 == 3;
        let stop = if finished {
            usize::MAX
        } else {
            rng.random_range(12..writes - 7)
        };
        let _ = RunDir::create_with(parent.path(), &name, &FILES, Writes::crashing_at(stop, 1.0))
            .and_then(|run| go_on(run, &[]));
        let path = parent.path().join(&name);
        let target = if finished || rng.random_bool(0.5) {
            path.join("results.jsonl")
        } else {
            path.join(JOURNAL)
        };
        let mut bytes = std::fs::read(&target).unwrap();
        if bytes.is_empty() {
            continue;
        }
        let at = rng.random_range(0..bytes.len());
        if rng.random_bool(0.5) {
            bytes.truncate(at);
        } else {
            bytes[at] ^= 1 << rng.random_range(0..8);
        }
        std::fs::write(&target, &bytes).unwrap();
        let journal_before = path.join(JOURNAL).exists();
        match RunDir::reopen(path.clone(), &FILES) {
            Ok(reopened) => {
                let done = go_on(reopened.run, &reopened.records)
                    .unwrap_or_else(|e| panic!("{name}: reopened, then {e:#}"));
                assert!(
                    finished_files(&done) == whole,
                    "{name}: resumed to other results than the uninterrupted run's"
                );
                resumed += 1;
            }
            Err(e) => {
                let message = e.to_string();
                let file = target.file_name().unwrap().to_string_lossy().into_owned();
                assert!(message.contains(&file), "{name}: {message}");
                assert_eq!(
                    std::fs::read(&target).unwrap(),
                    bytes,
                    "{name}: a refused run is left as it was"
                );
                assert_eq!(
                    path.join(JOURNAL).exists(),
                    journal_before,
                    "{name}: a refused run keeps its journal"
                );
                refused += 1;
            }
        }
    }
    eprintln!("corruptions: {resumed} resumed, {refused} refused");
    assert!(resumed + refused >= 100, "{resumed} + {refused}");
    assert!(
        resumed > 0 && refused > 0,
        "{resumed} resumed, {refused} refused"
    );
}
