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
use faer::{Accum, MatRef, Par};

use std::iter::zip;

use crate::{Activation, Float, Tensor};

/// Runs `f` compiled for the best instruction set available.
///
/// Only code inlined into `f` gets the wider instructions, and the compiler
/// inlines a closure's body at its own discretion. So each kernel below is a
/// thin function whose closure only calls an `#[inline(always)]` body: the
/// closure is trivially inlined, and the body with it.
#[inline(always)]
pub(crate) fn simd<R>(f: impl FnOnce() -> R) -> R {
    Arch::new().dispatch(f)
}

/// `dst = lhs * rhs`, or `dst += lhs * rhs` when `accumulate`, through faer
/// on one thread. The caller has checked the shapes.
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
    faer::linalg::matmul::matmul(dst.as_mat_mut(), beta, lhs, rhs, T::ONE, Par::Seq);
}

/// `out = x w + b`, with the row vector `b` added to every row.
pub(crate) fn linear_forward<T: Float>(
    x: &Tensor<T>,
    w: &Tensor<T>,
    b: &Tensor<T>,
    out: &mut Tensor<T>,
) {
    linear_act_forward(x, w, b, Activation::Identity, out);
}

/// `out = act(x w + b)`, with one pass over `out` after the product: the
/// fused hidden layer.
pub(crate) fn linear_act_forward<T: Float>(
    x: &Tensor<T>,
    w: &Tensor<T>,
    b: &Tensor<T>,
    activation: Activation,
    out: &mut Tensor<T>,
) {
    out.reshape_for_overwrite(x.rows(), w.cols());
    matmul(out, false, x.as_mat(), w.as_mat());
    let rows = out.rows();
    let (bias, out) = (b.as_slice(), out.as_mut_slice());
    match activation {
        Activation::Tanh => simd(|| bias_act_body(out, rows, bias, Float::tanh)),
        Activation::Relu => simd(|| bias_act_body(out, rows, bias, relu)),
        Activation::Identity => simd(|| bias_act_body(out, rows, bias, |v| v)),
    }
}

#[inline(always)]
fn bias_act_body<T: Float>(out: &mut [T], rows: usize, bias: &[T], act: impl Fn(T) -> T) {
    for (col, &bias_j) in zip(out.chunks_exact_mut(rows.max(1)), bias) {
        for v in col {
            *v = act(*v + bias_j);
        }
    }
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
        simd(|| zip2_body(dz_col, y_col, dy_col, derivative));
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
    simd(|| map_body(out, x, f));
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
    simd(|| map_in_place_body(x, f));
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
    simd(|| broadcast_map_body(a, b, out, f));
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
        simd(|| unary_grad_body(dst, s, dy, |d, v| *d += v, f));
    } else {
        simd(|| unary_grad_body(dst, s, dy, |d, v| *d = v, f));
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
    simd(|| broadcast_grad_body(dst, accumulate, operands, f));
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
    simd(|| sum_body(x))
}

#[inline(always)]
fn sum_body<T: Float>(x: &[T]) -> T {
    const LANES: usize = 16;
    let mut partial = [T::ZERO; LANES];
    let chunks = x.chunks_exact(LANES);
    let remainder = chunks.remainder();
    for chunk in chunks {
        for k in 0..LANES {
            partial[k] += chunk[k];
        }
    }
    for (k, &v) in remainder.iter().enumerate() {
        partial[k] += v;
    }
    let mut width = LANES;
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
    simd(|| col_sums_body(x, out, accumulate));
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
    simd(|| row_sums_body(x, out));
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
    simd(|| add_assign_body(dst, src));
}

#[inline(always)]
fn add_assign_body<T: Float>(dst: &mut [T], src: &[T]) {
    for (d, &s) in zip(dst, src) {
        *d += s;
    }
}

#[cfg(test)]
mod tests {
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
}
