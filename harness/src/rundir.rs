//! A run directory: the scenario as run, the run's metadata, and one JSON line per
//! trial, flushed as each trial ends (in the order trials end, whichever worker ran them)
//! so an interrupted run keeps everything so far. When every trial has finished,
//! [`RunDir::finish`] rewrites results.jsonl and timing.jsonl in canonical order, so a
//! finished run's files are the same whatever the workers, shards or interruptions.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use reports::TrialRecord;
use serde::Serialize;

#[derive(Debug)]
pub struct RunDir {
    pub path: PathBuf,
    results: BufWriter<File>,
    timing: BufWriter<File>,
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
            path,
        })
    }

    /// Reopens an interrupted run for appending, with the records it already holds. A
    /// line cut short by the interruption is removed (that trial runs again).
    pub fn reopen(path: PathBuf) -> anyhow::Result<(Self, Vec<TrialRecord>)> {
        let results = path.join("results.jsonl");
        drop_partial_line(&results)?;
        drop_partial_line(&path.join("timing.jsonl"))?;
        let records = read_records(&results)?;
        Ok((Self::open(path)?, records))
    }

    /// The directory's own copy of the `.mcap` log of a trial.
    pub fn log_path(&self, trial: u32, policy: &str) -> PathBuf {
        self.path
            .join("mcap")
            .join(format!("trial{trial:04}-{policy}.mcap"))
    }

    pub fn append(&mut self, record: &TrialRecord, timing: &TrialTiming<'_>) -> anyhow::Result<()> {
        for (writer, line, name) in [
            (
                &mut self.results,
                serde_json::to_string(record)?,
                "results.jsonl",
            ),
            (
                &mut self.timing,
                serde_json::to_string(timing)?,
                "timing.jsonl",
            ),
        ] {
            writeln!(writer, "{line}")
                .and_then(|()| writer.flush())
                .with_context(|| format!("writing {}/{name}", self.path.display()))?;
        }
        Ok(())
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

/// `path`'s lines sorted by `rank` of their (trial, policy), keeping only the last line
/// of each, written to a temporary file and renamed over `path` (never half written).
fn rewrite_canonical(path: &Path, rank: &dyn Fn(u32, &str) -> usize) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines: std::collections::BTreeMap<(usize, u64, String), &str> = Default::default();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let (trial, policy) = line_key(line)
            .with_context(|| format!("{}:{}: not a trial line", path.display(), n + 1))?;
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
    /// line per (trial, policy) (a retried trial's last), and no unfinished logs left
    /// (`*.mcap.partial` of trials a dead worker or a kill interrupted).
    pub fn finish(&mut self, rank: &dyn Fn(u32, &str) -> usize) -> anyhow::Result<()> {
        self.results.flush()?;
        self.timing.flush()?;
        rewrite_canonical(&self.path.join("results.jsonl"), rank)?;
        rewrite_canonical(&self.path.join("timing.jsonl"), rank)?;
        if let Ok(logs) = std::fs::read_dir(self.path.join("mcap")) {
            for log in logs.flatten() {
                if log.path().extension().is_some_and(|e| e == "partial") {
                    std::fs::remove_file(log.path())
                        .with_context(|| format!("removing {}", log.path().display()))?;
                }
            }
        }
        // Reopen for appending: the files were replaced.
        let reopened = Self::open(self.path.clone())?;
        *self = reopened;
        Ok(())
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
    #[test]
    fn utc_stamp_matches_known_dates() {
        assert_eq!(super::utc_stamp(0), "19700101T000000Z");
        assert_eq!(super::utc_stamp(951_782_400), "20000229T000000Z");
        assert_eq!(super::utc_stamp(1_797_170_400), "20261213T140000Z");
    }
}
