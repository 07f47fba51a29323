//! Fields named on a command line or in a TOML file (feature `toml`).
//!
//! [`resolve_disturbance`] turns what a user typed (a paper field's name or
//! the path of a TOML file describing a field) into a [`NamedField`], and
//! [`toml_error`] writes a TOML error on one line, at the key it names. The
//! command-line tools (`experiments`, `xtask`) and the Python binding share
//! them, and so their messages.

use std::ops::Range;
use std::path::Path;

use crate::{Field, PAPER_DISTURBANCES};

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
/// TOML file describing a field (the serde description of the crate's docs).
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
    let text = crate::read_input_text(path)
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

/// A TOML error on one line: `origin, line L, column C: message`.
///
/// The place is the key the message names where it can be found (see
/// `narrow_span`), else the place the parser gives.
pub fn toml_error(origin: &str, text: &str, err: &toml::de::Error) -> String {
    let mut message = err.message().trim().replace('\n', " ");
    let span = err.span().map(|span| {
        narrow_span(text, span.clone(), &message)
            .or_else(|| {
                // A value of the wrong type, read from a field table's
                // buffer: the message names no key, so find the value.
                let (key, name) = wrong_type_key(text, span.clone(), &message)?;
                message = format!("`{name}`: {message}");
                Some(key)
            })
            .unwrap_or_else(|| {
                // A value of the wrong type elsewhere: serde's message
                // (`invalid type: ...`, `invalid value: ...`) names no key,
                // but the span is the value's.
                if message.starts_with("invalid ")
                    && let Some(name) = key_of_value(text, &span)
                {
                    message = format!("`{name}`: {message}");
                }
                span
            })
    });
    if message == "duplicate key"
        && let Some(key) = span.as_ref().and_then(|span| text.get(span.clone()))
    {
        message = format!("duplicate key `{}`", key.trim());
    }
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

/// The key (its span and name) of the value that an "invalid type" (or
/// "invalid value") error quotes, within `span`: for ``invalid type: string
/// "1", expected f64`` the key whose value is the string `"1"`, for
/// ``invalid value: integer `-1`, expected u32`` the key whose value is
/// -1, for a boolean, a sequence or a map the first key of that type of
/// value. `None` where no key fits.
fn wrong_type_key(text: &str, span: Range<usize>, message: &str) -> Option<(Range<usize>, String)> {
    use toml::de::{DeTable, DeValue};

    fn keys<'a>(table: &'a DeTable<'_>, found: &mut Vec<(Range<usize>, String, &'a DeValue<'a>)>) {
        for (key, value) in table {
            found.push((key.span(), key.get_ref().to_string(), value.get_ref()));
            match value.get_ref() {
                DeValue::Table(inner) => keys(inner, found),
                DeValue::Array(items) => {
                    for item in items {
                        if let DeValue::Table(inner) = item.get_ref() {
                            keys(inner, found);
                        }
                    }
                }
                _ => {}
            }
        }
    }

    let found_part = message
        .strip_prefix("invalid type: ")
        .or_else(|| message.strip_prefix("invalid value: "))?
        .split(", expected")
        .next()?;
    // Only an error pointing at a whole table (the document, an inline
    // table, a table's header) lacks its key; one at a value has its line.
    let span = if span.is_empty() { 0..text.len() } else { span };
    let pointed = text.get(span.clone())?;
    let header = pointed.starts_with('[');
    if !(span == (0..text.len()) || header || pointed.starts_with('{')) {
        return None;
    }
    // A header's table runs to the next header.
    let end = if header {
        text[span.end..]
            .find("\n[")
            .map_or(text.len(), |i| span.end + i)
    } else {
        span.end
    };
    let document = DeTable::parse(text).ok()?;
    let mut all = Vec::new();
    keys(document.get_ref(), &mut all);
    let fits = |value: &DeValue<'_>| match value {
        DeValue::String(s) => found_part == format!("string {:?}", s.as_ref()),
        DeValue::Boolean(b) => found_part == format!("boolean `{b}`"),
        DeValue::Integer(i) => i64::from_str_radix(&i.as_str().replace('_', ""), i.radix())
            .is_ok_and(|i| found_part == format!("integer `{i}`")),
        DeValue::Array(_) => found_part == "sequence",
        DeValue::Table(_) => found_part == "map",
        _ => false,
    };
    all.into_iter()
        .find(|(key, _, value)| key.start >= span.start && key.end <= end && fits(value))
        .map(|(key, name, _)| (key, name))
}

/// The dotted name (`ppo.iterations`, `ppo.hidden_sizes[1]`) of the key
/// whose value, or item of its value, is exactly at `span` in `text`:
/// what an error at a value names, where serde's message names no key
/// (``invalid type: string "two", expected u32``).
fn key_of_value(text: &str, span: &Range<usize>) -> Option<String> {
    use toml::de::{DeTable, DeValue};

    fn in_value(
        value: &toml::Spanned<DeValue<'_>>,
        span: &Range<usize>,
        name: String,
    ) -> Option<String> {
        if value.span() == *span {
            return Some(name);
        }
        match value.get_ref() {
            DeValue::Table(inner) => in_table(inner, span, &name),
            DeValue::Array(items) => items
                .iter()
                .enumerate()
                .find_map(|(i, item)| in_value(item, span, format!("{name}[{i}]"))),
            _ => None,
        }
    }

    fn in_table(table: &DeTable<'_>, span: &Range<usize>, path: &str) -> Option<String> {
        table.iter().find_map(|(key, value)| {
            let name = if path.is_empty() {
                key.get_ref().to_string()
            } else {
                format!("{path}.{}", key.get_ref())
            };
            in_value(value, span, name)
        })
    }

    let document = DeTable::parse(text).ok()?;
    in_table(document.get_ref(), span, "")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::temp_dir::TempDir;

    fn temp_dir(name: &str) -> TempDir {
        TempDir::new(&format!("disturbances-{name}"))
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
    fn a_file_named_like_a_paper_field_is_called_by_its_path() {
        let dir = temp_dir("alias");
        let path = dir.join("swirl.toml");
        std::fs::write(&path, "kind = \"swirl\"\nb = -0.3\nx0 = 1.0\ny0 = 1.0\n").unwrap();
        let named = resolve_disturbance(path.to_str().unwrap()).unwrap();
        assert_eq!(named.label, path.to_str().unwrap());
        assert_ne!(named.label, "swirl");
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
            // A value of the wrong type names its key and line, in a field
            // table, in an inline table of a sum, as a boolean.
            (
                "kind = \"swirl\"\nb = \"1\"\nx0 = 0\ny0 = 0\n",
                "line 2, column 1: `b`: invalid type: string \"1\", expected f64",
            ),
            (
                "kind = \"sum\"\nfields = [ { kind = \"constant\", a = \"x\", alpha = 0 } ]\n",
                "line 2, column 33: `a`: invalid type: string \"x\", expected f64",
            ),
            (
                "kind = \"swirl\"\nx0 = 0\nb = true\ny0 = 0\n",
                "line 3, column 1: `b`: invalid type: boolean `true`, expected f64",
            ),
            (
                "kind = \"swirl\"\nb = 1\nx0 = 0\ny0 = 0\nb = 2\n",
                "line 5, column 1: duplicate key `b`",
            ),
        ];
        for (text, expected) in cases {
            std::fs::write(&path, text).unwrap();
            let err = resolve_disturbance(path.to_str().unwrap()).unwrap_err();
            assert!(err.contains(expected), "{err}\nexpected {expected}");
        }
    }
}
