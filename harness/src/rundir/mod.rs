//! A run directory: the scenario as run, the run's metadata, and one JSON line per
//! trial. Every trial is on disk the moment it ends: its lines go first to the
//! checksummed `journal.jsonl` (fsynced, in the order trials end, whichever worker ran
//! them), and on to results.jsonl and timing.jsonl in canonical order as soon as every
//! earlier trial is there too, so results.jsonl is always canonical and an interrupted
//! run loses nothing. [`RunDir::finish`] folds what is left of the journal in (a retried
//! trial's newer line replaces its old one), writes `results.sha256`, and only then
//! removes the journal, so a finished run's files are the same whatever the workers,
//! shards, interruptions or retries.
//!
//! Integrity, as one design: every whole file (scenario.yaml, run.json, scene.json,
//! results.jsonl at finish, the digest) is written complete or not at all
//! ([`files::Writes::replace`]); every read of a run file succeeds or fails naming the
//! file and line ([`recover`]); a last line cut short by a crash is the one repair made
//! silently, and it is counted and said; one process writes a directory at a time
//! ([`lock`]); a resume must be the same experiment ([`identity`]).

mod files;
pub mod identity;
mod journal;
mod lock;
mod recover;

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use reports::TrialRecord;
use serde::Serialize;

use files::Writes;
use journal::JOURNAL;
use recover::{DIGEST, RESULTS, TIMING};

/// A trial's (trial, policy).
type Key = (u32, String);

#[derive(Debug)]
pub struct RunDir {
    pub path: PathBuf,
    results: File,
    timing: File,
    journal: File,
    writes: Writes,
    /// The run's trials in canonical order ([`RunDir::plan`]), and the first of them
    /// results.jsonl still waits for.
    order: Vec<Key>,
    next: usize,
    /// In results.jsonl already.
    written: std::collections::BTreeSet<Key>,
    /// Finished and in the journal, not yet in results.jsonl: (record line, timing line).
    pending: std::collections::BTreeMap<Key, (String, String)>,
    /// Dropped last: the directory is this process's until then.
    _lock: lock::RunLock,
}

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

/// A run directory reopened: the run, the finished trials it holds (one per trial), and
/// what was repaired on the way (to be said).
#[derive(Debug)]
pub struct Reopened {
    pub run: RunDir,
    pub records: Vec<TrialRecord>,
    pub notices: Vec<String>,
}

/// Most `-2`, `-3`, ... suffixes tried for a name already taken.
const MAX_SUFFIX: u32 = 1000;

impl RunDir {
    /// Creates `parent/base_name` (or `base_name-2`, `-3`, ... when that exists) as a new
    /// directory holding `files` (name, contents), each complete or absent: creation is
    /// exclusive, so two runs started together never share one, and a directory whose
    /// files cannot all be written is removed again (no trial has run in it).
    /// `base_name` must be one path component (the scenario validates the name in it).
    pub fn create(parent: &Path, base_name: &str, files: &[(&str, &[u8])]) -> anyhow::Result<Self> {
        Self::create_with(parent, base_name, files, Writes::default())
    }

    fn create_with(
        parent: &Path,
        base_name: &str,
        files: &[(&str, &[u8])],
        mut writes: Writes,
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
        let lock = lock::acquire(&path, &mut |_| {})?;
        for (name, contents) in files {
            if let Err(e) = writes.replace(&path.join(name), contents) {
                if !writes.crashed() {
                    drop(lock);
                    let _ = std::fs::remove_dir_all(&path);
                }
                anyhow::bail!(
                    "writing {}/{name}: {e}; no trial had run, so the directory was removed",
                    path.display()
                );
            }
        }
        Self::open(path, writes, lock)
    }

    fn open(path: PathBuf, writes: Writes, lock: lock::RunLock) -> anyhow::Result<Self> {
        let open = |name: &str| -> anyhow::Result<File> {
            OpenOptions::new()
                .create(true)
                .append(true)
                .open(path.join(name))
                .with_context(|| format!("opening {}/{name}", path.display()))
        };
        Ok(Self {
            results: open(RESULTS)?,
            timing: open(TIMING)?,
            journal: open(JOURNAL)?,
            path,
            writes,
            order: Vec::new(),
            next: 0,
            written: Default::default(),
            pending: Default::default(),
            _lock: lock,
        })
    }

    /// Reopens an interrupted (or finished) run for appending, with the records it
    /// already holds: one per (trial, policy), results.jsonl's unless the journal has a
    /// later line for it (a retried trial). Everything is checked before anything is
    /// written; then a last line cut short by the interruption is removed (that trial
    /// runs again), and each of `derived` (files made from the scenario, such as
    /// scene.json) that is missing or differs is written again. Each repair is a notice.
    pub fn reopen(path: PathBuf, derived: &[(&str, &[u8])]) -> anyhow::Result<Reopened> {
        Self::reopen_with(path, derived, Writes::default())
    }

    fn reopen_with(
        path: PathBuf,
        derived: &[(&str, &[u8])],
        mut writes: Writes,
    ) -> anyhow::Result<Reopened> {
        let mut notices = Vec::new();
        let lock = lock::acquire(&path, &mut |n| notices.push(n))?;
        let recovered = recover::recover(&path)?;
        let records = recovered.records()?;
        let io = |what: String| move |e: std::io::Error| anyhow::anyhow!("{what}: {e}");
        for &(name, tail) in &recovered.torn {
            let file = path.join(name);
            let len = std::fs::metadata(&file)
                .map_err(io(file.display().to_string()))?
                .len();
            writes
                .truncate(&file, len - tail as u64)
                .map_err(io(format!("repairing {}", file.display())))?;
            notices.push(format!(
                "{}: its last line was cut short by the interruption ({tail} bytes); removed, \
                 so that trial runs again",
                file.display()
            ));
        }
        for (name, contents) in derived {
            let file = path.join(name);
            if std::fs::read(&file).ok().as_deref() != Some(*contents) {
                writes
                    .replace(&file, contents)
                    .map_err(io(format!("writing {}", file.display())))?;
                notices.push(format!(
                    "{}: missing or incomplete; written again from the scenario",
                    file.display()
                ));
            }
        }
        // From here on every line of results.jsonl is also in the journal, so the
        // finished run's digest is no longer needed to vouch for them.
        if recovered.journal.is_none() && !recovered.results.is_empty() {
            let timing: std::collections::BTreeMap<&Key, &String> =
                recovered.timing.iter().map(|(k, l)| (k, l)).collect();
            let mut text = String::new();
            for (key, record_line) in &recovered.results {
                let timing_line = timing.get(key).with_context(|| {
                    format!(
                        "{}: no line for trial {} {}, which results.jsonl holds",
                        path.join(TIMING).display(),
                        key.0,
                        key.1
                    )
                })?;
                text.push_str(&journal::line(record_line, timing_line));
            }
            writes
                .replace(&path.join(JOURNAL), text.as_bytes())
                .map_err(io(format!("writing {}/{JOURNAL}", path.display())))?;
        }
        if recovered.digest_present {
            writes
                .remove(&path.join(DIGEST))
                .map_err(io(format!("removing {}/{DIGEST}", path.display())))?;
        }
        let mut run = Self::open(path, writes, lock)?;
        run.written = recovered.results.iter().map(|(k, _)| k.clone()).collect();
        for entry in recovered.journal.into_iter().flatten() {
            run.pending
                .insert(entry.key, (entry.record_line, entry.timing_line));
        }
        Ok(Reopened {
            run,
            records: records.into_values().collect(),
            notices,
        })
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
            for (file, line, name) in [
                (&mut self.results, record_line, RESULTS),
                (&mut self.timing, timing_line, TIMING),
            ] {
                // Not fsynced: the journal already holds the line durably.
                self.writes
                    .append(file, format!("{line}\n").as_bytes(), false)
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

    /// A finished trial: in the journal at once (fsynced), in results.jsonl as soon as
    /// every earlier trial is.
    pub fn append(&mut self, record: &TrialRecord, timing: &TrialTiming<'_>) -> anyhow::Result<()> {
        let record_line = serde_json::to_string(record)?;
        let timing_line = serde_json::to_string(timing)?;
        self.writes
            .append(
                &mut self.journal,
                journal::line(&record_line, &timing_line).as_bytes(),
                true,
            )
            .with_context(|| format!("writing {}/{JOURNAL}", self.path.display()))?;
        self.pending.insert(
            (record.trial, record.policy.clone()),
            (record_line, timing_line),
        );
        self.advance()
    }

    /// Every trial has finished: results.jsonl and timing.jsonl replaced by their
    /// canonical order, one line per (trial, policy) (a retried trial's last), the digest
    /// written, and only then the journal removed; no unfinished logs left
    /// (`*.mcap.partial` of trials a dead worker or a kill interrupted).
    /// Consumes the run directory: nothing is appended after this.
    pub fn finish(mut self, rank: &dyn Fn(u32, &str) -> usize) -> anyhow::Result<PathBuf> {
        let recovered = recover::recover(&self.path)?;
        anyhow::ensure!(
            recovered.torn.is_empty(),
            "{}: a line is cut short: a write of this run failed",
            self.path.display()
        );
        let entries = recovered.journal.unwrap_or_default();
        let records = canonical(
            recovered
                .results
                .iter()
                .map(|(k, l)| (k, l.as_str()))
                .chain(entries.iter().map(|e| (&e.key, e.record_line.as_str()))),
            rank,
        );
        let timings = canonical(
            recovered
                .timing
                .iter()
                .map(|(k, l)| (k, l.as_str()))
                .chain(entries.iter().map(|e| (&e.key, e.timing_line.as_str()))),
            rank,
        );
        let dir = self.path.clone();
        let io = |what: &str| {
            let what = format!("{}/{what}", dir.display());
            move |e: std::io::Error| anyhow::anyhow!("{what}: {e}")
        };
        let writes = &mut self.writes;
        writes
            .replace(&dir.join(RESULTS), records.as_bytes())
            .map_err(io(RESULTS))?;
        writes
            .replace(&dir.join(TIMING), timings.as_bytes())
            .map_err(io(TIMING))?;
        let digest = recover::digest(records.as_bytes(), timings.as_bytes());
        writes
            .replace(&dir.join(DIGEST), digest.as_bytes())
            .map_err(io(DIGEST))?;
        writes.remove(&dir.join(JOURNAL)).map_err(io(JOURNAL))?;
        if let Ok(logs) = std::fs::read_dir(dir.join("mcap")) {
            for log in logs.flatten() {
                if log.path().extension().is_some_and(|e| e == "partial") {
                    writes
                        .remove(&log.path())
                        .with_context(|| format!("removing {}", log.path().display()))?;
                }
            }
        }
        Ok(dir)
    }
}

/// `lines` sorted by `rank` of their (trial, policy), keeping only the last line of each.
fn canonical<'a>(
    lines: impl Iterator<Item = (&'a Key, &'a str)>,
    rank: &dyn Fn(u32, &str) -> usize,
) -> String {
    let mut by_rank: std::collections::BTreeMap<(usize, &Key), &str> = Default::default();
    for (key, line) in lines {
        by_rank.insert((rank(key.0, &key.1), key), line);
    }
    by_rank.values().fold(String::new(), |mut out, line| {
        out.push_str(line);
        out.push('\n');
        out
    })
}

/// An unfinished run directory (one with a journal: `finish` removes it) as a report
/// reads it, without writing anything and checked as a resume would: results.jsonl's
/// trials and the journal's, the journal's line where both have one (a retried trial).
/// `None` for a finished run.
pub fn journaled_run(dir: &Path) -> anyhow::Result<Option<reports::report::Run>> {
    if !dir.join(JOURNAL).exists() {
        return Ok(None);
    }
    let recovered = recover::recover(dir)?;
    let mut timings: std::collections::BTreeMap<Key, reports::report::TrialTiming> =
        Default::default();
    let entry_timings = recovered
        .journal
        .iter()
        .flatten()
        .map(|e| (&e.key, e.timing_line.as_str()));
    for (key, line) in recovered
        .timing
        .iter()
        .map(|(k, l)| (k, l.as_str()))
        .chain(entry_timings)
    {
        let timing = serde_json::from_str(line).with_context(|| {
            format!(
                "{}: the timing of trial {} {} is not a timing line",
                dir.display(),
                key.0,
                key.1
            )
        })?;
        timings.insert(key.clone(), timing);
    }
    Ok(Some(reports::report::Run {
        dir: dir.to_owned(),
        records: recovered.records()?.into_values().collect(),
        timings: timings.into_values().collect(),
    }))
}

/// Whether a finished run's results.jsonl and timing.jsonl are as it wrote them:
/// `Ok(false)` when the run has no digest (an older harness wrote it).
pub fn verify_finished(dir: &Path) -> anyhow::Result<bool> {
    let digest_path = dir.join(DIGEST);
    if !digest_path.exists() {
        return Ok(false);
    }
    let read = |name: &str| {
        std::fs::read(dir.join(name)).with_context(|| format!("reading {}/{name}", dir.display()))
    };
    let expected = std::fs::read_to_string(&digest_path)
        .with_context(|| format!("reading {}", digest_path.display()))?;
    anyhow::ensure!(
        expected == recover::digest(&read(RESULTS)?, &read(TIMING)?),
        recover::changed_after_finish(dir)
    );
    Ok(true)
}

/// Every record of a `results.jsonl`; a bad line is an error naming file and line.
pub fn read_records(path: &Path) -> anyhow::Result<Vec<TrialRecord>> {
    Ok(reports::report::read_jsonl(path)?)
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
mod tests;
