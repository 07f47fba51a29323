//! Generalized Advantage Estimation over a rollout of many environments.

/// The targets computed from one rollout, time-major like its inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Advantages {
    /// GAE-λ advantages `A_t` (not normalised).
    pub advantages: Vec<f32>,
    /// `A_t + V(s_t)`: the TD(λ) return, the value target of CleanRL and SB3.
    pub lambda_returns: Vec<f32>,
    /// The discounted reward-to-go, bootstrapped only where the data says
    /// (`next_values`): the value target of Spinning Up.
    pub rewards_to_go: Vec<f32>,
}

/// Computes GAE-λ advantages and both kinds of value targets for a rollout of
/// `n_envs` environments, stored time-major (entry `t * n_envs + i` is step
/// `t` of environment `i`).
///
/// - `rewards[k]`: the reward of the step.
/// - `values[k]`: `V(s_t)` for the observation the step was taken from.
/// - `next_values[k]`: the value of what follows the step, `V(s_{t+1})`:
///   `values[k + n_envs]` inside an episode; at the end of an episode, 0 if it
///   terminated (or if time limits count as terminal) and `V(final
///   observation)` if it was truncated and should be bootstrapped; at the last
///   step of the rollout, `V(s_T)` of the observation the rollout was cut at.
/// - `episode_ended[k]`: the episode ended with this step (terminated or
///   truncated): nothing propagates back across it.
///
/// With `δ_t = r_t + γ next_value_t − V(s_t)`, the advantage is
/// `A_t = δ_t + γλ A_{t+1}` and the reward-to-go `R_t = r_t + γ R_{t+1}`,
/// where the recursion stops (`A_{t+1} = 0`, `R_{t+1} = next_value_t`) at the
/// end of an episode and at the end of the rollout. Accumulated in `f64`.
///
/// # Panics
/// If the slices differ in length or are not a whole number of steps.
pub fn compute_advantages(
    n_envs: usize,
    rewards: &[f32],
    values: &[f32],
    next_values: &[f32],
    episode_ended: &[bool],
    gamma: f64,
    lambda: f64,
) -> Advantages {
    let len = rewards.len();
    assert!(
        values.len() == len && next_values.len() == len && episode_ended.len() == len,
        "compute_advantages: rewards {len}, values {}, next_values {}, episode_ended {} differ in length",
        values.len(),
        next_values.len(),
        episode_ended.len()
    );
    assert!(
        n_envs > 0 && len.is_multiple_of(n_envs),
        "compute_advantages: {len} entries are not a whole number of steps of {n_envs} environments"
    );
    let n_steps = len / n_envs;
    let mut advantages = vec![0.0f32; len];
    let mut rewards_to_go = vec![0.0f32; len];
    for env in 0..n_envs {
        // The running A_{t+1} and R_{t+1}, in f64.
        let mut next_advantage = 0.0f64;
        let mut next_return = 0.0f64;
        for t in (0..n_steps).rev() {
            let k = t * n_envs + env;
            let reward = f64::from(rewards[k]);
            let next_value = f64::from(next_values[k]);
            let cut = episode_ended[k] || t == n_steps - 1;
            if cut {
                next_advantage = 0.0;
                next_return = next_value;
            }
            let delta = reward + gamma * next_value - f64::from(values[k]);
            next_advantage = delta + gamma * lambda * next_advantage;
            next_return = reward + gamma * next_return;
            advantages[k] = next_advantage as f32;
            rewards_to_go[k] = next_return as f32;
        }
    }
    let lambda_returns = advantages.iter().zip(values).map(|(a, v)| a + v).collect();
    Advantages {
        advantages,
        lambda_returns,
        rewards_to_go,
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // the maths indexes several series by step
mod tests {
    use super::*;

    fn close(a: &[f32], b: &[f64]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (f64::from(*x) - y).abs() < 1e-5)
    }

    /// One environment, six steps: an episode that terminates after step 1,
    /// one truncated (and bootstrapped) after step 3, and one cut by the end
    /// of the rollout after step 5.
    ///
    /// ```text
    /// t        0     1     2     3     4     5
    /// r       -1    -1    -1    -1    -1    -1
    /// V(s_t)  -2    -1    -3    -2    -4    -3
    /// next    -1     0    -2   -10    -3    -5     (V(s_{t+1}), 0 at the terminal,
    /// ended    .     T     .     T     .     .      V(final) = -10 at the truncation,
    ///                                               V(s_T) = -5 at the cut)
    /// ```
    fn path() -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<bool>) {
        (
            vec![-1.0; 6],
            vec![-2.0, -1.0, -3.0, -2.0, -4.0, -3.0],
            vec![-1.0, 0.0, -2.0, -10.0, -3.0, -5.0],
            vec![false, true, false, true, false, false],
        )
    }

    #[test]
    fn gae_by_hand() {
        let (r, v, next, ended) = path();
        let (gamma, lambda) = (0.5, 0.5);
        let out = compute_advantages(1, &r, &v, &next, &ended, gamma, lambda);
        // δ_t = r + γ next − V:
        //   δ0 = -1 - 0.5 + 2 = 0.5      δ1 = -1 + 0 + 1 = 0
        //   δ2 = -1 - 1 + 3 = 1          δ3 = -1 - 5 + 2 = -4
        //   δ4 = -1 - 1.5 + 4 = 1.5      δ5 = -1 - 2.5 + 3 = -0.5
        // A = δ + γλ A_next within each piece (γλ = 0.25):
        //   A1 = 0, A0 = 0.5 + 0.25·0 = 0.5
        //   A3 = -4, A2 = 1 + 0.25·(-4) = 0
        //   A5 = -0.5, A4 = 1.5 + 0.25·(-0.5) = 1.375
        assert!(
            close(&out.advantages, &[0.5, 0.0, 0.0, -4.0, 1.375, -0.5]),
            "{:?}",
            out.advantages
        );
        // R = r + γ R_next, with R_next = next at each piece's end:
        //   R1 = -1 + 0 = -1, R0 = -1 + 0.5·(-1) = -1.5
        //   R3 = -1 + 0.5·(-10) = -6, R2 = -1 + 0.5·(-6) = -4
        //   R5 = -1 + 0.5·(-5) = -3.5, R4 = -1 + 0.5·(-3.5) = -2.75
        assert!(
            close(&out.rewards_to_go, &[-1.5, -1.0, -4.0, -6.0, -2.75, -3.5]),
            "{:?}",
            out.rewards_to_go
        );
        assert!(close(
            &out.lambda_returns,
            &[-1.5, -1.0, -3.0, -6.0, -2.625, -3.5]
        ));
    }

    #[test]
    fn lambda_one_gives_monte_carlo_returns() {
        // With λ = 1 the advantage telescopes to R_t − V(s_t).
        let (r, v, next, ended) = path();
        let out = compute_advantages(1, &r, &v, &next, &ended, 0.9, 1.0);
        for k in 0..6 {
            assert!(
                (out.advantages[k] - (out.rewards_to_go[k] - v[k])).abs() < 1e-5,
                "step {k}"
            );
            assert!(
                (out.lambda_returns[k] - out.rewards_to_go[k]).abs() < 1e-5,
                "step {k}"
            );
        }
    }

    #[test]
    fn lambda_zero_gives_td0() {
        let (r, v, next, ended) = path();
        let gamma = 0.9;
        let out = compute_advantages(1, &r, &v, &next, &ended, gamma, 0.0);
        for k in 0..6 {
            let td0 = f64::from(r[k]) + gamma * f64::from(next[k]) - f64::from(v[k]);
            assert!(
                (f64::from(out.advantages[k]) - td0).abs() < 1e-6,
                "step {k}"
            );
        }
    }

    #[test]
    fn environments_are_independent_in_time_major_layout() {
        // Two environments interleaved give each one's single-env result.
        let (r, v, next, ended) = path();
        let other_v: Vec<f32> = v.iter().map(|x| x * 0.5).collect();
        let other_next: Vec<f32> = next.iter().map(|x| x * 0.5).collect();
        let other_ended = vec![true, false, false, false, true, false];
        let interleave = |a: &[f32], b: &[f32]| {
            a.iter()
                .zip(b)
                .flat_map(|(x, y)| [*x, *y])
                .collect::<Vec<_>>()
        };
        let ended_both: Vec<bool> = ended
            .iter()
            .zip(&other_ended)
            .flat_map(|(x, y)| [*x, *y])
            .collect();
        let both = compute_advantages(
            2,
            &interleave(&r, &r),
            &interleave(&v, &other_v),
            &interleave(&next, &other_next),
            &ended_both,
            0.99,
            0.97,
        );
        let first = compute_advantages(1, &r, &v, &next, &ended, 0.99, 0.97);
        let second = compute_advantages(1, &r, &other_v, &other_next, &other_ended, 0.99, 0.97);
        assert_eq!(
            both.advantages,
            interleave(&first.advantages, &second.advantages)
        );
        assert_eq!(
            both.rewards_to_go,
            interleave(&first.rewards_to_go, &second.rewards_to_go)
        );
    }
}
