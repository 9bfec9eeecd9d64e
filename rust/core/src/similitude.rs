//! Dynamic similitude between a system A and a scaled system B (SPEC §8; thesis §4.2.2, §5.1).
//!
//! Buckingham Π with L, ρ, ω repeating: Π₁ = μ/(ρωL²), Π_F = F/(ρω²L⁴), Π_M = M/(ρω²L⁵). Equal
//! Π₁ gives ω_B/ω_A = (ρ_A/ρ_B)(μ_B/μ_A)(L_A/L_B)²; equal Π_F and Π_M give the force and torque
//! ratios F_B/F_A = (ρ_B/ρ_A)(ω_B/ω_A)²(L_B/L_A)⁴ and M_B/M_A = (ρ_B/ρ_A)(ω_B/ω_A)²(L_B/L_A)⁵.

use crate::design::Fluid;
use crate::error::{check_positive, CoreError, Result};
use std::f64::consts::PI;

/// Π₁ = μ/(ρωL²) [-].
pub fn pi_viscous(fluid: &Fluid, omega: f64, length: f64) -> f64 {
    fluid.viscosity / (fluid.density * omega * length * length)
}
/// Π_F = F/(ρω²L⁴) [-].
pub fn pi_force(fluid: &Fluid, omega: f64, length: f64, force: f64) -> f64 {
    force / (fluid.density * omega * omega * length.powi(4))
}
/// Π_M = M/(ρω²L⁵) [-].
pub fn pi_torque(fluid: &Fluid, omega: f64, length: f64, torque: f64) -> f64 {
    torque / (fluid.density * omega * omega * length.powi(5))
}

/// Ratios between a system A and its model B at `scale` = L_B/L_A.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similitude {
    /// L_B/L_A [-].
    pub scale: f64,
    /// ω_B/ω_A [-].
    pub omega_ratio: f64,
    /// F_B/F_A [-].
    pub force_ratio: f64,
    /// M_B/M_A [-].
    pub torque_ratio: f64,
}

/// Compute the similitude ratios.
pub fn similitude(fluid_a: &Fluid, fluid_b: &Fluid, scale: f64) -> Result<Similitude> {
    check_positive("scale", scale)?;
    Fluid::new(fluid_a.viscosity, fluid_a.density)?;
    Fluid::new(fluid_b.viscosity, fluid_b.density)?;
    let omega_ratio = (fluid_a.density / fluid_b.density) * (fluid_b.viscosity / fluid_a.viscosity) / (scale * scale);
    let force_ratio = (fluid_b.density / fluid_a.density) * omega_ratio * omega_ratio * scale.powi(4);
    let torque_ratio = force_ratio * scale;
    for (name, ratio) in [("ω_B/ω_A", omega_ratio), ("F_B/F_A", force_ratio), ("M_B/M_A", torque_ratio)] {
        if !(ratio.is_finite() && ratio > 0.0) {
            return Err(CoreError::invalid(
                "scale",
                crate::error::number(scale),
                &format!(
                    "a scale L_B/L_A whose ratios are representable numbers ({name} = {ratio:e} over- or underflows \
                     with these fluids)"
                ),
            ));
        }
    }
    Ok(Similitude { scale, omega_ratio, force_ratio, torque_ratio })
}

/// Shell Tellus 100 at 20 °C, the thesis's test-bench oil (ρ = 875 kg/m³, μ = 0.299 Pa·s).
pub const TELLUS_100: Fluid = Fluid { viscosity: 0.299, density: 875.0 };

/// Gear ratio G_r of the thesis's test-bench gearbox.
pub const BENCH_GEAR_RATIO: f64 = 64.0;

/// Motor speed [rpm] of the bench to the small system's tail rate ω_A [rad/s] (eq 5.16):
/// ω_B = rpm/60/G_r·2π, ω_A = ω_B/(ω_B/ω_A).
pub fn motor_speed_to_omega(motor_rpm: f64, gear_ratio: f64, omega_ratio: f64) -> Result<f64> {
    check_positive("gear_ratio", gear_ratio)?;
    check_positive("omega_ratio", omega_ratio)?;
    Ok(motor_rpm / 60.0 / gear_ratio * 2.0 * PI / omega_ratio)
}

/// Unit scaling the thesis used in ADAMS (Table A.1): multiply an SI value by these to get the
/// ADAMS value. Order: length, force, torque, density, viscosity.
pub const ADAMS_SCALING: [(&str, f64); 5] =
    [("length", 1e3), ("force", 1e3), ("torque", 1e6), ("density", 1e-9), ("viscosity", 1e-3)];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_bench_ratios() {
        let s = similitude(&Fluid::WATER, &TELLUS_100, 20.0).unwrap();
        assert!((s.omega_ratio - 0.854).abs() < 5e-4);
        assert!((s.force_ratio - 102_173.0).abs() < 1.0);
        assert!((s.torque_ratio - 2_043_451.0).abs() < 2.0);
    }
}
