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

/// The muscle stage (B.3-B.4): from the muscle states and the joint angles, each muscle's MTU
/// length, force, normalized force and fiber velocity, and the joint torques they make
/// [side][ankle, knee, hip].
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn forces(
    m: &crate::model::Model,
    k: &crate::mechanics::Kinematics,
    act: &[[f64; 7]; 2],
    l_ce: &[[f64; 7]; 2],
    l_mtu_out: &mut [[f64; 7]; 2],
    force: &mut [[f64; 7]; 2],
    f_norm: &mut [[f64; 7]; 2],
    v_ce: &mut [[f64; 7]; 2],
    tau_muscle: &mut [[f64; 3]; 2],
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
            l_mtu_out[side][mi] = l_mtu;
            force[side][mi] = ev.force;
            f_norm[side][mi] = ev.f_norm;
            v_ce[side][mi] = ev.v_ce;
            for (jp, r) in mp.joints.iter().zip(arms) {
                tau[jp.joint] -= jp.s * r * ev.force;
            }
        }
        tau_muscle[side] = tau;
    }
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
