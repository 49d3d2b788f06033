//! The immutable model: body, joints, ground, muscles, initial state, integration settings and the
//! compiled controller. Loaded from `models/<name>/*.toml` (spec) and checked once; all angles are
//! stored in radians, all quantities in SI units.

use crate::cfg::{parse, Range, Reader};
use crate::controller::Controller;
use crate::error::{ConfigError, Result};
use crate::terrain::Terrain;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Where model files come from: a directory on disk or the shipped copy.
#[derive(Clone, Debug)]
pub enum ModelSource {
    /// The shipped `models/gh2010`.
    Builtin,
    /// A directory holding the model's TOML files.
    Dir(PathBuf),
    /// The files' texts by name, from a resolved configuration (`resolved.rs`).
    Texts(String, std::collections::BTreeMap<String, String>),
    /// Another source with some of its files' values given beside them (overrides named
    /// `model.<file>.<key>`, [`FileOverride`]).
    Overlay(Box<ModelSource>, Vec<FileOverride>),
}

/// A value of a model file given beside it, as an override `model.<file>.<key>`: say
/// `model.muscles.ta.f_max` for `f_max` in `[ta]` of `muscles.toml`. It replaces a number the
/// file has, and is then checked by the file's own ranges, as if the file said it.
#[derive(Clone, Debug, PartialEq)]
pub struct FileOverride {
    /// the override's name, `model.muscles.ta.f_max`
    pub name: String,
    /// the file, `muscles.toml`
    pub file: String,
    /// the key within it, `ta.f_max`
    pub key: String,
    /// the value
    pub value: f64,
}

impl FileOverride {
    /// The override `name` = `value`, if its name is a model file's value (`model.` first).
    pub fn parse(file: &str, name: &str, value: f64) -> Result<Option<FileOverride>> {
        let Some(rest) = name.strip_prefix("model.") else { return Ok(None) };
        let known = crate::resolved::MODEL_FILES.map(|f| f.trim_end_matches(".toml")).join(", ");
        let (stem, key) = rest.split_once('.').ok_or_else(|| ConfigError::new(file, name, format!("must be model.<file>.<key>, a number of one of the model's files ({}): model.muscles.ta.f_max, say", known)))?;
        let f = format!("{}.toml", stem);
        if !crate::resolved::MODEL_FILES.contains(&f.as_str()) {
            return Err(ConfigError::new(file, name, format!("unknown model file {:?} (the model's files: {})", stem, known)));
        }
        // the step and the initial state have names of their own, which win over a set's own
        // step and init.* values; given here they would lose to them without a word
        let own = match (stem, key) {
            ("simulation", "dt") => Some("the step is given as dt (simulate's dt=, a batch's dt column), which wins over the set's".to_string()),
            ("initial_state", k) if k == "forward_speed" || k.ends_with("_deg") => Some(format!("the initial state is given as init.{} (an override of that name), which wins over the set's init.* values", k)),
            _ => None,
        };
        if let Some(why) = own {
            return Err(ConfigError::new(file, name, why));
        }
        if !value.is_finite() {
            return Err(ConfigError::new(file, name, format!("must be a finite number, got {}", value)));
        }
        Ok(Some(FileOverride { name: name.to_string(), file: f, key: key.to_string(), value }))
    }

    /// `text` of model file `name` (`disp` in errors) with the overrides of that file in it.
    pub fn apply(disp: &str, name: &str, text: &str, overrides: &[FileOverride]) -> Result<String> {
        let mine: Vec<&FileOverride> = overrides.iter().filter(|o| o.file == name).collect();
        if mine.is_empty() {
            return Ok(text.to_string());
        }
        let mut t = parse(disp, text)?;
        for o in mine {
            let not_there = || ConfigError::new("<overrides>", &o.name, format!("{} has no number at {} (the key as the file has it: [ta] f_max of muscles.toml is model.muscles.ta.f_max)", o.file, o.key));
            let mut parts: Vec<&str> = o.key.split('.').collect();
            let last = parts.pop().expect("split gives one part at least");
            let mut table = &mut t;
            for part in parts {
                table = match table.get_mut(part) {
                    Some(toml::Value::Table(sub)) => sub,
                    _ => return Err(not_there()),
                };
            }
            match table.get_mut(last) {
                // a whole number stays an integer where the file has one (fiber_substeps)
                Some(v @ toml::Value::Integer(_)) if o.value.fract() == 0.0 && o.value.abs() < 9.0e15 => *v = toml::Value::Integer(o.value as i64),
                Some(v @ (toml::Value::Float(_) | toml::Value::Integer(_))) => *v = toml::Value::Float(o.value),
                _ => return Err(not_there()),
            }
        }
        toml::to_string(&t).map_err(|e| ConfigError::new(disp, "", format!("cannot write with the overrides: {}", e)))
    }
}

impl ModelSource {
    /// Read `name` (e.g. `segments.toml`), returning (display path, text).
    pub fn read(&self, name: &str) -> Result<(String, String)> {
        match self {
            ModelSource::Builtin => {
                let p = format!("models/gh2010/{}", name);
                let text = crate::builtin::get(&p).ok_or_else(|| ConfigError::new(&p, "", "no such shipped file"))?;
                Ok((p, text.to_string()))
            }
            ModelSource::Dir(d) => {
                let p = d.join(name);
                let disp = p.display().to_string();
                let text = std::fs::read_to_string(&p)
                    .map_err(|e| ConfigError::new(&disp, "", format!("cannot read: {}", e)))?;
                Ok((disp, text))
            }
            ModelSource::Texts(file, files) => {
                let disp = format!("{} [model.{}]", file, name.trim_end_matches(".toml"));
                let text = files.get(name).ok_or_else(|| ConfigError::new(file, format!("model.{}", name.trim_end_matches(".toml")), "missing model table"))?;
                Ok((disp, text.clone()))
            }
            ModelSource::Overlay(base, overrides) => {
                let (disp, text) = base.read(name)?;
                let text = FileOverride::apply(&disp, name, &text, overrides)?;
                Ok((disp, text))
            }
        }
    }
    /// Directory for resolving relative paths (terrain files).
    pub fn dir(&self) -> Option<&Path> {
        match self {
            ModelSource::Builtin | ModelSource::Texts(..) => None,
            ModelSource::Dir(d) => Some(d.as_path()),
            ModelSource::Overlay(base, _) => base.dir(),
        }
    }
}

/// Mass properties of one rigid segment.
#[derive(Clone, Debug)]
pub struct Segment {
    /// mass [kg]
    pub mass: f64,
    /// moment of inertia about the COM [kg m^2]
    pub inertia: f64,
    /// length [m]
    pub length: f64,
    /// COM distance from the proximal joint along the segment [m] (HAT: above the hip)
    pub com: f64,
}

/// The foot: heel, ankle and ball on one line.
#[derive(Clone, Debug)]
pub struct Foot {
    /// mass [kg]
    pub mass: f64,
    /// inertia about the COM [kg m^2]
    pub inertia: f64,
    /// ball to heel [m]
    pub length: f64,
    /// ankle to ball [m]
    pub ankle_from_ball: f64,
    /// COM to ball [m]
    pub com_from_ball: f64,
}

/// Soft joint limits (A.3), interior angles [rad].
#[derive(Clone, Debug)]
pub struct JointLimits {
    /// k_lim [Nm/rad]
    pub stiffness: f64,
    /// omega_max [rad/s]
    pub max_relax_speed: f64,
    /// (lower, upper) per joint in the order ankle, knee, hip; None = no limit
    pub bounds: [(Option<f64>, Option<f64>); 3],
}

/// Ground contact law parameters (A.4).
#[derive(Clone, Debug)]
pub struct ContactParams {
    /// k_y [N/m]
    pub stiffness_y: f64,
    /// v_y,max [m/s]
    pub max_relax_speed_y: f64,
    /// k_x [N/m]
    pub stiffness_x: f64,
    /// v_x,max [m/s]
    pub max_relax_speed_x: f64,
    /// sliding friction coefficient
    pub mu_slide: f64,
    /// stiction limit coefficient
    pub mu_stick: f64,
    /// slide-to-stick speed [m/s]
    pub v_stick: f64,
}

/// Lever law of one muscle at one joint (B.4).
#[derive(Clone, Debug)]
pub struct MuscleJoint {
    /// 0 ankle, 1 knee, 2 hip
    pub joint: usize,
    /// true for r = r0 cos(phi - phi_max), false for a constant arm
    pub variable: bool,
    /// r0 [m]
    pub r0: f64,
    /// phi_max [rad] (variable arms only)
    pub phi_max: f64,
    /// phi_ref [rad]
    pub phi_ref: f64,
    /// rho, length scaling for pennation and compliance
    pub rho: f64,
    /// s in B.4: -1 when the force increases the joint angle, +1 otherwise
    pub s: f64,
    /// sin(phi_max), cos(phi_max): precomputed so a step needs one sin_cos per joint angle
    pub sc_max: (f64, f64),
    /// sin(phi_ref - phi_max) for variable arms, phi_ref for constant arms
    pub len_ref: f64,
    /// s rho r0, the factor of the length change [m]
    pub len_gain: f64,
}

/// One muscle-tendon unit (B.1, B.4).
#[derive(Clone, Debug)]
pub struct MuscleParams {
    /// lower-case name (`sol`, ...)
    pub name: String,
    /// F_max [N]
    pub f_max: f64,
    /// v_max [l_opt/s]
    pub v_max: f64,
    /// l_opt [m]
    pub l_opt: f64,
    /// l_slack [m]
    pub l_slack: f64,
    /// joints crossed
    pub joints: Vec<MuscleJoint>,
    /// 1 / l_opt, 1 / l_slack [1/m]: divisions dominate the muscle cost otherwise
    pub inv_l_opt: f64,
    /// 1 / l_slack [1/m]
    pub inv_l_slack: f64,
}

/// Constants shared by all muscles (B.2).
#[derive(Clone, Debug)]
pub struct MuscleShared {
    /// w
    pub w: f64,
    /// c = ln(f_L at w)
    pub c: f64,
    /// N
    pub n: f64,
    /// K
    pub k: f64,
    /// eps_ref
    pub eps_ref: f64,
    /// eps_PE
    pub eps_pe: f64,
    /// eps_BE
    pub eps_be: f64,
    /// tau [s]
    pub tau_act: f64,
    /// initial activation
    pub act_init: f64,
    /// floor on f_L
    pub f_l_min: f64,
    /// upper clamp of f_V
    pub f_v_max: f64,
    /// 1/w, 1/eps_ref, 1/eps_pe, 1/eps_be (precomputed reciprocals)
    pub inv: [f64; 4],
}

/// Initial state (A.5).
#[derive(Clone, Debug)]
pub struct InitialState {
    /// forward speed of the whole body [m/s]
    pub forward_speed: f64,
    /// 0 = left leg starts in stance, 1 = right
    pub stance_side: usize,
    /// interior joint angles [rad], [side][ankle, knee, hip]
    pub angles: [[f64; 3]; 2],
    /// the same in degrees, as given (a resolved configuration writes these, so that reading it
    /// back converts the very numbers the run converted)
    pub angles_deg: [[f64; 3]; 2],
    /// stance-foot sinking as a fraction of the static penetration
    pub stance_penetration_fraction: f64,
}

pub use crate::names::{DT_MAX, DT_MIN};

/// Integration and fall detection.
#[derive(Clone, Debug)]
pub struct SimParams {
    /// fixed time step [s]
    pub dt: f64,
    /// fall threshold on hip height above ground [m]
    pub hip_height_min: f64,
    /// fall threshold on |trunk pitch| [rad]
    pub trunk_pitch_max: f64,
    /// explicit sub-steps of the fiber-length ODE per step
    pub fiber_substeps: u32,
}

/// Everything that does not change during a simulation.
#[derive(Clone, Debug)]
pub struct Model {
    /// g [m/s^2]
    pub gravity: f64,
    /// head-arms-trunk
    pub hat: Segment,
    /// thigh (both sides)
    pub thigh: Segment,
    /// shank (both sides)
    pub shank: Segment,
    /// foot (both sides)
    pub foot: Foot,
    /// soft joint limits
    pub limits: JointLimits,
    /// contact law
    pub contact: ContactParams,
    /// ground profile
    pub terrain: Terrain,
    /// muscle constants
    pub muscle_shared: MuscleShared,
    /// the seven muscles of one leg, in the order sol, ta, gas, vas, ham, glu, hfl
    pub muscles: Vec<MuscleParams>,
    /// initial state
    pub init: InitialState,
    /// integration settings
    pub sim: SimParams,
    /// reflex controller, parameters applied
    pub controller: Controller,
    /// the controller compiled for `sim.dt`, shared by every walk on this model; kept in step
    /// with `controller` by the setters here (call [`Model::recompile`] after changing
    /// `controller` or `sim.dt` directly)
    pub compiled: std::sync::Arc<crate::controller::Compiled>,
    /// metabolic energy model
    pub energy: crate::energy::EnergyParams,
    /// pushes and sensor noise of the walk (none unless a scenario is applied: `Scenario::apply`)
    pub disturbances: crate::disturbance::Disturbances,
    /// values of its files given beside them when it was loaded (`model.<file>.<key>`), which a
    /// run's record writes into those files
    pub file_overrides: Vec<FileOverride>,
}

pub use crate::names::{JOINT_NAMES, MUSCLE_NAMES, SIDES};

impl Model {
    /// Total mass [kg].
    pub fn total_mass(&self) -> f64 {
        self.hat.mass + 2.0 * (self.thigh.mass + self.shank.mass + self.foot.mass)
    }
    /// Body weight [N].
    pub fn body_weight(&self) -> f64 {
        self.total_mass() * self.gravity
    }

    /// Load a model and attach a controller.
    pub fn load(src: &ModelSource, controller: Controller) -> Result<Model> {
        let (gravity, hat, thigh, shank, foot) = load_segments(src)?;
        let limits = load_joints(src)?;
        let (contact, terrain) = load_contact(src)?;
        let (muscle_shared, muscles) = load_muscles(src)?;
        let init = load_init(src)?;
        let sim = load_sim(src)?;
        let energy = {
            let (file, text) = src.read("energy.toml")?;
            crate::energy::EnergyParams::parse(&file, &text)?
        };
        let compiled = std::sync::Arc::new(crate::controller::Compiled::new(&controller, sim.dt));
        let m = Model { gravity, hat, thigh, shank, foot, limits, contact, terrain, muscle_shared, muscles, init, sim, controller, compiled, energy, disturbances: Default::default(), file_overrides: Vec::new() };
        let dt = m.sim.dt;
        if m.controller.params_dt.is_some() {
            // another step is taken (a parameter file's, or one given), and checked there
            return Ok(m);
        }
        m.controller.check_dt(dt).map_err(|mut e| {
            // the name a read of the file gives it
            let file = src.read("simulation.toml").map(|(disp, _)| disp).unwrap_or_else(|_| "simulation.toml".into());
            e.msg = format!("{} (the step is dt in {})", e.msg, file);
            e
        })?;
        Ok(m)
    }

    /// Set a controller parameter, or an initial-state value named `init.forward_speed` or
    /// `init.<left|right>.<ankle|knee|hip>_deg` (absolute values; degrees as the key says).
    pub fn set_value(&mut self, file: &str, name: &str, value: f64) -> Result<()> {
        if let Some(rest) = name.strip_prefix("init.") {
            let bad = |msg: String| ConfigError::new(file, name, msg);
            if !value.is_finite() {
                return Err(bad(format!("must be finite, got {}", value)));
            }
            if rest == "forward_speed" {
                if value.abs() > 5.0 {
                    return Err(bad(format!("must be in [-5, 5] m/s, got {}", crate::cfg::fmt_num(value))));
                }
                self.init.forward_speed = value;
                return Ok(());
            }
            let parts: Vec<&str> = rest.split('.').collect();
            let side = match parts.first() { Some(&"left") => Some(0), Some(&"right") => Some(1), _ => None };
            let joint = parts.get(1).and_then(|j| ["ankle_deg", "knee_deg", "hip_deg"].iter().position(|k| k == j));
            return match (parts.len(), side, joint) {
                (2, Some(s), Some(j)) => {
                    let (lo, hi) = [(30.0, 180.0), (30.0, 190.0), (60.0, 260.0)][j];
                    if value < lo || value > hi {
                        return Err(bad(format!("must be in [{}, {}] deg, got {}", lo, hi, crate::cfg::fmt_num(value))));
                    }
                    self.init.angles[s][j] = value.to_radians();
                    self.init.angles_deg[s][j] = value;
                    Ok(())
                }
                _ => Err(bad("unknown initial-state value (init.forward_speed or init.<left|right>.<ankle|knee|hip>_deg)".into())),
            };
        }
        if name.starts_with("model.") {
            return Err(ConfigError::new(file, name, "a model file's value is read with the model: give it where the model is loaded (simulate's overrides, a batch row), not per candidate"));
        }
        self.controller.set(file, name, value)?;
        self.recompile();
        Ok(())
    }

    /// Compile the controller again for the current values, extra delay and step.
    pub fn recompile(&mut self) {
        self.compiled = std::sync::Arc::new(crate::controller::Compiled::new(&self.controller, self.sim.dt));
    }

    /// The controller's parameter values and this model's step as a params TOML (a file
    /// `--params` accepts, which brings the step along).
    pub fn params_toml(&self) -> String {
        let c = &self.controller;
        let values: Vec<(String, f64)> = c.spec.params.iter().map(|p| p.name.clone()).zip(c.values.iter().copied()).collect();
        crate::controller::params_file(&crate::controller::ParamsFile { controller: &c.spec.name, dt: Some(self.sim.dt), values: &values, ..Default::default() })
    }

    /// A copy with another time step (the delays must still be whole numbers of steps).
    pub fn with_dt(&self, dt: f64) -> Result<Model> {
        let mut m = self.clone();
        if !(dt.is_finite() && (DT_MIN..=DT_MAX).contains(&dt)) {
            return Err(ConfigError::new("<dt>", "dt", format!("must be in [{}, {}] s, got {}", crate::cfg::fmt_num(DT_MIN), DT_MAX, crate::cfg::fmt_num(dt))));
        }
        m.sim.dt = dt;
        m.controller.check_dt(dt).map_err(|e| {
            ConfigError::new("<dt>", "dt", format!("{} s must divide every delay: {} ({}: {})", dt, e.msg, e.file, e.key))
        })?;
        m.recompile();
        Ok(m)
    }
}

fn open(src: &ModelSource, name: &str) -> Result<(String, toml::Table)> {
    let (disp, text) = src.read(name)?;
    let t = parse(&disp, &text)?;
    Ok((disp, t))
}

fn load_segments(src: &ModelSource) -> Result<(f64, Segment, Segment, Segment, Foot)> {
    let (file, t) = open(src, "segments.toml")?;
    let r = Reader::new(&file, &t);
    r.format_version()?;
    let gravity = r.f64("gravity", Range::positive(100.0))?;
    let seg = |key: &str, com_key: &str| -> Result<Segment> {
        let s = r.table(key)?;
        let length = s.f64("length", Range::positive(5.0))?;
        let seg = Segment {
            mass: s.f64("mass", Range::positive(1000.0))?,
            inertia: s.f64("inertia", Range::positive(100.0))?,
            length,
            com: s.f64(com_key, Range::closed(0.0, length))?,
        };
        s.finish()?;
        Ok(seg)
    };
    let hat = seg("hat", "com_from_hip")?;
    let thigh = seg("thigh", "com_from_proximal")?;
    let shank = seg("shank", "com_from_proximal")?;
    let f = r.table("foot")?;
    let length = f.f64("length", Range::positive(1.0))?;
    let foot = Foot {
        mass: f.f64("mass", Range::positive(100.0))?,
        inertia: f.f64("inertia", Range::positive(10.0))?,
        length,
        ankle_from_ball: f.f64("ankle_from_ball", Range::closed(0.0, length))?,
        com_from_ball: f.f64("com_from_ball", Range::closed(0.0, length))?,
    };
    f.finish()?;
    r.finish()?;
    Ok((gravity, hat, thigh, shank, foot))
}

fn load_joints(src: &ModelSource) -> Result<JointLimits> {
    let (file, t) = open(src, "joints.toml")?;
    let r = Reader::new(&file, &t);
    r.format_version()?;
    let stiffness = r.f64("stiffness_nm_per_deg", Range::non_negative(1e4))? * 180.0 / PI;
    let max_relax_speed = r.f64("max_relax_speed_deg_per_s", Range::positive(1e4))? * PI / 180.0;
    let mut bounds = [(None, None); 3];
    for (j, name) in JOINT_NAMES.iter().enumerate() {
        if let Some(jt) = r.table_opt(name)? {
            let lo = if jt.has("lower_deg") { Some(jt.f64("lower_deg", Range::closed(0.0, 360.0))?.to_radians()) } else { None };
            let hi = if jt.has("upper_deg") { Some(jt.f64("upper_deg", Range::closed(0.0, 360.0))?.to_radians()) } else { None };
            if let (Some(l), Some(h)) = (lo, hi) {
                if l >= h {
                    return Err(jt.err("upper_deg", format!("must be greater than lower_deg ({} deg)", l.to_degrees())));
                }
            }
            jt.finish()?;
            bounds[j] = (lo, hi);
        }
    }
    r.finish()?;
    Ok(JointLimits { stiffness, max_relax_speed, bounds })
}

fn load_contact(src: &ModelSource) -> Result<(ContactParams, Terrain)> {
    let (file, t) = open(src, "contact.toml")?;
    let r = Reader::new(&file, &t);
    r.format_version()?;
    let c = ContactParams {
        stiffness_y: r.f64("stiffness_y", Range::positive(1e8))?,
        max_relax_speed_y: r.f64("max_relax_speed_y", Range::positive(100.0))?,
        stiffness_x: r.f64("stiffness_x", Range::positive(1e8))?,
        max_relax_speed_x: r.f64("max_relax_speed_x", Range::positive(100.0))?,
        mu_slide: r.f64("mu_slide", Range::non_negative(10.0))?,
        mu_stick: r.f64("mu_stick", Range::non_negative(10.0))?,
        v_stick: r.f64("v_stick", Range::positive(10.0))?,
    };
    if c.mu_slide > c.mu_stick {
        // a sliding point would hold more than a sticking one may before it slips
        return Err(r.err("mu_slide", format!("must be at most mu_stick ({}), the friction that holds a point before it slips; got {}", c.mu_stick, c.mu_slide)));
    }
    let terrain = match r.table_opt("terrain")? {
        None => Terrain::flat(),
        Some(tr) => {
            let terr = Terrain::from_reader(&tr, src.dir())?;
            tr.finish()?;
            terr
        }
    };
    r.finish()?;
    Ok((c, terrain))
}

fn load_muscles(src: &ModelSource) -> Result<(MuscleShared, Vec<MuscleParams>)> {
    let (file, t) = open(src, "muscles.toml")?;
    let r = Reader::new(&file, &t);
    r.format_version()?;
    let s = r.table("shared")?;
    let w = s.f64("w", Range::positive(2.0))?;
    let shared = MuscleShared {
        w,
        c: crate::math::ln(s.f64("f_l_at_w", Range::open(0.0, 1.0))?),
        n: s.f64("n", Range::open(1.0, 5.0))?,
        k: s.f64("k", Range::positive(100.0))?,
        eps_ref: s.f64("eps_ref", Range::positive(1.0))?,
        eps_pe: s.f64("eps_pe", Range::positive(5.0))?,
        eps_be: s.f64("eps_be", Range::positive(5.0))?,
        tau_act: s.f64("tau_act", Range::positive(1.0))?,
        act_init: s.f64("act_init", Range::closed(0.0, 1.0))?,
        f_l_min: s.f64("f_l_min", Range::positive(1.0))?,
        f_v_max: s.f64("f_v_max", Range::closed(1.0, 10.0))?,
        inv: [0.0; 4],
    };
    let mut shared = shared;
    shared.inv = [1.0 / shared.w, 1.0 / shared.eps_ref, 1.0 / shared.eps_pe, 1.0 / shared.eps_be];
    s.finish()?;
    if shared.f_v_max > shared.n {
        return Err(s.err("f_v_max", format!("must be in [1, n = {}] so the eccentric law stays defined", shared.n)));
    }
    let mut muscles = Vec::new();
    for name in MUSCLE_NAMES {
        let m = r.table(name)?;
        let mut joints = Vec::new();
        for (i, jv) in m.array("joints")?.iter().enumerate() {
            let j = m.sub(format!("{}.joints[{}]", m.path, i), jv)?;
            let jname = j.choice("joint", &JOINT_NAMES, None)?;
            let joint = JOINT_NAMES.iter().position(|n| *n == jname).unwrap();
            let lever = j.choice("lever", &["variable", "constant"], None)?;
            let variable = lever == "variable";
            let phi_max = if variable { j.f64("phi_max_deg", Range::closed(0.0, 360.0))?.to_radians() } else { 0.0 };
            joints.push(MuscleJoint {
                joint,
                variable,
                r0: j.f64("r0", Range::positive(1.0))?,
                phi_max,
                phi_ref: j.f64("phi_ref_deg", Range::closed(0.0, 360.0))?.to_radians(),
                rho: j.f64("rho", Range::positive(2.0))?,
                s: if j.bool_or("increases_angle", false)? { -1.0 } else { 1.0 },
                sc_max: crate::math::sincos(phi_max),
                len_ref: 0.0,
                len_gain: 0.0,
            });
            let last = joints.last_mut().unwrap();
            last.len_ref = if variable { crate::math::sin(last.phi_ref - phi_max) } else { last.phi_ref };
            last.len_gain = last.s * last.rho * last.r0;
            if !j.has("increases_angle") {
                return Err(j.err("increases_angle", "missing required key (true or false)"));
            }
            j.finish()?;
        }
        if joints.is_empty() {
            return Err(m.err("joints", "must list at least one joint"));
        }
        // the muscle stage holds the lever arms of two joints (every muscle of the model crosses
        // one or two), and a joint listed twice would pull on it twice
        if joints.len() > 2 {
            return Err(m.err("joints", format!("must list one or two joints (a muscle crosses at most two), got {}", joints.len())));
        }
        if joints.len() == 2 && joints[0].joint == joints[1].joint {
            return Err(m.err("joints", format!("lists the {} twice; a muscle crosses each joint once", JOINT_NAMES[joints[0].joint])));
        }
        let _ = m.str_opt("source")?;
        let l_opt = m.f64("l_opt", Range::positive(2.0))?;
        let l_slack = m.f64("l_slack", Range::positive(2.0))?;
        muscles.push(MuscleParams {
            name: name.to_string(),
            f_max: m.f64("f_max", Range::positive(1e5))?,
            v_max: m.f64("v_max", Range::positive(100.0))?,
            l_opt,
            l_slack,
            joints,
            inv_l_opt: 1.0 / l_opt,
            inv_l_slack: 1.0 / l_slack,
        });
        m.finish()?;
    }
    r.finish()?;
    Ok((shared, muscles))
}

fn load_init(src: &ModelSource) -> Result<InitialState> {
    let (file, t) = open(src, "initial_state.toml")?;
    let r = Reader::new(&file, &t);
    r.format_version()?;
    let forward_speed = r.f64("forward_speed", Range::closed(-5.0, 5.0))?;
    let side = r.choice("stance_side", &["l", "r"], None)?;
    let stance_penetration_fraction = r.f64("stance_penetration_fraction", Range::closed(0.0, 5.0))?;
    let mut angles_deg = [[0.0; 3]; 2];
    for (s, key) in ["left", "right"].iter().enumerate() {
        let l = r.table(key)?;
        angles_deg[s][0] = l.f64("ankle_deg", Range::closed(30.0, 180.0))?;
        angles_deg[s][1] = l.f64("knee_deg", Range::closed(30.0, 190.0))?;
        angles_deg[s][2] = l.f64("hip_deg", Range::closed(60.0, 260.0))?;
        l.finish()?;
    }
    r.finish()?;
    let angles = angles_deg.map(|a| a.map(f64::to_radians));
    Ok(InitialState { forward_speed, stance_side: if side == "l" { 0 } else { 1 }, angles, angles_deg, stance_penetration_fraction })
}

fn load_sim(src: &ModelSource) -> Result<SimParams> {
    let (file, t) = open(src, "simulation.toml")?;
    let r = Reader::new(&file, &t);
    r.format_version()?;
    let substeps = r.f64("fiber_substeps", Range::closed(1.0, 16.0))?;
    if substeps.fract() != 0.0 {
        return Err(r.err("fiber_substeps", format!("must be a whole number in [1, 16], got {}", substeps)));
    }
    let p = SimParams {
        dt: r.f64("dt", Range::closed(DT_MIN, DT_MAX))?,
        hip_height_min: r.f64("hip_height_min", Range::closed(0.0, 2.0))?,
        trunk_pitch_max: r.f64("trunk_pitch_max_deg", Range::positive(180.0))?.to_radians(),
        fiber_substeps: substeps as u32,
    };
    r.finish()?;
    Ok(p)
}
