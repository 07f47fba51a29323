//! Learned agents as evaluation policies.

use dynamics::{EnvConfig, State};
use ppo::ActorCritic;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::eval::{Episode, PAPER_GAMMA, Policy, RolloutError, evaluate};

/// The seed of the action noise when an agent is evaluated with sampled
/// actions.
pub const EVAL_NOISE_SEED: u64 = 0x5EED_E7A1;

/// Evaluates `agent` from each of `starts` under `env` with the paper's γ:
/// with its mean action, or, if `stochastic`, sampling actions with noise
/// from [`EVAL_NOISE_SEED`].
///
/// # Errors
/// If the agent's action, or the state it leads to, stops being finite.
pub fn evaluate_agent_episodes(
    agent: &ActorCritic,
    starts: &[State],
    env: &EnvConfig,
    stochastic: bool,
) -> Result<Vec<Episode>, RolloutError> {
    evaluate(
        &mut AgentPolicy::new(agent, ActionMode::evaluation(stochastic)),
        starts,
        env,
        PAPER_GAMMA,
    )
}

/// As [`evaluate_agent_episodes`], keeping no trajectory
/// ([`crate::eval::evaluate_untraced`]): for summaries.
pub fn evaluate_agent_outcomes(
    agent: &ActorCritic,
    starts: &[State],
    env: &EnvConfig,
    stochastic: bool,
) -> Result<Vec<Episode>, RolloutError> {
    crate::eval::evaluate_untraced(
        &mut AgentPolicy::new(agent, ActionMode::evaluation(stochastic)),
        None,
        starts,
        env,
        PAPER_GAMMA,
    )
}

/// How a learned policy picks its action at evaluation.
#[derive(Debug, Clone)]
pub enum ActionMode {
    /// The mean of the Gaussian.
    Deterministic,
    /// A sample from it, drawn from this RNG (the authors' protocol).
    Stochastic(Box<ChaCha8Rng>),
}

impl ActionMode {
    /// The evaluation's: the mean, or, if `stochastic`, samples with noise
    /// from [`EVAL_NOISE_SEED`].
    pub fn evaluation(stochastic: bool) -> ActionMode {
        if stochastic {
            ActionMode::Stochastic(Box::new(ChaCha8Rng::seed_from_u64(EVAL_NOISE_SEED)))
        } else {
            ActionMode::Deterministic
        }
    }
}

/// An [`ActorCritic`] as a [`Policy`]: observations are cast to `f32` (and
/// normalised with the agent's frozen statistics, if it normalises).
#[derive(Debug, Clone)]
pub struct AgentPolicy<'a> {
    agent: &'a ActorCritic,
    mode: ActionMode,
    buffer: Vec<f32>,
}

impl<'a> AgentPolicy<'a> {
    /// `agent` acting in `mode`.
    pub fn new(agent: &'a ActorCritic, mode: ActionMode) -> AgentPolicy<'a> {
        AgentPolicy {
            agent,
            mode,
            buffer: Vec::new(),
        }
    }
}

impl Policy for AgentPolicy<'_> {
    fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
        assert_eq!(
            obs_dim, self.agent.obs_dim,
            "AgentPolicy: the environment observes {obs_dim} values, the agent expects {}",
            self.agent.obs_dim
        );
        self.buffer.clear();
        self.buffer.extend(observations.iter().map(|&v| v as f32));
        let input = self.agent.input(&self.buffer);
        let chosen = match &mut self.mode {
            ActionMode::Deterministic => self.agent.mean_action(&input),
            ActionMode::Stochastic(rng) => self.agent.sample_action(&input, rng),
        };
        for (slot, value) in actions.iter_mut().zip(chosen.to_row_major()) {
            *slot = f64::from(value);
        }
    }
}
