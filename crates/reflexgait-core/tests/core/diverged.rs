//! A non-finite state ends the run as diverged: no panic, a summary with the reason.

use reflexgait_core::sim::Status;
use reflexgait_core::{load, step, Data};

#[test]
fn nan_state_is_reported_as_diverged() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let mut d = Data::new(&m);
    for _ in 0..10 {
        step(&m, &mut d);
    }
    d.v[4] = f64::NAN;
    step(&m, &mut d);
    assert_eq!(d.status, Status::Diverged);
    assert_eq!(d.status.reason(), Some("diverged"));
    let s = reflexgait_core::sim::summarize(&m, &d, 1.0, &Default::default(), false);
    assert!(!s.walked);
    assert_eq!(s.fall_reason.as_deref(), Some("diverged"));
}

#[test]
fn batch_survives_a_diverging_candidate() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let mut bad = m.clone();
    bad.init.forward_speed = f64::NAN; // a state that is non-finite from the first step
    let out = reflexgait_core::batch::rollout_batch(&[m.clone(), bad, m], &reflexgait_core::RolloutOpts::new(2.0), Some(2));
    assert_eq!(out.len(), 3);
    assert!(out[0].walked && out[2].walked);
    assert_eq!(format!("{:?}", out[0]), format!("{:?}", out[2]));
    assert!(!out[1].walked);
    assert_eq!(out[1].fall_reason.as_deref(), Some("diverged"));
}
