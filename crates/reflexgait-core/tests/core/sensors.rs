//! The sensor stage (reference C.1) against the state it reads: at every step of a walk, the
//! newest row of the controller's ring holds what the reference defines from the step's starting
//! state, computed here from that state by the reference's own formulas (A.2 angles from the
//! segment angles, loads from the contact forces of the step before, in body weights).

use reflexgait_core::controller::sensor;
use reflexgait_core::{load, step, Data};
use std::f64::consts::PI;

#[test]
fn every_step_senses_the_state_it_starts_from() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let bw = 80.0 * 9.81;
    let g = &m.controller.spec.gait;
    let mut d = Data::new(&m);
    let mut on = d.foot_on;
    let mut seen_stance = [0usize; 2];
    for i in 0..24_000 {
        let (q, v, l_ce) = (d.q, d.v, d.l_ce);
        // the load the step senses is the force its contact points carried over the step before
        let fy = [0, 1].map(|s| d.contact[s][0].force[1] + d.contact[s][1].force[1]);
        step(&m, &mut d);
        let row = d.ctrl.newest();
        for side in 0..2 {
            let o = side * sensor::PER_LEG;
            // q = [x, y, psi_hat, psi_thigh_l, psi_shank_l, psi_foot_l, the right leg's three]
            let (t, sh) = (3 + 3 * side, 4 + 3 * side);
            // A.2: phi_k = pi - psi_t + psi_s
            let knee = PI - q[t] + q[sh];
            assert!((row[o + sensor::KNEE_ANGLE] - knee).abs() < 1e-12, "step {} side {}: knee {} against {}", i, side, row[o + sensor::KNEE_ANGLE], knee);
            assert!((row[o + sensor::KNEE_VEL] - (v[sh] - v[t])).abs() < 1e-12, "step {}: knee rate", i);
            assert!((row[o + sensor::LOAD] - fy[side] / bw).abs() < 1e-12, "step {} side {}: load {} against {}", i, side, row[o + sensor::LOAD], fy[side] / bw);
            // the flag with its hysteresis: on above stance_on, off at stance_off or below
            on[side] = if on[side] { fy[side] / bw > g.stance_off } else { fy[side] / bw > g.stance_on };
            assert_eq!(row[o + sensor::CONTACT], if on[side] { 1.0 } else { 0.0 }, "step {} side {}", i, side);
            seen_stance[side] += on[side] as usize;
            for mi in 0..7 {
                // the force is the step's own muscle stage's, from the same state; the length the
                // fiber's at the step's start, per its optimal length
                assert_eq!(row[o + sensor::force(mi)], d.f_norm[side][mi], "step {}: force of muscle {}", i, mi);
                let want = l_ce[side][mi] / m.muscles[mi].l_opt;
                assert!((row[o + sensor::length(mi)] - want).abs() < 1e-14 * want, "step {}: length of muscle {}", i, mi);
            }
        }
        // the trunk's lean is forward positive: theta = -psi_hat
        assert!((row[sensor::THETA] + q[2]).abs() < 1e-15 && (row[sensor::THETA_DOT] + v[2]).abs() < 1e-15, "step {}: trunk", i);
    }
    // the walk had both legs in stance and in swing over these 3 s
    assert!(seen_stance.iter().all(|&n| n > 4000 && n < 20_000), "{:?}", seen_stance);
}
