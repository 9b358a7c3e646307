//! Who may write a run directory: one process at a time (an advisory lock
//! held while a [`crate::Trainer`] lives), and only into a directory mes
//! made (a marker file, not a guess from the names inside), so a fresh
//! run never replaces a user's files.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::SacError;

/// The marker of a directory mes writes into: a run, a pipeline, an expert.
pub const RUN_MARKER: &str = ".mes-run";
/// The lock file, holding the writer's pid.
pub const RUN_LOCK: &str = ".mes-lock";

/// An exclusive advisory lock (`flock`) on `DIR/.mes-lock`, released when
/// dropped or when the process dies (a SIGKILL leaves no stale lock).
#[derive(Debug)]
pub struct RunLock {
    _file: File,
    dir: PathBuf,
}

impl RunLock {
    /// Locks `dir` (created if missing), or names the process that holds it.
    pub fn acquire(dir: &Path) -> Result<Self, SacError> {
        let io = |source| SacError::Io { path: dir.join(RUN_LOCK), source };
        std::fs::create_dir_all(dir).map_err(|source| SacError::Io { path: dir.into(), source })?;
        let path = dir.join(RUN_LOCK);
        let mut file =
            OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(io)?;
        // A lock just released can stay held for a moment by a process that
        // another thread of ours is spawning (its copy of our descriptors
        // lives until it execs, longer on a loaded machine): ask again for
        // up to a second before naming a holder.
        let mut result = file.try_lock();
        for _ in 0..20 {
            if !matches!(result, Err(TryLockError::WouldBlock)) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
            result = file.try_lock();
        }
        match result {
            Ok(()) => {
                file.set_len(0).map_err(io)?;
                writeln!(file, "{}", std::process::id()).map_err(io)?;
                Ok(Self { _file: file, dir: dir.to_path_buf() })
            }
            Err(TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                let holder = holder.trim();
                let who = if holder.is_empty() { "another process".to_string() } else { format!("process {holder}") };
                Err(SacError::Locked { dir: dir.to_path_buf(), holder: who })
            }
            Err(TryLockError::Error(e)) => Err(io(e)),
        }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// Whether `dir` carries mes's marker.
pub fn is_marked(dir: &Path) -> bool {
    dir.join(RUN_MARKER).is_file()
}

/// Claims `dir` for a writer of `what` (`"run"`, `"pipeline"`): fine when
/// it is missing, empty or marked; a directory that holds anything else is
/// refused unless `force` (the user said so), naming a few of its entries.
/// The marker is written on success.
pub fn claim(dir: &Path, what: &str, force: bool) -> Result<(), SacError> {
    let foreign = foreign_entries(dir)?;
    if !force && !is_marked(dir) && !foreign.is_empty() {
        let shown: Vec<&str> = foreign.iter().take(4).map(String::as_str).collect();
        let more = if foreign.len() > 4 { format!(" and {} more", foreign.len() - 4) } else { String::new() };
        return Err(SacError::Foreign {
            dir: dir.to_path_buf(),
            message: format!(
                "holds files mes did not write ({}{more}; no {RUN_MARKER}): a {what} would replace them; \
                 choose another directory, or pass --force if they may go",
                shown.join(", ")
            ),
        });
    }
    mark(dir, what)
}

/// Writes the marker into `dir` (created if missing).
pub fn mark(dir: &Path, what: &str) -> Result<(), SacError> {
    std::fs::create_dir_all(dir).map_err(|source| SacError::Io { path: dir.into(), source })?;
    let path = dir.join(RUN_MARKER);
    if path.is_file() {
        return Ok(());
    }
    let text = format!("{{\"written_by\": \"mes\", \"what\": \"{what}\"}}\n");
    std::fs::write(&path, text).map_err(|source| SacError::Io { path, source })
}

/// The entries of `dir` other than the marker and the lock (none if missing).
fn foreign_entries(dir: &Path) -> Result<Vec<String>, SacError> {
    let read = match std::fs::read_dir(dir) {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => return Err(SacError::Io { path: dir.into(), source }),
    };
    let mut names = Vec::new();
    for entry in read {
        let entry = entry.map_err(|source| SacError::Io { path: dir.into(), source })?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name != RUN_MARKER && name != RUN_LOCK {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("mes-run-dir-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    /// A second writer is refused while the first holds the lock, told
    /// the holder's pid; once the first is gone the directory is free.
    #[test]
    fn one_writer_per_directory() {
        let dir = temp("lock");
        let first = RunLock::acquire(&dir).unwrap();
        let err = RunLock::acquire(&dir).unwrap_err().to_string();
        assert!(err.contains(&format!("process {}", std::process::id())), "{err}");
        assert!(err.contains(&dir.display().to_string()), "{err}");
        drop(first);
        let again = RunLock::acquire(&dir).unwrap();
        assert_eq!(again.dir(), dir);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Missing, empty and marked directories may be claimed; one with a
    /// user's file may not (its name is in the message, the file is left
    /// alone), unless forced.
    #[test]
    fn a_foreign_directory_is_refused_unless_forced() {
        let dir = temp("claim");
        claim(&dir, "run", false).unwrap();
        assert!(is_marked(&dir));
        claim(&dir, "run", false).unwrap();
        let user = temp("claim-user");
        std::fs::create_dir_all(&user).unwrap();
        std::fs::write(user.join("notes.txt"), "mine").unwrap();
        let err = claim(&user, "run", false).unwrap_err().to_string();
        assert!(err.contains("notes.txt") && err.contains("--force"), "{err}");
        assert!(!is_marked(&user));
        assert_eq!(std::fs::read_to_string(user.join("notes.txt")).unwrap(), "mine");
        claim(&user, "run", true).unwrap();
        assert!(is_marked(&user));
        for d in [dir, user] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}
