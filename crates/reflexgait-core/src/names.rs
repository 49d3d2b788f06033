//! Names and bounds every part of the core shares: the order of the per-leg arrays and the range
//! of the step. A leaf: it imports nothing, so that no two modules depend on each other for them.

/// The muscle order every per-leg array uses.
pub const MUSCLE_NAMES: [&str; 7] = ["sol", "ta", "gas", "vas", "ham", "glu", "hfl"];
/// Joint order.
pub const JOINT_NAMES: [&str; 3] = ["ankle", "knee", "hip"];
/// Side suffixes.
pub const SIDES: [&str; 2] = ["l", "r"];

/// Smallest accepted time step [s]. The delay lines hold (longest delay / dt) sensor rows, so a
/// step far below this would allocate without bound; 1 us is 16 times finer than the 1/64 ms
/// reference of the convergence study (docs/integration.md).
pub const DT_MIN: f64 = 1e-6;
/// Largest accepted time step [s].
pub const DT_MAX: f64 = 0.01;
