//! The reflex controller as data (reference C.1-C.4): rules read from TOML, compiled to flat terms,
//! evaluated once per accepted step from delayed sensory signals. A rule gives one muscle's
//! stimulation in one phase (stance or swing) as a sum of terms, clamped to [s_min, s_max].
//!
//! Adding a kind of term touches three places: its `Law` variant, its arm in `parse_law`, and
//! its arm in `ControllerData::eval` (docs/controller.md has a worked example).

use crate::cfg::{fmt_num, parse, Range, Reader};
use crate::error::{ConfigError, Result};
use crate::names::MUSCLE_NAMES;
use crate::math::at_least;
use std::path::Path;
use std::sync::Arc;

/// Gate on a term: which legs in stance it applies to (C.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum When {
    /// always
    Always,
    /// only for the trailing leg in double support (DS = 1)
    Trailing,
    /// only when the leg is not the trailing leg in double support ([SSup], X11)
    NotTrailing,
}

/// A number in a rule: a literal or a parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Num {
    /// literal
    Lit(f64),
    /// index into the parameter table
    Param(usize),
}

/// A declared controller parameter.
#[derive(Clone, Debug)]
pub struct ParamDecl {
    /// name
    pub name: String,
    /// default value
    pub value: f64,
    /// true when an optimizer may change it
    pub free: bool,
    /// lower bound: the search's for a free parameter, the values a fixed one may take where it
    /// declares them (else -inf)
    pub min: f64,
    /// upper bound, as `min` (else +inf)
    pub max: f64,
    /// citation
    pub source: String,
}

/// A number a term reads: slot `.0` of its term's numbers ([`TermSpec::nums`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Val(pub u8);

/// A delayed sensory signal a term reads: slot `.0` of its term's signals ([`TermSpec::signals`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sig(pub u8);

/// Whose sensor a signal reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Channel {
    /// the rule's own leg: a channel within the leg (`sensor::force(m)`, `sensor::LOAD`, ...)
    Own(usize),
    /// the other leg
    Other(usize),
    /// the body: an absolute channel (`sensor::THETA`, `sensor::THETA_DOT`)
    Body(usize),
}

/// A delayed sensory signal, as written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signal {
    /// the sensor channel
    pub channel: Channel,
    /// sensory delay [s]
    pub delay: f64,
}

/// The knee gate of Appendix D's VAS force feedback (X4). Its text, "phi_k > phi_k_off &
/// phi_k > 0", has two readings: open only while the knee is beyond the offset and extends
/// (`while_extending`, the text with its second condition read as the velocity), or closed only
/// while the knee is inside the offset and flexes (the source the text was adapted from, [VdN]
/// `StimGeyerCtrl.cc`, which resets VAS to S0 when phi_k < off and dphi_k/dt < 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KneeGate {
    /// knee angle phi_k
    pub phi: Sig,
    /// knee angular velocity dphi_k/dt
    pub phi_dot: Sig,
    /// the gate's offset phi_k_off
    pub off: Val,
    /// which reading: `knee_gate_reading = "extending"` (true) or `"not_yielding"`
    pub while_extending: bool,
}

/// The kinds of term, one equation each (docs/controller.md). Each variant holds what its
/// equation reads: numbers as [`Val`] slots, delayed signals as [`Sig`] slots, and plain settings.
// the fields are the symbols of the equation in each variant's doc
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Law {
    /// value
    Constant { value: Val },
    /// gain * F(source)/F_max, opened and closed by a knee gate if it has one (Appendix D VAS, X4)
    Force { force: Sig, gain: Val, knee_gate: Option<KneeGate> },
    /// gain * [l_ce(source)/l_opt - offset] (positive part unless `positive`)
    Length { length: Sig, gain: Val, offset: Val, positive: bool },
    /// gain * (phi_k - offset) while phi_k > offset and dphi_k/dt > 0
    KneeOverextension { phi: Sig, phi_dot: Sig, gain: Val, offset: Val },
    /// gain * load of the other leg [BW]
    ContraLoad { load: Sig, gain: Val },
    /// [kp_share kp (theta - theta_ref) + kd dtheta]_(+ if positive, else -) * load_gain * own load [BW]
    TrunkPd { theta: Sig, theta_dot: Sig, load: Sig, kp: Val, kp_share: Val, kd: Val, theta_ref: Val, load_gain: Val, positive: bool },
    /// gain * (theta at take-off - theta_ref); 0 before the first take-off
    TakeoffLean { gain: Val, theta_ref: Val },
}

/// One term of a rule, as written: its law, with the numbers and signals the law's slots name.
#[derive(Clone, Debug)]
pub struct TermSpec {
    /// the equation
    pub law: Law,
    /// fixed multiplier (e.g. -1 for inhibition)
    pub scale: f64,
    /// gate
    pub when: When,
    /// the numbers of the law's `Val` slots
    pub nums: Vec<Num>,
    /// the signals of the law's `Sig` slots
    pub signals: Vec<Signal>,
}

/// How a term's parse reads a number: the reader, the key, and whether it may be missing.
type NumOf<'r> = dyn Fn(&Reader, &str, bool) -> Result<Option<Num>> + 'r;

/// What a term's parse reads keys through: each number and signal it reads gets the next slot.
struct TermReader<'r, 'a> {
    tr: &'r Reader<'a>,
    num_of: &'r NumOf<'r>,
    delay_of: &'r dyn Fn(&Reader, &str) -> Result<f64>,
    nums: Vec<Num>,
    signals: Vec<Signal>,
}

impl TermReader<'_, '_> {
    fn slot(&mut self, n: Num) -> Val {
        self.nums.push(n);
        Val((self.nums.len() - 1) as u8)
    }
    /// a required number
    fn num(&mut self, key: &str) -> Result<Val> {
        let n = (self.num_of)(self.tr, key, true)?.expect("required");
        Ok(self.slot(n))
    }
    /// an optional number, with its default
    fn num_or(&mut self, key: &str, default: f64) -> Result<Val> {
        let n = (self.num_of)(self.tr, key, false)?.unwrap_or(Num::Lit(default));
        Ok(self.slot(n))
    }
    /// an optional number
    fn num_opt(&mut self, key: &str) -> Result<Option<Val>> {
        Ok((self.num_of)(self.tr, key, false)?.map(|n| self.slot(n)))
    }
    /// a signal delayed by the term's `delay` key
    fn signal(&mut self, channel: Channel) -> Result<Sig> {
        let delay = (self.delay_of)(self.tr, "delay")?;
        self.signals.push(Signal { channel, delay });
        Ok(Sig((self.signals.len() - 1) as u8))
    }
    /// the sensed muscle of the `source` key
    fn source(&self) -> Result<usize> {
        let s = self.tr.choice("source", &MUSCLE_NAMES, None)?;
        Ok(MUSCLE_NAMES.iter().position(|m| *m == s).unwrap())
    }
}

/// The law of a term from its keys: one arm per kind, named as in the TOML's `kind`.
fn parse_law(r: &mut TermReader, stance: bool) -> Result<Law> {
    use sensor::*;
    // the kinds' names, from the arms below, for the error that lists them
    macro_rules! kinds {
        ($($name:literal => $law:expr),* $(,)?) => {{
            let kind = r.tr.choice("kind", &[$($name),*], None)?;
            match kind.as_str() {
                $($name => $law,)*
                _ => unreachable!("choice checked the kind"),
            }
        }};
    }
    Ok(kinds! {
        "constant" => Law::Constant { value: r.num("value")? },
        "force" => {
            let m = r.source()?;
            let force = r.signal(Channel::Own(force(m)))?;
            let gain = r.num("gain")?;
            let knee_gate = match r.num_opt("knee_gate")? {
                Some(off) => Some(KneeGate {
                    phi: r.signal(Channel::Own(KNEE_ANGLE))?,
                    phi_dot: r.signal(Channel::Own(KNEE_VEL))?,
                    off,
                    while_extending: r.tr.choice("knee_gate_reading", &["extending", "not_yielding"], Some("extending"))? == "extending",
                }),
                None => None,
            };
            Law::Force { force, gain, knee_gate }
        },
        "length" => {
            let m = r.source()?;
            Law::Length { length: r.signal(Channel::Own(length(m)))?, gain: r.num("gain")?, offset: r.num("offset")?, positive: r.tr.bool_or("positive_part", true)? }
        },
        "knee_overextension" => Law::KneeOverextension { phi: r.signal(Channel::Own(KNEE_ANGLE))?, phi_dot: r.signal(Channel::Own(KNEE_VEL))?, gain: r.num("gain")?, offset: r.num("offset")? },
        "contra_load" => Law::ContraLoad { load: r.signal(Channel::Other(LOAD))?, gain: r.num("gain")? },
        "trunk_pd" => Law::TrunkPd {
            positive: r.tr.choice("part", &["positive", "negative"], None)? == "positive",
            kp: r.num("kp")?,
            kp_share: r.num_or("kp_share", 1.0)?,
            kd: r.num("kd")?,
            theta_ref: r.num("theta_ref")?,
            load_gain: r.num("load_gain")?,
            theta: r.signal(Channel::Body(THETA))?,
            theta_dot: r.signal(Channel::Body(THETA_DOT))?,
            load: r.signal(Channel::Own(LOAD))?,
        },
        "takeoff_lean" => {
            if stance {
                return Err(r.tr.err("kind", "takeoff_lean acts in swing only"));
            }
            Law::TakeoffLean { gain: r.num("gain")?, theta_ref: r.num("theta_ref")? }
        },
    })
}

/// A rule: one muscle, one phase.
#[derive(Clone, Debug)]
pub struct RuleSpec {
    /// muscle index
    pub muscle: usize,
    /// true for stance
    pub stance: bool,
    /// terms summed
    pub terms: Vec<TermSpec>,
}

/// Phase-logic settings (C.4).
#[derive(Clone, Debug)]
pub struct GaitSpec {
    /// a leg in swing enters stance when its vertical ground force exceeds this [BW]
    pub stance_on: f64,
    /// a leg in stance leaves it when its vertical ground force falls to this or below [BW]
    pub stance_off: f64,
    /// delay of the stance flag [s]
    pub stance_delay: f64,
    /// a change of contact shorter than this does not reach the stance flag [s]; at most
    /// `stance_delay`, whose delay line holds the samples that tell
    pub stance_debounce: f64,
    /// delay of the trunk angle sampled at take-off [s]
    pub takeoff_delay: f64,
}

/// A parsed, checked controller file.
#[derive(Clone, Debug)]
pub struct ControllerSpec {
    /// controller name
    pub name: String,
    /// file it came from
    pub file: String,
    /// lower stimulation clamp
    pub s_min: f64,
    /// upper stimulation clamp
    pub s_max: f64,
    /// gait settings
    pub gait: GaitSpec,
    /// declared parameters
    pub params: Vec<ParamDecl>,
    /// rules, one per muscle and phase
    pub rules: Vec<RuleSpec>,
    /// original text, for the resolved configuration
    pub text: String,
}

/// A controller spec with parameter values.
#[derive(Clone, Debug)]
pub struct Controller {
    /// the rules
    pub spec: Arc<ControllerSpec>,
    /// one value per declared parameter
    pub values: Vec<f64>,
    /// added to every neural delay, the stance flag's included [s] (scenarios)
    pub extra_delay: f64,
    /// the time step the applied parameter set was found at (its `dt` key) [s]: a set tuned at
    /// one step can fall at another, so loading it brings its step along
    pub params_dt: Option<f64>,
}

impl ControllerSpec {
    /// Parse and check a controller file.
    pub fn from_text(file: &str, text: &str) -> Result<ControllerSpec> {
        let t = parse(file, text)?;
        let r = Reader::new(file, &t);
        r.format_version()?;
        let name = r.str("name")?.to_string();
        let lim = r.table("limits")?;
        let s_min = lim.f64("s_min", Range::closed(0.0, 1.0))?;
        let s_max = lim.f64("s_max", Range::closed(s_min, 1.0))?;
        lim.finish()?;

        // named delays
        let dl = r.table("delays")?;
        let mut delays: Vec<(String, f64)> = Vec::new();
        for k in dl.keys() {
            let v = dl.f64(k, Range::closed(0.0, 1.0))?;
            delays.push((k.clone(), v));
        }
        dl.finish()?;
        let delay_of = |rd: &Reader, key: &str| -> Result<f64> {
            match rd.get(key) {
                None => Err(rd.err(key, "missing required key (a name from [delays] or seconds)")),
                Some(toml::Value::String(s)) => delays
                    .iter()
                    .find(|(n, _)| n == s)
                    .map(|(_, v)| *v)
                    .ok_or_else(|| rd.err(key, format!("unknown delay \"{}\"; declared: {}", s, delays.iter().map(|d| d.0.as_str()).collect::<Vec<_>>().join(", ")))),
                Some(v) => rd.check_num(key, v, Range::closed(0.0, 1.0)),
            }
        };

        let g = r.table("gait")?;
        let stance_off = g.f64("stance_off_load", Range::closed(0.0, 2.0))?;
        let stance_delay = delay_of(&g, "stance_delay")?;
        let stance_on = g.f64("stance_on_load", Range::closed(0.0, 2.0))?;
        if stance_on < stance_off {
            // the hysteresis needs on >= off; name both, since either may be the one changed
            return Err(g.err("stance_on_load", format!("must be at least stance_off_load ({}), got {}", stance_off, stance_on)));
        }
        let gait = GaitSpec {
            stance_on,
            stance_off,
            stance_delay,
            takeoff_delay: delay_of(&g, "takeoff_delay")?,
            // optional (0: every change counts), so controller files written before it still load
            stance_debounce: g.f64_or("stance_debounce", 0.0, Range::closed(0.0, stance_delay))?,
        };
        g.finish()?;

        // parameters
        let pt = r.table("params")?;
        let mut params = Vec::new();
        for k in pt.keys() {
            let v = pt.get(k).unwrap();
            let p = pt.sub(pt.key_path(k), v)?;
            let free = p.bool_or("free", false)?;
            // a free parameter's bounds are the search's; a fixed one may declare the values it can
            // take (a stimulation within [0, 1]), checked wherever a value is given, not searched
            let bounded = free || p.has("min") || p.has("max");
            let (min, max) = if bounded {
                let min = p.f64("min", Range::closed(-1e6, 1e6))?;
                let max = p.f64("max", Range::closed(-1e6, 1e6))?;
                if !(max > min) {
                    return Err(p.err("max", format!("must be greater than min ({})", min)));
                }
                (min, max)
            } else {
                (f64::NEG_INFINITY, f64::INFINITY)
            };
            let value = if bounded { p.f64("value", Range::closed(min, max))? } else { p.f64("value", Range::closed(-1e6, 1e6))? };
            let source = p.str_opt("source")?.unwrap_or("").to_string();
            p.finish()?;
            params.push(ParamDecl { name: k.clone(), value, free, min, max, source });
        }
        pt.finish()?;

        let num_of = |rd: &Reader, key: &str, required: bool| -> Result<Option<Num>> {
            match rd.get(key) {
                None if required => Err(rd.err(key, "missing required key (a parameter name or a number)")),
                None => Ok(None),
                Some(toml::Value::String(s)) => params
                    .iter()
                    .position(|p| &p.name == s)
                    .map(|i| Some(Num::Param(i)))
                    .ok_or_else(|| rd.err(key, format!("unknown parameter \"{}\" (declare it under [params])", s))),
                Some(v) => Ok(Some(Num::Lit(rd.check_num(key, v, Range::closed(-1e6, 1e6))?))),
            }
        };

        // rules
        let mut rules = Vec::new();
        for (i, rv) in r.array("rule")?.iter().enumerate() {
            let rr = r.sub(format!("rule[{}]", i), rv)?;
            let mname = rr.choice("muscle", &MUSCLE_NAMES, None)?;
            let muscle = MUSCLE_NAMES.iter().position(|m| *m == mname).unwrap();
            let stance = rr.choice("phase", &["stance", "swing"], None)? == "stance";
            if rules.iter().any(|x: &RuleSpec| x.muscle == muscle && x.stance == stance) {
                return Err(rr.err("muscle", format!("a second rule for {} in {}; each muscle has one rule per phase", mname, if stance { "stance" } else { "swing" })));
            }
            let mut terms = Vec::new();
            for (j, tv) in rr.array("terms")?.iter().enumerate() {
                let tr = rr.sub(format!("rule[{}].terms[{}]", i, j), tv)?;
                let when = match tr.choice("when", &["always", "trailing", "not_trailing"], Some("always"))?.as_str() {
                    "trailing" => When::Trailing,
                    "not_trailing" => When::NotTrailing,
                    _ => When::Always,
                };
                if !stance && when != When::Always {
                    return Err(tr.err("when", "only stance rules can depend on double support"));
                }
                let scale = tr.f64_or("scale", 1.0, Range::closed(-100.0, 100.0))?;
                let mut rd = TermReader { tr: &tr, num_of: &num_of, delay_of: &delay_of, nums: Vec::new(), signals: Vec::new() };
                let law = parse_law(&mut rd, stance)?;
                let t = TermSpec { law, scale, when, nums: rd.nums, signals: rd.signals };
                tr.finish()?;
                terms.push(t);
            }
            rr.finish()?;
            rules.push(RuleSpec { muscle, stance, terms });
        }
        for (m, mname) in MUSCLE_NAMES.iter().enumerate() {
            for stance in [true, false] {
                if !rules.iter().any(|x| x.muscle == m && x.stance == stance) {
                    return Err(ConfigError::new(file, "rule", format!("no rule for {} in {}; every muscle needs one stance and one swing rule", mname, if stance { "stance" } else { "swing" })));
                }
            }
        }
        r.finish()?;
        Ok(ControllerSpec { name, file: file.to_string(), s_min, s_max, gait, params, rules, text: text.to_string() })
    }

    /// Index of a parameter by name.
    pub fn param_index(&self, name: &str) -> Option<usize> {
        self.params.iter().position(|p| p.name == name)
    }
}

impl ControllerSpec {
    /// The names a controller file of one's own may give: its name picks a folder of shipped sets
    /// and goes into run records and file names, and a parameter's name is a key in a params file,
    /// a column of a batch CSV and a keyword in Python ("dt" and "init.*" are those places' own
    /// columns, and a name with a space or a comma could not be given there). Checked where a
    /// controller file is loaded, not where a run's record embeds one: a run walked before the
    /// rule stays readable.
    pub fn check_names(&self) -> Result<()> {
        let n = &self.name;
        if n.is_empty() || n.starts_with('.') || !n.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c)) {
            return Err(ConfigError::new(&self.file, "name", format!("must be letters, digits, '_', '-' or '.', not starting with '.', got {:?}", n)));
        }
        for p in &self.params {
            let k = &p.name;
            let ident = k.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_') && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !ident || k == "dt" || k == "init" {
                return Err(ConfigError::new(&self.file, format!("params.{}", k), "a parameter's name must be letters, digits and '_', not starting with a digit, and not dt or init (the step's and the initial state's own names)"));
            }
        }
        Ok(())
    }
}

impl Controller {
    /// A controller from a builtin name or a file path.
    pub fn load(name_or_path: &str) -> Result<Controller> {
        let builtin = format!("controllers/{}.toml", name_or_path);
        let spec = if let Some(text) = crate::builtin::get(&builtin) {
            ControllerSpec::from_text(&builtin, text)?
        } else if Path::new(name_or_path).is_file() {
            let text = std::fs::read_to_string(name_or_path).map_err(|e| ConfigError::new(name_or_path, "", format!("cannot read: {}", e)))?;
            let spec = ControllerSpec::from_text(name_or_path, &text)?;
            spec.check_names()?;
            spec
        } else {
            return Err(ConfigError::new(
                "<controller>",
                "controller",
                format!("\"{}\" is neither a shipped controller ({}) nor a readable file", name_or_path, crate::builtin::controllers().join(", ")),
            ));
        };
        Ok(Controller::from_spec(Arc::new(spec)))
    }

    /// Whether this is a shipped controller, word for word (loaded by name, or from a file that
    /// is a verbatim copy of it).
    pub fn is_shipped(&self) -> bool {
        // a copy saved with a byte-order mark or CRLF line ends (an editor's, a Windows checkout's)
        // is the same text
        let plain = |t: &str| t.strip_prefix('\u{feff}').unwrap_or(t).replace("\r\n", "\n");
        crate::builtin::get(&format!("controllers/{}.toml", self.spec.name)).is_some_and(|b| plain(b) == plain(&self.spec.text))
    }

    /// Why this controller file may not walk as its writer meant, without `--params`: it keeps a
    /// shipped controller's `name` but is not that file, so it walks with its own `[params]`
    /// values, where the name alone would suggest the default set. None otherwise. `simulate`
    /// and the CLI say it.
    pub fn own_values_note(&self) -> Option<String> {
        let default = crate::default_params(&self.spec.name)?;
        if self.is_shipped() {
            return None;
        }
        Some(format!(
            "{}: a controller named {} that is not the shipped one walks with its own [params] values, not the default set {}; give params=\"{}\" (--params) for those",
            self.spec.file, self.spec.name, default, default
        ))
    }

    /// Defaults from the spec.
    pub fn from_spec(spec: Arc<ControllerSpec>) -> Controller {
        let values = spec.params.iter().map(|p| p.value).collect();
        Controller { spec, values, extra_delay: 0.0, params_dt: None }
    }

    /// Set one parameter, checking its bounds.
    pub fn set(&mut self, file: &str, name: &str, value: f64) -> Result<()> {
        let i = self.spec.param_index(name).ok_or_else(|| {
            ConfigError::new(file, name, format!("unknown parameter of controller {} (known: {})", self.spec.name, self.spec.params.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ")))
        })?;
        let p = &self.spec.params[i];
        if !value.is_finite() || value < p.min || value > p.max {
            let rule = if p.min.is_finite() { format!("be in [{}, {}]", fmt_num(p.min), fmt_num(p.max)) } else { "be a finite number".into() };
            return Err(ConfigError::new(file, name, format!("must {}, got {}", rule, fmt_num(value))));
        }
        self.values[i] = value;
        Ok(())
    }

    /// Apply a parameter file (`[values]` table) or a shipped set name. Returns the file's
    /// initial-state values (`init.*` keys), which belong to the model, not the controller.
    pub fn apply_params(&mut self, name_or_path: &str) -> Result<Vec<(String, f64)>> {
        self.apply_params_at(name_or_path, 0)
    }

    fn apply_params_at(&mut self, name_or_path: &str, depth: usize) -> Result<Vec<(String, f64)>> {
        let builtin = format!("controllers/params/{}/{}.toml", self.spec.name, name_or_path);
        let (file, text) = if let Some(text) = crate::builtin::get(&builtin) {
            (builtin, text.to_string())
        } else if Path::new(name_or_path).is_file() {
            let t = std::fs::read_to_string(name_or_path).map_err(|e| ConfigError::new(name_or_path, "", format!("cannot read: {}", e)))?;
            (name_or_path.to_string(), t)
        } else {
            return Err(ConfigError::new(
                "<params>",
                "params",
                format!("\"{}\" is neither a parameter set shipped for {} ({}) nor a readable file", name_or_path, self.spec.name, crate::builtin::params(&self.spec.name).join(", ")),
            ));
        };
        self.apply_params_text_at(&file, &text, depth)
    }

    /// Why a parameter file that this controller accepts may not walk as its writer meant: it
    /// names no `base` and leaves free values out, which then are the controller file's own (the
    /// paper's, for a shipped controller), not the default set's. None for a complete set, one
    /// with a base, a shipped set's own file (built on the paper's values on purpose, as
    /// `simulink2006` is) and a file this controller refuses (its error says more). The CLI,
    /// `simulate` and the web viewer say it alike.
    pub fn partial_set_note(&self, file: &str, text: &str) -> Option<String> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        // refused by the walk's load (its values, its step against the delays, its initial
        // state): the error says more than a note
        let mut c = self.clone();
        let init = c.apply_params_text(file, text).ok()?;
        let mut m = crate::Model::load(&crate::ModelSource::Builtin, c).ok()?;
        if let Some(dt) = m.controller.params_dt {
            m = m.with_dt(dt).ok()?;
        }
        for (k, v) in &init {
            m.set_value(file, k, *v).ok()?;
        }
        let t: toml::Table = text.parse().ok()?;
        let values = t.get("values")?.as_table()?;
        if t.contains_key("base") {
            return None;
        }
        let plain = |t: &str| t.replace("\r\n", "\n");
        if self.is_shipped() && crate::builtin::params(&self.spec.name).iter().any(|set| crate::builtin::get(&format!("controllers/params/{}/{}.toml", self.spec.name, set)).is_some_and(|b| plain(b) == plain(text))) {
            return None;
        }
        let free: Vec<&str> = self.spec.params.iter().filter(|p| p.free).map(|p| p.name.as_str()).collect();
        let missing: Vec<&str> = free.iter().copied().filter(|n| !values.contains_key(*n)).collect();
        if missing.is_empty() {
            return None;
        }
        let hint = match crate::default_set(self) {
            Some(d) => format!("; add base = \"{}\" to start from the default set", d),
            None => "; add base = \"SET\" to start from a set".to_string(),
        };
        Some(format!(
            "{}: [values] sets {} of the {} free values; the other {} ({}{}) are the controller file's own{}{}",
            file,
            free.len() - missing.len(),
            free.len(),
            missing.len(),
            missing[..missing.len().min(4)].join(", "),
            if missing.len() > 4 { ", ..." } else { "" },
            if self.is_shipped() { " (the paper's)" } else { "" },
            hint
        ))
    }

    /// Apply parameter-file text; returns its `init.*` values.
    pub fn apply_params_text(&mut self, file: &str, text: &str) -> Result<Vec<(String, f64)>> {
        self.apply_params_text_at(file, text, 0)
    }

    fn apply_params_text_at(&mut self, file: &str, text: &str, depth: usize) -> Result<Vec<(String, f64)>> {
        let t = parse(file, text)?;
        let r = Reader::new(file, &t);
        r.format_version()?;
        if let Some(c) = r.str_opt("controller")? {
            if c != self.spec.name {
                return Err(r.err("controller", format!("this set is for controller \"{}\", not \"{}\"", c, self.spec.name)));
            }
        }
        // values the file leaves out come from `base` (a set of this controller or a file, relative
        // to this one), else from the controller file itself: a short file of changes on top of
        // a set, as overrides are on top of the default
        let mut init = Vec::new();
        if let Some(base) = r.str_opt("base")? {
            if depth >= MAX_BASE_DEPTH {
                return Err(r.err("base", format!("sets based on sets more than {} deep (a cycle?)", MAX_BASE_DEPTH)));
            }
            let shipped = crate::builtin::get(&format!("controllers/params/{}/{}.toml", self.spec.name, base)).is_some();
            let path = match Path::new(file).parent() {
                Some(dir) if !shipped && Path::new(base).is_relative() => dir.join(base).to_string_lossy().into_owned(),
                _ => base.to_string(),
            };
            if !shipped && !Path::new(&path).is_file() {
                return Err(r.err(
                    "base",
                    format!("\"{}\" is neither a parameter set shipped for {} ({}) nor a readable file", base, self.spec.name, crate::builtin::params(&self.spec.name).join(", ")),
                ));
            }
            init = self.apply_params_at(&path, depth + 1)?;
        }
        if r.get("dt").is_some() {
            self.params_dt = Some(r.f64("dt", Range::closed(crate::names::DT_MIN, crate::names::DT_MAX))?);
        }
        // description and provenance are for people
        let _ = r.str_opt("description")?;
        let _ = r.get("provenance");
        if r.get("values").is_none() && (r.get("rule").is_some() || r.get("params").is_some()) {
            // a controller file given where a set belongs would otherwise be told only that
            // [values] is missing
            return Err(r.err(
                "values",
                "missing required key: this is a controller file (it has [params] or [[rule]]), not a parameter set; give it as the controller (--controller FILE, or controller= in Python)",
            ));
        }
        let v = r.table("values")?;
        let mut own_init: Vec<String> = Vec::new();
        for k in v.keys() {
            // a declared parameter is checked against its own bounds (a NaN once was told
            // [-1e6, 1e6] for G_SOL, whose range is [0, 5]); other keys are named by `set`
            let range = match self.spec.param_index(k).map(|i| &self.spec.params[i]) {
                Some(p) if p.min.is_finite() => Range::closed(p.min, p.max),
                _ => Range::closed(-1e6, 1e6),
            };
            if k == "init" || k.starts_with("init.") {
                // the initial state's names and ranges belong to the model, which checks them
                // where it sets them (`Model::set_value`); here only that each is a number.
                // `init.forward_speed = 1.3` unquoted is TOML's dotted key, tables within `init`:
                // the same value as the quoted "init.forward_speed"
                fn flatten(v: &Reader, key: &str, val: &toml::Value, out: &mut Vec<(String, f64)>) -> Result<()> {
                    match val {
                        toml::Value::Float(f) => out.push((key.to_string(), *f)),
                        toml::Value::Integer(i) => out.push((key.to_string(), *i as f64)),
                        toml::Value::Table(t) if key == "init" || !t.is_empty() => {
                            for (sub, x) in t {
                                flatten(v, &format!("{}.{}", key, sub), x, out)?;
                            }
                        }
                        other => return Err(v.err(key, format!("must be a number, got {}", crate::cfg::type_name(other)))),
                    }
                    Ok(())
                }
                let before = init.len();
                flatten(&v, k, v.get(k).expect("a key of the table it was listed from"), &mut init)?;
                // "init.forward_speed" quoted and init.forward_speed dotted are two TOML keys for
                // one value: given both, one would win silently
                for (name, _) in &init[before..] {
                    if own_init.contains(name) {
                        return Err(v.err(name, "given twice (quoted and as a dotted key)"));
                    }
                    own_init.push(name.clone());
                }
                continue;
            }
            let x = v.f64(k, range)?;
            self.set(file, k, x).map_err(|mut e| {
                e.key = format!("values.{}", k);
                e
            })?;
        }
        v.finish()?;
        r.finish()?;
        Ok(init)
    }

    /// Value of a number in a rule.
    #[inline]
    pub fn num(&self, n: Num) -> f64 {
        match n {
            Num::Lit(x) => x,
            Num::Param(i) => self.values[i],
        }
    }

    /// Every delay must be a whole number of steps.
    pub fn check_dt(&self, dt: f64) -> Result<()> {
        let mut all = vec![("gait.stance_delay".to_string(), self.spec.gait.stance_delay), ("gait.takeoff_delay".to_string(), self.spec.gait.takeoff_delay)];
        for (i, r) in self.spec.rules.iter().enumerate() {
            for (j, t) in r.terms.iter().enumerate() {
                for sg in &t.signals {
                    all.push((format!("rule[{}].terms[{}].delay", i, j), sg.delay));
                }
            }
        }
        for (k, d) in all {
            let n = (d + self.extra_delay) / dt;
            if (n - n.round()).abs() > 1e-6 {
                return Err(ConfigError::new(&self.spec.file, k, format!("delay {} s is not a whole number of time steps of {} s", d + self.extra_delay, dt)));
            }
        }
        // the debounce counts steps of the walk, without the extra delay
        let n = self.spec.gait.stance_debounce / dt;
        if (n - n.round()).abs() > 1e-6 {
            return Err(ConfigError::new(&self.spec.file, "gait.stance_debounce", format!("{} s is not a whole number of time steps of {} s", self.spec.gait.stance_debounce, dt)));
        }
        Ok(())
    }

    /// Parameter values as TOML text (a file `--params` accepts).
    pub fn params_toml(&self) -> String {
        let values: Vec<(String, f64)> = self.spec.params.iter().map(|p| p.name.clone()).zip(self.values.iter().copied()).collect();
        params_file(&ParamsFile { controller: &self.spec.name, values: &values, ..Default::default() })
    }
}

/// What a parameter file holds; [`params_file`] writes it. The one writer of params files: the
/// optimizer, experiments/rederive.py and the web viewer's export all go through it.
#[derive(Default)]
pub struct ParamsFile<'a> {
    /// a comment line at the top (who wrote the file), without the `#`
    pub header: Option<&'a str>,
    /// the controller the values are for
    pub controller: &'a str,
    /// for people
    pub description: Option<&'a str>,
    /// the step the values were found at; `--params` brings it along
    pub dt: Option<f64>,
    /// where the values came from (any TOML values)
    pub provenance: Option<&'a toml::Table>,
    /// parameter (or `init.*`) name and value, in this order
    pub values: &'a [(String, f64)],
}

/// A params TOML that `reflexgait simulate --params` reads back exactly (floats in Rust's
/// shortest round-trip form).
pub fn params_file(f: &ParamsFile) -> String {
    let quote = |s: &str| toml::Value::String(s.to_string()).to_string();
    let mut s = String::new();
    if let Some(h) = f.header {
        s += &format!("# {}\n", h);
    }
    s += &format!("format = 1\ncontroller = {}\n", quote(f.controller));
    if let Some(d) = f.description {
        s += &format!("description = {}\n", quote(d));
    }
    if let Some(dt) = f.dt {
        s += &format!("# the step the set was found at; --params brings it along (--dt overrides it)\ndt = {:?}\n", dt);
    }
    if let Some(p) = f.provenance {
        let mut t = toml::Table::new();
        t.insert("provenance".into(), toml::Value::Table(p.clone()));
        s += "\n";
        s += &toml::to_string(&t).expect("a table of plain values serializes");
    }
    s += "\n[values]\n";
    for (k, v) in f.values {
        let key = if k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') { k.clone() } else { quote(k) };
        s += &format!("{} = {:?}\n", key, v);
    }
    s
}

// ------------------------------------------------------------------ runtime

/// Sensory channels of one leg, in the sensor vector.
pub mod sensor {
    /// normalized force F/F_max of muscle m
    pub const fn force(m: usize) -> usize { m }
    /// normalized fiber length l_ce/l_opt of muscle m
    pub const fn length(m: usize) -> usize { 7 + m }
    /// knee interior angle [rad]
    pub const KNEE_ANGLE: usize = 14;
    /// knee angular velocity [rad/s]
    pub const KNEE_VEL: usize = 15;
    /// vertical leg load [BW]
    pub const LOAD: usize = 16;
    /// foot contact, 0 or 1
    pub const CONTACT: usize = 17;
    /// channels per leg
    pub const PER_LEG: usize = 18;
    /// trunk pitch [rad], after both legs
    pub const THETA: usize = 36;
    /// trunk pitch rate [rad/s]
    pub const THETA_DOT: usize = 37;
    /// total number of sensor channels
    pub const N: usize = 38;
}

/// A fixed-length delay line over one sensor channel, stored in a shared flat buffer.
#[derive(Clone, Debug)]
struct Line {
    sensor: usize,
    steps: usize,
    // reads before the line has seen its delay (the stance flags, prefilled at reset)
    always: bool,
}

/// How deep a parameter file's `base` chain may go.
const MAX_BASE_DEPTH: usize = 8;

// Most numbers and signals one law reads (trunk_pd: five numbers, three signals). Powers of two:
// a slot is read as `slot & (MAX - 1)`, which is the slot itself (parse checks the counts) and
// lets the compiler drop the bounds check from the hot loop.
const MAX_NUMS: usize = 8;
const MAX_SIGNALS: usize = 4;

// one leg's compiled terms in one gait state, muscle by muscle in each rule's order, and each
// muscle's sum's start: its rule's leading constant terms, folded at compile time. One flat run of
// terms a state, each adding to its muscle's sum, so a step walks no per-muscle ranges
#[derive(Clone, Copy, Debug, Default)]
struct StateTerms {
    start: u32,
    end: u32,
    u0: [f64; MUSCLE_SLOTS],
}

// the muscles' sums, padded to a power of two: a term's muscle is read as `muscle & 7`, which is
// the muscle itself, so the hot loop needs no bounds check
const MUSCLE_SLOTS: usize = 8;

// a term compiled for one leg: its law, with the law's numbers resolved and its signals' delay
// lines, held in the term so that evaluating it reads nothing else but the sensor ring
#[derive(Clone, Copy, Debug)]
struct Term {
    law: Law,
    // the muscle whose sum the term adds to
    muscle: u8,
    scale: f64,
    vals: [f64; MAX_NUMS],
    lines: [TermLine; MAX_SIGNALS],
}

// a delay line as a term reads it: a copy of the line's fields, so a read needs no lookup
#[derive(Clone, Copy, Debug, Default)]
struct TermLine {
    // where its sample lies in the ring from the newest row's start: (depth - steps) rows on,
    // then the sensor (ControllerData's ring says why that is always inside it)
    offset: u32,
    steps: u32,
    always: bool,
}

/// Gait state of one leg (C.4).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegGait {
    /// in stance (delayed contact flag)
    pub stance: bool,
    /// steps since this stance began
    pub stance_steps: u64,
    /// trailing leg in double support
    pub trailing: bool,
    /// delayed trunk pitch sampled at the last take-off [rad]
    pub theta_takeoff: f64,
    /// a take-off has happened
    pub has_takeoff: bool,
}

/// A controller compiled for one step: its delay lines and, per gait state, the terms of every
/// rule with the gains folded in. Immutable; the `Model` holds it (`Model::compiled`), and each
/// step hands it to the walk's [`ControllerData`], which holds only memory.
#[derive(Clone, Debug)]
pub struct Compiled {
    lines: Vec<Line>,
    // rows of sensor memory a walk needs: the longest delay, plus one
    depth: usize,
    delays: Vec<usize>,
    // [side][stance as usize][trailing as usize] -> range into `terms`: each range holds only the
    // terms active in that state, in the rules' order, so a step tests no gate
    states: [[[StateTerms; 2]; 2]; 2],
    terms: Vec<Term>,
    stance_line: [usize; 2],
    // steps a contact change must last to reach the stance flag
    stance_debounce: usize,
    takeoff_line: usize,
    s_min: f64,
    s_max: f64,
}

/// Controller memory of one walk: the sensor rows behind the delay lines, and the gait state.
/// Preallocated; `step` allocates nothing. The compiled controller is the Model's, passed in.
#[derive(Clone, Debug)]
pub struct ControllerData {
    // the last `depth` sensor vectors, one row of `sensor::N` each, held twice: row r at r and
    // at r + depth. A delayed read is then one load at (head + depth - steps) rows plus the
    // sensor, which no wrap-around test guards and which lies inside the ring for every steps
    // from 0 to depth - 1; so no line keeps a buffer of its own, and a term's read is one index
    // (a step copies its row once, 38 numbers, where its terms read some 40 samples)
    ring: Vec<f64>,
    depth: usize,
    head: usize,
    // the distinct delays of the compiled controller this memory was made for
    n_delays: usize,
    /// pushes so far
    pub n_pushed: u64,
    /// gait state per leg
    pub gait: [LegGait; 2],
}

impl ControllerData {
    /// Memory for a walk on `p`.
    pub fn new(p: &Compiled) -> ControllerData {
        ControllerData { ring: vec![0.0; 2 * p.depth * sensor::N], depth: p.depth, head: 0, n_delays: p.delays.len(), n_pushed: 0, gait: [LegGait::default(); 2] }
    }

    // the sample `steps` pushes old of `sensor` (steps < depth)
    #[inline(always)]
    fn sample(&self, steps: usize, sensor: usize) -> f64 {
        self.ring[(self.head + self.depth - steps) * sensor::N + sensor]
    }
}

impl Compiled {
    /// Compile `c` for time step `dt`.
    pub fn new(c: &Controller, dt: f64) -> Compiled {
        let extra = c.extra_delay;
        let steps = |d: f64| ((d + extra) / dt).round() as usize;
        let mut lines: Vec<Line> = Vec::new();
        let mut line_of = |sensor: usize, delay: f64| -> usize {
            let st = steps(delay);
            if let Some(i) = lines.iter().position(|l| l.sensor == sensor && l.steps == st) {
                return i;
            }
            lines.push(Line { sensor, steps: st, always: false });
            lines.len() - 1
        };
        let sp = &c.spec;
        let stance_line = [line_of(sensor::CONTACT, sp.gait.stance_delay), line_of(sensor::PER_LEG + sensor::CONTACT, sp.gait.stance_delay)];
        let takeoff_line = line_of(sensor::THETA, sp.gait.takeoff_delay);
        let mut terms = Vec::new();
        let mut term_lines: Vec<[usize; MAX_SIGNALS]> = Vec::new();
        // compiled by rule first, since a term's delay lines depend on the leg, and only then
        // laid out by state, where each muscle's terms must keep the rule order of their sum
        type RuleTerm = (Term, When, [usize; MAX_SIGNALS]);
        let mut by_rule: Vec<Vec<Vec<RuleTerm>>> = vec![Vec::new(); 2];
        for side in 0..2 {
            let own = side * sensor::PER_LEG;
            let other = (1 - side) * sensor::PER_LEG;
            for rule in &sp.rules {
                let mut compiled = Vec::new();
                for t in &rule.terms {
                    assert!(t.nums.len() <= MAX_NUMS && t.signals.len() <= MAX_SIGNALS, "a law reads at most {} numbers and {} signals", MAX_NUMS, MAX_SIGNALS);
                    let mut term = Term { law: t.law, muscle: rule.muscle as u8, scale: t.scale, vals: [0.0; MAX_NUMS], lines: [TermLine::default(); MAX_SIGNALS] };
                    for (v, n) in term.vals.iter_mut().zip(&t.nums) {
                        *v = c.num(*n);
                    }
                    let mut line_ids = [0; MAX_SIGNALS];
                    for (l, sg) in line_ids.iter_mut().zip(&t.signals) {
                        let channel = match sg.channel {
                            Channel::Own(ch) => own + ch,
                            Channel::Other(ch) => other + ch,
                            Channel::Body(ch) => ch,
                        };
                        *l = line_of(channel, sg.delay);
                    }
                    compiled.push((term, t.when, line_ids));
                }
                by_rule[side].push(compiled);
            }
        }
        let mut states = [[[StateTerms::default(); 2]; 2]; 2];
        for (side, rules) in by_rule.iter().enumerate() {
            for stance in [false, true] {
                for trailing in [false, true] {
                    let st = &mut states[side][stance as usize][trailing as usize];
                    st.start = terms.len() as u32;
                    for (rule, compiled) in sp.rules.iter().zip(rules) {
                        if rule.stance != stance {
                            continue;
                        }
                        let mut leading = true;
                        for (term, when, ids) in compiled {
                            let active = match when {
                                When::Always => true,
                                When::Trailing => trailing,
                                When::NotTrailing => !trailing,
                            };
                            if !active {
                                continue;
                            }
                            // a leading constant starts the sum (the same value the loop would add first)
                            match term.law {
                                Law::Constant { value } if leading => st.u0[rule.muscle] += term.scale * term.vals[value.0 as usize],
                                _ => {
                                    leading = false;
                                    terms.push(*term);
                                    term_lines.push(*ids);
                                }
                            }
                        }
                    }
                    st.end = terms.len() as u32;
                }
            }
        }
        let depth = lines.iter().map(|l| l.steps).max().unwrap_or(0) + 1;
        let mut delays: Vec<usize> = lines.iter().map(|l| l.steps).collect();
        delays.sort_unstable();
        delays.dedup();
        for (i, l) in lines.iter_mut().enumerate() {
            l.always = i == stance_line[0] || i == stance_line[1];
        }
        // each term gets its lines' final fields
        for (t, ids) in terms.iter_mut().zip(&term_lines) {
            for (tl, &i) in t.lines.iter_mut().zip(ids) {
                let l = &lines[i];
                *tl = TermLine { offset: ((depth - l.steps) * sensor::N + l.sensor) as u32, steps: l.steps as u32, always: l.always };
            }
        }
        // in steps of the walk: never more than the stance line's delay, whose ring rows hold the
        // samples after the one it reads
        let stance_debounce = ((sp.gait.stance_debounce / dt).round() as usize).min(lines[stance_line[0]].steps);
        Compiled { lines, depth, delays, states, terms, stance_line, stance_debounce, takeoff_line, s_min: sp.s_min, s_max: sp.s_max }
    }
}

impl ControllerData {
    /// Whether this memory serves `p`: a ring as deep as its longest delay, and its delays (the
    /// rows hold every sensor, so which lines read them does not matter). New gains (the Model's controller compiled again after a parameter changed: a live
    /// slider in the viewer) keep the lines, so a walk goes on with its memory and gait state.
    pub fn fits(&self, p: &Compiled) -> bool {
        self.depth == p.depth && self.n_delays == p.delays.len()
    }

    /// Start: fill the stance-flag lines with the initial contact state (the flag has a defined
    /// history); every other line stays empty until it has seen its delay (the term is then 0).
    pub fn reset(&mut self, p: &Compiled, sensors: &[f64; sensor::N]) {
        assert!(self.fits(p), "the controller memory was made for another step or other delays");
        // every row holds the start state; only the stance lines may read it before their delay
        for row in self.ring.chunks_exact_mut(sensor::N) {
            row.copy_from_slice(sensors);
        }
        self.n_pushed = 0;
        self.head = p.depth - 1;
        for side in 0..2 {
            let v = sensors[side * sensor::PER_LEG + sensor::CONTACT];
            self.gait[side] = LegGait { stance: v > 0.5, ..LegGait::default() };
        }
    }

    #[inline]
    fn read(&self, p: &Compiled, line: usize) -> Option<f64> {
        let l = &p.lines[line];
        if (self.n_pushed as usize) <= l.steps && line != p.stance_line[0] && line != p.stance_line[1] {
            return None;
        }
        Some(self.sample(l.steps, l.sensor))
    }

    /// A leg's stance flag: its contact as the stance line reads it, delayed. A change reaches
    /// the flag only if the contact keeps it `stance_debounce` steps on; those samples are
    /// newer than the one read, so the delay line already holds them and a change that lasts is
    /// dated where it began, as without the debounce. A heel that bounces off the ground for a
    /// few milliseconds after it lands then does not end the stance it began.
    #[inline]
    fn stance_flag(&self, p: &Compiled, side: usize) -> bool {
        let line = p.stance_line[side];
        let on = self.read(p, line).unwrap_or(0.0) > 0.5;
        let was = self.gait[side].stance;
        if on == was || p.stance_debounce == 0 {
            return on;
        }
        // lasted as events.rs counts it: a sample at least the debounce after the first
        let l = &p.lines[line];
        for j in 1..=p.stance_debounce {
            if (self.sample(l.steps - j, l.sensor) > 0.5) != on {
                return was;
            }
        }
        on
    }

    /// The sensor row pushed last.
    #[inline]
    pub fn newest(&self) -> &[f64; sensor::N] {
        let at = self.head * sensor::N;
        self.ring[at..at + sensor::N].try_into().expect("a ring row holds sensor::N samples")
    }

    /// Delayed value of a line: the sensor value pushed exactly `steps` pushes ago (read after
    /// a step's `evaluate`, which writes the newest row's second copy).
    pub fn delayed(&self, p: &Compiled, sensor: usize, delay_steps: usize) -> Option<f64> {
        p.lines.iter().position(|l| l.sensor == sensor && l.steps == delay_steps).and_then(|i| self.read(p, i))
    }

    /// Push this step's sensors, update the gait state, and write the stimulations [side][muscle].
    pub fn step(&mut self, p: &Compiled, sensors: &[f64; sensor::N], stim: &mut [[f64; 7]; 2]) {
        *self.push_row() = *sensors;
        self.evaluate(p, stim);
    }

    /// Start a step: the ring row that this step's sensors are written into (in place, so the
    /// step copies no sensor vector). [`ControllerData::evaluate`] must follow.
    #[inline]
    pub fn push_row(&mut self) -> &mut [f64; sensor::N] {
        self.head = if self.head + 1 == self.depth { 0 } else { self.head + 1 };
        self.n_pushed += 1;
        let at = self.head * sensor::N;
        (&mut self.ring[at..at + sensor::N]).try_into().expect("a ring row holds sensor::N samples")
    }

    /// Finish a step begun by [`ControllerData::push_row`]: gait state and stimulations.
    pub fn evaluate(&mut self, p: &Compiled, stim: &mut [[f64; 7]; 2]) {
        // a walk stepped on another controller's model would read the wrong lines
        assert!(self.fits(p), "the controller memory was made for another step or other delays");
        let n = self.n_pushed as usize;
        // the newest row's second copy, which the reads of short delays find
        let at = self.head * sensor::N;
        self.ring.copy_within(at..at + sensor::N, at + self.depth * sensor::N);
        // once the ring is full (after the longest delay) every line has a value
        let warm = n >= p.depth;

        // phase logic (C.4)
        let theta_to = self.read(p, p.takeoff_line);
        for side in 0..2 {
            let on = self.stance_flag(p, side);
            let g = &mut self.gait[side];
            if on && !g.stance {
                g.stance_steps = 0;
            }
            if !on && g.stance {
                if let Some(th) = theta_to {
                    g.theta_takeoff = th;
                    g.has_takeoff = true;
                }
            }
            if on {
                g.stance_steps += 1;
            }
            g.stance = on;
        }
        let both = self.gait[0].stance && self.gait[1].stance;
        let (a, b) = (self.gait[0].stance_steps, self.gait[1].stance_steps);
        self.gait[0].trailing = both && a > b;
        self.gait[1].trailing = both && b > a;

        if warm {
            self.reflexes::<true>(p, stim);
        } else {
            self.reflexes::<false>(p, stim);
        }
    }

    // reflex laws (C.3); WARM: every line has a value, so no read needs the empty-line test
    #[inline]
    fn reflexes<const WARM: bool>(&self, p: &Compiled, stim: &mut [[f64; 7]; 2]) {
        for side in 0..2 {
            let g = self.gait[side];
            let st = &p.states[side][g.stance as usize][g.trailing as usize];
            let mut u = st.u0;
            for t in &p.terms[st.start as usize..st.end as usize] {
                u[usize::from(t.muscle) & (MUSCLE_SLOTS - 1)] += t.scale * self.eval::<WARM>(t, &g);
            }
            for m in 0..7 {
                stim[side][m] = u[m].clamp(p.s_min, p.s_max);
            }
        }
    }

    // one arm per law: the equations of docs/controller.md
    #[inline]
    fn eval<const WARM: bool>(&self, t: &Term, g: &LegGait) -> f64 {
        // a term reads its lines straight from the ring: only the lines this state's terms use
        let base = self.head * sensor::N;
        let get = |s: Sig| -> Option<f64> {
            let l = &t.lines[s.0 as usize & (MAX_SIGNALS - 1)];
            if !WARM && self.n_pushed <= l.steps as u64 && !l.always {
                None
            } else {
                Some(self.ring[base + l.offset as usize])
            }
        };
        let v = |x: Val| t.vals[x.0 as usize & (MAX_NUMS - 1)];
        match t.law {
            Law::Constant { value } => v(value),
            Law::Force { force, gain, knee_gate } => {
                let f = match get(force) {
                    Some(f) => f,
                    None => return 0.0,
                };
                if let Some(g) = knee_gate {
                    match (get(g.phi), get(g.phi_dot)) {
                        (Some(p), Some(pd)) => {
                            let open = if g.while_extending { p > v(g.off) && pd > 0.0 } else { !(p < v(g.off) && pd < 0.0) };
                            if !open {
                                return 0.0;
                            }
                        }
                        _ => return 0.0,
                    }
                }
                v(gain) * f
            }
            Law::Length { length, gain, offset, positive } => match get(length) {
                Some(l) => {
                    let d = l - v(offset);
                    v(gain) * if positive { at_least(d, 0.0) } else { d }
                }
                None => 0.0,
            },
            Law::KneeOverextension { phi, phi_dot, gain, offset } => match (get(phi), get(phi_dot)) {
                (Some(p), Some(pd)) if p > v(offset) && pd > 0.0 => v(gain) * (p - v(offset)),
                _ => 0.0,
            },
            Law::ContraLoad { load, gain } => get(load).map_or(0.0, |l| v(gain) * l),
            Law::TrunkPd { theta, theta_dot, load, kp, kp_share, kd, theta_ref, load_gain, positive } => match (get(theta), get(theta_dot), get(load)) {
                (Some(th), Some(td), Some(l)) => {
                    let u = (v(kp) * v(kp_share)) * (th - v(theta_ref)) + v(kd) * td;
                    let part = if positive { at_least(u, 0.0) } else { at_least(-u, 0.0) };
                    part * v(load_gain) * l
                }
                _ => 0.0,
            },
            Law::TakeoffLean { gain, theta_ref } => {
                if g.has_takeoff {
                    v(gain) * (g.theta_takeoff - v(theta_ref))
                } else {
                    0.0
                }
            }
        }
    }
}
