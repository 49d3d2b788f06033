//! The shipped default walks; the paper's own gains are kept available and their outcome pinned.

use reflexgait_core::{load, rollout, RolloutOpts};

#[test]
fn default_parameters_walk_sixty_seconds() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let s = rollout(&m, &RolloutOpts { duration: 60.0, record: false, record_dt: 0.001, energy: false }).summary;
    assert!(s.walked, "{:?}", s);
    assert!(s.mean_speed > 0.9 && s.mean_speed < 1.5, "{:?}", s);
    // a human-like step: 0.5-0.9 m, 40-60 % ... of the cycle in stance plus double support
    assert!(s.step_length > 0.5 && s.step_length < 0.9, "{:?}", s);
    assert!(s.stance_fraction > 0.5 && s.stance_fraction < 0.7, "{:?}", s);
    assert!(s.steps as f64 > 60.0, "{:?}", s);
}

#[test]
fn paper_gains_fall_early_as_documented() {
    // docs/paper-gains.md: with Table I gains the stance ankle collapses in the first stride
    let m = load(None, "gh2010", Some("paper"), &[]).unwrap();
    let s = rollout(&m, &RolloutOpts { duration: 5.0, record: false, record_dt: 0.001, energy: false }).summary;
    assert!(!s.walked, "{:?}", s);
    assert!(s.sim_time < 2.0, "{:?}", s);
}

#[test]
fn trajectory_memory_stays_bounded() {
    // a recorded 60 s run: channels x samples x 8 bytes must stay well under 200 MB
    let m = load(None, "gh2010", None, &[]).unwrap();
    let o = rollout(&m, &RolloutOpts { duration: 60.0, record: true, record_dt: 0.001, energy: false });
    let t = o.trajectory.unwrap();
    let bytes: usize = t.columns.iter().map(|c| c.capacity() * 8).sum();
    assert!(bytes < 100_000_000, "{} bytes", bytes);
    // a sample every whole number of steps nearest to record_dt: 2 steps of 0.625 ms
    let every = (0.001 / m.sim.dt).round();
    assert_eq!(t.columns[0].len(), (60.0 / (every * m.sim.dt)).round() as usize + 1);
}
