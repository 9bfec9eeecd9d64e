//! Nonlocal Stokes-flow resistance of rigid pieces by regularized Stokeslets.
//!
//! Every rigid piece (a straight segment: a link or the crank; a sphere: the body) is replaced
//! by points carrying regularized Stokeslets (Cortez 2001; Cortez, Fauci & Medovikov 2005):
//! points along a segment's centreline, points on a sphere's surface. The grand mobility of all
//! points, `M` (3N × 3N, symmetric positive definite in free space), maps the point forces on
//! the fluid to the point velocities. For rigid motions the velocities are `K·[V; Ω]`, where `K`
//! (3N × 6n) holds the rigid-body kinematics about each piece's reference point, so the
//! hydrodynamic wrenches on the pieces are
//!
//! ```text
//! [F_k; T_k] = −Σ_l R_kl [V_l; Ω_l],     R = Kᵀ M⁻¹ K  (+ the local spin drag of filaments)
//! ```
//!
//! a dense, symmetric 6n × 6n resistance matrix that contains every hydrodynamic interaction
//! between the pieces (crank, links and body). The reference point of a piece is its centre.
//!
//! # Regularization and spacing (docs/stokeslet.md)
//! * Filaments: ε = √e · a ≈ 1.649 a ([`EpsilonRule::SlenderBody`]). A continuous line of these
//!   regularized Stokeslets reproduces, term by term, the local slender-body operator of a
//!   cylinder of radius a (tangential 2 ln(2ℓ/a) − 1 and normal ln(2ℓ/a) + ½ over 4πμ both match
//!   exactly at ε = a·e^{1/2}); points are spaced h = ε / `points_per_epsilon` (at 1 point per ε
//!   the point sum equals the line integral to ~0.2 %). The spin of a filament about its
//!   own centreline, which centreline Stokeslets cannot carry, is added locally: 4πμa² per unit
//!   length (thesis eq 4.9), as in RFT. Default spacing h = ε/2: doubling the points then
//!   changes a helix's A, B, D by < 1 % (the remaining error is the O(h/L) end effect).
//! * Spheres: `sphere_points` points of a Fibonacci spiral on the surface, mean spacing
//!   h_s = √(4πR²/N), ε_s = h_s/3 (`sphere_epsilon_ratio`). At any fixed ratio ε_s/h_s the
//!   drag converges to 6πμR as O(h_s); at 1/3 both the translational and the rotational drag
//!   are within 1 % from N = 400. Near a wall the O(h_s) error is larger (−5 % at a gap of half
//!   a radius with N = 400), so [`piece_resistance`] removes it by Richardson extrapolation,
//!   R = 2R(N) − R(N/4), at ~10 % extra cost (the coarse solve is 64× cheaper for the sphere).
//! * Points of different ε interact with ε_ij² = (ε_i² + ε_j²)/2, which keeps `M` symmetric.
//!
//! # Walls (approximate where stated)
//! * One plane wall: the exact regularized image system of Ainley et al. (2008)
//!   ([`kernel::wall_image`]): zero velocity on the wall for any ε.
//! * Several walls: the images of every wall are superposed (first reflections only). This is
//!   approximate: the images of one wall violate no-slip on the others at O((size/distance)ⁿ).
//! * A coaxial cylindrical container: each Stokeslet is imaged in the plane tangent to the
//!   cylinder at the point nearest to it (its own nearest wall). Approximate; good where the
//!   distance to the container is small compared with its radius of curvature, and it only
//!   carries the far-field image of the rest of the container.

pub mod helix;
pub mod kernel;
pub mod newton;
pub mod solve;

pub use helix::{helix_resistance, HelixModel, HelixResistance};
pub use solve::{clear_factor_cache, last_reuse};

use crate::error::{check_positive, CoreError, Result};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use rayon::prelude::*;
use std::f64::consts::PI;

/// √e: the ratio ε/a for which a line of regularized Stokeslets matches slender-body theory.
pub const SLENDER_BODY_EPSILON_RATIO: f64 = 1.648_721_270_700_128_1;

/// Upper limit on the number of points (the dense grand mobility grows as N²).
pub const MAX_POINTS: usize = 4000;

/// A no-slip plane wall: a point on it and the normal pointing into the fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// Any point of the wall plane [m].
    pub point: [f64; 3],
    /// Normal pointing into the fluid (need not be unit; must not be zero).
    pub normal: [f64; 3],
}

/// A cylindrical container (fluid inside) coaxial with some axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoaxialCylinder {
    /// A point of the cylinder's axis [m].
    pub axis_point: [f64; 3],
    /// Direction of the axis (must not be zero).
    pub axis: [f64; 3],
    /// Inner radius of the container [m].
    pub radius: f64,
}

/// How the regularization parameter ε of a filament follows from its radius a.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EpsilonRule {
    /// ε = √e·a: slender-body matching (module docs, docs/stokeslet.md). The default.
    SlenderBody,
    /// ε = factor·a.
    RadiusFactor(f64),
}

impl EpsilonRule {
    /// ε [m] for a filament of radius `radius` [m].
    pub fn epsilon(&self, radius: f64) -> Result<f64> {
        match *self {
            EpsilonRule::SlenderBody => Ok(SLENDER_BODY_EPSILON_RATIO * radius),
            EpsilonRule::RadiusFactor(f) => Ok(check_positive("epsilon_factor", f)? * radius),
        }
    }
}

/// Options of the regularized-Stokeslet discretisation.
#[derive(Debug, Clone, PartialEq)]
pub struct StokesletOptions {
    /// ε of filaments from their radius.
    pub epsilon_rule: EpsilonRule,
    /// Filament points per ε of arc length: spacing h = ε / points_per_epsilon. Default 2.
    pub points_per_epsilon: f64,
    /// Points on each sphere's surface (Fibonacci spiral). Default 400.
    pub sphere_points: usize,
    /// ε_s / h_s on spheres (h_s = √(4πR²/N)). Default 1/3.
    pub sphere_epsilon_ratio: f64,
    /// Richardson extrapolation of the sphere's O(h_s) error in [`piece_resistance`]:
    /// R = 2R(N) − R(N/4) (h_s halves from N/4 to N). Default true; needs `sphere_points` ≥ 80.
    pub sphere_extrapolation: bool,
    /// Plane walls (each exact alone; several superposed, approximately).
    pub walls: Vec<Wall>,
    /// A coaxial cylindrical container (approximate nearest-tangent-plane images).
    pub cylinder: Option<CoaxialCylinder>,
}

impl Default for StokesletOptions {
    fn default() -> Self {
        StokesletOptions {
            epsilon_rule: EpsilonRule::SlenderBody,
            points_per_epsilon: 2.0,
            sphere_points: 400,
            sphere_epsilon_ratio: 1.0 / 3.0,
            sphere_extrapolation: true,
            walls: Vec::new(),
            cylinder: None,
        }
    }
}

/// A rigid piece of the swimmer. Its reference point (for the resistance matrix) is its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RigidPiece {
    /// A straight round filament segment (a link, the crank).
    Segment {
        /// Midpoint [m].
        centre: [f64; 3],
        /// Direction along the segment (need not be unit; must not be zero).
        direction: [f64; 3],
        /// Length [m].
        length: f64,
        /// Filament radius a [m].
        radius: f64,
    },
    /// A sphere (the body).
    Sphere {
        /// Centre [m].
        centre: [f64; 3],
        /// Radius [m].
        radius: f64,
    },
}

impl RigidPiece {
    /// The reference point of the piece (its centre) [m].
    pub fn centre(&self) -> [f64; 3] {
        match *self {
            RigidPiece::Segment { centre, .. } | RigidPiece::Sphere { centre, .. } => centre,
        }
    }
}

/// Points, blobs and weights of a discretised set of rigid pieces.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Discretisation {
    /// Stokeslet positions [m].
    pub points: Vec<[f64; 3]>,
    /// Regularization parameter of each point [m].
    pub epsilon: Vec<f64>,
    /// Arc length [m] (filament points) or surface area [m²] (sphere points) each point stands for.
    pub weights: Vec<f64>,
    /// Local unit tangent of filament points (zero for surface points).
    pub tangents: Vec<[f64; 3]>,
    /// Spin drag per unit viscosity, 4πa²·(arc length), of filament points [m³] (zero on spheres).
    pub spin: Vec<f64>,
    /// Index of the piece each point belongs to.
    pub piece: Vec<usize>,
    /// Reference point of each piece [m].
    pub references: Vec<[f64; 3]>,
}

impl Discretisation {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }
    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
    /// Number of rigid pieces.
    pub fn pieces(&self) -> usize {
        self.references.len()
    }
    /// Append a filament point.
    pub fn push_filament_point(
        &mut self,
        x: [f64; 3],
        tangent: [f64; 3],
        ds: f64,
        eps: f64,
        radius: f64,
        piece: usize,
    ) {
        self.points.push(x);
        self.epsilon.push(eps);
        self.weights.push(ds);
        self.tangents.push(tangent);
        self.spin.push(4.0 * PI * radius * radius * ds);
        self.piece.push(piece);
    }
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn finite3(name: &str, a: [f64; 3]) -> Result<Vector3<f64>> {
    if a.iter().all(|x| x.is_finite()) {
        Ok(v3(a))
    } else {
        Err(CoreError::invalid(name, format!("{a:?}"), "three finite numbers"))
    }
}

fn unit(name: &str, a: [f64; 3]) -> Result<Vector3<f64>> {
    let v = finite3(name, a)?;
    let n = v.norm();
    if n > 0.0 {
        Ok(v / n)
    } else {
        Err(CoreError::invalid(name, format!("{a:?}"), "a non-zero vector"))
    }
}

/// Points of a Fibonacci spiral on the unit sphere (nearly uniform, no poles clustering).
pub fn fibonacci_sphere(n: usize) -> Vec<[f64; 3]> {
    let golden = PI * (1.0 + 5f64.sqrt());
    (0..n)
        .map(|i| {
            let t = i as f64 + 0.5;
            let z = 1.0 - 2.0 * t / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * t;
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect()
}

/// The most filament points per ε the resistance takes. Closer points make neighbouring
/// columns of the grand mobility nearly equal: on the thesis's reference helix its condition
/// number is 2e3, 2e6 and 6e11 at 2, 4 and 8 points per ε, and at 16 it is numerically
/// indefinite (the Cholesky factor fails and round-off decides the result; docs/helix-accuracy.md).
pub const MAX_POINTS_PER_EPSILON: f64 = 8.0;

/// `points_per_epsilon` in (0, [`MAX_POINTS_PER_EPSILON`]].
pub(crate) fn check_points_per_epsilon(value: f64) -> Result<()> {
    if !(value.is_finite() && value > 0.0 && value <= MAX_POINTS_PER_EPSILON) {
        return Err(CoreError::invalid(
            "points_per_epsilon",
            value,
            &format!("a number in (0, {MAX_POINTS_PER_EPSILON}]: closer points make the grand mobility near-singular"),
        ));
    }
    Ok(())
}

fn check_options(options: &StokesletOptions) -> Result<()> {
    check_points_per_epsilon(options.points_per_epsilon)?;
    check_positive("sphere_epsilon_ratio", options.sphere_epsilon_ratio)?;
    let min_points = if options.sphere_extrapolation { 80 } else { 20 };
    if options.sphere_points < min_points {
        return Err(CoreError::invalid(
            "sphere_points",
            options.sphere_points,
            &format!("at least {min_points} points on a sphere (80 with sphere_extrapolation)"),
        ));
    }
    options.epsilon_rule.epsilon(1.0)?;
    for w in &options.walls {
        finite3("wall_point", w.point)?;
        unit("wall_normal", w.normal)?;
    }
    if let Some(c) = options.cylinder {
        finite3("cylinder_axis_point", c.axis_point)?;
        unit("cylinder_axis", c.axis)?;
        check_positive("cylinder_radius", c.radius)?;
    }
    Ok(())
}

/// Discretise rigid pieces into regularized-Stokeslet points per `options`.
///
/// Segments get ⌈L/h⌉ points at the midpoints of equal sub-segments (h = ε/points_per_epsilon);
/// spheres get `sphere_points` surface points. Fails on invalid pieces, on a piece that crosses a
/// wall or the container, and on more than [`MAX_POINTS`] points.
pub fn discretise(pieces: &[RigidPiece], options: &StokesletOptions) -> Result<Discretisation> {
    check_options(options)?;
    if pieces.is_empty() {
        return Err(CoreError::invalid("pieces", 0, "at least one rigid piece"));
    }
    let mut d = Discretisation::default();
    for (k, p) in pieces.iter().enumerate() {
        match *p {
            RigidPiece::Segment { centre, direction, length, radius } => {
                let c = finite3("segment_centre", centre)?;
                let t = unit("segment_direction", direction)?;
                check_positive("segment_length", length)?;
                check_positive("segment_radius", radius)?;
                let eps = options.epsilon_rule.epsilon(radius)?;
                let h = eps / options.points_per_epsilon;
                let n = ((length / h) - 1e-9).ceil().max(1.0) as usize;
                if n > MAX_POINTS {
                    return Err(CoreError::invalid("points", n, &format!("at most {MAX_POINTS} points in all")));
                }
                let ds = length / n as f64;
                for i in 0..n {
                    let s = -0.5 * length + (i as f64 + 0.5) * ds;
                    let x = c + t * s;
                    d.push_filament_point([x[0], x[1], x[2]], [t[0], t[1], t[2]], ds, eps, radius, k);
                }
            }
            RigidPiece::Sphere { centre, radius } => {
                let c = finite3("sphere_centre", centre)?;
                check_positive("sphere_radius", radius)?;
                let n = options.sphere_points;
                let area = 4.0 * PI * radius * radius / n as f64;
                let eps = options.sphere_epsilon_ratio * area.sqrt();
                for u in fibonacci_sphere(n) {
                    let x = c + v3(u) * radius;
                    d.points.push([x[0], x[1], x[2]]);
                    d.epsilon.push(eps);
                    d.weights.push(area);
                    d.tangents.push([0.0; 3]);
                    d.spin.push(0.0);
                    d.piece.push(k);
                }
            }
        }
        d.references.push(p.centre());
    }
    if d.len() > MAX_POINTS {
        return Err(CoreError::invalid("points", d.len(), &format!("at most {MAX_POINTS} points in all")));
    }
    check_clearance(pieces, options)?;
    Ok(d)
}

/// Refuse pieces that touch or cross a wall or the container.
fn check_clearance(pieces: &[RigidPiece], options: &StokesletOptions) -> Result<()> {
    // Extreme points of a piece along a unit direction n: (min over the piece of n·x) − radius.
    let min_along = |p: &RigidPiece, n: &Vector3<f64>| -> f64 {
        match *p {
            RigidPiece::Segment { centre, direction, length, radius } => {
                let t = v3(direction).normalize();
                let c = v3(centre);
                let e1 = (c + t * (0.5 * length)).dot(n);
                let e2 = (c - t * (0.5 * length)).dot(n);
                e1.min(e2) - radius
            }
            RigidPiece::Sphere { centre, radius } => v3(centre).dot(n) - radius,
        }
    };
    for (iw, w) in options.walls.iter().enumerate() {
        let n = v3(w.normal).normalize();
        let p0 = v3(w.point).dot(&n);
        for (k, p) in pieces.iter().enumerate() {
            let gap = min_along(p, &n) - p0;
            if gap <= 0.0 {
                return Err(CoreError::invalid(
                    "walls",
                    format!("wall {iw} vs piece {k} (gap {gap:e} m)"),
                    "every piece entirely on the fluid side of every wall (normals point into the fluid)",
                ));
            }
        }
    }
    if let Some(cyl) = options.cylinder {
        let a = v3(cyl.axis).normalize();
        let c0 = v3(cyl.axis_point);
        let radial = |x: Vector3<f64>| {
            let d = x - c0;
            (d - a * d.dot(&a)).norm()
        };
        for (k, p) in pieces.iter().enumerate() {
            let reach = match *p {
                RigidPiece::Segment { centre, direction, length, radius } => {
                    let t = v3(direction).normalize();
                    let c = v3(centre);
                    radial(c + t * (0.5 * length)).max(radial(c - t * (0.5 * length))) + radius
                }
                RigidPiece::Sphere { centre, radius } => radial(v3(centre)) + radius,
            };
            if reach >= cyl.radius {
                return Err(CoreError::invalid(
                    "cylinder_radius",
                    cyl.radius,
                    &format!("a container wider than piece {k}'s radial reach ({reach:e} m)"),
                ));
            }
        }
    }
    Ok(())
}

/// An orthonormal frame whose third axis is `n`: rows e₁, e₂, n.
fn frame(n: &Vector3<f64>) -> Matrix3<f64> {
    let trial = if n[0].abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let e1 = (trial - n * n.dot(&trial)).normalize();
    let e2 = n.cross(&e1);
    Matrix3::from_rows(&[e1.transpose(), e2.transpose(), n.transpose()])
}

/// The flow boundaries, prepared for kernel evaluation.
#[derive(Debug, Clone)]
pub struct Boundaries {
    walls: Vec<(Vector3<f64>, Matrix3<f64>)>,
    cylinder: Option<(Vector3<f64>, Vector3<f64>, f64)>,
}

impl Boundaries {
    /// Prepare the walls and container of `options` (validated).
    pub fn new(options: &StokesletOptions) -> Result<Self> {
        check_options(options)?;
        let walls = options.walls.iter().map(|w| (v3(w.point), frame(&v3(w.normal).normalize()))).collect();
        let cylinder = options.cylinder.map(|c| (v3(c.axis_point), v3(c.axis).normalize(), c.radius));
        Ok(Boundaries { walls, cylinder })
    }

    /// No boundaries (free space).
    pub fn none() -> Self {
        Boundaries { walls: Vec::new(), cylinder: None }
    }

    fn image_in_plane(
        p: &Vector3<f64>,
        q: &Matrix3<f64>,
        x: &Vector3<f64>,
        y: &Vector3<f64>,
        eps2: f64,
    ) -> Matrix3<f64> {
        kernel::wall_image_world(x, y, p, &q.row(2).transpose(), eps2)
    }

    /// 8πμ × the velocity at `x` per unit force at `y` with blob ε² = `eps2`, walls included.
    pub fn kernel(&self, x: &Vector3<f64>, y: &Vector3<f64>, eps2: f64) -> Matrix3<f64> {
        let mut g = kernel::regularized_stokeslet(&(x - y), eps2);
        for (p, q) in &self.walls {
            g += Self::image_in_plane(p, q, x, y, eps2);
        }
        if let Some((c0, a, radius)) = &self.cylinder {
            // Tangent plane of the container nearest to the source y.
            let d = y - c0;
            let axial = a * d.dot(a);
            let mut radial = d - axial;
            if radial.norm() < 1e-12 * radius {
                radial = frame(a).row(0).transpose();
            }
            let e_r = radial.normalize();
            let p = c0 + axial + e_r * *radius;
            let q = frame(&(-e_r));
            g += Self::image_in_plane(&p, &q, x, y, eps2);
        }
        g
    }
}

/// Mobility tensor [m/(N·s)]: velocity at `x` per unit point force at `y`, regularized with `epsilon`
/// [m], in the fluid of viscosity μ with the boundaries of `options`.
pub fn mobility_tensor(
    x: [f64; 3],
    y: [f64; 3],
    epsilon: f64,
    viscosity: f64,
    options: &StokesletOptions,
) -> Result<Matrix3<f64>> {
    check_positive("viscosity", viscosity)?;
    check_positive("epsilon", epsilon)?;
    let b = Boundaries::new(options)?;
    Ok(b.kernel(&finite3("x", x)?, &finite3("y", y)?, epsilon * epsilon) / (8.0 * PI * viscosity))
}

/// 8πμ × the grand mobility (3N × 3N) of the points: built column by column in parallel and
/// symmetrised ((M + Mᵀ)/2; it is already symmetric in free space and with one wall).
pub fn scaled_grand_mobility(d: &Discretisation, boundaries: &Boundaries) -> DMatrix<f64> {
    let n = d.len();
    let n3 = 3 * n;
    let pts: Vec<Vector3<f64>> = d.points.iter().map(|&p| v3(p)).collect();
    let mut data = vec![0.0; n3 * n3];
    data.par_chunks_mut(3 * n3).enumerate().for_each(|(j, chunk)| {
        let y = &pts[j];
        let ej2 = d.epsilon[j] * d.epsilon[j];
        for (i, x) in pts.iter().enumerate() {
            let eps2 = 0.5 * (ej2 + d.epsilon[i] * d.epsilon[i]);
            let g = boundaries.kernel(x, y, eps2);
            for b in 0..3 {
                for a in 0..3 {
                    chunk[b * n3 + 3 * i + a] = g[(a, b)];
                }
            }
        }
    });
    let mut m = DMatrix::from_vec(n3, n3, data);
    if !boundaries.walls.is_empty() || boundaries.cylinder.is_some() {
        let t = m.transpose();
        m += t;
        m *= 0.5;
    }
    m
}

/// Resistance matrix (6n × 6n) of the pieces of a discretisation: [F_k; T_k] = −Σ_l R_kl [V_l; Ω_l],
/// about each piece's reference point, forces and torques exerted by the fluid on the pieces.
///
/// R = Kᵀ M⁻¹ K by a Cholesky factor of M (faer), reusing the leading blocks of the factor of
/// an earlier evaluation on the same thread whose first pieces are bitwise the same
/// ([`solve`]: spheres first, so a body that does not move is factored once); an LU of M when
/// it is not positive definite. Equal to [`resistance_dense`] to round-off.
pub fn resistance(d: &Discretisation, viscosity: f64, options: &StokesletOptions) -> Result<DMatrix<f64>> {
    let boundaries = prepare(d, viscosity, options)?;
    crate::cancel::check()?;
    let r = match solve::scaled_resistance(d, &boundaries) {
        Some(r) => r,
        None => dense_scaled_resistance(d, &boundaries)?,
    };
    crate::cancel::check()?;
    finish(d, viscosity, r)
}

/// [`resistance`] by one dense factor of the whole grand mobility (nalgebra's Cholesky, LU when
/// not positive definite), built in full and symmetrised: the reference path, without reuse.
pub fn resistance_dense(d: &Discretisation, viscosity: f64, options: &StokesletOptions) -> Result<DMatrix<f64>> {
    let boundaries = prepare(d, viscosity, options)?;
    crate::cancel::check()?;
    let r = dense_scaled_resistance(d, &boundaries)?;
    crate::cancel::check()?;
    finish(d, viscosity, r)
}

fn prepare(d: &Discretisation, viscosity: f64, options: &StokesletOptions) -> Result<Boundaries> {
    check_positive("viscosity", viscosity)?;
    if d.is_empty() {
        return Err(CoreError::invalid("points", 0, "at least one point"));
    }
    let n = d.len();
    if [d.epsilon.len(), d.weights.len(), d.tangents.len(), d.spin.len(), d.piece.len()].iter().any(|&l| l != n) {
        return Err(CoreError::invalid("discretisation", "arrays of different lengths", "one entry per point in each"));
    }
    if let Some(&p) = d.piece.iter().find(|&&p| p >= d.pieces()) {
        return Err(CoreError::invalid(
            "piece",
            p,
            &format!("a piece index below {} (the reference points)", d.pieces()),
        ));
    }
    Boundaries::new(options)
}

/// Rigid-body kinematics K (3N × 6n) of the points about their pieces' reference points.
fn kinematics(d: &Discretisation) -> DMatrix<f64> {
    let n = d.len();
    let mut k = DMatrix::zeros(3 * n, 6 * d.pieces());
    for i in 0..n {
        let p = d.piece[i];
        let r = v3(d.points[i]) - v3(d.references[p]);
        for a in 0..3 {
            k[(3 * i + a, 6 * p + a)] = 1.0;
        }
        // Ω × r = −[r]× Ω.
        let skew = [[0.0, r[2], -r[1]], [-r[2], 0.0, r[0]], [r[1], -r[0], 0.0]];
        for a in 0..3 {
            for b in 0..3 {
                k[(3 * i + a, 6 * p + 3 + b)] = skew[a][b];
            }
        }
    }
    k
}

/// Kᵀ (8πμ M)⁻¹ K by one dense nalgebra factor.
fn dense_scaled_resistance(d: &Discretisation, boundaries: &Boundaries) -> Result<DMatrix<f64>> {
    let g = scaled_grand_mobility(d, boundaries);
    crate::cancel::check()?;
    let k = kinematics(d);
    let x = match g.clone().cholesky() {
        Some(ch) => ch.solve(&k),
        None => g.lu().solve(&k).ok_or_else(|| {
            CoreError::Solver(
                "the grand mobility is singular: points of different pieces coincide; \
                 separate the pieces or refine the discretisation"
                    .into(),
            )
        })?,
    };
    Ok(k.transpose() * x)
}

/// 8πμ·`r` plus the local spin drag of filaments, symmetrised and checked.
fn finish(d: &Discretisation, viscosity: f64, mut r: DMatrix<f64>) -> Result<DMatrix<f64>> {
    r *= 8.0 * PI * viscosity;
    // Local spin drag of filaments about their own centreline.
    for i in 0..d.len() {
        if d.spin[i] > 0.0 {
            let t = v3(d.tangents[i]);
            let p = d.piece[i];
            let c = viscosity * d.spin[i];
            for a in 0..3 {
                for b in 0..3 {
                    r[(6 * p + 3 + a, 6 * p + 3 + b)] += c * t[a] * t[b];
                }
            }
        }
    }
    let rt = r.transpose();
    r += rt;
    r *= 0.5;
    if r.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::Solver("the resistance matrix is not finite".into()));
    }
    Ok(r)
}

/// 6n × 6n resistance matrix of `pieces` about their centres: [F_k; T_k] = −Σ_l R_kl [V_l; Ω_l].
///
/// Block (k, l) is 6 × 6: rows F_k (3), T_k (3); columns V_l (3), Ω_l (3). SI units: N·s/m,
/// N·s, N·m·s. All hydrodynamic interactions between the pieces (and with the walls) are in it.
/// With spheres and `sphere_extrapolation`, this is 2R(N) − R(N/4) (module docs).
pub fn piece_resistance(pieces: &[RigidPiece], viscosity: f64, options: &StokesletOptions) -> Result<DMatrix<f64>> {
    check_positive("viscosity", viscosity)?;
    let d = discretise(pieces, options)?;
    let fine = resistance(&d, viscosity, options)?;
    let has_sphere = pieces.iter().any(|p| matches!(p, RigidPiece::Sphere { .. }));
    if !(has_sphere && options.sphere_extrapolation) {
        return Ok(fine);
    }
    let coarse_options = StokesletOptions { sphere_points: options.sphere_points / 4, ..options.clone() };
    let coarse = resistance(&discretise(pieces, &coarse_options)?, viscosity, &coarse_options)?;
    Ok(fine * 2.0 - coarse)
}

/// A rotation of some of the pieces about an axis, for [`piece_resistance_derivative`]: per unit
/// angle, every point x of a piece with `moved[piece]` moves with a × (x − p) (a = `axis`, a unit
/// vector for a derivative per radian; p = `point`).
#[derive(Debug, Clone, PartialEq)]
pub struct PieceRotation {
    /// Rotation axis a.
    pub axis: [f64; 3],
    /// A point p of the axis [m].
    pub point: [f64; 3],
    /// Which pieces turn (one entry per piece).
    pub moved: Vec<bool>,
}

/// The derivative of [`piece_resistance`] along each of `rotations`, applied to the piece twists
/// `v` (6n: [V_k; Ω_k] per piece): (∂R/∂α_c) v, free space only.
///
/// Exact (no finite differences): with w = M⁻¹ K v the point forces of the motion v, ∂(Kᵀ M⁻¹ K) v
/// = ∂Kᵀ w + Kᵀ M⁻¹ (∂K v − ∂M w), from the Cholesky factor of this configuration (the one
/// [`piece_resistance`] just kept on this thread, or a new one) and the analytic derivative of
/// the regularized Stokeslet; plus the turning of the filaments' spin drag, and 2 ∂R(N) − ∂R(N/4)
/// with the sphere's Richardson extrapolation. The cost of all the rotations together is a
/// fraction of one resistance.
pub fn piece_resistance_derivative(
    pieces: &[RigidPiece],
    viscosity: f64,
    options: &StokesletOptions,
    v: &[f64],
    rotations: &[PieceRotation],
) -> Result<Vec<DVector<f64>>> {
    check_positive("viscosity", viscosity)?;
    if !options.walls.is_empty() || options.cylinder.is_some() {
        return Err(CoreError::invalid(
            "walls",
            format!("{} walls, container {}", options.walls.len(), options.cylinder.is_some()),
            "free space (no walls, no container) for the resistance derivative",
        ));
    }
    let np = pieces.len();
    if v.len() != 6 * np {
        return Err(CoreError::invalid("v", v.len(), &format!("6 × {np} piece twist components")));
    }
    if let Some(r) = rotations.iter().find(|r| r.moved.len() != np) {
        return Err(CoreError::invalid("rotations.moved", r.moved.len(), &format!("{np} entries, one per piece")));
    }
    let d = discretise(pieces, options)?;
    let fine = derivative(&d, viscosity, options, v, rotations)?;
    let has_sphere = pieces.iter().any(|p| matches!(p, RigidPiece::Sphere { .. }));
    if !(has_sphere && options.sphere_extrapolation) {
        return Ok(fine);
    }
    let coarse_options = StokesletOptions { sphere_points: options.sphere_points / 4, ..options.clone() };
    let coarse = derivative(&discretise(pieces, &coarse_options)?, viscosity, &coarse_options, v, rotations)?;
    Ok(fine.into_iter().zip(coarse).map(|(f, c)| f * 2.0 - c).collect())
}

/// [`piece_resistance_derivative`] of one discretisation (no extrapolation).
fn derivative(
    d: &Discretisation,
    viscosity: f64,
    options: &StokesletOptions,
    v: &[f64],
    rotations: &[PieceRotation],
) -> Result<Vec<DVector<f64>>> {
    let boundaries = prepare(d, viscosity, options)?;
    crate::cancel::check()?;
    let scaled = solve::scaled_derivative(d, &boundaries, v, rotations).ok_or_else(|| {
        CoreError::Solver("the grand mobility is not positive definite: no resistance derivative".into())
    })?;
    let mut out = Vec::with_capacity(rotations.len());
    for (rot, s) in rotations.iter().zip(scaled) {
        let mut r = DVector::from_vec(s) * (8.0 * PI * viscosity);
        let axis = v3(rot.axis);
        // the spin drag μ s t tᵀ turns with its filament: μ s (δt tᵀ + t δtᵀ) Ω, δt = a × t
        for i in 0..d.len() {
            let p = d.piece[i];
            if d.spin[i] > 0.0 && rot.moved[p] {
                let t = v3(d.tangents[i]);
                let dt = axis.cross(&t);
                let w = Vector3::new(v[6 * p + 3], v[6 * p + 4], v[6 * p + 5]);
                let m = (dt * t.dot(&w) + t * dt.dot(&w)) * (viscosity * d.spin[i]);
                for a in 0..3 {
                    r[6 * p + 3 + a] += m[a];
                }
            }
        }
        if r.iter().any(|x| !x.is_finite()) {
            return Err(CoreError::Solver("the resistance derivative is not finite".into()));
        }
        out.push(r);
    }
    Ok(out)
}

/// The thesis tail with its body (SPEC §1–2), for benchmarks and examples: a sphere of radius
/// `body_radius` at the origin, the 1.118 mm crank from (0, 0, R) tilted 30° from z toward +x,
/// and `n_links` straight links laid as chords of one wave of the right-handed helix of the
/// given geometry about the z axis, starting at θ = 0 at the height of the crank's tip.
pub fn thesis_tail_pieces(
    helix: &crate::design::Helix,
    body_radius: f64,
    crank_length: f64,
    n_links: usize,
) -> Vec<RigidPiece> {
    let a = helix.filament_radius;
    let tilt = 30f64.to_radians();
    let c_dir = [tilt.sin(), 0.0, tilt.cos()];
    let start = [0.0, 0.0, body_radius];
    let mut pieces = vec![
        RigidPiece::Sphere { centre: [0.0; 3], radius: body_radius },
        RigidPiece::Segment {
            centre: [start[0] + 0.5 * crank_length * c_dir[0], 0.0, start[2] + 0.5 * crank_length * c_dir[2]],
            direction: c_dir,
            length: crank_length,
            radius: a,
        },
    ];
    let z0 = start[2] + crank_length * c_dir[2];
    let b = helix.amplitude;
    let lam = helix.wavelength;
    let at = |theta: f64| Vector3::new(b * theta.cos(), b * theta.sin(), z0 + lam * theta / (2.0 * PI));
    for i in 0..n_links {
        let p0 = at(2.0 * PI * i as f64 / n_links as f64);
        let p1 = at(2.0 * PI * (i + 1) as f64 / n_links as f64);
        let c = (p0 + p1) * 0.5;
        let t = p1 - p0;
        pieces.push(RigidPiece::Segment {
            centre: [c[0], c[1], c[2]],
            direction: [t[0], t[1], t[2]],
            length: t.norm(),
            radius: a,
        });
    }
    pieces
}
