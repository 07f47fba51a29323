//! Proximal Policy Optimization for the navigation environment: the
//! actor-critic ([`ActorCritic`]), rollouts through any [`VecEnv`], GAE, the
//! authors' full-batch update and the minibatch one, and a resumable
//! [`Trainer`] whose checkpoints replay bit for bit. [`PpoConfig`] holds
//! every setting, the textbook bookkeeping or the authors' ([`Compat`]).

mod agent;
mod config;
mod files;
mod gae;
mod rollout;
#[cfg(test)]
#[path = "../../test_support/temp_dir.rs"]
mod temp_dir;
mod train;
mod update;
mod vec_env;

pub use agent::{ACT_DIM, ActOutput, ActorCritic, MAX_LOG_STD, RunningMeanStd};
pub use config::{Compat, PpoConfig, PpoConfigError, TimeLimit, Update, ValueTarget};
pub use files::{
    STALE_AFTER, bad_checkpoint, fnv1a, link_target, load_checkpoint, refuse_special_file,
    remove_temporaries, save_checkpoint, temporary_name, write_atomic,
};
pub use gae::{Advantages, compute_advantages};
pub use rollout::{EpisodeRecord, EpisodeTracker, Rollout, collect_rollout};
pub use train::{
    CHECKPOINT_FORMAT, CHECKPOINT_VERSION, IterationLog, LearnInfo, Learner, TrainError, Trainer,
    derive_seed, seed_purpose,
};
pub use update::{
    Batch, NonFinite, Optimizers, PolicyInfo, UpdateInfo, policy_loss, update, value_backward,
    value_loss,
};
pub use vec_env::VecEnv;
