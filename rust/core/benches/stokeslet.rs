//! Regularized-Stokeslet benchmarks.
//!
//! - `stokeslet`: one resistance evaluation: the thesis tail with its body (with and without the
//!   sphere's Richardson extrapolation) and the reference helix.
//! - `stokeslet thesis-flex steady`: the steady state of `thesis-flex` with local drag (the
//!   baseline), with `hydrodynamics = "stokeslet"`, and with the body coupled.
//! - `stokeslet bench-flex-cyl 20 rev`: `bench-flex-cyl` (walls, gravity, universal joints),
//!   20 revolutions, local and Stokeslet drag.
//! - `stokeslet steady sweep`: 20 points of a `thesis-flex` Stokeslet steady sweep over
//!   `drive.omega` on a pool of 2 threads (the time of a 500-point sweep is 25× this).

use criterion::{criterion_group, criterion_main, Criterion};
use flagellum_core::analytic::rft::Handedness;
use flagellum_core::design::Helix;
use flagellum_core::model::{Hydrodynamics, Model};
use flagellum_core::points::run_point_overrides;
use flagellum_core::steady::steady;
use flagellum_core::stokeslet::{
    discretise, helix_resistance, piece_resistance, thesis_tail_pieces, HelixModel, StokesletOptions,
};
use flagellum_core::{preset, simulate};
use std::hint::black_box;
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::sync::Arc;

fn resistance(c: &mut Criterion) {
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
        b.iter(|| piece_resistance(black_box(&pieces), 1e-3, &options).unwrap())
    });
    let no_extrapolation = StokesletOptions { sphere_extrapolation: false, ..options.clone() };
    group.bench_function(format!("thesis_tail_with_body_{fine}_points_no_extrapolation"), |b| {
        b.iter(|| piece_resistance(black_box(&pieces), 1e-3, &no_extrapolation).unwrap())
    });
    let points = helix_resistance(&helix, 5e-3, 1e-3, HelixModel::Stokeslet, Handedness::Right, &options)
        .unwrap()
        .points
        .unwrap();
    group.bench_function(format!("reference_helix_{points}_points"), |b| {
        b.iter(|| {
            helix_resistance(black_box(&helix), 5e-3, 1e-3, HelixModel::Stokeslet, Handedness::Right, &options).unwrap()
        })
    });
    group.finish();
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
    group.bench_function("stokeslet", |b| b.iter(|| steady(black_box(&stokes), None).unwrap()));
    group.bench_function("stokeslet couple_body", |b| b.iter(|| steady(black_box(&coupled), None).unwrap()));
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

criterion_group!(benches, resistance, models);
criterion_main!(benches);
