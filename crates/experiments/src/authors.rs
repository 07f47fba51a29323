//! The authors' released agents (`res/` of `jparras/robust_drl_navigation`):
//! where each lives, its network as one of our agents, the file an import
//! writes, and the test results the authors stored beside them.

use std::fmt;
use std::path::{Path, PathBuf};

use dynamics::{EnvConfig, Memory};
use nn::{Mlp, Params, Tensor};
use ppo::{ACT_DIM, ActorCritic, TrainError};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::eval::MeanStd;
use crate::pickle::{self, Value};
use crate::torch_file::{TorchTensor, parse_state_dict};

/// The authors trained 10 seeds of every method, numbered 0 to 9.
pub const AUTHORS_SEEDS: [u64; 10] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9];

/// The name an imported agent's file carries, so that other JSON is refused.
pub const IMPORTED_FORMAT: &str = "underwater-nav-imported-agent";
/// The layout version of an imported agent's file.
pub const IMPORTED_VERSION: u32 = 1;

/// One of the authors' three methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AuthorsMethod {
    /// PPO trained on one field (`nn_data_ppo<field>_<seed>`).
    Ppo,
    /// Robust PPO with memory, observing `[s_n, s_{n−1}]`
    /// (`nn_data_ppo_adv_double_<seed>_pro`).
    RobustMemory,
    /// Robust PPO without memory (`nn_data_ppo_adv_single_<seed>_pro`).
    Robust,
}

impl AuthorsMethod {
    /// All three, in the order of our tables.
    pub const ALL: [AuthorsMethod; 3] = [
        AuthorsMethod::Ppo,
        AuthorsMethod::RobustMemory,
        AuthorsMethod::Robust,
    ];

    /// The method's name in job ids and tables' files, e.g. `authors_ppo`.
    pub fn name(self) -> &'static str {
        match self {
            AuthorsMethod::Ppo => "authors_ppo",
            AuthorsMethod::RobustMemory => "authors_robust_memory",
            AuthorsMethod::Robust => "authors_robust",
        }
    }

    /// The method called `name`, if it is one of the authors'.
    pub fn from_name(name: &str) -> Option<AuthorsMethod> {
        AuthorsMethod::ALL.into_iter().find(|m| m.name() == name)
    }

    /// How tables call it.
    pub fn title(self) -> &'static str {
        match self {
            AuthorsMethod::Ppo => "Authors' PPO (released agents)",
            AuthorsMethod::RobustMemory => "Authors' robust PPO with memory (released agents)",
            AuthorsMethod::Robust => "Authors' robust PPO without memory (released agents)",
        }
    }

    /// The memory its agents observe with.
    pub fn memory(self) -> Memory {
        match self {
            AuthorsMethod::RobustMemory => Memory::State,
            AuthorsMethod::Ppo | AuthorsMethod::Robust => Memory::None,
        }
    }

    /// The name `main.py` gives the method in its file names.
    fn file_stem(self) -> &'static str {
        match self {
            AuthorsMethod::Ppo => "ppo",
            AuthorsMethod::RobustMemory => "ppo_adv_double",
            AuthorsMethod::Robust => "ppo_adv_single",
        }
    }

    /// The vehicle network of `seed` (trained on `field` for PPO, which must
    /// then be given) in the authors' `res/` folder.
    ///
    /// # Errors
    /// PPO without a field, or under a field the authors trained no PPO on.
    pub fn network_file(
        self,
        res: &Path,
        seed: u64,
        field: Option<&str>,
    ) -> Result<PathBuf, String> {
        Ok(res.join(match self {
            AuthorsMethod::Ppo => format!("nn_data_ppo{}_{seed}", authors_field(field)?),
            robust => format!("nn_data_{}_{seed}_pro", robust.file_stem()),
        }))
    }

    /// The authors' stored test episodes of `seed` under `field` (a label
    /// of ours).
    ///
    /// # Errors
    /// A field the authors did not test on.
    pub fn test_file(self, res: &Path, seed: u64, field: &str) -> Result<PathBuf, String> {
        Ok(res.join(format!(
            "data_test_{}_{seed}_{}.pickle",
            self.file_stem(),
            authors_field(Some(field))?
        )))
    }
}

impl fmt::Display for AuthorsMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The authors' name of one of the paper's four fields, given ours.
fn authors_field(field: Option<&str>) -> Result<&'static str, String> {
    match field {
        Some("swirl") => Ok("swirl"),
        Some("current_v") => Ok("current_v"),
        Some("current_h") => Ok("current_h"),
        Some("constant") => Ok("const"),
        Some(other) => Err(format!(
            "the authors released agents for the paper's four fields (swirl, current_v, current_h, constant) only, not `{other}`"
        )),
        None => Err("the authors' PPO agents are each trained on one field: name it".into()),
    }
}

/// The folder that holds the authors' files: `dir` itself, or its `res/`
/// (a clone of their repository).
///
/// # Errors
/// If neither holds the released networks.
pub fn authors_res(dir: &Path) -> Result<PathBuf, String> {
    let probe = |d: &Path| d.join("nn_data_pposwirl_0").exists();
    if probe(dir) {
        Ok(dir.to_owned())
    } else if probe(&dir.join("res")) {
        Ok(dir.join("res"))
    } else {
        Err(format!(
            "{}: neither it nor its res/ holds the authors' released networks (nn_data_pposwirl_0, ...); give a clone of jparras/robust_drl_navigation or its res/ folder",
            dir.display()
        ))
    }
}

/// The authors' network in a state dict read from a file, as our agent
/// (mean network `pi`, value network `v`, log-std; no observation
/// normalisation), for observations of `obs_dim` values.
///
/// # Errors
/// A tensor missing, of another shape than the layers around it give, left
/// over, or not finite; the first layer not taking `obs_dim` inputs.
pub fn agent_from_state_dict(
    tensors: &[(String, TorchTensor)],
    obs_dim: usize,
) -> Result<ActorCritic, String> {
    let find = |name: &str| -> Result<&TorchTensor, String> {
        tensors
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t)
            .ok_or_else(|| format!("it has no `{name}`"))
    };
    // The layers of `prefix` (a `Sequential` of Linear, Tanh, ...: its
    // linear layers are at even indices) with their (out, in) shapes.
    let layers = |prefix: &str| -> Result<Vec<(&TorchTensor, &TorchTensor)>, String> {
        let mut layers = Vec::new();
        let mut inputs = obs_dim;
        for k in (0..).step_by(2) {
            let weight_name = format!("{prefix}.{k}.weight");
            let Ok(weight) = find(&weight_name) else {
                break;
            };
            let bias = find(&format!("{prefix}.{k}.bias"))?;
            if weight.shape.len() != 2 || weight.shape[1] != inputs {
                return Err(format!(
                    "`{weight_name}` has shape {:?}, the layer takes {inputs} inputs (out × in in PyTorch's layout)",
                    weight.shape
                ));
            }
            if bias.shape != [weight.shape[0]] {
                return Err(format!(
                    "`{prefix}.{k}.bias` has shape {:?}, its layer has {} outputs",
                    bias.shape, weight.shape[0]
                ));
            }
            inputs = weight.shape[0];
            layers.push((weight, bias));
        }
        if layers.is_empty() {
            return Err(format!("it has no `{prefix}.0.weight`"));
        }
        Ok(layers)
    };
    let policy = layers("pi.mu_net")?;
    let value = layers("v.v_net")?;
    let widths = |layers: &[(&TorchTensor, &TorchTensor)]| -> Vec<usize> {
        layers.iter().map(|(w, _)| w.shape[0]).collect()
    };
    let (pi_widths, v_widths) = (widths(&policy), widths(&value));
    let act_dim = *pi_widths.last().expect("at least one layer");
    let hidden = &pi_widths[..pi_widths.len() - 1];
    if v_widths[..v_widths.len() - 1] != *hidden || v_widths.last() != Some(&1) {
        return Err(format!(
            "its value network has layers of {v_widths:?} outputs; ours needs the policy's hidden widths {hidden:?} and one output"
        ));
    }
    if act_dim != ACT_DIM {
        return Err(format!(
            "its policy has {act_dim} outputs, the vehicle acts in {}",
            ACT_DIM
        ));
    }
    let log_std = find("pi.log_std")?;
    if log_std.shape != [act_dim] {
        return Err(format!(
            "`pi.log_std` has shape {:?}, the policy has {act_dim} outputs",
            log_std.shape
        ));
    }
    let known = 1 + 2 * (policy.len() + value.len());
    if tensors.len() != known {
        let extra: Vec<&str> = tensors
            .iter()
            .map(|(n, _)| n.as_str())
            .filter(|n| {
                *n != "pi.log_std" && !n.starts_with("pi.mu_net.") && !n.starts_with("v.v_net.")
            })
            .collect();
        return Err(format!(
            "it holds {} tensors, the actor-critic {known}: {} are not the authors' MLPActorCritic's",
            tensors.len(),
            extra.join(", ")
        ));
    }
    if let Some((name, _)) = tensors
        .iter()
        .find(|(_, t)| t.data.iter().any(|v| !v.is_finite()))
    {
        return Err(format!("`{name}` holds values that are not finite"));
    }
    // The shapes are ours; the values are overwritten below.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut agent = ActorCritic::new(obs_dim, act_dim, hidden, 0.0, false, &mut rng);
    *agent.pi_params.value_mut(agent.log_std) = Tensor::from_fn(1, act_dim, |_, j| log_std.data[j]);
    let copy = |params: &mut Params<f32>, mlp: &Mlp, layers: &[(&TorchTensor, &TorchTensor)]| {
        for (linear, (weight, bias)) in mlp.layers.iter().zip(layers) {
            let (outputs, inputs) = (weight.shape[0], weight.shape[1]);
            // PyTorch's (out, in) row-major into our (in, out).
            *params.value_mut(linear.weight) =
                Tensor::from_fn(inputs, outputs, |i, o| weight.data[o * inputs + i]);
            *params.value_mut(linear.bias) = Tensor::from_fn(1, outputs, |_, o| bias.data[o]);
        }
    };
    copy(&mut agent.pi_params, &agent.policy, &policy);
    copy(&mut agent.v_params, &agent.value, &value);
    Ok(agent)
}

/// One of the authors' agents, imported: our agent, the environment it acts
/// in, and where it came from. Written by `cargo xtask import-authors`, it
/// loads wherever a checkpoint does ([`crate::load_agent`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImportedAgent {
    /// The method.
    pub method: AuthorsMethod,
    /// The authors' seed.
    pub seed: u64,
    /// The field a PPO agent was trained on (our label).
    pub field: Option<String>,
    /// The file it was read from (its name only).
    pub source: String,
    /// FNV-1a (64 bits, hex) of the source file's bytes.
    pub source_checksum: String,
    /// The environment: the paper's, with the method's memory and no field.
    pub env: EnvConfig,
    /// The agent.
    pub agent: ActorCritic,
}

impl ImportedAgent {
    /// Reads the network of `method`'s `seed` (PPO's trained on `field`)
    /// from the authors' `res` folder, for the environment `env` (the
    /// method's memory is set in it).
    ///
    /// # Errors
    /// The file is missing, is not a legacy state dict, or its network does
    /// not fit; the message names the file.
    pub fn read(
        res: &Path,
        method: AuthorsMethod,
        seed: u64,
        field: Option<&str>,
        env: &EnvConfig,
    ) -> Result<ImportedAgent, String> {
        let path = method.network_file(res, seed, field)?;
        let bytes = disturbances::read_input(&path)
            .map_err(|e| format!("{}: cannot read it ({e})", path.display()))?;
        let env = EnvConfig {
            memory: method.memory(),
            ..env.clone()
        };
        let tensors = parse_state_dict(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        let agent = agent_from_state_dict(&tensors, env.obs_dim())
            .map_err(|e| format!("{}: not the authors' actor-critic: {e}", path.display()))?;
        Ok(ImportedAgent {
            method,
            seed,
            field: field
                .filter(|_| method == AuthorsMethod::Ppo)
                .map(str::to_owned),
            source: path
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            source_checksum: ppo::fnv1a(&bytes),
            env,
            agent,
        })
    }

    /// Writes it to `path` atomically, with a checksum.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        ppo::save_checkpoint(path, IMPORTED_FORMAT, IMPORTED_VERSION, self)
    }

    /// Reads a file written by [`ImportedAgent::save`].
    pub fn load(path: &Path) -> Result<ImportedAgent, TrainError> {
        let imported: ImportedAgent =
            ppo::load_checkpoint(path, IMPORTED_FORMAT, IMPORTED_VERSION)?;
        let bad = |reason: String| ppo::bad_checkpoint(path, reason);
        imported.env.validate().map_err(|e| bad(e.to_string()))?;
        if imported.agent.obs_dim != imported.env.obs_dim() {
            return Err(bad(format!(
                "the agent observes {} values but the environment gives {}",
                imported.agent.obs_dim,
                imported.env.obs_dim()
            )));
        }
        if imported.agent.act_dim() != ppo::ACT_DIM {
            return Err(bad(format!(
                "the agent acts in {} dimensions, the vehicle's thrust has {}",
                imported.agent.act_dim(),
                ppo::ACT_DIM
            )));
        }
        imported
            .agent
            .check_usable()
            .map_err(|e| bad(format!("its policy's {e}")))?;
        Ok(imported)
    }
}

/// One episode of the authors' stored test results.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StoredEpisode {
    /// The undiscounted return.
    pub reward: f64,
    /// The discounted return (γ = 0.9999).
    pub discounted: f64,
    /// Its steps.
    pub steps: u32,
    /// Where it started, if the record holds it (the first entry of
    /// `states`, a NumPy array of four `f64`).
    pub start: Option<[f64; 4]>,
}

/// Reads the episodes of one of the authors' `data_test_*.pickle` files
/// (`{'test': [{'episode_reward', 'episode_reward_disc',
/// 'episode_timestaps', 'states', ...}, ...]}`).
///
/// # Errors
/// The file cannot be read, or is not such a record.
pub fn read_stored_test(path: &Path) -> Result<Vec<StoredEpisode>, String> {
    let error = |what: String| format!("{}: {what}", path.display());
    let bytes =
        disturbances::read_input(path).map_err(|e| error(format!("cannot read it ({e})")))?;
    let (value, _) = pickle::read(&bytes).map_err(|e| error(e.to_string()))?;
    let episodes = match value.get("test") {
        Some(Value::List(episodes)) => episodes,
        _ => {
            return Err(error(
                "no list under `test`: not one of the authors' test records".into(),
            ));
        }
    };
    let number = |episode: &Value, key: &str| -> Result<f64, String> {
        match episode.get(key) {
            Some(Value::Int(i)) => Ok(*i as f64),
            Some(Value::Float(f)) => Ok(*f),
            Some(other) => Err(format!("`{key}` is {}, not a number", other.kind())),
            None => Err(format!("no `{key}`")),
        }
    };
    episodes
        .iter()
        .enumerate()
        .map(|(i, episode)| {
            let episode = || -> Result<StoredEpisode, String> {
                Ok(StoredEpisode {
                    reward: number(episode, "episode_reward")?,
                    discounted: number(episode, "episode_reward_disc")?,
                    steps: number(episode, "episode_timestaps")? as u32,
                    start: match episode.get("states") {
                        Some(Value::List(states)) => states
                            .first()
                            .and_then(ndarray_f64)
                            .and_then(|v| v.get(..4)?.try_into().ok()),
                        _ => None,
                    },
                })
            };
            episode().map_err(|e| error(format!("episode {i}: {e}")))
        })
        .collect()
}

/// The values of a pickled little-endian `float64` NumPy array
/// (`numpy.core.multiarray._reconstruct` and its `BUILD` state).
fn ndarray_f64(value: &Value) -> Option<Vec<f64>> {
    let Value::Build { object, state } = value else {
        return None;
    };
    let Value::Call { callable, .. } = object.as_ref() else {
        return None;
    };
    if !callable.is_global("numpy.core.multiarray", "_reconstruct")
        && !callable.is_global("numpy._core.multiarray", "_reconstruct")
    {
        return None;
    }
    let Value::Tuple(state) = state.as_ref() else {
        return None;
    };
    // `numpy.dtype('f8', False, True)`, little-endian by its state where
    // it has one (a dtype fetched from the memo has none: see the module
    // notes of `pickle`).
    let is_f8 = |dtype: &Value| {
        let (call, state) = match dtype {
            Value::Build { object, state } => (object.as_ref(), Some(state.as_ref())),
            call => (call, None),
        };
        let f8 = matches!(call, Value::Call { callable, args }
            if callable.is_global("numpy", "dtype")
                && matches!(args.as_ref(), Value::Tuple(a) if a.first() == Some(&Value::Str("f8".into()))));
        let big_endian =
            matches!(state, Some(Value::Tuple(s)) if s.get(1) == Some(&Value::Str(">".into())));
        f8 && !big_endian
    };
    match state.as_slice() {
        [_, _, dtype, _, Value::Bytes(data)] if is_f8(dtype) => Some(
            data.chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect(),
        ),
        _ => None,
    }
}

/// How one imported agent's evaluation compares with the authors' own
/// stored test of it, on the same starts under the same field.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StoredComparison {
    /// The method.
    pub method: AuthorsMethod,
    /// The seed.
    pub seed: u64,
    /// The field (our label).
    pub field: String,
    /// How many of the stored episodes start where ours do (to 1e-9 m and
    /// m/s), of how many.
    pub same_starts: (usize, usize),
    /// The authors' stored discounted returns (sampled actions).
    pub theirs: MeanStd,
    /// The authors' stored undiscounted returns.
    pub theirs_undiscounted: MeanStd,
    /// Ours with sampled actions (our noise, [`crate::EVAL_NOISE_SEED`]).
    pub ours: MeanStd,
    /// Ours, undiscounted.
    pub ours_undiscounted: MeanStd,
    /// Ours with mean actions (deterministic).
    pub ours_mean_actions: MeanStd,
    /// `(ours − theirs) / sqrt(σ²_ours/n + σ²_theirs/n)`: how many standard
    /// errors the two sampled means are apart.
    pub z: f64,
}

/// Compares `imported` under `field` on `starts` (the paper's 100 test
/// starts) with the authors' stored test of the same agent in `res`.
///
/// # Errors
/// A stored file that does not read, holds another number of episodes than
/// `starts`, or an evaluation that fails.
pub fn compare_with_stored(
    res: &Path,
    imported: &ImportedAgent,
    field: &str,
    starts: &[dynamics::State],
) -> Result<StoredComparison, String> {
    let path = imported.method.test_file(res, imported.seed, field)?;
    let stored = read_stored_test(&path)?;
    if stored.len() != starts.len() {
        return Err(format!(
            "{}: {} episodes, the paper's test starts are {}",
            path.display(),
            stored.len(),
            starts.len()
        ));
    }
    let same = stored
        .iter()
        .zip(starts)
        .filter(|(episode, ours)| {
            episode.start.is_some_and(|s| {
                [ours.x, ours.y, ours.vx, ours.vy]
                    .iter()
                    .zip(s)
                    .all(|(a, b)| (a - b).abs() <= 1e-9)
            })
        })
        .count();
    let named = disturbances::Field::named(field).map_err(|e| format!("field `{field}`: {e}"))?;
    let env = imported.env.under(named);
    let run = |stochastic: bool| {
        crate::evaluate_agent_episodes(&imported.agent, starts, &env, stochastic)
            .map(|episodes| crate::EvalSummary::of(&episodes))
            .map_err(|e| format!("{} under {field}: {e}", imported.source))
    };
    let (sampled, mean) = (run(true)?, run(false)?);
    let theirs = MeanStd::of(stored.iter().map(|e| e.discounted));
    let n = starts.len() as f64;
    let spread = (sampled.discounted.std.powi(2) / n + theirs.std.powi(2) / n).sqrt();
    Ok(StoredComparison {
        method: imported.method,
        seed: imported.seed,
        field: field.to_owned(),
        same_starts: (same, stored.len()),
        theirs,
        theirs_undiscounted: MeanStd::of(stored.iter().map(|e| e.reward)),
        ours: sampled.discounted,
        ours_undiscounted: sampled.undiscounted,
        ours_mean_actions: mean.discounted,
        z: (sampled.discounted.mean - theirs.mean) / spread,
    })
}
