//! Ground contact (reference A.4) as two stages of a step: the explicit spring forces and the
//! dampers each penetrating point brings into the implicit solve (`prepare`), then, at the new
//! velocity, the forces applied and the stick-slip latches (`latch`).

use crate::mechanics::{Chain, Kinematics, NQ};
use crate::model::{ContactParams, Model};
use crate::terrain::{self, Face, Nearer};

/// Stick-slip latch of one contact point.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactPoint {
    /// true while sliding (also out of contact)
    pub sliding: bool,
    /// anchor of stiction along the surface [m]: x on the ground, y on a face
    pub x0: f64,
    /// applied force [N]
    pub force: [f64; 2],
    /// whether the point is on a face (its anchor is a y)
    pub face: bool,
    /// whether the ground under the point itself held it in the last step (the vertical law at
    /// its own x, neither a face nor the level at a face's foot)
    pub tread: bool,
}

/// One contact point within one step: the scratch of the contact stages and the solve.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PointStep {
    pub pos: [f64; 2],
    pub vel: [f64; 2],
    pub f0: [f64; 2],
    pub damp: [f64; 2],
    // sliding: F_t = -slide * mu_sl * F_n, with F_n the implicit normal force of this step
    pub slide: f64,
    // penetrating (the law applies) and in this pass's active set
    pub pen: bool,
    pub on: bool,
    // the normal's axis (1: the ground, 0: a face) and its sign along that axis
    pub axis: usize,
    pub sgn: f64,
    // friction from sliding (no stiction anchor on this surface this step)
    pub unlatched: bool,
    // held by the vertical law at its own x (not a face, not a face's foot)
    pub tread: bool,
}

impl PointStep {
    /// The point's force [F_x, F_y] at the velocity `vel`: the normal law along `axis`, and
    /// along the other axis sliding friction or the stiction spring.
    #[inline]
    pub(crate) fn force_at(&self, vel: [f64; 2], mu_slide: f64) -> [f64; 2] {
        if self.axis == 1 {
            self.force_along::<1, 0>(vel, mu_slide)
        } else {
            self.force_along::<0, 1>(vel, mu_slide)
        }
    }

    // the axes as constants: the ground's law compiles as it did before faces had one
    #[inline(always)]
    fn force_along<const N: usize, const T: usize>(&self, vel: [f64; 2], mu_slide: f64) -> [f64; 2] {
        let f_n = self.f0[N] - self.damp[N] * vel[N];
        let sgn = if N == 1 { 1.0 } else { self.sgn };
        let f_t = if self.slide != 0.0 { -self.slide * mu_slide * sgn * f_n } else { self.f0[T] - self.damp[T] * vel[T] };
        let mut f = [0.0; 2];
        f[N] = f_n;
        f[T] = f_t;
        f
    }

    /// The normal force at `vel` relative to its spring: 1 + (penetration rate) / v_max, and
    /// negative when the point would pull.
    #[inline]
    pub(crate) fn relative_normal(&self, vel: [f64; 2], max_relax_speed: f64) -> f64 {
        if self.axis == 1 {
            (self.f0[1] - self.damp[1] * vel[1]) / (self.damp[1] * max_relax_speed)
        } else {
            self.sgn * (self.f0[0] - self.damp[0] * vel[0]) / (self.damp[0] * max_relax_speed)
        }
    }

    /// Friction along the surface, tangent axis `T`: the stiction spring on the latch's anchor,
    /// or sliding friction when the latch slides or was set on the other kind of surface.
    #[inline(always)]
    fn tangent<const T: usize>(&mut self, c: &ContactParams, cp: &ContactPoint, on_face: bool, inv_vx: f64) {
        self.unlatched = cp.sliding || cp.face != on_face;
        if self.unlatched {
            // sliding friction is mu_sl times the normal force of the same step, solved with
            // it. Taken from the last step's normal force instead, it alternated with
            // it: a loaded sliding ball got full and zero force on successive steps.
            // sgn(0) = 0: a point at rest feels no sliding friction
            self.slide = if self.vel[T] > 0.0 { 1.0 } else if self.vel[T] < 0.0 { -1.0 } else { 0.0 };
            self.f0[T] = 0.0;
            self.damp[T] = 0.0;
        } else {
            let dx = self.pos[T] - cp.x0;
            self.f0[T] = -c.stiffness_x * dx;
            self.damp[T] = c.stiffness_x * dx.abs() * inv_vx;
        }
    }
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
            ps.pen = true;
            ps.on = true;
            // a point that the ground under it held last step, and that is over a tread (not
            // over a face's ramp), stays on that tread rather than meet a face: near the edge of
            // a step down the face was nearer horizontally than the tread above, and a loaded
            // ball that had sunk its few millimetres there lost its support and slid down into
            // the step. A point below a face's foot is still held by the level it came from (and
            // is no tread's: from there, the tread above is the whole step away)
            let stood = cp.tread && cp.force[1] > 0.0 && !terrain::is_face_slope(slope);
            let near = match m.terrain.face(ps.pos[0], ps.pos[1], delta) {
                Some(Nearer::Face(_)) if stood => None,
                near => near,
            };
            ps.tread = near.is_none();
            match near {
                Some(Nearer::Face(f)) => face_law(c, &f, cp, ps, inv_vy, inv_vx),
                Some(Nearer::Foot { depth }) => ground_law(c, cp, ps, depth, 0.0, inv_vy, inv_vx),
                None => ground_law(c, cp, ps, delta, slope, inv_vy, inv_vx),
            }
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
            if !ps.on {
                // out of contact: the latch resets to sliding (A.4)
                cp.force = [0.0, 0.0];
                cp.sliding = true;
                cp.face = false;
                cp.tread = false;
                cp.x0 = ps.pos[0] + dt * vn[0];
                continue;
            }
            if ps.axis == 1 {
                latch_along::<1, 0>(c, dt, ps, vn, cp);
            } else {
                latch_along::<0, 1>(c, dt, ps, vn, cp);
            }
            cp.tread = ps.tread;
        }
    }
}

/// A point below the ground at depth `delta` where it has slope `slope`: A.4's vertical law.
#[inline(always)]
fn ground_law(c: &ContactParams, cp: &ContactPoint, ps: &mut PointStep, delta: f64, slope: f64, inv_vy: f64, inv_vx: f64) {
    // explicit part k δ + c_y h' ẋ; the -c_y ẏ part is implicit
    let cy = c.stiffness_y * delta * inv_vy;
    ps.f0[1] = c.stiffness_y * delta + cy * slope * ps.vel[0];
    ps.damp[1] = cy;
    ps.axis = 1;
    ps.sgn = 1.0;
    ps.tangent::<0>(c, cp, false, inv_vx);
}

/// A point nearer a face than the ground above: the normal law horizontally, at the depth
/// into the face, with the penetration rate n (x_f' - x'), x_f' = y'/slope explicit as the
/// ground's slope * x' is. The vertical law here took the whole rise under a toe that had
/// moved 1 mm, and its damper the rise rate slope * x': over a thousand body weights lifting
/// a toe that met a step.
#[inline(never)]
fn face_law(c: &ContactParams, f: &Face, cp: &ContactPoint, ps: &mut PointStep, inv_vy: f64, inv_vx: f64) {
    let cf = c.stiffness_y * f.depth * inv_vy;
    ps.f0[0] = f.normal * c.stiffness_y * f.depth + cf * ps.vel[1] / f.slope;
    ps.damp[0] = cf;
    ps.axis = 0;
    ps.sgn = f.normal;
    // friction along the face: its anchor holds only on the surface it was set on
    ps.tangent::<1>(c, cp, true, inv_vx);
}

/// The force applied and the latch, normal axis `N` and tangent `T`.
#[inline(always)]
fn latch_along<const N: usize, const T: usize>(c: &ContactParams, dt: f64, ps: &PointStep, vn: [f64; 2], cp: &mut ContactPoint) {
    let f = ps.force_along::<N, T>(vn, c.mu_slide);
    cp.force = f;
    let along = ps.pos[T] + dt * vn[T];
    if ps.unlatched {
        // the latch closes when the speed falls below v_lim, or when the sliding velocity
        // changed sign within the step (it passed through zero)
        cp.x0 = along;
        cp.face = N == 0;
        cp.sliding = !(vn[T].abs() < c.v_stick || vn[T] * ps.vel[T] < 0.0);
    } else if f[T].abs() > c.mu_stick * (if N == 1 { 1.0 } else { ps.sgn } * f[N]) {
        cp.sliding = true;
        cp.x0 = along;
    }
}
