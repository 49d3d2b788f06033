//! Criterion benchmarks of the reflexgait core: `cargo bench -p reflexgait-bench` (benches/walk.rs).
