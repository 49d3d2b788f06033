//! Transcendental functions of the model, all from the `libm` crate (musl's algorithms). std's
//! `f64::exp` and friends call the platform's C library natively but a bundled libm on wasm32, and
//! a walk is chaotic enough that one ulp grows into a different gait; one library everywhere makes
//! native and WebAssembly runs bitwise identical (tests/wasm_parity in the Python suite).
//!
//! `f64::max` and `f64::min` compile to calls of `fmax` and `fmin` on wasm32, where no instruction
//! has their NaN rule, and V8 does not inline those calls (a 1.08x faster walk in Node without). The step
//! bounds its values by [`at_least`] and [`at_most`]: there a compare and a select, natively
//! `f64::max` and `f64::min` themselves (the select took 4 % more instructions per step on
//! x86-64). Both give the same result for a bound that is not NaN, but where x and the bound are
//! zeros of opposite sign.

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
/// x^y
#[inline]
pub fn pow(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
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
