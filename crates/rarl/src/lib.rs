//! Robust adversarial reinforcement learning (Pinto et al., 2017) as the paper
//! adapts it: the vehicle and nature, two PPO agents with opposite rewards,
//! trained in turn, with or without memory of the previous state.
//!
//! - [`RarlTrainer`] runs the alternation: each iteration the vehicle learns
//!   against nature's fixed policy, then nature learns against the vehicle's.
//!   Its whole state (both players, both environment batches) checkpoints and
//!   resumes bit for bit.
//! - [`AdversarialEnv`] is the batch seen by one player, with the other acting
//!   inside it; nature's action becomes the disturbance of eq. (1), clipped to
//!   ±0.5 and scaled to length 0.5.
//! - [`NatureConfig`] gives nature settings of its own (entropy bonus,
//!   log-std bounds, parametrisation, budget, updates per vehicle update,
//!   persistence); without it nature is the paper's.
//! - [`angle_push`] is the other way to turn an action into a push: an angle
//!   measured from the direction away from the goal, of a given length (the
//!   worst-case attacker's parametrisation).
//!
//! Both players reuse `ppo`'s [`ppo::Learner`]: there is one PPO update in
//! the workspace. At test time the robust vehicle faces real fields, never
//! nature.
//!
//! ```
//! use dynamics::EnvConfig;
//! use ppo::PpoConfig;
//! use rarl::RarlTrainer;
//!
//! let env = EnvConfig { memory: dynamics::Memory::State, ..EnvConfig::default() };
//! let config = PpoConfig { iterations: 1, n_envs: 4, n_steps: 25, hidden_sizes: vec![8], ..PpoConfig::fast() };
//! let config = PpoConfig { update: ppo::Update::Minibatch { epochs: 1, minibatches: 2, max_grad_norm: 0.5, target_kl: 0.0 }, ..config };
//! let mut trainer = RarlTrainer::new(env, config).unwrap();
//! let [vehicle, nature] = trainer.iterate().unwrap();
//! assert_eq!((vehicle.iteration, nature.iteration), (1, 1));
//! assert_eq!(nature.env_steps, 200); // both phases' steps
//! assert!(trainer.is_done());
//! ```

mod adversarial;
mod nature;
mod train;

pub use adversarial::{AdversarialEnv, Role, nature_disturbances, persistent_push};
/// Re-exported from `dynamics`, where the push meets the environment.
pub use dynamics::angle_push;
pub use nature::{NatureConfig, NatureConfigError, Parametrisation, Push};
pub use train::{RARL_CHECKPOINT_FORMAT, RARL_CHECKPOINT_VERSION, RarlTrainer, rarl_seed_purpose};
