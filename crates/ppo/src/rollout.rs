//! Collecting a rollout: `n_steps` steps of every environment, with what PPO
//! needs to learn from them.

use nn::Tensor;
use rand::Rng;

use crate::agent::ActorCritic;
use crate::config::{Compat, TimeLimit};
use crate::vec_env::VecEnv;

/// The experience of one iteration, time-major: entry `t * n_envs + i` is step
/// `t` of environment `i`.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// Environments stepped.
    pub n_envs: usize,
    /// Steps per environment.
    pub n_steps: usize,
    /// The network inputs (normalised observations if the agent normalises),
    /// `n_envs·n_steps × obs_dim`.
    pub inputs: Tensor<f32>,
    /// The sampled actions, `n_envs·n_steps × act_dim` (clipped to the
    /// environment's bound under [`Compat::Authors`]).
    pub actions: Tensor<f32>,
    /// `log π_old(a | s)` of the sample (before any clipping).
    pub log_probs: Vec<f32>,
    /// `V_old(s)`.
    pub values: Vec<f32>,
    /// The reward of each step.
    pub rewards: Vec<f32>,
    /// The value of what follows each step (see
    /// [`crate::compute_advantages`]): `V(s_{t+1})` inside an episode, 0 after
    /// a termination (and after a truncation under [`TimeLimit::Terminal`]),
    /// `V(final observation)` after a bootstrapped truncation, `V(s_T)` at the
    /// cut (under [`Compat::Authors`], `V` of the episode's last observation
    /// where it ended on the last step).
    pub next_values: Vec<f32>,
    /// Whether the episode ended with the step.
    pub episode_ended: Vec<bool>,
    /// The episodes that ended during the rollout.
    pub episodes: Vec<EpisodeRecord>,
}

/// An episode that ended during a rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeRecord {
    /// The sum of its rewards (counting only steps inside this and earlier
    /// rollouts of the run).
    pub episode_return: f64,
    /// Its length in steps.
    pub length: u32,
    /// Whether it ended at the goal (`terminated`).
    pub reached: bool,
}

/// The running sums of the episodes in progress, carried from one rollout to
/// the next so that episodes cut by a rollout's end are counted whole.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeTracker {
    returns: Vec<f64>,
    lengths: Vec<u32>,
}

impl EpisodeTracker {
    /// A tracker for `n_envs` environments that have just been reset.
    pub fn new(n_envs: usize) -> EpisodeTracker {
        EpisodeTracker {
            returns: vec![0.0; n_envs],
            lengths: vec![0; n_envs],
        }
    }

    /// Checks that a tracker read from a file is for `n_envs` environments.
    pub fn check(&self, n_envs: usize) -> Result<(), String> {
        if self.returns.len() != n_envs || self.lengths.len() != n_envs {
            return Err(format!(
                "the episode tracker holds {} returns and {} lengths for {n_envs} environments",
                self.returns.len(),
                self.lengths.len()
            ));
        }
        Ok(())
    }
}

/// Runs `agent` in `env` for `n_steps` steps of every environment, sampling
/// actions from `rng`, and records the rollout.
///
/// If the agent normalises observations, its statistics are updated with each
/// batch of observations before it acts on them. Under [`Compat::Authors`]
/// the rollout keeps the clipped actions, bootstraps the cut after a
/// terminal step too, and ends by resetting every environment (the episodes
/// it cuts are dropped from `tracker`, as the authors log only finished
/// ones).
pub fn collect_rollout<E: VecEnv + ?Sized, R: Rng + ?Sized>(
    agent: &mut ActorCritic,
    env: &mut E,
    tracker: &mut EpisodeTracker,
    n_steps: usize,
    time_limit: TimeLimit,
    compat: Compat,
    rng: &mut R,
) -> Rollout {
    let n_envs = env.n_envs();
    let obs_dim = env.obs_dim();
    assert_eq!(
        obs_dim, agent.obs_dim,
        "collect_rollout: the environment observes {obs_dim} values, the agent expects {}",
        agent.obs_dim
    );
    assert_eq!(
        tracker.returns.len(),
        n_envs,
        "collect_rollout: tracker is for another batch"
    );
    let total = n_envs * n_steps;
    let act_dim = agent.act_dim();
    let mut inputs = Vec::with_capacity(total * obs_dim);
    let mut actions = Vec::with_capacity(total * act_dim);
    let mut log_probs = Vec::with_capacity(total);
    let mut values = Vec::with_capacity(total);
    let mut rewards = Vec::with_capacity(total);
    let mut next_values = vec![0.0f32; total];
    let mut episode_ended: Vec<bool> = Vec::with_capacity(total);
    let mut episodes = Vec::new();

    let clip_bound = env.action_bound();
    let mut raw = vec![0.0f32; n_envs * obs_dim];
    let mut final_raw = vec![0.0f32; obs_dim];
    for t in 0..n_steps {
        env.observations(&mut raw);
        if let Some(norm) = agent.obs_norm.as_mut() {
            norm.update(&raw);
        }
        let input = agent.input(&raw);
        let out = agent.act(&input, rng);
        let step_values = out.values.as_slice();
        // The previous step's successors are this step's observations, where
        // the episode went on.
        if t > 0 {
            let base = (t - 1) * n_envs;
            for i in 0..n_envs {
                if !episode_ended[base + i] {
                    next_values[base + i] = step_values[i];
                }
            }
        }
        inputs.extend_from_slice(&input.to_row_major());
        let step_actions = out.actions.to_row_major();
        match (compat, clip_bound) {
            (Compat::Authors, Some(bound)) => {
                actions.extend(step_actions.iter().map(|&a| a.clamp(-bound, bound)))
            }
            _ => actions.extend_from_slice(&step_actions),
        }
        log_probs.extend_from_slice(out.log_probs.as_slice());
        values.extend_from_slice(step_values);

        env.step(&step_actions);

        let base = t * n_envs;
        let mut bootstrap_rows: Vec<usize> = Vec::new();
        let mut bootstrap_obs: Vec<f32> = Vec::new();
        for i in 0..n_envs {
            let reward = env.reward(i);
            rewards.push(reward);
            tracker.returns[i] += f64::from(reward);
            tracker.lengths[i] += 1;
            let terminated = env.terminated()[i];
            let truncated = env.truncated()[i];
            episode_ended.push(terminated || truncated);
            if terminated || truncated {
                episodes.push(EpisodeRecord {
                    episode_return: tracker.returns[i],
                    length: tracker.lengths[i],
                    reached: terminated,
                });
                tracker.returns[i] = 0.0;
                tracker.lengths[i] = 0;
            }
            if truncated && time_limit == TimeLimit::Bootstrap {
                env.final_observation(i, &mut final_raw);
                bootstrap_rows.push(base + i);
                bootstrap_obs.extend_from_slice(&final_raw);
            }
        }
        if !bootstrap_rows.is_empty() {
            let final_values = agent.values(&agent.input(&bootstrap_obs));
            for (row, value) in bootstrap_rows.iter().zip(final_values.as_slice()) {
                next_values[*row] = *value;
            }
        }
    }
    // The cut: bootstrap every episode still running from its current state;
    // the authors' loop bootstraps one that just ended too, from its last
    // observation, then resets every environment.
    env.observations(&mut raw);
    let base = (n_steps - 1) * n_envs;
    if compat == Compat::Authors {
        for i in 0..n_envs {
            if episode_ended[base + i] {
                env.final_observation(i, &mut final_raw);
                raw[i * obs_dim..(i + 1) * obs_dim].copy_from_slice(&final_raw);
            }
        }
    }
    let last_values = agent.values(&agent.input(&raw));
    for i in 0..n_envs {
        if !episode_ended[base + i] || compat == Compat::Authors {
            next_values[base + i] = last_values.as_slice()[i];
        }
    }
    if compat == Compat::Authors {
        env.reset_all();
        *tracker = EpisodeTracker::new(n_envs);
    }

    Rollout {
        n_envs,
        n_steps,
        inputs: Tensor::from_row_major(total, obs_dim, &inputs),
        actions: Tensor::from_row_major(total, act_dim, &actions),
        log_probs,
        values,
        rewards,
        next_values,
        episode_ended,
        episodes,
    }
}
