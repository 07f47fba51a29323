//! The crate's integration tests: gradient checks by central differences,
//! hand-derived values, Adam against the published rule, training,
//! determinism, save and resume, buffer reuse and shape errors.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nn::{
    Activation, Adam, AdamConfig, Graph, Mlp, Params, Tensor, Var, gaussian_entropy,
    gaussian_log_prob, gaussian_log_prob_values,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// ---------------------------------------------------------------------------
// A counting allocator, to check that a rebuilt graph reuses its buffers.

struct CountingAllocator;

thread_local! {
    static ALLOCATED_BYTES: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATED_BYTES.try_with(|n| n.set(n.get() + layout.size()));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATED_BYTES.try_with(|n| n.set(n.get() + new_size));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn allocated_bytes() -> usize {
    ALLOCATED_BYTES.with(Cell::get)
}

// ---------------------------------------------------------------------------
// Gradient checking.

/// Checks the tape's gradient of `sum(f(inputs) * weights)`, for fixed random
/// weights, against central differences in every input entry. The weights
/// make the check cover the whole Jacobian, not just its column sums.
fn check_gradients<F>(name: &str, inputs: &[Tensor<f64>], f: F)
where
    F: for<'g> Fn(&[Var<'g, f64>]) -> Var<'g, f64>,
{
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let shape = {
        let g = Graph::new();
        let vars: Vec<_> = inputs.iter().map(|t| g.input(t)).collect();
        f(&vars).shape()
    };
    let weights = Tensor::<f64>::uniform(shape.0, shape.1, -1.0, 1.0, &mut rng);
    let loss_of = |values: &[Tensor<f64>]| -> f64 {
        let g = Graph::new();
        let vars: Vec<_> = values.iter().map(|t| g.input(t)).collect();
        (f(&vars) * g.input(&weights)).sum().item()
    };

    let g = Graph::new();
    let vars: Vec<_> = inputs.iter().map(|t| g.variable(t)).collect();
    let loss = (f(&vars) * g.input(&weights)).sum();
    g.backward(loss, &mut Params::new());

    let h = 1e-6;
    for (k, var) in vars.iter().enumerate() {
        let analytic = g
            .grad(*var)
            .unwrap_or_else(|| Tensor::zeros(inputs[k].rows(), inputs[k].cols()));
        assert_eq!(
            analytic.shape(),
            inputs[k].shape(),
            "{name}: gradient shape of input {k}"
        );
        for e in 0..inputs[k].len() {
            let mut plus = inputs.to_vec();
            plus[k].as_mut_slice()[e] += h;
            let mut minus = inputs.to_vec();
            minus[k].as_mut_slice()[e] -= h;
            let numeric = (loss_of(&plus) - loss_of(&minus)) / (2.0 * h);
            let got = analytic.as_slice()[e];
            assert!(
                (got - numeric).abs() <= 1e-6 * numeric.abs().max(1.0),
                "{name}: input {k} of shape {:?}, entry {e}: tape {got}, central difference {numeric}",
                inputs[k].shape()
            );
        }
    }
}

fn random(rng: &mut ChaCha8Rng, shape: (usize, usize), low: f64, high: f64) -> Tensor<f64> {
    Tensor::uniform(shape.0, shape.1, low, high, rng)
}

fn random_shape(rng: &mut ChaCha8Rng) -> (usize, usize) {
    (rng.random_range(1..6), rng.random_range(1..6))
}

/// The shape pairs a binary op must handle for a full shape `(r, c)`: equal,
/// either side a row vector, a column or a scalar, and a column against a row.
fn broadcast_pairs((r, c): (usize, usize)) -> Vec<((usize, usize), (usize, usize))> {
    vec![
        ((r, c), (r, c)),
        ((r, c), (1, c)),
        ((r, c), (r, 1)),
        ((r, c), (1, 1)),
        ((1, c), (r, c)),
        ((r, 1), (r, c)),
        ((1, 1), (r, c)),
        ((r, 1), (1, c)),
    ]
}

#[test]
fn gradient_check_of_every_unary_op_on_random_shapes() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..4 {
        let shape = random_shape(&mut rng);
        let any = random(&mut rng, shape, -2.0, 2.0);
        let positive = random(&mut rng, shape, 0.2, 3.0);
        check_gradients("neg", std::slice::from_ref(&any), |v| -v[0]);
        check_gradients("add_scalar", std::slice::from_ref(&any), |v| v[0] + 1.5);
        check_gradients("sub_scalar", std::slice::from_ref(&any), |v| v[0] - 1.5);
        check_gradients("scalar_sub", std::slice::from_ref(&any), |v| 2.0 - v[0]);
        check_gradients("mul_scalar", std::slice::from_ref(&any), |v| v[0] * -3.0);
        check_gradients("div_scalar", std::slice::from_ref(&any), |v| v[0] / 4.0);
        check_gradients("tanh", std::slice::from_ref(&any), |v| v[0].tanh());
        check_gradients("relu", std::slice::from_ref(&any), |v| v[0].relu());
        check_gradients("exp", std::slice::from_ref(&any), |v| v[0].exp());
        check_gradients("log", std::slice::from_ref(&positive), |v| v[0].log());
        check_gradients("square", std::slice::from_ref(&any), |v| v[0].square());
        check_gradients("sqrt", std::slice::from_ref(&positive), |v| v[0].sqrt());
        check_gradients("clamp", std::slice::from_ref(&any), |v| {
            v[0].clamp(-0.7, 0.9)
        });
        check_gradients("sum", std::slice::from_ref(&any), |v| v[0].sum());
        check_gradients("mean", std::slice::from_ref(&any), |v| v[0].mean());
        check_gradients("row_sums", std::slice::from_ref(&any), |v| v[0].row_sums());
        check_gradients("col_sums", std::slice::from_ref(&any), |v| v[0].col_sums());
        check_gradients("row_means", std::slice::from_ref(&any), |v| {
            v[0].row_means()
        });
        check_gradients("col_means", std::slice::from_ref(&any), |v| {
            v[0].col_means()
        });
        // A node used twice accumulates both contributions.
        check_gradients("reuse", std::slice::from_ref(&any), |v| {
            v[0] * v[0].tanh() + v[0]
        });
    }
}

#[test]
fn gradient_check_of_every_binary_op_with_broadcasting() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..2 {
        let full = (rng.random_range(2..5), rng.random_range(2..5));
        for (a_shape, b_shape) in broadcast_pairs(full) {
            let a = random(&mut rng, a_shape, -2.0, 2.0);
            let b = random(&mut rng, b_shape, -2.0, 2.0);
            // Divisors kept away from zero.
            let b_positive = random(&mut rng, b_shape, 0.5, 2.0);
            let pair = [a.clone(), b];
            check_gradients("add", &pair, |v| v[0] + v[1]);
            check_gradients("sub", &pair, |v| v[0] - v[1]);
            check_gradients("mul", &pair, |v| v[0] * v[1]);
            check_gradients("minimum", &pair, |v| v[0].minimum(v[1]));
            check_gradients("maximum", &pair, |v| v[0].maximum(v[1]));
            check_gradients("div", &[a, b_positive], |v| v[0] / v[1]);
        }
    }
}

#[test]
fn gradient_check_of_matmul_and_linear() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..4 {
        let (n, k, m) = (
            rng.random_range(1..7),
            rng.random_range(1..7),
            rng.random_range(1..7),
        );
        let x = random(&mut rng, (n, k), -1.0, 1.0);
        let w = random(&mut rng, (k, m), -1.0, 1.0);
        let b = random(&mut rng, (1, m), -1.0, 1.0);
        check_gradients("matmul", &[x.clone(), w.clone()], |v| v[0].matmul(v[1]));
        check_gradients("linear", &[x.clone(), w.clone(), b.clone()], |v| {
            v[0].linear(v[1], v[2])
        });
        for activation in [Activation::Tanh, Activation::Relu, Activation::Identity] {
            check_gradients("linear_act", &[x.clone(), w.clone(), b.clone()], |v| {
                v[0].linear_act(v[1], v[2], activation)
            });
            // The output used twice: once through the fused node's own rule
            // and once more directly.
            check_gradients(
                "linear_act reused",
                &[x.clone(), w.clone(), b.clone()],
                |v| {
                    let y = v[0].linear_act(v[1], v[2], activation);
                    y * y.sum()
                },
            );
        }
        // Both operands the same node.
        let square = random(&mut rng, (n, n), -1.0, 1.0);
        check_gradients("matmul self", &[square], |v| v[0].matmul(v[0]));
    }
    // Shapes big enough for faer's blocked kernels rather than its small ones.
    let x = random(&mut rng, (40, 17), -1.0, 1.0);
    let w = random(&mut rng, (17, 19), -1.0, 1.0);
    let b = random(&mut rng, (1, 19), -1.0, 1.0);
    check_gradients("linear large", &[x, w, b], |v| {
        v[0].linear(v[1], v[2]).tanh()
    });
}

#[test]
fn gradient_check_of_gaussian_log_prob_and_entropy() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mean = random(&mut rng, (5, 2), -1.0, 1.0);
    let log_std = random(&mut rng, (1, 2), -1.0, 0.5);
    let actions = random(&mut rng, (5, 2), -2.0, 2.0);
    check_gradients(
        "gaussian_log_prob",
        &[mean.clone(), log_std.clone(), actions.clone()],
        |v| gaussian_log_prob(v[0], v[1], v[2]),
    );
    let per_row_log_std = random(&mut rng, (5, 2), -1.0, 0.5);
    check_gradients(
        "gaussian_log_prob per row",
        &[mean, per_row_log_std, actions],
        |v| gaussian_log_prob(v[0], v[1], v[2]),
    );
    check_gradients("gaussian_entropy", &[log_std], |v| gaussian_entropy(v[0]));
}

/// The PPO loss of Schulman et al. (2017) written from the ops: a Gaussian
/// policy from an MLP with a free log-std, the clipped surrogate, a value
/// MSE and an entropy bonus.
#[allow(clippy::too_many_arguments)]
fn ppo_loss<'g>(
    params: &Params<f64>,
    policy: &Mlp,
    value: &Mlp,
    log_std: nn::ParamId,
    g: &'g Graph<f64>,
    batch: &PpoBatch,
    clip: f64,
) -> Var<'g, f64> {
    let obs = g.input(&batch.observations);
    let mean = policy.forward(params, obs);
    let log_std = g.param(params, log_std);
    let log_prob = gaussian_log_prob(mean, log_std, g.input(&batch.actions));
    let ratio = (log_prob - g.input(&batch.old_log_probs)).exp();
    let advantages = g.input(&batch.advantages);
    let surrogate = (ratio * advantages).minimum(ratio.clamp(1.0 - clip, 1.0 + clip) * advantages);
    let policy_loss = -surrogate.mean();
    let value_loss = (value.forward(params, obs) - g.input(&batch.returns))
        .square()
        .mean();
    let entropy = gaussian_entropy(log_std).mean();
    policy_loss + value_loss * 0.5 - entropy * 0.01
}

struct PpoBatch {
    observations: Tensor<f64>,
    actions: Tensor<f64>,
    old_log_probs: Tensor<f64>,
    advantages: Tensor<f64>,
    returns: Tensor<f64>,
}

#[test]
fn gradient_check_of_a_whole_ppo_loss() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut params = Params::<f64>::new();
    let policy = Mlp::new(&mut params, "pi", &[3, 8, 8, 2], Activation::Tanh, &mut rng);
    let value = Mlp::new(&mut params, "v", &[3, 8, 8, 1], Activation::Tanh, &mut rng);
    let log_std = params.add("log_std", Tensor::from_rows(&[[-0.3, 0.2]]));
    let n = 16;
    let observations = random(&mut rng, (n, 3), -1.0, 1.0);
    let actions = random(&mut rng, (n, 2), -1.5, 1.5);
    let current = {
        let mean = policy.infer(&params, &observations);
        gaussian_log_prob_values(&mean, params.value(log_std), &actions)
    };
    // Old log-probabilities off by up to 0.35, so that about 40% of the
    // ratios fall outside the clip range.
    let noise = random(&mut rng, (n, 1), -0.35, 0.35);
    let batch = PpoBatch {
        old_log_probs: Tensor::from_fn(n, 1, |i, _| current[(i, 0)] + noise[(i, 0)]),
        advantages: random(&mut rng, (n, 1), -1.0, 1.0),
        returns: random(&mut rng, (n, 1), -1.0, 1.0),
        observations,
        actions,
    };
    let clip = 0.2;
    // At the current parameters the ratio is exp(-noise).
    let clipped = (0..n)
        .filter(|&i| ((-noise[(i, 0)]).exp() - 1.0).abs() > clip)
        .count();
    assert!(
        clipped > 2 && clipped < n - 2,
        "{clipped} of {n} ratios clipped: the batch should exercise both"
    );

    let g = Graph::new();
    let loss = ppo_loss(&params, &policy, &value, log_std, &g, &batch, clip);
    params.zero_grad();
    g.backward(loss, &mut params);

    let h = 1e-6;
    for id in params.ids() {
        for e in 0..params.value(id).len() {
            let mut shifted = params.clone();
            let loss_at = |shifted: &Params<f64>| {
                let g = Graph::new();
                ppo_loss(shifted, &policy, &value, log_std, &g, &batch, clip).item()
            };
            shifted.value_mut(id).as_mut_slice()[e] += h;
            let plus = loss_at(&shifted);
            shifted.value_mut(id).as_mut_slice()[e] -= 2.0 * h;
            let minus = loss_at(&shifted);
            let numeric = (plus - minus) / (2.0 * h);
            let got = params.grad(id).as_slice()[e];
            assert!(
                (got - numeric).abs() <= 1e-6 * numeric.abs().max(1.0),
                "{} entry {e}: tape {got}, central difference {numeric}",
                params.name(id)
            );
        }
    }
}

// ---------------------------------------------------------------------------
// Hand-derived values.

#[test]
fn hand_derived_tanh_and_broadcast_bias() {
    let g = Graph::<f64>::new();
    // y = tanh(x) at x = 0.5: dy/dx = 1 - tanh(0.5)^2.
    let x = g.variable(&Tensor::scalar(0.5));
    let y = x.tanh();
    g.backward(y, &mut Params::new());
    assert!((y.item() - 0.462_117_157_260_009_8).abs() < 1e-15);
    assert!((x.grad().unwrap().item() - (1.0 - 0.5f64.tanh().powi(2))).abs() < 1e-15);

    // loss = sum((x + b)^2) with x = [[1, 2], [3, 4]] and b = [10, 20] added to
    // each row: d loss / d b_j = sum_i 2 (x_ij + b_j) = [2 (11 + 13), 2 (22 + 24)].
    let g = Graph::<f64>::new();
    let x = g.input(&Tensor::from_rows(&[[1.0, 2.0], [3.0, 4.0]]));
    let b = g.variable(&Tensor::from_rows(&[[10.0, 20.0]]));
    let loss = (x + b).square().sum();
    g.backward(loss, &mut Params::new());
    assert_eq!(loss.item(), 121.0 + 484.0 + 169.0 + 576.0);
    assert_eq!(b.grad().unwrap().as_slice(), &[48.0, 92.0]);
}

#[test]
fn hand_derived_minimum_splits_ties_and_division() {
    // min(a, b) with a = [1, 2, 3], b = [2, 2, 1]: d/da = [1, 1/2, 0],
    // d/db = [0, 1/2, 1].
    let g = Graph::<f64>::new();
    let a = g.variable(&Tensor::from_rows(&[[1.0, 2.0, 3.0]]));
    let b = g.variable(&Tensor::from_rows(&[[2.0, 2.0, 1.0]]));
    g.backward(a.minimum(b).sum(), &mut Params::new());
    assert_eq!(a.grad().unwrap().as_slice(), &[1.0, 0.5, 0.0]);
    assert_eq!(b.grad().unwrap().as_slice(), &[0.0, 0.5, 1.0]);

    // y = a / b at a = 3, b = 2: dy/da = 1/2, dy/db = -3/4.
    let g = Graph::<f64>::new();
    let a = g.variable(&Tensor::scalar(3.0));
    let b = g.variable(&Tensor::scalar(2.0));
    g.backward(a / b, &mut Params::new());
    assert_eq!(a.grad().unwrap().item(), 0.5);
    assert_eq!(b.grad().unwrap().item(), -0.75);
}

#[test]
fn hand_derived_gaussian_log_prob_and_entropy() {
    // One action a = 2 under mean 0 and std 2 (log_std = ln 2): z = (a - mean) / std = 1,
    // log p = -z^2 / 2 - ln 2 - ln(2 pi) / 2,
    // d log p / d mean = (a - mean) / std^2 = 1/2,
    // d log p / d log_std = z^2 - 1 = 0.
    let g = Graph::<f64>::new();
    let mean = g.variable(&Tensor::scalar(0.0));
    let log_std = g.variable(&Tensor::scalar(2f64.ln()));
    let log_prob = gaussian_log_prob(mean, log_std, g.input(&Tensor::scalar(2.0)));
    g.backward(log_prob, &mut Params::new());
    let expected = -0.5 - 2f64.ln() - 0.5 * std::f64::consts::TAU.ln();
    assert!((log_prob.item() - expected).abs() < 1e-15);
    assert!((mean.grad().unwrap().item() - 0.5).abs() < 1e-15);
    assert!(log_std.grad().unwrap().item().abs() < 1e-15);

    // Entropy of two dimensions with log_std = [0, ln 2]:
    // ln 2 + 2 (1 + ln(2 pi)) / 2 = ln 2 + 1 + ln(2 pi); d/d log_std = [1, 1].
    let g = Graph::<f64>::new();
    let log_std = g.variable(&Tensor::from_rows(&[[0.0, 2f64.ln()]]));
    let entropy = gaussian_entropy(log_std);
    g.backward(entropy, &mut Params::new());
    let expected = 2f64.ln() + 1.0 + std::f64::consts::TAU.ln();
    assert!((entropy.item() - expected).abs() < 1e-14);
    assert_eq!(log_std.grad().unwrap().as_slice(), &[1.0, 1.0]);
}

// ---------------------------------------------------------------------------
// Adam.

/// The update of Kingma and Ba (2015, Algorithm 1), written out directly.
fn textbook_adam(p0: f64, grad: impl Fn(f64) -> f64, config: AdamConfig, steps: usize) -> Vec<f64> {
    let (mut p, mut m, mut v) = (p0, 0.0, 0.0);
    let mut trajectory = Vec::new();
    for t in 1..=steps as i32 {
        let g = grad(p);
        m = config.beta1 * m + (1.0 - config.beta1) * g;
        v = config.beta2 * v + (1.0 - config.beta2) * g * g;
        let m_hat = m / (1.0 - config.beta1.powi(t));
        let v_hat = v / (1.0 - config.beta2.powi(t));
        p -= config.lr * m_hat / (v_hat.sqrt() + config.eps);
        trajectory.push(p);
    }
    trajectory
}

fn run_adam<T: nn::Float>(p0: f64, config: AdamConfig, steps: usize) -> Vec<f64> {
    let mut params = Params::<T>::new();
    let p = params.add("p", Tensor::scalar(T::from_f64(p0)));
    let mut adam = Adam::new(config, &params);
    let mut trajectory = Vec::new();
    for _ in 0..steps {
        // loss = p^2, so the gradient is 2 p.
        let g = Graph::new();
        let loss = g.param(&params, p).square().sum();
        params.zero_grad();
        g.backward(loss, &mut params);
        adam.step(&mut params);
        trajectory.push(params.value(p).item().to_f64());
    }
    trajectory
}

#[test]
fn adam_matches_the_published_rule() {
    let config = AdamConfig {
        lr: 0.1,
        ..AdamConfig::default()
    };
    let expected = textbook_adam(1.0, |p| 2.0 * p, config, 5);
    // The first step moves by lr g / (|g| + eps): from 1 to 1 - 0.1 * 2 / (2 + 1e-8).
    assert!((expected[0] - (1.0 - 0.1 * 2.0 / (2.0 + 1e-8))).abs() < 1e-15);
    // The second, by hand, taking p = 0.9 (eps shifts it by 5e-10): g = 1.8,
    // m = 0.9 * 0.2 + 0.1 * 1.8 = 0.36, v = 0.999 * 0.004 + 0.001 * 3.24 = 0.007236,
    // m_hat = 0.36 / 0.19, v_hat = 0.007236 / 0.001999.
    let second = 0.9 - 0.1 * (0.36 / 0.19) / ((0.007236f64 / 0.001999).sqrt() + 1e-8);
    assert!(
        (expected[1] - second).abs() < 1e-8,
        "{} vs {second}",
        expected[1]
    );

    for (got, want) in run_adam::<f64>(1.0, config, 5).iter().zip(&expected) {
        assert!((got - want).abs() < 1e-12, "f64: {got} vs {want}");
    }
    for (got, want) in run_adam::<f32>(1.0, config, 5).iter().zip(&expected) {
        assert!((got - want).abs() < 1e-6, "f32: {got} vs {want}");
    }
}

// ---------------------------------------------------------------------------
// Training, determinism, resume.

/// The sin regression: 1 -> 32 -> 32 -> 1 tanh MLP, full batch of 128 points
/// on [-pi, pi], Adam with lr 3e-3 and gradients clipped to norm 1. Returns the loss after each step and the
/// final parameters.
fn fit_sin(seed: u64, steps: usize) -> (Vec<f32>, Params<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut params = Params::<f32>::new();
    let mlp = Mlp::new(
        &mut params,
        "mlp",
        &[1, 32, 32, 1],
        Activation::Tanh,
        &mut rng,
    );
    let mut adam = Adam::new(
        AdamConfig {
            lr: 0.003,
            ..AdamConfig::default()
        },
        &params,
    );
    let n = 128;
    let x = Tensor::from_fn(n, 1, |i, _| {
        -std::f32::consts::PI + 2.0 * std::f32::consts::PI * i as f32 / (n - 1) as f32
    });
    let y = x.map(f32::sin);
    let mut losses = Vec::new();
    let mut g = Graph::new();
    for _ in 0..steps {
        g.reset();
        let loss = (mlp.forward(&params, g.input(&x)) - g.input(&y))
            .square()
            .mean();
        params.zero_grad();
        g.backward(loss, &mut params);
        params.clip_grad_norm(1.0);
        adam.step(&mut params);
        losses.push(loss.item());
    }
    (losses, params)
}

#[test]
fn training_smoke_test_fits_sin_deterministically() {
    let (losses, params) = fit_sin(0, 500);
    let last = *losses.last().unwrap();
    assert!(
        losses[0] > 0.1,
        "the untrained loss {} should be large",
        losses[0]
    );
    // 500 steps bring the mean squared error under 1e-3: seed 0 ends at
    // 3.4e-5, seeds 1 to 3 between 2e-5 and 1e-4, and Adam's occasional spikes
    // after step 400 stay below 8e-4.
    assert!(last < 1e-3, "final loss {last}");
    // The same seed gives the same bits, here and on another thread.
    let (again, params_again) = std::thread::spawn(|| fit_sin(0, 500)).join().unwrap();
    assert_eq!(losses, again);
    assert_eq!(params.to_flat(), params_again.to_flat());
}

#[test]
fn save_and_resume_continue_exactly() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut params = Params::<f32>::new();
    let mlp = Mlp::new(&mut params, "mlp", &[2, 16, 1], Activation::Tanh, &mut rng);
    let config = AdamConfig {
        lr: 3e-3,
        ..AdamConfig::default()
    };
    let mut adam = Adam::new(config, &params);
    let x = Tensor::<f32>::uniform(64, 2, -1.0, 1.0, &mut rng);
    let y = Tensor::from_fn(64, 1, |i, _| x[(i, 0)] * x[(i, 1)]);
    let step = |params: &mut Params<f32>, adam: &mut Adam<f32>| {
        let g = Graph::new();
        let loss = (mlp.forward(params, g.input(&x)) - g.input(&y))
            .square()
            .mean();
        params.zero_grad();
        g.backward(loss, params);
        adam.step(params);
    };
    for _ in 0..10 {
        step(&mut params, &mut adam);
    }
    let saved_params = serde_json::to_string(&params).unwrap();
    let saved_adam = serde_json::to_string(&adam).unwrap();
    let saved_mlp = serde_json::to_string(&mlp).unwrap();
    for _ in 0..10 {
        step(&mut params, &mut adam);
    }

    let mut resumed_params: Params<f32> = serde_json::from_str(&saved_params).unwrap();
    let mut resumed_adam: Adam<f32> = serde_json::from_str(&saved_adam).unwrap();
    let resumed_mlp: Mlp = serde_json::from_str(&saved_mlp).unwrap();
    assert_eq!(resumed_mlp, mlp);
    assert_eq!(resumed_adam.steps(), 10);
    for _ in 0..10 {
        step(&mut resumed_params, &mut resumed_adam);
    }
    assert_eq!(resumed_params.to_flat(), params.to_flat());
    assert_eq!(resumed_adam, adam);
}

#[test]
fn inference_matches_the_tape_bit_for_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut params = Params::<f32>::new();
    let policy = Mlp::new(
        &mut params,
        "pi",
        &[8, 64, 64, 2],
        Activation::Tanh,
        &mut rng,
    );
    let log_std = params.add_vector("log_std", 2, -0.5);
    for rows in [1, 7, 300] {
        let x = Tensor::<f32>::randn(rows, 8, &mut rng);
        let g = Graph::new();
        let mean_on_tape = policy.forward(&params, g.input(&x));
        let inferred = policy.infer(&params, &x);
        assert_eq!(mean_on_tape.value(), inferred, "batch of {rows}");

        let actions = nn::sample_gaussian(&inferred, params.value(log_std), &mut rng);
        let on_tape =
            gaussian_log_prob(mean_on_tape, g.param(&params, log_std), g.input(&actions)).value();
        assert_eq!(
            on_tape,
            gaussian_log_prob_values(&inferred, params.value(log_std), &actions)
        );
    }
}

#[test]
fn the_fused_layer_matches_its_parts_bit_for_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let x = Tensor::<f32>::randn(50, 8, &mut rng);
    let w = Tensor::<f32>::randn(8, 64, &mut rng);
    let b = Tensor::<f32>::randn(1, 64, &mut rng);
    for activation in [Activation::Tanh, Activation::Relu, Activation::Identity] {
        let g = Graph::new();
        let (xv, wv, bv) = (g.input(&x), g.variable(&w), g.variable(&b));
        let fused = xv.linear_act(wv, bv, activation);
        let parts = activation.apply(xv.linear(wv, bv));
        assert_eq!(fused.value(), parts.value(), "{activation:?}");
    }
}

/// `Mlp::forward` records a chain of layers, which `backward` differentiates
/// in one row-blocked pass; the same layers recorded one at a time are
/// differentiated node by node. Both must give the same bits, for every
/// parameter and for an input that wants its gradient, over batches of one
/// block and of several, and with a second use of the output's input after
/// the chain (so that its gradient is accumulated, not written).
#[test]
fn a_chain_of_layers_differentiates_as_its_layers_one_at_a_time() {
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    for (activation, outputs) in [
        (Activation::Tanh, 1),
        (Activation::Tanh, 2),
        (Activation::Relu, 2),
    ] {
        let mut params = Params::<f32>::new();
        let mlp = Mlp::new(
            &mut params,
            "net",
            &[6, 64, 64, outputs],
            activation,
            &mut rng,
        );
        let ids: Vec<_> = params.ids().collect();
        for rows in [7usize, 600, 1037] {
            let x = Tensor::<f32>::randn(rows, 6, &mut rng);
            let target = Tensor::<f32>::randn(rows, outputs, &mut rng);
            let gradients = |chained: bool, params: &mut Params<f32>| {
                params.zero_grad();
                let g = Graph::new();
                let xv = g.variable(&x);
                let out = if chained {
                    mlp.forward(params, xv)
                } else {
                    let mut h = xv;
                    for (k, pair) in ids.chunks(2).enumerate() {
                        let (w, b) = (g.param(params, pair[0]), g.param(params, pair[1]));
                        h = if k + 1 < ids.len() / 2 {
                            h.linear_act(w, b, activation)
                        } else {
                            h.linear(w, b)
                        };
                    }
                    h
                };
                let loss = (out - g.input(&target)).square().mean() + xv.square().mean();
                g.backward(loss, params);
                let dx = g.grad(xv).expect("the input wants its gradient");
                let grads: Vec<Tensor<f32>> =
                    ids.iter().map(|&id| params.grad(id).clone()).collect();
                (dx, grads)
            };
            let (dx_chain, chain) = gradients(true, &mut params);
            let (dx_layers, layers) = gradients(false, &mut params);
            let what = format!("{activation:?}, {outputs} outputs, {rows} rows");
            assert_eq!(dx_chain.as_slice().len(), rows * 6);
            assert!(
                dx_chain
                    .as_slice()
                    .iter()
                    .zip(dx_layers.as_slice())
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "input gradient differs: {what}"
            );
            for (id, (a, b)) in ids.iter().zip(chain.iter().zip(&layers)) {
                assert!(
                    a.as_slice().iter().any(|v| *v != 0.0),
                    "{} has no gradient: {what}",
                    params.name(*id)
                );
                assert!(
                    a.as_slice()
                        .iter()
                        .zip(b.as_slice())
                        .all(|(p, q)| p.to_bits() == q.to_bits()),
                    "gradient of {} differs: {what}",
                    params.name(*id)
                );
            }
        }
    }
}

#[test]
fn gradients_accumulate_across_backward_passes() {
    let mut params = Params::<f64>::new();
    let w = params.add("w", Tensor::from_rows(&[[1.0, -2.0]]));
    let g = Graph::new();
    let loss = g.param(&params, w).square().sum();
    g.backward(loss, &mut params);
    g.backward(loss, &mut params);
    // d/dw sum(w^2) = 2 w, twice.
    assert_eq!(params.grad(w).as_slice(), &[4.0, -8.0]);
    params.zero_grad();
    assert_eq!(params.grad(w).as_slice(), &[0.0, 0.0]);
}

#[test]
fn a_rebuilt_graph_reuses_its_buffers() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut params = Params::<f32>::new();
    let policy = Mlp::new(
        &mut params,
        "pi",
        &[8, 64, 64, 2],
        Activation::Tanh,
        &mut rng,
    );
    let log_std = params.add_vector("log_std", 2, 0.0);
    let mut adam = Adam::new(AdamConfig::default(), &params);
    let x = Tensor::<f32>::randn(2000, 8, &mut rng);
    let actions = Tensor::<f32>::randn(2000, 2, &mut rng);
    let mut g = Graph::new();
    let mut step = |g: &mut Graph<f32>| {
        g.reset();
        let mean = policy.forward(&params, g.input(&x));
        let loss = -gaussian_log_prob(mean, g.param(&params, log_std), g.input(&actions)).mean();
        params.zero_grad();
        g.backward(loss, &mut params);
        adam.step(&mut params);
    };
    let before = allocated_bytes();
    step(&mut g);
    let first = allocated_bytes() - before;
    let before = allocated_bytes();
    step(&mut g);
    let second = allocated_bytes() - before;
    // The first step allocates every activation (megabytes); later ones at
    // most faer's small packing buffers.
    assert!(first > 2_000_000, "first step allocated {first} bytes");
    assert!(
        second < first / 100,
        "second step allocated {second} bytes, first {first}"
    );
}

// ---------------------------------------------------------------------------
// Bad input.

/// Runs `f`, expecting a panic; returns its message and the file it was
/// raised in.
fn panic_of(f: impl FnOnce() + std::panic::UnwindSafe) -> (String, String) {
    thread_local! {
        static LOCATION: Cell<Option<&'static str>> = const { Cell::new(None) };
    }
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        // Leaked once per expected panic: a few bytes in a test.
        let file: &'static str = Box::leak(
            info.location()
                .map_or(String::new(), |l| l.file().to_string())
                .into_boxed_str(),
        );
        LOCATION.with(|cell| cell.set(Some(file)));
    }));
    let result = std::panic::catch_unwind(f);
    std::panic::set_hook(previous);
    let payload = result.expect_err("expected a panic");
    let message = payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default();
    (
        message,
        LOCATION.with(Cell::get).unwrap_or_default().to_string(),
    )
}

#[test]
fn shape_mismatches_panic_at_the_call_naming_both_shapes() {
    let here = file!();
    type Case = Box<dyn FnOnce() + std::panic::UnwindSafe>;
    let cases: Vec<(&str, Case)> = vec![
        (
            "matmul: shapes (2, 3) and (4, 5) do not chain",
            Box::new(|| {
                let g = Graph::<f32>::new();
                let _ = g
                    .input(&Tensor::zeros(2, 3))
                    .matmul(g.input(&Tensor::zeros(4, 5)));
            }),
        ),
        (
            "add: shapes (3, 4) and (2, 4) do not broadcast",
            Box::new(|| {
                let g = Graph::<f32>::new();
                let _ = g.input(&Tensor::zeros(3, 4)) + g.input(&Tensor::zeros(2, 4));
            }),
        ),
        (
            "minimum: shapes (3, 2) and (2, 2) do not broadcast",
            Box::new(|| {
                let g = Graph::<f32>::new();
                let _ = g
                    .input(&Tensor::zeros(3, 2))
                    .minimum(g.input(&Tensor::zeros(2, 2)));
            }),
        ),
        (
            "linear: bias (1, 3) does not fit weight (4, 2)",
            Box::new(|| {
                let g = Graph::<f32>::new();
                let x = g.input(&Tensor::zeros(5, 4));
                let _ = x.linear(g.input(&Tensor::zeros(4, 2)), g.input(&Tensor::zeros(1, 3)));
            }),
        ),
        (
            "Mlp::infer: input (5, 3) does not fit a network of 4 inputs",
            Box::new(|| {
                let mut params = Params::<f32>::new();
                let mlp = Mlp::new(
                    &mut params,
                    "m",
                    &[4, 2],
                    Activation::Tanh,
                    &mut ChaCha8Rng::seed_from_u64(0),
                );
                let _ = mlp.infer(&params, &Tensor::zeros(5, 3));
            }),
        ),
        (
            "backward: the loss has shape (2, 1), not (1, 1)",
            Box::new(|| {
                let g = Graph::<f32>::new();
                let loss = g.variable(&Tensor::zeros(2, 1)).tanh();
                g.backward(loss, &mut Params::new());
            }),
        ),
    ];
    for (expected, case) in cases {
        let (message, file) = panic_of(case);
        assert!(
            message.contains(expected),
            "message {message:?} lacks {expected:?}"
        );
        assert_eq!(
            file, here,
            "the panic for {expected:?} should point at the caller"
        );
    }
}

#[test]
fn a_layer_used_with_another_store_is_a_hard_error() {
    // The policy's layers read with the value network's store: in release
    // builds too, a panic naming the shapes, never a silent truncation.
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut pi = Params::<f32>::new();
    pi.add_vector("log_std", 2, 0.0);
    let policy = Mlp::new(&mut pi, "pi", &[4, 8, 2], Activation::Tanh, &mut rng);
    let mut v = Params::<f32>::new();
    let _value = Mlp::new(&mut v, "v", &[4, 8, 1], Activation::Tanh, &mut rng);
    let x = Tensor::<f32>::zeros(3, 4);
    assert_eq!(policy.infer(&pi, &x).shape(), (3, 2));
    let wrong = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| policy.infer(&v, &x)));
    let message = *wrong.unwrap_err().downcast::<String>().unwrap();
    assert!(
        message.contains(
            "parameter id 1 was made for another store: this store's tensor 1 is `v.0.bias`"
        ),
        "{message}"
    );
    // A store of the same layout and names (a clone, a loaded checkpoint)
    // is the layer's own; one whose tensors changed shape is still refused
    // by the layer, naming the shapes.
    let same = pi.clone();
    assert_eq!(policy.infer(&same, &x).shape(), (3, 2));
    let mut reshaped = pi.clone();
    *reshaped.value_mut(policy.layers[0].bias) = Tensor::zeros(1, 3);
    let wrong =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| policy.infer(&reshaped, &x)));
    let message = *wrong.unwrap_err().downcast::<String>().unwrap();
    assert!(
        message.contains("a layer of 4 inputs and 8 outputs finds a weight (4, 8) (`pi.0.weight`) and a bias (1, 3)"),
        "{message}"
    );
}
