//! Transcendental functions of the model, all from the `libm` crate (musl's algorithms). std's
//! `f64::exp` and friends call the platform's C library natively but a bundled libm on wasm32, and
//! a walk is chaotic enough that one ulp grows into a different gait; one library everywhere makes
//! native and WebAssembly runs bitwise identical (tests/test_viewer.py walks every shipped set in
//! the browser against the native walk).
//!
//! `f64::max` and `f64::min` compile to calls of `fmax` and `fmin` on wasm32, where no instruction
//! has their NaN rule, and V8 does not inline those calls (a 1.08x faster walk in Node without). The step
//! bounds its values by [`at_least`] and [`at_most`]: there a compare and a select, natively
//! `f64::max` and `f64::min` themselves (the select took 4 % more instructions per step on
//! x86-64). Both give the same result for a bound that is not NaN, but where x and the bound are
//! zeros of opposite sign.

// libm's constants are written with its source's digits, so they can be read against it.
#![allow(clippy::approx_constant, clippy::excessive_precision)]

/// e^x
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}
/// natural logarithm
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}
/// sine
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}
/// cosine
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}
/// sine and cosine together
#[inline]
pub fn sincos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}
/// x, but not below `lo`: a NaN x gives `lo`, as `x.max(lo)` does (`lo` is never NaN).
#[inline(always)]
pub fn at_least(x: f64, lo: f64) -> f64 {
    #[cfg(target_arch = "wasm32")]
    return if x > lo { x } else { lo };
    #[cfg(not(target_arch = "wasm32"))]
    return x.max(lo);
}
/// x, but not above `hi`: a NaN x gives `hi`, as `x.min(hi)` does (`hi` is never NaN).
#[inline(always)]
pub fn at_most(x: f64, hi: f64) -> f64 {
    #[cfg(target_arch = "wasm32")]
    return if x < hi { x } else { hi };
    #[cfg(not(target_arch = "wasm32"))]
    return x.min(hi);
}

// The constants of libm's `exp` (FreeBSD's e_exp.c), which `exp_lanes` must round as it does.
const EXP_LN2HI: f64 = 6.93147180369123816490e-01;
const EXP_LN2LO: f64 = 1.90821492927058770002e-10;
const EXP_INVLN2: f64 = 1.44269504088896338700e+00;
// libm branches on the high word hx of |x|: hx >= H, and hx > H, which is hx >= H + 1. Unless x
// is NaN, hx >= H holds exactly when |x| >= the double whose high word is H and low word 0, a
// compare of floats, which a baseline x86-64 (SSE2) build vectorizes (it has no compare of
// 64-bit integers).
const EXP_HX_QUOTIENT: f64 = f64::from_bits(0x3ff0_a2b2 << 32);
const EXP_HX_ONE: f64 = f64::from_bits(0x3fd6_2e43 << 32);
const EXP_HX_TINY: f64 = f64::from_bits(0x3e30_0001 << 32);
const EXP_P: [f64; 5] = [1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05, -1.65339022054652515390e-06, 4.13813679705723846039e-08];

/// x rounded toward zero, for |x| < 2^51 (libm's `k = (int)(...)`, whose values in the fast path
/// stay within +-1010). Written with the round-to-nearest of adding 2^52 and a correction, since
/// the conversion to an integer and back does not vectorize on a baseline x86-64 (SSE2) build and
/// `f64::trunc` is a call there.
#[inline(always)]
fn trunc_small(x: f64) -> f64 {
    const TWO52: f64 = 4_503_599_627_370_496.0;
    if x >= 0.0 {
        let r = (x + TWO52) - TWO52;
        if r > x { r - 1.0 } else { r }
    } else {
        let r = (x - TWO52) + TWO52;
        if r < x { r + 1.0 } else { r }
    }
}

/// e^x of every lane, bitwise [`exp`]'s value. No vector crate gives libm's rounding, so this is
/// libm's algorithm (argument reduction, the rational approximation, the scaling by 2^k) written
/// without branches, which the compiler vectorizes. Lanes where libm takes another path (|x| <=
/// 2^-28, NaN, and its overflow and underflow tests from |x| > 708.39) are handed to [`exp`]
/// itself, from |x| >= 700 on: that margin keeps 2^k and the result normal. Within the fast path
/// every operation is libm's, in its order: the scaling by 2^k is exact there, as libm's `scalbn`
/// is.
#[inline(always)]
pub fn exp_lanes<const N: usize>(x: &[f64; N]) -> [f64; N] {
    let mut y = [0.0; N];
    let mut slow = [false; N];
    for i in 0..N {
        let xi = x[i];
        let ax = xi.abs();
        // the sign as libm reads it, for every lane the fast path keeps (no zero, no NaN)
        let negative = xi < 0.0;
        // libm's branches: |x| > 0.5 ln2 reduces, |x| >= 1.5 ln2 by k from the rounded quotient
        let k = if ax >= EXP_HX_QUOTIENT {
            trunc_small(EXP_INVLN2 * xi + if negative { -0.5 } else { 0.5 })
        } else if ax >= EXP_HX_ONE {
            if negative { -1.0 } else { 1.0 }
        } else {
            0.0
        };
        // for k = 0 these are libm's hi = x, lo = 0 exactly
        let hi = xi - k * EXP_LN2HI;
        let lo = k * EXP_LN2LO;
        let r = hi - lo;
        let rr = r * r;
        let c = r - rr * (EXP_P[0] + rr * (EXP_P[1] + rr * (EXP_P[2] + rr * (EXP_P[3] + rr * EXP_P[4]))));
        let e = 1.0 + (r * c / (2.0 - c) - lo + hi);
        // 2^k from k's bits: k + 1023 sits in the low mantissa bits of k + (2^52 + 1023)
        let two_k = f64::from_bits((k + 4_503_599_627_371_519.0).to_bits() << 52);
        y[i] = e * two_k;
        slow[i] = !(EXP_HX_TINY..700.0).contains(&ax);
    }
    if slow.iter().any(|&s| s) {
        for i in 0..N {
            if slow[i] {
                y[i] = exp(x[i]);
            }
        }
    }
    y
}

// The constants of libm's `log` (FreeBSD's e_log.c), which `log_lanes` must round as it does.
const LOG_LN2_HI: f64 = 6.93147180369123816490e-01;
const LOG_LN2_LO: f64 = 1.90821492927058770002e-10;
const LOG_LG: [f64; 7] = [6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01, 2.222219843214978396e-01, 1.818357216161805012e-01, 1.531383769920937332e-01, 1.479819860511658591e-01];

/// ln x of every lane, bitwise [`ln`]'s value: libm's algorithm (the reduction of x to 2^k (1 +
/// f) with 1 + f in [sqrt(2)/2, sqrt(2)], and its polynomial in s = f / (2 + f)) without
/// branches, as [`exp_lanes`] is, for the same reason. Lanes where libm takes another path
/// (x below the least normal, zero, negative, infinite or NaN) are handed to [`ln`] itself.
/// The exponent k is read as a float from the bits (an integer below 2^20 added into the
/// mantissa of 2^52), since the conversion of a 64-bit integer does not vectorize before AVX-512.
#[inline]
pub fn log_lanes<const N: usize>(x: &[f64; N]) -> [f64; N] {
    const TWO52: u64 = 0x4330_0000_0000_0000;
    let mut y = [0.0; N];
    let mut slow = [false; N];
    for i in 0..N {
        let ui = x[i].to_bits();
        // libm's high word, moved so that its exponent field counts from sqrt(2)/2
        let hx = (ui >> 32) + (0x3ff0_0000 - 0x3fe6_a09e);
        let k = f64::from_bits(TWO52 | (hx >> 20)) - 4_503_599_627_371_519.0;
        let xr = f64::from_bits((((hx & 0x000f_ffff) + 0x3fe6_a09e) << 32) | (ui & 0xffff_ffff));
        let f = xr - 1.0;
        let hfsq = 0.5 * f * f;
        let s = f / (2.0 + f);
        let z = s * s;
        let w = z * z;
        let t1 = w * (LOG_LG[1] + w * (LOG_LG[3] + w * LOG_LG[5]));
        let t2 = z * (LOG_LG[0] + w * (LOG_LG[2] + w * (LOG_LG[4] + w * LOG_LG[6])));
        let r = t2 + t1;
        y[i] = s * (hfsq + r) + k * LOG_LN2_LO - hfsq + f + k * LOG_LN2_HI;
        // libm's early returns: below the least normal or negative (the sign bit), or infinite
        // or NaN; its exact 1 gives 0 on the path as well
        slow[i] = !(x[i] >= f64::MIN_POSITIVE && x[i] < f64::INFINITY);
    }
    if slow.iter().any(|&s| s) {
        for i in 0..N {
            if slow[i] {
                y[i] = ln(x[i]);
            }
        }
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `exp_lanes` against `exp`, bit for bit: around each of libm's branch points, over the
    /// muscles' range of arguments and far beyond it, and at the special values.
    #[test]
    fn exp_lanes_is_bitwise_libm_exp() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut xs: Vec<f64> = vec![0.0, -0.0, 1.0, -1.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, f64::MIN_POSITIVE, -5e-324, 700.0, -700.0, 709.78, -745.2, 1e300, -1e300];
        // the high words where libm changes path, and their neighbours' bit patterns
        for hw in [0x3e30_0000u64, 0x3fd6_2e42, 0x3ff0_a2b2, 0x4086_232b] {
            for d in -2i64..=2 {
                // the ends of the low word, and enough of it at random that a threshold moved by
                // one high word fails (the two paths then differ for some of these)
                let lows = [0u64, 1, 0x7fff_ffff, 0xffff_ffff].into_iter().chain((0..2000).map(|_| rng.gen::<u32>() as u64)).collect::<Vec<_>>();
                for lo in lows {
                    for sign in [0u64, 1 << 63] {
                        xs.push(f64::from_bits(sign | (((hw as i64 + d) as u64) << 32) | lo));
                    }
                }
            }
        }
        // every k from -1010 to 1010 at the halfway points of its rounding
        for k in -1010..=1010 {
            let x = (k as f64 + 0.5) / EXP_INVLN2;
            xs.extend([x, f64::from_bits(x.to_bits() + 1), f64::from_bits(x.to_bits() - 1)]);
        }
        for _ in 0..400_000 {
            xs.push(rng.gen_range(-12.0..0.5)); // c |x|^3 of the force-length law, and above it
            xs.push(rng.gen_range(-720.0..720.0));
            xs.push(f64::from_bits(rng.gen::<u64>())); // any bit pattern
        }
        lanes_are_bitwise(xs, exp_lanes, exp, "exp");
    }

    // `lanes` over xs in groups of four (xs padded with 1, so that no input drawn is left out)
    // against `scalar`, bit for bit
    fn lanes_are_bitwise(mut xs: Vec<f64>, lanes: fn(&[f64; 4]) -> [f64; 4], scalar: fn(f64) -> f64, name: &str) {
        xs.resize(xs.len().next_multiple_of(4), 1.0);
        for chunk in xs.chunks_exact(4) {
            let x: [f64; 4] = chunk.try_into().unwrap();
            for (xi, yi) in x.iter().zip(lanes(&x)) {
                assert_eq!(yi.to_bits(), scalar(*xi).to_bits(), "{}_lanes({:e}) = {:e}, {} gives {:e}", name, xi, yi, name, scalar(*xi));
            }
        }
    }

    /// `log_lanes` against `ln`, bit for bit: at the reduction's boundary (sqrt(2)/2 in every
    /// binade), about 1, over the activations' range and any bit pattern, and at the special
    /// values.
    #[test]
    fn log_lanes_is_bitwise_libm_log() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut xs: Vec<f64> = vec![0.0, -0.0, 1.0, -1.0, 2.0, 0.5, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, f64::MIN_POSITIVE, 5e-324, f64::MAX, 0.01, 0.6];
        for e in -1022i64..=1023 {
            for m in [0x6_a09e_u64, 0x6_a09d, 0x6_a09f, 0, 0xf_ffff] {
                let hw = (((e + 1023) as u64) << 20) | m;
                for lo in [0u64, 1, 0xffff_ffff, rng.gen::<u32>() as u64] {
                    xs.push(f64::from_bits((hw << 32) | lo));
                }
            }
        }
        for d in 1..2000u64 {
            xs.extend([f64::from_bits(1f64.to_bits() + d), f64::from_bits(1f64.to_bits() - d)]);
        }
        for _ in 0..400_000 {
            xs.push(rng.gen_range(0.0..1.0));
            xs.push(f64::from_bits(rng.gen::<u64>()));
        }
        lanes_are_bitwise(xs, log_lanes, ln, "log");
    }
}
