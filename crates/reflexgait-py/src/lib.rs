//! Python binding of reflexgait-core: thin conversions only; behaviour lives in the core.

use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyTuple, PyType};
use reflexgait_core as core;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use reflexgait_core::{mechanics, Model, RolloutOpts};

static CONFIG_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// The `ConfigError` type. It derives from both ValueError and TypeError, because a value of the
/// wrong type is bad input as much as a value out of range, and code that catches either builtin
/// keeps working. `create_exception!` takes a single base, so CPython's own constructor, which
/// takes a tuple of bases, makes the type.
fn config_error_type(py: Python<'_>) -> &Bound<'_, PyType> {
    CONFIG_ERROR
        .get_or_init(py, || {
            let bases = PyTuple::new(py, [py.get_type::<PyValueError>(), py.get_type::<PyTypeError>()]).expect("a tuple of two types");
            // SAFETY: both strings are NUL-terminated literals and `bases` is a live tuple of
            // exception types; the call returns a new reference or NULL with an exception set.
            let ptr = unsafe {
                pyo3::ffi::PyErr_NewExceptionWithDoc(
                    c"reflexgait._core.ConfigError".as_ptr(),
                    c"Rejected input; the message names the file, key path and allowed range.".as_ptr(),
                    bases.as_ptr(),
                    std::ptr::null_mut(),
                )
            };
            assert!(!ptr.is_null(), "creating ConfigError failed");
            // SAFETY: a non-NULL result is a new reference to a type object
            unsafe { Bound::from_owned_ptr(py, ptr).cast_into_unchecked::<PyType>().unbind() }
        })
        .bind(py)
}

/// A `ConfigError` carrying `msg`, capped like the core's messages.
struct ConfigError;

impl ConfigError {
    fn new_err(msg: impl Into<String>) -> PyErr {
        let msg = core::error::cap(msg.into(), 2 * core::error::MAX_MESSAGE_CHARS);
        Python::attach(|py| PyErr::from_type(config_error_type(py).clone(), msg))
    }
}

/// Run `f` with the GIL released while answering Ctrl-C within about 20 ms. The work runs on a
/// scoped thread; this one waits for it and runs Python's signal handlers in between. When a
/// handler raises (KeyboardInterrupt, or the CLI's SIGTERM handler), `cancel` stops the rollouts
/// and the exception is returned once the work has wound down, before any array is made.
fn interruptible<T: Send>(py: Python<'_>, cancel: &Arc<AtomicBool>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    let mut raised: Option<PyErr> = None;
    let out = py.detach(|| {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::scope(|s| {
            s.spawn(move || {
                let _ = tx.send(std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)));
            });
            loop {
                match rx.recv_timeout(std::time::Duration::from_millis(20)) {
                    Ok(r) => return r,
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                        if raised.is_none() {
                            if let Err(e) = Python::attach(|py| py.check_signals()) {
                                cancel.store(true, Ordering::Relaxed);
                                raised = Some(e);
                            }
                        }
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => unreachable!("the worker sends before it ends"),
                }
            }
        })
    });
    if let Some(e) = raised {
        return Err(e);
    }
    out.map_err(|p| std::panic::resume_unwind(p))
}

fn cfg_err(e: core::ConfigError) -> PyErr {
    ConfigError::new_err(e.to_string())
}

fn load_model(model: Option<&str>, controller: &str, params: Option<&str>, overrides: Option<&Bound<'_, PyDict>>, dt: Option<f64>, terrain: Option<&str>) -> PyResult<Model> {
    let mut ov = Vec::new();
    if let Some(d) = overrides {
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let v: f64 = v.extract().map_err(|_| ConfigError::new_err(format!("<overrides>: {}: must be a number", k)))?;
            ov.push((k, v));
        }
    }
    let mut m = core::load_at(model, controller, params, &ov, dt).map_err(cfg_err)?;
    if let Some(t) = terrain {
        m.terrain = core::terrain::Terrain::from_csv(std::path::Path::new(t)).map_err(cfg_err)?;
        if let Some(msg) = core::sim::Data::start_problem(&m) {
            // a CSV has no keys: the file and the place the message names say where
            return Err(cfg_err(core::ConfigError::new(t, "", msg)));
        }
    }
    Ok(m)
}

// the range of `reflexgait.simulate` (DURATION_MIN, DURATION_MAX), so that every command refuses
// the same durations in the same words
fn check_duration(duration: f64) -> PyResult<()> {
    if duration.is_finite() && (1e-6..=1e5).contains(&duration) {
        Ok(())
    } else {
        Err(ConfigError::new_err(format!("<arguments>: duration: must be in [1e-06, 100000] s, got {}", duration)))
    }
}

/// The summary's fields, in order, each with a value of its kind (a default summary): the columns
/// of an empty batch, which has no summary to take them from.
#[pyfunction]
fn summary_template(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    summary_dict(py, &core::Summary::default())
}

fn summary_dict<'py>(py: Python<'py>, s: &core::Summary) -> PyResult<Bound<'py, PyDict>> {
    // the fields as `Summary` declares them, in its order (serde), so that they are listed once;
    // NaN (energy not computed, no landings) becomes None, as JSON writes it null
    let d = PyDict::new(py);
    let serde_json::Value::Object(fields) = serde_json::to_value(s).expect("a summary serializes") else {
        unreachable!("a summary is a struct")
    };
    for (k, v) in fields {
        match v {
            serde_json::Value::Null => d.set_item(k, py.None())?,
            serde_json::Value::Bool(b) => d.set_item(k, b)?,
            serde_json::Value::String(t) => d.set_item(k, t)?,
            serde_json::Value::Number(n) if n.is_u64() => d.set_item(k, n.as_u64())?,
            serde_json::Value::Number(n) => d.set_item(k, n.as_f64())?,
            other => unreachable!("summary field {} is {:?}", k, other),
        }
    }
    Ok(d)
}

fn resolved_config(base: &Model, run: &Model, model: Option<&str>, params: Option<&str>, scenario: Option<(&str, &str)>, duration: f64) -> PyResult<String> {
    let src = match model {
        None => core::ModelSource::Builtin,
        Some(d) => core::ModelSource::Dir(d.into()),
    };
    let origin = core::resolved::Origin {
        model: model.unwrap_or("builtin:gh2010").to_string(),
        params: params.map(String::from).or_else(|| core::default_set(&base.controller)).unwrap_or_default(),
    };
    core::resolved::write(&src, base, run, scenario, duration, &origin).map_err(cfg_err)
}

/// Names of the shipped controllers.
#[pyfunction]
fn builtin_controllers() -> Vec<String> {
    core::builtin::controllers()
}

/// Text of a file shipped inside the library (e.g. `experiments/bench_time_to_walk.toml`).
#[pyfunction]
fn builtin_file(path: &str) -> PyResult<String> {
    core::builtin::get(path).map(String::from).ok_or_else(|| ConfigError::new_err(format!("<builtin>: {}: no such shipped file", path)))
}

/// Paths of every file shipped inside the library, as the repository holds them.
#[pyfunction]
fn builtin_files() -> Vec<String> {
    core::builtin::FILES.iter().map(|(p, _)| p.to_string()).collect()
}

/// Names of the shipped example scenarios (`reflexgait simulate --scenario NAME`).
#[pyfunction]
fn builtin_scenarios() -> Vec<String> {
    core::builtin::scenarios()
}

/// Parameter sets shipped for a controller.
#[pyfunction]
fn builtin_params(controller: &str) -> Vec<String> {
    core::builtin::params(controller)
}

/// The default parameter set of a controller.
#[pyfunction]
fn default_params(controller: &str) -> PyResult<String> {
    core::default_params(controller).ok_or_else(|| ConfigError::new_err(format!("<controller>: controller: no default parameter set for \"{}\"", controller)))
}

/// Memory a recorded trajectory may take. The trajectory is held whole (numpy arrays are handed
/// to the caller), so a long recording is refused before it allocates rather than aborting the
/// process when the allocation fails.
const RECORD_BUDGET_BYTES: f64 = 2.0 * 1024.0 * 1024.0 * 1024.0;

fn check_record_budget(duration: f64, record_dt: f64) -> PyResult<()> {
    let channels = core::sim::Trajectory::new(0).names.len() as f64;
    let bytes = (duration / record_dt + 2.0) * channels * 8.0;
    if bytes > RECORD_BUDGET_BYTES {
        let max_s = (RECORD_BUDGET_BYTES / (channels * 8.0) - 2.0) * record_dt;
        return Err(ConfigError::new_err(format!(
            "<arguments>: duration: a recorded walk of {} s needs about {:.1} GiB ({} channels every {} s), over the {:.0} GiB budget; record at most {:.0} s, or run without recording",
            duration, bytes / 1024f64.powi(3), channels, record_dt, RECORD_BUDGET_BYTES / 1024f64.powi(3), max_s.floor())));
    }
    Ok(())
}

/// Run one walk; returns (summary, trajectory or None, resolved config TOML).
#[pyfunction]
#[pyo3(signature = (model, controller, params, overrides, duration, record, dt=None, terrain=None, scenario=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    model: Option<&str>,
    controller: &str,
    params: Option<&str>,
    overrides: Option<&Bound<'py, PyDict>>,
    duration: f64,
    record: bool,
    dt: Option<f64>,
    terrain: Option<&str>,
    scenario: Option<&str>,
) -> PyResult<(Bound<'py, PyDict>, Option<Bound<'py, PyDict>>, String)> {
    let (m, config) = prepare(model, controller, params, overrides, duration, dt, terrain, scenario)?;
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = RolloutOpts { duration, record, record_dt: 0.001, energy: true, cancel: Some(cancel.clone()) };
    if record {
        check_record_budget(duration, opts.record_dt)?;
    }
    let out = interruptible(py, &cancel, || core::sim::rollout(&m, &opts))?;
    let summary = summary_dict(py, &out.summary)?;
    let traj = match out.trajectory {
        None => None,
        Some(t) => Some(trajectory_dict(py, t)?),
    };
    Ok((summary, traj, config))
}

/// A walk's model (scenario applied: its terrain, delays and disturbances) and resolved
/// configuration, from the arguments of `simulate`.
#[allow(clippy::too_many_arguments)]
fn prepare(
    model: Option<&str>,
    controller: &str,
    params: Option<&str>,
    overrides: Option<&Bound<'_, PyDict>>,
    duration: f64,
    dt: Option<f64>,
    terrain: Option<&str>,
    scenario: Option<&str>,
) -> PyResult<(Model, String)> {
    check_duration(duration)?;
    let base = load_model(model, controller, params, overrides, dt, terrain)?;
    let sc_text = match scenario {
        Some(p) => Some(core::scenario::read_text(p).map_err(cfg_err)?),
        None => None,
    };
    let sc = match (scenario, &sc_text) {
        (Some(p), Some(t)) => core::scenario::Scenario::from_text(p, t).map_err(cfg_err)?,
        _ => core::scenario::Scenario::default(),
    };
    let m = sc.apply(&base).map_err(cfg_err)?;
    let config = resolved_config(&base, &m, model, params, scenario.zip(sc_text.as_deref()), duration)?;
    Ok((m, config))
}

/// Samples per chunk of a streamed recording: 4 s of walking at 1 kHz, about 3 MB.
const STREAM_CHUNK: usize = 4096;

/// `simulate` with the recording handed to `sink(dict of arrays)` every few thousand samples, so
/// that memory stays flat; returns (summary, config). An exception in `sink` stops the walk and
/// is raised.
#[pyfunction]
#[pyo3(signature = (model, controller, params, overrides, duration, sink, dt=None, terrain=None, scenario=None))]
#[allow(clippy::too_many_arguments)]
fn simulate_stream<'py>(
    py: Python<'py>,
    model: Option<&str>,
    controller: &str,
    params: Option<&str>,
    overrides: Option<&Bound<'py, PyDict>>,
    duration: f64,
    sink: Py<PyAny>,
    dt: Option<f64>,
    terrain: Option<&str>,
    scenario: Option<&str>,
) -> PyResult<(Bound<'py, PyDict>, String)> {
    let (m, config) = prepare(model, controller, params, overrides, duration, dt, terrain, scenario)?;
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = RolloutOpts { duration, record: true, record_dt: 0.001, energy: true, cancel: Some(cancel.clone()) };
    let failed: std::sync::Mutex<Option<PyErr>> = std::sync::Mutex::new(None);
    let out = interruptible(py, &cancel, || {
        core::sim::rollout_streamed(&m, &opts, STREAM_CHUNK, &mut |t| {
            Python::attach(|py| {
                let r = (|| -> PyResult<()> {
                    let d = PyDict::new(py);
                    for (name, col) in t.names.iter().zip(&t.columns) {
                        d.set_item(name, PyArray1::from_slice(py, col))?;
                    }
                    sink.call1(py, (d,))?;
                    Ok(())
                })();
                match r {
                    Ok(()) => true,
                    Err(e) => {
                        *failed.lock().unwrap() = Some(e);
                        false
                    }
                }
            })
        })
    })?;
    if let Some(e) = failed.into_inner().unwrap() {
        return Err(e);
    }
    Ok((summary_dict(py, &out.summary)?, config))
}

fn trajectory_dict<'py>(py: Python<'py>, t: core::sim::Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, col) in t.names.into_iter().zip(t.columns) {
        d.set_item(name, PyArray1::from_vec(py, col))?;
    }
    Ok(d)
}

/// A params TOML (reflexgait_core::controller::params_file): the one writer of params files.
/// `provenance` values are strings, numbers or booleans.
#[pyfunction]
#[pyo3(signature = (controller, values, dt=None, description=None, provenance=None, header=None))]
fn params_file(
    controller: &str,
    values: Vec<(String, f64)>,
    dt: Option<f64>,
    description: Option<&str>,
    provenance: Option<&Bound<'_, PyDict>>,
    header: Option<&str>,
) -> PyResult<String> {
    let prov = match provenance {
        None => None,
        Some(d) => {
            let mut t = toml::Table::new();
            for (k, v) in d.iter() {
                let k: String = k.extract()?;
                let v = if let Ok(b) = v.extract::<bool>() {
                    toml::Value::Boolean(b)
                } else if let Ok(i) = v.extract::<i64>() {
                    toml::Value::Integer(i)
                } else if let Ok(x) = v.extract::<f64>() {
                    toml::Value::Float(x)
                } else {
                    toml::Value::String(v.str()?.to_string())
                };
                t.insert(k, v);
            }
            Some(t)
        }
    };
    Ok(core::controller::params_file(&core::controller::ParamsFile { header, controller, description, dt, provenance: prov.as_ref(), values: &values }))
}

/// The body's constants: of the model a resolved configuration embeds (`config`), or of the
/// built-in model (None). Python takes them from here and keeps no copy.
#[pyfunction]
#[pyo3(signature = (config=None))]
fn model_facts<'py>(py: Python<'py>, config: Option<&str>) -> PyResult<Bound<'py, PyDict>> {
    let m = match config {
        None => core::load(None, "gh2010", None, &[]).map_err(cfg_err)?,
        Some(text) => core::resolved::load("config.resolved.toml", text).map_err(cfg_err)?.model,
    };
    let d = PyDict::new(py);
    d.set_item("gravity", m.gravity)?;
    d.set_item("total_mass", m.total_mass())?;
    d.set_item("body_weight", m.body_weight())?;
    d.set_item("basal_rate", m.energy.basal_rate)?;
    d.set_item("hat_length", m.hat.length)?;
    d.set_item("thigh_length", m.thigh.length)?;
    d.set_item("shank_length", m.shank.length)?;
    d.set_item("foot_length", m.foot.length)?;
    d.set_item("ankle_from_ball", m.foot.ankle_from_ball)?;
    d.set_item("dt", m.sim.dt)?;
    Ok(d)
}

/// A resolved configuration's own ground: its lowest and highest point and how many points it
/// has (a report on a model whose ground is not level says so).
#[pyfunction]
fn model_ground(config: &str) -> PyResult<(f64, f64, usize)> {
    let m = core::resolved::load("config.resolved.toml", config).map_err(cfg_err)?.model;
    let (lo, hi) = m.terrain.extremes(f64::NEG_INFINITY, f64::INFINITY);
    Ok((lo, hi, m.terrain.n_points()))
}

/// A recorded array as a slice, copied only when it is not contiguous.
fn samples<'a>(a: &'a numpy::PyReadonlyArray1<'_, f64>) -> std::borrow::Cow<'a, [f64]> {
    match a.as_slice() {
        Ok(s) => std::borrow::Cow::Borrowed(s),
        Err(_) => std::borrow::Cow::Owned(a.as_array().to_vec()),
    }
}

/// A leg's debounced contact per sample, touchdown times and lift-off times.
type GaitEvents<'py> = (Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Gait events of one leg from its recorded vertical ground force (reflexgait_core::events, the
/// rule the simulator's own events follow): contact is `force > threshold` [N], a change counts once
/// it has lasted `debounce` [s]. Returns (the debounced contact per sample, touchdown times,
/// lift-off times), each change dated at its threshold crossing.
#[pyfunction]
fn gait_events<'py>(
    py: Python<'py>,
    time: numpy::PyReadonlyArray1<'py, f64>,
    force: numpy::PyReadonlyArray1<'py, f64>,
    threshold: f64,
    debounce: f64,
) -> PyResult<GaitEvents<'py>> {
    let (t, f) = (samples(&time), samples(&force));
    if t.len() != f.len() {
        return Err(ConfigError::new_err(format!("<arguments>: force: has {} samples, time has {}", f.len(), t.len())));
    }
    if !threshold.is_finite() {
        return Err(ConfigError::new_err(format!("<arguments>: threshold: must be a finite number [N], got {}", threshold)));
    }
    if !(debounce.is_finite() && debounce >= 0.0) {
        return Err(ConfigError::new_err(format!("<arguments>: debounce: must be a finite number >= 0 [s], got {}", debounce)));
    }
    let (contact, changes) = core::events::detect(&t, &f, core::events::Rule { threshold, debounce });
    let at = |touchdown: bool| changes.iter().filter(|c| c.touchdown == touchdown).map(|c| c.t).collect::<Vec<f64>>();
    Ok((PyArray1::from_vec(py, contact), PyArray1::from_vec(py, at(true)), PyArray1::from_vec(py, at(false))))
}

/// Metabolic cost of transport (reflexgait_core::energy::cost_of_transport, the summary's formula):
/// (energy + basal_rate mass duration) / (mass gravity distance).
#[pyfunction]
fn cost_of_transport(energy: f64, basal_rate: f64, mass: f64, gravity: f64, duration: f64, distance: f64) -> f64 {
    core::energy::cost_of_transport(energy, basal_rate, mass, gravity, duration, distance)
}

/// The drawn points (hip, head, knee, ankle, heel, ball per leg) of every pose in `q` (one row of
/// the nine coordinates per sample), for the model a resolved configuration embeds (`config`) or
/// the built-in one: name -> (n, 2) array.
#[pyfunction]
#[pyo3(signature = (q, config=None))]
fn pose_points<'py>(py: Python<'py>, q: numpy::PyReadonlyArray2<'py, f64>, config: Option<&str>) -> PyResult<Bound<'py, PyDict>> {
    use core::mechanics::{drawn_points, DRAWN_POINTS, NQ};
    let q = q.as_array();
    if q.ncols() != NQ {
        return Err(ConfigError::new_err(format!("<arguments>: q: must have {} columns (the q_* channels), got {}", NQ, q.ncols())));
    }
    let m = match config {
        None => builtin_model(None)?,
        Some(text) => std::borrow::Cow::Owned(core::resolved::load("config.resolved.toml", text).map_err(cfg_err)?.model),
    };
    let n = q.nrows();
    let mut cols = vec![vec![0.0; 2 * n]; DRAWN_POINTS.len()];
    for (i, row) in q.rows().into_iter().enumerate() {
        let qi: [f64; NQ] = std::array::from_fn(|j| row[j]);
        for (c, p) in cols.iter_mut().zip(drawn_points(&m, &qi)) {
            c[2 * i] = p[0];
            c[2 * i + 1] = p[1];
        }
    }
    let d = PyDict::new(py);
    for (name, c) in DRAWN_POINTS.iter().zip(cols) {
        d.set_item(*name, numpy::PyArrayMethods::reshape(&PyArray1::from_vec(py, c), [n, 2])?)?;
    }
    Ok(d)
}

/// Re-make a run from its resolved configuration (`text`, read from `file`); returns (summary,
/// trajectory or None, the configuration, the build that wrote it or None).
#[pyfunction]
#[pyo3(signature = (file, text, record=true))]
#[allow(clippy::type_complexity)]
fn rerun<'py>(py: Python<'py>, file: &str, text: &str, record: bool) -> PyResult<(Bound<'py, PyDict>, Option<Bound<'py, PyDict>>, String, Option<String>)> {
    let r = core::resolved::load(file, text).map_err(cfg_err)?;
    let m = r.walkable(file).map_err(cfg_err)?;
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = RolloutOpts { duration: r.duration, record, record_dt: 0.001, energy: true, cancel: Some(cancel.clone()) };
    if record {
        check_record_budget(r.duration, opts.record_dt)?;
    }
    let out = interruptible(py, &cancel, || core::sim::rollout(&m, &opts))?;
    let summary = summary_dict(py, &out.summary)?;
    let traj = match out.trajectory {
        None => None,
        Some(t) => Some(trajectory_dict(py, t)?),
    };
    Ok((summary, traj, text.to_string(), r.build))
}

/// The base model of a batch, after checking the batch's shape and duration.
#[allow(clippy::too_many_arguments)]
fn batch_model(model: Option<&str>, controller: &str, params: Option<&str>, names: &[String], values: &[Vec<f64>], duration: f64, dt: Option<f64>, terrain: Option<&str>) -> PyResult<Model> {
    check_duration(duration)?;
    for (i, r) in values.iter().enumerate() {
        if r.len() != names.len() {
            return Err(ConfigError::new_err(format!("<arguments>: values[{}]: has {} entries, names has {}", i, r.len(), names.len())));
        }
    }
    load_model(model, controller, params, None, dt, terrain)
}

/// Evaluate a batch of candidates in parallel with the GIL released; returns one summary dict
/// per row of `values` (columns follow `names`), in input order.
#[pyfunction]
#[pyo3(signature = (model, controller, params, names, values, duration, energy=false, threads=None, dt=None, terrain=None))]
#[allow(clippy::too_many_arguments)]
fn evaluate_batch<'py>(
    py: Python<'py>,
    model: Option<&str>,
    controller: &str,
    params: Option<&str>,
    names: Vec<String>,
    values: Vec<Vec<f64>>,
    duration: f64,
    energy: bool,
    threads: Option<usize>,
    dt: Option<f64>,
    terrain: Option<&str>,
) -> PyResult<Bound<'py, PyList>> {
    let m = batch_model(model, controller, params, &names, &values, duration, dt, terrain)?;
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = RolloutOpts { duration, record: false, record_dt: 0.001, energy, cancel: Some(cancel.clone()) };
    let out = interruptible(py, &cancel, || core::batch::evaluate(&m, &names, &values, &opts, threads))?.map_err(cfg_err)?;
    let list = PyList::empty(py);
    for s in &out {
        list.append(summary_dict(py, s)?)?;
    }
    Ok(list)
}

/// One row of `simulate_batch`: controller, params (set name or file), overrides, scenario
/// file, step.
type BatchRow = (String, Option<String>, Vec<(String, f64)>, Option<String>, Option<f64>);

/// Simulate many rows in parallel with the GIL released; one summary dict per row, in order.
/// Every row is loaded and checked before any runs; an error names its row as `rows[i]`. With
/// `check_only` nothing runs (a progress bar checks the whole batch before its first chunk).
#[pyfunction]
#[pyo3(signature = (model, rows, duration, energy=true, threads=None, check_only=false))]
fn simulate_batch<'py>(py: Python<'py>, model: Option<&str>, rows: Vec<BatchRow>, duration: f64, energy: bool, threads: Option<usize>, check_only: bool) -> PyResult<Bound<'py, PyList>> {
    check_duration(duration)?;
    let mut tasks = Vec::with_capacity(rows.len());
    for (i, (controller, params, overrides, scenario, dt)) in rows.iter().enumerate() {
        // named as the Python caller indexes it (rows[i]); the core's pseudo-files for a walk's
        // own values are the row itself here, and any other file (a scenario's) stays named
        let row_err = |e: core::ConfigError| {
            // a model file of the batch's folder is every row's, not this one's (an error a row's
            // own model.* override made is named <overrides>, and is the row's)
            let path = std::path::Path::new(&e.file);
            if model.is_some_and(|dir| path.parent() == Some(std::path::Path::new(dir)) && path.file_name().is_some_and(|n| core::resolved::MODEL_FILES.iter().any(|f| n == *f))) {
                return ConfigError::new_err(e.to_string());
            }
            let own = matches!(e.file.as_str(), "<overrides>" | "<dt>" | "<params>" | "<controller>");
            let file = if own { format!("<arguments>: rows[{}]", i) } else { format!("<arguments>: rows[{}]: {}", i, e.file) };
            ConfigError::new_err(core::ConfigError { file, ..e }.to_string())
        };
        let mut m = core::load(model, controller, params.as_deref(), overrides).map_err(row_err)?;
        if let Some(dt) = dt {
            m = m.with_dt(*dt).map_err(row_err)?;
        }
        let sc = match scenario {
            Some(p) => core::scenario::Scenario::load(p).map_err(row_err)?,
            None => core::scenario::Scenario::default(),
        };
        tasks.push(sc.apply(&m).map_err(row_err)?);
    }
    if check_only {
        return Ok(PyList::empty(py));
    }
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = RolloutOpts { duration, record: false, record_dt: 0.001, energy, cancel: Some(cancel.clone()) };
    let out = interruptible(py, &cancel, || core::batch::rollout_batch(&tasks, &opts, threads))?;
    let list = PyList::empty(py);
    for s in &out {
        list.append(summary_dict(py, s)?)?;
    }
    Ok(list)
}

/// Evaluate candidates on scenarios (TOML texts); result[candidate][scenario] summary dicts.
#[pyfunction]
#[pyo3(signature = (model, controller, params, names, values, scenarios, duration, energy=false, threads=None, dt=None))]
#[allow(clippy::too_many_arguments)]
fn evaluate_scenarios<'py>(
    py: Python<'py>,
    model: Option<&str>,
    controller: &str,
    params: Option<&str>,
    names: Vec<String>,
    values: Vec<Vec<f64>>,
    scenarios: Vec<(String, String)>,
    duration: f64,
    energy: bool,
    threads: Option<usize>,
    dt: Option<f64>,
) -> PyResult<Bound<'py, PyList>> {
    let m = batch_model(model, controller, params, &names, &values, duration, dt, None)?;
    let scs = scenarios.iter().map(|(f, t)| core::scenario::Scenario::from_text(f, t)).collect::<Result<Vec<_>, _>>().map_err(cfg_err)?;
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = RolloutOpts { duration, record: false, record_dt: 0.001, energy, cancel: Some(cancel.clone()) };
    let out = interruptible(py, &cancel, || core::batch::evaluate_scenarios(&m, &names, &values, &scs, &opts, threads))?.map_err(cfg_err)?;
    let list = PyList::empty(py);
    for row in &out {
        let inner = PyList::empty(py);
        for s in row {
            inner.append(summary_dict(py, s)?)?;
        }
        list.append(inner)?;
    }
    Ok(list)
}

/// Parameter declarations of a controller: list of dicts name, value, free, min, max, source.
#[pyfunction]
#[pyo3(signature = (controller, params=None))]
fn controller_params<'py>(py: Python<'py>, controller: &str, params: Option<&str>) -> PyResult<Bound<'py, PyList>> {
    let mut c = core::Controller::load(controller).map_err(cfg_err)?;
    let set = params.map(String::from).or_else(|| core::default_set(&c));
    if let Some(p) = set {
        c.apply_params(&p).map_err(cfg_err)?;
    }
    let list = PyList::empty(py);
    for (p, v) in c.spec.params.iter().zip(&c.values) {
        let d = PyDict::new(py);
        d.set_item("name", &p.name)?;
        d.set_item("value", *v)?;
        d.set_item("default", p.value)?;
        d.set_item("free", p.free)?;
        d.set_item("min", p.min)?;
        d.set_item("max", p.max)?;
        d.set_item("source", &p.source)?;
        list.append(d)?;
    }
    Ok(list)
}

/// The note for a parameter file of `controller` that leaves free values to the controller file
/// (`Controller::partial_set_note`), or None.
#[pyfunction]
fn partial_set_note(controller: &str, file: &str) -> PyResult<Option<String>> {
    let c = core::Controller::load(controller).map_err(cfg_err)?;
    let Ok(text) = std::fs::read_to_string(file) else { return Ok(None) };
    Ok(c.partial_set_note(file, &text))
}

/// The note for a controller file that kept a shipped controller's name but is not that file
/// (`Controller::own_values_note`), or None; None also for a file the core refuses.
#[pyfunction]
fn own_values_note(controller: &str) -> Option<String> {
    core::Controller::load(controller).ok()?.own_values_note()
}

/// The instruction set this extension was compiled for: "x86-64-v3" when `make build` found
/// AVX2 and FMA on the machine (the walks are bitwise the same either way), else the target's
/// baseline.
#[pyfunction]
fn build_target() -> &'static str {
    if cfg!(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", target_feature = "bmi2")) {
        "x86-64-v3"
    } else if cfg!(target_arch = "x86_64") {
        "x86-64 (baseline)"
    } else {
        std::env::consts::ARCH
    }
}

/// Time single walks of the default model; returns rtf_median, rtf_all, steps_per_s.
#[pyfunction]
fn bench_single<'py>(py: Python<'py>, duration: f64, repeats: usize) -> PyResult<Bound<'py, PyDict>> {
    let m = core::load(None, "gh2010", None, &[]).map_err(cfg_err)?;
    let opts = RolloutOpts { duration, record: false, record_dt: 0.001, energy: false, cancel: None };
    let (rtf, steps): (Vec<f64>, Vec<f64>) = py.detach(|| {
        (0..repeats.max(1))
            .map(|_| {
                let t0 = std::time::Instant::now();
                let o = core::rollout(&m, &opts);
                let w = t0.elapsed().as_secs_f64();
                (o.summary.sim_time / w, o.summary.n_steps as f64 / w)
            })
            .unzip()
    });
    let d = PyDict::new(py);
    d.set_item("rtf_median", median(&rtf))?;
    d.set_item("rtf_all", rtf)?;
    d.set_item("steps_per_s", median(&steps))?;
    d.set_item("dt", m.sim.dt)?;
    Ok(d)
}

/// The step check of `controller`/`params` at `dt` (default: the set's): speed, cadence and step
/// length over 5-25 s against 1/64 ms (reflexgait_core::stepcheck).
#[pyfunction]
#[pyo3(signature = (controller="gh2010", params=None, dt=None))]
fn step_check<'py>(py: Python<'py>, controller: &str, params: Option<&str>, dt: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
    use core::stepcheck;
    let m = load_model(None, controller, params, None, dt, None)?;
    let c = py.detach(|| stepcheck::check(&m)).map_err(cfg_err)?;
    let d = PyDict::new(py);
    d.set_item("dt", c.dt)?;
    d.set_item("reference_dt", stepcheck::REFERENCE_DT)?;
    d.set_item("window", stepcheck::WINDOW)?;
    d.set_item("tolerance", stepcheck::TOLERANCE)?;
    d.set_item("at_dt", c.at_dt.map(|x| x.to_vec()))?;
    d.set_item("reference", c.reference.map(|x| x.to_vec()))?;
    d.set_item("relative", c.relative().map(|x| x.to_vec()))?;
    d.set_item("converged", c.converged())?;
    Ok(d)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = s.len();
    if n == 0 { f64::NAN } else if n % 2 == 1 { s[n / 2] } else { 0.5 * (s[n / 2 - 1] + s[n / 2]) }
}

/// Time a parallel batch of walks; returns walks_per_s, sim_s_per_wall_s, threads.
#[pyfunction]
#[pyo3(signature = (n, duration, threads=None))]
fn bench_batch<'py>(py: Python<'py>, n: usize, duration: f64, threads: Option<usize>) -> PyResult<Bound<'py, PyDict>> {
    let m = core::load(None, "gh2010", None, &[]).map_err(cfg_err)?;
    let models = vec![m; n.max(1)];
    let opts = RolloutOpts { duration, record: false, record_dt: 0.001, energy: false, cancel: None };
    let (wall, sims) = py.detach(|| {
        let t0 = std::time::Instant::now();
        let s = core::batch::rollout_batch(&models, &opts, threads);
        (t0.elapsed().as_secs_f64(), s.iter().map(|x| x.sim_time).sum::<f64>())
    });
    let d = PyDict::new(py);
    d.set_item("walks_per_s", models.len() as f64 / wall)?;
    d.set_item("sim_s_per_wall_s", sims / wall)?;
    d.set_item("threads", threads.unwrap_or_else(rayon_threads))?;
    d.set_item("wall_s", wall)?;
    Ok(d)
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// The shipped model, loaded once: the mechanics checks call in per state.
fn builtin_model(model: Option<&str>) -> PyResult<std::borrow::Cow<'static, Model>> {
    static M: std::sync::OnceLock<Model> = std::sync::OnceLock::new();
    match model {
        Some(_) => core::load(model, "gh2010", None, &[]).map(std::borrow::Cow::Owned).map_err(cfg_err),
        None => {
            if M.get().is_none() {
                let m = core::load(None, "gh2010", None, &[]).map_err(cfg_err)?;
                let _ = M.set(m);
            }
            Ok(std::borrow::Cow::Borrowed(M.get().unwrap()))
        }
    }
}

/// Joint-space forward dynamics without contact, limits or muscles (a check of the mechanics):
/// qacc for q[9], v[9] and joint torques [side][ankle, knee, hip].
#[pyfunction]
#[pyo3(signature = (q, v, tau, model=None))]
fn forward_dynamics(q: [f64; 9], v: [f64; 9], tau: [[f64; 3]; 2], model: Option<&str>) -> PyResult<Vec<f64>> {
    let m = builtin_model(model)?;
    mechanics::forward_dynamics(&m, &q, &v, &tau).map(|a| a.to_vec()).ok_or_else(|| PyValueError::new_err("mass matrix not positive definite"))
}

/// Kinetic and potential energy [J] of a state.
#[pyfunction]
#[pyo3(signature = (q, v, model=None))]
fn energy(q: [f64; 9], v: [f64; 9], model: Option<&str>) -> PyResult<(f64, f64)> {
    let m = builtin_model(model)?;
    Ok(mechanics::energy(&m, &q, &v))
}

/// Names of the generalized coordinates, in order.
#[pyfunction]
fn coordinate_names(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    PyList::new(py, core::sim::Q_NAMES)
}

/// The muscles of each leg, in the order of every per-leg array and trajectory channel.
#[pyfunction]
fn muscle_names(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    PyList::new(py, core::names::MUSCLE_NAMES)
}

/// The leg suffixes of the trajectory channels (left, right).
#[pyfunction]
fn side_names(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    PyList::new(py, core::names::SIDES)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConfigError", config_error_type(m.py()))?;
    m.add_function(wrap_pyfunction!(build_target, m)?)?;
    m.add_function(wrap_pyfunction!(summary_template, m)?)?;
    m.add_function(wrap_pyfunction!(partial_set_note, m)?)?;
    m.add_function(wrap_pyfunction!(own_values_note, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_controllers, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_params, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_file, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(bench_single, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_batch, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_batch, m)?)?;
    m.add_function(wrap_pyfunction!(step_check, m)?)?;
    m.add_function(wrap_pyfunction!(rerun, m)?)?;
    m.add_function(wrap_pyfunction!(model_facts, m)?)?;
    m.add_function(wrap_pyfunction!(model_ground, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_stream, m)?)?;
    m.add_function(wrap_pyfunction!(params_file, m)?)?;
    m.add_function(wrap_pyfunction!(pose_points, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_files, m)?)?;
    m.add_function(wrap_pyfunction!(controller_params, m)?)?;
    m.add_function(wrap_pyfunction!(bench_batch, m)?)?;
    m.add_function(wrap_pyfunction!(forward_dynamics, m)?)?;
    m.add_function(wrap_pyfunction!(energy, m)?)?;
    m.add_function(wrap_pyfunction!(coordinate_names, m)?)?;
    m.add_function(wrap_pyfunction!(muscle_names, m)?)?;
    m.add_function(wrap_pyfunction!(side_names, m)?)?;
    m.add_function(wrap_pyfunction!(gait_events, m)?)?;
    m.add_function(wrap_pyfunction!(cost_of_transport, m)?)?;
    // the simulator's debounce of gait events [s], also the analysis's default
    m.add("EVENT_DEBOUNCE", core::sim::EVENT_DEBOUNCE)?;
    m.add("EVENT_THRESHOLD", core::sim::EVENT_THRESHOLD)?;
    m.add("BUILD", core::BUILD)?;
    Ok(())
}
