//! Regularized-Stokeslet resistance: closed forms, classical wall results, convergence, symmetry.

use flagellum_core::analytic::rft::Handedness;
use flagellum_core::design::Helix;
use flagellum_core::stokeslet::kernel::{oseen, regularized_stokeslet, wall_image};
use flagellum_core::stokeslet::*;
use flagellum_core::CoreError;
use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};
use std::f64::consts::{LN_2, PI};

const MU: f64 = 1.0e-3;

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

fn sphere(centre: [f64; 3], radius: f64) -> RigidPiece {
    RigidPiece::Sphere { centre, radius }
}

fn segment(centre: [f64; 3], direction: [f64; 3], length: f64, radius: f64) -> RigidPiece {
    RigidPiece::Segment { centre, direction, length, radius }
}

#[test]
fn single_stokeslet_self_mobility_and_far_field() {
    let eps = 0.3;
    let mu = 2.0;
    let o = StokesletOptions::default();
    // Self-mobility: 1/(4πμε) I.
    let m = mobility_tensor([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], eps, mu, &o).unwrap();
    assert!((m - Matrix3::identity() / (4.0 * PI * mu * eps)).norm() < 1e-15);
    // Closed form at r = 2ε along x: u_x = (r² + 2ε² + r²)/(r² + ε²)^{3/2}/(8πμ), u_y = (r² + 2ε²)/(...).
    let r: f64 = 2.0 * eps;
    let m = mobility_tensor([r, 0.0, 0.0], [0.0; 3], eps, mu, &o).unwrap();
    let den = (r * r + eps * eps).powf(1.5) * 8.0 * PI * mu;
    assert!(rel(m[(0, 0)], (2.0 * r * r + 2.0 * eps * eps) / den) < 1e-14);
    assert!(rel(m[(1, 1)], (r * r + 2.0 * eps * eps) / den) < 1e-14);
    assert!(m[(0, 1)].abs() < 1e-18);
    // Far field: the Oseen tensor with a relative error O(ε²/r²).
    for &d in &[10.0, 100.0, 1000.0] {
        let x = Vector3::new(0.3, -0.5, 0.8).normalize() * d * eps;
        let g = regularized_stokeslet(&x, eps * eps);
        let s = oseen(&x);
        let err = (g - s).norm() / s.norm();
        assert!(err < 2.0 / (d * d), "r/ε = {d}: {err}");
    }
}

#[test]
fn wall_image_cancels_on_the_wall_and_is_reciprocal() {
    let y = Vector3::new(0.3, -0.2, 0.7);
    for &eps in &[0.05, 0.3, 1.0] {
        let e2 = eps * eps;
        for x in [Vector3::new(1.0, 2.0, 0.0), Vector3::new(-0.5, 0.1, 0.0), Vector3::new(0.3, -0.2, 0.0)] {
            let u = regularized_stokeslet(&(x - y), e2) + wall_image(&x, &y, e2);
            assert!(u.norm() < 1e-13, "ε = {eps}: {u}");
        }
        let x = Vector3::new(0.5, 0.4, 1.2);
        let gxy = regularized_stokeslet(&(x - y), e2) + wall_image(&x, &y, e2);
        let gyx = regularized_stokeslet(&(y - x), e2) + wall_image(&y, &x, e2);
        assert!((gxy - gyx.transpose()).norm() < 1e-12);
    }
    // A tilted wall through the public API: zero velocity on it.
    let n = [0.2, -0.4, 1.0];
    let wall = Wall { point: [0.1, 0.2, -0.3], normal: n };
    let o = StokesletOptions { walls: vec![wall], ..Default::default() };
    let nv = Vector3::from(n).normalize();
    let t = nv.cross(&Vector3::x()).normalize();
    let on_wall = Vector3::new(0.1, 0.2, -0.3) + t * 0.7 + nv.cross(&t) * -0.4;
    let m = mobility_tensor([on_wall[0], on_wall[1], on_wall[2]], [0.5, 0.1, 0.9], 0.2, 1.0, &o).unwrap();
    assert!(m.norm() < 1e-14, "{m}");
}

#[test]
fn sphere_translation_and_rotation_within_one_percent() {
    let a = 0.5e-3;
    let o = StokesletOptions { sphere_extrapolation: false, ..Default::default() };
    let r = piece_resistance(&[sphere([0.0; 3], a)], MU, &o).unwrap();
    let exact_t = 6.0 * PI * MU * a;
    let exact_r = 8.0 * PI * MU * a.powi(3);
    for i in 0..3 {
        assert!(rel(r[(i, i)], exact_t) < 0.01, "translation {}", r[(i, i)] / exact_t);
        assert!(rel(r[(3 + i, 3 + i)], exact_r) < 0.01, "rotation {}", r[(3 + i, 3 + i)] / exact_r);
    }
    // Extrapolated (the default): closer still.
    let r = piece_resistance(&[sphere([0.0; 3], a)], MU, &StokesletOptions::default()).unwrap();
    assert!(rel(r[(0, 0)], exact_t) < 0.003, "{}", r[(0, 0)] / exact_t);
    assert!(rel(r[(3, 3)], exact_r) < 0.003, "{}", r[(3, 3)] / exact_r);
    // No translation-rotation coupling for a sphere about its centre.
    assert!(r[(0, 4)].abs() < 1e-3 * (exact_t * exact_r).sqrt());
}

#[test]
fn straight_rod_against_slender_body_theory() {
    // Slender-body theory for a rod of length L, radius a (Cox 1970; Batchelor 1970 to O(1/ln²)):
    // axial 2πμL/(ln(L/a) − 3/2 + ln 2), normal 4πμL/(ln(L/a) − 1/2 + ln 2). The neglected terms
    // are O(1/ln³(L/a)), so the agreement must improve as the rod gets more slender.
    let a = 1.0e-5;
    let mut last = (f64::INFINITY, f64::INFINITY);
    for &ratio in &[100.0, 400.0, 1000.0] {
        let l = ratio * a;
        let o = StokesletOptions { points_per_epsilon: 1.0, ..Default::default() };
        let r = piece_resistance(&[segment([0.0; 3], [0.0, 0.0, 1.0], l, a)], MU, &o).unwrap();
        let axial = 2.0 * PI * MU * l / ((l / a).ln() - 1.5 + LN_2);
        let normal = 4.0 * PI * MU * l / ((l / a).ln() - 0.5 + LN_2);
        let (ea, en) = (rel(r[(2, 2)], axial), rel(r[(0, 0)], normal));
        assert!(ea < 0.025 && en < 0.015, "L/a = {ratio}: axial {ea}, normal {en}");
        assert!(ea < last.0 && en < last.1, "no convergence with slenderness at L/a = {ratio}");
        last = (ea, en);
    }
    assert!(last.0 < 0.01 && last.1 < 0.005, "{last:?}");
}

fn faxen_parallel(h_over_a: f64) -> f64 {
    let x = 1.0 / h_over_a;
    1.0 / (1.0 - 9.0 / 16.0 * x + x.powi(3) / 8.0 - 45.0 / 256.0 * x.powi(4) - x.powi(5) / 16.0)
}

fn brenner_perpendicular(h_over_a: f64) -> f64 {
    let al = h_over_a.acosh();
    let mut s = 0.0;
    for k in 1..400 {
        let n = k as f64;
        if (2.0 * n + 1.0) * al > 600.0 {
            break; // the terms have vanished (and sinh would overflow)
        }
        s += n * (n + 1.0) / ((2.0 * n - 1.0) * (2.0 * n + 3.0))
            * ((2.0 * ((2.0 * n + 1.0) * al).sinh() + (2.0 * n + 1.0) * (2.0 * al).sinh())
                / (4.0 * ((n + 0.5) * al).sinh().powi(2) - (2.0 * n + 1.0).powi(2) * al.sinh().powi(2))
                - 1.0);
    }
    4.0 / 3.0 * al.sinh() * s
}

#[test]
fn sphere_near_a_plane_wall_faxen_and_brenner() {
    // Brenner (1961), his table: α = 0.5 (h/a = cosh 0.5) gives 9.2518.
    assert!((brenner_perpendicular(0.5f64.cosh()) - 9.2518).abs() < 1e-3);
    let a = 1.0;
    for &gap in &[0.5, 1.0, 2.0] {
        let h = a + gap;
        let o = StokesletOptions {
            walls: vec![Wall { point: [0.0, 0.0, -h], normal: [0.0, 0.0, 1.0] }],
            ..Default::default()
        };
        let r = piece_resistance(&[sphere([0.0; 3], a)], 1.0, &o).unwrap();
        let par = r[(0, 0)] / (6.0 * PI * a);
        let perp = r[(2, 2)] / (6.0 * PI * a);
        assert!(rel(par, faxen_parallel(h / a)) < 0.02, "gap/a {gap}: parallel {par} vs {}", faxen_parallel(h / a));
        assert!(
            rel(perp, brenner_perpendicular(h / a)) < 0.02,
            "gap/a {gap}: {perp} vs {}",
            brenner_perpendicular(h / a)
        );
        assert!(rel(r[(1, 1)], r[(0, 0)]) < 1e-2);
    }
}

#[test]
fn walls_are_validated() {
    let zero = StokesletOptions { walls: vec![Wall { point: [0.0; 3], normal: [0.0; 3] }], ..Default::default() };
    let e = piece_resistance(&[sphere([0.0, 0.0, 2.0], 1.0)], MU, &zero).unwrap_err();
    assert!(matches!(e, CoreError::InvalidParameter { ref name, .. } if name == "wall_normal"), "{e:?}");
    let crossing =
        StokesletOptions { walls: vec![Wall { point: [0.0; 3], normal: [0.0, 0.0, 1.0] }], ..Default::default() };
    let e = piece_resistance(&[sphere([0.0, 0.0, 0.5], 1.0)], MU, &crossing).unwrap_err();
    assert!(matches!(e, CoreError::InvalidParameter { ref name, .. } if name == "walls"), "{e:?}");
    let e = piece_resistance(&[segment([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 3.0, 0.01)], MU, &crossing).unwrap_err();
    assert!(matches!(e, CoreError::InvalidParameter { ref name, .. } if name == "walls"), "{e:?}");
    let few = StokesletOptions { sphere_points: 10, ..Default::default() };
    let e = piece_resistance(&[sphere([0.0; 3], 1.0)], MU, &few).unwrap_err();
    assert!(matches!(e, CoreError::InvalidParameter { ref name, .. } if name == "sphere_points"), "{e:?}");
    let e = piece_resistance(&[segment([0.0; 3], [0.0; 3], 1.0, 0.01)], MU, &Default::default()).unwrap_err();
    assert!(matches!(e, CoreError::InvalidParameter { ref name, .. } if name == "segment_direction"), "{e:?}");
    let e = piece_resistance(&[sphere([0.0; 3], 1.0)], -1.0, &Default::default()).unwrap_err();
    assert!(matches!(e, CoreError::InvalidParameter { ref name, .. } if name == "viscosity"), "{e:?}");
    let cyl = StokesletOptions {
        cylinder: Some(CoaxialCylinder { axis_point: [0.0; 3], axis: [0.0, 0.0, 1.0], radius: 1.5 }),
        ..Default::default()
    };
    let e = piece_resistance(&[sphere([1.0, 0.0, 0.0], 1.0)], MU, &cyl).unwrap_err();
    assert!(matches!(e, CoreError::InvalidParameter { ref name, .. } if name == "cylinder_radius"), "{e:?}");
}

#[test]
fn container_and_several_walls_increase_drag() {
    let p = [sphere([0.0; 3], 1.0)];
    let free = piece_resistance(&p, 1.0, &Default::default()).unwrap();
    let one = StokesletOptions {
        walls: vec![Wall { point: [0.0, 0.0, -3.0], normal: [0.0, 0.0, 1.0] }],
        ..Default::default()
    };
    let two = StokesletOptions {
        walls: vec![one.walls[0], Wall { point: [0.0, 0.0, 3.0], normal: [0.0, 0.0, -1.0] }],
        ..Default::default()
    };
    let r1 = piece_resistance(&p, 1.0, &one).unwrap();
    let r2 = piece_resistance(&p, 1.0, &two).unwrap();
    assert!(free[(0, 0)] < r1[(0, 0)] && r1[(0, 0)] < r2[(0, 0)]);
    // Symmetric channel: no net z-x coupling, equal parallel drags.
    assert!(r2[(2, 0)].abs() < 1e-2 * r2[(0, 0)]);
    let cyl = StokesletOptions {
        cylinder: Some(CoaxialCylinder { axis_point: [0.0; 3], axis: [0.0, 0.0, 1.0], radius: 4.0 }),
        ..Default::default()
    };
    let rc = piece_resistance(&p, 1.0, &cyl).unwrap();
    assert!(rc[(0, 0)] > free[(0, 0)] && rc[(2, 2)] > free[(2, 2)]);
}

fn reference_abd(points_per_epsilon: f64, handedness: Handedness) -> HelixResistance {
    let o = StokesletOptions { points_per_epsilon, ..Default::default() };
    helix_resistance(&Helix::REFERENCE, 5.0e-3, MU, HelixModel::Stokeslet, handedness, &o).unwrap()
}

#[test]
fn reference_helix_converges_on_doubling_the_points() {
    let coarse = reference_abd(2.0, Handedness::Right);
    let fine = reference_abd(4.0, Handedness::Right);
    assert_eq!(coarse.points, Some(120));
    for (c, f, what) in [(coarse.a, fine.a, "A"), (coarse.b, fine.b, "B"), (coarse.d, fine.d, "D")] {
        assert!(rel(c, f) < 0.01, "{what}: {c} vs {f}");
    }
    assert!(coarse.a > 0.0 && coarse.b > 0.0 && coarse.d > 0.0);
    assert!(coarse.efficiency_bound > 0.0 && coarse.efficiency_bound < 0.25);
}

#[test]
fn handedness_flips_b_only() {
    let r = reference_abd(2.0, Handedness::Right);
    let l = reference_abd(2.0, Handedness::Left);
    assert!(rel(r.a, l.a) < 1e-10 && rel(r.d, l.d) < 1e-10);
    assert!(rel(r.b, -l.b) < 1e-10);
    assert!(r.b > 0.0);
    // RFT has the same signs.
    let o = StokesletOptions::default();
    let rft = helix_resistance(&Helix::REFERENCE, 5e-3, MU, HelixModel::RftLighthill, Handedness::Right, &o).unwrap();
    assert!(rft.b > 0.0 && rft.points.is_none());
}

#[test]
fn omega_reversal_reverses_thrust() {
    // Force along the axis −A·U + B·ω is odd in ω at U = 0 (a rigid, linear Stokes problem).
    let p = reference_abd(2.0, Handedness::Right);
    let thrust = |w: f64| p.b * w;
    assert_eq!(thrust(-PI), -thrust(PI));
    // And from the full matrix: the wrench of −Ω is minus the wrench of Ω.
    let d = helix::helix_discretisation(&Helix::REFERENCE, 5e-3, Handedness::Right, &Default::default()).unwrap();
    let r = resistance(&d, MU, &Default::default()).unwrap();
    let w = nalgebra::DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0, 0.0, -PI]);
    let f1 = -&r * &w;
    let f2 = -&r * (-&w);
    assert!((&f1 + &f2).norm() < 1e-25);
    // Design-sense rotation of a right-handed helix (−ω e_z): the fluid pushes it along −z
    // (toward the body), with magnitude Bω.
    assert!(f1[2] < 0.0 && rel(-f1[2], p.b * PI) < 1e-9, "F_z = {}", f1[2]);
}

fn block_rotation(q: &Matrix3<f64>, n: usize) -> DMatrix<f64> {
    let mut b = DMatrix::zeros(6 * n, 6 * n);
    for k in 0..2 * n {
        for i in 0..3 {
            for j in 0..3 {
                b[(3 * k + i, 3 * k + j)] = q[(i, j)];
            }
        }
    }
    b
}

#[test]
fn rigid_motion_of_the_whole_set_up_moves_the_result_only() {
    let h = Helix::REFERENCE;
    let all = thesis_tail_pieces(&h, 0.5e-3, 1.118e-3, 8);
    let links: Vec<RigidPiece> = all[1..].to_vec();
    let o = StokesletOptions::default();
    let r0 = piece_resistance(&links, MU, &o).unwrap();
    let q = *Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(0.3, -1.0, 0.5)), 0.7).matrix();
    let shift = Vector3::new(1e-3, -2e-3, 0.5e-3);
    let moved: Vec<RigidPiece> = links
        .iter()
        .map(|p| match *p {
            RigidPiece::Segment { centre, direction, length, radius } => {
                let c = q * Vector3::from(centre) + shift;
                let t = q * Vector3::from(direction);
                segment([c[0], c[1], c[2]], [t[0], t[1], t[2]], length, radius)
            }
            s => s,
        })
        .collect();
    let r1 = piece_resistance(&moved, MU, &o).unwrap();
    let b = block_rotation(&q, links.len());
    let expected = &b * &r0 * b.transpose();
    assert!((&r1 - &expected).norm() < 1e-9 * r0.norm(), "{}", (&r1 - &expected).norm() / r0.norm());
    // Translation of the whole assembly with its body: unchanged, also beside a wall it moves along.
    let wall = StokesletOptions {
        walls: vec![Wall { point: [0.0, -1.5e-3, 0.0], normal: [0.0, 1.0, 0.0] }],
        ..Default::default()
    };
    let ra = piece_resistance(&all, MU, &wall).unwrap();
    let shifted: Vec<RigidPiece> = all
        .iter()
        .map(|p| match *p {
            RigidPiece::Segment { centre, direction, length, radius } => {
                segment([centre[0] + 2e-3, centre[1], centre[2] - 1e-3], direction, length, radius)
            }
            RigidPiece::Sphere { centre, radius } => sphere([centre[0] + 2e-3, centre[1], centre[2] - 1e-3], radius),
        })
        .collect();
    let rb = piece_resistance(&shifted, MU, &wall).unwrap();
    assert!((&ra - &rb).norm() < 1e-9 * ra.norm());
    // Symmetric, positive definite.
    assert!((&ra - ra.transpose()).norm() < 1e-12 * ra.norm());
    assert!(ra.clone().cholesky().is_some());
}

#[test]
fn nonlocal_helix_approaches_rft_trends_and_departs_for_tight_helices() {
    let o = StokesletOptions::default();
    let ratio = |lam: f64, a: f64| {
        let hx = Helix { wavelength: lam, amplitude: 0.5e-3, filament_radius: a };
        let s = helix_resistance(&hx, 2.0 * lam, MU, HelixModel::Stokeslet, Handedness::Right, &o).unwrap();
        let l = helix_resistance(&hx, 2.0 * lam, MU, HelixModel::RftLighthill, Handedness::Right, &o).unwrap();
        (s.a / l.a, s.b / l.b, s.d / l.d)
    };
    let reference = ratio(5e-3, 0.06e-3);
    let thinner = ratio(5e-3, 0.03e-3);
    let tight = ratio(1e-3, 0.06e-3);
    // The rotational drag (dominated by the local normal drag) agrees with RFT within 5 %.
    for r in [reference, thinner] {
        assert!((r.2 - 1.0).abs() < 0.05, "{r:?}");
    }
    // A and B: same order, closer to RFT as the filament gets more slender (RFT is the leading
    // term of a 1/ln(λ/a) expansion) ...
    assert!(reference.0 > 0.45 && reference.1 > 0.45, "{reference:?}");
    assert!(thinner.0 > reference.0 && thinner.1 > reference.1, "{thinner:?} vs {reference:?}");
    // ... and further from it for a tight helix, where turns interact (RFT is known to fail).
    assert!(tight.0 < reference.0 - 0.1 && tight.1 < reference.1 - 0.1, "{tight:?} vs {reference:?}");
}

#[test]
fn thesis_tail_with_body_is_consistent() {
    let pieces = thesis_tail_pieces(&Helix::REFERENCE, 0.5e-3, 1.118e-3, 8);
    assert_eq!(pieces.len(), 10);
    let d = discretise(&pieces, &StokesletOptions::default()).unwrap();
    assert!(d.len() > 400 && d.len() < 700, "{}", d.len());
    let r = piece_resistance(&pieces, MU, &Default::default()).unwrap();
    assert_eq!(r.shape(), (60, 60));
    // Moving the body alone past the held tail costs more than 6πμR; moving the whole assembly
    // costs less than the sum of its isolated pieces (hydrodynamic screening).
    let body = r[(0, 0)] / (6.0 * PI * MU * 0.5e-3);
    assert!(body > 1.0, "{body}");
    let assembly: f64 = (0..10).flat_map(|k| (0..10).map(move |l| (k, l))).map(|(k, l)| r[(6 * k, 6 * l)]).sum();
    let isolated: f64 = pieces.iter().map(|p| piece_resistance(&[*p], MU, &Default::default()).unwrap()[(0, 0)]).sum();
    assert!(assembly < isolated && assembly > 0.5 * isolated, "{assembly} vs {isolated}");
    assert!(r.clone().cholesky().is_some());
}

// ---------------------------------------------------------------------------------------------
// The Cholesky path with reused leading blocks (Schur complement) against the dense factor.

/// A small deterministic generator (uniform in [−1, 1)).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// The thesis tail with its body, the links from `first` on turned rigidly about the start of
/// link `first` by a random rotation of up to ~0.3 rad (what a joint angle does).
fn bent_tail(rng: &mut Lcg, first: usize) -> Vec<RigidPiece> {
    let mut pieces = thesis_tail_pieces(&Helix::REFERENCE, 0.5e-3, 1.118e-3, 8);
    let k = 2 + first;
    let pivot = match pieces[k] {
        RigidPiece::Segment { centre, direction, length, .. } => {
            Vector3::from(centre) - Vector3::from(direction).normalize() * (0.5 * length)
        }
        RigidPiece::Sphere { .. } => unreachable!(),
    };
    let axis = nalgebra::Unit::new_normalize(Vector3::new(rng.next(), rng.next(), rng.next()));
    let q = *Rotation3::from_axis_angle(&axis, 0.3 * rng.next()).matrix();
    for p in pieces.iter_mut().skip(k) {
        if let RigidPiece::Segment { centre, direction, length, radius } = *p {
            let c = pivot + q * (Vector3::from(centre) - pivot);
            let t = q * Vector3::from(direction);
            *p = segment([c[0], c[1], c[2]], [t[0], t[1], t[2]], length, radius);
        }
    }
    pieces
}

fn relative_difference(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm()
}

#[test]
fn reused_factor_blocks_equal_the_dense_factor() {
    let mut rng = Lcg(7);
    let boundaries = [
        ("free space", StokesletOptions::default()),
        (
            "one wall",
            StokesletOptions {
                walls: vec![Wall { point: [0.0, -3e-3, 0.0], normal: [0.0, 1.0, 0.0] }],
                ..Default::default()
            },
        ),
        (
            "two walls",
            StokesletOptions {
                walls: vec![
                    Wall { point: [-3e-3, 0.0, 0.0], normal: [1.0, 0.0, 0.0] },
                    Wall { point: [0.0, 0.0, 12e-3], normal: [0.0, 0.0, -1.0] },
                ],
                ..Default::default()
            },
        ),
        (
            "container",
            StokesletOptions {
                cylinder: Some(CoaxialCylinder { axis_point: [0.0; 3], axis: [0.0, 0.0, 1.0], radius: 4e-3 }),
                ..Default::default()
            },
        ),
    ];
    for (name, options) in &boundaries {
        clear_factor_cache();
        let mut worst = 0.0f64;
        let mut reused = Vec::new();
        for step in 0..7 {
            let first = (step * 3) % 8;
            let pieces = bent_tail(&mut rng, first);
            let d = discretise(&pieces, options).unwrap();
            let fast = resistance(&d, MU, options).unwrap();
            reused.push(last_reuse());
            let dense = resistance_dense(&d, MU, options).unwrap();
            worst = worst.max(relative_difference(&fast, &dense));
            // entry by entry, relative to the diagonal scales
            for i in 0..fast.nrows() {
                for j in 0..fast.ncols() {
                    let scale = (dense[(i, i)] * dense[(j, j)]).sqrt();
                    assert!((fast[(i, j)] - dense[(i, j)]).abs() < 1e-10 * scale, "{name} ({i}, {j})");
                }
            }
        }
        println!("{name}: |R − R_dense| / |R_dense| ≤ {worst:.2e}; points reused per evaluation {reused:?}");
        assert!(worst < 1e-10, "{name}: {worst:e}");
        // The body and the crank (401 + points) never move: from the second evaluation on they
        // (and the links before the turned joint) come from the earlier factor.
        assert_eq!(reused[0], 0, "{name}");
        assert!(reused[1..].iter().all(|&r| r > 400), "{name}: {reused:?}");
    }
}

#[test]
fn factor_order_and_a_repeated_configuration_change_nothing() {
    clear_factor_cache();
    let o = StokesletOptions::default();
    let pieces = thesis_tail_pieces(&Helix::REFERENCE, 0.5e-3, 1.118e-3, 8);
    let d = discretise(&pieces, &o).unwrap();
    let r = resistance(&d, MU, &o).unwrap();
    // the same configuration again: the whole factor is reused, R is the same to round-off
    let again = resistance(&d, MU, &o).unwrap();
    assert_eq!(last_reuse(), d.len());
    assert!(relative_difference(&again, &r) < 1e-13);
    // the body listed last (as the simulator does): the same matrix, its blocks permuted
    let mut last = pieces[1..].to_vec();
    last.push(pieces[0]);
    clear_factor_cache();
    let rl = resistance(&discretise(&last, &o).unwrap(), MU, &o).unwrap();
    let n = pieces.len();
    let perm = |k: usize| if k == 0 { n - 1 } else { k - 1 };
    let mut worst = 0.0f64;
    for k in 0..n {
        for l in 0..n {
            for u in 0..6 {
                for v in 0..6 {
                    let a = r[(6 * k + u, 6 * l + v)];
                    let b = rl[(6 * perm(k) + u, 6 * perm(l) + v)];
                    let scale = (r[(6 * k + u, 6 * k + u)] * r[(6 * l + v, 6 * l + v)]).sqrt();
                    worst = worst.max((a - b).abs() / scale);
                }
            }
        }
    }
    assert!(worst < 1e-10, "{worst:e}");
    // an inconsistent discretisation is refused by name
    let mut bad = d.clone();
    bad.piece[3] = 99;
    match resistance(&bad, MU, &o).unwrap_err() {
        CoreError::InvalidParameter { name, .. } => assert_eq!(name, "piece"),
        other => panic!("{other}"),
    }
}
