//! A small L-BFGS minimiser with a backtracking (Armijo) line search, for the
//! heading angles of one plan (tens of variables, a cheap exact gradient).

/// When to stop.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stopping {
    /// At most this many iterations (each one line search).
    pub max_iterations: usize,
    /// Stop as soon as the objective is at most this.
    pub target: f64,
}

/// How many curvature pairs the inverse-Hessian estimate keeps.
const MEMORY: usize = 8;
/// Armijo's sufficient-decrease constant.
const ARMIJO: f64 = 1e-4;
/// The most halvings of a step before the direction is given up.
const MAX_HALVINGS: usize = 40;

/// Minimises `objective` from `x` (overwritten by the best point found) and
/// returns the objective there. `objective(x, gradient)` returns the value at
/// `x` and writes its gradient.
pub(crate) fn minimise(
    mut objective: impl FnMut(&[f64], &mut [f64]) -> f64,
    x: &mut [f64],
    stopping: Stopping,
) -> f64 {
    let n = x.len();
    if n == 0 {
        return objective(x, &mut []);
    }
    let mut gradient = vec![0.0; n];
    let mut value = objective(x, &mut gradient);
    let mut steps_taken: Vec<Vec<f64>> = Vec::with_capacity(MEMORY);
    let mut gradient_changes: Vec<Vec<f64>> = Vec::with_capacity(MEMORY);
    let mut rhos: Vec<f64> = Vec::with_capacity(MEMORY);
    let mut direction = vec![0.0; n];
    let mut alphas = [0.0; MEMORY];
    let mut trial = vec![0.0; n];
    let mut trial_gradient = vec![0.0; n];
    for _ in 0..stopping.max_iterations {
        if value <= stopping.target || !value.is_finite() {
            break;
        }
        // Two-loop recursion: direction = −H g.
        direction
            .iter_mut()
            .zip(&gradient)
            .for_each(|(d, g)| *d = -g);
        for k in (0..rhos.len()).rev() {
            alphas[k] = rhos[k] * dot(&steps_taken[k], &direction);
            axpy(-alphas[k], &gradient_changes[k], &mut direction);
        }
        let scale = match rhos.len() {
            0 => 1.0 / norm(&gradient).max(1e-300),
            k => {
                let (s, y) = (&steps_taken[k - 1], &gradient_changes[k - 1]);
                dot(s, y) / dot(y, y)
            }
        };
        direction.iter_mut().for_each(|d| *d *= scale);
        for k in 0..rhos.len() {
            let beta = rhos[k] * dot(&gradient_changes[k], &direction);
            axpy(alphas[k] - beta, &steps_taken[k], &mut direction);
        }
        let mut slope = dot(&gradient, &direction);
        if slope.is_nan() || slope >= 0.0 {
            // Not a descent direction (the curvature estimate went stale):
            // forget it and take a steepest-descent step.
            steps_taken.clear();
            gradient_changes.clear();
            rhos.clear();
            let g_norm = norm(&gradient).max(1e-300);
            direction
                .iter_mut()
                .zip(&gradient)
                .for_each(|(d, g)| *d = -g / g_norm);
            slope = dot(&gradient, &direction);
            if slope.is_nan() || slope >= 0.0 {
                break; // a stationary point
            }
        }
        // Backtracking from the unit step until the decrease is sufficient.
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..MAX_HALVINGS {
            for i in 0..n {
                trial[i] = x[i] + step * direction[i];
            }
            let trial_value = objective(&trial, &mut trial_gradient);
            if trial_value <= value + ARMIJO * step * slope {
                accepted = Some(trial_value);
                break;
            }
            step *= 0.5;
        }
        let Some(trial_value) = accepted else {
            break; // no decrease along a descent direction: converged to rounding
        };
        // Keep the curvature pair only if it is positive (the objective is
        // not convex, and a negative pair would spoil the estimate).
        let s: Vec<f64> = (0..n).map(|i| trial[i] - x[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| trial_gradient[i] - gradient[i]).collect();
        let sy = dot(&s, &y);
        if sy > 1e-12 * norm(&s) * norm(&y) && sy > 0.0 {
            if rhos.len() == MEMORY {
                steps_taken.remove(0);
                gradient_changes.remove(0);
                rhos.remove(0);
            }
            steps_taken.push(s);
            gradient_changes.push(y);
            rhos.push(1.0 / sy);
        }
        let improvement = value - trial_value;
        x.copy_from_slice(&trial);
        gradient.copy_from_slice(&trial_gradient);
        value = trial_value;
        if improvement <= 1e-15 * value.abs().max(1e-300) {
            break;
        }
    }
    value
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    y.iter_mut().zip(x).for_each(|(y, x)| *y += alpha * x);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimises_rosenbrock() {
        // f = (1 − x)² + 100 (y − x²)², minimum 0 at (1, 1).
        let rosenbrock = |p: &[f64], g: &mut [f64]| {
            let (x, y) = (p[0], p[1]);
            g[0] = -2.0 * (1.0 - x) - 400.0 * x * (y - x * x);
            g[1] = 200.0 * (y - x * x);
            (1.0 - x).powi(2) + 100.0 * (y - x * x).powi(2)
        };
        let mut x = [-1.2, 1.0];
        let value = minimise(
            rosenbrock,
            &mut x,
            Stopping {
                max_iterations: 500,
                target: 0.0,
            },
        );
        assert!(value < 1e-16, "f = {value} at {x:?}");
        assert!(
            (x[0] - 1.0).abs() < 1e-7 && (x[1] - 1.0).abs() < 1e-7,
            "{x:?}"
        );
    }

    #[test]
    fn stops_at_the_target() {
        let mut evaluations = 0;
        let quadratic = |p: &[f64], g: &mut [f64]| {
            evaluations += 1;
            g[0] = 2.0 * p[0];
            p[0] * p[0]
        };
        let mut x = [10.0];
        let value = minimise(
            quadratic,
            &mut x,
            Stopping {
                max_iterations: 100,
                target: 50.0,
            },
        );
        assert!(
            value <= 50.0 && evaluations < 10,
            "{value} after {evaluations}"
        );
    }
}
