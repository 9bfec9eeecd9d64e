//! Steady states and continuation (SPEC §6).

use crate::errors::run;
use crate::model::model_arg;
use flagellum_core::steady::{continue_branch, steady as core_steady};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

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
    let value = run(py, move || {
        let s = flagellum_core::steady::steady_with(&model, guess.as_deref(), full_spectrum)?;
        let mut value = serde_json::to_value(&s)
            .map_err(|e| flagellum_core::CoreError::Solver(format!("steady state to JSON: {e}")))?;
        let derivatives = match sensitivities {
            Some(paths) => {
                let mut by_path = serde_json::Map::new();
                for d in flagellum_core::sensitivity::sensitivities(&model, &s, &paths)? {
                    let mut entry = serde_json::Map::new();
                    for (name, v) in d.outputs {
                        entry.insert(name, v.map_or(serde_json::Value::Null, serde_json::Value::from));
                    }
                    entry.insert("joint_angles".into(), serde_json::Value::from(d.joint_angles));
                    by_path.insert(d.path, serde_json::Value::Object(entry));
                }
                serde_json::Value::Object(by_path)
            }
            None => serde_json::Value::Null,
        };
        if let serde_json::Value::Object(map) = &mut value {
            map.insert("sensitivities".into(), derivatives);
        }
        Ok(value)
    })?;
    steady_dict(py, &value)
}

/// The steady state's JSON as a dict, its (re, im) pairs (`eigenvalues`, `floquet_multipliers`)
/// as tuples, the form `SteadyState` keeps them in.
fn steady_dict<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let serde_json::Value::Object(map) = value else {
        return crate::model::to_py_object(py, value);
    };
    let dict = PyDict::new(py);
    for (k, v) in map {
        match (k.as_str(), v) {
            ("eigenvalues" | "floquet_multipliers", serde_json::Value::Array(pairs)) => {
                let list = PyList::empty(py);
                for pair in pairs {
                    let (re, im) = match pair.as_array().map(Vec::as_slice) {
                        Some([re, im]) => (re.as_f64().unwrap_or(f64::NAN), im.as_f64().unwrap_or(f64::NAN)),
                        _ => (f64::NAN, f64::NAN),
                    };
                    list.append(PyTuple::new(py, [re, im])?)?;
                }
                dict.set_item(k, list)?;
            }
            _ => dict.set_item(k, crate::model::to_py_object(py, v)?)?,
        }
    }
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
