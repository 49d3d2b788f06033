//! The default fixed step is converged: gait measures at dt and dt/4 differ by less than 1 %.
//! The model's ground and joint-limit dampers are integrated implicitly (sim.rs), which is what
//! lets the step be 0.625 ms; at 5/6 ms and 1 ms the gait measures move by 2 % and 4 %.

use reflexgait_core::{load, rollout, RolloutOpts};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn default_step_is_converged_against_a_quarter_step() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let fine = m.with_dt(m.sim.dt / 4.0).unwrap();
    let opts = RolloutOpts { duration: 20.0, record: false, record_dt: 0.001, energy: false };
    let a = rollout(&m, &opts).summary;
    let b = rollout(&fine, &opts).summary;
    assert!(a.walked && b.walked, "both must walk: {:?} {:?}", a, b);
    for (name, x, y) in [
        ("mean_speed", a.mean_speed, b.mean_speed),
        ("step_length", a.step_length, b.step_length),
        ("stride_time", a.stride_time, b.stride_time),
    ] {
        assert!(rel(x, y) < 0.01, "{} differs by {:.3} %: {} vs {}", name, 100.0 * rel(x, y), x, y);
    }
}
