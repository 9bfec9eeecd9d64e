//! The lumped-link simulator (SPEC §2–§5), presets, and batches of design points.

use crate::errors::{run, to_py};
use flagellum_core::model::Model;
use flagellum_core::simulate::{simulate as core_simulate, Simulation};
use flagellum_core::{presets, CoreError};
use numpy::ndarray::{Array2, Array3};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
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

/// Run a batch on a worker thread while this thread polls for Ctrl-C (which cancels the points
/// not yet started and re-raises KeyboardInterrupt); rows come back as Python dicts.
fn run_batch<'py, F>(py: Python<'py>, work: F) -> PyResult<Bound<'py, PyList>>
where
    F: FnOnce(&Arc<AtomicBool>, &AtomicUsize) -> flagellum_core::Result<Vec<String>> + Send,
{
    let cancel = Arc::new(AtomicBool::new(false));
    let progress = AtomicUsize::new(0);
    let rows = std::thread::scope(|scope| -> PyResult<Vec<String>> {
        let (tx, rx) = mpsc::channel();
        let rx = std::sync::Mutex::new(rx);
        let cancel_ref = &cancel;
        let progress_ref = &progress;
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
                Ok(Ok(Ok(rows))) => return Ok(rows),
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
    })?;
    let json = py.import("json")?;
    let loads = json.getattr("loads")?;
    let list = PyList::empty(py);
    for row in rows {
        list.append(loads.call1((row,))?)?;
    }
    Ok(list)
}

/// Evaluate many design points (`mode` = simulate | steady | rft | lighthill) on `threads`
/// threads, every point given as dotted-path overrides (a JSON object each) of one base model
/// (JSON), applied in parallel in the core; returns one dict of summary outputs per point (with
/// `status`, `message`, `within_validity`, `wall_time`). Ctrl-C stops the points (running ones at
/// their next check) and raises KeyboardInterrupt.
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
    run_batch(py, move |cancel, progress| {
        flagellum_core::points::run_point_overrides(&mode, &base, &overrides, threads, cancel, progress)
    })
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
    Ok(())
}
