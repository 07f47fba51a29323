//! Reading an input file whole, within bounds.
//!
//! Every file the tools read whole (configs, profiles, fields, suites,
//! starts, checkpoints, job results, the authors' files) goes through
//! [`read_input`]: a device or a pipe (`/dev/zero`, a FIFO) could be read
//! forever, and a file of many gigabytes would fill the memory before any
//! parser could refuse it, so both are refused, with the reason, before a
//! byte is read.

use std::io::{Error, ErrorKind, Read};
use std::path::Path;

/// The largest input file read (256 MiB): a million starts or a network
/// of millions of parameters take a fraction of it.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// Reads the file at `path` whole, refusing what is not a regular file and
/// what is larger than [`MAX_INPUT_BYTES`].
///
/// # Errors
/// The file cannot be opened or read, is not a regular file, or is too
/// large (including one that grows past the bound while it is read); the
/// error says which.
pub fn read_input(path: &Path) -> std::io::Result<Vec<u8>> {
    read_bounded(path, MAX_INPUT_BYTES)
}

/// [`read_input`] for a text file, refusing one that is not UTF-8.
///
/// # Errors
/// As [`read_input`], or the bytes are not UTF-8.
pub fn read_input_text(path: &Path) -> std::io::Result<String> {
    String::from_utf8(read_input(path)?).map_err(|e| {
        Error::new(
            ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (byte {} is not valid)",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// [`read_input`] with the bound `limit`.
fn read_bounded(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    let not_a_file = || {
        Error::new(
            ErrorKind::InvalidInput,
            "not a regular file (a device or a pipe could be read without end)",
        )
    };
    // Looked at before it is opened: opening a pipe waits for a writer.
    let kind = std::fs::metadata(path)?;
    if kind.is_dir() {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            "not a regular file: it is a directory",
        ));
    }
    if !kind.is_file() {
        return Err(not_a_file());
    }
    let file = std::fs::File::open(path)?;
    let metadata = file.metadata()?;
    if !metadata.is_file() {
        return Err(not_a_file());
    }
    let too_large = || {
        Error::new(
            ErrorKind::InvalidData,
            format!("larger than the {} MiB an input file may have", limit >> 20),
        )
    };
    if metadata.len() > limit {
        return Err(too_large());
    }
    // The length is a hint (`/proc` files report 0, a file may grow while
    // it is read): the bound is on what is read.
    let mut bytes = Vec::with_capacity(usize::try_from(metadata.len()).unwrap_or(0));
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::temp_dir::TempDir;

    #[test]
    fn a_file_is_read_whole_and_text_must_be_utf8() {
        let dir = TempDir::new("input-read");
        let path = dir.join("a.toml");
        std::fs::write(&path, "kind = \"zero\"\n").unwrap();
        assert_eq!(read_input(&path).unwrap(), b"kind = \"zero\"\n");
        assert_eq!(read_input_text(&path).unwrap(), "kind = \"zero\"\n");
        std::fs::write(&path, b"ab\xffcd").unwrap();
        let err = read_input_text(&path).unwrap_err().to_string();
        assert!(err.contains("not UTF-8") && err.contains("byte 2"), "{err}");
    }

    #[test]
    fn devices_directories_and_files_over_the_bound_are_refused() {
        let dir = TempDir::new("input-refused");
        let fifo = dir.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        let mut refused = vec![Path::new("/dev/zero"), &*dir];
        if made.is_ok_and(|status| status.success()) {
            refused.push(&fifo);
        }
        for path in refused {
            let err = read_input(path).unwrap_err().to_string();
            assert!(
                err.contains("not a regular file"),
                "{}: {err}",
                path.display()
            );
        }
        let path = dir.join("big.csv");
        std::fs::write(&path, vec![b'x'; 4097]).unwrap();
        let err = read_bounded(&path, 4096).unwrap_err().to_string();
        assert!(err.contains("larger than"), "{err}");
        assert_eq!(read_bounded(&path, 4097).unwrap().len(), 4097);
        let missing = read_input(&dir.join("missing")).unwrap_err();
        assert_eq!(missing.kind(), ErrorKind::NotFound);
    }
}
