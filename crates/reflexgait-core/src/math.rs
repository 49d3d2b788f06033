//! Transcendental functions of the model, all from the `libm` crate (musl's algorithms). std's
//! `f64::exp` and friends call the platform's C library natively but a bundled libm on wasm32, and
//! a walk is chaotic enough that one ulp grows into a different gait; one library everywhere makes
//! native and WebAssembly runs bitwise identical (tests/wasm_parity in the Python suite).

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
