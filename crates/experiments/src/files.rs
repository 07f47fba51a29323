//! Files the experiments read and write: per-episode CSVs, folder locks and
//! write checks. Disturbance arguments and one-line TOML errors live in the
//! `disturbances` crate (feature `toml`), re-exported here for this crate's
//! modules and its users.

use std::path::{Path, PathBuf};

pub use disturbances::{NamedField, resolve_disturbance, toml_error};

use crate::eval::Episode;

/// A claim on a folder's work (a profile's results, a run), held while the
/// value lives: the OS's advisory lock on `<folder>/.lock`, which a
/// process's death releases, however it dies. Exclusive ([`FolderLock::acquire`])
/// or shared ([`FolderLock::acquire_shared`]: the shards of one sweep work
/// side by side, and a whole sweep or a table is refused while any of them
/// runs); a claim the lock cannot take at once is refused at once.
#[derive(Debug)]
pub struct FolderLock {
    file: std::fs::File,
    path: PathBuf,
}

/// The lock file's name in a locked folder.
pub const LOCK_FILE: &str = ".lock";

impl FolderLock {
    /// Locks `folder` (made if absent) for this process alone; `what` names
    /// its work in the error, e.g. "profile `quick`".
    pub fn acquire(folder: &Path, what: &str) -> Result<FolderLock, String> {
        Self::claim(folder, what, false)
    }

    /// Locks `folder` (made if absent) beside other shared claims, against
    /// an exclusive one.
    pub fn acquire_shared(folder: &Path, what: &str) -> Result<FolderLock, String> {
        Self::claim(folder, what, true)
    }

    fn claim(folder: &Path, what: &str, shared: bool) -> Result<FolderLock, String> {
        if folder.exists() && !folder.is_dir() {
            return Err(format!(
                "{} is a file, not a folder: choose another",
                folder.display()
            ));
        }
        std::fs::create_dir_all(folder).map_err(|e| format!("{}: {e}", folder.display()))?;
        let path = folder.join(LOCK_FILE);
        let file = std::fs::File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let locked = if shared {
            file.try_lock_shared()
        } else {
            file.try_lock()
        };
        match locked {
            Ok(()) => Ok(FolderLock { file, path }),
            Err(std::fs::TryLockError::WouldBlock) => Err(format!(
                "{what} is in use by another process (it holds {}): wait for it to finish",
                path.display()
            )),
            Err(std::fs::TryLockError::Error(e)) => Err(format!("{}: {e}", path.display())),
        }
    }

    /// An error unless the lock file this claim holds is still the folder's
    /// `.lock`: removed or replaced (the folder deleted, or the lock file
    /// alone), the folder is no longer claimed, and another process may take
    /// it while this one works. Work that writes into the folder checks this
    /// before it writes, rather than making the folder again.
    pub fn check_held(&self) -> Result<(), String> {
        let gone = || {
            format!(
                "{} was removed or replaced while in use (its lock file {} is gone): stopped rather than write into it",
                self.path.parent().unwrap_or(Path::new(".")).display(),
                self.path.display()
            )
        };
        let on_disk = std::fs::metadata(&self.path).map_err(|_| gone())?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt as _;
            let held = self
                .file
                .metadata()
                .map_err(|e| format!("{}: {e}", self.path.display()))?;
            if (held.dev(), held.ino()) != (on_disk.dev(), on_disk.ino()) {
                return Err(gone());
            }
        }
        #[cfg(not(unix))]
        let _ = (on_disk, &self.file);
        Ok(())
    }
}

/// Checks, before any work, that a file can be written at `path`: makes its
/// folder and writes and removes a probe beside it. The error names the
/// path.
pub fn check_writable(path: &Path) -> Result<(), String> {
    // Through a symbolic link, where the file it leads to is written.
    let path = &ppo::link_target(path).map_err(|e| format!("cannot write {e}"))?;
    let parent = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent.to_owned(),
        _ => Path::new(".").to_owned(),
    };
    if path.is_dir() {
        return Err(format!(
            "cannot write {}: it is a directory",
            path.display()
        ));
    }
    ppo::refuse_special_file(path).map_err(|e| format!("cannot write {e}"))?;
    if let Some(file) = parent.ancestors().find(|folder| folder.is_file()) {
        return Err(format!(
            "cannot write {}: {} is a file, not a folder",
            path.display(),
            file.display()
        ));
    }
    std::fs::create_dir_all(&parent)
        .map_err(|e| format!("cannot write {}: {}: {e}", path.display(), parent.display()))?;
    let probe = parent.join(ppo::temporary_name("write-probe"));
    std::fs::write(&probe, b"").map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Refuses an output file that would overwrite one of the command's
/// `inputs` (the same file, by whatever path), or a run's own file (its
/// checkpoint, config, logs, summaries or lock, in a folder holding a
/// checkpoint), naming both. Checked before any work.
pub fn check_not_an_input(output: &Path, flag: &str, inputs: &[&Path]) -> Result<(), String> {
    let canonical = |path: &Path| std::fs::canonicalize(path).ok();
    if let Some(out) = canonical(output) {
        for input in inputs {
            // A run folder stands for its checkpoint.
            let input = if input.is_dir() {
                input.join(crate::run_files::CHECKPOINT)
            } else {
                input.to_path_buf()
            };
            if canonical(&input).as_ref() == Some(&out) {
                return Err(format!(
                    "{flag} {} is {}, an input of this command: choose another file",
                    output.display(),
                    input.display()
                ));
            }
        }
    }
    let parent = match output.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    let name = output
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let run_file = [
        crate::run_files::CHECKPOINT,
        crate::run_files::CONFIG,
        crate::run_files::SUMMARY_JSON,
        crate::run_files::SUMMARY_MD,
    ]
    .contains(&name.as_str())
        || crate::run_files::PLAYERS
            .iter()
            .any(|player| name == crate::training::log_name(player))
        || is_housekeeping(&name);
    // A run is a folder holding a checkpoint, or, before its first one,
    // its config or its lock.
    let is_run = [
        crate::run_files::CHECKPOINT,
        crate::run_files::CONFIG,
        LOCK_FILE,
    ]
    .iter()
    .any(|file| parent.join(file).exists());
    if run_file && is_run {
        return Err(format!(
            "{flag} {} would overwrite a file of the run in {}: choose another file",
            output.display(),
            parent.display()
        ));
    }
    Ok(())
}

/// Whether `name`, in a run's folder, is ours but no part of the run: the
/// lock file, or a temporary a killed writer left.
pub fn is_housekeeping(name: &str) -> bool {
    name == LOCK_FILE || (name.starts_with('.') && name.ends_with(".tmp"))
}

/// The name of a file in `dir` that is more than housekeeping
/// ([`is_housekeeping`]), if there is one: a folder holding only a lock or
/// a killed writer's temporaries is as good as empty.
pub(crate) fn own_file_in(dir: &Path) -> Result<Option<String>, String> {
    Ok(own_files_in(dir)?.into_iter().next())
}

/// The names of the files in `dir` that are more than housekeeping
/// ([`is_housekeeping`]).
pub(crate) fn own_files_in(dir: &Path) -> Result<Vec<String>, String> {
    Ok(std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .flatten()
        .map(|entry| entry.file_name().to_string_lossy().into_owned())
        .filter(|name| !is_housekeeping(name))
        .collect())
}

/// A label as one component of a path: the path separators (`/`, `\`) and
/// control characters made `_`, anything else kept, so that a field called
/// by its path (`fields/swirl.toml`) names a file or folder of its own,
/// not folders, and a plain label (`Mer_Méditerranée`, `gulf.v2`) is
/// itself. Job ids and runs' default folders are named so.
pub fn path_component(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c == '/' || c == '\\' || c.is_control() {
                '_'
            } else {
                c
            }
        })
        .collect()
}

/// A label as a file name: letters, digits, `-` and `_` kept, anything else
/// (the `/` of a path) turned into `_`, so that a field called by its path
/// gets a file of its own.
pub fn file_name_for(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The columns of a per-episode CSV.
const EPISODE_HEADER: [&str; 9] = [
    "episode",
    "x",
    "y",
    "vx",
    "vy",
    "length",
    "reached",
    "undiscounted_return",
    "discounted_return",
];

/// One episode's row of a per-episode CSV.
fn episode_record(index: usize, episode: &Episode) -> [String; 9] {
    let s = episode.start;
    [
        index.to_string(),
        format!("{:?}", s.x),
        format!("{:?}", s.y),
        format!("{:?}", s.vx),
        format!("{:?}", s.vy),
        episode.length.to_string(),
        episode.reached.to_string(),
        format!("{:?}", episode.undiscounted_return),
        format!("{:?}", episode.discounted_return),
    ]
}

/// The per-episode results as CSV: one row per episode with its start, length,
/// arrival and returns (not the trajectory).
pub fn episodes_csv(episodes: &[Episode]) -> String {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer
        .write_record(EPISODE_HEADER)
        .expect("writing to memory");
    for (index, episode) in episodes.iter().enumerate() {
        writer
            .write_record(episode_record(index, episode))
            .expect("writing to memory");
    }
    String::from_utf8(writer.into_inner().expect("writing to memory")).expect("CSV is UTF-8")
}

/// A per-episode CSV written as the episodes come (the rows of
/// [`episodes_csv`]), in bounded memory and atomically: into a temporary
/// file beside `path`, renamed over it by [`EpisodeWriter::finish`]. One
/// dropped unfinished leaves no file behind.
pub struct EpisodeWriter {
    writer: Option<csv::Writer<std::io::BufWriter<std::fs::File>>>,
    temporary: PathBuf,
    path: PathBuf,
    next: usize,
}

impl EpisodeWriter {
    /// Starts the file at `path` (its folder made if absent; through a
    /// symbolic link, the file it leads to, [`ppo::link_target`]).
    pub fn create(path: &Path) -> Result<EpisodeWriter, String> {
        check_writable(path)?;
        let path = &ppo::link_target(path).map_err(|e| format!("cannot write {e}"))?;
        let name = path
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let temporary = path.with_file_name(ppo::temporary_name(&name));
        let file = std::fs::File::create(&temporary)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        let mut writer = csv::Writer::from_writer(std::io::BufWriter::new(file));
        writer
            .write_record(EPISODE_HEADER)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(EpisodeWriter {
            writer: Some(writer),
            temporary,
            path: path.to_owned(),
            next: 0,
        })
    }

    /// Appends the next episode's row.
    pub fn write(&mut self, episode: &Episode) -> Result<(), String> {
        let writer = self.writer.as_mut().expect("not finished");
        writer
            .write_record(episode_record(self.next, episode))
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        self.next += 1;
        Ok(())
    }

    /// Flushes the rows to disk and puts the file in place; on an error,
    /// removes the temporary (the file at `path` is as it was). Removes the
    /// temporaries that killed writers of `path` left ([`ppo::STALE_AFTER`]).
    pub fn finish(mut self) -> Result<(), String> {
        let writer = self.writer.take().expect("finished once");
        let finished = writer
            .into_inner()
            .map_err(|e| e.to_string())
            .and_then(|buffer| buffer.into_inner().map_err(|e| e.to_string()))
            .and_then(|file| file.sync_all().map_err(|e| e.to_string()))
            .and_then(|()| ppo::refuse_special_file(&self.path).map_err(|e| e.to_string()))
            .and_then(|()| std::fs::rename(&self.temporary, &self.path).map_err(|e| e.to_string()));
        if let Err(e) = finished {
            let _ = std::fs::remove_file(&self.temporary);
            return Err(format!("{}: {e}", self.path.display()));
        }
        if let (Some(parent), Some(name)) = (self.temporary.parent(), self.path.file_name()) {
            ppo::remove_temporaries(parent, &name.to_string_lossy(), ppo::STALE_AFTER);
        }
        Ok(())
    }
}

/// Removes the temporaries that killed writers left in a profile's results
/// (`results`, its tables and figures, and `results/jobs`, its job
/// results), whatever their age: the caller holds the profile's exclusive
/// lock ([`FolderLock::acquire`]), which no writer of them shares. (Under
/// shards' shared claims another shard may be writing: its temporaries are
/// left to the rule of [`ppo::remove_temporaries`].) Returns how many went.
pub fn remove_results_temporaries(results: &Path) -> usize {
    let mut removed = 0;
    for folder in [results.to_path_buf(), results.join("jobs")] {
        let Ok(entries) = std::fs::read_dir(&folder) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let temporary = name != LOCK_FILE && is_housekeeping(&name);
            if temporary && entry.path().is_file() && std::fs::remove_file(entry.path()).is_ok() {
                removed += 1;
            }
        }
    }
    removed
}

/// Removes the temporaries of a run's own files in `dir` (its checkpoint,
/// config, summaries and logs) that killed writers left, whatever their
/// age: the caller holds the run's lock, which every writer of them takes.
pub(crate) fn remove_run_temporaries(dir: &Path) {
    use crate::run_files;
    let logs = run_files::PLAYERS.map(crate::training::log_name);
    for name in [
        run_files::CHECKPOINT,
        run_files::CONFIG,
        run_files::SUMMARY_JSON,
        run_files::SUMMARY_MD,
    ]
    .into_iter()
    .chain(logs.iter().map(String::as_str))
    {
        ppo::remove_temporaries(dir, name, std::time::Duration::ZERO);
    }
}

impl Drop for EpisodeWriter {
    fn drop(&mut self) {
        if self.writer.is_some() {
            let _ = std::fs::remove_file(&self.temporary);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::temp_dir::TempDir;

    fn temp_dir(name: &str) -> TempDir {
        TempDir::new(&format!("experiments-{name}"))
    }

    #[test]
    fn a_locked_folder_refuses_a_second_claim_until_released() {
        let dir = temp_dir("lock");
        let first = FolderLock::acquire(&dir, "profile `x`").unwrap();
        let err = FolderLock::acquire(&dir, "profile `x`").unwrap_err();
        assert!(
            err.starts_with("profile `x` is in use by another process"),
            "{err}"
        );
        drop(first);
        FolderLock::acquire(&dir, "profile `x`").unwrap();
    }

    #[test]
    fn a_claim_knows_when_its_folder_or_lock_file_is_gone() {
        let dir = temp_dir("lock-gone");
        let folder = dir.join("run");
        let lock = FolderLock::acquire(&folder, "run").unwrap();
        lock.check_held().unwrap();
        // The lock file removed, then made again by someone else: gone both
        // times, naming the folder.
        std::fs::remove_file(folder.join(LOCK_FILE)).unwrap();
        let err = lock.check_held().unwrap_err();
        assert!(
            err.contains("was removed or replaced while in use"),
            "{err}"
        );
        assert!(err.contains(&folder.display().to_string()), "{err}");
        std::fs::write(folder.join(LOCK_FILE), "").unwrap();
        assert!(lock.check_held().is_err());
        drop(lock);
        // The whole folder removed.
        let lock = FolderLock::acquire(&folder, "run").unwrap();
        std::fs::remove_dir_all(&folder).unwrap();
        assert!(lock.check_held().is_err());
    }

    #[test]
    fn shared_claims_stand_together_and_against_an_exclusive_one() {
        let dir = temp_dir("shared-lock");
        let one = FolderLock::acquire_shared(&dir, "shard 1").unwrap();
        let two = FolderLock::acquire_shared(&dir, "shard 2").unwrap();
        let err = FolderLock::acquire(&dir, "profile `x`").unwrap_err();
        assert!(err.contains("in use by another process"), "{err}");
        drop((one, two));
        let whole = FolderLock::acquire(&dir, "profile `x`").unwrap();
        let err = FolderLock::acquire_shared(&dir, "shard 1").unwrap_err();
        assert!(err.starts_with("shard 1 is in use"), "{err}");
        drop(whole);
    }

    #[test]
    fn an_episode_file_leaves_no_temporary_whether_or_not_it_is_put_in_place() {
        let dir = temp_dir("episode-temporaries");
        let path = dir.join("e.csv");
        // A killed writer's temporary, an hour old, and a live one's.
        let stale = dir.join(".e.csv.4242.tmp");
        let live = dir.join(".e.csv.4343.tmp");
        for temporary in [&stale, &live] {
            std::fs::write(temporary, "x,y\n").unwrap();
        }
        // One an hour old, one an hour from now (so no clock makes it stale
        // before the writer looks).
        let hour = std::time::Duration::from_secs(3600);
        for (temporary, modified) in [
            (&stale, std::time::SystemTime::now() - hour),
            (&live, std::time::SystemTime::now() + hour),
        ] {
            std::fs::File::options()
                .write(true)
                .open(temporary)
                .unwrap()
                .set_modified(modified)
                .unwrap();
        }
        EpisodeWriter::create(&path).unwrap().finish().unwrap();
        assert!(path.is_file() && !stale.exists() && live.exists());
        std::fs::remove_file(&live).unwrap();
        // A rename that fails (a folder in the file's place) removes its
        // temporary too.
        let blocked = dir.join("blocked.csv");
        let writer = EpisodeWriter::create(&blocked).unwrap();
        std::fs::create_dir(&blocked).unwrap();
        std::fs::write(blocked.join("inside"), "").unwrap();
        let err = writer.finish().unwrap_err();
        assert!(err.contains("blocked.csv"), "{err}");
        let mut left: Vec<String> = std::fs::read_dir(&*dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["blocked.csv", "e.csv"]);
        // Through a symbolic link, the file it leads to is written and the
        // link kept.
        #[cfg(unix)]
        {
            let link = dir.join("link.csv");
            std::os::unix::fs::symlink("e.csv", &link).unwrap();
            std::fs::write(&path, "old").unwrap();
            EpisodeWriter::create(&link).unwrap().finish().unwrap();
            assert!(
                std::fs::symlink_metadata(&link)
                    .unwrap()
                    .file_type()
                    .is_symlink()
            );
            assert!(
                std::fs::read_to_string(&path)
                    .unwrap()
                    .starts_with(EPISODE_HEADER[0])
            );
        }
    }

    #[test]
    fn a_profiles_results_lose_what_killed_writers_left_and_keep_the_rest() {
        let dir = temp_dir("results-temporaries");
        std::fs::create_dir_all(dir.join("jobs")).unwrap();
        let kept = ["jobs/ppo-swirl-seed0.json", "README.md", LOCK_FILE];
        let left = [
            "jobs/.ppo-swirl-seed0.json.22702.64.tmp",
            ".README.md.22702.3.tmp",
        ];
        for name in kept.iter().chain(&left) {
            std::fs::write(dir.join(name), "x").unwrap();
        }
        assert_eq!(remove_results_temporaries(&dir), 2);
        for name in kept {
            assert!(dir.join(name).exists(), "{name}");
        }
        for name in left {
            assert!(!dir.join(name).exists(), "{name}");
        }
        // A folder with no results yet is no error.
        assert_eq!(remove_results_temporaries(&dir.join("none")), 0);
    }

    #[test]
    fn an_unwritable_output_is_found_before_any_work() {
        let dir = temp_dir("writable");
        check_writable(&dir.join("new/nested/out.csv")).unwrap();
        std::fs::write(dir.join("file"), "x").unwrap();
        let err = check_writable(&dir.join("file/out.csv")).unwrap_err();
        assert!(
            err.starts_with("cannot write ") && err.contains("file/out.csv"),
            "{err}"
        );
        let err = check_writable(&dir).unwrap_err();
        assert!(err.contains("it is a directory"), "{err}");
    }
}
