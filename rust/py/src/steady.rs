//! Steady states and continuation (SPEC §6).

use crate::errors::run;
use crate::model::model_arg;
use flagellum_core::steady::{continue_branch, steady as core_steady};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Steady state of a model (a `CoreModel`, or model JSON) from its start position or `guess`;
/// returns the result as JSON.
#[pyfunction]
#[pyo3(signature = (text, guess=None))]
fn steady(py: Python<'_>, text: &Bound<'_, PyAny>, guess: Option<Vec<f64>>) -> PyResult<String> {
    let model = model_arg(text)?;
    run(py, move || {
        let s = core_steady(&model, guess.as_deref())?;
        Ok(serde_json::to_string(&s).unwrap_or_default())
    })
}

/// Steady state of a model (a `CoreModel`, or model JSON) as a dict: the fields of the JSON
/// that `steady` returns, without the text in between; with `full_spectrum` every eigenvalue
/// even where a certificate decides the stability; and `sensitivities`: None, or with
/// `sensitivities` (dotted paths) {path: {output: d output/d field, "joint_angles": [...]}} at
/// the fixed point (`flagellum_core::sensitivity`).
#[pyfunction]
#[pyo3(signature = (model, guess=None, sensitivities=None, full_spectrum=false))]
fn steady_state<'py>(
    py: Python<'py>,
    model: &Bound<'_, PyAny>,
    guess: Option<Vec<f64>>,
    sensitivities: Option<Vec<String>>,
    full_spectrum: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let model = model_arg(model)?;
    let (state, derivatives) = run(py, move || {
        let s = flagellum_core::steady::steady_with(&model, guess.as_deref(), full_spectrum)?;
        let d = match sensitivities {
            Some(paths) => Some(flagellum_core::sensitivity::sensitivities(&model, &s, &paths)?),
            None => None,
        };
        Ok((s, d))
    })?;
    // straight into Python objects: (re, im) pairs become tuples, None stays None
    let dict = pythonize::pythonize(py, &state)
        .map_err(|e| crate::errors::InternalError::new_err(format!("steady state to Python: {e}")))?
        .cast_into::<PyDict>()
        .map_err(|_| crate::errors::InternalError::new_err("steady state to Python: not a dict"))?;
    let by_path = match derivatives {
        None => py.None().into_bound(py),
        Some(list) => {
            let by_path = PyDict::new(py);
            for d in list {
                let entry = PyDict::new(py);
                for (name, v) in d.outputs {
                    entry.set_item(name, v)?;
                }
                entry.set_item("joint_angles", d.joint_angles)?;
                by_path.set_item(d.path, entry)?;
            }
            by_path.into_any()
        }
    };
    dict.set_item("sensitivities", by_path)?;
    Ok(dict.into_any())
}

/// Pseudo-arclength continuation of a model (a `CoreModel`, or model JSON) in `param` from
/// `start` to `stop`; returns the branch as JSON.
#[pyfunction]
#[pyo3(signature = (text, param, start, stop, max_points=2000, max_step=0.02, guess=None))]
fn continue_branch_json(
    py: Python<'_>,
    text: &Bound<'_, PyAny>,
    param: &str,
    start: f64,
    stop: f64,
    max_points: usize,
    max_step: f64,
    guess: Option<Vec<f64>>,
) -> PyResult<String> {
    let model = model_arg(text)?;
    let param = param.to_string();
    run(py, move || {
        let b = continue_branch(&model, &param, start, stop, max_points, max_step, guess.as_deref())?;
        Ok(serde_json::to_string(&b).unwrap_or_default())
    })
}

/// Joint rates q̇(q) [rad/s] in the frame turning with the tail (set-ups invariant under rotation
/// about the motor axis only): the right-hand side whose zeros `steady` finds, exposed so that
/// other integrators and solvers can be checked against the core.
#[pyfunction]
fn rotating_frame_rates(py: Python<'_>, text: &Bound<'_, PyAny>, joint_angles: Vec<f64>) -> PyResult<Vec<f64>> {
    let model = model_arg(text)?;
    run(py, move || {
        let residual = flagellum_core::steady::Residual::new(&model)?;
        if joint_angles.len() != residual.start().len() {
            return Err(flagellum_core::CoreError::invalid(
                "joint_angles",
                joint_angles.len(),
                &format!("{} joint coordinates", residual.start().len()),
            ));
        }
        residual.rates(&joint_angles)
    })
}

/// The scalar model fields a branch can be continued in.
#[pyfunction]
fn continuation_parameters() -> Vec<&'static str> {
    flagellum_core::steady::CONTINUATION_PARAMETERS.to_vec()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(continuation_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(rotating_frame_rates, m)?)?;
    m.add_function(wrap_pyfunction!(steady, m)?)?;
    m.add_function(wrap_pyfunction!(steady_state, m)?)?;
    m.add_function(wrap_pyfunction!(continue_branch_json, m)?)?;
    Ok(())
}
