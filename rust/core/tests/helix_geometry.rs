//! Geometry options of the rigid-helix propulsion matrix: the axial shaft and the coaxial
//! container (docs/helix-accuracy.md).

use flagellum_core::analytic::rft::Handedness;
use flagellum_core::design::Helix;
use flagellum_core::stokeslet::helix::{
    helix_discretisation, helix_discretisation_with_shaft, helix_resistance_with_shaft, AxialShaft,
};
use flagellum_core::stokeslet::{
    discretise, helix_resistance, resistance, CoaxialCylinder, HelixModel, RigidPiece, StokesletOptions,
};
use flagellum_core::CoreError;
use std::f64::consts::PI;

const MU: f64 = 1.0;
const B: f64 = 1.0e-3;

/// λ/b = 8, a/b = 0.1, one turn: a long-pitch, few-turn helix (112 points at the default).
fn helix() -> Helix {
    Helix { wavelength: 8.0 * B, amplitude: B, filament_radius: 0.1 * B }
}

fn with_shaft(shaft: Option<AxialShaft>, options: &StokesletOptions) -> flagellum_core::stokeslet::HelixResistance {
    helix_resistance_with_shaft(&helix(), 8.0 * B, shaft, MU, HelixModel::Stokeslet, Handedness::Right, options)
        .unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn no_shaft_and_a_zero_length_shaft_are_the_bare_helix_bit_for_bit() {
    let o = StokesletOptions::default();
    let bare = helix_resistance(&helix(), 8.0 * B, MU, HelixModel::Stokeslet, Handedness::Right, &o).unwrap();
    let none = with_shaft(None, &o);
    let zero = with_shaft(Some(AxialShaft { length: 0.0, radius: 0.05 * B }), &o);
    assert_eq!(bare, none);
    assert_eq!(bare, zero);
}

#[test]
fn the_shaft_is_the_segment_discretisation_appended_to_the_helix() {
    let o = StokesletOptions::default();
    let shaft = AxialShaft { length: 6.0 * B, radius: 0.2 * B };
    let d = helix_discretisation_with_shaft(&helix(), 8.0 * B, Some(shaft), Handedness::Right, &o).unwrap();
    let bare = helix_discretisation(&helix(), 8.0 * B, Handedness::Right, &o).unwrap();
    let rod = RigidPiece::Segment {
        centre: [0.0, 0.0, -3.0 * B],
        direction: [0.0, 0.0, 1.0],
        length: 6.0 * B,
        radius: 0.2 * B,
    };
    let seg = discretise(&[rod], &o).unwrap();
    let n = bare.len();
    assert_eq!(d.len(), n + seg.len());
    assert_eq!(d.points[..n], bare.points[..]);
    assert_eq!(d.references, vec![[0.0; 3]]);
    assert!(d.piece.iter().all(|&p| p == 0));
    for k in 0..seg.len() {
        for i in 0..3 {
            assert!((d.points[n + k][i] - seg.points[k][i]).abs() < 1e-15, "point {k}");
        }
        assert!(rel(d.weights[n + k], seg.weights[k]) < 1e-14);
        assert_eq!(d.epsilon[n + k], seg.epsilon[k]);
        assert!(rel(d.spin[n + k], seg.spin[k]) < 1e-14);
    }
    // The shaft's ε follows the rule from its own radius.
    assert!(rel(d.epsilon[n], 0.2 * B * std::f64::consts::E.sqrt()) < 1e-15);
    // And the resistance is that of this discretisation, exactly.
    let r = resistance(&d, MU, &o).unwrap();
    let s = with_shaft(Some(shaft), &o);
    assert_eq!((s.a, s.b, s.d), (r[(2, 2)], -r[(2, 5)], r[(5, 5)]));
    assert_eq!(s.points, Some(d.len()));
}

#[test]
fn a_long_thin_shaft_adds_its_slender_body_drags() {
    // The rod's own drags: rotation about its axis 4πμa_s²L_s (exact for a cylinder, local in the
    // model), translation along it 2πμL_s/(ln(L_s/a_s) − 3/2 + ln 2) (Cox/Batchelor). Its
    // Stokeslets sit on the axis, where the helix's rotation induces no swirl, so D gains the
    // rod's spin drag plus a small interaction; A gains the rod's drag less the shielding of
    // the rod and helix by each other, which is a share ~ 1/ln of it.
    let o = StokesletOptions::default();
    let bare = with_shaft(None, &o);
    let (ls, a_s) = (60.0 * B, 0.3 * B);
    let s = with_shaft(Some(AxialShaft { length: ls, radius: a_s }), &o);
    let spin = 4.0 * PI * MU * a_s * a_s * ls;
    let dd = s.d - bare.d;
    assert!(rel(dd, spin) < 0.05, "ΔD = {dd:e}, 4πμa²L = {spin:e}");
    let axial = 2.0 * PI * MU * ls / ((ls / a_s).ln() - 1.5 + 2f64.ln());
    let da = s.a - bare.a;
    assert!(da > 0.6 * axial && da < axial, "ΔA = {da:e}, rod alone {axial:e}");
    // B: the rod has no coupling of its own, but it lies in the axial flow the turning helix
    // drives (a Stokeslet of strength Bω, u ~ Bω/(4πμz) on the axis) and takes a share
    // ~ ln(L_s/b)/(2 ln(L_s/a_s)) of the thrust.
    let share = 1.0 - s.b / bare.b;
    let estimate = (ls / B).ln() / (2.0 * (ls / a_s).ln());
    assert!(share > 0.5 * estimate && share < 1.5 * estimate, "B falls by {share}, estimate {estimate}");
}

#[test]
fn a_container_raises_a_and_d_and_tends_to_free_space() {
    let free = with_shaft(None, &StokesletOptions::default());
    let mut last: Option<(f64, f64)> = None;
    for radius in [3.0, 6.0, 12.0, 24.0, 48.0] {
        let o = StokesletOptions {
            cylinder: Some(CoaxialCylinder { axis_point: [0.0; 3], axis: [0.0, 0.0, 1.0], radius: radius * B }),
            ..Default::default()
        };
        let r = with_shaft(None, &o);
        let (ea, ed) = (r.a / free.a - 1.0, r.d / free.d - 1.0);
        assert!(ea > 0.0 && ed > 0.0, "R = {radius} b: A {ea:e}, D {ed:e}");
        if let Some((pa, pd)) = last {
            // Each doubling of the radius at least roughly halves the effect (∝ 1/R or faster).
            assert!(ea < 0.7 * pa && ed < 0.7 * pd, "R = {radius} b: {ea:e} after {pa:e}, {ed:e} after {pd:e}");
        }
        last = Some((ea, ed));
    }
    let (ea, ed) = last.unwrap();
    assert!(ea < 0.02 && ed < 0.02);
}

#[test]
fn bad_shaft_and_container_are_refused_by_name() {
    let o = StokesletOptions::default();
    let name = |r: Result<flagellum_core::stokeslet::HelixResistance, CoreError>| match r {
        Err(CoreError::InvalidParameter { name, .. }) => name,
        other => panic!("expected an invalid parameter, got {other:?}"),
    };
    let run = |shaft: AxialShaft, o: &StokesletOptions, model: HelixModel| {
        helix_resistance_with_shaft(&helix(), 8.0 * B, Some(shaft), MU, model, Handedness::Right, o)
    };
    let ok = AxialShaft { length: 2.0 * B, radius: 0.1 * B };
    for (shaft, what) in [
        (AxialShaft { length: -1.0e-3, ..ok }, "shaft_length"),
        (AxialShaft { length: f64::NAN, ..ok }, "shaft_length"),
        (AxialShaft { radius: 0.0, ..ok }, "shaft_radius"),
        (AxialShaft { radius: 0.9 * B, ..ok }, "shaft_radius"),
        (AxialShaft { radius: f64::INFINITY, ..ok }, "shaft_radius"),
    ] {
        assert_eq!(name(run(shaft, &o, HelixModel::Stokeslet)), what, "{shaft:?}");
    }
    assert_eq!(name(run(ok, &o, HelixModel::RftLighthill)), "shaft_length");
    for radius in [0.0, 1.05 * B, 1.1 * B, f64::NAN] {
        let c = StokesletOptions {
            cylinder: Some(CoaxialCylinder { axis_point: [0.0; 3], axis: [0.0, 0.0, 1.0], radius }),
            ..Default::default()
        };
        assert_eq!(name(run(ok, &c, HelixModel::Stokeslet)), "cylinder_radius", "R = {radius}");
        assert_eq!(name(run(AxialShaft { length: 0.0, ..ok }, &c, HelixModel::Cox)), "cylinder_radius");
    }
    let c = StokesletOptions {
        cylinder: Some(CoaxialCylinder { axis_point: [0.0; 3], axis: [0.0; 3], radius: 5.0 * B }),
        ..Default::default()
    };
    assert_eq!(name(run(ok, &c, HelixModel::Stokeslet)), "cylinder_axis");
    // Too many points in the shaft.
    assert_eq!(name(run(AxialShaft { length: 10.0, ..ok }, &o, HelixModel::Stokeslet)), "points");
}
