//! `flagellum._core`: the Python binding of flagellum-core.
//!
//! It only converts: arguments are extracted and checked into owned Rust values while the GIL is
//! held, the work runs with the GIL released, and results come back as plain Python objects and
//! numpy arrays. Errors map once to the exception classes in [`errors`]; a panic in the core is
//! caught and raised as `flagellum.InternalError`, never as `BaseException`.

use pyo3::prelude::*;

/// The extension's allocator (Python's own objects keep Python's).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod analytic;
mod design;
mod errors;
mod model;
mod resistance;
mod similitude;
mod simulate;
mod steady;

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    model::register(m)?;
    design::register(m)?;
    analytic::register(m)?;
    similitude::register(m)?;
    resistance::register(m)?;
    simulate::register(m)?;
    steady::register(m)?;
    Ok(())
}
