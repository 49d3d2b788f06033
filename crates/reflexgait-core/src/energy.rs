//! Muscle metabolic energy rate, Umberger (2010) (a revision of Umberger et al. 2003): activation
//! and maintenance heat, shortening and lengthening heat, and positive CE work. Parameters come from
//! `models/<name>/energy.toml`; equations and sources are in docs/energy.md.

use crate::cfg::{parse, Range, Reader};
use crate::error::Result;
use crate::names::MUSCLE_NAMES;
use crate::math::at_least;

/// Energy model parameters.
#[derive(Clone, Debug)]
pub struct EnergyParams {
    /// S, aerobic scaling
    pub aerobic_scale: f64,
    /// sigma [Pa]
    pub specific_tension: f64,
    /// rho [kg/m^3]
    pub density: f64,
    /// alpha_L / alpha_S,ST
    pub lengthening_coefficient: f64,
    /// count negative CE work
    pub negative_work: bool,
    /// floor on the total heat rate [W/kg]
    pub min_heat_rate: f64,
    /// v_max,FT / v_max,ST
    pub vmax_ft_over_st: f64,
    /// basal rate [W/kg body mass]
    pub basal_rate: f64,
    /// slow-twitch fraction per muscle, in the model's muscle order
    pub slow_twitch: [f64; 7],
    /// interval at which the metabolic power is sampled for the energy integral [s], rounded to
    /// whole steps; 0 samples every step
    pub sample_interval: f64,
}

impl EnergyParams {
    /// Parse `energy.toml` (its text, read from `file`).
    pub fn parse(file: &str, text: &str) -> Result<EnergyParams> {
        let t = parse(file, text)?;
        let r = Reader::new(file, &t);
        r.format_version()?;
        let st = r.table("slow_twitch")?;
        let mut slow_twitch = [0.0; 7];
        for (i, n) in MUSCLE_NAMES.iter().enumerate() {
            slow_twitch[i] = st.f64(n, Range::closed(0.0, 1.0))?;
        }
        st.finish()?;
        let p = EnergyParams {
            aerobic_scale: r.f64("aerobic_scale", Range::positive(10.0))?,
            specific_tension: r.f64("specific_tension", Range::positive(1e8))?,
            density: r.f64("density", Range::positive(1e5))?,
            lengthening_coefficient: r.f64("lengthening_coefficient", Range::non_negative(10.0))?,
            negative_work: r.bool_or("negative_work", false)?,
            min_heat_rate: r.f64("min_heat_rate", Range::non_negative(100.0))?,
            vmax_ft_over_st: r.f64("vmax_ft_over_st", Range::positive(10.0))?,
            basal_rate: r.f64("basal_rate", Range::non_negative(10.0))?,
            slow_twitch,
            sample_interval: r.f64_or("sample_interval", 0.0, Range::non_negative(0.1))?,
        };
        if !r.has("negative_work") {
            return Err(r.err("negative_work", "missing required key (true or false)"));
        }
        r.finish()?;
        Ok(p)
    }

    /// Muscle mass m = (F_max / sigma) rho l_opt [kg].
    pub fn muscle_mass(&self, f_max: f64, l_opt: f64) -> f64 {
        f_max / self.specific_tension * self.density * l_opt
    }
}

/// Metabolic power of one muscle [W].
///
/// `l_opt` optimal fiber length [m] and `v_max` maximum shortening speed [l_opt/s] of the muscle,
/// `stim` excitation, `act` activation, `l_norm` = l_ce/l_opt, `v_ce` fiber velocity [m/s]
/// (positive lengthening), `f_ce` contractile force [N], `f_iso` = f_L, `st` slow-twitch fraction.
#[allow(clippy::too_many_arguments)]
pub fn muscle_power(p: &EnergyParams, l_opt: f64, v_max: f64, mass: f64, st: f64, stim: f64, act: f64, l_norm: f64, v_ce: f64, f_ce: f64, f_iso: f64) -> f64 {
    let a = effective_activation(stim, act);
    let a06 = crate::math::exp(0.6 * crate::math::ln(a));
    muscle_power_at(p, l_opt, v_max, mass, st, a, a06, l_norm, v_ce, f_ce, f_iso)
}

/// The activation Umberger's heat rates take: the excitation while it exceeds the activation,
/// else their mean (never below 0).
#[inline]
pub fn effective_activation(stim: f64, act: f64) -> f64 {
    at_least(if stim > act { stim } else { 0.5 * (stim + act) }, 0.0)
}

/// [`muscle_power`] of the effective activation `a` and `a06` = a^0.6, which the walk computes
/// for its fourteen muscles at once (`sim::metabolic_power`) as e^(0.6 ln a), in lanes
/// (`math::log_lanes`, `math::exp_lanes`): libm's `pow` has no lane-wise port and took 200
/// instructions a call, 40 % of the energy's cost. That product is within 4 ulp of pow's for
/// activations from the shipped 0.01 floor up (9 ulp at 1e-3, more only far below: a negligible
/// absolute error), and bitwise the scalar `exp(0.6 * ln(a))` that [`muscle_power`] takes.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn muscle_power_at(p: &EnergyParams, l_opt: f64, v_max: f64, mass: f64, st: f64, a: f64, a06: f64, l_norm: f64, v_ce: f64, f_ce: f64, f_iso: f64) -> f64 {
    let ft = 1.0 - st;
    let s = p.aerobic_scale;
    // activation-maintenance heat [W/kg]
    let mut h_am = (128.0 * ft + 25.0) * a06 * s;
    // shortening-lengthening heat [W/kg], velocity in l_opt/s
    let v = v_ce / l_opt;
    let v_max_ft = v_max;
    let v_max_st = v_max / p.vmax_ft_over_st;
    let alpha_st = 100.0 / v_max_st;
    let alpha_ft = 153.0 / v_max_ft;
    let mut h_sl = if v <= 0.0 {
        (-alpha_st * v * st - alpha_ft * v * ft) * a * a * s
    } else {
        p.lengthening_coefficient * alpha_st * v * a * s
    };
    // on the descending limb heat scales with the isometric force capacity
    if l_norm > 1.0 {
        h_am *= 0.4 + 0.6 * f_iso;
        h_sl *= f_iso;
    }
    let heat = at_least(h_am + h_sl, p.min_heat_rate);
    // CE work rate [W/kg]: shortening is positive work
    let mut w = -f_ce * v_ce / mass;
    if !p.negative_work {
        w = at_least(w, 0.0);
    }
    mass * (heat + w)
}

/// Metabolic cost of transport (dimensionless): `(energy + basal_rate mass duration) / (mass
/// gravity distance)`, the muscles' metabolic `energy` [J] and the whole body's basal rate
/// [W/kg] over `duration` [s], per body weight [N] and `distance` walked [m]. The analysis of a
/// recording computes it here (`_core.cost_of_transport`, over the steady cycles, with the mean
/// power and the speed as the energy and the distance of one second), and so does the summary
/// of a walk (`sim::summarize`, over the whole walk).
pub fn cost_of_transport(energy: f64, basal_rate: f64, mass: f64, gravity: f64, duration: f64, distance: f64) -> f64 {
    (energy + basal_rate * mass * duration) / (mass * gravity * distance)
}
