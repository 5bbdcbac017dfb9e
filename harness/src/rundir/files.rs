//! How the run directory writes. A whole file is written to a temporary name, fsynced,
//! renamed into place and the directory fsynced, so it is either complete or absent; a
//! journal line is appended whole and fsynced before anything that depends on it. Every
//! write goes through [`Writes`], which counts them so a test can stop the run at any one
//! of them, part-way through, as a crash would.

use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::Path;

/// The run directory's writes, counted. A crash planned at write N does a part of write
/// N and fails it and every later one, as a killed process would.
#[derive(Debug, Default)]
pub(crate) struct Writes {
    /// (the write to stop at, counted from 0; the fraction of it that reaches the disk).
    crash_at: Option<(usize, f64)>,
    count: usize,
    crashed: bool,
}

/// What a write may do.
enum Step {
    Whole,
    /// This part of it, then the simulated crash.
    Part(f64),
}

fn crash() -> std::io::Error {
    std::io::Error::other("the run stopped here (a simulated crash)")
}

impl Writes {
    /// Writes that stop at write `at` with `fraction` of it done.
    #[cfg(test)]
    pub(crate) fn crashing_at(at: usize, fraction: f64) -> Self {
        Self {
            crash_at: Some((at, fraction)),
            ..Self::default()
        }
    }

    /// How many writes have been made (or begun) so far.
    #[cfg(test)]
    pub(crate) fn count(&self) -> usize {
        self.count
    }

    fn begin(&mut self) -> std::io::Result<Step> {
        if self.crashed {
            return Err(crash());
        }
        let n = self.count;
        self.count += 1;
        match self.crash_at {
            Some((at, fraction)) if at == n => {
                self.crashed = true;
                Ok(Step::Part(fraction))
            }
            _ => Ok(Step::Whole),
        }
    }

    /// Appends `bytes` to `file` in one write; with `durable`, fsynced before returning.
    pub(crate) fn append(
        &mut self,
        file: &mut File,
        bytes: &[u8],
        durable: bool,
    ) -> std::io::Result<()> {
        match self.begin()? {
            Step::Whole => {
                file.write_all(bytes)?;
                if durable {
                    file.sync_data()?;
                }
                Ok(())
            }
            Step::Part(fraction) => {
                file.write_all(&bytes[..part(bytes.len(), fraction)])?;
                Err(crash())
            }
        }
    }

    /// Replaces `path` with `bytes`: complete or not at all (two writes: the temporary
    /// file, then the rename).
    pub(crate) fn replace(&mut self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
        let tmp = temporary(path);
        let step = self.begin()?;
        let mut file = File::create(&tmp)?;
        if let Step::Part(fraction) = step {
            file.write_all(&bytes[..part(bytes.len(), fraction)])?;
            return Err(crash());
        }
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        if let Step::Part(_) = self.begin()? {
            return Err(crash());
        }
        std::fs::rename(&tmp, path)?;
        sync_parent(path)
    }

    /// Removes `path` (durably: the directory is fsynced).
    pub(crate) fn remove(&mut self, path: &Path) -> std::io::Result<()> {
        if let Step::Part(_) = self.begin()? {
            return Err(crash());
        }
        std::fs::remove_file(path)?;
        sync_parent(path)
    }

    /// Cuts `path` to its first `len` bytes.
    pub(crate) fn truncate(&mut self, path: &Path, len: u64) -> std::io::Result<()> {
        if let Step::Part(_) = self.begin()? {
            return Err(crash());
        }
        let file = OpenOptions::new().write(true).open(path)?;
        file.set_len(len)?;
        file.sync_all()
    }

    /// Whether a simulated crash has happened: the process it stands for is gone, so
    /// nothing is cleaned up after it.
    pub(crate) fn crashed(&self) -> bool {
        self.crashed
    }
}

fn part(len: usize, fraction: f64) -> usize {
    ((len as f64 * fraction.clamp(0.0, 1.0)) as usize).min(len)
}

/// `path` with `.tmp-PID` added: one per process, so two writers never share one.
fn temporary(path: &Path) -> std::path::PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(format!(".tmp-{}", std::process::id()));
    name.into()
}

/// Makes a rename or removal in `path`'s directory durable.
fn sync_parent(path: &Path) -> std::io::Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => File::open(dir)?.sync_all(),
        _ => Ok(()),
    }
}

/// `bytes` split at the end of its last complete line: (the complete lines, how many
/// bytes follow them). A crash mid-append leaves such a tail.
pub(crate) fn complete_lines(bytes: &[u8]) -> (&[u8], usize) {
    let keep = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    (&bytes[..keep], bytes.len() - keep)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_planned_crash_leaves_a_replaced_file_as_it_was_and_stops_every_later_write() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.json");
        std::fs::write(&path, "old").unwrap();
        // Write 0 is the temporary file: cut short, and the old file untouched.
        let mut writes = Writes::crashing_at(0, 0.5);
        assert!(writes.replace(&path, b"new contents").is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert!(writes.crashed());
        assert!(writes.remove(&path).is_err() && path.exists());
        // Write 1 is the rename: still the old file.
        let mut writes = Writes::crashing_at(1, 1.0);
        assert!(writes.replace(&path, b"new contents").is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        let mut writes = Writes::default();
        writes.replace(&path, b"new contents").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new contents");
        assert_eq!(writes.count(), 2);
    }

    #[test]
    fn an_append_cut_short_leaves_a_tail_that_is_no_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("journal.jsonl");
        let mut file = File::create(&path).unwrap();
        let mut writes = Writes::crashing_at(1, 0.5);
        writes.append(&mut file, b"first\n", true).unwrap();
        assert!(writes.append(&mut file, b"second\n", true).is_err());
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes, b"first\nsec");
        assert_eq!(complete_lines(&bytes), (&b"first\n"[..], 3));
        assert_eq!(complete_lines(b""), (&b""[..], 0));
    }
}
