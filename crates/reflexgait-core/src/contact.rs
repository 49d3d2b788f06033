//! Ground contact (reference A.4) as two stages of a step: the explicit spring forces and the
//! dampers each penetrating point brings into the implicit solve (`prepare`), then, at the new
//! velocity, the forces applied and the stick-slip latches (`latch`).

use crate::mechanics::{Chain, Kinematics, NQ};
use crate::model::Model;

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

/// One contact point within one step: the scratch of the contact stages and the solve.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PointStep {
    pub pos: [f64; 2],
    pub vel: [f64; 2],
    pub f0: [f64; 2],
    pub damp: [f64; 2],
    // sliding: F_x = -slide * mu_sl * F_y, with F_y the implicit normal force of this step
    pub slide: f64,
    // penetrating (the law applies) and in this pass's active set
    pub pen: bool,
    pub on: bool,
}

/// The contact points of a step [side][heel, ball].
pub(crate) type Points = [[PointStep; 2]; 2];

/// Springs explicit, dampers implicit: every penetrating point with its explicit force and
/// damping. Returns each leg's vertical load as sensed: the forces applied over the last step.
#[inline]
pub(crate) fn prepare(m: &Model, k: &Kinematics, v: &[f64; NQ], latches: &[[ContactPoint; 2]; 2], pts: &mut Points) -> [f64; 2] {
    let c = &m.contact;
    // one division per law and step rather than one per point
    let (inv_vy, inv_vx) = (1.0 / c.max_relax_speed_y, 1.0 / c.max_relax_speed_x);
    let mut leg_fy = [0.0; 2];
    for side in 0..2 {
        for p in 0..2 {
            let ch: &Chain = &k.contact[side][p];
            let ps = &mut pts[side][p];
            ps.pos = ch.pos(k.hip);
            ps.vel = ch.vel(v);
            let (h, slope) = m.terrain.height_slope(ps.pos[0]);
            let delta = h - ps.pos[1];
            let cp = &latches[side][p];
            if delta <= 0.0 {
                continue;
            }
            // every penetrating point enters the implicit solve; whether it pushes is decided
            // there, at v_{n+1} (the active-set pass). Deciding from the explicit force at
            // v_n dropped a point that the implicit damper would have held, so the ball of a
            // loaded foot alternated between full and zero force on successive steps.
            let cy = c.stiffness_y * delta * inv_vy;
            let (fx0, cx) = if cp.sliding {
                // sliding friction is mu_sl times the normal force of the same step, solved with
                // it. Taken from the last step's normal force instead, it alternated with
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
        leg_fy[side] = latches[side][0].force[1] + latches[side][1].force[1];
    }
    leg_fy
}

/// At the new velocity `v`: the force each point applied, and the stick-slip latches.
#[inline]
pub(crate) fn latch(m: &Model, k: &Kinematics, v: &[f64; NQ], pts: &Points, latches: &mut [[ContactPoint; 2]; 2]) {
    let (c, dt) = (&m.contact, m.sim.dt);
    for side in 0..2 {
        for p in 0..2 {
            let ps = &pts[side][p];
            let cp = &mut latches[side][p];
            let vn = k.contact[side][p].vel(v);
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
}
