//! The core's integration tests, one binary (one link, and one thread pool across them all);
//! `no_alloc` keeps its own binary for its counting global allocator.

// the tests index per-side and per-muscle arrays by one loop variable, as the core does
#![allow(clippy::needless_range_loop)]

mod config_errors;
mod contact;
mod controller_rules;
mod convergence;
mod determinism;
mod diverged;
mod energy_rate;
mod events;
mod flight;
mod gait_state;
mod muscle_curves;
mod reference_tables;
mod resolved;
mod rigid_body;
mod scenarios;
mod sensors;
mod walks;

/// Every shipped parameter set that walks, by controller: all but the two kept to reproduce a
/// reading that falls (gh2010's `paper-literal`, appendix_d's `paper`; docs/paper-gains.md), so
/// that a set added to the library is checked without a list here to extend.
pub fn walking_sets() -> Vec<(String, String)> {
    let falls = [("gh2010", "paper-literal"), ("appendix_d", "paper")];
    let mut out = Vec::new();
    for c in reflexgait_core::builtin::controllers() {
        for s in reflexgait_core::builtin::params(&c) {
            if !falls.iter().any(|&(fc, fs)| fc == c && fs == s) {
                out.push((c.clone(), s));
            }
        }
    }
    out
}
