//! Python values as TOML values, so that the Rust side's own serde
//! descriptions (and their validation and messages) read Python dicts,
//! lists and scalars exactly as they read a TOML file.

use pyo3::IntoPyObjectExt;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// Converts `value` (found at `path`, for messages) to a TOML value: `bool`,
/// `int`, `float`, `str`, lists and tuples, and dicts with string keys;
/// NumPy's bools as bools, other numbers (NumPy scalars) by `__index__` or
/// `__float__`.
///
/// # Errors
/// `TypeError` naming `path` for `None` (TOML has no null), a non-string key,
/// an integer beyond 64 bits, or any other type; `ValueError` for lists and
/// dicts nested more than [`MAX_DEPTH`] deep.
pub fn to_toml(value: &Bound<'_, PyAny>, path: &str) -> PyResult<toml::Value> {
    nested_to_toml(value, path, 0)
}

/// The Python value of a TOML value, the reverse of [`to_toml`]: tables as
/// dicts, arrays as lists, and `bool`, `int`, `float` and `str`; a date or
/// time (which no config holds) as its TOML text.
pub fn from_toml<'py>(py: Python<'py>, value: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    match value {
        toml::Value::Boolean(flag) => flag.into_bound_py_any(py),
        toml::Value::Integer(integer) => integer.into_bound_py_any(py),
        toml::Value::Float(number) => number.into_bound_py_any(py),
        toml::Value::String(text) => text.into_bound_py_any(py),
        toml::Value::Datetime(time) => time.to_string().into_bound_py_any(py),
        toml::Value::Array(items) => {
            let items = items
                .iter()
                .map(|item| from_toml(py, item))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_bound_py_any(py)
        }
        toml::Value::Table(table) => {
            let dict = PyDict::new(py);
            for (key, item) in table {
                dict.set_item(key, from_toml(py, item)?)?;
            }
            dict.into_bound_py_any(py)
        }
    }
}

/// `value` as a non-negative whole number that fits a `u64`, or
/// `ValueError` naming `what` (`TypeError` for what is no integer: a bool,
/// a float, a string), where PyO3 alone raises `OverflowError` for `-1`
/// and takes `True` for 1. NumPy integers count, by `__index__`.
pub fn whole_number(value: &Bound<'_, PyAny>, what: &str) -> PyResult<u64> {
    // Python's bool has `__index__`; NumPy's has none.
    let index = if value.is_instance_of::<PyBool>() {
        None
    } else {
        value.call_method0("__index__").ok()
    };
    let Some(index) = index else {
        return Err(PyTypeError::new_err(format!(
            "{what} must be a non-negative integer, got {}",
            value
                .repr()
                .map_or_else(|_| "a value".into(), |r| r.to_string())
        )));
    };
    index.extract::<u64>().map_err(|_| {
        PyValueError::new_err(format!(
            "{what} must be an integer in [0, 2**64), got {}",
            index
                .repr()
                .map_or_else(|_| "a value".into(), |r| r.to_string())
        ))
    })
}

/// The deepest nesting of lists and dicts [`to_toml`] reads: far beyond
/// any field or config (a sum of sums of ... fields), and short of what
/// would exhaust the stack.
pub const MAX_DEPTH: usize = 100;

/// Refuses a value found at `path` nested `depth` lists or dicts deep,
/// beyond [`MAX_DEPTH`] (here, and for a sum's terms read apart).
pub fn check_depth(path: &str, depth: usize) -> PyResult<()> {
    if depth > MAX_DEPTH {
        return Err(PyValueError::new_err(format!(
            "{path}: nested more than {MAX_DEPTH} lists or dicts deep"
        )));
    }
    Ok(())
}

/// [`to_toml`] of a value `depth` lists or dicts deep.
fn nested_to_toml(value: &Bound<'_, PyAny>, path: &str, depth: usize) -> PyResult<toml::Value> {
    check_depth(path, depth)?;
    // `bool` first: it is a subclass of `int`.
    if let Ok(flag) = value.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(flag.is_true()));
    }
    if value.is_instance_of::<PyInt>() {
        return value
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| PyTypeError::new_err(format!("{path}: {value} does not fit in 64 bits")));
    }
    if let Ok(number) = value.cast::<PyFloat>() {
        return Ok(toml::Value::Float(number.value()));
    }
    if let Ok(text) = value.cast::<PyString>() {
        return Ok(toml::Value::String(text.to_str()?.to_owned()));
    }
    if let Ok(dict) = value.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (key, item) in dict.iter() {
            let Ok(key) = key.cast::<PyString>() else {
                return Err(PyTypeError::new_err(format!(
                    "{path}: keys must be strings, got {}",
                    key.repr()?
                )));
            };
            let key = key.to_str()?.to_owned();
            let item = nested_to_toml(&item, &format!("{path}.{key}"), depth + 1)?;
            table.insert(key, item);
        }
        return Ok(toml::Value::Table(table));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let items = value
            .try_iter()?
            .enumerate()
            .map(|(i, item)| nested_to_toml(&item?, &format!("{path}[{i}]"), depth + 1))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    if value.is_none() {
        return Err(PyTypeError::new_err(format!(
            "{path}: None has no TOML equivalent (leave the key out for its default)"
        )));
    }
    // NumPy's bools (`numpy.bool_`, not an `int`): bools, not the float
    // their `__float__` gives. Only they are left that extract as a bool.
    if let Ok(flag) = value.extract::<bool>() {
        return Ok(toml::Value::Boolean(flag));
    }
    // NumPy scalars and other numbers: integers by `__index__`, then floats.
    if value.hasattr("__index__")?
        && let Ok(integer) = value.extract::<i64>()
    {
        return Ok(toml::Value::Integer(integer));
    }
    if value.hasattr("__float__")?
        && let Ok(number) = value.extract::<f64>()
    {
        return Ok(toml::Value::Float(number));
    }
    Err(PyTypeError::new_err(format!(
        "{path}: a {} has no TOML equivalent (use bool, int, float, str, list or dict)",
        value.get_type().name()?
    )))
}
