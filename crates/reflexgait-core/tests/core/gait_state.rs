//! Contact and gait state over whole walks, counted at every step (not at the recorded samples):
//! - a penetrating point whose implicit force is compressive is never dropped, and every step's
//!   active set settles;
//! - the stance flag does not chatter: no stance or swing phase is shorter than 20 ms;
//! - the feet roll heel to toe: the heel lands first and the ball leaves last;
//! - the first step senses the stance foot's load (no dropped flag at t = stance_delay).

use reflexgait_core::mechanics::{self, Kinematics};
use reflexgait_core::sim::Status;
use reflexgait_core::{load, step, Data, Model};

// every shipped set that walks (crate::walking_sets); `simulink2006`'s heels bounce off the ground
// for 6-8 ms at a few heel strikes, which the stance flag's debounce ([gait] stance_debounce) keeps
// in stance

#[derive(Default, Debug)]
struct Counts {
    dropped_compressive: usize,
    short_phases: usize,
    phases: usize,
    touchdowns: usize,
    heel_first: usize,
    liftoffs: usize,
    ball_last: usize,
}

fn walk(m: &Model, duration: f64) -> (Counts, Data) {
    let mut d = Data::new(m);
    d.reserve_events(duration);
    let n = (duration / m.sim.dt).round() as u64;
    let c = &m.contact;
    let mut k = Kinematics::default();
    let mut out = Counts::default();
    let mut phase_start = [0.0f64; 2];
    let mut stance = [d.ctrl.gait[0].stance, d.ctrl.gait[1].stance];
    let mut loaded = [[false; 2]; 2];
    for s in 0..2 {
        for p in 0..2 {
            loaded[s][p] = d.contact[s][p].force[1] > 0.0;
        }
    }
    while d.n_steps < n && d.status == Status::Running {
        mechanics::kinematics(m, &d.q, &d.v, &mut k);
        let mut pen = [[0.0f64; 2]; 2];
        for s in 0..2 {
            for p in 0..2 {
                let pos = k.contact[s][p].pos(k.hip);
                pen[s][p] = m.terrain.height(pos[0]) - pos[1];
            }
        }
        step(m, &mut d);
        for s in 0..2 {
            for p in 0..2 {
                if pen[s][p] > 0.0 && d.contact[s][p].force[1] == 0.0 {
                    // the law at the step's end velocity (flat ground): F_y = k delta (1 - y'/v_max)
                    let vy = k.contact[s][p].vel(&d.v)[1];
                    if 1.0 - vy / c.max_relax_speed_y > 1e-9 {
                        out.dropped_compressive += 1;
                    }
                }
            }
            let st = d.ctrl.gait[s].stance;
            if st != stance[s] {
                // the first phase starts with the run, not with a change
                if phase_start[s] > 0.0 {
                    out.phases += 1;
                    if d.time - phase_start[s] < 0.02 {
                        out.short_phases += 1;
                    }
                }
                phase_start[s] = d.time;
                stance[s] = st;
            }
            let now = [d.contact[s][0].force[1] > 0.0, d.contact[s][1].force[1] > 0.0];
            let was = loaded[s];
            if !was[0] && !was[1] && (now[0] || now[1]) {
                out.touchdowns += 1;
                if now[0] && !now[1] {
                    out.heel_first += 1;
                }
            }
            if (was[0] || was[1]) && !now[0] && !now[1] {
                out.liftoffs += 1;
                if was[1] && !was[0] {
                    out.ball_last += 1;
                }
            }
            loaded[s] = now;
        }
    }
    (out, d)
}

#[test]
fn no_dropped_compressive_point_and_no_stance_chatter_in_any_shipped_set() {
    for (c, set) in crate::walking_sets() {
        let (c, set) = (c.as_str(), set.as_str());
        let m = load(None, c, Some(set), &[]).unwrap();
        let (n, d) = walk(&m, 20.0);
        assert_eq!(d.status, Status::Running, "{}/{} must walk 20 s", c, set);
        assert_eq!(n.dropped_compressive, 0, "{}/{}: penetrating points dropped while compressive: {:?}", c, set, n);
        assert_eq!(n.short_phases, 0, "{}/{}: stance or swing phases shorter than 20 ms: {:?}", c, set, n);
        // every step's active set of contact points and limits settles: none takes the fallback
        assert_eq!(d.unsettled_steps, 0, "{}/{}: steps whose active set did not settle", c, set);
        assert!(n.phases > 50, "{}/{}: too few phases to judge: {:?}", c, set, n);
        // the summary's own count agrees with this one
        let sm = reflexgait_core::rollout(&m, &reflexgait_core::RolloutOpts::new(20.0)).summary;
        assert_eq!(sm.short_phases, n.short_phases, "{}/{}", c, set);
        // appendix_d's opt-1.0 lands flat-footed at 3 of its 42 touchdowns in 20 s and lifts the
        // whole foot at 11 (docs/paper-gains.md); a gh2010 set leaves from the ball but at a step or two
        let (heel_first, ball_last) = if c == "appendix_d" { (0.9, 0.7) } else { (1.0, 0.9) };
        assert!(sm.heel_strike_fraction >= heel_first, "{}/{}: heel strikes {} {:?}", c, set, sm.heel_strike_fraction, n);
        assert!(sm.ball_off_fraction >= ball_last, "{}/{}: ball lift-offs {} {:?}", c, set, sm.ball_off_fraction, n);
    }
}

#[test]
fn feet_roll_heel_to_toe() {
    for (c, set) in [("gh2010", "paper"), ("gh2010", "opt-1.3")] {
        let m = load(None, c, Some(set), &[]).unwrap();
        let (n, _) = walk(&m, 20.0);
        assert!(n.touchdowns > 30, "{:?}", n);
        // every landing on the heel and every lift-off from the ball, bar the first steps
        assert!(n.heel_first + 2 >= n.touchdowns, "{}/{}: heel strikes {} of {} landings", c, set, n.heel_first, n.touchdowns);
        assert!(n.ball_last + 2 >= n.liftoffs, "{}/{}: ball lift-offs {} of {}", c, set, n.ball_last, n.liftoffs);
    }
}

#[test]
fn first_steps_sense_the_stance_foot() {
    // the stance foot starts loaded by its springs, so the flag holds through the first stance
    let m = load(None, "gh2010", Some("paper"), &[]).unwrap();
    let mut d = Data::new(&m);
    assert!(d.contact[0][0].force[1] > 0.0 && d.contact[0][1].force[1] > 0.0, "start forces {:?}", d.contact[0]);
    let total: f64 = d.contact[0].iter().map(|p| p.force[1]).sum();
    assert!((total - m.body_weight()).abs() < 1e-6 * m.body_weight(), "start load {} vs BW {}", total, m.body_weight());
    assert!(d.ctrl.gait[0].stance);
    for _ in 0..(0.1 / m.sim.dt) as usize {
        step(&m, &mut d);
        assert!(d.ctrl.gait[0].stance, "stance flag dropped at t = {}", d.time);
    }
}
