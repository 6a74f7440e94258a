//! Workers that share a batch folder: a job claimed by one worker at a time,
//! and the temporaries of workers that were killed cleared away.
//!
//! A worker claims a job by creating `jobs/.<job>.lock` exclusively (`O_EXCL`:
//! of two workers that try at once, one succeeds), with its host, process id
//! and identity (boot id and start time: a later process given the same id,
//! or one after a reboot, is not the holder) inside; it removes the lock when the job ends, however it ends short of
//! SIGKILL.  A lock, a job folder under construction (`.<job>.tmp-<host>-<pid>`)
//! or one set aside (`.<job>.old-<host>-<pid>`) whose process is gone is stale:
//! the next worker on that host removes it, and takes a stale lock over.  A
//! lock of another host is left alone (a batch folder on a cluster's shared
//! file system: that host's process cannot be seen from here).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use super::BatchError;

/// This host's name (the kernel's; `localhost` where it cannot be read).
pub fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

/// Whether process `pid` of this host is alive (it exists, ours or not).
pub fn alive(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else { return false };
    if pid <= 0 {
        return false;
    }
    // SAFETY: kill with signal 0 sends nothing; it only checks the process.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// What tells process `pid` from a later one given the same id (after it
/// ended, or after a reboot): this boot's id and the process's start time, in
/// clock ticks since boot (`/proc/<pid>/stat`, field 22).  `None` off Linux.
pub fn identity(pid: u32) -> Option<String> {
    let boot = std::fs::read_to_string("/proc/sys/kernel/random/boot_id").ok()?;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // (after the command name, which may hold spaces and parentheses, field 3 on)
    let rest = &stat[stat.rfind(')')? + 1..];
    let start = rest.split_whitespace().nth(19)?;
    Some(format!("{}:{start}", boot.trim()))
}

/// The `<host>-<pid>` suffix of this process's temporaries.
pub fn owner_tag() -> String {
    format!("{}-{}", host(), std::process::id())
}

/// The host and pid of a `<host>-<pid>` tag.
fn parse_tag(tag: &str) -> Option<(&str, u32)> {
    let (host, pid) = tag.rsplit_once('-')?;
    Some((host, pid.parse().ok()?))
}

/// Whether the process a tag names is gone (only judged on this host).
fn gone(tag: &str, here: &str) -> bool {
    matches!(parse_tag(tag), Some((h, pid)) if h == here && !alive(pid))
}

/// Whether the holder of a lock (`<host>-<pid> [<identity>]`) is gone: its
/// process is dead, or its id now names another process (ids are reused, and
/// a folder outlives a reboot).
fn holder_gone(holder: &str, here: &str) -> bool {
    let mut words = holder.split_whitespace();
    let Some(tag) = words.next() else { return false };
    if gone(tag, here) {
        return true;
    }
    match (parse_tag(tag), words.next()) {
        (Some((h, pid)), Some(recorded)) if h == here => identity(pid).is_some_and(|now| now != recorded),
        _ => false,
    }
}

/// Remove the temporaries and locks under `dir` whose process is gone: what a
/// worker killed with SIGKILL left.  Returns what was removed.
pub fn clear_stale(dir: &Path) -> Vec<PathBuf> {
    let here = host();
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else { return removed };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.starts_with('.') {
            continue;
        }
        let path = e.path();
        let stale = if let Some((_, tag)) = name.split_once(".tmp-").or_else(|| name.split_once(".old-")) {
            gone(tag, &here)
        } else if name.ends_with(".lock") {
            std::fs::read_to_string(&path).ok().is_some_and(|t| holder_gone(t.trim(), &here))
        } else {
            false
        };
        if stale {
            let ok = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
            if ok.is_ok() {
                removed.push(path);
            }
        }
    }
    removed
}

/// A job claimed by this process: its lock, removed on drop.
#[derive(Debug)]
pub struct Claim {
    path: PathBuf,
    tag: String,
}

/// What [`Claim::take`] found.
#[derive(Debug)]
pub enum Taken {
    /// The job is this process's now.
    Ours(Claim),
    /// A live worker has it (its `<host>-<pid>`).
    Theirs(String),
}

impl Claim {
    /// The lock of job `name` under `dir`.
    pub fn path_of(dir: &Path, name: &str) -> PathBuf {
        dir.join(format!(".{name}.lock"))
    }

    /// Claim job `name` under `dir`: exclusively, taking over a lock whose
    /// process is gone.
    pub fn take(dir: &Path, name: &str) -> Result<Taken, BatchError> {
        let path = Self::path_of(dir, name);
        let tag = match identity(std::process::id()) {
            Some(id) => format!("{} {id}", owner_tag()),
            None => owner_tag(),
        };
        let here = host();
        for _ in 0..2 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    f.write_all(format!("{tag}\n").as_bytes())
                        .map_err(|source| BatchError::Write { path: path.clone(), source })?;
                    return Ok(Taken::Ours(Claim { path, tag }));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default().trim().to_string();
                    // (a lock being written reads empty: its writer is alive)
                    if holder.is_empty() || !holder_gone(&holder, &here) {
                        let by = holder.split_whitespace().next().unwrap_or("another worker").to_string();
                        return Ok(Taken::Theirs(by));
                    }
                    // A dead worker's lock: removed, then claimed as any other
                    // (of two that find it at once, one wins the creation).
                    std::fs::remove_file(&path).ok();
                }
                Err(source) => return Err(BatchError::Write { path, source }),
            }
        }
        Ok(Taken::Theirs("another worker".into()))
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        // (only our own lock: one taken over from us would hold another tag)
        if std::fs::read_to_string(&self.path).is_ok_and(|t| t.trim() == self.tag) {
            std::fs::remove_file(&self.path).ok();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_is_claimed_once_and_a_dead_workers_lock_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let Taken::Ours(first) = Claim::take(dir.path(), "j1").unwrap() else { panic!("free job") };
        assert!(matches!(Claim::take(dir.path(), "j1").unwrap(), Taken::Theirs(t) if t == owner_tag()));
        let held = std::fs::read_to_string(Claim::path_of(dir.path(), "j1")).unwrap();
        assert_eq!(held.split_whitespace().nth(1), identity(std::process::id()).as_deref(), "{held}");
        drop(first);
        assert!(!Claim::path_of(dir.path(), "j1").exists(), "released on drop");
        // A lock of a process that is gone (pid 0 is no process's).
        std::fs::write(Claim::path_of(dir.path(), "j2"), format!("{}-0\n", host())).unwrap();
        assert!(matches!(Claim::take(dir.path(), "j2").unwrap(), Taken::Ours(_)));
        // A lock whose id names a live process that is not its holder (the id
        // reused): ours, the identity differing, is taken over.
        std::fs::write(Claim::path_of(dir.path(), "j5"), format!("{} not-this-process\n", owner_tag())).unwrap();
        if identity(std::process::id()).is_some() {
            assert!(matches!(Claim::take(dir.path(), "j5").unwrap(), Taken::Ours(_)));
        }
        // Another host's lock is left alone.
        std::fs::write(Claim::path_of(dir.path(), "j3"), "elsewhere-1\n").unwrap();
        assert!(matches!(Claim::take(dir.path(), "j3").unwrap(), Taken::Theirs(t) if t == "elsewhere-1"));
    }

    #[test]
    fn a_dead_workers_temporaries_are_cleared_and_a_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let here = host();
        let dead = dir.path().join(format!(".j1.tmp-{here}-0"));
        let live = dir.path().join(format!(".j2.tmp-{}", owner_tag()));
        let other = dir.path().join(".j3.tmp-elsewhere-0");
        for d in [&dead, &live, &other] {
            std::fs::create_dir_all(d).unwrap();
        }
        std::fs::write(dir.path().join(".j4.lock"), format!("{here}-0\n")).unwrap();
        let removed = clear_stale(dir.path());
        assert_eq!(removed.len(), 2, "{removed:?}");
        assert!(!dead.exists() && live.exists() && other.exists());
        assert!(!dir.path().join(".j4.lock").exists());
    }
}
