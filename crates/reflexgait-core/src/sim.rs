//! Simulation: `Data` (all mutable state), one accepted step, rollouts and summaries.
//!
//! One step at time t_n ([`step`]), stage by stage, each in the module named for it:
//!   1. `mechanics::kinematics` of q_n, v_n;
//!   2. `contact::prepare` (A.4) and `limits::prepare` (A.3): spring parts explicit, damping parts
//!      kept per point and per limit for the implicit solve;
//!   3. `muscle::forces` and fiber velocities from the muscle states (B.3);
//!   4. `sensors::sense` into the delay lines, then `ControllerData::evaluate`: gait state and
//!      reflex stimulations (C), from the Model's compiled controller;
//!   5. `events::step_events`: debounced touchdowns and lift-offs;
//!   6. `integrate::solve`: (M + dt D) v_{n+1} = M v_n + dt Q with the active set of contact points
//!      and limits, then `integrate::advance`: q_{n+1} = q_n + dt v_{n+1} (semi-implicit Euler);
//!   7. `limits::applied` and `contact::latch` (stick-slip), then `muscle::advance_states`:
//!      activation (exact for a held stimulation) and fiber length (explicit sub-steps);
//!   8. `termination`: a fall, or a non-finite value anywhere.
//!
//! The per-step scratch of each stage (contact `PointStep`s, `Limits`, the generalized forces) lives
//! on the stack of `step`; `Data` holds the state and what the recording and bindings read.
//! Every memory (delays, activations, fiber lengths, gait state, latches) advances exactly once
//! per accepted step, never per force evaluation (reference E.3).

use crate::contact::{self, PointStep};
pub use crate::contact::ContactPoint;
use crate::controller::{sensor, ControllerData};
use crate::mechanics::{self, Kinematics, LEG_DOF, NQ};
use crate::{integrate, limits, sensors};
use crate::model::{Model, MUSCLE_NAMES, SIDES};
use crate::muscle;
use crate::math::{at_least, at_most};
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
    /// no foot on the ground for longer than [`FLIGHT_MAX`]: thrown, not walking
    Airborne,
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
            Status::Airborne => Some("airborne"),
            Status::Diverged => Some("diverged"),
            Status::Interrupted => Some("interrupted"),
        }
    }
}

pub use crate::events::{Event, EVENT_DEBOUNCE, EVENT_THRESHOLD};
use crate::events::EventLeg;

/// Everything that changes during a simulation. Built by [`Data::new`]; `step` allocates nothing.
/// A `Data` keeps what it derived from the Model it was built for: the muscle constants by slot,
/// the activation decay and the energy sampling. A walk may go on with another Model that has the
/// same muscles, step and energy model (the viewer's live gains, terrain and pushes do);
/// `ControllerData::fits` checks the controller's delays, and a debug build the muscles.
#[derive(Clone, Debug)]
pub struct Data {
    /// time [s]
    pub time: f64,
    /// steps taken
    pub n_steps: u64,
    /// steps whose active set of contact points and limits did not settle within
    /// `integrate::MAX_ACTIVE_SET_PASSES` (each took its last solution)
    pub unsettled_steps: u64,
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
    /// the last time a foot was on the ground, as the stance sensor reports it [s]
    pub t_on_ground: f64,
    /// gait events so far
    pub events: Vec<Event>,
    ev: [EventLeg; 2],
    /// HAT COM x at the start [m]
    pub x_com0: f64,
    /// external force on the HAT COM [N] (zero unless a caller sets it)
    pub f_ext_hat: [f64; 2],
    /// Gaussian sensor noise: standard deviation and generator (None: no noise)
    pub noise: Option<(f64, rand_chacha::ChaCha8Rng)>,
    // scratch of the solve stage: the mass matrix, which `integrate::solve` writes whole each step
    mm: [[f64; NQ]; NQ],
    // constants of this walk's step: the activation decay exp(-dt/tau_act) of
    // `muscle::advance_states`, and the steps between samples of the metabolic power
    decay: f64,
    energy_every: u64,
    // the muscles' constants by slot, for the muscle stage's lanes
    lanes: muscle::MuscleLanes,
    // the last step's active set, where the next starts
    unilateral: integrate::Unilateral,
}

pub use crate::mechanics::theta_trunk;

impl Data {
    /// Initial state (A.5) with fiber lengths in static equilibrium (F15), and the sensor noise
    /// generator of the model's disturbances.
    pub fn new(m: &Model) -> Data {
        let mut d = Data {
            time: 0.0,
            n_steps: 0,
            unsettled_steps: 0,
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
            contact: [[ContactPoint { sliding: true, x0: 0.0, force: [0.0; 2], face: false, tread: false }; 2]; 2],
            tau_limit: [[0.0; 3]; 2],
            tau_muscle: [[0.0; 3]; 2],
            ctrl: ControllerData::new(&m.compiled),
            foot_on: [false; 2],
            status: Status::Running,
            t_on_ground: 0.0,
            events: Vec::with_capacity(256),
            ev: [EventLeg::default(); 2],
            x_com0: 0.0,
            f_ext_hat: [0.0; 2],
            noise: None,
            mm: [[0.0; NQ]; NQ],
            decay: crate::math::exp(-m.sim.dt / m.muscle_shared.tau_act),
            energy_every: ((m.energy.sample_interval / m.sim.dt).round() as u64).max(1),
            lanes: muscle::MuscleLanes::new(m),
            unilateral: integrate::Unilateral::default(),
        };
        d.set_initial_pose(m);
        let dist = &m.disturbances;
        if dist.sensor_noise > 0.0 {
            use rand::SeedableRng;
            d.noise = Some((dist.sensor_noise, rand_chacha::ChaCha8Rng::seed_from_u64(dist.noise_seed)));
        }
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
        self.x_com0 = self.x_com(m);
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
        self.ctrl.reset(&m.compiled, &s);
        for side in 0..2 {
            for mi in 0..7 {
                let ev = muscle::contraction(self.act[side][mi], self.l_ce[side][mi], self.l_mtu[side][mi], &m.muscles[mi], &m.muscle_shared);
                self.force[side][mi] = ev.force;
                self.f_norm[side][mi] = ev.f_norm;
            }
        }
    }

    /// Why the initial state cannot start on this model's terrain, if it cannot: the stance foot
    /// is set flat at the ground's height under its ankle (A.5 is a start on level ground), so
    /// the ground under both its contact points must be that height, and the swing foot must be
    /// above the ground. A feature under the start would otherwise hold a point tens of mm deep
    /// from the first step.
    pub fn start_problem(m: &Model) -> Option<String> {
        if m.terrain.is_level() {
            return None; // the common case, and every load passes here: no initial state needed
        }
        let d = Data::new(m);
        let (st, sw) = (m.init.stance_side, 1 - m.init.stance_side);
        let ground = m.terrain.height(0.0);
        let at = |side: usize, p: usize| d.kin.contact[side][p].pos(d.kin.hip);
        let (heel, ball) = (at(st, 0)[0].min(at(st, 1)[0]), at(st, 0)[0].max(at(st, 1)[0]));
        let (lo, hi) = m.terrain.extremes(heel, ball);
        if hi - ground > START_LEVEL_TOL || ground - lo > START_LEVEL_TOL {
            // the place it names is at or after the ball, rounded up to the mm it is printed to
            // (a millionth of a mm below a whole mm is that mm)
            let after = (ball * 1e3 - 1e-6).ceil() / 1e3;
            return Some(format!(
                "the walk starts with the stance foot flat on level ground from x = {:.3} to {:.3} m, where this ground runs from {:.1} to {:.1} mm around the {:.1} mm under the ankle; begin terrain features after x = {:.3} m, the ball",
                heel, ball, 1e3 * lo, 1e3 * hi, 1e3 * ground, after
            ));
        }
        // the swing foot may start below the level (an initial pose of the user's, whose foot
        // the first step lifts, as on flat ground), but not inside ground raised above it
        for p in 0..2 {
            let pos = at(sw, p);
            let h = m.terrain.height(pos[0]);
            if h - ground > START_LEVEL_TOL && h > pos[1] {
                let after = at(sw, 0)[0].max(at(sw, 1)[0]) + 0.05;
                return Some(format!(
                    "the swing foot starts inside this ground: at x = {:.3} m it rises to {:.1} mm, {:.1} mm above the foot's point there; begin raised terrain after x = {:.2} m",
                    pos[0], 1e3 * h, 1e3 * (h - pos[1]), after
                ));
            }
        }
        None
    }

    /// Reserve room for the gait events of a run of `duration` seconds, so stepping never allocates.
    pub fn reserve_events(&mut self, duration: f64) {
        self.events.reserve((duration * 8.0) as usize + 16);
    }

    /// HAT COM x [m] of the present state (from `q`: the step's kinematics are of the state
    /// before it).
    pub fn x_com(&self, m: &Model) -> f64 {
        mechanics::hat_com_x(m, &self.q)
    }
}

/// How far the ground under the starting stance foot may depart from level [m]: a mm, small
/// against the few mm the loaded foot starts sunk by.
const START_LEVEL_TOL: f64 = 1e-3;

/// Advance one accepted step of `m.sim.dt`. Sets `d.status` on a fall or divergence.
pub fn step(m: &Model, d: &mut Data) {
    let dt = m.sim.dt;
    mechanics::kinematics(m, &d.q, &d.v, &mut d.kin);
    let k = &d.kin;
    // generalized forces of the explicit parts, added stage by stage
    let mut qf = [0.0; NQ];

    // ground contact (A.4) and soft joint limits (A.3): springs explicit, dampers implicit
    let mut pts = [[PointStep::default(); 2]; 2];
    let leg_fy = contact::prepare(m, k, &d.v, &d.contact, &mut pts);
    let mut lims = limits::prepare(m, k);

    // muscles (B.3-B.4)
    muscle::forces(m, &d.lanes, k, &d.act, &d.l_ce, muscle::StageOut { l_mtu: &mut d.l_mtu, force: &mut d.force, f_norm: &mut d.f_norm, v_ce: &mut d.v_ce, tau: &mut d.tau_muscle });
    mechanics::apply_joint_torques(&d.tau_muscle, &mut qf);

    // sensors, gait state, reflexes (C)
    sensors::sense(m, k, &d.q, &d.v, &d.f_norm, &d.l_ce, &leg_fy, &mut d.foot_on, &mut d.noise, &mut d.ctrl);
    d.ctrl.evaluate(&m.compiled, &mut d.stim);

    crate::events::step_events(k, &leg_fy, m.body_weight(), d.time, &mut d.ev, &mut d.events);

    // external force on the HAT
    if d.f_ext_hat != [0.0, 0.0] {
        k.com[0].apply(d.f_ext_hat, &mut qf);
    }

    // the rigid body, implicitly, with the active set of contact points and limits
    let Some((v_new, settled)) = integrate::solve(m, k, &mut d.mm, &d.v, &mut qf, &mut pts, &mut lims, &mut d.unilateral) else {
        d.status = Status::Diverged;
        return;
    };
    d.unsettled_steps += u64::from(!settled);
    integrate::advance(dt, v_new, &mut d.q, &mut d.v);
    d.tau_limit = limits::applied(&lims, &d.v);
    contact::latch(m, k, &d.v, &pts, &mut d.contact);
    // the joint angles at the step's end, which only fiber sub-steps read (phi is linear in q)
    let phi_end = if m.sim.fiber_substeps > 1 { [mechanics::interior_angles(&d.q, 0), mechanics::interior_angles(&d.q, 1)] } else { d.kin.phi };
    muscle::advance_states(m, &d.stim, d.decay, &d.l_mtu, &phi_end, &d.v_ce, &mut d.act, &mut d.l_ce);

    d.n_steps += 1;
    // time from the step count, so long runs do not accumulate rounding
    d.time = d.n_steps as f64 * dt;
    if d.foot_on[0] || d.foot_on[1] {
        d.t_on_ground = d.time;
    }
    d.status = termination(m, d);
}

/// Whether every value is finite: below 2^1024, which Inf and NaN (all exponent bits set) are not.
#[inline]
fn all_finite(xs: &[f64]) -> bool {
    all_below_pow2::<1024>(xs)
}

/// Whether every value is below 2^`E` in magnitude (and finite). Adding 2^63 - (1023 + E) << 52
/// to the exponent field carries into the sign bit exactly for the fields of 2^`E` and above:
/// one integer add and OR per value, which vectorizes, where a chain of `is_finite` early exits
/// cost about 480 instructions a step.
#[inline]
fn all_below_pow2<const E: u64>(xs: &[f64]) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    let add = (1u64 << 63) - ((1023 + E) << 52);
    let carry = xs.iter().fold(0u64, |acc, x| acc | (x.to_bits() & EXP).wrapping_add(add));
    carry >> 63 == 0
}

/// The speed [m/s, rad/s] at and above which a generalized velocity counts as diverged: no
/// segment of a walker, falling or pushed, moves at 128 m/s or turns at 128 rad/s (about 20
/// turns a second), but an unstable step (a stiff edited contact at a long step, say) gets there
/// within a few steps while every value is still finite, and would end as an ordinary fall.
pub const SPEED_DIVERGED: f64 = 128.0;
const SPEED_DIVERGED_EXP: u64 = 7; // 2^7 = SPEED_DIVERGED

/// The longest time with no foot on the ground that a walk survives [s]. Walking has no flight
/// phase, and running's lasts about 0.1 s; a body that stays up for a second was thrown (a
/// scenario's push), and its distance is not walked.
pub const FLIGHT_MAX: f64 = 1.0;

/// Whether the walk goes on after this step: a fall, or a non-finite value anywhere.
#[inline]
fn termination(m: &Model, d: &Data) -> Status {
    // NaN can hide from the body state: min/max clamps turn a NaN stimulation into a bound, so the
    // muscle states and this step's sensor row (the controller's inputs) are checked as well
    if !(all_finite(&d.q)
        && all_below_pow2::<SPEED_DIVERGED_EXP>(&d.v)
        && all_finite(d.act.as_flattened())
        && all_finite(d.l_ce.as_flattened())
        && all_finite(d.stim.as_flattened())
        && all_finite(d.ctrl.newest()))
    {
        return Status::Diverged;
    }
    let hip_h = d.q[1] - m.terrain.height(d.q[0]);
    if hip_h < m.sim.hip_height_min {
        Status::HipTooLow
    } else if theta_trunk(&d.q).abs() > m.sim.trunk_pitch_max {
        Status::TrunkPitch
    } else if d.time - d.t_on_ground > FLIGHT_MAX {
        Status::Airborne
    } else {
        d.status.clone()
    }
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
    // a^0.6 of the fourteen effective activations at once (energy::muscle_power_at)
    let mut a = [1.0; 16];
    for side in 0..2 {
        for mi in 0..7 {
            a[side * 7 + mi] = crate::energy::effective_activation(d.stim[side][mi], d.act[side][mi]);
        }
    }
    let ln_a = crate::math::log_lanes(&a);
    let a06 = crate::math::exp_lanes(&ln_a.map(|l| 0.6 * l));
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
            let mass = m.energy.muscle_mass(mp.f_max, mp.l_opt);
            let (ai, a06i) = (a[side * 7 + mi], a06[side * 7 + mi]);
            p += crate::energy::muscle_power_at(&m.energy, mp.l_opt, mp.v_max, mass, m.energy.slow_twitch[mi], ai, a06i, l_norm, d.v_ce[side][mi], f_ce, f_l);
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
            let k = d.energy_every;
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
            self.grf_excess += dt * at_least((fy - 1.5 * bw) / bw, 0.0);
        }
        let th = theta_trunk(&d.q);
        if self.n == 0 {
            self.trunk_min = th;
            self.trunk_max = th;
        }
        self.trunk_min = at_most(th, self.trunk_min);
        self.trunk_max = at_least(th, self.trunk_max);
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
    /// mean distance between the ankles at touchdown [m]; NaN without a step
    pub step_length: f64,
    /// steps per minute; NaN with fewer than two steps
    pub cadence: f64,
    /// mean stance time / stride time; NaN without a whole stride
    pub stance_fraction: f64,
    /// mean stride time [s]; NaN without a whole stride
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
    // a measure the walk gives no sample of is NaN (null in JSON), as the heel-strike fraction
    // is: a 0 would read as a measured value (a stance of 0 % in a walk that took steps)
    let step_length = if steps > 0 { tds.iter().map(|e| e.x_ankle - e.x_ankle_other).sum::<f64>() / steps as f64 } else { f64::NAN };
    let cadence = if steps >= 2 { (steps - 1) as f64 / (tds[steps - 1].t - tds[0].t) * 60.0 } else { f64::NAN };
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
    let distance = d.x_com(m) - d.x_com0;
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
        stance_fraction: if n > 0 { sf_sum / n as f64 } else { f64::NAN },
        stride_time: if n > 0 { st_sum / n as f64 } else { f64::NAN },
        n_steps: d.n_steps,
        metabolic_energy: if energy { mt.energy } else { f64::NAN },
        cost_of_transport: if energy && distance > 0.0 {
            crate::energy::cost_of_transport(mt.energy, m.energy.basal_rate, m.total_mass(), m.gravity, sim_time, distance)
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
    /// held over the step that ended here, and ground forces and joint torques the ones applied
    /// during it (so a joint's power, torque times the recorded joint velocity, is the step's work rate).
    pub fn record(&mut self, m: &Model, d: &Data, mt: &Metrics) {
        // only what a sample needs of the kinematics: the joint angles (linear in q) and the HAT's
        // x; and of the muscles their force, the tendon's (B.3)
        let phi = [mechanics::interior_angles(&d.q, 0), mechanics::interior_angles(&d.q, 1)];
        let mut force = [[0.0; 7]; 2];
        for side in 0..2 {
            for mi in 0..7 {
                let mp = &m.muscles[mi];
                force[side][mi] = muscle::series_force(muscle::mtu_length(mp, &phi[side]) - d.l_ce[side][mi], mp, &m.muscle_shared);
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
                put(phi[side][j], cols);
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
        put(mechanics::hat_com_x(m, &d.q), cols);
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
    /// simulated duration [s], rounded to a whole number of steps (at least one when > 0)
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

/// Simulate a scenario on `base` ([`crate::scenario::Scenario::apply`], then [`rollout`]).
pub fn rollout_scenario(base: &Model, opts: &RolloutOpts, sc: &crate::scenario::Scenario) -> crate::error::Result<Outcome> {
    Ok(rollout(&sc.apply(base)?, opts))
}

/// One accepted step of a rollout: the model's pushes, [`step`], and the running metrics. Every
/// caller that steps a walk (rollouts here, the live walker of the web viewer) goes through this,
/// so that they walk the same walk.
#[inline]
pub fn advance(m: &Model, d: &mut Data, mt: &mut Metrics, energy: bool) {
    if !m.disturbances.pushes.is_empty() {
        d.f_ext_hat = m.disturbances.push_at(d.time);
    }
    step(m, d);
    if d.status != Status::Diverged {
        mt.update(m, d, energy);
    }
}

/// Simulate from the initial state for `opts.duration` or until a fall, with the model's
/// disturbances (a scenario's, once applied).
pub fn rollout(m: &Model, opts: &RolloutOpts) -> Outcome {
    run(m, opts, None)
}

/// [`rollout`] whose recording is handed to `sink` every `chunk` samples (and the rest at the
/// end), so that memory stays flat however long the walk: the outcome has no trajectory. A sink
/// that returns false stops the walk (`Interrupted`), as a failed write must.
pub fn rollout_streamed(m: &Model, opts: &RolloutOpts, chunk: usize, sink: &mut dyn FnMut(&Trajectory) -> bool) -> Outcome {
    run(m, opts, Some((chunk.max(1), sink)))
}

/// The steps a walk of `duration` [s] takes: a whole number, and at least one for any time given,
/// so that every walk has a summary of something walked.
pub fn steps_in(m: &Model, duration: f64) -> u64 {
    ((duration / m.sim.dt).round() as u64).max(u64::from(duration > 0.0))
}

/// A streamed rollout's sink: every how many samples it is called, and the call (false stops the walk).
type Stream<'s> = (usize, &'s mut dyn FnMut(&Trajectory) -> bool);

fn run(m: &Model, opts: &RolloutOpts, mut stream: Option<Stream>) -> Outcome {
    let mut d = Data::new(m);
    d.reserve_events(opts.duration);
    let n_total = steps_in(m, opts.duration);
    let every = ((opts.record_dt / m.sim.dt).round() as u64).max(1);
    let samples = (n_total / every) as usize + 2;
    let capacity = stream.as_ref().map_or(samples, |(c, _)| samples.min(*c));
    let mut traj = if opts.record { Some(Trajectory::new(capacity)) } else { None };
    let mut mt = Metrics::default();
    if let Some(t) = traj.as_mut() {
        t.record(m, &d, &mt);
    }
    while d.n_steps < n_total && d.status == Status::Running {
        advance(m, &mut d, &mut mt, opts.energy);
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
        if !t.is_empty() && !sink(t) && d.status == Status::Running {
            d.status = Status::Interrupted;
        }
        traj = None;
    }
    let summary = summarize(m, &d, opts.duration, &mt, opts.energy);
    Outcome { summary, trajectory: traj, data: d }
}

#[cfg(test)]
mod finite_tests {
    #[test]
    fn all_below_pow2_is_a_bound_on_the_magnitude() {
        use super::{all_below_pow2, SPEED_DIVERGED, SPEED_DIVERGED_EXP};
        assert_eq!(2f64.powi(SPEED_DIVERGED_EXP as i32), SPEED_DIVERGED);
        let below = [0.0, -0.0, 1.0, -127.999, 127.99999999999999, f64::MIN_POSITIVE, 1e-300, 5e-324, -5e-324];
        let not = [128.0, -128.0, 190.0, 1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN];
        assert!(all_below_pow2::<SPEED_DIVERGED_EXP>(&below));
        for x in not {
            assert!(!all_below_pow2::<SPEED_DIVERGED_EXP>(&[1.0, x, 2.0]), "{}", x);
        }
    }

    #[test]
    fn all_finite_is_is_finite_for_every_kind_of_value() {
        let finite = [0.0, -0.0, 1.0, -1.0, f64::MAX, f64::MIN, f64::MIN_POSITIVE, 5e-324, -5e-324, 1e308];
        let not = [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN, f64::from_bits(0x7ff0_0000_0000_0001)];
        assert!(super::all_finite(&finite) && super::all_finite(&[]));
        for x in not {
            for i in 0..=finite.len() {
                let mut v = finite.to_vec();
                v.insert(i, x);
                assert!(!super::all_finite(&v), "{x} at {i}");
            }
        }
    }
}

#[cfg(test)]
mod active_set_start_tests {
    use super::{step, Data, Status};
    use crate::builtin;

    /// Starting each step's active set where the last one ended (`integrate::Unilateral`) must
    /// reach the set that starting with every penetrating element inside reached: bitwise the
    /// same state after every step, for every shipped set, on flat ground and on every shipped
    /// scenario (rough ground, steps, slopes and pushes change the contacts most).
    #[test]
    fn the_last_steps_set_as_a_start_walks_bitwise_as_the_full_set() {
        let mut walks = 0;
        for c in builtin::controllers() {
            for p in builtin::params(&c) {
                let base = crate::load(None, &c, Some(&p), &[]).unwrap();
                let mut models = vec![("flat".to_string(), base.clone())];
                for s in builtin::scenarios() {
                    let text = builtin::get(&format!("scenarios/{}.toml", s)).unwrap();
                    let sc = crate::scenario::Scenario::from_text(&s, text).unwrap();
                    models.push((s.clone(), sc.apply(&base).unwrap()));
                }
                for (name, m) in &models {
                    let (mut warm, mut cold) = (Data::new(m), Data::new(m));
                    for _ in 0..(4.0 / m.sim.dt) as usize {
                        if warm.status != Status::Running {
                            break;
                        }
                        step(m, &mut warm);
                        cold.unilateral = Default::default();
                        step(m, &mut cold);
                        let same = warm.q.iter().chain(&warm.v).zip(cold.q.iter().chain(&cold.v)).all(|(a, b)| a.to_bits() == b.to_bits());
                        assert!(same && warm.status == cold.status, "{}/{} on {}: the states part at t = {} s", c, p, name, warm.time);
                    }
                    walks += 1;
                }
            }
        }
        assert!(walks >= 50, "{} walks", walks);
    }

    /// A step whose active set does not settle keeps its last pass's solution, and which that is
    /// depends on where the passes began: such a step is solved again from the full start. The
    /// shipped walks have no such step, so these are walks of random sets (each free value
    /// within +-60 % of the `paper` set's, which does not change, within its bounds; every third
    /// walk pushed at 1.5 s), picked from the generator's walks (1000 of gh2010, then appendix_d's)
    /// as the ones whose warm and full starts parted at such a step before it was solved again.
    #[test]
    fn a_step_that_does_not_settle_is_the_full_starts_step() {
        use rand::{Rng, SeedableRng};
        let picked = [("gh2010", 1000, [30, 586, 682]), ("appendix_d", 2069, [1138, 1949, 2068])];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut unsettled = Vec::new();
        for (c, draws, walks) in picked {
            let base = crate::load(None, c, Some("paper"), &[]).unwrap();
            for i in 0..draws {
                let spec = &base.controller.spec;
                let values: Vec<(usize, f64)> = (0..spec.params.len()).filter(|&pi| spec.params[pi].free).map(|pi| (pi, rng.gen_range(-1.0..1.0))).collect();
                let push = (i % 3 == 1).then(|| [rng.gen_range(-400.0..400.0), rng.gen_range(-400.0..400.0)]);
                if !walks.contains(&i) {
                    continue;
                }
                let mut m = base.clone();
                for (pi, r) in values {
                    let p = &spec.params[pi];
                    m.set_value("<test>", &p.name, (base.controller.values[pi] * (1.0 + 0.6 * r)).clamp(p.min, p.max)).unwrap();
                }
                if let Some(force) = push {
                    m.disturbances.pushes.push(crate::disturbance::Push { time: 1.5, duration: 0.2, force });
                }
                let (mut warm, mut cold) = (Data::new(&m), Data::new(&m));
                for _ in 0..(6.0 / m.sim.dt) as usize {
                    if warm.status != Status::Running {
                        break;
                    }
                    step(&m, &mut warm);
                    cold.unilateral = Default::default();
                    step(&m, &mut cold);
                    let same = warm.q.iter().chain(&warm.v).zip(cold.q.iter().chain(&cold.v)).all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(same && warm.status == cold.status, "{} walk {}: the states part at t = {} s", c, i, warm.time);
                }
                assert_eq!(warm.unsettled_steps, cold.unsettled_steps, "{} walk {}", c, i);
                unsettled.push(warm.unsettled_steps);
            }
        }
        // the walks still have the steps they were picked for (else pick again with the
        // generator above, from walks whose warm and full starts part without the second solve)
        assert!(unsettled.len() == 6 && unsettled.iter().all(|&n| n > 0), "unsettled steps per walk: {:?}", unsettled);
    }
}
