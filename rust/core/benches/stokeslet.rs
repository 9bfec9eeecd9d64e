//! One regularized-Stokeslet resistance evaluation: the thesis tail with its body, and a helix.

use criterion::{criterion_group, criterion_main, Criterion};
use flagellum_core::analytic::rft::Handedness;
use flagellum_core::design::Helix;
use flagellum_core::stokeslet::{
    discretise, helix_resistance, piece_resistance, thesis_tail_pieces, HelixModel, StokesletOptions,
};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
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

criterion_group!(benches, bench);
criterion_main!(benches);
