//! The metabolic energy integral sampled every `sample_interval` (1 ms) holds its value: within
//! 0.1 % of sampling every step (docs/energy.md has the table; measured 0.010 % at most).

use reflexgait_core::{load, rollout, RolloutOpts};

#[test]
fn sampled_energy_integral_matches_every_step() {
    for (c, s) in [("gh2010", "paper"), ("gh2010", "opt-1.3"), ("appendix_d", "opt-1.0")] {
        let m = load(None, c, Some(s), &[]).unwrap();
        assert!((m.energy.sample_interval - 0.001).abs() < 1e-12, "the shipped interval is 1 ms");
        let mut every = m.clone();
        every.energy.sample_interval = 0.0;
        let opts = RolloutOpts { duration: 10.0, energy: true, ..Default::default() };
        let (a, b) = (rollout(&m, &opts).summary, rollout(&every, &opts).summary);
        assert!(a.walked && b.walked, "{}/{}", c, s);
        // the gait is untouched: energy is an output, not a state
        assert_eq!(a.distance.to_bits(), b.distance.to_bits(), "{}/{}", c, s);
        let rel = (a.metabolic_energy - b.metabolic_energy) / b.metabolic_energy;
        assert!(rel.abs() < 1e-3, "{}/{}: sampled {} J against {} J ({:+.4} %)", c, s, a.metabolic_energy, b.metabolic_energy, 100.0 * rel);
    }
}
