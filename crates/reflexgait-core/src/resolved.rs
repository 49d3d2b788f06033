//! A run's resolved configuration (`config.resolved.toml`): every value the run used, in one file
//! that re-makes it bitwise. The model files are embedded as tables (the ground as the points it
//! was, the step and the initial state as they were set), the controller as its TOML text with
//! every parameter's value, the scenario as its text, and the duration.

use std::collections::BTreeMap;

use toml::{Table, Value};

use crate::cfg::{parse, Range, Reader};
use crate::controller::{Controller, ControllerSpec};
use crate::error::{ConfigError, Result};
use crate::model::{Model, ModelSource};
use crate::scenario::Scenario;

/// The model's files, each embedded as `[model.<stem>]`.
pub const MODEL_FILES: [&str; 7] = ["segments.toml", "joints.toml", "contact.toml", "muscles.toml", "initial_state.toml", "simulation.toml", "energy.toml"];

/// What a resolved configuration says beyond the model: where it came from, for people.
#[derive(Clone, Debug, Default)]
pub struct Origin {
    /// the model directory, or "builtin:gh2010"
    pub model: String,
    /// the parameter set or file named, if any
    pub params: String,
}

/// A run re-made from its resolved configuration.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// the model with the controller and every value set, before the scenario
    pub model: Model,
    /// the scenario (default: none)
    pub scenario: Scenario,
    /// simulated duration [s]
    pub duration: f64,
    /// the step `[run]` repeats, if it names one
    pub run_dt: Option<f64>,
    /// the ground `[terrain]` records the run walked on, if the file has one (or why it cannot
    /// be read as one)
    pub terrain: Option<std::result::Result<Vec<(f64, f64)>, ConfigError>>,
    /// the controller's parameters `[params]` does not list
    pub missing_params: Vec<String>,
    /// the build that wrote the file (`[run] build`; files written before it was recorded have
    /// none): a walk is bitwise its record on the same build only
    pub build: Option<String>,
}

impl Resolved {
    /// Whether the file can be walked again as it says (`rerun`, the viewer's replay): `[run] dt`
    /// repeats the step `[model.simulation] dt` sets, and the model's own ground lets the walk
    /// start (named as its table, as a model folder's names its contact.toml; a scenario's
    /// features are checked where it is applied). Reading a walked run's values needs neither.
    /// Returns the model to walk: `model` with the scenario applied (applied once, here, since
    /// the check compares the ground it makes with `[terrain]`).
    pub fn walkable(&self, file: &str) -> Result<Model> {
        if let Some(x) = self.run_dt.filter(|x| *x != self.model.sim.dt) {
            return Err(ConfigError::new(file, "run.dt", format!(
                "says {} s, but the run steps at {} s: [model.simulation] dt sets the step, and [run] repeats it (edit both, or that one and remove this)",
                x, self.model.sim.dt
            )));
        }
        if let Some(msg) = crate::sim::Data::start_problem(&self.model) {
            return Err(ConfigError::new(format!("{} [model.contact]", file), "terrain", msg));
        }
        if let Some(first) = self.missing_params.first() {
            // the file lists every value the run used; one gone would be taken silently from the
            // controller's text, which is not what the run walked with
            return Err(ConfigError::new(format!("{} [params]", file), first, format!(
                "missing required key: [params] lists every value the run used ({} of them missing: {})",
                self.missing_params.len(),
                self.missing_params.join(", ")
            )));
        }
        let run = self.scenario.apply(&self.model)?;
        // [terrain] is the record of the ground the model's terrain and the scenario make, not an
        // input: an edited one would be walked past as if it were not there
        match &self.terrain {
            None => {}
            Some(Err(e)) => return Err(e.clone()),
            Some(Ok(rec)) => {
                let walked = run.terrain.points();
                let first = (0..rec.len().max(walked.len())).find(|&i| match (rec.get(i), walked.get(i)) {
                    (Some(a), Some(b)) => a.0 != b.0 || a.1 != b.1,
                    _ => true,
                });
                if let Some(i) = first {
                    let show = |p: Option<&(f64, f64)>| p.map_or("none".to_string(), |(x, y)| format!("[{}, {}]", x, y));
                    return Err(ConfigError::new(file, "terrain.points", format!(
                        "differ from the ground the run's model and scenario make, first at point {} (recorded {}, made {}; {} points recorded, {} made): \
                         [terrain] records that ground and is not read as one; change the ground in [model.contact] or [scenario], and remove \
                         [terrain] or write it anew",
                        i, show(rec.get(i)), show(walked.get(i)), rec.len(), walked.len()
                    )));
                }
            }
        }
        Ok(run)
    }
}

fn points(pts: &[(f64, f64)]) -> Value {
    Value::Array(pts.iter().map(|(x, y)| Value::Array(vec![Value::Float(*x), Value::Float(*y)])).collect())
}

/// The resolved configuration of a run of `base` (the model before the scenario, read from
/// `src`) with `scenario` (file name and text) for `duration` seconds. `run` is the model after
/// the scenario, whose ground is recorded for people and for the analysis.
pub fn write(src: &ModelSource, base: &Model, run: &Model, scenario: Option<(&str, &str)>, duration: f64, origin: &Origin) -> Result<String> {
    let mut model = Table::new();
    for name in MODEL_FILES {
        let (disp, text) = src.read(name)?;
        // the values given beside the files are the run's: written into them
        let text = crate::model::FileOverride::apply(&disp, name, &text, &base.file_overrides)?;
        let mut t = parse(&disp, &text)?;
        match name {
            // the ground as it was (a terrain file or a --terrain CSV becomes its points)
            "contact.toml" => {
                let mut g = Table::new();
                g.insert("points".into(), points(&base.terrain.points()));
                t.insert("terrain".into(), Value::Table(g));
            }
            "simulation.toml" => {
                t.insert("dt".into(), Value::Float(base.sim.dt));
            }
            // the initial state as set, in the degrees it was given in
            "initial_state.toml" => {
                t.insert("forward_speed".into(), Value::Float(base.init.forward_speed));
                for (s, side) in ["left", "right"].iter().enumerate() {
                    let mut l = Table::new();
                    for (j, k) in ["ankle_deg", "knee_deg", "hip_deg"].iter().enumerate() {
                        l.insert(k.to_string(), Value::Float(base.init.angles_deg[s][j]));
                    }
                    t.insert(side.to_string(), Value::Table(l));
                }
            }
            _ => {}
        }
        model.insert(name.trim_end_matches(".toml").to_string(), Value::Table(t));
    }
    let c = &base.controller;
    let mut ctrl = Table::new();
    ctrl.insert("name".into(), Value::String(c.spec.name.clone()));
    ctrl.insert("file".into(), Value::String(c.spec.file.clone()));
    ctrl.insert("text".into(), Value::String(c.spec.text.clone()));
    let mut params = Table::new();
    for (p, v) in c.spec.params.iter().zip(&c.values) {
        params.insert(p.name.clone(), Value::Float(*v));
    }
    let mut r = Table::new();
    r.insert("duration".into(), Value::Float(duration));
    r.insert("dt".into(), Value::Float(base.sim.dt));
    r.insert("controller".into(), Value::String(c.spec.name.clone()));
    r.insert("model".into(), Value::String(origin.model.clone()));
    r.insert("params".into(), Value::String(origin.params.clone()));
    r.insert("build".into(), Value::String(crate::BUILD.into()));
    let mut root = Table::new();
    root.insert("format".into(), Value::Integer(1));
    root.insert("run".into(), Value::Table(r));
    root.insert("model".into(), Value::Table(model));
    root.insert("controller".into(), Value::Table(ctrl));
    root.insert("params".into(), Value::Table(params));
    if let Some((file, text)) = scenario {
        let mut sc = Table::new();
        sc.insert("file".into(), Value::String(file.into()));
        sc.insert("text".into(), Value::String(text.into()));
        root.insert("scenario".into(), Value::Table(sc));
    }
    let mut g = Table::new();
    g.insert("points".into(), points(&run.terrain.points()));
    root.insert("terrain".into(), Value::Table(g));
    let body = toml::to_string(&root).map_err(|e| ConfigError::new("<resolved>", "", format!("cannot write: {}", e)))?;
    Ok(format!(
        "# Every value this run used: `reflexgait rerun` (or reflexgait.rerun) re-makes it from this file\n\
         # alone. [run] model and params say where the values came from, and its dt repeats the step\n\
         # that [model.simulation] dt sets; [terrain] is the ground the run walked on (the model's with\n\
         # the scenario's features).\n{}",
        body
    ))
}

/// Read a resolved configuration back (`file` names it in errors).
pub fn load(file: &str, text: &str) -> Result<Resolved> {
    let t = parse(file, text)?;
    let r = Reader::new(file, &t);
    r.format_version()?;
    if t.get("run").is_none() && t.contains_key("objective") && t.contains_key("simulation") {
        // an optimization's folder holds its experiment, resolved, under the same name
        return Err(ConfigError::new(
            file,
            "run",
            "this is an optimization's resolved experiment, not a run's: `reflexgait optimize FILE --out DIR` repeats the optimization, \
             and its best set walks again with `reflexgait simulate --params DIR/best_params.toml`",
        ));
    }
    let run = r.table("run")?;
    let duration = run.f64("duration", Range::closed(1e-6, 1e5))?;
    // where the values came from, as text; the step is [model.simulation]'s, and [run] repeats it
    for k in ["controller", "model", "params"] {
        if run.get(k).is_some_and(|v| !v.is_str()) {
            return Err(run.err(k, "must be a string (where the run's values came from)"));
        }
    }
    let build = match run.get("build") {
        None => None,
        Some(Value::String(b)) => Some(b.clone()),
        Some(_) => return Err(run.err("build", "must be a string (the build that wrote the file)")),
    };
    let run_dt = match run.get("dt") {
        None => None,
        Some(Value::Float(x)) => Some(*x),
        Some(Value::Integer(i)) => Some(*i as f64),
        Some(_) => return Err(run.err("dt", "must be a number [s]")),
    };
    run.finish()?;
    let m = r.table("model")?;
    let mut files = BTreeMap::new();
    for name in MODEL_FILES {
        let stem = name.trim_end_matches(".toml");
        let tv = match m.get(stem) {
            Some(Value::Table(tv)) => tv,
            _ => return Err(m.err(stem, "missing model table")),
        };
        files.insert(name.to_string(), toml::to_string(tv).map_err(|e| m.err(stem, format!("cannot re-read: {}", e)))?);
    }
    m.finish()?;
    let c = r.table("controller")?;
    let ctext = c.str("text")?;
    let cfile = format!("{} [controller]", file);
    let _ = (c.get("name"), c.get("file"));
    c.finish()?;
    let mut controller = Controller::from_spec(std::sync::Arc::new(ControllerSpec::from_text(&cfile, ctext)?));
    let p = r.table("params")?;
    let p_keys: Vec<String> = p.keys().into_iter().cloned().collect();
    for k in p.keys() {
        let v = p.f64(k, Range::closed(-1e6, 1e6))?;
        controller.set(&format!("{} [params]", file), k, v)?;
    }
    p.finish()?;
    let scenario = match r.table_opt("scenario")? {
        None => Scenario::default(),
        Some(s) => {
            let stext = s.str("text")?;
            let sfile = s.str_opt("file")?.unwrap_or("scenario").to_string();
            s.finish()?;
            Scenario::from_text(&format!("{} [scenario {}]", file, sfile), stext)?
        }
    };
    // read, not judged: a walked run's values are read whatever its record of the ground says,
    // and `walkable` refuses to walk it again where that record is broken or edited
    let terrain = r.get("terrain").map(|g| terrain_record(file, g));
    r.finish()?;
    let model = Model::load(&ModelSource::Texts(file.to_string(), files), controller)?;
    let missing_params = model.controller.spec.params.iter().map(|q| q.name.clone()).filter(|n| p_keys.iter().all(|k| k != n)).collect();
    Ok(Resolved { model, scenario, duration, run_dt, terrain, missing_params, build })
}

/// The points of a `[terrain]` record, or why they are none.
fn terrain_record(file: &str, g: &Value) -> Result<Vec<(f64, f64)>> {
    let bad = || ConfigError::new(file, "terrain.points", "must be a list of [x, y] pairs of finite numbers [m]");
    let Value::Table(t) = g else {
        return Err(ConfigError::new(file, "terrain", "must be a table ([terrain] points = [[x, y], ...])"));
    };
    if let Some(k) = t.keys().find(|k| k.as_str() != "points") {
        return Err(ConfigError::new(file, format!("terrain.{}", k), "unknown key; [terrain] takes points"));
    }
    let pts = match g.get("points") {
        Some(Value::Array(a)) => a,
        Some(_) => return Err(bad()),
        None => return Err(ConfigError::new(file, "terrain.points", "missing required key (the ground the run walked on, as [x, y] pairs)")),
    };
    let num = |v: &Value| match v {
        Value::Float(f) if f.is_finite() => Some(*f),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    pts.iter()
        .map(|p| match p {
            Value::Array(xy) if xy.len() == 2 => num(&xy[0]).zip(num(&xy[1])).ok_or_else(bad),
            _ => Err(bad()),
        })
        .collect()
}
