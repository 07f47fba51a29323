//! The disturbance fields of the underwater navigation paper and their sums.
//!
//! A [`Field`] maps a position `(x, y)` to the acceleration `(d_x, d_y)` that the
//! water adds to the vehicle in eq. (1) of the paper. The four fields of the
//! paper (eqs. 2-5) are here, plus the zero field and the sum of any list of
//! fields, since real currents are mixtures:
//!
//! | variant | paper | parameters |
//! |---|---|---|
//! | [`Field::Constant`] | eq. (2) | strength `a`, orientation `alpha` |
//! | [`Field::Swirl`] | eq. (3) | strength `b`, centre `(x0, y0)` |
//! | [`Field::CurrentH`] | eq. (4) | strength `c`, axis `y0`, breadth `w` |
//! | [`Field::CurrentV`] | eq. (5) | strength `c`, axis `x0`, breadth `w` |
//!
//! The four disturbances of the paper's experiments are available by name
//! ([`Field::named`], [`PAPER_DISTURBANCES`]).
//!
//! A field has a serde description that configs and checkpoints can name. It is
//! either a name (`"swirl"`), a table with a `kind` key, or a list of fields
//! (their sum). Unknown keys are refused, and so are non-finite parameters and a
//! current of zero breadth, with an error that names the field and parameter.
//!
//! With the feature `toml`, `resolve_disturbance` reads what a user names on
//! a command line (a field's name or the path of a TOML file describing one)
//! into a `NamedField`, and `toml_error` writes a TOML error on one line, at
//! the key it names. `read_input` reads any input file whole, refusing
//! devices, pipes and files over `MAX_INPUT_BYTES`; the tools read every file
//! they take through it.
//!
//! ```
//! use disturbances::Field;
//!
//! // The paper's swirl, by name and by description.
//! let by_name = Field::named("swirl").unwrap();
//! let by_description = Field::Swirl { b: 0.5, x0: 5.0, y0: 1.0 };
//! assert_eq!(by_name, by_description);
//!
//! // At (5, 2), one metre above the centre, the swirl pushes along +x with strength b.
//! assert_eq!(by_name.at(5.0, 2.0), [0.5, 0.0]);
//!
//! // The swirl is defined as zero at its centre (eq. 3 divides by zero there).
//! assert_eq!(by_name.at(5.0, 1.0), [0.0, 0.0]);
//!
//! // A mixture: a weak constant drift plus the swirl.
//! let mixture = Field::Sum(vec![by_name, Field::Constant { a: 0.1, alpha: 0.0 }]);
//! let [dx, dy] = mixture.at(5.0, 2.0);
//! assert!((dx - 0.6).abs() < 1e-15 && dy == 0.0);
//! ```

mod field;
#[cfg(feature = "toml")]
mod files;
mod input;
mod serde_repr;
#[cfg(test)]
#[path = "../../test_support/temp_dir.rs"]
mod temp_dir;

pub use field::{
    Field, FieldError, MAX_BREADTH, MAX_COORDINATE, MAX_STRENGTH, MIN_BREADTH, PAPER_DISTURBANCES,
    short_number,
};
#[cfg(feature = "toml")]
pub use files::{NamedField, resolve_disturbance, toml_error};
pub use input::{MAX_INPUT_BYTES, read_input, read_input_text};
