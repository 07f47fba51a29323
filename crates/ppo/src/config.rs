//! The PPO configuration: one struct, a doc on every field, read from TOML.

use std::fmt;

use serde::{Deserialize, Serialize};

/// The most hidden layers a network may have.
const MAX_HIDDEN_LAYERS: usize = 16;
/// The widest hidden layer.
const MAX_HIDDEN_WIDTH: usize = 4096;
/// The most steps in one rollout.
const MAX_BATCH_SIZE: usize = 10_000_000;
/// The most memory a gradient step's activations may take, in GiB.
const MAX_ACTIVATION_GIB: f64 = 8.0;
/// The most training iterations (the paper's 2000 a few hundred times
/// over): a mistyped count is refused rather than run for years.
const MAX_ITERATIONS: u32 = 1_000_000;
/// The most gradient steps of one kind per iteration (Spinning Up's
/// `pi_iters`, `v_iters`) or passes over a rollout (`epochs`).
const MAX_UPDATE_PASSES: u32 = 10_000;

/// How an episode cut by the time limit is treated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeLimit {
    /// As the authors did: the value after the last step is 0, as if the task
    /// ended there.
    Terminal,
    /// Bootstrap with `V(final observation)`: the time limit is not part of the
    /// task (Spinning Up and SB3 do this for real time-outs).
    Bootstrap,
}

/// Whose rollout bookkeeping PPO follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Compat {
    /// The algorithm as published: the buffer stores the sampled action
    /// with its log-probability, episodes run on across iterations, and the
    /// cut bootstraps only episodes still running.
    #[default]
    Textbook,
    /// What the authors' code does (`ppo.py`, `ppo_adv.py`, `adv_envs.py`):
    /// the environment clips the sampled action in place, so the buffer
    /// holds the clipped action beside the log-probability of the unclipped
    /// sample (the ratio is not 1 at the first policy step); every
    /// environment is reset at the end of each iteration; and the cut
    /// bootstraps `V` of the last observation even after a terminal step.
    Authors,
}

impl Compat {
    /// Whether this is the default, textbook behaviour (which configs leave
    /// unwritten).
    pub fn is_textbook(&self) -> bool {
        *self == Compat::Textbook
    }
}

/// The target the value network regresses on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValueTarget {
    /// The discounted reward-to-go (Spinning Up).
    RewardToGo,
    /// `A_t + V(s_t)`, the TD(λ) return (CleanRL, SB3).
    LambdaReturn,
}

/// How the networks are updated from a rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Update {
    /// The authors' protocol (Spinning Up's PPO): full-batch policy steps that
    /// stop early once the approximate KL from the rollout's policy exceeds
    /// `1.5 × target_kl`, then full-batch value steps. No gradient clipping.
    SpinningUp {
        /// The most policy steps per iteration (authors: 80).
        pi_iters: u32,
        /// Value steps per iteration (authors: 80).
        v_iters: u32,
        /// The KL target; steps stop when approx-KL > 1.5 × this (authors: 0.01).
        target_kl: f64,
    },
    /// CleanRL/SB3-style: `epochs` passes over the rollout in `minibatches`
    /// shuffled minibatches, each step updating policy and value together.
    Minibatch {
        /// Passes over the rollout per iteration.
        epochs: u32,
        /// Minibatches per pass (the rollout must divide evenly).
        minibatches: usize,
        /// Clip the global gradient norm of each network to this (0: no clipping).
        max_grad_norm: f64,
        /// Stop the passes early when approx-KL exceeds this (0: never).
        target_kl: f64,
    },
}

/// Everything that defines a PPO run besides the environment. The default is
/// [`PpoConfig::fast`]; [`PpoConfig::spinning_up`] is the authors' protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Seeds network initialisation, action sampling, minibatch order and the
    /// environments' starts.
    pub seed: u64,
    /// Training iterations (the paper's epochs): collect a rollout, update.
    pub iterations: u32,
    /// Environments stepped in parallel.
    pub n_envs: usize,
    /// Steps per environment per iteration; a rollout holds `n_envs × n_steps`.
    pub n_steps: usize,
    /// Discount γ.
    pub gamma: f64,
    /// GAE's λ.
    pub gae_lambda: f64,
    /// The clip range ε of the ratio.
    pub clip_coef: f64,
    /// Hidden layer widths of both MLPs (tanh).
    pub hidden_sizes: Vec<usize>,
    /// The initial state-independent log standard deviation of the policy.
    pub log_std_init: f64,
    /// Scales the policy network's output layer after it is drawn (1, the
    /// default, leaves PyTorch's initialisation as it is; 0 starts the
    /// policy's mean at exactly zero for every observation, as residual
    /// learning on an action prior wants: the untrained vehicle then flies
    /// the prior). In [0, 1].
    #[serde(skip_serializing_if = "is_one")]
    pub policy_head_scale: f64,
    /// A floor for the policy's log-std, applied after every update (none:
    /// the std may shrink freely). Keeps a policy from collapsing by its own
    /// means, whatever its opponent does.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_std_min: Option<f64>,
    /// Adam's learning rate for the policy.
    pub pi_lr: f64,
    /// Adam's learning rate for the value function.
    pub vf_lr: f64,
    /// Decay both learning rates linearly to 0 over the run.
    pub anneal_lr: bool,
    /// Weight of the entropy bonus in the policy loss.
    pub ent_coef: f64,
    /// Rewards are multiplied by this before learning, so that values and
    /// their targets live on a scale the value network fits quickly (logged
    /// returns are unscaled).
    pub reward_scale: f64,
    /// Normalise advantages to mean 0 and (population) std 1 per batch.
    pub normalize_advantages: bool,
    /// Normalise observations by running mean and std (kept in checkpoints).
    pub normalize_observations: bool,
    /// How a time-limit cut is bootstrapped.
    pub time_limit: TimeLimit,
    /// What the value network regresses on.
    pub value_target: ValueTarget,
    /// The update scheme.
    pub update: Update,
    /// `"textbook"` (the default) or `"authors"`: the authors' rollout
    /// bookkeeping, clipped actions and all (see [`Compat`]).
    #[serde(skip_serializing_if = "Compat::is_textbook")]
    pub compat: Compat,
}

fn is_one(value: &f64) -> bool {
    *value == 1.0
}

impl Default for PpoConfig {
    fn default() -> PpoConfig {
        PpoConfig::fast()
    }
}

impl PpoConfig {
    /// The authors' protocol: Spinning Up's defaults with their changes
    /// (REFERENCE.md): 10000 steps per epoch from one environment, 80+80
    /// full-batch steps, the time limit treated as terminal, reward-to-go
    /// value targets, 2000 iterations.
    pub fn spinning_up() -> PpoConfig {
        PpoConfig {
            seed: 0,
            iterations: 2000,
            n_envs: 1,
            n_steps: 10_000,
            gamma: 0.9999,
            gae_lambda: 0.97,
            clip_coef: 0.2,
            hidden_sizes: vec![64, 64],
            log_std_init: -0.5,
            policy_head_scale: 1.0,
            log_std_min: None,
            pi_lr: 3e-4,
            vf_lr: 1e-3,
            anneal_lr: false,
            ent_coef: 0.0,
            reward_scale: 1.0,
            normalize_advantages: true,
            normalize_observations: false,
            time_limit: TimeLimit::Terminal,
            value_target: ValueTarget::RewardToGo,
            update: Update::SpinningUp {
                pi_iters: 80,
                v_iters: 80,
                target_kl: 0.01,
            },
            compat: Compat::Textbook,
        }
    }

    /// A faster configuration in the CleanRL/SB3 style: many environments,
    /// minibatch updates, time limits bootstrapped.
    pub fn fast() -> PpoConfig {
        PpoConfig {
            iterations: 100,
            n_envs: 50,
            n_steps: 200,
            pi_lr: 1e-3,
            vf_lr: 1e-3,
            anneal_lr: true,
            time_limit: TimeLimit::Bootstrap,
            value_target: ValueTarget::LambdaReturn,
            update: Update::Minibatch {
                epochs: 10,
                minibatches: 10,
                max_grad_norm: 0.5,
                target_kl: 0.0,
            },
            ..PpoConfig::spinning_up()
        }
    }

    /// The number of steps in one rollout (saturating: the bound on it is
    /// checked by [`PpoConfig::validate`]).
    pub fn batch_size(&self) -> usize {
        self.n_envs.saturating_mul(self.n_steps)
    }

    /// The rows one gradient step processes: the whole rollout, or a
    /// minibatch of it.
    fn update_rows(&self) -> usize {
        match self.update {
            Update::SpinningUp { .. } => self.batch_size(),
            Update::Minibatch { minibatches, .. } => self.batch_size() / minibatches.max(1),
        }
    }

    /// An upper estimate of the memory a gradient step's activations take:
    /// per row, every hidden value of both networks in `f32`, kept by the
    /// tape with its pre-activation, gradient and scratch (four copies).
    fn activation_bytes(&self) -> u128 {
        let hidden: u128 = self.hidden_sizes.iter().map(|&w| w as u128).sum();
        self.update_rows() as u128 * hidden * 4 * 4 * 2
    }

    /// Checks every field; training calls this before it starts.
    pub fn validate(&self) -> Result<(), PpoConfigError> {
        let invalid = |parameter: &'static str, requirement: &'static str, value: String| {
            Err(PpoConfigError {
                parameter,
                requirement,
                value,
            })
        };
        let unit = |value: f64| value.is_finite() && (0.0..=1.0).contains(&value);
        let positive = |value: f64| value.is_finite() && value > 0.0;
        let non_negative = |value: f64| value.is_finite() && value >= 0.0;
        if !(1..=MAX_ITERATIONS).contains(&self.iterations) {
            return invalid(
                "iterations",
                "from 1 to 1000000",
                self.iterations.to_string(),
            );
        }
        if self.n_envs == 0 {
            return invalid("n_envs", "at least 1", "0".into());
        }
        if self.n_steps == 0 {
            return invalid("n_steps", "at least 1", "0".into());
        }
        if !unit(self.gamma) {
            return invalid("gamma", "in [0, 1]", self.gamma.to_string());
        }
        if !unit(self.gae_lambda) {
            return invalid("gae_lambda", "in [0, 1]", self.gae_lambda.to_string());
        }
        if !positive(self.clip_coef) {
            return invalid(
                "clip_coef",
                "positive and finite",
                self.clip_coef.to_string(),
            );
        }
        if self.hidden_sizes.contains(&0)
            || self.hidden_sizes.len() > MAX_HIDDEN_LAYERS
            || self.hidden_sizes.iter().any(|&w| w > MAX_HIDDEN_WIDTH)
        {
            return invalid(
                "hidden_sizes",
                "at most 16 layers of widths from 1 to 4096",
                format!("{:?}", self.hidden_sizes),
            );
        }
        if self.batch_size() > MAX_BATCH_SIZE {
            return invalid(
                "n_envs × n_steps",
                "at most 10000000 steps per rollout",
                format!("{} × {}", self.n_envs, self.n_steps),
            );
        }
        let gib = self.activation_bytes() as f64 / f64::from(1u32 << 30);
        if gib > MAX_ACTIVATION_GIB {
            return invalid(
                "hidden_sizes",
                "small enough that a batch's activations fit in 8 GiB",
                format!(
                    "{:?} ({gib:.1} GiB for batches of {} rows)",
                    self.hidden_sizes,
                    self.update_rows()
                ),
            );
        }
        let log_std = |value: f64| value.is_finite() && (-20.0..=5.0).contains(&value);
        if !log_std(self.log_std_init) {
            return invalid(
                "log_std_init",
                "in [-20, 5] (a std from 2e-9 to 148)",
                self.log_std_init.to_string(),
            );
        }
        if !unit(self.policy_head_scale) {
            return invalid(
                "policy_head_scale",
                "in [0, 1]",
                self.policy_head_scale.to_string(),
            );
        }
        if let Some(floor) = self.log_std_min
            && !log_std(floor)
        {
            return invalid("log_std_min", "in [-20, 5]", floor.to_string());
        }
        if !positive(self.pi_lr) {
            return invalid("pi_lr", "positive and finite", self.pi_lr.to_string());
        }
        if !positive(self.vf_lr) {
            return invalid("vf_lr", "positive and finite", self.vf_lr.to_string());
        }
        if !positive(self.reward_scale) {
            return invalid(
                "reward_scale",
                "positive and finite",
                self.reward_scale.to_string(),
            );
        }
        if !non_negative(self.ent_coef) {
            return invalid(
                "ent_coef",
                "non-negative and finite",
                self.ent_coef.to_string(),
            );
        }
        match self.update {
            Update::SpinningUp {
                pi_iters,
                v_iters,
                target_kl,
            } => {
                let passes = 1..=MAX_UPDATE_PASSES;
                if !passes.contains(&pi_iters) || !passes.contains(&v_iters) {
                    return invalid(
                        "update.pi_iters/v_iters",
                        "each from 1 to 10000",
                        format!("{pi_iters}/{v_iters}"),
                    );
                }
                if !positive(target_kl) {
                    return invalid(
                        "update.target_kl",
                        "positive and finite",
                        target_kl.to_string(),
                    );
                }
            }
            Update::Minibatch {
                epochs,
                minibatches,
                max_grad_norm,
                target_kl,
            } => {
                if !(1..=MAX_UPDATE_PASSES).contains(&epochs) {
                    return invalid("update.epochs", "from 1 to 10000", epochs.to_string());
                }
                if minibatches == 0 || !self.batch_size().is_multiple_of(minibatches) {
                    return invalid(
                        "update.minibatches",
                        "at least 1 and a divisor of n_envs × n_steps",
                        format!("{minibatches} (n_envs × n_steps = {})", self.batch_size()),
                    );
                }
                if !non_negative(max_grad_norm) {
                    return invalid(
                        "update.max_grad_norm",
                        "non-negative and finite",
                        max_grad_norm.to_string(),
                    );
                }
                if !non_negative(target_kl) {
                    return invalid(
                        "update.target_kl",
                        "non-negative and finite",
                        target_kl.to_string(),
                    );
                }
            }
        }
        Ok(())
    }
}

/// A [`PpoConfig`] field out of its range.
#[derive(Debug, Clone, PartialEq)]
pub struct PpoConfigError {
    /// The config key.
    pub parameter: &'static str,
    /// What the value must be.
    pub requirement: &'static str,
    /// The value given, as text.
    pub value: String,
}

impl fmt::Display for PpoConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "ppo config: `{}` must be {}, got {}",
            self.parameter, self.requirement, self.value
        )
    }
}

impl std::error::Error for PpoConfigError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_round_trip_through_toml() {
        for config in [PpoConfig::spinning_up(), PpoConfig::fast()] {
            config.validate().unwrap();
            let text = toml::to_string(&config).unwrap();
            assert_eq!(
                toml::from_str::<PpoConfig>(&text).unwrap(),
                config,
                "{text}"
            );
        }
    }

    #[test]
    fn toml_overrides_the_defaults() {
        let config: PpoConfig = toml::from_str(
            "seed = 3\niterations = 7\n[update]\nmode = \"spinning-up\"\npi_iters = 5\nv_iters = 6\ntarget_kl = 0.02\n",
        )
        .unwrap();
        assert_eq!(config.seed, 3);
        assert_eq!(config.iterations, 7);
        assert_eq!(
            config.update,
            Update::SpinningUp {
                pi_iters: 5,
                v_iters: 6,
                target_kl: 0.02
            }
        );
        assert_eq!(config.n_envs, PpoConfig::fast().n_envs);
    }

    #[test]
    fn unknown_keys_and_modes_are_refused() {
        let err = toml::from_str::<PpoConfig>("gamma = 0.9\nlearning_rate = 1.0\n").unwrap_err();
        assert!(
            err.to_string().contains("unknown field `learning_rate`"),
            "{err}"
        );
        let err = toml::from_str::<PpoConfig>("[update]\nmode = \"trpo\"\n").unwrap_err();
        assert!(err.to_string().contains("unknown variant `trpo`"), "{err}");
        let err = toml::from_str::<PpoConfig>(
            "[update]\nmode = \"minibatch\"\nepochs = 1\nminibatches = 1\nmax_grad_norm = 0.5\ntarget_kl = 0\nlr = 3\n",
        )
        .unwrap_err();
        assert!(err.to_string().contains("unknown field `lr`"), "{err}");
    }

    #[test]
    fn impossible_values_are_refused_by_name() {
        let cases = [
            (
                PpoConfig {
                    gamma: 1.5,
                    ..PpoConfig::fast()
                },
                "ppo config: `gamma` must be in [0, 1], got 1.5",
            ),
            (
                PpoConfig {
                    n_envs: 0,
                    ..PpoConfig::fast()
                },
                "ppo config: `n_envs` must be at least 1, got 0",
            ),
            (
                PpoConfig {
                    pi_lr: f64::NAN,
                    ..PpoConfig::fast()
                },
                "ppo config: `pi_lr` must be positive and finite, got NaN",
            ),
            (
                PpoConfig {
                    hidden_sizes: vec![64, 0],
                    ..PpoConfig::fast()
                },
                "ppo config: `hidden_sizes` must be at most 16 layers of widths from 1 to 4096, got [64, 0]",
            ),
            (
                PpoConfig {
                    hidden_sizes: vec![100_000, 100_000],
                    ..PpoConfig::fast()
                },
                "ppo config: `hidden_sizes` must be at most 16 layers of widths from 1 to 4096, got [100000, 100000]",
            ),
            (
                PpoConfig {
                    hidden_sizes: vec![usize::MAX],
                    ..PpoConfig::fast()
                },
                "ppo config: `hidden_sizes` must be at most 16 layers of widths from 1 to 4096, got [18446744073709551615]",
            ),
            (
                PpoConfig {
                    hidden_sizes: vec![4096; 16],
                    ..PpoConfig::spinning_up()
                },
                "ppo config: `hidden_sizes` must be small enough that a batch's activations fit in 8 GiB, got [4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096, 4096] (19.5 GiB for batches of 10000 rows)",
            ),
            (
                PpoConfig {
                    log_std_init: 100.0,
                    ..PpoConfig::fast()
                },
                "ppo config: `log_std_init` must be in [-20, 5] (a std from 2e-9 to 148), got 100",
            ),
            (
                PpoConfig {
                    policy_head_scale: -0.5,
                    ..PpoConfig::fast()
                },
                "ppo config: `policy_head_scale` must be in [0, 1], got -0.5",
            ),
            (
                PpoConfig {
                    n_envs: usize::MAX,
                    ..PpoConfig::fast()
                },
                "ppo config: `n_envs × n_steps` must be at most 10000000 steps per rollout, got 18446744073709551615 × 200",
            ),
            (
                PpoConfig {
                    n_envs: 3,
                    n_steps: 7,
                    ..PpoConfig::fast()
                },
                "ppo config: `update.minibatches` must be at least 1 and a divisor of n_envs × n_steps, got 10 (n_envs × n_steps = 21)",
            ),
            // Counts that would run for years.
            (
                PpoConfig {
                    iterations: u32::MAX,
                    ..PpoConfig::fast()
                },
                "ppo config: `iterations` must be from 1 to 1000000, got 4294967295",
            ),
            (
                PpoConfig {
                    update: Update::Minibatch {
                        epochs: 10_001,
                        minibatches: 10,
                        max_grad_norm: 0.5,
                        target_kl: 0.0,
                    },
                    ..PpoConfig::fast()
                },
                "ppo config: `update.epochs` must be from 1 to 10000, got 10001",
            ),
            (
                PpoConfig {
                    update: Update::SpinningUp {
                        pi_iters: 80,
                        v_iters: u32::MAX,
                        target_kl: 0.01,
                    },
                    ..PpoConfig::spinning_up()
                },
                "ppo config: `update.pi_iters/v_iters` must be each from 1 to 10000, got 80/4294967295",
            ),
        ];
        for (config, message) in cases {
            assert_eq!(config.validate().unwrap_err().to_string(), message);
        }
    }
}
