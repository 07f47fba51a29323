//! Single-thread timings of the paper's networks on a batch of 10000 rows,
//! next to faer's raw matrix products on the same shapes.
//!
//! Run with `cargo bench -p nn`. Each figure is the median of repeated runs,
//! ours and faer's alternating in rounds of a few runs; the ratio is the
//! median over adjacent rounds of faer's time over ours. GFLOP/s counts the matrix products only
//! (2 m n k per product), the usual convention, so the ratio to raw faer is
//! the share of time spent in them.

use std::hint::black_box;
use std::time::Instant;

use faer::{Accum, Mat, Par};
use nn::{Activation, Adam, AdamConfig, Graph, Mlp, MseBuffers, Params, Tensor, gaussian_log_prob};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const BATCH: usize = 10_000;
const HIDDEN: usize = 64;
const ACTIONS: usize = 2;

/// The median wall time of `f` in milliseconds, after a warm-up.
fn median_ms(repeats: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..3 {
        f();
    }
    let mut times: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[repeats / 2]
}

/// Matrix-product FLOPs of a forward pass through layers of these widths.
fn forward_flops(sizes: &[usize]) -> f64 {
    sizes
        .windows(2)
        .map(|w| 2.0 * (BATCH * w[0] * w[1]) as f64)
        .sum()
}

/// Matrix-product FLOPs of a forward and backward pass: the forward products,
/// every weight gradient `X^T dY` (as many again) and every input gradient
/// `dY W^T` except the first layer's (its input is data).
fn update_flops(sizes: &[usize]) -> f64 {
    let input_grads: f64 = sizes
        .windows(2)
        .skip(1)
        .map(|w| 2.0 * (BATCH * w[0] * w[1]) as f64)
        .sum();
    2.0 * forward_flops(sizes) + input_grads
}

/// faer alone on the products of one forward pass, or of one forward and
/// backward pass, with every buffer allocated up front.
struct RawProducts {
    sizes: Vec<usize>,
    inputs: Vec<Mat<f32>>,
    weights: Vec<Mat<f32>>,
    outputs: Vec<Mat<f32>>,
    weight_grads: Vec<Mat<f32>>,
    input_grads: Vec<Mat<f32>>,
}

impl RawProducts {
    fn new(sizes: &[usize]) -> Self {
        let layer = |f: &dyn Fn(usize, usize) -> Mat<f32>| -> Vec<Mat<f32>> {
            sizes.windows(2).map(|w| f(w[0], w[1])).collect()
        };
        RawProducts {
            sizes: sizes.to_vec(),
            inputs: layer(&|i, _| Mat::from_fn(BATCH, i, |r, c| ((r + c) % 7) as f32 * 0.1)),
            weights: layer(&|i, o| Mat::from_fn(i, o, |r, c| ((r * 3 + c) % 5) as f32 * 0.1)),
            outputs: layer(&|_, o| Mat::zeros(BATCH, o)),
            weight_grads: layer(&|i, o| Mat::zeros(i, o)),
            input_grads: layer(&|i, _| Mat::zeros(BATCH, i)),
        }
    }

    fn forward(&mut self) {
        for k in 0..self.sizes.len() - 1 {
            faer::linalg::matmul::matmul(
                self.outputs[k].as_mut(),
                Accum::Replace,
                self.inputs[k].as_ref(),
                self.weights[k].as_ref(),
                1.0,
                Par::Seq,
            );
        }
    }

    fn forward_backward(&mut self) {
        self.forward();
        for k in (0..self.sizes.len() - 1).rev() {
            // The output buffer stands in for the output gradient.
            faer::linalg::matmul::matmul(
                self.weight_grads[k].as_mut(),
                Accum::Replace,
                self.inputs[k].as_ref().transpose(),
                self.outputs[k].as_ref(),
                1.0,
                Par::Seq,
            );
            if k > 0 {
                faer::linalg::matmul::matmul(
                    self.input_grads[k].as_mut(),
                    Accum::Replace,
                    self.outputs[k].as_ref(),
                    self.weights[k].as_ref().transpose(),
                    1.0,
                    Par::Seq,
                );
            }
        }
    }
}

/// Times `ours` and `raw` in alternating rounds of [`ROUND`] runs each,
/// after a warm-up: the median of each in milliseconds, and the median over
/// the rounds of `raw`'s median time over `ours`'s in the round before. On a
/// shared machine whose speed drifts over seconds, the ratio of adjacent
/// rounds is steadier than the ratio of two medians taken one after the
/// other; rounds of several runs keep each side's buffers as warm in the
/// cache as a run of repeats would.
fn paired_ms(repeats: usize, mut ours: impl FnMut(), mut raw: impl FnMut()) -> (f64, f64, f64) {
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let round = |f: &mut dyn FnMut()| {
        let mut times: Vec<f64> = (0..ROUND)
            .map(|_| {
                let start = Instant::now();
                f();
                start.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        (median(&mut times), times)
    };
    round(&mut ours);
    round(&mut raw);
    let (mut a, mut b, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..repeats.div_ceil(ROUND).max(3) {
        let (m_ours, t_ours) = round(&mut ours);
        let (m_raw, t_raw) = round(&mut raw);
        a.extend(t_ours);
        b.extend(t_raw);
        ratios.push(m_raw / m_ours);
    }
    (median(&mut a), median(&mut b), median(&mut ratios))
}

/// Runs per side in one round of [`paired_ms`].
const ROUND: usize = 5;

/// One row: our median time and rate, faer's on the same products, and the
/// paired ratio (faer's time over ours: 1 means no cost beyond the products).
fn report(name: &str, (ms, raw_ms, ratio): (f64, f64, f64), flops: f64) {
    let gflops = flops / (ms * 1e-3) / 1e9;
    let raw_gflops = flops / (raw_ms * 1e-3) / 1e9;
    println!(
        "{name:<34} {ms:>8.3} ms {gflops:>7.1} GFLOP/s | faer alone {raw_ms:>7.3} ms {raw_gflops:>7.1} GFLOP/s | ratio {ratio:>5.2}"
    );
}

fn bench_inputs(inputs: usize, repeats: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let policy_sizes = [inputs, HIDDEN, HIDDEN, ACTIONS];
    let value_sizes = [inputs, HIDDEN, HIDDEN, 1];
    let mut policy_params = Params::<f32>::new();
    let policy = Mlp::new(
        &mut policy_params,
        "pi",
        &policy_sizes,
        Activation::Tanh,
        &mut rng,
    );
    let log_std = policy_params.add_vector("log_std", ACTIONS, -0.5);
    let mut value_params = Params::<f32>::new();
    let value = Mlp::new(
        &mut value_params,
        "v",
        &value_sizes,
        Activation::Tanh,
        &mut rng,
    );
    let mut policy_adam = Adam::new(AdamConfig::default(), &policy_params);
    let mut value_adam = Adam::new(AdamConfig::default(), &value_params);

    let observations = Tensor::<f32>::randn(BATCH, inputs, &mut rng);
    let actions = Tensor::<f32>::randn(BATCH, ACTIONS, &mut rng);
    let returns = Tensor::<f32>::randn(BATCH, 1, &mut rng);

    let mut raw_policy = RawProducts::new(&policy_sizes);
    let mut raw_value = RawProducts::new(&value_sizes);
    let (fp, fv) = (forward_flops(&policy_sizes), forward_flops(&value_sizes));
    println!(
        "\n{inputs} inputs -> {HIDDEN} -> {HIDDEN} -> {ACTIONS} (policy) / 1 (value), tanh, batch {BATCH}:"
    );

    let timing = paired_ms(
        repeats,
        || {
            black_box(policy.infer(&policy_params, &observations));
        },
        || raw_policy.forward(),
    );
    report("forward policy (no tape)", timing, fp);
    let timing = paired_ms(
        repeats,
        || {
            black_box(value.infer(&value_params, &observations));
        },
        || raw_value.forward(),
    );
    report("forward value (no tape)", timing, fv);
    let timing = paired_ms(
        repeats,
        || {
            black_box(policy.infer(&policy_params, &observations));
            black_box(value.infer(&value_params, &observations));
        },
        || {
            raw_policy.forward();
            raw_value.forward();
        },
    );
    report("forward both (no tape)", timing, fp + fv);
    let mut g = Graph::<f32>::new();
    let timing = paired_ms(
        repeats,
        || {
            g.reset();
            let x = g.input(&observations);
            black_box(policy.forward(&policy_params, x).shape());
            black_box(value.forward(&value_params, x).shape());
        },
        || {
            raw_policy.forward();
            raw_value.forward();
        },
    );
    report("forward both (on the tape)", timing, fp + fv);

    let mut g = Graph::<f32>::new();
    let timing = paired_ms(
        repeats,
        || {
            g.reset();
            let mean = policy.forward(&policy_params, g.input(&observations));
            let log_prob =
                gaussian_log_prob(mean, g.param(&policy_params, log_std), g.input(&actions));
            let loss = -log_prob.mean();
            policy_params.zero_grad();
            g.backward(loss, &mut policy_params);
            policy_adam.step(&mut policy_params);
        },
        || raw_policy.forward_backward(),
    );
    report(
        "policy step (log-prob, bwd, Adam)",
        timing,
        update_flops(&policy_sizes),
    );
    let mut g = Graph::<f32>::new();
    let timing = paired_ms(
        repeats,
        || {
            g.reset();
            let prediction = value.forward(&value_params, g.input(&observations));
            let loss = (prediction - g.input(&returns)).square().mean();
            value_params.zero_grad();
            g.backward(loss, &mut value_params);
            value_adam.step(&mut value_params);
        },
        || raw_value.forward_backward(),
    );
    report(
        "value step on the tape (MSE, bwd, Adam)",
        timing,
        update_flops(&value_sizes),
    );
    let mut buffers = MseBuffers::new();
    let timing = paired_ms(
        repeats,
        || {
            value_params.zero_grad();
            black_box(value.mse_backward(&mut value_params, &observations, &returns, &mut buffers));
            value_adam.step(&mut value_params);
        },
        || raw_value.forward_backward(),
    );
    report(
        "value step, fused (MSE, bwd, Adam)",
        timing,
        update_flops(&value_sizes),
    );
}

fn bench_small_batches(repeats: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut params = Params::<f32>::new();
    let policy = Mlp::new(
        &mut params,
        "pi",
        &[8, HIDDEN, HIDDEN, ACTIONS],
        Activation::Tanh,
        &mut rng,
    );
    println!("\nforward policy (no tape), 8 inputs, small batches:");
    for rows in [1, 10, 100, 1000] {
        let x = Tensor::<f32>::randn(rows, 8, &mut rng);
        // Many calls per timing, so that the clock's resolution does not matter.
        let calls = 10_000 / rows;
        let ms = median_ms(repeats, || {
            for _ in 0..calls {
                black_box(policy.infer(&params, &x));
            }
        });
        println!(
            "  batch {rows:>5}: {:>9.2} us per call",
            ms * 1e3 / calls as f64
        );
    }
}

fn main() {
    use faer::traits::pulp;
    println!("nn benchmark: one thread (faer Par::Seq), f32, median of repeated runs");
    // pulp's `Arch` is the level faer's own SIMD code and our elementwise
    // loops run at; faer's large matrix products pick AVX-512 by themselves
    // when the processor has it.
    let arch = format!("{:?}", pulp::Arch::new());
    let level = arch.split('(').next().unwrap_or(&arch);
    #[cfg(target_arch = "x86_64")]
    let avx512 = std::arch::is_x86_feature_detected!("avx512f");
    #[cfg(not(target_arch = "x86_64"))]
    let avx512 = false;
    println!(
        "SIMD: pulp dispatches to {level} (V3 = AVX2 + FMA, V4 = AVX-512); avx512f detected at run time: {avx512}"
    );
    let repeats = std::env::var("NN_BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(41);
    // Half a second of work first, so that the first figures do not pay for
    // the processor waking up.
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < 0.5 {
        RawProducts::new(&[8, HIDDEN, HIDDEN, ACTIONS]).forward_backward();
    }
    for inputs in [4, 8] {
        bench_inputs(inputs, repeats);
    }
    bench_small_batches(repeats.min(15));
}
