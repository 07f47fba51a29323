//! The actor-critic: a Gaussian policy MLP with a state-independent log-std,
//! a value MLP, and an optional observation normaliser.

use nn::{Activation, Mlp, ParamId, Params, Tensor, gaussian_log_prob_values, sample_gaussian};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The dimension of the vehicle's action (and of nature's in the paper's
/// robust training): a heading vector, clipped and normalised by the
/// environment. Other players may act in other dimensions (a one-angle
/// attacker), see [`ActorCritic::act_dim`].
pub const ACT_DIM: usize = 2;

/// Running mean and variance of observations, merged batch by batch (Chan et
/// al.'s parallel update, as SB3's `RunningMeanStd`), in `f64`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Per-dimension mean.
    pub mean: Vec<f64>,
    /// Per-dimension population variance.
    pub var: Vec<f64>,
    /// The number of observations seen (starts at a small epsilon, as SB3).
    pub count: f64,
}

/// Normalised observations are clipped to ± this.
const OBS_CLIP: f64 = 10.0;

impl RunningMeanStd {
    /// Statistics for `dim`-dimensional observations: mean 0, variance 1.
    pub fn new(dim: usize) -> RunningMeanStd {
        RunningMeanStd {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Merges a row-major batch of observations into the statistics.
    pub fn update(&mut self, observations: &[f32]) {
        let dim = self.mean.len();
        let n = (observations.len() / dim) as f64;
        if n == 0.0 {
            return;
        }
        for j in 0..dim {
            let column = observations
                .iter()
                .skip(j)
                .step_by(dim)
                .map(|&v| f64::from(v));
            let batch_mean = column.clone().sum::<f64>() / n;
            let batch_var = column
                .map(|v| (v - batch_mean) * (v - batch_mean))
                .sum::<f64>()
                / n;
            let delta = batch_mean - self.mean[j];
            let total = self.count + n;
            self.mean[j] += delta * n / total;
            let m2 =
                self.var[j] * self.count + batch_var * n + delta * delta * self.count * n / total;
            self.var[j] = m2 / total;
        }
        self.count += n;
    }

    /// `clip((obs − mean) / sqrt(var + 1e-8), ±10)` for a row-major batch.
    pub fn normalize(&self, observations: &mut [f32]) {
        let dim = self.mean.len();
        for row in observations.chunks_exact_mut(dim) {
            for (j, value) in row.iter_mut().enumerate() {
                let z = (f64::from(*value) - self.mean[j]) / (self.var[j] + 1e-8).sqrt();
                *value = z.clamp(-OBS_CLIP, OBS_CLIP) as f32;
            }
        }
    }
}

/// What the policy did for a batch of observations during a rollout.
#[derive(Debug, Clone)]
pub struct ActOutput {
    /// The sampled raw actions, `n × act_dim` (the environment clips and
    /// normalises them; log-probabilities use them unclipped).
    pub actions: Tensor<f32>,
    /// `log π(a | s)`, `n × 1`.
    pub log_probs: Tensor<f32>,
    /// `V(s)`, `n × 1`.
    pub values: Tensor<f32>,
}

/// The paper's actor-critic: separate policy and value MLPs (tanh hidden
/// layers, PyTorch's default initialisation), a Gaussian policy whose
/// log-std is a free parameter vector, and, optionally, observation
/// normalisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "StoredActorCritic")]
pub struct ActorCritic {
    /// Observation size (4, or 8 with memory).
    pub obs_dim: usize,
    /// The policy's mean network, `obs_dim → hidden → act_dim`.
    pub policy: Mlp,
    /// The log-std vector, `1 × act_dim`, in `pi_params`.
    pub log_std: ParamId,
    /// The value network, `obs_dim → hidden → 1`.
    pub value: Mlp,
    /// The policy's parameters (the mean network and the log-std).
    pub pi_params: Params<f32>,
    /// The value network's parameters.
    pub v_params: Params<f32>,
    /// Observation statistics, when observations are normalised.
    pub obs_norm: Option<RunningMeanStd>,
}

/// An [`ActorCritic`] as a file holds it: its networks' ids untagged until
/// they are tagged again in its own stores (see [`ParamId`]).
#[derive(Deserialize)]
struct StoredActorCritic {
    obs_dim: usize,
    policy: Mlp,
    log_std: ParamId,
    value: Mlp,
    pi_params: Params<f32>,
    v_params: Params<f32>,
    obs_norm: Option<RunningMeanStd>,
}

impl TryFrom<StoredActorCritic> for ActorCritic {
    type Error = String;

    /// Tags the ids again and checks that the networks fit their stores
    /// and the observation ([`ActorCritic::check`]).
    fn try_from(stored: StoredActorCritic) -> Result<ActorCritic, String> {
        let StoredActorCritic {
            obs_dim,
            mut policy,
            log_std,
            mut value,
            pi_params,
            v_params,
            obs_norm,
        } = stored;
        policy.retag(&pi_params);
        value.retag(&v_params);
        let agent = ActorCritic {
            obs_dim,
            policy,
            log_std: log_std.retagged(&pi_params),
            value,
            pi_params,
            v_params,
            obs_norm,
        };
        agent.check()?;
        Ok(agent)
    }
}

impl ActorCritic {
    /// A freshly initialised agent acting in `act_dim` dimensions
    /// ([`ACT_DIM`] for the vehicle). Like Spinning Up's `MLPActorCritic`, the
    /// log-std comes first, then the policy network, then the value network,
    /// all drawn from `rng` in that order.
    pub fn new<R: Rng + ?Sized>(
        obs_dim: usize,
        act_dim: usize,
        hidden_sizes: &[usize],
        log_std_init: f64,
        normalize_observations: bool,
        rng: &mut R,
    ) -> ActorCritic {
        let sizes = |out: usize| {
            let mut sizes = vec![obs_dim];
            sizes.extend_from_slice(hidden_sizes);
            sizes.push(out);
            sizes
        };
        let mut pi_params = Params::new();
        let log_std = pi_params.add_vector("log_std", act_dim, log_std_init as f32);
        let policy = Mlp::new(&mut pi_params, "pi", &sizes(act_dim), Activation::Tanh, rng);
        let mut v_params = Params::new();
        let value = Mlp::new(&mut v_params, "v", &sizes(1), Activation::Tanh, rng);
        ActorCritic {
            obs_dim,
            policy,
            log_std,
            value,
            pi_params,
            v_params,
            obs_norm: normalize_observations.then(|| RunningMeanStd::new(obs_dim)),
        }
    }

    /// Multiplies the policy network's output layer (weight and bias) by
    /// `scale`: 0 makes the policy's mean zero for every observation.
    pub fn scale_policy_head(&mut self, scale: f32) {
        let head = self.policy.layers.last().expect("an MLP has a layer");
        for id in [head.weight, head.bias] {
            for value in self.pi_params.value_mut(id).as_mut_slice() {
                *value *= scale;
            }
        }
    }

    /// The number of values in one action (the policy network's output).
    pub fn act_dim(&self) -> usize {
        self.policy.output_size()
    }

    /// The network input for a row-major batch of raw observations:
    /// normalised if the agent normalises, as an `n × obs_dim` tensor.
    pub fn input(&self, observations: &[f32]) -> Tensor<f32> {
        assert_eq!(
            observations.len() % self.obs_dim,
            0,
            "ActorCritic::input: {} values are not rows of {}",
            observations.len(),
            self.obs_dim
        );
        let rows = observations.len() / self.obs_dim;
        match &self.obs_norm {
            Some(norm) => {
                let mut normalized = observations.to_vec();
                norm.normalize(&mut normalized);
                Tensor::from_row_major(rows, self.obs_dim, &normalized)
            }
            None => Tensor::from_row_major(rows, self.obs_dim, observations),
        }
    }

    /// Samples actions for a batch of network inputs (see
    /// [`ActorCritic::input`]) and records their log-probabilities and values.
    pub fn act<R: Rng + ?Sized>(&self, input: &Tensor<f32>, rng: &mut R) -> ActOutput {
        let mean = self.policy.infer(&self.pi_params, input);
        let log_std = self.pi_params.value(self.log_std);
        let actions = sample_gaussian(&mean, log_std, rng);
        let log_probs = gaussian_log_prob_values(&mean, log_std, &actions);
        let values = self.value.infer(&self.v_params, input);
        ActOutput {
            actions,
            log_probs,
            values,
        }
    }

    /// The policy's mean action for a batch of network inputs (deterministic
    /// evaluation).
    pub fn mean_action(&self, input: &Tensor<f32>) -> Tensor<f32> {
        self.policy.infer(&self.pi_params, input)
    }

    /// Sampled actions only, for evaluation with a stochastic policy.
    pub fn sample_action<R: Rng + ?Sized>(&self, input: &Tensor<f32>, rng: &mut R) -> Tensor<f32> {
        let mean = self.policy.infer(&self.pi_params, input);
        sample_gaussian(&mean, self.pi_params.value(self.log_std), rng)
    }

    /// Keeps every component of the log-std within `[min, max]`.
    pub fn clamp_log_std(&mut self, min: f64, max: f64) {
        for value in self.pi_params.value_mut(self.log_std).as_mut_slice() {
            *value = value.clamp(min as f32, max as f32);
        }
    }

    /// `V(s)` for a batch of network inputs, `n × 1`.
    pub fn values(&self, input: &Tensor<f32>) -> Tensor<f32> {
        self.value.infer(&self.v_params, input)
    }

    /// Checks that an agent read from a file is whole: both networks fit
    /// their stores ([`Mlp::check`]), take `obs_dim` inputs, the value
    /// network gives one output, the log-std is a `1 × act_dim` tensor of
    /// the policy's store, and the normaliser (if any) holds `obs_dim`
    /// statistics with non-negative variances. The error names the part.
    pub fn check(&self) -> Result<(), String> {
        self.policy
            .check(&self.pi_params)
            .map_err(|e| format!("the policy network: {e}"))?;
        self.value
            .check(&self.v_params)
            .map_err(|e| format!("the value network: {e}"))?;
        let obs_dim = self.obs_dim;
        if self.policy.input_size() != obs_dim || self.value.input_size() != obs_dim {
            return Err(format!(
                "the networks take {} and {} inputs, the agent observes {obs_dim}",
                self.policy.input_size(),
                self.value.input_size()
            ));
        }
        if self.value.output_size() != 1 {
            return Err(format!(
                "the value network gives {} outputs, not 1",
                self.value.output_size()
            ));
        }
        // Each tensor of a store is one parameter: a file whose log-std is
        // (say) the output layer's bias, the same shape, would train one
        // tensor as two.
        let mut pi_ids: Vec<usize> = self.policy.ids().map(ParamId::index).collect();
        pi_ids.push(self.log_std.index());
        for (mut ids, network) in [
            (pi_ids, "policy"),
            (self.value.ids().map(ParamId::index).collect(), "value"),
        ] {
            ids.sort_unstable();
            if let Some(twice) = ids.windows(2).find(|pair| pair[0] == pair[1]) {
                return Err(format!(
                    "the {network} network's store holds tensor {} for two parameters",
                    twice[0]
                ));
            }
        }
        let act_dim = self.policy.output_size();
        let log_std = (self.log_std.index() < self.pi_params.len())
            .then(|| self.pi_params.value(self.log_std).shape());
        if log_std != Some((1, act_dim)) {
            return Err(format!(
                "the log-std is {log_std:?} in the policy's store, not (1, {act_dim})"
            ));
        }
        if let Some(norm) = &self.obs_norm {
            if norm.mean.len() != obs_dim || norm.var.len() != obs_dim {
                return Err(format!(
                    "the observation normaliser holds {} means and {} variances for {obs_dim} observations",
                    norm.mean.len(),
                    norm.var.len()
                ));
            }
            if norm.var.iter().any(|v| v.is_nan() || *v < 0.0)
                || norm.count.is_nan()
                || norm.count <= 0.0
            {
                return Err("the observation normaliser holds a negative variance or count".into());
            }
        }
        Ok(())
    }

    /// Whether every parameter (and normaliser statistic) is finite.
    pub fn is_finite(&self) -> bool {
        let finite = |params: &Params<f32>| {
            params
                .ids()
                .all(|id| params.value(id).as_slice().iter().all(|v| v.is_finite()))
        };
        let norm_finite = self.obs_norm.as_ref().is_none_or(|norm| {
            norm.mean.iter().chain(&norm.var).all(|v| v.is_finite()) && norm.count.is_finite()
        });
        finite(&self.pi_params) && finite(&self.v_params) && norm_finite
    }

    /// The largest entry of the log-std vector.
    pub fn max_log_std(&self) -> f64 {
        self.pi_params
            .value(self.log_std)
            .as_slice()
            .iter()
            .fold(f64::NEG_INFINITY, |max, &v| max.max(f64::from(v)))
    }

    /// Checks that an agent read from a file can act: its parameters are
    /// finite and its log-std is at most [`MAX_LOG_STD`] (past it the run
    /// diverged, and samples overflow). The error says which.
    pub fn check_usable(&self) -> Result<(), String> {
        if !self.is_finite() {
            return Err("parameters are not finite".into());
        }
        let log_std = self.max_log_std();
        if log_std > MAX_LOG_STD {
            return Err(format!(
                "log-std {log_std} is past {MAX_LOG_STD}: the run diverged"
            ));
        }
        Ok(())
    }
}

/// The largest log-std a policy may reach: a std of about 5·10⁸, for actions
/// that the environment clips to length 1. Past it a run has diverged (an
/// entropy bonus pushing the std up for thousands of iterations), and not
/// far past it (88, for `f32`) its samples overflow to infinity.
pub const MAX_LOG_STD: f64 = 20.0;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_read_agent_is_tagged_in_its_own_stores() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let agent = ActorCritic::new(4, 2, &[8, 8], -0.5, false, &mut rng);
        let read: ActorCritic =
            serde_json::from_str(&serde_json::to_string(&agent).unwrap()).unwrap();
        // Equal, and tagged as a fresh agent is, so its ids are checked.
        assert_eq!(read, agent);
        assert_eq!(format!("{:?}", read.policy), format!("{:?}", agent.policy));
        let x = Tensor::zeros(2, 4);
        assert_eq!(read.mean_action(&x), agent.mean_action(&x));
        // Its policy read with its value network's store is refused by the
        // tags (an untagged id would reach the layer's shape check instead).
        let wrong = std::panic::catch_unwind(|| read.policy.infer(&read.v_params, &x));
        let message = *wrong.unwrap_err().downcast::<String>().unwrap();
        assert!(message.contains("made for another store"), "{message}");
    }

    #[test]
    fn a_file_naming_one_tensor_for_two_parameters_is_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let agent = ActorCritic::new(4, 2, &[8, 8], -0.5, false, &mut rng);
        let mut stored = serde_json::to_value(&agent).unwrap();
        // The log-std and the output layer's bias are both (1, 2).
        let head_bias = stored["policy"]["layers"][2]["bias"].clone();
        stored["log_std"] = head_bias;
        let err = serde_json::from_value::<ActorCritic>(stored)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("the policy network's store holds tensor 6 for two parameters"),
            "{err}"
        );
        // The value network's two hidden biases are both (1, 8).
        let mut stored = serde_json::to_value(&agent).unwrap();
        let first_bias = stored["value"]["layers"][0]["bias"].clone();
        stored["value"]["layers"][1]["bias"] = first_bias;
        let err = serde_json::from_value::<ActorCritic>(stored)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("the value network's store holds tensor 1 for two parameters"),
            "{err}"
        );
    }

    #[test]
    fn a_zero_policy_head_starts_the_mean_at_zero_and_leaves_the_rest() {
        let fresh = || {
            ActorCritic::new(
                6,
                2,
                &[8, 8],
                -0.5,
                false,
                &mut ChaCha8Rng::seed_from_u64(3),
            )
        };
        let (plain, mut zeroed) = (fresh(), fresh());
        zeroed.scale_policy_head(0.0);
        let x = Tensor::from_fn(3, 6, |i, j| ((i * 6 + j) as f32 * 0.7).sin() * 5.0);
        assert!(plain.mean_action(&x).as_slice().iter().any(|&a| a != 0.0));
        assert!(zeroed.mean_action(&x).as_slice().iter().all(|&a| a == 0.0));
        // Only the output layer changed: the value network, the log-std and
        // the hidden layers are as drawn.
        assert_eq!(zeroed.value, plain.value);
        assert_eq!(zeroed.v_params, plain.v_params);
        assert_eq!(
            zeroed.pi_params.value(zeroed.log_std),
            plain.pi_params.value(plain.log_std)
        );
        for layer in &plain.policy.layers[..2] {
            assert_eq!(
                zeroed.pi_params.value(layer.weight),
                plain.pi_params.value(layer.weight)
            );
        }
    }

    #[test]
    fn running_statistics_match_the_whole_batch() {
        let data: Vec<f32> = (0..300)
            .map(|i| ((i * 37) % 101) as f32 / 7.0 - (i % 3) as f32)
            .collect();
        let mut merged = RunningMeanStd::new(3);
        for chunk in data.chunks(30) {
            merged.update(chunk);
        }
        let mut once = RunningMeanStd::new(3);
        once.update(&data);
        for j in 0..3 {
            assert!((merged.mean[j] - once.mean[j]).abs() < 1e-9);
            assert!((merged.var[j] - once.var[j]).abs() < 1e-9);
            let column: Vec<f64> = data
                .iter()
                .skip(j)
                .step_by(3)
                .map(|&v| f64::from(v))
                .collect();
            let mean = column.iter().sum::<f64>() / 100.0;
            let var = column.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / 100.0;
            // The epsilon prior count moves the estimate by about 1e-6.
            assert!((once.mean[j] - mean).abs() < 1e-5 && (once.var[j] - var).abs() < 1e-4);
        }
    }

    #[test]
    fn log_probs_of_sampled_actions_match_the_formula() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let agent = ActorCritic::new(4, ACT_DIM, &[8, 8], -0.5, false, &mut rng);
        let input = agent.input(&[1.0, 2.0, 0.5, -0.5, -3.0, 0.0, 0.25, 1.0]);
        let out = agent.act(&input, &mut rng);
        let mean = agent.mean_action(&input);
        let std = (-0.5f64).exp();
        for i in 0..2 {
            let mut log_prob = 0.0;
            for j in 0..ACT_DIM {
                let z = (f64::from(out.actions[(i, j)]) - f64::from(mean[(i, j)])) / std;
                log_prob += -0.5 * z * z - (-0.5) - 0.5 * (2.0 * std::f64::consts::PI).ln();
            }
            assert!((f64::from(out.log_probs[(i, 0)]) - log_prob).abs() < 1e-5);
        }
        assert_eq!(out.values.shape(), (2, 1));
    }
}
