//! The O(N) articulated-resistance solve of the balance against the dense composite solve.
//!
//! Random states (joint angles, body position and orientation, motor angle, time) of every joint
//! kind, at 0, 2 and 6 DOF, in free space and with the bench walls and gravity: the joint rates,
//! body velocities, motor torque, forces and holding wrench of [`Assembly::evaluate_vector`] (the
//! recursion) equal those of [`Assembly::evaluate_dense`] to round-off, each against the scale of
//! its kind: 2e-12 relative (1e-10 for universal and spherical joints bent at random about every
//! axis; see the test).

use flagellum_core::dynamics::{Assembly, Evaluation};
use flagellum_core::integrate::OdeSystem;
use flagellum_core::model::{Dof, JointKind, Model, StiffnessSpec};
use flagellum_core::{preset, Status};

/// A small deterministic generator (64-bit LCG), uniform in [−1, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// `base` with joints of `kind` (linear springs of the preset's order of stiffness).
fn with_joint(base: &Model, kind: JointKind, stiffness: f64) -> Model {
    let mut m = base.clone();
    let n = m.tail.n_links;
    m.tail.joint = kind;
    m.tail.stiffness = match kind {
        JointKind::Locked => None,
        _ => Some(StiffnessSpec::Linear {
            k: vec![stiffness; n],
            k2: Some(vec![0.5 * stiffness; n]),
            k_twist: (kind == JointKind::Spherical).then(|| vec![1.5 * stiffness; n]),
        }),
    };
    m
}

/// Largest difference of `a` and `b` relative to `scale`.
fn worst(a: &[f64], b: &[f64], scale: f64) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs() / scale).fold(0.0, f64::max)
}

/// Every output of the balance compared (name, relative difference), each against the scale of
/// its kind: angular rates against the largest of ω and the joint rates, velocities against that
/// times the tail length `length`, forces against the largest fluid force F on the tail or the
/// body, torques against F times the tail length.
fn compare(a: &Evaluation, b: &Evaluation, length: f64) -> [(&'static str, f64); 10] {
    let max = |v: &[f64]| v.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    let rate = max(&b.joint_rates).max(b.motor_rate.abs());
    let force = max(&b.tail_force).max(max(&b.body_force));
    let torque = force * length;
    [
        ("rates", worst(&a.rates[7..], &b.rates[7..], rate).max(worst(&a.rates[..3], &b.rates[..3], rate * length))),
        ("joint rates", worst(&a.joint_rates, &b.joint_rates, rate)),
        ("body velocity", worst(&a.body_velocity, &b.body_velocity, rate * length)),
        ("body angular velocity", worst(&a.body_angular_velocity, &b.body_angular_velocity, rate)),
        ("motor torque", worst(&[a.motor_torque], &[b.motor_torque], torque)),
        ("tail force", worst(&a.tail_force, &b.tail_force, force)),
        ("tail torque", worst(&a.tail_torque, &b.tail_torque, torque)),
        ("body force", worst(&a.body_force, &b.body_force, force)),
        ("body torque", worst(&a.body_torque, &b.body_torque, torque)),
        (
            "holding wrench",
            worst(&a.holding_wrench[..3], &b.holding_wrench[..3], force).max(worst(
                &a.holding_wrench[3..],
                &b.holding_wrench[3..],
                torque,
            )),
        ),
    ]
}

#[test]
fn the_recursion_equals_the_dense_solve_at_random_states() {
    let mut rng = Lcg(0x5eed);
    let mut cases = Vec::new();
    for name in ["thesis-flex", "bench-flex-cyl"] {
        let base = preset(name).unwrap();
        let stiffness = if name == "thesis-flex" { 2e-10 } else { 3e-5 };
        let mut free = base.clone();
        free.walls.clear();
        free.gravity = None;
        let variants: Vec<(&str, Model)> = if name == "thesis-flex" {
            vec![("free space", base)]
        } else {
            vec![("walls, gravity", base), ("free space", free)]
        };
        for (env, model) in variants {
            for kind in [JointKind::Revolute, JointKind::Universal, JointKind::Spherical, JointKind::Locked] {
                for dof in [Dof::Fixed, Dof::Axial, Dof::Free] {
                    let mut m = with_joint(&model, kind, stiffness);
                    m.dof = dof;
                    cases.push((format!("{name} ({env}) {kind:?} {dof:?}"), m));
                }
            }
        }
    }
    // the rigid presets as they are (locked joints at the design angles)
    for name in ["thesis-rigid", "bench-rigid"] {
        for dof in [Dof::Fixed, Dof::Axial, Dof::Free] {
            let mut m = preset(name).unwrap();
            m.dof = dof;
            cases.push((format!("{name} {dof:?}"), m));
        }
    }
    let mut overall: f64 = 0.0;
    let mut fields = [("", 0.0f64); 10];
    for (label, model) in cases {
        let (assembly, _) = Assembly::new(&model).unwrap_or_else(|e| panic!("{label}: {e}"));
        let length = model.link_lengths().iter().sum::<f64>();
        let mut compared = 0;
        let mut case_worst: f64 = 0.0;
        // The two solves, each backward stable, differ by the condition number of the free block
        // times the round-off: measured up to 1.1e-12 with revolute and locked joints. Two- and
        // three-axis joints bent at random by up to 0.4 rad about every axis are worse
        // conditioned (a spherical joint's twist is resisted by spin drag only, (a/L)² weaker
        // than bending): measured up to 4e-11.
        let tolerance = match model.tail.joint {
            JointKind::Universal | JointKind::Spherical => 1e-10,
            JointKind::Revolute | JointKind::Locked => 2e-12,
        };
        for _ in 0..40 {
            let mut y = assembly.initial_state();
            // body near the origin, turned about a random axis (only when it may turn)
            for v in &mut y[0..3] {
                *v = 0.02 * length * rng.next();
            }
            if model.dof == Dof::Free {
                let (w, x, yy, z) = (1.0 + rng.next() * 0.5, rng.next(), rng.next(), rng.next());
                let norm = (w * w + x * x + yy * yy + z * z).sqrt();
                y[3..7].copy_from_slice(&[w / norm, x / norm, yy / norm, z / norm]);
            }
            y[7] = std::f64::consts::PI * rng.next();
            for v in &mut y[8..] {
                *v = 0.4 * rng.next();
            }
            let time = 0.5 + rng.next().abs();
            let recursive = match assembly.evaluate_vector(time, &y) {
                Ok(e) => e,
                // a random bend may put a link inside the body or too close to a wall
                Err(stop) if matches!(stop.status, Status::BodyContact | Status::WallContact) => continue,
                Err(stop) => panic!("{label}: {}", stop.message),
            };
            let dense = assembly.evaluate_dense(time, &y).unwrap();
            let checks = compare(&recursive, &dense, length);
            for (i, &(what, v)) in checks.iter().enumerate() {
                fields[i] = (what, fields[i].1.max(v));
            }
            let w = checks.iter().fold(0.0f64, |s, c| s.max(c.1));
            let what = checks.iter().fold(checks[0], |a, &c| if c.1 > a.1 { c } else { a }).0;
            assert!(w < tolerance, "{label}: {what} differs by {w:e} relative");
            case_worst = case_worst.max(w);
            compared += 1;
        }
        assert!(compared >= 10, "{label}: only {compared} valid random states");
        println!("{label}: {compared} states, worst relative difference {case_worst:.1e}");
        overall = overall.max(case_worst);
    }
    println!("overall worst relative difference {overall:.1e}: {fields:?}");
}

#[test]
fn the_joint_jacobian_of_the_recursion_equals_the_dense_columns() {
    // the exact Jacobian solves its columns with the recursion's factor: the same as central
    // differences of the dense balance
    let mut model = preset("thesis-flex").unwrap();
    model.dof = Dof::Free;
    let (assembly, _) = Assembly::new(&model).unwrap();
    let n = assembly.dimension();
    let mut y = assembly.initial_state();
    for (i, v) in y[8..].iter_mut().enumerate() {
        *v = 0.2 + 0.1 * ((i * 3 % 5) as f64 / 5.0 - 0.4);
    }
    let mut jac = nalgebra::DMatrix::<f64>::zeros(n, n);
    assembly.joint_jacobian(0.3, &y, &mut jac).expect("available").unwrap();
    let h = 1e-5;
    for j in 8..n {
        let (mut yp, mut ym) = (y.clone(), y.clone());
        yp[j] += h;
        ym[j] -= h;
        let (fp, fm) = (assembly.evaluate_dense(0.3, &yp).unwrap(), assembly.evaluate_dense(0.3, &ym).unwrap());
        let scale = jac.column(j).amax();
        for i in 0..n {
            let fd = (fp.rates[i] - fm.rates[i]) / (2.0 * h);
            assert!((fd - jac[(i, j)]).abs() < 5e-6 * scale, "({i}, {j}): {fd:e} vs {:e}", jac[(i, j)]);
        }
    }
}
