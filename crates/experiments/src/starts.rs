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

impl std::error::Error for StartsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            StartsError::Io { source, .. } => Some(source),
            StartsError::Malformed { .. } => None,
        }
    }
}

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
    let file = std::fs::File::open(path).map_err(|source| StartsError::Io {
        path: path.to_owned(),
        source,
    })?;
    read_starts(std::io::BufReader::new(file), &path.display().to_string())
}

/// Parses the text of a starts file; `origin` names it in errors.
pub fn parse_starts(text: &str, origin: &str) -> Result<Vec<State>, StartsError> {
    read_starts(text.as_bytes(), origin)
}

/// Parses a starts file from `source` as it reads it.
fn read_starts(source: impl std::io::Read, origin: &str) -> Result<Vec<State>, StartsError> {
    let malformed = |line: Option<u64>, message: String| StartsError::Malformed {
        origin: origin.to_owned(),
        line,
        message,
    };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(source);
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
    let mut starts = Vec::new();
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
        starts.push(State::from_array(values));
    }
    if starts.is_empty() {
        return Err(malformed(
            None,
            "no starts: the file has a header but no rows".into(),
        ));
    }
    Ok(starts)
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
