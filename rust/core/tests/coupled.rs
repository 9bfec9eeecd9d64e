//! The lumped-link simulator with nonlocal (regularized-Stokeslet) hydrodynamics,
//! `hydrodynamics = "stokeslet"`. Tolerances are stated at each assertion; numbers are printed
//! with `--nocapture`.

use flagellum_core::analytic::rft::Handedness;
use flagellum_core::design::Helix;
use flagellum_core::model::{Application, ContainerSpec, DragLaw, Hydrodynamics, WallKind, WallSpec};
use flagellum_core::steady::steady;
use flagellum_core::stokeslet::{self, piece_resistance, RigidPiece, StokesletOptions};
use flagellum_core::*;
use nalgebra::{DMatrix, Matrix3, UnitQuaternion, Vector3};
use std::f64::consts::PI;
use std::time::Instant;

fn rel(a: f64, b: f64) -> f64 {
    (a - b) / b
}

fn stokeslet_preset(name: &str) -> Model {
    let mut m = preset(name).unwrap();
    m.hydrodynamics = Hydrodynamics::Stokeslet;
    m
}

/// The rigid one-wave helix of `tests/simulator.rs::rft_chain`: design angles, no crank drag,
/// a crank that puts the chain's helix axis on the motor axis.
fn helix_chain(n_links: usize) -> Model {
    let mut m = stokeslet_preset("thesis-rigid");
    m.tail.n_links = n_links;
    m.crank.drag = false;
    m.crank.length = m.tail.amplitude / m.crank.tilt.sin();
    m.drag.law = DragLaw::Lighthill;
    m.drag.application = Application::Integrated;
    m.solver.revolutions = 0.05;
    m
}

// ---------------------------------------------------------------------------------------------
// 1. A rigid chain of chords against the Stokeslet helix.

#[test]
fn rigid_chain_matches_the_stokeslet_helix() {
    let h = helix_resistance_reference();
    let omega = PI;
    let (f_ref, m_ref) = (h.b * omega, h.d * omega);
    println!("helix_resistance: B ω = {f_ref:.5e} N, D ω = {m_ref:.5e} N·m ({} points)", h.points.unwrap());
    let mut errors = Vec::new();
    for n in [8usize, 16, 32] {
        let s = simulate(&helix_chain(n)).unwrap();
        assert_eq!(s.status, Status::Ok, "{}", s.message);
        assert_eq!(s.stats.resistance_evals, 1, "a rigid tail needs one resistance");
        let ef = rel(s.propulsive_force[0], f_ref);
        let em = rel(s.motor_torque[0], m_ref);
        println!(
            "N = {n:2}: F = {:.5e} ({:+.3} %), M = {:.5e} ({:+.3} %)",
            s.propulsive_force[0],
            100.0 * ef,
            s.motor_torque[0],
            100.0 * em
        );
        errors.push((ef, em));
    }
    // Chords cut inside the helix (radius deficit ∝ L²) and kink at the joints; at N = 32 the
    // chord error is ~0.1 %, the rest is the different point placement (per link vs. along the
    // arc; end points of each link): within 3 %.
    let (ef, em) = errors[2];
    assert!(ef.abs() < 0.03, "thrust within 3 % of B·ω at N = 32: {ef}");
    assert!(em.abs() < 0.03, "torque within 3 % of D·ω at N = 32: {em}");
    assert!(errors[2].0.abs() < errors[0].0.abs(), "thrust error shrinks from N = 8 to 32");
}

fn helix_resistance_reference() -> stokeslet::HelixResistance {
    let helix = Helix::REFERENCE;
    stokeslet::helix_resistance(
        &helix,
        helix.wavelength,
        1.0e-3,
        stokeslet::HelixModel::Stokeslet,
        Handedness::Right,
        &StokesletOptions::default(),
    )
    .unwrap()
}

// ---------------------------------------------------------------------------------------------
// 2. Symmetries and the cache.

#[test]
fn reversing_omega_reverses_rigid_thrust_and_thrust_is_linear() {
    let mut model = stokeslet_preset("thesis-rigid");
    model.solver.revolutions = 0.05;
    let mut at = |omega: f64| {
        model.drive.omega = omega;
        let s = simulate(&model).unwrap();
        assert_eq!(s.status, Status::Ok, "{}", s.message);
        (s.propulsive_force[0], s.motor_torque[0])
    };
    let (f1, m1) = at(PI);
    let (f2, m2) = at(2.0 * PI);
    let (fr, mr) = at(-PI);
    let local = simulate(&preset("thesis-rigid").unwrap()).unwrap().summary;
    println!(
        "thesis-rigid ω = π, 0 DOF: F_R0 = {f1:.4e} N, M_R0 = {m1:.4e} N·m (stokeslet); local Cox {:.4e} N, \
         {:.4e} N·m; RFT 6.43e-9 N, ADAMS 3.72e-9 N, experiment 5.21e-9 N",
        local.propulsive_force, local.motor_torque
    );
    assert!(f1 > 0.0 && m1 > 0.0, "positive thrust and torque for the design at ω > 0");
    assert!((f2 / f1 - 2.0).abs() < 1e-9, "linear in ω: {}", f2 / f1);
    assert!((m2 / m1 - 2.0).abs() < 1e-9, "linear in ω: {}", m2 / m1);
    assert!((fr + f1).abs() < 1e-9 * f1, "reversing ω reverses thrust: {fr:e} vs {f1:e}");
    assert!((mr + m1).abs() < 1e-9 * m1);
}

#[test]
fn rigid_motion_of_the_whole_set_up_changes_nothing() {
    let model = stokeslet_preset("thesis-flex");
    let angles: Vec<f64> = (0..8).map(|i| 0.2 + 0.03 * i as f64).collect();
    let base = State {
        time: 0.0,
        body_position: [0.0; 3],
        body_orientation: [1.0, 0.0, 0.0, 0.0],
        motor_angle: 0.3,
        joint_angles: angles.clone(),
    };
    let e0 = evaluate(&model, &base).unwrap();
    let local = evaluate(&preset("thesis-flex").unwrap(), &base).unwrap();
    assert!(rel(e0.propulsive_force, local.propulsive_force).abs() > 1e-3, "the model option is used");
    let (s, c) = (0.4f64).sin_cos();
    for (position, orientation, motor) in [
        ([1e-3, -2e-3, 5e-3], [1.0, 0.0, 0.0, 0.0], 0.3),
        ([0.0; 3], [c, 0.0, 0.0, s], 0.3),
        ([3e-3, 1e-3, 0.0], [c, s * 0.6, 0.0, s * 0.8], 0.3),
        ([0.0; 3], [1.0, 0.0, 0.0, 0.0], 2.0),
    ] {
        let e = evaluate(
            &model,
            &State { body_position: position, body_orientation: orientation, motor_angle: motor, ..base.clone() },
        )
        .unwrap();
        assert!(rel(e.propulsive_force, e0.propulsive_force).abs() < 1e-10);
        assert!(rel(e.motor_torque, e0.motor_torque).abs() < 1e-10);
        assert!(rel(e.lateral_force, e0.lateral_force).abs() < 1e-10);
        for (a, b) in e.joint_rates.iter().zip(&e0.joint_rates) {
            assert!((a - b).abs() < 1e-10 * b.abs().max(1e-3));
        }
    }
}

/// The assumption behind the cache: R(Q·config) = blockdiag(Q) R(config) blockdiag(Q)ᵀ for the
/// Stokeslet resistance itself (computed from scratch in both positions).
#[test]
fn stokeslet_resistance_rotates_with_the_configuration() {
    let model = stokeslet_preset("thesis-flex");
    let (assembly, _) = Assembly::new(&model).unwrap();
    let mut y = assembly.initial_state();
    for (k, q) in y[8..].iter_mut().enumerate() {
        *q = 0.2 + 0.03 * k as f64;
    }
    let radius = model.tail.filament_radius;
    let pieces_of = |y: &[f64]| -> Vec<RigidPiece> {
        let p = assembly.link_points(y);
        p.windows(2)
            .map(|w| {
                let (a, b) = (Vector3::from(w[0]), Vector3::from(w[1]));
                let c = 0.5 * (a + b);
                RigidPiece::Segment { centre: c.into(), direction: (b - a).into(), length: (b - a).norm(), radius }
            })
            .collect()
    };
    let options = StokesletOptions::default();
    let r0 = piece_resistance(&pieces_of(&y), 1e-3, &options).unwrap();
    let q = UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1);
    let mut y1 = y.clone();
    y1[..3].copy_from_slice(&[1e-3, 2e-3, -3e-3]);
    y1[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
    y1[7] = 0.9;
    let r1 = piece_resistance(&pieces_of(&y1), 1e-3, &options).unwrap();
    let g: Matrix3<f64> = q.to_rotation_matrix().into_inner() * flagellum_core::geometry::rot_z(-0.9);
    let n = r0.nrows() / 3;
    let big = DMatrix::from_fn(3 * n, 3 * n, |i, j| if i / 3 == j / 3 { g[(i % 3, j % 3)] } else { 0.0 });
    let rotated = &big * r0 * big.transpose();
    let err = (&rotated - &r1).norm() / r1.norm();
    println!("|G R Gᵀ − R(rotated)| / |R| = {err:.2e}");
    assert!(err < 1e-10, "{err}");
}

#[test]
fn cached_resistance_matches_recomputing_every_evaluation() {
    let mut model = stokeslet_preset("thesis-flex");
    model.drive.omega = 2.0 * PI;
    model.solver.revolutions = 0.3;
    model.tail.start = flagellum_core::model::StartSpec::Named(flagellum_core::model::StartName::Design);
    let start = Instant::now();
    let cached = simulate(&model).unwrap();
    let t_cached = start.elapsed().as_secs_f64();
    model.solver.resistance_tolerance = 0.0;
    let start = Instant::now();
    let exact = simulate(&model).unwrap();
    let t_exact = start.elapsed().as_secs_f64();
    // shorter than a revolution: the run completes, and its summary says it is not a steady one
    assert_eq!(cached.status, Status::NotSteady, "{}", cached.message);
    assert_eq!(exact.status, Status::NotSteady, "{}", exact.message);
    println!(
        "0.3 rev thesis-flex from the design ω = 2π: tolerance 1e-3: {} resistances, {} rhs, {t_cached:.2} s; tolerance 0: {} \
         resistances, {} rhs, {t_exact:.2} s",
        cached.stats.resistance_evals, cached.stats.rhs_evals, exact.stats.resistance_evals, exact.stats.rhs_evals
    );
    assert!(cached.stats.resistance_evals < exact.stats.resistance_evals / 5, "the cache is used");
    assert!(exact.stats.resistance_evals >= exact.stats.rhs_evals, "tolerance 0 recomputes every evaluation");
    // Thrust and torque over the run, relative to their largest magnitude.
    let worst = |a: &[f64], b: &[f64]| {
        let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
    };
    let ef = worst(&cached.propulsive_force, &exact.propulsive_force);
    let em = worst(&cached.motor_torque, &exact.motor_torque);
    println!(
        "final thrust {:.6e} vs {:.6e}; worst deviation over the run: thrust {ef:.2e}, torque {em:.2e}",
        cached.propulsive_force.last().unwrap(),
        exact.propulsive_force.last().unwrap()
    );
    assert!(ef < 1e-3, "thrust within 1e-3 of its largest value: {ef:e}");
    assert!(em < 1e-3, "torque within 1e-3 of its largest value: {em:e}");
    let qc = cached.joint_angles.last().unwrap();
    let qe = exact.joint_angles.last().unwrap();
    let scale = qe.iter().fold(0.0f64, |m, q| m.max(q.abs()));
    for (a, b) in qc.iter().zip(qe) {
        assert!((a - b).abs() < 1e-3 * scale, "joint angles within 1e-3 of the largest: {a} vs {b}");
    }
}

/// The body is kept as an exact sphere, apart from the tail (no body–tail interaction): the
/// size of that neglect for the thesis tail held and turned rigidly at ω = π, from the full
/// discretisation (400 + 100 sphere points, Richardson) against the tail alone.
#[test]
fn body_tail_interaction_of_the_thesis_tail() {
    let helix = Helix::REFERENCE;
    let with_body = stokeslet::thesis_tail_pieces(&helix, 0.5e-3, 1.118e-3, 8);
    let tail = &with_body[1..];
    let thrust = |pieces: &[RigidPiece], offset: usize| -> (f64, f64) {
        let start = Instant::now();
        let r = piece_resistance(pieces, 1e-3, &StokesletOptions::default()).unwrap();
        let t = start.elapsed().as_secs_f64();
        let omega = Vector3::new(0.0, 0.0, -PI);
        let mut twist = nalgebra::DVector::zeros(r.nrows());
        for (k, p) in pieces.iter().enumerate().skip(offset) {
            let v = omega.cross(&Vector3::from(p.centre()));
            for i in 0..3 {
                twist[6 * k + i] = v[i];
                twist[6 * k + 3 + i] = omega[i];
            }
        }
        let wrench = -(&r * twist);
        ((offset..pieces.len()).map(|k| -wrench[6 * k + 2]).sum(), t)
    };
    let (f_tail, t_tail) = thrust(tail, 0);
    let (f_body, t_body) = thrust(&with_body, 1);
    println!(
        "rigid thesis tail at ω = π, body held: thrust {f_tail:.4e} N alone ({t_tail:.3} s), {f_body:.4e} N next to \
         the body ({t_body:.3} s): {:+.2} %",
        100.0 * rel(f_tail, f_body)
    );
    assert!(f_tail > 0.0 && f_body > 0.0);
    assert!(rel(f_tail, f_body).abs() < 0.15, "the neglected interaction is a correction, not the effect");
}

// ---------------------------------------------------------------------------------------------
// 3. Steady states.

#[test]
fn steady_thesis_flex_converges_and_rigid_steady_equals_transient() {
    let model = stokeslet_preset("thesis-flex");
    let start = Instant::now();
    let st = steady(&model, None).unwrap();
    let t = start.elapsed().as_secs_f64();
    let local = steady(&preset("thesis-flex").unwrap(), None).unwrap();
    println!(
        "steady thesis-flex stokeslet: converged {}, {} iterations, {} evaluations, {t:.3} s; F = {:.4e} N \
         (local {:.4e}), M = {:.4e} N·m (local {:.4e}), angles [deg] {:?}",
        st.converged,
        st.iterations,
        st.evaluations,
        st.propulsive_force,
        local.propulsive_force,
        st.motor_torque,
        local.motor_torque,
        st.joint_angles.iter().map(|a| (a.to_degrees() * 100.0).round() / 100.0).collect::<Vec<_>>()
    );
    assert!(st.converged, "{st:?}");
    assert!(st.propulsive_force > 0.0);

    let rigid = stokeslet_preset("thesis-rigid");
    let st = steady(&rigid, None).unwrap();
    let s = simulate(&rigid).unwrap();
    assert!(st.converged);
    assert!(rel(st.propulsive_force, s.summary.propulsive_force).abs() < 1e-9);
    assert!(rel(st.motor_torque, s.summary.motor_torque).abs() < 1e-9);
}

// ---------------------------------------------------------------------------------------------
// 4. Bad input.

#[test]
fn unsupported_options_are_refused_by_name() {
    let name_of = |e: CoreError| match e {
        CoreError::InvalidParameter { name, expected, .. } => (name, expected),
        other => panic!("{other}"),
    };
    let mut m = stokeslet_preset("thesis-flex");
    m.solver.resistance_tolerance = -1.0;
    assert_eq!(name_of(m.validate().unwrap_err()).0, "solver.resistance_tolerance");
    let json = preset("thesis-flex").unwrap().to_json();
    assert!(json.contains("\"hydrodynamics\":\"local\""), "{json}");
    let e =
        Model::from_json(&json.replacen("\"hydrodynamics\":\"local\"", "\"hydrodynamics\":\"bem\"", 1)).unwrap_err();
    assert!(e.to_string().contains("stokeslet"), "{e}");
    assert_eq!(name_of(e).0, "hydrodynamics");
    // Old JSON without the new fields stays valid.
    let old = json.replacen("\"hydrodynamics\":\"local\",", "", 1).replacen(",\"resistance_tolerance\":0.001", "", 1);
    assert!(!old.contains("resistance_tolerance") && !old.contains("hydrodynamics"), "{old}");
    assert_eq!(Model::from_json(&old).unwrap(), preset("thesis-flex").unwrap());
}

// ---------------------------------------------------------------------------------------------
// 5. Walls and the container with Stokeslets (world-frame resistance, image systems).

#[test]
fn walls_with_stokeslets() {
    let thrust = |walls: Vec<WallSpec>, container: Option<ContainerSpec>| {
        let mut m = stokeslet_preset("thesis-rigid");
        m.drive.omega = std::f64::consts::PI;
        m.solver.revolutions = 0.05;
        m.walls = walls;
        m.container = container;
        let s = simulate(&m).unwrap();
        // a rigid tail is steady at once in free space and in the coaxial tube, not beside a wall
        let expected = if m.walls.is_empty() { flagellum_core::Status::Ok } else { flagellum_core::Status::NotSteady };
        assert_eq!(s.status, expected, "{}", s.message);
        s.summary.propulsive_force
    };
    let free = thrust(vec![], None);
    let far = thrust(vec![WallSpec { point: [-1.0, 0.0, 0.0], normal: [1.0, 0.0, 0.0], kind: WallKind::Side }], None);
    assert!(((far - free) / free).abs() < 1e-3, "far wall {far:e} vs free {free:e}");
    let near = thrust(vec![WallSpec { point: [-2e-3, 0.0, 0.0], normal: [1.0, 0.0, 0.0], kind: WallKind::Side }], None);
    assert!(near > free * 1.001, "a wall 2 mm from the axis adds drag: {near:e} vs {free:e}");
    let tube = thrust(vec![], Some(ContainerSpec { radius: 3e-3 }));
    assert!(tube > free * 1.001, "a tube of 3 mm radius adds drag: {tube:e} vs {free:e}");
}
