//! The time-stepper (`sim::step`) against an analytic solution. In flight every force on the body
//! but gravity and a push is internal (muscle torques, joint-limit torques), so whatever the
//! controller does, the whole body's centre of mass falls on a parabola, and a push on the trunk
//! changes the body's momentum by the push's impulse. This checks the step as a whole (the
//! generalized forces of muscles and limits summing to zero net force, the mass matrix, the
//! gravity and push terms, the update) with the controller, the muscles and the limits active.
//!
//! Semi-implicit Euler conserves momentum only to first order (its update v' = v + dt M(q)^-1 Q
//! is exact for the momentum at q, and q then moves), so the check is an error that is small and
//! falls in proportion to the step, not bitwise equality. Where the push acts does not move the
//! COM (only the trunk's turn); its size, direction and window do.

use reflexgait_core::mechanics::{masses, Kinematics};
use reflexgait_core::model::Model;
use reflexgait_core::{step, Data};

/// The whole body's centre of mass: position and velocity.
fn com(m: &Model, d: &Data) -> ([f64; 2], [f64; 2]) {
    let mut k = Kinematics::default();
    reflexgait_core::mechanics::kinematics(m, &d.q, &d.v, &mut k);
    let ms = masses(m);
    let total: f64 = ms.iter().sum();
    let (mut p, mut u) = ([0.0; 2], [0.0; 2]);
    for (c, mi) in k.com.iter().zip(ms) {
        let (pc, uc) = (c.pos(k.hip), c.vel(&d.v));
        for a in 0..2 {
            p[a] += mi * pc[a] / total;
            u[a] += mi * uc[a] / total;
        }
    }
    (p, u)
}

/// Flies the default walker, lifted 1.5 m off the ground, for `duration` at `dt`, pushed on the
/// trunk with `push` [N] from 0.1 s to 0.2 s. Returns the largest distance of the COM from the
/// analytic parabola [m], and the largest distances of its position [m] and velocity [m/s] from a
/// point mass stepped by the same scheme under the same external forces: the first is the
/// scheme's error at this step, the others what the body's internal forces and changing shape add.
fn fly(dt: f64, push: [f64; 2], duration: f64) -> (f64, f64, f64) {
    let m = reflexgait_core::load(None, "gh2010", None, &[]).unwrap().with_dt(dt).unwrap();
    let mut d = Data::new(&m);
    d.q[1] += 1.5;
    let total: f64 = masses(&m).iter().sum();
    let (p0, u0) = com(&m, &d);
    let g = m.gravity;
    let n = (duration / dt).round() as u64;
    let window = (0.1 / dt).round() as u64..(0.2 / dt).round() as u64;
    let (mut pp, mut up) = (p0, u0);
    let (mut parabola, mut pos, mut vel) = (0.0f64, 0.0f64, 0.0f64);
    let dist = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    for i in 0..n {
        let f = if window.contains(&i) { push } else { [0.0; 2] };
        d.f_ext_hat = f;
        step(&m, &mut d);
        for side in &d.contact {
            for pt in side {
                assert_eq!(pt.force, [0.0; 2], "a contact force in flight at {} s", d.time);
            }
        }
        up = [up[0] + dt * f[0] / total, up[1] + dt * (f[1] / total - g)];
        pp = [pp[0] + dt * up[0], pp[1] + dt * up[1]];
        let (p, u) = com(&m, &d);
        pos = pos.max(dist(p, pp));
        vel = vel.max(dist(u, up));
        // the analytic path: the push's constant acceleration within its window, coasting after it
        let t = (i + 1) as f64 * dt;
        let (tp, inside) = (window.start as f64 * dt, (t.min(window.end as f64 * dt) - window.start as f64 * dt).max(0.0));
        let pa = [0, 1].map(|a| {
            let acc = push[a] / total;
            p0[a] + u0[a] * t - if a == 1 { 0.5 * g * t * t } else { 0.0 } + acc * (0.5 * inside * inside + inside * (t - tp - inside))
        });
        parabola = parabola.max(dist(p, pa));
    }
    (parabola, pos, vel)
}

#[test]
fn in_flight_the_centre_of_mass_falls_on_a_parabola_and_takes_a_push_as_its_impulse() {
    let dt = 0.000125;
    for push in [[0.0, 0.0], [400.0, 0.0], [-300.0, 200.0]] {
        let (parabola, pos, vel) = fly(dt, push, 0.4);
        let (parabola4, pos4, vel4) = fly(dt / 4.0, push, 0.4);
        // the joints swing through tens of degrees in this flight (the controller acts with no
        // load on either leg). Against the parabola, the COM is off by the scheme's own error: for
        // a point mass, semi-implicit Euler falls g dt t / 2 below it (0.25 mm at 0.4 s; measured
        // 0.22-0.24 mm). Against a point mass stepped the same way, the body is 8-12 um and
        // 0.11 mm/s off (measured), where a push's impulse of 40 N s moves the body by 0.5 m/s.
        assert!(parabola < 3e-4 && pos < 3e-5 && vel < 3e-4,
                "push {:?} at dt: {:.2e} m off the parabola, {:.2e} m and {:.2e} m/s off the point mass", push, parabola, pos, vel);
        // and every part of it is first order: a quarter of the step, a quarter of the error (measured 0.25)
        for (e, e4) in [(parabola, parabola4), (pos, pos4), (vel, vel4)] {
            assert!(e4 < 0.3 * e, "push {:?}: {:.2e} at dt, {:.2e} at dt/4", push, e, e4);
        }
    }
}
