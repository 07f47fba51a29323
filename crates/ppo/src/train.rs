//! The training loop: a [`Learner`] (agent, optimisers, RNG) that collects and
//! learns from rollouts of any [`VecEnv`], and a [`Trainer`] that runs it on a
//! [`BatchEnv`] with logs and exact checkpoints.

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use dynamics::{BatchEnv, ConfigError, EnvConfig};
use nn::{Adam, AdamConfig, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::agent::ActorCritic;
use crate::config::{PpoConfig, PpoConfigError, ValueTarget};
use crate::gae::compute_advantages;
use crate::rollout::{EpisodeTracker, Rollout, collect_rollout};
use crate::update::{Batch, NonFinite, Optimizers, UpdateInfo, update};
use crate::vec_env::VecEnv;

/// A seed for one purpose of a run, derived from the run's seed by SplitMix64,
/// so that the streams of a run (network initialisation, action sampling, the
/// environments' starts) never coincide.
pub fn derive_seed(seed: u64, purpose: u64) -> u64 {
    let mut z = seed ^ purpose.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The purposes of [`derive_seed`].
pub mod seed_purpose {
    /// Network initialisation.
    pub const INIT: u64 = 1;
    /// Action sampling and minibatch order.
    pub const SAMPLING: u64 = 2;
    /// The environments' starts.
    pub const ENV: u64 = 3;
}

/// One PPO agent with its optimisers and its RNG: everything that learns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Learner {
    /// The networks.
    pub agent: ActorCritic,
    /// Adam for each network.
    pub optimizers: Optimizers,
    /// Draws actions and minibatch orders.
    pub rng: ChaCha8Rng,
}

impl Learner {
    /// Checks that a learner read from a file is whole and fits `config`:
    /// its agent ([`ActorCritic::check`], already checked as it is read),
    /// an observation normaliser exactly when the config normalises, and
    /// each optimizer for its network's store ([`nn::Adam::check`]).
    pub fn check(&self, config: &PpoConfig) -> Result<(), String> {
        self.agent.check()?;
        if self.agent.obs_norm.is_some() != config.normalize_observations {
            return Err(format!(
                "the agent {} an observation normaliser but the config's `normalize_observations` is {}",
                if self.agent.obs_norm.is_some() {
                    "has"
                } else {
                    "lacks"
                },
                config.normalize_observations
            ));
        }
        self.optimizers
            .pi
            .check(&self.agent.pi_params)
            .map_err(|e| format!("the policy's optimizer: {e}"))?;
        self.optimizers
            .v
            .check(&self.agent.v_params)
            .map_err(|e| format!("the value network's optimizer: {e}"))
    }

    /// A fresh learner for observations of `obs_dim` values and actions of
    /// `act_dim` ([`crate::ACT_DIM`] for the vehicle). `seed` is the player's
    /// seed: initialisation and sampling use streams derived from it.
    pub fn new(obs_dim: usize, act_dim: usize, config: &PpoConfig, seed: u64) -> Learner {
        let mut init_rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, seed_purpose::INIT));
        let mut agent = ActorCritic::new(
            obs_dim,
            act_dim,
            &config.hidden_sizes,
            config.log_std_init,
            config.normalize_observations,
            &mut init_rng,
        );
        if config.policy_head_scale != 1.0 {
            agent.scale_policy_head(config.policy_head_scale as f32);
        }
        let adam = |lr| AdamConfig {
            lr,
            ..AdamConfig::default()
        };
        let optimizers = Optimizers {
            pi: Adam::new(adam(config.pi_lr), &agent.pi_params),
            v: Adam::new(adam(config.vf_lr), &agent.v_params),
        };
        Learner {
            agent,
            optimizers,
            rng: ChaCha8Rng::seed_from_u64(derive_seed(seed, seed_purpose::SAMPLING)),
        }
    }

    /// Collects one rollout of `config.n_steps` steps per environment.
    pub fn collect<E: VecEnv + ?Sized>(
        &mut self,
        env: &mut E,
        tracker: &mut EpisodeTracker,
        config: &PpoConfig,
    ) -> Rollout {
        collect_rollout(
            &mut self.agent,
            env,
            tracker,
            config.n_steps,
            config.time_limit,
            config.compat,
            &mut self.rng,
        )
    }

    /// The training batch of a rollout: GAE advantages (normalised if the
    /// config says so) and the config's value targets, with the explained
    /// variance of the rollout's values against those targets.
    pub fn batch(rollout: &Rollout, config: &PpoConfig) -> (Batch, f64) {
        let scaled: Vec<f32>;
        let rewards = if config.reward_scale == 1.0 {
            &rollout.rewards
        } else {
            let scale = config.reward_scale as f32;
            scaled = rollout.rewards.iter().map(|r| r * scale).collect();
            &scaled
        };
        let targets = compute_advantages(
            rollout.n_envs,
            rewards,
            &rollout.values,
            &rollout.next_values,
            &rollout.episode_ended,
            config.gamma,
            config.gae_lambda,
        );
        let mut advantages = targets.advantages;
        if config.normalize_advantages {
            normalize(&mut advantages);
        }
        let returns = match config.value_target {
            ValueTarget::RewardToGo => targets.rewards_to_go,
            ValueTarget::LambdaReturn => targets.lambda_returns,
        };
        let explained_variance = explained_variance(&rollout.values, &returns);
        let n = rollout.log_probs.len();
        let batch = Batch {
            inputs: rollout.inputs.clone(),
            actions: rollout.actions.clone(),
            log_probs: Tensor::from_col_major(n, 1, rollout.log_probs.clone()),
            advantages: Tensor::from_col_major(n, 1, advantages),
            returns: Tensor::from_col_major(n, 1, returns),
        };
        (batch, explained_variance)
    }

    /// Learns from `rollout`: advantages and targets ([`Learner::batch`]),
    /// then one update. `iteration` (0-based) sets the learning rates when
    /// they anneal.
    pub fn learn(
        &mut self,
        rollout: &Rollout,
        config: &PpoConfig,
        iteration: u32,
    ) -> Result<LearnInfo, NonFinite> {
        let (batch, explained_variance) = Learner::batch(rollout, config);
        let fraction = if config.anneal_lr {
            1.0 - f64::from(iteration) / f64::from(config.iterations)
        } else {
            1.0
        };
        self.optimizers.pi.set_lr(config.pi_lr * fraction);
        self.optimizers.v.set_lr(config.vf_lr * fraction);
        let update = update(
            &mut self.agent,
            &mut self.optimizers,
            &batch,
            &config.update,
            config.clip_coef,
            config.ent_coef,
            &mut self.rng,
        )?;
        if let Some(floor) = config.log_std_min {
            self.agent.clamp_log_std(floor, f64::INFINITY);
        }
        if !self.agent.is_finite() {
            return Err(NonFinite {
                quantity: "network parameters",
                value: f64::NAN,
            });
        }
        let log_std = self.agent.max_log_std();
        if log_std > crate::MAX_LOG_STD {
            return Err(NonFinite {
                quantity: "the policy's log-std, past the 20 beyond which its samples overflow,",
                value: log_std,
            });
        }
        Ok(LearnInfo {
            update,
            explained_variance,
        })
    }
}

/// What [`Learner::learn`] reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnInfo {
    /// The update's losses and statistics.
    pub update: UpdateInfo,
    /// `1 − Var(target − V) / Var(target)` of the rollout's values.
    pub explained_variance: f64,
}

/// Shifts and scales to mean 0 and population std 1 (Spinning Up's
/// normalisation), in `f64`.
fn normalize(values: &mut [f32]) {
    let n = values.len() as f64;
    let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    let var = values
        .iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / n;
    let std = var.sqrt().max(1e-8);
    for v in values {
        *v = ((f64::from(*v) - mean) / std) as f32;
    }
}

fn explained_variance(values: &[f32], targets: &[f32]) -> f64 {
    let target_var = variance(targets.iter().map(|&t| f64::from(t)));
    let residual_var = variance(
        targets
            .iter()
            .zip(values)
            .map(|(&t, &v)| f64::from(t) - f64::from(v)),
    );
    if target_var == 0.0 {
        f64::NAN
    } else {
        1.0 - residual_var / target_var
    }
}

/// The population variance.
fn variance(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = values.clone().count() as f64;
    let mean = values.clone().sum::<f64>() / n;
    values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n
}

/// One row of the training log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IterationLog {
    /// The iteration, from 1.
    pub iteration: u32,
    /// Environment steps taken so far in the run.
    pub env_steps: u64,
    /// Episodes that ended during this iteration's rollout.
    pub episodes: usize,
    /// Their mean undiscounted return (NaN if none ended).
    pub return_mean: f64,
    /// The lowest.
    pub return_min: f64,
    /// The highest.
    pub return_max: f64,
    /// Their mean length in steps.
    pub length_mean: f64,
    /// The share that reached the goal.
    pub success_rate: f64,
    /// Approximate KL(π_old ‖ π) at the last policy evaluation.
    pub approx_kl: f64,
    /// The policy's entropy.
    pub entropy: f64,
    /// The share of clipped ratios at the last policy evaluation.
    pub clip_frac: f64,
    /// The last policy loss.
    pub policy_loss: f64,
    /// The last value loss.
    pub value_loss: f64,
    /// Explained variance of the rollout's values.
    pub explained_variance: f64,
    /// Policy gradient steps applied.
    pub policy_steps: u32,
    /// Seconds spent collecting the rollout.
    pub rollout_seconds: f64,
    /// Seconds spent updating.
    pub update_seconds: f64,
}

impl IterationLog {
    /// The row for `rollout` and `info`.
    pub fn new(
        iteration: u32,
        env_steps: u64,
        rollout: &Rollout,
        info: &LearnInfo,
        seconds: (f64, f64),
    ) -> Self {
        let episodes = &rollout.episodes;
        let n = episodes.len();
        let returns = episodes.iter().map(|e| e.episode_return);
        let (return_mean, return_min, return_max, length_mean, success_rate) = if n == 0 {
            (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN)
        } else {
            (
                returns.clone().sum::<f64>() / n as f64,
                returns.clone().fold(f64::INFINITY, f64::min),
                returns.fold(f64::NEG_INFINITY, f64::max),
                episodes.iter().map(|e| f64::from(e.length)).sum::<f64>() / n as f64,
                episodes.iter().filter(|e| e.reached).count() as f64 / n as f64,
            )
        };
        IterationLog {
            iteration,
            env_steps,
            episodes: n,
            return_mean,
            return_min,
            return_max,
            length_mean,
            success_rate,
            approx_kl: info.update.policy.approx_kl,
            entropy: info.update.policy.entropy,
            clip_frac: info.update.policy.clip_frac,
            policy_loss: info.update.policy.loss,
            value_loss: info.update.value_loss,
            explained_variance: info.explained_variance,
            policy_steps: info.update.policy_steps,
            rollout_seconds: seconds.0,
            update_seconds: seconds.1,
        }
    }
}

/// Why training or a checkpoint failed.
#[derive(Debug)]
pub enum TrainError {
    /// The PPO config is invalid.
    Config(PpoConfigError),
    /// The environment config is invalid.
    Env(ConfigError),
    /// A loss, gradient or parameter stopped being finite.
    NonFinite {
        /// The iteration (from 1) that failed.
        iteration: u32,
        /// The player whose update failed, when there are several
        /// (`"vehicle"`, `"nature"`).
        player: Option<&'static str>,
        /// What was not finite.
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// A checkpoint could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A setting beside PPO's own (a second player's, say) is invalid; the
    /// message names it.
    Invalid(String),
    /// A checkpoint is corrupt or does not fit.
    BadCheckpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

impl fmt::Display for TrainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TrainError::Config(err) => err.fmt(f),
            TrainError::Env(err) => err.fmt(f),
            TrainError::NonFinite {
                iteration,
                player,
                quantity,
                value,
            } => {
                // "in the vehicle player's update: the policy's log-std ..." (the
                // player's name glued to the quantity read "vehicle the
                // policy's log-std").
                let player =
                    player.map_or(String::new(), |p| format!(" in the {p} player's update"));
                write!(
                    f,
                    "training diverged at iteration {iteration}{player}: {quantity} is {value}"
                )
            }
            TrainError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            TrainError::Invalid(message) => f.write_str(message),
            TrainError::BadCheckpoint { path, reason } => {
                write!(f, "checkpoint {} refused: {reason}", path.display())
            }
        }
    }
}

impl std::error::Error for TrainError {}

/// The name a checkpoint file carries, so that other JSON is refused.
pub const CHECKPOINT_FORMAT: &str = "underwater-nav-ppo-checkpoint";
/// The checkpoint layout version.
pub const CHECKPOINT_VERSION: u32 = 1;

/// A single PPO agent training on a [`BatchEnv`]. Its whole state serialises:
/// a run saved after any iteration and resumed ends bit-identical to one that
/// never stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trainer {
    /// The PPO config.
    pub config: PpoConfig,
    /// The environment config.
    pub env_config: EnvConfig,
    /// The agent and its optimisers.
    pub learner: Learner,
    env: BatchEnv,
    tracker: EpisodeTracker,
    iteration: u32,
    env_steps: u64,
}

impl Trainer {
    /// A fresh run; both configs are validated.
    pub fn new(env_config: EnvConfig, config: PpoConfig) -> Result<Trainer, TrainError> {
        config.validate().map_err(TrainError::Config)?;
        let env = BatchEnv::new(
            env_config.clone(),
            config.n_envs,
            derive_seed(config.seed, seed_purpose::ENV),
        )
        .map_err(TrainError::Env)?;
        Ok(Trainer {
            learner: Learner::new(env_config.obs_dim(), crate::ACT_DIM, &config, config.seed),
            tracker: EpisodeTracker::new(config.n_envs),
            env,
            config,
            env_config,
            iteration: 0,
            env_steps: 0,
        })
    }

    /// Iterations completed.
    pub fn iteration(&self) -> u32 {
        self.iteration
    }

    /// Whether `config.iterations` iterations are done.
    pub fn is_done(&self) -> bool {
        self.iteration >= self.config.iterations
    }

    /// The agent.
    pub fn agent(&self) -> &ActorCritic {
        &self.learner.agent
    }

    /// Runs one iteration: a rollout, then an update. On error the trainer
    /// must not be saved (its parameters may be partly updated).
    pub fn iterate(&mut self) -> Result<IterationLog, TrainError> {
        let started = Instant::now();
        let rollout = self
            .learner
            .collect(&mut self.env, &mut self.tracker, &self.config);
        let rollout_seconds = started.elapsed().as_secs_f64();
        let started = Instant::now();
        let info = self
            .learner
            .learn(&rollout, &self.config, self.iteration)
            .map_err(|err| TrainError::NonFinite {
                iteration: self.iteration + 1,
                player: None,
                quantity: err.quantity,
                value: err.value,
            })?;
        let update_seconds = started.elapsed().as_secs_f64();
        self.iteration += 1;
        self.env_steps += self.config.batch_size() as u64;
        Ok(IterationLog::new(
            self.iteration,
            self.env_steps,
            &rollout,
            &info,
            (rollout_seconds, update_seconds),
        ))
    }

    /// Writes the whole state to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        crate::save_checkpoint(path, CHECKPOINT_FORMAT, CHECKPOINT_VERSION, self)
    }

    /// Reads a state written by [`Trainer::save`], refusing files that are not
    /// checkpoints, are corrupt, or hold an inconsistent state.
    pub fn load(path: &Path) -> Result<Trainer, TrainError> {
        let bad = |reason: String| crate::bad_checkpoint(path, reason);
        let trainer: Trainer = crate::load_checkpoint(path, CHECKPOINT_FORMAT, CHECKPOINT_VERSION)?;
        trainer.config.validate().map_err(|e| bad(e.to_string()))?;
        trainer
            .env_config
            .validate()
            .map_err(|e| bad(e.to_string()))?;
        let obs_dim = trainer.env_config.obs_dim();
        if trainer.learner.agent.obs_dim != obs_dim || trainer.env.obs_dim() != obs_dim {
            return Err(bad(format!(
                "the agent observes {} values but the environment gives {obs_dim}",
                trainer.learner.agent.obs_dim
            )));
        }
        if trainer.env.n_envs() != trainer.config.n_envs {
            return Err(bad("the environment batch does not match `n_envs`".into()));
        }
        if trainer.env.config() != &trainer.env_config {
            return Err(bad(
                "the environment batch's config differs from the run's".into()
            ));
        }
        trainer.env.check().map_err(bad)?;
        trainer.tracker.check(trainer.config.n_envs).map_err(bad)?;
        trainer.learner.check(&trainer.config).map_err(bad)?;
        if trainer.iteration > trainer.config.iterations {
            return Err(bad(format!(
                "it is at iteration {}, past its config's {} iterations",
                trainer.iteration, trainer.config.iterations
            )));
        }
        trainer
            .learner
            .agent
            .check_usable()
            .map_err(|e| bad(format!("its policy's {e}")))?;
        Ok(trainer)
    }
}
