//! Resistance of links, the crank and the body (SPEC §4.1–§4.3), with plane-wall and coaxial
//! container corrections (SPEC §4.2, Brennen & Winet).
//!
//! A straight link of length L, radius a and unit tangent t moving with centre velocity v and
//! angular velocity w feels the wrench [F; M] = −R [v; w] with
//!
//! ```text
//! R_FF = L (K_s t tᵀ + K_n (I − t tᵀ))
//! R_MM = 4πμa²L t tᵀ                     (spin, both applications)
//!      + K_n L³/12 (I − t tᵀ)            (`integrated` only)
//! ```
//!
//! Walls subtract from the logarithmic denominators of the law (C_s = 2πμ/den_s,
//! C_n = 4πμ/den_n): a side wall at distance h removes 3L/(16h) from den_s and 3L/(4h) from
//! den_n, a bottom wall 3L/(8h) from both. The terms of several walls add. The correction applies
//! to `cox`, `lighthill` and `gray-hancock` (their coefficients have this form); `gamma`, `brokaw`
//! and `user` are refused with walls by [`crate::model::Model::validate`]. The correction is
//! far-field: a denominator below half of its free-space value is reported as wall contact.

use crate::coefficients::{spin_drag, CoefficientSet, LocalDrag};
use crate::model::{Application, WallKind};
use nalgebra::Vector3;
use std::f64::consts::PI;

/// A plane wall with unit normal into the fluid, or the coaxial container.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Boundary {
    /// Plane through `point` with unit `normal` into the fluid.
    Plane {
        /// A point on the plane [m].
        point: Vector3<f64>,
        /// Unit normal into the fluid.
        normal: Vector3<f64>,
        /// Side or bottom wall.
        kind: WallKind,
    },
    /// Cylinder of `radius` [m] about the world z axis (a side wall).
    Cylinder {
        /// Radius [m].
        radius: f64,
    },
}

impl Boundary {
    /// Distance h [m] of `point` from the boundary (negative: outside the fluid) and its kind.
    pub fn distance(&self, point: &Vector3<f64>) -> (f64, WallKind) {
        match self {
            Boundary::Plane { point: p0, normal, kind } => ((point - p0).dot(normal), *kind),
            Boundary::Cylinder { radius } => (radius - (point.x * point.x + point.y * point.y).sqrt(), WallKind::Side),
        }
    }

    /// ∇h of [`Boundary::distance`] at `point`: the normal of a plane, −(x, y, 0)/ρ for the
    /// container (0 on its axis, where h is not differentiable).
    pub fn distance_gradient(&self, point: &Vector3<f64>) -> Vector3<f64> {
        match self {
            Boundary::Plane { normal, .. } => *normal,
            Boundary::Cylinder { .. } => {
                let rho = (point.x * point.x + point.y * point.y).sqrt();
                if rho > 0.0 {
                    Vector3::new(-point.x / rho, -point.y / rho, 0.0)
                } else {
                    Vector3::zeros()
                }
            }
        }
    }
}

/// Gradients of the local drag coefficients (per unit length, scale applied) with respect to
/// the piece centre [N·s/m³] (see [`PieceDrag::local_with_gradient`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DragGradient {
    /// ∂K_s/∂c.
    pub tangential: Vector3<f64>,
    /// ∂K_n/∂c.
    pub normal: Vector3<f64>,
}

/// Wall contact: a corrected denominator fell below half its free value (or h ≤ 0).
#[derive(Debug, Clone, PartialEq)]
pub struct WallContact {
    /// Description naming the wall and the distance.
    pub message: String,
}

/// Free-space coefficients and spin drag of one straight piece, before wall corrections.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PieceDrag {
    /// Length L [m].
    pub length: f64,
    /// Free-space local drag per unit length (with the global scale applied).
    pub free: LocalDrag,
    /// Spin drag about the axis, per unit spin rate [N·m·s] (4πμa²L).
    pub spin: f64,
    /// Viscosity μ [Pa·s] (to recover denominators).
    pub viscosity: f64,
    /// The global scale factor (kept separately so that denominators are scale-free).
    pub scale: f64,
}

impl PieceDrag {
    /// Build from the law (the model must be validated: the law's coefficients are positive).
    pub fn new(
        law: &CoefficientSet,
        viscosity: f64,
        radius: f64,
        wavelength: f64,
        centreline_wavelength: f64,
        length: f64,
        scale: f64,
    ) -> crate::Result<Self> {
        let free = law.evaluate(viscosity, radius, wavelength, centreline_wavelength, length)?;
        Ok(PieceDrag { length, free, spin: spin_drag(viscosity, radius) * length, viscosity, scale })
    }

    /// Local drag at a centre `centre` with the walls `boundaries` (wall terms added to the
    /// denominators; scale applied).
    pub fn local(&self, centre: &Vector3<f64>, boundaries: &[Boundary]) -> Result<LocalDrag, WallContact> {
        if boundaries.is_empty() {
            return Ok(self.free.scaled(self.scale));
        }
        self.local_with_gradient(centre, boundaries).map(|(drag, _)| drag)
    }

    /// [`PieceDrag::local`] and the gradient of the two coefficients with respect to the centre:
    /// with den = den₀ − Σ_b w_b L/h_b (w_b = 3/16 or 3/4 on the tangential and normal side-wall
    /// terms, 3/8 on both bottom-wall terms) and K = 2πμ/den (resp. 4πμ/den),
    /// ∂K/∂c = −(K/den) Σ_b w_b L/h_b² ∇h_b, with ∇h = n for a plane and −(x, y, 0)/ρ for the
    /// container (taken as 0 on its axis, ρ = 0) [N·s/m³]. Zero without boundaries.
    pub fn local_with_gradient(
        &self,
        centre: &Vector3<f64>,
        boundaries: &[Boundary],
    ) -> Result<(LocalDrag, DragGradient), WallContact> {
        if boundaries.is_empty() {
            return Ok((self.free.scaled(self.scale), DragGradient::default()));
        }
        let den_s0 = 2.0 * PI * self.viscosity / self.free.tangential;
        let den_n0 = 4.0 * PI * self.viscosity / self.free.normal;
        let (mut ds, mut dn) = (0.0, 0.0);
        // ∂(ds)/∂c and ∂(dn)/∂c
        let (mut gs, mut gn) = (Vector3::zeros(), Vector3::zeros());
        let l = self.length;
        for (index, b) in boundaries.iter().enumerate() {
            let (h, kind) = b.distance(centre);
            if h <= 0.0 {
                return Err(WallContact { message: format!("link centre at h = {h:.4e} m from wall {index}") });
            }
            let (ws, wn) = match kind {
                WallKind::Side => (3.0 / 16.0, 3.0 / 4.0),
                WallKind::Bottom => (3.0 / 8.0, 3.0 / 8.0),
            };
            ds += ws * l / h;
            dn += wn * l / h;
            let grad_h = b.distance_gradient(centre);
            gs -= ws * l / (h * h) * grad_h;
            gn -= wn * l / (h * h) * grad_h;
        }
        let den_s = den_s0 - ds;
        let den_n = den_n0 - dn;
        if den_s < 0.5 * den_s0 || den_n < 0.5 * den_n0 {
            return Err(WallContact {
                message: format!(
                    "wall correction outside its far-field validity (denominators {den_s:.3}/{den_s0:.3} tangential, \
                     {den_n:.3}/{den_n0:.3} normal, below half the free value) at link centre ({:.4e}, {:.4e}, {:.4e}) m",
                    centre.x, centre.y, centre.z
                ),
            });
        }
        let drag = LocalDrag {
            tangential: self.scale * 2.0 * PI * self.viscosity / den_s,
            normal: self.scale * 4.0 * PI * self.viscosity / den_n,
        };
        // K = C/den: ∂K = −(K/den) ∂den = (K/den) ∂(ds)
        let gradient = DragGradient { tangential: drag.tangential / den_s * gs, normal: drag.normal / den_n * gn };
        Ok((drag, gradient))
    }

    /// The four scalars of the 6×6 resistance R = [[α I + β ttᵀ, 0], [0, γ I + δ ttᵀ]] for local
    /// drag `drag`: force part α = K_n L, β = (K_s − K_n) L; moment part from spin and (for
    /// `integrated`) K_n L³/12.
    pub fn resistance(&self, drag: &LocalDrag, application: Application) -> LinkResistance {
        let l = self.length;
        let rot = match application {
            Application::Centroid => 0.0,
            Application::Integrated => drag.normal * l.powi(3) / 12.0,
        };
        LinkResistance {
            force_isotropic: drag.normal * l,
            force_axial: (drag.tangential - drag.normal) * l,
            moment_isotropic: rot,
            moment_axial: self.spin * self.scale - rot,
        }
    }
}

impl PieceDrag {
    /// The change of the four resistance scalars for a change (`d_tangential`, `d_normal`) of the
    /// local coefficients (the resistance is affine in them; the spin drag does not change).
    pub fn resistance_change(&self, d_tangential: f64, d_normal: f64, application: Application) -> LinkResistance {
        let l = self.length;
        let rot = match application {
            Application::Centroid => 0.0,
            Application::Integrated => d_normal * l.powi(3) / 12.0,
        };
        LinkResistance {
            force_isotropic: d_normal * l,
            force_axial: (d_tangential - d_normal) * l,
            moment_isotropic: rot,
            moment_axial: -rot,
        }
    }
}

/// R = [[α I + β ttᵀ, 0], [0, γ I + δ ttᵀ]] of a straight piece (see [`PieceDrag::resistance`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkResistance {
    /// α = K_n L [N·s/m].
    pub force_isotropic: f64,
    /// β = (K_s − K_n) L [N·s/m].
    pub force_axial: f64,
    /// γ [N·m·s].
    pub moment_isotropic: f64,
    /// δ [N·m·s].
    pub moment_axial: f64,
}

/// 6×6 resistance of a sphere of radius `radius` [m]: 6πμR and 8πμR³ on the diagonal.
pub fn sphere_resistance(viscosity: f64, radius: f64) -> nalgebra::SMatrix<f64, 6, 6> {
    let mut r = nalgebra::SMatrix::<f64, 6, 6>::zeros();
    for i in 0..3 {
        r[(i, i)] = 6.0 * PI * viscosity * radius;
        r[(i + 3, i + 3)] = 8.0 * PI * viscosity * radius.powi(3);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_wall_percentages_of_spec_4_2() {
        // L = 14.76 mm, a = 1.2 mm: side K_s +2.52 %, K_n +6.60 %; bottom K_s +1.62 %, K_n +1.01 %.
        let piece = PieceDrag::new(&CoefficientSet::Cox, 0.299, 1.2e-3, 0.1, 0.118, 14.76e-3, 1.0).unwrap();
        let side =
            [Boundary::Plane { point: Vector3::new(-66.2e-3, 0.0, 0.0), normal: Vector3::x(), kind: WallKind::Side }];
        let bottom = [Boundary::Plane {
            point: Vector3::new(0.0, 0.0, 204.5e-3),
            normal: -Vector3::z(),
            kind: WallKind::Bottom,
        }];
        let c = Vector3::zeros();
        let s = piece.local(&c, &side).unwrap();
        let b = piece.local(&c, &bottom).unwrap();
        let pct = |x: f64, y: f64| 100.0 * (x / y - 1.0);
        assert!((pct(s.tangential, piece.free.tangential) - 2.52).abs() < 0.01);
        assert!((pct(s.normal, piece.free.normal) - 6.60).abs() < 0.01);
        assert!((pct(b.tangential, piece.free.tangential) - 1.62).abs() < 0.01);
        assert!((pct(b.normal, piece.free.normal) - 1.01).abs() < 0.01);
    }

    #[test]
    fn the_wall_gradient_equals_central_differences() {
        // a side plane, a bottom plane and the container, a centre near all three
        let piece = PieceDrag::new(&CoefficientSet::Cox, 0.299, 1.2e-3, 0.1, 0.118, 14.76e-3, 1.3).unwrap();
        let walls = [
            Boundary::Plane {
                point: Vector3::new(-30e-3, 0.0, 0.0),
                normal: Vector3::new(1.0, 0.2, 0.0).normalize(),
                kind: WallKind::Side,
            },
            Boundary::Plane { point: Vector3::new(0.0, 0.0, 60e-3), normal: -Vector3::z(), kind: WallKind::Bottom },
            Boundary::Cylinder { radius: 50e-3 },
        ];
        let c = Vector3::new(5e-3, -8e-3, 20e-3);
        let (drag, grad) = piece.local_with_gradient(&c, &walls).unwrap();
        assert_eq!(drag, piece.local(&c, &walls).unwrap());
        let h = 1e-6;
        for i in 0..3 {
            let e = Vector3::ith(i, h);
            let (p, m) = (piece.local(&(c + e), &walls).unwrap(), piece.local(&(c - e), &walls).unwrap());
            let fd_s = (p.tangential - m.tangential) / (2.0 * h);
            let fd_n = (p.normal - m.normal) / (2.0 * h);
            let scale_s = grad.tangential.amax();
            let scale_n = grad.normal.amax();
            assert!(scale_s > 0.0 && scale_n > 0.0);
            assert!(
                (fd_s - grad.tangential[i]).abs() < 1e-6 * scale_s,
                "K_s {i}: {fd_s:e} vs {:e}",
                grad.tangential[i]
            );
            assert!((fd_n - grad.normal[i]).abs() < 1e-6 * scale_n, "K_n {i}: {fd_n:e} vs {:e}", grad.normal[i]);
        }
        // free space: no gradient
        let (_, free) = piece.local_with_gradient(&c, &[]).unwrap();
        assert_eq!(free, DragGradient::default());
    }

    #[test]
    fn close_wall_is_contact() {
        let piece = PieceDrag::new(&CoefficientSet::Cox, 1e-3, 0.06e-3, 5e-3, 5.9e-3, 0.738e-3, 1.0).unwrap();
        let wall = [Boundary::Plane { point: Vector3::new(0.0, 0.0, 0.0), normal: Vector3::x(), kind: WallKind::Side }];
        assert!(piece.local(&Vector3::new(0.3e-3, 0.0, 0.0), &wall).is_err());
        assert!(piece.local(&Vector3::new(0.1, 0.0, 0.0), &wall).is_ok());
    }
}
