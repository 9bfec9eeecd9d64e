//! The Stokeslet model at design speed: the resistance's analytic derivative, the exact joint
//! Jacobian built on it, the Newton iteration that linearizes the resistance alone, and the
//! transient's reuse of the resistance with walls — each against the path that recomputes the
//! resistance (finite differences, every evaluation). Numbers are printed with `--nocapture`.

use flagellum_core::design::Helix;
use flagellum_core::model::{Dof, DriveMode, DriveSpec, Hydrodynamics, JointKind, StartName, StartSpec};
use flagellum_core::nonlinear::{eigenvalues, newton_auto, NewtonOptions};
use flagellum_core::steady::{steady_with, Residual};
use flagellum_core::stokeslet::{
    piece_resistance, piece_resistance_derivative, thesis_tail_pieces, PieceRotation, RigidPiece, StokesletOptions,
};
use flagellum_core::*;
use nalgebra::{DMatrix, DVector, Rotation3, Unit, Vector3};

fn stokeslet_preset(name: &str) -> Model {
    let mut m = preset(name).unwrap();
    m.hydrodynamics = Hydrodynamics::Stokeslet;
    m
}

/// `bench-flex-cyl` (universal joints, 20× scale) in free space: walls and gravity off.
fn bench_free_space() -> Model {
    let mut m = stokeslet_preset("bench-flex-cyl");
    m.walls.clear();
    m.gravity = None;
    m
}

/// `pieces` with those marked turned by `angle` about `axis` through `point`.
fn rotated(pieces: &[RigidPiece], r: &PieceRotation, angle: f64) -> Vec<RigidPiece> {
    let rot = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::from(r.axis)), angle);
    let p = Vector3::from(r.point);
    pieces
        .iter()
        .zip(&r.moved)
        .map(|(piece, &moved)| match (*piece, moved) {
            (RigidPiece::Segment { centre, direction, length, radius }, true) => RigidPiece::Segment {
                centre: (p + rot * (Vector3::from(centre) - p)).into(),
                direction: (rot * Vector3::from(direction)).into(),
                length,
                radius,
            },
            (RigidPiece::Sphere { centre, radius }, true) => {
                RigidPiece::Sphere { centre: (p + rot * (Vector3::from(centre) - p)).into(), radius }
            }
            (other, false) => other,
        })
        .collect()
}

fn relative(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm()
}

#[test]
fn resistance_derivative_matches_central_differences() {
    let with_body = thesis_tail_pieces(&Helix::REFERENCE, 0.5e-3, 1.118e-3, 8);
    let tail = with_body[1..].to_vec();
    for (name, pieces) in [("tail with body", with_body), ("tail", tail)] {
        let n = pieces.len();
        let options = StokesletOptions::default();
        // a twist per piece that excites every block
        let v: Vec<f64> =
            (0..6 * n).map(|k| ((k * 37 % 11) as f64 - 5.0) * if k % 6 < 3 { 1e-3 } else { 1.0 }).collect();
        let first = n - 8; // the crank's index
        let axis_of = |k: usize| match pieces[k] {
            RigidPiece::Segment { direction, .. } => Vector3::from(direction).normalize(),
            RigidPiece::Sphere { .. } => Vector3::z(),
        };
        let start_of = |k: usize| match pieces[k] {
            RigidPiece::Segment { centre, direction, length, .. } => {
                Vector3::from(centre) - Vector3::from(direction).normalize() * (0.5 * length)
            }
            RigidPiece::Sphere { centre, .. } => Vector3::from(centre),
        };
        // link 3 and all after it turn about an axis across link 2's end; every link about the crank's
        let rotations: Vec<PieceRotation> =
            [(first + 4, axis_of(first + 3).cross(&Vector3::x())), (first + 1, axis_of(first))]
                .iter()
                .map(|&(k0, axis)| PieceRotation {
                    axis: axis.normalize().into(),
                    point: start_of(k0).into(),
                    moved: (0..n).map(|k| k >= k0).collect(),
                })
                .collect();
        let exact = piece_resistance_derivative(&pieces, 1e-3, &options, &v, &rotations).unwrap();
        let vv = DVector::from_column_slice(&v);
        for (r, d) in rotations.iter().zip(&exact) {
            let h = 1e-5;
            let plus = piece_resistance(&rotated(&pieces, r, h), 1e-3, &options).unwrap();
            let minus = piece_resistance(&rotated(&pieces, r, -h), 1e-3, &options).unwrap();
            let fd = (plus - minus) * &vv / (2.0 * h);
            let err = (d - &fd).norm() / fd.norm();
            println!("{name}: |∂R v − central difference| / |·| = {err:.2e}");
            assert!(err < 1e-6, "{name}: {err:e}");
        }
    }
    // with walls there is no derivative: refused by name
    let options = StokesletOptions {
        walls: vec![flagellum_core::stokeslet::Wall { point: [0.0, 0.0, -1e-2], normal: [0.0, 0.0, 1.0] }],
        ..StokesletOptions::default()
    };
    let pieces = thesis_tail_pieces(&Helix::REFERENCE, 0.5e-3, 1.118e-3, 8)[1..].to_vec();
    let v = vec![0.0; 6 * pieces.len()];
    match piece_resistance_derivative(&pieces, 1e-3, &options, &v, &[]) {
        Err(CoreError::InvalidParameter { name, .. }) => assert_eq!(name, "walls"),
        other => panic!("{other:?}"),
    }
}

/// The joint block of ∂q̇/∂q by central differences of the residual with the resistance recomputed
/// at every point (the reference path).
fn difference_jacobian(res: &Residual, q: &[f64], h: f64) -> DMatrix<f64> {
    let n = q.len();
    let mut jac = DMatrix::zeros(n, n);
    let mut x = q.to_vec();
    for c in 0..n {
        x[c] = q[c] + h;
        let fp = res.rates(&x).unwrap();
        x[c] = q[c] - h;
        let fm = res.rates(&x).unwrap();
        x[c] = q[c];
        for r in 0..n {
            jac[(r, c)] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    jac
}

#[test]
fn exact_stokeslet_jacobian_matches_differences_with_the_resistance_recomputed() {
    let mut axial = stokeslet_preset("thesis-flex");
    axial.dof = Dof::Axial;
    let mut coupled = stokeslet_preset("thesis-flex");
    coupled.couple_body = true;
    coupled.dof = Dof::Free;
    let mut torque = stokeslet_preset("thesis-flex");
    torque.drive = DriveSpec { mode: DriveMode::Torque, torque: Some(2e-10), ..DriveSpec::default() };
    for (name, model) in [
        ("thesis-flex", stokeslet_preset("thesis-flex")),
        ("thesis-flex 2 DOF", axial),
        ("thesis-flex coupled body 6 DOF", coupled),
        ("thesis-flex torque drive", torque),
        ("bench-flex-cyl free space", bench_free_space()),
    ] {
        let res = Residual::new(&model).unwrap();
        let q: Vec<f64> = model.design_angles().iter().cycle().take(res.start().len()).map(|a| 0.8 * a).collect();
        let exact = res.jacobian(&q).unwrap().expect("the exact Stokeslet Jacobian");
        let fd = difference_jacobian(&res, &q, 1e-6);
        let err = relative(&exact, &fd);
        println!("{name}: |J − J_fd| / |J_fd| = {err:.2e}");
        assert!(err < 1e-6, "{name}: {err:e}");
    }
}

/// The options of the steady solver (`steady::newton_options`).
fn newton_options(model: &Model) -> NewtonOptions {
    NewtonOptions {
        residual_tolerance: 1e-9 * model.rate_scale().max(1e-12),
        step_tolerance: 1e-12,
        max_iterations: 40,
        fd_step: 1e-7,
        stall_iterations: 0,
    }
}

#[test]
fn steady_state_and_spectrum_equal_the_difference_path_with_fewer_resistances() {
    for (name, model) in
        [("thesis-flex", stokeslet_preset("thesis-flex")), ("bench-flex-cyl free space", bench_free_space())]
    {
        let mut design = model.clone();
        design.tail.start = StartSpec::Named(StartName::Design);
        let x0: Vec<f64> = if model.tail.joint == JointKind::Universal {
            // the design bending angles on the first axis of every joint
            let d = model.design_angles();
            (0..2 * d.len()).map(|k| if k % 2 == 0 { d[k / 2] } else { 0.0 }).collect()
        } else {
            design.start_angles()
        };
        let options = newton_options(&model);
        // the old path: Newton with forward-difference Jacobians, R recomputed at every point
        let old = Residual::new(&model).unwrap();
        let before = old.assembly().resistance_evals();
        let r_old = newton_auto(|q: &[f64]| old.rates(q), |_: &[f64]| Ok(None), &x0, &options).unwrap();
        let old_count = old.assembly().resistance_evals() - before;
        // the new path
        let new = Residual::new(&model).unwrap();
        let before = new.assembly().resistance_evals();
        let r_new = new.newton(&x0, &options).unwrap();
        let new_count = new.assembly().resistance_evals() - before;
        assert!(r_old.converged && r_new.converged, "{name}: {} {}", r_old.converged, r_new.converged);
        let dq = r_old.x.iter().zip(&r_new.x).fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        println!(
            "{name}: old path {} iterations, {old_count} resistances; new {} iterations, {new_count} resistances \
             (the stability Jacobian included); max |Δq| = {dq:.2e} rad",
            r_old.iterations, r_new.iterations
        );
        println!("{name}: residual history of the new path {:?}", r_new.history);
        assert!(dq < 1e-7, "{name}: the same fixed point: {dq:e}");
        assert!(new_count * 3 < old_count, "{name}: {new_count} against {old_count} resistances");
        // spectra: the new exact Jacobian against central differences with R recomputed at the
        // old path's fixed point
        let fd = difference_jacobian(&old, &r_old.x, 1e-6);
        let (ev_old, ev_new) = (eigenvalues(&fd), eigenvalues(&r_new.jacobian));
        let scale = ev_old.iter().fold(0.0_f64, |m, e| m.max(e.0.hypot(e.1)));
        for (a, b) in ev_old.iter().zip(&ev_new) {
            let d = (a.0 - b.0).hypot(a.1 - b.1);
            assert!(d < 1e-6 * a.0.hypot(a.1).max(1e-3 * scale), "{name}: eigenvalue {a:?} vs {b:?}");
        }
        let stable = |ev: &[(f64, f64)]| ev.iter().all(|e| e.0 < 0.0);
        assert_eq!(stable(&ev_old), stable(&ev_new));
        // and the whole steady solve: the same state and verdict
        let st = steady_with(&model, Some(&x0), true).unwrap();
        assert!(st.converged);
        let dq = st.joint_angles.iter().zip(&r_old.x).fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(dq < 1e-7, "{name}: steady() at the same fixed point: {dq:e}");
        assert_eq!(st.stable, stable(&ev_old), "{name}");
        for (a, b) in ev_old.iter().zip(&st.eigenvalues) {
            let d = (a.0 - b.0).hypot(a.1 - b.1);
            assert!(d < 1e-6 * a.0.hypot(a.1).max(1e-3 * scale), "{name}: eigenvalue {a:?} vs {b:?}");
        }
        println!("{name}: stable {}, leading eigenvalue {:?}", st.stable, st.eigenvalues.first());
    }
}

#[test]
fn wall_transient_with_the_extrapolated_resistance_ends_where_recomputing_does() {
    let mut model = stokeslet_preset("bench-flex-cyl");
    model.solver.revolutions = 2.0;
    let fast = simulate(&model).unwrap();
    model.solver.resistance_tolerance = 0.0;
    let exact = simulate(&model).unwrap();
    let rtol = model.solver.rtol.unwrap_or(1e-6);
    println!(
        "bench-flex-cyl 2 rev: extrapolated {} resistances, {} steps; recomputed {} resistances, {} steps",
        fast.stats.resistance_evals, fast.stats.steps, exact.stats.resistance_evals, exact.stats.steps
    );
    assert_eq!(fast.status, exact.status);
    assert!(3 * fast.stats.resistance_evals < exact.stats.resistance_evals);
    let (qf, qe) = (fast.joint_angles.last().unwrap(), exact.joint_angles.last().unwrap());
    let scale = qe.iter().fold(0.0_f64, |m, q| m.max(q.abs()));
    let dq = qf.iter().zip(qe).fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    let worst = |a: &[f64], b: &[f64]| {
        let s = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / s
    };
    let (ef, em) =
        (worst(&fast.propulsive_force, &exact.propulsive_force), worst(&fast.motor_torque, &exact.motor_torque));
    println!(
        "final joint angles: max |Δq| = {dq:.2e} rad of {scale:.3e}; thrust {ef:.2e}, torque {em:.2e} over the run"
    );
    assert!(dq < rtol * scale, "the final joint angles within rtol: {dq:e}");
    assert!(ef < 3.0 * rtol && em < 3.0 * rtol, "{ef:e} {em:e}");
}

#[test]
fn wall_image_in_world_axes_equals_the_wall_frame_form() {
    use flagellum_core::stokeslet::kernel::{wall_image, wall_image_world};
    let normals: [Vector3<f64>; 3] =
        [Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.3, -0.5, 0.8).normalize(), Vector3::new(0.0, 0.0, -1.0)];
    let point = Vector3::new(0.2, -0.1, 0.05);
    for n in normals {
        // a frame with rows e₁, e₂, n
        let trial = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let e1 = (trial - n * n.dot(&trial)).normalize();
        let e2 = n.cross(&e1);
        let q = nalgebra::Matrix3::from_rows(&[e1.transpose(), e2.transpose(), n.transpose()]);
        for k in 0..20 {
            let s = k as f64;
            // both points on the fluid side
            let x = point + n * (0.05 + 0.01 * s) + e1 * (0.3 * (s * 0.7).sin()) + e2 * (0.2 * (s * 1.3).cos());
            let y = point + n * (0.02 + 0.02 * (s * 0.4).cos().abs()) + e1 * (0.1 * s.cos()) - e2 * (0.05 * s);
            let eps2 = 1e-4 * (1.0 + s);
            let frame = q.transpose() * wall_image(&(q * (x - point)), &(q * (y - point)), eps2) * q;
            let world = wall_image_world(&x, &y, &point, &n, eps2);
            let err = (world - frame).norm() / frame.norm();
            assert!(err < 1e-12, "{err:e}");
        }
    }
}
