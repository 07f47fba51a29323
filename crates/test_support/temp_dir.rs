//! A test's own folder under the system's temporary folder, removed when the
//! test passes and kept for a look when it fails. Not a crate: the
//! integration tests include it with `#[path = ".../temp_dir.rs"] mod ...;`.

use std::path::{Path, PathBuf};

/// A fresh, empty folder `<tmp>/<name>-<pid>`, removed when dropped unless
/// the thread is panicking (a failed assertion keeps it).
#[derive(Debug)]
pub struct TempDir(PathBuf);

impl TempDir {
    /// Creates the folder, emptied of anything an earlier process left.
    pub fn new(name: &str) -> TempDir {
        let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
