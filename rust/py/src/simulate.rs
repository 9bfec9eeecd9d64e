//! The lumped-link simulator (SPEC §2–§5), presets, and batches of design points.

use crate::errors::{run, to_py};
use flagellum_core::model::Model;
use flagellum_core::points::{ColumnData, Override, OverrideValues, PointColumns};
use flagellum_core::simulate::{simulate as core_simulate, Simulation};
use flagellum_core::{presets, CoreError};
use numpy::ndarray::{Array2, Array3};
use numpy::IntoPyArray;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Duration;

/// Names of the built-in presets.
#[pyfunction]
fn preset_names() -> Vec<&'static str> {
    presets::preset_names().to_vec()
}

/// A preset as normalised model JSON.
#[pyfunction]
fn preset(py: Python<'_>, name: &str) -> PyResult<String> {
    let name = name.to_string();
    run(py, move || Ok(presets::preset(&name)?.to_json()))
}

/// Parse and validate model JSON; return it normalised (defaults filled in).
#[pyfunction]
fn normalise_model(py: Python<'_>, text: &str) -> PyResult<String> {
    let text = text.to_string();
    run(py, move || {
        let model = Model::from_json(&text)?;
        model.validate()?;
        Ok(model.to_json())
    })
}

fn simulation_dict<'py>(py: Python<'py>, s: Simulation) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let n = s.time.len();
    let nj = s.joint_angles.first().map_or(0, |v| v.len());
    let np = s.link_points.first().map_or(0, |v| v.len());
    let joints: Vec<f64> = s.joint_angles.iter().flatten().copied().collect();
    let points: Vec<f64> = s.link_points.iter().flatten().flatten().copied().collect();
    let pos: Vec<f64> = s.body_position.iter().flatten().copied().collect();
    let quat: Vec<f64> = s.body_orientation.iter().flatten().copied().collect();
    let shape_err = |e: numpy::ndarray::ShapeError| CoreError::Solver(format!("output shape: {e}"));
    out.set_item("time", s.time.into_pyarray(py))?;
    out.set_item("motor_angle", s.motor_angle.into_pyarray(py))?;
    out.set_item(
        "joint_angles",
        Array2::from_shape_vec((n, nj), joints).map_err(|e| to_py(shape_err(e)))?.into_pyarray(py),
    )?;
    out.set_item(
        "link_points",
        Array3::from_shape_vec((n, np, 3), points).map_err(|e| to_py(shape_err(e)))?.into_pyarray(py),
    )?;
    out.set_item(
        "body_position",
        Array2::from_shape_vec((n, 3), pos).map_err(|e| to_py(shape_err(e)))?.into_pyarray(py),
    )?;
    out.set_item(
        "body_orientation",
        Array2::from_shape_vec((n, 4), quat).map_err(|e| to_py(shape_err(e)))?.into_pyarray(py),
    )?;
    out.set_item("propulsive_force", s.propulsive_force.into_pyarray(py))?;
    out.set_item("lateral_force", s.lateral_force.into_pyarray(py))?;
    out.set_item("motor_torque", s.motor_torque.into_pyarray(py))?;
    out.set_item("motor_rate", s.motor_rate.into_pyarray(py))?;
    out.set_item("swimming_speed", s.swimming_speed.into_pyarray(py))?;
    out.set_item("body_rotation_rate", s.body_rotation_rate.into_pyarray(py))?;
    out.set_item("summary", serde_json::to_string(&s.summary).unwrap_or_default())?;
    out.set_item("stats", serde_json::to_string(&s.stats).unwrap_or_default())?;
    out.set_item(
        "status",
        serde_json::to_value(s.status).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default(),
    )?;
    out.set_item("message", s.message)?;
    out.set_item("warnings", s.warnings)?;
    Ok(out)
}

/// Run one transient simulation of a model (a `CoreModel`, or model JSON, which the run
/// validates).
#[pyfunction]
fn simulate<'py>(py: Python<'py>, text: &Bound<'_, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    if let Ok(m) = text.cast::<crate::model::CoreModel>() {
        let model = m.get().model.clone();
        let sim = run(py, move || core_simulate(&model))?;
        return simulation_dict(py, sim);
    }
    let text: String = text.extract()?;
    let sim = run(py, move || {
        let model = Model::from_json(&text)?;
        core_simulate(&model)
    })?;
    simulation_dict(py, sim)
}

/// A flag that stops a batch running on another Python thread (where Ctrl-C does not reach):
/// the thread that takes the KeyboardInterrupt sets it, the batch's points not yet started
/// come back `cancelled` and a running one stops at its next check.
#[pyclass(module = "flagellum._core", frozen)]
pub struct BatchCancel {
    flag: Arc<AtomicBool>,
}

#[pymethods]
impl BatchCancel {
    #[new]
    fn new() -> Self {
        BatchCancel { flag: Arc::new(AtomicBool::new(false)) }
    }

    /// Stop the batches this flag was given to.
    fn cancel(&self) {
        self.flag.store(true, Ordering::Relaxed);
    }

    /// Whether `cancel()` was called.
    #[getter]
    fn cancelled(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }
}

/// The points a batch running on another Python thread has finished, readable while it runs
/// (a sweep's progress bar moves within a shard): given to `run_point_columns`, `done` counts
/// its finished points, updated every few tens of milliseconds and equal to the batch's size when
/// it returns.
#[pyclass(module = "flagellum._core", frozen)]
pub struct BatchProgress {
    done: Arc<AtomicUsize>,
}

#[pymethods]
impl BatchProgress {
    #[new]
    fn new() -> Self {
        BatchProgress { done: Arc::new(AtomicUsize::new(0)) }
    }

    /// Points of the batch finished so far.
    #[getter]
    fn done(&self) -> usize {
        self.done.load(Ordering::Relaxed)
    }
}

/// Run a batch on a worker thread while this thread polls for Ctrl-C (which cancels the points
/// not yet started and re-raises KeyboardInterrupt). `shared` is a flag another thread may set
/// to the same effect (the batch then ends with KeyboardInterrupt too); `counter`, when given,
/// receives the batch's finished points as it runs.
fn run_batch<T, F>(
    py: Python<'_>,
    shared: Option<Arc<AtomicBool>>,
    counter: Option<Arc<AtomicUsize>>,
    work: F,
) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&Arc<AtomicBool>, &AtomicUsize) -> flagellum_core::Result<T> + Send,
{
    let cancel = shared.unwrap_or_else(|| Arc::new(AtomicBool::new(false)));
    let progress = counter.unwrap_or_else(|| Arc::new(AtomicUsize::new(0)));
    std::thread::scope(|scope| -> PyResult<T> {
        let (tx, rx) = mpsc::channel();
        let rx = std::sync::Mutex::new(rx);
        let cancel_ref = &cancel;
        let progress_ref: &AtomicUsize = &progress;
        scope.spawn(move || {
            let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(cancel_ref, progress_ref)));
            let _ = tx.send(out);
        });
        loop {
            let received = py.detach(|| match rx.lock() {
                Ok(guard) => guard.recv_timeout(Duration::from_millis(50)),
                Err(_) => Err(mpsc::RecvTimeoutError::Disconnected),
            });
            match received {
                Ok(Ok(Ok(_))) if cancel.load(Ordering::Relaxed) => {
                    return Err(PyKeyboardInterrupt::new_err("interrupted"))
                }
                Ok(Ok(Ok(out))) => return Ok(out),
                Ok(Ok(Err(e))) => return Err(to_py(e)),
                Ok(Err(panic)) => return Err(crate::errors::panic_error(&*panic)),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(err) = py.check_signals() {
                        cancel.store(true, Ordering::Relaxed);
                        // wait for the runs already started, then re-raise
                        py.detach(|| {
                            if let Ok(guard) = rx.lock() {
                                let _ = guard.recv();
                            }
                        });
                        return Err(err);
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(crate::errors::InternalError::new_err("batch worker vanished"))
                }
            }
        }
    })
}

/// Evaluate many design points (`mode` = simulate | steady | rft | lighthill) on `threads`
/// threads, every point given as dotted-path overrides (a JSON object each) of one base model
/// (JSON), applied in parallel in the core; returns one dict of summary outputs per point (with
/// `status`, `message`, `within_validity`, `wall_time`). Ctrl-C stops the points (running ones at
/// their next check) and raises KeyboardInterrupt. `run_point_columns` is the same evaluation as
/// columns.
#[pyfunction]
fn run_point_overrides<'py>(
    py: Python<'py>,
    mode: &str,
    base: &str,
    overrides: Vec<String>,
    threads: usize,
) -> PyResult<Bound<'py, PyList>> {
    let mode = mode.to_string();
    let base = base.to_string();
    let rows = run_batch(py, None, None, move |cancel, progress| {
        flagellum_core::points::run_point_overrides(&mode, &base, &overrides, threads, cancel, progress)
    })?;
    let json = py.import("json")?;
    let loads = json.getattr("loads")?;
    let list = PyList::empty(py);
    for row in rows {
        list.append(loads.call1((row,))?)?;
    }
    Ok(list)
}

fn bad_override(path: &str, value: &Bound<'_, PyAny>) -> PyErr {
    let shown = value.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
    to_py(CoreError::invalid(
        &format!("overrides[{path}]"),
        shown,
        "a number, a boolean or a string (one per point), or a 1-D float64, int64 or bool array",
    ))
}

/// The values of one override column: a 1-D float64, int64 or bool numpy array (taken as is),
/// or any sequence of Python scalars (bool, int, float, str; kept value by value).
fn override_values(path: &str, values: &Bound<'_, PyAny>) -> PyResult<OverrideValues> {
    if let Ok(a) = values.cast::<PyArray1<f64>>() {
        return Ok(OverrideValues::Float(a.readonly().as_array().iter().copied().collect()));
    }
    if let Ok(a) = values.cast::<PyArray1<i64>>() {
        return Ok(OverrideValues::Int(a.readonly().as_array().iter().copied().collect()));
    }
    if let Ok(a) = values.cast::<PyArray1<bool>>() {
        return Ok(OverrideValues::Bool(a.readonly().as_array().iter().copied().collect()));
    }
    if values.is_instance_of::<PyString>() || values.is_instance_of::<PyDict>() {
        return Err(bad_override(path, values));
    }
    let items = values.try_iter().map_err(|_| bad_override(path, values))?;
    let mut out = Vec::new();
    for item in items {
        let item = item?;
        let value = if let Ok(b) = item.cast::<PyBool>() {
            serde_json::Value::Bool(b.is_true())
        } else if item.is_instance_of::<PyInt>() {
            serde_json::Value::from(item.extract::<i64>().map_err(|_| bad_override(path, &item))?)
        } else if item.is_instance_of::<PyFloat>() {
            let x: f64 = item.extract()?;
            serde_json::Number::from_f64(x).map(serde_json::Value::Number).ok_or_else(|| bad_override(path, &item))?
        } else if let Ok(s) = item.cast::<PyString>() {
            serde_json::Value::String(s.to_str()?.to_string())
        } else if let Ok(x) = item.extract::<f64>() {
            // numpy scalars and other real numbers
            serde_json::Number::from_f64(x).map(serde_json::Value::Number).ok_or_else(|| bad_override(path, &item))?
        } else {
            return Err(bad_override(path, &item));
        };
        out.push(value);
    }
    Ok(OverrideValues::Json(out))
}

/// Strings as Arrow's utf8 layout: (int32 offsets, bytes).
fn utf8<'py, S: AsRef<str>>(py: Python<'py>, what: &str, strings: &[S]) -> PyResult<Bound<'py, PyTuple>> {
    let mut offsets = Vec::with_capacity(strings.len() + 1);
    let mut data = Vec::new();
    offsets.push(0i32);
    for s in strings {
        data.extend_from_slice(s.as_ref().as_bytes());
        let end = i32::try_from(data.len()).map_err(|_| {
            to_py(CoreError::Solver(format!("the {what} column of a batch is over 2 GiB: run smaller chunks")))
        })?;
        offsets.push(end);
    }
    (offsets.into_pyarray(py), data.into_pyarray(py)).into_pyobject(py)
}

/// (values, valid) of a column of optional scalars (`fill` where null).
fn masked<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    column: &[Option<T>],
    fill: T,
) -> PyResult<Bound<'py, PyTuple>> {
    let values: Vec<T> = column.iter().map(|v| v.unwrap_or(fill)).collect();
    let valid: Vec<bool> = column.iter().map(Option::is_some).collect();
    (values.into_pyarray(py), valid.into_pyarray(py)).into_pyobject(py)
}

fn columns_dict(py: Python<'_>, c: PointColumns) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    for (column, data) in c.outputs {
        let value = match data {
            ColumnData::Float(v) => masked(py, &v, f64::NAN)?,
            ColumnData::Int(v) => masked(py, &v, 0)?,
            ColumnData::Bool(v) => masked(py, &v, false)?,
            ColumnData::FloatList(v) => {
                // a null list takes no values: its end is the start of the next
                let mut offsets = Vec::with_capacity(v.len() + 1);
                let mut values = Vec::new();
                offsets.push(0i32);
                for list in &v {
                    values.extend_from_slice(list.as_deref().unwrap_or_default());
                    let end = i32::try_from(values.len()).map_err(|_| {
                        to_py(CoreError::Solver("a list column of a batch is too long: run smaller chunks".into()))
                    })?;
                    offsets.push(end);
                }
                let valid: Vec<bool> = v.iter().map(Option::is_some).collect();
                (offsets.into_pyarray(py), values.into_pyarray(py), valid.into_pyarray(py)).into_pyobject(py)?
            }
        };
        out.set_item(column.name, value)?;
    }
    out.set_item("status", utf8(py, "status", &c.status)?)?;
    out.set_item("message", utf8(py, "message", &c.message)?)?;
    out.set_item("within_validity", masked(py, &c.within_validity, false)?)?;
    out.set_item("model_level", utf8(py, "model_level", &c.model_level)?)?;
    out.set_item("wall_time", c.wall_time.into_pyarray(py))?;
    Ok(out)
}

/// Evaluate `points` design points in `mode` as columns: point `i` is the base model (JSON) with
/// each `(path, values)` of `overrides` set to `values[i]` (a 1-D float64/int64/bool array or a
/// sequence of scalars); each `(i, message)` of `rejected` is a point refused beforehand (status
/// `invalid`). Returns {column: arrays} for the outputs of `output_columns(mode, dof)` — float,
/// int and bool as (values, valid), float_list as (int32 offsets, values, valid) — and `status`
/// and `message` as (int32 offsets, utf-8 bytes), `within_validity` as (values, valid),
/// `model_level` as (int32 offsets, utf-8 bytes; "" for a refused point), `wall_time` as an
/// array. Ctrl-C as for `run_point_overrides`; called from another thread
/// than the main one (where Ctrl-C does not arrive), `cancel` (a `BatchCancel`) stops it, and
/// `progress` (a `BatchProgress`) counts its finished points while it runs.
#[pyfunction]
#[pyo3(signature = (mode, dof, base, points, overrides, rejected, threads, cancel=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn run_point_columns<'py>(
    py: Python<'py>,
    mode: &str,
    dof: u8,
    base: &str,
    points: usize,
    overrides: Vec<(String, Bound<'py, PyAny>)>,
    rejected: Vec<(usize, String)>,
    threads: usize,
    cancel: Option<PyRef<'py, BatchCancel>>,
    progress: Option<PyRef<'py, BatchProgress>>,
) -> PyResult<Bound<'py, PyDict>> {
    let overrides = overrides
        .iter()
        .map(|(path, values)| Ok(Override { path: path.clone(), values: override_values(path, values)? }))
        .collect::<PyResult<Vec<_>>>()?;
    let mode = mode.to_string();
    let base = base.to_string();
    let counter = progress.map(|p| p.done.clone());
    let columns = run_batch(py, cancel.map(|c| c.flag.clone()), counter, move |cancel, progress| {
        flagellum_core::points::run_point_columns(
            &mode, dof, &base, points, &overrides, &rejected, threads, cancel, progress,
        )
    })?;
    columns_dict(py, columns)
}

/// The output columns of `mode` at `dof`: (name, kind, unit) with kind one of float, bool, int,
/// float_list — the row schema of a sweep.
#[pyfunction]
fn output_columns(mode: &str, dof: u8) -> PyResult<Vec<(String, String, String)>> {
    let columns = flagellum_core::points::output_columns(mode, dof).map_err(to_py)?;
    Ok(columns
        .into_iter()
        .map(|c| {
            let kind = serde_json::to_value(c.kind).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
            (c.name.to_string(), kind, c.unit.to_string())
        })
        .collect())
}

/// The point modes and the body freedoms (`dof`) each accepts.
#[pyfunction]
fn point_modes() -> Vec<(&'static str, Vec<u32>)> {
    flagellum_core::points::MODES.iter().map(|(m, d)| (*m, d.iter().map(|&x| u32::from(x)).collect())).collect()
}

/// (name, unit) of every output quantity (SI, angles in rad, "1" dimensionless).
#[pyfunction]
fn units() -> Vec<(&'static str, &'static str)> {
    flagellum_core::units::UNITS.to_vec()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(preset_names, m)?)?;
    m.add_function(wrap_pyfunction!(preset, m)?)?;
    m.add_function(wrap_pyfunction!(normalise_model, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(output_columns, m)?)?;
    m.add_function(wrap_pyfunction!(point_modes, m)?)?;
    m.add_function(wrap_pyfunction!(units, m)?)?;
    m.add_function(wrap_pyfunction!(run_point_overrides, m)?)?;
    m.add_function(wrap_pyfunction!(run_point_columns, m)?)?;
    m.add_class::<BatchCancel>()?;
    m.add_class::<BatchProgress>()?;
    Ok(())
}
