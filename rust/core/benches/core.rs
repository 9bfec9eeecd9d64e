//! Criterion benchmarks of the simulator core (single-threaded runs).
//!
//! - `thesis-flex 0dof 10 rev`: the reference flexible tail from the straight start.
//! - `thesis-rigid`: the locked tail, one revolution.
//! - `rigid lighthill N`: cost of the balance against the number of links (locked tail, Lighthill
//!   drag so that short links stay valid, one revolution): the O(N²) assembly and O(N³) solve.
//! - `formula`: thesis-flex, 10 revolutions, each formula at its default rtol (about equal
//!   accuracy: thrust within ~5e-6 of the converged answer): ROS34PW2 at 1e-6, RODAS4 and RODAS5
//!   at 1e-5 (RODAS5 is what the default `auto` picks here); and bench-flex-cyl (walls, gravity,
//!   16 universal-joint coordinates; the joint block of the Jacobian exact, the motor column by
//!   differences) with ROS34PW2 and RODAS4: RODAS4 takes 517 steps against ROS34PW2's 2 508
//!   (`auto` keeps ROS34PW2 there).
//! - `inertia`: thesis-flex, 10 revolutions, `inertia = true` (`auto`: RODAS5 with the exact
//!   Jacobian of the equations of motion, joint-rate errors weighted as the displacement they
//!   cause), against the same run without inertia; the same pair for bench-flex-cyl (walls and
//!   gravity; `auto`: RODAS5 with inertia, ROS34PW2 without).
//! - `walls jacobian`: one exact joint Jacobian of bench-flex-cyl (walls and gravity) at its start
//!   state, against the one of the same filament in free space without weight.
//! - `flex lighthill N`: flexible tail (odd-power springs with m = 1.3·8/N, j = 11), 2 revolutions,
//!   N = 8 and 16 only: finer chains get much stiffer and need many more steps (N = 32 takes
//!   seconds per run).
//! - `balance cyl N`: one evaluation of the balance (joint rates, forces) of the cylindrical
//!   silicone filament of `bench-flex-cyl` (universal joints, 0 DOF) with walls and gravity
//!   removed and Lighthill drag (valid for short links), N = 8 … 1024 links at a bent state: the
//!   O(N) recursion, so the time per link is about constant.
//! - `jacobian cyl N`: the exact joint Jacobian of the same filament, O(N²): one solve with the
//!   recursion's factor per column; N = 8 … 1024.
//! - `steady cyl N`: one full `steady()` call for the same filament, N = 8 … 1024. Up to 32 joint
//!   coordinates (N = 8, 16) the dense path: Newton on the joint rates with the exact joint
//!   Jacobian (O(N²)) and its LU (O(N³)), every eigenvalue; its design-helix start does not
//!   converge for this filament and the start position does. From N = 32 on the structured path
//!   (`chain_newton`): Newton on the joints' generalized force with its exact Jacobian in
//!   generator form, one O(N) factorization and solve per iteration, converging from the design
//!   helix in 6–7 iterations; stability by the structured Lyapunov certificate (above 64
//!   coordinates) or every eigenvalue (N = 32).
//! - `newton thesis-flex`: the fixed points of thesis-flex at 24 rates ω = 3…12 rad/s from the
//!   design helix, by the split iteration that keeps the springs' restoring torques exact
//!   (`Residual::solve`) against plain Newton with its line search (`newton_auto`) in the same
//!   run; the assembly of each residual is outside the timed loop.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use flagellum_core::dynamics::Assembly;
use flagellum_core::model::{DragLaw, IntegratorMethod, Model, StiffnessSpec};
use flagellum_core::model::{StartName, StartSpec};
use flagellum_core::nonlinear::{newton_auto, NewtonOptions};
use flagellum_core::steady::Residual;
use flagellum_core::{preset, simulate};

/// The cylindrical filament of `bench-flex-cyl` in free space, N links, Lighthill drag, 0 DOF.
fn cylinder(n: usize) -> Model {
    let mut m = preset("bench-flex-cyl").unwrap();
    m.walls.clear();
    m.gravity = None;
    m.drag.law = DragLaw::Lighthill;
    m.tail.n_links = n;
    m
}

fn multibody(c: &mut Criterion) {
    let mut group = c.benchmark_group("balance cyl N");
    for n in [8usize, 32, 128, 512, 1024] {
        let (assembly, _) = Assembly::new(&cylinder(n)).unwrap();
        let mut y = assembly.initial_state();
        for (i, v) in y[8..].iter_mut().enumerate() {
            *v = 0.3 * (8.0 / n as f64) * ((i % 2) as f64 - 0.3);
        }
        group.bench_function(format!("N={n}"), |b| b.iter(|| assembly.evaluate_vector(0.5, black_box(&y)).unwrap()));
    }
    group.finish();
    let mut group = c.benchmark_group("jacobian cyl N");
    group.sample_size(10);
    for n in [8usize, 128, 1024] {
        let (assembly, _) = Assembly::new(&cylinder(n)).unwrap();
        let y = assembly.initial_state();
        let mut jac = nalgebra::DMatrix::<f64>::zeros(y.len(), y.len());
        group.bench_function(format!("N={n}"), |b| {
            b.iter(|| assembly.joint_jacobian(0.5, black_box(&y), &mut jac).unwrap().unwrap())
        });
    }
    group.finish();
    let mut group = c.benchmark_group("steady cyl N");
    group.sample_size(10);
    for n in [8usize, 16, 32, 128, 256, 1024] {
        let model = cylinder(n);
        group.bench_function(format!("N={n}"), |b| {
            b.iter(|| flagellum_core::steady::steady(black_box(&model), None).unwrap())
        });
    }
    group.finish();
}

fn benches(c: &mut Criterion) {
    let flex = preset("thesis-flex").unwrap();
    c.bench_function("thesis-flex 0dof 10 rev", |b| b.iter(|| simulate(black_box(&flex)).unwrap()));
    let rigid = preset("thesis-rigid").unwrap();
    c.bench_function("thesis-rigid", |b| b.iter(|| simulate(black_box(&rigid)).unwrap()));
    let mut group = c.benchmark_group("rigid lighthill N");
    group.sample_size(20);
    for n in [8usize, 16, 32, 64] {
        let mut model = preset("thesis-rigid").unwrap();
        model.tail.n_links = n;
        model.drag.law = DragLaw::Lighthill;
        group.bench_function(format!("N={n}"), |b| b.iter(|| simulate(black_box(&model)).unwrap()));
    }
    group.finish();
    let mut group = c.benchmark_group("flex lighthill N");
    group.sample_size(10);
    for n in [8usize, 16] {
        let mut model = preset("thesis-flex").unwrap();
        model.tail.n_links = n;
        model.drag.law = DragLaw::Lighthill;
        model.tail.stiffness = Some(StiffnessSpec::OddPower { m: vec![1.3 * 8.0 / n as f64; n], j: 11 });
        model.solver.revolutions = 2.0;
        group.bench_function(format!("N={n}"), |b| b.iter(|| simulate(black_box(&model)).unwrap()));
    }
    group.finish();
    let mut group = c.benchmark_group("formula");
    group.sample_size(20);
    let mut ros = flex.clone();
    ros.solver.method = IntegratorMethod::Ros34pw2;
    group.bench_function("ros34pw2 rtol 1e-6", |b| b.iter(|| simulate(black_box(&ros)).unwrap()));
    let mut rodas = flex.clone();
    rodas.solver.method = IntegratorMethod::Rodas4;
    group.bench_function("rodas4 rtol 1e-5", |b| b.iter(|| simulate(black_box(&rodas)).unwrap()));
    let mut rodas5 = flex.clone();
    rodas5.solver.method = IntegratorMethod::Rodas5;
    group.bench_function("rodas5 rtol 1e-5", |b| b.iter(|| simulate(black_box(&rodas5)).unwrap()));
    // walls and gravity: finite-difference Jacobians, where ROS34PW2 is the faster (`auto`'s choice)
    let cyl = preset("bench-flex-cyl").unwrap();
    for (name, method) in [("ros34pw2", IntegratorMethod::Ros34pw2), ("rodas4", IntegratorMethod::Rodas4)] {
        let mut m = cyl.clone();
        m.solver.method = method;
        group.bench_function(format!("bench-flex-cyl {name}"), |b| b.iter(|| simulate(black_box(&m)).unwrap()));
    }
    group.finish();
    let mut group = c.benchmark_group("inertia");
    group.sample_size(10);
    group.bench_function("thesis-flex off", |b| b.iter(|| simulate(black_box(&flex)).unwrap()));
    let mut heavy = flex.clone();
    heavy.inertia = true;
    group.bench_function("thesis-flex on", |b| b.iter(|| simulate(black_box(&heavy)).unwrap()));
    group.bench_function("bench-flex-cyl off", |b| b.iter(|| simulate(black_box(&cyl)).unwrap()));
    let mut heavy_cyl = cyl.clone();
    heavy_cyl.inertia = true;
    group.bench_function("bench-flex-cyl on", |b| b.iter(|| simulate(black_box(&heavy_cyl)).unwrap()));
    group.finish();
    let mut group = c.benchmark_group("walls jacobian");
    let mut free = cyl.clone();
    free.walls.clear();
    free.gravity = None;
    for (name, model) in [("bench-flex-cyl", &cyl), ("free space", &free)] {
        let (assembly, _) = Assembly::new(model).unwrap();
        let y = assembly.initial_state();
        let mut jac = nalgebra::DMatrix::<f64>::zeros(y.len(), y.len());
        group.bench_function(name, |b| {
            b.iter(|| assembly.joint_jacobian(0.5, black_box(&y), &mut jac).unwrap().unwrap())
        });
    }
    group.finish();
}

/// thesis-flex at 24 rates from ω = 3 to 12 rad/s: the residual, the design-helix start and the
/// steady solver's options.
fn newton_cases() -> Vec<(Residual, Vec<f64>, NewtonOptions)> {
    (0..24)
        .map(|k| {
            let mut m = preset("thesis-flex").unwrap();
            m.drive.omega = 3.0 + 9.0 * k as f64 / 23.0;
            let mut design = m.clone();
            design.tail.start = StartSpec::Named(StartName::Design);
            let options = NewtonOptions {
                residual_tolerance: 1e-9 * m.drive.omega,
                step_tolerance: 1e-12,
                max_iterations: 40,
                fd_step: 1e-7,
                stall_iterations: 0,
            };
            (Residual::new(&m).unwrap(), design.start_angles(), options)
        })
        .collect()
}

fn newton(c: &mut Criterion) {
    let cases = newton_cases();
    let mut group = c.benchmark_group("newton thesis-flex");
    group.sample_size(20);
    group.bench_function("plain newton, 24 rates", |b| {
        b.iter(|| {
            for (res, x0, options) in &cases {
                black_box(newton_auto(|q: &[f64]| res.rates(q), |q: &[f64]| res.jacobian(q), x0, options).unwrap());
            }
        })
    });
    group.bench_function("split iteration, 24 rates", |b| {
        b.iter(|| {
            for (res, x0, options) in &cases {
                black_box(res.solve(x0, options).unwrap());
            }
        })
    });
    group.finish();
}

criterion_group!(core, benches, multibody, newton);
criterion_main!(core);
