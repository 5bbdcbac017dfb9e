//! Reading a run directory back, without writing anything: what it holds, checked. A
//! line of results.jsonl or timing.jsonl must be the journal's line for its trial (the
//! journal is checksummed), or, for a finished run, be vouched for by `results.sha256`
//! (written when the run finished). The one thing accepted unchecked is a last line cut
//! short (a crash mid-write): it is counted, and the caller says so and drops it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::Context as _;
use reports::TrialRecord;

use super::Key;
use super::files::complete_lines;
use super::identity::sha256_hex;
use super::journal::{self, Entry, JOURNAL};

pub(crate) const RESULTS: &str = "results.jsonl";
pub(crate) const TIMING: &str = "timing.jsonl";
/// `sha256sum` format: `HEX  results.jsonl` and `HEX  timing.jsonl`.
pub(crate) const DIGEST: &str = "results.sha256";

/// A run directory's contents as read, checked.
#[derive(Debug)]
pub(crate) struct Recovered {
    /// The journal's entries in journal order; `None` when there is no journal (a
    /// finished run).
    pub journal: Option<Vec<Entry>>,
    /// results.jsonl's and timing.jsonl's complete lines, with their trial.
    pub results: Vec<(Key, String)>,
    pub timing: Vec<(Key, String)>,
    /// Bytes after the last complete line, per file (a crash mid-write).
    pub torn: Vec<(&'static str, usize)>,
    /// Whether `results.sha256` is there.
    pub digest_present: bool,
}

impl Recovered {
    /// The latest record of each trial: results.jsonl's unless the journal has a later
    /// line for it (a retried trial).
    pub fn records(&self) -> anyhow::Result<BTreeMap<Key, TrialRecord>> {
        let mut latest = BTreeMap::new();
        for (key, line) in &self.results {
            let record: TrialRecord = serde_json::from_str(line).with_context(|| {
                format!("{RESULTS}: trial {} {}: not a trial record", key.0, key.1)
            })?;
            latest.insert(key.clone(), record);
        }
        for entry in self.journal.iter().flatten() {
            latest.insert(entry.key.clone(), entry.record.clone());
        }
        Ok(latest)
    }
}

/// Reads and checks the run directory `dir`.
pub(crate) fn recover(dir: &Path) -> anyhow::Result<Recovered> {
    let mut torn = Vec::new();
    let journal_path = dir.join(JOURNAL);
    let journal = if journal_path.exists() {
        let bytes = journal::read_bytes(&journal_path)?;
        let (complete, tail) = complete_lines(&bytes);
        if tail > 0 {
            torn.push((JOURNAL, tail));
        }
        Some(journal::parse(&journal_path, complete)?)
    } else {
        None
    };
    let mut read = |name: &'static str| -> anyhow::Result<(Vec<(Key, String)>, Vec<u8>)> {
        let bytes = journal::read_bytes(&dir.join(name))?;
        let (complete, tail) = complete_lines(&bytes);
        if tail > 0 {
            torn.push((name, tail));
        }
        Ok((lines(&dir.join(name), complete)?, bytes))
    };
    let (results, results_bytes) = read(RESULTS)?;
    let (timing, timing_bytes) = read(TIMING)?;
    let digest_path = dir.join(DIGEST);
    let digest_present = digest_path.exists();
    let vouched = digest_present && {
        let text = std::fs::read_to_string(&digest_path)
            .with_context(|| format!("{}: cannot be read", digest_path.display()))?;
        text == digest(&results_bytes, &timing_bytes)
    };
    if journal.is_none() && digest_present && !vouched {
        anyhow::bail!(changed_after_finish(dir));
    }
    // A run directory from before the journal was checksummed and the digest written
    // holds neither: nothing to check its lines against.
    let unchecked = journal.is_none() && !digest_present;
    let check = |name: &str, own: &[(Key, String)], of_entry: &dyn Fn(&Entry) -> &str| {
        let mut journaled: BTreeMap<Key, BTreeSet<&str>> = BTreeMap::new();
        for entry in journal.iter().flatten() {
            journaled
                .entry(entry.key.clone())
                .or_default()
                .insert(of_entry(entry));
        }
        for (n, (key, line)) in own.iter().enumerate() {
            let path = dir.join(name);
            match journaled.get(key) {
                Some(lines) if !lines.contains(line.as_str()) => anyhow::bail!(
                    "{}:{}: trial {} {} differs from its line in the journal: the file was \
                     changed after the run wrote it; restore it or start the run again",
                    path.display(),
                    n + 1,
                    key.0,
                    key.1
                ),
                Some(_) => {}
                None if vouched || unchecked => {}
                None => anyhow::bail!(
                    "{}:{}: trial {} {} is neither in {JOURNAL} nor covered by {DIGEST}: \
                     one of them was changed after the run wrote it; restore them or start \
                     the run again",
                    path.display(),
                    n + 1,
                    key.0,
                    key.1
                ),
            }
        }
        Ok(())
    };
    check(RESULTS, &results, &|e| e.record_line.as_str())?;
    check(TIMING, &timing, &|e| e.timing_line.as_str())?;
    Ok(Recovered {
        journal,
        results,
        timing,
        torn,
        digest_present,
    })
}

/// Why a finished run's files are refused: they are not what it wrote.
pub(crate) fn changed_after_finish(dir: &Path) -> String {
    format!(
        "{}: {RESULTS} or {TIMING} was changed after the run finished (they no longer match \
         {DIGEST}); restore them, or remove {} to take them as they are",
        dir.display(),
        dir.join(DIGEST).display()
    )
}

/// The digest file's text for a finished run's two files.
pub(crate) fn digest(results: &[u8], timing: &[u8]) -> String {
    format!(
        "{}  {RESULTS}\n{}  {TIMING}\n",
        sha256_hex(results),
        sha256_hex(timing)
    )
}

/// The (trial, policy) a results or timing line is about.
pub(crate) fn line_key(line: &str) -> Option<Key> {
    let value: serde_json::Value = serde_json::from_str(line).ok()?;
    Some((
        u32::try_from(value["trial"].as_u64()?).ok()?,
        value["policy"].as_str()?.to_owned(),
    ))
}

/// The non-empty lines of a results or timing file with their trials; a line that is
/// not a trial's is an error naming file and line.
fn lines(path: &Path, complete: &[u8]) -> anyhow::Result<Vec<(Key, String)>> {
    let text = std::str::from_utf8(complete).map_err(|e| {
        anyhow::anyhow!(
            "{}: byte {} is not UTF-8: the file was changed after the run wrote it; restore \
             it or start the run again",
            path.display(),
            e.valid_up_to()
        )
    })?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(n, line)| {
            let key = line_key(line).with_context(|| {
                format!(
                    "{}:{}: not a trial line (JSON with `trial` and `policy`): the file was \
                     changed after the run wrote it; restore it or start the run again",
                    path.display(),
                    n + 1
                )
            })?;
            Ok((key, line.to_owned()))
        })
        .collect()
}
