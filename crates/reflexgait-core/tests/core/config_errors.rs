//! Rejected inputs: every ConfigError names the file, the key path and, for range errors, the
//! allowed range in brackets.

use reflexgait_core::controller::Controller;
use reflexgait_core::model::{Model, ModelSource};
use reflexgait_core::ConfigError;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

const MODEL_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/gh2010");
const CTRL_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../controllers");

/// A scratch directory under the system temp dir, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Scratch {
        static N: AtomicUsize = AtomicUsize::new(0);
        let n = N.fetch_add(1, Ordering::SeqCst);
        let dir = std::env::temp_dir().join(format!("reflexgait-config-test-{}-{}-{}", std::process::id(), tag, n));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
    /// A copy of models/gh2010.
    fn model(tag: &str) -> Scratch {
        let s = Scratch::new(tag);
        for e in std::fs::read_dir(MODEL_DIR).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                std::fs::copy(&p, s.0.join(p.file_name().unwrap())).unwrap();
            }
        }
        s
    }
    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
    /// Replace exactly one occurrence of `from` in file `name`.
    fn edit(&self, name: &str, from: &str, to: &str) {
        let p = self.path(name);
        let t = std::fs::read_to_string(&p).unwrap();
        assert_eq!(t.matches(from).count(), 1, "{:?} must occur once in {}", from, name);
        std::fs::write(&p, t.replacen(from, to, 1)).unwrap();
    }
    fn write(&self, name: &str, text: &str) -> String {
        let p = self.path(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    }
    fn dir(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn load_dir(dir: &Path) -> Result<Model, ConfigError> {
    reflexgait_core::load(Some(dir.to_str().unwrap()), "gh2010", Some("paper"), &[])
}

/// Assert the error names `file` (a suffix of its file field), `key` and every `needles` item,
/// in both the fields and the Display string.
fn check(e: &ConfigError, file: &str, key: &str, needles: &[&str]) {
    let s = e.to_string();
    assert!(e.file.ends_with(file), "file {:?} should end with {:?} ({})", e.file, file, s);
    assert_eq!(e.key, key, "key in {}", s);
    assert!(s.contains(file), "{:?} lacks the file {:?}", s, file);
    assert!(s.contains(key), "{:?} lacks the key {:?}", s, key);
    for n in needles {
        assert!(s.contains(n), "{:?} lacks {:?}", s, n);
    }
}

fn model_err(tag: &str, file: &str, from: &str, to: &str) -> ConfigError {
    let s = Scratch::model(tag);
    s.edit(file, from, to);
    load_dir(s.dir()).expect_err("must be rejected")
}

#[test]
fn unmodified_copy_loads() {
    let s = Scratch::model("ok");
    let m = load_dir(s.dir()).expect("copy of the shipped model loads");
    let b = reflexgait_core::load(None, "gh2010", Some("paper"), &[]).unwrap();
    assert_eq!(m.total_mass(), b.total_mass());
    assert_eq!(m.contact.stiffness_y, b.contact.stiffness_y);
}

// ------------------------------------------------------------------ model files

#[test]
fn unknown_key() {
    let e = model_err("unknown", "segments.toml", "mass = 8.5 ", "mass = 8.5\nmas = 8.5 ");
    // the message lists the keys the table takes, so a misspelling shows its fix
    check(&e, "segments.toml", "thigh.mas", &["unknown key; the keys here are ", "mass"]);
    let e = model_err("unknown-top", "contact.toml", "mu_slide = 0.8", "mu_slide = 0.8\nmu_slid = 0.8");
    check(&e, "contact.toml", "mu_slid", &["unknown key", "mu_slide"]);
}

#[test]
fn missing_key() {
    let e = model_err("missing", "segments.toml", "mass = 8.5 ", "# mass = 8.5 ");
    check(&e, "segments.toml", "thigh.mass", &["missing required key"]);
    let e = model_err("missing-lever", "muscles.toml", "rho = 0.5, increases_angle = true },\n]\n\n[ta]", "rho = 0.5 },\n]\n\n[ta]");
    check(&e, "muscles.toml", "sol.joints[0].increases_angle", &["missing"]);
}

#[test]
fn wrong_type() {
    let e = model_err("type", "segments.toml", "mass = 8.5 ", "mass = \"heavy\" ");
    check(&e, "segments.toml", "thigh.mass", &["must be a number", "(0, 1000]", "a string"]);
    let e = model_err("type-table", "initial_state.toml", "stance_side = \"l\"", "stance_side = 0");
    check(&e, "initial_state.toml", "stance_side", &["must be a string"]);
}

#[test]
fn negative_mass() {
    let e = model_err("negative", "segments.toml", "mass = 8.5 ", "mass = -8.5 ");
    check(&e, "segments.toml", "thigh.mass", &["(0, 1000]", "-8.5"]);
}

#[test]
fn out_of_range_values() {
    let e = model_err("range-mu", "contact.toml", "mu_slide = 0.8", "mu_slide = 11.0");
    check(&e, "contact.toml", "mu_slide", &["[0, 10]", "11"]);
    let e = model_err("range-angle", "initial_state.toml", "knee_deg = 175.0         # [GC06] A.5\nhip_deg = 140.0", "knee_deg = 200.0\nhip_deg = 140.0");
    check(&e, "initial_state.toml", "right.knee_deg", &["[30, 190]", "200"]);
    let e = model_err("range-dt", "simulation.toml", "dt = 0.000125", "dt = 0.02");
    check(&e, "simulation.toml", "dt", &["[1e-6, 0.01]", "0.02"]);
    let e = model_err("range-fv", "muscles.toml", "f_v_max = 1.5 ", "f_v_max = 1.6 ");
    check(&e, "muscles.toml", "shared.f_v_max", &["[1, n = 1.5]"]);
    let e = model_err("limits-order", "joints.toml", "upper_deg = 130.0", "upper_deg = 60.0");
    check(&e, "joints.toml", "ankle.upper_deg", &["greater than lower_deg"]);
}

#[test]
fn non_finite_values() {
    let e = model_err("nan", "segments.toml", "mass = 8.5 ", "mass = nan ");
    check(&e, "segments.toml", "thigh.mass", &["finite", "(0, 1000]", "NaN"]);
    let e = model_err("inf", "contact.toml", "stiffness_y = 78480.0", "stiffness_y = inf");
    check(&e, "contact.toml", "stiffness_y", &["finite", "(0, 100000000]", "inf"]);
    let e = model_err("ninf", "muscles.toml", "f_max = 4000.0", "f_max = -inf");
    check(&e, "muscles.toml", "sol.f_max", &["finite", "(0, 100000]"]);
}

#[test]
fn format_version() {
    for f in ["segments.toml", "joints.toml", "contact.toml", "muscles.toml", "initial_state.toml", "simulation.toml"] {
        let e = model_err("format", f, "format = 1", "format = 2");
        check(&e, f, "format", &["must be 1", "2"]);
    }
}

#[test]
fn bad_choice_and_syntax() {
    let e = model_err("choice", "muscles.toml", "{ joint = \"ankle\", lever = \"variable\", r0 = 0.05, phi_max_deg = 110.0, phi_ref_deg = 80.0, rho = 0.5", "{ joint = \"toe\", lever = \"variable\", r0 = 0.05, phi_max_deg = 110.0, phi_ref_deg = 80.0, rho = 0.5");
    check(&e, "muscles.toml", "sol.joints[0].joint", &["ankle, knee, hip", "\"toe\""]);
    let s = Scratch::model("syntax");
    s.edit("contact.toml", "mu_slide = 0.8", "mu_slide = = 0.8");
    let e = load_dir(s.dir()).unwrap_err();
    assert!(e.file.ends_with("contact.toml") && e.msg.contains("invalid TOML"), "{}", e);
}

#[test]
fn missing_file() {
    let s = Scratch::model("nofile");
    std::fs::remove_file(s.path("joints.toml")).unwrap();
    let e = load_dir(s.dir()).unwrap_err();
    assert!(e.file.ends_with("joints.toml") && e.msg.contains("cannot read"), "{}", e);
}

// ------------------------------------------------------------------ controller files

fn ctrl_text() -> String {
    std::fs::read_to_string(format!("{}/gh2010.toml", CTRL_DIR)).unwrap()
}

fn ctrl_err(tag: &str, edit: impl Fn(String) -> String) -> (String, ConfigError) {
    let s = Scratch::new(tag);
    let text = edit(ctrl_text());
    let path = s.write("ctrl.toml", &text);
    let e = Controller::load(&path).expect_err("must be rejected");
    (path, e)
}

fn replace_once(t: String, from: &str, to: &str) -> String {
    assert_eq!(t.matches(from).count(), 1, "{:?} must occur once", from);
    t.replacen(from, to, 1)
}

#[test]
fn controller_copy_loads() {
    let s = Scratch::new("ctrl-ok");
    let path = s.write("ctrl.toml", &ctrl_text());
    let c = Controller::load(&path).unwrap();
    assert_eq!(c.spec.rules.len(), 14);
}

#[test]
fn controller_unknown_parameter_reference() {
    let (path, e) = ctrl_err("ctrl-param", |t| replace_once(t, "gain = \"G_SOL\"", "gain = \"G_SOLX\""));
    check(&e, &path, "rule[0].terms[1].gain", &["unknown parameter", "G_SOLX"]);
}

#[test]
fn controller_missing_rule() {
    let block = "[[rule]]\nmuscle = \"gas\"\nphase = \"swing\"\nterms = [{ kind = \"constant\", value = \"S0\" }]\n";
    let (path, e) = ctrl_err("ctrl-missing", |t| replace_once(t, block, ""));
    check(&e, &path, "rule", &["no rule for gas in swing"]);
}

#[test]
fn controller_duplicate_rule() {
    let block = "[[rule]]\nmuscle = \"gas\"\nphase = \"swing\"\nterms = [{ kind = \"constant\", value = \"S0\" }]\n";
    let (path, e) = ctrl_err("ctrl-dup", |t| format!("{}\n{}", t, block));
    check(&e, &path, "rule[14].muscle", &["a second rule for gas in swing"]);
}

#[test]
fn controller_unknown_term_kind() {
    let (path, e) = ctrl_err("ctrl-kind", |t| replace_once(t, "{ kind = \"force\", source = \"sol\", gain = \"G_SOL\"", "{ kind = \"forse\", source = \"sol\", gain = \"G_SOL\""));
    check(&e, &path, "rule[0].terms[1].kind", &["must be one of", "constant", "takeoff_lean", "\"forse\""]);
}

#[test]
fn controller_other_rejections() {
    // unknown key in a term
    let (path, e) = ctrl_err("ctrl-term-key", |t| replace_once(t, "gain = \"G_SOL\", delay = \"t_l\"", "gain = \"G_SOL\", delay = \"t_l\", gian = 1.0"));
    check(&e, &path, "rule[0].terms[1].gian", &["unknown key"]);
    // unknown delay name
    let (path, e) = ctrl_err("ctrl-delay-name", |t| replace_once(t, "gain = \"G_SOL\", delay = \"t_l\"", "gain = \"G_SOL\", delay = \"t_x\""));
    check(&e, &path, "rule[0].terms[1].delay", &["unknown delay", "t_x"]);
    // a default outside its own bounds
    let (path, e) = ctrl_err("ctrl-bounds", |t| replace_once(t, "G_SOL    = { value = 1.2,", "G_SOL    = { value = 6.2,"));
    check(&e, &path, "params.G_SOL.value", &["[0, 5]", "6.2"]);
    // a DS gate on a swing rule
    let (path, e) = ctrl_err("ctrl-when", |t| replace_once(t, "terms = [{ kind = \"constant\", value = \"S0\" }]\n\n[[rule]]\nmuscle = \"ta\"", "terms = [{ kind = \"constant\", value = \"S0\", when = \"trailing\" }]\n\n[[rule]]\nmuscle = \"ta\""));
    check(&e, &path, "rule[7].terms[0].when", &["only stance rules"]);
    // format
    let (path, e) = ctrl_err("ctrl-format", |t| replace_once(t, "format = 1", "format = 2"));
    check(&e, &path, "format", &["must be 1"]);
}

#[test]
fn controller_unknown_name() {
    let e = Controller::load("no_such_controller").unwrap_err();
    assert!(e.to_string().contains("no_such_controller") && e.to_string().contains("gh2010"), "{}", e);
}

// ------------------------------------------------------------------ parameter files and overrides

#[test]
fn params_unknown_parameter() {
    let s = Scratch::new("params-unknown");
    let path = s.write("p.toml", "format = 1\ncontroller = \"gh2010\"\n\n[values]\nG_SOL = 1.3\nG_FOO = 1.0\n");
    let mut c = Controller::load("gh2010").unwrap();
    let e = c.apply_params(&path).unwrap_err();
    check(&e, &path, "values.G_FOO", &["unknown parameter"]);
}

#[test]
fn params_value_out_of_bounds() {
    let s = Scratch::new("params-range");
    let path = s.write("p.toml", "format = 1\ncontroller = \"gh2010\"\n\n[values]\nG_SOL = 7.0\n");
    let e = reflexgait_core::load(None, "gh2010", Some(&path), &[]).unwrap_err();
    check(&e, &path, "values.G_SOL", &["[0, 5]", "7"]);
    // and a valid file is applied
    let path = s.write("q.toml", "format = 1\ncontroller = \"gh2010\"\n\n[values]\nG_SOL = 2.5\n");
    let m = reflexgait_core::load(None, "gh2010", Some(&path), &[]).unwrap();
    let i = m.controller.spec.param_index("G_SOL").unwrap();
    assert_eq!(m.controller.values[i], 2.5);
}

#[test]
fn params_for_another_controller() {
    let s = Scratch::new("params-ctrl");
    let path = s.write("p.toml", "format = 1\ncontroller = \"appendix_d\"\n\n[values]\nG_SOL = 1.3\n");
    let e = reflexgait_core::load(None, "gh2010", Some(&path), &[]).unwrap_err();
    check(&e, &path, "controller", &["appendix_d"]);
}

#[test]
fn override_out_of_bounds_and_unknown() {
    let e = reflexgait_core::load(None, "gh2010", Some("paper"), &[("G_SOL".into(), 9.0)]).unwrap_err();
    check(&e, "<overrides>", "G_SOL", &["[0, 5]", "9"]);
    let e = reflexgait_core::load(None, "gh2010", Some("paper"), &[("G_SOL".into(), f64::NAN)]).unwrap_err();
    check(&e, "<overrides>", "G_SOL", &["[0, 5]"]);
    let e = reflexgait_core::load(None, "gh2010", Some("paper"), &[("G_NOPE".into(), 1.0)]).unwrap_err();
    check(&e, "<overrides>", "G_NOPE", &["unknown parameter"]);
}

#[test]
fn a_fixed_parameter_takes_the_values_its_controller_declares() {
    // a stimulation outside [0, 1] was taken silently: fixed parameters had no range
    for (controller, name, bad) in [("gh2010", "S0", -5.0), ("gh2010", "S0", 100.0), ("gh2010", "c_GLU", 1e6), ("appendix_d", "S_MAX", 2.0)] {
        let e = reflexgait_core::load(None, controller, None, &[(name.into(), bad)]).unwrap_err();
        check(&e, "<overrides>", name, &["must be in [0, ", &format!("got {}", bad)]);
    }
    assert!(reflexgait_core::load(None, "gh2010", None, &[("S0".into(), 0.02)]).is_ok());
    // a controller file gives both bounds of a fixed parameter, or neither
    let (path, e) = ctrl_err("ctrl-fixed-min", |t| replace_once(t, "S0       = { value = 0.01,  min = 0.0, max = 1.0,", "S0       = { value = 0.01,  min = 0.0,"));
    check(&e, &path, "params.S0.max", &["missing required key"]);
    let (path, e) = ctrl_err("ctrl-fixed-value", |t| replace_once(t, "S0       = { value = 0.01,  min = 0.0, max = 1.0,", "S0       = { value = 1.5,  min = 0.0, max = 1.0,"));
    check(&e, &path, "params.S0.value", &["[0, 1]", "1.5"]);
}

// ------------------------------------------------------------------ delays and the time step

#[test]
fn delay_not_a_whole_number_of_steps() {
    let s = Scratch::new("delay");
    let path = s.write("ctrl.toml", &replace_once(ctrl_text(), "t_l = 0.020 ", "t_l = 0.0203 "));
    let c = Controller::load(&path).expect("the file itself is valid");
    let e = Model::load(&ModelSource::Builtin, c).unwrap_err();
    check(&e, &path, "rule[0].terms[1].delay", &["0.0203", "whole number of time steps", "0.000125"]);
    // the same through another time step
    let m = reflexgait_core::load(None, "gh2010", Some("paper"), &[]).unwrap();
    let e = m.with_dt(0.0003).unwrap_err();
    check(&e, "<dt>", "dt", &["whole number of time steps", "0.0003", "controllers/gh2010.toml", "gait.stance_delay"]);
    let e = m.with_dt(0.02).unwrap_err();
    check(&e, "<dt>", "dt", &["[1e-6, 0.01]"]);
    // a tiny step is refused before the delay lines are sized (1e-300 once indexed past a
    // buffer, 1e-10 asked for 60 GB)
    for tiny in [1e-300, 5e-324, 1e-10, 9.9e-7] {
        let e = m.with_dt(tiny).unwrap_err();
        check(&e, "<dt>", "dt", &["[1e-6, 0.01]", "e-"]);
    }
    assert!(m.with_dt(0.00025).is_ok());
    // a model time step that does not divide the delays
    let sm = Scratch::model("delay-dt");
    sm.edit("simulation.toml", "dt = 0.000125", "dt = 0.0007");
    let e = load_dir(sm.dir()).unwrap_err();
    check(&e, "controllers/gh2010.toml", "gait.stance_delay", &["whole number of time steps", "0.0007", "simulation.toml"]);
    // only the step the walk takes must divide the delays: a step given, or a set's, rescues it
    let dir = sm.dir().to_str().unwrap();
    let at = reflexgait_core::load_at(Some(dir), "gh2010", Some("paper"), &[], Some(0.000125)).unwrap();
    assert_eq!(at.sim.dt, 0.000125);
    assert_eq!(reflexgait_core::load(Some(dir), "gh2010", Some("opt-1.3"), &[]).unwrap().sim.dt, 0.000125);
    let e = reflexgait_core::load_at(Some(dir), "gh2010", Some("paper"), &[], Some(0.0003)).unwrap_err();
    check(&e, "<dt>", "dt", &["whole number of time steps", "0.0003"]);
}

#[test]
fn initial_state_overrides() {
    let ov = |k: &str, v: f64| reflexgait_core::load(None, "gh2010", Some("paper"), &[(k.to_string(), v)]);
    let m = ov("init.left.knee_deg", 170.0).unwrap();
    assert!((m.init.angles[0][1] - 170f64.to_radians()).abs() < 1e-15);
    let m = ov("init.forward_speed", 1.1).unwrap();
    assert_eq!(m.init.forward_speed, 1.1);
    let e = ov("init.left.knee_deg", 200.0).unwrap_err();
    check(&e, "<overrides>", "init.left.knee_deg", &["[30, 190]", "200"]);
    let e = ov("init.forward_speed", f64::INFINITY).unwrap_err();
    check(&e, "<overrides>", "init.forward_speed", &["finite"]);
    let e = ov("init.middle.knee_deg", 170.0).unwrap_err();
    check(&e, "<overrides>", "init.middle.knee_deg", &["unknown initial-state value"]);
    // in a params file too, however far the value lies: the initial state's own range and names,
    // not a generic bound of the [values] table
    let s = Scratch::new("params-init");
    let file = |name: &str, v: &str| s.write(name, &format!("format = 1\ncontroller = \"gh2010\"\nbase = \"paper\"\n[values]\n{}\n", v));
    let e = reflexgait_core::load(None, "gh2010", Some(&file("fast.toml", "\"init.forward_speed\" = 1e10")), &[]).unwrap_err();
    check(&e, "fast.toml", "values.init.forward_speed", &["[-5, 5] m/s", "1e10"]);
    let e = reflexgait_core::load(None, "gh2010", Some(&file("unknown.toml", "\"init.q_x_hip\" = 1e10")), &[]).unwrap_err();
    check(&e, "unknown.toml", "values.init.q_x_hip", &["unknown initial-state value"]);
    let e = reflexgait_core::load(None, "gh2010", Some(&file("text.toml", "\"init.forward_speed\" = \"a\"")), &[]).unwrap_err();
    check(&e, "text.toml", "values.init.forward_speed", &["must be a number, got a string"]);
    // a text says only that it is not a number: no range of the [values] table's
    assert!(!e.msg.contains('['), "{}", e.msg);
}

#[test]
fn a_parameter_file_brings_the_step_it_was_found_at() {
    let s = Scratch::new("params-dt");
    let text = reflexgait_core::builtin::get("controllers/params/gh2010/paper.toml").unwrap();
    let with_dt = text.replacen("format = 1", "format = 1\ndt = 0.00025", 1);
    let path = s.write("p.toml", &with_dt);
    let m = reflexgait_core::load(None, "gh2010", Some(&path), &[]).unwrap();
    assert_eq!(m.sim.dt, 0.00025);
    let bad = s.write("bad.toml", &text.replacen("format = 1", "format = 1\ndt = 1e-9", 1));
    let e = reflexgait_core::load(None, "gh2010", Some(&bad), &[]).unwrap_err();
    check(&e, "bad.toml", "dt", &["[1e-6, 0.01]", "1e-9"]);
    // a NaN gain is told its own range
    let nan = s.write("nan.toml", &regex_free_replace(text, "G_SOL", "nan"));
    let e = reflexgait_core::load(None, "gh2010", Some(&nan), &[]).unwrap_err();
    check(&e, "nan.toml", "values.G_SOL", &["[0, 5]", "NaN"]);
}

/// `text` with the value of the first `key = ...` line replaced.
fn regex_free_replace(text: &str, key: &str, value: &str) -> String {
    text.lines()
        .map(|l| if l.split('=').next().map(str::trim) == Some(key) { format!("{} = {}", key, value) } else { l.to_string() })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The error of the shipped gh2010 controller with `key`'s value set to `value`, as file `name`.
fn gait_key_err(s: &Scratch, name: &str, key: &str, value: &str) -> ConfigError {
    let text = reflexgait_core::builtin::get("controllers/gh2010.toml").unwrap();
    reflexgait_core::load(None, &s.write(name, &regex_free_replace(text, key, value)), Some("paper"), &[]).unwrap_err()
}

#[test]
fn a_stance_debounce_longer_than_the_stance_delay_is_refused() {
    let s = Scratch::new("debounce");
    let text = reflexgait_core::builtin::get("controllers/gh2010.toml").unwrap();
    check(&gait_key_err(&s, "c.toml", "stance_debounce", "0.02"), "c.toml", "gait.stance_debounce", &["[0, 0.01]", "0.02"]);
    // it counts steps of the walk, so it must be a whole number of them
    check(&gait_key_err(&s, "off.toml", "stance_debounce", "0.0051"), "off.toml", "gait.stance_debounce", &["whole number of time steps", "0.0051"]);
    // an upside-down hysteresis names both loads, whichever was changed
    check(&gait_key_err(&s, "h.toml", "stance_off_load", "0.5"), "h.toml", "gait.stance_on_load", &["must be at least stance_off_load (0.5)"]);
    // without the key every change counts, as in controller files written before it
    let old = s.write("old.toml", &text.lines().filter(|l| !l.starts_with("stance_debounce")).collect::<Vec<_>>().join("\n"));
    let m = reflexgait_core::load(None, &old, Some("paper"), &[]).unwrap();
    assert_eq!(m.controller.spec.gait.stance_debounce, 0.0);
}

#[test]
fn a_parameter_file_starts_from_its_base() {
    use reflexgait_core::Controller;
    let s = Scratch::new("params-base");
    let values = |p: &str| {
        let mut c = Controller::load("gh2010").unwrap();
        c.apply_params(p).unwrap();
        c.values
    };
    let (paper, opt13) = (values("paper"), values("opt-1.3"));
    let i = Controller::load("gh2010").unwrap().spec.param_index("G_SOL").unwrap();
    // without a base, the values left out are the controller file's own (the paper's)
    let bare = values(&s.write("bare.toml", "format = 1\n[values]\nG_SOL = 1.3\n"));
    let mut want = paper.clone();
    want[i] = 1.3;
    assert_eq!(bare, want);
    // a shipped set as base, and a file as base, relative to the file that names it
    let on_set = values(&s.write("on_set.toml", "format = 1\nbase = \"opt-1.3\"\n[values]\nG_SOL = 1.3\n"));
    let mut want = opt13.clone();
    want[i] = 1.3;
    assert_eq!(on_set, want);
    let on_file = values(&s.write("on_file.toml", "format = 1\nbase = \"on_set.toml\"\n[values]\n"));
    assert_eq!(on_file, want);
    // the same walk as the values given as overrides on top of the set
    let m = reflexgait_core::load(None, "gh2010", Some(&s.path("on_set.toml").display().to_string()), &[]).unwrap();
    let o = reflexgait_core::load(None, "gh2010", Some("opt-1.3"), &[("G_SOL".into(), 1.3)]).unwrap();
    let opts = reflexgait_core::RolloutOpts::new(1.0);
    assert_eq!(reflexgait_core::rollout(&m, &opts).summary.distance.to_bits(), reflexgait_core::rollout(&o, &opts).summary.distance.to_bits());
    let e = reflexgait_core::load(None, "gh2010", Some(&s.write("missing.toml", "format = 1\nbase = \"nope.toml\"\n[values]\n")), &[]).unwrap_err();
    check(&e, "missing.toml", "base", &["nope.toml", "opt-1.3", "readable file"]);
    let e = reflexgait_core::load(None, "gh2010", Some(&s.write("cycle.toml", "format = 1\nbase = \"cycle.toml\"\n[values]\n")), &[]).unwrap_err();
    check(&e, "cycle.toml", "base", &["8 deep"]);
}

#[test]
fn a_controller_file_walks_with_its_own_values_unless_it_is_the_shipped_one() {
    let s = Scratch::new("own-values");
    let shipped = reflexgait_core::builtin::get("controllers/gh2010.toml").unwrap();
    let value = |ctrl: &str, params: Option<&str>| {
        let m = reflexgait_core::load(None, ctrl, params, &[]).unwrap();
        m.controller.values[m.controller.spec.param_index("G_VAS").unwrap()]
    };
    let (default, paper) = (value("gh2010", None), value("gh2010", Some("paper")));
    assert_ne!(default, paper);
    // a verbatim copy is the shipped controller: the default set, as by name; so is one saved
    // with a byte-order mark and CRLF line ends
    assert_eq!(value(&s.write("copy.toml", shipped), None), default);
    assert_eq!(value(&s.write("crlf.toml", &format!("\u{feff}{}", shipped.replace('\n', "\r\n"))), None), default);
    // an edited copy that kept the name: its own values, the edit included, not the default set's
    let edited = s.write("edited.toml", &shipped.replacen("# ", "#  ", 1));
    assert_ne!(shipped, std::fs::read_to_string(&edited).unwrap());
    assert_eq!(value(&edited, None), paper);
    assert_eq!(value(&edited, Some("opt-1.3")), default);
    // which the note says for the edited copy only (a renamed file has no default set to miss)
    let note = |f: &str| reflexgait_core::Controller::load(f).unwrap().own_values_note();
    assert!(note(&edited).is_some_and(|n| n.contains("edited.toml: a controller named gh2010 that is not the shipped one") && n.contains("params=\"opt-1.3\"")));
    assert_eq!((note("gh2010"), note(&s.path("copy.toml").display().to_string())), (None, None));
    assert_eq!(note(&s.write("mine.toml", &shipped.replacen("name = \"gh2010\"", "name = \"mine\"", 1))), None);
}

#[test]
fn a_partial_set_is_noted_only_where_it_walks_and_where_no_set_meant_it() {
    use reflexgait_core::Controller;
    let s = Scratch::new("partial-note");
    let note = |ctrl: &str, name: &str, text: &str| Controller::load(ctrl).unwrap().partial_set_note(&s.write(name, text), text);
    let part = "format = 1\n[values]\nG_SOL = 1.3\n";
    let n = note("gh2010", "part.toml", part).unwrap();
    assert!(n.contains("[values] sets 1 of the 22 free values") && n.contains("(the paper's)") && n.ends_with("add base = \"opt-1.3\" to start from the default set"), "{}", n);
    // none with a base, for a complete set, or for a file the walk refuses (its step, its init)
    assert_eq!(note("gh2010", "based.toml", "format = 1\nbase = \"opt-1.3\"\n[values]\nG_SOL = 1.3\n"), None);
    assert_eq!(note("gh2010", "full.toml", reflexgait_core::builtin::get("controllers/params/gh2010/opt-1.3.toml").unwrap()), None);
    assert_eq!(note("gh2010", "dt.toml", "format = 1\ndt = 0.0003\n[values]\nG_SOL = 1.3\n"), None);
    assert_eq!(note("gh2010", "init.toml", "format = 1\n[values]\nG_SOL = 1.3\n\"init.bogus\" = 1.0\n"), None);
    // a shipped set built on the paper's values on purpose, with the shipped controller only
    let sim = reflexgait_core::builtin::get("controllers/params/gh2010/simulink2006.toml").unwrap();
    assert_eq!(note("gh2010", "sim.toml", sim), None);
    let edited = s.write("edited.toml", &reflexgait_core::builtin::get("controllers/gh2010.toml").unwrap().replacen("# ", "#  ", 1));
    let n = note(&edited, "sim2.toml", sim).unwrap();
    assert!(!n.contains("the paper's") && n.contains("controller file's own"), "{}", n);
}

#[test]
fn a_model_files_value_given_beside_it_is_the_edited_file() {
    // `model.<file>.<key>`: the study of a weaker muscle or a heavier trunk without a copied folder
    let s = Scratch::model("file-override");
    s.edit("muscles.toml", "[ta]\nf_max = 800.0", "[ta]\nf_max = 320.0");
    s.edit("segments.toml", "mass = 53.5 ", "mass = 60.0 ");
    let edited = load_dir(s.dir()).unwrap();
    let given = reflexgait_core::load(None, "gh2010", Some("paper"), &[("model.muscles.ta.f_max".into(), 320.0), ("model.segments.hat.mass".into(), 60.0)]).unwrap();
    let opts = reflexgait_core::RolloutOpts { duration: 2.0, ..Default::default() };
    let (a, b) = (reflexgait_core::rollout(&edited, &opts).summary, reflexgait_core::rollout(&given, &opts).summary);
    // bitwise (the Debug form, whose NaN equals NaN: no energy was integrated)
    assert_eq!(format!("{:?}", a), format!("{:?}", b));
    assert!(a.walked && a.distance > 0.5, "{:?}", a);
    // checked by the file's own ranges, and named as the override
    let e = reflexgait_core::load(None, "gh2010", None, &[("model.segments.hat.mass".into(), -1.0)]).unwrap_err();
    check(&e, "<overrides>", "model.segments.hat.mass", &["(0, 1000]", "-1"]);
    let e = reflexgait_core::load(None, "gh2010", None, &[("model.muscles.ta.fmax".into(), 1.0)]).unwrap_err();
    check(&e, "<overrides>", "model.muscles.ta.fmax", &["muscles.toml has no number at ta.fmax"]);
    let e = reflexgait_core::load(None, "gh2010", None, &[("model.body.hat.mass".into(), 1.0)]).unwrap_err();
    check(&e, "<overrides>", "model.body.hat.mass", &["unknown model file \"body\"", "segments"]);
    // a rule across keys that an override broke names the override, and the file's rule
    let e = reflexgait_core::load(None, "gh2010", None, &[("model.joints.ankle.lower_deg".into(), 140.0)]).unwrap_err();
    check(&e, "<overrides>", "model.joints.ankle.lower_deg", &["with this value, models/gh2010/joints.toml: ankle.upper_deg: must be greater than"]);
    // the step and the initial state have names that win over a set's own; these would lose
    let e = reflexgait_core::load(None, "gh2010", None, &[("model.simulation.dt".into(), 1e-4)]).unwrap_err();
    check(&e, "<overrides>", "model.simulation.dt", &["the step is given as dt"]);
    let e = reflexgait_core::load(None, "gh2010", None, &[("model.initial_state.left.knee_deg".into(), 170.0)]).unwrap_err();
    check(&e, "<overrides>", "model.initial_state.left.knee_deg", &["init.left.knee_deg"]);
    // a whole number stays one where the file has an integer
    let m = reflexgait_core::load(None, "gh2010", None, &[("model.simulation.fiber_substeps".into(), 2.0)]).unwrap();
    assert_eq!(m.file_overrides[0].value, 2.0);
    // a candidate's values are the controller's: a model value there is refused, not ignored
    let mut m = reflexgait_core::load(None, "gh2010", None, &[]).unwrap();
    let e = m.set_value("<candidate>", "model.segments.hat.mass", 60.0).unwrap_err();
    check(&e, "<candidate>", "model.segments.hat.mass", &["read with the model"]);
}
