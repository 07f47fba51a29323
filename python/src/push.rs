//! An adversary's pushes from Python: what a step is disturbed by besides
//! (or instead of) the field, read and checked, and the two ways the Rust
//! trainers turn a player's action into a push (`nature_push`,
//! `angle_push`), bit for bit.

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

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
/// numbers.
pub(crate) fn one_disturbing(
    what: &str,
    push: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
    disturbance: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
) -> PyResult<Disturbing<[f64; 2]>> {
    let pair = |name: &str, values: PyArrayLike1<'_, f64, AllowTypeChange>| {
        let values = values.as_array();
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
    pushes: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    disturbances: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
) -> PyResult<Disturbing<Vec<f64>>> {
    let rows = |name: &str, values: PyArrayLike2<'_, f64, AllowTypeChange>| {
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

/// `budget` checked: finite and not negative.
fn checked_budget(what: &str, budget: f64) -> PyResult<f64> {
    if budget.is_finite() && budget >= 0.0 {
        Ok(budget)
    } else {
        Err(PyValueError::new_err(format!(
            "{what}: budget {budget} must be finite and not negative"
        )))
    }
}

/// The paper's nature: a raw action `(a_x, a_y)` clipped to `[-budget,
/// budget]` per component and scaled to length `budget`
/// (`dynamics::unit_heading`; the zero action pushes along +x), as the
/// paper's robust training turns nature's action into its disturbance.
#[pyfunction]
#[pyo3(signature = (action, budget=dynamics::NATURE_LIMIT))]
pub(crate) fn nature_push(
    action: PyArrayLike1<'_, f64, AllowTypeChange>,
    budget: f64,
) -> PyResult<(f64, f64)> {
    let budget = checked_budget("nature_push", budget)?;
    let action = action.as_array();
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
    actions: PyArrayLike2<'py, f64, AllowTypeChange>,
    budget: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let budget = checked_budget("nature_pushes", budget)?;
    let actions = actions.as_array();
    let (n, width) = actions.dim();
    if width != 2 {
        return Err(PyValueError::new_err(format!(
            "nature_pushes: actions have shape ({n}, {width}), expected (n, 2)"
        )));
    }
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

/// [`angle_push`] for a batch: `angles[i]` (`n`) at the position that
/// begins row `i` of `observations` (`n × obs_dim`, `obs_dim ≥ 2`), `n × 2`.
#[pyfunction]
#[pyo3(signature = (angles, observations, budget=dynamics::NATURE_LIMIT))]
pub(crate) fn angle_pushes<'py>(
    py: Python<'py>,
    angles: PyArrayLike1<'py, f64, AllowTypeChange>,
    observations: PyArrayLike2<'py, f64, AllowTypeChange>,
    budget: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let budget = checked_budget("angle_pushes", budget)?;
    let (angles, observations) = (angles.as_array(), observations.as_array());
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
/// (the first step of an episode). `last`, `pushes`: `n × 2`; `first`: `n`.
#[pyfunction]
pub(crate) fn persistent_pushes<'py>(
    py: Python<'py>,
    last: PyArrayLike2<'py, f64, AllowTypeChange>,
    pushes: PyArrayLike2<'py, f64, AllowTypeChange>,
    first: PyArrayLike1<'py, bool, AllowTypeChange>,
    persistence: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if !(0.0..1.0).contains(&persistence) {
        return Err(PyValueError::new_err(format!(
            "persistent_pushes: persistence must be in [0, 1), got {persistence}"
        )));
    }
    let (last, pushes, first) = (last.as_array(), pushes.as_array(), first.as_array());
    let n = pushes.nrows();
    if pushes.ncols() != 2 || last.dim() != (n, 2) || first.len() != n {
        return Err(PyValueError::new_err(format!(
            "persistent_pushes: last {:?}, pushes {:?} and first {:?}; expected (n, 2), (n, 2) and (n,)",
            last.shape(),
            pushes.shape(),
            first.shape()
        )));
    }
    let mut out = Vec::with_capacity(2 * n);
    for i in 0..n {
        let push = [pushes[[i, 0]], pushes[[i, 1]]];
        let previous = [last[[i, 0]], last[[i, 1]]];
        if !push.iter().chain(&previous).all(|v| v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "persistent_pushes: row {i}: push {push:?} and last {previous:?} must be finite"
            )));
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
