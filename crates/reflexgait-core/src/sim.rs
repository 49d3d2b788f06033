//! Simulation: `Data` (all mutable state), one accepted step, rollouts, gait events and summaries.
//!
//! One step at time t_n, in order:
//!   1. kinematics of q_n, v_n;
//!   2. ground contact (A.4) and soft joint limits (A.3): spring parts explicit, damping parts
//!      collected into a matrix D and integrated implicitly;
//!   3. muscle forces and fiber velocities from the muscle states (B.3);
//!   4. sensors into the delay lines, gait state, reflex stimulations (C);
//!   5. (M + dt D) v_{n+1} = M v_n + dt Q,  q_{n+1} = q_n + dt v_{n+1} (semi-implicit Euler);
//!   6. activation (exact for a held stimulation) and fiber length (explicit sub-steps) advance;
//!   7. stick-slip latches switch.
//! Every memory (delays, activations, fiber lengths, gait state, latches) advances exactly once
//! per accepted step, never per force evaluation (reference E.3).

use crate::controller::{sensor, ControllerData};
use crate::mechanics::{self, joint_map, Chain, Kinematics, LEG_DOF, NQ};
use crate::model::{Model, MUSCLE_NAMES, SIDES};
use crate::muscle;
use std::f64::consts::{FRAC_PI_2, PI};

/// Why a run ended early.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    /// still going
    Running,
    /// fell: hip too low
    HipTooLow,
    /// fell: trunk pitch beyond the limit
    TrunkPitch,
    /// the state became non-finite or the mass matrix lost definiteness
    Diverged,
    /// stopped from outside through [`RolloutOpts::cancel`]
    Interrupted,
}

impl Status {
    /// Reason string for summaries; None while running.
    pub fn reason(&self) -> Option<&'static str> {
        match self {
            Status::Running => None,
            Status::HipTooLow => Some("hip_below_threshold"),
            Status::TrunkPitch => Some("trunk_pitch_limit"),
            Status::Diverged => Some("diverged"),
            Status::Interrupted => Some("interrupted"),
        }
    }
}

/// Stick-slip latch of one contact point.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactPoint {
    /// true while sliding (also out of contact)
    pub sliding: bool,
    /// anchor x of stiction [m]
    pub x0: f64,
    /// applied force [N]
    pub force: [f64; 2],
}

#[derive(Clone, Copy, Debug, Default)]
struct PointStep {
    pos: [f64; 2],
    vel: [f64; 2],
    f0: [f64; 2],
    damp: [f64; 2],
    // sliding: F_x = -slide * mu_sl * F_y, with F_y the implicit normal force of this step
    slide: f64,
    // penetrating (the law applies) and in this pass's active set
    pen: bool,
    on: bool,
}

#[derive(Clone, Copy, Debug, Default)]
struct LimitStep {
    // beyond the limit (the law applies)
    beyond: bool,
    // in this pass's active set
    active: bool,
    tau0: f64,
    damp: f64,
}

/// A gait event: touchdown or lift-off of one leg.
#[derive(Clone, Copy, Debug)]
pub struct Event {
    /// time [s]
    pub t: f64,
    /// 0 left, 1 right
    pub side: usize,
    /// true for touchdown
    pub touchdown: bool,
    /// ankle x of this leg [m]
    pub x_ankle: f64,
    /// ankle x of the other leg [m]
    pub x_ankle_other: f64,
}

/// Debounced contact per leg, for gait events (not the controller's flag).
#[derive(Clone, Copy, Debug, Default)]
struct EventLeg {
    state: bool,
    pending: Option<(f64, f64, f64)>,
}

/// Most solves of one step's active set; a set still changing then keeps its last solution.
const MAX_ACTIVE_SET_PASSES: usize = 8;

/// Minimum time a contact change must persist to count as a gait event [s]: filters flicker of a
/// grazing foot without shifting the event time (the event is dated at the start of the change).
pub const EVENT_DEBOUNCE: f64 = 0.02;

/// Everything that changes during a simulation. Built by [`Data::new`]; `step` allocates nothing.
#[derive(Clone, Debug)]
pub struct Data {
    /// time [s]
    pub time: f64,
    /// steps taken
    pub n_steps: u64,
    /// generalized coordinates (see mechanics)
    pub q: [f64; NQ],
    /// generalized velocities
    pub v: [f64; NQ],
    /// kinematics of the current state
    pub kin: Kinematics,
    /// fiber length [side][muscle] [m]
    pub l_ce: [[f64; 7]; 2],
    /// activation [side][muscle]
    pub act: [[f64; 7]; 2],
    /// stimulation of the last step [side][muscle]
    pub stim: [[f64; 7]; 2],
    /// muscle force [side][muscle] [N]
    pub force: [[f64; 7]; 2],
    /// muscle force / F_max [side][muscle]
    pub f_norm: [[f64; 7]; 2],
    /// fiber velocity [side][muscle] [m/s]
    pub v_ce: [[f64; 7]; 2],
    /// MTU length [side][muscle] [m]
    pub l_mtu: [[f64; 7]; 2],
    /// contact points [side][heel, ball]
    pub contact: [[ContactPoint; 2]; 2],
    /// joint-limit torque [side][ankle, knee, hip] [Nm]
    pub tau_limit: [[f64; 3]; 2],
    /// muscle joint torque [side][ankle, knee, hip] [Nm]
    pub tau_muscle: [[f64; 3]; 2],
    /// controller memory
    pub ctrl: ControllerData,
    /// foot contact as the stance sensor reports it, with hysteresis [side]
    pub foot_on: [bool; 2],
    /// run status
    pub status: Status,
    /// gait events so far
    pub events: Vec<Event>,
    ev: [EventLeg; 2],
    /// HAT COM x at the start [m]
    pub x_com0: f64,
    /// external force on the HAT COM [N] (zero unless a caller sets it)
    pub f_ext_hat: [f64; 2],
    /// Gaussian sensor noise: standard deviation and generator (None: no noise)
    pub noise: Option<(f64, rand_chacha::ChaCha8Rng)>,
    // scratch
    mm: [[f64; NQ]; NQ],
    decay: f64,
}

/// Trunk pitch from vertical, forward positive [rad].
#[inline]
pub fn theta_trunk(q: &[f64; NQ]) -> f64 {
    -q[mechanics::HAT_DOF]
}

impl Data {
    /// Initial state (A.5) with fiber lengths in static equilibrium (F15).
    pub fn new(m: &Model) -> Data {
        let mut d = Data {
            time: 0.0,
            n_steps: 0,
            q: [0.0; NQ],
            v: [0.0; NQ],
            kin: Kinematics::default(),
            l_ce: [[0.0; 7]; 2],
            act: [[m.muscle_shared.act_init; 7]; 2],
            stim: [[m.controller.spec.s_min; 7]; 2],
            force: [[0.0; 7]; 2],
            f_norm: [[0.0; 7]; 2],
            v_ce: [[0.0; 7]; 2],
            l_mtu: [[0.0; 7]; 2],
            contact: [[ContactPoint { sliding: true, x0: 0.0, force: [0.0; 2] }; 2]; 2],
            tau_limit: [[0.0; 3]; 2],
            tau_muscle: [[0.0; 3]; 2],
            ctrl: ControllerData::new(&m.compiled),
            foot_on: [false; 2],
            status: Status::Running,
            events: Vec::with_capacity(256),
            ev: [EventLeg::default(); 2],
            x_com0: 0.0,
            f_ext_hat: [0.0; 2],
            noise: None,
            mm: [[0.0; NQ]; NQ],
            decay: crate::math::exp(-m.sim.dt / m.muscle_shared.tau_act),
        };
        d.set_initial_pose(m);
        d
    }

    fn set_initial_pose(&mut self, m: &Model) {
        let init = &m.init;
        let st = init.stance_side;
        let sw = 1 - st;
        let [pa, pk, ph] = init.angles[st];
        // stance foot flat: psi_f = 0; then up the chain (A.2)
        let psi_f = 0.0;
        let psi_s = pa - FRAC_PI_2 + psi_f;
        let psi_t = psi_s + (PI - pk);
        let psi_h = psi_t - (PI - ph);
        let [qa, qk, qh] = init.angles[sw];
        let psi_t2 = psi_h + (PI - qh);
        let psi_s2 = psi_t2 - (PI - qk);
        let psi_f2 = psi_s2 + FRAC_PI_2 - qa;
        let mut q = [0.0; NQ];
        q[2] = psi_h;
        let (ts, tw) = (LEG_DOF[st], LEG_DOF[sw]);
        q[ts] = psi_t;
        q[ts + 1] = psi_s;
        q[ts + 2] = psi_f;
        q[tw] = psi_t2;
        q[tw + 1] = psi_s2;
        q[tw + 2] = psi_f2;
        // stance ankle at x = 0, the flat foot sunk by the static penetration of two points
        let delta = init.stance_penetration_fraction * m.body_weight() / (2.0 * m.contact.stiffness_y);
        let ground = m.terrain.height(0.0);
        let hip_above_ankle = m.thigh.length * crate::math::cos(psi_t) + m.shank.length * crate::math::cos(psi_s);
        let hip_behind = -(m.thigh.length * crate::math::sin(psi_t) + m.shank.length * crate::math::sin(psi_s));
        q[0] = hip_behind;
        q[1] = ground - delta + hip_above_ankle;
        let mut v = [0.0; NQ];
        v[0] = init.forward_speed;
        self.q = q;
        self.v = v;
        mechanics::kinematics(m, &self.q, &self.v, &mut self.kin);
        for side in 0..2 {
            for mi in 0..7 {
                let mp = &m.muscles[mi];
                let l = muscle::mtu_length(mp, &self.kin.phi[side]);
                self.l_mtu[side][mi] = l;
                self.l_ce[side][mi] = muscle::equilibrium_fiber_length(self.act[side][mi], l, mp, &m.muscle_shared);
            }
            for p in 0..2 {
                let x = self.kin.contact[side][p].pos(self.kin.hip)[0];
                self.contact[side][p].x0 = x;
            }
        }
        self.x_com0 = self.kin.com[0].pos(self.kin.hip)[0];
        // controller start: contact flags as the feet are now
        let mut s = [0.0; sensor::N];
        for side in 0..2 {
            // the stance foot starts loaded by its springs, so the first step already senses
            // its load (a zero start force dropped the stance flag for one step at t = 10 ms)
            let mut load = 0.0;
            for p in 0..2 {
                let pos = self.kin.contact[side][p].pos(self.kin.hip);
                let delta = m.terrain.height(pos[0]) - pos[1];
                if delta > 0.0 {
                    self.contact[side][p].force = [0.0, m.contact.stiffness_y * delta];
                    load += m.contact.stiffness_y * delta / m.body_weight();
                }
            }
            let on = load > m.controller.spec.gait.stance_on;
            self.foot_on[side] = on;
            s[side * sensor::PER_LEG + sensor::CONTACT] = if on { 1.0 } else { 0.0 };
            self.ev[side].state = load > 0.0;
        }
        self.ctrl.reset(&s);
        for side in 0..2 {
            for mi in 0..7 {
                let ev = muscle::contraction(self.act[side][mi], self.l_ce[side][mi], self.l_mtu[side][mi], &m.muscles[mi], &m.muscle_shared);
                self.force[side][mi] = ev.force;
                self.f_norm[side][mi] = ev.f_norm;
            }
        }
    }

    /// Initial state with a scenario's sensor noise generator (its terrain and delays are in `m`).
    pub fn with_scenario(m: &Model, sc: &crate::scenario::Scenario) -> Data {
        use rand::SeedableRng;
        let mut d = Data::new(m);
        if sc.sensor_noise > 0.0 {
            d.noise = Some((sc.sensor_noise, rand_chacha::ChaCha8Rng::seed_from_u64(sc.noise_seed)));
        }
        d
    }

    /// Reserve room for the gait events of a run of `duration` seconds, so stepping never allocates.
    pub fn reserve_events(&mut self, duration: f64) {
        self.events.reserve((duration * 8.0) as usize + 16);
    }

    /// HAT COM x [m].
    pub fn x_com(&self) -> f64 {
        self.kin.com[0].pos(self.kin.hip)[0]
    }
}

/// Advance one accepted step of `m.sim.dt`. Sets `d.status` on a fall or divergence.
pub fn step(m: &Model, d: &mut Data) {
    let dt = m.sim.dt;
    let inv_bw = 1.0 / m.body_weight();
    mechanics::kinematics(m, &d.q, &d.v, &mut d.kin);
    let k = &d.kin;

    // --- ground contact (A.4): springs explicit, dampers implicit
    let c = &m.contact;
    // one division per law and step rather than one per point
    let (inv_vy, inv_vx) = (1.0 / c.max_relax_speed_y, 1.0 / c.max_relax_speed_x);
    let mut qf = [0.0; NQ];
    let mut leg_fy = [0.0; 2];
    // per point: position, velocity, explicit force, damping (cx, cy); cy = 0 means inactive
    let mut pts = [[PointStep::default(); 2]; 2];
    for side in 0..2 {
        for p in 0..2 {
            let ch: &Chain = &k.contact[side][p];
            let ps = &mut pts[side][p];
            ps.pos = ch.pos(k.hip);
            ps.vel = ch.vel(&d.v);
            let (h, slope) = m.terrain.height_slope(ps.pos[0]);
            let delta = h - ps.pos[1];
            let cp = &mut d.contact[side][p];
            if delta <= 0.0 {
                continue;
            }
            // every penetrating point enters the implicit solve; whether it pushes is decided
            // there, at v_{n+1} (the active-set pass below). Deciding from the explicit force at
            // v_n dropped a point that the implicit damper would have held, so the ball of a
            // loaded foot alternated between full and zero force on successive steps.
            let cy = c.stiffness_y * delta * inv_vy;
            let (fx0, cx) = if cp.sliding {
                // sliding friction is mu_sl times the normal force of the same step, solved with
                // it (below). Taken from the last step's normal force instead, it alternated with
                // it: a loaded sliding ball got full and zero force on successive steps.
                // sgn(0) = 0: a point at rest feels no sliding friction
                ps.slide = if ps.vel[0] > 0.0 { 1.0 } else if ps.vel[0] < 0.0 { -1.0 } else { 0.0 };
                (0.0, 0.0)
            } else {
                let dx = ps.pos[0] - cp.x0;
                (-c.stiffness_x * dx, c.stiffness_x * dx.abs() * inv_vx)
            };
            // explicit part k δ + c_y h' ẋ; the -c_y ẏ part is implicit
            ps.f0 = [fx0, c.stiffness_y * delta + cy * slope * ps.vel[0]];
            ps.damp = [cx, cy];
            ps.pen = true;
            ps.on = true;
        }
        // leg load and contact as sensed: the forces applied over the last step (the explicit
        // estimate at v_n would overstate impacts many times over)
        leg_fy[side] = d.contact[side][0].force[1] + d.contact[side][1].force[1];
    }

    // --- soft joint limits (A.3): τ = -k Δφ - (k |Δφ| / ω_max) φ̇ while the bracket is positive
    let lim = &m.limits;
    let inv_w = 1.0 / lim.max_relax_speed;
    let mut lims = [[LimitStep::default(); 3]; 2];
    for side in 0..2 {
        for j in 0..3 {
            let phi = k.phi[side][j];
            let dphi = match lim.bounds[j] {
                (_, Some(h)) if phi > h => phi - h,
                (Some(l), _) if phi < l => phi - l,
                _ => continue,
            };
            // whether the limit pushes is decided at v_{n+1} by the active-set pass, as for contact
            lims[side][j] = LimitStep { beyond: true, active: true, tau0: -lim.stiffness * dphi, damp: lim.stiffness * dphi.abs() * inv_w };
        }
    }

    // --- muscles (B.3-B.4)
    let sh = &m.muscle_shared;
    for side in 0..2 {
        let phi = k.phi[side];
        let sc = k.phi_sc[side];
        let mut tau = [0.0; 3];
        let mut arms = [0.0; 2];
        for mi in 0..7 {
            let mp = &m.muscles[mi];
            let l_mtu = muscle::mtu_length_arms(mp, &phi, &sc, &mut arms);
            let ev = muscle::contraction(d.act[side][mi], d.l_ce[side][mi], l_mtu, mp, sh);
            d.l_mtu[side][mi] = l_mtu;
            d.force[side][mi] = ev.force;
            d.f_norm[side][mi] = ev.f_norm;
            d.v_ce[side][mi] = ev.v_ce;
            for (jp, r) in mp.joints.iter().zip(arms) {
                tau[jp.joint] -= jp.s * r * ev.force;
            }
        }
        d.tau_muscle[side] = tau;
    }
    mechanics::apply_joint_torques(&d.tau_muscle, &mut qf);

    // --- sensors, gait state, reflexes (C)
    let sn = d.ctrl.push_row();
    for side in 0..2 {
        let o = side * sensor::PER_LEG;
        for mi in 0..7 {
            sn[o + sensor::force(mi)] = d.f_norm[side][mi];
            sn[o + sensor::length(mi)] = d.l_ce[side][mi] * m.muscles[mi].inv_l_opt;
        }
        sn[o + sensor::KNEE_ANGLE] = k.phi[side][1];
        sn[o + sensor::KNEE_VEL] = k.phi_dot[side][1];
        sn[o + sensor::LOAD] = leg_fy[side] * inv_bw;
        // foot contact with hysteresis: touchdown needs more load than lift-off leaves, so a
        // grazing foot does not toggle the gait state (its flag would reset the stance timer and
        // swap the trailing leg)
        let load = leg_fy[side] * inv_bw;
        let g = &m.controller.spec.gait;
        d.foot_on[side] = if d.foot_on[side] { load > g.stance_off } else { load > g.stance_on };
        sn[o + sensor::CONTACT] = if d.foot_on[side] { 1.0 } else { 0.0 };
    }
    sn[sensor::THETA] = theta_trunk(&d.q);
    sn[sensor::THETA_DOT] = -d.v[mechanics::HAT_DOF];
    if let Some((std, rng)) = d.noise.as_mut() {
        use rand_distr::Distribution;
        let n = rand_distr::Normal::new(0.0, *std).expect("finite std");
        for x in sn.iter_mut() {
            *x += n.sample(rng);
        }
    }
    d.ctrl.evaluate(&mut d.stim);

    // --- gait events (debounced actual contact)
    let x_ankle = [k.ankle[0].pos(k.hip)[0], k.ankle[1].pos(k.hip)[0]];
    for side in 0..2 {
        let raw = leg_fy[side] > 0.0;
        let e = &mut d.ev[side];
        if raw == e.state {
            e.pending = None;
        } else {
            let (t0, xa, xo) = *e.pending.get_or_insert((d.time, x_ankle[side], x_ankle[1 - side]));
            if d.time - t0 >= EVENT_DEBOUNCE - 1e-12 {
                e.state = raw;
                e.pending = None;
                // room is reserved up front (`reserve_events`); growing past it is rare and allowed
                d.events.push(Event { t: t0, side, touchdown: raw, x_ankle: xa, x_ankle_other: xo });
            }
        }
    }

    // --- external force on the HAT
    if d.f_ext_hat != [0.0, 0.0] {
        k.com[0].apply(d.f_ext_hat, &mut qf);
    }

    // --- rigid-body step: (M + dt D) v+ = M v + dt Q, solved for the increment,
    // (M + dt D) (v+ - v) = dt (Q - D v), which needs no product M v
    mechanics::mass_matrix(m, k, &mut d.mm);
    mechanics::bias_and_gravity(m, k, &d.v, &mut qf);
    let mut rhs0 = [0.0; NQ];
    for i in 0..NQ {
        rhs0[i] = dt * qf[i];
    }
    // Active set of the unilateral elements (contact points, joint limits): each law clamps its
    // force at zero, so an element belongs to the set when its implicit force at v_{n+1} pushes.
    // Each pass drops the one element that pulls hardest relative to its spring (F / (k delta)
    // = 1 - rate / v_max, unitless) and adds back every excluded element that would push at the
    // new solution. Dropping all pulling elements at once dropped a loaded ball together with a
    // rising heel, and the ball then sank unresisted for a step.
    let mut v_new = [0.0; NQ];
    let mut solved = false;
    let mut have = false;
    for pass in 0..MAX_ACTIVE_SET_PASSES {
        // the dampers are added to M in place; the rare repeat rebuilds M rather than every
        // step keeping a copy
        if pass > 0 {
            mechanics::mass_matrix(m, k, &mut d.mm);
        }
        let a = &mut d.mm;
        let mut rhs = rhs0;
        // sliding points couple F_x to F_y: A + U V^T with one column pair per sliding point
        let mut n_slide = 0;
        let mut su = [[0.0; NQ]; 4];
        let mut sv = [[0.0; NQ]; 4];
        for side in 0..2 {
            for p in 0..2 {
                let ps = &pts[side][p];
                if !ps.on {
                    continue;
                }
                let ch = &k.contact[side][p];
                // the point's force at v: the explicit part and the damper at the step's start
                let fy_v = ps.f0[1] - ps.damp[1] * ps.vel[1];
                let fx_v = if ps.slide != 0.0 { -ps.slide * c.mu_slide * fy_v } else { ps.f0[0] - ps.damp[0] * ps.vel[0] };
                ch.apply([dt * fx_v, dt * fy_v], &mut rhs);
                ch.add_damping(dt * ps.damp[0], dt * ps.damp[1], a);
                if ps.slide != 0.0 {
                    // d(J_x^T F_x)/dv = -slide mu c_y J_x^T J_y
                    let jx = ch.jac_row(0);
                    let g = -dt * ps.slide * c.mu_slide * ps.damp[1];
                    for i in 0..NQ {
                        su[n_slide][i] = g * jx[i];
                    }
                    sv[n_slide] = ch.jac_row(1);
                    n_slide += 1;
                }
            }
            for j in 0..3 {
                let l = &lims[side][j];
                if !l.active {
                    continue;
                }
                let map = joint_map(LEG_DOF[side], j);
                let tau_v = l.tau0 - l.damp * (map[0].1 * d.v[map[0].0] + map[1].1 * d.v[map[1].0]);
                for (da, sa) in map {
                    rhs[da] += dt * sa * tau_v;
                    for (db, sb) in map {
                        a[da][db] += dt * l.damp * sa * sb;
                    }
                }
            }
        }
        if !mechanics::solve_arrow(a, &mut rhs) || (n_slide > 0 && !woodbury(a, &mut su, &sv, n_slide, &mut rhs)) || rhs.iter().any(|x| !x.is_finite()) {
            break;
        }
        for i in 0..NQ {
            v_new[i] = d.v[i] + rhs[i];
        }
        solved = true;
        have = true;
        let mut changed = false;
        // (side, index, is_point) of the hardest-pulling active element and its relative force
        let mut worst: Option<(usize, usize, bool)> = None;
        let mut worst_rel = 0.0;
        for side in 0..2 {
            for p in 0..2 {
                let ps = &mut pts[side][p];
                if !ps.pen {
                    continue;
                }
                let vn = k.contact[side][p].vel(&v_new);
                // F_y / (k delta) = 1 - (ydot - slope xdot) / v_max
                let rel = (ps.f0[1] - ps.damp[1] * vn[1]) / (ps.damp[1] * c.max_relax_speed_y);
                changed |= review(&mut ps.on, rel, (side, p, true), &mut worst, &mut worst_rel);
            }
            for j in 0..3 {
                let l = &mut lims[side][j];
                if !l.beyond {
                    continue;
                }
                let map = joint_map(LEG_DOF[side], j);
                let rate = map[0].1 * v_new[map[0].0] + map[1].1 * v_new[map[1].0];
                let rel = (l.tau0 - l.damp * rate) / l.tau0;
                changed |= review(&mut l.active, rel, (side, j, false), &mut worst, &mut worst_rel);
            }
        }
        match worst {
            Some((side, p, true)) => {
                pts[side][p].on = false;
                changed = true;
            }
            Some((side, j, false)) => {
                lims[side][j].active = false;
                changed = true;
            }
            None => {}
        }
        if !changed {
            break;
        }
        solved = false;
    }
    if !solved && !have {
        // an active set that still changed falls back to its last solution; no solution at all
        // is a diverged state
        d.status = Status::Diverged;
        return;
    }
    d.v = v_new;
    for i in 0..NQ {
        d.q[i] += dt * d.v[i];
    }
    for side in 0..2 {
        for j in 0..3 {
            let l = &lims[side][j];
            d.tau_limit[side][j] = if l.active {
                let map = joint_map(LEG_DOF[side], j);
                l.tau0 - l.damp * (map[0].1 * d.v[map[0].0] + map[1].1 * d.v[map[1].0])
            } else {
                0.0
            };
        }
    }

    // --- applied contact forces and stick-slip latches
    for side in 0..2 {
        for p in 0..2 {
            let ps = &pts[side][p];
            let cp = &mut d.contact[side][p];
            let vn = k.contact[side][p].vel(&d.v);
            let x_new = ps.pos[0] + dt * vn[0];
            if !ps.on {
                // out of contact: the latch resets to sliding (A.4)
                cp.force = [0.0, 0.0];
                cp.sliding = true;
                cp.x0 = x_new;
                continue;
            }
            let fy = ps.f0[1] - ps.damp[1] * vn[1];
            let f = [if ps.slide != 0.0 { -ps.slide * c.mu_slide * fy } else { ps.f0[0] - ps.damp[0] * vn[0] }, fy];
            cp.force = f;
            if cp.sliding {
                // the latch closes when the speed falls below v_lim, or when the sliding
                // velocity changed sign within the step (it passed through zero)
                cp.x0 = x_new;
                if vn[0].abs() < c.v_stick || vn[0] * ps.vel[0] < 0.0 {
                    cp.sliding = false;
                }
            } else if f[0].abs() > c.mu_stick * f[1] {
                cp.sliding = true;
                cp.x0 = x_new;
            }
        }
    }

    // --- muscle states
    let h_ce = dt / m.sim.fiber_substeps as f64;
    for side in 0..2 {
        for mi in 0..7 {
            d.act[side][mi] = muscle::activation_step(d.act[side][mi], d.stim[side][mi], d.decay);
            // the fiber ODE is the least damped first-order state: it takes `fiber_substeps`
            // explicit sub-steps, re-evaluating the fiber velocity at the step's MTU length
            let mp = &m.muscles[mi];
            let mut l = d.l_ce[side][mi] + h_ce * d.v_ce[side][mi];
            for _ in 1..m.sim.fiber_substeps {
                l = l.max(1e-3 * mp.l_opt);
                l += h_ce * muscle::contraction(d.act[side][mi], l, d.l_mtu[side][mi], mp, &m.muscle_shared).v_ce;
            }
            d.l_ce[side][mi] = l.max(1e-3 * m.muscles[mi].l_opt);
        }
    }

    d.n_steps += 1;
    // time from the step count, so long runs do not accumulate rounding
    d.time = d.n_steps as f64 * dt;

    // --- termination
    // NaN can hide from the body state: min/max clamps turn a NaN stimulation into a bound, so the
    // muscle states and this step's sensor row (the controller's inputs) are checked as well
    let finite = |x: &f64| x.is_finite();
    if !(d.q.iter().all(finite)
        && d.v.iter().all(finite)
        && d.act.iter().chain(d.l_ce.iter()).chain(d.stim.iter()).all(|leg| leg.iter().all(finite))
        && d.ctrl.newest().iter().all(finite))
    {
        d.status = Status::Diverged;
        return;
    }
    let hip_h = d.q[1] - m.terrain.height(d.q[0]);
    if hip_h < m.sim.hip_height_min {
        d.status = Status::HipTooLow;
    } else if theta_trunk(&d.q).abs() > m.sim.trunk_pitch_max {
        d.status = Status::TrunkPitch;
    }
}

/// One unilateral element's part in an active-set pass, from its force relative to its spring
/// `rel`: an active element that pulls harder than any seen so far becomes the one to drop; an
/// inactive one that would push joins the set (returns true).
#[inline]
fn review(on: &mut bool, rel: f64, id: (usize, usize, bool), worst: &mut Option<(usize, usize, bool)>, worst_rel: &mut f64) -> bool {
    if *on {
        if rel < *worst_rel {
            *worst_rel = rel;
            *worst = Some(id);
        }
        false
    } else if rel > 0.0 {
        *on = true;
        true
    } else {
        false
    }
}

/// Apply the low-rank correction of (A + U V^T) x = b to y = A^-1 b (Woodbury identity):
/// x = y - Z (I + V^T Z)^-1 V^T y with Z = A^-1 U. `u` holds U's columns and is overwritten by Z.
/// At most four columns, so the small system is solved by hand (Gaussian elimination with partial
/// pivoting); a linear-algebra crate would cost more in conversions than the solve itself.
/// Returns false when the small system is singular.
fn woodbury(a: &[[f64; NQ]; NQ], u: &mut [[f64; NQ]; 4], v: &[[f64; NQ]; 4], n: usize, y: &mut [f64; NQ]) -> bool {
    // each column refactors A: only steps with a loaded sliding point come here, a few per
    // touchdown, so keeping the factor for reuse is not worth a second solve interface
    for z in u.iter_mut().take(n) {
        if !mechanics::solve_arrow(a, z) {
            return false;
        }
    }
    let dot = |p: &[f64; NQ], q: &[f64; NQ]| -> f64 { p.iter().zip(q).map(|(x, y)| x * y).sum() };
    let mut s = [[0.0; 5]; 4];
    for i in 0..n {
        for j in 0..n {
            s[i][j] = dot(&v[i], &u[j]) + if i == j { 1.0 } else { 0.0 };
        }
        s[i][4] = dot(&v[i], y);
    }
    for col in 0..n {
        let piv = (col..n).max_by(|&p, &q| s[p][col].abs().total_cmp(&s[q][col].abs())).unwrap();
        if s[piv][col].abs() < 1e-12 {
            return false;
        }
        s.swap(col, piv);
        for r in col + 1..n {
            let f = s[r][col] / s[col][col];
            for cc in col..5 {
                s[r][cc] -= f * s[col][cc];
            }
        }
    }
    let mut w = [0.0; 4];
    for r in (0..n).rev() {
        let mut x = s[r][4];
        for cc in r + 1..n {
            x -= s[r][cc] * w[cc];
        }
        w[r] = x / s[r][r];
    }
    for j in 0..n {
        for i in 0..NQ {
            y[i] -= u[j][i] * w[j];
        }
    }
    true
}

/// Running integrals for objectives, accumulated once per accepted step.
#[derive(Clone, Debug, Default)]
pub struct Metrics {
    /// muscle metabolic energy [J] (when enabled)
    pub energy: f64,
    /// integral of the summed |joint-limit torque| [N m s]
    pub limit_torque: f64,
    /// integral over both feet of the vertical GRF above 1.5 body weights [BW s]
    pub grf_excess: f64,
    /// smallest and largest trunk pitch [rad]
    pub trunk_min: f64,
    /// largest trunk pitch [rad]
    pub trunk_max: f64,
    /// sum of trunk pitch over steps [rad]
    pub trunk_sum: f64,
    /// steps accumulated
    pub n: u64,
    /// the controller's stance flag per leg at the last step
    pub stance: [bool; 2],
    /// start of the current stance or swing phase per leg [s]
    pub phase_start: [f64; 2],
    /// stance or swing phases of the controller's flag shorter than [`SHORT_PHASE`]
    pub short_phases: usize,
    /// heel and ball carrying load at the last step, per leg
    pub loaded: [[bool; 2]; 2],
    /// landings after the first step, and those on the heel alone
    pub touchdowns: usize,
    /// landings on the heel alone
    pub heel_first: usize,
    /// lift-offs, and those from the ball alone
    pub liftoffs: usize,
    /// lift-offs from the ball alone
    pub ball_last: usize,
    /// the last sampled metabolic power [W] and the step count it belongs to (a recording at
    /// that step reuses it)
    pub power: (u64, f64),
}

/// A stance or swing phase shorter than this is chatter, not gait: the shortest human swing at
/// a run is about 0.3 s, and the paper's delays are 5-20 ms [s].
pub const SHORT_PHASE: f64 = 0.02;

/// Metabolic power of all muscles at the current state [W] (Umberger 2010, energy.rs).
pub fn metabolic_power(m: &Model, d: &Data) -> f64 {
    let sh = &m.muscle_shared;
    let mut p = 0.0;
    for side in 0..2 {
        for mi in 0..7 {
            let mp = &m.muscles[mi];
            let l_norm = d.l_ce[side][mi] * mp.inv_l_opt;
            let f_l = muscle::force_length(l_norm, sh);
            let f_pe = muscle::parallel_force(d.l_ce[side][mi], mp, sh);
            let active = d.act[side][mi] * mp.f_max * f_l;
            // contractile share of the fibre force: the CE and PE are scaled by f_V together (F5)
            let f_ce = (d.force[side][mi] + muscle::buffer_force(d.l_ce[side][mi], mp, sh)) * active / (active + f_pe);
            let mass = m.energy.muscle_mass(mp);
            p += crate::energy::muscle_power(&m.energy, mp, mass, m.energy.slow_twitch[mi], d.stim[side][mi], d.act[side][mi], l_norm, d.v_ce[side][mi], f_ce, f_l);
        }
    }
    p
}

impl Metrics {
    /// Accumulate one step of `dt`.
    pub fn update(&mut self, m: &Model, d: &Data, energy: bool) {
        let dt = m.sim.dt;
        if energy {
            // the power is smooth on the scale of the activation dynamics (10 ms), so a sample
            // every `sample_interval` holds its integral (docs/energy.md) at a fraction of the cost
            let k = ((m.energy.sample_interval / dt).round() as u64).max(1);
            // sampled at whole multiples of k steps, the instants a recording at the same rate takes
            if d.n_steps % k == 0 {
                let p = metabolic_power(m, d);
                self.power = (d.n_steps, p);
                self.energy += k as f64 * dt * p;
            }
        }
        let bw = m.body_weight();
        for side in 0..2 {
            for j in 0..3 {
                self.limit_torque += dt * d.tau_limit[side][j].abs();
            }
            let fy = d.contact[side][0].force[1] + d.contact[side][1].force[1];
            self.grf_excess += dt * ((fy - 1.5 * bw) / bw).max(0.0);
        }
        let th = theta_trunk(&d.q);
        if self.n == 0 {
            self.trunk_min = th;
            self.trunk_max = th;
        }
        self.trunk_min = self.trunk_min.min(th);
        self.trunk_max = self.trunk_max.max(th);
        self.trunk_sum += th;
        // gait-state quality: what a user should see when a set chatters or lands flat-footed
        for side in 0..2 {
            let st = d.ctrl.gait[side].stance;
            let now = [d.contact[side][0].force[1] > 0.0, d.contact[side][1].force[1] > 0.0];
            if self.n == 0 {
                // the run starts inside a phase: neither a change nor a landing
                self.stance[side] = st;
                self.loaded[side] = now;
                continue;
            }
            if st != self.stance[side] {
                if self.phase_start[side] > 0.0 && d.time - self.phase_start[side] < SHORT_PHASE {
                    self.short_phases += 1;
                }
                self.phase_start[side] = d.time;
                self.stance[side] = st;
            }
            let was = self.loaded[side];
            if !was[0] && !was[1] && (now[0] || now[1]) {
                self.touchdowns += 1;
                self.heel_first += (now[0] && !now[1]) as usize;
            }
            if (was[0] || was[1]) && !now[0] && !now[1] {
                self.liftoffs += 1;
                self.ball_last += (was[1] && !was[0]) as usize;
            }
            self.loaded[side] = now;
        }
        self.n += 1;
    }
}

/// Gait summary of a run (the keys of `summary.json`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    /// completed the requested duration without falling
    pub walked: bool,
    /// None, or why the run ended
    pub fall_reason: Option<String>,
    /// simulated time [s]
    pub sim_time: f64,
    /// forward travel of the HAT COM [m]
    pub distance: f64,
    /// distance / sim_time [m/s]
    pub mean_speed: f64,
    /// touchdowns after the start
    pub steps: usize,
    /// mean distance between the ankles at touchdown [m]
    pub step_length: f64,
    /// steps per minute
    pub cadence: f64,
    /// mean stance time / stride time
    pub stance_fraction: f64,
    /// mean stride time [s]
    pub stride_time: f64,
    /// integration steps taken
    pub n_steps: u64,
    /// muscle metabolic energy [J]; NaN when not computed
    pub metabolic_energy: f64,
    /// (muscle energy + basal) / (body weight * distance); NaN when not computed
    pub cost_of_transport: f64,
    /// integral of |joint-limit torque| [N m s]
    pub limit_torque: f64,
    /// integral of vertical GRF above 1.5 BW, both feet [BW s]
    pub grf_excess: f64,
    /// max - min trunk pitch [rad]
    pub trunk_excursion: f64,
    /// mean trunk pitch [rad]
    pub trunk_mean: f64,
    /// stance or swing phases of the controller's flag shorter than 20 ms (chatter)
    pub short_phases: usize,
    /// fraction of landings on the heel alone (1 for heel-to-toe walking; NaN without landings)
    pub heel_strike_fraction: f64,
    /// fraction of lift-offs from the ball alone (NaN without lift-offs)
    pub ball_off_fraction: f64,
}

/// Summarize a finished run.
pub fn summarize(m: &Model, d: &Data, duration: f64, mt: &Metrics, energy: bool) -> Summary {
    let ev = &d.events;
    let tds: Vec<&Event> = ev.iter().filter(|e| e.touchdown).collect();
    let steps = tds.len();
    let step_length = if steps > 0 { tds.iter().map(|e| e.x_ankle - e.x_ankle_other).sum::<f64>() / steps as f64 } else { 0.0 };
    let cadence = if steps >= 2 { (steps - 1) as f64 / (tds[steps - 1].t - tds[0].t) * 60.0 } else { 0.0 };
    // stride: touchdown to next touchdown of the same leg, with its lift-off between
    let (mut sf_sum, mut st_sum, mut n) = (0.0, 0.0, 0usize);
    for side in 0..2 {
        let es: Vec<&Event> = ev.iter().filter(|e| e.side == side).collect();
        for w in es.windows(3) {
            if w[0].touchdown && !w[1].touchdown && w[2].touchdown {
                let stride = w[2].t - w[0].t;
                sf_sum += (w[1].t - w[0].t) / stride;
                st_sum += stride;
                n += 1;
            }
        }
    }
    let distance = d.x_com() - d.x_com0;
    let sim_time = d.time;
    Summary {
        walked: d.status == Status::Running && sim_time >= duration - 0.5 * m.sim.dt,
        fall_reason: d.status.reason().map(String::from),
        sim_time,
        distance,
        mean_speed: if sim_time > 0.0 { distance / sim_time } else { 0.0 },
        steps,
        step_length,
        cadence,
        stance_fraction: if n > 0 { sf_sum / n as f64 } else { 0.0 },
        stride_time: if n > 0 { st_sum / n as f64 } else { 0.0 },
        n_steps: d.n_steps,
        metabolic_energy: if energy { mt.energy } else { f64::NAN },
        cost_of_transport: if energy && distance > 0.0 {
            (mt.energy + m.energy.basal_rate * m.total_mass() * sim_time) / (m.body_weight() * distance)
        } else {
            f64::NAN
        },
        limit_torque: mt.limit_torque,
        grf_excess: mt.grf_excess,
        trunk_excursion: mt.trunk_max - mt.trunk_min,
        trunk_mean: if mt.n > 0 { mt.trunk_sum / mt.n as f64 } else { 0.0 },
        short_phases: mt.short_phases,
        heel_strike_fraction: if mt.touchdowns > 0 { mt.heel_first as f64 / mt.touchdowns as f64 } else { f64::NAN },
        ball_off_fraction: if mt.liftoffs > 0 { mt.ball_last as f64 / mt.liftoffs as f64 } else { f64::NAN },
    }
}

/// Recorded channels, channel-major, preallocated for the whole run.
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// channel names
    pub names: Vec<String>,
    /// one column per channel
    pub columns: Vec<Vec<f64>>,
}

/// Names of the generalized coordinates.
pub const Q_NAMES: [&str; NQ] = ["x_hip", "y_hip", "psi_hat", "psi_thigh_l", "psi_shank_l", "psi_foot_l", "psi_thigh_r", "psi_shank_r", "psi_foot_r"];

impl Trajectory {
    /// Channel layout, with room for `n` samples.
    pub fn new(n: usize) -> Trajectory {
        let mut names: Vec<String> = vec!["time".into()];
        names.extend(Q_NAMES.iter().map(|s| format!("q_{}", s)));
        names.extend(Q_NAMES.iter().map(|s| format!("qd_{}", s)));
        for side in SIDES {
            for j in ["ankle", "knee", "hip"] {
                names.push(format!("phi_{}_{}", j, side));
            }
        }
        names.push("theta_trunk".into());
        for what in ["stim", "act", "force", "lce"] {
            for side in SIDES {
                for mname in MUSCLE_NAMES {
                    names.push(format!("{}_{}_{}", what, mname, side));
                }
            }
        }
        for side in SIDES {
            names.push(format!("grf_x_{}", side));
            names.push(format!("grf_y_{}", side));
        }
        for side in SIDES {
            names.push(format!("stance_{}", side));
        }
        names.push("x_com".into());
        for side in SIDES {
            for j in ["ankle", "knee", "hip"] {
                names.push(format!("tau_{}_{}", j, side));
            }
        }
        names.push("metabolic_power".into());
        let columns = names.iter().map(|_| Vec::with_capacity(n)).collect();
        Trajectory { names, columns }
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// True when no sample is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Drop the samples, keeping the room (a streamed recording reuses it).
    pub fn clear(&mut self) {
        for c in &mut self.columns {
            c.clear();
        }
    }

    /// Append the current sample. Kinematics and muscle forces are re-evaluated at the recorded
    /// state so every channel of a sample belongs to the same instant; stimulations are the ones
    /// held over the step that ended here, and ground forces the ones applied during it.
    pub fn record(&mut self, m: &Model, d: &Data, mt: &Metrics) {
        let mut kin = Kinematics::default();
        mechanics::kinematics(m, &d.q, &d.v, &mut kin);
        let mut force = [[0.0; 7]; 2];
        for side in 0..2 {
            for mi in 0..7 {
                let l_mtu = muscle::mtu_length(&m.muscles[mi], &kin.phi[side]);
                force[side][mi] = muscle::contraction(d.act[side][mi], d.l_ce[side][mi], l_mtu, &m.muscles[mi], &m.muscle_shared).force;
            }
        }
        let mut c = 0;
        let mut put = |x: f64, cols: &mut Vec<Vec<f64>>| {
            cols[c].push(x);
            c += 1;
        };
        let cols = &mut self.columns;
        put(d.time, cols);
        for i in 0..NQ {
            put(d.q[i], cols);
        }
        for i in 0..NQ {
            put(d.v[i], cols);
        }
        for side in 0..2 {
            for j in 0..3 {
                put(kin.phi[side][j], cols);
            }
        }
        put(theta_trunk(&d.q), cols);
        for arr in [&d.stim, &d.act, &force, &d.l_ce] {
            for side in 0..2 {
                for mi in 0..7 {
                    put(arr[side][mi], cols);
                }
            }
        }
        for side in 0..2 {
            let f = [d.contact[side][0].force, d.contact[side][1].force];
            put(f[0][0] + f[1][0], cols);
            put(f[0][1] + f[1][1], cols);
        }
        for side in 0..2 {
            put(if d.ctrl.gait[side].stance { 1.0 } else { 0.0 }, cols);
        }
        put(kin.com[0].pos(kin.hip)[0], cols);
        for side in 0..2 {
            for j in 0..3 {
                put(d.tau_muscle[side][j] + d.tau_limit[side][j], cols);
            }
        }
        // the energy integral sampled this very state at this step: the same value, computed once
        put(if mt.power.0 == d.n_steps && d.n_steps > 0 { mt.power.1 } else { metabolic_power(m, d) }, cols);
    }
}

/// Options for a rollout.
#[derive(Clone, Debug)]
pub struct RolloutOpts {
    /// simulated duration [s]
    pub duration: f64,
    /// record a trajectory
    pub record: bool,
    /// sample interval of the trajectory [s]; rounded to whole steps
    pub record_dt: f64,
    /// integrate metabolic energy (costs about a third of a step)
    pub energy: bool,
    /// set from outside (an interrupt) to stop the rollout within about a thousand steps
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

impl Default for RolloutOpts {
    fn default() -> Self {
        RolloutOpts { duration: 10.0, record: false, record_dt: 0.001, energy: false, cancel: None }
    }
}

impl RolloutOpts {
    /// `duration` seconds, nothing recorded, no energy.
    pub fn new(duration: f64) -> Self {
        RolloutOpts { duration, ..Default::default() }
    }
}

/// Result of a rollout.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// gait summary
    pub summary: Summary,
    /// trajectory, when recorded
    pub trajectory: Option<Trajectory>,
    /// final data
    pub data: Data,
}

/// One accepted step of a rollout: the scenario's pushes, [`step`], and the running metrics. Every
/// caller that steps a walk (rollouts here, the live walker of the web viewer) goes through this,
/// so that they walk the same walk.
#[inline]
pub fn advance(m: &Model, d: &mut Data, mt: &mut Metrics, sc: &crate::scenario::Scenario, energy: bool) {
    if !sc.pushes.is_empty() {
        d.f_ext_hat = sc.push_at(d.time);
    }
    step(m, d);
    if d.status != Status::Diverged {
        mt.update(m, d, energy);
    }
}

/// Simulate from the initial state for `opts.duration` or until a fall.
pub fn rollout(m: &Model, opts: &RolloutOpts) -> Outcome {
    rollout_with(m, opts, &crate::scenario::Scenario::default())
}

/// Simulate with a scenario's pushes and sensor noise (its terrain and delays are in `m` already,
/// see [`crate::scenario::Scenario::apply`]).
pub fn rollout_with(m: &Model, opts: &RolloutOpts, sc: &crate::scenario::Scenario) -> Outcome {
    run(m, opts, sc, None)
}

/// [`rollout_with`] whose recording is handed to `sink` every `chunk` samples (and the rest at the
/// end), so that memory stays flat however long the walk: the outcome has no trajectory. A sink
/// that returns false stops the walk (`Interrupted`), as a failed write must.
pub fn rollout_streamed(m: &Model, opts: &RolloutOpts, sc: &crate::scenario::Scenario, chunk: usize, sink: &mut dyn FnMut(&Trajectory) -> bool) -> Outcome {
    run(m, opts, sc, Some((chunk.max(1), sink)))
}

fn run(m: &Model, opts: &RolloutOpts, sc: &crate::scenario::Scenario, mut stream: Option<(usize, &mut dyn FnMut(&Trajectory) -> bool)>) -> Outcome {
    let mut d = Data::with_scenario(m, sc);
    d.reserve_events(opts.duration);
    let n_total = (opts.duration / m.sim.dt).round() as u64;
    let every = ((opts.record_dt / m.sim.dt).round() as u64).max(1);
    let samples = (n_total / every) as usize + 2;
    let capacity = stream.as_ref().map_or(samples, |(c, _)| samples.min(*c));
    let mut traj = if opts.record { Some(Trajectory::new(capacity)) } else { None };
    let mut mt = Metrics::default();
    if let Some(t) = traj.as_mut() {
        t.record(m, &d, &mt);
    }
    while d.n_steps < n_total && d.status == Status::Running {
        advance(m, &mut d, &mut mt, sc, opts.energy);
        if d.n_steps % 1024 == 0 && opts.cancel.as_ref().is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed)) {
            d.status = Status::Interrupted;
        }
        if d.n_steps % every == 0 && d.status != Status::Diverged {
            if let Some(t) = traj.as_mut() {
                t.record(m, &d, &mt);
                if let Some((chunk, sink)) = stream.as_mut() {
                    if t.len() >= *chunk {
                        if !sink(t) {
                            d.status = Status::Interrupted;
                        }
                        t.clear();
                    }
                }
            }
        }
    }
    if let (Some((_, sink)), Some(t)) = (stream.as_mut(), traj.as_mut()) {
        if t.len() > 0 && !sink(t) && d.status == Status::Running {
            d.status = Status::Interrupted;
        }
        traj = None;
    }
    let summary = summarize(m, &d, opts.duration, &mt, opts.energy);
    Outcome { summary, trajectory: traj, data: d }
}
