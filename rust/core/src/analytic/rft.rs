//! Resistive-force theory for a rigid rotating helix (SPEC §7.1; thesis eqs 4.19–4.29).
//!
//! The helix is described by its propulsion matrix along the axis,
//!
//! ```text
//! A = nΛ (C_n sin²β + C_s cos²β)                              axial drag         [N·s/m]
//! B = nΛ (C_n − C_s) b sinβ cosβ                              coupling           [N·s]
//! D = nΛ b² (C_n cos²β + C_s sin²β) + nΛ·4πμa² cos²β          rotational drag    [N·m·s]
//! ```
//!
//! with β the pitch angle, n the number of waves and Λ the centreline wavelength. The last term
//! of D (`spin`, C*) is the drag of the filament spinning about its own centreline.
//!
//! * 0 DOF (body held): F_R0 = Bω, M_R0 = Dω (prokaryotic) or (D − C*)ω (eukaryotic).
//! * 2 DOF (body free along and about the axis, sphere drag A_b = 6πμR, D_b = 8πμR³): the tail
//!   turns at ω_e = ω − Ω relative to the fluid, U = Bω_e/(A + A_b), and the torque balance is
//!   ω_e (D + D_b − B²/(A + A_b)) = D_b ω (prokaryotic) or (D_b + C*) ω (eukaryotic: the
//!   filament material turns with the body, so its spin drag acts on Ω; this gives eq 4.49's
//!   U_e/U_p = 1 + C*/D_b). F_R = A_b U, M_R = D_b Ω, η = F_R U/(M_R ω).
//!
//! The thesis's printed eq 4.27 and the sign of the spin term in eq 4.29 disagree with its own
//! torque balance; the form above reproduces its eqs 4.19–4.25 and 4.28 and its quoted numbers.

use crate::coefficients::{spin_drag, CoefficientSet, LocalDrag};
use crate::design::{Fluid, Helix};
use crate::error::{check_positive, CoreError, Result};
use std::f64::consts::PI;

/// Sense of the helix (`"right"` or `"left"` in a model).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Handedness {
    /// Right-handed (the thesis's design).
    #[default]
    Right,
    /// Left-handed (mirror image).
    Left,
}

impl Handedness {
    /// +1 for right-handed, −1 for left-handed.
    pub fn sign(self) -> f64 {
        match self {
            Handedness::Right => 1.0,
            Handedness::Left => -1.0,
        }
    }
    /// Parse `right` or `left`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "right" => Ok(Handedness::Right),
            "left" => Ok(Handedness::Left),
            other => Err(CoreError::invalid("handedness", other, "`right` or `left`")),
        }
    }
}

/// How the helical wave is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// A rigid helix turned by a motor (bacterial flagellum).
    Prokaryotic,
    /// A helical wave passed down a filament that does not spin (eukaryotic flagellum).
    Eukaryotic,
}

/// The propulsion matrix of a rigid helix, per SPEC §7.1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropulsionMatrix {
    /// Axial drag A [N·s/m].
    pub axial_drag: f64,
    /// Coupling B [N·s]; signed with the handedness.
    pub coupling: f64,
    /// Rotational drag D including the spin term [N·m·s].
    pub rotational_drag: f64,
    /// The spin term C* = nΛ·4πμa²cos²β [N·m·s].
    pub spin_drag: f64,
    /// The local coefficients used.
    pub coefficients: LocalDrag,
}

/// Inputs of the RFT model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RftModel {
    /// Helix geometry.
    pub helix: Helix,
    /// Fluid.
    pub fluid: Fluid,
    /// Radius of the spherical body [m] (2 DOF only).
    pub body_radius: f64,
    /// Number of waves n (filament length nΛ) [-].
    pub waves: f64,
    /// Coefficient law (`Cox` uses one wave as the element length).
    pub coefficients: CoefficientSet,
    /// Handedness of the helix.
    pub handedness: Handedness,
    /// Prokaryotic (rotation) or eukaryotic (wave).
    pub motion: Motion,
}

/// 0 DOF result at one ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixed {
    /// Axial reaction needed to hold the body, F_R0 [N]; positive = tail pushes forward.
    pub propulsive_force: f64,
    /// Motor torque M_R0 [N·m].
    pub motor_torque: f64,
}

/// 2 DOF result at one ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Free {
    /// Swimming speed U [m/s]; positive toward the body side (forward).
    pub swimming_speed: f64,
    /// Counter-rotation rate of the body Ω [rad/s].
    pub body_rotation_rate: f64,
    /// Drag of the body F_R = 6πμRU, equal to the net thrust of the tail [N].
    pub propulsive_force: f64,
    /// Torque on the body M_R = 8πμR³Ω [N·m], equal to the motor torque.
    pub motor_torque: f64,
    /// η = F_R U/(M_R ω) [-].
    pub efficiency: f64,
}

impl RftModel {
    /// Validate the inputs that the helix and fluid constructors do not cover.
    pub fn validate(&self) -> Result<()> {
        Helix::new(self.helix.wavelength, self.helix.amplitude, self.helix.filament_radius)?;
        Fluid::new(self.fluid.viscosity, self.fluid.density)?;
        check_positive("body_radius", self.body_radius)?;
        check_positive("waves", self.waves)?;
        Ok(())
    }

    /// The propulsion matrix A, B, D.
    pub fn propulsion_matrix(&self) -> Result<PropulsionMatrix> {
        self.validate()?;
        let h = &self.helix;
        let lam_c = h.centreline_wavelength();
        let c = self.coefficients.evaluate(self.fluid.viscosity, h.filament_radius, h.wavelength, lam_c, lam_c)?;
        let beta = h.pitch_angle();
        let (s, co) = beta.sin_cos();
        let length = self.waves * lam_c;
        let b = h.amplitude;
        let spin = length * spin_drag(self.fluid.viscosity, h.filament_radius) * co * co;
        Ok(PropulsionMatrix {
            axial_drag: length * (c.normal * s * s + c.tangential * co * co),
            coupling: self.handedness.sign() * length * (c.normal - c.tangential) * b * s * co,
            rotational_drag: length * b * b * (c.normal * co * co + c.tangential * s * s) + spin,
            spin_drag: spin,
            coefficients: c,
        })
    }

    /// Body held fixed (0 DOF).
    pub fn fixed(&self, omega: f64) -> Result<Fixed> {
        let p = self.propulsion_matrix()?;
        let d = match self.motion {
            Motion::Prokaryotic => p.rotational_drag,
            Motion::Eukaryotic => p.rotational_drag - p.spin_drag,
        };
        Ok(Fixed { propulsive_force: p.coupling * omega, motor_torque: d * omega })
    }

    /// Body free to translate along and turn about the axis (2 DOF).
    pub fn free(&self, omega: f64) -> Result<Free> {
        let p = self.propulsion_matrix()?;
        let mu = self.fluid.viscosity;
        let ab = 6.0 * PI * mu * self.body_radius;
        let db = 8.0 * PI * mu * self.body_radius.powi(3);
        let a_tot = p.axial_drag + ab;
        // every resistance is divided by A + A_b before it is combined, so that no product of two
        // resistances is formed: the speeds do not depend on μ, and this keeps them right for any
        // representable viscosity (B² overflows near μ = 1e155 Pa·s otherwise)
        let coupling = p.coupling / a_tot;
        let denom = (p.rotational_drag + db) / a_tot - coupling * coupling;
        let drive = match self.motion {
            Motion::Prokaryotic => db,
            Motion::Eukaryotic => db + p.spin_drag,
        } / a_tot;
        let omega_e = drive * omega / denom;
        let u = coupling * omega_e;
        let big_omega = omega - omega_e;
        let f = ab * u;
        let m = db * big_omega;
        let efficiency = if omega == 0.0 { 0.0 } else { f * u / (m * omega) };
        Ok(Free { swimming_speed: u, body_rotation_rate: big_omega, propulsive_force: f, motor_torque: m, efficiency })
    }
}

/// RFT zero-thrust speed ratio of a rotating helix, U₀/(ωb) = B/(Ab)
/// = (ρ − 1) sinβ cosβ / (cos²β + ρ sin²β), ρ = C_n/C_s (SPEC §7.2 cross-check).
pub fn zero_thrust_speed_ratio(pitch_angle: f64, drag_ratio: f64) -> f64 {
    let (s, c) = pitch_angle.sin_cos();
    (drag_ratio - 1.0) * s * c / (c * c + drag_ratio * s * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference() -> RftModel {
        RftModel {
            helix: Helix::REFERENCE,
            fluid: Fluid::WATER,
            body_radius: 0.5e-3,
            waves: 1.0,
            coefficients: CoefficientSet::Lighthill,
            handedness: Handedness::Right,
            motion: Motion::Prokaryotic,
        }
    }

    #[test]
    fn thesis_reference_numbers() {
        let m = reference();
        let f0 = m.fixed(PI).unwrap();
        assert!((f0.propulsive_force / 6.43e-9 - 1.0).abs() < 5e-3, "{}", f0.propulsive_force);
        assert!((f0.motor_torque / 1.59e-11 - 1.0).abs() < 5e-3, "{}", f0.motor_torque);
        let f2 = m.free(PI).unwrap();
        assert!((f2.swimming_speed / 1.011e-4 - 1.0).abs() < 3e-3, "{}", f2.swimming_speed);
        assert!((f2.body_rotation_rate / 1.911 - 1.0).abs() < 3e-3, "{}", f2.body_rotation_rate);
        assert!((f2.efficiency / 0.0051 - 1.0).abs() < 2e-2, "{}", f2.efficiency);
    }

    #[test]
    fn eukaryotic_speed_ratio_eq_4_49() {
        let mut m = reference();
        let up = m.free(PI).unwrap().swimming_speed;
        m.motion = Motion::Eukaryotic;
        let ue = m.free(PI).unwrap().swimming_speed;
        let h = Helix::REFERENCE;
        let expected = 1.0
            + h.filament_radius.powi(2) * h.wavelength
                / (2.0 * 0.5e-3f64.powi(3) * (1.0 + 4.0 * PI * PI * (h.amplitude / h.wavelength).powi(2)).sqrt());
        assert!((ue / up - expected).abs() < 1e-12);
        assert!((ue / up - 1.06).abs() < 5e-3);
    }
}
