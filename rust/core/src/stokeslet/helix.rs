//! The propulsion matrix of a rigid helix by regularized Stokeslets or by RFT.
//!
//! For a helix about the z axis, the force and torque of the fluid along the axis are
//!
//! ```text
//! F = −A·U + B·ω,     T = B·U − D·ω
//! ```
//!
//! with the sign conventions of [`crate::analytic::rft`] (SPEC §5, §7.1): B > 0 for a
//! right-handed helix, ω > 0 in the design sense. From the 6 × 6 resistance matrix R about a
//! point on the axis (`[F; T] = −R [V; Ω]`), A = R_{Fz,Vz}, D = R_{Tz,Ωz}, B = −R_{Fz,Ωz}.

use super::{resistance, Discretisation, StokesletOptions};
use crate::analytic::rft::{Handedness, Motion, RftModel};
use crate::coefficients::CoefficientSet;
use crate::design::{Fluid, Helix};
use crate::error::{check_non_negative, check_positive, CoreError, Result};
use std::f64::consts::PI;

/// Which model computes the propulsion matrix A, B, D of a rigid helix (the simulator's own
/// choice of local or nonlocal drag is [`crate::model::Hydrodynamics`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HelixModel {
    /// Regularized Stokeslets along the centreline (nonlocal, converging).
    Stokeslet,
    /// RFT with Lighthill's coefficients.
    RftLighthill,
    /// RFT with Gray & Hancock's coefficients.
    RftGrayHancock,
    /// RFT with Cox's coefficients (one wave as element length).
    Cox,
}

impl HelixModel {
    /// Parse `stokeslet`, `rft-lighthill`, `rft-gray-hancock` or `cox`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "stokeslet" => Ok(HelixModel::Stokeslet),
            "rft-lighthill" => Ok(HelixModel::RftLighthill),
            "rft-gray-hancock" => Ok(HelixModel::RftGrayHancock),
            "cox" => Ok(HelixModel::Cox),
            other => Err(CoreError::invalid(
                "hydrodynamics",
                other,
                "one of stokeslet, rft-lighthill, rft-gray-hancock, cox",
            )),
        }
    }
}

/// Propulsion matrix of a rigid helix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HelixResistance {
    /// Axial drag A [N·s/m].
    pub a: f64,
    /// Coupling B [N·s]; positive for a right-handed helix.
    pub b: f64,
    /// Axial rotational drag D [N·m·s], including the filament's spin drag.
    pub d: f64,
    /// Upper bound of the propulsive efficiency, B²/(4AD) [-].
    pub efficiency_bound: f64,
    /// Stokeslet points used (None for RFT).
    pub points: Option<usize>,
    /// Regularization parameter ε [m] (None for RFT).
    pub epsilon: Option<f64>,
    /// Arc-length spacing of the points [m] (None for RFT).
    pub spacing: Option<f64>,
}

/// A straight round rod on the helix axis (a driving shaft), from z = −`length` to z = 0, where
/// the helix starts; it turns and translates with the helix as one rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxialShaft {
    /// Length of the rod along the axis [m] (0: no rod).
    pub length: f64,
    /// Radius of the rod [m]; below the helix radius less the filament radius.
    pub radius: f64,
}

impl AxialShaft {
    fn check(&self, helix: &Helix) -> Result<()> {
        check_non_negative("shaft_length", self.length)?;
        check_positive("shaft_radius", self.radius)?;
        let limit = helix.amplitude - helix.filament_radius;
        if self.radius >= limit {
            return Err(CoreError::invalid(
                "shaft_radius",
                self.radius,
                &format!("a value below amplitude − filament_radius ({limit:e} m), clear of the helix"),
            ));
        }
        Ok(())
    }
}

/// Points along the centreline of a helix about the z axis, from z = 0 to z = `axial_length`:
/// x = (b cos θ, ±b sin θ, λθ/2π) (+ right-handed), at the midpoints of equal arc-length pieces.
pub fn helix_discretisation(
    helix: &Helix,
    axial_length: f64,
    handedness: Handedness,
    options: &StokesletOptions,
) -> Result<Discretisation> {
    helix_discretisation_with_shaft(helix, axial_length, None, handedness, options)
}

/// [`helix_discretisation`] followed, with a `shaft` of non-zero length, by the points of the
/// rod on the axis from z = −length to 0: ⌈length/h_s⌉ midpoints of equal pieces, h_s =
/// ε_s/points_per_epsilon with ε_s from the rod's radius by the same ε rule, spin drag
/// 4πa_s² per length. All points belong to one rigid piece about the origin.
pub fn helix_discretisation_with_shaft(
    helix: &Helix,
    axial_length: f64,
    shaft: Option<AxialShaft>,
    handedness: Handedness,
    options: &StokesletOptions,
) -> Result<Discretisation> {
    let h = Helix::new(helix.wavelength, helix.amplitude, helix.filament_radius)?;
    check_positive("axial_length", axial_length)?;
    super::check_points_per_epsilon(options.points_per_epsilon)?;
    if let Some(s) = shaft {
        s.check(&h)?;
    }
    let eps = options.epsilon_rule.epsilon(h.filament_radius)?;
    let arc = axial_length / h.alpha();
    let n = ((arc * options.points_per_epsilon / eps) - 1e-9).ceil() as usize;
    if n < 4 {
        return Err(CoreError::invalid(
            "points_per_epsilon",
            options.points_per_epsilon,
            "enough points (≥ 4) on the helix",
        ));
    }
    let shaft_points = match shaft {
        Some(s) if s.length > 0.0 => {
            let eps_s = options.epsilon_rule.epsilon(s.radius)?;
            let count = ((s.length * options.points_per_epsilon / eps_s) - 1e-9).ceil().max(1.0);
            if count > super::MAX_POINTS as f64 {
                return Err(CoreError::invalid("points", count, &format!("at most {} points", super::MAX_POINTS)));
            }
            Some((s, eps_s, count as usize))
        }
        _ => None,
    };
    let total = n + shaft_points.map_or(0, |p| p.2);
    if total > super::MAX_POINTS {
        return Err(CoreError::invalid("points", total, &format!("at most {} points", super::MAX_POINTS)));
    }
    let ds = arc / n as f64;
    let turns = axial_length / h.wavelength;
    let sign = handedness.sign();
    let (b, lam) = (h.amplitude, h.wavelength);
    let mut d = Discretisation::default();
    for i in 0..n {
        let theta = 2.0 * PI * turns * (i as f64 + 0.5) / n as f64;
        let x = [b * theta.cos(), sign * b * theta.sin(), lam * theta / (2.0 * PI)];
        let t = [-b * theta.sin(), sign * b * theta.cos(), lam / (2.0 * PI)];
        let tn = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        d.push_filament_point(x, [t[0] / tn, t[1] / tn, t[2] / tn], ds, eps, h.filament_radius, 0);
    }
    if let Some((s, eps_s, count)) = shaft_points {
        let dz = s.length / count as f64;
        for i in 0..count {
            let z = -s.length + (i as f64 + 0.5) * dz;
            d.push_filament_point([0.0, 0.0, z], [0.0, 0.0, 1.0], dz, eps_s, s.radius, 0);
        }
    }
    d.references.push([0.0, 0.0, 0.0]);
    Ok(d)
}

/// A, B, D of a rigid helix of `axial_length` [m] in a fluid of `viscosity` [Pa·s].
///
/// `Stokeslet`: the helix (about the z axis from the origin, walls and container of `options`
/// included) is discretised by [`helix_discretisation`]; the resistance about the origin gives
/// A, B, D. RFT models use [`RftModel::propulsion_matrix`] with waves = axial_length/wavelength
/// (plane walls ignored).
pub fn helix_resistance(
    helix: &Helix,
    axial_length: f64,
    viscosity: f64,
    hydrodynamics: HelixModel,
    handedness: Handedness,
    options: &StokesletOptions,
) -> Result<HelixResistance> {
    helix_resistance_with_shaft(helix, axial_length, None, viscosity, hydrodynamics, handedness, options)
}

/// [`helix_resistance`] of the helix joined to an axial `shaft` (one rigid body; Stokeslets
/// only, by [`helix_discretisation_with_shaft`]). `None` or a zero length is the bare helix,
/// bit for bit. The RFT models refuse a shaft of non-zero length and a container.
pub fn helix_resistance_with_shaft(
    helix: &Helix,
    axial_length: f64,
    shaft: Option<AxialShaft>,
    viscosity: f64,
    hydrodynamics: HelixModel,
    handedness: Handedness,
    options: &StokesletOptions,
) -> Result<HelixResistance> {
    check_positive("viscosity", viscosity)?;
    check_positive("axial_length", axial_length)?;
    let helix = Helix::new(helix.wavelength, helix.amplitude, helix.filament_radius)?;
    if let Some(s) = shaft {
        s.check(&helix)?;
    }
    let (a, b, d, info) = match hydrodynamics {
        HelixModel::Stokeslet => {
            let disc = helix_discretisation_with_shaft(&helix, axial_length, shaft, handedness, options)?;
            check_walls(&disc, options)?;
            let r = resistance(&disc, viscosity, options)?;
            let info = (disc.len(), disc.epsilon[0], disc.weights[0]);
            (r[(2, 2)], -r[(2, 5)], r[(5, 5)], Some(info))
        }
        other => {
            if let Some(s) = shaft.filter(|s| s.length > 0.0) {
                return Err(CoreError::invalid(
                    "shaft_length",
                    s.length,
                    "0 with the RFT models (a shaft needs stokeslet)",
                ));
            }
            if let Some(c) = options.cylinder {
                return Err(CoreError::invalid(
                    "cylinder_radius",
                    c.radius,
                    "no container with the RFT models (a container needs stokeslet)",
                ));
            }
            let coefficients = match other {
                HelixModel::RftLighthill => CoefficientSet::Lighthill,
                HelixModel::RftGrayHancock => CoefficientSet::GrayHancock,
                _ => CoefficientSet::Cox,
            };
            let m = RftModel {
                helix,
                fluid: Fluid { viscosity, density: Fluid::WATER.density },
                body_radius: 1.0,
                waves: axial_length / helix.wavelength,
                coefficients,
                handedness,
                motion: Motion::Prokaryotic,
            };
            let p = m.propulsion_matrix()?;
            (p.axial_drag, p.coupling, p.rotational_drag, None)
        }
    };
    Ok(HelixResistance {
        a,
        b,
        d,
        efficiency_bound: b * b / (4.0 * a * d),
        points: info.map(|i| i.0),
        epsilon: info.map(|i| i.1),
        spacing: info.map(|i| i.2),
    })
}

/// Refuse a helix (and shaft) whose filament touches or crosses a wall or the container. The
/// radius of each point is recovered from its spin drag, 4πa²·ds.
fn check_walls(d: &Discretisation, options: &StokesletOptions) -> Result<()> {
    let radius = |i: usize| (d.spin[i] / (4.0 * PI * d.weights[i])).sqrt();
    for (iw, w) in options.walls.iter().enumerate() {
        let norm = (w.normal[0].powi(2) + w.normal[1].powi(2) + w.normal[2].powi(2)).sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(CoreError::invalid("wall_normal", format!("{:?}", w.normal), "a non-zero vector"));
        }
        let gap = d
            .points
            .iter()
            .enumerate()
            .map(|(k, x)| (0..3).map(|i| (x[i] - w.point[i]) * w.normal[i] / norm).sum::<f64>() - radius(k))
            .fold(f64::INFINITY, f64::min);
        if gap <= 0.0 {
            return Err(CoreError::invalid(
                "walls",
                format!("wall {iw} (gap {gap:e} m)"),
                "the helix (along +z from the origin) entirely on the fluid side of every wall",
            ));
        }
    }
    if let Some(c) = options.cylinder {
        let norm = (c.axis[0].powi(2) + c.axis[1].powi(2) + c.axis[2].powi(2)).sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(CoreError::invalid("cylinder_axis", format!("{:?}", c.axis), "a non-zero vector"));
        }
        check_positive("cylinder_radius", c.radius)?;
        let axis = [c.axis[0] / norm, c.axis[1] / norm, c.axis[2] / norm];
        let reach = d
            .points
            .iter()
            .enumerate()
            .map(|(k, x)| {
                let r = [x[0] - c.axis_point[0], x[1] - c.axis_point[1], x[2] - c.axis_point[2]];
                let along = r[0] * axis[0] + r[1] * axis[1] + r[2] * axis[2];
                let radial = (0..3).map(|i| (r[i] - along * axis[i]).powi(2)).sum::<f64>().sqrt();
                radial + radius(k)
            })
            .fold(0.0, f64::max);
        if reach >= c.radius {
            return Err(CoreError::invalid(
                "cylinder_radius",
                c.radius,
                &format!("a container wider than the helix's radial reach ({reach:e} m)"),
            ));
        }
    }
    Ok(())
}
