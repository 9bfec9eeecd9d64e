//! Time the 10-revolution `thesis-flex` transient (0 DOF), or another preset's own run, best of
//! `count` runs:
//! `cargo run -r -p flagellum-core --example transient_timing -- [count] [inertia] [preset=NAME] [rodas4|rodas5|ros34pw2] [reuse=K] [rtol=R] [atol=A]`
//! (`inertia`: the same run with `inertia = true`; the formula defaults to `auto`).
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let count: usize = args.first().map_or(20, |a| a.parse().unwrap());
    let name = args.iter().find_map(|a| a.strip_prefix("preset=")).unwrap_or("thesis-flex");
    let mut model = flagellum_core::preset(name).unwrap();
    model.inertia = args.iter().any(|a| a == "inertia");
    if args.iter().any(|a| a == "rodas4") {
        model.solver.method = flagellum_core::model::IntegratorMethod::Rodas4;
    }
    if args.iter().any(|a| a == "rodas5") {
        model.solver.method = flagellum_core::model::IntegratorMethod::Rodas5;
    }
    if args.iter().any(|a| a == "ros34pw2") {
        model.solver.method = flagellum_core::model::IntegratorMethod::Ros34pw2;
    }
    if let Some(k) = args.iter().find_map(|a| a.strip_prefix("reuse=")) {
        model.solver.jacobian_reuse = Some(k.parse().unwrap());
    }
    if let Some(r) = args.iter().find_map(|a| a.strip_prefix("rtol=")) {
        model.solver.rtol = Some(r.parse().unwrap());
    }
    if let Some(a) = args.iter().find_map(|a| a.strip_prefix("atol=")) {
        model.solver.atol = a.parse().unwrap();
    }
    let mut best = f64::INFINITY;
    let mut stats = None;
    let mut thrust = f64::NAN;
    for _ in 0..count {
        let t = Instant::now();
        let sim = flagellum_core::simulate(&model).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
        stats = Some(sim.stats);
        thrust = sim.summary.propulsive_force;
    }
    println!(
        "{name} {} rev (inertia {}, {:?}): best {:.2} ms of {count}; thrust {thrust:.9e} N; {:?}",
        model.solver.revolutions,
        model.inertia,
        model.solver.method,
        best * 1e3,
        stats.unwrap()
    );
}
