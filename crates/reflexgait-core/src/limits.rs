//! Soft joint limits (reference A.3) as stages of a step: τ = -k Δφ - (k |Δφ| / ω_max) φ̇ while
//! the bracket is positive; the spring part explicit, the damper implicit (the solve decides
//! which limits push, as for contact).

use crate::mechanics::{joint_map, Kinematics, LEG_DOF, NQ};
use crate::model::Model;

/// One joint limit within one step.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct LimitStep {
    // beyond the limit (the law applies)
    pub beyond: bool,
    // in this pass's active set
    pub active: bool,
    pub tau0: f64,
    pub damp: f64,
}

/// The limits of a step [side][ankle, knee, hip].
pub(crate) type Limits = [[LimitStep; 3]; 2];

/// Every limit the joint angles are beyond, with its explicit torque and damping.
#[inline]
pub(crate) fn prepare(m: &Model, k: &Kinematics) -> Limits {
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
    lims
}

/// The torque of the limit at velocity `v` (only call for a limit in the law).
#[inline]
pub(crate) fn torque(l: &LimitStep, side: usize, j: usize, v: &[f64; NQ]) -> f64 {
    let map = joint_map(LEG_DOF[side], j);
    l.tau0 - l.damp * (map[0].1 * v[map[0].0] + map[1].1 * v[map[1].0])
}

/// The torques the active limits apply at the new velocity [side][ankle, knee, hip].
#[inline]
pub(crate) fn applied(lims: &Limits, v: &[f64; NQ]) -> [[f64; 3]; 2] {
    let mut tau = [[0.0; 3]; 2];
    for side in 0..2 {
        for j in 0..3 {
            let l = &lims[side][j];
            tau[side][j] = if l.active { torque(l, side, j, v) } else { 0.0 };
        }
    }
    tau
}
