//! The diagonal Gaussian of a continuous policy: log-density, entropy,
//! sampling.

use rand::Rng;

use crate::{Float, Tensor, Var};

/// `ln(2 pi) / 2`.
const HALF_LN_TAU: f64 = 0.918_938_533_204_672_8;

/// The log-density of `actions` under independent Gaussians, one row per
/// sample, summed over the action dimensions:
///
/// ```text
/// log p(a) = sum_j [ -((a_j - mean_j) / std_j)^2 / 2 - log_std_j - ln(2 pi) / 2 ]
/// ```
///
/// `mean` and `actions` are `(n, d)`; `log_std` is `(1, d)` (state-independent,
/// broadcast over rows) or `(n, d)`. The result is `(n, 1)`.
#[track_caller]
pub fn gaussian_log_prob<'g, T: Float>(
    mean: Var<'g, T>,
    log_std: Var<'g, T>,
    actions: Var<'g, T>,
) -> Var<'g, T> {
    let dims = mean.shape().1;
    assert_eq!(
        actions.shape(),
        mean.shape(),
        "gaussian_log_prob: actions {:?} and mean {:?} differ in shape",
        actions.shape(),
        mean.shape()
    );
    assert_eq!(
        log_std.shape().1,
        dims,
        "gaussian_log_prob: log_std {:?} does not fit mean {:?}",
        log_std.shape(),
        mean.shape()
    );
    // Dividing by std is multiplying by exp(-log_std).
    let z = (actions - mean) * (-log_std).exp();
    let per_dim = (z.square() * T::from_f64(-0.5) - log_std) - T::from_f64(HALF_LN_TAU);
    per_dim.row_sums()
}

/// The entropy of independent Gaussians, summed over action dimensions:
/// `sum_j log_std_j + d (1 + ln(2 pi)) / 2`. For a `(1, d)` log-std the result
/// is `(1, 1)`; for `(n, d)` it is `(n, 1)`.
pub fn gaussian_entropy<'g, T: Float>(log_std: Var<'g, T>) -> Var<'g, T> {
    let dims = log_std.shape().1;
    log_std.row_sums() + T::from_f64(dims as f64 * (0.5 + HALF_LN_TAU))
}

/// [`gaussian_log_prob`] without a tape, for rollouts: the same operations
/// on each entry in the same order (`z = (a − mean) · exp(−log_std)`, then
/// `(−1/2 · z² − log_std) + (−ln(2π)/2)`, summed over the row from 0), so the
/// result matches the training pass bit for bit (a PPO ratio starts at
/// exactly 1; a test compares the two), without building a graph for every
/// step of a rollout.
#[track_caller]
pub fn gaussian_log_prob_values<T: Float>(
    mean: &Tensor<T>,
    log_std: &Tensor<T>,
    actions: &Tensor<T>,
) -> Tensor<T> {
    let (rows, dims) = mean.shape();
    assert_eq!(
        actions.shape(),
        mean.shape(),
        "gaussian_log_prob_values: actions {:?} and mean {:?} differ in shape",
        actions.shape(),
        mean.shape()
    );
    assert!(
        log_std.cols() == dims && (log_std.rows() == 1 || log_std.rows() == rows),
        "gaussian_log_prob_values: log_std {:?} does not fit mean {:?}",
        log_std.shape(),
        mean.shape()
    );
    let (half, offset) = (T::from_f64(-0.5), -T::from_f64(HALF_LN_TAU));
    let mut out = Tensor::zeros(rows, 1);
    for j in 0..dims {
        for i in 0..rows {
            let log_std = log_std[(if log_std.rows() == 1 { 0 } else { i }, j)];
            let z = (actions[(i, j)] - mean[(i, j)]) * (-log_std).exp();
            out[(i, 0)] += (half * (z * z) - log_std) + offset;
        }
    }
    out
}

/// Draws one action per row of `mean`: `mean + exp(log_std) * noise`, with
/// standard normal noise from `rng` ([`Tensor::randn`]). `log_std` is `(1, d)`
/// or the shape of `mean`.
#[track_caller]
pub fn sample_gaussian<T: Float, R: Rng + ?Sized>(
    mean: &Tensor<T>,
    log_std: &Tensor<T>,
    rng: &mut R,
) -> Tensor<T> {
    let (rows, cols) = mean.shape();
    assert!(
        log_std.cols() == cols && (log_std.rows() == 1 || log_std.rows() == rows),
        "sample_gaussian: log_std {:?} does not fit mean {:?}",
        log_std.shape(),
        mean.shape()
    );
    let noise = Tensor::<T>::randn(rows, cols, rng);
    Tensor::from_fn(rows, cols, |i, j| {
        let i_std = if log_std.rows() == 1 { 0 } else { i };
        mean[(i, j)] + log_std[(i_std, j)].exp() * noise[(i, j)]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Graph;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The tape-free log-density is the tape's, bit for bit, with a shared
    /// or a per-row log-std.
    fn log_prob_values_match_the_tape<T: Float>() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for rows in [1usize, 2, 17, 300] {
            for dims in [1usize, 2, 3] {
                let mean = Tensor::<T>::randn(rows, dims, &mut rng);
                let actions = Tensor::<T>::randn(rows, dims, &mut rng);
                for std_rows in [1, rows] {
                    let log_std = Tensor::<T>::randn(std_rows, dims, &mut rng);
                    let g = Graph::new();
                    let on_tape =
                        gaussian_log_prob(g.input(&mean), g.input(&log_std), g.input(&actions))
                            .value();
                    let values = gaussian_log_prob_values(&mean, &log_std, &actions);
                    let bits = |t: &Tensor<T>| -> Vec<u64> {
                        t.as_slice().iter().map(|v| v.to_f64().to_bits()).collect()
                    };
                    assert_eq!(
                        bits(&values),
                        bits(&on_tape),
                        "{rows} x {dims}, log-std of {std_rows} rows, {}",
                        T::NAME
                    );
                }
            }
        }
    }

    #[test]
    fn log_prob_values_match_the_tape_f32() {
        log_prob_values_match_the_tape::<f32>();
    }

    #[test]
    fn log_prob_values_match_the_tape_f64() {
        log_prob_values_match_the_tape::<f64>();
    }
}
