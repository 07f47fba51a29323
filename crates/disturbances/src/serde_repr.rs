//! The serde description of a [`Field`].
//!
//! A field is described by one of:
//! - a name, `"swirl"` (see [`Field::named`]);
//! - a table with a `kind` key and the parameters of that kind, for instance
//!   `{ kind = "swirl", b = 0.5, x0 = 5.0, y0 = 1.0 }`, or
//!   `{ kind = "sum", fields = [...] }`;
//! - a list of descriptions, which means their sum.
//!
//! Tables refuse unknown keys, and every field is validated as it is read, so a
//! non-finite parameter or a current of zero breadth is an error that names
//! the kind and the parameter. Fields serialize as tables.

use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use crate::Field;

/// The table form of a field; the derive gives the tag, the key names and the
/// refusal of unknown keys.
#[derive(Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum Table {
    // A struct variant, not a unit one: serde refuses unknown keys only in
    // those (`kind = "zero"` with `b = 3` would be read as zero).
    Zero {},
    Constant { a: f64, alpha: f64 },
    Swirl { b: f64, x0: f64, y0: f64 },
    CurrentH { c: f64, y0: f64, w: f64 },
    CurrentV { c: f64, x0: f64, w: f64 },
    Sum { fields: Vec<Field> },
}

impl From<Table> for Field {
    fn from(table: Table) -> Field {
        match table {
            Table::Zero {} => Field::Zero,
            Table::Constant { a, alpha } => Field::Constant { a, alpha },
            Table::Swirl { b, x0, y0 } => Field::Swirl { b, x0, y0 },
            Table::CurrentH { c, y0, w } => Field::CurrentH { c, y0, w },
            Table::CurrentV { c, x0, w } => Field::CurrentV { c, x0, w },
            Table::Sum { fields } => Field::Sum(fields),
        }
    }
}

impl From<&Field> for Table {
    fn from(field: &Field) -> Table {
        match *field {
            Field::Zero => Table::Zero {},
            Field::Constant { a, alpha } => Table::Constant { a, alpha },
            Field::Swirl { b, x0, y0 } => Table::Swirl { b, x0, y0 },
            Field::CurrentH { c, y0, w } => Table::CurrentH { c, y0, w },
            Field::CurrentV { c, x0, w } => Table::CurrentV { c, x0, w },
            Field::Sum(ref fields) => Table::Sum {
                fields: fields.clone(),
            },
        }
    }
}

impl Serialize for Field {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        Table::from(self).serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Field {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Field, D::Error> {
        deserializer.deserialize_any(FieldVisitor)
    }
}

struct FieldVisitor;

impl<'de> Visitor<'de> for FieldVisitor {
    type Value = Field;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(
            "a disturbance: a name such as \"swirl\", a table with a `kind` key, or a list of them",
        )
    }

    fn visit_str<E: de::Error>(self, name: &str) -> Result<Field, E> {
        Field::named(name).map_err(E::custom)
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Field, A::Error> {
        let field: Field = Table::deserialize(de::value::MapAccessDeserializer::new(map))?.into();
        // A sum too: its terms were each checked as they were read, but not
        // its peak, the terms' strengths added (two constants of 60 passed
        // here, and made commands that trust a read field panic).
        field.validate().map_err(de::Error::custom)?;
        Ok(field)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Field, A::Error> {
        let mut fields = Vec::new();
        while let Some(field) = seq.next_element::<Field>()? {
            fields.push(field);
        }
        let field = Field::Sum(fields);
        field.validate().map_err(de::Error::custom)?;
        Ok(field)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A config holding a field under a key, as users' configs will.
    #[derive(Debug, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    struct Config {
        disturbance: Field,
    }

    fn parse(text: &str) -> Result<Field, String> {
        toml::from_str::<Config>(text)
            .map(|config| config.disturbance)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn a_table_a_name_and_a_list() {
        assert_eq!(
            parse("disturbance = { kind = \"swirl\", b = 0.5, x0 = 5.0, y0 = 1.0 }").unwrap(),
            Field::named("swirl").unwrap()
        );
        assert_eq!(
            parse("disturbance = \"current_v\"").unwrap(),
            Field::named("current_v").unwrap()
        );
        let list = "disturbance = [\"constant\", { kind = \"current_h\", c = -1, y0 = 0, w = 2 }]";
        assert_eq!(
            parse(list).unwrap(),
            Field::Sum(vec![
                Field::named("constant").unwrap(),
                Field::CurrentH {
                    c: -1.0,
                    y0: 0.0,
                    w: 2.0
                }
            ])
        );
    }

    #[test]
    fn a_whole_file_describes_one_field_or_a_sum() {
        let swirl: Field =
            toml::from_str("kind = \"swirl\"\nb = -1.0\nx0 = 0.0\ny0 = 2.5\n").unwrap();
        assert_eq!(
            swirl,
            Field::Swirl {
                b: -1.0,
                x0: 0.0,
                y0: 2.5
            }
        );
        let file = r#"
            kind = "sum"

            [[fields]]
            kind = "constant"
            a = 0.2
            alpha = 1.0

            [[fields]]
            kind = "zero"
        "#;
        let sum: Field = toml::from_str(file).unwrap();
        assert_eq!(
            sum,
            Field::Sum(vec![Field::Constant { a: 0.2, alpha: 1.0 }, Field::Zero])
        );
    }

    #[test]
    fn round_trips_through_toml() {
        let field = Field::Sum(vec![
            Field::named("swirl").unwrap(),
            Field::named("current_h").unwrap(),
            Field::Sum(vec![Field::Zero, Field::named("constant").unwrap()]),
        ]);
        let text = toml::to_string(&Config {
            disturbance: field.clone(),
        })
        .unwrap();
        assert_eq!(parse(&text).unwrap(), field, "{text}");
    }

    #[test]
    fn unknown_key_is_refused_by_name() {
        let err =
            parse("disturbance = { kind = \"swirl\", b = 0.5, x0 = 5.0, y0 = 1.0, z0 = 3.0 }")
                .unwrap_err();
        assert!(err.contains("unknown field `z0`"), "{err}");
        // The field without parameters too, alone and inside a sum.
        let err = parse("disturbance = { kind = \"zero\", strength = 5 }").unwrap_err();
        assert!(err.contains("unknown field `strength`"), "{err}");
        let err = parse(
            "disturbance = { kind = \"sum\", fields = [{ kind = \"zero\", b = 3 }, \"swirl\"] }",
        )
        .unwrap_err();
        assert!(err.contains("unknown field `b`"), "{err}");
        assert_eq!(
            parse("disturbance = { kind = \"zero\" }").unwrap(),
            Field::Zero
        );
        assert_eq!(
            toml::to_string(&Config {
                disturbance: Field::Zero
            })
            .unwrap(),
            "[disturbance]\nkind = \"zero\"\n"
        );
    }

    #[test]
    fn unknown_kind_and_missing_parameter_are_refused() {
        let err = parse("disturbance = { kind = \"tornado\", b = 1 }").unwrap_err();
        assert!(err.contains("unknown variant `tornado`"), "{err}");
        let err = parse("disturbance = { kind = \"current_v\", c = 1, x0 = 5 }").unwrap_err();
        assert!(err.contains("missing field `w`"), "{err}");
        let err = parse("disturbance = { b = 1 }").unwrap_err();
        assert!(err.contains("missing field `kind`"), "{err}");
        let err = parse("disturbance = \"whirlpool\"").unwrap_err();
        assert!(err.contains("unknown disturbance `whirlpool`"), "{err}");
    }

    #[test]
    fn bad_values_are_refused_naming_the_parameter() {
        let err =
            parse("disturbance = { kind = \"current_h\", c = 1, y0 = 5, w = 0 }").unwrap_err();
        assert!(
            err.contains("current_h: parameter `w` (breadth) must be non-zero"),
            "{err}"
        );
        let err = parse("disturbance = { kind = \"swirl\", b = nan, x0 = 5, y0 = 1 }").unwrap_err();
        assert!(
            err.contains("swirl: parameter `b` must be finite, got NaN"),
            "{err}"
        );
        let err =
            parse("disturbance = { kind = \"constant\", a = 0.1, alpha = -inf }").unwrap_err();
        assert!(
            err.contains("constant: parameter `alpha` must be finite"),
            "{err}"
        );
        // Inside a list, too.
        let err =
            parse("disturbance = [\"swirl\", { kind = \"current_v\", c = inf, x0 = 0, w = 1 }]")
                .unwrap_err();
        assert!(
            err.contains("current_v: parameter `c` must be finite"),
            "{err}"
        );
        // A wrong type is named as such.
        let err = parse("disturbance = { kind = \"swirl\", b = \"strong\", x0 = 5, y0 = 1 }")
            .unwrap_err();
        assert!(err.contains("invalid type"), "{err}");
    }

    #[test]
    fn a_sum_stronger_than_the_bound_is_refused_as_it_is_read() {
        // Two constants of 60: each within the bound, their sum not. As a
        // table of kind "sum" and as a list.
        #[derive(Debug, serde::Deserialize)]
        struct Holder {
            #[allow(dead_code)]
            disturbance: Field,
        }
        let term = "{ kind = \"constant\", a = 60.0, alpha = 0.0 }";
        for text in [
            format!("disturbance = {{ kind = \"sum\", fields = [{term}, {term}] }}\n"),
            format!("disturbance = [{term}, {term}]\n"),
        ] {
            let err = toml::from_str::<Holder>(&text).unwrap_err().to_string();
            assert!(err.contains("peak") && err.contains("120"), "{text}: {err}");
        }
        let within =
            format!("disturbance = [{term}, {{ kind = \"constant\", a = 40.0, alpha = 0.0 }}]\n");
        toml::from_str::<Holder>(&within).unwrap();
    }
}
