//! Rigid-helix propulsion matrix by regularized Stokeslets or RFT.

use crate::errors::run;
use flagellum_core::analytic::rft::Handedness;
use flagellum_core::design::Helix;
use flagellum_core::stokeslet::helix::{helix_resistance_with_shaft, AxialShaft};
use flagellum_core::stokeslet::{CoaxialCylinder, HelixModel, StokesletOptions, Wall};
use flagellum_core::CoreError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A, B, D [N·s/m, N·s, N·m·s] of a rigid helix, the efficiency bound B²/(4AD) and, for
/// `stokeslet`, the discretisation (points, epsilon [m], spacing [m]). `shaft_length` [m] > 0 adds
/// an axial rod of `shaft_radius` [m] (default the filament radius) from z = −shaft_length to the
/// helix's start; `container_radius` [m] puts the helix in a coaxial cylindrical container.
#[pyfunction]
#[pyo3(signature = (*, wavelength, amplitude, filament_radius, axial_length, viscosity=1.0e-3,
    hydrodynamics="stokeslet", handedness="right", points_per_epsilon=2.0, epsilon_factor=None,
    walls=Vec::new(), shaft_length=0.0, shaft_radius=None, container_radius=None))]
#[allow(clippy::too_many_arguments)]
fn helix_resistance<'py>(
    py: Python<'py>,
    wavelength: f64,
    amplitude: f64,
    filament_radius: f64,
    axial_length: f64,
    viscosity: f64,
    hydrodynamics: &str,
    handedness: &str,
    points_per_epsilon: f64,
    epsilon_factor: Option<f64>,
    walls: Vec<([f64; 3], [f64; 3])>,
    shaft_length: f64,
    shaft_radius: Option<f64>,
    container_radius: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let hydrodynamics = hydrodynamics.to_string();
    let handedness = handedness.to_string();
    let r = run(py, move || {
        let model = HelixModel::from_name(&hydrodynamics)?;
        let hand = Handedness::from_name(&handedness)?;
        let mut options = StokesletOptions {
            points_per_epsilon,
            walls: walls.into_iter().map(|(point, normal)| Wall { point, normal }).collect(),
            ..Default::default()
        };
        if let Some(f) = epsilon_factor {
            if !(f.is_finite() && f > 0.0) {
                return Err(CoreError::invalid("epsilon_factor", f, "a finite number > 0"));
            }
            options.epsilon_rule = flagellum_core::stokeslet::EpsilonRule::RadiusFactor(f);
        }
        if let Some(radius) = container_radius {
            if !(radius.is_finite() && radius > 0.0) {
                return Err(CoreError::invalid("container_radius", radius, "a finite number > 0"));
            }
            options.cylinder = Some(CoaxialCylinder { axis_point: [0.0; 3], axis: [0.0, 0.0, 1.0], radius });
        }
        if !(shaft_length.is_finite() && shaft_length >= 0.0) {
            return Err(CoreError::invalid("shaft_length", shaft_length, "a finite number ≥ 0"));
        }
        // A given radius is checked even with no shaft; a zero length adds no points.
        let shaft = (shaft_length > 0.0 || shaft_radius.is_some())
            .then(|| AxialShaft { length: shaft_length, radius: shaft_radius.unwrap_or(filament_radius) });
        let helix = Helix { wavelength, amplitude, filament_radius };
        helix_resistance_with_shaft(&helix, axial_length, shaft, viscosity, model, hand, &options)
    })?;
    let out = PyDict::new(py);
    out.set_item("A", r.a)?;
    out.set_item("B", r.b)?;
    out.set_item("D", r.d)?;
    out.set_item("efficiency_bound", r.efficiency_bound)?;
    out.set_item("points", r.points)?;
    out.set_item("epsilon", r.epsilon)?;
    out.set_item("spacing", r.spacing)?;
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SLENDER_BODY_EPSILON_RATIO", flagellum_core::stokeslet::SLENDER_BODY_EPSILON_RATIO)?;
    m.add_function(wrap_pyfunction!(helix_resistance, m)?)?;
    Ok(())
}
