//! The loops behind the ops, shared by the tape and by tape-free inference so
//! that both give bit-identical results.
//!
//! Elementwise loops run inside [`simd`], which compiles them once more with
//! the widest instruction set `pulp` detects (AVX2 + FMA on x86-64) and picks
//! that copy at run time; the compiler then vectorises them. Rust never fuses
//! a multiply and an add on its own (and the explicit `mul_add`s of
//! [`tanh_f32`](crate::tanh_f32) round once whether or not the hardware has
//! FMA), so every copy rounds the same way and the choice cannot change a
//! result. Sums use a fixed tree of 16 partial sums for the same reason: the
//! order of additions is fixed by the code, not by the vector width.

use faer::traits::pulp::Arch;
use faer::{Accum, MatMut, MatRef, Par};

use std::iter::zip;

use crate::{Activation, Float, Tensor};

/// Runs `f` compiled for the best instruction set available, for loops of
/// about `len` iterations.
///
/// Only code inlined into `f` gets the wider instructions, and the compiler
/// inlines a closure's body at its own discretion. So each kernel below is a
/// thin function whose closure only calls an `#[inline(always)]` body: the
/// closure is trivially inlined, and the body with it.
///
/// With AVX-512 (`avx512f/bw/dq/vl`) and loops of at least
/// [`AVX512_MIN_LEN`] iterations, `f` runs in an AVX-512 copy, twice the
/// lanes of AVX2; shorter loops would run mostly in the scalar tail of
/// 16-lane code, so they get `pulp`'s AVX2 + FMA copy. The choice cannot
/// change a result: the code is the same scalar Rust, compiled under other
/// target features, and the compiler keeps IEEE semantics (no contraction,
/// no reassociation) at every width.
#[inline(always)]
pub(crate) fn simd<R>(len: usize, f: impl FnOnce() -> R) -> R {
    simd_kernel(len, Closure(f))
}

/// A loop for [`simd_kernel`]: `run` is `#[inline(always)]`, so that it is
/// compiled inside the dispatched copy whatever its size. (A closure passed
/// to [`simd`] is inlined at the compiler's discretion; one that is not runs
/// as baseline SSE2 code.)
pub(crate) trait Kernel {
    type Output;
    fn run(self) -> Self::Output;
}

/// A closure as a [`Kernel`].
struct Closure<F>(F);

impl<R, F: FnOnce() -> R> Kernel for Closure<F> {
    type Output = R;
    #[inline(always)]
    fn run(self) -> R {
        (self.0)()
    }
}

/// A [`Kernel`] as `pulp` runs it.
struct Pulp<K>(K);

impl<K: Kernel> faer::traits::pulp::WithSimd for Pulp<K> {
    type Output = K::Output;
    #[inline(always)]
    fn with_simd<S: faer::traits::pulp::Simd>(self, _simd: S) -> K::Output {
        self.0.run()
    }
}

/// [`simd`] for a [`Kernel`].
#[inline(always)]
pub(crate) fn simd_kernel<K: Kernel>(len: usize, kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if len >= AVX512_MIN_LEN && avx512_available() {
        // SAFETY: the processor has every feature `with_avx512` enables.
        return unsafe { with_avx512(kernel) };
    }
    let _ = len;
    Arch::new().dispatch(Pulp(kernel))
}

/// The shortest loop that [`simd`] runs at AVX-512.
#[cfg(target_arch = "x86_64")]
const AVX512_MIN_LEN: usize = 64;

/// Whether the processor has the AVX-512 subsets [`with_avx512`] enables
/// (`std` caches the detection, so this is a few loads).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn avx512_available() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512dq")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
}

/// Calls `f`, compiled with AVX-512 (and AVX2 + FMA) enabled.
///
/// # Safety
/// The processor must have those features ([`avx512_available`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,avx2,fma")]
unsafe fn with_avx512<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}

/// `dst = lhs * rhs`, or `dst += lhs * rhs` when `accumulate`, through faer
/// on one thread. The caller has checked the shapes.
///
/// A `dst` of fewer than [`NARROW`] rows and at least `2 NARROW` columns (a
/// first layer's weight gradient `x^T dz`, 4 to 8 inputs by 64) is computed
/// as its transpose, `dst^T = rhs^T lhs^T`, into a scratch copy: faer's
/// kernels run down `dst`'s columns 24 rows at a time at AVX2 width, so 4
/// rows would leave most lanes idle (11.3 µs for `4 x 64` over 512 rows,
/// 7.1 µs transposed, on the AVX2 machine). faer sums every entry as the
/// same chain of fused multiply-adds along the inner dimension either way,
/// so the bits are the same (a test compares them over shapes, layouts and
/// inner dimensions up to 10000, accumulating and not).
pub(crate) fn matmul<T: Float>(
    dst: &mut Tensor<T>,
    accumulate: bool,
    lhs: MatRef<'_, T>,
    rhs: MatRef<'_, T>,
) {
    debug_assert_eq!((dst.rows(), dst.cols()), (lhs.nrows(), rhs.ncols()));
    debug_assert_eq!(lhs.ncols(), rhs.nrows());
    let beta = if accumulate {
        Accum::Add
    } else {
        Accum::Replace
    };
    let (m, n) = (dst.rows(), dst.cols());
    if m < NARROW && n >= 2 * NARROW {
        let mut t = faer::Mat::<T>::zeros(n, m);
        if accumulate {
            t.copy_from(dst.as_mat().transpose());
        }
        faer::linalg::matmul::matmul(
            t.as_mut(),
            beta,
            rhs.transpose(),
            lhs.transpose(),
            T::ONE,
            Par::Seq,
        );
        dst.as_mat_mut().copy_from(t.transpose());
        return;
    }
    faer::linalg::matmul::matmul(dst.as_mat_mut(), beta, lhs, rhs, T::ONE, Par::Seq);
}

/// The rows below which [`matmul`] computes a product as its transpose.
pub(crate) const NARROW: usize = 8;

/// `out = x w + b`, with the row vector `b` added to every row.
pub(crate) fn linear_forward<T: Float>(
    x: &Tensor<T>,
    w: &Tensor<T>,
    b: &Tensor<T>,
    out: &mut Tensor<T>,
) {
    linear_act_forward(x, w, b, Activation::Identity, out);
}

/// Rows per block in the row-blocked layers: a block of a 64-wide layer
/// (64 to 128 KiB of `f32`) stays in the L2 cache between the product that
/// writes it and the pass that reads it. A multiple of 16, so that blocked
/// column sums keep the chunks of [`sum`] (see [`chain_backward`]).
pub(crate) const BLOCK_ROWS: usize = 256;

/// The row blocks `(start, len)` covering `rows` rows in order: `BLOCK_ROWS`
/// each, the last one taking the rest, so between `BLOCK_ROWS` and
/// `2 BLOCK_ROWS - 1` rows. One block (all rows) below `2 BLOCK_ROWS`.
///
/// Blocking a product by rows leaves every entry's arithmetic unchanged: faer
/// computes each entry of `lhs * rhs` as one chain of fused multiply-adds
/// along the inner dimension, whatever the number of rows (a test compares
/// bits across block sizes, shapes and inner dimensions). The exception is a
/// product of one row, which faer turns into dot products that sum in
/// another order; blocks are never that short. Products summed over rows
/// (weight gradients, `x^T dz`) are never blocked.
#[inline(always)]
pub(crate) fn row_blocks(rows: usize) -> impl Iterator<Item = (usize, usize)> {
    let blocks = (rows / BLOCK_ROWS).max(1);
    (0..blocks).map(move |k| {
        let start = k * BLOCK_ROWS;
        let len = if k + 1 == blocks {
            rows - start
        } else {
            BLOCK_ROWS
        };
        (start, len)
    })
}

/// The chunk of the inner dimension that faer's products sum at a time
/// (`kc` in `private-gemm-x86`, whatever the cache sizes): a product summed
/// over rows equals the sum of its chunks of this many rows, each added into
/// the last, bit for bit (a test checks shapes up to 10000 rows).
pub(crate) const DEPTH_CHUNK: usize = 512;

/// The chunks `(start, len)` of `rows` rows in which faer sums a product's
/// inner dimension: [`DEPTH_CHUNK`] each, the last one the rest (1 to
/// `DEPTH_CHUNK` rows).
pub(crate) fn depth_chunks(rows: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..rows)
        .step_by(DEPTH_CHUNK)
        .map(move |start| (start, DEPTH_CHUNK.min(rows - start)))
}

/// Whether an `m x n` product summed over `rows` rows (`x^T dz`) equals the
/// sum of its [`depth_chunks`] bit for bit. It does when faer sends the whole
/// product and every chunk to the same blocked kernel, which sums the inner
/// dimension [`DEPTH_CHUNK`] at a time: not a matrix-vector product (`m` or
/// `n` of 1, or a chunk of one row) and not a product small enough for its
/// unblocked kernel (`m n depth` at most 16³, faer 0.24's
/// `NANO_GEMM_THRESHOLD`). One chunk is the whole product, always exact.
pub(crate) fn chunks_sum_exactly(m: usize, n: usize, rows: usize) -> bool {
    if rows <= DEPTH_CHUNK {
        return true;
    }
    let last = last_depth_chunk(rows);
    m >= 2 && n >= 2 && last >= 2 && m * n * last > 16 * 16 * 16
}

/// The length of the last of [`depth_chunks`] (0 for no rows).
pub(crate) fn last_depth_chunk(rows: usize) -> usize {
    rows - rows.saturating_sub(1) / DEPTH_CHUNK * DEPTH_CHUNK
}

/// `out = act(x w + b)`, row block by row block: faer writes the block's
/// product, then one pass adds the bias and applies the activation while the
/// block is still in cache. The fused hidden layer.
pub(crate) fn linear_act_forward<T: Float>(
    x: &Tensor<T>,
    w: &Tensor<T>,
    b: &Tensor<T>,
    activation: Activation,
    out: &mut Tensor<T>,
) {
    out.reshape_for_overwrite(x.rows(), w.cols());
    let rows = out.rows();
    let (x, w) = (x.as_mat(), w.as_mat());
    for (start, len) in row_blocks(rows) {
        faer::linalg::matmul::matmul(
            out.as_mat_mut().subrows_mut(start, len),
            Accum::Replace,
            x.subrows(start, len),
            w,
            T::ONE,
            Par::Seq,
        );
        bias_act(
            out.as_mut_slice(),
            rows,
            start,
            len,
            b.as_slice(),
            activation,
        );
    }
}

/// Adds the bias and applies the activation to rows `start..start + len` of
/// the column-major `out` with `rows` rows.
#[inline(always)]
fn bias_act<T: Float>(
    out: &mut [T],
    rows: usize,
    start: usize,
    len: usize,
    bias: &[T],
    activation: Activation,
) {
    let block = (rows, start, len);
    match activation {
        Activation::Tanh => simd_kernel(
            len,
            BiasAct {
                out,
                block,
                bias,
                act: Float::tanh,
            },
        ),
        Activation::Relu => simd_kernel(
            len,
            BiasAct {
                out,
                block,
                bias,
                act: relu,
            },
        ),
        Activation::Identity => simd_kernel(
            len,
            BiasAct {
                out,
                block,
                bias,
                act: |v| v,
            },
        ),
    }
}

/// The loop of [`bias_act`], as a [`Kernel`] so that it is compiled inside
/// the dispatched copy at any optimisation level: `block` is `(rows, start,
/// len)`.
struct BiasAct<'a, T, F> {
    out: &'a mut [T],
    block: (usize, usize, usize),
    bias: &'a [T],
    act: F,
}

impl<T: Float, F: Fn(T) -> T> Kernel for BiasAct<'_, T, F> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let BiasAct {
            out,
            block: (rows, start, len),
            bias,
            act,
        } = self;
        if rows == 1 && len == 1 {
            // One row (a rollout's single observation): its entries lie side
            // by side, so one loop over them vectorises, where a loop per
            // column of one entry would not. The same operations per entry.
            for (v, &bias_j) in zip(out.iter_mut(), bias) {
                *v = act(*v + bias_j);
            }
            return;
        }
        for (col, &bias_j) in zip(out.chunks_exact_mut(rows.max(1)), bias) {
            for v in &mut col[start..start + len] {
                *v = act(*v + bias_j);
            }
        }
    }
}

/// The hidden values of [`mlp_forward`]'s buffers kept on the stack.
const SMALL_FORWARD: usize = 64;

/// One layer of [`mlp_forward`]: weight, bias, activation.
pub(crate) type Layer<'a, T> = (&'a Tensor<T>, &'a Tensor<T>, Activation);

/// A whole MLP without a tape, `out = layer_L(... layer_1(x))`, each layer
/// `act(h w + b)` as in [`linear_act_forward`], row block by row block
/// through all the layers: the hidden activations of a block live in two
/// small buffers that stay in cache and never go to memory. Each entry sees
/// the same operations in the same order as layer-by-layer evaluation.
pub(crate) fn mlp_forward<T: Float>(x: &Tensor<T>, layers: &[Layer<'_, T>], out: &mut Tensor<T>) {
    let rows = x.rows();
    let (last_w, _, _) = layers[layers.len() - 1];
    out.reshape_for_overwrite(rows, last_w.cols());
    let width = layers[..layers.len() - 1]
        .iter()
        .map(|(w, _, _)| w.cols())
        .max()
        .unwrap_or(0);
    let block = row_blocks(rows).map(|(_, len)| len).max().unwrap_or(0);
    // One observation through layers of up to 64 (a rollout step): the two
    // buffers on the stack, as two heap allocations cost as much as a layer.
    let mut stack = [[T::ZERO; SMALL_FORWARD]; 2];
    let mut heap = Vec::new();
    let (even, odd): (&mut [T], &mut [T]) = if block * width <= SMALL_FORWARD {
        let [even, odd] = &mut stack;
        (even, odd)
    } else {
        heap.resize(2 * block * width, T::ZERO);
        heap.split_at_mut(block * width)
    };
    for (start, len) in row_blocks(rows) {
        for (k, &(w, b, activation)) in layers.iter().enumerate() {
            // Layer k writes one buffer and reads the other, which holds
            // layer k - 1's output.
            let (written, read) = if k % 2 == 0 {
                (&mut *even, &*odd)
            } else {
                (&mut *odd, &*even)
            };
            let input = if k == 0 {
                x.as_mat().subrows(start, len)
            } else {
                MatRef::from_column_major_slice(&read[..len * w.rows()], len, w.rows())
            };
            if k + 1 == layers.len() {
                let out_rows = out.rows();
                layer_block(
                    out.as_mut_slice(),
                    out_rows,
                    start,
                    len,
                    input,
                    w,
                    b,
                    activation,
                );
            } else {
                let written = &mut written[..len * w.cols()];
                layer_block(written, len, 0, len, input, w, b, activation);
            }
        }
    }
}

/// The layers of [`mlp_forward`] on the tape: every layer's output written in
/// full into `outputs` (one per layer, kept for the backward pass), row block
/// by row block through all the layers, so that each block of a layer's
/// output is read by the next layer while it is still in cache.
pub(crate) fn chain_forward<T: Float>(
    x: &Tensor<T>,
    layers: &[Layer<'_, T>],
    outputs: &mut [Tensor<T>],
) {
    let rows = x.rows();
    for (out, &(w, _, _)) in zip(outputs.iter_mut(), layers) {
        out.reshape_for_overwrite(rows, w.cols());
    }
    for (start, len) in row_blocks(rows) {
        for (k, &(w, b, activation)) in layers.iter().enumerate() {
            let (done, rest) = outputs.split_at_mut(k);
            let input = if k == 0 {
                x.as_mat().subrows(start, len)
            } else {
                done[k - 1].as_mat().subrows(start, len)
            };
            let out = &mut rest[0];
            let out_rows = out.rows();
            layer_block(
                out.as_mut_slice(),
                out_rows,
                start,
                len,
                input,
                w,
                b,
                activation,
            );
        }
    }
}

/// One row block of a layer: rows `start..start + len` of `out` (column-major,
/// `out_rows` rows, `w.cols()` columns) become `act(input w + b)`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn layer_block<T: Float>(
    out: &mut [T],
    out_rows: usize,
    start: usize,
    len: usize,
    input: MatRef<'_, T>,
    w: &Tensor<T>,
    b: &Tensor<T>,
    activation: Activation,
) {
    // One contiguous row (a rollout step's observation): faer's arithmetic
    // without its overhead, where `row_times` covers the shape.
    let one_row = out_rows == 1 && len == 1 && (input.ncols() <= 1 || input.col_stride() == 1);
    // SAFETY: a 1-row view with unit column stride holds `ncols` contiguous
    // values from its pointer (or none).
    let done = one_row && {
        let x = unsafe { std::slice::from_raw_parts(input.as_ptr(), input.ncols()) };
        crate::row_product::row_times(out, x, w)
    };
    if !done {
        faer::linalg::matmul::matmul(
            MatMut::from_column_major_slice_mut(out, out_rows, w.cols()).subrows_mut(start, len),
            Accum::Replace,
            input,
            w.as_mat(),
            T::ONE,
            Par::Seq,
        );
    }
    bias_act(out, out_rows, start, len, b.as_slice(), activation);
}

/// The backward pass of the activation in [`linear_act_forward`]:
/// `dz = dy * act'(z)`, written from the output `y = act(z)`, with the column
/// sums of `dz` (the bias gradient) written or added into `db` in the same
/// pass, while each column is still in cache.
pub(crate) fn activation_grad_and_col_sums<T: Float>(
    activation: Activation,
    y: &Tensor<T>,
    dy: &Tensor<T>,
    dz: &mut Tensor<T>,
    db: Option<(&mut [T], bool)>,
) {
    dz.reshape_for_overwrite(y.rows(), y.cols());
    match activation {
        // d tanh(z)/dz = 1 - y^2.
        Activation::Tanh => act_grad_columns(y, dy, dz, db, |y, g| g * (T::ONE - y * y)),
        // d max(z, 0)/dz = 1 where y > 0.
        Activation::Relu => {
            act_grad_columns(y, dy, dz, db, |y, g| if y > T::ZERO { g } else { T::ZERO })
        }
        Activation::Identity => act_grad_columns(y, dy, dz, db, |_, g| g),
    }
}

/// One layer of [`chain_backward`]: its output `y`, its weight `w`, and its
/// activation (`None` for a plain linear layer, which only the last may be).
pub(crate) type BackLayer<'a, T> = (&'a Tensor<T>, &'a Tensor<T>, Option<Activation>);

/// The backward pass of a chain of layers `y_k = act_k(y_{k-1} w_k + b_k)`
/// (`y_{-1}` the chain's input) but for the weight gradients, row block by
/// row block through every layer from the last to the first, so that the
/// gradient flowing between two layers never leaves the cache.
///
/// `dy` is the gradient of the last layer's output. For each layer `k` with
/// an activation, `dz[k] = dy_k * act'(z_k)` is written in full (from `y_k`,
/// as in [`activation_grad_and_col_sums`]) and the 16 running partial sums of
/// each of its columns into `partials[k]` (`16 x cols`, for
/// [`finish_col_sums`]); a last layer without one has `dz = dy`. The
/// gradient of each inner layer's output, `dy_{k-1} = dz_k w_k^T`, lives one
/// block at a time in `blocks`; the chain input's, `dz_0 w_0^T`, is written
/// (or added when its flag is set) into `dx` when given. The caller then
/// computes each `dw_k = y_{k-1}^T dz_k` over all rows at once.
///
/// Every entry is computed as the layers one at a time would: blocking a
/// product by rows leaves its entries unchanged (see [`row_blocks`]), and
/// the partial sums see the entries of each column in the order [`sum`]
/// does: every block but the last has a multiple of 16 rows, so the chunks
/// of 16 line up, and the last block's tail is the column's tail.
pub(crate) fn chain_backward<T: Float>(
    layers: &[BackLayer<'_, T>],
    dy: &Tensor<T>,
    (dz, partials): (&mut [Tensor<T>], &mut [Tensor<T>]),
    blocks: &mut [Vec<T>; 2],
    mut dx: Option<(&mut Tensor<T>, bool)>,
) {
    let last = layers.len() - 1;
    let rows = dy.rows();
    for (k, &(y, _, activation)) in layers.iter().enumerate() {
        debug_assert!(activation.is_some() || k == last, "an inner linear layer");
        if activation.is_some() {
            dz[k].reshape_for_overwrite(rows, y.cols());
            partials[k].reshape_for_overwrite(SUM_LANES, y.cols());
            partials[k].as_mut_slice().fill(T::ZERO);
        }
    }
    let block_len = row_blocks(rows).map(|(_, len)| len).max().unwrap_or(0);
    let width = layers.iter().map(|(_, w, _)| w.rows()).max().unwrap_or(0);
    for buffer in blocks.iter_mut() {
        buffer.resize(block_len * width, T::ZERO);
    }
    for (start, len) in row_blocks(rows) {
        // The gradient of layer k's output: rows start..start + len of `dy`
        // for the last layer, else the block in `blocks[incoming]`.
        let mut incoming = 0;
        for k in (0..=last).rev() {
            let (y, w, activation) = layers[k];
            let cols = y.cols();
            let (read, write) = {
                let [a, b] = blocks;
                if incoming == 0 { (&*a, b) } else { (&*b, a) }
            };
            let (g, g_rows, g_start) = if k == last {
                (dy.as_slice(), rows, start)
            } else {
                (&read[..len * cols], len, 0)
            };
            let dz_block = match activation {
                None => MatRef::from_column_major_slice(g, g_rows, cols).subrows(g_start, len),
                Some(activation) => {
                    act_grad_block(
                        activation,
                        (y, start, len),
                        (g, g_rows, g_start),
                        (&mut dz[k], start),
                        &mut partials[k],
                    );
                    dz[k].as_mat().subrows(start, len)
                }
            };
            if k > 0 {
                let inputs = w.rows();
                faer::linalg::matmul::matmul(
                    MatMut::from_column_major_slice_mut(&mut write[..len * inputs], len, inputs),
                    Accum::Replace,
                    dz_block,
                    w.as_mat().transpose(),
                    T::ONE,
                    Par::Seq,
                );
                incoming = 1 - incoming;
            } else if let Some((dx, accumulate)) = dx.as_mut() {
                let beta = if *accumulate {
                    Accum::Add
                } else {
                    Accum::Replace
                };
                faer::linalg::matmul::matmul(
                    dx.as_mat_mut().subrows_mut(start, len),
                    beta,
                    dz_block,
                    w.as_mat().transpose(),
                    T::ONE,
                    Par::Seq,
                );
            }
        }
    }
}

/// One row block of one layer of [`chain_backward`]: rows `start..start +
/// len` of `dz = dy * act'(z)` from `y`, with `dy` given as a column-major
/// slice of `g_rows` rows whose row `g_start` is the block's first, and the
/// block added to the running partial sums of `dz`'s columns.
#[inline(always)]
pub(crate) fn act_grad_block<T: Float>(
    activation: Activation,
    y: (&Tensor<T>, usize, usize),
    dy: (&[T], usize, usize),
    dz: (&mut Tensor<T>, usize),
    partials: &mut Tensor<T>,
) {
    let len = y.2;
    match activation {
        // d tanh(z)/dz = 1 - y^2.
        Activation::Tanh => simd_kernel(
            len,
            ActGradBlock {
                y,
                dy,
                dz,
                partials,
                derivative: |y: T, g: T| g * (T::ONE - y * y),
            },
        ),
        // d max(z, 0)/dz = 1 where y > 0.
        Activation::Relu => simd_kernel(
            len,
            ActGradBlock {
                y,
                dy,
                dz,
                partials,
                derivative: |y: T, g: T| if y > T::ZERO { g } else { T::ZERO },
            },
        ),
        Activation::Identity => simd_kernel(
            len,
            ActGradBlock {
                y,
                dy,
                dz,
                partials,
                derivative: |_: T, g: T| g,
            },
        ),
    }
}

/// The loop of [`act_grad_block`], column by column, each column's block
/// then added to its running partial sums ([`add_to_partials`],
/// carried across blocks).
struct ActGradBlock<'a, T, F> {
    y: (&'a Tensor<T>, usize, usize),
    dy: (&'a [T], usize, usize),
    dz: (&'a mut Tensor<T>, usize),
    partials: &'a mut Tensor<T>,
    derivative: F,
}

impl<T: Float, F: Fn(T, T) -> T + Copy> Kernel for ActGradBlock<'_, T, F> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let ActGradBlock {
            y: (y, start, len),
            dy: (dy, dy_rows, dy_start),
            dz: (dz, dz_start),
            partials,
            derivative,
        } = self;
        for j in 0..y.cols() {
            let y_col = &y.col(j)[start..start + len];
            let dy_col = &dy[j * dy_rows + dy_start..][..len];
            let dz_col = &mut dz.col_mut(j)[dz_start..dz_start + len];
            zip2_body(dz_col, y_col, dy_col, derivative);
            let partial_col = partials.col_mut(j);
            let mut partial: [T; SUM_LANES] = (&*partial_col)
                .try_into()
                .expect("16 partial sums per column");
            add_to_partials(&mut partial, dz_col);
            partial_col.copy_from_slice(&partial);
        }
    }
}

/// Finishes the column sums begun by [`chain_backward`]: each column's
/// 16 partial sums combined pairwise as in [`sum`], written (or added when
/// `accumulate`) into `out`.
pub(crate) fn finish_col_sums<T: Float>(partials: &Tensor<T>, out: &mut [T], accumulate: bool) {
    for (j, o) in out.iter_mut().enumerate() {
        let mut partial: [T; SUM_LANES] = partials.col(j).try_into().expect("16 partial sums");
        let s = combine_partials(&mut partial);
        if accumulate {
            *o += s;
        } else {
            *o = s;
        }
    }
}

/// Column by column, so that the sum reads a column just written: one
/// dispatch per column keeps each closure small enough to be inlined into
/// the SIMD context (see [`simd`]).
#[inline(always)]
fn act_grad_columns<T: Float>(
    y: &Tensor<T>,
    dy: &Tensor<T>,
    dz: &mut Tensor<T>,
    mut db: Option<(&mut [T], bool)>,
    derivative: impl Fn(T, T) -> T + Copy,
) {
    for j in 0..y.cols() {
        let (y_col, dy_col, dz_col) = (y.col(j), dy.col(j), dz.col_mut(j));
        simd(dz_col.len(), || {
            zip2_body(dz_col, y_col, dy_col, derivative)
        });
        if let Some((db, accumulate)) = db.as_mut() {
            let s = sum(dz_col);
            if *accumulate {
                db[j] += s;
            } else {
                db[j] = s;
            }
        }
    }
}

/// `out[k] = f(a[k], b[k])`.
#[inline(always)]
fn zip2_body<T: Float>(out: &mut [T], a: &[T], b: &[T], f: impl Fn(T, T) -> T) {
    for (o, (&x, &y)) in zip(out, zip(a, b)) {
        *o = f(x, y);
    }
}

/// `max(x, 0)`.
#[inline(always)]
pub(crate) fn relu<T: Float>(x: T) -> T {
    if x > T::ZERO { x } else { T::ZERO }
}

/// `out[k] = f(x[k])`.
#[inline(always)]
pub(crate) fn map<T: Float>(out: &mut [T], x: &[T], f: impl Fn(T) -> T) {
    debug_assert_eq!(out.len(), x.len());
    simd(x.len(), || map_body(out, x, f));
}

#[inline(always)]
fn map_body<T: Float>(out: &mut [T], x: &[T], f: impl Fn(T) -> T) {
    for (o, &v) in zip(out, x) {
        *o = f(v);
    }
}

/// `x[k] = f(x[k])`, in place.
#[inline(always)]
pub(crate) fn map_in_place<T: Float>(x: &mut [T], f: impl Fn(T) -> T) {
    simd(x.len(), || map_in_place_body(x, f));
}

#[inline(always)]
fn map_in_place_body<T: Float>(x: &mut [T], f: impl Fn(T) -> T) {
    for v in x {
        *v = f(*v);
    }
}

/// `out = f(a, b)` entry by entry, where `a` and `b` broadcast to `out`'s
/// shape: a dimension of size 1 repeats along that dimension.
#[inline(always)]
pub(crate) fn broadcast_map<T: Float>(
    a: &Tensor<T>,
    b: &Tensor<T>,
    out: &mut Tensor<T>,
    f: impl Fn(T, T) -> T,
) {
    simd(out.rows(), || broadcast_map_body(a, b, out, f));
}

#[inline(always)]
fn broadcast_map_body<T: Float>(
    a: &Tensor<T>,
    b: &Tensor<T>,
    out: &mut Tensor<T>,
    f: impl Fn(T, T) -> T,
) {
    let (rows, cols) = out.shape();
    for j in 0..cols {
        let a_col = broadcast_col(a, j);
        let b_col = broadcast_col(b, j);
        let out_col = &mut out.as_mut_slice()[j * rows..(j + 1) * rows];
        match (a_col.len() == rows, b_col.len() == rows) {
            (true, true) => {
                for (o, (&x, &y)) in zip(out_col, zip(a_col, b_col)) {
                    *o = f(x, y);
                }
            }
            (true, false) => {
                let y = b_col[0];
                for (o, &x) in zip(out_col, a_col) {
                    *o = f(x, y);
                }
            }
            (false, true) => {
                let x = a_col[0];
                for (o, &y) in zip(out_col, b_col) {
                    *o = f(x, y);
                }
            }
            (false, false) => out_col.fill(f(a_col[0], b_col[0])),
        }
    }
}

/// Column `j` of `t` under broadcasting: column 0 if `t` has one column.
/// Its length is `t.rows()`, which is 1 when `t` broadcasts along rows.
#[inline(always)]
pub(crate) fn broadcast_col<T: Float>(t: &Tensor<T>, j: usize) -> &[T] {
    let j = if t.cols() == 1 { 0 } else { j };
    let rows = t.rows();
    &t.as_slice()[j * rows..(j + 1) * rows]
}

/// Writes (or, when `accumulate`, adds) `f(s[k], dy[k])` into `dst[k]`: the
/// gradient rule of a unary op, where `s` is its input or its output.
#[inline(always)]
pub(crate) fn unary_grad<T: Float>(
    dst: &mut [T],
    accumulate: bool,
    s: &[T],
    dy: &[T],
    f: impl Fn(T, T) -> T,
) {
    debug_assert!(dst.len() == s.len() && s.len() == dy.len());
    if accumulate {
        simd(dst.len(), || unary_grad_body(dst, s, dy, |d, v| *d += v, f));
    } else {
        simd(dst.len(), || unary_grad_body(dst, s, dy, |d, v| *d = v, f));
    }
}

#[inline(always)]
fn unary_grad_body<T: Float>(
    dst: &mut [T],
    s: &[T],
    dy: &[T],
    store: impl Fn(&mut T, T),
    f: impl Fn(T, T) -> T,
) {
    for (d, (&s, &g)) in zip(dst, zip(s, dy)) {
        store(d, f(s, g));
    }
}

/// The gradient of one operand of a broadcasting binary op `y = op(a, b)`:
/// `f(a, b, y, dy)` entry by entry over `y`'s shape, then summed over the
/// dimensions along which the operand was broadcast, into `dst` (written, or
/// added when `accumulate`). `dst` already has the operand's shape.
#[inline(always)]
pub(crate) fn broadcast_grad<T: Float>(
    dst: &mut Tensor<T>,
    accumulate: bool,
    operands: (&Tensor<T>, &Tensor<T>, &Tensor<T>, &Tensor<T>),
    f: impl Fn(T, T, T, T) -> T,
) {
    simd(operands.2.rows(), || {
        broadcast_grad_body(dst, accumulate, operands, f)
    });
}

#[inline(always)]
fn broadcast_grad_body<T: Float>(
    dst: &mut Tensor<T>,
    accumulate: bool,
    (a, b, y, dy): (&Tensor<T>, &Tensor<T>, &Tensor<T>, &Tensor<T>),
    f: impl Fn(T, T, T, T) -> T,
) {
    let (rows, cols) = y.shape();
    let full = dst.shape() == (rows, cols);
    if !full && !accumulate {
        dst.as_mut_slice().fill(T::ZERO);
    }
    let mut column = if full {
        Vec::new()
    } else {
        vec![T::ZERO; rows]
    };
    for j in 0..cols {
        let a_col = broadcast_col(a, j);
        let b_col = broadcast_col(b, j);
        let (y_col, dy_col) = (y.col(j), dy.col(j));
        let contribution = |i: usize| f(pick(a_col, i), pick(b_col, i), y_col[i], dy_col[i]);
        if full {
            let dst_col = dst.col_mut(j);
            if accumulate {
                for (i, d) in dst_col.iter_mut().enumerate() {
                    *d += contribution(i);
                }
            } else {
                for (i, d) in dst_col.iter_mut().enumerate() {
                    *d = contribution(i);
                }
            }
        } else {
            for (i, c) in column.iter_mut().enumerate() {
                *c = contribution(i);
            }
            let dst_j = if dst.cols() == 1 { 0 } else { j };
            let dst_col = dst.col_mut(dst_j);
            if dst_col.len() == 1 {
                dst_col[0] += sum_body(&column);
            } else {
                for (d, &c) in zip(dst_col, &column) {
                    *d += c;
                }
            }
        }
    }
}

/// Entry `i` of a column that may be a broadcast scalar.
#[inline(always)]
fn pick<T: Float>(col: &[T], i: usize) -> T {
    if col.len() == 1 { col[0] } else { col[i] }
}

/// The sum of a slice, in a fixed order: 16 running partial sums (which the
/// compiler keeps in vector registers), combined pairwise. Faster and more
/// accurate than a single running sum, and the same on every machine.
pub(crate) fn sum<T: Float>(x: &[T]) -> T {
    simd(x.len(), || sum_body(x))
}

/// The number of running partial sums in [`sum`].
pub(crate) const SUM_LANES: usize = 16;

#[inline(always)]
fn sum_body<T: Float>(x: &[T]) -> T {
    let mut partial = [T::ZERO; SUM_LANES];
    add_to_partials(&mut partial, x);
    combine_partials(&mut partial)
}

/// Adds `x` into [`sum`]'s running partial sums: entry `i` into partial
/// `i % 16`, in order.
#[inline(always)]
pub(crate) fn add_to_partials<T: Float>(partial: &mut [T; SUM_LANES], x: &[T]) {
    let chunks = x.chunks_exact(SUM_LANES);
    let remainder = chunks.remainder();
    for chunk in chunks {
        for k in 0..SUM_LANES {
            partial[k] += chunk[k];
        }
    }
    for (k, &v) in remainder.iter().enumerate() {
        partial[k] += v;
    }
}

/// The pairwise combination of [`sum`]'s partial sums, in its fixed order.
#[inline(always)]
pub(crate) fn combine_partials<T: Float>(partial: &mut [T; SUM_LANES]) -> T {
    let mut width = SUM_LANES;
    while width > 1 {
        width /= 2;
        for k in 0..width {
            partial[k] += partial[k + width];
        }
    }
    partial[0]
}

/// Sums each column of `x` into `out` (length `x.cols()`), writing or adding.
pub(crate) fn col_sums<T: Float>(x: &Tensor<T>, out: &mut [T], accumulate: bool) {
    simd(x.rows(), || col_sums_body(x, out, accumulate));
}

#[inline(always)]
fn col_sums_body<T: Float>(x: &Tensor<T>, out: &mut [T], accumulate: bool) {
    for (j, o) in out.iter_mut().enumerate() {
        let s = sum_body(x.col(j));
        if accumulate {
            *o += s;
        } else {
            *o = s;
        }
    }
}

/// Sums each row of `x` into `out` (length `x.rows()`), overwriting it:
/// column by column, so the inner loop runs down contiguous memory.
pub(crate) fn row_sums<T: Float>(x: &Tensor<T>, out: &mut [T]) {
    simd(x.rows(), || row_sums_body(x, out));
}

#[inline(always)]
fn row_sums_body<T: Float>(x: &Tensor<T>, out: &mut [T]) {
    out.fill(T::ZERO);
    for j in 0..x.cols() {
        for (o, &v) in zip(out.iter_mut(), x.col(j)) {
            *o += v;
        }
    }
}

/// `dst += src`, entry by entry.
pub(crate) fn add_assign<T: Float>(dst: &mut [T], src: &[T]) {
    simd(dst.len(), || add_assign_body(dst, src));
}

#[inline(always)]
fn add_assign_body<T: Float>(dst: &mut [T], src: &[T]) {
    for (d, &s) in zip(dst, src) {
        *d += s;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn sum_is_exact_on_small_integers_and_any_length() {
        for len in [0usize, 1, 15, 16, 17, 100, 1001] {
            let x: Vec<f32> = (0..len).map(|k| (k % 7) as f32).collect();
            let expected: f32 = x.iter().sum();
            assert_eq!(sum(&x), expected, "length {len}");
        }
    }

    #[test]
    fn linear_forward_matches_a_naive_loop() {
        let x = Tensor::<f64>::from_fn(5, 3, |i, j| (i * 3 + j) as f64 * 0.1);
        let w = Tensor::<f64>::from_fn(3, 2, |i, j| i as f64 - j as f64);
        let b = Tensor::<f64>::from_rows(&[[0.5, -1.0]]);
        let mut out = Tensor::empty();
        linear_forward(&x, &w, &b, &mut out);
        for i in 0..5 {
            for j in 0..2 {
                let expected: f64 = (0..3).map(|k| x[(i, k)] * w[(k, j)]).sum::<f64>() + b[(0, j)];
                assert!((out[(i, j)] - expected).abs() < 1e-12);
            }
        }
    }

    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Row counts around the block size and its multiples, and the batch
    /// sizes PPO uses.
    const ROWS: [usize; 12] = [1, 15, 16, 100, 255, 256, 511, 512, 513, 769, 1000, 2053];

    #[test]
    fn row_blocks_cover_the_rows_in_long_enough_blocks() {
        for rows in (0..2000).chain([10_000, 10_001, 10_015]) {
            let blocks: Vec<_> = row_blocks(rows).collect();
            let mut next = 0;
            for &(start, len) in &blocks {
                assert_eq!(start, next, "{rows} rows");
                assert!(len >= BLOCK_ROWS.min(rows), "{rows} rows: a block of {len}");
                next = start + len;
            }
            assert_eq!(next, rows);
            assert!(
                blocks[..blocks.len() - 1]
                    .iter()
                    .all(|&(_, len)| len == BLOCK_ROWS)
            );
        }
    }
    /// Input widths of the paper's networks (4, 6 or 8 observations), the
    /// hidden width, and the inner widths of the heads' input gradients.
    const INNER: [usize; 6] = [1, 2, 4, 6, 8, 64];

    /// A tensor of uniform entries in [-2, 2) (other modules' tests use it too).
    pub(crate) fn random<T: Float>(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> Tensor<T> {
        Tensor::from_fn(rows, cols, |_, _| T::from_f64(rng.random_range(-2.0..2.0)))
    }

    /// Panics naming `what` and the first entry whose bits differ.
    pub(crate) fn assert_same_bits<T: Float>(a: &Tensor<T>, b: &Tensor<T>, what: &str) {
        assert_eq!(a.shape(), b.shape(), "{what}: shapes");
        for (k, (x, y)) in zip(a.as_slice(), b.as_slice()).enumerate() {
            assert!(
                x.to_f64().to_bits() == y.to_f64().to_bits(),
                "{what}: entry {k} differs: {x} vs {y}"
            );
        }
    }

    /// The unblocked layer, as it was computed before row blocking: one
    /// product over all rows, then one bias-and-activation pass.
    fn reference_layer<T: Float>(
        x: &Tensor<T>,
        w: &Tensor<T>,
        b: &Tensor<T>,
        activation: Activation,
    ) -> Tensor<T> {
        let mut out = Tensor::zeros(x.rows(), w.cols());
        matmul(&mut out, false, x.as_mat(), w.as_mat());
        let rows = out.rows();
        bias_act(out.as_mut_slice(), rows, 0, rows, b.as_slice(), activation);
        out
    }

    /// The assumption behind every blocked product: faer's entries do not
    /// depend on how many rows a product has, nor on where they sit, for
    /// the products the layers block (inner dimension other than the rows).
    #[test]
    fn faer_products_do_not_depend_on_row_blocking() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for rows in [1000usize, 2053] {
            for k in INNER {
                for n in [1usize, 2, 64] {
                    let x = random::<f32>(rows, k, &mut rng);
                    let w = random::<f32>(k, n, &mut rng);
                    let w_t = random::<f32>(n, k, &mut rng);
                    let start = random::<f32>(rows, n, &mut rng);
                    for (rhs, label) in [(w.as_mat(), "w"), (w_t.as_mat().transpose(), "w^T")] {
                        for accumulate in [false, true] {
                            let mut full = start.clone();
                            matmul(&mut full, accumulate, x.as_mat(), rhs);
                            for block in [16usize, 64, 100, 256, 512, 1000] {
                                let mut blocked = start.clone();
                                let mut r = 0;
                                while r < rows {
                                    // The last block takes the rest, as in `row_blocks`.
                                    let len = if rows - r < 2 * block {
                                        rows - r
                                    } else {
                                        block
                                    };
                                    let beta = if accumulate {
                                        Accum::Add
                                    } else {
                                        Accum::Replace
                                    };
                                    faer::linalg::matmul::matmul(
                                        blocked.as_mat_mut().subrows_mut(r, len),
                                        beta,
                                        x.as_mat().subrows(r, len),
                                        rhs,
                                        1.0,
                                        Par::Seq,
                                    );
                                    r += len;
                                }
                                assert_same_bits(
                                    &blocked,
                                    &full,
                                    &format!(
                                        "{rows}x{k} times {label} ({k}x{n}), accumulate {accumulate}, blocks of {block}"
                                    ),
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    /// [`matmul`] computes a product of fewer than [`NARROW`] rows as its
    /// transpose; its bits are faer's own product's, whatever the layouts,
    /// the inner dimension (one or several of faer's depth chunks) and the
    /// accumulation.
    fn narrow_products_have_the_bits_of_faer<T: Float>() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for m in 1..NARROW {
            for n in [2 * NARROW, 17, 64, 100] {
                for k in [1usize, 2, 7, 64, 511, 512, 513, 1000, 10_000] {
                    if k == 10_000 && n != 64 {
                        continue;
                    }
                    let lhs = random::<T>(m, k, &mut rng);
                    let lhs_t = random::<T>(k, m, &mut rng);
                    let rhs = random::<T>(k, n, &mut rng);
                    let rhs_t = random::<T>(n, k, &mut rng);
                    let start = random::<T>(m, n, &mut rng);
                    for (a, a_label) in [(lhs.as_mat(), "a"), (lhs_t.as_mat().transpose(), "a^T")] {
                        for (b, b_label) in
                            [(rhs.as_mat(), "b"), (rhs_t.as_mat().transpose(), "b^T")]
                        {
                            for accumulate in [false, true] {
                                let mut ours = start.clone();
                                matmul(&mut ours, accumulate, a, b);
                                let mut faers = start.clone();
                                let beta = if accumulate {
                                    Accum::Add
                                } else {
                                    Accum::Replace
                                };
                                faer::linalg::matmul::matmul(
                                    faers.as_mat_mut(),
                                    beta,
                                    a,
                                    b,
                                    T::ONE,
                                    Par::Seq,
                                );
                                assert_same_bits(
                                    &ours,
                                    &faers,
                                    &format!(
                                        "{} {a_label} ({m}x{k}) times {b_label} ({k}x{n}), accumulate {accumulate}",
                                        T::NAME
                                    ),
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn narrow_products_have_the_bits_of_faer_f32() {
        narrow_products_have_the_bits_of_faer::<f32>();
    }

    #[test]
    fn narrow_products_have_the_bits_of_faer_f64() {
        narrow_products_have_the_bits_of_faer::<f64>();
    }

    /// The assumption behind the fused MSE step's weight gradients: where
    /// [`chunks_sum_exactly`] says so, `x^T dz` over all rows equals the same
    /// product over [`depth_chunks`], each added into the last, bit for bit.
    /// (Where it says not, some shapes here differ: those are never chunked.)
    fn weight_gradients_chunk_by_depth<T: Float>() {
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        let mut checked = 0;
        for rows in [2usize, 300, 512, 513, 530, 1000, 1024, 1040, 2053, 10_000] {
            for k in [1usize, 2, 4, 6, 8, 64] {
                for n in [1usize, 2, 8, 64] {
                    if !chunks_sum_exactly(k, n, rows) {
                        continue;
                    }
                    let x = random::<T>(rows, k, &mut rng);
                    let dz = random::<T>(rows, n, &mut rng);
                    let start = random::<T>(k, n, &mut rng);
                    for accumulate in [false, true] {
                        let mut full = start.clone();
                        matmul(&mut full, accumulate, x.as_mat().transpose(), dz.as_mat());
                        let mut chunked = start.clone();
                        for (r, len) in depth_chunks(rows) {
                            matmul(
                                &mut chunked,
                                accumulate || r > 0,
                                x.as_mat().subrows(r, len).transpose(),
                                dz.as_mat().subrows(r, len),
                            );
                        }
                        assert_same_bits(
                            &chunked,
                            &full,
                            &format!(
                                "({rows}x{k})^T times {rows}x{n} {}, accumulate {accumulate}",
                                T::NAME
                            ),
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 200, "only {checked} shapes checked");
    }

    /// One row takes its own loop in `bias_act`: the same bits as each entry
    /// computed on its own, outside any dispatch.
    #[test]
    fn a_single_row_gets_the_same_bias_and_activation() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for activation in [Activation::Tanh, Activation::Relu, Activation::Identity] {
            for cols in [1usize, 2, 7, 64, 100] {
                let x = random::<f32>(1, cols, &mut rng);
                let b = random::<f32>(1, cols, &mut rng);
                let mut out = x.clone();
                bias_act(out.as_mut_slice(), 1, 0, 1, b.as_slice(), activation);
                let expected = Tensor::from_fn(1, cols, |_, j| {
                    let z = x[(0, j)] + b[(0, j)];
                    match activation {
                        Activation::Tanh => Float::tanh(z),
                        Activation::Relu => relu(z),
                        Activation::Identity => z,
                    }
                });
                assert_same_bits(&out, &expected, &format!("{activation:?}, {cols} columns"));
            }
        }
    }

    #[test]
    fn depth_chunks_cover_the_rows_in_order() {
        for rows in (0..2000).chain([10_000, 10_001]) {
            let chunks: Vec<_> = depth_chunks(rows).collect();
            let mut next = 0;
            for &(start, len) in &chunks {
                assert!(start == next && (1..=DEPTH_CHUNK).contains(&len), "{rows}");
                next += len;
            }
            assert_eq!(next, rows);
            assert!(
                chunks
                    .iter()
                    .rev()
                    .skip(1)
                    .all(|&(_, len)| len == DEPTH_CHUNK)
            );
            assert_eq!(
                last_depth_chunk(rows),
                chunks.last().map_or(0, |c| c.1),
                "{rows}"
            );
        }
    }

    #[test]
    fn weight_gradients_chunk_by_depth_f32() {
        weight_gradients_chunk_by_depth::<f32>();
    }

    #[test]
    fn weight_gradients_chunk_by_depth_f64() {
        weight_gradients_chunk_by_depth::<f64>();
    }

    fn blocked_layers_match_unblocked<T: Float>() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let activations = [Activation::Tanh, Activation::Relu, Activation::Identity];
        for rows in ROWS {
            for k in [4usize, 6, 8, 64] {
                for activation in activations {
                    let x = random::<T>(rows, k, &mut rng);
                    let w = random::<T>(k, 64, &mut rng);
                    let b = random::<T>(1, 64, &mut rng);
                    let what = format!("{} rows {rows}, {k} inputs, {activation:?}", T::NAME);
                    let expected = reference_layer(&x, &w, &b, activation);
                    let mut out = Tensor::empty();
                    linear_act_forward(&x, &w, &b, activation, &mut out);
                    assert_same_bits(&out, &expected, &format!("layer, {what}"));

                    // The whole network, tape-free and on the tape.
                    let w2 = random::<T>(64, 64, &mut rng);
                    let b2 = random::<T>(1, 64, &mut rng);
                    for outputs in [1usize, 2] {
                        let w3 = random::<T>(64, outputs, &mut rng);
                        let b3 = random::<T>(1, outputs, &mut rng);
                        let h2 = reference_layer(&expected, &w2, &b2, activation);
                        let y = reference_layer(&h2, &w3, &b3, Activation::Identity);
                        let layers = [
                            (&w, &b, activation),
                            (&w2, &b2, activation),
                            (&w3, &b3, Activation::Identity),
                        ];
                        let mut out = Tensor::empty();
                        mlp_forward(&x, &layers, &mut out);
                        assert_same_bits(&out, &y, &format!("network, {what}"));
                        let mut chain = [Tensor::empty(), Tensor::empty(), Tensor::empty()];
                        chain_forward(&x, &layers, &mut chain);
                        assert_same_bits(&chain[0], &expected, &format!("chain 1, {what}"));
                        assert_same_bits(&chain[1], &h2, &format!("chain 2, {what}"));
                        assert_same_bits(&chain[2], &y, &format!("chain 3, {what}"));

                        // Its backward pass through all three layers at
                        // once against one layer at a time.
                        let dy3 = random::<T>(rows, outputs, &mut rng);
                        let mut dy2 = Tensor::zeros(rows, 64);
                        matmul(&mut dy2, false, dy3.as_mat(), w3.as_mat().transpose());
                        let (mut dz2, mut dz1) = (Tensor::empty(), Tensor::empty());
                        let (mut db2, mut db1) = (vec![T::ZERO; 64], vec![T::ZERO; 64]);
                        let dz2_sums = Some((&mut db2[..], false));
                        activation_grad_and_col_sums(activation, &h2, &dy2, &mut dz2, dz2_sums);
                        let mut dy1 = Tensor::zeros(rows, 64);
                        matmul(&mut dy1, false, dz2.as_mat(), w2.as_mat().transpose());
                        let dz1_sums = Some((&mut db1[..], false));
                        activation_grad_and_col_sums(
                            activation, &expected, &dy1, &mut dz1, dz1_sums,
                        );
                        let mut dx_expected = Tensor::zeros(rows, k);
                        matmul(
                            &mut dx_expected,
                            false,
                            dz1.as_mat(),
                            w.as_mat().transpose(),
                        );

                        let back = [
                            (&chain[0], &w, Some(activation)),
                            (&chain[1], &w2, Some(activation)),
                            (&chain[2], &w3, None),
                        ];
                        let mut dz = [Tensor::empty(), Tensor::empty(), Tensor::empty()];
                        let mut partials = dz.clone();
                        let mut dx = Tensor::zeros(rows, k);
                        chain_backward(
                            &back,
                            &dy3,
                            (&mut dz, &mut partials),
                            &mut [Vec::new(), Vec::new()],
                            Some((&mut dx, false)),
                        );
                        assert_same_bits(&dz[1], &dz2, &format!("chain dz 2, {what}"));
                        assert_same_bits(&dz[0], &dz1, &format!("chain dz 1, {what}"));
                        assert_same_bits(&dx, &dx_expected, &format!("chain dx, {what}"));
                        for (p, expected, layer) in
                            [(&partials[1], &db2, 2), (&partials[0], &db1, 1)]
                        {
                            let mut db = vec![T::ZERO; 64];
                            finish_col_sums(p, &mut db, false);
                            assert_same_bits(
                                &Tensor::from_col_major(1, 64, db),
                                &Tensor::from_col_major(1, 64, expected.clone()),
                                &format!("chain db {layer}, {what}"),
                            );
                        }
                    }

                    // The backward pass: dz, its column sums and dx.
                    let dy = random::<T>(rows, 64, &mut rng);
                    let mut dz_expected = Tensor::empty();
                    let mut db_expected = vec![T::from_f64(0.25); 64];
                    activation_grad_and_col_sums(
                        activation,
                        &expected,
                        &dy,
                        &mut dz_expected,
                        Some((&mut db_expected, true)),
                    );
                    let dx_start = random::<T>(rows, k, &mut rng);
                    for accumulate in [false, true] {
                        let mut dx_expected = dx_start.clone();
                        matmul(
                            &mut dx_expected,
                            accumulate,
                            dz_expected.as_mat(),
                            w.as_mat().transpose(),
                        );
                        let (mut dz, mut partials, mut dx) =
                            ([Tensor::empty()], [Tensor::empty()], dx_start.clone());
                        chain_backward(
                            &[(&expected, &w, Some(activation))],
                            &dy,
                            (&mut dz, &mut partials),
                            &mut [Vec::new(), Vec::new()],
                            Some((&mut dx, accumulate)),
                        );
                        let mut db = vec![T::from_f64(0.25); 64];
                        finish_col_sums(&partials[0], &mut db, true);
                        assert_same_bits(&dz[0], &dz_expected, &format!("dz, {what}"));
                        assert_same_bits(
                            &dx,
                            &dx_expected,
                            &format!("dx (accumulate {accumulate}), {what}"),
                        );
                        assert_same_bits(
                            &Tensor::from_col_major(1, 64, db),
                            &Tensor::from_col_major(1, 64, db_expected.clone()),
                            &format!("db, {what}"),
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn blocked_layers_match_unblocked_f32() {
        blocked_layers_match_unblocked::<f32>();
    }

    #[test]
    fn blocked_layers_match_unblocked_f64() {
        blocked_layers_match_unblocked::<f64>();
    }

    /// The AVX-512 and the AVX2 copies of the elementwise loops agree bit for
    /// bit, and with the same loops compiled for the baseline target (SSE2,
    /// no dispatch), which a processor without AVX2 runs. On a processor
    /// without AVX-512 the two dispatched calls take the same path, so there
    /// only the comparison with the baseline compilation can fail (the test
    /// prints which it checked).
    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(15);
        let mut x: Vec<f32> = (0..100_000)
            .map(|_| rng.random_range(-12.0..12.0))
            .collect();
        x.extend([
            0.0,
            -0.0,
            1e-6,
            -3e-4,
            4e-4,
            7.9,
            -7.95,
            1e30,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ]);
        x.extend((0..1000).map(|k| f32::from_bits(k * 4_294_967)));
        let tanh_at = |len: usize| {
            let mut out = x.clone();
            simd(len, || map_in_place_body(&mut out, crate::tanh_f32));
            out
        };
        #[cfg(target_arch = "x86_64")]
        eprintln!(
            "AVX-512 {}: the dispatched loops {} compared with each other",
            if avx512_available() {
                "present"
            } else {
                "absent"
            },
            if avx512_available() { "are" } else { "are not" }
        );
        // The baseline compilation: the same body, called outside `simd`.
        let mut baseline = x.clone();
        map_in_place_body(&mut baseline, crate::tanh_f32);
        let (narrow, wide) = (tanh_at(0), tanh_at(usize::MAX));
        for (k, ((a, b), c)) in zip(zip(&narrow, &wide), &baseline).enumerate() {
            let same = |p: &f32, q: &f32| p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan());
            assert!(same(a, b), "tanh of {}: {a} vs {b}", x[k]);
            assert!(
                same(a, c),
                "tanh of {}: {a} vs {c} compiled for the baseline",
                x[k]
            );
        }
        let finite: Vec<f32> = x.iter().copied().filter(|v| v.is_finite()).collect();
        let sums = [0, usize::MAX].map(|len| simd(len, || sum_body(&finite)));
        assert_eq!(sums[0].to_bits(), sums[1].to_bits());
        assert_eq!(sums[0].to_bits(), sum_body(&finite).to_bits());
        // The fixed order itself: 16 running sums, entry `i` into sum `i %
        // 16`, written out plainly here.
        let mut partial = [0.0f32; SUM_LANES];
        for (i, v) in finite.iter().enumerate() {
            partial[i % SUM_LANES] += v;
        }
        assert_eq!(sums[0].to_bits(), combine_partials(&mut partial).to_bits());
    }
}
