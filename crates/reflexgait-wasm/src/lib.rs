//! reflexgait-wasm: the unchanged core behind wasm-bindgen, for the live walker of `web/`.
//!
//! A [`Walker`] owns a `Model` and a `Data` and steps them with `sim::advance`, the very function
//! native rollouts use, so that a walk in the browser is the native walk (bitwise: the core takes
//! its transcendental functions from the `libm` crate on every target). Everything a page needs
//! to draw one instant is one flat `Float64Array` (`frame`), laid out by `frame_names`.

use reflexgait_core::mechanics::{self, Kinematics, NQ};
use reflexgait_core::model::{JOINT_NAMES, MUSCLE_NAMES, SIDES};
use reflexgait_core::scenario::{combine, Push, Scenario};
use reflexgait_core::sim::{self, Data, Metrics, Status};
use reflexgait_core::{builtin, ConfigError, Model};
use wasm_bindgen::prelude::*;

fn js_err(e: ConfigError) -> JsError {
    JsError::new(&e.to_string())
}

fn to_json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("plain data serializes")
}

/// The shipped controllers, their parameter sets, the default set of each and the example
/// scenarios, as JSON: `{"controllers": {name: {"sets": [...], "default": set}}, "scenarios": {name: toml},
/// "version": v, "simd128": bool}`; `simd128` says whether the muscle stage runs in lanes.
#[wasm_bindgen]
pub fn catalog() -> String {
    let mut cs = serde_json::Map::new();
    for c in builtin::controllers() {
        let sets = builtin::params(&c);
        let default = reflexgait_core::default_params(&c);
        cs.insert(c.clone(), serde_json::json!({ "sets": sets, "default": default }));
    }
    let mut sc = serde_json::Map::new();
    for s in builtin::scenarios() {
        sc.insert(s.clone(), builtin::get(&format!("scenarios/{}.toml", s)).unwrap_or("").into());
    }
    to_json(&serde_json::json!({ "controllers": cs, "scenarios": sc, "version": env!("CARGO_PKG_VERSION"), "simd128": cfg!(target_feature = "simd128") }))
}

/// Names of the channels of [`Walker::frame`], in order, as JSON.
#[wasm_bindgen]
pub fn frame_names() -> String {
    to_json(&names())
}

fn names() -> Vec<String> {
    let mut n: Vec<String> = ["time", "x_com", "v_com"].iter().map(|s| s.to_string()).collect();
    for p in mechanics::DRAWN_POINTS {
        n.push(format!("{}_x", p));
        n.push(format!("{}_y", p));
    }
    for s in SIDES {
        for m in MUSCLE_NAMES {
            n.push(format!("act_{}_{}", m, s));
        }
    }
    for s in SIDES {
        n.push(format!("grf_x_{}", s));
        n.push(format!("grf_y_{}", s));
        n.push(format!("cop_x_{}", s));
        n.push(format!("stance_{}", s));
        for j in JOINT_NAMES {
            n.push(format!("phi_{}_{}", j, s));
        }
    }
    n.push("theta_trunk".into());
    n.push("running".into());
    // the push on the trunk during the step that ended [N] (button or scenario): the arrow drawn
    n.push("push_x".into());
    n
}

/// The drawn points of a pose, flat (x, y each), in the order of `mechanics::DRAWN_POINTS`.
fn points(m: &Model, q: &[f64; NQ], out: &mut Vec<f64>) {
    for p in mechanics::drawn_points(m, q) {
        out.extend_from_slice(&p);
    }
}

/// One walk, stepped from JavaScript.
#[wasm_bindgen]
pub struct Walker {
    // the loaded model with the set and the sliders applied, on the model's own ground
    base: Model,
    // base with the scenario applied (terrain, delays, disturbances), and the pushes given since
    // the last reset
    model: Model,
    // the scenario as loaded
    scenario: Scenario,
    data: Data,
    metrics: Metrics,
    energy: bool,
}

#[wasm_bindgen]
impl Walker {
    /// A walker for `controller` with the shipped parameter set `params` ("" for the default).
    #[wasm_bindgen(constructor)]
    pub fn new(controller: &str, params: &str) -> Result<Walker, JsError> {
        let p = if params.is_empty() { None } else { Some(params) };
        let base = reflexgait_core::load(None, controller, p, &[]).map_err(js_err)?;
        Ok(Walker::of_model(base))
    }

    /// Why params TOML text for `controller` may not walk as meant ("" if nothing): the note the
    /// CLI prints for a file without a `base` that leaves free values out.
    pub fn params_note(controller: &str, file: &str, text: &str) -> Result<String, JsError> {
        Ok(reflexgait_core::Controller::load(controller).map_err(js_err)?.partial_set_note(file, text).unwrap_or_default())
    }

    /// A walker for a params TOML text (an exported or saved set); `file` names it in errors.
    pub fn from_params_text(controller: &str, file: &str, text: &str) -> Result<Walker, JsError> {
        Ok(Walker::of_model(reflexgait_core::load_params_text(controller, file, text).map_err(js_err)?))
    }

    /// The walker of a run's `config.resolved.toml`: its controller, values and body, whatever
    /// files they came from (a replay draws the run's own segments, and weighs its own body).
    pub fn from_resolved(text: &str) -> Result<Walker, JsError> {
        let r = reflexgait_core::resolved::load("config.resolved.toml", text).map_err(js_err)?;
        let run = r.walkable("config.resolved.toml").map_err(js_err)?;
        let mut w = Walker::of_model(r.model);
        w.model = run;
        w.scenario = r.scenario;
        w.reset();
        Ok(w)
    }

    fn of_model(base: Model) -> Walker {
        let data = Data::new(&base);
        Walker { model: base.clone(), base, scenario: Scenario::default(), data, metrics: Metrics::default(), energy: false }
    }

    /// Integrate metabolic energy from now on (off by default: the viewer does not show it;
    /// `reflexgait simulate` has it on, which changes no gait value, only `metabolic_energy`).
    pub fn set_energy(&mut self, on: bool) {
        self.energy = on;
    }

    /// Back to the initial state, on the current scenario (pushes given live are dropped).
    pub fn reset(&mut self) {
        self.model.disturbances = self.scenario.disturbances.clone();
        self.data = Data::new(&self.model);
        self.metrics = Metrics::default();
    }

    /// Take a scenario TOML (terrain, pushes, noise, delays), and reset.
    pub fn set_scenario(&mut self, file: &str, text: &str) -> Result<(), JsError> {
        let sc = if text.trim().is_empty() { Scenario::default() } else { Scenario::from_text(file, text).map_err(js_err)? };
        self.model = sc.apply(&self.base).map_err(js_err)?;
        self.scenario = sc;
        self.reset();
        Ok(())
    }

    /// Add the terrain features of a scenario TOML to the ground under a walk that goes on (its
    /// pushes, noise and delays are not taken: those need a reset, see `set_scenario`).
    pub fn add_terrain(&mut self, file: &str, text: &str) -> Result<(), JsError> {
        let sc = Scenario::from_text(file, text).map_err(js_err)?;
        self.model.terrain = combine(&self.model.terrain, &sc.terrain).map_err(js_err)?;
        Ok(())
    }

    /// Set one controller parameter (checked against its bounds). The walk goes on with the new
    /// gain from the next step: the controller's memory and gait state are kept.
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), JsError> {
        self.base.set_value("<slider>", name, value).map_err(js_err)?;
        self.model.set_value("<slider>", name, value).map_err(js_err)?;
        // the walk's controller memory serves the recompiled controller: a gain fixes no delay line
        debug_assert!(self.data.ctrl.fits(&self.model.compiled));
        Ok(())
    }

    /// The controller's parameters as JSON: `[{name, value, free, min, max, source, group}]`, the
    /// group being the first muscle whose rules use the parameter ("trunk" and "other" else).
    pub fn params(&self) -> String {
        let c = &self.model.controller;
        let sp = &c.spec;
        let mut group: Vec<Option<&str>> = vec![None; sp.params.len()];
        for rule in &sp.rules {
            for t in &rule.terms {
                for n in &t.nums {
                    if let reflexgait_core::controller::Num::Param(i) = *n {
                        group[i].get_or_insert(MUSCLE_NAMES[rule.muscle]);
                    }
                }
            }
        }
        let v: Vec<serde_json::Value> = sp
            .params
            .iter()
            .zip(&c.values)
            .zip(group)
            .map(|((p, v), g)| {
                serde_json::json!({ "name": p.name, "value": v, "free": p.free, "min": p.min, "max": p.max, "source": p.source, "group": g.unwrap_or("other") })
            })
            .collect();
        to_json(&v)
    }

    /// The current values and step as a params TOML that `reflexgait simulate --params` accepts.
    pub fn params_toml(&self) -> String {
        self.model.params_toml()
    }

    /// A push on the trunk from now, `fx` forward and `fy` up [N], for `duration` [s], within
    /// the bounds a scenario file allows.
    pub fn push(&mut self, fx: f64, fy: f64, duration: f64) -> Result<(), JsError> {
        if !(fx.is_finite() && fy.is_finite() && fx.hypot(fy) <= 1e4) {
            return Err(JsError::new(&format!("<push>: force: must be at most 10000 N, got ({}, {})", fx, fy)));
        }
        if !(duration > 0.0 && duration <= 100.0) {
            return Err(JsError::new(&format!("<push>: duration: must be in (0, 100] s, got {}", duration)));
        }
        self.model.disturbances.pushes.push(Push { time: self.data.time, duration, force: [fx, fy] });
        Ok(())
    }

    /// Step up to `n` accepted steps, stopping at a fall; returns the steps taken.
    pub fn advance(&mut self, n: u32) -> u32 {
        let mut k = 0;
        while k < n && self.data.status == Status::Running {
            sim::advance(&self.model, &mut self.data, &mut self.metrics, self.energy);
            k += 1;
        }
        k
    }

    /// Step until simulated time `t` [s] (or a fall), as a native rollout of duration `t` does.
    pub fn run_until(&mut self, t: f64) -> u32 {
        let n_total = sim::steps_in(&self.model, t);
        let n = n_total.saturating_sub(self.data.n_steps).min(u32::MAX as u64) as u32;
        self.advance(n)
    }

    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.data.time
    }

    /// The step [s].
    pub fn dt(&self) -> f64 {
        self.model.sim.dt
    }

    /// "running", or why the walk ended.
    pub fn status(&self) -> String {
        self.data.status.reason().unwrap_or("running").to_string()
    }

    /// The gait summary as `reflexgait simulate` writes it (`summary.json`), for a requested
    /// duration of `duration` [s]; JSON, with NaN as null.
    pub fn summary(&self, duration: f64) -> String {
        to_json(&sim::summarize(&self.model, &self.data, duration, &self.metrics, self.energy))
    }

    /// Times of the last `n` touchdowns [s], oldest first (gait events, debounced as natively), of
    /// both legs or of the right one alone (where the plots' gait cycles begin: the page's frames,
    /// 10 ms apart when it fast-forwards, would miss a short contact). Read from the end, so that
    /// a report of a long walk does not copy all of its events.
    pub fn last_touchdowns(&self, n: usize, right_only: bool) -> Vec<f64> {
        let mut t: Vec<f64> = self.data.events.iter().rev().filter(|e| e.touchdown && (!right_only || e.side == 1)).take(n).map(|e| e.t).collect();
        t.reverse();
        t
    }

    /// The current instant, laid out as [`frame_names`].
    pub fn frame(&self) -> Vec<f64> {
        let (m, d) = (&self.model, &self.data);
        let mut out = Vec::with_capacity(64);
        // one kinematics of the current state serves the points, the speed, the centre of
        // pressure and the angles (the step's own is of the state before it)
        let mut kin = Kinematics::default();
        mechanics::kinematics(m, &d.q, &d.v, &mut kin);
        let vx = kin.com[0].vel(&d.v)[0];
        out.extend_from_slice(&[d.time, d.x_com(m), vx]);
        for p in mechanics::drawn_points_of(m, &kin, &d.q) {
            out.extend_from_slice(&p);
        }
        for side in 0..2 {
            out.extend_from_slice(&d.act[side]);
        }
        for side in 0..2 {
            let c = &d.contact[side];
            let (fx, fy) = (c[0].force[0] + c[1].force[0], c[0].force[1] + c[1].force[1]);
            let xh = kin.contact[side][0].pos(kin.hip)[0];
            let xb = kin.contact[side][1].pos(kin.hip)[0];
            let cop = if fy > 0.0 { (c[0].force[1] * xh + c[1].force[1] * xb) / fy } else { 0.5 * (xh + xb) };
            out.extend_from_slice(&[fx, fy, cop, if d.ctrl.gait[side].stance { 1.0 } else { 0.0 }]);
            out.extend_from_slice(&kin.phi[side]);
        }
        out.push(sim::theta_trunk(&d.q));
        out.push(if d.status == Status::Running { 1.0 } else { 0.0 });
        out.push(d.f_ext_hat[0]);
        out
    }

    /// The forward push on the trunk at time `t` [N] of this walk's pushes (a replay's, from its
    /// scenario: the recording has no channel of it).
    pub fn push_at(&self, t: f64) -> f64 {
        self.model.disturbances.push_at(t)[0]
    }

    /// Body weight [N], for scaling ground forces.
    pub fn body_weight(&self) -> f64 {
        self.model.body_weight()
    }

    /// Ground height at `x` [m] on the current terrain.
    pub fn ground(&self, x: f64) -> f64 {
        self.model.terrain.height(x)
    }

    /// The drawn points of a recorded pose `q` (the nine `q_*` channels of a trajectory), laid
    /// out as the points of [`frame_names`] (hip to ball): the replay draws with this model.
    pub fn pose_points(&self, q: &[f64]) -> Result<Vec<f64>, JsError> {
        let q: [f64; NQ] = q.try_into().map_err(|_| JsError::new(&format!("a pose has {} coordinates, got {}", NQ, q.len())))?;
        let mut out = Vec::with_capacity(20);
        points(&self.model, &q, &mut out);
        Ok(out)
    }
}
