//! Families of fields wider than the paper's four, and a seeded sampler over
//! them: the source of held-out suites (and of training distributions that
//! must not overlap them).

use std::f64::consts::PI;

use disturbances::{
    Field, MAX_BREADTH, MAX_COORDINATE, MAX_STRENGTH, MIN_BREADTH, short_number as short,
};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// A family of fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FieldFamily {
    /// A swirl of either sign (eq. 3) centred anywhere in the arena.
    Swirl,
    /// A horizontal current of either sign (eq. 4) on any axis, of any breadth.
    CurrentH,
    /// A vertical current of either sign (eq. 5) on any axis, of any breadth.
    CurrentV,
    /// A constant field (eq. 2) in any direction.
    Constant,
    /// The sum of two fields of the four families above (repeats allowed),
    /// whose peak magnitudes add up to at most the family's magnitude.
    Sum,
}

impl FieldFamily {
    /// Every family, in the order a suite lists them.
    pub const ALL: [FieldFamily; 5] = [
        FieldFamily::Swirl,
        FieldFamily::CurrentH,
        FieldFamily::CurrentV,
        FieldFamily::Constant,
        FieldFamily::Sum,
    ];

    /// The four families a sum draws its terms from.
    pub const SINGLE: [FieldFamily; 4] = [
        FieldFamily::Swirl,
        FieldFamily::CurrentH,
        FieldFamily::CurrentV,
        FieldFamily::Constant,
    ];

    /// The family's name, as a field's `kind` names it.
    pub fn name(self) -> &'static str {
        match self {
            FieldFamily::Swirl => "swirl",
            FieldFamily::CurrentH => "current_h",
            FieldFamily::CurrentV => "current_v",
            FieldFamily::Constant => "constant",
            FieldFamily::Sum => "sum",
        }
    }

    /// The family of `field`, if it belongs to one (a sum of more than two
    /// terms, or the zero field, does not).
    pub fn of(field: &Field) -> Option<FieldFamily> {
        match field {
            Field::Zero => None,
            Field::Swirl { .. } => Some(FieldFamily::Swirl),
            Field::CurrentH { .. } => Some(FieldFamily::CurrentH),
            Field::CurrentV { .. } => Some(FieldFamily::CurrentV),
            Field::Constant { .. } => Some(FieldFamily::Constant),
            Field::Sum(terms) => (terms.len() == 2
                && terms
                    .iter()
                    .all(|t| FieldFamily::of(t).is_some_and(|f| f != FieldFamily::Sum)))
            .then_some(FieldFamily::Sum),
        }
    }
}

/// The ranges fields are drawn from. The defaults describe the held-out
/// suite: magnitudes (the swirl's `|b|`, a current's `|c|` on its axis, the
/// constant's `a`, a sum's total) uniform in `[0.1, 1]`, up to the vehicle's
/// thrust; centres and axes uniform over the start box `[−10, 10]`; breadths
/// uniform in `[1, 6]` (the paper's are 3); directions uniform; signs even.
///
/// Every parameter is rounded down to a multiple of `1/1000` as it is drawn,
/// so that a suite file lists short numbers and a magnitude never exceeds
/// its range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FieldFamilies {
    /// The range of a field's peak magnitude (for a sum, of the sum of its
    /// terms' peaks).
    #[serde(deserialize_with = "low_high")]
    pub magnitude: [f64; 2],
    /// Centres and axes are drawn in `[−arena, arena]`.
    pub arena: f64,
    /// The range of a current's breadth `w`.
    #[serde(deserialize_with = "low_high")]
    pub breadth: [f64; 2],
    /// The range of the share of a sum's magnitude its first term takes.
    #[serde(deserialize_with = "low_high")]
    pub sum_share: [f64; 2],
}

/// A `[low, high]` range read from exactly two numbers: TOML's reader hands
/// a fixed-size array the first two of a longer list and drops the rest
/// without a word.
fn low_high<'de, D: serde::Deserializer<'de>>(deserializer: D) -> Result<[f64; 2], D::Error> {
    let values = Vec::<f64>::deserialize(deserializer)?;
    <[f64; 2]>::try_from(values.as_slice())
        .map_err(|_| serde::de::Error::invalid_length(values.len(), &"two numbers, [low, high]"))
}

impl Default for FieldFamilies {
    fn default() -> FieldFamilies {
        FieldFamilies {
            magnitude: [0.1, 1.0],
            arena: 10.0,
            breadth: [1.0, 6.0],
            sum_share: [0.25, 0.75],
        }
    }
}

/// `x` rounded down to a multiple of 1/1000 (exactly `k / 1000` for an
/// integer `k`, so that it prints short).
fn milli(x: f64) -> f64 {
    (x * 1000.0).floor() / 1000.0
}

impl FieldFamilies {
    /// Checks that every range is finite, ordered and sensible.
    pub fn validate(&self) -> Result<(), String> {
        // The bounds of a single field's parameters (`Field::validate`), so
        // that every field the families draw is one a config could name.
        let range = |name: &str, [low, high]: [f64; 2], min: f64, max: f64| {
            if low.is_finite() && high.is_finite() && min <= low && low <= high && high <= max {
                Ok(())
            } else {
                Err(format!(
                    "field families: `{name}` must be [low, high] with {min} ≤ low ≤ high ≤ {max}, got [{}, {}]",
                    short(low),
                    short(high)
                ))
            }
        };
        range("magnitude", self.magnitude, 0.0, MAX_STRENGTH)?;
        range("breadth", self.breadth, MIN_BREADTH, MAX_BREADTH)?;
        range("sum_share", self.sum_share, 0.0, 1.0)?;
        if !(self.arena.is_finite() && (0.0..=MAX_COORDINATE).contains(&self.arena)) {
            return Err(format!(
                "field families: `arena` must be from 0 to {MAX_COORDINATE} m, got {}",
                short(self.arena)
            ));
        }
        Ok(())
    }

    /// A field of `family` drawn from `rng`, its magnitude drawn from the
    /// magnitude range.
    pub fn sample<R: Rng + ?Sized>(&self, family: FieldFamily, rng: &mut R) -> Field {
        let magnitude = milli(uniform(rng, self.magnitude));
        self.sample_with_magnitude(family, magnitude, rng)
    }

    /// A field of a family drawn uniformly from [`FieldFamily::ALL`].
    pub fn sample_any<R: Rng + ?Sized>(&self, rng: &mut R) -> Field {
        let family = FieldFamily::ALL[rng.random_range(0..FieldFamily::ALL.len())];
        self.sample(family, rng)
    }

    /// A field of `family` whose peak magnitude is `magnitude`.
    fn sample_with_magnitude<R: Rng + ?Sized>(
        &self,
        family: FieldFamily,
        magnitude: f64,
        rng: &mut R,
    ) -> Field {
        let sign = if rng.random::<f64>() < 0.5 { -1.0 } else { 1.0 };
        let signed = sign * magnitude;
        let arena = [-self.arena, self.arena];
        match family {
            FieldFamily::Swirl => Field::Swirl {
                b: signed,
                x0: milli(uniform(rng, arena)),
                y0: milli(uniform(rng, arena)),
            },
            FieldFamily::CurrentH => Field::CurrentH {
                c: signed,
                y0: milli(uniform(rng, arena)),
                w: milli(uniform(rng, self.breadth)),
            },
            FieldFamily::CurrentV => Field::CurrentV {
                c: signed,
                x0: milli(uniform(rng, arena)),
                w: milli(uniform(rng, self.breadth)),
            },
            FieldFamily::Constant => Field::Constant {
                a: magnitude,
                alpha: milli(uniform(rng, [-PI, PI])),
            },
            FieldFamily::Sum => {
                let share = uniform(rng, self.sum_share);
                let first = milli(share * magnitude);
                // Rounded down, the two never add up to more than the total.
                let second = milli(magnitude - first);
                let mut term = |m: f64| {
                    let family = FieldFamily::SINGLE[rng.random_range(0..4)];
                    self.sample_with_magnitude(family, m, rng)
                };
                let a = term(first);
                let b = term(second);
                Field::Sum(vec![a, b])
            }
        }
    }
}

/// `u · (high − low) + low` with `u` uniform in `[0, 1)`.
fn uniform<R: Rng + ?Sized>(rng: &mut R, [low, high]: [f64; 2]) -> f64 {
    rng.random::<f64>() * (high - low) + low
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn draws_stay_in_their_ranges_and_are_valid() {
        let families = FieldFamilies::default();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..500 {
            for family in FieldFamily::ALL {
                let field = families.sample(family, &mut rng);
                field.validate().unwrap();
                assert_eq!(FieldFamily::of(&field), Some(family), "{field:?}");
                let peak = field.peak_magnitude();
                assert!(peak <= 1.0, "{field:?}");
                if family != FieldFamily::Sum {
                    assert!(peak >= 0.1, "{field:?}");
                }
                let in_arena = |v: f64| v.abs() <= 10.0;
                let in_breadth = |w: f64| (1.0..=6.0).contains(&w);
                let check = |f: &Field| match *f {
                    Field::Swirl { x0, y0, .. } => assert!(in_arena(x0) && in_arena(y0)),
                    Field::CurrentH { y0: axis, w, .. } | Field::CurrentV { x0: axis, w, .. } => {
                        assert!(in_arena(axis) && in_breadth(w))
                    }
                    Field::Constant { alpha, .. } => assert!(alpha.abs() <= PI),
                    _ => {}
                };
                match &field {
                    Field::Sum(terms) => terms.iter().for_each(check),
                    other => check(other),
                }
            }
        }
    }

    #[test]
    fn both_signs_appear() {
        let families = FieldFamilies::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let signs: Vec<bool> = (0..64)
            .map(|_| match families.sample(FieldFamily::Swirl, &mut rng) {
                Field::Swirl { b, .. } => b > 0.0,
                _ => unreachable!(),
            })
            .collect();
        assert!(signs.contains(&true) && signs.contains(&false));
    }

    #[test]
    fn the_same_seed_draws_the_same_fields() {
        let families = FieldFamilies::default();
        let draw = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..20)
                .map(|_| families.sample_any(&mut rng))
                .collect::<Vec<_>>()
        };
        assert_eq!(draw(5), draw(5));
        assert_ne!(draw(5), draw(6));
    }

    #[test]
    fn a_range_of_other_than_two_numbers_is_refused_when_read() {
        let read = |text: &str| toml::from_str::<FieldFamilies>(text);
        let read_back = read("magnitude = [0.2, 0.9]\nbreadth = [2.0, 3.0]").unwrap();
        assert_eq!(
            (read_back.magnitude, read_back.breadth),
            ([0.2, 0.9], [2.0, 3.0])
        );
        assert_eq!(read("").unwrap(), FieldFamilies::default());
        for text in [
            "magnitude = [0.1, 1.0, 500.0]",
            "breadth = [1.0, 6.0, -5.0]",
            "sum_share = [0.25]",
        ] {
            let err = read(text).unwrap_err().to_string();
            assert!(err.contains("two numbers, [low, high]"), "{text}: {err}");
        }
        // Written and read back, the same.
        let families = FieldFamilies::default();
        let text = toml::to_string(&families).unwrap();
        assert_eq!(read(&text).unwrap(), families);
    }

    #[test]
    fn bad_ranges_are_refused_by_name() {
        let bad = FieldFamilies {
            breadth: [0.0, 2.0],
            ..FieldFamilies::default()
        };
        assert!(bad.validate().unwrap_err().contains("`breadth`"));
        let bad = FieldFamilies {
            magnitude: [1.0, 0.5],
            ..FieldFamilies::default()
        };
        assert!(bad.validate().unwrap_err().contains("`magnitude`"));
        // Families that would draw fields no config could name: too strong,
        // too broad, too far (a training run under them diverged).
        for (bad, key) in [
            (
                FieldFamilies {
                    magnitude: [1.0, 1e60],
                    ..FieldFamilies::default()
                },
                "`magnitude` must be [low, high] with 0 ≤ low ≤ high ≤ 100, got [1, 1e60]",
            ),
            (
                FieldFamilies {
                    breadth: [1.0, 2e4],
                    ..FieldFamilies::default()
                },
                "`breadth`",
            ),
            (
                FieldFamilies {
                    arena: 1e308,
                    ..FieldFamilies::default()
                },
                "`arena` must be from 0 to 10000 m, got 1e308",
            ),
        ] {
            let err = bad.validate().unwrap_err();
            assert!(err.contains(key), "{err}");
        }
        // The widest families allowed draw only valid fields.
        let widest = FieldFamilies {
            magnitude: [0.0, MAX_STRENGTH],
            breadth: [MIN_BREADTH, MAX_BREADTH],
            arena: MAX_COORDINATE,
            ..FieldFamilies::default()
        };
        widest.validate().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..2000 {
            let field = widest.sample_any(&mut rng);
            field
                .validate()
                .unwrap_or_else(|e| panic!("{field:?}: {e}"));
        }
        FieldFamilies::default().validate().unwrap();
    }
}
