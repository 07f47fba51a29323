//! An adversary's pushes from Python: what a step is disturbed by besides
//! (or instead of) the field, read and checked, and the two ways the Rust
//! trainers turn a player's action into a push (`nature_push`,
//! `angle_push`), bit for bit.
//!
//! Every push, disturbance and budget from Python is checked here: finite,
//! a push's or disturbance's components at most
//! [`disturbances::MAX_STRENGTH`] in size (the bound on a field's strength,
//! which keeps every trajectory finite), a budget in `[0, MAX_BUDGET]`; and
//! arrays of the shape each call takes, refused with a `ValueError` that
//! names the argument and the shape expected.

use disturbances::MAX_STRENGTH;
use numpy::ndarray::{Array2, ArrayViewD, Ix2};
use numpy::{AllowTypeChange, IntoPyArray, PyArray2, PyArrayLike1, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The longest push a budget may ask for: ten times the vehicle's thrust,
/// the bound of `cargo xtask attack --budget` (`experiments::attack`) and
/// of `AttackerEnv`.
pub(crate) const MAX_BUDGET: f64 = 10.0;

/// A shape as Python writes it: `(4,)`, `(2, 3)`.
pub(crate) fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => {
            let sizes: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", sizes.join(", "))
        }
    }
}

/// `values` as a 2-D view, or `None` for another number of dimensions.
pub(crate) fn two_dimensional<'a>(
    values: ArrayViewD<'a, f64>,
) -> Option<numpy::ndarray::ArrayView2<'a, f64>> {
    values.into_dimensionality::<Ix2>().ok()
}

/// Whether a push's or disturbance's component is beyond [`MAX_STRENGTH`]
/// in size.
fn too_strong(value: f64) -> bool {
    value.abs() > MAX_STRENGTH
}

/// The error for `values`, a push or disturbance (`name`, of `of`: "" or
/// " of environment 3") with a component beyond [`MAX_STRENGTH`].
fn too_strong_error(what: &str, name: &str, of: &str, values: &[f64]) -> PyErr {
    PyValueError::new_err(format!(
        "{what}: {name}{of} {values:?} must be at most {MAX_STRENGTH} in size per component (the bound on a field's strength)"
    ))
}

/// What disturbs one step of `NavEnv`: the field alone, the field plus a
/// push `(p_x, p_y)`, or a disturbance `(d_x, d_y)` in its place.
pub(crate) enum Disturbing<T> {
    /// The field alone.
    Field,
    /// The field plus this push.
    Push(T),
    /// This disturbance instead of the field.
    Instead(T),
}

/// The step's [`Disturbing`] from its `push` and `disturbance` arguments
/// (`what` names the call in errors): at most one of them, each two finite
/// numbers (shape `(2,)`) at most [`MAX_STRENGTH`] in size.
pub(crate) fn one_disturbing(
    what: &str,
    push: Option<PyArrayLikeDyn<'_, f64, AllowTypeChange>>,
    disturbance: Option<PyArrayLikeDyn<'_, f64, AllowTypeChange>>,
) -> PyResult<Disturbing<[f64; 2]>> {
    let pair = |name: &str, values: PyArrayLikeDyn<'_, f64, AllowTypeChange>| {
        let values = values.as_array();
        if values.ndim() != 1 {
            return Err(PyValueError::new_err(format!(
                "{what}: {name} has shape {}, expected two numbers, shape (2,)",
                shape_text(values.shape())
            )));
        }
        if values.len() != 2 {
            return Err(PyValueError::new_err(format!(
                "{what}: {name} holds {} values, expected 2 (x and y)",
                values.len()
            )));
        }
        let pair = [values[0], values[1]];
        if !pair.iter().all(|v| v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "{what}: {name} {pair:?} is not finite"
            )));
        }
        if pair.iter().any(|&v| too_strong(v)) {
            return Err(too_strong_error(what, name, "", &pair));
        }
        Ok(pair)
    };
    match (push, disturbance) {
        (None, None) => Ok(Disturbing::Field),
        (Some(push), None) => Ok(Disturbing::Push(pair("push", push)?)),
        (None, Some(disturbance)) => Ok(Disturbing::Instead(pair("disturbance", disturbance)?)),
        (Some(_), Some(_)) => Err(both(what, "push", "disturbance")),
    }
}

/// The same for a batch of `n_envs` (`pushes` and `disturbances`, each
/// `n_envs × 2`, row-major once read).
pub(crate) fn batch_disturbing(
    what: &str,
    n_envs: usize,
    pushes: Option<PyArrayLikeDyn<'_, f64, AllowTypeChange>>,
    disturbances: Option<PyArrayLikeDyn<'_, f64, AllowTypeChange>>,
) -> PyResult<Disturbing<Vec<f64>>> {
    let rows = |name: &str, values: PyArrayLikeDyn<'_, f64, AllowTypeChange>| {
        let values = values.as_array();
        if values.shape() != [n_envs, 2] {
            return Err(PyValueError::new_err(format!(
                "{what}: {name} have shape {:?}, expected (n_envs, 2) = ({n_envs}, 2)",
                values.shape()
            )));
        }
        let values: Vec<f64> = values.iter().copied().collect();
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            let row = index / 2;
            return Err(PyValueError::new_err(format!(
                "{what}: {name} of environment {row} are not finite: [{}, {}]",
                values[2 * row],
                values[2 * row + 1]
            )));
        }
        if let Some(index) = values.iter().position(|&v| too_strong(v)) {
            let row = index / 2;
            let of = format!(" of environment {row}");
            return Err(too_strong_error(
                what,
                name,
                &of,
                &values[2 * row..2 * row + 2],
            ));
        }
        Ok(values)
    };
    match (pushes, disturbances) {
        (None, None) => Ok(Disturbing::Field),
        (Some(pushes), None) => Ok(Disturbing::Push(rows("pushes", pushes)?)),
        (None, Some(disturbances)) => Ok(Disturbing::Instead(rows("disturbances", disturbances)?)),
        (Some(_), Some(_)) => Err(both(what, "pushes", "disturbances")),
    }
}

/// The error for a step given both a push and a disturbance.
fn both(what: &str, push: &str, disturbance: &str) -> PyErr {
    PyValueError::new_err(format!(
        "{what}: give {push} (added to the field) or {disturbance} (in its place), not both"
    ))
}

/// `budget` checked: finite, not negative and at most [`MAX_BUDGET`].
fn checked_budget(what: &str, budget: f64) -> PyResult<f64> {
    if budget.is_finite() && (0.0..=MAX_BUDGET).contains(&budget) {
        return Ok(budget);
    }
    Err(PyValueError::new_err(format!(
        "{what}: budget {} must be finite and not negative, and at most {MAX_BUDGET} (ten times the thrust, as `cargo xtask attack --budget` takes it)",
        disturbances::short_number(budget)
    )))
}

/// The paper's nature: a raw action `(a_x, a_y)` clipped to `[-budget,
/// budget]` per component and scaled to length `budget`
/// (`dynamics::unit_heading`; the zero action pushes along +x), as the
/// paper's robust training turns nature's action into its disturbance.
#[pyfunction]
#[pyo3(signature = (action, budget=dynamics::NATURE_LIMIT))]
pub(crate) fn nature_push(
    action: PyArrayLikeDyn<'_, f64, AllowTypeChange>,
    budget: f64,
) -> PyResult<(f64, f64)> {
    let budget = checked_budget("nature_push", budget)?;
    let action = action.as_array();
    if action.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "nature_push: action has shape {}, expected two numbers, shape (2,)",
            shape_text(action.shape())
        )));
    }
    if action.len() != 2 || !action.iter().all(|v| v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "nature_push: action {action} is not two finite numbers"
        )));
    }
    let [px, py] = dynamics::unit_heading([action[0], action[1]], budget);
    Ok((px, py))
}

/// [`nature_push`] of every row of `actions` (`n × 2`), `n × 2`.
#[pyfunction]
#[pyo3(signature = (actions, budget=dynamics::NATURE_LIMIT))]
pub(crate) fn nature_pushes<'py>(
    py: Python<'py>,
    actions: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    budget: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let budget = checked_budget("nature_pushes", budget)?;
    let actions = actions.as_array();
    let shape = shape_text(actions.shape());
    let actions = match two_dimensional(actions) {
        Some(actions) if actions.ncols() == 2 => actions,
        _ => {
            return Err(PyValueError::new_err(format!(
                "nature_pushes: actions have shape {shape}, expected (n, 2)"
            )));
        }
    };
    let n = actions.nrows();
    let mut pushes = Vec::with_capacity(2 * n);
    for (i, row) in actions.outer_iter().enumerate() {
        if !row.iter().all(|v| v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "nature_pushes: actions of row {i} are not finite: {row}"
            )));
        }
        pushes.extend(dynamics::unit_heading([row[0], row[1]], budget));
    }
    Ok(Array2::from_shape_vec((n, 2), pushes)
        .expect("n × 2 values")
        .into_pyarray(py))
}

/// The push of a player heading `angle` radians counter-clockwise from the
/// direction straight away from the goal, of length `budget`, at position
/// `(x, y)` (`dynamics::angle_push`: the worst-case attacker's and the
/// angle nature's parametrisation; along +x at the goal itself).
#[pyfunction]
#[pyo3(signature = (angle, x, y, budget=dynamics::NATURE_LIMIT))]
pub(crate) fn angle_push(angle: f64, x: f64, y: f64, budget: f64) -> PyResult<(f64, f64)> {
    let budget = checked_budget("angle_push", budget)?;
    if !(angle.is_finite() && x.is_finite() && y.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "angle_push: angle {angle}, x {x} and y {y} must be finite"
        )));
    }
    let [px, py] = dynamics::angle_push(angle, budget, x, y);
    Ok((px, py))
}

/// [`angle_push`] for a batch: `angles[i]` (`n`, or `n × 1`: a batch of
/// one-number actions) at the position that begins row `i` of
/// `observations` (`n × obs_dim`, `obs_dim ≥ 2`), `n × 2`.
#[pyfunction]
#[pyo3(signature = (angles, observations, budget=dynamics::NATURE_LIMIT))]
pub(crate) fn angle_pushes<'py>(
    py: Python<'py>,
    angles: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    observations: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    budget: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let budget = checked_budget("angle_pushes", budget)?;
    let (angles, observations) = (angles.as_array(), observations.as_array());
    if !matches!(angles.shape(), [_] | [_, 1]) {
        return Err(PyValueError::new_err(format!(
            "angle_pushes: angles have shape {}, expected one angle per row of observations, shape (n,) or (n, 1)",
            shape_text(angles.shape())
        )));
    }
    let observation_shape = shape_text(observations.shape());
    let Some(observations) = two_dimensional(observations) else {
        return Err(PyValueError::new_err(format!(
            "angle_pushes: observations have shape {observation_shape}, expected (n, obs_dim): one observation per row, beginning with the position (x, y)"
        )));
    };
    let (n, obs_dim) = observations.dim();
    if obs_dim < 2 || angles.len() != n {
        return Err(PyValueError::new_err(format!(
            "angle_pushes: {} angles for observations of shape ({n}, {obs_dim}); expected one angle per row and rows that begin with the position (x, y)",
            angles.len()
        )));
    }
    let mut pushes = Vec::with_capacity(2 * n);
    for (i, (&angle, row)) in angles.iter().zip(observations.outer_iter()).enumerate() {
        let (x, y) = (row[0], row[1]);
        if !(angle.is_finite() && x.is_finite() && y.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "angle_pushes: row {i}: angle {angle}, x {x} and y {y} must be finite"
            )));
        }
        pushes.extend(dynamics::angle_push(angle, budget, x, y));
    }
    Ok(Array2::from_shape_vec((n, 2), pushes)
        .expect("n × 2 values")
        .into_pyarray(py))
}

/// Nature's slowly changing push for a batch, as the Rust trainers apply
/// `persistence` ρ (`rarl::persistent_push`): row `i` of the result is
/// `ρ last[i] + (1 − ρ) pushes[i]`, or `pushes[i]` itself where `first[i]`
/// (the first step of an episode). `last`, `pushes`: `n × 2`, finite and at
/// most [`MAX_STRENGTH`] in size; `first`: `n`.
#[pyfunction]
pub(crate) fn persistent_pushes<'py>(
    py: Python<'py>,
    last: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    pushes: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    first: PyArrayLike1<'py, bool, AllowTypeChange>,
    persistence: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if !(0.0..1.0).contains(&persistence) {
        return Err(PyValueError::new_err(format!(
            "persistent_pushes: persistence must be in [0, 1), got {persistence}"
        )));
    }
    let (last, pushes, first) = (last.as_array(), pushes.as_array(), first.as_array());
    let shapes = || {
        PyValueError::new_err(format!(
            "persistent_pushes: last {:?}, pushes {:?} and first {:?}; expected (n, 2), (n, 2) and (n,)",
            last.shape(),
            pushes.shape(),
            first.shape()
        ))
    };
    let (Some(last_rows), Some(push_rows)) =
        (two_dimensional(last.view()), two_dimensional(pushes.view()))
    else {
        return Err(shapes());
    };
    let n = push_rows.nrows();
    if push_rows.ncols() != 2 || last_rows.dim() != (n, 2) || first.len() != n {
        return Err(shapes());
    }
    let mut out = Vec::with_capacity(2 * n);
    for i in 0..n {
        let push = [push_rows[[i, 0]], push_rows[[i, 1]]];
        let previous = [last_rows[[i, 0]], last_rows[[i, 1]]];
        if !push.iter().chain(&previous).all(|v| v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "persistent_pushes: row {i}: push {push:?} and last {previous:?} must be finite"
            )));
        }
        for (name, values) in [("push", &push), ("last", &previous)] {
            if values.iter().any(|&v| too_strong(v)) {
                let of = format!(" of row {i}");
                return Err(too_strong_error("persistent_pushes", name, &of, values));
            }
        }
        out.extend(if first[i] {
            push
        } else {
            rarl::persistent_push(persistence, previous, push)
        });
    }
    Ok(Array2::from_shape_vec((n, 2), out)
        .expect("n × 2 values")
        .into_pyarray(py))
}
