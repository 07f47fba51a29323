//! The fields themselves: their formulas, validation and the paper's named set.

use std::f64::consts::FRAC_PI_4;
use std::fmt;

/// The names of the four disturbances of the paper's experiments, in the order
/// of the rows of its Table 1 (swirl, vertical current, horizontal current,
/// constant field). Each is accepted by [`Field::named`].
pub const PAPER_DISTURBANCES: [&str; 4] = ["swirl", "current_v", "current_h", "constant"];

/// A disturbance field: the acceleration `(d_x, d_y)` that the water adds to the
/// vehicle at each position.
///
/// The formulas are the paper's eqs. (2)-(5), evaluated with the same order of
/// floating-point operations as the authors' code, so that trajectories agree
/// with theirs to the last bit wherever the maths library does.
#[derive(Debug, Clone, PartialEq)]
pub enum Field {
    /// No disturbance: `(0, 0)` everywhere.
    Zero,
    /// Eq. (2): `a · (cos α, sin α)` everywhere.
    Constant {
        /// Strength (its sign flips the direction).
        a: f64,
        /// Orientation in radians.
        alpha: f64,
    },
    /// Eq. (3): `b / r · (y − y0, −(x − x0))` with `r` the distance to the
    /// centre; defined as `(0, 0)` at the centre itself, where eq. (3) divides
    /// by zero. Its magnitude is `|b|` everywhere else.
    Swirl {
        /// Strength; positive turns clockwise.
        b: f64,
        /// Centre, x coordinate.
        x0: f64,
        /// Centre, y coordinate.
        y0: f64,
    },
    /// Eq. (4), a horizontal current: `(c · exp(−(y − y0)² / w²), 0)`.
    CurrentH {
        /// Strength on the axis; its sign gives the direction along x.
        c: f64,
        /// The y coordinate of the current's axis.
        y0: f64,
        /// Breadth (non-zero; only `|w|` matters).
        w: f64,
    },
    /// Eq. (5), a vertical current: `(0, c · exp(−(x − x0)² / w²))`.
    CurrentV {
        /// Strength on the axis; its sign gives the direction along y.
        c: f64,
        /// The x coordinate of the current's axis.
        x0: f64,
        /// Breadth (non-zero; only `|w|` matters).
        w: f64,
    },
    /// The sum of the listed fields (the empty sum is the zero field).
    Sum(Vec<Field>),
}

/// Why a field description or name was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldError {
    /// A parameter is NaN or infinite.
    NonFinite {
        /// The kind of field, as in its description (`"swirl"`, ...).
        kind: &'static str,
        /// The parameter's name.
        parameter: &'static str,
        /// The value given.
        value: f64,
    },
    /// A current was given zero breadth, which eq. (4)/(5) divides by.
    ZeroBreadth {
        /// `"current_h"` or `"current_v"`.
        kind: &'static str,
    },
    /// A parameter is finite but outside the physical range fields are
    /// defined over (see [`Field::validate`]).
    OutOfRange {
        /// The kind of field.
        kind: &'static str,
        /// The parameter's name.
        parameter: &'static str,
        /// The range it must lie in, in words.
        range: &'static str,
        /// The value given.
        value: f64,
    },
    /// [`Field::named`] was given a name it does not know.
    UnknownName(String),
}

/// The largest strength (`|a|`, `|b|`, `|c|`) a field may have: a hundred
/// times the vehicle's thrust, beyond which no question of this task makes
/// sense and trajectories leave the range of the numbers.
pub const MAX_STRENGTH: f64 = 100.0;
/// The largest coordinate of a centre or an axis, in metres.
pub const MAX_COORDINATE: f64 = 1.0e4;
/// The narrowest breadth of a current, in metres (narrower ones square to
/// zero and divide by it).
pub const MIN_BREADTH: f64 = 1.0e-3;
/// The broadest breadth of a current, in metres.
pub const MAX_BREADTH: f64 = 1.0e4;

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FieldError::NonFinite {
                kind,
                parameter,
                value,
            } => write!(
                f,
                "{kind}: parameter `{parameter}` must be finite, got {value}"
            ),
            FieldError::ZeroBreadth { kind } => {
                write!(f, "{kind}: parameter `w` (breadth) must be non-zero, got 0")
            }
            FieldError::OutOfRange {
                kind,
                parameter,
                range,
                value,
            } => write!(
                f,
                "{kind}: parameter `{parameter}` must be {range}, got {}",
                short_number(*value)
            ),
            FieldError::UnknownName(name) => write!(
                f,
                "unknown disturbance `{name}`: expected one of {}, zero",
                PAPER_DISTURBANCES.join(", ")
            ),
        }
    }
}

impl std::error::Error for FieldError {}

/// A number as a person reads it: `1e308` rather than its 309 digits.
pub fn short_number(value: f64) -> String {
    if value != 0.0 && !(1e-4..1e6).contains(&value.abs()) {
        format!("{value:e}")
    } else {
        value.to_string()
    }
}

impl Field {
    /// The field called `name`: one of the paper's four disturbances with its
    /// parameters from the paper's section 4.2 (see [`PAPER_DISTURBANCES`]), or
    /// `"zero"` (also `"none"`) for no disturbance.
    ///
    /// | name | field |
    /// |---|---|
    /// | `swirl` | swirl, `(b, x0, y0) = (0.5, 5, 1)` |
    /// | `current_v` | vertical current, `(c, x0, w) = (1, 5, 3)` |
    /// | `current_h` | horizontal current, `(c, y0, w) = (1, 5, 3)` |
    /// | `constant` | constant field, `(a, α) = (0.1, π/4)` |
    pub fn named(name: &str) -> Result<Field, FieldError> {
        Ok(match name {
            "swirl" => Field::Swirl {
                b: 0.5,
                x0: 5.0,
                y0: 1.0,
            },
            "current_v" => Field::CurrentV {
                c: 1.0,
                x0: 5.0,
                w: 3.0,
            },
            "current_h" => Field::CurrentH {
                c: 1.0,
                y0: 5.0,
                w: 3.0,
            },
            "constant" => Field::Constant {
                a: 0.1,
                alpha: FRAC_PI_4,
            },
            "zero" | "none" => Field::Zero,
            other => return Err(FieldError::UnknownName(other.to_owned())),
        })
    }

    /// The kind of the field as its description names it (`"swirl"`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            Field::Zero => "zero",
            Field::Constant { .. } => "constant",
            Field::Swirl { .. } => "swirl",
            Field::CurrentH { .. } => "current_h",
            Field::CurrentV { .. } => "current_v",
            Field::Sum(_) => "sum",
        }
    }

    /// An upper bound on `|self.at(x, y)|` over the whole plane, reached
    /// somewhere by a single field: `|a|`, `|b|` or `|c|`; for a sum, the sum
    /// of its terms' bounds.
    pub fn peak_magnitude(&self) -> f64 {
        match *self {
            Field::Zero => 0.0,
            Field::Constant { a, .. } => a.abs(),
            Field::Swirl { b, .. } => b.abs(),
            Field::CurrentH { c, .. } | Field::CurrentV { c, .. } => c.abs(),
            Field::Sum(ref fields) => fields.iter().map(Field::peak_magnitude).sum(),
        }
    }

    /// Checks, recursively through sums, that every parameter is finite and
    /// within the physical range fields are defined over: strengths up to
    /// [`MAX_STRENGTH`] in size (a sum's peak, its terms' strengths added,
    /// too), centres and axes within [`MAX_COORDINATE`]
    /// of the goal, breadths from [`MIN_BREADTH`] to [`MAX_BREADTH`] in size
    /// (zero is refused as such); any finite angle.
    pub fn validate(&self) -> Result<(), FieldError> {
        let kind = self.kind();
        let check = |parameter: &'static str, value: f64, bound: f64, range: &'static str| {
            if !value.is_finite() {
                Err(FieldError::NonFinite {
                    kind,
                    parameter,
                    value,
                })
            } else if value.abs() > bound {
                Err(FieldError::OutOfRange {
                    kind,
                    parameter,
                    range,
                    value,
                })
            } else {
                Ok(())
            }
        };
        let strength = |parameter, value| {
            check(
                parameter,
                value,
                MAX_STRENGTH,
                "at most 100 in size (the thrust is 1)",
            )
        };
        let coordinate = |parameter, value| {
            check(
                parameter,
                value,
                MAX_COORDINATE,
                "within 10000 m of the goal",
            )
        };
        match *self {
            Field::Zero => Ok(()),
            Field::Constant { a, alpha } => {
                strength("a", a)?;
                check("alpha", alpha, f64::INFINITY, "finite")
            }
            Field::Swirl { b, x0, y0 } => {
                strength("b", b)?;
                coordinate("x0", x0)?;
                coordinate("y0", y0)
            }
            Field::CurrentH { c, y0: axis, w } | Field::CurrentV { c, x0: axis, w } => {
                strength("c", c)?;
                coordinate(if kind == "current_h" { "y0" } else { "x0" }, axis)?;
                check("w", w, MAX_BREADTH, "at most 10000 m in size")?;
                if w == 0.0 {
                    Err(FieldError::ZeroBreadth { kind })
                } else if w.abs() < MIN_BREADTH {
                    Err(FieldError::OutOfRange {
                        kind,
                        parameter: "w",
                        range: "at least 0.001 m in size",
                        value: w,
                    })
                } else {
                    Ok(())
                }
            }
            Field::Sum(ref fields) => {
                fields.iter().try_for_each(Field::validate)?;
                // The bound on one field's strength holds for the sum's
                // peak too (three constants of 100 are not one of 300).
                let peak = self.peak_magnitude();
                if peak > MAX_STRENGTH {
                    return Err(FieldError::OutOfRange {
                        kind,
                        parameter: "peak",
                        range: "at most 100, the terms' strengths added (the thrust is 1)",
                        value: peak,
                    });
                }
                Ok(())
            }
        }
    }

    /// The disturbance `[d_x, d_y]` at position `(x, y)`.
    ///
    /// For a valid field (see [`Field::validate`]) and finite `(x, y)` the
    /// result is finite.
    #[inline]
    pub fn at(&self, x: f64, y: f64) -> [f64; 2] {
        match *self {
            Field::Zero => [0.0, 0.0],
            Field::Constant { a, alpha } => [a * alpha.cos(), a * alpha.sin()],
            Field::Swirl { b, x0, y0 } => swirl(b, x0, y0, x, y),
            Field::CurrentH { c, y0, w } => [gaussian_current(c, y - y0, w), 0.0],
            Field::CurrentV { c, x0, w } => [0.0, gaussian_current(c, x - x0, w)],
            Field::Sum(ref fields) => fields.iter().fold([0.0, 0.0], |[sx, sy], field| {
                let [dx, dy] = field.at(x, y);
                [sx + dx, sy + dy]
            }),
        }
    }

    /// Evaluates the field at many positions at once: `dx[i], dy[i]` receive
    /// the disturbance at `(x[i], y[i])`.
    ///
    /// The result is bit-identical to calling [`Field::at`] on each point; the
    /// kind of field is matched once per call rather than once per point, so
    /// that the loop over points can be vectorised.
    ///
    /// # Panics
    /// If the four slices do not have the same length.
    #[inline(always)]
    pub fn eval_batch(&self, x: &[f64], y: &[f64], dx: &mut [f64], dy: &mut [f64]) {
        let n = x.len();
        assert!(
            y.len() == n && dx.len() == n && dy.len() == n,
            "Field::eval_batch: slices must have one length, got x {}, y {}, dx {}, dy {}",
            n,
            y.len(),
            dx.len(),
            dy.len()
        );
        self.store_batch(x, y, dx, dy, Store::Overwrite);
    }

    /// Writes (or adds) the field at each `(x[i], y[i])` into `(dx[i], dy[i])`.
    ///
    /// A single field overwrites and a sum adds its terms into zeros, exactly
    /// as [`Field::at`] does, so that even the sign of a zero agrees with it.
    #[inline(always)]
    fn store_batch(&self, x: &[f64], y: &[f64], dx: &mut [f64], dy: &mut [f64], store: Store) {
        match *self {
            Field::Zero => {
                store.fill(dx, 0.0);
                store.fill(dy, 0.0);
            }
            Field::Constant { .. } => {
                let [cx, cy] = self.at(0.0, 0.0);
                store.fill(dx, cx);
                store.fill(dy, cy);
            }
            Field::Swirl { b, x0, y0 } => match store {
                Store::Overwrite => swirl_batch(b, x0, y0, x, y, dx, dy, |_, v| v),
                Store::Add => swirl_batch(b, x0, y0, x, y, dx, dy, |old, v| old + v),
            },
            Field::CurrentH { c, y0, w } => {
                for (d, &yi) in dx.iter_mut().zip(y) {
                    store.apply(d, gaussian_current(c, yi - y0, w));
                }
                store.fill(dy, 0.0);
            }
            Field::CurrentV { c, x0, w } => {
                for (d, &xi) in dy.iter_mut().zip(x) {
                    store.apply(d, gaussian_current(c, xi - x0, w));
                }
                store.fill(dx, 0.0);
            }
            Field::Sum(ref fields) => Field::store_sum(fields, x, y, dx, dy, store),
        }
    }

    /// [`Field::store_batch`] of a sum: its terms added into zeros. Apart, so
    /// that `store_batch` is not recursive and inlines into its caller.
    #[inline(never)]
    fn store_sum(
        fields: &[Field],
        x: &[f64],
        y: &[f64],
        dx: &mut [f64],
        dy: &mut [f64],
        store: Store,
    ) {
        store.fill(dx, 0.0);
        store.fill(dy, 0.0);
        for field in fields {
            field.store_batch(x, y, dx, dy, Store::Add);
        }
    }
}

/// Whether [`Field::store_batch`] overwrites its output or adds into it.
#[derive(Clone, Copy)]
enum Store {
    Overwrite,
    Add,
}

impl Store {
    #[inline]
    fn apply(self, slot: &mut f64, value: f64) {
        match self {
            Store::Overwrite => *slot = value,
            Store::Add => *slot += value,
        }
    }

    fn fill(self, slots: &mut [f64], value: f64) {
        slots.iter_mut().for_each(|slot| self.apply(slot, value));
    }
}

/// 2^600: brings any non-zero subnormal or tiny offset into the normal range
/// with room to square it.
const TINY_RESCALE: f64 = 4.149515568880993e180;

/// Eq. (3), in the authors' order of operations, and zero at the centre.
#[inline]
fn swirl(b: f64, x0: f64, y0: f64, x: f64, y: f64) -> [f64; 2] {
    let mut ex = x - x0;
    let mut ey = y - y0;
    let mut r_squared = ex * ex + ey * ey;
    if r_squared < f64::MIN_POSITIVE {
        if ex == 0.0 && ey == 0.0 {
            // The limit does not exist at the centre; zero is the symmetric
            // choice and keeps every trajectory finite.
            return [0.0, 0.0];
        }
        // Within about 1e-154 of the centre the squares underflow: scale the
        // offset by a power of two (exact) so the magnitude stays |b|.
        ex *= TINY_RESCALE;
        ey *= TINY_RESCALE;
        r_squared = ex * ex + ey * ey;
    }
    let r = r_squared.sqrt();
    [b * ey / r, -b * ex / r]
}

/// [`swirl`] at every `(x[i], y[i])`, stored into `(dx[i], dy[i])` as
/// `store(old, value)`, bit for bit, in loops the compiler can vectorise: a
/// first pass looks for points within about 1e-154 of the centre (where the
/// common path would give NaN), and only if there is one do all points go
/// through [`swirl`] one by one.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn swirl_batch(
    b: f64,
    x0: f64,
    y0: f64,
    x: &[f64],
    y: &[f64],
    dx: &mut [f64],
    dy: &mut [f64],
    store: impl Fn(f64, f64) -> f64,
) {
    let n = x.len();
    let (y, dx, dy) = (&y[..n], &mut dx[..n], &mut dy[..n]);
    let offset = |i: usize| (x[i] - x0, y[i] - y0);
    let tiny = (0..n)
        .map(|i| {
            let (ex, ey) = offset(i);
            usize::from(ex * ex + ey * ey < f64::MIN_POSITIVE)
        })
        .sum::<usize>();
    if tiny > 0 {
        for i in 0..n {
            let [sx, sy] = swirl(b, x0, y0, x[i], y[i]);
            dx[i] = store(dx[i], sx);
            dy[i] = store(dy[i], sy);
        }
        return;
    }
    for i in 0..n {
        let (ex, ey) = offset(i);
        let r = (ex * ex + ey * ey).sqrt();
        dx[i] = store(dx[i], b * ey / r);
        dy[i] = store(dy[i], -b * ex / r);
    }
}

/// Eqs. (4)/(5): `c · exp(−e² / w²)` for the offset `e` from the axis.
#[inline]
fn gaussian_current(c: f64, offset: f64, w: f64) -> f64 {
    c * (-(offset * offset) / (w * w)).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_fields_have_the_papers_parameters() {
        assert_eq!(
            Field::named("current_v").unwrap(),
            Field::CurrentV {
                c: 1.0,
                x0: 5.0,
                w: 3.0
            }
        );
        assert_eq!(
            Field::named("constant").unwrap(),
            Field::Constant {
                a: 0.1,
                alpha: std::f64::consts::FRAC_PI_4
            }
        );
        assert_eq!(Field::named("none").unwrap(), Field::Zero);
        for name in PAPER_DISTURBANCES {
            let field = Field::named(name).unwrap();
            assert_eq!(field.kind(), name);
            field.validate().unwrap();
        }
    }

    #[test]
    fn unknown_name_lists_the_known_ones() {
        let err = Field::named("vortex").unwrap_err();
        assert_eq!(err, FieldError::UnknownName("vortex".into()));
        let message = err.to_string();
        assert!(
            message.contains("`vortex`") && message.contains("current_h"),
            "{message}"
        );
    }

    #[test]
    fn hand_computed_values() {
        // Constant: 0.1 (cos π/4, sin π/4) = (0.0707.., 0.0707..).
        let [cx, cy] = Field::named("constant").unwrap().at(3.0, -7.0);
        assert!((cx - 0.1 / 2f64.sqrt()).abs() < 1e-16 && (cy - cx).abs() < 1e-16);

        // Swirl (0.5, 5, 1) at (8, 5): offset (3, 4), r = 5,
        // d = 0.5/5 (4, -3) = (0.4, -0.3).
        let [sx, sy] = Field::named("swirl").unwrap().at(8.0, 5.0);
        assert!((sx - 0.4).abs() < 1e-15 && (sy + 0.3).abs() < 1e-15);

        // Horizontal current (1, 5, 3) at y = 8: exp(-9/9) = 1/e, and none in y.
        let [hx, hy] = Field::named("current_h").unwrap().at(-2.0, 8.0);
        assert!((hx - (-1f64).exp()).abs() < 1e-16 && hy == 0.0);
        // On its axis the current is exactly c.
        assert_eq!(
            Field::named("current_h").unwrap().at(123.0, 5.0),
            [1.0, 0.0]
        );

        // Vertical current (1, 5, 3) at x = 2: exp(-9/9) = 1/e, in y only.
        let [vx, vy] = Field::named("current_v").unwrap().at(2.0, 40.0);
        assert!(vx == 0.0 && (vy - (-1f64).exp()).abs() < 1e-16);
    }

    #[test]
    fn swirl_centre_is_zero_and_magnitude_is_b_elsewhere() {
        let swirl = Field::Swirl {
            b: -2.0,
            x0: 0.0,
            y0: -0.5,
        };
        assert_eq!(swirl.at(0.0, -0.5), [0.0, 0.0]);
        let points = [
            (1e-300, -0.5),
            (-5e-324, -0.5),
            (1.5, 0.0),
            (-40.0, 13.0),
            (0.0, -0.5 + 1e-9),
        ];
        for (x, y) in points {
            let [dx, dy] = swirl.at(x, y);
            let magnitude = (dx * dx + dy * dy).sqrt();
            assert!(
                (magnitude - 2.0).abs() < 1e-15,
                "|d| = {magnitude} at ({x}, {y})"
            );
        }
    }

    #[test]
    fn sum_adds_and_empty_sum_is_zero() {
        let swirl = Field::named("swirl").unwrap();
        let current = Field::named("current_h").unwrap();
        let sum = Field::Sum(vec![swirl.clone(), current.clone()]);
        let (x, y) = (2.0, 3.0);
        let [a, b] = swirl.at(x, y);
        let [c, d] = current.at(x, y);
        assert_eq!(sum.at(x, y), [a + c, b + d]);
        assert_eq!(Field::Sum(vec![]).at(x, y), [0.0, 0.0]);
    }

    #[test]
    fn batch_matches_pointwise_bit_for_bit() {
        let fields = [
            Field::Zero,
            Field::named("swirl").unwrap(),
            Field::named("current_v").unwrap(),
            Field::named("current_h").unwrap(),
            Field::named("constant").unwrap(),
            Field::Sum(vec![
                Field::named("swirl").unwrap(),
                Field::named("constant").unwrap(),
                Field::Sum(vec![Field::named("current_v").unwrap()]),
            ]),
        ];
        let x: Vec<f64> = (0..50).map(|i| -12.0 + 0.5 * i as f64).collect();
        let y: Vec<f64> = (0..50).map(|i| 9.0 - 0.37 * i as f64).collect();
        let (mut dx, mut dy) = (vec![f64::NAN; 50], vec![f64::NAN; 50]);
        for field in &fields {
            field.eval_batch(&x, &y, &mut dx, &mut dy);
            for i in 0..50 {
                let [ex, ey] = field.at(x[i], y[i]);
                assert_eq!(dx[i].to_bits(), ex.to_bits(), "{field:?} dx at {i}");
                assert_eq!(dy[i].to_bits(), ey.to_bits(), "{field:?} dy at {i}");
            }
        }
    }

    #[test]
    fn huge_or_tiny_parameters_are_refused_by_name() {
        let err = Field::Swirl {
            b: 1e308,
            x0: 0.0,
            y0: 0.0,
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "swirl: parameter `b` must be at most 100 in size (the thrust is 1), got 1e308"
        );
        let err = Field::Constant {
            a: -1e200,
            alpha: 0.0,
        }
        .validate()
        .unwrap_err();
        assert!(
            matches!(err, FieldError::OutOfRange { parameter: "a", .. }),
            "{err}"
        );
        let err = Field::CurrentV {
            c: 1.0,
            x0: 2e4,
            w: 1.0,
        }
        .validate()
        .unwrap_err();
        assert!(
            err.to_string().contains("`x0` must be within 10000 m"),
            "{err}"
        );
        let err = Field::CurrentH {
            c: 1.0,
            y0: 0.0,
            w: 1e-300,
        }
        .validate()
        .unwrap_err();
        assert!(
            err.to_string()
                .contains("`w` must be at least 0.001 m in size"),
            "{err}"
        );
        // A sum's peak is bounded as one field's strength is.
        let three = Field::Sum(vec![
            Field::Constant {
                a: 100.0,
                alpha: 0.0,
            };
            3
        ]);
        assert_eq!(
            three.validate().unwrap_err().to_string(),
            "sum: parameter `peak` must be at most 100, the terms' strengths added (the thrust is 1), got 300"
        );
        // At the limits, fields stay finite wherever the vehicle can go.
        let strong = Field::Sum(vec![
            Field::Swirl {
                b: 60.0,
                x0: 1e4,
                y0: -1e4,
            },
            Field::CurrentH {
                c: -40.0,
                y0: 3.0,
                w: 1e-3,
            },
        ]);
        strong.validate().unwrap();
        for (x, y) in [(0.0, 3.0), (1e4, -1e4), (1e6, 1e6)] {
            assert!(strong.at(x, y).iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn validation_names_the_parameter() {
        let err = Field::Swirl {
            b: f64::NAN,
            x0: 0.0,
            y0: 0.0,
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "swirl: parameter `b` must be finite, got NaN"
        );

        let err = Field::CurrentV {
            c: 1.0,
            x0: f64::INFINITY,
            w: 1.0,
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "current_v: parameter `x0` must be finite, got inf"
        );

        let err = Field::Sum(vec![
            Field::Zero,
            Field::CurrentH {
                c: 1.0,
                y0: 0.0,
                w: 0.0,
            },
        ])
        .validate()
        .unwrap_err();
        assert_eq!(err, FieldError::ZeroBreadth { kind: "current_h" });
    }
}
