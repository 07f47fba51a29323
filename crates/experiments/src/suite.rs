//! Held-out field suites: many fields beyond the paper's four and fresh
//! starts, on which an agent's robustness is scored against the oracle.
//!
//! A suite is a TOML file (`configs/heldout.toml` is the default one):
//!
//! ```toml
//! name = "heldout"
//!
//! # Optional: how the fields were drawn (`cargo xtask suite` writes it).
//! [generator]
//! seed = 20261215
//! per_family = 8
//!
//! # The starts every field is scored on: drawn from the environment's start
//! # distribution with this seed (never the test or validation starts).
//! [starts]
//! count = 100
//! seed = 4
//!
//! [[fields]]
//! name = "swirl-1"
//! disturbance = { kind = "swirl", b = -0.62, x0 = 3.1, y0 = -8.25 }
//! ```
//!
//! A field's `disturbance` is any field description (see the `disturbances`
//! crate), validated as a disturbance file is, with the same errors.
//!
//! The suite's `name` is letters, digits, `-` and `_` (a field's may have
//! `.` too). A suite holds at most [`Suite::MAX_STARTS`] starts and
//! [`Suite::MAX_EPISODES`] episodes (fields × starts), and a generator draws
//! at most [`Suite::MAX_PER_FAMILY`] fields of each family: far beyond any
//! useful suite (the default one is 40 × 100), and small enough that scoring
//! one never runs out of memory.

use std::fmt::Write as _;
use std::path::Path;

use disturbances::Field;
use dynamics::{EnvConfig, FieldFamilies, FieldFamily, State};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How a suite's fields were drawn: `per_family` fields of each of
/// [`FieldFamily::ALL`], in that order, from one ChaCha8 RNG seeded with
/// `seed`, with the default [`FieldFamilies`] ranges.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteGenerator {
    /// The seed of the draws.
    pub seed: u64,
    /// Fields per family.
    pub per_family: usize,
}

/// The starts of a suite: `count` draws from the start distribution with
/// `seed` (as the validation starts are drawn).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteStarts {
    /// How many.
    pub count: usize,
    /// The seed they are drawn from.
    pub seed: u64,
}

/// One field of a suite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteField {
    /// Its name in tables (unique in the suite).
    pub name: String,
    /// The field.
    pub disturbance: Field,
}

impl SuiteField {
    /// The family the field belongs to, by its shape (`"other"` if none).
    pub fn family(&self) -> &'static str {
        FieldFamily::of(&self.disturbance).map_or("other", FieldFamily::name)
    }
}

/// A held-out suite: fields and the starts to score them on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suite {
    /// The suite's name.
    pub name: String,
    /// How its fields were drawn, if they were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generator: Option<SuiteGenerator>,
    /// The starts.
    pub starts: SuiteStarts,
    /// The fields, in table order.
    pub fields: Vec<SuiteField>,
}

impl Suite {
    /// The most fields a generator draws of each family.
    pub const MAX_PER_FAMILY: usize = 10_000;
    /// The most starts a suite scores its fields on.
    pub const MAX_STARTS: usize = 1_000_000;
    /// The most episodes (fields × starts) a suite may take to score.
    pub const MAX_EPISODES: usize = 10_000_000;

    /// Checks a suite's name: letters, digits, `-` or `_`, as a profile's
    /// name is (it is written into the suite's file and its tables).
    ///
    /// # Errors
    /// The name is empty or holds any other character: "must be letters,
    /// ..., got `<name>`", the name with its special characters escaped,
    /// for the caller to prefix with what it names (`` `name` ``, a flag).
    pub fn check_name(name: &str) -> Result<(), String> {
        if is_plain_name(name, &[]) {
            Ok(())
        } else {
            Err(format!(
                "must be letters, digits, - or _, got `{}`",
                name.escape_default()
            ))
        }
    }

    /// Draws a suite: `generator.per_family` fields of each family in
    /// [`FieldFamily::ALL`]'s order, named `<family>-<k>`.
    pub fn generate(name: &str, generator: SuiteGenerator, starts: SuiteStarts) -> Suite {
        let families = FieldFamilies::default();
        let mut rng = ChaCha8Rng::seed_from_u64(generator.seed);
        let mut fields = Vec::new();
        for family in FieldFamily::ALL {
            for k in 1..=generator.per_family {
                fields.push(SuiteField {
                    name: format!("{}-{k}", family.name()),
                    disturbance: families.sample(family, &mut rng),
                });
            }
        }
        Suite {
            name: name.to_owned(),
            generator: Some(generator),
            starts,
            fields,
        }
    }

    /// Reads a suite file; errors name the file, the line and the key.
    pub fn from_file(path: &Path) -> Result<Suite, String> {
        let text = disturbances::read_input_text(path)
            .map_err(|e| format!("cannot read suite file {}: {e}", path.display()))?;
        Suite::parse(&text, &format!("suite file {}", path.display()))
    }

    /// Parses the text of a suite file; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Suite, String> {
        let suite: Suite =
            toml::from_str(text).map_err(|e| crate::files::toml_error(origin, text, &e))?;
        suite.validate().map_err(|e| format!("{origin}: {e}"))?;
        Ok(suite)
    }

    /// Checks what parsing cannot: a plain name ([`Suite::check_name`]), at
    /// least one field and one start, no more starts, fields per family or
    /// episodes than the bounds ([`Suite::MAX_STARTS`],
    /// [`Suite::MAX_PER_FAMILY`], [`Suite::MAX_EPISODES`]), unique field
    /// names that fit in a file name.
    pub fn validate(&self) -> Result<(), String> {
        Suite::check_name(&self.name).map_err(|e| format!("`name` {e}"))?;
        if self.fields.is_empty() {
            return Err("`fields` must list at least one field".into());
        }
        if !(1..=Suite::MAX_STARTS).contains(&self.starts.count) {
            return Err(format!(
                "`starts.count` must be in 1..={}, got {}",
                Suite::MAX_STARTS,
                self.starts.count
            ));
        }
        if let Some(generator) = &self.generator
            && !(1..=Suite::MAX_PER_FAMILY).contains(&generator.per_family)
        {
            return Err(format!(
                "`generator.per_family` must be in 1..={}, got {}",
                Suite::MAX_PER_FAMILY,
                generator.per_family
            ));
        }
        let episodes = self.fields.len().saturating_mul(self.starts.count);
        if episodes > Suite::MAX_EPISODES {
            return Err(format!(
                "{} fields × {} starts are {episodes} episodes, more than the {} a suite may hold",
                self.fields.len(),
                self.starts.count,
                Suite::MAX_EPISODES
            ));
        }
        for (i, field) in self.fields.iter().enumerate() {
            let name = &field.name;
            if !is_plain_name(name, &['.']) {
                return Err(format!(
                    "field {}: `name` must be letters, digits, -, _ or ., got `{}`",
                    i + 1,
                    name.escape_default()
                ));
            }
            if self.fields[..i].iter().any(|f| f.name == *name) {
                return Err(format!("field name `{name}` is listed twice"));
            }
            field
                .disturbance
                .validate()
                .map_err(|e| format!("field `{name}`: {e}"))?;
        }
        Ok(())
    }

    /// The suite's starts under `env`'s start distribution.
    pub fn starts(&self, env: &EnvConfig) -> Vec<State> {
        env.sample_starts(self.starts.seed, self.starts.count)
    }

    /// The suite as a TOML file, one line per field, with a header saying how
    /// to regenerate it. Strings are TOML-escaped, and escaped in the
    /// header's comments too, so that the file reads back whatever the
    /// names hold (a suite that [`Suite::validate`] accepts has plain ones).
    pub fn to_toml(&self) -> String {
        let mut text = format!(
            "# Held-out field suite `{}`: {} fields, scored on {} fresh starts.\n",
            self.name.escape_default(),
            self.fields.len(),
            self.starts.count
        );
        if let Some(generator) = &self.generator {
            let _ = write!(
                text,
                "# Drawn by `cargo xtask suite --name {} --seed {} --per-family {} --starts-seed {} --starts {}`\n# (crates/dynamics/src/families.rs: the families and their ranges); do not edit by hand.\n",
                self.name.escape_default(),
                generator.seed,
                generator.per_family,
                self.starts.seed,
                self.starts.count
            );
        }
        let _ = writeln!(text, "name = {}", toml_string(&self.name));
        if let Some(generator) = &self.generator {
            let _ = write!(
                text,
                "\n[generator]\nseed = {}\nper_family = {}\n",
                generator.seed, generator.per_family
            );
        }
        let _ = write!(
            text,
            "\n[starts]\ncount = {}\nseed = {}\n",
            self.starts.count, self.starts.seed
        );
        for field in &self.fields {
            let _ = write!(
                text,
                "\n[[fields]]\nname = {}\ndisturbance = {}\n",
                toml_string(&field.name),
                inline_field(&field.disturbance)
            );
        }
        text
    }

    /// A short fingerprint of everything that changes a score on the suite
    /// (its starts and fields, not its name or generator notes): FNV-1a over
    /// their canonical JSON, in hexadecimal.
    pub fn fingerprint(&self) -> String {
        let json =
            serde_json::to_string(&(&self.starts, &self.fields)).expect("a suite serialises");
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
        for byte in json.bytes() {
            hash ^= u64::from(byte);
            hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
        format!("{hash:016x}")
    }
}

/// Whether `name` is not empty and only ASCII letters, digits, `-`, `_` and
/// the characters of `extra`.
fn is_plain_name(name: &str, extra: &[char]) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || extra.contains(&c))
}

/// `s` as a TOML string, escaped as TOML escapes (not as Rust's `{:?}`
/// does: `\u{1b}` is no TOML escape).
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_owned()).to_string()
}

/// A field as a TOML inline table.
fn inline_field(field: &Field) -> String {
    match *field {
        Field::Zero => "{ kind = \"zero\" }".into(),
        Field::Constant { a, alpha } => {
            format!("{{ kind = \"constant\", a = {a:?}, alpha = {alpha:?} }}")
        }
        Field::Swirl { b, x0, y0 } => {
            format!("{{ kind = \"swirl\", b = {b:?}, x0 = {x0:?}, y0 = {y0:?} }}")
        }
        Field::CurrentH { c, y0, w } => {
            format!("{{ kind = \"current_h\", c = {c:?}, y0 = {y0:?}, w = {w:?} }}")
        }
        Field::CurrentV { c, x0, w } => {
            format!("{{ kind = \"current_v\", c = {c:?}, x0 = {x0:?}, w = {w:?} }}")
        }
        Field::Sum(ref terms) => {
            let terms: Vec<String> = terms.iter().map(inline_field).collect();
            format!("{{ kind = \"sum\", fields = [{}] }}", terms.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> Suite {
        Suite::generate(
            "small",
            SuiteGenerator {
                seed: 11,
                per_family: 2,
            },
            SuiteStarts { count: 5, seed: 3 },
        )
    }

    #[test]
    fn a_generated_suite_round_trips_through_its_file() {
        let suite = small();
        assert_eq!(suite.fields.len(), 10);
        assert_eq!(suite.fields[0].name, "swirl-1");
        assert_eq!(suite.fields[9].name, "sum-2");
        let text = suite.to_toml();
        assert_eq!(Suite::parse(&text, "small.toml").unwrap(), suite, "{text}");
        for field in &suite.fields {
            assert_eq!(field.family(), field.name.split('-').next().unwrap());
        }
    }

    #[test]
    fn the_fingerprint_follows_fields_and_starts_only() {
        let suite = small();
        let mut renamed = suite.clone();
        renamed.name = "other".into();
        renamed.generator = None;
        assert_eq!(suite.fingerprint(), renamed.fingerprint());
        let mut moved = suite.clone();
        moved.starts.seed = 4;
        assert_ne!(suite.fingerprint(), moved.fingerprint());
        let mut changed = suite.clone();
        changed.fields[3].disturbance = Field::Zero;
        assert_ne!(suite.fingerprint(), changed.fingerprint());
    }

    #[test]
    fn bad_suites_name_the_line_the_field_and_the_parameter() {
        let good = small().to_toml();
        // Replaces the first line describing a field of `kind` by `line`, and
        // returns the text with the 1-based number of that line.
        let with_line = |kind: &str, line: &str| {
            let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
            let at = lines
                .iter()
                .position(|l| l.contains(&format!("kind = \"{kind}\"")))
                .unwrap();
            lines[at] = line.to_owned();
            (lines.join("\n"), at + 1)
        };
        let (bad, line) = with_line(
            "swirl",
            "disturbance = { kind = \"swirl\", b = nan, x0 = 0.0, y0 = 0.0 }",
        );
        let err = Suite::parse(&bad, "s.toml").unwrap_err();
        assert!(err.starts_with(&format!("s.toml, line {line}")), "{err}");
        assert!(
            err.contains("swirl: parameter `b` must be finite, got NaN"),
            "{err}"
        );
        let (bad, line) = with_line(
            "current_h",
            "disturbance = { kind = \"current_h\", c = 1.0, y0 = 0.0, w = 0.0 }",
        );
        let err = Suite::parse(&bad, "s.toml").unwrap_err();
        assert!(err.starts_with(&format!("s.toml, line {line}")), "{err}");
        assert!(
            err.contains("parameter `w` (breadth) must be non-zero"),
            "{err}"
        );
        let (bad, _) = with_line("constant", "disturbance = \"whirlpool\"");
        let err = Suite::parse(&bad, "s.toml").unwrap_err();
        assert!(err.contains("unknown disturbance `whirlpool`"), "{err}");
        // Unknown keys, duplicate names and empty suites.
        let err = Suite::parse(
            &good.replacen("[starts]", "[starts]\ncolour = 1", 1),
            "s.toml",
        )
        .unwrap_err();
        assert!(err.contains("unknown field `colour`"), "{err}");
        let err = Suite::parse(&good.replace("\"swirl-2\"", "\"swirl-1\""), "s.toml").unwrap_err();
        assert!(
            err.contains("field name `swirl-1` is listed twice"),
            "{err}"
        );
        let header = good.split("[[fields]]").next().unwrap();
        let empty = header.replacen("name = \"small\"\n", "name = \"small\"\nfields = []\n", 1);
        let err = Suite::parse(&empty, "s.toml").unwrap_err();
        assert!(err.contains("at least one field"), "{err}");
    }

    #[test]
    fn names_must_be_plain_and_any_name_is_escaped_in_the_file() {
        for good in ["heldout", "held-out_2", "X"] {
            assert_eq!(Suite::check_name(good), Ok(()), "{good}");
        }
        for (bad, shown) in [
            ("x\ninjected = 1", "x\\ninjected = 1"),
            ("a\x1bb", "a\\u{1b}b"),
            ("", ""),
            ("a.b", "a.b"),
            ("a b", "a b"),
            ("../evil", "../evil"),
        ] {
            let err = Suite::check_name(bad).unwrap_err();
            assert_eq!(
                err,
                format!("must be letters, digits, - or _, got `{shown}`"),
                "{bad:?}"
            );
        }
        // A suite with such names is refused...
        let mut suite = small();
        suite.name = "x\ninjected = 1".into();
        assert_eq!(
            suite.validate().unwrap_err(),
            "`name` must be letters, digits, - or _, got `x\\ninjected = 1`"
        );
        let text = suite.to_toml();
        let err = Suite::parse(&text, "s.toml").unwrap_err();
        assert!(err.starts_with("s.toml: `name` must be"), "{err}");
        // ...but its file is still TOML that reads back to the same
        // names, comments included.
        suite.fields[0].name = "a\x1bb\"c\\d\te'f".into();
        let text = suite.to_toml();
        let read: Suite = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(read, suite, "{text}");
        assert!(text.lines().all(|l| !l.contains('\x1b')), "{text}");
    }

    #[test]
    fn counts_beyond_the_bounds_are_refused_naming_the_key() {
        let good = small().to_toml();
        let err = Suite::parse(
            &good.replace("count = 5", "count = 1000000000000"),
            "s.toml",
        )
        .unwrap_err();
        assert_eq!(
            err,
            "s.toml: `starts.count` must be in 1..=1000000, got 1000000000000"
        );
        let err = Suite::parse(
            &good.replace("per_family = 2", "per_family = 1000000000"),
            "s.toml",
        )
        .unwrap_err();
        assert_eq!(
            err,
            "s.toml: `generator.per_family` must be in 1..=10000, got 1000000000"
        );
        // Each within its bound, but too many episodes together.
        let mut suite = Suite::generate(
            "big",
            SuiteGenerator {
                seed: 1,
                per_family: 4,
            },
            SuiteStarts {
                count: Suite::MAX_EPISODES / 20,
                seed: 2,
            },
        );
        assert_eq!(suite.validate(), Ok(()));
        suite.starts.count += 1;
        assert_eq!(
            suite.validate().unwrap_err(),
            "20 fields × 500001 starts are 10000020 episodes, more than the 10000000 a suite may hold"
        );
        // The bounds themselves are accepted.
        let mut suite = small();
        suite.generator.as_mut().unwrap().per_family = Suite::MAX_PER_FAMILY;
        suite.starts.count = Suite::MAX_STARTS;
        suite.fields.truncate(1);
        assert_eq!(suite.validate(), Ok(()));
    }

    #[test]
    fn starts_are_drawn_from_the_seed() {
        let suite = small();
        let env = EnvConfig::default();
        assert_eq!(suite.starts(&env), suite.starts(&env));
        assert_eq!(suite.starts(&env).len(), 5);
        let mut other = suite.clone();
        other.starts.seed = 99;
        assert_ne!(suite.starts(&env), other.starts(&env));
    }
}
