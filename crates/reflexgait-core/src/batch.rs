//! Parallel evaluation of many rollouts with rayon. Each task owns its `Data`; results come back
//! in input order and no task reads another's state, so they are bitwise independent of the
//! thread count.

use crate::error::Result;
use crate::model::Model;
use crate::sim::{rollout, RolloutOpts, Summary};
#[cfg(feature = "parallel")]
use rayon::prelude::*;

#[cfg(feature = "parallel")]
fn in_pool<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> T {
    match threads {
        Some(n) => match rayon::ThreadPoolBuilder::new().num_threads(n.max(1)).build() {
            Ok(pool) => pool.install(f),
            // threads the system will not give (its limits): the global pool gives the same results,
            // since no result depends on the thread count
            Err(_) => f(),
        },
        None => f(),
    }
}

// Without threads (WebAssembly) the same code runs in order: rayon's `par_iter` is all that differs.
#[cfg(not(feature = "parallel"))]
fn in_pool<T: Send>(_threads: Option<usize>, f: impl FnOnce() -> T + Send) -> T {
    f()
}
#[cfg(not(feature = "parallel"))]
trait SerialIter<'a, T: 'a> {
    fn par_iter(&'a self) -> std::slice::Iter<'a, T>;
}
#[cfg(not(feature = "parallel"))]
impl<'a, T: 'a> SerialIter<'a, T> for [T] {
    fn par_iter(&'a self) -> std::slice::Iter<'a, T> {
        self.iter()
    }
}

/// A rollout that cannot take the caller down: a panic inside is reported as a diverged run.
fn guarded(m: &Model, opts: &RolloutOpts) -> Summary {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| rollout(m, opts).summary)) {
        Ok(s) => s,
        Err(_) => Summary { fall_reason: Some("diverged".into()), ..Summary::default() },
    }
}

/// Run every model for the same options, on a pool of `threads` threads (None = all cores).
pub fn rollout_batch(models: &[Model], opts: &RolloutOpts, threads: Option<usize>) -> Vec<Summary> {
    in_pool(threads, || models.par_iter().map(|m| guarded(m, opts)).collect())
}

/// Evaluate candidates given as values for `names` (controller parameters or `init.*` values),
/// one row per candidate, on top of `base`.
pub fn evaluate(base: &Model, names: &[String], rows: &[Vec<f64>], opts: &RolloutOpts, threads: Option<usize>) -> Result<Vec<Summary>> {
    let mut models = Vec::with_capacity(rows.len());
    for (i, row) in rows.iter().enumerate() {
        let mut m = base.clone();
        for (n, v) in names.iter().zip(row) {
            m.set_value(&format!("<candidate {}>", i), n, *v)?;
        }
        models.push(m);
    }
    Ok(rollout_batch(&models, opts, threads))
}

/// Evaluate every candidate on every scenario: result[candidate][scenario]. The candidate x
/// scenario pairs run as one parallel batch.
pub fn evaluate_scenarios(
    base: &Model,
    names: &[String],
    rows: &[Vec<f64>],
    scenarios: &[crate::scenario::Scenario],
    opts: &RolloutOpts,
    threads: Option<usize>,
) -> Result<Vec<Vec<Summary>>> {
    let mut tasks = Vec::with_capacity(rows.len() * scenarios.len());
    for (i, row) in rows.iter().enumerate() {
        let mut m = base.clone();
        for (n, v) in names.iter().zip(row) {
            m.set_value(&format!("<candidate {}>", i), n, *v)?;
        }
        for sc in scenarios {
            tasks.push(sc.apply(&m)?);
        }
    }
    if scenarios.is_empty() {
        // one empty list per row (chunks of an empty batch would give no rows at all)
        return Ok(vec![Vec::new(); rows.len()]);
    }
    let flat = rollout_batch(&tasks, opts, threads);
    Ok(flat.chunks(scenarios.len()).map(<[Summary]>::to_vec).collect())
}
