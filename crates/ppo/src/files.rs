//! Writing files so that a crash never leaves a part of one, and the
//! checkpoint file format shared by every trainer.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::train::TrainError;

/// A checkpoint on disk: a format name (so that other JSON is refused), a
/// layout version, a checksum of the trainer's JSON (so that an edited or
/// damaged file is refused; files written before it existed have none), and
/// the trainer's whole state.
#[derive(Serialize, Deserialize)]
struct CheckpointFile<T> {
    format: String,
    version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    checksum: Option<String>,
    trainer: T,
}

/// The checksum of a trainer's JSON text: [`fnv1a`] over its bytes.
fn checksum(json: &str) -> String {
    fnv1a(json.as_bytes())
}

/// FNV-1a over `bytes`, 64 bits in hex behind the name of the algorithm
/// (`fnv1a64:…`). It detects edits and damage, not forgery.
pub fn fnv1a(bytes: &[u8]) -> String {
    let hash = bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |hash, &byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    format!("fnv1a64:{hash:016x}")
}

/// Writes `state` as a checkpoint of `format` and `version` to `path`,
/// atomically, with the checksum of its JSON.
pub fn save_checkpoint<T: Serialize>(
    path: &Path,
    format: &str,
    version: u32,
    state: &T,
) -> Result<(), TrainError> {
    let trainer = serde_json::to_string(state).expect("a trainer serialises");
    let file = CheckpointFile {
        format: format.to_owned(),
        version,
        checksum: Some(checksum(&trainer)),
        trainer: serde_json::value::RawValue::from_string(trainer).expect("valid JSON"),
    };
    let json = serde_json::to_vec(&file).expect("a checkpoint serialises");
    write_atomic(path, &json).map_err(|source| TrainError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Reads a checkpoint written by [`save_checkpoint`] with the same `format`
/// and `version`, refusing other files, corrupt ones and ones whose trainer
/// does not match its checksum, with the reason. (The caller checks that
/// the state is consistent.)
pub fn load_checkpoint<T: DeserializeOwned>(
    path: &Path,
    format: &str,
    version: u32,
) -> Result<T, TrainError> {
    let bytes = disturbances::read_input(path).map_err(|source| TrainError::Io {
        path: path.to_owned(),
        source,
    })?;
    let header: CheckpointFile<&serde_json::value::RawValue> = serde_json::from_slice(&bytes)
        .map_err(|e| bad_checkpoint(path, format!("not a checkpoint ({e})")))?;
    if header.format != format {
        return Err(bad_checkpoint(
            path,
            format!("format `{}` is not `{format}`", header.format),
        ));
    }
    if header.version != version {
        return Err(bad_checkpoint(
            path,
            format!("version {} is not the supported {version}", header.version),
        ));
    }
    if let Some(stored) = &header.checksum {
        let actual = checksum(header.trainer.get());
        if *stored != actual {
            return Err(bad_checkpoint(
                path,
                format!(
                    "its trainer does not match its checksum (stored {stored}, computed {actual}): the file was edited or damaged"
                ),
            ));
        }
    }
    serde_json::from_str(header.trainer.get())
        .map_err(|e| bad_checkpoint(path, format!("corrupt ({e})")))
}

/// The error for a checkpoint at `path` refused for `reason`.
pub fn bad_checkpoint(path: &Path, reason: String) -> TrainError {
    TrainError::BadCheckpoint {
        path: path.to_owned(),
        reason,
    }
}

/// An error unless `path` is absent, a regular file or a folder (which a
/// rename cannot replace anyway): a device, a pipe or a socket there would
/// be replaced by a file of ours (`--out /dev/null`, run as root, once
/// turned the system's `/dev/null` into a file).
pub fn refuse_special_file(path: &Path) -> std::io::Result<()> {
    match std::fs::metadata(path) {
        Ok(meta) if !meta.is_file() && !meta.is_dir() => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{}: it is not a regular file (a device, a pipe or a socket), which writing would replace: choose a file",
                path.display()
            ),
        )),
        _ => Ok(()),
    }
}

/// The file a write to `path` replaces: `path` itself, or, where `path` is a
/// symbolic link, the file its links lead to (relative links read from the
/// link's folder), so that writing through a link updates the file it
/// points to rather than replacing the link by a file of its own, as
/// writing to a link does everywhere else. A link that leads nowhere yet
/// gives the file it would name. More than 40 links in a row (a loop) are
/// an error naming `path`.
pub fn link_target(path: &Path) -> std::io::Result<PathBuf> {
    let mut target = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&target) {
            Ok(meta) if meta.file_type().is_symlink() => {
                let next = std::fs::read_link(&target)?;
                target = match target.parent() {
                    Some(parent) => parent.join(next),
                    None => next,
                };
            }
            _ => return Ok(target),
        }
    }
    Err(std::io::Error::other(format!(
        "{}: too many levels of symbolic links",
        path.display()
    )))
}

/// Writes `contents` to `path` atomically: into a temporary file in the same
/// directory, flushed to disk, then renamed over `path` (and the rename
/// flushed, the folder synced). A reader sees the old file or the new one,
/// never a part; a crash leaves the old one intact.
/// Creates the parent directories. Refuses to replace a device, a pipe or
/// a socket ([`refuse_special_file`]). Through a symbolic link, writes the
/// file it leads to ([`link_target`]).
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let path = &link_target(path)?;
    refuse_special_file(path)?;
    let parent = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent.to_owned(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent)?;
    let file_name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other(format!("{} names no file", path.display())))?;
    let temporary = parent.join(temporary_name(&file_name.to_string_lossy()));
    let result = (|| {
        let mut file = std::fs::File::create(&temporary)?;
        file.write_all(contents)?;
        file.sync_all()?;
        std::fs::rename(&temporary, path)?;
        // The rename itself on disk, where a folder can be synced (not
        // on Windows, whose folders do not open as files).
        if let Ok(folder) = std::fs::File::open(&parent) {
            let _ = folder.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    } else {
        remove_temporaries(&parent, &file_name.to_string_lossy(), STALE_AFTER);
    }
    result
}

/// A name for a temporary of the file `file_name`, beside it, unique to
/// this call: `.<file_name>.<pid>.<token>.<n>.tmp`, where threads of one
/// process differ by `n` (the last rename wins, whole) and processes by
/// their id and a random token of the process, since processes of two
/// machines or containers sharing a folder (shards on cluster nodes) may
/// have the same id.
pub fn temporary_name(file_name: &str) -> String {
    use std::hash::{BuildHasher, Hasher};
    static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    static TOKEN: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    // The standard library seeds each `RandomState` from the OS's randomness.
    let token = TOKEN.get_or_init(|| {
        std::collections::hash_map::RandomState::new()
            .build_hasher()
            .finish()
    });
    format!(
        ".{file_name}.{}.{token:016x}.{}.tmp",
        std::process::id(),
        WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    )
}

/// How long a temporary of [`write_atomic`] lasts at most while its writer
/// lives: as long as one write. One untouched for longer is a dead writer's
/// (a kill mid-write), whichever process it was, on whichever machine
/// shares the folder.
pub const STALE_AFTER: std::time::Duration = std::time::Duration::from_secs(60);

/// Removes the temporaries of earlier writes of `file_name` (named
/// `.<file_name>.<...>.tmp`, as [`write_atomic`] names them) in `parent`
/// untouched for `age` or longer: [`STALE_AFTER`], or zero for a caller
/// that holds the lock every writer of the file takes (none is writing
/// it). Best effort: what cannot be read or removed is left.
pub fn remove_temporaries(parent: &Path, file_name: &str, age: std::time::Duration) {
    let prefix = format!(".{file_name}.");
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with(&prefix) && name.ends_with(".tmp")) {
            continue;
        }
        let old_enough = age.is_zero()
            || entry
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|modified| modified.elapsed().ok())
                .is_some_and(|elapsed| elapsed >= age);
        if old_enough {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::temp_dir::TempDir;

    #[test]
    fn atomic_write_replaces_whole_files_and_leaves_no_temporaries() {
        let dir = TempDir::new("ppo-atomic");
        let path = dir.join("nested/table.md");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "second");
        let entries: Vec<_> = std::fs::read_dir(dir.join("nested")).unwrap().collect();
        assert_eq!(entries.len(), 1);
        // A failing write (the target is a directory) leaves the old file alone.
        assert!(write_atomic(&dir.join("nested"), b"x").is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "second");
        assert_eq!(std::fs::read_dir(dir.join("nested")).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn a_write_through_a_link_updates_the_file_it_leads_to() {
        use std::os::unix::fs::symlink;
        let dir = TempDir::new("ppo-link");
        std::fs::create_dir(dir.join("data")).unwrap();
        std::fs::write(dir.join("data/plans.csv"), b"old").unwrap();
        // A relative link, and a link to that link.
        symlink("data/plans.csv", dir.join("link.csv")).unwrap();
        symlink(dir.join("link.csv"), dir.join("again.csv")).unwrap();
        for (link, contents) in [("link.csv", "new"), ("again.csv", "newer")] {
            write_atomic(&dir.join(link), contents.as_bytes()).unwrap();
            assert_eq!(
                std::fs::read_to_string(dir.join("data/plans.csv")).unwrap(),
                contents
            );
            assert!(
                std::fs::symlink_metadata(dir.join(link))
                    .unwrap()
                    .file_type()
                    .is_symlink()
            );
        }
        // A link that leads nowhere yet: the file it names is written.
        symlink("data/later.csv", dir.join("dangling.csv")).unwrap();
        write_atomic(&dir.join("dangling.csv"), b"first").unwrap();
        assert_eq!(std::fs::read(dir.join("data/later.csv")).unwrap(), b"first");
        // A loop is an error naming the path, and writes nothing.
        symlink("loop-b", dir.join("loop-a")).unwrap();
        symlink("loop-a", dir.join("loop-b")).unwrap();
        let err = write_atomic(&dir.join("loop-a"), b"x")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("loop-a: too many levels of symbolic links"),
            "{err}"
        );
        // Through a link to a device, the device is still refused.
        symlink("/dev/null", dir.join("null.csv")).unwrap();
        assert!(write_atomic(&dir.join("null.csv"), b"x").is_err());
        assert!(
            std::fs::symlink_metadata(dir.join("null.csv"))
                .unwrap()
                .file_type()
                .is_symlink()
        );
    }

    #[test]
    fn temporaries_are_named_for_their_file_process_and_call() {
        let (one, two) = (temporary_name("table.md"), temporary_name("table.md"));
        let pid = format!(".table.md.{}.", std::process::id());
        for name in [&one, &two] {
            assert!(name.starts_with(&pid) && name.ends_with(".tmp"), "{name}");
            // The process's random token, then the call's number.
            let token = name[pid.len()..].split('.').next().unwrap();
            assert_eq!(token.len(), 16, "{name}");
        }
        assert_ne!(one, two);
    }

    #[test]
    fn a_killed_writers_temporary_is_cleaned_up() {
        let dir = TempDir::new("ppo-stale");
        let path = dir.join("checkpoint.json");
        // A temporary of a writer killed long ago, and one of a writer busy now.
        let stale = dir.join(".checkpoint.json.4242.tmp");
        let fresh = dir.join(".checkpoint.json.4343.tmp");
        std::fs::write(&stale, b"half").unwrap();
        std::fs::write(&fresh, b"half").unwrap();
        let old = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
        std::fs::File::options()
            .write(true)
            .open(&stale)
            .unwrap()
            .set_modified(old)
            .unwrap();
        write_atomic(&path, b"whole").unwrap();
        assert!(!stale.exists() && fresh.exists());
        assert_eq!(std::fs::read(&path).unwrap(), b"whole");
    }
}
