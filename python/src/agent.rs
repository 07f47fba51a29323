//! Trained agents from Python: a run directory, a checkpoint or an imported
//! agent's file read by `experiments::load_agent`, acting on observations as
//! the Rust evaluation's `AgentPolicy` does, bit for bit.

use std::path::PathBuf;

use dynamics::EnvConfig;
use experiments::{EVAL_NOISE_SEED, load_agent};
use numpy::ndarray::{Array1, Array2};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::PyEnvConfig;

create_exception!(
    underwater_nav,
    AgentError,
    PyValueError,
    "A file that holds no agent this package can load; the message names the file and the reason."
);

/// A trained agent: its policy and the environment it acts in.
///
/// `Agent(path)` reads a run directory of `cargo xtask train` or
/// `reproduce` (`runs/<profile>/<job>`), a checkpoint file in one, or an
/// agent imported by `cargo xtask import-authors`; a file that is none of
/// these raises `AgentError` naming it.
#[pyclass(module = "underwater_nav._core", name = "Agent", frozen)]
pub struct PyAgent {
    agent: ppo::ActorCritic,
    env: EnvConfig,
    path: String,
}

/// How the agent picks an action.
enum Mode<'a> {
    /// The mean of its Gaussian.
    Mean,
    /// A sample from it.
    Sample(&'a mut ChaCha8Rng),
}

#[pymethods]
impl PyAgent {
    #[new]
    fn new(path: PathBuf) -> PyResult<PyAgent> {
        let loaded = load_agent(&path).map_err(AgentError::new_err)?;
        Ok(PyAgent {
            agent: loaded.agent,
            env: loaded.env,
            path: path.display().to_string(),
        })
    }

    /// Pickles as its agent, environment and path in JSON (floats written
    /// exactly), rebuilt and checked by `_agent_from_json` as a file's
    /// agent is: what lets an `AsyncVectorEnv` of an agent's environment, or
    /// of an attacker against it, run in subprocesses.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (String, String, String))> {
        let rebuild = py
            .import("underwater_nav._core")?
            .getattr("_agent_from_json")?;
        let json = |value: serde_json::Result<String>| {
            value.map_err(|err| AgentError::new_err(err.to_string()))
        };
        Ok((
            rebuild,
            (
                json(serde_json::to_string(&self.agent))?,
                json(serde_json::to_string(&self.env))?,
                self.path.clone(),
            ),
        ))
    }

    /// The number of values the agent observes (its environment's
    /// `obs_dim`).
    #[getter]
    fn obs_dim(&self) -> usize {
        self.agent.obs_dim
    }

    /// The number of values in its action (2: a heading, or with a prior
    /// its correction).
    #[getter]
    fn act_dim(&self) -> usize {
        self.agent.act_dim()
    }

    /// The environment it was trained in (or, imported, acts in): memory,
    /// prior and every other key, and the field it was trained on
    /// (`EnvConfig.under` puts another in its place).
    #[getter]
    fn env_config(&self) -> PyEnvConfig {
        PyEnvConfig::from_rust(self.env.clone())
    }

    /// The log-std of its Gaussian, one value per action component.
    #[getter]
    fn log_std(&self) -> Vec<f32> {
        self.agent
            .pi_params
            .value(self.agent.log_std)
            .to_row_major()
    }

    /// Its parameters by name, `float32` copies: the policy's (`log_std`,
    /// `1 × act_dim`; `pi.<k>.weight`, `in × out`, and `pi.<k>.bias`,
    /// `1 × out`, for layer `k`: a layer computes `x W + b`, tanh between
    /// layers) and the value network's (`v.<k>.…`); with observation
    /// normalisation, `obs_norm.mean` and `obs_norm.var` (`float64`,
    /// observations are normalised as `(o - mean) / sqrt(var + 1e-8)`,
    /// clipped to ±10).
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for params in [&self.agent.pi_params, &self.agent.v_params] {
            for id in params.ids() {
                let value = params.value(id);
                let array =
                    Array2::from_shape_vec((value.rows(), value.cols()), value.to_row_major())
                        .expect("rows × cols values");
                dict.set_item(params.name(id), array.into_pyarray(py))?;
            }
        }
        if let Some(norm) = &self.agent.obs_norm {
            dict.set_item(
                "obs_norm.mean",
                Array1::from_vec(norm.mean.clone()).into_pyarray(py),
            )?;
            dict.set_item(
                "obs_norm.var",
                Array1::from_vec(norm.var.clone()).into_pyarray(py),
            )?;
        }
        Ok(dict)
    }

    /// The mean action for `observations`: one observation (`obs_dim`
    /// values) gives one action (`act_dim`), a batch (`n × obs_dim`) gives
    /// `n × act_dim`; `float64`, the observations rounded to `float32` and
    /// normalised as the agent was trained (the Rust evaluation's
    /// deterministic actions, bit for bit).
    fn act<'py>(
        &self,
        py: Python<'py>,
        observations: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.respond(py, "Agent.act", observations, Mode::Mean)
    }

    /// `act`, so that an agent is a policy wherever one is taken.
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        observations: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.act(py, observations)
    }

    fn __repr__(&self) -> String {
        format!(
            "Agent({:?}, obs_dim={}, memory={:?}, prior={:?})",
            self.path,
            self.agent.obs_dim,
            self.env.memory.name(),
            self.env.prior.name()
        )
    }
}

impl PyAgent {
    /// The agent's actions for one observation or a batch, as `what` (for
    /// errors) describes the call.
    fn respond<'py>(
        &self,
        py: Python<'py>,
        what: &str,
        observations: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        mode: Mode<'_>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let obs_dim = self.agent.obs_dim;
        let shape = observations.shape().to_vec();
        let rows = match shape[..] {
            [n] if n == obs_dim => None,
            [n, d] if d == obs_dim => Some(n),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "{what}: observations of shape {shape:?}; the agent observes {obs_dim} values, so expected ({obs_dim},) or (n, {obs_dim})"
                )));
            }
        };
        let values: Vec<f32> = observations.as_array().iter().map(|&v| v as f32).collect();
        if let Some(at) = values.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "{what}: observation {} holds a non-finite value (or one beyond float32) at index {}",
                at / obs_dim,
                at % obs_dim
            )));
        }
        let agent = &self.agent;
        let actions = py.detach(|| {
            let input = agent.input(&values);
            let chosen = match mode {
                Mode::Mean => agent.mean_action(&input),
                Mode::Sample(rng) => agent.sample_action(&input, rng),
            };
            chosen
                .to_row_major()
                .into_iter()
                .map(f64::from)
                .collect::<Vec<f64>>()
        });
        let act_dim = agent.act_dim();
        // Weights that overflow make no action: refused, as the Rust
        // evaluation refuses one (a `RolloutError`), not handed on.
        if let Some(at) = actions.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "{what}: the agent's action for observation {} is not finite ({}): its network overflows there",
                at / act_dim,
                actions[at]
            )));
        }
        Ok(match rows {
            None => Array1::from_vec(actions).into_pyarray(py).into_any(),
            Some(n) => Array2::from_shape_vec((n, act_dim), actions)
                .expect("n × act_dim actions")
                .into_pyarray(py)
                .into_any(),
        })
    }
}

/// An agent's sampled actions, from its own ChaCha8 RNG.
///
/// `Sampler(agent, seed)`: `act` draws the Gaussian's noise one action
/// component at a time (every row's first, then every row's second:
/// `nn::sample_gaussian`'s order, the Rust evaluation's), so the same seed
/// and the same calls give the same actions, and a batch of n rows is not n
/// calls of one row. The
/// Rust evaluation's sampled actions use the seed [`EVAL_NOISE_SEED`]
/// (`underwater_nav.EVAL_NOISE_SEED`), one call per step for the episodes
/// still running.
/// A sampler takes one call at a time (its noise is one stream, drawn in
/// order); a second thread calling meanwhile (the actions are computed
/// without the GIL) is told so, and changes nothing.
#[pyclass(module = "underwater_nav._core", name = "Sampler", frozen)]
pub struct PySampler {
    agent: Py<PyAgent>,
    rng: std::sync::Mutex<ChaCha8Rng>,
}

#[pymethods]
impl PySampler {
    /// `agent` is an `underwater_nav.Agent` (or the `_core.Agent` it holds).
    #[new]
    #[pyo3(signature = (agent, seed=None))]
    fn new(agent: &Bound<'_, PyAny>, seed: Option<&Bound<'_, PyAny>>) -> PyResult<PySampler> {
        // `None`: the Rust evaluation's seed, EVAL_NOISE_SEED.
        let seed = match seed {
            None => EVAL_NOISE_SEED,
            Some(seed) => crate::convert::whole_number(seed, "Sampler: seed")?,
        };
        let core = match agent.cast::<PyAgent>() {
            Ok(core) => core.clone().unbind(),
            Err(_) => agent
                .getattr("_agent")
                .ok()
                .and_then(|inner| inner.cast::<PyAgent>().ok().map(|a| a.clone().unbind()))
                .ok_or_else(|| {
                    pyo3::exceptions::PyTypeError::new_err(format!(
                        "Sampler: `agent` must be an underwater_nav.Agent, got {}",
                        agent
                            .get_type()
                            .name()
                            .map_or_else(|_| "an object".into(), |n| n.to_string())
                    ))
                })?,
        };
        Ok(PySampler {
            agent: core,
            rng: std::sync::Mutex::new(ChaCha8Rng::seed_from_u64(seed)),
        })
    }

    /// Sampled actions for `observations`, shaped as `Agent.act`'s.
    fn act<'py>(
        &self,
        py: Python<'py>,
        observations: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let agent = self.agent.get();
        let mut rng = match self.rng.try_lock() {
            Ok(rng) => rng,
            // A panic mid-call (none is expected) leaves the stream as it
            // was drawn: go on from there.
            Err(std::sync::TryLockError::Poisoned(poisoned)) => poisoned.into_inner(),
            Err(std::sync::TryLockError::WouldBlock) => {
                return Err(pyo3::exceptions::PyRuntimeError::new_err(
                    "Sampler.act: the sampler is in use by another thread (its noise is one \
                     stream, drawn in order); give each thread its own sampler",
                ));
            }
        };
        agent.respond(py, "Sampler.act", observations, Mode::Sample(&mut rng))
    }

    /// `act`, so that a sampler is a policy wherever one is taken.
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        observations: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.act(py, observations)
    }

    /// The agent it samples.
    #[getter]
    fn agent(&self, py: Python<'_>) -> Py<PyAgent> {
        self.agent.clone_ref(py)
    }
}

/// An `Agent` from the JSON its pickle holds ([`PyAgent`]'s `__reduce__`),
/// checked as an agent read from a file is (`ActorCritic::check_usable`,
/// the environment validated and its observation the agent's).
#[pyfunction]
pub fn _agent_from_json(agent: &str, env: &str, path: String) -> PyResult<PyAgent> {
    let refused = |err: String| AgentError::new_err(format!("a pickled Agent of {path}: {err}"));
    let agent: ppo::ActorCritic =
        serde_json::from_str(agent).map_err(|err| refused(err.to_string()))?;
    agent.check_usable().map_err(refused)?;
    let env: EnvConfig = serde_json::from_str(env).map_err(|err| refused(err.to_string()))?;
    env.validate().map_err(|err| refused(err.to_string()))?;
    if env.obs_dim() != agent.obs_dim {
        return Err(refused(format!(
            "its environment observes {} values, the agent {}",
            env.obs_dim(),
            agent.obs_dim
        )));
    }
    Ok(PyAgent { agent, env, path })
}
