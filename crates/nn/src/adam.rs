//! Adam, with PyTorch's update rule.

use serde::{Deserialize, Serialize};

use crate::{Float, Params, Tensor};

/// Adam's hyperparameters; the defaults are PyTorch's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    /// The learning rate (PyTorch's default 1e-3).
    pub lr: f64,
    /// The decay of the first-moment average (0.9).
    pub beta1: f64,
    /// The decay of the second-moment average (0.999).
    pub beta2: f64,
    /// Added to the denominator for stability (1e-8).
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// The Adam optimizer (Kingma and Ba, 2015) as `torch.optim.Adam` computes it
/// (no weight decay, no AMSGrad). At step `t`, for each parameter `p` with
/// gradient `g`:
///
/// ```text
/// m = m + (1 - beta1) (g - m)            (torch's lerp)
/// v = beta2 v + (1 - beta2) g^2
/// p = p - (lr / (1 - beta1^t)) m / (sqrt(v) / sqrt(1 - beta2^t) + eps)
/// ```
///
/// Its state (the step count and both averages) serialises, so a run can
/// stop and resume exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(deserialize = "T: Float"))]
pub struct Adam<T> {
    /// The hyperparameters; the learning rate may be changed between steps.
    pub config: AdamConfig,
    steps: u64,
    exp_avg: Vec<Tensor<T>>,
    exp_avg_sq: Vec<Tensor<T>>,
}

impl<T: Float> Adam<T> {
    /// Checks that an optimizer read from a file is for `params`: sound
    /// hyperparameters (a finite learning rate ≥ 0, decays in [0, 1), a
    /// positive `eps`) and one pair of averages per tensor, of its shape.
    /// The error names the first mismatch.
    pub fn check(&self, params: &Params<T>) -> Result<(), String> {
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.config;
        if !(lr.is_finite() && lr >= 0.0) {
            return Err(format!(
                "Adam's learning rate must be finite and ≥ 0, got {lr}"
            ));
        }
        if !((0.0..1.0).contains(&beta1) && (0.0..1.0).contains(&beta2)) {
            return Err(format!(
                "Adam's decays must be in [0, 1), got {beta1} and {beta2}"
            ));
        }
        if !(eps.is_finite() && eps > 0.0) {
            return Err(format!("Adam's eps must be finite and > 0, got {eps}"));
        }
        if self.exp_avg.len() != params.len() || self.exp_avg_sq.len() != params.len() {
            return Err(format!(
                "Adam holds averages of {} and {} tensors for a store of {}",
                self.exp_avg.len(),
                self.exp_avg_sq.len(),
                params.len()
            ));
        }
        for (id, (m, v)) in params.ids().zip(self.exp_avg.iter().zip(&self.exp_avg_sq)) {
            let shape = params.value(id).shape();
            if m.shape() != shape || v.shape() != shape {
                return Err(format!(
                    "Adam's averages of `{}` are {:?} and {:?}, not {shape:?}",
                    params.name(id),
                    m.shape(),
                    v.shape()
                ));
            }
        }
        Ok(())
    }

    /// An optimizer for the tensors of `params`, with zero averages.
    pub fn new(config: AdamConfig, params: &Params<T>) -> Self {
        let zeros: Vec<Tensor<T>> = params
            .ids()
            .map(|id| {
                let (rows, cols) = params.value(id).shape();
                Tensor::zeros(rows, cols)
            })
            .collect();
        Adam {
            config,
            steps: 0,
            exp_avg: zeros.clone(),
            exp_avg_sq: zeros,
        }
    }

    /// The number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Sets the learning rate for the following steps.
    pub fn set_lr(&mut self, lr: f64) {
        self.config.lr = lr;
    }

    /// One update of every tensor in `params` from its accumulated gradient.
    /// Gradients are left as they are: zero them before the next backward.
    #[track_caller]
    pub fn step(&mut self, params: &mut Params<T>) {
        assert_eq!(
            params.len(),
            self.exp_avg.len(),
            "Adam::step: the optimizer was made for {} tensors but the store has {}",
            self.exp_avg.len(),
            params.len()
        );
        self.steps += 1;
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.config;
        // As in PyTorch, the scalar factors are computed in double precision
        // and rounded once to the parameter type.
        let t = self.steps as f64;
        let bias_correction1 = 1.0 - beta1.powf(t);
        let bias_correction2_sqrt = (1.0 - beta2.powf(t)).sqrt();
        let step_size = T::from_f64(lr / bias_correction1);
        let bias_correction2_sqrt = T::from_f64(bias_correction2_sqrt);
        let weight1 = T::from_f64(1.0 - beta1);
        let weight2 = T::from_f64(1.0 - beta2);
        let beta2 = T::from_f64(beta2);
        let eps = T::from_f64(eps);
        for index in 0..params.len() {
            params.check_shape(index, self.exp_avg[index].shape());
            let (value, grad) = params.value_and_grad_mut(index);
            let m = self.exp_avg[index].as_mut_slice();
            let v = self.exp_avg_sq[index].as_mut_slice();
            let (p, g) = (value.as_mut_slice(), grad.as_slice());
            for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m).zip(v) {
                *m += weight1 * (g - *m);
                *v = *v * beta2 + weight2 * (g * g);
                let denom = v.sqrt() / bias_correction2_sqrt + eps;
                *p -= step_size * (*m / denom);
            }
        }
    }
}
