//! The Python extension module `underwater_nav._core`: the simulator of the
//! `dynamics` and `disturbances` crates, unchanged, behind three classes.
//!
//! - [`PyEnvConfig`] (`EnvConfig`): a `dynamics::EnvConfig` read from Python
//!   values through the Rust serde descriptions, so that a disturbance given
//!   by name, dict, list or TOML path, a memory and every other key are
//!   validated by the Rust code and refused with its messages
//!   ([`ConfigError`], [`DisturbanceError`], both `ValueError`s).
//! - [`PyNavEnv`] (`NavEnv`): one `dynamics::NavEnv`.
//! - [`PyBatchEnv`] (`BatchEnv`): one `dynamics::BatchEnv`, NumPy arrays in
//!   and out, every environment stepped in one call without the GIL.
//! - `Agent` and `Sampler` (`agent.rs`): a trained agent read from its run
//!   directory, checkpoint or imported file, acting as the Rust evaluation's
//!   policy does.
//!
//! The Gymnasium classes are written in Python on top of these
//! (`underwater_nav/envs.py`, `underwater_nav/vector.py`).

mod agent;
mod convert;
mod push;

use disturbances::{Field, resolve_disturbance};
use dynamics::{
    BatchEnv, ConfigError as RustConfigError, EnvConfig, NavEnv, STEP_REWARD, State, env_rng,
};
use numpy::ndarray::Array2;
use numpy::{
    AllowTypeChange, Element, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn, PyArrayMethods,
    PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString, PyTuple};
use serde::Deserialize;

use crate::convert::to_toml;
use crate::push::{
    Disturbing, MAX_BUDGET, angle_push, angle_pushes, batch_disturbing, nature_push, nature_pushes,
    one_disturbing, persistent_pushes, shape_text, two_dimensional,
};

create_exception!(
    underwater_nav,
    ConfigError,
    PyValueError,
    "An environment config the Rust side refuses; the message is the Rust error's."
);
create_exception!(
    underwater_nav,
    DisturbanceError,
    ConfigError,
    "A disturbance (name, dict, list or TOML file) the Rust side refuses; the message is the Rust error's."
);

/// The Python exception for a refused `dynamics::EnvConfig`.
fn config_error(err: &RustConfigError) -> PyErr {
    match err {
        RustConfigError::Disturbance(_) => DisturbanceError::new_err(err.to_string()),
        _ => ConfigError::new_err(err.to_string()),
    }
}

/// The message of an error from reading a TOML value (not a document) for
/// `key`: `env config: `key.inner`: message`, with the keys inside the value
/// the error names (toml prints them on a last line, `in `a.b``).
fn value_error(key: Option<&str>, err: &toml::de::Error) -> String {
    let text = err.to_string();
    let inner = text
        .trim_end()
        .lines()
        .last()
        .and_then(|line| line.strip_prefix("in `"))
        .and_then(|line| line.strip_suffix('`'));
    let path = match (key, inner) {
        (Some(key), Some(inner)) => Some(format!("{key}.{inner}")),
        (Some(key), None) => Some(key.to_owned()),
        (None, inner) => inner.map(str::to_owned),
    };
    let message = err.message().trim().replace('\n', " ");
    match path {
        Some(path) => format!("env config: `{path}`: {message}"),
        None => format!("env config: {message}"),
    }
}

/// Reads a field from its description as a TOML value found at `path`.
fn field_from(description: toml::Value, path: &str) -> PyResult<Field> {
    Field::deserialize(description)
        .map_err(|err| DisturbanceError::new_err(value_error(Some(path), &err)))
}

/// A field named by `argument` (a field's name or a file's path), found at
/// `path`: the error for a sum's term names the term, as a description's
/// does (`env config: `disturbance[1]`: ...`).
fn named_field(argument: &str, path: &str) -> PyResult<(String, Field)> {
    let named = resolve_disturbance(argument).map_err(|err| {
        DisturbanceError::new_err(if path == "disturbance" {
            err
        } else {
            format!("env config: `{path}`: {err}")
        })
    })?;
    Ok((named.label, named.field))
}

/// The sum of `terms` (each validated as it was read, as the TOML reader
/// does), labelled by its kind.
fn sum_of(terms: Vec<Field>) -> (String, Field) {
    let field = Field::Sum(terms);
    (field.kind().to_owned(), field)
}

/// A disturbance as Python gives it: a name or path (`str` or `os.PathLike`),
/// a description (dict), or a list (or tuple) of any of these meaning their
/// sum.
fn resolve_field(value: &Bound<'_, PyAny>) -> PyResult<(String, Field)> {
    resolve_field_at(value, "disturbance", 0)
}

/// [`resolve_field`] of a value found at `path`, `depth` lists deep.
fn resolve_field_at(
    value: &Bound<'_, PyAny>,
    path: &str,
    depth: usize,
) -> PyResult<(String, Field)> {
    convert::check_depth(path, depth)?;
    if let Ok(text) = value.cast::<PyString>() {
        return named_field(text.to_str()?, path);
    }
    if value.hasattr("__fspath__")? {
        let fspath = value.call_method0("__fspath__")?;
        return named_field(&fspath.extract::<String>()?, path);
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let terms = value
            .try_iter()?
            .enumerate()
            .map(|(i, term)| {
                resolve_field_at(&term?, &format!("{path}[{i}]"), depth + 1).map(|(_, field)| field)
            })
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(sum_of(terms));
    }
    let field = field_from(to_toml(value, path)?, path)?;
    Ok((field.kind().to_owned(), field))
}

/// A validated environment config: `dynamics::EnvConfig` built from Python
/// values by the Rust side's serde description (the keys of its TOML form).
///
/// `disturbance` is a paper field's name (`"swirl"`, `"current_v"`,
/// `"current_h"`, `"constant"`, `"zero"`), the path of a TOML file
/// describing a field, a dict (`{"kind": "swirl", "b": 0.5, "x0": 5.0,
/// "y0": 1.0}`) or a list of them (their sum). `memory` is `False`, `True`,
/// `"none"`, `"state"`, `"state_action"`, `"estimate"` or `{"history": k}`.
/// `config` holds the other keys (`dt`, `friction`, `goal_radius`,
/// `max_episode_steps`, `start_position_bound`, `start_velocity_bound`,
/// `randomized_disturbance`, `probes`, `prior`, `residual_scale`,
/// `clip_residual`, `observe_memory`, `replan_every`, `replan_on_misfit`).
#[pyclass(module = "underwater_nav._core", name = "EnvConfig", frozen)]
pub struct PyEnvConfig {
    config: EnvConfig,
    label: String,
}

#[pymethods]
impl PyEnvConfig {
    /// Reads and validates a config; raises `DisturbanceError` or
    /// `ConfigError` with the Rust side's message.
    #[new]
    #[pyo3(signature = (disturbance=None, memory=None, config=None))]
    fn new(
        disturbance: Option<&Bound<'_, PyAny>>,
        memory: Option<&Bound<'_, PyAny>>,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyEnvConfig> {
        // The disturbance is read apart, as the argument is: a string may be
        // a file's path, and so may a term of a sum.
        let from_config = match config {
            Some(config) => config.get_item("disturbance")?,
            None => None,
        };
        let mut table = match config {
            Some(config) => {
                let rest = config.copy()?;
                if from_config.is_some() {
                    rest.del_item("disturbance")?;
                }
                match to_toml(rest.as_any(), "config")? {
                    toml::Value::Table(table) => table,
                    _ => unreachable!("a dict converts to a table"),
                }
            }
            None => toml::Table::new(),
        };
        let given_twice = |key: &str| {
            ConfigError::new_err(format!(
                "env config: `{key}` given both as an argument and in `config`"
            ))
        };
        if let Some(memory) = memory {
            if table.contains_key("memory") {
                return Err(given_twice("memory"));
            }
            table.insert("memory".into(), to_toml(memory, "memory")?);
        }
        // Any field given, `"zero"` too, is one: with domain randomisation
        // it would be dropped (below).
        let given = disturbance.is_some() || from_config.is_some();
        let (label, field) = match (disturbance, from_config.as_ref()) {
            (Some(_), Some(_)) => return Err(given_twice("disturbance")),
            (Some(value), None) | (None, Some(value)) => resolve_field(value)?,
            (None, None) => ("zero".to_owned(), Field::Zero),
        };
        let mut config = EnvConfig::deserialize(toml::Value::Table(table))
            .map_err(|err| ConfigError::new_err(value_error(None, &err)))?;
        if config.randomized_disturbance.is_some() && given {
            // As `cargo xtask train --disturbance` with a randomising config.
            return Err(ConfigError::new_err(format!(
                "env config: disturbance `{label}` given with `randomized_disturbance`, which draws every episode's field itself: give one of the two"
            )));
        }
        config.disturbance = field;
        config.validate().map_err(|err| config_error(&err))?;
        // No one field: every episode draws its own (`from_rust`'s label).
        let label = if config.randomized_disturbance.is_some() {
            "randomized".to_owned()
        } else {
            label
        };
        Ok(PyEnvConfig { config, label })
    }

    /// The same environment under another field (`disturbance` as the
    /// constructor takes it), domain randomisation off: what an agent is
    /// evaluated in on a field it was not trained on
    /// (`dynamics::EnvConfig::under`).
    fn under(&self, disturbance: &Bound<'_, PyAny>) -> PyResult<PyEnvConfig> {
        let (label, field) = resolve_field(disturbance)?;
        let config = self.config.under(field);
        config.validate().map_err(|err| config_error(&err))?;
        Ok(PyEnvConfig { config, label })
    }

    /// The number of values in an observation (4; 8 with the paper's memory,
    /// 6 with the estimate, `4 + 6k` with a history of `k` steps).
    #[getter]
    fn obs_dim(&self) -> usize {
        self.config.obs_dim()
    }

    /// The memory's name: `none`, `state`, `state_action`, `history<k>` or
    /// `estimate`.
    #[getter]
    fn memory(&self) -> String {
        self.config.memory.name()
    }

    /// The time limit in steps (an episode that has not reached the goal
    /// after this many steps is truncated).
    #[getter]
    fn max_episode_steps(&self) -> u32 {
        self.config.max_episode_steps
    }

    /// The goal radius in metres.
    #[getter]
    fn goal_radius(&self) -> f64 {
        self.config.goal_radius
    }

    /// The bound of start positions (`x, y` uniform in `[-bound, bound]`).
    #[getter]
    fn start_position_bound(&self) -> f64 {
        self.config.start_position_bound
    }

    /// The bound of start velocities (`v_x, v_y` uniform in `[-bound, bound]`).
    #[getter]
    fn start_velocity_bound(&self) -> f64 {
        self.config.start_velocity_bound
    }

    /// How the disturbance was named: its name, its file's stem, or its kind.
    #[getter]
    fn label(&self) -> &str {
        &self.label
    }

    /// The reward of every step (`dynamics::STEP_REWARD`).
    #[getter]
    fn step_reward(&self) -> f64 {
        STEP_REWARD
    }

    /// Whether every episode draws its field (domain randomisation).
    #[getter]
    fn randomized(&self) -> bool {
        self.config.randomized_disturbance.is_some()
    }

    /// The disturbance `(d_x, d_y)` of the config's field at `(x, y)`;
    /// `ValueError` under domain randomisation, where every episode draws its
    /// own (an environment's `disturbance_at` gives its episode's).
    fn disturbance_at(&self, x: f64, y: f64) -> PyResult<(f64, f64)> {
        if self.config.randomized_disturbance.is_some() {
            return Err(PyValueError::new_err(
                "EnvConfig.disturbance_at: this config randomises the field (randomized_disturbance): every episode draws its own, which an environment's disturbance_at gives",
            ));
        }
        let [dx, dy] = self.config.disturbance.at(x, y);
        Ok((dx, dy))
    }

    /// `count` starts `(x, y, v_x, v_y)`, `count × 4`, drawn from the
    /// config's start distribution by one ChaCha8 RNG seeded with `seed`
    /// (`dynamics::EnvConfig::sample_starts`): a held-out suite's starts
    /// (its `[starts]` seed and count) and a profile's validation starts,
    /// bit for bit.
    fn sample_starts<'py>(
        &self,
        py: Python<'py>,
        seed: &Bound<'py, PyAny>,
        count: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let seed = crate::convert::whole_number(seed, "EnvConfig.sample_starts: seed")?;
        let count = crate::convert::whole_number(count, "EnvConfig.sample_starts: count")?;
        let count = usize::try_from(count).unwrap_or(usize::MAX);
        if count > MAX_SAMPLED_STARTS {
            return Err(PyValueError::new_err(format!(
                "EnvConfig.sample_starts: count {count} is more than {MAX_SAMPLED_STARTS}"
            )));
        }
        let starts = self.config.sample_starts(seed, count);
        let values: Vec<f64> = starts.iter().flat_map(|s| s.to_array()).collect();
        Ok(Array2::from_shape_vec((count, 4), values)
            .expect("count × 4 values")
            .into_pyarray(py))
    }

    /// The config as the TOML the Rust side reads: the keys of a training
    /// config's `[env]` table, which `make_config(config=tomllib.loads(...))`
    /// reads back to an equal config; with `table="env"`, that table itself
    /// (`[env]`, `[env.disturbance]`, ...), to paste into a training config
    /// file beside its `[ppo]`. A randomising config's unused `disturbance`
    /// (its episodes draw their own) is left out, as `make_config` refuses
    /// the two together.
    #[pyo3(signature = (table=None))]
    fn to_toml(&self, table: Option<&str>) -> PyResult<String> {
        let error = |e: toml::ser::Error| PyValueError::new_err(e.to_string());
        let Some(name) = table else {
            if self.config.randomized_disturbance.is_none() {
                return toml::to_string(&self.config).map_err(error);
            }
            // (Its keys then in alphabetical order, a `toml::Table`'s.)
            return toml::to_string(&self.table()?).map_err(error);
        };
        if name.is_empty() {
            return Err(PyValueError::new_err(
                "EnvConfig.to_toml: `table` names the table to write the config as (\"env\"), got an empty name",
            ));
        }
        let keys = if self.config.randomized_disturbance.is_none() {
            toml::Table::try_from(&self.config).map_err(|e| PyValueError::new_err(e.to_string()))?
        } else {
            self.table()?
        };
        let mut outer = toml::Table::new();
        outer.insert(name.to_owned(), toml::Value::Table(keys));
        toml::to_string(&outer).map_err(error)
    }

    /// The config as a dict of plain values (`dict`, `list`, `str`, `int`,
    /// `float`, `bool`): what [`PyEnvConfig::to_toml`] writes, read back,
    /// so that `make_config(config=...)` and `gym.make(..., config=...)`
    /// make the same config from it (labelled by its field's kind where
    /// the field was read from a file, whose name it does not hold). Unlike the `EnvConfig` itself it can
    /// be written as JSON: with it as `config`, an environment's
    /// `env.spec.to_json()` (which Minari, for one, writes) works.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::convert::from_toml(py, &toml::Value::Table(self.table()?))
    }

    /// The config itself: it is immutable, so a copy is the same config
    /// (what lets `gym.make` keep an `EnvConfig` argument in its spec).
    fn __copy__(slf: Bound<'_, Self>) -> Bound<'_, Self> {
        slf
    }

    /// The config itself, as [`PyEnvConfig::__copy__`].
    fn __deepcopy__<'py>(slf: Bound<'py, Self>, _memo: &Bound<'py, PyAny>) -> Bound<'py, Self> {
        slf
    }

    /// Pickles as its JSON and label (floats written exactly), rebuilt and
    /// validated by `_env_config_from_json`: what lets an `AsyncVectorEnv`
    /// make its environments from an `EnvConfig` in its subprocesses.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String, String))> {
        let rebuild = py
            .import("underwater_nav._core")?
            .getattr("_env_config_from_json")?;
        let json = serde_json::to_string(&self.config)
            .map_err(|err| PyValueError::new_err(err.to_string()))?;
        Ok((rebuild, (json, self.label.clone())))
    }

    /// Two configs are equal when they make the same environment under the
    /// same label.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyEnvConfig>().is_ok_and(|other| {
            let other = other.get();
            other.config == self.config && other.label == self.label
        })
    }

    /// Its hash, by what equal configs share whatever their floats' signs:
    /// its label, memory and observation size (not its TOML, where `-0.0`
    /// and `0.0`, which compare equal, print differently).
    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut hasher = std::collections::hash_map::DefaultHasher::new();
        self.label.hash(&mut hasher);
        self.config.memory.name().hash(&mut hasher);
        self.config.obs_dim().hash(&mut hasher);
        hasher.finish()
    }

    fn __repr__(&self) -> String {
        format!(
            "EnvConfig(disturbance={:?}, memory={:?}, obs_dim={})",
            self.label,
            self.config.memory.name(),
            self.config.obs_dim()
        )
    }
}

impl PyEnvConfig {
    /// A config read on the Rust side (an agent's), labelled by its field:
    /// a paper field's name, `randomized` under domain randomisation, or
    /// the field's kind.
    pub(crate) fn from_rust(config: EnvConfig) -> PyEnvConfig {
        let label = if config.randomized_disturbance.is_some() {
            "randomized".to_owned()
        } else {
            disturbances::PAPER_DISTURBANCES
                .iter()
                .chain(&["zero"])
                .find(|name| Field::named(name).is_ok_and(|f| f == config.disturbance))
                .map_or_else(
                    || config.disturbance.kind().to_owned(),
                    |name| (*name).to_owned(),
                )
        };
        PyEnvConfig { config, label }
    }

    /// The config as the table `to_toml` and `to_dict` write: a randomising
    /// config's unused `disturbance` (its episodes draw their own) is left
    /// out, as `make_config` refuses the two together.
    fn table(&self) -> PyResult<toml::Table> {
        let mut table = toml::Table::try_from(&self.config)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        if self.config.randomized_disturbance.is_some() {
            table.remove("disturbance");
        }
        Ok(table)
    }
}

/// Refuses a start beyond the range a starts file may hold (`cargo xtask
/// eval --starts`): positions within `dynamics::MAX_START_POSITION` of the
/// goal, velocities up to `dynamics::MAX_START_SPEED`, per component.
fn check_start_range(what: &str, start: &State, env: Option<usize>) -> PyResult<()> {
    let position = start.x.abs().max(start.y.abs());
    let speed = start.vx.abs().max(start.vy.abs());
    if position <= dynamics::MAX_START_POSITION && speed <= dynamics::MAX_START_SPEED {
        return Ok(());
    }
    let of = env.map_or(String::new(), |i| format!(" of environment {i}"));
    Err(PyValueError::new_err(format!(
        "{what}: start {start:?}{of} is out of range: positions within {} m of the goal, velocities at most {} m/s in size",
        dynamics::MAX_START_POSITION,
        dynamics::MAX_START_SPEED
    )))
}

/// The most starts `EnvConfig.sample_starts` draws at once (320 MB).
const MAX_SAMPLED_STARTS: usize = 10_000_000;

/// The most environments a `BatchEnv` holds (1 000 000): as many as a
/// held-out suite has starts, each evaluated in one batch; far more would
/// run out of memory before the first step.
const MAX_ENVS: usize = experiments::Suite::MAX_STARTS;

/// An observation as a NumPy vector, `float32` or `float64`.
fn observation_array<'py>(py: Python<'py>, values: &[f64], float32: bool) -> Bound<'py, PyAny> {
    if float32 {
        let values: Vec<f32> = values.iter().map(|&v| v as f32).collect();
        PyArray1::from_vec(py, values).into_any()
    } else {
        PyArray1::from_slice(py, values).into_any()
    }
}

/// One navigation environment (`dynamics::NavEnv`), its starts drawn from
/// `env_rng(seed, stream)`: stream `i` replays environment `i` of a
/// `BatchEnv` with the same seed.
#[pyclass(module = "underwater_nav._core", name = "NavEnv")]
pub struct PyNavEnv {
    env: NavEnv,
    stream: u64,
    running: bool,
    float32: bool,
}

#[pymethods]
impl PyNavEnv {
    /// A new environment (not yet reset).
    #[new]
    #[pyo3(signature = (config, seed, stream=0, float32=false))]
    fn new(config: &PyEnvConfig, seed: u64, stream: u64, float32: bool) -> PyResult<PyNavEnv> {
        let env = NavEnv::with_rng(config.config.clone(), env_rng(seed, stream))
            .map_err(|err| config_error(&err))?;
        Ok(PyNavEnv {
            env,
            stream,
            running: false,
            float32,
        })
    }

    /// Starts an episode from the environment's RNG; with `seed`, re-seeds it
    /// first (`NavEnv::reset_with_seed` on stream 0; on stream `i`, a fresh
    /// `env_rng(seed, i)`).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyAny> {
        let observation = match seed {
            Some(seed) if self.stream == 0 => self.env.reset_with_seed(seed),
            Some(seed) => {
                let config = self.env.config().clone();
                self.env = NavEnv::with_rng(config, env_rng(seed, self.stream))
                    .expect("the config was validated when the environment was made");
                self.env.reset()
            }
            None => self.env.reset(),
        };
        self.running = true;
        observation_array(py, &observation, self.float32)
    }

    /// Re-seeds the environment's RNG with `env_rng(seed, stream)` without
    /// starting an episode (the next `reset` draws its first start).
    fn reseed(&mut self, seed: u64) {
        let config = self.env.config().clone();
        self.env = NavEnv::with_rng(config, env_rng(seed, self.stream))
            .expect("the config was validated when the environment was made");
        self.running = false;
    }

    /// Starts an episode from `start = (x, y, v_x, v_y)`, used as given
    /// (`NavEnv::reset_to`); under domain randomisation the field is drawn.
    /// With `seed`, first re-seeds as [`PyNavEnv::reseed`] does. The start is
    /// checked before anything changes: a non-finite one, or one out of a
    /// starts file's range, raises `ValueError`.
    #[pyo3(signature = (start, seed=None))]
    fn reset_to<'py>(
        &mut self,
        py: Python<'py>,
        start: [f64; 4],
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let start = State::from_array(start);
        if !start.is_finite() {
            return Err(PyValueError::new_err(format!(
                "NavEnv::reset_to: start {start:?} is not finite"
            )));
        }
        check_start_range("NavEnv::reset_to", &start, None)?;
        if let Some(seed) = seed {
            self.reseed(seed);
        }
        let observation = self.env.reset_to(start);
        self.running = true;
        Ok(observation_array(py, &observation, self.float32))
    }

    /// One step under `action` (two numbers, clipped to [-1, 1] and scaled to
    /// unit length): `(observation, reward, terminated, truncated)`. An
    /// adversary's `push` `(p_x, p_y)` is added to the field at the vehicle's
    /// position (`NavEnv::step_with_added_disturbance`); a `disturbance`
    /// `(d_x, d_y)` takes the field's place (`NavEnv::step_with_disturbance`);
    /// at most one of the two.
    #[pyo3(signature = (action, push=None, disturbance=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        push: Option<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
        disturbance: Option<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    ) -> PyResult<(Bound<'py, PyAny>, f64, bool, bool)> {
        let action = action
            .extract::<PyArrayLikeDyn<'py, f64, AllowTypeChange>>()
            .map_err(|err| {
                PyTypeError::new_err(format!(
                    "NavEnv::step: the action must be two numbers: {err}"
                ))
            })?;
        let action = action.as_array();
        if action.ndim() != 1 {
            return Err(PyValueError::new_err(format!(
                "NavEnv::step: the action has shape {:?}, expected two numbers, shape (2,)",
                action.shape()
            )));
        }
        if action.len() != 2 {
            return Err(PyValueError::new_err(format!(
                "NavEnv::step: the action holds {} values, expected 2",
                action.len()
            )));
        }
        let action = [action[0], action[1]];
        if !self.running {
            return Err(PyRuntimeError::new_err(
                "NavEnv::step: the episode is over (or never began); call reset first",
            ));
        }
        if !action.iter().all(|a| a.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "NavEnv::step: action {action:?} is not finite"
            )));
        }
        let transition = match one_disturbing("NavEnv::step", push, disturbance)? {
            Disturbing::Field => self.env.step(action),
            Disturbing::Push(push) => self.env.step_with_added_disturbance(action, push),
            Disturbing::Instead(disturbance) => self.env.step_with_disturbance(action, disturbance),
        };
        self.running = !transition.done();
        Ok((
            observation_array(py, &transition.observation, self.float32),
            transition.reward,
            transition.terminated,
            transition.truncated,
        ))
    }

    /// The vehicle's state `(x, y, v_x, v_y)`.
    #[getter]
    fn state(&self) -> (f64, f64, f64, f64) {
        let State { x, y, vx, vy } = self.env.state();
        (x, y, vx, vy)
    }

    /// The steps taken in the current episode.
    #[getter]
    fn steps(&self) -> u32 {
        self.env.steps()
    }

    /// The disturbance `(d_x, d_y)` of the current episode's field at `(x, y)`
    /// (the drawn one under domain randomisation).
    fn disturbance_at(&self, x: f64, y: f64) -> (f64, f64) {
        let [dx, dy] = self.env.field().at(x, y);
        (dx, dy)
    }
}

/// `n_envs` environments (`dynamics::BatchEnv`): environment `i` draws its
/// starts from `env_rng(seed, i)` and is reset in the step that ends its
/// episode, the ended episode's last observation kept.
#[pyclass(module = "underwater_nav._core", name = "BatchEnv")]
pub struct PyBatchEnv {
    batch: BatchEnv,
    float32: bool,
}

/// What `BatchEnv.step` returns: observations, rewards, terminated,
/// truncated, and the final observations and their mask (`None` when no
/// episode ended).
type StepResult<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Option<Bound<'py, PyAny>>,
    Option<Bound<'py, PyArray1<bool>>>,
);

impl PyBatchEnv {
    /// Replaces the batch by a fresh one under the same config whose
    /// environment `i` draws from `env_rng(seed, i)` (already reset).
    fn reseed(&mut self, seed: u64) {
        let config = self.batch.config().clone();
        let n_envs = self.batch.n_envs();
        let next_step = self.batch.next_step_autoreset();
        self.batch = BatchEnv::new(config, n_envs, seed)
            .expect("the config was validated when the batch was made");
        // Its autoreset mode kept (nothing waits in a fresh batch).
        self.batch.set_next_step_autoreset(next_step);
    }

    /// The shape of an observation batch: `n_envs × obs_dim`.
    fn shape(&self) -> (usize, usize) {
        (self.batch.n_envs(), self.batch.obs_dim())
    }

    /// The current observations, row-major `n_envs × obs_dim`, in the
    /// environments' dtype (made without the GIL in a step).
    fn observation_values(&self) -> Values {
        let len = self.batch.n_envs() * self.batch.obs_dim();
        if self.float32 {
            let mut values = vec![0.0f32; len];
            self.batch.observations_into(&mut values);
            Values::F32(values)
        } else {
            let mut values = vec![0.0f64; len];
            self.batch.observations_into(&mut values);
            Values::F64(values)
        }
    }

    /// The current observations as an `n_envs × obs_dim` array.
    fn observation_batch<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.observation_values().into_array(py, self.shape())
    }

    /// The final observations of the episodes that ended in the last step
    /// (zero rows elsewhere) and the mask of those environments, or `None`
    /// (made without the GIL in a step).
    fn final_values(&self) -> Option<(Values, Vec<bool>)> {
        let ended: Vec<bool> = self
            .batch
            .terminated()
            .iter()
            .zip(self.batch.truncated())
            .map(|(&terminated, &truncated)| terminated || truncated)
            .collect();
        if !ended.contains(&true) {
            return None;
        }
        let len = self.batch.n_envs() * self.batch.obs_dim();
        let finals = if self.float32 {
            let mut values = vec![0.0f32; len];
            fill_finals(&self.batch, &ended, &mut values, |v| v as f32);
            Values::F32(values)
        } else {
            let mut values = vec![0.0f64; len];
            fill_finals(&self.batch, &ended, &mut values, |v| v);
            Values::F64(values)
        };
        Some((finals, ended))
    }

    /// Checks `actions` (`n_envs × 2`, finite), steps every environment
    /// without the GIL, and gathers the results.
    fn step_slice<'py, T>(
        &mut self,
        py: Python<'py>,
        actions: &[T],
        disturbing: &Disturbing<Vec<f64>>,
    ) -> PyResult<StepResult<'py>>
    where
        T: Copy + Into<f64> + Send + Sync,
    {
        // `BatchEnv::step` panics on these; the same words as a ValueError.
        if let Some(index) = actions.iter().position(|&v| !v.into().is_finite()) {
            let row = index / 2;
            let (a, b) = (actions[2 * row].into(), actions[2 * row + 1].into());
            return Err(PyValueError::new_err(format!(
                "BatchEnv::step: actions of environment {row} are not finite: [{a}, {b}]"
            )));
        }
        // The step and the results' values without the GIL (building the
        // observations is most of a step with a long memory); only wrapping
        // them as arrays, which copies nothing, under it.
        let this = &mut *self;
        let (observations, finals, rewards, terminated, truncated) = py.detach(|| {
            // Under next-step autoreset, those this step spends on a reset.
            let resetting = this.batch.pending_resets().to_vec();
            match disturbing {
                Disturbing::Field => this.batch.step(actions),
                Disturbing::Push(pushes) => this.batch.step_with_added_disturbance(actions, pushes),
                Disturbing::Instead(disturbances) => {
                    this.batch.step_with_disturbance(actions, disturbances)
                }
            }
            (
                this.observation_values(),
                this.final_values(),
                // One that spent the step on its reset earns nothing.
                (0..this.batch.n_envs())
                    .map(|i| {
                        if resetting.get(i) == Some(&true) {
                            0.0
                        } else {
                            STEP_REWARD
                        }
                    })
                    .collect::<Vec<f64>>(),
                this.batch.terminated().to_vec(),
                this.batch.truncated().to_vec(),
            )
        });
        let shape = self.shape();
        let (finals, ended) = match finals {
            Some((values, ended)) => (
                Some(values.into_array(py, shape)),
                Some(PyArray1::from_vec(py, ended)),
            ),
            None => (None, None),
        };
        Ok((
            observations.into_array(py, shape),
            PyArray1::from_vec(py, rewards),
            PyArray1::from_vec(py, terminated),
            PyArray1::from_vec(py, truncated),
            finals,
            ended,
        ))
    }

    /// Steps with a 2-D NumPy array of `T`, copied first, under the GIL: the
    /// step runs without it, so another thread could otherwise write the
    /// array between the check for finite actions and the step (a panic, or
    /// NaN in the state). One pass over `2 n_envs` values, a small part of
    /// a step.
    fn step_array<'py, T>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyArray2<T>>,
        disturbing: &Disturbing<Vec<f64>>,
    ) -> PyResult<StepResult<'py>>
    where
        T: Element + Copy + Into<f64> + Send + Sync,
    {
        self.check_shape(actions.shape())?;
        let c_contiguous = actions.is_c_contiguous();
        let actions = actions.readonly();
        // `as_slice` also accepts a Fortran-ordered array, whose memory is
        // not the row-major layout `BatchEnv::step` reads.
        match actions.as_slice() {
            Ok(slice) if c_contiguous => {
                let owned = slice.to_vec();
                self.step_slice(py, &owned, disturbing)
            }
            _ => {
                let owned: Vec<T> = actions.as_array().iter().copied().collect();
                self.step_slice(py, &owned, disturbing)
            }
        }
    }

    /// The environment `env` names, for `what`'s errors: `IndexError` for
    /// one the batch does not hold, `TypeError` or `ValueError` for what is
    /// no environment number (a bool, a float, a negative).
    fn env_index(&self, env: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
        let n_envs = self.batch.n_envs();
        let index = crate::convert::whole_number(env, &format!("{what}: env"))?;
        usize::try_from(index)
            .ok()
            .filter(|&i| i < n_envs)
            .ok_or_else(|| {
                PyIndexError::new_err(format!(
                    "{what}: environment {index} is not in the batch of {n_envs}"
                ))
            })
    }

    fn check_shape(&self, shape: &[usize]) -> PyResult<()> {
        if shape != [self.batch.n_envs(), 2] {
            return Err(PyValueError::new_err(format!(
                "BatchEnv::step: actions have shape {shape:?}, expected (n_envs, 2) = ({}, 2)",
                self.batch.n_envs()
            )));
        }
        Ok(())
    }
}

/// An array's values in the environments' dtype, made without the GIL and
/// wrapped as an array under it.
enum Values {
    F32(Vec<f32>),
    F64(Vec<f64>),
}

impl Values {
    /// The values as an array of `shape` (their buffer, not a copy).
    fn into_array(self, py: Python<'_>, shape: (usize, usize)) -> Bound<'_, PyAny> {
        match self {
            Values::F32(values) => into_array(py, shape, values),
            Values::F64(values) => into_array(py, shape, values),
        }
    }
}

/// A row-major `shape` array handed to NumPy without a copy.
fn into_array<T: Element>(
    py: Python<'_>,
    shape: (usize, usize),
    values: Vec<T>,
) -> Bound<'_, PyAny> {
    Array2::from_shape_vec(shape, values)
        .expect("the buffer holds n_envs × obs_dim values")
        .into_pyarray(py)
        .into_any()
}

/// Copies the final observation of every ended environment into its row.
fn fill_finals<T>(batch: &BatchEnv, ended: &[bool], out: &mut [T], from: impl Fn(f64) -> T) {
    let obs_dim = batch.obs_dim();
    for (i, row) in out.chunks_exact_mut(obs_dim).enumerate() {
        if ended[i] {
            for (slot, &value) in row.iter_mut().zip(batch.final_observation(i)) {
                *slot = from(value);
            }
        }
    }
}

#[pymethods]
impl PyBatchEnv {
    /// `n_envs` environments under `config`, already reset (environment `i`
    /// from `env_rng(seed, i)`); with `next_step`, under next-step autoreset
    /// (`BatchEnv::set_next_step_autoreset`).
    #[new]
    #[pyo3(signature = (config, n_envs, seed, float32=false, next_step=false))]
    fn new(
        config: &PyEnvConfig,
        n_envs: usize,
        seed: u64,
        float32: bool,
        next_step: bool,
    ) -> PyResult<PyBatchEnv> {
        if n_envs == 0 {
            return Err(PyValueError::new_err(
                "BatchEnv: n_envs must be at least 1, got 0",
            ));
        }
        if n_envs > MAX_ENVS {
            return Err(PyValueError::new_err(format!(
                "BatchEnv: n_envs must be at most {MAX_ENVS}, got {n_envs}"
            )));
        }
        let mut batch =
            BatchEnv::new(config.config.clone(), n_envs, seed).map_err(|err| config_error(&err))?;
        batch.set_next_step_autoreset(next_step);
        Ok(PyBatchEnv { batch, float32 })
    }

    /// Starts new episodes everywhere: with `seed`, a fresh batch whose
    /// environment `i` draws from `env_rng(seed, i)`; without, each from its
    /// RNG (`BatchEnv::reset_all`). Returns the observations.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyAny> {
        match seed {
            Some(seed) => self.reseed(seed),
            None => self.batch.reset_all(),
        }
        self.observation_batch(py)
    }

    /// Starts environment `i` from `starts[i]` (`n_envs × 4`, rows `(x, y,
    /// v_x, v_y)`), used as given (`BatchEnv::reset_env_to`; under domain
    /// randomisation each field is drawn now). With `seed`, first does what
    /// `reset(seed)` does, so the later episodes draw from `env_rng(seed, i)`
    /// (after the one draw that this reset replaces). Every start is checked
    /// before any environment changes: a wrong shape, a non-finite start or
    /// one out of a starts file's range raises `ValueError`. Returns the
    /// observations.
    #[pyo3(signature = (starts, seed=None))]
    fn reset_to<'py>(
        &mut self,
        py: Python<'py>,
        starts: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let starts = starts.as_array();
        let n_envs = self.batch.n_envs();
        if starts.shape() != [n_envs, 4] {
            return Err(PyValueError::new_err(format!(
                "BatchEnv::reset_to: starts have shape {:?}, expected (n_envs, 4) = ({n_envs}, 4): one (x, y, v_x, v_y) per environment",
                starts.shape()
            )));
        }
        let starts: Vec<State> = starts
            .outer_iter()
            .map(|row| State::from_array([row[0], row[1], row[2], row[3]]))
            .collect();
        // `BatchEnv::reset_env_to` panics on these; the same words as a ValueError.
        for (i, start) in starts.iter().enumerate() {
            if start.is_finite() {
                check_start_range("BatchEnv::reset_env_to", start, Some(i))?;
            }
        }
        if let Some((i, start)) = starts.iter().enumerate().find(|(_, s)| !s.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "BatchEnv::reset_env_to: start {start:?} of environment {i} is not finite"
            )));
        }
        if let Some(seed) = seed {
            self.reseed(seed);
        }
        for (i, start) in starts.into_iter().enumerate() {
            self.batch.reset_env_to(i, start);
        }
        Ok(self.observation_batch(py))
    }

    /// One step of every environment under `actions` (`n_envs × 2`; float32
    /// and float64 arrays are read in place, anything else is converted):
    /// `(observations, rewards, terminated, truncated, final_observations,
    /// ended)`, the last two `None` when no episode ended. An adversary's
    /// `pushes` (`n_envs × 2`) are added to the field at each position
    /// (`BatchEnv::step_with_added_disturbance`); `disturbances` take the
    /// field's place (`BatchEnv::step_with_disturbance`); at most one of the
    /// two, checked before any environment moves. Under next-step
    /// autoreset an environment the step spends on its reset earns 0.
    #[pyo3(signature = (actions, pushes=None, disturbances=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        pushes: Option<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
        disturbances: Option<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    ) -> PyResult<StepResult<'py>> {
        let n_envs = self.batch.n_envs();
        let disturbing = batch_disturbing("BatchEnv::step", n_envs, pushes, disturbances)?;
        if let Ok(actions) = actions.cast::<PyArray2<f32>>() {
            return self.step_array(py, actions, &disturbing);
        }
        if let Ok(actions) = actions.cast::<PyArray2<f64>>() {
            return self.step_array(py, actions, &disturbing);
        }
        let actions = actions
            .extract::<PyArrayLikeDyn<'py, f64, AllowTypeChange>>()
            .map_err(|err| {
                PyTypeError::new_err(format!(
                    "BatchEnv::step: actions must be numbers, (n_envs, 2) = ({n_envs}, 2): {err}"
                ))
            })?;
        self.check_shape(actions.shape())?;
        let owned: Vec<f64> = actions.as_array().iter().copied().collect();
        self.step_slice(py, &owned, &disturbing)
    }

    /// The current observations, `n_envs × obs_dim`.
    fn observations<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.observation_batch(py)
    }

    /// The number of environments.
    #[getter]
    fn n_envs(&self) -> usize {
        self.batch.n_envs()
    }

    /// The number of values in one observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.batch.obs_dim()
    }

    /// The length of the episode each environment ended in the last step, 0
    /// where none ended.
    fn episode_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, self.batch.episode_lengths())
    }

    /// How many episodes each environment has finished.
    fn episodes_finished<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_slice(py, self.batch.episodes_finished())
    }

    /// The steps taken in each environment's current episode.
    fn steps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, self.batch.steps())
    }

    /// Every vehicle's state, `n_envs × 4`, rows `(x, y, v_x, v_y)` (after a
    /// step, an ended episode's row is the next one's start).
    fn states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let n_envs = self.batch.n_envs();
        let values: Vec<f64> = (0..n_envs)
            .flat_map(|i| self.batch.state(i).to_array())
            .collect();
        Array2::from_shape_vec((n_envs, 4), values)
            .expect("four values an environment")
            .into_pyarray(py)
    }

    /// The disturbance `(d_x, d_y)` of environment `env`'s current field at
    /// `(x, y)` (the drawn one under domain randomisation); `IndexError` for
    /// an environment the batch does not hold, `TypeError` or `ValueError`
    /// for what is no environment number (a bool, a float, a negative).
    fn disturbance_at(&self, env: &Bound<'_, PyAny>, x: f64, y: f64) -> PyResult<(f64, f64)> {
        let env = self.env_index(env, "BatchEnv.disturbance_at")?;
        let [dx, dy] = self.batch.field(env).at(x, y);
        Ok((dx, dy))
    }
}

/// The paper's 100 test starts (the authors' `test_data.npz`, committed as
/// `crates/experiments/data/paper_test_starts.csv`), `100 × 4`, rows
/// `(x, y, v_x, v_y)`: `experiments::paper_test_starts`.
#[pyfunction]
fn paper_test_starts(py: Python<'_>) -> Bound<'_, PyArray2<f64>> {
    let starts = experiments::paper_test_starts();
    let values: Vec<f64> = starts.iter().flat_map(|s| s.to_array()).collect();
    Array2::from_shape_vec((starts.len(), 4), values)
        .expect("4 values a start")
        .into_pyarray(py)
}

/// The discounted return (γ = `PAPER_GAMMA`, −1 a step) of an episode of
/// each of `lengths` steps, bit for bit as the Rust evaluation's
/// (`experiments::Outcomes::discounted`): the paper's score of an episode.
#[pyfunction]
fn discounted_returns<'py>(
    py: Python<'py>,
    lengths: PyArrayLikeDyn<'py, i64, AllowTypeChange>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let lengths = lengths.as_array();
    if lengths.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "discounted_returns: lengths must be one-dimensional, got shape {:?}",
            lengths.shape()
        )));
    }
    let lengths = lengths
        .iter()
        .map(|&l| {
            u32::try_from(l).map_err(|_| {
                PyValueError::new_err(format!(
                    "discounted_returns: a length must be a whole number of steps in 0..={}, got {l}",
                    u32::MAX
                ))
            })
        })
        .collect::<PyResult<Vec<u32>>>()?;
    let reached = vec![false; lengths.len()];
    let outcomes = experiments::Outcomes { lengths, reached };
    Ok(PyArray1::from_vec(py, outcomes.discounted()))
}

/// The paper's baseline action `(cos θ, sin θ)`, θ = atan2(−y, −x), at
/// position `(x, y)`: `dynamics::baseline_action`, bit for bit.
#[pyfunction]
fn baseline_action(x: f64, y: f64) -> PyResult<(f64, f64)> {
    if !(x.is_finite() && y.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "baseline_action: the position ({x}, {y}) is not finite"
        )));
    }
    let [c, s] = dynamics::baseline_action(x, y);
    Ok((c, s))
}

/// The baseline's actions for a batch of observations (`n × obs_dim`, the
/// position first), `n × 2`: `dynamics::baseline_actions`, bit for bit.
#[pyfunction]
fn baseline_actions<'py>(
    py: Python<'py>,
    observations: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let observations = observations.as_array();
    let shape = shape_text(observations.shape());
    let Some(observations) = two_dimensional(observations) else {
        return Err(PyValueError::new_err(format!(
            "baseline_actions: observations have shape {shape}, expected (n, obs_dim ≥ 2): one observation per row (baseline_action takes one alone)"
        )));
    };
    let (n, obs_dim) = observations.dim();
    if obs_dim < 2 {
        return Err(PyValueError::new_err(format!(
            "baseline_actions: observations of shape ({n}, {obs_dim}) hold no position; expected (n, obs_dim ≥ 2)"
        )));
    }
    let values: Vec<f64> = observations.iter().copied().collect();
    if let Some(at) = values
        .chunks_exact(obs_dim)
        .position(|row| !(row[0].is_finite() && row[1].is_finite()))
    {
        return Err(PyValueError::new_err(format!(
            "baseline_actions: the position of observation {at} is not finite"
        )));
    }
    let mut actions = vec![0.0; 2 * n];
    py.detach(|| dynamics::baseline_actions(&values, obs_dim, &mut actions));
    Ok(Array2::from_shape_vec((n, 2), actions)
        .expect("n × 2 values")
        .into_pyarray(py))
}

/// What a controller reads after the state: the estimate (`memory =
/// "estimate"`), or three steps of history (`memory = { history = 3 }`).
#[derive(Clone, Copy)]
enum Reads {
    Estimate,
    History,
}

impl Reads {
    /// How many values of the observation it reads, the state's included.
    fn len(self) -> usize {
        match self {
            Reads::Estimate => 6,
            Reads::History => 22,
        }
    }

    /// What the observation lacks when it is shorter, as the error says it.
    fn missing(self) -> &'static str {
        match self {
            Reads::Estimate => {
                "no disturbance estimate; expected [x, y, vx, vy, d̂x, d̂y, ...] (memory = \"estimate\")"
            }
            Reads::History => {
                "no three steps of history; expected [x, y, vx, vy, x₁, y₁, vx₁, vy₁, ux₁, uy₁, x₂, ...] (memory = { history = 3 })"
            }
        }
    }
}

/// The error for a controller's parameter that `EnvConfig::validate`
/// refuses (`given`: the value as Python gave it, where the config could
/// not hold it).
fn parameter_error(name: &str, err: &RustConfigError, given: Option<&str>) -> PyErr {
    match err {
        RustConfigError::Invalid {
            parameter,
            requirement,
            value,
        } => PyValueError::new_err(format!(
            "{name}: {parameter} must be {requirement}, got {}",
            given.unwrap_or(value)
        )),
        other => PyValueError::new_err(format!("{name}: {other}")),
    }
}

/// A controller's `max_episode_steps` as Python gives it (`None`: the
/// default, 101): an integer, not a bool or a float (which would be
/// truncated), in `u32`; one beyond is refused with the range
/// `EnvConfig::validate` allows.
fn episode_steps(name: &str, value: Option<&Bound<'_, PyAny>>) -> PyResult<u32> {
    let Some(value) = value else {
        return Ok(EnvConfig::default().max_episode_steps);
    };
    if value.is_instance_of::<PyBool>() || !value.hasattr("__index__")? {
        return Err(PyValueError::new_err(format!(
            "{name}: max_episode_steps must be an integer, got {}",
            value.repr()?
        )));
    }
    value.extract::<u32>().map_err(|_| {
        let refused = EnvConfig {
            max_episode_steps: 0,
            ..EnvConfig::default()
        };
        let err = refused.validate().expect_err("0 steps are refused");
        parameter_error(name, &err, Some(&value.to_string()))
    })
}

/// The state of an observation and the values after it that the controller
/// `name` reads, its parameters checked (finite; `dt` and `goal_radius`,
/// where given, positive) and `vehicle`, the config of the vehicle and goal
/// it plans for, checked as an environment's (`EnvConfig::validate`: the
/// ranges of `friction`, `dt`, `goal_radius` and `max_episode_steps`).
fn state_and_past<'a>(
    name: &str,
    observation: &'a [f64],
    reads: Reads,
    parameters: &[(&str, f64)],
    vehicle: &EnvConfig,
) -> PyResult<(dynamics::State, &'a [f64])> {
    let len = reads.len();
    if observation.len() < len {
        return Err(PyValueError::new_err(format!(
            "{name}: an observation of {} values holds {}",
            observation.len(),
            reads.missing()
        )));
    }
    if !observation[..len].iter().all(|v| v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: observation {:?} is not finite",
            &observation[..len]
        )));
    }
    if let Some((key, value)) = parameters.iter().find(|(_, value)| !value.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: {key} {value} is not finite"
        )));
    }
    if let Some((key, value)) = parameters
        .iter()
        .find(|(key, value)| matches!(*key, "dt" | "goal_radius") && *value <= 0.0)
    {
        return Err(PyValueError::new_err(format!(
            "{name}: {key} ({value}) must be positive"
        )));
    }
    vehicle
        .validate()
        .map_err(|err| parameter_error(name, &err, None))?;
    let state = dynamics::State::from_array([
        observation[0],
        observation[1],
        observation[2],
        observation[3],
    ]);
    Ok((state, &observation[4..len]))
}

/// [`state_and_past`] for a controller that plans for the vehicle and goal
/// given as `[friction, dt, goal_radius]` and `max_episode_steps`, and that
/// vehicle.
fn planned<'a>(
    name: &str,
    observation: &'a [f64],
    reads: Reads,
    [friction, dt, goal_radius]: [f64; 3],
    max_episode_steps: u32,
) -> PyResult<(dynamics::State, &'a [f64], dynamics::Vehicle)> {
    let parameters = [
        ("friction", friction),
        ("dt", dt),
        ("goal_radius", goal_radius),
    ];
    let vehicle = EnvConfig {
        friction,
        dt,
        goal_radius,
        max_episode_steps,
        ..EnvConfig::default()
    };
    let (state, past) = state_and_past(name, observation, reads, &parameters, &vehicle)?;
    Ok((state, past, vehicle.vehicle()))
}

// The controllers below check the vehicle and goal they are given as an
// environment's config is checked (`EnvConfig::validate`: `friction` in
// [0, 100], `dt` in (0, 10], `goal_radius` in (0, 10000],
// `max_episode_steps` an integer in 1..=1000000, `None` for the paper's
// 101), with a `ValueError` naming the parameter.

/// The compensating controller's unit heading from an observation that holds
/// the disturbance estimate right after the state (`memory = "estimate"` or
/// `{ estimates = k }`): `dynamics::compensator_heading`, bit for bit.
#[pyfunction]
#[pyo3(signature = (observation, friction=0.5))]
fn compensator_action(observation: Vec<f64>, friction: f64) -> PyResult<(f64, f64)> {
    // The controller takes no `dt`, which does not enter it: the vehicle
    // checked is one of a step short enough for every friction an
    // environment takes (friction · dt ≤ 2), where the paper's 0.1 refused
    // a friction over 20 that an environment of a shorter step accepts.
    let vehicle = EnvConfig {
        friction,
        dt: 1e-3,
        ..EnvConfig::default()
    };
    let (state, past) = state_and_past(
        "compensator_action",
        &observation,
        Reads::Estimate,
        &[("friction", friction)],
        &vehicle,
    )?;
    let [hx, hy] = dynamics::compensator_heading(&state, [past[0], past[1]], friction);
    Ok((hx, hy))
}

/// The intercepting controller's unit heading from an observation that holds
/// the disturbance estimate right after the state, for the vehicle and goal
/// given (the defaults are the paper's): `dynamics::intercept_heading`
/// planning `dynamics::intercept_horizon(max_episode_steps)` steps ahead,
/// bit for bit.
#[pyfunction]
#[pyo3(signature = (observation, friction=0.5, dt=0.1, goal_radius=1.0, max_episode_steps=None))]
fn intercept_action(
    observation: Vec<f64>,
    friction: f64,
    dt: f64,
    goal_radius: f64,
    max_episode_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<(f64, f64)> {
    let name = "intercept_action";
    let max_episode_steps = episode_steps(name, max_episode_steps)?;
    let (state, past, vehicle) = planned(
        name,
        &observation,
        Reads::Estimate,
        [friction, dt, goal_radius],
        max_episode_steps,
    )?;
    let [hx, hy] = dynamics::intercept_heading(
        &state,
        [past[0], past[1]],
        &vehicle,
        goal_radius,
        dynamics::intercept_horizon(max_episode_steps),
    );
    Ok((hx, hy))
}

/// A `dynamics` controller on the last three measured disturbances: state,
/// measurements, vehicle, goal radius, horizon.
type MeasuringController = fn(
    &dynamics::State,
    [Option<dynamics::Measurement>; 3],
    &dynamics::Vehicle,
    f64,
    u32,
) -> [f64; 2];

/// A controller on the last three measured disturbances (`plan`, a
/// `dynamics` controller), from an observation that holds three steps of
/// history, for the vehicle and goal given.
fn on_measurements(
    name: &str,
    observation: &[f64],
    vehicle_and_goal: [f64; 3],
    max_episode_steps: Option<&Bound<'_, PyAny>>,
    plan: MeasuringController,
) -> PyResult<(f64, f64)> {
    let max_episode_steps = episode_steps(name, max_episode_steps)?;
    let (state, past, vehicle) = planned(
        name,
        observation,
        Reads::History,
        vehicle_and_goal,
        max_episode_steps,
    )?;
    let measured = dynamics::measurements(&state, past, &vehicle);
    let horizon = dynamics::intercept_horizon(max_episode_steps);
    let [hx, hy] = plan(&state, measured, &vehicle, vehicle_and_goal[2], horizon);
    Ok((hx, hy))
}

/// The intercepting controller along the path's unit heading from an
/// observation that holds three steps of history or more right after the
/// state (`memory = { history = k }`, `k ≥ 3`), for the vehicle and goal
/// given: `dynamics::intercept_heading_along_path` on the disturbances it
/// measures from them (`dynamics::measurements`), bit for bit.
#[pyfunction]
#[pyo3(signature = (observation, friction=0.5, dt=0.1, goal_radius=1.0, max_episode_steps=None))]
fn intercept_path_action(
    observation: Vec<f64>,
    friction: f64,
    dt: f64,
    goal_radius: f64,
    max_episode_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<(f64, f64)> {
    on_measurements(
        "intercept_path_action",
        &observation,
        [friction, dt, goal_radius],
        max_episode_steps,
        dynamics::intercept_heading_along_path,
    )
}

/// The unit heading of the intercepting controller that identifies swirls,
/// from an observation that holds three steps of history or more right
/// after the state (`memory = { history = k }`, `k ≥ 3`), for the vehicle
/// and goal given: `dynamics::intercept_heading_identified` on the
/// disturbances it measures from them (`dynamics::measurements`), bit for
/// bit.
#[pyfunction]
#[pyo3(signature = (observation, friction=0.5, dt=0.1, goal_radius=1.0, max_episode_steps=None))]
fn intercept_swirl_action(
    observation: Vec<f64>,
    friction: f64,
    dt: f64,
    goal_radius: f64,
    max_episode_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<(f64, f64)> {
    on_measurements(
        "intercept_swirl_action",
        &observation,
        [friction, dt, goal_radius],
        max_episode_steps,
        dynamics::intercept_heading_identified,
    )
}

/// [`intercept_swirl_action`] with plans that turn as well:
/// `dynamics::intercept_heading_identified_turning`, bit for bit.
#[pyfunction]
#[pyo3(signature = (observation, friction=0.5, dt=0.1, goal_radius=1.0, max_episode_steps=None))]
fn intercept_swirl_turning_action(
    observation: Vec<f64>,
    friction: f64,
    dt: f64,
    goal_radius: f64,
    max_episode_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<(f64, f64)> {
    on_measurements(
        "intercept_swirl_turning_action",
        &observation,
        [friction, dt, goal_radius],
        max_episode_steps,
        dynamics::intercept_heading_identified_turning,
    )
}

/// The bytes of the input file `path`, read as the Rust tools read theirs
/// (`disturbances::read_input`): `OSError` for a file that is not a regular
/// file (a device or a pipe) or is larger than `MAX_INPUT_BYTES`.
#[pyfunction]
fn read_input(
    py: Python<'_>,
    path: std::path::PathBuf,
) -> PyResult<std::borrow::Cow<'static, [u8]>> {
    let bytes = py
        .detach(|| disturbances::read_input(&path))
        .map_err(PyErr::from)?;
    Ok(std::borrow::Cow::Owned(bytes))
}

/// An `EnvConfig` from the JSON its pickle holds ([`PyEnvConfig`]'s
/// `__reduce__`), validated as any config is.
#[pyfunction]
fn _env_config_from_json(json: &str, label: String) -> PyResult<PyEnvConfig> {
    let config: EnvConfig = serde_json::from_str(json)
        .map_err(|err| ConfigError::new_err(format!("a pickled EnvConfig: {err}")))?;
    config.validate().map_err(|err| config_error(&err))?;
    Ok(PyEnvConfig { config, label })
}

#[pymodule]
mod _core {
    #[pymodule_export]
    use super::agent::{_agent_from_json, AgentError, PyAgent, PySampler};
    #[pymodule_export]
    use super::{
        _env_config_from_json, ConfigError, DisturbanceError, PyBatchEnv, PyEnvConfig, PyNavEnv,
        angle_push, angle_pushes, baseline_action, baseline_actions, compensator_action,
        discounted_returns, intercept_action, intercept_path_action, intercept_swirl_action,
        intercept_swirl_turning_action, nature_push, nature_pushes, paper_test_starts,
        persistent_pushes, read_input,
    };

    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(module: &Bound<'_, PyModule>) -> PyResult<()> {
        module.add("STEP_REWARD", dynamics::STEP_REWARD)?;
        module.add("PAPER_GAMMA", experiments::PAPER_GAMMA)?;
        module.add("EVAL_NOISE_SEED", experiments::EVAL_NOISE_SEED)?;
        module.add("MAX_HISTORY", dynamics::Memory::MAX_HISTORY)?;
        module.add("MAX_INPUT_BYTES", disturbances::MAX_INPUT_BYTES)?;
        module.add("MAX_ENVS", super::MAX_ENVS)?;
        module.add("MAX_BUDGET", super::MAX_BUDGET)?;
        module.add("MAX_STRENGTH", disturbances::MAX_STRENGTH)?;
        module.add(
            "PAPER_DISTURBANCES",
            disturbances::PAPER_DISTURBANCES.to_vec(),
        )?;
        Ok(())
    }
}
