//! One builder per cache entry across processes. A builder creates `<entry>.lock`
//! exclusively and writes its pid into it; another process that wants the same entry
//! waits until the entry appears or the lock goes away, and takes over a lock whose
//! process no longer exists (a killed build).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Held while this process builds the entry; removed when dropped.
#[derive(Debug)]
pub struct EntryLock {
    path: PathBuf,
}

impl Drop for EntryLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

fn lock_path(entry: &Path) -> PathBuf {
    let mut name = entry.as_os_str().to_owned();
    name.push(".lock");
    PathBuf::from(name)
}

/// Whether the lock's writer is gone: its pid is not a live process (looked up in
/// `/proc`: Linux, like the rest of the harness's process handling), or it never wrote one
/// within a few seconds of creating the file.
fn stale(lock: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(lock) else {
        return false; // removed meanwhile: the next attempt will see
    };
    match text.trim().parse::<u32>() {
        Ok(pid) => !Path::new(&format!("/proc/{pid}")).exists(),
        Err(_) => std::fs::metadata(lock)
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > Duration::from_secs(5)),
    }
}

/// The lock for building `entry`, or `None` once `entry` exists (another process built
/// it while this one waited). `waiting` is told once when another builder holds it.
pub fn acquire(entry: &Path, waiting: &mut dyn FnMut(&str)) -> std::io::Result<Option<EntryLock>> {
    let path = lock_path(entry);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let started = Instant::now();
    let mut told = false;
    loop {
        if entry.is_file() {
            return Ok(None);
        }
        match std::fs::File::create_new(&path) {
            Ok(mut file) => {
                write!(file, "{}", std::process::id())?;
                return Ok(Some(EntryLock { path }));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                if stale(&path) {
                    let _ = std::fs::remove_file(&path);
                    continue;
                }
                if !told {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    waiting(&format!(
                        "waiting for process {} that is building {} (started {:.0} s ago)",
                        holder.trim(),
                        entry.display(),
                        started.elapsed().as_secs_f64()
                    ));
                    told = true;
                }
                std::thread::sleep(Duration::from_millis(200));
            }
            Err(e) => return Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_builder_waits_and_a_dead_builders_lock_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let entry = dir.path().join("entry.safetensors");
        let first = acquire(&entry, &mut |_| {}).unwrap().unwrap();
        let lock = lock_path(&entry);
        assert_eq!(
            std::fs::read_to_string(&lock).unwrap(),
            std::process::id().to_string()
        );
        // Another thread (standing for another process) waits until the entry appears.
        let waiter_entry = entry.clone();
        let waiter = std::thread::spawn(move || {
            let mut told = Vec::new();
            let got = acquire(&waiter_entry, &mut |m| told.push(m.to_owned())).unwrap();
            (got.is_none(), told)
        });
        std::thread::sleep(Duration::from_millis(300));
        std::fs::write(&entry, b"built").unwrap();
        drop(first);
        let (got_none, told) = waiter.join().unwrap();
        assert!(
            got_none,
            "the waiter must reuse the entry, not build it again"
        );
        assert_eq!(told.len(), 1, "{told:?}");
        assert!(!lock.exists());
        // A lock left by a process that no longer exists is taken over at once.
        std::fs::remove_file(&entry).unwrap();
        std::fs::write(&lock, "4294967294").unwrap();
        let taken = acquire(&entry, &mut |m| panic!("waited on a dead builder: {m}"));
        assert!(taken.unwrap().is_some());
    }
}
