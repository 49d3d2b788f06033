//! The core's integration tests, one binary (one link, and one thread pool across them all);
//! `no_alloc` keeps its own binary for its counting global allocator.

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
mod walks;
