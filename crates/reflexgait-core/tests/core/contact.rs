//! Ground contact (reference gh2010.md A.4) through `sim::step`.
//!
//! To see the contact law alone, the bodies here are made passive and rigid by editing the loaded
//! `Model` (its fields are public): every muscle gets F_max = 1e-6 N (forces of micronewtons), and
//! every joint limit is set to a two-sided limit at the wanted angle (lower = upper) with a stiff
//! spring, so each joint is held by the A.3 spring-damper law at that angle. Editing the model
//! files could not express lower = upper (the loader rightly demands lower < upper), and a narrow
//! band would leave the joints free inside it.

use reflexgait_core::mechanics::{self, Kinematics};
use reflexgait_core::model::Model;
use reflexgait_core::{step, Data};
use std::f64::consts::{FRAC_PI_2, PI};

fn paper() -> Model {
    reflexgait_core::load(None, "gh2010", Some("paper"), &[]).unwrap()
}

/// Muscles negligible, start at rest, no fall detection.
fn passive(m: &mut Model) {
    for mp in m.muscles.iter_mut() {
        mp.f_max = 1e-6;
    }
    m.init.forward_speed = 0.0;
    m.sim.hip_height_min = 0.0;
    m.sim.trunk_pitch_max = PI;
}

/// Both legs held at `angles` [ankle, knee, hip] and started there.
fn rigid(m: &mut Model, angles: [f64; 3]) {
    m.init.angles = [angles; 2];
    m.limits.bounds = angles.map(|a| (Some(a), Some(a)));
    m.limits.stiffness = 1e4; // Nm/rad: deflections of a few mrad; stable at the default step
}

fn kin(m: &Model, d: &Data) -> Kinematics {
    let mut k = Kinematics::default();
    mechanics::kinematics(m, &d.q, &d.v, &mut k);
    k
}

/// Whole-body COM x minus the x of the middle of the (flat) left foot at the start.
fn com_ahead_of_foot_middle(m: &Model) -> f64 {
    let d = Data::new(m);
    let ms = mechanics::masses(m);
    let x: f64 = (0..7).map(|b| ms[b] * d.kin.com[b].pos(d.kin.hip)[0]).sum::<f64>() / m.total_mass();
    let ankle = d.kin.ankle[0].pos(d.kin.hip)[0];
    x - (ankle + m.foot.ankle_from_ball - 0.5 * m.foot.length)
}

const POINTS: [(usize, usize); 4] = [(0, 0), (0, 1), (1, 0), (1, 1)];

/// The paper body, passive and rigid, standing straight on flat feet with both legs side by side,
/// leaned forward about the ankles by `beta` [rad] until its COM is above the middle of the feet
/// (the four points then share its weight), and dropped from 5 mm above the ground (-1 x the
/// two-point static sinking).
fn standing_body() -> (Model, f64) {
    let mut m = paper();
    passive(&mut m);
    let mut beta = 0.0; // Newton on the COM offset
    for _ in 0..4 {
        rigid(&mut m, [FRAC_PI_2 - beta, PI, PI]);
        let e0 = com_ahead_of_foot_middle(&m);
        rigid(&mut m, [FRAC_PI_2 - beta - 1e-4, PI, PI]);
        let e1 = com_ahead_of_foot_middle(&m);
        beta -= e0 / ((e1 - e0) / 1e-4);
    }
    rigid(&mut m, [FRAC_PI_2 - beta, PI, PI]);
    m.init.stance_penetration_fraction = -1.0;
    (m, beta)
}

#[test]
fn dropped_body_settles_at_static_penetration() {
    // The paper body, standing straight on flat feet with both legs side by side, leaned forward
    // about the ankles until its COM is above the middle of the feet. The heel and ball springs
    // are alike, so the four points then share the weight equally and the penetration is the same
    // everywhere: BW / (4 k_y). (Upright, the COM would sit 4 cm in front of the heels but 16 cm
    // behind the balls: the drop's equal initial penetrations would give the body a backward spin
    // and, with the stiff joints, it tips over its heels -- a true result, but not this test.)
    let (m, beta) = standing_body();
    assert!(com_ahead_of_foot_middle(&m).abs() < 1e-9);
    assert!(beta > 0.04 && beta < 0.07, "lean {}", beta);
    let mut d = Data::new(&m);
    let k0 = kin(&m, &d);
    for (s, p) in POINTS {
        let y = k0.contact[s][p].pos(k0.hip)[1];
        assert!((y - 0.005).abs() < 1e-4, "point {} {} starts at {}", s, p, y);
    }
    let bw = m.body_weight();
    let target = bw / (4.0 * m.contact.stiffness_y);
    let n = (2.0 / m.sim.dt).round() as usize;
    let (mut pen_sum, mut fy_sum, mut count) = (0.0, 0.0, 0);
    for i in 0..n {
        step(&m, &mut d);
        assert_eq!(d.status, reflexgait_core::sim::Status::Running);
        if i >= n / 2 {
            // average over the second second (the rigid body still rocks gently)
            let k = kin(&m, &d);
            pen_sum += POINTS.iter().map(|&(s, p)| -k.contact[s][p].pos(k.hip)[1]).sum::<f64>() / 4.0;
            fy_sum += POINTS.iter().map(|&(s, p)| d.contact[s][p].force[1]).sum::<f64>();
            count += 1;
        }
    }
    let pen = pen_sum / count as f64;
    let fy = fy_sum / count as f64;
    // measured 0.05 % off
    assert!((pen - target).abs() < 0.01 * target, "mean penetration {} vs BW/(4 k_y) = {}", pen, target);
    assert!((fy - bw).abs() < 0.01 * bw, "vertical GRF {} vs BW {}", fy, bw);
    // at the end: every point in contact and near the same depth, the body nearly at rest
    let k = kin(&m, &d);
    let fy_now: f64 = POINTS.iter().map(|&(s, p)| d.contact[s][p].force[1]).sum();
    assert!((fy_now - bw).abs() < 0.01 * bw, "vertical GRF now {}", fy_now);
    for (s, p) in POINTS {
        let pen = -k.contact[s][p].pos(k.hip)[1];
        // heel and ball carry unequal shares, the COM lying off the middle of the feet: measured
        // -4.2 % and +4.2 % from the mean
        assert!((pen - target).abs() < 0.1 * target, "point {} {} at {}", s, p, pen);
        assert!(d.contact[s][p].force[1] > 0.0);
    }
    assert!(d.v.iter().all(|v| v.abs() < 0.02), "still moving: {:?}", d.v);
    assert!((d.q[2] + beta).abs() < 0.01, "trunk turned from {} to {}", -beta, d.q[2]);
}

#[test]
fn balls_that_stand_within_their_sinking_of_a_step_downs_edge_stay_on_the_tread() {
    // The standing body's balls 1.5 mm behind the edge of a 5 cm step down. Each point sinks BW /
    // (4 k_y) = 2.5 mm, more than its distance from the edge, so the face becomes nearer
    // horizontally than the tread above. Taken as on the face, the balls lost their vertical
    // support and the body pitched forward off the edge; a point that the tread held stays on it.
    let (mut m, _) = standing_body();
    let d0 = Data::new(&m);
    let ball_x = d0.kin.contact[0][1].pos(d0.kin.hip)[0];
    assert_eq!(ball_x, d0.kin.contact[1][1].pos(d0.kin.hip)[0]);
    let edge = ball_x + 0.0015;
    m.terrain = reflexgait_core::terrain::Terrain::from_points("t", "points", &[(-10.0, 0.0), (edge, 0.0), (edge + 0.001, -0.05), (10.0, -0.05)]).unwrap();
    let (bw, c) = (m.body_weight(), m.contact.clone());
    let target = bw / (4.0 * c.stiffness_y);
    let mut d = Data::new(&m);
    let mut within = 0;
    for _ in 0..(2.0 / m.sim.dt).round() as usize {
        let was = d.contact;
        step(&m, &mut d);
        assert_eq!(d.status, reflexgait_core::sim::Status::Running);
        for side in 0..2 {
            let ch = &d.kin.contact[side][1];
            let pos = ch.pos(d.kin.hip);
            let cp = &d.contact[side][1];
            if was[side][1].force[1] > 0.0 && edge - pos[0] < -pos[1] {
                within += 1;
                let fy = c.stiffness_y * -pos[1] * (1.0 - ch.vel(&d.v)[1] / c.max_relax_speed_y);
                assert!(!cp.face && (cp.force[1] - fy).abs() <= 1e-9 * fy.abs().max(1.0), "t {}: ball {:.2} mm deep: F {:?}, face {}, the tread's law {}", d.time, -1e3 * pos[1], cp.force, cp.face, fy);
            }
        }
    }
    assert!(within > 1000, "{} ball-steps within their depth of the edge", within);
    // it stands: each ball at the static sinking, carrying its share, the body at rest (measured
    // +4.2 % deep and +4.9 % of a quarter BW: the COM lies off the feet's middle, as on flat ground)
    for side in 0..2 {
        let pen = -d.kin.contact[side][1].pos(d.kin.hip)[1];
        assert!((pen - target).abs() < 0.1 * target && (d.contact[side][1].force[1] - 0.25 * bw).abs() < 0.1 * 0.25 * bw, "ball {} mm deep, {} N", 1e3 * pen, d.contact[side][1].force[1]);
    }
    assert!(d.v.iter().all(|v| v.abs() < 0.02), "still moving: {:?}", d.v);
}

/// A squat block: the paper's masses on legs of 2 cm with the HAT COM at the hip, both feet side by
/// side with the ankle over the middle of the foot. A horizontal push at the HAT COM then hardly
/// loads heels and balls unequally, and the block slides before it can tip (with the paper's
/// proportions the body tips over long before its feet slide, so it cannot test friction).
fn block() -> Model {
    let mut m = paper();
    passive(&mut m);
    m.thigh.length = 0.02;
    m.thigh.com = 0.01;
    m.shank.length = 0.02;
    m.shank.com = 0.01;
    m.hat.com = 0.0;
    m.foot.ankle_from_ball = 0.5 * m.foot.length;
    m.foot.com_from_ball = 0.5 * m.foot.length;
    rigid(&mut m, [FRAC_PI_2, PI, PI]);
    m.init.stance_penetration_fraction = 0.5; // the four-point static sinking
    m
}

#[test]
fn stick_slip_cycle() {
    let m = block();
    let c = m.contact.clone();
    let bw = m.body_weight();
    let dt = m.sim.dt;
    let mut d = Data::new(&m);
    let secs = |t: f64| (t / dt).round() as usize;
    let fsum = |d: &Data, i: usize| POINTS.iter().map(|&(s, p)| d.contact[s][p].force[i]).sum::<f64>();

    // settle: every point sticks
    for _ in 0..secs(0.5) {
        step(&m, &mut d);
    }
    for (s, p) in POINTS {
        assert!(!d.contact[s][p].sliding, "point {} {} should stick after settling", s, p);
    }
    assert!((fsum(&d, 1) - bw).abs() < 0.01 * bw);
    let x0: Vec<f64> = POINTS.iter().map(|&(s, p)| d.contact[s][p].x0).collect();

    // 1. a push below mu_stick F_y (ramped in 0.2 s, then held): the points stay stuck at their
    // anchors and give way elastically by F / (4 k_x)
    let f1 = 0.5 * c.mu_stick * bw;
    for i in 0..secs(2.0) {
        d.f_ext_hat = [f1 * ((i + 1) as f64 / secs(0.2) as f64).min(1.0), 0.0];
        step(&m, &mut d);
        for (j, &(s, p)) in POINTS.iter().enumerate() {
            let cp = &d.contact[s][p];
            assert!(!cp.sliding, "step {}: point {} {} slid under {} N", i, s, p, d.f_ext_hat[0]);
            assert_eq!(cp.x0, x0[j], "anchor moved");
            assert!(cp.force[0].abs() <= c.mu_stick * cp.force[1]);
        }
    }
    let k = kin(&m, &d);
    let disp: f64 = POINTS.iter().enumerate().map(|(j, &(s, p))| k.contact[s][p].pos(k.hip)[0] - x0[j]).sum::<f64>() / 4.0;
    let want = f1 / (4.0 * c.stiffness_x);
    // measured -0.2 % off (the limit springs give a little too)
    assert!((disp - want).abs() < 0.01 * want, "stick displacement {} vs F/(4 k_x) = {}", disp, want);
    assert!((fsum(&d, 0) + f1).abs() < 0.02 * f1, "friction {} vs push {}", fsum(&d, 0), f1);

    // 2. a push above mu_stick F_y: every point breaks loose and slides with F_x = -mu_slide F_y
    let f2 = 1.2 * c.mu_stick * bw;
    d.f_ext_hat = [f2, 0.0];
    let mut broke = None;
    for i in 0..secs(0.2) {
        step(&m, &mut d);
        if broke.is_none() && POINTS.iter().all(|&(s, p)| d.contact[s][p].sliding) {
            broke = Some(i);
        }
    }
    let broke = broke.expect("the points must switch to sliding");
    assert!(broke < secs(0.05), "took {} steps to break loose", broke);
    for _ in 0..secs(0.1) {
        step(&m, &mut d);
        for &(s, p) in POINTS.iter() {
            let cp = &d.contact[s][p];
            assert!(cp.sliding);
            let v = d.kin.contact[s][p].vel(&d.v);
            assert!(v[0] > 0.0);
            // the latch anchor follows the point while sliding
            let x_new = d.kin.contact[s][p].pos(d.kin.hip)[0] + dt * v[0];
            assert!((cp.x0 - x_new).abs() < 1e-12);
            assert!((cp.force[0] + c.mu_slide * cp.force[1]).abs() < 0.02 * c.mu_slide * cp.force[1], "point {} {}: F_x {} F_y {}", s, p, cp.force[0], cp.force[1]);
        }
    }
    let ratio = -fsum(&d, 0) / fsum(&d, 1);
    assert!((ratio - c.mu_slide).abs() < 0.01 * c.mu_slide, "sliding friction / normal force = {}", ratio);
    let speed = d.v[0];
    assert!(speed > 0.1, "the block should be sliding forward, v = {}", speed);

    // 3. push removed: friction brakes the block; each point sticks again once its speed is below
    // v_stick (or its velocity changed sign within a step)
    d.f_ext_hat = [0.0, 0.0];
    let mut stuck_at = [None; 4];
    for i in 0..secs(0.5) {
        let was: Vec<bool> = POINTS.iter().map(|&(s, p)| d.contact[s][p].sliding).collect();
        let v_start: Vec<f64> = {
            let k = kin(&m, &d);
            POINTS.iter().map(|&(s, p)| k.contact[s][p].vel(&d.v)[0]).collect()
        };
        step(&m, &mut d);
        for (j, &(s, p)) in POINTS.iter().enumerate() {
            let cp = &d.contact[s][p];
            let v = d.kin.contact[s][p].vel(&d.v)[0];
            if was[j] && cp.sliding {
                assert!(v.abs() >= c.v_stick && v * v_start[j] >= 0.0, "step {}: point {} {} still sliding at {} m/s", i, s, p, v);
            }
            if was[j] && !cp.sliding {
                assert!(v.abs() < c.v_stick || v * v_start[j] < 0.0, "step {}: point {} {} stuck at {} m/s", i, s, p, v);
                stuck_at[j].get_or_insert(i);
            }
        }
    }
    // Coulomb deceleration mu g, and the latch closes once the speed is below v_lim, v_lim / (mu g)
    // before the stop: 0.1051 s; measured 0.1050 s, the step it falls in
    let t_stop = (speed - c.v_stick) / (c.mu_slide * m.gravity);
    for (j, t) in stuck_at.iter().enumerate() {
        let t = t.expect("every point sticks again") as f64 * dt;
        assert!((t - t_stop).abs() < 2.0 * dt, "point {} stuck after {} s, Coulomb stop {} s", j, t, t_stop);
    }
    for (s, p) in POINTS {
        assert!(!d.contact[s][p].sliding);
    }
    assert!(d.v[0].abs() < 0.01, "block still moving at {}", d.v[0]);
}

#[test]
fn contact_law_during_walking() {
    // over three seconds of the default walk, every applied point force follows A.4 from the state
    // at the start of the step and the implicit velocity at its end: F_y = k_y d (1 + d'/v_y,max)
    // with d' = -y'; in stiction F_x = -k_x (x - x0) (1 + sgn(x - x0) x'/v_x,max) and the latch
    // opens when |F_x| > mu_stick F_y; sliding friction opposes the sliding; out of contact there
    // is no force and the latch is reset to sliding
    let m = reflexgait_core::load(None, "gh2010", None, &[]).unwrap();
    let c = m.contact.clone();
    let mut d = Data::new(&m);
    let (mut n_contact, mut n_stick, mut n_slide, mut n_open) = (0, 0, 0, 0);
    for _ in 0..(3.0 / m.sim.dt) as usize {
        let before = d.contact;
        let v_start: Vec<[f64; 2]> = {
            let k = kin(&m, &d);
            POINTS.iter().map(|&(s, p)| k.contact[s][p].vel(&d.v)).collect()
        };
        step(&m, &mut d);
        assert_eq!(d.status, reflexgait_core::sim::Status::Running);
        for (j, &(s, p)) in POINTS.iter().enumerate() {
            let ch = &d.kin.contact[s][p];
            let pos = ch.pos(d.kin.hip);
            let vn = ch.vel(&d.v);
            let cp = &d.contact[s][p];
            let delta = m.terrain.height(pos[0]) - pos[1];
            if cp.force == [0.0, 0.0] {
                assert!(cp.sliding, "a point out of contact must be reset to sliding");
                continue;
            }
            n_contact += 1;
            assert!(delta > 0.0);
            let fy = c.stiffness_y * delta * (1.0 - vn[1] / c.max_relax_speed_y);
            assert!((cp.force[1] - fy).abs() <= 1e-9 * fy.abs().max(1.0), "F_y {} vs {}", cp.force[1], fy);
            assert!(cp.force[1] >= 0.0);
            if !before[s][p].sliding {
                n_stick += 1;
                let dx = pos[0] - before[s][p].x0;
                let fx = -c.stiffness_x * dx * (1.0 + dx.signum() * vn[0] / c.max_relax_speed_x);
                assert!((cp.force[0] - fx).abs() <= 1e-9 * fx.abs().max(1.0), "F_x {} vs {}", cp.force[0], fx);
                assert_eq!(cp.sliding, cp.force[0].abs() > c.mu_stick * cp.force[1]);
                if cp.sliding {
                    n_open += 1;
                } else {
                    assert_eq!(cp.x0, before[s][p].x0);
                }
            } else {
                n_slide += 1;
                // Coulomb friction against the sliding direction, of size mu_slide times the normal
                // force (now or over the last step: either discretization passes this bound)
                assert!(cp.force[0] * v_start[j][0] <= 0.0, "friction {} along the sliding {}", cp.force[0], v_start[j][0]);
                let bound = c.mu_slide * cp.force[1].max(before[s][p].force[1]);
                assert!(cp.force[0].abs() <= bound * (1.0 + 1e-9), "|F_x| {} > {}", cp.force[0].abs(), bound);
            }
        }
    }
    assert!(n_contact > 5000 && n_stick > 5000 && n_slide > 10 && n_open > 0, "{} contact, {} stick, {} slide, {} stick->slide point-steps", n_contact, n_stick, n_slide, n_open);
}

#[test]
fn sliding_friction_is_mu_slide_times_the_same_steps_normal_force() {
    // A.4 gives F_x = -sgn(x') mu_sl F_y. The scheme solves F_x with the implicit F_y of the same
    // step (docs/integration.md): the friction applied is exactly mu_sl times the normal force
    // applied, against the sliding direction at the step's start.
    let m = reflexgait_core::load(None, "gh2010", None, &[]).unwrap();
    let c = m.contact.clone();
    let mut d = Data::new(&m);
    let mut n = 0;
    for _ in 0..(3.0 / m.sim.dt) as usize {
        let before = d.contact;
        let mut k = mechanics::Kinematics::default();
        mechanics::kinematics(&m, &d.q, &d.v, &mut k);
        let v0 = d.v;
        step(&m, &mut d);
        for (s, p) in POINTS {
            let cp = &d.contact[s][p];
            if before[s][p].sliding && cp.force[1] > 0.0 {
                let vx = k.contact[s][p].vel(&v0)[0];
                if vx == 0.0 {
                    continue;
                }
                n += 1;
                let expected = -vx.signum() * c.mu_slide * cp.force[1];
                assert!((cp.force[0] - expected).abs() <= 1e-9 * (1.0 + expected.abs()), "t {}: F_x {} vs -sgn(x') mu F_y {}", d.time, cp.force[0], expected);
            }
        }
    }
    assert!(n > 10, "{} sliding point-steps", n);
}

#[test]
fn no_friction_on_a_sliding_point_at_rest() {
    // the block at rest on its four points, latched as sliding with the static normal forces of
    // the last step (as a point is right after a contact change): the next step must not push it
    let m = block();
    let mut d = Data::new(&m);
    for _ in 0..1000 {
        step(&m, &mut d);
    }
    d.v = [0.0; mechanics::NQ];
    for (s, p) in POINTS {
        d.contact[s][p].sliding = true;
        d.contact[s][p].force[0] = 0.0;
        assert!(d.contact[s][p].force[1] > 0.0);
    }
    step(&m, &mut d);
    for (s, p) in POINTS {
        let f = d.contact[s][p].force;
        assert!(f[0].abs() < 1e-6 * f[1], "point {} {}: F_x = {} at rest (F_y = {})", s, p, f[0], f[1]);
    }
    assert!(d.v[0].abs() < 1e-6, "the block was pushed to {} m/s", d.v[0]);
}

/// The paper's gains with a 5 cm step up at `x` [m]. A fixed set, so that the places below stay
/// where their footfalls are when a re-derived default moves its own.
fn paper_with_step_up(x: f64) -> Model {
    let m0 = paper();
    let sc = reflexgait_core::scenario::Scenario::from_text("s.toml", &format!("format = 1\n[[terrain.step]]\nx = {}\nheight = 0.05\n", x)).unwrap();
    sc.apply(&m0).unwrap()
}

#[test]
fn a_toe_that_meets_a_step_face_is_stopped_not_lifted() {
    // The paper's walk with a 5 cm step up placed where a swing toe runs into its face. A point
    // nearer a face than the ground above it gets the normal law horizontally, at its depth into
    // the face: F_n = k_y d (1 + d'/v_y,max) with d' = n (y'/slope - x'), the face's motion
    // y'/slope taken at the step's start. Along the face it gets A.4's friction turned with it:
    // the stiction spring on an anchor y0, or sliding friction mu_sl F_n. The vertical law used
    // to take the whole rise under a toe that had moved 1 mm into the face, and its damper the
    // rise rate slope * x': peaks of 1300-1900 BW where the default of that time met a face.
    let m = paper_with_step_up(2.9);
    let c = m.contact.clone();
    let bw = m.body_weight();
    let mut d = Data::new(&m);
    let (mut n_stuck, mut n_slid, mut peak) = (0, 0, 0.0f64);
    while d.time < 4.0 && d.status == reflexgait_core::sim::Status::Running {
        let (before, latches, v_start) = (kin(&m, &d), d.contact, d.v);
        step(&m, &mut d);
        for (s, p) in POINTS {
            let ch = &d.kin.contact[s][p];
            let pos = ch.pos(d.kin.hip);
            let vn = ch.vel(&d.v);
            let cp = &d.contact[s][p];
            peak = peak.max(cp.force[0].hypot(cp.force[1]));
            let delta = m.terrain.height(pos[0]) - pos[1];
            let Some(reflexgait_core::terrain::Nearer::Face(f)) = (delta > 0.0).then(|| m.terrain.face(pos[0], pos[1], delta)).flatten() else { continue };
            if cp.force == [0.0, 0.0] {
                continue;
            }
            assert!(cp.face);
            let v0 = before.contact[s][p].vel(&v_start);
            let rate = f.normal * (v0[1] / f.slope - vn[0]);
            let fn_ = c.stiffness_y * f.depth * (1.0 + rate / c.max_relax_speed_y);
            assert!(fn_ > 0.0 && (f.normal * cp.force[0] - fn_).abs() <= 1e-9 * fn_, "t {}: F_x {} vs n F_n {}", d.time, cp.force[0], f.normal * fn_);
            let was = &latches[s][p];
            if !was.sliding && was.face {
                n_stuck += 1;
                let dy = pos[1] - was.x0;
                let fy = -c.stiffness_x * dy * (1.0 + dy.signum() * vn[1] / c.max_relax_speed_x);
                assert!((cp.force[1] - fy).abs() <= 1e-9 * fy.abs().max(1.0), "t {}: F_y {} vs {}", d.time, cp.force[1], fy);
                assert_eq!(cp.sliding, cp.force[1].abs() > c.mu_stick * fn_);
            } else {
                n_slid += 1;
                assert!(cp.force[1] * v0[1] <= 0.0, "friction {} along the sliding {}", cp.force[1], v0[1]);
                assert!(cp.force[1].abs() <= c.mu_slide * fn_ * (1.0 + 1e-9), "friction {} above mu F_n {}", cp.force[1], c.mu_slide * fn_);
            }
        }
    }
    assert!(n_stuck > 0 && n_slid > 0, "the toe met the face sliding {} and stuck {} point-steps", n_slid, n_stuck);
    // the stub stops the swing foot and shank, some 5 kg, from about 2 m/s within 2-3 ms:
    // 12 BW on this ground, whose damper grows with the depth; the old law gave 1300-1900 BW (above)
    assert!(peak < 15.0 * bw, "peak point force {} BW", peak / bw);
}

#[test]
fn a_heel_that_lands_at_the_foot_of_a_step_is_held_by_the_level() {
    // The paper's walk with a 5 cm step up where a heel lands just before the foot of its face and
    // stands there about 5 mm deep, within the face's 1 mm run (anywhere from x = 3.88 to 3.96 m).
    // Below the face's foot it meets the level it came from (A.4's vertical law at its depth below
    // that level); taken as a face, it lost its support (the default of that time sank 4.8 cm).
    let m = paper_with_step_up(3.92);
    let c = m.contact.clone();
    let mut d = Data::new(&m);
    let (mut n_foot, mut deepest) = (0, 0.0f64);
    while d.time < 5.0 && d.status == reflexgait_core::sim::Status::Running {
        step(&m, &mut d);
        for (s, p) in POINTS {
            let ch = &d.kin.contact[s][p];
            let pos = ch.pos(d.kin.hip);
            let delta = m.terrain.height(pos[0]) - pos[1];
            if delta <= 0.0 {
                continue;
            }
            if let Some(reflexgait_core::terrain::Nearer::Foot { depth }) = m.terrain.face(pos[0], pos[1], delta) {
                let cp = &d.contact[s][p];
                if cp.force == [0.0, 0.0] {
                    continue;
                }
                n_foot += 1;
                deepest = deepest.max(depth);
                let vn = ch.vel(&d.v);
                let fy = c.stiffness_y * depth * (1.0 - vn[1] / c.max_relax_speed_y);
                assert!((cp.force[1] - fy).abs() <= 1e-9 * fy.abs().max(1.0), "t {}: F_y {} vs {}", d.time, cp.force[1], fy);
                assert!(!cp.face);
            }
        }
    }
    assert!(n_foot > 100, "the heel never stood at the foot of the face: {} point-steps", n_foot);
    // as deep as a heel sinks into level ground under its share of the body weight
    assert!(deepest < 0.006, "sank {} m below the level", deepest);
}

#[test]
fn every_step_solves_its_momentum_balance_with_the_forces_it_applies() {
    // The implicit step must satisfy M (v' - v) = dt (Q(v) + sum J^T F + tau_muscle + tau_limit)
    // with F each point's applied force and tau_limit the limits' torque, both at v', and Q the
    // bias and gravity forces at v. Every force test above recomputes a force from v' with the
    // law; this one checks that v' is the velocity those forces give, so a wrong coupling column
    // of sliding friction (ground or face) in the solve shows here. The walk meets a step's face,
    // where its toe slides and sticks along it.
    let m = paper_with_step_up(2.9);
    let dt = m.sim.dt;
    let mut d = Data::new(&m);
    let (mut n_face_slide, mut n_ground_slide, mut worst) = (0, 0, 0.0f64);
    while d.time < 3.0 && d.status == reflexgait_core::sim::Status::Running {
        let (k0, v0, before) = (kin(&m, &d), d.v, d.contact);
        step(&m, &mut d);
        let mut mm = [[0.0; mechanics::NQ]; mechanics::NQ];
        mechanics::mass_matrix(&m, &k0, &mut mm);
        let mut q = [0.0; mechanics::NQ];
        mechanics::bias_and_gravity(&m, &k0, &v0, &mut q);
        mechanics::apply_joint_torques(&d.tau_muscle, &mut q);
        mechanics::apply_joint_torques(&d.tau_limit, &mut q);
        for (s, p) in POINTS {
            let f = d.contact[s][p].force;
            k0.contact[s][p].apply(f, &mut q);
            if f != [0.0, 0.0] && before[s][p].sliding {
                let vt = k0.contact[s][p].vel(&v0)[if d.contact[s][p].face { 1 } else { 0 }];
                if vt != 0.0 {
                    if d.contact[s][p].face {
                        n_face_slide += 1;
                    } else {
                        n_ground_slide += 1;
                    }
                }
            }
        }
        for i in 0..mechanics::NQ {
            let inertia: f64 = (0..mechanics::NQ).map(|j| mm[i][j] * (d.v[j] - v0[j])).sum();
            let scale: f64 = (0..mechanics::NQ).map(|j| (mm[i][j] * (d.v[j] - v0[j])).abs()).sum::<f64>() + dt * q[i].abs() + 1e-12;
            let rel = (inertia - dt * q[i]).abs() / scale;
            worst = worst.max(rel);
            assert!(rel < 1e-8, "t {}: dof {} momentum residual {} of {}", d.time, i, inertia - dt * q[i], scale);
        }
    }
    assert!(n_face_slide > 0 && n_ground_slide > 10, "sliding point-steps: face {}, ground {}", n_face_slide, n_ground_slide);
    // the solve's rounding: 1.2e-11 at worst here; a wrong coupling column gives 5e-2
    assert!(worst < 1e-8);
}

#[test]
fn joint_limit_law_during_walking() {
    // A.3 with its table: ankle 70-130 deg, knee up to 175 deg, hip up to 230 deg, k = 0.3 N m/deg,
    // omega_max = 1 deg/s; and over four seconds of the default walk (its knee meets its limit in
    // mid-stance and at the end of each swing) every applied limit torque is the law at the step's
    // start angle and its end rate, tau = -k dphi (1 + sgn(dphi) phi'/omega_max), or zero where the
    // bracket is negative (the joint leaves faster than omega_max) or the joint is inside its range
    let m = reflexgait_core::load(None, "gh2010", None, &[]).unwrap();
    let lim = &m.limits;
    let deg = |x: f64| x.to_radians();
    assert!((lim.stiffness - 0.3 / deg(1.0)).abs() < 1e-12 && (lim.max_relax_speed - deg(1.0)).abs() < 1e-15);
    let want_bounds = [(Some(deg(70.0)), Some(deg(130.0))), (None, Some(deg(175.0))), (None, Some(deg(230.0)))];
    for (j, (b, w)) in lim.bounds.iter().zip(want_bounds).enumerate() {
        let same = |a: Option<f64>, b: Option<f64>| match (a, b) { (Some(a), Some(b)) => (a - b).abs() < 1e-12, (None, None) => true, _ => false };
        assert!(same(b.0, w.0) && same(b.1, w.1), "joint {}: {:?} against {:?}", j, b, w);
    }
    let mut d = Data::new(&m);
    let (mut n_pushing, mut n_released) = (0, 0);
    for _ in 0..(4.0 / m.sim.dt) as usize {
        step(&m, &mut d);
        assert_eq!(d.status, reflexgait_core::sim::Status::Running);
        for side in 0..2 {
            let rate = mechanics::interior_angle_rates(&d.v, side);
            for j in 0..3 {
                let phi = d.kin.phi[side][j];
                let dphi = match lim.bounds[j] {
                    (_, Some(h)) if phi > h => phi - h,
                    (Some(l), _) if phi < l => phi - l,
                    _ => 0.0,
                };
                let tau = d.tau_limit[side][j];
                if dphi == 0.0 {
                    assert_eq!(tau, 0.0, "side {} joint {} inside its range", side, j);
                    continue;
                }
                let bracket = 1.0 + dphi.signum() * rate[j] / lim.max_relax_speed;
                let law = -lim.stiffness * dphi * bracket;
                if tau == 0.0 {
                    n_released += 1;
                    assert!(bracket <= 1e-9, "side {} joint {}: released with the bracket at {}", side, j, bracket);
                } else {
                    n_pushing += 1;
                    assert!((tau - law).abs() <= 1e-9 * law.abs().max(1e-3), "side {} joint {}: {} N m against the law's {}", side, j, tau, law);
                    assert!(tau * dphi < 0.0, "a limit pushes back into the range");
                }
            }
        }
    }
    assert!(n_pushing > 1000 && n_released > 0, "{} pushing and {} released limit-steps", n_pushing, n_released);
}

#[test]
fn a_loaded_foot_at_the_edge_of_a_step_down_stays_on_its_tread() {
    // A 5 cm step down met at 27 places across one stride, by the default and `robust`. A loaded
    // point sinks its few millimetres (k_y = 1 BW per cm); within that distance of a step down's
    // edge the face is nearer horizontally than the tread above it. Taken as on the face, a ball
    // that had stood on the tread got the face's horizontal law, lost its vertical support, and
    // once (`robust` at one of these places) slid down the face and stood 5.6 cm deep inside the
    // step, carrying a body weight. A point that the tread held stays on it while it is over it:
    // every such step near an edge gets the vertical law at its own depth. (A ball on the level
    // below that creeps back into the face's foot is held by that level, as a heel at the foot of
    // a step up is: that contact began below.)
    let (mut deepest, mut at_edge) = (0.0f64, 0);
    for (set, i) in ["opt-1.3", "robust"].into_iter().flat_map(|set| (0..27).map(move |i| (set, i))) {
        let m0 = reflexgait_core::load(None, "gh2010", Some(set), &[]).unwrap();
        let bw = m0.body_weight();
        let c = m0.contact.clone();
        let x_step = 5.0 + 0.05 * i as f64;
        let sc = reflexgait_core::scenario::Scenario::from_text("s.toml", &format!("format = 1\n[[terrain.step]]\nx = {}\nheight = -0.05\n", x_step)).unwrap();
        let m = sc.apply(&m0).unwrap();
        // the face is the 1 mm before x_step
        let edge = x_step - 0.001;
        // whether each point's contact began on the upper tread, while it lasts
        let mut began_above = [[None::<bool>; 2]; 2];
        let mut d = Data::new(&m);
        while d.time < 8.0 && d.status == reflexgait_core::sim::Status::Running {
            let was = d.contact;
            step(&m, &mut d);
            for (s, p) in POINTS {
                // the step's own start: the position its contact law was taken at
                let ch = &d.kin.contact[s][p];
                let pos = ch.pos(d.kin.hip);
                let cp = &d.contact[s][p];
                if cp.force == [0.0, 0.0] {
                    began_above[s][p] = None;
                    continue;
                }
                let above = *began_above[s][p].get_or_insert(pos[0] < edge && pos[1] > -0.02);
                if !above || pos[0] >= edge || was[s][p].force[1] <= 0.01 * bw {
                    continue;
                }
                // over the upper tread, whose height is 0, and loaded in the step before
                deepest = deepest.max(-pos[1]);
                if edge - pos[0] < -pos[1] {
                    at_edge += 1;
                    let fy = c.stiffness_y * -pos[1] * (1.0 - ch.vel(&d.v)[1] / c.max_relax_speed_y);
                    assert!(!cp.face && (cp.force[1] - fy).abs() <= 1e-9 * fy.abs().max(1.0),
                        "{} step at {}: t {}: a point {:.1} mm from the edge, {:.1} mm deep: F {:?}, face {}, the tread's law {}",
                        set, x_step, d.time, 1e3 * (edge - pos[0]), -1e3 * pos[1], cp.force, cp.face, fy);
                }
            }
        }
    }
    assert!(at_edge > 100, "{} point-steps of a loaded point within its depth of an edge", at_edge);
    assert!(deepest < 0.015, "a loaded point whose contact began on the upper tread stood {:.1} mm below it", 1e3 * deepest);
}
