//! Robust adversarial training: the vehicle and nature in turn.

use std::path::Path;
use std::time::Instant;

use dynamics::{BatchEnv, EnvConfig};
use ppo::{
    ACT_DIM, ActorCritic, EpisodeTracker, IterationLog, Learner, PpoConfig, TrainError,
    derive_seed, seed_purpose,
};
use serde::{Deserialize, Serialize};

use crate::adversarial::{AdversarialEnv, Role};
use crate::nature::{NatureConfig, Push};

/// The name a robust-training checkpoint carries.
pub const RARL_CHECKPOINT_FORMAT: &str = "underwater-nav-rarl-checkpoint";
/// The checkpoint layout version.
pub const RARL_CHECKPOINT_VERSION: u32 = 1;

/// Seeds of the second player and of the second phase's environments,
/// derived from the run's seed like those of [`ppo::seed_purpose`].
pub mod rarl_seed_purpose {
    /// Nature's initialisation and sampling (the vehicle uses the run's seed).
    pub const NATURE: u64 = 101;
    /// The environments of nature's phase.
    pub const NATURE_ENV: u64 = 102;
}

/// Robust adversarial RL (Pinto et al., 2017) as the paper adapts it.
///
/// Each iteration has two phases:
/// 1. the vehicle collects `n_envs × n_steps` steps against nature's fixed
///    policy and updates;
/// 2. nature collects as many fresh steps against the vehicle's fixed policy
///    and updates, with the opposite reward (+1 per step).
///
/// Both players are PPO agents with the same hyperparameters (unless nature
/// has settings of its own, [`NatureConfig`]: then its entropy bonus, log-std
/// bounds, parametrisation, budget, number of updates and persistence are
/// its own); both act in both phases (sampling from their policies) and only
/// the one whose phase it is learns. Each phase has its own batch of
/// environments, which carries its episodes from one iteration to the next.
/// Both observe what `env_config.memory` says. The config's disturbance is
/// not used in training: nature replaces it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RarlTrainer {
    /// Both players' PPO config.
    pub config: PpoConfig,
    /// The environment (its `memory` flag matters; its field does not).
    pub env_config: EnvConfig,
    /// The vehicle (the protagonist).
    pub vehicle: Learner,
    /// Nature (the adversary).
    pub nature: Learner,
    /// Nature's own settings (`None`: the paper's nature).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nature_config: Option<NatureConfig>,
    vehicle_env: BatchEnv,
    nature_env: BatchEnv,
    vehicle_tracker: EpisodeTracker,
    nature_tracker: EpisodeTracker,
    /// Each phase's disturbance of the last step, per environment, for a
    /// persistent push.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    vehicle_pushes: Vec<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    nature_pushes: Vec<f64>,
    iteration: u32,
    env_steps: u64,
}

impl RarlTrainer {
    /// A fresh run of the paper's method; both configs are validated.
    pub fn new(env_config: EnvConfig, config: PpoConfig) -> Result<RarlTrainer, TrainError> {
        RarlTrainer::with_nature(env_config, config, None)
    }

    /// A fresh run with nature's own settings (`None`: the paper's nature).
    pub fn with_nature(
        env_config: EnvConfig,
        config: PpoConfig,
        nature_config: Option<NatureConfig>,
    ) -> Result<RarlTrainer, TrainError> {
        config.validate().map_err(TrainError::Config)?;
        if let Some(nature) = &nature_config {
            nature
                .validate()
                .map_err(|e| TrainError::Invalid(e.to_string()))?;
        }
        let batch = |purpose| {
            BatchEnv::new(
                env_config.clone(),
                config.n_envs,
                derive_seed(config.seed, purpose),
            )
            .map_err(TrainError::Env)
        };
        let obs_dim = env_config.obs_dim();
        Ok(RarlTrainer {
            vehicle: Learner::new(obs_dim, ACT_DIM, &config, config.seed),
            nature: Learner::new(
                obs_dim,
                nature_config
                    .as_ref()
                    .map_or(ACT_DIM, |n| n.parametrisation.act_dim()),
                &nature_ppo(&config, nature_config.as_ref()),
                derive_seed(config.seed, rarl_seed_purpose::NATURE),
            ),
            nature_config,
            vehicle_pushes: Vec::new(),
            nature_pushes: Vec::new(),
            vehicle_env: batch(seed_purpose::ENV)?,
            nature_env: batch(rarl_seed_purpose::NATURE_ENV)?,
            vehicle_tracker: EpisodeTracker::new(config.n_envs),
            nature_tracker: EpisodeTracker::new(config.n_envs),
            iteration: 0,
            env_steps: 0,
            config,
            env_config,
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

    /// The vehicle's agent.
    pub fn vehicle_agent(&self) -> &ActorCritic {
        &self.vehicle.agent
    }

    /// One iteration: the vehicle's phase, then nature's. Returns the two
    /// phases' logs, vehicle first. On error the trainer must not be saved.
    pub fn iterate(&mut self) -> Result<[IterationLog; 2], TrainError> {
        let iteration = self.iteration;
        let batch_size = self.config.batch_size() as u64;
        // Names the player in a divergence error.
        let diverged = |err: ppo::NonFinite, player: &'static str| TrainError::NonFinite {
            iteration: iteration + 1,
            player: Some(player),
            quantity: err.quantity,
            value: err.value,
        };

        // Phase 1: the vehicle learns against nature's fixed policy.
        let started = Instant::now();
        let push = Push::of(self.nature_config.as_ref(), iteration);
        let rollout = {
            let mut env = AdversarialEnv::new(
                &mut self.vehicle_env,
                &self.nature.agent,
                &mut self.nature.rng,
                Role::Vehicle,
            )
            .with_push(push, &mut self.vehicle_pushes);
            self.vehicle
                .collect(&mut env, &mut self.vehicle_tracker, &self.config)
        };
        let rollout_seconds = started.elapsed().as_secs_f64();
        let started = Instant::now();
        let info = self
            .vehicle
            .learn(&rollout, &self.config, iteration)
            .map_err(|e| diverged(e, "vehicle"))?;
        let vehicle_log = IterationLog::new(
            iteration + 1,
            self.env_steps + batch_size,
            &rollout,
            &info,
            (rollout_seconds, started.elapsed().as_secs_f64()),
        );

        // Phase 2: nature learns against the vehicle's fixed policy (as many
        // times as its settings say).
        let nature_config = nature_ppo(&self.config, self.nature_config.as_ref());
        let updates = self.nature_config.as_ref().map_or(1, |n| n.updates);
        let mut nature_log = None;
        for _ in 0..updates {
            let started = Instant::now();
            let rollout = {
                let mut env = AdversarialEnv::new(
                    &mut self.nature_env,
                    &self.vehicle.agent,
                    &mut self.vehicle.rng,
                    Role::Nature,
                )
                .with_push(push, &mut self.nature_pushes);
                self.nature
                    .collect(&mut env, &mut self.nature_tracker, &nature_config)
            };
            let rollout_seconds = started.elapsed().as_secs_f64();
            let started = Instant::now();
            let info = self
                .nature
                .learn(&rollout, &nature_config, iteration)
                .map_err(|e| diverged(e, "nature"))?;
            if let Some(bounds) = &self.nature_config {
                self.nature
                    .agent
                    .clamp_log_std(bounds.log_std_min, bounds.log_std_max);
            }
            self.env_steps += batch_size;
            nature_log = Some((
                rollout,
                info,
                rollout_seconds,
                started.elapsed().as_secs_f64(),
            ));
        }
        self.env_steps += batch_size;
        self.iteration += 1;
        let (rollout, info, rollout_seconds, update_seconds) =
            nature_log.expect("nature updates at least once");
        let nature_log = IterationLog::new(
            self.iteration,
            self.env_steps,
            &rollout,
            &info,
            (rollout_seconds, update_seconds),
        );
        Ok([vehicle_log, nature_log])
    }

    /// Writes the whole state (both players, both batches) atomically.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        ppo::save_checkpoint(path, RARL_CHECKPOINT_FORMAT, RARL_CHECKPOINT_VERSION, self)
    }

    /// Reads a state written by [`RarlTrainer::save`], refusing other files,
    /// corrupt ones and inconsistent states.
    pub fn load(path: &Path) -> Result<RarlTrainer, TrainError> {
        let bad = |reason: String| ppo::bad_checkpoint(path, reason);
        let trainer: RarlTrainer =
            ppo::load_checkpoint(path, RARL_CHECKPOINT_FORMAT, RARL_CHECKPOINT_VERSION)?;
        trainer.config.validate().map_err(|e| bad(e.to_string()))?;
        trainer
            .env_config
            .validate()
            .map_err(|e| bad(e.to_string()))?;
        let obs_dim = trainer.env_config.obs_dim();
        if let Some(nature) = &trainer.nature_config {
            nature.validate().map_err(|e| bad(e.to_string()))?;
        }
        let nature_act_dim = trainer
            .nature_config
            .as_ref()
            .map_or(ACT_DIM, |n| n.parametrisation.act_dim());
        if trainer.nature.agent.act_dim() != nature_act_dim
            || trainer.vehicle.agent.act_dim() != ACT_DIM
        {
            return Err(bad(
                "a player's action size does not fit its settings".into()
            ));
        }
        for (player, learner) in [("vehicle", &trainer.vehicle), ("nature", &trainer.nature)] {
            if learner.agent.obs_dim != obs_dim {
                return Err(bad(format!(
                    "the {player} observes {} values but the environment gives {obs_dim}",
                    learner.agent.obs_dim
                )));
            }
            learner
                .agent
                .check_usable()
                .map_err(|e| bad(format!("the {player}'s {e}")))?;
        }
        for env in [&trainer.vehicle_env, &trainer.nature_env] {
            if env.obs_dim() != obs_dim || env.n_envs() != trainer.config.n_envs {
                return Err(bad("an environment batch does not match the config".into()));
            }
            if env.config() != &trainer.env_config {
                return Err(bad(
                    "an environment batch's config differs from the run's".into()
                ));
            }
            env.check().map_err(bad)?;
        }
        for tracker in [&trainer.vehicle_tracker, &trainer.nature_tracker] {
            tracker.check(trainer.config.n_envs).map_err(bad)?;
        }
        let nature_config = nature_ppo(&trainer.config, trainer.nature_config.as_ref());
        trainer
            .vehicle
            .check(&trainer.config)
            .map_err(|e| bad(format!("the vehicle: {e}")))?;
        trainer
            .nature
            .check(&nature_config)
            .map_err(|e| bad(format!("nature: {e}")))?;
        if trainer.iteration > trainer.config.iterations {
            return Err(bad(format!(
                "it is at iteration {}, past its config's {} iterations",
                trainer.iteration, trainer.config.iterations
            )));
        }
        Ok(trainer)
    }
}

/// Nature's PPO config: the vehicle's, with nature's own entropy bonus when
/// it has settings of its own.
fn nature_ppo(config: &PpoConfig, nature: Option<&NatureConfig>) -> PpoConfig {
    match nature {
        None => config.clone(),
        Some(nature) => PpoConfig {
            ent_coef: nature.ent_coef,
            // The floor is the vehicle's; nature has its own bounds.
            log_std_min: None,
            ..config.clone()
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ppo::Update;

    fn small() -> PpoConfig {
        PpoConfig {
            seed: 4,
            iterations: 3,
            n_envs: 4,
            n_steps: 32,
            hidden_sizes: vec![8],
            update: Update::Minibatch {
                epochs: 1,
                minibatches: 2,
                max_grad_norm: 0.5,
                target_kl: 0.0,
            },
            ..PpoConfig::fast()
        }
    }

    #[test]
    fn each_phase_changes_only_the_learning_players_networks() {
        let env = EnvConfig {
            memory: dynamics::Memory::State,
            ..EnvConfig::default()
        };
        let mut trainer = RarlTrainer::new(env, small()).unwrap();
        let (vehicle_before, nature_before) =
            (trainer.vehicle.agent.clone(), trainer.nature.agent.clone());
        let nature_rng_before = trainer.nature.rng.clone();

        // Phase 1 alone: the vehicle's networks move, nature's do not (only
        // its RNG advances, because it acts).
        let mut env = AdversarialEnv::new(
            &mut trainer.vehicle_env,
            &trainer.nature.agent,
            &mut trainer.nature.rng,
            Role::Vehicle,
        );
        let rollout =
            trainer
                .vehicle
                .collect(&mut env, &mut trainer.vehicle_tracker, &trainer.config);
        trainer.vehicle.learn(&rollout, &trainer.config, 0).unwrap();
        assert!(trainer.vehicle.agent.pi_params != vehicle_before.pi_params);
        assert!(trainer.vehicle.agent.v_params != vehicle_before.v_params);
        assert!(trainer.nature.agent == nature_before);
        assert!(trainer.nature.rng != nature_rng_before);

        // Phase 2 alone: the reverse.
        let vehicle_after_phase_1 = trainer.vehicle.agent.clone();
        let mut env = AdversarialEnv::new(
            &mut trainer.nature_env,
            &trainer.vehicle.agent,
            &mut trainer.vehicle.rng,
            Role::Nature,
        );
        let rollout =
            trainer
                .nature
                .collect(&mut env, &mut trainer.nature_tracker, &trainer.config);
        // Nature is rewarded +1 per step.
        assert!(rollout.rewards.iter().all(|&r| r == 1.0));
        trainer.nature.learn(&rollout, &trainer.config, 0).unwrap();
        assert!(trainer.nature.agent.pi_params != nature_before.pi_params);
        assert!(trainer.vehicle.agent == vehicle_after_phase_1);
    }

    #[test]
    fn an_iteration_is_both_phases_in_order() {
        let mut trainer = RarlTrainer::new(EnvConfig::default(), small()).unwrap();
        let mut by_hand = trainer.clone();
        let [vehicle_log, nature_log] = trainer.iterate().unwrap();
        assert_eq!((vehicle_log.env_steps, nature_log.env_steps), (128, 256));

        let mut env = AdversarialEnv::new(
            &mut by_hand.vehicle_env,
            &by_hand.nature.agent,
            &mut by_hand.nature.rng,
            Role::Vehicle,
        );
        let rollout =
            by_hand
                .vehicle
                .collect(&mut env, &mut by_hand.vehicle_tracker, &by_hand.config);
        assert!(rollout.rewards.iter().all(|&r| r == -1.0));
        by_hand.vehicle.learn(&rollout, &by_hand.config, 0).unwrap();
        let mut env = AdversarialEnv::new(
            &mut by_hand.nature_env,
            &by_hand.vehicle.agent,
            &mut by_hand.vehicle.rng,
            Role::Nature,
        );
        let rollout =
            by_hand
                .nature
                .collect(&mut env, &mut by_hand.nature_tracker, &by_hand.config);
        by_hand.nature.learn(&rollout, &by_hand.config, 0).unwrap();
        assert!(trainer.vehicle == by_hand.vehicle && trainer.nature == by_hand.nature);
    }
}
