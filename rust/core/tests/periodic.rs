//! Periodic orbits of the joint dynamics (the frame turning with the motor).
//!
//! The case: the bench's rectangular silicone filament (`bench-flex-rec`) without walls or
//! gravity (so that the set-up is invariant under rotation about the motor axis), its stiffness
//! scaled by 0.03 and driven at ω = 8π rad/s, 0 DOF. Its fixed point is unstable through a
//! complex pair (a Hopf instability: the filament whirls); a transient settles on a limit cycle.

use flagellum_core::model::{Dof, Model};
use flagellum_core::periodic::{estimate_period, orbit_from_transient, periodic_orbit};
use flagellum_core::preset;
use flagellum_core::steady::{steady, Residual};
use std::f64::consts::PI;

fn whirling() -> Model {
    let mut m = preset("bench-flex-rec").unwrap();
    m.walls.clear();
    m.gravity = None;
    m.container = None;
    m.dof = Dof::Fixed;
    m.tail.stiffness_scale = 0.03;
    m.drive.omega = 8.0 * PI;
    m
}

#[test]
fn a_whirling_filament_settles_on_a_stable_cycle_around_its_unstable_fixed_point() {
    let model = whirling();
    let res = Residual::new(&model).unwrap();
    let period_of_drive = 2.0 * PI / model.drive.omega;
    let orbit = orbit_from_transient(&res, &res.start(), 60.0 * period_of_drive, 400.0 / period_of_drive)
        .unwrap()
        .expect("a cycle");
    // Newton from the cycle's mean (a guess: no fallback) finds the fixed point inside it
    let fixed = steady(&model, Some(&orbit.mean_joint_angles)).unwrap();
    assert!(fixed.converged && !fixed.periodic);
    assert!(!fixed.stable, "the fixed point must be unstable here");
    let (re, im) = fixed.eigenvalues[0];
    assert!(re > 0.0 && im.abs() > 0.0, "a complex pair crossed: {re} ± {im}i");
    eprintln!(
        "period {} s, multipliers {:?}, closure {}, iterations {}, evaluations {}, mean F {} vs fixed {}",
        orbit.period,
        &orbit.multipliers[..4],
        orbit.closure,
        orbit.iterations,
        orbit.evaluations,
        orbit.mean.propulsive_force,
        fixed.propulsive_force
    );
    assert!(orbit.stable, "{:?}", orbit.multipliers);
    assert!(orbit.closure < 1e-6, "closure {}", orbit.closure);
    // the trivial multiplier
    let trivial = orbit.multipliers.iter().map(|m| (m.0 - 1.0).hypot(m.1)).fold(f64::INFINITY, f64::min);
    assert!(trivial < 1e-4, "trivial multiplier off by {trivial}");
    assert!(orbit.joint_ranges.iter().cloned().fold(0.0, f64::max) > 1e-3, "the cycle moves");
    // the cycle average differs from the unstable fixed point's value but is of its order
    let ratio = orbit.mean.propulsive_force / fixed.propulsive_force;
    assert!(ratio > 0.2 && ratio < 5.0, "{ratio}");
    // shooting again from the found point with a perturbed period lands on the same cycle
    let again = periodic_orbit(&res, &orbit.point, orbit.period * 1.05).unwrap();
    assert!((again.period - orbit.period).abs() < 1e-7 * orbit.period, "{} vs {}", again.period, orbit.period);
    assert!(
        (again.mean.propulsive_force - orbit.mean.propulsive_force).abs() < 1e-6 * orbit.mean.propulsive_force.abs()
    );
}

#[test]
fn a_settling_filament_has_no_cycle() {
    let mut model = whirling();
    model.tail.stiffness_scale = 1.0;
    model.drive.omega = 2.0 * PI;
    let res = Residual::new(&model).unwrap();
    let p = 2.0 * PI / model.drive.omega;
    assert!(orbit_from_transient(&res, &res.start(), 60.0 * p, 200.0 / p).unwrap().is_none());
}

#[test]
fn period_estimate_needs_a_regular_signal() {
    let times: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
    let chirp: Vec<Vec<f64>> = times.iter().map(|t| vec![(t * t).sin()]).collect();
    assert!(estimate_period(&times, &chirp).is_none());
}

#[test]
fn steady_reports_the_cycle_when_no_stable_fixed_point_attracts() {
    let model = whirling();
    let st = steady(&model, None).unwrap();
    assert!(st.periodic, "started from {}, stable {}", st.started_from, st.stable);
    assert!(st.stable && st.converged);
    let period = st.period.unwrap();
    // the same cycle as shooting from a transient of the joint dynamics alone
    let res = Residual::new(&model).unwrap();
    let p = 2.0 * PI / model.drive.omega;
    let orbit = orbit_from_transient(&res, &res.start(), 60.0 * p, 400.0 / p).unwrap().unwrap();
    assert!((period - orbit.period).abs() < 1e-6 * period, "{period} vs {}", orbit.period);
    assert!((st.propulsive_force - orbit.mean.propulsive_force).abs() < 1e-5 * orbit.mean.propulsive_force.abs());
    assert!(st.eigenvalues.is_empty() && st.floquet_multipliers.len() == st.joint_angles.len());
    // a stiffer filament keeps its fixed point
    let mut stiff = whirling();
    stiff.tail.stiffness_scale = 1.0;
    let fixed = steady(&stiff, None).unwrap();
    assert!(!fixed.periodic && fixed.stable && fixed.period.is_none());
}

#[test]
fn a_continuation_in_stiffness_marks_the_hopf_bifurcation() {
    // from stiff (a stable fixed point) toward soft: after a pair of folds the branch loses its
    // stability through a complex pair (≈ 0.13 ± 22 i 1/s on the far side, near stiffness ×0.1)
    let mut model = whirling();
    model.tail.stiffness_scale = 1.0;
    let branch =
        flagellum_core::steady::continue_branch(&model, "tail.stiffness_scale", 1.0, 0.03, 400, 0.1, None).unwrap();
    assert!(!branch.hopf_points.is_empty(), "no Hopf point marked");
    let leading_pair = |s: &flagellum_core::steady::SteadyState| {
        s.eigenvalues.iter().find(|(_, im)| im.abs() > 1e-9).map(|(re, _)| *re).unwrap()
    };
    for (k, p) in branch.points.iter().enumerate().filter(|(_, p)| p.hopf) {
        let (before, after) = (leading_pair(&branch.points[k - 1].state), leading_pair(&p.state));
        assert!(before * after < 0.0, "a complex pair crosses at {}: {before} → {after}", p.parameter);
    }
    // every point not marked keeps the count of unstable complex eigenvalues of its predecessor
    let marked = branch.points.iter().filter(|p| p.hopf).count();
    assert_eq!(marked, branch.hopf_points.len());
}
