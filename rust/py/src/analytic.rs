//! Analytical models (SPEC §7): resistive-force theory, vectorised over ω.

use crate::errors::run;
use flagellum_core::analytic::rft::{Handedness, Motion, RftModel};
use flagellum_core::coefficients::{CoefficientSet, LocalDrag};
use flagellum_core::design::{Fluid, Helix};
use flagellum_core::error::check_finite;
use flagellum_core::CoreError;
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Build the coefficient set from its name and the optional γ / user coefficients.
pub fn coefficient_set(
    name: &str,
    gamma: Option<f64>,
    tangential: Option<f64>,
    normal: Option<f64>,
) -> flagellum_core::Result<CoefficientSet> {
    match name {
        "user" => match (tangential, normal) {
            (Some(t), Some(n)) => Ok(CoefficientSet::User(LocalDrag { tangential: t, normal: n })),
            _ => Err(CoreError::invalid(
                "coefficients",
                "user",
                "both tangential_drag and normal_drag [N·s/m²] when coefficients='user'",
            )),
        },
        "gamma" => Ok(CoefficientSet::Gamma(gamma.unwrap_or(2.0))),
        other => CoefficientSet::from_name(other).map_err(|_| {
            CoreError::invalid("coefficients", other, "one of lighthill, gray-hancock, gamma, brokaw, cox, user")
        }),
    }
}

#[allow(clippy::too_many_arguments)]
fn model(
    wavelength: f64,
    amplitude: f64,
    filament_radius: f64,
    body_radius: f64,
    viscosity: f64,
    density: f64,
    waves: f64,
    coefficients: &str,
    gamma: Option<f64>,
    tangential_drag: Option<f64>,
    normal_drag: Option<f64>,
    handedness: &str,
    eukaryotic: bool,
) -> flagellum_core::Result<RftModel> {
    let m = RftModel {
        helix: Helix::new(wavelength, amplitude, filament_radius)?,
        fluid: Fluid::new(viscosity, density)?,
        body_radius,
        waves,
        coefficients: coefficient_set(coefficients, gamma, tangential_drag, normal_drag)?,
        handedness: Handedness::from_name(handedness)?,
        motion: if eukaryotic { Motion::Eukaryotic } else { Motion::Prokaryotic },
    };
    m.validate()?;
    Ok(m)
}

/// The most rates one analytic call evaluates.
const MAX_OMEGAS: usize = 1_000_000;

/// The rates of an analytic call, bounded before anything is allocated for them.
fn omega_values(omega: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    let n = omega.len()?;
    if n > MAX_OMEGAS {
        return Err(crate::errors::to_py(CoreError::invalid(
            "omega",
            format!("{n} values"),
            &format!("at most {MAX_OMEGAS} rates in one call"),
        )));
    }
    Ok(omega.as_slice()?.to_vec())
}

/// RFT of a rigid helix: a dict of numpy arrays, one value per ω.
#[pyfunction]
#[pyo3(signature = (omega, *, dof, wavelength, amplitude, filament_radius, body_radius, viscosity, density,
    waves=1.0, coefficients="lighthill", gamma=None, tangential_drag=None, normal_drag=None,
    handedness="right", eukaryotic=false))]
#[allow(clippy::too_many_arguments)]
fn rft<'py>(
    py: Python<'py>,
    omega: PyReadonlyArray1<'py, f64>,
    dof: u8,
    wavelength: f64,
    amplitude: f64,
    filament_radius: f64,
    body_radius: f64,
    viscosity: f64,
    density: f64,
    waves: f64,
    coefficients: &str,
    gamma: Option<f64>,
    tangential_drag: Option<f64>,
    normal_drag: Option<f64>,
    handedness: &str,
    eukaryotic: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let omega = omega_values(&omega)?;
    let coefficients = coefficients.to_string();
    let handedness = handedness.to_string();
    let columns = run(py, move || {
        let m = model(
            wavelength,
            amplitude,
            filament_radius,
            body_radius,
            viscosity,
            density,
            waves,
            &coefficients,
            gamma,
            tangential_drag,
            normal_drag,
            &handedness,
            eukaryotic,
        )?;
        for &w in &omega {
            check_finite("omega", w)?;
        }
        let mut cols: Vec<(&'static str, Vec<f64>)> = Vec::new();
        match dof {
            0 => {
                let r: Vec<_> = omega.iter().map(|&w| m.fixed(w)).collect::<Result<_, _>>()?;
                cols.push(("propulsive_force", r.iter().map(|x| x.propulsive_force).collect()));
                cols.push(("motor_torque", r.iter().map(|x| x.motor_torque).collect()));
            }
            2 => {
                let r: Vec<_> = omega.iter().map(|&w| m.free(w)).collect::<Result<_, _>>()?;
                cols.push(("swimming_speed", r.iter().map(|x| x.swimming_speed).collect()));
                cols.push(("body_rotation_rate", r.iter().map(|x| x.body_rotation_rate).collect()));
                cols.push(("propulsive_force", r.iter().map(|x| x.propulsive_force).collect()));
                cols.push(("motor_torque", r.iter().map(|x| x.motor_torque).collect()));
                cols.push(("efficiency", r.iter().map(|x| x.efficiency).collect()));
            }
            other => {
                return Err(CoreError::invalid("dof", other, "0 (body held) or 2 (free along and about the axis)"))
            }
        }
        Ok(cols)
    })?;
    let out = PyDict::new(py);
    for (name, values) in columns {
        out.set_item(name, values.into_pyarray(py))?;
    }
    Ok(out)
}

/// The RFT propulsion matrix: dict with A [N·s/m], B [N·s], D [N·m·s], spin [N·m·s],
/// tangential_drag and normal_drag [N·s/m²].
#[pyfunction]
#[pyo3(signature = (*, wavelength, amplitude, filament_radius, viscosity, density=1000.0, waves=1.0,
    coefficients="lighthill", gamma=None, tangential_drag=None, normal_drag=None, handedness="right"))]
#[allow(clippy::too_many_arguments)]
fn rft_matrix<'py>(
    py: Python<'py>,
    wavelength: f64,
    amplitude: f64,
    filament_radius: f64,
    viscosity: f64,
    density: f64,
    waves: f64,
    coefficients: &str,
    gamma: Option<f64>,
    tangential_drag: Option<f64>,
    normal_drag: Option<f64>,
    handedness: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let coefficients = coefficients.to_string();
    let handedness = handedness.to_string();
    let p = run(py, move || {
        model(
            wavelength,
            amplitude,
            filament_radius,
            1.0,
            viscosity,
            density,
            waves,
            &coefficients,
            gamma,
            tangential_drag,
            normal_drag,
            &handedness,
            false,
        )?
        .propulsion_matrix()
    })?;
    let out = PyDict::new(py);
    out.set_item("A", p.axial_drag)?;
    out.set_item("B", p.coupling)?;
    out.set_item("D", p.rotational_drag)?;
    out.set_item("spin", p.spin_drag)?;
    out.set_item("tangential_drag", p.coefficients.tangential)?;
    out.set_item("normal_drag", p.coefficients.normal)?;
    Ok(out)
}

/// RFT zero-thrust speed ratio U₀/(ωb) for pitch angle β [rad] and drag ratio C_n/C_s.
#[pyfunction]
fn zero_thrust_speed_ratio(pitch_angle: f64, drag_ratio: f64) -> f64 {
    flagellum_core::analytic::rft::zero_thrust_speed_ratio(pitch_angle, drag_ratio)
}

/// Lighthill's helical-Stokeslet model (2 DOF): a dict of numpy arrays, one value per ω.
#[pyfunction]
#[pyo3(signature = (omega, *, wavelength, amplitude, filament_radius, body_radius, viscosity, density,
    waves=1.0, handedness="right", chi=flagellum_core::analytic::lighthill::THESIS_REFERENCE_CHI))]
#[allow(clippy::too_many_arguments)]
fn lighthill<'py>(
    py: Python<'py>,
    omega: PyReadonlyArray1<'py, f64>,
    wavelength: f64,
    amplitude: f64,
    filament_radius: f64,
    body_radius: f64,
    viscosity: f64,
    density: f64,
    waves: f64,
    handedness: &str,
    chi: f64,
) -> PyResult<Bound<'py, PyDict>> {
    use flagellum_core::analytic::lighthill::LighthillModel;
    let omega = omega_values(&omega)?;
    let handedness = handedness.to_string();
    let columns = run(py, move || {
        let m = LighthillModel {
            helix: Helix::new(wavelength, amplitude, filament_radius)?,
            fluid: Fluid::new(viscosity, density)?,
            body_radius,
            waves,
            handedness: Handedness::from_name(&handedness)?,
            chi,
        };
        m.validate()?;
        let r: Vec<_> = omega.iter().map(|&w| m.free(w)).collect::<Result<_, _>>()?;
        let fixed: Vec<f64> = omega.iter().map(|&w| m.fixed_torque(w)).collect::<Result<_, _>>()?;
        let cols: Vec<(&'static str, Vec<f64>)> = vec![
            ("swimming_speed", r.iter().map(|x| x.swimming_speed).collect()),
            ("body_rotation_rate", r.iter().map(|x| x.body_rotation_rate).collect()),
            ("propulsive_force", r.iter().map(|x| x.propulsive_force).collect()),
            ("motor_torque", r.iter().map(|x| x.motor_torque).collect()),
            ("efficiency", r.iter().map(|x| x.efficiency).collect()),
            ("zero_thrust_speed", r.iter().map(|x| x.zero_thrust_speed).collect()),
            ("fixed_motor_torque", fixed),
            ("chi", r.iter().map(|x| x.chi).collect()),
            ("a1", r.iter().map(|x| x.a1).collect()),
        ];
        Ok(cols)
    })?;
    let out = PyDict::new(py);
    for (name, values) in columns {
        out.set_item(name, values.into_pyarray(py))?;
    }
    Ok(out)
}

/// Lighthill's A₁(α) (thesis eq 4.35, α² form), by quadrature.
#[pyfunction]
fn lighthill_a1(py: Python<'_>, alpha: f64) -> PyResult<f64> {
    run(py, move || flagellum_core::analytic::lighthill::a1(alpha))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(lighthill, m)?)?;
    m.add_function(wrap_pyfunction!(lighthill_a1, m)?)?;
    m.add("THESIS_REFERENCE_CHI", flagellum_core::analytic::lighthill::THESIS_REFERENCE_CHI)?;
    m.add_function(wrap_pyfunction!(rft, m)?)?;
    m.add_function(wrap_pyfunction!(rft_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(zero_thrust_speed_ratio, m)?)?;
    Ok(())
}
