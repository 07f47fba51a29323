//! Files the experiments read and write: disturbance arguments and
//! per-episode CSVs.

use std::path::Path;

use disturbances::{Field, PAPER_DISTURBANCES};

use crate::eval::Episode;

/// A disturbance as a user named it on the command line, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedField {
    /// How tables call it: the name, or the file's stem.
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
    let label = path
        .file_stem()
        .map(|stem| stem.to_string_lossy().into_owned())
        .unwrap_or_else(|| argument.to_owned());
    Ok(NamedField { label, field })
}

/// A TOML error on one line: `origin, line L, column C: message`.
pub fn toml_error(origin: &str, text: &str, err: &toml::de::Error) -> String {
    let message = err.message().trim().replace('\n', " ");
    match err.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("{origin}, line {line}, column {column}: {message}")
        }
        None => format!("{origin}: {message}"),
    }
}

/// The per-episode results as CSV: one row per episode with its start, length,
/// arrival and returns (not the trajectory).
pub fn episodes_csv(episodes: &[Episode]) -> String {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer
        .write_record([
            "episode",
            "x",
            "y",
            "vx",
            "vy",
            "length",
            "reached",
            "undiscounted_return",
            "discounted_return",
        ])
        .expect("writing to memory");
    for (index, episode) in episodes.iter().enumerate() {
        let s = episode.start;
        writer
            .write_record([
                index.to_string(),
                format!("{:?}", s.x),
                format!("{:?}", s.y),
                format!("{:?}", s.vx),
                format!("{:?}", s.vy),
                episode.length.to_string(),
                episode.reached.to_string(),
                format!("{:?}", episode.undiscounted_return),
                format!("{:?}", episode.discounted_return),
            ])
            .expect("writing to memory");
    }
    String::from_utf8(writer.into_inner().expect("writing to memory")).expect("CSV is UTF-8")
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
}
