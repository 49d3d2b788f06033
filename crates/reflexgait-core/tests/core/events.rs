//! One definition of gait events and one of the cost of transport: the simulator's events are the
//! ones `events::detect` finds in the force the walk stepped on, and the summary's cost of
//! transport is `energy::cost_of_transport`'s, bit for bit.

use reflexgait_core::events::{detect, Rule};
use reflexgait_core::sim::{step, Data, Status, EVENT_DEBOUNCE, EVENT_THRESHOLD};
use reflexgait_core::{energy, load, rollout, RolloutOpts};

#[test]
fn a_walks_events_are_the_ones_detect_finds_in_its_force() {
    // simulink2006 and appendix_d's opt-1.0 have stance-flag chatter: short contacts to debounce
    for (controller, params) in [("gh2010", None), ("gh2010", Some("simulink2006")), ("appendix_d", None)] {
        let m = load(None, controller, params, &[]).unwrap();
        let mut d = Data::new(&m);
        let n = (10.0 / m.sim.dt).round() as usize;
        d.reserve_events(10.0);
        let (mut time, mut force) = (Vec::with_capacity(n), [Vec::with_capacity(n), Vec::with_capacity(n)]);
        while time.len() < n && d.status == Status::Running {
            // what the step reads: the force each leg's contact points applied over the step before
            time.push(d.time);
            for (side, f) in force.iter_mut().enumerate() {
                f.push(d.contact[side][0].force[1] + d.contact[side][1].force[1]);
            }
            step(&m, &mut d);
        }
        assert_eq!(d.status, Status::Running, "{} {:?}", controller, params);
        for (side, f) in force.iter().enumerate() {
            let (_, changes) = detect(&time, f, Rule { threshold: EVENT_THRESHOLD * m.body_weight(), debounce: EVENT_DEBOUNCE });
            let walked: Vec<(u64, bool)> = d.events.iter().filter(|e| e.side == side).map(|e| (e.t.to_bits(), e.touchdown)).collect();
            let found: Vec<(u64, bool)> = changes.iter().map(|c| (time[c.index].to_bits(), c.touchdown)).collect();
            assert!(walked.len() > 10, "{} {:?}: {} events", controller, params, walked.len());
            assert_eq!(walked, found, "{} {:?} side {}", controller, params, side);
        }
    }
}

#[test]
fn the_summarys_cost_of_transport_is_the_one_formula() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let s = rollout(&m, &RolloutOpts { duration: 5.0, energy: true, ..Default::default() }).summary;
    let cot = energy::cost_of_transport(s.metabolic_energy, m.energy.basal_rate, m.total_mass(), m.gravity, s.sim_time, s.distance);
    assert!(cot > 0.1 && cot < 1.0, "{}", cot);
    assert_eq!(cot.to_bits(), s.cost_of_transport.to_bits());
}
