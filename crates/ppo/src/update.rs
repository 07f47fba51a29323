//! The PPO losses and the two update schemes.

use nn::{Adam, Graph, MseBuffers, Tensor, Var, gaussian_entropy, gaussian_log_prob};
use rand::Rng;
use rand::seq::SliceRandom;

use crate::agent::ActorCritic;
use crate::config::Update;

/// A training batch: network inputs, raw actions, old log-probabilities,
/// advantages (normalised or not, as the caller chose) and value targets.
/// Every tensor has one row per sample.
#[derive(Debug, Clone)]
pub struct Batch {
    /// `n × obs_dim`.
    pub inputs: Tensor<f32>,
    /// `n × act_dim`.
    pub actions: Tensor<f32>,
    /// `n × 1`.
    pub log_probs: Tensor<f32>,
    /// `n × 1`.
    pub advantages: Tensor<f32>,
    /// `n × 1`.
    pub returns: Tensor<f32>,
}

impl Batch {
    /// The number of samples.
    pub fn len(&self) -> usize {
        self.inputs.rows()
    }

    /// Whether the batch holds no sample.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The samples at `indices`, in that order.
    pub fn gather(&self, indices: &[usize]) -> Batch {
        Batch {
            inputs: self.inputs.gather_rows(indices),
            actions: self.actions.gather_rows(indices),
            log_probs: self.log_probs.gather_rows(indices),
            advantages: self.advantages.gather_rows(indices),
            returns: self.returns.gather_rows(indices),
        }
    }
}

/// What the policy loss says besides its value, computed on the batch it was
/// evaluated on (Spinning Up's and CleanRL's names).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PolicyInfo {
    /// The clipped surrogate loss (to minimise).
    pub loss: f64,
    /// `mean(log π_old − log π)`, Spinning Up's estimate of KL(π_old ‖ π).
    pub approx_kl: f64,
    /// The policy's entropy (state-independent std, so one number).
    pub entropy: f64,
    /// The share of samples whose ratio is outside `[1 − ε, 1 + ε]`.
    pub clip_frac: f64,
}

/// Records the clipped surrogate objective on `g`:
///
/// ```text
/// ratio = exp(log π(a|s) − log π_old(a|s))
/// loss  = −mean(min(ratio · A, clamp(ratio, 1 − ε, 1 + ε) · A)) − c_ent · H(π)
/// ```
///
/// Returns the loss node and its [`PolicyInfo`].
pub fn policy_loss<'g>(
    g: &'g Graph<f32>,
    agent: &ActorCritic,
    batch: &Batch,
    clip_coef: f64,
    ent_coef: f64,
) -> (Var<'g, f32>, PolicyInfo) {
    let mean = agent
        .policy
        .forward(&agent.pi_params, g.input(&batch.inputs));
    let log_std = g.param(&agent.pi_params, agent.log_std);
    let log_prob = gaussian_log_prob(mean, log_std, g.input(&batch.actions));
    let log_ratio = log_prob - g.input(&batch.log_probs);
    let ratio = log_ratio.exp();
    let advantages = g.input(&batch.advantages);
    let (low, high) = (1.0 - clip_coef as f32, 1.0 + clip_coef as f32);
    let surrogate = (ratio * advantages).minimum(ratio.clamp(low, high) * advantages);
    let entropy = gaussian_entropy(log_std);
    let mut loss = -surrogate.mean();
    if ent_coef != 0.0 {
        loss = loss - entropy * ent_coef as f32;
    }
    let n = batch.len() as f64;
    let (approx_kl, clip_frac) = log_ratio.with_value(|log_ratio| {
        let values = log_ratio.as_slice();
        let kl = -values.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let clipped = values
            .iter()
            .filter(|&&v| {
                let ratio = f64::from(v).exp();
                ratio > 1.0 + clip_coef || ratio < 1.0 - clip_coef
            })
            .count();
        (kl, clipped as f64 / n)
    });
    let info = PolicyInfo {
        loss: f64::from(loss.item()),
        approx_kl,
        entropy: f64::from(entropy.item()),
        clip_frac,
    };
    (loss, info)
}

/// Records the value loss `mean((V(s) − target)²)` on `g`.
pub fn value_loss<'g>(g: &'g Graph<f32>, agent: &ActorCritic, batch: &Batch) -> Var<'g, f32> {
    let values = agent.value.forward(&agent.v_params, g.input(&batch.inputs));
    (values - g.input(&batch.returns)).square().mean()
}

/// The value loss of [`value_loss`] and its gradient, added into the value
/// network's gradients without a tape ([`nn::Mlp::mse_backward`]: the same
/// bits, a chunk of rows at a time). Returns the loss.
pub fn value_backward(
    agent: &mut ActorCritic,
    batch: &Batch,
    buffers: &mut MseBuffers<f32>,
) -> f64 {
    let loss =
        agent
            .value
            .mse_backward(&mut agent.v_params, &batch.inputs, &batch.returns, buffers);
    f64::from(loss)
}

/// The Adam optimisers of an agent's two networks.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Optimizers {
    /// Over the policy's parameters (mean network and log-std).
    pub pi: Adam<f32>,
    /// Over the value network's parameters.
    pub v: Adam<f32>,
}

/// What one update did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateInfo {
    /// The policy loss and statistics at the last policy evaluation.
    pub policy: PolicyInfo,
    /// The value loss at the last value step.
    pub value_loss: f64,
    /// Policy gradient steps applied (fewer than the maximum after an early
    /// stop on the KL).
    pub policy_steps: u32,
}

/// A loss or gradient that stopped being finite during an update.
#[derive(Debug, Clone, PartialEq)]
pub struct NonFinite {
    /// What was not finite: `"policy loss"`, `"value loss"`, ...
    pub quantity: &'static str,
    /// Its value.
    pub value: f64,
}

fn check(quantity: &'static str, value: f64) -> Result<(), NonFinite> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(NonFinite { quantity, value })
    }
}

/// One update of `agent` from `batch` under `scheme`, drawing minibatch orders
/// from `rng`. Stops with an error, before applying the offending step, as
/// soon as a loss or a gradient norm is not finite.
pub fn update<R: Rng + ?Sized>(
    agent: &mut ActorCritic,
    optimizers: &mut Optimizers,
    batch: &Batch,
    scheme: &Update,
    clip_coef: f64,
    ent_coef: f64,
    rng: &mut R,
) -> Result<UpdateInfo, NonFinite> {
    let mut g = Graph::new();
    let mut info = UpdateInfo::default();
    match *scheme {
        Update::SpinningUp {
            pi_iters,
            v_iters,
            target_kl,
        } => {
            for _ in 0..pi_iters {
                g.reset();
                let (loss, policy) = policy_loss(&g, agent, batch, clip_coef, ent_coef);
                info.policy = policy;
                check("policy loss", policy.loss)?;
                // Spinning Up checks the KL before each step, from the second
                // on (it is 0 at the first).
                if policy.approx_kl > 1.5 * target_kl {
                    break;
                }
                agent.pi_params.zero_grad();
                g.backward(loss, &mut agent.pi_params);
                check(
                    "policy gradient norm",
                    f64::from(agent.pi_params.grad_norm()),
                )?;
                optimizers.pi.step(&mut agent.pi_params);
                info.policy_steps += 1;
            }
            let mut buffers = MseBuffers::new();
            for _ in 0..v_iters {
                agent.v_params.zero_grad();
                info.value_loss = value_backward(agent, batch, &mut buffers);
                check("value loss", info.value_loss)?;
                check("value gradient norm", f64::from(agent.v_params.grad_norm()))?;
                optimizers.v.step(&mut agent.v_params);
            }
        }
        Update::Minibatch {
            epochs,
            minibatches,
            max_grad_norm,
            target_kl,
        } => {
            let n = batch.len();
            let size = n / minibatches;
            let mut order: Vec<usize> = (0..n).collect();
            let mut buffers = MseBuffers::new();
            'epochs: for _ in 0..epochs {
                order.shuffle(rng);
                for chunk in order.chunks_exact(size) {
                    let minibatch = batch.gather(chunk);
                    g.reset();
                    let (loss, policy) = policy_loss(&g, agent, &minibatch, clip_coef, ent_coef);
                    info.policy = policy;
                    check("policy loss", policy.loss)?;
                    agent.pi_params.zero_grad();
                    g.backward(loss, &mut agent.pi_params);
                    clip(&mut agent.pi_params, max_grad_norm, "policy gradient norm")?;
                    optimizers.pi.step(&mut agent.pi_params);
                    info.policy_steps += 1;

                    agent.v_params.zero_grad();
                    info.value_loss = value_backward(agent, &minibatch, &mut buffers);
                    check("value loss", info.value_loss)?;
                    clip(&mut agent.v_params, max_grad_norm, "value gradient norm")?;
                    optimizers.v.step(&mut agent.v_params);
                }
                if target_kl > 0.0 && info.policy.approx_kl > target_kl {
                    break 'epochs;
                }
            }
        }
    }
    Ok(info)
}

/// Clips the gradient norm to `max_norm` (0: no clipping) after checking it.
fn clip(
    params: &mut nn::Params<f32>,
    max_norm: f64,
    quantity: &'static str,
) -> Result<(), NonFinite> {
    check(quantity, f64::from(params.grad_norm()))?;
    if max_norm > 0.0 {
        params.clip_grad_norm(max_norm as f32);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A one-sample batch where the policy's log-prob is known.
    fn one_sample(agent: &ActorCritic, log_prob_offset: f32, advantage: f32) -> Batch {
        let inputs = Tensor::from_rows(&[[0.5f32, -1.0, 0.25, 0.0]]);
        let actions = Tensor::from_rows(&[[0.3f32, -0.2]]);
        let mean = agent.mean_action(&inputs);
        let log_prob =
            nn::gaussian_log_prob_values(&mean, agent.pi_params.value(agent.log_std), &actions);
        Batch {
            inputs,
            actions,
            // log π_old = log π − offset, so ratio = e^offset.
            log_probs: Tensor::from_rows(&[[log_prob.item() - log_prob_offset]]),
            advantages: Tensor::from_rows(&[[advantage]]),
            returns: Tensor::from_rows(&[[0.0f32]]),
        }
    }

    #[test]
    fn clipped_objective_on_hand_made_samples() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let agent = ActorCritic::new(4, crate::ACT_DIM, &[8], -0.5, false, &mut rng);
        let g = Graph::new();
        // ratio = e^0.5 ≈ 1.6487 with A = 2: min(1.6487·2, 1.2·2) = 2.4, loss −2.4.
        let batch = one_sample(&agent, 0.5, 2.0);
        let (loss, info) = policy_loss(&g, &agent, &batch, 0.2, 0.0);
        assert!(
            (f64::from(loss.item()) + 2.4).abs() < 1e-5,
            "{}",
            loss.item()
        );
        assert!((info.approx_kl + 0.5).abs() < 1e-6 && info.clip_frac == 1.0);
        // Same ratio, A = −2: min(−3.297, −2.4) = −3.297, loss 3.297 (unclipped side).
        let g = Graph::new();
        let batch = one_sample(&agent, 0.5, -2.0);
        let (loss, _) = policy_loss(&g, &agent, &batch, 0.2, 0.0);
        assert!((f64::from(loss.item()) - 2.0 * 0.5f64.exp()).abs() < 1e-5);
        // ratio = e^0.1 ≈ 1.105, inside the clip range: loss −1.105·A.
        let g = Graph::new();
        let batch = one_sample(&agent, 0.1, 1.0);
        let (loss, info) = policy_loss(&g, &agent, &batch, 0.2, 0.0);
        assert!((f64::from(loss.item()) + 0.1f64.exp()).abs() < 1e-5);
        assert_eq!(info.clip_frac, 0.0);
    }

    #[test]
    fn clipped_side_has_no_gradient_and_unclipped_side_does() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut agent = ActorCritic::new(4, crate::ACT_DIM, &[8], -0.5, false, &mut rng);
        // Clipped (ratio e^0.5 > 1.2 with A > 0): d loss / d θ = 0.
        let g = Graph::new();
        let batch = one_sample(&agent, 0.5, 2.0);
        let (loss, _) = policy_loss(&g, &agent, &batch, 0.2, 0.0);
        agent.pi_params.zero_grad();
        g.backward(loss, &mut agent.pi_params);
        assert_eq!(agent.pi_params.grad_norm(), 0.0);
        // Unclipped (ratio e^0.1): the gradient of −ratio·A with respect to
        // the log-std is −ratio·A·d log π / d log_std, and
        // d log π / d log_std_j = z_j² − 1 with z = (a − μ)/σ.
        let g = Graph::new();
        let batch = one_sample(&agent, 0.1, 1.0);
        let (loss, _) = policy_loss(&g, &agent, &batch, 0.2, 0.0);
        agent.pi_params.zero_grad();
        g.backward(loss, &mut agent.pi_params);
        let mean = agent.mean_action(&batch.inputs);
        let std = (-0.5f64).exp();
        let grad = agent.pi_params.grad(agent.log_std);
        for j in 0..2 {
            let z = (f64::from(batch.actions[(0, j)]) - f64::from(mean[(0, j)])) / std;
            let expected = -(0.1f64).exp() * (z * z - 1.0);
            assert!(
                (f64::from(grad[(0, j)]) - expected).abs() < 1e-4,
                "{j}: {} vs {expected}",
                grad[(0, j)]
            );
        }
    }

    #[test]
    fn value_loss_is_the_mean_squared_error() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let agent = ActorCritic::new(4, crate::ACT_DIM, &[8], -0.5, false, &mut rng);
        let inputs = Tensor::from_rows(&[[1.0f32, 0.0, 0.0, 0.0], [0.0, 1.0, 0.5, 0.0]]);
        let predicted = agent.values(&inputs);
        let returns = Tensor::from_rows(&[[1.0f32], [-2.0]]);
        let batch = Batch {
            inputs,
            actions: Tensor::zeros(2, 2),
            log_probs: Tensor::zeros(2, 1),
            advantages: Tensor::zeros(2, 1),
            returns,
        };
        let g = Graph::new();
        let loss = f64::from(value_loss(&g, &agent, &batch).item());
        let expected = ((f64::from(predicted[(0, 0)]) - 1.0).powi(2)
            + (f64::from(predicted[(1, 0)]) + 2.0).powi(2))
            / 2.0;
        assert!((loss - expected).abs() < 1e-5);
    }
}
