//! The interface PPO rolls out through: many environments stepped together.

use dynamics::BatchEnv;

/// A batch of environments stepped together with automatic reset, as
/// [`dynamics::BatchEnv`] does; PPO needs nothing else from an environment.
///
/// Observations are row-major `n_envs × obs_dim`, actions row-major
/// `n_envs × act_dim` (2 here). After [`VecEnv::step`], an environment whose
/// episode ended has already been reset: its row of the observations belongs to
/// the next episode, and [`VecEnv::final_observation`] holds the last one.
pub trait VecEnv {
    /// The number of environments.
    fn n_envs(&self) -> usize;
    /// The number of values in one observation.
    fn obs_dim(&self) -> usize;
    /// Writes the current observations, row-major.
    fn observations(&self, out: &mut [f32]);
    /// Steps every environment.
    fn step(&mut self, actions: &[f32]);
    /// The reward environment `i` got in the last step.
    fn reward(&self, i: usize) -> f32;
    /// Which environments ended their episode at the goal in the last step.
    fn terminated(&self) -> &[bool];
    /// Which environments were cut by the time limit in the last step.
    fn truncated(&self) -> &[bool];
    /// The last observation of the episode environment `i` ended in the last
    /// step, written into `out`.
    fn final_observation(&self, i: usize, out: &mut [f32]);
    /// The bound `b` where the environment clips each action component to
    /// `[−b, b]` before using it (the authors' bookkeeping stores the clipped
    /// action, [`crate::Compat::Authors`]); `None` where it does not clip.
    fn action_bound(&self) -> Option<f32>;
    /// Starts a new episode in every environment, as the authors' loop does
    /// at the end of each iteration.
    fn reset_all(&mut self);
}

impl VecEnv for BatchEnv {
    fn n_envs(&self) -> usize {
        BatchEnv::n_envs(self)
    }

    fn obs_dim(&self) -> usize {
        BatchEnv::obs_dim(self)
    }

    fn observations(&self, out: &mut [f32]) {
        self.observations_into(out);
    }

    fn step(&mut self, actions: &[f32]) {
        BatchEnv::step(self, actions);
    }

    fn reward(&self, _i: usize) -> f32 {
        dynamics::STEP_REWARD as f32
    }

    fn terminated(&self) -> &[bool] {
        BatchEnv::terminated(self)
    }

    fn truncated(&self) -> &[bool] {
        BatchEnv::truncated(self)
    }

    fn final_observation(&self, i: usize, out: &mut [f32]) {
        for (slot, value) in out.iter_mut().zip(BatchEnv::final_observation(self, i)) {
            *slot = *value as f32;
        }
    }

    fn action_bound(&self) -> Option<f32> {
        Some(dynamics::THRUST_LIMIT as f32)
    }

    fn reset_all(&mut self) {
        BatchEnv::reset_all(self);
    }
}
