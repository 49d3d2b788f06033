//! The shipped default walks; the paper's own gains are kept available and their outcome pinned.

use reflexgait_core::{load, rollout, RolloutOpts};

#[test]
fn default_parameters_walk_sixty_seconds() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let s = rollout(&m, &RolloutOpts { duration: 60.0, record: false, record_dt: 0.001, energy: false, cancel: None }).summary;
    assert!(s.walked, "{:?}", s);
    // the reference's band for a reproduction (gh2010.md D: 1.1-1.4 m/s); measured 1.17
    assert!(s.mean_speed > 1.1 && s.mean_speed < 1.4, "{:?}", s);
    // a human step: D's 0.65-0.75 m is people's at 1.3 m/s; at this speed Bovi's adults step
    // 0.663 +- 0.060 m, so the lower bound is their mean less one SD (measured 0.654 m); stance
    // 55-66 % of the cycle (measured 59.9 %; this summary's flag has no force threshold, the
    // analysis's 1 % of body weight gives 59.7, docs/validation.md)
    assert!(s.step_length > 0.60 && s.step_length < 0.75, "{:?}", s);
    assert!(s.stance_fraction > 0.55 && s.stance_fraction < 0.66, "{:?}", s);
    assert!(s.steps as f64 > 60.0, "{:?}", s);
}

#[test]
fn appendix_d_default_walks_sixty_seconds() {
    // opt-1.0, re-derived from the paper's values under the Appendix D rules (docs/validation.md);
    // Appendix D's `paper` falls at 1.6 s
    let m = load(None, "appendix_d", None, &[]).unwrap();
    let s = rollout(&m, &RolloutOpts::new(60.0)).summary;
    assert!(s.walked, "{:?}", s);
    // below D's 1.1-1.4 m/s (measured 1.04): appendix_d's default is far from human, and
    // docs/validation.md says why; the band guards what it reaches
    assert!(s.mean_speed > 0.95 && s.mean_speed < 1.4, "{:?}", s);
    let p = load(None, "appendix_d", Some("paper"), &[]).unwrap();
    assert!(!rollout(&p, &RolloutOpts::new(5.0)).summary.walked);
}

#[test]
fn paper_gains_walk_sixty_seconds_near_1_3_m_per_s() {
    // docs/paper-gains.md: Table I with k_bw in the HAT-weight units of Geyer's load sensor walks;
    // 1.345 m/s and 108.7 steps/min at a 1/64 ms step
    let m = load(None, "gh2010", Some("paper"), &[]).unwrap();
    let s = rollout(&m, &RolloutOpts { duration: 60.0, record: false, record_dt: 0.001, energy: false, cancel: None }).summary;
    assert!(s.walked, "{:?}", s);
    assert!((s.mean_speed - 1.3).abs() < 0.1, "{:?}", s);
    assert!(s.cadence > 101.0 && s.cadence < 119.0, "{:?}", s);
    assert!(s.stance_fraction > 0.55 && s.stance_fraction < 0.66, "{:?}", s);
}

#[test]
fn paper_literal_gains_fall_after_a_few_seconds() {
    // k_bw = 1.2 per body weight: the trunk drifts forward and the steps shorten until it falls
    let m = load(None, "gh2010", Some("paper-literal"), &[]).unwrap();
    let s = rollout(&m, &RolloutOpts { duration: 20.0, record: false, record_dt: 0.001, energy: false, cancel: None }).summary;
    assert!(!s.walked, "{:?}", s);
    assert!(s.sim_time > 1.5 && s.sim_time < 10.0, "{:?}", s);
}

#[test]
fn trajectory_memory_stays_bounded() {
    // a recorded 60 s run: channels x samples x 8 bytes must stay under 100 MB (96 channels x
    // 60001 samples x 8 bytes = 46 MB)
    let m = load(None, "gh2010", None, &[]).unwrap();
    let o = rollout(&m, &RolloutOpts { duration: 60.0, record: true, record_dt: 0.001, energy: false, cancel: None });
    let t = o.trajectory.unwrap();
    let bytes: usize = t.columns.iter().map(|c| c.capacity() * 8).sum();
    assert!(bytes < 100_000_000, "{} bytes", bytes);
    // a sample every whole number of steps nearest to record_dt (8 steps of 0.125 ms)
    let every = (0.001 / m.sim.dt).round();
    assert_eq!(t.columns[0].len(), (60.0 / (every * m.sim.dt)).round() as usize + 1);
}
