//! Files of start states: the paper's 100 test starts and users' own.

use std::fmt;
use std::path::{Path, PathBuf};

use dynamics::State;

/// The authors' 100 test starts (exported from their
/// `res/initial_states.pickle`), built into the binary.
const PAPER_TEST_STARTS_CSV: &str = include_str!("../data/paper_test_starts.csv");

/// The header a starts file must have.
pub const STARTS_HEADER: [&str; 4] = ["x", "y", "vx", "vy"];

/// Why a starts file was refused.
#[derive(Debug)]
pub enum StartsError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The file is not a CSV of four finite numbers per row under the header
    /// `x,y,vx,vy`.
    Malformed {
        /// Where the starts came from.
        origin: String,
        /// The 1-based line, where known.
        line: Option<u64>,
        /// What is wrong.
        message: String,
    },
}

impl fmt::Display for StartsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StartsError::Io { path, source } => {
                write!(f, "cannot read starts file {}: {source}", path.display())
            }
            StartsError::Malformed {
                origin,
                line: Some(line),
                message,
            } => write!(f, "{origin}, line {line}: {message}"),
            StartsError::Malformed {
                origin,
                line: None,
                message,
            } => write!(f, "{origin}: {message}"),
        }
    }
}

/// The message already says what the OS said, so no source is chained
/// (an error chain would print it twice).
impl std::error::Error for StartsError {}

/// The paper's 100 test starts, in the authors' order.
pub fn paper_test_starts() -> Vec<State> {
    parse_starts(PAPER_TEST_STARTS_CSV, "the built-in paper test starts")
        .expect("the built-in paper test starts parse")
}

/// Reads a starts file: a CSV with the header `x,y,vx,vy` and one start per
/// row, at least one row, every value a finite number, positions within
/// [`dynamics::MAX_START_POSITION`] of the goal and velocities up to
/// [`dynamics::MAX_START_SPEED`] in size. The file is read as it is
/// parsed, never whole: memory grows by the 32 bytes of each start.
pub fn load_starts(path: &Path) -> Result<Vec<State>, StartsError> {
    let mut starts = Vec::new();
    visit_file(path, |start| {
        starts.push(start);
        Ok(())
    })?;
    Ok(starts)
}

/// Parses the text of a starts file; `origin` names it in errors.
pub fn parse_starts(text: &str, origin: &str) -> Result<Vec<State>, StartsError> {
    let mut starts = Vec::new();
    visit_starts(text.as_bytes(), origin, |start| {
        starts.push(start);
        Ok(())
    })?;
    Ok(starts)
}

/// The starts an evaluation runs from: a list, or a starts file too large
/// to hold, read again chunk by chunk each time it is run through.
#[derive(Debug, Clone, PartialEq)]
pub enum Starts {
    /// Starts in memory.
    List(Vec<State>),
    /// A starts file already checked whole, and how many starts it holds.
    File {
        /// The file.
        path: PathBuf,
        /// Its number of starts.
        count: usize,
    },
}

impl Starts {
    /// The starts of a file: in memory if it holds at most `hold` starts,
    /// else read afresh chunk by chunk (the file is checked whole first, so
    /// that a bad row is refused before any work, in memory that does not
    /// grow with it).
    pub fn open(path: &Path, hold: usize) -> Result<Starts, StartsError> {
        let mut count = 0;
        let mut held = Vec::new();
        visit_file(path, |start| {
            count += 1;
            if count <= hold {
                held.push(start);
            } else if count == hold + 1 {
                // Too many to hold: let the ones held go, once.
                held = Vec::new();
            }
            Ok(())
        })?;
        Ok(if count <= hold {
            Starts::List(held)
        } else {
            Starts::File {
                path: path.to_owned(),
                count,
            }
        })
    }

    /// The number of starts.
    pub fn len(&self) -> usize {
        match self {
            Starts::List(starts) => starts.len(),
            Starts::File { count, .. } => *count,
        }
    }

    /// Whether there are none (never, for a file).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether these are the paper's test starts, in order.
    pub fn are_paper_test_starts(&self) -> bool {
        matches!(self, Starts::List(starts) if *starts == paper_test_starts())
    }

    /// Hands the starts to `each` in order, in chunks of at most `chunk`.
    pub fn for_each_chunk(
        &self,
        chunk: usize,
        mut each: impl FnMut(&[State]) -> Result<(), String>,
    ) -> Result<(), String> {
        match self {
            Starts::List(starts) => starts.chunks(chunk.max(1)).try_for_each(each),
            Starts::File { path, .. } => {
                let chunk = chunk.max(1);
                let mut buffer = Vec::with_capacity(chunk);
                let mut failure = None;
                let read = visit_file(path, |start| {
                    buffer.push(start);
                    if buffer.len() == chunk {
                        failure = each(&buffer).err();
                        buffer.clear();
                    }
                    failure.as_ref().map_or(Ok(()), |_| Err(()))
                });
                match (failure, read) {
                    (Some(failure), _) => Err(failure),
                    (None, Err(e)) => Err(format!("{e} (the file changed since it was checked)")),
                    (None, Ok(())) if buffer.is_empty() => Ok(()),
                    (None, Ok(())) => each(&buffer),
                }
            }
        }
    }
}

impl From<Vec<State>> for Starts {
    fn from(starts: Vec<State>) -> Starts {
        Starts::List(starts)
    }
}

/// Reads a starts file, handing each start to `each` as it is parsed.
fn visit_file(path: &Path, each: impl FnMut(State) -> Result<(), ()>) -> Result<(), StartsError> {
    let bytes = disturbances::read_input(path).map_err(|source| StartsError::Io {
        path: path.to_owned(),
        source,
    })?;
    visit_starts(bytes.as_slice(), &path.display().to_string(), each)
}

/// A reader whose line ends are all `\n`: a `\r\n` becomes `\n`, a lone
/// `\r` (old Mac files) too, so that the CSV reader's line numbers, which
/// count `\n`, are the file's lines whatever its line ends.
struct LineEnds<R> {
    inner: R,
    /// Whether the last byte read was a `\r` (a `\n` next is its pair).
    after_cr: bool,
}

impl<R: std::io::Read> std::io::Read for LineEnds<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        loop {
            let read = self.inner.read(buf)?;
            let mut kept = 0;
            for k in 0..read {
                let byte = buf[k];
                if byte == b'\n' && self.after_cr {
                    self.after_cr = false;
                    continue;
                }
                self.after_cr = byte == b'\r';
                buf[kept] = if self.after_cr { b'\n' } else { byte };
                kept += 1;
            }
            // A buffer that held only the `\n` of a `\r\n` is read again,
            // as 0 would mean the end.
            if kept > 0 || read == 0 {
                return Ok(kept);
            }
        }
    }
}

/// Parses a starts file from `source` as it reads it, handing each start to
/// `each` (which may stop the reading by failing).
fn visit_starts(
    source: impl std::io::Read,
    origin: &str,
    mut each: impl FnMut(State) -> Result<(), ()>,
) -> Result<(), StartsError> {
    let malformed = |line: Option<u64>, message: String| StartsError::Malformed {
        origin: origin.to_owned(),
        line,
        message,
    };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(LineEnds {
            inner: source,
            after_cr: false,
        });
    let header = reader
        .headers()
        .map_err(|e| malformed(Some(1), e.to_string()))?
        .clone();
    if header.iter().ne(STARTS_HEADER) {
        let found: Vec<&str> = header.iter().collect();
        return Err(malformed(
            Some(1),
            format!(
                "expected the header `x,y,vx,vy`, found `{}`",
                found.join(",")
            ),
        ));
    }
    let mut count = 0usize;
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map(|p| p.line());
            malformed(line, e.to_string())
        })?;
        let line = record.position().map(|p| p.line());
        let mut values = [0.0; 4];
        for (slot, (name, field)) in values
            .iter_mut()
            .zip(STARTS_HEADER.iter().zip(record.iter()))
        {
            let value: f64 = field
                .parse()
                .map_err(|_| malformed(line, format!("`{name}` is not a number: `{field}`")))?;
            if !value.is_finite() {
                return Err(malformed(
                    line,
                    format!("`{name}` must be finite, got {value}"),
                ));
            }
            let (bound, what) = if name.starts_with('v') {
                (dynamics::MAX_START_SPEED, "at most 100 m/s in size")
            } else {
                (dynamics::MAX_START_POSITION, "within 1000 m of the goal")
            };
            if value.abs() > bound {
                return Err(malformed(
                    line,
                    format!("`{name}` must be {what}, got {value:e}"),
                ));
            }
            *slot = value;
        }
        count += 1;
        if each(State::from_array(values)).is_err() {
            return Err(malformed(line, "reading stopped".into()));
        }
    }
    if count == 0 {
        return Err(malformed(
            None,
            "no starts: the file has a header but no rows".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_starts_are_built_in() {
        let starts = paper_test_starts();
        assert_eq!(starts.len(), 100);
        // The first row of the authors' file, to the last digit.
        assert_eq!(
            starts[0],
            State {
                x: -1.1485443237335513,
                y: 5.942361007774151,
                vx: -1.0999562037798576,
                vy: 1.3608887775428622
            }
        );
        // Drawn from the start box.
        assert!(
            starts
                .iter()
                .all(|s| s.x.abs() <= 10.0 && s.y.abs() <= 10.0)
        );
        assert!(
            starts
                .iter()
                .all(|s| s.vx.abs() <= 2.0 && s.vy.abs() <= 2.0)
        );
    }

    #[test]
    fn every_kind_of_line_end_reads_alike_and_counts_lines() {
        let lf = "x,y,vx,vy\n1,2,0,0\n3,4,0,0\n5,abc,0,0\n";
        for text in [
            lf.to_owned(),
            lf.replace('\n', "\r\n"),
            lf.replace('\n', "\r"),
        ] {
            let err = parse_starts(&text, "f.csv").unwrap_err();
            assert_eq!(
                err.to_string(),
                "f.csv, line 4: `y` is not a number: `abc`",
                "{text:?}"
            );
            let good = text.replace("abc", "6");
            assert_eq!(
                parse_starts(&good, "f.csv").unwrap(),
                parse_starts(&lf.replace("abc", "6"), "f.csv").unwrap()
            );
            // Read a byte at a time, a `\r\n` split across two reads.
            struct OneByte<'a>(&'a [u8]);
            impl std::io::Read for OneByte<'_> {
                fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                    let Some((&first, rest)) = self.0.split_first() else {
                        return Ok(0);
                    };
                    buf[0] = first;
                    self.0 = rest;
                    Ok(1)
                }
            }
            let mut starts = Vec::new();
            visit_starts(OneByte(good.as_bytes()), "f.csv", |s| {
                starts.push(s);
                Ok(())
            })
            .unwrap();
            assert_eq!(starts, parse_starts(&good, "f.csv").unwrap());
        }
    }

    #[test]
    fn bad_files_are_refused_with_the_line() {
        let err = parse_starts("x,y,vx\n1,2,3\n", "f.csv").unwrap_err();
        assert_eq!(
            err.to_string(),
            "f.csv, line 1: expected the header `x,y,vx,vy`, found `x,y,vx`"
        );
        let err = parse_starts("x,y,vx,vy\n1,2,3,4\n1,2,three,4\n", "f.csv").unwrap_err();
        assert_eq!(
            err.to_string(),
            "f.csv, line 3: `vx` is not a number: `three`"
        );
        let err = parse_starts("x,y,vx,vy\n1,2,0,0\n1e300,2,0,0\n", "f.csv").unwrap_err();
        assert_eq!(
            err.to_string(),
            "f.csv, line 3: `x` must be within 1000 m of the goal, got 1e300"
        );
        let err = parse_starts("x,y,vx,vy\n1,2,0,-150\n", "f.csv").unwrap_err();
        assert!(
            err.to_string().contains("`vy` must be at most 100 m/s"),
            "{err}"
        );
        let err = parse_starts("x,y,vx,vy\n1,NaN,3,4\n", "f.csv").unwrap_err();
        assert_eq!(
            err.to_string(),
            "f.csv, line 2: `y` must be finite, got NaN"
        );
        let err = parse_starts("x,y,vx,vy\n1,2,3\n", "f.csv").unwrap_err();
        assert!(err.to_string().starts_with("f.csv, line 2:"), "{err}");
        let err = parse_starts("x,y,vx,vy\n", "f.csv").unwrap_err();
        assert!(err.to_string().contains("no starts"), "{err}");
        let err = load_starts(Path::new("/nonexistent/starts.csv")).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("cannot read starts file /nonexistent/starts.csv"),
            "{err}"
        );
    }

    #[test]
    fn spaces_around_values_are_allowed() {
        let starts = parse_starts("x, y, vx, vy\n 1.5 , -2 , 0, 0.25\n", "f.csv").unwrap();
        assert_eq!(starts, vec![State::from_array([1.5, -2.0, 0.0, 0.25])]);
    }
}
