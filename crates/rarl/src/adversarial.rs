//! The two-player environment: the vehicle and nature act on one batch, and
//! whichever is learning sees the other as part of the environment.

use dynamics::BatchEnv;
use ppo::{ACT_DIM, ActorCritic, VecEnv};
use rand_chacha::ChaCha8Rng;

use crate::nature::{Parametrisation, Push};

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
/// does. Nature's raw action `a` becomes the disturbance through its [`Push`]
/// (the paper's: `unit_heading(a, NATURE_LIMIT)`, clipped to ±0.5 and scaled
/// to length 0.5), which replaces the field in eq. (1), or adds to it where
/// the environment has one (a field of its config, or domain
/// randomisation's: nature on top of the sea). With persistence ρ the
/// disturbance follows the pushes, `d_n = ρ d_{n−1} + (1 − ρ) push_n`, from
/// the first push of each episode; `d_{n−1}` lives in the caller's buffer, so
/// that it carries over from one rollout to the next.
pub struct AdversarialEnv<'a> {
    batch: &'a mut BatchEnv,
    opponent: &'a ActorCritic,
    opponent_rng: &'a mut ChaCha8Rng,
    role: Role,
    push: Push,
    last: Option<&'a mut Vec<f64>>,
    raw: Vec<f32>,
    disturbances: Vec<f64>,
}

impl<'a> AdversarialEnv<'a> {
    /// `batch` seen by the player in `role`, with `opponent` acting from
    /// `opponent_rng`, and the paper's nature.
    pub fn new(
        batch: &'a mut BatchEnv,
        opponent: &'a ActorCritic,
        opponent_rng: &'a mut ChaCha8Rng,
        role: Role,
    ) -> AdversarialEnv<'a> {
        let raw = vec![0.0; batch.n_envs() * batch.obs_dim()];
        let disturbances = vec![0.0; batch.n_envs() * 2];
        AdversarialEnv {
            batch,
            opponent,
            opponent_rng,
            role,
            push: Push::PAPER,
            last: None,
            raw,
            disturbances,
        }
    }

    /// The same with nature pushing by `push`; `last` keeps the disturbance
    /// of each environment's last step (`n_envs × 2`, resized if it is not),
    /// needed when the push persists.
    pub fn with_push(mut self, push: Push, last: &'a mut Vec<f64>) -> AdversarialEnv<'a> {
        last.resize(self.batch.n_envs() * 2, 0.0);
        self.push = push;
        self.last = Some(last);
        self
    }

    /// Nature's actions (row-major, `act_dim` per row) as this step's
    /// disturbances, into `self.disturbances`.
    fn disturb(&mut self, nature_actions: &[f32]) {
        let n_envs = self.batch.n_envs();
        let act_dim = nature_actions.len() / n_envs;
        let rho = self.push.persistence;
        for i in 0..n_envs {
            let state = self.batch.state(i);
            let mut d = self.push.push(
                &nature_actions[i * act_dim..(i + 1) * act_dim],
                state.x,
                state.y,
            );
            if rho > 0.0 {
                let last = self
                    .last
                    .as_deref_mut()
                    .expect("a persistent push keeps its last");
                // The first step of an episode starts from its first push.
                if self.batch.steps()[i] > 0 {
                    d = persistent_push(rho, [last[2 * i], last[2 * i + 1]], d);
                }
                last[2 * i..2 * i + 2].copy_from_slice(&d);
            }
            self.disturbances[2 * i..2 * i + 2].copy_from_slice(&d);
        }
    }
}

/// Nature's slowly changing push: the disturbance of a step after the
/// first of an episode, `d_n = ρ d_{n−1} + (1 − ρ) push_n`, from the last
/// step's disturbance `last` and this step's `push` (the first step's is
/// its push itself). `ρ` is [`crate::NatureConfig::persistence`].
#[inline]
pub fn persistent_push(rho: f64, last: [f64; 2], push: [f64; 2]) -> [f64; 2] {
    [
        rho * last[0] + (1.0 - rho) * push[0],
        rho * last[1] + (1.0 - rho) * push[1],
    ]
}

/// The paper's nature's raw actions (row-major `n × 2`) as disturbances
/// ([`Push::PAPER`], which needs no position).
pub fn nature_disturbances(actions: &[f32]) -> Vec<f64> {
    actions
        .chunks_exact(ACT_DIM)
        .flat_map(|a| Push::PAPER.push(a, 0.0, 0.0))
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
        let vehicle_actions = match self.role {
            Role::Vehicle => {
                self.disturb(&opponent_actions);
                actions
            }
            Role::Nature => {
                self.disturb(actions);
                &opponent_actions
            }
        };
        if self.batch.has_field() {
            self.batch
                .step_with_added_disturbance(vehicle_actions, &self.disturbances);
        } else {
            self.batch
                .step_with_disturbance(vehicle_actions, &self.disturbances);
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

    fn action_bound(&self) -> Option<f32> {
        match self.role {
            Role::Vehicle => Some(dynamics::THRUST_LIMIT as f32),
            Role::Nature => match self.push.parametrisation {
                Parametrisation::Vector => Some(self.push.budget as f32),
                Parametrisation::Angle => None,
            },
        }
    }

    fn reset_all(&mut self) {
        self.batch.reset_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_player_clips_to_its_own_bound() {
        // What the authors' bookkeeping stores: the vehicle's action clipped
        // to [−1, 1], the paper's nature's to [−0.5, 0.5], an angle never.
        use rand::SeedableRng;
        let mut batch = BatchEnv::new(dynamics::EnvConfig::default(), 2, 0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let opponent = ActorCritic::new(4, 2, &[4], 0.0, false, &mut rng);
        for (role, bound) in [(Role::Vehicle, Some(1.0)), (Role::Nature, Some(0.5))] {
            let env = AdversarialEnv::new(&mut batch, &opponent, &mut rng, role);
            assert_eq!(env.action_bound(), bound);
        }
        let angle = Push {
            parametrisation: Parametrisation::Angle,
            ..Push::PAPER
        };
        let mut last = Vec::new();
        let env = AdversarialEnv::new(&mut batch, &opponent, &mut rng, Role::Nature)
            .with_push(angle, &mut last);
        assert_eq!(env.action_bound(), None);
    }
}
