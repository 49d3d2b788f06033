//! Criterion benchmarks: one 10 s walk on one thread, and a batch of walks on all cores.
use criterion::{criterion_group, criterion_main, Criterion};
use reflexgait_core::{batch, load, rollout, RolloutOpts};

fn walk(c: &mut Criterion) {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let opts = RolloutOpts { duration: 10.0, record: false, record_dt: 0.001, energy: false, cancel: None };
    let mut g = c.benchmark_group("walk");
    g.sample_size(10);
    g.bench_function("walk_10s_single_thread", |b| b.iter(|| rollout(&m, &opts).summary));
    let models = vec![m.clone(); 8];
    g.bench_function("batch_8x10s_all_cores", |b| b.iter(|| batch::rollout_batch(&models, &opts, None)));
    g.finish();
}

criterion_group!(benches, walk);
criterion_main!(benches);
