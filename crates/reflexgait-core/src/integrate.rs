//! The implicit step of the rigid body: (M + dt D) (v' - v) = dt (Q - D v), with the dampers of
//! the contact points and joint limits in D. Which of those unilateral elements push is decided
//! at v' by an active set, solved again until it settles; sliding friction couples a point's
//! tangential force to its implicit normal force (F_x to F_y on the ground, F_y to F_x on a
//! step's face) through a low-rank term (Woodbury).

use crate::contact::Points;
use crate::limits::{self, Limits};
use crate::mechanics::{self, joint_map, Kinematics, LEG_DOF, NQ};
use crate::model::Model;

/// Most solves of one step's active set; a set still changing then keeps its last solution.
pub const MAX_ACTIVE_SET_PASSES: usize = 8;

/// The new velocity and whether the active set settled within the passes allowed (else the
/// last solution, with the set it was solved with), or None when no pass could be solved (the
/// state has diverged). `qf` holds the generalized forces so far (muscles, pushes); gravity and
/// bias forces are added here. `mm` is scratch for the mass matrix.
// the step's stages hand their state to the solve as separate borrows, since `Data` is split
// among them; a struct of them would only rename these
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve(m: &Model, k: &Kinematics, mm: &mut [[f64; NQ]; NQ], v: &[f64; NQ], qf: &mut [f64; NQ], pts: &mut Points, lims: &mut Limits, prev: &mut Unilateral) -> Option<([f64; NQ], bool)> {
    // the full start and the forces so far, kept when the step starts from a smaller set
    let full = prev.start(pts, lims).map(|bits| (bits, *qf));
    let mut r = solve_in(m, k, mm, v, qf, pts, lims, MAX_ACTIVE_SET_PASSES);
    if let Some((bits, qf0)) = full {
        if !matches!(r, Some((_, true))) {
            // a set that does not settle keeps the last pass's solution, which depends on where
            // the passes began: solved again from the full start (the solve changes only the
            // set's flags and adds to `qf`), so the step is the one a full start gives, settled
            // or not
            set_active(bits, pts, lims);
            *qf = qf0;
            r = solve_again(m, k, mm, v, qf, pts, lims);
        }
    }
    *prev = Unilateral::of(pts, lims);
    r
}

/// Which unilateral elements were in the law and which pushed at the end of the last step. An
/// element that was in the law and did not push starts the next step's active set outside it:
/// a heel rising off the ground penetrates for many steps while it pulls, and starting it inside
/// cost a second pass at each of them.
#[derive(Clone, Copy, Debug, Default)]
pub struct Unilateral {
    pen: u16,
    on: u16,
}

impl Unilateral {
    fn of(pts: &Points, lims: &Limits) -> Unilateral {
        Unilateral { pen: flags(pts, lims, |p| p.pen, |l| l.beyond), on: active_set(pts, lims) }
    }

    // start this step's set with the elements that were in the law and did not push left out
    // (after `prepare`, every element in the law is inside); the full start's set when that
    // changed it, for a second solve
    fn start(&self, pts: &mut Points, lims: &mut Limits) -> Option<u16> {
        let off = self.pen & !self.on;
        if off == 0 {
            return None;
        }
        let full = active_set(pts, lims);
        (full & off != 0).then(|| {
            set_active(full & !off, pts, lims);
            full
        })
    }
}

// the rare second solve of a step, kept out of the step's line
#[cold]
#[inline(never)]
fn solve_again(m: &Model, k: &Kinematics, mm: &mut [[f64; NQ]; NQ], v: &[f64; NQ], qf: &mut [f64; NQ], pts: &mut Points, lims: &mut Limits) -> Option<([f64; NQ], bool)> {
    solve_in(m, k, mm, v, qf, pts, lims, MAX_ACTIVE_SET_PASSES)
}

/// [`solve`] with at most `passes` active-set passes.
#[allow(clippy::too_many_arguments)]
#[inline]
fn solve_in(m: &Model, k: &Kinematics, mm: &mut [[f64; NQ]; NQ], v: &[f64; NQ], qf: &mut [f64; NQ], pts: &mut Points, lims: &mut Limits, passes: usize) -> Option<([f64; NQ], bool)> {
    let dt = m.sim.dt;
    // (M + dt D) v+ = M v + dt Q, solved for the increment,
    // (M + dt D) (v+ - v) = dt (Q - D v), which needs no product M v
    mechanics::mass_matrix(m, k, mm);
    mechanics::bias_and_gravity(m, k, v, qf);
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
    let mut used = 0u16;
    for pass in 0..passes {
        // the dampers are added to M in place; the rare repeat rebuilds M rather than every
        // step keeping a copy
        if pass > 0 {
            mechanics::mass_matrix(m, k, mm);
        }
        let mut rhs = rhs0;
        // sliding points couple F_t to F_n: A + U V^T with one column pair per sliding point
        let mut su = [[0.0; NQ]; 4];
        let mut sv = [[0.0; NQ]; 4];
        let n_slide = assemble(m, k, v, pts, lims, mm, &mut rhs, &mut su, &mut sv);
        if !mechanics::solve_arrow(mm, &mut rhs) || (n_slide > 0 && !woodbury(mm, &mut su, &sv, n_slide, &mut rhs)) || rhs.iter().any(|x| !x.is_finite()) {
            break;
        }
        for i in 0..NQ {
            v_new[i] = v[i] + rhs[i];
        }
        solved = true;
        have = true;
        used = active_set(pts, lims);
        if !revise(m, k, &v_new, pts, lims) {
            break;
        }
        solved = false;
    }
    if solved {
        return Some((v_new, true));
    }
    // an active set that still changed falls back to its last solution, with the set that
    // solution was solved with, so that the forces the step records are the ones it applied;
    // no solution at all is a diverged state
    if !have {
        return None;
    }
    set_active(used, pts, lims);
    Some((v_new, false))
}

/// The active-set flags of the contact points and the limits, as bits.
#[inline]
fn active_set(pts: &Points, lims: &Limits) -> u16 {
    flags(pts, lims, |p| p.on, |l| l.active)
}

/// One flag of each contact point and limit, as the bits [`set_active`] reads.
#[inline]
fn flags(pts: &Points, lims: &Limits, point: impl Fn(&crate::contact::PointStep) -> bool, limit: impl Fn(&crate::limits::LimitStep) -> bool) -> u16 {
    let mut bits = 0u16;
    for side in 0..2 {
        for p in 0..2 {
            bits |= (point(&pts[side][p]) as u16) << (side * 5 + p);
        }
        for j in 0..3 {
            bits |= (limit(&lims[side][j]) as u16) << (side * 5 + 2 + j);
        }
    }
    bits
}

/// Restore the flags [`active_set`] took.
#[inline]
fn set_active(bits: u16, pts: &mut Points, lims: &mut Limits) {
    for side in 0..2 {
        for p in 0..2 {
            pts[side][p].on = bits >> (side * 5 + p) & 1 == 1;
        }
        for j in 0..3 {
            lims[side][j].active = bits >> (side * 5 + 2 + j) & 1 == 1;
        }
    }
}

/// Add the active elements to the system: their forces at v to `rhs` and their dampers to `a`;
/// the sliding points' coupling columns go to `su`, `sv`. Returns how many points slide.
#[allow(clippy::too_many_arguments)]
#[inline]
fn assemble(
    m: &Model,
    k: &Kinematics,
    v: &[f64; NQ],
    pts: &Points,
    lims: &Limits,
    a: &mut [[f64; NQ]; NQ],
    rhs: &mut [f64; NQ],
    su: &mut [[f64; NQ]; 4],
    sv: &mut [[f64; NQ]; 4],
) -> usize {
    let (c, dt) = (&m.contact, m.sim.dt);
    let mut n_slide = 0;
    for side in 0..2 {
        for p in 0..2 {
            let ps = &pts[side][p];
            if !ps.on {
                continue;
            }
            let ch = &k.contact[side][p];
            // the point's force at v: the explicit part and the damper at the step's start
            let f_v = ps.force_at(ps.vel, c.mu_slide);
            ch.apply([dt * f_v[0], dt * f_v[1]], rhs);
            ch.add_damping(dt * ps.damp[0], dt * ps.damp[1], a);
            if ps.slide != 0.0 {
                // d(J_t^T F_t)/dv = -slide mu sgn c_n J_t^T J_n, t the tangent and n the normal
                let (n, t) = (ps.axis, 1 - ps.axis);
                let jt = ch.jac_row(t);
                let g = -dt * ps.slide * c.mu_slide * ps.sgn * ps.damp[n];
                for i in 0..NQ {
                    su[n_slide][i] = g * jt[i];
                }
                sv[n_slide] = ch.jac_row(n);
                n_slide += 1;
            }
        }
        for j in 0..3 {
            let l = &lims[side][j];
            if !l.active {
                continue;
            }
            let map = joint_map(LEG_DOF[side], j);
            let tau_v = limits::torque(l, side, j, v);
            for (da, sa) in map {
                rhs[da] += dt * sa * tau_v;
                for (db, sb) in map {
                    a[da][db] += dt * l.damp * sa * sb;
                }
            }
        }
    }
    n_slide
}

/// Review the active set at the solution `v_new`: elements that would push join, the one that
/// pulls hardest leaves. Returns whether the set changed.
#[inline]
fn revise(m: &Model, k: &Kinematics, v_new: &[f64; NQ], pts: &mut Points, lims: &mut Limits) -> bool {
    let c = &m.contact;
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
            let vn = k.contact[side][p].vel(v_new);
            // F_n / (k delta) = 1 + (penetration rate) / v_max
            let rel = ps.relative_normal(vn, c.max_relax_speed_y);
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
    changed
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

/// The state update of semi-implicit Euler: v_{n+1} from the solve, then q_{n+1} = q_n + dt v_{n+1}.
#[inline]
pub fn advance(dt: f64, v_new: [f64; NQ], q: &mut [f64; NQ], v: &mut [f64; NQ]) {
    *v = v_new;
    for i in 0..NQ {
        q[i] += dt * v[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{self, PointStep};

    #[test]
    fn a_set_that_does_not_settle_keeps_the_flags_its_solution_was_solved_with() {
        // at the first state of the default walk whose active set changes in its solve (solved
        // here without the muscles' torques, which the set's bookkeeping does not need), allow
        // one pass: the solve falls back to that pass's solution, and the flags the step goes on
        // to take the applied forces and the latches from must be the ones it was solved with
        let m = crate::load(None, "gh2010", None, &[]).unwrap();
        let mut d = crate::Data::new(&m);
        for _ in 0..40_000 {
            let mut kin = Kinematics::default();
            mechanics::kinematics(&m, &d.q, &d.v, &mut kin);
            let mut pts = [[PointStep::default(); 2]; 2];
            contact::prepare(&m, &kin, &d.v, &d.contact, &mut pts);
            let lims = limits::prepare(&m, &kin);
            let prepared = active_set(&pts, &lims);
            let mut mm = [[0.0; NQ]; NQ];
            let (mut p_all, mut l_all) = (pts, lims);
            let settled = solve_in(&m, &kin, &mut mm, &d.v, &mut [0.0; NQ], &mut p_all, &mut l_all, MAX_ACTIVE_SET_PASSES);
            if settled.is_some_and(|(_, ok)| ok) && active_set(&p_all, &l_all) != prepared {
                let (mut p_one, mut l_one) = (pts, lims);
                let first = solve_in(&m, &kin, &mut mm, &d.v, &mut [0.0; NQ], &mut p_one, &mut l_one, 1);
                assert!(first.is_some_and(|(_, ok)| !ok), "one pass settled a set that changes");
                assert_eq!(active_set(&p_one, &l_one), prepared, "the fallback kept the revised flags");
                return;
            }
            crate::step(&m, &mut d);
        }
        panic!("no step of 5 s changed its active set");
    }
}
