//! The default fixed step is converged, judged on fixed gains: for the paper's gains and for every
//! shipped walking set, mean speed, cadence and step length over 20 s after a 5 s transient are
//! within 1 % of a 1/64 ms reference (docs/integration.md has the full table).
//! Optimized sets alone would not show the step's error: an optimizer adapts a set to its step.

use reflexgait_core::load;
use reflexgait_core::stepcheck::{self, TOLERANCE};

fn check(controller: &str, set: &str) {
    let m = load(None, controller, Some(set), &[]).unwrap();
    let c = stepcheck::check(&m).unwrap();
    let rel = c.relative().unwrap_or_else(|| panic!("{}/{}: both must walk (default step {:?}, reference {:?})", controller, set, c.at_dt, c.reference));
    let (a, b) = (c.at_dt.unwrap(), c.reference.unwrap());
    for (k, name) in ["speed", "cadence", "step length"].iter().enumerate() {
        assert!(rel[k].abs() < TOLERANCE, "{}/{}: {} differs by {:.2} % from the 1/64 ms reference: {} vs {}", controller, set, name, 100.0 * rel[k], a[k], b[k]);
    }
    assert!(c.converged());
}

#[test]
fn paper_gains_converge_at_the_default_step() {
    check("gh2010", "paper");
}

#[test]
fn every_shipped_walking_set_converges_at_the_default_step() {
    let sets = crate::walking_sets();
    assert!(sets.len() >= 9, "{:?}", sets);
    for (c, s) in sets.iter().filter(|(c, s)| !(c == "gh2010" && s == "paper")) {
        check(c, s);
    }
}

/// Fiber sub-steps refine the fiber-length ODE without changing what it converges to: at a fine
/// step, four sub-steps walk as one does (within 0.05 %; measured 0.004 / 0.011 / 0.008 %). When
/// the sub-steps held the MTU length at its start-of-step value they converged elsewhere: 0.12 %
/// off in speed over this window, and 0.3 / 0.7 / 0.5 % over 5-25 s, at 1/64 ms.
#[test]
fn fiber_substeps_are_consistent() {
    let one = load(None, "gh2010", Some("paper"), &[]).unwrap().with_dt(stepcheck::REFERENCE_DT).unwrap();
    let mut four = one.clone();
    four.sim.fiber_substeps = 4;
    let (a, b) = (stepcheck::gait_window(&one, (2.0, 8.0)).unwrap(), stepcheck::gait_window(&four, (2.0, 8.0)).unwrap());
    for k in 0..3 {
        assert!(((b[k] - a[k]) / a[k]).abs() < 5e-4, "measure {}: {} with four fiber sub-steps against {} with one", k, b[k], a[k]);
    }
}
