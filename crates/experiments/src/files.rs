//! Files the experiments read and write: disturbance arguments and
//! per-episode CSVs.

use std::ops::Range;
use std::path::{Path, PathBuf};

use disturbances::{Field, PAPER_DISTURBANCES};

use crate::eval::Episode;

/// A disturbance as a user named it on the command line, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedField {
    /// How tables call it: the name, or the file's stem (its path as given
    /// if the stem is a field's name).
    pub label: String,
    /// The field.
    pub field: Field,
}

/// Resolves a command-line disturbance: a name known to [`Field::named`]
/// (`swirl`, `current_v`, `current_h`, `constant`, `zero`) or the path of a
/// TOML file describing a field (see the `disturbances` crate).
pub fn resolve_disturbance(argument: &str) -> Result<NamedField, String> {
    if let Ok(field) = Field::named(argument) {
        return Ok(NamedField {
            label: argument.to_owned(),
            field,
        });
    }
    let path = Path::new(argument);
    let looks_like_a_path = argument.contains(std::path::MAIN_SEPARATOR)
        || argument.contains('/')
        || argument.ends_with(".toml");
    if !path.exists() && looks_like_a_path {
        return Err(format!(
            "disturbance file {argument} does not exist (a disturbance is one of {}, zero, or the path of a TOML file describing a field)",
            PAPER_DISTURBANCES.join(", ")
        ));
    }
    if !path.exists() {
        return Err(format!(
            "unknown disturbance `{argument}`: expected one of {}, zero, or the path of a TOML file describing a field",
            PAPER_DISTURBANCES.join(", ")
        ));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read disturbance file {}: {e}", path.display()))?;
    let field: Field = toml::from_str(&text)
        .map_err(|e| toml_error(&format!("disturbance file {}", path.display()), &text, &e))?;
    // A file is called by its stem, unless the stem is a field's name: a
    // `swirl.toml` of one's own is not the paper's swirl.
    let label = path
        .file_stem()
        .map(|stem| stem.to_string_lossy().into_owned())
        .filter(|stem| Field::named(stem).is_err())
        .unwrap_or_else(|| argument.to_owned());
    Ok(NamedField { label, field })
}

/// An exclusive claim on a folder's work (a profile's results, a run),
/// held while the value lives: the OS's advisory lock on `<folder>/.lock`,
/// which a process's death releases, however it dies. A second process
/// asking for it is refused at once.
#[derive(Debug)]
pub struct FolderLock {
    _file: std::fs::File,
}

/// The lock file's name in a locked folder.
pub const LOCK_FILE: &str = ".lock";

impl FolderLock {
    /// Locks `folder` (made if absent); `what` names its work in the error,
    /// e.g. "profile `quick`".
    pub fn acquire(folder: &Path, what: &str) -> Result<FolderLock, String> {
        std::fs::create_dir_all(folder).map_err(|e| format!("{}: {e}", folder.display()))?;
        let path = folder.join(LOCK_FILE);
        let file = std::fs::File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        match file.try_lock() {
            Ok(()) => Ok(FolderLock { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => Err(format!(
                "{what} is in use by another process (it holds {}): wait for it to finish",
                path.display()
            )),
            Err(std::fs::TryLockError::Error(e)) => Err(format!("{}: {e}", path.display())),
        }
    }
}

/// Checks, before any work, that a file can be written at `path`: makes its
/// folder and writes and removes a probe beside it. The error names the
/// path.
pub fn check_writable(path: &Path) -> Result<(), String> {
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
    std::fs::create_dir_all(&parent)
        .map_err(|e| format!("cannot write {}: {}: {e}", path.display(), parent.display()))?;
    let probe = parent.join(format!(".write-probe.{}.tmp", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Whether `name`, in a run's folder, is ours but no part of the run: the
/// lock file, or a temporary a killed writer left.
pub fn is_housekeeping(name: &str) -> bool {
    name == LOCK_FILE || (name.starts_with('.') && name.ends_with(".tmp"))
}

/// A TOML error on one line: `origin, line L, column C: message`.
///
/// The place is the key the message names where it can be found (see
/// [`narrow_span`]), else the place the parser gives.
pub fn toml_error(origin: &str, text: &str, err: &toml::de::Error) -> String {
    let message = err.message().trim().replace('\n', " ");
    let span = err
        .span()
        .map(|span| narrow_span(text, span.clone(), &message).unwrap_or(span));
    match span {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("{origin}, line {line}, column {column}: {message}")
        }
        None => format!("{origin}: {message}"),
    }
}

/// Narrows an error's span to the key its message names.
///
/// A field table is read by serde into a buffer before its `kind` is known
/// (it is internally tagged), and an error raised from the buffer points at
/// the whole table: for a disturbance file, at line 1. When the message
/// names a key in backticks (``unknown field `alph` ``, ``parameter `b` ``),
/// this finds that key inside the span; of several keys of that name, the
/// one whose value the message quotes (`got 0`) wins, else the first.
fn narrow_span(text: &str, span: Range<usize>, message: &str) -> Option<Range<usize>> {
    use toml::de::{DeTable, DeValue};

    /// Every `(key span, value)` named `name` in `table` and below.
    fn find<'a>(
        table: &'a DeTable<'_>,
        name: &str,
        found: &mut Vec<(Range<usize>, &'a DeValue<'a>)>,
    ) {
        for (key, value) in table {
            if key.get_ref() == name {
                found.push((key.span(), value.get_ref()));
            }
            walk(value.get_ref(), name, found);
        }
    }
    fn walk<'a>(
        value: &'a DeValue<'_>,
        name: &str,
        found: &mut Vec<(Range<usize>, &'a DeValue<'a>)>,
    ) {
        match value {
            DeValue::Table(table) => find(table, name, found),
            DeValue::Array(items) => items
                .iter()
                .for_each(|item| walk(item.get_ref(), name, found)),
            _ => {}
        }
    }

    // A missing key has no line of its own.
    if message.starts_with("missing field") {
        return None;
    }
    // An error about the document itself comes with an empty span at 0.
    let span = if span.is_empty() { 0..text.len() } else { span };
    let document = DeTable::parse(text).ok()?;
    let quoted = message.split('`').skip(1).step_by(2);
    let number = |text: &str| text.trim().trim_end_matches(',').parse::<f64>().ok();
    let got = message.rsplit_once("got ").and_then(|(_, v)| number(v));
    for name in quoted {
        let mut found = Vec::new();
        find(document.get_ref(), name, &mut found);
        found.retain(|(key, _)| key.start >= span.start && key.end <= span.end);
        let value_of = |value: &DeValue<'_>| match value {
            DeValue::Float(f) => number(f.as_str()),
            DeValue::Integer(i) => number(i.as_str()),
            _ => None,
        };
        let matching = found.iter().find(|(_, value)| {
            matches!((value_of(value), got), (Some(v), Some(g)) if v == g || (v.is_nan() && g.is_nan()))
        });
        if let Some((key, _)) = matching.or(found.first()) {
            return Some(key.clone());
        }
    }
    None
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
    /// Starts the file at `path` (its folder made if absent).
    pub fn create(path: &Path) -> Result<EpisodeWriter, String> {
        check_writable(path)?;
        let name = path
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let temporary = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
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

    /// Flushes the rows to disk and puts the file in place.
    pub fn finish(mut self) -> Result<(), String> {
        let writer = self.writer.take().expect("finished once");
        let file = writer
            .into_inner()
            .map_err(|e| format!("{}: {e}", self.path.display()))?
            .into_inner()
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        file.sync_all()
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        std::fs::rename(&self.temporary, &self.path)
            .map_err(|e| format!("{}: {e}", self.path.display()))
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
    use std::path::PathBuf;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("experiments-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn names_and_files_resolve() {
        assert_eq!(
            resolve_disturbance("swirl").unwrap().field,
            Field::named("swirl").unwrap()
        );
        let dir = temp_dir("resolve");
        let path = dir.join("gulf.toml");
        std::fs::write(&path, "kind = \"current_h\"\nc = 2.0\ny0 = -1.0\nw = 4.0\n").unwrap();
        let named = resolve_disturbance(path.to_str().unwrap()).unwrap();
        assert_eq!(named.label, "gulf");
        assert_eq!(
            named.field,
            Field::CurrentH {
                c: 2.0,
                y0: -1.0,
                w: 4.0
            }
        );
    }

    #[test]
    fn bad_disturbances_say_what_is_wrong() {
        let err = resolve_disturbance("hurricane").unwrap_err();
        assert!(
            err.starts_with("unknown disturbance `hurricane`: expected one of swirl"),
            "{err}"
        );
        let dir = temp_dir("bad");
        let path = dir.join("bad.toml");
        std::fs::write(&path, "kind = \"swirl\"\nb = 1.0\nx0 = 0.0\n").unwrap();
        let err = resolve_disturbance(path.to_str().unwrap()).unwrap_err();
        assert!(
            err.contains("bad.toml") && err.contains("missing field `y0`"),
            "{err}"
        );
        std::fs::write(&path, "kind = \"current_v\"\nc = 1.0\nx0 = 0.0\nw = 0.0\n").unwrap();
        let err = resolve_disturbance(path.to_str().unwrap()).unwrap_err();
        assert!(err.contains("must be non-zero"), "{err}");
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
    fn a_file_named_like_a_paper_field_is_called_by_its_path() {
        let dir = temp_dir("alias");
        let path = dir.join("swirl.toml");
        std::fs::write(&path, "kind = \"swirl\"\nb = -0.3\nx0 = 1.0\ny0 = 1.0\n").unwrap();
        let named = resolve_disturbance(path.to_str().unwrap()).unwrap();
        assert_eq!(named.label, path.to_str().unwrap());
        assert_ne!(named.label, "swirl");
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

    #[test]
    fn a_missing_file_is_called_missing() {
        let err = resolve_disturbance("no/such/file.toml").unwrap_err();
        assert!(
            err.starts_with("disturbance file no/such/file.toml does not exist"),
            "{err}"
        );
        let err = resolve_disturbance("gulf.toml").unwrap_err();
        assert!(err.contains("does not exist"), "{err}");
    }

    #[test]
    fn a_bad_key_is_reported_on_its_own_line() {
        let dir = temp_dir("lines");
        let path = dir.join("mixture.toml");
        let cases = [
            // An unknown key on line 6, inside the first term of a sum.
            (
                "kind = \"sum\"\n\n[[fields]]\nkind = \"constant\"\na = 0.1\nalph = 0.3\n",
                "line 6, column 1: unknown field `alph`",
            ),
            // Two currents, the second of zero breadth (line 11), not the first.
            (
                "kind = \"sum\"\n\n[[fields]]\nkind = \"current_v\"\nc = 1.0\nx0 = 0.0\nw = 3.0\n\n[[fields]]\nkind = \"current_h\"\nw = 0.0\nc = 1.0\ny0 = 2.0\n",
                "line 11, column 1: current_h: parameter `w` (breadth) must be non-zero",
            ),
            // A non-finite parameter of a single field.
            (
                "kind = \"swirl\"\nx0 = 0.0\ny0 = 0.0\nb = nan\n",
                "line 4, column 1: swirl: parameter `b` must be finite, got NaN",
            ),
        ];
        for (text, expected) in cases {
            std::fs::write(&path, text).unwrap();
            let err = resolve_disturbance(path.to_str().unwrap()).unwrap_err();
            assert!(err.contains(expected), "{err}\nexpected {expected}");
        }
    }
}
