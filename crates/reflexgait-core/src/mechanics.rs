//! Planar floating-base mechanics of the 7-segment biped (reference A.1-A.2).
//!
//! Generalized coordinates q = [x_hip, y_hip, psi_hat, psi_thigh_l, psi_shank_l, psi_foot_l,
//! psi_thigh_r, psi_shank_r, psi_foot_r]: the hip position and the absolute, counter-clockwise
//! segment angles (x forward, y up; all zero when standing upright with the feet flat). With
//! absolute angles every point is the hip plus a sum of rotated segment vectors, so the mass
//! matrix is a Gram sum of short chains. Interior joint angles (A.2) are
//!   phi_hip = pi - psi_thigh + psi_hat, phi_knee = pi - psi_thigh + psi_shank,
//!   phi_ankle = pi/2 - psi_foot + psi_shank.
//! Dense 9x9 algebra is written out here: a fixed-size Cholesky is a dozen lines, and a linear
//! algebra crate would add a dependency and generic overhead for nothing else.

use crate::model::Model;
use std::f64::consts::{FRAC_PI_2, PI};

/// Number of generalized coordinates and velocities.
pub const NQ: usize = 9;
/// Index of the first angle of each leg's thigh/shank/foot in q.
pub const LEG_DOF: [usize; 2] = [3, 6];
/// Index of the HAT angle.
pub const HAT_DOF: usize = 2;

/// 2-vector helpers.
#[inline]
fn perp(w: [f64; 2]) -> [f64; 2] {
    [-w[1], w[0]]
}
#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// A point as a chain of rotated segment vectors from the hip: p = hip + sum w_k.
#[derive(Clone, Copy, Debug, Default)]
pub struct Chain {
    /// number of links used
    pub n: usize,
    /// dof index of each link's segment angle
    pub dof: [usize; 3],
    /// world vector of each link [m]
    pub w: [[f64; 2]; 3],
}

impl Chain {
    #[inline]
    fn one(d: usize, w: [f64; 2]) -> Chain {
        Chain { n: 1, dof: [d, 0, 0], w: [w, [0.0; 2], [0.0; 2]] }
    }
    #[inline]
    fn extend(&self, d: usize, w: [f64; 2]) -> Chain {
        let mut c = *self;
        c.dof[c.n] = d;
        c.w[c.n] = w;
        c.n += 1;
        c
    }
    /// Position given the hip position.
    #[inline]
    pub fn pos(&self, hip: [f64; 2]) -> [f64; 2] {
        let mut p = hip;
        for k in 0..self.n {
            p[0] += self.w[k][0];
            p[1] += self.w[k][1];
        }
        p
    }
    /// Velocity J v.
    #[inline]
    pub fn vel(&self, v: &[f64; NQ]) -> [f64; 2] {
        let mut u = [v[0], v[1]];
        for k in 0..self.n {
            let p = perp(self.w[k]);
            u[0] += p[0] * v[self.dof[k]];
            u[1] += p[1] * v[self.dof[k]];
        }
        u
    }
    /// Row `axis` (0: x, 1: y) of the point's Jacobian, d(velocity[axis])/dv.
    #[inline]
    pub fn jac_row(&self, axis: usize) -> [f64; NQ] {
        let mut r = [0.0; NQ];
        r[axis] = 1.0;
        for k in 0..self.n {
            r[self.dof[k]] += perp(self.w[k])[axis];
        }
        r
    }
    /// Add J^T f to the generalized force.
    #[inline]
    pub fn apply(&self, f: [f64; 2], qf: &mut [f64; NQ]) {
        qf[0] += f[0];
        qf[1] += f[1];
        for k in 0..self.n {
            qf[self.dof[k]] += dot(perp(self.w[k]), f);
        }
    }
    /// Add J^T diag(cx, cy) J to a matrix (a Cartesian damper at this point).
    #[inline]
    pub fn add_damping(&self, cx: f64, cy: f64, m: &mut [[f64; NQ]; NQ]) {
        // J = [e_x, e_y, perp(w_k) at the chain's angles]: the x and y columns are unit vectors,
        // so only the angle columns need products, and each symmetric pair is computed once
        m[0][0] += cx;
        m[1][1] += cy;
        let mut p = [[0.0; 2]; 3];
        for k in 0..self.n {
            p[k] = perp(self.w[k]);
            let d = self.dof[k];
            let (ax, ay) = (cx * p[k][0], cy * p[k][1]);
            m[0][d] += ax;
            m[d][0] += ax;
            m[1][d] += ay;
            m[d][1] += ay;
        }
        for k in 0..self.n {
            let dk = self.dof[k];
            let (ax, ay) = (cx * p[k][0], cy * p[k][1]);
            for l in 0..k {
                let v = ax * p[l][0] + ay * p[l][1];
                m[dk][self.dof[l]] += v;
                m[self.dof[l]][dk] += v;
            }
            m[dk][dk] += ax * p[k][0] + ay * p[k][1];
        }
    }
}

/// Positions, chains and joint angles of one configuration.
#[derive(Clone, Debug, Default)]
pub struct Kinematics {
    /// hip position [m]
    pub hip: [f64; 2],
    /// COM chains: hat, then per leg thigh, shank, foot
    pub com: [Chain; 7],
    /// contact points: [side][heel, ball]
    pub contact: [[Chain; 2]; 2],
    /// knee and ankle chains per side (for drawing)
    pub knee: [Chain; 2],
    /// ankle chains per side
    pub ankle: [Chain; 2],
    /// interior angles [side][ankle, knee, hip] [rad]
    pub phi: [[f64; 3]; 2],
    /// interior angle rates [side][ankle, knee, hip] [rad/s]
    pub phi_dot: [[f64; 3]; 2],
    /// (sin, cos) of the interior angles, from the segment angles by angle addition
    pub phi_sc: [[(f64, f64); 3]; 2],
}

/// Signs mapping a joint torque (positive increases the interior angle) to generalized forces:
/// (dof, sign) pairs for [ankle, knee, hip] of a leg whose thigh dof is `t`.
#[inline]
pub fn joint_map(t: usize, j: usize) -> [(usize, f64); 2] {
    match j {
        0 => [(t + 1, 1.0), (t + 2, -1.0)],
        1 => [(t + 1, 1.0), (t, -1.0)],
        _ => [(HAT_DOF, 1.0), (t, -1.0)],
    }
}

/// Masses in the COM chain order.
#[inline]
pub fn masses(m: &Model) -> [f64; 7] {
    [m.hat.mass, m.thigh.mass, m.shank.mass, m.foot.mass, m.thigh.mass, m.shank.mass, m.foot.mass]
}

/// Inertias in the COM chain order.
#[inline]
fn inertias(m: &Model) -> [f64; 7] {
    [m.hat.inertia, m.thigh.inertia, m.shank.inertia, m.foot.inertia, m.thigh.inertia, m.shank.inertia, m.foot.inertia]
}

/// Own-angle dof of each body.
pub const BODY_DOF: [usize; 7] = [2, 3, 4, 5, 6, 7, 8];

/// Interior angles [ankle, knee, hip] of one leg [rad]: phi_a = pi/2 + (psi_s - psi_f),
/// phi_k = pi + (psi_s - psi_t), phi_h = pi + (psi_h - psi_t), linear in q.
#[inline]
pub fn interior_angles(q: &[f64; NQ], side: usize) -> [f64; 3] {
    let t = LEG_DOF[side];
    [FRAC_PI_2 - q[t + 2] + q[t + 1], PI - q[t] + q[t + 1], PI - q[t] + q[HAT_DOF]]
}

/// x of the HAT's centre of mass [m]: the value [`kinematics`] gives, without the legs.
#[inline]
pub fn hat_com_x(m: &Model, q: &[f64; NQ]) -> f64 {
    let (sh, _) = crate::math::sincos(q[HAT_DOF]);
    q[0] + -sh * m.hat.com
}

/// Rates of the interior angles [ankle, knee, hip] of one leg [rad/s]: the angles are linear in
/// q, so these are exact for any velocity, including the step's new one.
#[inline]
pub fn interior_angle_rates(v: &[f64; NQ], side: usize) -> [f64; 3] {
    let t = LEG_DOF[side];
    [v[t + 1] - v[t + 2], v[t + 1] - v[t], v[HAT_DOF] - v[t]]
}

/// Compute positions, chains and joint angles.
pub fn kinematics(m: &Model, q: &[f64; NQ], v: &[f64; NQ], k: &mut Kinematics) {
    k.hip = [q[0], q[1]];
    // the libm crate's sincos (musl's algorithm, < 1 ulp) takes about two thirds of the
    // instructions of the platform's and is the same on every platform
    let (sh, ch) = crate::math::sincos(q[HAT_DOF]);
    k.com[0] = Chain::one(HAT_DOF, [-sh * m.hat.com, ch * m.hat.com]);
    let ankle_to_heel = -(m.foot.length - m.foot.ankle_from_ball);
    let ankle_to_ball = m.foot.ankle_from_ball;
    let ankle_to_com = m.foot.ankle_from_ball - m.foot.com_from_ball;
    for side in 0..2 {
        let t = LEG_DOF[side];
        let (st, ct) = crate::math::sincos(q[t]);
        let (ss, cs) = crate::math::sincos(q[t + 1]);
        let (sf, cf) = crate::math::sincos(q[t + 2]);
        let thigh_full = [st * m.thigh.length, -ct * m.thigh.length];
        let shank_full = [ss * m.shank.length, -cs * m.shank.length];
        let knee = Chain::one(t, thigh_full);
        let ankle = knee.extend(t + 1, shank_full);
        k.com[1 + 3 * side] = Chain::one(t, [st * m.thigh.com, -ct * m.thigh.com]);
        k.com[2 + 3 * side] = knee.extend(t + 1, [ss * m.shank.com, -cs * m.shank.com]);
        k.com[3 + 3 * side] = ankle.extend(t + 2, [cf * ankle_to_com, sf * ankle_to_com]);
        k.contact[side][0] = ankle.extend(t + 2, [cf * ankle_to_heel, sf * ankle_to_heel]);
        k.contact[side][1] = ankle.extend(t + 2, [cf * ankle_to_ball, sf * ankle_to_ball]);
        k.knee[side] = knee;
        k.ankle[side] = ankle;
        k.phi[side] = interior_angles(q, side);
        k.phi_dot[side] = interior_angle_rates(v, side);
        // phi_a = pi/2 + (psi_s - psi_f), phi_k = pi + (psi_s - psi_t), phi_h = pi + (psi_h - psi_t)
        let (s_sf, c_sf) = (ss * cf - cs * sf, cs * cf + ss * sf);
        let (s_st, c_st) = (ss * ct - cs * st, cs * ct + ss * st);
        let (s_ht, c_ht) = (sh * ct - ch * st, ch * ct + sh * st);
        k.phi_sc[side] = [(c_sf, -s_sf), (-s_st, -c_st), (-s_ht, -c_ht)];
    }
}

/// Mass matrix M(q) (from the chains of `k`), written out for this tree: the same sums as
/// [`mass_matrix_generic`], term by term and in the same order (so bitwise equal, tested), at a
/// quarter of its instructions.
pub fn mass_matrix(m: &Model, k: &Kinematics, mm: &mut [[f64; NQ]; NQ]) {
    *mm = [[0.0; NQ]; NQ];
    let ms = masses(m);
    let is = inertias(m);
    let mt: f64 = ms.iter().sum();
    mm[0][0] = mt;
    mm[1][1] = mt;
    let h = k.com[0].w[0];
    mm[0][HAT_DOF] = ms[0] * -h[1];
    mm[1][HAT_DOF] = ms[0] * h[0];
    mm[HAT_DOF][HAT_DOF] = ms[0] * dot(h, h) + is[0];
    for side in 0..2 {
        let t = LEG_DOF[side];
        let b = 1 + 3 * side;
        let (m_t, m_s, m_f) = (ms[b], ms[b + 1], ms[b + 2]);
        let a_t = k.com[b].w[0];
        let [th, a_s, _] = k.com[b + 1].w;
        let [_, sh, a_f] = k.com[b + 2].w;
        mm[0][t] = m_t * -a_t[1] + m_s * -th[1] + m_f * -th[1];
        mm[1][t] = m_t * a_t[0] + m_s * th[0] + m_f * th[0];
        mm[0][t + 1] = m_s * -a_s[1] + m_f * -sh[1];
        mm[1][t + 1] = m_s * a_s[0] + m_f * sh[0];
        mm[0][t + 2] = m_f * -a_f[1];
        mm[1][t + 2] = m_f * a_f[0];
        mm[t][t] = m_t * dot(a_t, a_t) + is[b] + m_s * dot(th, th) + m_f * dot(th, th);
        let ts = m_s * dot(th, a_s) + m_f * dot(th, sh);
        mm[t][t + 1] = ts;
        mm[t + 1][t] = ts;
        mm[t + 1][t + 1] = m_s * dot(a_s, a_s) + is[b + 1] + m_f * dot(sh, sh);
        let tf = m_f * dot(th, a_f);
        mm[t][t + 2] = tf;
        mm[t + 2][t] = tf;
        let sf = m_f * dot(sh, a_f);
        mm[t + 1][t + 2] = sf;
        mm[t + 2][t + 1] = sf;
        mm[t + 2][t + 2] = m_f * dot(a_f, a_f) + is[b + 2];
    }
    for i in 2..NQ {
        mm[i][0] = mm[0][i];
        mm[i][1] = mm[1][i];
    }
}

/// Mass matrix M(q) as the Gram sum over every body's chain: the definition, kept as the
/// reference for [`mass_matrix`].
pub fn mass_matrix_generic(m: &Model, k: &Kinematics, mm: &mut [[f64; NQ]; NQ]) {
    *mm = [[0.0; NQ]; NQ];
    let ms = masses(m);
    let is = inertias(m);
    let mt: f64 = ms.iter().sum();
    mm[0][0] = mt;
    mm[1][1] = mt;
    for b in 0..7 {
        let c = &k.com[b];
        let mb = ms[b];
        for a in 0..c.n {
            let pa = perp(c.w[a]);
            let da = c.dof[a];
            mm[0][da] += mb * pa[0];
            mm[1][da] += mb * pa[1];
            for bb in 0..c.n {
                mm[da][c.dof[bb]] += mb * dot(c.w[a], c.w[bb]);
            }
        }
        mm[BODY_DOF[b]][BODY_DOF[b]] += is[b];
    }
    for i in 2..NQ {
        mm[i][0] = mm[0][i];
        mm[i][1] = mm[1][i];
    }
}

/// Gravity and velocity-product generalized forces: Q = sum_b J_b^T m_b (g + sum_k w_k psidot_k^2),
/// written out for this tree: the sums of [`bias_and_gravity_generic`] in the same order (bitwise
/// equal, tested).
pub fn bias_and_gravity(m: &Model, k: &Kinematics, v: &[f64; NQ], qf: &mut [f64; NQ]) {
    let ms = masses(m);
    let g = -m.gravity;
    // J^T F of one link: the hip translation, then each segment angle of the chain in order
    #[inline(always)]
    fn push(qf: &mut [f64; NQ], dofs: &[usize], ws: &[[f64; 2]], f: [f64; 2]) {
        qf[0] += f[0];
        qf[1] += f[1];
        for (&d, w) in dofs.iter().zip(ws) {
            qf[d] += -w[1] * f[0] + w[0] * f[1];
        }
    }
    let h = k.com[0].w[0];
    let vh2 = v[HAT_DOF] * v[HAT_DOF];
    push(qf, &[HAT_DOF], &[h], [ms[0] * (0.0 + h[0] * vh2), ms[0] * (g + h[1] * vh2)]);
    for side in 0..2 {
        let t = LEG_DOF[side];
        let b = 1 + 3 * side;
        let a_t = k.com[b].w[0];
        let [th, a_s, _] = k.com[b + 1].w;
        let [_, sh, a_f] = k.com[b + 2].w;
        let (vt2, vs2, vf2) = (v[t] * v[t], v[t + 1] * v[t + 1], v[t + 2] * v[t + 2]);
        push(qf, &[t], &[a_t], [ms[b] * (0.0 + a_t[0] * vt2), ms[b] * (g + a_t[1] * vt2)]);
        let (x1, y1) = (0.0 + th[0] * vt2, g + th[1] * vt2);
        push(qf, &[t, t + 1], &[th, a_s], [ms[b + 1] * (x1 + a_s[0] * vs2), ms[b + 1] * (y1 + a_s[1] * vs2)]);
        let (x2, y2) = (x1 + sh[0] * vs2, y1 + sh[1] * vs2);
        push(qf, &[t, t + 1, t + 2], &[th, sh, a_f], [ms[b + 2] * (x2 + a_f[0] * vf2), ms[b + 2] * (y2 + a_f[1] * vf2)]);
    }
}

/// The bias and gravity forces as the sum over every body's chain: the definition, kept as the
/// reference for [`bias_and_gravity`].
pub fn bias_and_gravity_generic(m: &Model, k: &Kinematics, v: &[f64; NQ], qf: &mut [f64; NQ]) {
    let ms = masses(m);
    for b in 0..7 {
        let c = &k.com[b];
        let mut f = [0.0, -m.gravity];
        for a in 0..c.n {
            let w2 = v[c.dof[a]] * v[c.dof[a]];
            f[0] += c.w[a][0] * w2;
            f[1] += c.w[a][1] * w2;
        }
        c.apply([ms[b] * f[0], ms[b] * f[1]], qf);
    }
}

/// Add joint torques [side][ankle, knee, hip] (positive increases the interior angle).
pub fn apply_joint_torques(tau: &[[f64; 3]; 2], qf: &mut [f64; NQ]) {
    for side in 0..2 {
        for j in 0..3 {
            for (d, s) in joint_map(LEG_DOF[side], j) {
                qf[d] += s * tau[side][j];
            }
        }
    }
}

/// Solve A x = b in place for symmetric positive definite A (Cholesky). Returns false when A is
/// not positive definite (a diverged state).
pub fn solve_spd(a: &mut [[f64; NQ]; NQ], b: &mut [f64; NQ]) -> bool {
    // reciprocals of the diagonal: one division per row instead of one per element; the sums run
    // in the same order as the textbook loops, through slices so the bounds are checked once
    let mut inv = [0.0; NQ];
    for j in 0..NQ {
        let (_, tail) = a.split_at_mut(j);
        let row_j = &mut tail[0];
        let d = row_j[..j].iter().fold(row_j[j], |s, x| s - x * x);
        if !(d > 0.0) {
            return false;
        }
        let r = 1.0 / d.sqrt();
        inv[j] = r;
        let rj: [f64; NQ] = *row_j;
        for row_i in tail[1..].iter_mut() {
            let s = row_i[..j].iter().zip(&rj[..j]).fold(row_i[j], |s, (x, y)| s - x * y);
            row_i[j] = s * r;
        }
    }
    for i in 0..NQ {
        let s = a[i][..i].iter().zip(&b[..i]).fold(b[i], |s, (x, y)| s - x * y);
        b[i] = s * inv[i];
    }
    for i in (0..NQ).rev() {
        let mut s = b[i];
        for k in (i + 1)..NQ {
            s -= a[k][i] * b[k];
        }
        b[i] = s * inv[i];
    }
    true
}

type M3 = [[f64; 3]; 3];

/// LDL^T factor of a symmetric 3x3 block (lower triangle read): the unit lower factor's entries
/// below the diagonal and the reciprocals of D; None when the block is not positive definite
/// (a pivot not > 0). No square roots: the factorization is on the step's critical path, and a
/// division is shorter than a square root and a division.
#[inline(always)]
fn ldl3(a: &M3) -> Option<(M3, [f64; 3])> {
    let d0 = a[0][0];
    if !(d0 > 0.0) {
        return None;
    }
    let i0 = 1.0 / d0;
    let l10 = a[1][0] * i0;
    let l20 = a[2][0] * i0;
    let d1 = a[1][1] - l10 * a[1][0];
    if !(d1 > 0.0) {
        return None;
    }
    let i1 = 1.0 / d1;
    let e21 = a[2][1] - l20 * a[1][0];
    let l21 = e21 * i1;
    let d2 = a[2][2] - l20 * a[2][0] - l21 * e21;
    if !(d2 > 0.0) {
        return None;
    }
    Some(([[0.0; 3], [l10, 0.0, 0.0], [l20, l21, 0.0]], [i0, i1, 1.0 / d2]))
}

/// Solve L y = b for the unit lower factor of [`ldl3`].
#[inline(always)]
fn fwd3(l: &M3, b: [f64; 3]) -> [f64; 3] {
    let y0 = b[0];
    let y1 = b[1] - l[1][0] * y0;
    let y2 = b[2] - l[2][0] * y0 - l[2][1] * y1;
    [y0, y1, y2]
}

/// Solve L^T x = y for the unit lower factor of [`ldl3`].
#[inline(always)]
fn bwd3(l: &M3, y: [f64; 3]) -> [f64; 3] {
    let x2 = y[2];
    let x1 = y[1] - l[2][1] * x2;
    let x0 = y[0] - l[1][0] * x1 - l[2][0] * x2;
    [x0, x1, x2]
}

#[inline(always)]
fn block(a: &[[f64; NQ]; NQ], r0: usize, c0: usize) -> M3 {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[r0 + i][c0 + j];
        }
    }
    m
}

/// Solve A x = b for the symmetric positive definite matrix of one step, using its arrow
/// structure: the two legs' 3x3 blocks do not couple (no body, contact point or joint limit spans
/// both legs), so with the legs eliminated first and the hip position and trunk angle last the
/// factor has no fill-in. About half the work of the dense factorization. Falls back to
/// [`solve_spd`] if the leg-leg block is not zero. Returns false when A is not positive definite.
pub fn solve_arrow(a: &[[f64; NQ]; NQ], b: &mut [f64; NQ]) -> bool {
    let (l0, r0, h0) = (LEG_DOF[0], LEG_DOF[1], 0);
    if (0..3).any(|i| (0..3).any(|j| a[r0 + i][l0 + j] != 0.0)) {
        let mut m = *a;
        return solve_spd(&mut m, b);
    }
    let (fl, il) = match ldl3(&block(a, l0, l0)) {
        Some(f) => f,
        None => return false,
    };
    let (fr, ir) = match ldl3(&block(a, r0, r0)) {
        Some(f) => f,
        None => return false,
    };
    // U = A_HL L^-T row by row (each row of A_HL solved against the leg's unit factor) and
    // V = U D^-1; the Schur complement is S = A_HH - V U^T
    let ahl = block(a, h0, l0);
    let ahr = block(a, h0, r0);
    let ul = [fwd3(&fl, ahl[0]), fwd3(&fl, ahl[1]), fwd3(&fl, ahl[2])];
    let ur = [fwd3(&fr, ahr[0]), fwd3(&fr, ahr[1]), fwd3(&fr, ahr[2])];
    let scale = |u: &M3, inv: &[f64; 3]| -> M3 {
        let mut v = *u;
        for row in v.iter_mut() {
            for k in 0..3 {
                row[k] *= inv[k];
            }
        }
        v
    };
    let (vl, vr) = (scale(&ul, &il), scale(&ur, &ir));
    let mut s = block(a, h0, h0);
    for i in 0..3 {
        for j in 0..=i {
            let mut v = s[i][j];
            for k in 0..3 {
                v -= vl[i][k] * ul[j][k] + vr[i][k] * ur[j][k];
            }
            s[i][j] = v;
        }
    }
    let (fh, ih) = match ldl3(&s) {
        Some(f) => f,
        None => return false,
    };
    let yl = fwd3(&fl, [b[l0], b[l0 + 1], b[l0 + 2]]);
    let yr = fwd3(&fr, [b[r0], b[r0 + 1], b[r0 + 2]]);
    let mut bh = [b[h0], b[h0 + 1], b[h0 + 2]];
    for i in 0..3 {
        for k in 0..3 {
            bh[i] -= vl[i][k] * yl[k] + vr[i][k] * yr[k];
        }
    }
    let mut yh = fwd3(&fh, bh);
    for k in 0..3 {
        yh[k] *= ih[k];
    }
    let xh = bwd3(&fh, yh);
    // legs: x = L^-T (D^-1 y - V^T x_H)
    let mut zl = [0.0; 3];
    let mut zr = [0.0; 3];
    for k in 0..3 {
        zl[k] = il[k] * yl[k];
        zr[k] = ir[k] * yr[k];
        for i in 0..3 {
            zl[k] -= vl[i][k] * xh[i];
            zr[k] -= vr[i][k] * xh[i];
        }
    }
    let xl = bwd3(&fl, zl);
    let xr = bwd3(&fr, zr);
    b[h0..h0 + 3].copy_from_slice(&xh);
    b[l0..l0 + 3].copy_from_slice(&xl);
    b[r0..r0 + 3].copy_from_slice(&xr);
    true
}

/// Unconstrained forward dynamics with joint torques only (no contact, limits or muscles):
/// qacc = M^-1 (Q_gravity + Q_bias + Q_tau). Used to check the rigid-body dynamics.
pub fn forward_dynamics(m: &Model, q: &[f64; NQ], v: &[f64; NQ], tau: &[[f64; 3]; 2]) -> Option<[f64; NQ]> {
    let mut k = Kinematics::default();
    kinematics(m, q, v, &mut k);
    let mut mm = [[0.0; NQ]; NQ];
    mass_matrix(m, &k, &mut mm);
    let mut qf = [0.0; NQ];
    bias_and_gravity(m, &k, v, &mut qf);
    apply_joint_torques(tau, &mut qf);
    if solve_spd(&mut mm, &mut qf) { Some(qf) } else { None }
}

/// Kinetic and potential energy [J].
pub fn energy(m: &Model, q: &[f64; NQ], v: &[f64; NQ]) -> (f64, f64) {
    let mut k = Kinematics::default();
    kinematics(m, q, v, &mut k);
    let mut mm = [[0.0; NQ]; NQ];
    mass_matrix(m, &k, &mut mm);
    let mut ke = 0.0;
    for i in 0..NQ {
        for j in 0..NQ {
            ke += 0.5 * v[i] * mm[i][j] * v[j];
        }
    }
    let ms = masses(m);
    let pe: f64 = (0..7).map(|b| ms[b] * m.gravity * k.com[b].pos(k.hip)[1]).sum();
    (ke, pe)
}

/// Trunk pitch from vertical, forward positive [rad].
#[inline]
pub fn theta_trunk(q: &[f64; NQ]) -> f64 {
    -q[HAT_DOF]
}

/// Names of the points [`drawn_points`] gives, in order.
pub const DRAWN_POINTS: [&str; 10] = ["hip", "head", "knee_l", "ankle_l", "heel_l", "ball_l", "knee_r", "ankle_r", "heel_r", "ball_r"];

/// The points a drawing of pose `q` needs (see [`DRAWN_POINTS`]): the hip, the top of the HAT,
/// and per leg knee, ankle, heel and ball. The one forward kinematics behind the animation and
/// the web viewer.
pub fn drawn_points(m: &Model, q: &[f64; NQ]) -> [[f64; 2]; 10] {
    let mut k = Kinematics::default();
    kinematics(m, q, &[0.0; NQ], &mut k);
    drawn_points_of(m, &k, q)
}

/// [`drawn_points`] from the kinematics `k` of pose `q`, already computed.
pub fn drawn_points_of(m: &Model, k: &Kinematics, q: &[f64; NQ]) -> [[f64; 2]; 10] {
    let hip = k.hip;
    let ph = q[HAT_DOF];
    let mut out = [[0.0; 2]; 10];
    out[0] = hip;
    out[1] = [hip[0] - m.hat.length * crate::math::sin(ph), hip[1] + m.hat.length * crate::math::cos(ph)];
    for side in 0..2 {
        let o = 2 + 4 * side;
        out[o] = k.knee[side].pos(hip);
        out[o + 1] = k.ankle[side].pos(hip);
        out[o + 2] = k.contact[side][0].pos(hip);
        out[o + 3] = k.contact[side][1].pos(hip);
    }
    out
}
