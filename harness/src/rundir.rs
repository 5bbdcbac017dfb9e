//! A run directory: the scenario as run, the run's metadata, and one JSON line per
//! trial. Every trial is on disk the moment it ends: its lines go first to
//! `journal.jsonl` (in the order trials end, whichever worker ran them), and on to
//! results.jsonl and timing.jsonl in canonical order as soon as every earlier trial is
//! there too, so results.jsonl is always canonical and an interrupted run loses nothing.
//! [`RunDir::finish`] folds what is left of the journal in (a retried trial's newer line
//! replaces its old one) and removes it, so a finished run's files are the same whatever
//! the workers, shards, interruptions or retries.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use reports::TrialRecord;
use serde::Serialize;

/// A trial's (trial, policy).
type Key = (u32, String);

#[derive(Debug)]
pub struct RunDir {
    pub path: PathBuf,
    results: BufWriter<File>,
    timing: BufWriter<File>,
    journal: BufWriter<File>,
    /// The run's trials in canonical order ([`RunDir::plan`]), and the first of them
    /// results.jsonl still waits for.
    order: Vec<Key>,
    next: usize,
    /// In results.jsonl already.
    written: std::collections::BTreeSet<Key>,
    /// Finished and in the journal, not yet in results.jsonl: (record line, timing line).
    pending: std::collections::BTreeMap<Key, (String, String)>,
}

const JOURNAL: &str = "journal.jsonl";

/// Wall-clock facts about a trial: not reproducible, so kept out of results.jsonl.
#[derive(Debug, Serialize)]
pub struct TrialTiming<'a> {
    pub trial: u32,
    pub policy: &'a str,
    pub wall_time_s: f64,
    pub sim_time_s: f64,
    /// Wall time of the registration (manifold policy).
    pub registration_time_s: Option<f64>,
}

/// Most `-2`, `-3`, ... suffixes tried for a name already taken.
const MAX_SUFFIX: u32 = 1000;

impl RunDir {
    /// Creates `parent/base_name` (or `base_name-2`, `-3`, ... when that exists) as a new
    /// directory: creation is exclusive, so two runs started together never share one.
    /// `base_name` must be one path component (the scenario validates the name in it).
    pub fn create(
        parent: &Path,
        base_name: &str,
        scenario_text: &str,
        run_info: &serde_json::Value,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(
            Path::new(base_name).components().count() == 1
                && !base_name.starts_with('.')
                && !base_name.contains(['/', '\\']),
            "run directory name {base_name:?} is not a single path component"
        );
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
        let mut path = parent.join(base_name);
        let mut suffix = 1;
        loop {
            match std::fs::create_dir(&path) {
                Ok(()) => break,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && suffix < MAX_SUFFIX => {
                    suffix += 1;
                    path = parent.join(format!("{base_name}-{suffix}"));
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("creating {}", path.display()));
                }
            }
        }
        std::fs::write(path.join("scenario.yaml"), scenario_text)
            .with_context(|| format!("writing {}/scenario.yaml", path.display()))?;
        let info = serde_json::to_string_pretty(run_info)?;
        std::fs::write(path.join("run.json"), info + "\n")
            .with_context(|| format!("writing {}/run.json", path.display()))?;
        Self::open(path)
    }

    fn open(path: PathBuf) -> anyhow::Result<Self> {
        let open = |name: &str| -> anyhow::Result<BufWriter<File>> {
            let file = OpenOptions::new()
                .create(true)
                .append(true)
                .open(path.join(name))
                .with_context(|| format!("opening {}/{name}", path.display()))?;
            Ok(BufWriter::new(file))
        };
        Ok(Self {
            results: open("results.jsonl")?,
            timing: open("timing.jsonl")?,
            journal: open(JOURNAL)?,
            path,
            order: Vec::new(),
            next: 0,
            written: Default::default(),
            pending: Default::default(),
        })
    }

    /// Reopens an interrupted run for appending, with the records it already holds: one
    /// per (trial, policy), results.jsonl's unless the journal has a later line for it (a
    /// retried trial). A line cut short by the interruption is removed (that trial runs
    /// again).
    pub fn reopen(path: PathBuf) -> anyhow::Result<(Self, Vec<TrialRecord>)> {
        for name in ["results.jsonl", "timing.jsonl", JOURNAL] {
            drop_partial_line(&path.join(name))?;
        }
        let mut latest: std::collections::BTreeMap<Key, TrialRecord> =
            read_records(&path.join("results.jsonl"))?
                .into_iter()
                .map(|r| ((r.trial, r.policy.clone()), r))
                .collect();
        let mut run = Self::open(path)?;
        run.written = latest.keys().cloned().collect();
        for entry in journal_entries(&run.path.join(JOURNAL))? {
            let key = (entry.record.trial, entry.record.policy.clone());
            run.pending
                .insert(key.clone(), (entry.record_line, entry.timing_line));
            latest.insert(key, entry.record);
        }
        Ok((run, latest.into_values().collect()))
    }

    /// The run's trials in canonical order: results.jsonl takes them in this order.
    /// Journal lines an interrupted run left are moved on at once where they can be.
    pub fn plan(&mut self, order: Vec<(u32, String)>) -> anyhow::Result<()> {
        self.order = order;
        self.next = 0;
        self.advance()
    }

    /// Writes pending lines to results.jsonl and timing.jsonl while the next trial in
    /// canonical order has finished.
    fn advance(&mut self) -> anyhow::Result<()> {
        while let Some(key) = self.order.get(self.next) {
            if self.written.contains(key) {
                // Already there (a retried trial's newer line waits for `finish`).
                self.next += 1;
                continue;
            }
            let Some((record_line, timing_line)) = self.pending.remove(key) else {
                break;
            };
            for (writer, line, name) in [
                (&mut self.results, record_line, "results.jsonl"),
                (&mut self.timing, timing_line, "timing.jsonl"),
            ] {
                writeln!(writer, "{line}")
                    .and_then(|()| writer.flush())
                    .with_context(|| format!("writing {}/{name}", self.path.display()))?;
            }
            self.written.insert(key.clone());
            self.next += 1;
        }
        Ok(())
    }

    /// The directory's own copy of the `.mcap` log of a trial.
    pub fn log_path(&self, trial: u32, policy: &str) -> PathBuf {
        self.path
            .join("mcap")
            .join(format!("trial{trial:04}-{policy}.mcap"))
    }

    /// A finished trial: in the journal at once (flushed), in results.jsonl as soon as
    /// every earlier trial is.
    pub fn append(&mut self, record: &TrialRecord, timing: &TrialTiming<'_>) -> anyhow::Result<()> {
        let record_line = serde_json::to_string(record)?;
        let timing_line = serde_json::to_string(timing)?;
        // Neither line can hold a raw tab (JSON escapes it), so it separates them.
        writeln!(self.journal, "{record_line}\t{timing_line}")
            .and_then(|()| self.journal.flush())
            .with_context(|| format!("writing {}/{JOURNAL}", self.path.display()))?;
        self.pending.insert(
            (record.trial, record.policy.clone()),
            (record_line, timing_line),
        );
        self.advance()
    }
}

/// The (trial, policy) a results or timing line is about.
fn line_key(line: &str) -> Option<(u64, String)> {
    let value: serde_json::Value = serde_json::from_str(line).ok()?;
    Some((
        value["trial"].as_u64()?,
        value["policy"].as_str()?.to_owned(),
    ))
}

/// `path`'s lines and then `later` sorted by `rank` of their (trial, policy), keeping
/// only the last line of each, written to a temporary file and renamed over `path`
/// (never half written).
fn rewrite_canonical(
    path: &Path,
    later: &[&str],
    rank: &dyn Fn(u32, &str) -> usize,
) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines: std::collections::BTreeMap<(usize, u64, String), &str> = Default::default();
    let all = text.lines().chain(later.iter().copied());
    for (n, line) in all.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let (trial, policy) = line_key(line)
            .with_context(|| format!("{}: line {}: not a trial line", path.display(), n + 1))?;
        let trial_u32 = u32::try_from(trial).unwrap_or(u32::MAX);
        lines.insert((rank(trial_u32, &policy), trial, policy), line);
    }
    let mut out = String::with_capacity(text.len());
    for line in lines.values() {
        out.push_str(line);
        out.push('\n');
    }
    let tmp = path.with_extension(format!("jsonl.tmp-{}", std::process::id()));
    std::fs::write(&tmp, out).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("replacing {}", path.display()))
}

impl RunDir {
    /// Every trial has finished: results.jsonl and timing.jsonl in canonical order, one
    /// line per (trial, policy) (a retried trial's last), the journal folded in and
    /// removed, and no unfinished logs left (`*.mcap.partial` of trials a dead worker or
    /// a kill interrupted).
    /// Consumes the run directory: nothing is appended after this.
    pub fn finish(mut self, rank: &dyn Fn(u32, &str) -> usize) -> anyhow::Result<PathBuf> {
        self.results.flush()?;
        self.timing.flush()?;
        // Every line is folded in or the run refuses to finish: the journal is removed
        // below, so a line skipped here would be a finished trial lost.
        let entries = journal_entries(&self.path.join(JOURNAL))?;
        let records: Vec<&str> = entries.iter().map(|e| e.record_line.as_str()).collect();
        let timings: Vec<&str> = entries.iter().map(|e| e.timing_line.as_str()).collect();
        rewrite_canonical(&self.path.join("results.jsonl"), &records, rank)?;
        rewrite_canonical(&self.path.join("timing.jsonl"), &timings, rank)?;
        std::fs::remove_file(self.path.join(JOURNAL))
            .with_context(|| format!("removing {}/{JOURNAL}", self.path.display()))?;
        if let Ok(logs) = std::fs::read_dir(self.path.join("mcap")) {
            for log in logs.flatten() {
                if log.path().extension().is_some_and(|e| e == "partial") {
                    std::fs::remove_file(log.path())
                        .with_context(|| format!("removing {}", log.path().display()))?;
                }
            }
        }
        Ok(self.path)
    }
}

/// An unfinished run directory (one with a journal: `finish` removes it) as a report
/// reads it, without writing anything: results.jsonl's trials and the journal's, the
/// journal's line where both have one (a retried trial). `None` for a finished run.
pub fn journaled_run(dir: &Path) -> anyhow::Result<Option<reports::report::Run>> {
    let journal_path = dir.join(JOURNAL);
    if !journal_path.exists() {
        return Ok(None);
    }
    let optional = |name: &str| dir.join(name).is_file().then(|| dir.join(name));
    let mut records: std::collections::BTreeMap<Key, TrialRecord> = match optional("results.jsonl")
    {
        Some(path) => read_records(&path)?,
        None => Vec::new(),
    }
    .into_iter()
    .map(|r| ((r.trial, r.policy.clone()), r))
    .collect();
    let mut timings: std::collections::BTreeMap<Key, reports::report::TrialTiming> =
        match optional("timing.jsonl") {
            Some(path) => reports::report::read_jsonl(&path)?,
            None => Vec::new(),
        }
        .into_iter()
        .map(|t: reports::report::TrialTiming| ((t.trial, t.policy.clone()), t))
        .collect();
    for entry in journal_entries(&journal_path)? {
        let timing: reports::report::TrialTiming = serde_json::from_str(&entry.timing_line)
            .with_context(|| {
                format!(
                    "{}: the timing of trial {} {} is not a timing line",
                    journal_path.display(),
                    entry.record.trial,
                    entry.record.policy
                )
            })?;
        timings.insert((timing.trial, timing.policy.clone()), timing);
        records.insert(
            (entry.record.trial, entry.record.policy.clone()),
            entry.record,
        );
    }
    Ok(Some(reports::report::Run {
        dir: dir.to_owned(),
        records: records.into_values().collect(),
        timings: timings.into_values().collect(),
    }))
}

/// One line of the journal: a finished trial's results.jsonl and timing.jsonl lines.
struct JournalEntry {
    record_line: String,
    timing_line: String,
    record: TrialRecord,
}

/// Every line of the journal at `path` (none when there is no journal); a line that is
/// not a record and a timing, tab-separated, is an error naming file and line.
fn journal_entries(path: &Path) -> anyhow::Result<Vec<JournalEntry>> {
    let text = read_journal(path)?;
    let mut entries = Vec::new();
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.is_empty()) {
        let bad = || {
            format!(
                "{}:{}: not a journal line (a record and its timing, tab-separated); the \
                 run keeps the journal: repair or remove that line, then resume",
                path.display(),
                n + 1
            )
        };
        let (record_line, timing_line) = line.split_once('\t').with_context(bad)?;
        let record: TrialRecord = serde_json::from_str(record_line).with_context(bad)?;
        entries.push(JournalEntry {
            record_line: record_line.to_owned(),
            timing_line: timing_line.to_owned(),
            record,
        });
    }
    Ok(entries)
}

/// The journal's text: empty when there is none, an error naming the file when it cannot
/// be read (never an empty default: its lines are finished trials).
fn read_journal(path: &Path) -> anyhow::Result<String> {
    match std::fs::read(path) {
        Ok(bytes) => String::from_utf8(bytes).map_err(|e| {
            anyhow::anyhow!(
                "{}: byte {} is not UTF-8, so the finished trials it journals cannot be read; \
                 repair or remove that line, then resume",
                path.display(),
                e.utf8_error().valid_up_to()
            )
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(String::new()),
        Err(e) => Err(anyhow::anyhow!(
            "{}: cannot read the journal: {e}",
            path.display()
        )),
    }
}

/// Every record of a `results.jsonl`; a bad line is an error naming file and line.
pub fn read_records(path: &Path) -> anyhow::Result<Vec<TrialRecord>> {
    Ok(reports::report::read_jsonl(path)?)
}

fn drop_partial_line(path: &Path) -> anyhow::Result<()> {
    let Ok(bytes) = std::fs::read(path) else {
        return Ok(()); // absent: nothing to repair
    };
    let keep = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    if keep < bytes.len() {
        let file = OpenOptions::new()
            .write(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        file.set_len(keep as u64)
            .with_context(|| format!("truncating {}", path.display()))?;
    }
    Ok(())
}

/// `YYYYMMDDTHHMMSSZ` for a time since the Unix epoch (UTC, proleptic Gregorian).
pub fn utc_stamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil-from-days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use reports::{Outcome, TrialIdentity};

    fn record(trial: u32, policy: &str, outcome: Outcome) -> TrialRecord {
        TrialRecord {
            outcome,
            ..TrialRecord::unfinished(TrialIdentity::example(trial, policy), [0.0; 6])
        }
    }

    fn append(run: &mut RunDir, trial: u32, policy: &str, outcome: Outcome) {
        let timing = TrialTiming {
            trial,
            policy,
            wall_time_s: 1.0,
            sim_time_s: 2.0,
            registration_time_s: None,
        };
        run.append(&record(trial, policy, outcome), &timing)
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

    #[test]
    fn results_stay_canonical_while_the_journal_keeps_every_finished_trial() {
        let dir = tempfile::tempdir().unwrap();
        let mut run = RunDir::create(dir.path(), "r", "", &serde_json::json!({})).unwrap();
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
        let (mut run, records) = RunDir::reopen(path).unwrap();
        assert_eq!(
            records.len(),
            3,
            "one record per trial, from results and journal alike"
        );
        run.plan(order.clone()).unwrap();
        append(&mut run, 1, "manifold", Outcome::Error);
        assert_eq!(trials_in(&results), order);
        // A retried trial's newer line replaces its old one when the run finishes.
        append(&mut run, 1, "manifold", Outcome::Inserted);
        let rank =
            |trial: u32, policy: &str| trial as usize * 2 + usize::from(policy == "manifold");
        let path = run.finish(&rank).unwrap();
        let finished = read_records(&results).unwrap();
        assert_eq!(finished.len(), 4);
        assert_eq!(finished[3].outcome, Outcome::Inserted);
        assert!(!path.join(JOURNAL).exists());
        let timing = std::fs::read_to_string(path.join("timing.jsonl")).unwrap();
        assert_eq!(timing.lines().count(), 4);
    }

    #[test]
    fn a_journal_that_cannot_be_read_is_refused_and_kept_never_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let mut run = RunDir::create(dir.path(), "r", "", &serde_json::json!({})).unwrap();
        run.plan(vec![key(0, "direct"), key(1, "direct")]).unwrap();
        // Trial 1 finishes first: it is in the journal only.
        append(&mut run, 1, "direct", Outcome::Inserted);
        let path = run.path.clone();
        drop(run);
        let journal = path.join(JOURNAL);
        let mut bytes = std::fs::read(&journal).unwrap();
        bytes.insert(10, 0xff);
        std::fs::write(&journal, &bytes).unwrap();
        let err = RunDir::reopen(path.clone()).unwrap_err().to_string();
        assert!(
            err.contains("journal.jsonl") && err.contains("not UTF-8"),
            "{err}"
        );
        // A line that is no journal line stops the finish, and the journal stays.
        std::fs::write(&journal, "no tab here\n").unwrap();
        let run = RunDir::open(path.clone()).unwrap();
        let err = run.finish(&|t, _| t as usize).unwrap_err().to_string();
        assert!(
            err.contains("journal.jsonl:1") && err.contains("not a journal line"),
            "{err}"
        );
        assert!(journal.is_file());
    }

    #[test]
    fn an_unfinished_run_reads_with_its_journal_and_a_finished_one_without() {
        let dir = tempfile::tempdir().unwrap();
        let mut run = RunDir::create(dir.path(), "r", "", &serde_json::json!({})).unwrap();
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
    }

    #[test]
    fn run_directories_are_created_exclusively() {
        let dir = tempfile::tempdir().unwrap();
        let a = RunDir::create(dir.path(), "same", "", &serde_json::json!({})).unwrap();
        let b = RunDir::create(dir.path(), "same", "", &serde_json::json!({})).unwrap();
        assert_ne!(a.path, b.path);
        assert_eq!(b.path.file_name().unwrap(), "same-2");
        for bad in ["../escaped", ".hidden", "a/b", ""] {
            assert!(
                RunDir::create(dir.path(), bad, "", &serde_json::json!({})).is_err(),
                "{bad}"
            );
        }
        assert!(!dir.path().parent().unwrap().join("escaped").exists());
    }

    #[test]
    fn utc_stamp_matches_known_dates() {
        assert_eq!(super::utc_stamp(0), "19700101T000000Z");
        assert_eq!(super::utc_stamp(951_782_400), "20000229T000000Z");
        assert_eq!(super::utc_stamp(1_797_170_400), "20261213T140000Z");
    }
}
