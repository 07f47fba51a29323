//! The two-player environment: the vehicle and nature act on one batch, and
//! whichever is learning sees the other as part of the environment.

use dynamics::{BatchEnv, NATURE_LIMIT, unit_heading};
use ppo::{ACT_DIM, ActorCritic, VecEnv};
use rand_chacha::ChaCha8Rng;

/// Which player is learning in an [`AdversarialEnv`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The vehicle learns; nature acts from its fixed policy. Reward −1 per step.
    Vehicle,
    /// Nature learns; the vehicle acts from its fixed policy. Reward +1 per
    /// step: the game is zero-sum.
    Nature,
}

/// A [`BatchEnv`] seen by one player, with the other player (the opponent)
/// acting inside it.
///
/// Both players observe the same observation. The opponent samples its action
/// from its (fixed) stochastic policy with its own RNG, as the authors' code
/// does. Nature's raw action `a` becomes the disturbance
/// `unit_heading(a, NATURE_LIMIT)` (clipped to ±0.5 and scaled to length 0.5),
/// which replaces the field in eq. (1).
pub struct AdversarialEnv<'a> {
    batch: &'a mut BatchEnv,
    opponent: &'a ActorCritic,
    opponent_rng: &'a mut ChaCha8Rng,
    role: Role,
    raw: Vec<f32>,
}

impl<'a> AdversarialEnv<'a> {
    /// `batch` seen by the player in `role`, with `opponent` acting from
    /// `opponent_rng`.
    pub fn new(
        batch: &'a mut BatchEnv,
        opponent: &'a ActorCritic,
        opponent_rng: &'a mut ChaCha8Rng,
        role: Role,
    ) -> AdversarialEnv<'a> {
        let raw = vec![0.0; batch.n_envs() * batch.obs_dim()];
        AdversarialEnv {
            batch,
            opponent,
            opponent_rng,
            role,
            raw,
        }
    }
}

/// Nature's raw actions (row-major `n × 2`) as disturbances.
pub fn nature_disturbances(actions: &[f32]) -> Vec<f64> {
    actions
        .chunks_exact(ACT_DIM)
        .flat_map(|a| unit_heading([f64::from(a[0]), f64::from(a[1])], NATURE_LIMIT))
        .collect()
}

impl VecEnv for AdversarialEnv<'_> {
    fn n_envs(&self) -> usize {
        self.batch.n_envs()
    }

    fn obs_dim(&self) -> usize {
        self.batch.obs_dim()
    }

    fn observations(&self, out: &mut [f32]) {
        self.batch.observations_into(out);
    }

    fn step(&mut self, actions: &[f32]) {
        // The opponent acts on the same observations the learner acted on.
        self.batch.observations_into(&mut self.raw);
        let opponent_actions = self
            .opponent
            .sample_action(&self.opponent.input(&self.raw), self.opponent_rng)
            .to_row_major();
        match self.role {
            Role::Vehicle => {
                let disturbances = nature_disturbances(&opponent_actions);
                self.batch.step_with_disturbance(actions, &disturbances);
            }
            Role::Nature => {
                let disturbances = nature_disturbances(actions);
                self.batch
                    .step_with_disturbance(&opponent_actions, &disturbances);
            }
        }
    }

    fn reward(&self, _i: usize) -> f32 {
        let vehicle_reward = dynamics::STEP_REWARD as f32;
        match self.role {
            Role::Vehicle => vehicle_reward,
            Role::Nature => -vehicle_reward,
        }
    }

    fn terminated(&self) -> &[bool] {
        self.batch.terminated()
    }

    fn truncated(&self) -> &[bool] {
        self.batch.truncated()
    }

    fn final_observation(&self, i: usize, out: &mut [f32]) {
        for (slot, value) in out.iter_mut().zip(self.batch.final_observation(i)) {
            *slot = *value as f32;
        }
    }
}
