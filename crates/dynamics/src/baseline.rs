//! The paper's baseline policy (eq. 10): accelerate straight towards the goal,
//! θ = atan2(−y, −x), whatever the velocity or the disturbance.

use crate::batch::widest_arithmetic;
use crate::trig::{atan2, sin_cos};

/// The baseline's action `(cos θ, sin θ)`, θ = atan2(−y, −x), at position
/// `(x, y)`, computed as the authors do: through the angle, not by
/// normalising `(−x, −y)`.
///
/// The trigonometry is this crate's own, which vectorises and gives the same
/// bits on every machine; it agrees with the C library's to 1 ulp in each of
/// `θ`, `cos θ` and `sin θ` (so the action is a few ulps from libm's at most).
///
/// ```
/// let [c, s] = dynamics::baseline_action(3.0, -4.0);
/// assert!((c + 0.6).abs() < 1e-15 && (s - 0.8).abs() < 1e-15);
/// ```
#[inline]
pub fn baseline_action(x: f64, y: f64) -> [f64; 2] {
    let theta = atan2(-y, -x);
    let (sin, cos) = sin_cos(theta);
    [cos, sin]
}

/// [`baseline_action`] of every row of `observations` (row-major
/// `n × obs_dim`, the position first) into `actions` (row-major `n × 2`), bit
/// for bit, many rows at a time.
///
/// # Panics
/// If `obs_dim` < 2, or the slices do not hold `n × obs_dim` and `n × 2`
/// values for one `n`.
pub fn baseline_actions(observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
    assert!(
        obs_dim >= 2
            && observations.len() == actions.len() / 2 * obs_dim
            && actions.len().is_multiple_of(2),
        "baseline_actions: {} observation values of {obs_dim} per row for {} action values",
        observations.len(),
        actions.len()
    );
    const BLOCK: usize = 64;
    widest_arithmetic(
        #[inline(always)]
        || {
            // Scratch for one block, made once: the positions gathered so that
            // the trigonometry runs over contiguous values, the angle, its
            // cosine and sine.
            let (mut x, mut y) = ([0.0; BLOCK], [0.0; BLOCK]);
            let (mut theta, mut cos, mut sin) = ([0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK]);
            for (rows, out) in observations
                .chunks(BLOCK * obs_dim)
                .zip(actions.chunks_mut(BLOCK * 2))
            {
                for (i, row) in rows.chunks_exact(obs_dim).enumerate() {
                    (x[i], y[i]) = (row[0], row[1]);
                }
                // The angle in one pass, its cosine and sine in another: each
                // loop body is short enough for the CPU to overlap iterations.
                for i in 0..BLOCK {
                    theta[i] = atan2(-y[i], -x[i]);
                }
                for i in 0..BLOCK {
                    (sin[i], cos[i]) = sin_cos(theta[i]);
                }
                for (pair, (&c, &s)) in out.chunks_exact_mut(2).zip(cos.iter().zip(&sin)) {
                    pair.copy_from_slice(&[c, s]);
                }
            }
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_batch_is_the_single_action_row_by_row_bit_for_bit() {
        for obs_dim in [2, 4, 8] {
            for n in [0, 1, 5, 63, 64, 65, 200] {
                let observations: Vec<f64> = (0..n * obs_dim)
                    .map(|i| ((i * 7919) % 1000) as f64 / 37.0 - 13.0)
                    .collect();
                let mut actions = vec![f64::NAN; 2 * n];
                baseline_actions(&observations, obs_dim, &mut actions);
                for (row, pair) in observations.chunks(obs_dim).zip(actions.chunks(2)) {
                    let want = baseline_action(row[0], row[1]);
                    assert_eq!(pair[0].to_bits(), want[0].to_bits());
                    assert_eq!(pair[1].to_bits(), want[1].to_bits());
                }
            }
        }
    }

    #[test]
    fn the_action_is_the_unit_vector_to_the_goal() {
        for (x, y) in [
            (3.0, -4.0),
            (-1e-3, 2.0),
            (25.0, 25.0),
            (-7.5, -0.0),
            (0.5, 1e-9),
        ] {
            let [c, s] = baseline_action(x, y);
            let r = f64::hypot(x, y);
            assert!(
                (c + x / r).abs() < 4e-16 && (s + y / r).abs() < 4e-16,
                "({x}, {y})"
            );
        }
    }

    #[test]
    #[should_panic(expected = "baseline_actions")]
    fn mismatched_slices_are_refused() {
        baseline_actions(&[0.0; 8], 4, &mut [0.0; 6]);
    }
}
