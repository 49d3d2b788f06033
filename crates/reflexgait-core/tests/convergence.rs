//! The default fixed step is converged, judged on fixed gains: for the paper's gains and for every
//! shipped walking set, mean speed, cadence and step length over 20 s after a 5 s transient are
//! within 1 % of a 1/64 ms reference (docs/integration.md has the full table).
//! Optimized sets alone would not show the step's error: an optimizer adapts a set to its step.

use reflexgait_core::sim::Status;
use reflexgait_core::{load, step, Data, Model};

const T0: f64 = 5.0;
const T1: f64 = 25.0;

/// (walked, speed, cadence, step length) over [T0, T1].
fn window(m: &Model) -> (bool, f64, f64, f64) {
    let mut d = Data::new(m);
    d.reserve_events(T1);
    let n0 = (T0 / m.sim.dt).round() as u64;
    let n1 = (T1 / m.sim.dt).round() as u64;
    let mut x0 = f64::NAN;
    while d.n_steps < n1 && d.status == Status::Running {
        step(m, &mut d);
        if d.n_steps == n0 {
            x0 = d.x_com();
        }
    }
    if d.status != Status::Running {
        return (false, 0.0, 0.0, 0.0);
    }
    let td: Vec<_> = d.events.iter().filter(|e| e.touchdown && e.t >= T0).collect();
    let cadence = (td.len() - 1) as f64 / (td[td.len() - 1].t - td[0].t) * 60.0;
    let step_length = td.iter().map(|e| e.x_ankle - e.x_ankle_other).sum::<f64>() / td.len() as f64;
    (true, (d.x_com() - x0) / (T1 - T0), cadence, step_length)
}

fn check(controller: &str, set: &str) {
    let m = load(None, controller, Some(set), &[]).unwrap();
    let fine = m.with_dt(1.0 / 64_000.0).unwrap();
    let (wa, va, ca, la) = window(&m);
    let (wb, vb, cb, lb) = window(&fine);
    assert!(wa && wb, "{}/{}: both must walk (default step {}, reference {})", controller, set, wa, wb);
    for (name, x, y) in [("speed", va, vb), ("cadence", ca, cb), ("step length", la, lb)] {
        let rel = (x - y).abs() / y.abs();
        assert!(rel < 0.01, "{}/{}: {} differs by {:.2} % from the 1/64 ms reference: {} vs {}", controller, set, name, 100.0 * rel, x, y);
    }
}

#[test]
fn paper_gains_converge_at_the_default_step() {
    check("gh2010", "paper");
}

#[test]
fn every_shipped_walking_set_converges_at_the_default_step() {
    for (c, s) in [("gh2010", "opt-1.3"), ("gh2010", "opt-0.9"), ("gh2010", "opt-1.7"), ("gh2010", "robust"), ("gh2010", "simulink2006"), ("appendix_d", "opt-1.0")] {
        check(c, s);
    }
}
