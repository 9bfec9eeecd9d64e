//! One timed run of each Stokeslet design target, next to the local model:
//! `cargo run --release -p flagellum-core --example stokeslet_timing [steady|transient|all]`.
//!
//! - `thesis-flex` steady state, local drag, Stokeslets, Stokeslets with the body coupled;
//! - `bench-flex-cyl` (walls, gravity) for 20 revolutions, local drag and Stokeslets.
//!
//! Prints the wall time, the Newton iterations or integrator steps and, where the run exposes
//! it, the number of Stokeslet resistances computed.

use flagellum_core::model::{Hydrodynamics, Model};
use flagellum_core::steady::steady;
use flagellum_core::{preset, simulate};
use std::time::Instant;

fn stokeslet(mut m: Model) -> Model {
    m.hydrodynamics = Hydrodynamics::Stokeslet;
    m
}

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "all".to_string());
    if which == "steady" || which == "all" {
        let local = preset("thesis-flex").unwrap();
        let stokes = stokeslet(local.clone());
        let mut coupled = stokes.clone();
        coupled.couple_body = true;
        for (name, m) in [("local", &local), ("stokeslet", &stokes), ("stokeslet couple_body", &coupled)] {
            let start = Instant::now();
            let st = steady(m, None).unwrap();
            let t = start.elapsed().as_secs_f64();
            println!(
                "thesis-flex steady {name}: {t:.4} s, converged {}, {} iterations, {} evaluations, stable {} ({}), F = {:.6e} N",
                st.converged, st.iterations, st.evaluations, st.stable, st.stability, st.propulsive_force
            );
        }
    }
    if which == "transient" || which == "all" {
        let mut cyl = preset("bench-flex-cyl").unwrap();
        cyl.solver.revolutions = 20.0;
        let cyl_stokes = stokeslet(cyl.clone());
        let mut runs = vec![("local", cyl), ("stokeslet", cyl_stokes.clone())];
        if std::env::args().any(|a| a == "--recompute") {
            let mut exact = cyl_stokes;
            exact.solver.resistance_tolerance = 0.0;
            runs.push(("stokeslet resistance_tolerance 0", exact));
        }
        for (name, m) in runs {
            let start = Instant::now();
            let s = simulate(&m).unwrap();
            let t = start.elapsed().as_secs_f64();
            println!(
                "bench-flex-cyl 20 rev {name}: {t:.3} s, status {:?}, {} steps, {} rejected, {} rhs, {} jacobians, {} resistances, F = {:.6e} N",
                s.status,
                s.stats.steps,
                s.stats.rejected,
                s.stats.rhs_evals,
                s.stats.jacobian_evals,
                s.stats.resistance_evals,
                s.propulsive_force.last().copied().unwrap_or(f64::NAN)
            );
        }
    }
}
