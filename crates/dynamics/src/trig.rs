//! `atan2`, `sin` and `cos` in plain arithmetic, without branches, so that a
//! loop over many values vectorises (the C library's functions are one call
//! per value), and without fused multiply-adds, so that they give the same
//! bits on every CPU and at every vector width.
//!
//! The reductions and polynomials are fdlibm's (`s_atan.c`, `e_rem_pio2.c`,
//! `k_sin.c`, `k_cos.c`); the results are within 1 ulp of the C library's on the tested
//! inputs (see the tests), not always equal to them.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// The part of π/2 beyond `FRAC_PI_2`, and of π/4 beyond `FRAC_PI_4`, twice.
const PIO2_LO: f64 = 6.123_233_995_736_766e-17;
const PI_LO: f64 = 2.0 * PIO2_LO;

/// 2⁶⁰⁰.
const TWO_POW_600: f64 = 4.149_515_568_880_993e180;

/// fdlibm's `s_atan.c`: atan(0.5) and π/4, each as a double and the rest.
const ATAN_HALF_HI: f64 = 4.636_476_090_008_061e-1;
const ATAN_HALF_LO: f64 = 2.269_877_745_296_168_7e-17;
const ATAN_ONE_HI: f64 = FRAC_PI_4;
const ATAN_ONE_LO: f64 = 3.061_616_997_868_383e-17;
/// fdlibm's `s_atan.c` polynomial coefficients.
const AT: [f64; 11] = [
    3.333_333_333_333_293e-1,
    -1.999_999_999_987_648_3e-1,
    1.428_571_427_250_346_6e-1,
    -1.111_111_040_546_235_6e-1,
    9.090_887_133_436_507e-2,
    -7.691_876_205_044_83e-2,
    6.661_073_137_387_531e-2,
    -5.833_570_133_790_573e-2,
    4.976_877_994_615_932e-2,
    -3.653_157_274_421_691_6e-2,
    1.628_582_011_536_578_2e-2,
];

/// atan2(y, x), as the C library defines it (every quadrant, signed zeros,
/// infinities, NaN in NaN out), for any inputs.
#[inline(always)]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    // atan of the ratio in [0, 1]; π/2 ± it where |y| > |x|.
    let swap = ay > ax;
    let (mut num, mut den) = if swap { (ax, ay) } else { (ay, ax) };
    // Both infinite: the ratio is taken as 1 (±π/4, ±3π/4). Both zero: as 0.
    // Both tiny: scaled up (exactly), so that the comparisons below hold.
    // A NaN stays in num or den and so in u.
    let both_infinite = ax == f64::INFINITY && ay == f64::INFINITY;
    let tiny = den < 1e-290;
    num = if both_infinite { 1.0 } else { num };
    num = if tiny { num * TWO_POW_600 } else { num };
    den = if both_infinite || den == 0.0 {
        1.0
    } else {
        den
    };
    den = if tiny { den * TWO_POW_600 } else { den };
    // fdlibm's reduction of t = num / den: below 7/16, atan(t) itself;
    // below 11/16, atan(1/2) + atan((2t − 1) / (2 + t)); else π/4 +
    // atan((t − 1) / (t + 1)); each reduced ratio taken from num and den
    // directly, to spare the rounding of t.
    let half = 16.0 * num >= 7.0 * den;
    let one = 16.0 * num >= 11.0 * den;
    let (p, q, hi, lo) = if one {
        (num - den, num + den, ATAN_ONE_HI, ATAN_ONE_LO)
    } else if half {
        (2.0 * num - den, 2.0 * den + num, ATAN_HALF_HI, ATAN_HALF_LO)
    } else {
        (num, den, 0.0, 0.0)
    };
    // The quadrant: a → a, π/2 − a, π/2 + a or π − a, each as k − (σ a − l)
    // (for a itself, k = l = 0 and σ = −1 make every step exact).
    let negative_x = x.is_sign_negative();
    let (k, sigma, l) = match (swap, negative_x) {
        (false, false) => (0.0, -1.0, 0.0),
        (true, false) => (FRAC_PI_2, 1.0, PIO2_LO),
        (true, true) => (FRAC_PI_2, -1.0, PIO2_LO),
        (false, true) => (PI, 1.0, PI_LO),
    };
    // fdlibm's polynomial: atan(u) = u − u s, and a = hi + atan(u).
    let u = p / q;
    let z = u * u;
    let w = z * z;
    let s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    let a = hi - ((u * (s1 + s2) - lo) - u);
    (k - (sigma * a - l)).copysign(y)
}

/// π/2 in three parts, fdlibm's: the first two have 33 significant bits, so
/// that `k · part` is exact for |k| < 2²⁰.
const PIO2_1: f64 = 1.570_796_326_734_125_6;
const PIO2_2: f64 = 6.077_100_506_303_966e-11;
const PIO2_2T: f64 = 2.022_266_248_795_950_6e-21;

/// 1.5 · 2⁵²: adding and subtracting it rounds a number below 2⁵¹ to an
/// integer, ties to even.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// fdlibm's `__kernel_sin` coefficients.
const S: [f64; 6] = [
    -1.666_666_666_666_663_2e-1,
    8.333_333_333_322_49e-3,
    -1.984_126_982_985_795e-4,
    2.755_731_370_707_006_8e-6,
    -2.505_076_025_340_686_3e-8,
    1.589_690_995_211_55e-10,
];
/// fdlibm's `__kernel_cos` coefficients.
const C: [f64; 6] = [
    4.166_666_666_666_66e-2,
    -1.388_888_888_887_411e-3,
    2.480_158_728_947_673e-5,
    -2.755_731_435_139_066_3e-7,
    2.087_572_321_298_175e-9,
    -1.135_964_755_778_819_5e-11,
];

/// `(sin θ, cos θ)` for |θ| below about 10⁶ (the reduction by π/2 is exact
/// there); NaN for a non-finite θ.
#[inline(always)]
pub(crate) fn sin_cos(theta: f64) -> (f64, f64) {
    // θ = k π/2 + r, |r| ≤ π/4, with r = hi + lo to twice the precision
    // (fdlibm's `__ieee754_rem_pio2` for medium arguments, second round).
    let k = (theta * std::f64::consts::FRAC_2_PI + ROUND_MAGIC) - ROUND_MAGIC;
    let head = theta - k * PIO2_1;
    let w = k * PIO2_2;
    let r = head - w;
    let w = k * PIO2_2T - ((head - r) - w);
    let hi = r - w;
    let lo = (r - hi) - w;
    // fdlibm's `__kernel_sin` and `__kernel_cos`, with their tails.
    let z = hi * hi;
    let v = z * hi;
    let sr = S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * S[5])));
    let sin_r = hi - ((z * (0.5 * lo - v * sr) - lo) - v * S[0]);
    let zz = z * z;
    let cr = z * (C[0] + z * (C[1] + z * C[2])) + zz * zz * (C[3] + z * (C[4] + z * C[5]));
    let half_z = 0.5 * z;
    let w = 1.0 - half_z;
    let cos_r = w + (((1.0 - w) - half_z) + (z * cr - hi * lo));
    // The quadrant, k mod 4, in {−2, …, 2}.
    let quadrant = k - 4.0 * ((0.25 * k + ROUND_MAGIC) - ROUND_MAGIC);
    let (sin, cos) = if quadrant == 1.0 || quadrant == -3.0 {
        (cos_r, -sin_r)
    } else if quadrant == -1.0 || quadrant == 3.0 {
        (-cos_r, sin_r)
    } else if quadrant == 2.0 || quadrant == -2.0 {
        (-sin_r, -cos_r)
    } else {
        (sin_r, cos_r)
    };
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// How many representable doubles lie between `a` and `b` (0 if equal,
    /// NaN equal to NaN).
    fn ulps(a: f64, b: f64) -> u64 {
        if a.is_nan() && b.is_nan() || a == b {
            return 0;
        }
        let key = |v: f64| {
            let bits = v.to_bits() as i64;
            if bits < 0 { i64::MIN - bits } else { bits }
        };
        key(a).abs_diff(key(b))
    }

    /// A number of random sign and magnitude between 2⁻⁶⁰ and 2⁶⁰, or a
    /// special value now and then.
    fn any_number(rng: &mut ChaCha8Rng) -> f64 {
        const SPECIAL: [f64; 8] = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::INFINITY,
            -f64::INFINITY,
            5e-324,
            1e300,
        ];
        if rng.random_bool(0.02) {
            return SPECIAL[rng.random_range(0..SPECIAL.len())];
        }
        let magnitude = 2f64.powf(rng.random_range(-60.0..60.0));
        if rng.random_bool(0.5) {
            magnitude
        } else {
            -magnitude
        }
    }

    #[test]
    fn atan2_is_within_one_ulp_of_the_c_library_everywhere() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut worst = 0;
        for _ in 0..1_000_000 {
            let (y, x) = (any_number(&mut rng), any_number(&mut rng));
            let error = ulps(atan2(y, x), y.atan2(x));
            assert!(
                error <= 1,
                "atan2({y:e}, {x:e}) = {:e}, libm {:e}",
                atan2(y, x),
                y.atan2(x)
            );
            worst = worst.max(error);
        }
        // Near-equal magnitudes, where the reduction around 1 works hardest.
        for _ in 0..200_000 {
            let x: f64 = rng.random_range(-10.0..10.0);
            let y = x * rng.random_range(0.6..1.7) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            assert!(ulps(atan2(y, x), y.atan2(x)) <= 1, "atan2({y:e}, {x:e})");
        }
        assert!(worst <= 1);
    }

    #[test]
    fn atan2_has_the_c_librarys_special_values() {
        let cases = [
            (0.0, 0.0),
            (-0.0, 0.0),
            (0.0, -0.0),
            (-0.0, -0.0),
            (1.0, 0.0),
            (-1.0, -0.0),
            (0.0, -3.0),
            (-0.0, -3.0),
            (f64::INFINITY, f64::INFINITY),
            (f64::INFINITY, -f64::INFINITY),
            (-f64::INFINITY, -f64::INFINITY),
            (2.0, f64::INFINITY),
            (2.0, -f64::INFINITY),
            (f64::INFINITY, -2.0),
            (1.0, 1.0),
            (-1.0, -1.0),
        ];
        for (y, x) in cases {
            assert_eq!(
                atan2(y, x).to_bits(),
                y.atan2(x).to_bits(),
                "atan2({y}, {x})"
            );
        }
        assert!(atan2(f64::NAN, 1.0).is_nan() && atan2(1.0, f64::NAN).is_nan());
    }

    #[test]
    fn sin_cos_are_within_one_ulp_of_the_c_library() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let check = |theta: f64| {
            let (sin, cos) = sin_cos(theta);
            assert!(
                ulps(sin, theta.sin()) <= 1,
                "sin({theta:e}) = {sin:e}, libm {:e}",
                theta.sin()
            );
            assert!(
                ulps(cos, theta.cos()) <= 1,
                "cos({theta:e}) = {cos:e}, libm {:e}",
                theta.cos()
            );
        };
        for _ in 0..1_000_000 {
            check(rng.random_range(-PI..=PI));
        }
        for _ in 0..200_000 {
            check(rng.random_range(-1e5..1e5));
            check(2f64.powf(rng.random_range(-60.0..0.0)));
        }
        // Every multiple of π/4 up to ±8π, and its neighbours.
        for k in -32..=32 {
            let theta = k as f64 * FRAC_PI_4;
            for t in [theta, theta.next_up(), theta.next_down()] {
                check(t);
            }
        }
        for t in [0.0, -0.0, 5e-324, PI, -PI, FRAC_PI_2, -FRAC_PI_2] {
            check(t);
        }
        assert!(sin_cos(f64::INFINITY).0.is_nan() && sin_cos(f64::NAN).1.is_nan());
    }
}
