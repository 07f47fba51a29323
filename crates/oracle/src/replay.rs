//! Plans as a policy: replaying them in the evaluation protocol's lockstep.

use crate::planner::Plan;

/// Replays one plan per start as a batch policy, in the shape of the
/// evaluation protocol (`experiments::Policy::act`): each call receives the
/// observations of the episodes still running, in start order, and returns
/// their planned actions.
///
/// The plans are open-loop; the replay checks that every observation is the
/// state the plan expects (bit for bit), so a plan evaluated under another
/// environment or from other starts fails loudly instead of scoring wrongly.
///
/// ```
/// use disturbances::Field;
/// use dynamics::{EnvConfig, NavEnv, State};
/// use oracle::{Oracle, OracleOptions, PlanReplay};
///
/// let config = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
/// let start = State { x: 4.0, y: -2.0, vx: 0.0, vy: 0.0 };
/// let plan = Oracle::new(config.clone(), OracleOptions::default()).unwrap().plan(start);
/// let mut replay = PlanReplay::new(std::slice::from_ref(&plan));
/// let mut env = NavEnv::new(config, 0).unwrap();
/// let mut observation = env.reset_to(start);
/// let mut action = [0.0; 2];
/// loop {
///     replay.act(&observation, 4, &mut action);
///     let transition = env.step(action);
///     observation = transition.observation;
///     if transition.done() {
///         break;
///     }
/// }
/// assert_eq!(env.steps(), plan.steps);
/// ```
#[derive(Debug, Clone)]
pub struct PlanReplay {
    plans: Vec<Plan>,
    running: Vec<usize>,
    step_index: usize,
}

impl PlanReplay {
    /// A replay of `plans`, one per start, in start order.
    pub fn new(plans: &[Plan]) -> PlanReplay {
        PlanReplay {
            plans: plans.to_vec(),
            running: (0..plans.len()).collect(),
            step_index: 0,
        }
    }

    /// The plans it replays.
    pub fn plans(&self) -> &[Plan] {
        &self.plans
    }

    /// Writes the planned action of each running episode (rows of
    /// `observations`, `obs_dim` values each, the state first) into
    /// `actions` (two values per row), and advances one step.
    ///
    /// # Panics
    /// If the number of rows is not the number of episodes still running by
    /// the plans' lengths, or an observation is not the planned state.
    pub fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
        assert!(
            obs_dim >= 4,
            "PlanReplay::act: observations hold the state first, got obs_dim {obs_dim}"
        );
        let step_index = self.step_index;
        let plans = &self.plans;
        self.running
            .retain(|&i| plans[i].headings.len() > step_index);
        let rows = observations.len() / obs_dim;
        assert!(
            rows == self.running.len() && observations.len() == rows * obs_dim,
            "PlanReplay::act: step {step_index} has {} running plans, got {} values of observations ({obs_dim} per row)",
            self.running.len(),
            observations.len()
        );
        assert_eq!(
            actions.len(),
            2 * rows,
            "PlanReplay::act: two action values per observation row"
        );
        for (row, &i) in self.running.iter().enumerate() {
            let expected = plans[i].trajectory[step_index].to_array();
            let observed = &observations[row * obs_dim..row * obs_dim + 4];
            assert!(
                observed
                    .iter()
                    .zip(&expected)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "PlanReplay::act: plan {i} at step {step_index} expects state {expected:?}, observed {observed:?}"
            );
            actions[2 * row..2 * row + 2].copy_from_slice(&plans[i].headings[step_index]);
        }
        self.step_index += 1;
    }
}
