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
        let text = std::fs::read_to_string(path)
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

    /// Checks what parsing cannot: at least one field and one start, unique
    /// names that fit in a file name.
    pub fn validate(&self) -> Result<(), String> {
        if self.fields.is_empty() {
            return Err("`fields` must list at least one field".into());
        }
        if self.starts.count == 0 {
            return Err("`starts.count` must be at least 1".into());
        }
        for (i, field) in self.fields.iter().enumerate() {
            let name = &field.name;
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
            {
                return Err(format!(
                    "field {}: `name` must be letters, digits, -, _ or ., got `{name}`",
                    i + 1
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
        let mut rng = ChaCha8Rng::seed_from_u64(self.starts.seed);
        (0..self.starts.count)
            .map(|_| env.sample_start(&mut rng))
            .collect()
    }

    /// The suite as a TOML file, one line per field, with a header saying how
    /// to regenerate it.
    pub fn to_toml(&self) -> String {
        let mut text = format!(
            "# Held-out field suite `{}`: {} fields, scored on {} fresh starts.\n",
            self.name,
            self.fields.len(),
            self.starts.count
        );
        if let Some(generator) = &self.generator {
            let _ = write!(
                text,
                "# Drawn by `cargo xtask suite --name {} --seed {} --per-family {} --starts-seed {} --starts {}`\n# (crates/dynamics/src/families.rs: the families and their ranges); do not edit by hand.\n",
                self.name,
                generator.seed,
                generator.per_family,
                self.starts.seed,
                self.starts.count
            );
        }
        let _ = writeln!(text, "name = {:?}", self.name);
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
                "\n[[fields]]\nname = {:?}\ndisturbance = {}\n",
                field.name,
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
