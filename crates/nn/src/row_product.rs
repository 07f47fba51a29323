//! One row times a weight matrix, `x w` for an `x` of `1 x k`: each layer of
//! a forward pass over one observation, as a rollout with one environment
//! (the paper's protocol) runs 10000 times an iteration.
//!
//! faer turns such a product into one dot product per output, summed in a
//! fixed pattern (at AVX2 width: four accumulators of eight lanes, batch `b`
//! of eight inputs into accumulator `b mod 4`, a last partial batch masked,
//! then `(a0 + a1) + (a2 + a3)` and the lanes in pulp's tree), and a
//! product with one output into a plain chain of fused multiply-adds. Its
//! generic code costs more than the arithmetic on these sizes (about 350 ns
//! for `64 x 64` on the AVX2 machine, 280 ns for `4 x 64` and 300 ns for a
//! 64-input output head). Here the same arithmetic runs without that
//! overhead (a first version of this code: about 230, 160 and 40 ns; a
//! 10000-step rollout of one environment 28.0 ms before, 13.7 ms with this,
//! `Mlp::infer`'s stack buffers and `BatchEnv`'s small blocks): the same
//! bits, which a test checks against faer over shapes and random values
//! with zeros of both signs.
//! Shapes it does not cover (an `f64` product with several outputs, or more
//! than 8 inputs that are not a multiple of 32) are left to faer.

use std::any::TypeId;

use crate::kernels::{self, Kernel};
use crate::{Float, Tensor};

/// Lanes of faer's `f32` vectors at AVX2 width, which pulp uses on every
/// x86-64 processor with AVX2 and FMA (faer is built without AVX-512).
const LANES: usize = 8;

/// Writes `dst = x w` (`x` of `k` values, `w` of `k x n`, `dst` of `n`) with
/// faer's arithmetic, and returns true; returns false, writing nothing, for
/// a shape faer should compute itself.
pub(crate) fn row_times<T: Float>(dst: &mut [T], x: &[T], w: &Tensor<T>) -> bool {
    let (k, n) = w.shape();
    debug_assert_eq!((x.len(), dst.len()), (k, n));
    if n == 1 {
        // faer's matrix-vector product down a column: one chain from zero.
        kernels::simd_kernel(
            k,
            Chain {
                dst,
                x,
                w: w.as_slice(),
            },
        );
        return true;
    }
    if TypeId::of::<T>() != TypeId::of::<f32>() || (k > LANES && k % (4 * LANES) != 0) {
        return false;
    }
    // SAFETY: `T` is `f32` (checked above), so these are the same slices.
    let (dst, x, w) = unsafe {
        (
            &mut *(dst as *mut [T] as *mut [f32]),
            &*(x as *const [T] as *const [f32]),
            &*(w.as_slice() as *const [T] as *const [f32]),
        )
    };
    if k <= LANES {
        kernels::simd_kernel(n, Short { dst, x, w });
        return true;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the processor has the features `dots_avx2` enables.
        unsafe { dots_avx2(dst, x, w) };
        return true;
    }
    for (out, column) in dst.iter_mut().zip(w.chunks_exact(k)) {
        *out = dot_groups(column, x);
    }
    true
}

/// The one-output product as a chain of fused multiply-adds, compiled with
/// FMA where the processor has it (else `mul_add` is a slow library call).
struct Chain<'a, T> {
    dst: &'a mut [T],
    x: &'a [T],
    w: &'a [T],
}

impl<T: Float> Kernel for Chain<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let mut acc = T::ZERO;
        for (&xj, &wj) in self.x.iter().zip(self.w) {
            acc = xj.mul_add(wj, acc);
        }
        self.dst[0] = acc;
    }
}

/// [`dot_short`] for every output.
struct Short<'a> {
    dst: &'a mut [f32],
    x: &'a [f32],
    w: &'a [f32],
}

impl Kernel for Short<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let k = self.x.len();
        if k == 0 {
            self.dst.fill(0.0);
            return;
        }
        for (out, column) in self.dst.iter_mut().zip(self.w.chunks_exact(k)) {
            *out = dot_short(column, self.x);
        }
    }
}

/// The lanes of one accumulator summed as pulp's `reduce_sum_f32s` does at
/// AVX2 width: the halves, then the pairs, then the two left.
#[inline(always)]
fn reduce(s: [f32; LANES]) -> f32 {
    ((s[0] + s[4]) + (s[2] + s[6])) + ((s[1] + s[5]) + (s[3] + s[7]))
}

/// faer's dot product of 1 to 8 values: one masked batch in the first
/// accumulator, the others zero.
#[inline(always)]
fn dot_short(w: &[f32], x: &[f32]) -> f32 {
    // Lane by lane in registers (an array here went through the stack).
    let k = w.len();
    let p = |l: usize| if l < k { w[l].mul_add(x[l], 0.0) } else { 0.0 };
    let s = |l: usize| (p(l) + 0.0) + (0.0f32 + 0.0);
    ((s(0) + s(4)) + (s(2) + s(6))) + ((s(1) + s(5)) + (s(3) + s(7)))
}

/// faer's dot product of a multiple of 32 values, in portable code.
fn dot_groups(w: &[f32], x: &[f32]) -> f32 {
    let mut acc = [[0.0f32; LANES]; 4];
    for (wg, xg) in w.chunks_exact(4 * LANES).zip(x.chunks_exact(4 * LANES)) {
        for (j, acc) in acc.iter_mut().enumerate() {
            for (l, acc) in acc.iter_mut().enumerate() {
                *acc = wg[j * LANES + l].mul_add(xg[j * LANES + l], *acc);
            }
        }
    }
    reduce(std::array::from_fn(|l| {
        (acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l])
    }))
}

/// [`dot_groups`] of every column of `w` with `x`, in AVX2 + FMA; `x` is
/// kept in registers for 32 and 64 inputs (the hidden widths used most).
///
/// # Safety
/// The processor must have AVX2 and FMA; `w` holds `dst.len()` columns of
/// `x.len()` values, a multiple of 32.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dots_avx2(dst: &mut [f32], x: &[f32], w: &[f32]) {
    match x.len() / (4 * LANES) {
        // SAFETY: as for this function, with the number of groups checked.
        1 => unsafe { dots_avx2_groups::<1>(dst, x, w) },
        2 => unsafe { dots_avx2_groups::<2>(dst, x, w) },
        _ => unsafe { dots_avx2_any(dst, x, w) },
    }
}

/// [`dots_avx2`] for `G` groups of 32 inputs, `x` loaded once.
///
/// # Safety
/// As for [`dots_avx2`], with `x.len() == 32 G`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dots_avx2_groups<const G: usize>(dst: &mut [f32], x: &[f32], w: &[f32]) {
    use std::arch::x86_64::*;
    let k = 4 * LANES * G;
    assert_eq!(x.len(), k);
    // SAFETY: `8 b + 8 ≤ k` for every batch `b < 4 G`.
    let xv: [[__m256; 4]; G] = std::array::from_fn(|g| {
        std::array::from_fn(|j| unsafe { _mm256_loadu_ps(x.as_ptr().add((4 * g + j) * LANES)) })
    });
    for (out, column) in dst.iter_mut().zip(w.chunks_exact(k)) {
        let wp = column.as_ptr();
        let mut a = [_mm256_setzero_ps(); 4];
        for (g, xg) in xv.iter().enumerate() {
            for (j, (a, &xv)) in a.iter_mut().zip(xg).enumerate() {
                // SAFETY: within the column of `k` values.
                let wv = unsafe { _mm256_loadu_ps(wp.add((4 * g + j) * LANES)) };
                *a = _mm256_fmadd_ps(wv, xv, *a);
            }
        }
        *out = reduce_avx2(a);
    }
}

/// [`dots_avx2`] for any multiple of 32 inputs.
///
/// # Safety
/// As for [`dots_avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dots_avx2_any(dst: &mut [f32], x: &[f32], w: &[f32]) {
    use std::arch::x86_64::*;
    let k = x.len();
    for (out, column) in dst.iter_mut().zip(w.chunks_exact(k)) {
        let (wp, xp) = (column.as_ptr(), x.as_ptr());
        let mut a = [_mm256_setzero_ps(); 4];
        for g in 0..k / (4 * LANES) {
            for (j, a) in a.iter_mut().enumerate() {
                let o = (4 * g + j) * LANES;
                // SAFETY: `o + 8 ≤ k`, within both slices.
                let (wv, xv) = unsafe { (_mm256_loadu_ps(wp.add(o)), _mm256_loadu_ps(xp.add(o))) };
                *a = _mm256_fmadd_ps(wv, xv, *a);
            }
        }
        *out = reduce_avx2(a);
    }
}

/// `(a0 + a1) + (a2 + a3)`, then pulp's `reduce_sum_f32s` instruction for
/// instruction (see [`reduce`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn reduce_avx2(a: [std::arch::x86_64::__m256; 4]) -> f32 {
    use std::arch::x86_64::*;
    let s = _mm256_add_ps(_mm256_add_ps(a[0], a[1]), _mm256_add_ps(a[2], a[3]));
    let r = _mm_add_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps::<1>(s));
    let r0 = _mm_add_ps(r, _mm_movehl_ps(r, r));
    _mm_cvtss_f32(_mm_add_ss(r0, _mm_shuffle_ps::<0b0001>(r0, r0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::{Accum, MatMut, MatRef, Par};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random values, one in 20 of them a zero of either sign.
    fn values<T: Float>(n: usize, rng: &mut ChaCha8Rng) -> Vec<T> {
        (0..n)
            .map(|_| match rng.random_range(0..40) {
                0 => T::ZERO,
                1 => -T::ZERO,
                _ => T::from_f64(rng.random_range(-2.0..2.0)),
            })
            .collect()
    }

    fn faer_row_times<T: Float>(x: &[T], w: &Tensor<T>) -> Vec<T> {
        let (k, n) = w.shape();
        let mut dst = vec![T::ONE; n];
        faer::linalg::matmul::matmul(
            MatMut::from_column_major_slice_mut(&mut dst, 1, n),
            Accum::Replace,
            MatRef::from_column_major_slice(x, 1, k),
            w.as_mat(),
            T::ONE,
            Par::Seq,
        );
        dst
    }

    fn same_bits_as_faer<T: Float>() -> usize {
        let mut rng = ChaCha8Rng::seed_from_u64(40);
        let mut covered = 0;
        for k in (0..=12).chain([31, 32, 33, 64, 96, 128, 256]) {
            for n in (1..=10).chain([17, 31, 64, 65, 128]) {
                let x: Vec<T> = values(k, &mut rng);
                let w = Tensor::from_row_major(k, n, &values::<T>(k * n, &mut rng));
                let mut dst = vec![T::ONE; n];
                if !row_times(&mut dst, &x, &w) {
                    continue;
                }
                covered += 1;
                let expected = faer_row_times(&x, &w);
                for (i, (a, b)) in dst.iter().zip(&expected).enumerate() {
                    assert!(
                        a.to_f64().to_bits() == b.to_f64().to_bits(),
                        "{} {k} x {n}, output {i}: {a} against faer's {b}",
                        T::NAME
                    );
                }
            }
        }
        covered
    }

    #[test]
    fn one_row_products_have_the_bits_of_faer() {
        let f32_cases = same_bits_as_faer::<f32>();
        let f64_cases = same_bits_as_faer::<f64>();
        // In f32 every one-output shape (20 inner sizes) and every shape of
        // at most 8 inputs (9 sizes) or a multiple of 32 (5) by 14 output
        // counts; in f64 the one-output shapes only.
        assert_eq!(f32_cases, 20 + 14 * 14, "f32 shapes");
        assert_eq!(f64_cases, 20, "f64 shapes");
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_portable_dot_product_is_the_vectorised_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(41);
        for k in [32, 64, 96, 128, 256] {
            let x: Vec<f32> = values(k, &mut rng);
            let w: Vec<f32> = values(k * 16, &mut rng);
            let portable: Vec<f32> = w.chunks_exact(k).map(|c| dot_groups(c, &x)).collect();
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                let mut vectorised = vec![0.0f32; 16];
                // SAFETY: the processor has AVX2 and FMA; 16 columns of k.
                unsafe { dots_avx2(&mut vectorised, &x, &w) };
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&portable), bits(&vectorised), "k = {k}");
            }
        }
    }
}
