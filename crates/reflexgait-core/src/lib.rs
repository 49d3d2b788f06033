//! reflexgait-core: the Geyer & Herr (2010) neuromuscular reflex walking model.
//!
//! `Model` (immutable, shareable across threads) holds the body, ground, muscles and compiled
//! controller; `Data` holds every mutable state. `sim::step` advances one accepted step;
//! `sim::rollout` runs a whole simulation; `batch` evaluates many in parallel.
#![warn(missing_docs)]
// `!(a > b)` is written where NaN must take the rejecting branch (a bound, a divisor, a terrain
// point), which `a <= b` would not; the equations index parallel per-side and per-joint arrays by
// one loop variable, as the paper writes them.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod batch;
pub mod builtin;
pub mod cfg;
pub mod contact;
pub mod disturbance;
pub mod controller;
pub mod energy;
pub mod events;
pub mod integrate;
pub mod limits;
pub mod math;
pub mod error;
pub mod mechanics;
pub mod model;
pub mod resolved;
pub mod muscle;
pub mod names;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod stepcheck;
pub mod terrain;

/// This build's identity: the crate's version and a hash of its sources and locked dependencies
/// (build.rs). Runs record it, so that a rerun on another build can say its walk may differ.
pub const BUILD: &str = env!("REFLEXGAIT_BUILD");

pub use controller::Controller;
pub use error::{ConfigError, Result};
pub use model::{Model, ModelSource};
pub use sim::{rollout, step, Data, Outcome, RolloutOpts, Summary};

/// Load a model with a controller, a parameter set and overrides, as the CLI does.
pub fn load(model_dir: Option<&str>, controller: &str, params: Option<&str>, overrides: &[(String, f64)]) -> Result<Model> {
    load_at(model_dir, controller, params, overrides, None)
}

/// [`load`] at the step `dt` if given, which wins over a parameter file's and the model's: only
/// the step the walk takes must divide the delays (a model whose own step does not can still be
/// walked at one that does).
pub fn load_at(model_dir: Option<&str>, controller: &str, params: Option<&str>, overrides: &[(String, f64)], dt: Option<f64>) -> Result<Model> {
    let mut c = Controller::load(controller)?;
    let set = match params {
        Some(p) => Some(p.to_string()),
        None => default_set(&c),
    };
    let init = match &set {
        Some(p) => c.apply_params(p)?,
        None => Vec::new(),
    };
    let src = match model_dir {
        None => ModelSource::Builtin,
        Some(d) => ModelSource::Dir(d.into()),
    };
    let file = match (dt, params) {
        (Some(_), _) => "<dt>",
        (None, p) => p.unwrap_or("<params>"),
    };
    if dt.is_some() {
        c.params_dt = dt;
    }
    // the default set's own values are named by it, a file's by the file (a value a base set
    // gives is named by the file that names the base)
    let init_file = params.or(set.as_deref()).unwrap_or("<params>");
    finish_load(&src, c, file, init_file, &init, overrides)
}

/// [`load`] with the parameter set given as TOML text (a set exported by the web viewer, say);
/// `file` names it in errors. The builtin model.
pub fn load_params_text(controller: &str, file: &str, text: &str) -> Result<Model> {
    let mut c = Controller::load(controller)?;
    let init = c.apply_params_text(file, text)?;
    finish_load(&ModelSource::Builtin, c, file, file, &init, &[])
}

/// `dt_file` names where the step came from (the set, or `<dt>` for a step given beside it),
/// `params_file` the set whose `init.*` values `init` holds.
fn finish_load(src: &ModelSource, c: Controller, dt_file: &str, params_file: &str, init: &[(String, f64)], overrides: &[(String, f64)]) -> Result<Model> {
    // a model file's values given as overrides are read with the file, by its own checks; an
    // error about one of them names the override, not the file
    let mut file_overrides = Vec::new();
    for (k, v) in overrides {
        if let Some(o) = model::FileOverride::parse("<overrides>", k, *v)? {
            file_overrides.push(o);
        }
    }
    let mut m = if file_overrides.is_empty() {
        Model::load(src, c)?
    } else {
        let overlay = ModelSource::Overlay(Box::new(src.clone()), file_overrides.clone());
        let mut m = Model::load(&overlay, c).map_err(|e| {
            // an error in a file with overrides in it is the overrides': the value itself, or a
            // rule across keys that one of them broke (lower_deg above upper_deg)
            let in_file: Vec<&model::FileOverride> = file_overrides.iter().filter(|o| src.read(&o.file).is_ok_and(|(disp, _)| disp == e.file)).collect();
            match (in_file.iter().find(|o| o.key == e.key), in_file.first()) {
                (Some(o), _) => ConfigError::new("<overrides>", &o.name, e.msg),
                (None, Some(_)) => {
                    let names: Vec<&str> = in_file.iter().map(|o| o.name.as_str()).collect();
                    ConfigError::new("<overrides>", names.join(", "), format!("with this value, {}", e))
                }
                (None, None) => e,
            }
        })?;
        m.file_overrides = file_overrides;
        m
    };
    if let Some(dt) = m.controller.params_dt {
        m = m.with_dt(dt).map_err(|e| ConfigError::new(dt_file, "dt", e.msg))?;
    }
    for (k, v) in init {
        // named where the file has it, as its other values are
        m.set_value(params_file, k, *v).map_err(|mut e| {
            e.key = format!("values.{}", k);
            e
        })?;
    }
    for (k, v) in overrides.iter().filter(|(k, _)| !k.starts_with("model.")) {
        m.set_value("<overrides>", k, *v)?;
    }
    // the model's own terrain (a model folder's) under the start, once the initial state is set
    if let Some(msg) = sim::Data::start_problem(&m) {
        // the file that gives the model its terrain, as every other model error names its file
        let file = src.read("contact.toml").map(|(f, _)| f).unwrap_or_else(|_| "<model>".into());
        return Err(ConfigError::new(&file, "terrain", msg));
    }
    Ok(m)
}

/// The set a walk with this controller takes when none is given: the shipped default for a
/// shipped controller, and none (the file's own `[params]` values) for any other file, also a
/// copy that kept the shipped `name`, whose edited values the default set would overwrite.
pub fn default_set(c: &Controller) -> Option<String> {
    if c.is_shipped() {
        default_params(&c.spec.name)
    } else {
        None
    }
}

/// The parameter set used when none is given, if the controller is a shipped one.
pub fn default_params(controller: &str) -> Option<String> {
    let text = builtin::get("controllers/params/defaults.toml")?;
    let t: toml::Table = text.parse().ok()?;
    t.get(controller).and_then(|v| v.as_str()).map(String::from)
}
