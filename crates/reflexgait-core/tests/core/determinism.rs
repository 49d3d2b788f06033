//! Rollouts are bitwise reproducible: the same model gives the same bits, whatever the thread count.

use reflexgait_core::batch;
use reflexgait_core::sim::Summary;
use reflexgait_core::{load, rollout, step, Data, Model, RolloutOpts};

fn opts(duration: f64, energy: bool) -> RolloutOpts {
    RolloutOpts { duration, energy, ..Default::default() }
}

/// Field-by-field equality, f64 fields by their bits (so NaN fields compare equal to themselves),
/// plus the Debug forms (which print every f64 so that it round-trips), catching fields added later.
fn assert_same(a: &Summary, b: &Summary, what: &str) {
    let f = |s: &Summary| {
        [
            s.sim_time, s.distance, s.mean_speed, s.step_length, s.cadence, s.stance_fraction, s.stride_time,
            s.metabolic_energy, s.cost_of_transport, s.limit_torque, s.grf_excess, s.trunk_excursion, s.trunk_mean,
        ]
        .map(f64::to_bits)
    };
    assert_eq!(f(a), f(b), "{}: f64 fields differ\n{:?}\n{:?}", what, a, b);
    assert_eq!((a.walked, &a.fall_reason, a.steps, a.n_steps), (b.walked, &b.fall_reason, b.steps, b.n_steps), "{}", what);
    assert_eq!(format!("{:?}", a), format!("{:?}", b), "{}", what);
    let nan_free = f(a).iter().all(|x| !f64::from_bits(*x).is_nan());
    if nan_free {
        assert!(a == b, "{}", what);
    }
}

fn bits<const N: usize>(x: &[f64; N]) -> [u64; N] {
    x.map(f64::to_bits)
}

fn assert_same_data(a: &Data, b: &Data) {
    assert_eq!(bits(&a.q), bits(&b.q), "q");
    assert_eq!(bits(&a.v), bits(&b.v), "v");
    for side in 0..2 {
        assert_eq!(bits(&a.act[side]), bits(&b.act[side]), "activation");
        assert_eq!(bits(&a.l_ce[side]), bits(&b.l_ce[side]), "fiber length");
        assert_eq!(bits(&a.stim[side]), bits(&b.stim[side]), "stimulation");
        for p in 0..2 {
            assert_eq!(a.contact[side][p].sliding, b.contact[side][p].sliding);
            assert_eq!(a.contact[side][p].x0.to_bits(), b.contact[side][p].x0.to_bits());
        }
        assert_eq!(a.ctrl.gait[side], b.ctrl.gait[side]);
    }
    assert_eq!(a.n_steps, b.n_steps);
    assert_eq!(a.time.to_bits(), b.time.to_bits());
    assert_eq!(a.events.len(), b.events.len());
    for (x, y) in a.events.iter().zip(&b.events) {
        assert_eq!((x.side, x.touchdown, x.t.to_bits(), x.x_ankle.to_bits()), (y.side, y.touchdown, y.t.to_bits(), y.x_ankle.to_bits()));
    }
}

fn default_model() -> Model {
    load(None, "gh2010", None, &[]).unwrap()
}

#[test]
fn same_model_same_bits() {
    let m = default_model();
    for energy in [false, true] {
        let o = opts(5.0, energy);
        let a = rollout(&m, &o);
        let b = rollout(&m, &o);
        assert_same(&a.summary, &b.summary, "two rollouts");
        assert_same_data(&a.data, &b.data);
        assert!(a.summary.walked && a.summary.steps > 4, "{:?}", a.summary);
        // a clone of the model is the same model
        let c = rollout(&m.clone(), &o);
        assert_same(&a.summary, &c.summary, "cloned model");
        assert_same_data(&a.data, &c.data);
    }
}

#[test]
fn energy_bookkeeping_does_not_change_the_motion() {
    let m = default_model();
    let a = rollout(&m, &opts(3.0, false));
    let b = rollout(&m, &opts(3.0, true));
    assert_same_data(&a.data, &b.data);
    assert!(a.summary.metabolic_energy.is_nan() && b.summary.metabolic_energy > 0.0);
    assert_eq!(a.summary.distance.to_bits(), b.summary.distance.to_bits());
}

#[test]
fn recording_does_not_change_the_motion() {
    let m = default_model();
    let a = rollout(&m, &opts(2.0, false));
    let b = rollout(&m, &RolloutOpts { record: true, ..opts(2.0, false) });
    assert_same(&a.summary, &b.summary, "recorded");
    assert_same_data(&a.data, &b.data);
    let t = b.trajectory.unwrap();
    let iq = t.names.iter().position(|n| n == "q_x_hip").unwrap();
    assert_eq!(t.columns[iq].last().unwrap().to_bits(), b.data.q[0].to_bits());
}

#[test]
fn a_cloned_state_continues_identically() {
    // a copy of Data taken mid-run (a checkpoint) steps exactly like the original
    let m = default_model();
    let mut d = Data::new(&m);
    d.reserve_events(2.0);
    for _ in 0..2000 {
        step(&m, &mut d);
    }
    let mut e = d.clone();
    e.reserve_events(2.0);
    for _ in 0..2000 {
        step(&m, &mut d);
        step(&m, &mut e);
    }
    assert_same_data(&d, &e);
    // and a step-by-step run is the rollout
    let r = rollout(&m, &opts(4000.0 * m.sim.dt, false));
    assert_same_data(&d, &r.data);
}

fn gsol_models() -> Vec<Model> {
    [2.0, 2.1, 2.2, 2.3].iter().map(|g| load(None, "gh2010", Some("paper"), &[("G_SOL".to_string(), *g)]).unwrap()).collect()
}

#[test]
fn batch_is_independent_of_thread_count() {
    let models = gsol_models();
    let o = opts(4.0, true);
    let one = batch::rollout_batch(&models, &o, Some(1));
    assert_eq!(one.len(), 4);
    // fewer threads than rows, as many, more, an odd count, and the global pool
    for threads in [Some(2), Some(3), Some(4), Some(7), None] {
        let other = batch::rollout_batch(&models, &o, threads);
        for i in 0..4 {
            assert_same(&one[i], &other[i], &format!("model {} threads 1 vs {:?}", i, threads));
        }
    }
    for i in 0..4 {
        // and each equals the plain rollout of that model
        let s = rollout(&models[i], &o).summary;
        assert_same(&one[i], &s, &format!("model {} batch vs rollout", i));
    }
    // the models really differ
    for i in 1..4 {
        assert_ne!(one[0].distance.to_bits(), one[i].distance.to_bits(), "G_SOL override had no effect");
    }
}

#[test]
fn evaluate_matches_rollout_batch() {
    let base = load(None, "gh2010", Some("paper"), &[]).unwrap();
    let names = vec!["G_SOL".to_string()];
    let rows: Vec<Vec<f64>> = [2.0, 2.1, 2.2, 2.3].iter().map(|g| vec![*g]).collect();
    let o = opts(2.0, false);
    let ev = batch::evaluate(&base, &names, &rows, &o, Some(2)).unwrap();
    let rb = batch::rollout_batch(&gsol_models(), &o, Some(1));
    for i in 0..4 {
        assert_same(&ev[i], &rb[i], &format!("candidate {}", i));
    }
    // a candidate out of bounds is rejected, naming the candidate and the parameter
    let e = batch::evaluate(&base, &names, &[vec![9.0]], &o, Some(1)).unwrap_err();
    assert!(e.to_string().contains("G_SOL") && e.to_string().contains("[0, 5]"), "{}", e);
}

#[test]
fn evaluate_scenarios_gives_each_row_its_list_even_with_no_scenarios() {
    let base = load(None, "gh2010", Some("paper"), &[]).unwrap();
    let names = vec!["G_SOL".to_string()];
    let rows = vec![vec![2.0], vec![2.1]];
    let o = opts(0.5, false);
    let none = batch::evaluate_scenarios(&base, &names, &rows, &[], &o, Some(1)).unwrap();
    assert_eq!(none.len(), 2);
    assert!(none.iter().all(Vec::is_empty));
    // the rows are still checked
    let e = batch::evaluate_scenarios(&base, &names, &[vec![9.0]], &[], &o, Some(1)).unwrap_err();
    assert!(e.to_string().contains("G_SOL"), "{}", e);
    let flat = reflexgait_core::scenario::Scenario::from_text("flat.toml", "format = 1\nname = \"flat\"\n").unwrap();
    let one = batch::evaluate_scenarios(&base, &names, &rows, &[flat.clone(), flat], &o, Some(2)).unwrap();
    assert_eq!(one.iter().map(Vec::len).collect::<Vec<_>>(), vec![2, 2]);
}

/// A walk whose Model gets new gains (the viewer's live sliders) walks as one built with them:
/// the controller memory holds no compiled terms, so a change at the start changes nothing but
/// the gains, and one mid-walk keeps the memory (the walk before the change is the old walk's,
/// the walk after differs).
#[test]
fn retune_is_a_rebuild_with_the_new_gains() {
    use reflexgait_core::sim::{advance, summarize, Metrics};
    let m1 = load(None, "gh2010", None, &[]).unwrap();
    let mut m2 = m1.clone();
    m2.set_value("<test>", "G_SOL", 0.8).unwrap();
    let walk = |m: &Model, d: &mut Data, mt: &mut Metrics, until: f64| {
        while d.time < until - 0.5 * m.sim.dt && d.status == reflexgait_core::sim::Status::Running {
            advance(m, d, mt, false);
        }
    };
    let (mut d, mut mt) = (Data::new(&m1), Metrics::default());
    assert!(d.ctrl.fits(&m2.compiled), "a gain keeps the delay lines");
    walk(&m2, &mut d, &mut mt, 3.0);
    let native = rollout(&m2, &opts(3.0, false));
    assert_same(&summarize(&m2, &d, 3.0, &mt, false), &native.summary, "retuned at t = 0");
    assert_eq!(bits(&d.q), bits(&native.data.q));

    let (mut d, mut mt) = (Data::new(&m1), Metrics::default());
    walk(&m1, &mut d, &mut mt, 1.0);
    let before = rollout(&m1, &opts(1.0, false));
    assert_eq!(bits(&d.q), bits(&before.data.q), "the walk up to the change is the old one");
    assert!(d.ctrl.fits(&m2.compiled), "a gain keeps the delay lines");
    walk(&m2, &mut d, &mut mt, 3.0);
    let old = rollout(&m1, &opts(3.0, false));
    assert_ne!(bits(&d.q), bits(&old.data.q), "the new gain acts");
}

/// A recorded `metabolic_power` sample that reuses the energy integral's evaluation is the value a
/// fresh evaluation gives (a recording without energy evaluates every sample itself).
#[test]
fn recorded_metabolic_power_is_the_same_with_and_without_the_energy_integral() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let rec = |energy: bool| {
        let o = rollout(&m, &RolloutOpts { duration: 2.0, record: true, energy, ..Default::default() });
        let t = o.trajectory.unwrap();
        let i = t.names.iter().position(|n| n == "metabolic_power").unwrap();
        t.columns[i].iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    };
    let (a, b) = (rec(true), rec(false));
    assert_eq!(a.len(), 2001);
    assert!(a == b, "the reused power differs from a fresh evaluation");
}

/// A streamed recording is the whole recording cut into chunks: the same samples, bit for bit,
/// and the same summary; a sink that fails stops the walk as interrupted.
#[test]
fn a_streamed_recording_is_the_recording_in_chunks() {
    use reflexgait_core::sim::{rollout_streamed, Status};
    let m = load(None, "gh2010", None, &[]).unwrap();
    let opts = RolloutOpts { duration: 2.0, record: true, energy: true, ..Default::default() };
    let whole = rollout(&m, &opts);
    let mut cols: Vec<Vec<u64>> = Vec::new();
    let mut sizes = Vec::new();
    let streamed = rollout_streamed(&m, &opts, 300, &mut |t| {
        if cols.is_empty() {
            cols = vec![Vec::new(); t.columns.len()];
        }
        for (c, src) in cols.iter_mut().zip(&t.columns) {
            c.extend(src.iter().map(|x| x.to_bits()));
        }
        sizes.push(t.len());
        true
    });
    assert!(streamed.trajectory.is_none());
    assert_eq!(format!("{:?}", streamed.summary), format!("{:?}", whole.summary));
    let t = whole.trajectory.unwrap();
    for (a, b) in cols.iter().zip(&t.columns) {
        assert!(a.iter().copied().eq(b.iter().map(|x| x.to_bits())));
    }
    assert_eq!(sizes, vec![300, 300, 300, 300, 300, 300, 201]);
    let failed = rollout_streamed(&m, &opts, 300, &mut |_| false);
    assert_eq!(failed.data.status, Status::Interrupted);
    assert!(failed.data.time < 0.4);
}

/// A walk stepped on a model with another step (so other delay lines) stops at once, rather than
/// reading the wrong sensor rows.
#[test]
#[should_panic(expected = "made for another step or other delays")]
fn a_walk_on_a_model_with_other_delays_is_refused() {
    let m1 = load(None, "gh2010", None, &[]).unwrap();
    let m2 = m1.clone().with_dt(0.0005).unwrap();
    let mut d = Data::new(&m1);
    reflexgait_core::step(&m2, &mut d);
}

/// Native and WebAssembly walks are bitwise the same only if every transcendental comes from one
/// library (`math`, over the `libm` crate): std's methods call the platform's C library
/// natively and a bundled one on wasm32. The core's sources call none of them (a model constant
/// computed with std's `sin_cos` once agreed with libm's only by the luck of the shipped angles).
#[test]
fn the_core_calls_no_std_transcendental() {
    const NAMES: [&str; 26] = [
        "sin", "cos", "tan", "sin_cos", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh", "exp", "exp2", "exp_m1", "ln", "log", "log10", "log2", "ln_1p", "powf", "cbrt", "hypot", "mul_add",
    ];
    // a method call (`x.sin()`, also across a line break: the text is read whole) or a path
    // (`f64::sin(x)`)
    let calls = |code: &str, name: &str| {
        code.contains(&format!(".{}(", name)) || code.contains(&format!("f64::{}(", name)) || code.contains(&format!("f32::{}(", name))
    };
    let mut found = Vec::new();
    let mut dirs = vec![std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                // the code without its comments, its lines joined (a call may be split over two)
                let code: String = std::fs::read_to_string(&path).unwrap().lines().map(|l| l.split("//").next().unwrap().trim()).collect();
                for name in NAMES.iter().filter(|n| calls(&code, n)) {
                    found.push(format!("{}: {}", path.display(), name));
                }
            }
        }
    }
    assert!(found.is_empty(), "std transcendentals in the core (use crate::math): {:?}", found);
}
