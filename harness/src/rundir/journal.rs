//! The journal: one line per finished trial, in the order trials end, each its
//! results.jsonl line and its timing.jsonl line behind a CRC-32 of both, so a changed
//! byte is found, never read as another result:
//!
//! ```text
//! 1c291ca3<TAB>{"trial":0,"policy":"direct",...}<TAB>{"trial":0,"policy":"direct","wall_time_s":...}
//! ```
//!
//! JSON escapes tabs inside strings, so a tab only ever separates the three fields.

use std::path::Path;

use anyhow::Context as _;
use reports::TrialRecord;

pub(crate) const JOURNAL: &str = "journal.jsonl";

/// One line of the journal: a finished trial's results.jsonl and timing.jsonl lines.
#[derive(Debug, Clone)]
pub(crate) struct Entry {
    /// The trial's (trial, policy).
    pub key: super::Key,
    pub record_line: String,
    pub timing_line: String,
    pub record: TrialRecord,
}

/// The journal line (with its newline) for a trial's two lines.
pub(crate) fn line(record_line: &str, timing_line: &str) -> String {
    format!(
        "{:08x}\t{record_line}\t{timing_line}\n",
        checksum(record_line, timing_line)
    )
}

fn checksum(record_line: &str, timing_line: &str) -> u32 {
    let mut crc = crc32fast::Hasher::new();
    crc.update(record_line.as_bytes());
    crc.update(b"\t");
    crc.update(timing_line.as_bytes());
    crc.finalize()
}

/// The journal's complete lines as entries; any line that is not a checked entry is an
/// error naming the file and line (the journal is kept: its lines are finished trials).
pub(crate) fn parse(path: &Path, complete: &[u8]) -> anyhow::Result<Vec<Entry>> {
    let text = std::str::from_utf8(complete).map_err(|e| {
        anyhow::anyhow!(
            "{}: byte {} is not UTF-8, so the finished trials it journals cannot be read; the \
             run keeps the journal: repair or remove that line, then resume",
            path.display(),
            e.valid_up_to()
        )
    })?;
    let mut entries = Vec::new();
    for (n, text_line) in text.lines().enumerate().filter(|(_, l)| !l.is_empty()) {
        let bad = |why: &str| {
            format!(
                "{}:{}: {why}; the run keeps the journal: repair or remove that line, then \
                 resume",
                path.display(),
                n + 1
            )
        };
        let mut fields = text_line.splitn(3, '\t');
        let (Some(crc), Some(record_line), Some(timing_line)) =
            (fields.next(), fields.next(), fields.next())
        else {
            anyhow::bail!(bad(
                "not a journal line (a checksum, a record and its timing, tab-separated)"
            ));
        };
        let expected = u32::from_str_radix(crc, 16).ok();
        if expected != Some(checksum(record_line, timing_line)) {
            anyhow::bail!(bad(
                "its checksum does not match its contents (a byte changed after it was written)"
            ));
        }
        let record: TrialRecord = serde_json::from_str(record_line)
            .with_context(|| bad("its record is not a trial record"))?;
        entries.push(Entry {
            key: (record.trial, record.policy.clone()),
            record_line: record_line.to_owned(),
            timing_line: timing_line.to_owned(),
            record,
        });
    }
    Ok(entries)
}

/// The bytes of the file at `path`: empty when there is none, an error naming the file
/// when it cannot be read (never an empty default: its lines are finished trials).
pub(crate) fn read_bytes(path: &Path) -> anyhow::Result<Vec<u8>> {
    match std::fs::read(path) {
        Ok(bytes) => Ok(bytes),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(anyhow::anyhow!("{}: cannot be read: {e}", path.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reports::{Outcome, TrialIdentity};

    fn journal_line(trial: u32) -> String {
        let record = TrialRecord {
            outcome: Outcome::Inserted,
            ..TrialRecord::unfinished(TrialIdentity::example(trial, "direct"), [0.0; 6])
        };
        line(
            &serde_json::to_string(&record).unwrap(),
            &format!("{{\"trial\":{trial},\"policy\":\"direct\"}}"),
        )
    }

    #[test]
    fn every_changed_byte_of_a_line_is_refused_naming_the_line() {
        let text = journal_line(0) + &journal_line(7);
        let path = Path::new("run/journal.jsonl");
        let entries = parse(path, text.as_bytes()).unwrap();
        assert_eq!(
            entries.iter().map(|e| e.record.trial).collect::<Vec<_>>(),
            [0, 7]
        );
        let first_len = journal_line(0).len();
        let second = text.as_bytes()[first_len..].to_vec();
        // Each byte of the second line changed in turn (newline excepted: that splits it).
        for i in 0..second.len() - 1 {
            let mut bytes = text.as_bytes().to_vec();
            bytes[first_len + i] ^= 0x01;
            if bytes[first_len + i] == b'\n' {
                continue;
            }
            let err = match parse(path, &bytes) {
                Ok(entries) => panic!("byte {i} changed, read as {} entries", entries.len()),
                Err(e) => e.to_string(),
            };
            assert!(err.starts_with("run/journal.jsonl:2: "), "byte {i}: {err}");
        }
    }
}
