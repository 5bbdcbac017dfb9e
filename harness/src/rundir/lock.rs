//! One writer per run directory: `run.lock`, created exclusively with the writer's pid.
//! A second `harness run --resume` of the same directory is refused while the first
//! runs; a lock whose process is gone (a killed run) is taken over, and said.

use std::io::Write as _;
use std::path::{Path, PathBuf};

pub(crate) const LOCK: &str = "run.lock";

/// Held while this process writes the run directory; removed when dropped.
#[derive(Debug)]
pub(crate) struct RunLock {
    path: PathBuf,
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Nothing to do if it is already gone; a lock left behind is stale once this
        // process ends, and the next run takes it over.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether `pid` is a live harness process (`/proc`: Linux, like the rest of the
/// harness's process handling). A reused pid running something else is not the writer.
fn alive(pid: u32) -> bool {
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .is_ok_and(|cmdline| cmdline.windows(7).any(|w| w == b"harness"))
}

/// Takes the lock of the run directory `dir`. `notice` is told when a dead run's lock
/// is taken over.
pub(crate) fn acquire(dir: &Path, notice: &mut dyn FnMut(String)) -> anyhow::Result<RunLock> {
    let path = dir.join(LOCK);
    // Twice at most: the second after removing a stale lock.
    for _ in 0..2 {
        match std::fs::File::create_new(&path) {
            Ok(mut file) => {
                write!(file, "{}", std::process::id())
                    .and_then(|()| file.sync_all())
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                return Ok(RunLock { path });
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                match holder.trim().parse::<u32>() {
                    Ok(pid) if alive(pid) => anyhow::bail!(
                        "{} is being written by process {pid} (its {LOCK}): one run at a \
                         time per directory; wait for it to end, or if no such run is going \
                         on, remove {}",
                        dir.display(),
                        path.display()
                    ),
                    Ok(pid) => notice(format!(
                        "the run that held {} (process {pid}) is gone; taking it over",
                        path.display()
                    )),
                    Err(_) => notice(format!(
                        "{} names no process ({holder:?}); taking it over",
                        path.display()
                    )),
                }
                std::fs::remove_file(&path).map_err(|e| {
                    anyhow::anyhow!("removing the stale lock {}: {e}", path.display())
                })?;
            }
            Err(e) => anyhow::bail!("{}: cannot be created: {e}", path.display()),
        }
    }
    anyhow::bail!(
        "{}: another process took the lock as this one took it over; run again",
        path.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_writer_is_refused_and_a_dead_writers_lock_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let mut notices = Vec::new();
        let first = acquire(dir.path(), &mut |n| notices.push(n)).unwrap();
        let err = acquire(dir.path(), &mut |n| notices.push(n))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&format!("process {}", std::process::id())) && err.contains("run.lock"),
            "{err}"
        );
        drop(first);
        assert!(!dir.path().join(LOCK).exists());
        // Left by a process that no longer exists (a kill -9).
        std::fs::write(dir.path().join(LOCK), "4294967294").unwrap();
        let _taken = acquire(dir.path(), &mut |n| notices.push(n)).unwrap();
        assert_eq!(notices.len(), 1, "{notices:?}");
        assert!(notices[0].contains("4294967294"), "{notices:?}");
    }
}
