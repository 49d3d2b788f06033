//! Parallel evaluation of many rollouts with rayon. Each task owns its `Data`; results come back
//! in input order, so they are bitwise independent of the thread count.

use crate::model::Model;
use crate::sim::{rollout, RolloutOpts, Summary};
use rayon::prelude::*;

/// Run every model for the same options, on a pool of `threads` threads (None = all cores).
pub fn rollout_batch(models: &[Model], opts: &RolloutOpts, threads: Option<usize>) -> Vec<Summary> {
    let run = || models.par_iter().map(|m| rollout(m, opts).summary).collect::<Vec<_>>();
    match threads {
        Some(n) => rayon::ThreadPoolBuilder::new().num_threads(n.max(1)).build().expect("thread pool").install(run),
        None => run(),
    }
}
