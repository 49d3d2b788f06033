//! Hill-type muscle-tendon unit of GH2010 (reference B.2-B.4): curves, lengths and lever arms,
//! contraction and activation dynamics. Pure functions of scalars; `sim` owns the states.

use crate::model::{MuscleParams, MuscleShared};

/// Force-length factor f_L = exp(c |(l_ce - l_opt)/(w l_opt)|^3), floored at `f_l_min` (B.3).
#[inline]
pub fn force_length(l_ce_norm: f64, sh: &MuscleShared) -> f64 {
    let x = ((l_ce_norm - 1.0) * sh.inv[0]).abs();
    crate::math::at_least(crate::math::exp(sh.c * x * x * x), sh.f_l_min)
}

/// Series elastic force F_SE = F_max (eps/eps_ref)^2 for eps > 0 [N].
#[inline]
pub fn series_force(l_se: f64, m: &MuscleParams, sh: &MuscleShared) -> f64 {
    m.f_max * series_force_norm(l_se, m, sh)
}

/// Series elastic force in units of F_max, (eps/eps_ref)^2 for eps > 0.
#[inline]
pub fn series_force_norm(l_se: f64, m: &MuscleParams, sh: &MuscleShared) -> f64 {
    let eps = (l_se - m.l_slack) * m.inv_l_slack;
    if eps > 0.0 {
        let e = eps * sh.inv[1];
        e * e
    } else {
        0.0
    }
}

/// Parallel elastic force, for l_ce > l_opt [N].
#[inline]
pub fn parallel_force(l_ce: f64, m: &MuscleParams, sh: &MuscleShared) -> f64 {
    if l_ce > m.l_opt {
        let e = (l_ce - m.l_opt) * m.inv_l_opt * sh.inv[2];
        m.f_max * e * e
    } else {
        0.0
    }
}

/// Buffer elastic force, for l_ce < (1 - w) l_opt [N].
#[inline]
pub fn buffer_force(l_ce: f64, m: &MuscleParams, sh: &MuscleShared) -> f64 {
    let l_min = (1.0 - sh.w) * m.l_opt;
    if l_ce < l_min {
        let e = (l_min - l_ce) * m.inv_l_opt * sh.inv[3];
        m.f_max * e * e
    } else {
        0.0
    }
}

/// Forward force-velocity law f_V(v), v in l_opt * v_max per second, negative for shortening (B.3).
pub fn force_velocity(v: f64, sh: &MuscleShared) -> f64 {
    if v <= 0.0 {
        (1.0 + v) / (1.0 - sh.k * v)
    } else {
        sh.n + (sh.n - 1.0) * (v - 1.0) / (7.56 * sh.k * v + 1.0)
    }
}

/// Inverse force-velocity law v(f_V), with f_V clamped to [0, f_v_max] (B.3, F6).
#[inline]
pub fn inverse_force_velocity(f_v: f64, sh: &MuscleShared) -> f64 {
    let f = f_v.clamp(0.0, sh.f_v_max);
    if f < 1.0 {
        (f - 1.0) / (sh.k * f + 1.0)
    } else {
        (f - 1.0) / (7.56 * sh.k * (sh.n - f) + sh.n - 1.0)
    }
}

/// Musculotendon length from interior joint angles [ankle, knee, hip] [m] (B.4).
#[inline]
pub fn mtu_length(m: &MuscleParams, phi: &[f64; 3]) -> f64 {
    let mut l = m.l_opt + m.l_slack;
    for j in &m.joints {
        let p = phi[j.joint];
        let d = if j.variable { crate::math::sin(p - j.phi_max) - crate::math::sin(j.phi_ref - j.phi_max) } else { p - j.phi_ref };
        l += j.s * j.rho * j.r0 * d;
    }
    l
}

/// MTU length and lever arms from the sines and cosines of the interior angles [ankle, knee, hip]:
/// the same law as [`mtu_length`] and [`lever_arm`], with sin(phi - phi_max) expanded so one
/// `sin_cos` per joint serves every muscle crossing it.
#[inline]
pub fn mtu_length_arms(m: &MuscleParams, phi: &[f64; 3], sc: &[(f64, f64); 3], arms: &mut [f64; 2]) -> f64 {
    let mut l = m.l_opt + m.l_slack;
    for (i, j) in m.joints.iter().enumerate() {
        let (d, r) = if j.variable {
            let (sp, cp) = sc[j.joint];
            let (sa, ca) = j.sc_max;
            (sp * ca - cp * sa - j.len_ref, j.r0 * (cp * ca + sp * sa))
        } else {
            (phi[j.joint] - j.len_ref, j.r0)
        };
        l += j.len_gain * d;
        arms[i] = r;
    }
    l
}

/// Lever arm r(phi) at one crossing [m] (B.4).
#[inline]
pub fn lever_arm(j: &crate::model::MuscleJoint, phi: f64) -> f64 {
    if j.variable { j.r0 * crate::math::cos(phi - j.phi_max) } else { j.r0 }
}

/// Result of one contraction-dynamics evaluation.
#[derive(Clone, Copy, Debug, Default)]
pub struct MuscleEval {
    /// muscle force F_m = F_SE [N]
    pub force: f64,
    /// fiber velocity dl_ce/dt [m/s]
    pub v_ce: f64,
    /// F_m / F_max, the force sensor's signal
    pub f_norm: f64,
}

/// Muscle force and fiber velocity from activation, fiber length and MTU length (B.3, F5).
#[inline]
pub fn contraction(act: f64, l_ce: f64, l_mtu: f64, m: &MuscleParams, sh: &MuscleShared) -> MuscleEval {
    let f_norm = series_force_norm(l_mtu - l_ce, m, sh);
    let f_se = m.f_max * f_norm;
    let f_be = buffer_force(l_ce, m, sh);
    let f_pe = parallel_force(l_ce, m, sh);
    let f_l = force_length(l_ce * m.inv_l_opt, sh);
    // the PE is scaled by f_V together with the CE, as in the Simulink block (F5):
    // f_V = num / den, and the inverse law is written in num and den so one division serves both
    let num = f_se + f_be;
    let den = act * m.f_max * f_l + f_pe;
    let v = if num < den {
        (num - den) / (sh.k * num + den)
    } else if num < sh.f_v_max * den {
        (num - den) / (7.56 * sh.k * (sh.n * den - num) + (sh.n - 1.0) * den)
    } else {
        inverse_force_velocity(sh.f_v_max, sh)
    };
    MuscleEval { force: f_se, v_ce: v * m.v_max * m.l_opt, f_norm }
}

/// Fiber length in static equilibrium (f_V = 1) at activation `act` (F15), by bisection: the
/// residual F_SE + F_BE - A F_max f_L - F_PE falls monotonically enough for a bracketing search,
/// and this runs once per muscle at start-up.
pub fn equilibrium_fiber_length(act: f64, l_mtu: f64, m: &MuscleParams, sh: &MuscleShared) -> f64 {
    let g = |l: f64| {
        series_force(l_mtu - l, m, sh) + buffer_force(l, m, sh) - act * m.f_max * force_length(l / m.l_opt, sh) - parallel_force(l, m, sh)
    };
    let (mut lo, mut hi) = (1e-6 * m.l_opt, l_mtu.max(2e-6 * m.l_opt));
    if g(hi) > 0.0 {
        return hi;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// Exact first-order activation update over `dt` for a stimulation held constant (B.3):
/// A(t + dt) = S + (A - S) exp(-dt/tau).
#[inline]
pub fn activation_step(act: f64, stim: f64, decay: f64) -> f64 {
    stim + (act - stim) * decay
}

// ------------------------------------------------------------------ stages of a step

/// Slots of the muscle stage: side * 7 + muscle, padded to a multiple of four lanes.
pub(crate) const SLOTS: usize = 16;
// the gathered joint values, by side * 3 + joint: [phi; sin phi] and [cos phi] (also the joint
// torques), padded to powers of two so an index masked to the length needs no bounds check
const ANGLE_SIN: usize = 16;
const COS_PHI: usize = 8;

/// The muscles' constants laid out by slot, so that the muscle stage runs in SIMD lanes. Derived
/// from the model when a walk's `Data` is built, as the activation decay is. The padding slots
/// repeat slot 0 and are never read back.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct MuscleLanes {
    f_max: [f64; SLOTS],
    v_max: [f64; SLOTS],
    l_opt: [f64; SLOTS],
    inv_l_opt: [f64; SLOTS],
    l_slack: [f64; SLOTS],
    inv_l_slack: [f64; SLOTS],
    // l_opt + l_slack and (1 - w) l_opt, the values `mtu_length_arms` and `buffer_force` form
    l_base: [f64; SLOTS],
    l_min: [f64; SLOTS],
    // the [[_; SLOTS]; 2] fields are per crossing, the first and the second (a muscle crossing
    // one joint has a second of gain 0, which adds +-0 to its length). Where the crossing reads
    // its angle: for a variable arm the sine of the joint angle, at 6 + side * 3 + joint of
    // [phi; sin phi], and its cosine, at side * 3 + joint of [cos phi] (`at`); for a constant arm
    // the angle itself, at `at`
    read: [[u8; SLOTS]; 2],
    at: [[u8; SLOTS]; 2],
    // the slots that cross a second joint
    second: [u8; SLOTS],
    n_second: usize,
    // s of each crossing, and the order in which `forces_in_lanes` sums the torques: (joint torque at
    // side * 3 + joint, crossing at c * SLOTS + slot), by side, muscle and crossing
    sign: [[f64; SLOTS]; 2],
    torque_terms: [(u8, u8); 2 * SLOTS],
    n_terms: usize,
    // 1 where the arm is variable, 0 where it is constant (a compare of floats vectorizes)
    variable: [[f64; SLOTS]; 2],
    sin_max: [[f64; SLOTS]; 2],
    cos_max: [[f64; SLOTS]; 2],
    len_ref: [[f64; SLOTS]; 2],
    len_gain: [[f64; SLOTS]; 2],
    r0: [[f64; SLOTS]; 2],
    // the fiber velocity beyond the clamp of f_V, in l_opt v_max
    v_clamped: f64,
}

impl MuscleLanes {
    pub(crate) fn new(m: &crate::model::Model) -> MuscleLanes {
        let sh = &m.muscle_shared;
        let z = [0.0; SLOTS];
        let mut t = MuscleLanes {
            f_max: z,
            v_max: z,
            l_opt: z,
            inv_l_opt: z,
            l_slack: z,
            inv_l_slack: z,
            l_base: z,
            l_min: z,
            read: [[0; SLOTS]; 2],
            at: [[0; SLOTS]; 2],
            second: [0; SLOTS],
            n_second: 0,
            sign: [z; 2],
            torque_terms: [(0, 0); 2 * SLOTS],
            n_terms: 0,
            variable: [z; 2],
            sin_max: [z; 2],
            cos_max: [z; 2],
            len_ref: [z; 2],
            len_gain: [z; 2],
            r0: [z; 2],
            v_clamped: inverse_force_velocity(sh.f_v_max, sh),
        };
        for s in 0..SLOTS {
            let mp = &m.muscles[if s < 14 { s % 7 } else { 0 }];
            t.f_max[s] = mp.f_max;
            t.v_max[s] = mp.v_max;
            t.l_opt[s] = mp.l_opt;
            t.inv_l_opt[s] = mp.inv_l_opt;
            t.l_slack[s] = mp.l_slack;
            t.inv_l_slack[s] = mp.inv_l_slack;
            t.l_base[s] = mp.l_opt + mp.l_slack;
            t.l_min[s] = (1.0 - sh.w) * mp.l_opt;
            for (c, j) in mp.joints.iter().enumerate() {
                let at = if (7..14).contains(&s) { 3 } else { 0 } + j.joint;
                t.read[c][s] = (if j.variable { 6 + at } else { at }) as u8;
                t.at[c][s] = at as u8;
                t.variable[c][s] = if j.variable { 1.0 } else { 0.0 };
                t.sign[c][s] = j.s;
                if s < 14 {
                    if c == 1 {
                        t.second[t.n_second] = s as u8;
                        t.n_second += 1;
                    }
                    t.torque_terms[t.n_terms] = (at as u8, (c * SLOTS + s) as u8);
                    t.n_terms += 1;
                }
                (t.sin_max[c][s], t.cos_max[c][s]) = j.sc_max;
                t.len_ref[c][s] = j.len_ref;
                t.len_gain[c][s] = j.len_gain;
                t.r0[c][s] = j.r0;
            }
        }
        t
    }
}

/// What the muscle stage writes: each muscle's MTU length, force, normalized force and fiber
/// velocity [side][muscle], and the joint torques [side][ankle, knee, hip].
pub(crate) struct StageOut<'a> {
    pub l_mtu: &'a mut [[f64; 7]; 2],
    pub force: &'a mut [[f64; 7]; 2],
    pub f_norm: &'a mut [[f64; 7]; 2],
    pub v_ce: &'a mut [[f64; 7]; 2],
    pub tau: &'a mut [[f64; 3]; 2],
}

/// The muscle stage (B.3-B.4): from the muscle states and the joint angles, each muscle's MTU
/// length, force, normalized force and fiber velocity, and the joint torques they make
/// [side][ankle, knee, hip]. Built for four f64 lanes (AVX2) or WebAssembly's SIMD, the 14
/// muscles run as lanes ([`forces_in_lanes`]); elsewhere one by one ([`forces_scalar`]): on a
/// baseline x86-64 (SSE2) or an x86-64-v2 build the lanes took 4 % and 2 % more instructions per
/// step than the loop (two lanes a register, and a select of three instructions without AVX).
/// The two give the same values bit for bit.
#[inline]
pub(crate) fn forces(m: &crate::model::Model, t: &MuscleLanes, k: &crate::mechanics::Kinematics, act: &[[f64; 7]; 2], l_ce: &[[f64; 7]; 2], out: StageOut) {
    if cfg!(any(target_feature = "avx2", target_feature = "simd128")) {
        // the lanes' constants are the Data's, the loop's the Model's: a walk stepped on with a
        // Model of other muscles would walk otherwise on these builds than on the others
        debug_assert!(*t == MuscleLanes::new(m), "the walk's Data was built for a Model with other muscles");
        forces_in_lanes(m, t, k, act, l_ce, out);
    } else {
        forces_scalar(m, k, act, l_ce, out);
    }
}

/// The muscle stage muscle by muscle: [`mtu_length_arms`] and [`contraction`] of each, and the
/// torques summed by side, muscle and crossing.
#[inline]
pub(crate) fn forces_scalar(
    m: &crate::model::Model,
    k: &crate::mechanics::Kinematics,
    act: &[[f64; 7]; 2],
    l_ce: &[[f64; 7]; 2],
    out: StageOut,
) {
    let sh = &m.muscle_shared;
    for side in 0..2 {
        let phi = k.phi[side];
        let sc = k.phi_sc[side];
        let mut tau = [0.0; 3];
        let mut arms = [0.0; 2];
        for mi in 0..7 {
            let mp = &m.muscles[mi];
            let l_mtu = mtu_length_arms(mp, &phi, &sc, &mut arms);
            let ev = contraction(act[side][mi], l_ce[side][mi], l_mtu, mp, sh);
            out.l_mtu[side][mi] = l_mtu;
            out.force[side][mi] = ev.force;
            out.f_norm[side][mi] = ev.f_norm;
            out.v_ce[side][mi] = ev.v_ce;
            for (jp, r) in mp.joints.iter().zip(arms) {
                tau[jp.joint] -= jp.s * r * ev.force;
            }
        }
        out.tau[side] = tau;
    }
}

/// The muscle stage with the 14 muscles as lanes of one pass without branches on their values
/// (only the gather of second crossings and `exp_lanes`'s rare paths branch), each lane rounding
/// as [`mtu_length_arms`] and [`contraction`] do, so the values are [`forces_scalar`]'s bit for
/// bit (`tests::forces_in_lanes_are_the_scalar_laws_bitwise`); the torques are summed in its order.
#[inline]
pub(crate) fn forces_in_lanes(
    m: &crate::model::Model,
    t: &MuscleLanes,
    k: &crate::mechanics::Kinematics,
    act: &[[f64; 7]; 2],
    l_ce: &[[f64; 7]; 2],
    out: StageOut,
) {
    let sh = &m.muscle_shared;
    let pad = |x: &[[f64; 7]; 2]| -> [f64; SLOTS] {
        let mut p = [x[0][0]; SLOTS];
        p[..14].copy_from_slice(x.as_flattened());
        p
    };
    let (a, lc) = (pad(act), pad(l_ce));
    let (mut lm, mut arm) = ([0.0; SLOTS], [[0.0; SLOTS]; 2]);
    // the joint angles each crossing reads, or their sines and cosines, gathered (indices masked
    // to the arrays' length, where no check is needed)
    let (mut angle_sin, mut cos_phi) = ([0.0; ANGLE_SIN], [0.0; COS_PHI]);
    for side in 0..2 {
        for j in 0..3 {
            angle_sin[side * 3 + j] = k.phi[side][j];
            (angle_sin[6 + side * 3 + j], cos_phi[side * 3 + j]) = k.phi_sc[side][j];
        }
    }
    let mut x1 = [[0.0; SLOTS]; 2];
    let mut x2 = [[0.0; SLOTS]; 2];
    for s in 0..SLOTS {
        (x1[0][s], x2[0][s]) = (angle_sin[usize::from(t.read[0][s]) & (ANGLE_SIN - 1)], cos_phi[usize::from(t.at[0][s]) & (COS_PHI - 1)]);
    }
    for &s in &t.second[..t.n_second] {
        let s = usize::from(s) & (SLOTS - 1);
        (x1[1][s], x2[1][s]) = (angle_sin[usize::from(t.read[1][s]) & (ANGLE_SIN - 1)], cos_phi[usize::from(t.at[1][s]) & (COS_PHI - 1)]);
    }
    for c in 0..2 {
        for s in 0..SLOTS {
            let (sp, cp) = (x1[c][s], x2[c][s]);
            let (sa, ca) = (t.sin_max[c][s], t.cos_max[c][s]);
            let d_var = sp * ca - cp * sa - t.len_ref[c][s];
            let r_var = t.r0[c][s] * (cp * ca + sp * sa);
            let d_const = sp - t.len_ref[c][s];
            let (d, r) = if t.variable[c][s] != 0.0 { (d_var, r_var) } else { (d_const, t.r0[c][s]) };
            lm[s] = if c == 0 { t.l_base[s] } else { lm[s] } + t.len_gain[c][s] * d;
            arm[c][s] = r;
        }
    }
    // the force-length law's exponent, then the rest of `contraction`
    let mut arg = [0.0; SLOTS];
    for s in 0..SLOTS {
        let x = ((lc[s] * t.inv_l_opt[s] - 1.0) * sh.inv[0]).abs();
        arg[s] = sh.c * x * x * x;
    }
    let e = crate::math::exp_lanes(&arg);
    let (mut f_se, mut f_n, mut vc) = ([0.0; SLOTS], [0.0; SLOTS], [0.0; SLOTS]);
    for s in 0..SLOTS {
        let l = lc[s];
        let eps = (lm[s] - l - t.l_slack[s]) * t.inv_l_slack[s];
        let en = eps * sh.inv[1];
        let fnorm = if eps > 0.0 { en * en } else { 0.0 };
        let fse = t.f_max[s] * fnorm;
        let eb = (t.l_min[s] - l) * t.inv_l_opt[s] * sh.inv[3];
        let f_be = if l < t.l_min[s] { t.f_max[s] * eb * eb } else { 0.0 };
        let ep = (l - t.l_opt[s]) * t.inv_l_opt[s] * sh.inv[2];
        let f_pe = if l > t.l_opt[s] { t.f_max[s] * ep * ep } else { 0.0 };
        let f_l = crate::math::at_least(e[s], sh.f_l_min);
        let num = fse + f_be;
        let den = a[s] * t.f_max[s] * f_l + f_pe;
        let v_con = (num - den) / (sh.k * num + den);
        let v_ecc = (num - den) / (7.56 * sh.k * (sh.n * den - num) + (sh.n - 1.0) * den);
        let v = if num < den { v_con } else if num < sh.f_v_max * den { v_ecc } else { t.v_clamped };
        f_se[s] = fse;
        f_n[s] = fnorm;
        vc[s] = v * t.v_max[s] * t.l_opt[s];
    }
    out.l_mtu.as_flattened_mut().copy_from_slice(&lm[..14]);
    out.force.as_flattened_mut().copy_from_slice(&f_se[..14]);
    out.f_norm.as_flattened_mut().copy_from_slice(&f_n[..14]);
    out.v_ce.as_flattened_mut().copy_from_slice(&vc[..14]);
    // each crossing's s r F_m, then the torques summed in the scalar law's order
    let mut term = [0.0; 2 * SLOTS];
    for c in 0..2 {
        for s in 0..SLOTS {
            term[c * SLOTS + s] = t.sign[c][s] * arm[c][s] * f_se[s];
        }
    }
    let mut tau = [0.0; COS_PHI];
    for &(j, i) in &t.torque_terms[..t.n_terms] {
        tau[usize::from(j) & (COS_PHI - 1)] -= term[usize::from(i) & (2 * SLOTS - 1)];
    }
    out.tau[0].copy_from_slice(&tau[..3]);
    out.tau[1].copy_from_slice(&tau[3..6]);
}

/// The muscle states advance over the step: activation exactly for the held stimulation, fiber
/// length by `fiber_substeps` explicit sub-steps (the least damped first-order state). Sub-step j
/// re-evaluates the fiber velocity at the MTU length interpolated to its time between the step's
/// start (`l_mtu`) and its end (from the new joint angles `phi_end`); held at the start value,
/// the sub-steps chased a stale MTU length, and the 1/64 ms walk of the paper's gains moved by
/// 0.7 % in cadence with 4 sub-steps (docs/integration.md).
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn advance_states(
    m: &crate::model::Model,
    stim: &[[f64; 7]; 2],
    decay: f64,
    l_mtu: &[[f64; 7]; 2],
    phi_end: &[[f64; 3]; 2],
    v_ce: &[[f64; 7]; 2],
    act: &mut [[f64; 7]; 2],
    l_ce: &mut [[f64; 7]; 2],
) {
    let n = m.sim.fiber_substeps;
    let h_ce = m.sim.dt / n as f64;
    for side in 0..2 {
        for mi in 0..7 {
            act[side][mi] = activation_step(act[side][mi], stim[side][mi], decay);
            let mp = &m.muscles[mi];
            let mut l = l_ce[side][mi] + h_ce * v_ce[side][mi];
            if n > 1 {
                let (l0, l1) = (l_mtu[side][mi], mtu_length(mp, &phi_end[side]));
                for j in 1..n {
                    l = crate::math::at_least(l, 1e-3 * mp.l_opt);
                    let lm = l0 + (l1 - l0) * (j as f64 / n as f64);
                    l += h_ce * contraction(act[side][mi], l, lm, mp, &m.muscle_shared).v_ce;
                }
            }
            l_ce[side][mi] = crate::math::at_least(l, 1e-3 * m.muscles[mi].l_opt);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The muscle stage's lanes against the scalar laws, bit for bit, over states far wider than
    /// a walk's: every branch of the series, parallel and buffer forces and of the force-velocity
    /// inverse (beyond its clamp too), the edges between them (no activation, a fiber at l_opt or
    /// at the buffer's l_min, a tendon at its slack length), and the torques summed in the scalar
    /// order. Also on a muscle layout other than the shipped one, so that the slot tables are
    /// tested and not only the shipped geometry: a one-joint muscle given a second crossing, and
    /// two-joint muscles with their crossings in the other order.
    #[test]
    fn forces_in_lanes_are_the_scalar_laws_bitwise() {
        let m = crate::load(None, "gh2010", Some("paper"), &[]).unwrap();
        let mut other = m.clone();
        let gas_second = other.muscles[2].joints[1].clone();
        other.muscles[0].joints.push(gas_second);
        other.muscles[2].joints.reverse();
        other.muscles[4].joints.reverse();
        assert_eq!(other.muscles[0].joints.len(), 2, "SOL now crosses two joints");
        for (m, seed) in [(&m, 3), (&other, 4)] {
            lanes_against_scalar(m, seed);
        }
    }

    fn lanes_against_scalar(m: &crate::model::Model, seed: u64) {
        let t = MuscleLanes::new(m);
        let sh = &m.muscle_shared;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut k = crate::mechanics::Kinematics::default();
        let mut edges = [0usize; 4];
        for _ in 0..20_000 {
            let mut q = [0.0; crate::mechanics::NQ];
            for qi in q.iter_mut().skip(2) {
                *qi = rng.gen_range(-2.0..2.0);
            }
            crate::mechanics::kinematics(m, &q, &[0.0; crate::mechanics::NQ], &mut k);
            let (mut act, mut l_ce) = ([[0.0; 7]; 2], [[0.0; 7]; 2]);
            for side in 0..2 {
                let mut arms = [0.0; 2];
                for mi in 0..7 {
                    let mp = &m.muscles[mi];
                    act[side][mi] = if rng.gen_bool(0.1) { 0.0 } else { rng.gen_range(0.0..1.0) };
                    let edge = rng.gen_range(0..16);
                    l_ce[side][mi] = match edge {
                        0 => mp.l_opt,
                        1 => (1.0 - sh.w) * mp.l_opt,
                        2 => mtu_length_arms(mp, &k.phi[side], &k.phi_sc[side], &mut arms) - mp.l_slack,
                        _ => mp.l_opt * rng.gen_range(0.2..1.8),
                    };
                    // the tendon at slack counts only where the subtraction gave it exactly
                    if edge < 2 || (edge == 2 && mtu_length_arms(mp, &k.phi[side], &k.phi_sc[side], &mut arms) - l_ce[side][mi] == mp.l_slack) {
                        edges[edge] += 1;
                    }
                    if act[side][mi] == 0.0 {
                        edges[3] += 1;
                    }
                }
            }
            let out = || ([[0.0; 7]; 2], [[0.0; 7]; 2], [[0.0; 7]; 2], [[0.0; 7]; 2], [[0.0; 3]; 2]);
            let (mut l_mtu, mut force, mut f_norm, mut v_ce, mut tau) = out();
            forces_in_lanes(m, &t, &k, &act, &l_ce, StageOut { l_mtu: &mut l_mtu, force: &mut force, f_norm: &mut f_norm, v_ce: &mut v_ce, tau: &mut tau });
            let (mut l_mtu_s, mut force_s, mut f_norm_s, mut v_ce_s, mut tau_s) = out();
            forces_scalar(m, &k, &act, &l_ce, StageOut { l_mtu: &mut l_mtu_s, force: &mut force_s, f_norm: &mut f_norm_s, v_ce: &mut v_ce_s, tau: &mut tau_s });
            for side in 0..2 {
                for mi in 0..7 {
                    let pairs = [(l_mtu[side][mi], l_mtu_s[side][mi]), (force[side][mi], force_s[side][mi]), (f_norm[side][mi], f_norm_s[side][mi]), (v_ce[side][mi], v_ce_s[side][mi])];
                    for (what, (lanes, scalar)) in ["l_mtu", "force", "f_norm", "v_ce"].iter().zip(pairs) {
                        assert_eq!(lanes.to_bits(), scalar.to_bits(), "{} of {} on side {}: {} in lanes, {} scalar", what, m.muscles[mi].name, side, lanes, scalar);
                    }
                }
                for j in 0..3 {
                    assert_eq!(tau[side][j].to_bits(), tau_s[side][j].to_bits(), "torque at joint {} on side {}", j, side);
                }
            }
        }
        assert!(edges.iter().all(|&n| n > 1000), "each edge state was met: {:?}", edges);
    }
}
