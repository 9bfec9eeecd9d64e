//! Regularized-Stokeslet benchmarks.
//!
//! - `stokeslet`: one resistance evaluation: the thesis tail with its body (with and without the
//!   sphere's Richardson extrapolation) and the reference helix, from scratch (factor cache
//!   cleared).
//! - `stokeslet factor`: one [`resistance`] of the thesis tail with its body (400 sphere points,
//!   no extrapolation) and of the tail alone: nalgebra's dense Cholesky ([`resistance_dense`]),
//!   faer's from scratch, and faer's with everything but the last link reused (the last link
//!   turned to a new angle each time, as its joint does).
//! - `stokeslet derivative`: the thesis tail's resistance (its last link moved) against the
//!   derivative of the resistance along its 8 joints at that configuration (the factor kept).
//! - `stokeslet thesis-flex steady`: the steady state of `thesis-flex` with local drag (the
//!   baseline), with `hydrodynamics = "stokeslet"`, and with the body coupled; and the previous
//!   path of both (Newton with forward-difference Jacobians, the resistance recomputed at every
//!   point, from the design angles: the Newton solve and its final Jacobian only). Each
//!   iteration starts with the factor cache cleared (it would otherwise hold the configurations
//!   of the previous iteration).
//! - `stokeslet bench-flex-cyl 20 rev`: `bench-flex-cyl` (walls, gravity, universal joints),
//!   20 revolutions, local and Stokeslet drag.
//! - `stokeslet steady sweep`: 20 points of a `thesis-flex` Stokeslet steady sweep over
//!   `drive.omega` on a pool of 2 threads (the time of a 500-point sweep is 25× this).

use criterion::{criterion_group, criterion_main, Criterion};
use flagellum_core::analytic::rft::Handedness;
use flagellum_core::design::Helix;
use flagellum_core::model::{Hydrodynamics, Model};
use flagellum_core::model::{StartName, StartSpec};
use flagellum_core::nonlinear::{newton_auto, NewtonOptions};
use flagellum_core::points::run_point_overrides;
use flagellum_core::steady::{steady, Residual};
use flagellum_core::stokeslet::{
    clear_factor_cache, discretise, helix_resistance, piece_resistance, piece_resistance_derivative, resistance,
    resistance_dense, thesis_tail_pieces, HelixModel, PieceRotation, RigidPiece, StokesletOptions,
};
use flagellum_core::{preset, simulate};
use std::hint::black_box;
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::sync::Arc;

fn one_resistance(c: &mut Criterion) {
    let helix = Helix::REFERENCE;
    let options = StokesletOptions::default();
    let pieces = thesis_tail_pieces(&helix, 0.5e-3, 1.118e-3, 8);
    let fine = discretise(&pieces, &options).unwrap().len();
    let coarse = discretise(&pieces, &StokesletOptions { sphere_points: options.sphere_points / 4, ..options.clone() })
        .unwrap()
        .len();
    let mut group = c.benchmark_group("stokeslet");
    group.sample_size(10);
    group.bench_function(format!("thesis_tail_with_body_{fine}+{coarse}_points"), |b| {
        b.iter(|| {
            clear_factor_cache();
            piece_resistance(black_box(&pieces), 1e-3, &options).unwrap()
        })
    });
    let no_extrapolation = StokesletOptions { sphere_extrapolation: false, ..options.clone() };
    group.bench_function(format!("thesis_tail_with_body_{fine}_points_no_extrapolation"), |b| {
        b.iter(|| {
            clear_factor_cache();
            piece_resistance(black_box(&pieces), 1e-3, &no_extrapolation).unwrap()
        })
    });
    let points = helix_resistance(&helix, 5e-3, 1e-3, HelixModel::Stokeslet, Handedness::Right, &options)
        .unwrap()
        .points
        .unwrap();
    group.bench_function(format!("reference_helix_{points}_points"), |b| {
        b.iter(|| {
            clear_factor_cache();
            helix_resistance(black_box(&helix), 5e-3, 1e-3, HelixModel::Stokeslet, Handedness::Right, &options).unwrap()
        })
    });
    group.finish();
}

/// `pieces` with the last link turned by `angle` [rad] about the x axis through its start.
fn turn_last(pieces: &[RigidPiece], angle: f64) -> Vec<RigidPiece> {
    let mut out = pieces.to_vec();
    if let Some(RigidPiece::Segment { centre, direction, length, radius }) = out.last().copied() {
        let n = (direction[0].powi(2) + direction[1].powi(2) + direction[2].powi(2)).sqrt();
        let half = [0.5 * length * direction[0] / n, 0.5 * length * direction[1] / n, 0.5 * length * direction[2] / n];
        let start = [centre[0] - half[0], centre[1] - half[1], centre[2] - half[2]];
        let (s, c) = angle.sin_cos();
        let rot = |v: [f64; 3]| [v[0], c * v[1] - s * v[2], s * v[1] + c * v[2]];
        let h = rot(half);
        *out.last_mut().unwrap() = RigidPiece::Segment {
            centre: [start[0] + h[0], start[1] + h[1], start[2] + h[2]],
            direction: rot(direction),
            length,
            radius,
        };
    }
    out
}

fn factor(c: &mut Criterion) {
    let options = StokesletOptions { sphere_extrapolation: false, ..StokesletOptions::default() };
    let with_body = thesis_tail_pieces(&Helix::REFERENCE, 0.5e-3, 1.118e-3, 8);
    let tail = with_body[1..].to_vec();
    let mut group = c.benchmark_group("stokeslet factor");
    group.sample_size(10);
    for (name, pieces) in [("thesis tail with body", with_body), ("thesis tail", tail)] {
        let d = discretise(&pieces, &options).unwrap();
        let n = d.len();
        group.bench_function(format!("{name} {n} points nalgebra dense"), |b| {
            b.iter(|| resistance_dense(black_box(&d), 1e-3, &options).unwrap())
        });
        group.bench_function(format!("{name} {n} points faer from scratch"), |b| {
            b.iter(|| {
                clear_factor_cache();
                resistance(black_box(&d), 1e-3, &options).unwrap()
            })
        });
        // a new angle each time (not one of the factors kept)
        let mut k = 0usize;
        group.bench_function(format!("{name} {n} points faer last link moved"), |b| {
            b.iter(|| {
                k += 1;
                let moved = discretise(&turn_last(&pieces, 1e-3 * (k % 100) as f64), &options).unwrap();
                resistance(black_box(&moved), 1e-3, &options).unwrap()
            })
        });
    }
    group.finish();
}

fn derivative(c: &mut Criterion) {
    let options = StokesletOptions::default();
    let tail = thesis_tail_pieces(&Helix::REFERENCE, 0.5e-3, 1.118e-3, 8)[1..].to_vec();
    let n = tail.len();
    let v: Vec<f64> = (0..6 * n).map(|k| ((k * 37 % 11) as f64 - 5.0) * if k % 6 < 3 { 1e-3 } else { 1.0 }).collect();
    // one rotation per joint: the links from k on about the axis across link k − 1's end
    let rotations: Vec<PieceRotation> = (1..n)
        .map(|k| {
            let RigidPiece::Segment { centre, direction, length, .. } = tail[k] else { unreachable!() };
            let d = nalgebra::Vector3::from(direction).normalize();
            let start = nalgebra::Vector3::from(centre) - d * (0.5 * length);
            PieceRotation {
                axis: d.cross(&nalgebra::Vector3::x()).normalize().into(),
                point: start.into(),
                moved: (0..n).map(|j| j >= k).collect(),
            }
        })
        .collect();
    let mut group = c.benchmark_group("stokeslet derivative");
    group.sample_size(10);
    let mut k = 0usize;
    group.bench_function("thesis tail resistance, last link moved", |b| {
        b.iter(|| {
            k += 1;
            piece_resistance(black_box(&turn_last(&tail, 1e-3 * (k % 100) as f64)), 1e-3, &options).unwrap()
        })
    });
    piece_resistance(&tail, 1e-3, &options).unwrap();
    group.bench_function(format!("thesis tail derivative along {} joints", rotations.len()), |b| {
        b.iter(|| piece_resistance_derivative(black_box(&tail), 1e-3, &options, &v, &rotations).unwrap())
    });
    group.finish();
}

/// The previous steady path: Newton with forward-difference Jacobians from the design angles.
fn difference_newton(model: &Model) -> flagellum_core::nonlinear::NewtonResult {
    let res = Residual::new(model).unwrap();
    let mut design = model.clone();
    design.tail.start = StartSpec::Named(StartName::Design);
    let options = NewtonOptions {
        residual_tolerance: 1e-9 * model.rate_scale(),
        step_tolerance: 1e-12,
        max_iterations: 40,
        fd_step: 1e-7,
        stall_iterations: 0,
    };
    newton_auto(|q: &[f64]| res.rates(q), |_: &[f64]| Ok(None), &design.start_angles(), &options).unwrap()
}

fn with_stokeslets(mut m: Model) -> Model {
    m.hydrodynamics = Hydrodynamics::Stokeslet;
    m
}

fn models(c: &mut Criterion) {
    let local = preset("thesis-flex").unwrap();
    let stokes = with_stokeslets(local.clone());
    let mut coupled = stokes.clone();
    coupled.couple_body = true;
    let mut group = c.benchmark_group("stokeslet thesis-flex steady");
    group.sample_size(10);
    group.bench_function("local", |b| b.iter(|| steady(black_box(&local), None).unwrap()));
    // each from scratch: the kept factors of the previous iteration would be its configurations
    let cold = |f: &dyn Fn()| {
        clear_factor_cache();
        f()
    };
    group.bench_function("stokeslet", |b| b.iter(|| cold(&|| drop(steady(black_box(&stokes), None).unwrap()))));
    group.bench_function("stokeslet couple_body", |b| {
        b.iter(|| cold(&|| drop(steady(black_box(&coupled), None).unwrap())))
    });
    group.bench_function("stokeslet previous path", |b| {
        b.iter(|| cold(&|| drop(difference_newton(black_box(&stokes)))))
    });
    group.bench_function("stokeslet couple_body previous path", |b| {
        b.iter(|| cold(&|| drop(difference_newton(black_box(&coupled)))))
    });
    group.finish();

    let mut cyl = preset("bench-flex-cyl").unwrap();
    cyl.solver.revolutions = 20.0;
    let cyl_stokes = with_stokeslets(cyl.clone());
    let mut group = c.benchmark_group("stokeslet bench-flex-cyl 20 rev");
    group.sample_size(10);
    group.bench_function("local", |b| b.iter(|| simulate(black_box(&cyl)).unwrap()));
    group.bench_function("stokeslet", |b| b.iter(|| simulate(black_box(&cyl_stokes)).unwrap()));
    group.finish();

    let base = stokes.to_json();
    let overrides: Vec<String> =
        (0..20).map(|i| format!("{{\"drive.omega\": {}}}", std::f64::consts::PI * (1.0 + 0.1 * i as f64))).collect();
    let mut group = c.benchmark_group("stokeslet steady sweep");
    group.sample_size(10);
    group.bench_function("20 points 2 threads", |b| {
        b.iter(|| {
            let cancel = Arc::new(AtomicBool::new(false));
            let progress = AtomicUsize::new(0);
            run_point_overrides("steady", black_box(&base), &overrides, 2, &cancel, &progress).unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, one_resistance, factor, derivative, models);
criterion_main!(benches);
