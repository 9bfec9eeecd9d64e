//! Inertia of the body, crank and links (`inertia = true`): limits, conservation laws, a closed-form
//! steady angle, steady = transient, and bad input. Numbers are printed with `--nocapture`.

use flagellum_core::integrate::{integrate, Method, Options};
use flagellum_core::model::Dof;
use flagellum_core::steady::steady;
use flagellum_core::*;
use serde_json::{json, Value};
use std::f64::consts::PI;

/// A short revolute filament with linear springs (3 links, Cox, centroid), 0 DOF, ω = 2π.
fn small(inertia: bool) -> Value {
    let mut v = serde_json::to_value(preset("thesis-flex").unwrap()).unwrap();
    v["tail"]["n_links"] = json!(3);
    v["tail"]["stiffness"] = json!({"kind": "linear", "k": [2e-9, 1e-9, 1e-9]});
    v["tail"]["start"] = json!("design");
    v["inertia"] = json!(inertia);
    v["solver"]["revolutions"] = json!(2.0);
    v
}

fn model(v: &Value) -> Model {
    Model::from_value(v).unwrap()
}

fn options(rtol: f64, atol: f64, max_step: f64) -> Options {
    Options {
        rtol,
        atol,
        max_steps: 10_000_000,
        max_step,
        initial_step: None,
        fixed_step: None,
        jacobian_reuse: 1,
        method: Method::Rodas4,
        dense_output: true,
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------------------------
// Inertia off is today's model.

#[test]
fn explicit_inertia_false_equals_the_default_for_every_preset() {
    for name in preset_names() {
        for dof in [Dof::Fixed, Dof::Axial, Dof::Free] {
            let mut base = preset(name).unwrap();
            base.dof = dof;
            base.solver.revolutions = 0.25;
            base.solver.output_per_revolution = 4;
            let mut v = serde_json::to_value(&base).unwrap();
            let default = model(&v);
            v["inertia"] = json!(false);
            v["added_mass"] = json!(false);
            let explicit = model(&v);
            assert!(!default.inertia && !default.added_mass);
            let (a, b) = (simulate(&default).unwrap(), simulate(&explicit).unwrap());
            assert_eq!(a.status, b.status, "{name} {dof:?}");
            let (ja, jb) = (a.joint_angles.last().unwrap(), b.joint_angles.last().unwrap());
            assert!(max_diff(ja, jb) <= 1e-10, "{name} {dof:?}: joints differ");
            let (fa, fb) = (a.summary.propulsive_force, b.summary.propulsive_force);
            assert!((fa - fb).abs() <= 1e-10 * fa.abs().max(1e-30), "{name} {dof:?}: force {fa:e} vs {fb:e}");
            assert!((a.summary.motor_torque - b.summary.motor_torque).abs() <= 1e-10 * a.summary.motor_torque.abs());
            if flagellum_core::steady::check_invariant(&default).is_ok() && dof != Dof::Free {
                let (sa, sb) = (steady(&default, None).unwrap(), steady(&explicit, None).unwrap());
                assert!(max_diff(&sa.joint_angles, &sb.joint_angles) <= 1e-10, "{name} {dof:?}: steady differs");
                assert!((sa.motor_torque - sb.motor_torque).abs() <= 1e-10 * sa.motor_torque.abs());
            }
        }
    }
}

#[test]
fn the_state_layout_names_every_slot() {
    let (off, _) = Assembly::new(&model(&small(false))).unwrap();
    let l = off.layout();
    assert_eq!((l.dimension(), l.joints(), l.velocities().len()), (11, 8..11, 0));
    let mut v = small(true);
    v["dof"] = json!(2);
    let (on, _) = Assembly::new(&model(&v)).unwrap();
    let l = on.layout();
    assert_eq!((l.motor(), l.joints(), l.body_rates(), l.joint_rates(), l.dimension()), (7, 8..11, 11..13, 13..16, 16));
    assert_eq!(on.initial_state().len(), on.dimension());
}

// ---------------------------------------------------------------------------------------------
// The inertialess limit.

/// With the filament's density ρ_s → 0 (and no added mass) the equations of motion relax onto
/// the inertialess balance within the time m/ζ ∝ ρ_s; after that the motion differs from the
/// inertialess one by O(St) ∝ ρ_s. The end-of-run joint angles after two revolutions at
/// ρ_s = 100 and 10 kg/m³ (St = 2.3e-3, 2.3e-4) differ from the inertialess run by errors in the
/// ratio 10 (within 20 %).
#[test]
fn vanishing_density_tends_to_the_inertialess_motion() {
    let tight = |v: &mut Value| {
        v["solver"]["rtol"] = json!(1e-9);
        v["solver"]["atol"] = json!(1e-12);
        v["solver"]["method"] = json!("rodas4");
    };
    let reference = {
        let mut v = small(false);
        tight(&mut v);
        simulate(&model(&v)).unwrap()
    };
    let q0 = reference.joint_angles.last().unwrap().clone();
    let mut errors = Vec::new();
    for rho in [100.0, 10.0] {
        let mut v = small(true);
        v["tail"]["density"] = json!(rho);
        v["body"]["density"] = json!(rho);
        tight(&mut v);
        let s = simulate(&model(&v)).unwrap();
        assert!(s.status == Status::Ok || s.status == Status::NotSteady, "{}", s.message);
        let err = max_diff(s.joint_angles.last().unwrap(), &q0);
        println!(
            "ρ_s = {rho} kg/m³: |Δq|∞ = {err:.3e} rad (St = {:.2e}, {} steps)",
            s.summary.stokes_number, s.stats.steps
        );
        errors.push(err);
    }
    let ratio = errors[0] / errors[1];
    assert!((ratio / 10.0 - 1.0).abs() < 0.2, "error ratio {ratio} for a density ratio of 10");
    assert!(errors[0] < 1e-2, "the inertial correction at St = 2e-3 is small: {:e}", errors[0]);
}

// ---------------------------------------------------------------------------------------------
// Conservation without a fluid.

/// The free elastic chain in vacuum (drag removed, motor held: [`Assembly::without_fluid`]) from
/// the deflected design pose at rest: a conservative system, so the kinetic plus elastic energy
/// is constant, and with a free body (6 DOF) the linear momentum and the angular momentum about
/// the origin stay zero. Over ≥ 100 periods of the first joint's oscillation (counted by the sign
/// changes of its rate), at rtol = 1e-10: the energy to a relative 1e-6, the momenta to 1e-6 of
/// their scale (mass × largest speed, and × chain length).
#[test]
fn a_free_chain_in_vacuum_conserves_energy_and_momentum() {
    let mut v = small(true);
    v["dof"] = json!(6);
    let (assembly, _) = Assembly::new(&model(&v)).unwrap();
    let mut vacuum = assembly.without_fluid().unwrap();
    // RODAS with every column that moves (orientation and motor angle at 6 DOF)
    vacuum.method = flagellum_core::model::IntegratorMethod::Rodas4;
    let y0 = vacuum.initial_state();
    let e0 = vacuum.kinetic_energy(0.0, &y0).unwrap() + vacuum.elastic_energy(&y0);
    assert!(e0 > 0.0);
    // the softest mode: a link of m L²/3 on the softest spring
    let masses = vacuum.mass_model().unwrap();
    let link = &masses.pieces[1];
    let l = model(&v).link_lengths()[0];
    let period = 2.0 * PI * (link.mass * l * l / 3.0 / 1e-9).sqrt();
    let t_end = 150.0 * period;
    let times: Vec<f64> = (0..=6000).map(|k| k as f64 * t_end / 6000.0).collect();
    let layout = vacuum.layout();
    let mut worst_energy = 0.0_f64;
    let (mut worst_p, mut worst_l, mut speed) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut crossings = 0;
    let mut last_rate = 0.0;
    let outcome = integrate(&vacuum, 0.0, &y0, &times, &options(1e-10, 1e-16, period / 20.0), |t, y| {
        let e = vacuum.kinetic_energy(t, y).unwrap() + vacuum.elastic_energy(y);
        worst_energy = worst_energy.max((e - e0).abs() / e0);
        let (p, h) = vacuum.momentum(t, y).unwrap();
        worst_p = worst_p.max(p.iter().map(|x| x.abs()).fold(0.0, f64::max));
        worst_l = worst_l.max(h.iter().map(|x| x.abs()).fold(0.0, f64::max));
        let rate = y[layout.joint_rates().start] * vacuum.velocity_scale();
        speed = speed.max(rate.abs() * l);
        if rate * last_rate < 0.0 {
            crossings += 1;
        }
        last_rate = rate;
    });
    assert_eq!(outcome.status, Status::Ok, "{}", outcome.message);
    let total: f64 = masses.pieces.iter().map(|p| p.mass).sum::<f64>() + masses.body[(0, 0)];
    let p_scale = total * speed;
    println!(
        "vacuum: {crossings} sign changes of q̇₁, energy drift {worst_energy:.2e}, |p| {:.2e}, |L| {:.2e} (scaled)",
        worst_p / p_scale,
        worst_l / (p_scale * 3.0 * l)
    );
    assert!(crossings >= 200, "{crossings} half-periods");
    assert!(worst_energy < 1e-6, "energy drift {worst_energy:e}");
    assert!(worst_p < 1e-6 * p_scale, "linear momentum {worst_p:e} (scale {p_scale:e})");
    assert!(worst_l < 1e-6 * p_scale * 3.0 * l, "angular momentum {worst_l:e}");
}

// ---------------------------------------------------------------------------------------------
// A closed-form steady angle.

/// One rigid link (length L, radius a, mass m = ρπa²L) on a linear spring k, its joint on the
/// motor axis (crank.tilt = 0), spun at ω about that axis, which is tilted by the pitch angle β
/// out of the link's swing plane (the joint axis x₁ = (0, −cos β, sin β)).
///
/// The link direction is e = cos(q) z₁ − sin(q) y₁ with y₁ = (1, 0, 0), z₁ = (0, sin β, cos β)
/// (right-handed, h = 1). Rotating rigidly about the fixed point P on the axis at ω = ω ẑ, the link
/// needs the torque ω × (I_P ω) about P, I_P = I_t (1 − eeᵀ) + I_a eeᵀ with I_t = m(L²/3 + a²/4),
/// I_a = m a²/2: ω × (I_P ω) = ω² (I_a − I_t)(e·ẑ) ẑ × e, whose component on the joint axis is,
/// with e·ẑ = cos q cos β and x₁·(ẑ × e) = sin q cos β,
/// ```text
/// N(q) = ω² (I_a − I_t) cos²β sin q cos q.
/// ```
/// The drag on a link turning about a point on its spin axis has the same moment about the joint
/// axis at every q (the velocity ω ẑ × s e is normal to e, and ẑ·x₁ − (e·ẑ)(e·x₁) = sin β), so the
/// inertialess angle q₀ has k q₀ = Q_drag, and with inertia −k q + Q_drag = N(q):
/// ```text
/// k (q − q₀) = ½ ω² (I_t − I_a) cos²β sin 2q,
/// ```
/// the centrifugal term swinging the link away from the axis. Solved here by Newton and compared
/// with the steady solver (relative 1e-6 in q − q₀).
#[test]
fn a_spun_link_on_a_spring_reaches_the_centrifugal_steady_angle() {
    let mut v = serde_json::to_value(preset("thesis-flex").unwrap()).unwrap();
    let k = 1e-9;
    let (l, a, rho) = (1.5e-3, 0.06e-3, 2.0e5);
    v["tail"]["n_links"] = json!(1);
    v["tail"]["link_lengths"] = json!([l]);
    v["tail"]["stiffness"] = json!({"kind": "linear", "k": [k]});
    v["tail"]["density"] = json!(rho);
    v["crank"]["tilt"] = json!(0.0);
    let off = model(&v);
    v["inertia"] = json!(true);
    let on = model(&v);
    let s0 = steady(&off, None).unwrap();
    let s1 = steady(&on, None).unwrap();
    assert!(s0.converged && s1.converged, "{} {}", s0.residual, s1.residual);
    let (q0, q1) = (s0.joint_angles[0], s1.joint_angles[0]);
    let m = rho * PI * a * a * l;
    let (it, ia) = (m * (l * l / 3.0 + a * a / 4.0), m * a * a / 2.0);
    let beta = off.helix().pitch_angle();
    let omega = off.drive.omega;
    let c = 0.5 * omega * omega * (it - ia) * beta.cos().powi(2);
    let mut q = q0;
    for _ in 0..50 {
        let g = k * (q - q0) - c * (2.0 * q).sin();
        let dg = k - 2.0 * c * (2.0 * q).cos();
        q -= g / dg;
    }
    println!("q₀ = {q0:.6} rad, steady with inertia {q1:.8} rad, closed form {q:.8} rad");
    assert!((q - q0).abs() > 0.05 * q0.abs(), "the centrifugal term matters in this set-up");
    assert!(((q1 - q0) / (q - q0) - 1.0).abs() < 1e-6, "q − q₀ = {:e} vs {:e}", q1 - q0, q - q0);
    assert!(s1.stable);
}

// ---------------------------------------------------------------------------------------------
// Steady = transient.

/// At 2 DOF (the body free to swim and turn about the axis) with inertia and added mass, the
/// steady state equals the end of a 30-revolution transient (RODAS, rtol 1e-9) to a relative 1e-6 in the
/// joint angles and the body rates.
#[test]
fn the_steady_state_with_inertia_is_the_end_of_the_transient() {
    let mut v = small(true);
    v["dof"] = json!(2);
    v["added_mass"] = json!(true);
    v["tail"]["density"] = json!(1.0e4);
    v["solver"]["revolutions"] = json!(30.0);
    v["solver"]["rtol"] = json!(1e-9);
    v["solver"]["atol"] = json!(1e-12);
    v["solver"]["method"] = json!("rodas4");
    let m = model(&v);
    let sim = simulate(&m).unwrap();
    assert_eq!(sim.status, Status::Ok, "{}", sim.message);
    let st = steady(&m, None).unwrap();
    assert!(st.converged && st.stable, "{st:?}");
    let end = sim.joint_angles.last().unwrap();
    let scale = end.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let dq = max_diff(end, &st.joint_angles) / scale;
    let du = (sim.swimming_speed.last().unwrap() - st.swimming_speed).abs() / st.swimming_speed.abs();
    let dw = (sim.body_rotation_rate.last().unwrap() - st.body_rotation_rate).abs() / st.body_rotation_rate.abs();
    println!(
        "steady vs transient: joints {dq:.2e}, speed {du:.2e}, rotation {dw:.2e}; eigenvalues {:?}",
        &st.eigenvalues[..2]
    );
    assert!(dq < 1e-6 && du < 1e-6 && dw < 1e-6, "{dq:e} {du:e} {dw:e}");
    // and the inertia changes the steady state (St = ρ_s|ω|a²/μ = 0.23)
    let mut off = v.clone();
    off["inertia"] = json!(false);
    let s_off = steady(&model(&off), None).unwrap();
    assert!(max_diff(&s_off.joint_angles, &st.joint_angles) > 1e-4);
    assert_eq!(st.eigenvalues.len(), 2 * 3 + 2);
}

// ---------------------------------------------------------------------------------------------
// Dimensionless numbers.

#[test]
fn reynolds_and_stokes_numbers_are_reported_and_warned_about() {
    let m = preset("thesis-flex").unwrap();
    let h = m.helix();
    let re = 2.0 * 1000.0 * 2.0 * PI * h.amplitude * h.alpha() * h.filament_radius / 1e-3;
    let st = 1000.0 * 2.0 * PI * 0.06e-3_f64.powi(2) / 1e-3;
    assert!((m.reynolds_number() - re).abs() < 1e-12 * re);
    assert!((m.stokes_number() - st).abs() < 1e-12 * st);
    // Re = |ω|/ω_max of the thesis's eq 4.47
    let omega_max = h.omega_max(&flagellum_core::design::Fluid { viscosity: 1e-3, density: 1000.0 });
    assert!((m.reynolds_number() - 2.0 * PI / omega_max).abs() < 1e-12);
    let mut small_run = m.clone();
    small_run.solver.revolutions = 0.25;
    let s = simulate(&small_run).unwrap();
    assert_eq!((s.summary.reynolds_number, s.summary.stokes_number), (m.reynolds_number(), m.stokes_number()));
    // St = 0.023 < 0.1: no warning; a dense filament (St = 0.23) with inertia off is warned
    // about, not with inertia on
    let warned = |m: &Model| m.validate().unwrap().iter().any(|w| w.contains("Stokes number"));
    assert!(!warned(&m));
    let mut dense = m.clone();
    dense.tail.density = Some(1e4);
    assert!(warned(&dense), "St = {}", dense.stokes_number());
    dense.inertia = true;
    assert!(!warned(&dense));
    // the fluid's Stokes number: ω = 20π in water gives ρ_f|ω|a²/μ = 0.23
    let mut fast = m.clone();
    fast.drive.omega = 20.0 * PI;
    assert!(warned(&fast));
}

// ---------------------------------------------------------------------------------------------
// Bad input.

fn refused(v: &Value, field: &str) {
    match Model::from_value(v).and_then(|m| Assembly::new(&m).map(|_| ())) {
        Err(CoreError::InvalidParameter { name, .. }) => assert_eq!(name, field),
        other => panic!("{field}: expected an invalid-parameter error, got {other:?}"),
    }
}

#[test]
fn bad_inertia_input_is_refused_naming_the_field() {
    for bad in [json!(-1.0), json!(f64::NAN), json!("x")] {
        let mut v = small(true);
        v["tail"]["density"] = bad.clone();
        if bad.is_number() {
            refused(&v, "tail.density");
        }
        let mut v = small(true);
        v["body"]["density"] = bad;
        if v["body"]["density"].is_number() {
            refused(&v, "body.density");
        }
    }
    let mut v = small(true);
    v["tail"]["density"] = json!(-5.0);
    refused(&v, "tail.density");
    let mut v = small(true);
    v["body"]["density"] = json!(-5.0);
    refused(&v, "body.density");
    // a massless chain
    let mut v = small(true);
    v["tail"]["density"] = json!(0.0);
    refused(&v, "tail.density");
    // ... which added mass makes massive
    v["added_mass"] = json!(true);
    assert!(Assembly::new(&model(&v)).is_ok());
    // a resistance body: inertia required, SPD, not singular
    let mut r = [[0.0; 6]; 6];
    for (i, row) in r.iter_mut().enumerate() {
        row[i] = if i < 3 { 1e-5 } else { 1e-12 };
    }
    let mut v = small(true);
    v["dof"] = json!(2);
    v["body"] = json!({"kind": "resistance", "matrix": r});
    refused(&v, "body.inertia");
    let mut bad = [[0.0; 6]; 6];
    for (i, row) in bad.iter_mut().enumerate() {
        row[i] = 1e-6;
    }
    bad[0][0] = -1e-6;
    v["body"]["inertia"] = json!(bad);
    refused(&v, "body.inertia");
    bad[0][0] = 1e-6;
    bad[0][1] = 5e-7;
    refused(&v, "body.inertia"); // not symmetric
    bad[1][0] = 5e-7;
    bad[2][2] = 1e-30; // positive definite but singular to round-off
    refused(&v, "body.inertia");
    bad[2][2] = 1e-6;
    v["body"]["inertia"] = json!(bad);
    assert!(Assembly::new(&model(&v)).is_ok());
    // Stokeslets are not modelled with inertia
    let mut v = small(true);
    v["hydrodynamics"] = json!("stokeslet");
    refused(&v, "inertia");
}

#[test]
fn inertia_is_refused_for_a_stokeslet_free_vibration_without_masses() {
    let (off, _) = Assembly::new(&model(&small(false))).unwrap();
    assert!(off.without_fluid().is_err());
    assert!(off.kinetic_energy(0.0, &off.initial_state()).is_none());
}

// ---------------------------------------------------------------------------------------------
// Error control of the velocity slots.

/// ∂(velocity rates)/∂(velocity slots) by central differences at `y` (n × n block).
fn velocity_block(assembly: &Assembly, time: f64, y: &[f64]) -> nalgebra::DMatrix<f64> {
    use flagellum_core::integrate::OdeSystem;
    let slots = assembly.layout().velocities();
    let n = slots.len();
    let mut block = nalgebra::DMatrix::<f64>::zeros(n, n);
    for (jc, j) in slots.clone().enumerate() {
        let h = 1e-4;
        let (mut yp, mut ym) = (y.to_vec(), y.to_vec());
        yp[j] += h;
        ym[j] -= h;
        let (mut fp, mut fm) = (vec![0.0; y.len()], vec![0.0; y.len()]);
        assembly.rates(time, &yp, &mut fp).unwrap();
        assembly.rates(time, &ym, &mut fm).unwrap();
        for (ic, i) in slots.clone().enumerate() {
            block[(ic, jc)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    block
}

#[test]
fn the_velocity_relaxation_rate_is_the_slowest_decay_of_the_velocities() {
    // at a slow drive (ω = 1e-3 rad/s: slower, and the differences of u = ω·v drown in the
    // round-off of the spring torques) the velocity-product terms vanish and ∂u̇/∂u = −M⁻¹D, whose slowest
    // eigenvalue is −λ_min; 0, 2 and 6 DOF (the body's drag and mass enter)
    for dof in [0, 2, 6] {
        let mut v = small(true);
        v["dof"] = json!(dof);
        v["drive"]["omega"] = json!(1e-3);
        v["tail"]["start"] = json!("design");
        let (a, _) = Assembly::new(&model(&v)).unwrap();
        let y = a.initial_state();
        let rate = a.velocity_relaxation_rate(&y).expect("a rate");
        let eigen = velocity_block(&a, 0.0, &y).complex_eigenvalues();
        let slowest = eigen.iter().map(|e| e.re).fold(f64::NEG_INFINITY, f64::max);
        assert!(eigen.iter().all(|e| e.im.abs() < 1e-6 * e.re.abs()), "dof {dof}: {eigen:?}");
        println!("dof {dof}: λ_min = {rate:.6e} 1/s, slowest eigenvalue of ∂u̇/∂u {slowest:.6e}");
        assert!((slowest + rate).abs() < 1e-5 * rate, "dof {dof}: {slowest:e} vs −{rate:e}");
        // the mass scales with the density, the drag does not
        let mut heavy = v.clone();
        heavy["tail"]["density"] = json!(3000.0);
        heavy["body"]["density"] = json!(3000.0);
        v["tail"]["density"] = json!(1000.0);
        v["body"]["density"] = json!(1000.0);
        let (light, _) = Assembly::new(&model(&v)).unwrap();
        let (heavy, _) = Assembly::new(&model(&heavy)).unwrap();
        let (rl, rh) = (light.velocity_relaxation_rate(&y).unwrap(), heavy.velocity_relaxation_rate(&y).unwrap());
        assert!((rl / rh - 3.0).abs() < 1e-12, "dof {dof}: {rl:e} / {rh:e}");
    }
}

#[test]
fn the_velocity_error_weight_and_the_answer_it_gives() {
    use flagellum_core::integrate::OdeSystem;
    let (off, _) = Assembly::new(&model(&small(false))).unwrap();
    assert!(off.error_weights().is_empty() && off.velocity_relaxation_rate(&off.initial_state()).is_none());
    let on_model = model(&small(true));
    let (on, _) = Assembly::new(&on_model).unwrap();
    let rate = on.velocity_relaxation_rate(&on.initial_state()).unwrap();
    let w = on.velocity_error_weight();
    assert!((w - (2.0 * PI / rate).min(1.0)).abs() < 1e-15 && w < 1.0, "{w} from λ_min = {rate}");
    let weights = on.error_weights();
    let l = on.layout();
    assert!(weights[..l.velocities().start].iter().all(|x| *x == 1.0));
    assert!(weights[l.velocities()].iter().all(|x| *x == w));
    // a chain without drag (in vacuum) has no relaxation: full weight
    let vacuum = on.without_fluid().unwrap();
    assert!(vacuum.velocity_relaxation_rate(&vacuum.initial_state()).is_none());
    assert_eq!(vacuum.velocity_error_weight(), 1.0);
    // the default run against a tight one: the thrust and torque of the last revolution agree
    // to the accuracy the default tolerances give without inertia (~5e-6)
    let default = simulate(&on_model).unwrap();
    let mut tight = on_model.clone();
    tight.solver.rtol = Some(1e-9);
    tight.solver.atol = 1e-13;
    tight.solver.max_steps = 10_000_000;
    let tight = simulate(&tight).unwrap();
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let (df, dt) = (
        rel(default.summary.propulsive_force, tight.summary.propulsive_force),
        rel(default.summary.motor_torque, tight.summary.motor_torque),
    );
    println!("default {:?}\ntight   {:?}\nthrust {df:.1e}, torque {dt:.1e}", default.stats, tight.stats);
    assert!(df < 5e-6 && dt < 5e-6, "thrust {df:e}, torque {dt:e}");
}

// ---------------------------------------------------------------------------------------------
// The exact Jacobian of the equations of motion.

/// A moving, bent state of `assembly`: joint angles and rates, body rates, a turned body and
/// motor (every term of the Jacobian exercised).
fn moving_state(assembly: &Assembly) -> Vec<f64> {
    let l = assembly.layout();
    let mut y = assembly.initial_state();
    for (i, slot) in l.joints().enumerate() {
        y[slot] = 0.2 + 0.15 * ((i * 5 % 7) as f64 / 7.0 - 0.4);
    }
    for (i, slot) in l.velocities().enumerate() {
        y[slot] = 0.3 * ((i * 3 % 5) as f64 / 5.0 - 0.45);
    }
    let (s, c) = (0.2f64.sin(), 0.2f64.cos());
    y[l.orientation()].copy_from_slice(&[c, 0.0, 0.6 * s, 0.8 * s]);
    y[l.motor()] = 0.9;
    y
}

/// Central differences of the rates in column `j` (step `h` in the state's units).
fn central(assembly: &Assembly, y: &[f64], j: usize, h: f64) -> Vec<f64> {
    use flagellum_core::integrate::OdeSystem;
    let n = y.len();
    let (mut yp, mut ym) = (y.to_vec(), y.to_vec());
    yp[j] += h;
    ym[j] -= h;
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    assembly.rates(0.5, &yp, &mut fp).unwrap();
    assembly.rates(0.5, &ym, &mut fm).unwrap();
    fp.iter().zip(&fm).map(|(p, m)| (p - m) / (2.0 * h)).collect()
}

/// Filaments with inertia for the Jacobian: revolute (odd-power springs), universal and
/// spherical joints, a rectangular section (not axisymmetric), added mass, heavy pieces (the
/// velocity-product terms large), at 0, 2 and 6 DOF.
fn jacobian_cases() -> Vec<(String, Value)> {
    let mut out = Vec::new();
    for dof in [0, 2, 6] {
        let mut flex = serde_json::to_value(preset("thesis-flex").unwrap()).unwrap();
        flex["tail"]["n_links"] = json!(4);
        flex["tail"]["stiffness"]["m"] = json!([0.7, 1.7, 1.5, 1.3]);
        flex["inertia"] = json!(true);
        flex["dof"] = json!(dof);
        out.push((format!("thesis-flex 4 links, dof {dof}"), flex.clone()));
        let mut heavy = flex.clone();
        heavy["tail"]["density"] = json!(2.0e5);
        heavy["body"]["density"] = json!(2.0e5);
        heavy["added_mass"] = json!(true);
        out.push((format!("heavy, added mass, dof {dof}"), heavy));
        let mut universal = serde_json::to_value(preset("bench-flex-cyl").unwrap()).unwrap();
        universal["walls"] = json!([]);
        universal["gravity"] = Value::Null;
        universal["tail"]["n_links"] = json!(4);
        universal["inertia"] = json!(true);
        universal["dof"] = json!(dof);
        out.push((format!("bench-flex-cyl in free space, 4 links, dof {dof}"), universal));
        let mut spherical = small(true);
        spherical["tail"]["joint"] = json!("spherical");
        spherical["tail"]["stiffness"] =
            json!({"kind": "linear", "k": [2e-9, 1e-9, 1e-9], "k_twist": [1e-9, 1e-9, 1e-9]});
        spherical["tail"]["density"] = json!(5.0e4);
        spherical["dof"] = json!(dof);
        out.push((format!("spherical joints, dof {dof}"), spherical));
        let mut ribbon = serde_json::to_value(preset("bench-flex-rec").unwrap()).unwrap();
        ribbon["walls"] = json!([]);
        ribbon["gravity"] = Value::Null;
        ribbon["tail"]["n_links"] = json!(3);
        ribbon["tail"]["stiffness"] = json!({"kind": "section", "youngs_modulus": 2.6e6,
            "section": {"kind": "rectangular", "width": 2.5e-3, "height": 1.25e-3}});
        ribbon["inertia"] = json!(true);
        ribbon["dof"] = json!(dof);
        out.push((format!("rectangular section, dof {dof}"), ribbon));
        // walls, gravity and a free motor: the terms of pieces moving against the walls and
        // gravity, and the motor's row and column
        let mut bench = serde_json::to_value(preset("bench-flex-cyl").unwrap()).unwrap();
        bench["tail"]["n_links"] = json!(4);
        bench["inertia"] = json!(true);
        bench["added_mass"] = json!(true);
        bench["dof"] = json!(dof);
        out.push((format!("bench-flex-cyl with walls and gravity, 4 links, dof {dof}"), bench.clone()));
        let torque = rate_driven_torque(&bench);
        out.push((format!("bench-flex-cyl with walls and gravity on a motor, dof {dof}"), on_motor(&bench, torque)));
        let mut ribbon = serde_json::to_value(preset("bench-flex-rec").unwrap()).unwrap();
        ribbon["tail"]["n_links"] = json!(3);
        ribbon["inertia"] = json!(true);
        ribbon["dof"] = json!(dof);
        out.push((format!("bench-flex-rec with walls and gravity, dof {dof}"), ribbon));
        let mut torque_driven = small(true);
        torque_driven["tail"]["density"] = json!(5.0e4);
        torque_driven["dof"] = json!(dof);
        let torque = rate_driven_torque(&torque_driven);
        torque_driven["drive"] = json!({"mode": "torque", "torque": torque});
        out.push((format!("torque drive, dof {dof}"), torque_driven));
    }
    out
}

/// The motor torque of `v` (rate-driven) at its initial state [N·m].
fn rate_driven_torque(v: &Value) -> f64 {
    let (assembly, _) = Assembly::new(&model(v)).unwrap();
    let torque = assembly.evaluate_output(0.5, &assembly.initial_state()).unwrap().motor_torque;
    assert!(torque > 0.0, "{torque}");
    torque
}

/// `v` on a DC motor whose output line (4:1 gearhead, efficiency 0.7) passes through its rate
/// and `torque`: stall torque 2T and no-load speed 2ω at the output, a damping T/ω.
fn on_motor(v: &Value, torque: f64) -> Value {
    let omega = v["drive"]["omega"].as_f64().unwrap();
    let (g, eta) = (4.0, 0.7);
    let mut m = v.clone();
    m["drive"] = json!({"mode": "motor", "stall_torque": 2.0 * torque / (g * eta),
        "no_load_speed": 2.0 * omega * g, "gear_ratio": g, "gear_efficiency": eta});
    m
}

#[test]
fn the_inertial_jacobian_equals_central_differences() {
    use flagellum_core::integrate::OdeSystem;
    for (name, v) in jacobian_cases() {
        let (assembly, _) = Assembly::new(&model(&v)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(assembly.inertial_jacobian_available(), "{name}");
        let n = assembly.dimension();
        let l = assembly.layout();
        let y = moving_state(&assembly);
        let mut analytic = nalgebra::DMatrix::<f64>::zeros(n, n);
        let supplied = assembly.jacobian(0.5, &y, &mut analytic).expect("supplied").unwrap();
        let expected: Vec<usize> = l.joints().chain(l.velocities()).collect();
        assert_eq!(supplied, expected, "{name}");
        // the same state at rest: what the velocities (Coriolis, centrifugal, the moving drag)
        // add to the Jacobian
        let mut rest = y.clone();
        rest[l.velocities()].iter_mut().for_each(|x| *x = 0.0);
        let (mut worst, mut effect): (f64, f64) = (0.0, 0.0);
        for j in expected {
            let scale = analytic.column(j).abs().max().max(1e-300);
            let fd = central(&assembly, &y, j, 1e-4);
            let fd_rest = central(&assembly, &rest, j, 1e-6);
            for i in 0..n {
                let e = (fd[i] - analytic[(i, j)]).abs() / scale;
                if e > 1e-6 && std::env::var_os("JAC_DEBUG").is_some() {
                    println!(
                        "  col {j} row {i}: analytic {:e} central {:e} (scale {scale:e})",
                        analytic[(i, j)],
                        fd[i]
                    );
                }
                worst = worst.max(e);
                effect = effect.max((fd[i] - fd_rest[i]).abs() / scale);
            }
        }
        println!("{name}: max |analytic − central| / column = {worst:.1e}; the velocities change it by {effect:.1e}");
        // central differences at 1e-4 carry round-off of ~1e-6 of a column here (the twist of a
        // spherical joint has a tiny rotary inertia); a missing term would be ~1e-2
        assert!(worst < 2e-5, "{name}: {worst:e}");
        assert!(effect > 1e-2, "{name}: the velocities change the Jacobian by only {effect:e}");
    }
}

#[test]
fn the_inertial_jacobian_is_refused_where_it_does_not_apply() {
    // without inertia the inertialess joint Jacobian applies instead; inertia with Stokeslets is
    // refused at input
    let (a, _) = Assembly::new(&model(&small(false))).unwrap();
    assert!(!a.inertial_jacobian_available());
    let mut stokeslet = small(true);
    stokeslet["hydrodynamics"] = json!("stokeslet");
    let refused = Assembly::new(&model(&stokeslet)).expect_err("inertia with Stokeslets refused").to_string();
    assert!(refused.contains("inertia"), "{refused}");
}
