//! Inputs that must be refused with a clear error, runs that must say what they are, and
//! computations that must stop when interrupted — each a defect once found by trying to break
//! the core.

use flagellum_core::analytic::rft::{Handedness, Motion, RftModel};
use flagellum_core::coefficients::CoefficientSet;
use flagellum_core::design::{Fluid, Helix};
use flagellum_core::dynamics::{evaluate, Assembly, State};
use flagellum_core::model::{Dof, JointKind};
use flagellum_core::points::run_point_overrides;
use flagellum_core::steady::{continue_branch, fallback_description, steady};
use flagellum_core::*;
use serde_json::Value;
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::sync::Arc;

fn invalid_name(err: CoreError) -> String {
    match err {
        CoreError::InvalidParameter { name, .. } => name,
        other => panic!("expected an invalid parameter, got {other:?}"),
    }
}

#[test]
fn sizes_derived_from_input_are_bounded_before_anything_is_allocated() {
    let mut m = preset("thesis-flex").unwrap();
    m.solver.revolutions = 1e12;
    assert_eq!(invalid_name(m.validate().unwrap_err()), "solver.revolutions");
    let mut m = preset("thesis-flex").unwrap();
    m.solver.revolutions = 1e5;
    m.solver.output_per_revolution = 1_000_000;
    let err = m.validate().unwrap_err();
    assert!(err.to_string().contains("output values"), "{err}");
    assert_eq!(invalid_name(err), "solver.output_per_revolution");
    let mut m = preset("thesis-flex").unwrap();
    m.tail.n_links = 100_000;
    let clock = std::time::Instant::now();
    assert_eq!(invalid_name(m.validate().unwrap_err()), "tail.n_links");
    assert!(clock.elapsed().as_secs_f64() < 0.5);
    // threads of a batch
    let base = preset("thesis-rigid").unwrap().to_json();
    let cancel = Arc::new(AtomicBool::new(false));
    for threads in [0, 100_000] {
        let err =
            run_point_overrides("rft", &base, &["{}".into()], threads, &cancel, &AtomicUsize::new(0)).unwrap_err();
        assert_eq!(invalid_name(err), "threads");
    }
    // a continuation's point count and step
    let m = preset("thesis-flex").unwrap();
    assert_eq!(invalid_name(continue_branch(&m, "drive.omega", 3.0, 4.0, 0, 0.02, None).unwrap_err()), "max_points");
    for step in [-1.0, f64::NAN, 0.0] {
        assert_eq!(invalid_name(continue_branch(&m, "drive.omega", 3.0, 4.0, 10, step, None).unwrap_err()), "max_step");
    }
}

#[test]
fn a_transient_that_never_settles_is_not_steady_and_a_short_one_says_so() {
    let mut m = preset("thesis-flex").unwrap();
    m.solver.revolutions = 2.0;
    let s = simulate(&m).unwrap();
    assert_eq!(s.status, Status::NotSteady, "{}", s.message);
    assert_eq!(s.summary.revolutions_to_steady, None);
    assert!(s.message.contains("no steady state"), "{}", s.message);
    m.solver.revolutions = 1e-9;
    let s = simulate(&m).unwrap();
    assert_eq!(s.status, Status::NotSteady);
    assert!(s.message.contains("shorter than one revolution"), "{}", s.message);
    // a long enough run settles
    m.solver.revolutions = 40.0;
    let s = simulate(&m).unwrap();
    assert_eq!(s.status, Status::Ok, "{}", s.message);
    assert!(s.summary.revolutions_to_steady.is_some());
}

#[test]
fn rotation_above_the_low_reynolds_limit_warns_in_every_mode() {
    let m = preset("thesis-flex").unwrap();
    assert!(m.validate().unwrap().is_empty(), "{:?}", m.validate());
    let mut fast = m.clone();
    fast.drive.omega = 1e12;
    let warnings = fast.validate().unwrap();
    assert!(warnings.iter().any(|w| w.contains("low-Reynolds-number limit") && w.contains("19.68")), "{warnings:?}");
    let base = m.to_json();
    let cancel = Arc::new(AtomicBool::new(false));
    for mode in ["steady", "rft", "simulate"] {
        let point = r#"{"drive.omega": 25.0, "solver.revolutions": 1.0, "tail.joint": "locked"}"#;
        let rows = run_point_overrides(mode, &base, &[point.into()], 1, &cancel, &AtomicUsize::new(0)).unwrap();
        let row: Value = serde_json::from_str(&rows[0]).unwrap();
        assert_eq!(row["within_validity"], false, "{mode}: {row}");
        assert!(row["message"].as_str().unwrap().contains("low-Reynolds"), "{mode}: {row}");
    }
    let point = r#"{"drive.omega": 6.0, "tail.joint": "locked"}"#;
    let rows = run_point_overrides("rft", &base, &[point.into()], 1, &cancel, &AtomicUsize::new(0)).unwrap();
    let row: Value = serde_json::from_str(&rows[0]).unwrap();
    assert_eq!(row["within_validity"], true, "{row}");
}

#[test]
fn the_tail_may_not_start_inside_the_body_nor_enter_it() {
    let mut m = preset("thesis-flex").unwrap();
    m.crank.tilt = 3.0; // the crank points back through the body
    let err = simulate(&m).unwrap_err();
    assert!(err.to_string().contains("inside the body"), "{err}");
    assert_eq!(invalid_name(err), "tail.start");
    // over a grid of folded states, the balance refuses exactly those whose chain enters the
    // body (checked here independently from the chain's points)
    let m = preset("thesis-flex").unwrap();
    let (assembly, _) = Assembly::new(&m).unwrap();
    let radius = m.body.radius();
    let (mut inside_count, mut outside_count) = (0, 0);
    for i in 0..24 {
        for j in 0..24 {
            let mut angles = vec![0.0; m.joint_coordinates()];
            angles[0] = -3.1 + 6.2 * i as f64 / 23.0;
            angles[1] = -3.1 + 6.2 * j as f64 / 23.0;
            let state = State {
                time: 0.0,
                body_position: [0.0; 3],
                body_orientation: [1.0, 0.0, 0.0, 0.0],
                motor_angle: 0.0,
                joint_angles: angles,
            };
            let points = assembly.link_points(&state.to_vector());
            // points: crank base, crank end, link ends; segments from the crank end on
            let inside = (1..points.len() - 1).any(|k| {
                let (a, b) = (nalgebra::Vector3::from(points[k]), nalgebra::Vector3::from(points[k + 1]));
                (0..=200).any(|t| (a + (b - a) * (t as f64 / 200.0)).norm() < radius * (1.0 - 1e-6))
            }) || nalgebra::Vector3::from(points[1]).norm() < radius;
            match evaluate(&m, &state) {
                Err(CoreError::ModelValidity(msg)) => {
                    assert!(inside && msg.contains("inside the body"), "{msg}");
                    inside_count += 1;
                }
                Ok(_) => {
                    assert!(!inside, "a chain inside the body at {:?} was not refused", state.joint_angles);
                    outside_count += 1;
                }
                Err(other) => panic!("{other:?}"),
            }
        }
    }
    assert!(inside_count > 0 && outside_count > 0, "{inside_count} inside, {outside_count} outside");
}

#[test]
fn rft_speeds_do_not_depend_on_viscosity_over_the_whole_range() {
    let at = |mu: f64| {
        RftModel {
            helix: Helix::REFERENCE,
            fluid: Fluid { viscosity: mu, density: 1000.0 },
            body_radius: 0.5e-3,
            waves: 1.0,
            coefficients: CoefficientSet::Lighthill,
            handedness: Handedness::Right,
            motion: Motion::Prokaryotic,
        }
        .free(3.0)
        .unwrap()
    };
    let water = at(1e-3);
    for mu in [1e-200, 1e-3, 1e100, 1e160, 1e300] {
        let r = at(mu);
        assert!(
            (r.swimming_speed / water.swimming_speed - 1.0).abs() < 1e-12,
            "μ = {mu:e}: U = {:e}",
            r.swimming_speed
        );
        assert!((r.body_rotation_rate / water.body_rotation_rate - 1.0).abs() < 1e-12, "μ = {mu:e}");
        assert!((r.propulsive_force / (water.propulsive_force * mu / 1e-3) - 1.0).abs() < 1e-12, "μ = {mu:e}");
    }
}

#[test]
fn an_unrepresentable_similitude_blames_the_scale() {
    let err = flagellum_core::similitude::similitude(&Fluid::WATER, &flagellum_core::similitude::TELLUS_100, 1e200)
        .unwrap_err();
    assert!(err.to_string().contains("1e200"), "{err}");
    assert_eq!(invalid_name(err), "scale");
}

#[test]
fn zero_gravity_is_no_gravity_and_a_new_variant_replaces_its_table() {
    let mut value: Value = serde_json::from_str(&preset("thesis-flex").unwrap().to_json()).unwrap();
    value["gravity"] = serde_json::json!([0.0, 0.0, 0.0]);
    let m = Model::from_value(&value).unwrap();
    assert_eq!(m.gravity, None);
    assert!(steady(&m, None).unwrap().converged);
    // a sweep point switching the stiffness law gets the new law's fields only
    let base = preset("thesis-flex").unwrap().to_json();
    let point = r#"{"tail.stiffness.kind": "linear", "tail.stiffness.k": [1e-10, 1e-10]}"#;
    let rows = run_point_overrides(
        "steady",
        &base,
        &[point.into()],
        1,
        &Arc::new(AtomicBool::new(false)),
        &AtomicUsize::new(0),
    )
    .unwrap();
    let row: Value = serde_json::from_str(&rows[0]).unwrap();
    assert_eq!(row["status"], "ok", "{row}");
}

#[test]
fn efficiency_is_undefined_for_a_held_body() {
    let mut m = preset("thesis-flex").unwrap();
    let s = steady(&m, None).unwrap();
    assert_eq!(m.dof, Dof::Fixed);
    assert_eq!(s.efficiency, None);
    m.dof = Dof::Axial;
    let s = steady(&m, None).unwrap();
    assert!(s.efficiency.is_some_and(|e| e > 0.0 && e < 0.05), "{:?}", s.efficiency);
}

#[test]
fn an_installed_interruption_stops_long_computations() {
    let mut m = preset("thesis-flex").unwrap();
    m.solver.revolutions = 10.0;
    let out = cancel::with_check(|| true, || simulate(&m));
    assert_eq!(out.unwrap_err(), CoreError::Interrupted);
    let out = cancel::with_check(|| true, || steady(&m, None));
    assert_eq!(out.unwrap_err(), CoreError::Interrupted);
    let out = cancel::with_check(|| true, || continue_branch(&m, "drive.omega", 3.0, 6.0, 50, 0.05, None));
    assert_eq!(out.unwrap_err(), CoreError::Interrupted);
    // and nothing is left installed afterwards
    assert!(simulate(&m).is_ok());
    let mut rigid = m.clone();
    rigid.tail.joint = JointKind::Locked;
    assert!(simulate(&rigid).is_ok());
}

#[test]
fn the_fallback_message_is_generated_from_the_schedule() {
    use flagellum_core::steady::{
        FALLBACK_TRANSIENT_MAX_REVOLUTIONS, FALLBACK_TRANSIENT_REVOLUTIONS, HOMOTOPY_FRACTIONS,
    };
    let text = fallback_description();
    for n in [FALLBACK_TRANSIENT_REVOLUTIONS, FALLBACK_TRANSIENT_MAX_REVOLUTIONS] {
        assert!(text.contains(&format!("{n} revolutions")), "{text}");
    }
    for f in HOMOTOPY_FRACTIONS {
        assert!(text.contains(&format!("{f}")), "{text}");
    }
}

#[test]
fn a_slowly_settling_tail_has_the_state_a_long_transient_reaches() {
    // tapered 16-link thesis tails that settle only after 17 revolutions (Newton with the springs
    // kept exact converges from the design helix), and the rectangular silicone tail in free space,
    // from whose starts Newton does not converge, so that the transient fallback finds the answer:
    // each the state a 40-revolution transient ends on
    let mut cases = Vec::new();
    for (taper, omega) in [(-0.3, 8.52685), (0.5, 5.83422)] {
        let mut m = preset("thesis-flex").unwrap();
        m.tail.taper = taper;
        m.tail.n_links = 16;
        m.drive.omega = omega;
        cases.push((format!("thesis-flex, taper {taper}, ω = {omega}"), m, None));
    }
    let mut rec = preset("bench-flex-rec").unwrap();
    rec.walls.clear();
    rec.gravity = None;
    rec.tail.n_links = 12;
    rec.drive.omega = 6.0;
    cases.push(("bench-flex-rec in free space, ω = 6".to_string(), rec, Some("transient")));
    for (name, mut m, path) in cases {
        let s = steady(&m, None).unwrap();
        assert!(s.converged && s.stable, "{name}: residual {:e}", s.residual);
        if let Some(path) = path {
            assert_eq!(s.started_from, path, "{name}");
        }
        m.solver.revolutions = 40.0;
        let sim = simulate(&m).unwrap();
        let end = sim.joint_angles.last().unwrap();
        let gap = end.iter().zip(&s.joint_angles).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(gap < 1e-3, "{name}: {gap} rad from the transient's end");
    }
}

#[test]
fn sweep_overrides_switch_variants_in_any_order_and_open_named_values() {
    let base = preset("thesis-flex").unwrap().to_json();
    let cancel = Arc::new(AtomicBool::new(false));
    let run = |point: &str| -> Value {
        let rows = run_point_overrides("steady", &base, &[point.into()], 1, &cancel, &AtomicUsize::new(0)).unwrap();
        serde_json::from_str(&rows[0]).unwrap()
    };
    // the odd-power law of the preset becomes a linear one, given by a field that sorts before
    // `kind`
    let row = run(r#"{"tail.stiffness.k": [2e-10, 2e-10], "tail.stiffness.kind": "linear"}"#);
    assert_eq!(row["status"], "ok", "{row}");
    // a new law and a new section inside it: the deeper variant must survive the shallower one
    let row = run(r#"{"tail.stiffness.section.kind": "rectangular", "tail.stiffness.section.width": 1.25e-4,
            "tail.stiffness.section.height": 6.25e-5, "tail.stiffness.kind": "section",
            "tail.stiffness.youngs_modulus": 2e6}"#);
    assert_eq!(row["status"], "ok", "{row}");
    // a named start becomes a table of angles
    let row = run(r#"{"tail.start.angles": [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]}"#);
    assert_eq!(row["status"], "ok", "{row}");
    // and a misspelt field of the new variant is still refused by name
    let row = run(r#"{"tail.stiffness.kind": "linear", "tail.stiffness.kk": [1e-10]}"#);
    assert_eq!(row["status"], "invalid", "{row}");
    assert!(row["message"].as_str().unwrap().contains("tail.stiffness"), "{row}");
}

#[test]
fn empty_tables_mean_none_and_type_errors_speak_plainly() {
    let mut value: Value = serde_json::from_str(&preset("thesis-flex").unwrap().to_json()).unwrap();
    value["container"] = serde_json::json!({});
    assert_eq!(Model::from_value(&value).unwrap().container, None);
    value["tail"]["n_links"] = serde_json::json!(-1);
    let err = Model::from_value(&value).unwrap_err().to_string();
    assert!(err.contains("tail.n_links") && err.contains("an integer >= 0") && !err.contains("usize"), "{err}");
}
