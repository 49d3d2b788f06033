//! Reflex rules against stimulations computed by hand from the reference equations (gh2010.md C.1-C.5)
//! and the paper gains (C.2), for hand-written sensory states held constant until every delay line
//! has filled; plus delay lines, phase logic and the stimulation clamp.

use reflexgait_core::controller::{sensor, Compiled, Controller, ControllerData, ControllerSpec, LegGait};
use std::sync::Arc;
use reflexgait_core::model::{Model, ModelSource};

const SOL: usize = 0;
const TA: usize = 1;
const GAS: usize = 2;
const VAS: usize = 3;
const HAM: usize = 4;
const GLU: usize = 5;
const HFL: usize = 6;
const L: usize = 0;
const R: usize = 1;

// delays in steps of the tests' dt = 0.5 ms (C.1); the tests fix the step so that they count in
// whole steps whatever the model's default
const T_L: usize = 40;
const T_M: usize = 20;
const T_S: usize = 10;
const STANCE_DELAY: usize = 20;
// [gait] stance_debounce = 10 ms at this step
const STANCE_DEBOUNCE: usize = 20;

/// Enough constant pushes to fill the longest delay line (20 ms = 40 steps) and the stance flag.
const FILL: usize = 60;

fn model(ctrl: &str) -> Model {
    // the equations are checked with Table I's values as printed (k_bw = 1.2)
    let set = if ctrl == "gh2010" { "paper-literal" } else { "paper" };
    reflexgait_core::load(None, ctrl, Some(set), &[]).expect("model loads").with_dt(0.0005).expect("0.5 ms divides the delays")
}

fn ctrl(m: &Model) -> Ctl {
    assert_eq!(m.sim.dt, 0.0005, "delays in steps assume dt = 0.5 ms");
    Ctl { p: m.compiled.clone(), mem: ControllerData::new(&m.compiled) }
}

/// A walk's controller memory with the Model's compiled controller it runs on, as `step` pairs them.
struct Ctl {
    p: Arc<Compiled>,
    mem: ControllerData,
}

impl Ctl {
    fn reset(&mut self, s: &S) {
        self.mem.reset(&self.p, s);
    }
    fn step(&mut self, s: &S, stim: &mut [[f64; 7]; 2]) {
        self.mem.step(&self.p, s, stim);
    }
    fn delayed(&self, sensor: usize, delay_steps: usize) -> Option<f64> {
        self.mem.delayed(&self.p, sensor, delay_steps)
    }
}

impl std::ops::Deref for Ctl {
    type Target = ControllerData;
    fn deref(&self) -> &ControllerData {
        &self.mem
    }
}

type S = [f64; sensor::N];

fn set(s: &mut S, side: usize, ch: usize, v: f64) {
    s[side * sensor::PER_LEG + ch] = v;
}

fn get(s: &S, side: usize, ch: usize) -> f64 {
    s[side * sensor::PER_LEG + ch]
}

/// A plausible sensory state: left foot in contact, right foot in the air; every signal nonzero.
fn base() -> S {
    let mut s = [0.0; sensor::N];
    for side in 0..2 {
        for (m, f) in [0.3, 0.2, 0.2, 0.4, 0.3, 0.25, 0.1].iter().enumerate() {
            set(&mut s, side, sensor::force(m), *f);
        }
        for (m, l) in [1.0, 0.9, 1.0, 1.0, 0.8, 1.0, 0.9].iter().enumerate() {
            set(&mut s, side, sensor::length(m), *l);
        }
        set(&mut s, side, sensor::KNEE_ANGLE, 2.9);
        set(&mut s, side, sensor::KNEE_VEL, 0.5);
    }
    set(&mut s, L, sensor::LOAD, 0.8);
    set(&mut s, R, sensor::LOAD, 0.3);
    set(&mut s, L, sensor::CONTACT, 1.0);
    set(&mut s, R, sensor::CONTACT, 0.0);
    s[sensor::THETA] = 0.2;
    s[sensor::THETA_DOT] = 0.1;
    s
}

/// reset with `s`, then `n` steps holding it.
fn hold(cd: &mut Ctl, s: &S, n: usize) -> [[f64; 7]; 2] {
    cd.reset(s);
    let mut stim = [[0.0; 7]; 2];
    for _ in 0..n {
        cd.step(s, &mut stim);
    }
    stim
}

fn steps(cd: &mut Ctl, s: &S, n: usize) -> [[f64; 7]; 2] {
    let mut stim = [[0.0; 7]; 2];
    for _ in 0..n {
        cd.step(s, &mut stim);
    }
    stim
}

fn assert_stim(got: &[f64; 7], want: &[f64; 7], what: &str) {
    for m in 0..7 {
        assert!((got[m] - want[m]).abs() <= 1e-12, "{}: muscle {} got {} want {}\n got  {:?}\n want {:?}", what, m, got[m], want[m], got, want);
    }
}

fn pos(x: f64) -> f64 {
    x.max(0.0)
}

fn clamp(x: f64) -> f64 {
    x.clamp(0.01, 1.0)
}

// ------------------------------------------------------------------ independent oracles of C.3 / C.5
// `d(ch, k)` is the value of channel `ch` pushed exactly k steps ago (None before the line filled:
// the term then contributes nothing). Paper gains of C.2 written out as literals.

type Hist<'a> = &'a dyn Fn(usize, usize) -> Option<f64>;

fn pd_terms(d: Hist, side: usize, kp_share: f64) -> Option<(f64, f64)> {
    let o = side * sensor::PER_LEG;
    match (d(sensor::THETA, T_S), d(sensor::THETA_DOT, T_S), d(o + sensor::LOAD, T_S)) {
        (Some(th), Some(thd), Some(load)) => Some((kp_share * 1.91 * (th - 0.105) + 0.25 * thd, 1.2 * load)),
        _ => None,
    }
}

fn gh2010_oracle(d: Hist, side: usize, g: &LegGait) -> [f64; 7] {
    let o = side * sensor::PER_LEG;
    let oc = (1 - side) * sensor::PER_LEG;
    let f = |m: usize, k: usize| d(o + sensor::force(m), k);
    let l = |m: usize, k: usize| d(o + sensor::length(m), k);
    let ds = if g.trailing { 1.0 } else { 0.0 };
    let mut s = [0.0; 7];
    if g.stance {
        s[SOL] = 0.01 + f(SOL, T_L).map_or(0.0, |x| 1.2 * x);
        s[TA] = 0.01 + l(TA, T_L).map_or(0.0, |x| 1.1 * pos(x - 0.71)) - f(SOL, T_L).map_or(0.0, |x| 0.3 * x);
        s[GAS] = 0.01 + f(GAS, T_L).map_or(0.0, |x| 1.1 * x);
        let knee = match (d(o + sensor::KNEE_ANGLE, T_M), d(o + sensor::KNEE_VEL, T_M)) {
            (Some(p), Some(pd)) if p > 2.97 && pd > 0.0 => 2.0 * (p - 2.97),
            _ => 0.0,
        };
        let contra = d(oc + sensor::LOAD, T_S).map_or(0.0, |x| 1.2 * x);
        s[VAS] = 0.09 + f(VAS, T_M).map_or(0.0, |x| 1.15 * x) - knee - contra * ds;
        let (ham, hfl) = pd_terms(d, side, 1.0).map_or((0.0, 0.0), |(u, lg)| (pos(u) * lg, pos(-u) * lg));
        let glu = pd_terms(d, side, 0.68).map_or(0.0, |(u, lg)| pos(u) * lg);
        s[HAM] = 0.05 + ham;
        s[GLU] = 0.05 + glu - 0.25 * ds;
        s[HFL] = 0.05 + hfl + 0.25 * ds;
    } else {
        s[SOL] = 0.01;
        s[GAS] = 0.01;
        s[VAS] = 0.01;
        s[TA] = 0.01 + l(TA, T_L).map_or(0.0, |x| 1.1 * pos(x - 0.71));
        s[HAM] = 0.01 + f(HAM, T_S).map_or(0.0, |x| 0.65 * x);
        s[GLU] = 0.01 + f(GLU, T_S).map_or(0.0, |x| 0.4 * x);
        let lean = if g.has_takeoff { 1.15 * (g.theta_takeoff - 0.105) } else { 0.0 };
        s[HFL] = 0.01 + l(HFL, T_S).map_or(0.0, |x| 0.35 * pos(x - 0.60)) - l(HAM, T_S).map_or(0.0, |x| 4.0 * pos(x - 0.85)) + lean;
    }
    s.map(clamp)
}

fn appendix_d_oracle(d: Hist, side: usize, g: &LegGait) -> [f64; 7] {
    let o = side * sensor::PER_LEG;
    let f = |m: usize, k: usize| d(o + sensor::force(m), k);
    let l = |m: usize, k: usize| d(o + sensor::length(m), k);
    let mut s = [0.0; 7];
    if g.stance {
        s[SOL] = 0.01 + f(SOL, T_L).map_or(0.0, |x| 1.2 * x);
        s[TA] = 0.01 + l(TA, T_L).map_or(0.0, |x| 1.1 * (x - 0.71)); // X2: no SOL term; no positive part
        s[GAS] = 0.01 + f(GAS, T_L).map_or(0.0, |x| 1.1 * x);
        let gate = matches!((d(o + sensor::KNEE_ANGLE, T_M), d(o + sensor::KNEE_VEL, T_M)), (Some(p), Some(pd)) if p > 2.97 && pd > 0.0);
        s[VAS] = 0.09 + if gate { f(VAS, T_M).map_or(0.0, |x| 1.15 * x) } else { 0.0 }; // X4
        let (ham, hfl) = pd_terms(d, side, 1.0).map_or((0.0, 0.0), |(u, lg)| (pos(u) * lg, pos(-u) * lg));
        let glu = pd_terms(d, side, 0.68).map_or(0.0, |(u, lg)| pos(u) * lg);
        s[HAM] = 0.01 + ham; // X1
        s[GLU] = if g.trailing { -0.01 } else { 0.01 + glu }; // X5
        s[HFL] = if g.trailing { 1.0 } else { 0.01 + hfl }; // X6
    } else {
        s[SOL] = 0.01;
        s[GAS] = 0.01;
        s[VAS] = 0.09; // X8
        s[TA] = 0.01 + l(TA, T_L).map_or(0.0, |x| 1.1 * (x - 0.71));
        s[HAM] = 0.01 + f(HAM, T_S).map_or(0.0, |x| 0.65 * x);
        s[GLU] = 0.01 + f(GLU, T_S).map_or(0.0, |x| 0.4 * x);
        // X7: no k_lean; no positive parts
        s[HFL] = 0.01 + l(HFL, T_S).map_or(0.0, |x| 0.35 * (x - 0.60)) - l(HAM, T_S).map_or(0.0, |x| 4.0 * (x - 0.85));
    }
    s.map(clamp)
}

/// Oracle for a sensory state held constant long enough.
fn steady(s: &S) -> impl Fn(usize, usize) -> Option<f64> + '_ {
    move |ch, _k| Some(s[ch])
}

fn gait(stance: bool, trailing: bool) -> LegGait {
    LegGait { stance, trailing, ..LegGait::default() }
}

// ------------------------------------------------------------------ gh2010: stance and swing

#[test]
fn gh2010_stance_every_muscle() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let s = base();
    let st = hold(&mut cd, &s, FILL);
    assert!(cd.gait[L].stance && !cd.gait[L].trailing);
    // by hand (C.3, C.2 paper gains), theta = 0.2, dtheta = 0.1, own load 0.8 BW
    let u = 1.91 * (0.2 - 0.105) + 0.25 * 0.1;
    let u_glu = 0.68 * 1.91 * (0.2 - 0.105) + 0.25 * 0.1;
    let want: [f64; 7] = [
        0.01 + 1.2 * 0.3,                          // SOL
        0.01 + 1.1 * (0.9 - 0.71) - 0.3 * 0.3,     // TA
        0.01 + 1.1 * 0.2,                          // GAS
        0.09 + 1.15 * 0.4,                         // VAS (knee 2.9 rad < phi_k_off)
        0.05 + u * 1.2 * 0.8,                      // HAM
        0.05 + u_glu * 1.2 * 0.8,                  // GLU
        0.05,                                      // HFL ([u]- = 0)
    ];
    assert!((want[SOL] - 0.37).abs() < 1e-12 && (want[TA] - 0.129).abs() < 1e-12 && (want[VAS] - 0.55).abs() < 1e-12);
    assert_stim(&st[L], &want, "gh2010 stance");
    assert_stim(&st[L], &gh2010_oracle(&steady(&s), L, &gait(true, false)), "gh2010 stance oracle");
}

#[test]
fn gh2010_swing_every_muscle() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let s = base();
    let st = hold(&mut cd, &s, FILL);
    assert!(!cd.gait[R].stance && !cd.gait[R].has_takeoff);
    // the right leg sees the same muscle signals as the left one, but swings: SOL, GAS and VAS
    // ignore their forces; no take-off yet, so no k_lean term
    let want = [
        0.01,                                             // SOL
        0.01 + 1.1 * (0.9 - 0.71),                        // TA
        0.01,                                             // GAS
        0.01,                                             // VAS
        0.01 + 0.65 * 0.3,                                // HAM
        0.01 + 0.4 * 0.25,                                // GLU
        0.01 + 0.35 * (0.9 - 0.60) - 4.0 * pos(0.8 - 0.85), // HFL
    ];
    assert!((want[HFL] - 0.115).abs() < 1e-12);
    assert_stim(&st[R], &want, "gh2010 swing");
    assert_stim(&st[R], &gh2010_oracle(&steady(&s), R, &gait(false, false)), "gh2010 swing oracle");
}

#[test]
fn gh2010_sides_are_mirror_images() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let s = base();
    let a = hold(&mut cd, &s, FILL);
    let mut t = [0.0; sensor::N];
    for ch in 0..sensor::PER_LEG {
        set(&mut t, L, ch, get(&s, R, ch));
        set(&mut t, R, ch, get(&s, L, ch));
    }
    t[sensor::THETA] = s[sensor::THETA];
    t[sensor::THETA_DOT] = s[sensor::THETA_DOT];
    let b = hold(&mut cd, &t, FILL);
    assert_eq!(a[L], b[R]);
    assert_eq!(a[R], b[L]);
}

#[test]
fn gh2010_trailing_leg_double_support() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    s[sensor::THETA] = 0.35; // enough forward lean that the trailing GLU stays above the clamp
    hold(&mut cd, &s, 30);
    // right foot lands: both in stance, the left one (in contact first) trails
    set(&mut s, R, sensor::CONTACT, 1.0);
    let st = steps(&mut cd, &s, FILL);
    assert!(cd.gait[L].stance && cd.gait[R].stance);
    assert!(cd.gait[L].trailing && !cd.gait[R].trailing);
    let u = 1.91 * (0.35 - 0.105) + 0.25 * 0.1;
    let u_glu = 0.68 * 1.91 * (0.35 - 0.105) + 0.25 * 0.1;
    assert!(0.05 + u_glu * 1.2 * 0.8 - 0.25 > 0.01);
    let trailing = [
        0.37,
        0.129,
        0.23,
        0.09 + 1.15 * 0.4 - 1.2 * 0.3, // contralateral (right) load 0.3 BW
        0.05 + u * 1.2 * 0.8,
        0.05 + u_glu * 1.2 * 0.8 - 0.25,
        0.05 + 0.25,
    ];
    assert_stim(&st[L], &trailing, "trailing leg");
    // the leading leg keeps the single-support laws with its own load (0.3 BW)
    let leading = [0.37, 0.129, 0.23, 0.55, 0.05 + u * 1.2 * 0.3, 0.05 + u_glu * 1.2 * 0.3, 0.05];
    assert_stim(&st[R], &leading, "leading leg");
    assert_stim(&st[L], &gh2010_oracle(&steady(&s), L, &gait(true, true)), "trailing oracle");
    assert_stim(&st[R], &gh2010_oracle(&steady(&s), R, &gait(true, false)), "leading oracle");
}

#[test]
fn gh2010_vas_knee_overextension() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    set(&mut s, L, sensor::KNEE_ANGLE, 3.05);
    set(&mut s, L, sensor::KNEE_VEL, 0.5);
    let st = hold(&mut cd, &s, FILL);
    assert!((st[L][VAS] - (0.09 + 1.15 * 0.4 - 2.0 * (3.05 - 2.97))).abs() < 1e-12, "VAS {}", st[L][VAS]);
    // flexing (negative knee velocity): no overextension term
    set(&mut s, L, sensor::KNEE_VEL, -0.5);
    let st = hold(&mut cd, &s, FILL);
    assert!((st[L][VAS] - 0.55).abs() < 1e-12);
    // extending but below the offset: none either
    set(&mut s, L, sensor::KNEE_ANGLE, 2.95);
    set(&mut s, L, sensor::KNEE_VEL, 0.5);
    let st = hold(&mut cd, &s, FILL);
    assert!((st[L][VAS] - 0.55).abs() < 1e-12);
}

#[test]
fn gh2010_hfl_stance_negative_part() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    s[sensor::THETA] = 0.0; // leaning back of theta_ref
    s[sensor::THETA_DOT] = -0.1;
    let st = hold(&mut cd, &s, FILL);
    let u = 1.91 * (0.0 - 0.105) + 0.25 * -0.1;
    assert!(u < 0.0);
    assert!((st[L][HFL] - (0.05 + (-u) * 1.2 * 0.8)).abs() < 1e-12, "HFL {}", st[L][HFL]);
    assert!((st[L][HAM] - 0.05).abs() < 1e-12, "HAM {}", st[L][HAM]);
    assert!((st[L][GLU] - 0.05).abs() < 1e-12, "GLU {}", st[L][GLU]);
}

#[test]
fn gh2010_sol_inhibits_ta() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    set(&mut s, L, sensor::length(TA), 1.0);
    set(&mut s, L, sensor::force(SOL), 0.0);
    let free = hold(&mut cd, &s, FILL)[L][TA];
    set(&mut s, L, sensor::force(SOL), 0.5);
    let inhibited = hold(&mut cd, &s, FILL)[L][TA];
    assert!((free - (0.01 + 1.1 * 0.29)).abs() < 1e-12);
    assert!((inhibited - (0.01 + 1.1 * 0.29 - 0.3 * 0.5)).abs() < 1e-12);
    // in swing there is no SOL term
    let sw = hold(&mut cd, &{ let mut t = s; set(&mut t, R, sensor::length(TA), 1.0); t }, FILL)[R][TA];
    assert!((sw - (0.01 + 1.1 * 0.29)).abs() < 1e-12);
}

#[test]
fn gh2010_ham_length_inhibits_hfl_in_swing() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    set(&mut s, R, sensor::length(HFL), 1.1);
    set(&mut s, R, sensor::length(HAM), 0.80); // below l_off_HAM: no inhibition
    let a = hold(&mut cd, &s, FILL)[R][HFL];
    assert!((a - (0.01 + 0.35 * 0.5)).abs() < 1e-12, "{}", a);
    set(&mut s, R, sensor::length(HAM), 0.88);
    let b = hold(&mut cd, &s, FILL)[R][HFL];
    assert!((b - (0.01 + 0.35 * 0.5 - 4.0 * 0.03)).abs() < 1e-12, "{}", b);
    set(&mut s, R, sensor::length(HAM), 0.95); // inhibition larger than the excitation: clamp
    let c = hold(&mut cd, &s, FILL)[R][HFL];
    assert_eq!(c, 0.01);
}

#[test]
fn gh2010_takeoff_lean_sampled_at_takeoff() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    s[sensor::THETA] = 0.25;
    s[sensor::THETA_DOT] = 0.0;
    let st = hold(&mut cd, &s, FILL);
    assert!(!cd.gait[L].has_takeoff);
    // the right leg swings without ever having taken off: no lean term
    assert!((st[R][HFL] - 0.115).abs() < 1e-12);
    // left take-off: contact lost, then the stance flag drops after the 10 ms stance delay
    set(&mut s, L, sensor::CONTACT, 0.0);
    // pushes 0..19 without contact still read contact from 20 pushes earlier
    let st = steps(&mut cd, &s, STANCE_DELAY);
    assert!(cd.gait[L].stance, "stance flag must still be on before the delay has passed");
    assert!((st[L][SOL] - 0.37).abs() < 1e-12);
    let st = steps(&mut cd, &s, 1);
    assert!(!cd.gait[L].stance && cd.gait[L].has_takeoff);
    assert_eq!(cd.gait[L].theta_takeoff, 0.25);
    let lean = 1.15 * (0.25 - 0.105);
    assert!((st[L][HFL] - (0.115 + lean)).abs() < 1e-12, "HFL {}", st[L][HFL]);
    // held for the whole swing, whatever the trunk does afterwards
    s[sensor::THETA] = -0.3;
    let st = steps(&mut cd, &s, 100);
    assert_eq!(cd.gait[L].theta_takeoff, 0.25);
    assert!((st[L][HFL] - (0.115 + lean)).abs() < 1e-12);
    // leaning back of theta_ref at take-off: a negative lean term reduces HFL
    let mut cd2 = ctrl(&m);
    let mut s2 = base();
    s2[sensor::THETA] = 0.05;
    hold(&mut cd2, &s2, FILL);
    set(&mut s2, L, sensor::CONTACT, 0.0);
    let st = steps(&mut cd2, &s2, STANCE_DELAY + 1);
    assert!(cd2.gait[L].has_takeoff);
    assert!((st[L][HFL] - (0.115 + 1.15 * (0.05 - 0.105))).abs() < 1e-12, "HFL {}", st[L][HFL]);
}

#[test]
fn gh2010_takeoff_theta_is_delayed_by_t_s() {
    // theta ramps; the sample is the theta pushed t_s before the step at which the (delayed)
    // stance flag drops
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    let theta = |n: usize| 0.001 * n as f64;
    cd.reset(&s);
    let mut stim = [[0.0; 7]; 2];
    let off_at = 100; // first push without left contact
    for n in 0..off_at + STANCE_DELAY + 5 {
        s[sensor::THETA] = theta(n);
        set(&mut s, L, sensor::CONTACT, if n < off_at { 1.0 } else { 0.0 });
        cd.step(&s, &mut stim);
        if n == off_at + STANCE_DELAY - 1 {
            assert!(cd.gait[L].stance);
        }
        if n == off_at + STANCE_DELAY {
            assert!(!cd.gait[L].stance && cd.gait[L].has_takeoff);
            assert_eq!(cd.gait[L].theta_takeoff, theta(off_at + STANCE_DELAY - T_S));
        }
    }
}

#[test]
fn gh2010_clamps() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    set(&mut s, L, sensor::force(SOL), 1.5); // 0.01 + 1.8 -> 1
    set(&mut s, L, sensor::length(TA), 0.5); // 0.01 + 0 - 0.45 -> 0.01
    let st = hold(&mut cd, &s, FILL);
    assert_eq!(st[L][SOL], 1.0);
    assert_eq!(st[L][TA], 0.01);
}

// ------------------------------------------------------------------ appendix_d (C.5)

#[test]
fn appendix_d_single_support() {
    let m = model("appendix_d");
    let mut cd = ctrl(&m);
    let s = base();
    let st = hold(&mut cd, &s, FILL);
    let u = 1.91 * (0.2 - 0.105) + 0.25 * 0.1;
    let u_glu = 0.68 * 1.91 * (0.2 - 0.105) + 0.25 * 0.1;
    let stance = [
        0.01 + 1.2 * 0.3,
        0.01 + 1.1 * (0.9 - 0.71), // X2: no SOL inhibition
        0.01 + 1.1 * 0.2,
        0.09, // X4: knee 2.9 < phi_k_off, no force feedback
        0.01 + u * 1.2 * 0.8, // X1
        0.01 + u_glu * 1.2 * 0.8,
        0.01,
    ];
    assert_stim(&st[L], &stance, "appendix_d stance");
    let swing = [
        0.01,
        0.01 + 1.1 * (0.9 - 0.71),
        0.01,
        0.09, // X8
        0.01 + 0.65 * 0.3,
        0.01 + 0.4 * 0.25,
        0.01 + 0.35 * (0.9 - 0.60) - 4.0 * (0.8 - 0.85), // no positive part: the HAM term adds
    ];
    assert_stim(&st[R], &swing, "appendix_d swing");
    assert_stim(&st[L], &appendix_d_oracle(&steady(&s), L, &gait(true, false)), "oracle stance");
    assert_stim(&st[R], &appendix_d_oracle(&steady(&s), R, &gait(false, false)), "oracle swing");
}

#[test]
fn appendix_d_knee_gated_vas() {
    let m = model("appendix_d");
    let mut cd = ctrl(&m);
    let mut s = base();
    set(&mut s, L, sensor::KNEE_ANGLE, 3.05);
    set(&mut s, L, sensor::KNEE_VEL, 0.5);
    let st = hold(&mut cd, &s, FILL);
    assert!((st[L][VAS] - (0.09 + 1.15 * 0.4)).abs() < 1e-12, "gate open: {}", st[L][VAS]);
    set(&mut s, L, sensor::KNEE_VEL, -0.5);
    let st = hold(&mut cd, &s, FILL);
    assert!((st[L][VAS] - 0.09).abs() < 1e-12, "knee flexing: {}", st[L][VAS]);
    set(&mut s, L, sensor::KNEE_ANGLE, 2.9);
    set(&mut s, L, sensor::KNEE_VEL, 0.5);
    let st = hold(&mut cd, &s, FILL);
    assert!((st[L][VAS] - 0.09).abs() < 1e-12, "knee below offset: {}", st[L][VAS]);
}

#[test]
fn appendix_d_trailing_leg() {
    let m = model("appendix_d");
    let mut cd = ctrl(&m);
    let mut s = base();
    s[sensor::THETA] = 0.4; // a large GLU balance drive, which the trailing leg must drop
    hold(&mut cd, &s, 30);
    set(&mut s, R, sensor::CONTACT, 1.0);
    let st = steps(&mut cd, &s, FILL);
    assert!(cd.gait[L].trailing && !cd.gait[R].trailing);
    assert_eq!(st[L][GLU], 0.01, "X5: trailing GLU = -S_MIN, clamped to S_MIN");
    assert_eq!(st[L][HFL], 1.0, "X6: trailing HFL = S_MAX");
    // X4: no contralateral-load term on VAS
    assert!((st[L][VAS] - 0.09).abs() < 1e-12);
    // the leading leg keeps its balance terms (X11)
    let u_glu = 0.68 * 1.91 * (0.4 - 0.105) + 0.25 * 0.1;
    assert!((st[R][GLU] - (0.01 + u_glu * 1.2 * 0.3)).abs() < 1e-12);
    assert_eq!(st[R][HFL], 0.01);
    assert_stim(&st[L], &appendix_d_oracle(&steady(&s), L, &gait(true, true)), "oracle trailing");
    assert_stim(&st[R], &appendix_d_oracle(&steady(&s), R, &gait(true, false)), "oracle leading");
}

#[test]
fn appendix_d_no_takeoff_lean() {
    let m = model("appendix_d");
    let mut cd = ctrl(&m);
    let mut s = base();
    s[sensor::THETA] = 0.3;
    hold(&mut cd, &s, FILL);
    set(&mut s, L, sensor::CONTACT, 0.0);
    let st = steps(&mut cd, &s, FILL);
    assert!(cd.gait[L].has_takeoff);
    let want = 0.01 + 0.35 * (0.9 - 0.60) - 4.0 * (0.8 - 0.85);
    assert!((st[L][HFL] - want).abs() < 1e-12, "X7: {}", st[L][HFL]);
}

#[test]
fn appendix_d_length_terms_clamped_only_after_summation() {
    // swing HFL: the HFL term is negative (l < l_off_HFL) and the HAM term positive (l < l_off_HAM);
    // without positive parts they add up before the clamp
    let mut s = base();
    set(&mut s, R, sensor::length(HFL), 0.5);
    set(&mut s, R, sensor::length(HAM), 0.8);
    let m = model("appendix_d");
    let mut cd = ctrl(&m);
    let ad = hold(&mut cd, &s, FILL)[R][HFL];
    assert!((ad - (0.01 + 0.35 * (0.5 - 0.6) - 4.0 * (0.8 - 0.85))).abs() < 1e-12, "{}", ad);
    assert!((ad - 0.175).abs() < 1e-12);
    // gh2010 keeps the brackets: both terms vanish
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    assert_eq!(hold(&mut cd, &s, FILL)[R][HFL], 0.01);
    // stance TA below its offset: a negative sum, clamped
    let m = model("appendix_d");
    let mut cd = ctrl(&m);
    set(&mut s, L, sensor::length(TA), 0.65);
    assert_eq!(hold(&mut cd, &s, FILL)[L][TA], 0.01);
    set(&mut s, L, sensor::length(TA), 0.705); // 0.01 - 0.0055 = 0.0045 -> 0.01
    assert_eq!(hold(&mut cd, &s, FILL)[L][TA], 0.01);
}

// ------------------------------------------------------------------ delay lines (C.1)

#[test]
fn delay_lines_return_the_value_pushed_exactly_delay_steps_before() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    cd.reset(&s);
    let ramp = |n: usize| 0.001 * (n + 1) as f64;
    let mut stim = [[0.0; 7]; 2];
    let chans = [
        (sensor::force(SOL), T_L),
        (sensor::force(VAS), T_M),
        (sensor::KNEE_ANGLE, T_M),
        (sensor::PER_LEG + sensor::force(HAM), T_S),
        (sensor::THETA, T_S),
    ];
    for n in 0..100 {
        for (ch, _) in chans {
            s[ch] = ramp(n);
        }
        cd.step(&s, &mut stim);
        assert_eq!(cd.n_pushed, n as u64 + 1);
        for (ch, k) in chans {
            let got = cd.delayed(ch, k);
            if n < k {
                assert_eq!(got, None, "channel {} delay {} after {} pushes", ch, k, n + 1);
            } else {
                assert_eq!(got, Some(ramp(n - k)), "channel {} delay {} after {} pushes", ch, k, n + 1);
            }
        }
        // through a rule: stance SOL = S0 + G_SOL F(t - 20 ms), prestim until the line has filled
        let want_sol = if n < T_L { 0.01 } else { 0.01 + 1.2 * ramp(n - T_L) };
        assert!((stim[L][SOL] - want_sol).abs() < 1e-12, "step {}: SOL {} want {}", n, stim[L][SOL], want_sol);
        // swing HAM = S0 + G_HAM F(t - 5 ms)
        let want_ham = if n < T_S { 0.01 } else { 0.01 + 0.65 * ramp(n - T_S) };
        assert!((stim[R][HAM] - want_ham).abs() < 1e-12, "step {}: HAM {} want {}", n, stim[R][HAM], want_ham);
    }
    // no line with that delay
    assert_eq!(cd.delayed(sensor::force(SOL), 7), None);
}

#[test]
fn before_lines_fill_stimulation_is_prestimulation() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let s = base();
    cd.reset(&s);
    let mut stim = [[0.0; 7]; 2];
    for n in 0..T_L + 2 {
        cd.step(&s, &mut stim);
        // the t_s lines fill after 10 steps, t_m after 20, t_l after 40
        let d = |ch: usize, k: usize| if n >= k { Some(s[ch]) } else { None };
        assert_stim(&stim[L], &gh2010_oracle(&d, L, &cd.gait[L]), &format!("step {} left", n));
        assert_stim(&stim[R], &gh2010_oracle(&d, R, &cd.gait[R]), &format!("step {} right", n));
        if n < T_S {
            assert_eq!(stim[L], [0.01, 0.01, 0.01, 0.09, 0.05, 0.05, 0.05], "step {}", n);
            assert_eq!(stim[R], [0.01; 7], "step {}", n);
        }
    }
}

#[test]
fn stance_flag_line_starts_with_initial_contact() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let s = base();
    cd.reset(&s);
    assert!(cd.gait[L].stance && !cd.gait[R].stance);
    let mut stim = [[0.0; 7]; 2];
    cd.step(&s, &mut stim);
    assert_eq!(cd.delayed(sensor::CONTACT, STANCE_DELAY), Some(1.0));
    assert_eq!(cd.delayed(sensor::PER_LEG + sensor::CONTACT, STANCE_DELAY), Some(0.0));
}

// ------------------------------------------------------------------ phase logic (C.4)

#[test]
fn scripted_contact_sequence_gives_stance_swing_and_trailing() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    // contact of [left, right] at push n
    let contact = |n: usize| -> [bool; 2] {
        match n {
            0..=99 => [true, false],    // left single support
            100..=199 => [true, true],  // right lands: double support, left trails
            200..=299 => [false, true], // left lifts off
            300..=399 => [true, true],  // left lands: right trails
            400..=449 => [true, false], // right lifts off
            450..=454 => [true, true],  // a 2.5 ms flicker of the right foot: debounced away
            455..=499 => [true, false],
            500..=523 => [true, true], // a 12 ms touch of the right foot: it lasts, and counts
            524..=544 => [true, false],
            545..=564 => [true, true], // a touch of 20 pushes: it lasts 19, one short of the debounce
            _ => [true, false],
        }
    };
    // the contact as the flag takes it, before the delay: a change counts from where it began
    // if the contact still has it STANCE_DEBOUNCE pushes on
    let debounced = {
        let mut eff = vec![contact(0)];
        for k in 1..600 {
            let mut e = eff[k - 1];
            for side in 0..2 {
                let c = contact(k)[side];
                if c != e[side] && (0..=STANCE_DEBOUNCE).all(|j| contact(k + j)[side] == c) {
                    e[side] = c;
                }
            }
            eff.push(e);
        }
        eff
    };
    let theta = |n: usize| 0.05 + 0.0001 * n as f64;
    let mut s = base();
    let put = |s: &mut S, n: usize| {
        let c = contact(n);
        set(s, L, sensor::CONTACT, if c[0] { 1.0 } else { 0.0 });
        set(s, R, sensor::CONTACT, if c[1] { 1.0 } else { 0.0 });
        s[sensor::THETA] = theta(n);
    };
    put(&mut s, 0);
    cd.reset(&s);
    // expected state, from the definitions: stance = contact 10 ms ago (the initial contact before
    // that), trailing = both in stance and in stance longer than the other, theta_TO = theta 5 ms
    // before the step at which the stance flag drops
    let init = contact(0);
    let mut onset: [Option<usize>; 2] = [if init[0] { Some(0) } else { None }, if init[1] { Some(0) } else { None }];
    let mut prev = init;
    let mut theta_to: [Option<f64>; 2] = [None, None];
    let mut stim = [[0.0; 7]; 2];
    let mut saw = [false; 4]; // L trailing, R trailing, L takeoff, R touchdown in flicker
    for n in 0..600 {
        put(&mut s, n);
        cd.step(&s, &mut stim);
        let st = if n >= STANCE_DELAY { debounced[n - STANCE_DELAY] } else { init };
        for side in 0..2 {
            if st[side] && !prev[side] {
                onset[side] = Some(n);
            }
            if !st[side] && prev[side] {
                theta_to[side] = Some(theta(n - T_S));
                onset[side] = None;
            }
        }
        prev = st;
        for side in 0..2 {
            let g = &cd.gait[side];
            assert_eq!(g.stance, st[side], "step {} side {}", n, side);
            let trailing = match (onset[side], onset[1 - side]) {
                (Some(a), Some(b)) => a < b,
                _ => false,
            };
            assert_eq!(g.trailing, trailing, "step {} side {} trailing", n, side);
            assert_eq!(g.has_takeoff, theta_to[side].is_some(), "step {} side {}", n, side);
            if let Some(t) = theta_to[side] {
                assert_eq!(g.theta_takeoff, t, "step {} side {}", n, side);
            }
            if let Some(a) = onset[side] {
                let want = if a == 0 && init[side] { n as u64 + 1 } else { (n - a) as u64 + 1 };
                assert_eq!(g.stance_steps, want, "step {} side {} stance_steps", n, side);
            }
        }
        saw[0] |= cd.gait[L].trailing;
        saw[1] |= cd.gait[R].trailing;
        saw[2] |= cd.gait[L].has_takeoff;
        saw[3] |= (520..544).contains(&n) && cd.gait[R].stance;
        assert!(!((470..475).contains(&n) && cd.gait[R].stance), "the 2.5 ms flicker reached the flag");
        assert!(!((565..585).contains(&n) && cd.gait[R].stance), "the touch one push short of the debounce reached the flag");
        // spot checks against the script
        match n {
            119 => assert!(!cd.gait[R].stance, "touchdown at 100 is seen at 120"),
            120 => assert!(cd.gait[R].stance && cd.gait[L].trailing && !cd.gait[R].trailing),
            219 => assert!(cd.gait[L].stance && cd.gait[L].trailing),
            220 => assert!(!cd.gait[L].stance && !cd.gait[L].trailing && !cd.gait[R].trailing),
            320 => assert!(cd.gait[L].stance && cd.gait[R].trailing && !cd.gait[L].trailing),
            420 => assert!(!cd.gait[R].stance && !cd.gait[L].trailing),
            _ => {}
        }
    }
    assert_eq!(saw, [true; 4]);
}

#[test]
fn both_feet_down_at_start_neither_trails() {
    let m = model("gh2010");
    let mut cd = ctrl(&m);
    let mut s = base();
    set(&mut s, R, sensor::CONTACT, 1.0);
    hold(&mut cd, &s, FILL);
    assert!(cd.gait[L].stance && cd.gait[R].stance);
    assert!(!cd.gait[L].trailing && !cd.gait[R].trailing);
}

// ------------------------------------------------------------------ random sensory states

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn random_sensors(rng: &mut Lcg, s: &mut S) {
    let wild = rng.next() < 0.05; // sometimes far outside any physiological range
    let k = if wild { 100.0 } else { 1.0 };
    for side in 0..2 {
        for mi in 0..7 {
            set(s, side, sensor::force(mi), k * rng.range(-0.1, 1.6));
            set(s, side, sensor::length(mi), k * rng.range(0.2, 1.6));
        }
        set(s, side, sensor::KNEE_ANGLE, rng.range(2.0, 3.3) * if wild { 10.0 } else { 1.0 });
        set(s, side, sensor::KNEE_VEL, k * rng.range(-10.0, 10.0));
        set(s, side, sensor::LOAD, k * rng.range(0.0, 2.5));
        if rng.next() < 0.01 {
            let c = get(s, side, sensor::CONTACT);
            set(s, side, sensor::CONTACT, 1.0 - c);
        }
    }
    s[sensor::THETA] = k * rng.range(-0.6, 0.6);
    s[sensor::THETA_DOT] = k * rng.range(-4.0, 4.0);
}

fn random_run(ctrl_name: &str, oracle: fn(Hist, usize, &LegGait) -> [f64; 7], seed: u64) {
    let m = model(ctrl_name);
    let mut cd = ctrl(&m);
    let mut rng = Lcg(seed);
    let mut s = [0.0; sensor::N];
    random_sensors(&mut rng, &mut s);
    cd.reset(&s);
    let mut hist: Vec<S> = Vec::new();
    let mut stim = [[0.0; 7]; 2];
    let mut extremes = [false; 2];
    for n in 0..20000 {
        random_sensors(&mut rng, &mut s);
        hist.push(s);
        cd.step(&s, &mut stim);
        let d = |ch: usize, k: usize| if n >= k { Some(hist[n - k][ch]) } else { None };
        for side in 0..2 {
            for mi in 0..7 {
                let x = stim[side][mi];
                assert!((0.01..=1.0).contains(&x), "{} step {} side {} muscle {}: {}", ctrl_name, n, side, mi, x);
                extremes[0] |= x == 0.01;
                extremes[1] |= x == 1.0;
            }
            let want = oracle(&d, side, &cd.gait[side]);
            assert_stim(&stim[side], &want, &format!("{} step {} side {} gait {:?}", ctrl_name, n, side, cd.gait[side]));
        }
    }
    assert_eq!(extremes, [true, true], "both clamps reached");
}

#[test]
fn gh2010_random_sensors_match_the_equations_and_stay_in_range() {
    random_run("gh2010", gh2010_oracle, 12345);
}

#[test]
fn appendix_d_random_sensors_match_the_equations_and_stay_in_range() {
    random_run("appendix_d", appendix_d_oracle, 987654321);
}

#[test]
fn appendix_d_knee_gate_not_yielding_reading() {
    // the source the appendix was adapted from closes the VAS force feedback only while the knee
    // is inside the offset and flexes ([VdN] StimGeyerCtrl.cc)
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../controllers/appendix_d.toml")).unwrap();
    let gate = r#"knee_gate = "phi_k_off""#;
    assert_eq!(text.matches(gate).count(), 1);
    let text = text.replace(gate, r#"knee_gate = "phi_k_off", knee_gate_reading = "not_yielding""#);
    // the controller's defaults are the paper's values, as `model` loads them
    let spec = ControllerSpec::from_text("appendix_d.toml", &text).expect("parses");
    let m = Model::load(&ModelSource::Builtin, Controller::from_spec(Arc::new(spec))).expect("loads").with_dt(0.0005).unwrap();
    let mut cd = ctrl(&m);
    let mut s = base();
    let open = 0.09 + 1.15 * 0.4;
    for (phi, phi_dot, want, why) in [
        (2.9, -0.5, 0.09, "inside the offset and flexing: closed"),
        (2.9, 0.5, open, "inside the offset, extending: open"),
        (3.05, -0.5, open, "beyond the offset, flexing: open"),
        (3.05, 0.5, open, "beyond the offset, extending: open"),
    ] {
        set(&mut s, L, sensor::KNEE_ANGLE, phi);
        set(&mut s, L, sensor::KNEE_VEL, phi_dot);
        let st = hold(&mut cd, &s, FILL);
        assert!((st[L][VAS] - want).abs() < 1e-12, "{why}: {}", st[L][VAS]);
    }
}
