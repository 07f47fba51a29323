//! The scalar type: `f32` for training, `f64` for gradient checks.

use std::fmt::{Debug, Display};
use std::ops::Neg;

use serde::Serialize;
use serde::de::DeserializeOwned;

/// A real scalar that tensors hold: implemented for `f32` and `f64`.
///
/// Training uses `f32`, as PyTorch does: it halves memory traffic and doubles
/// the SIMD width of `f64`. Gradient checks use `f64`, where central
/// differences are accurate to about 1e-8.
///
/// The methods are the few transcendental functions the ops need. They are
/// trait methods so that generic code can call them; on a concrete `f32`,
/// `x.tanh()` still means the standard library's, so call `Float::tanh(x)`
/// for this one.
pub trait Float:
    faer::traits::RealField
    + Copy
    + Default
    + Debug
    + Display
    + PartialOrd
    + Neg<Output = Self>
    + Send
    + Sync
    + Serialize
    + DeserializeOwned
    + 'static
{
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// The type's name, for messages: `"f32"` or `"f64"`.
    const NAME: &'static str;

    /// Converts from `f64`, rounding to nearest.
    fn from_f64(value: f64) -> Self;
    /// Converts to `f64` exactly.
    fn to_f64(self) -> f64;
    /// Converts from a count, as a float.
    #[inline(always)]
    fn from_usize(value: usize) -> Self {
        Self::from_f64(value as f64)
    }
    /// `e^self`.
    fn exp(self) -> Self;
    /// The natural logarithm.
    fn ln(self) -> Self;
    /// The square root.
    fn sqrt(self) -> Self;
    /// The hyperbolic tangent. For `f32` this is a rational approximation
    /// that vectorises (see [`tanh_f32`]); for `f64` it is the standard
    /// library's.
    fn tanh(self) -> Self;
    /// The larger of two values (the other one if `self` is NaN).
    fn max(self, other: Self) -> Self;
    /// The smaller of two values (the other one if `self` is NaN).
    fn min(self, other: Self) -> Self;
    /// The absolute value.
    fn abs(self) -> Self;
    /// `self * a + b` rounded once (the standard library's `mul_add`).
    fn mul_add(self, a: Self, b: Self) -> Self;
}

impl Float for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const NAME: &'static str = "f32";

    #[inline(always)]
    fn from_f64(value: f64) -> Self {
        value as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f32::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f32::ln(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        tanh_f32(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f32::max(self, other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        f32::min(self, other)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f32::mul_add(self, a, b)
    }
}

impl Float for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const NAME: &'static str = "f64";

    #[inline(always)]
    fn from_f64(value: f64) -> Self {
        value
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        f64::min(self, other)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
}

/// `tanh` for `f32` as a branch-free rational function that the compiler
/// vectorises: about 20 times faster than the standard library's `tanhf`,
/// which calls libm one element at a time, and within 2.4 units of
/// `f32::EPSILON` relative error everywhere (the unit test sweeps [-20, 20]
/// against `f64::tanh`; PyTorch's vectorised `tanh` promises 1 ulp).
///
/// The coefficients are Eigen's `generic_fast_tanh_float`: an odd degree-13
/// numerator over an even degree-6 denominator, minimax on [-7.9, 7.9]; beyond
/// that `tanh` is 1 to within `f32` rounding. Below 4e-4 it returns `x`, which
/// is `tanh(x)` to within rounding there.
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    const TINY: f32 = 0.0004;
    let clamped = x.clamp(-CLAMP, CLAMP);
    let x2 = clamped * clamped;
    // Horner's scheme with fused multiply-adds: one rounding per step, the
    // same on every machine (without FMA hardware `mul_add` is computed
    // exactly in software, slowly).
    let mut p = x2.mul_add(-2.760_768_5e-16, 2.000_188e-13);
    p = x2.mul_add(p, -8.604_672e-11);
    p = x2.mul_add(p, 5.122_297e-8);
    p = x2.mul_add(p, 1.485_722_4e-5);
    p = x2.mul_add(p, 6.372_619e-4);
    p = x2.mul_add(p, 4.893_524_6e-3);
    p *= clamped;
    let mut q = x2.mul_add(1.198_258_4e-6, 1.185_347_1e-4);
    q = x2.mul_add(q, 2.268_434_6e-3);
    q = x2.mul_add(q, 4.893_525e-3);
    let ratio = p / q;
    if x.abs() < TINY { x } else { ratio }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative error of an `f32` result in units of `f32::EPSILON`.
    fn error_in_eps(approx: f32, exact: f64) -> f64 {
        let scale = (exact.abs() * f64::from(f32::EPSILON)).max(f64::from(f32::MIN_POSITIVE));
        (f64::from(approx) - exact).abs() / scale
    }

    #[test]
    fn tanh_f32_is_within_three_eps_of_exact_tanh() {
        let mut worst = 0.0f64;
        let mut x = -20.0f32;
        while x < 20.0 {
            let exact = f64::from(x).tanh();
            let approx = tanh_f32(x);
            worst = worst.max(error_in_eps(approx, exact));
            assert!(
                approx.abs() <= 1.0,
                "tanh_f32({x}) = {approx} leaves [-1, 1]"
            );
            x += 3.7e-5;
        }
        assert!(worst < 3.0, "worst error {worst} eps");
        // Odd symmetry, saturation and tiny inputs.
        assert_eq!(tanh_f32(0.0), 0.0);
        assert_eq!(tanh_f32(1e-6), 1e-6);
        assert_eq!(tanh_f32(-0.3), -tanh_f32(0.3));
        // Beyond the clamp, the value at the clamp (0.9999998), within 3 eps
        // of 1.
        assert_eq!(tanh_f32(100.0), tanh_f32(7.905_311));
        assert_eq!(tanh_f32(-100.0), -tanh_f32(100.0));
        assert!(error_in_eps(tanh_f32(100.0), 1.0) < 3.0);
    }
}
