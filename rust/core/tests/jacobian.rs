//! The exact joint Jacobian of the balance with walls, the coaxial container and gravity, against
//! central differences column by column. Numbers are printed with `--nocapture`.

use flagellum_core::dynamics::Assembly;
use flagellum_core::integrate::OdeSystem;
use flagellum_core::model::{ContainerSpec, Dof, DragSection, SectionSpec, StiffnessSpec, WallKind, WallSpec};
use flagellum_core::*;
use nalgebra::DMatrix;

/// A bent pose of `assembly` with a turned body and motor (the world transforms exercised).
fn bent_state(assembly: &Assembly) -> Vec<f64> {
    let mut y = assembly.initial_state();
    for (i, v) in y[8..].iter_mut().enumerate() {
        *v = 0.2 + 0.15 * ((i * 5 % 7) as f64 / 7.0 - 0.4);
    }
    let (s, c) = (0.2f64.sin(), 0.2f64.cos());
    y[3..7].copy_from_slice(&[c, 0.0, 0.6 * s, 0.8 * s]);
    y[7] = 0.9;
    y
}

/// Central differences of the rates in column `j` (step `h` rad).
fn central_column(assembly: &Assembly, y: &[f64], j: usize, h: f64) -> Vec<f64> {
    let n = y.len();
    let (mut yp, mut ym) = (y.to_vec(), y.to_vec());
    yp[j] += h;
    ym[j] -= h;
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    assembly.rates_refreshed(0.5, &yp, &mut fp).unwrap();
    assembly.rates_refreshed(0.5, &ym, &mut fm).unwrap();
    fp.iter().zip(&fm).map(|(p, m)| (p - m) / (2.0 * h)).collect()
}

/// The bench filament (walls, gravity, universal joints) with the side wall moved in to 25 mm,
/// so that the wall terms are a visible part of the Jacobian; with the container instead, and
/// with gravity only; and the rectangular bench tail's section with the ribbon drag radius.
fn cases() -> Vec<(String, Model)> {
    let mut out = Vec::new();
    for dof in [Dof::Fixed, Dof::Axial, Dof::Free] {
        let mut base = preset("bench-flex-cyl").unwrap();
        base.dof = dof;
        out.push((format!("bench-flex-cyl {dof:?}"), base.clone()));
        let mut near = base.clone();
        near.walls[0] = WallSpec { point: [-25e-3, 0.0, 0.0], normal: [1.0, 0.0, 0.0], kind: WallKind::Side };
        out.push((format!("near side wall {dof:?}"), near.clone()));
        let mut container = base.clone();
        container.walls.clear();
        container.container = Some(ContainerSpec { radius: 100e-3 });
        out.push((format!("container {dof:?}"), container));
        let mut gravity = base.clone();
        gravity.walls.clear();
        gravity.gravity = Some([0.0, 9.81, 0.0]);
        out.push((format!("sideways gravity {dof:?}"), gravity));
        let mut ribbon = preset("bench-flex-rec").unwrap();
        ribbon.dof = dof;
        ribbon.tail.stiffness = Some(StiffnessSpec::Section {
            youngs_modulus: 2.6e6,
            poisson: 0.5,
            section: SectionSpec::Rectangular { width: 2.5e-3, height: 1.25e-3 },
            first_joint_factor: 2.0,
            stiff_ratio: 1.0,
            switch_fraction: 1.0,
        });
        ribbon.drag.section = DragSection::Ribbon;
        ribbon.walls[0] = WallSpec { point: [-25e-3, 0.0, 0.0], normal: [1.0, 0.0, 0.0], kind: WallKind::Side };
        out.push((format!("ribbon section, near side wall {dof:?}"), ribbon));
    }
    out
}

#[test]
fn the_joint_jacobian_with_walls_and_gravity_equals_central_differences() {
    for (name, model) in cases() {
        let (assembly, _) = Assembly::new(&model).unwrap();
        assert!(assembly.analytic_jacobian_available(), "{name}");
        let n = assembly.dimension();
        let y = bent_state(&assembly);
        let mut analytic = DMatrix::<f64>::zeros(n, n);
        assembly.joint_jacobian(0.5, &y, &mut analytic).expect("available").unwrap();
        // the same pose in free space without weight: what the walls and gravity add
        let mut free = model.clone();
        free.walls.clear();
        free.container = None;
        free.gravity = None;
        let (free, _) = Assembly::new(&free).unwrap();
        let (mut worst, mut effect): (f64, f64) = (0.0, 0.0);
        for j in 8..n {
            let scale = analytic.column(j).abs().max().max(1e-300);
            let fd = central_column(&assembly, &y, j, 1e-5);
            let fd_free = central_column(&free, &y, j, 1e-5);
            for i in 0..n {
                worst = worst.max((fd[i] - analytic[(i, j)]).abs() / scale);
                effect = effect.max((fd[i] - fd_free[i]).abs() / scale);
            }
        }
        println!(
            "{name}: max |analytic − central| / column = {worst:.1e}; walls and gravity change it by {effect:.1e}"
        );
        assert!(worst < 5e-6, "{name}: {worst:e}");
        // the check is sensitive: the terms it verifies are far above its tolerance
        assert!(effect > 100.0 * 5e-6, "{name}: walls/gravity change the Jacobian by only {effect:e}");
    }
}

#[test]
fn the_integrator_is_given_the_exact_joint_block_with_walls() {
    // the system supplies the joint columns itself (no finite differences there), equal to
    // `joint_jacobian`
    let model = preset("bench-flex-cyl").unwrap();
    let (assembly, _) = Assembly::new(&model).unwrap();
    let n = assembly.dimension();
    let y = bent_state(&assembly);
    let mut jac = DMatrix::<f64>::zeros(n, n);
    let supplied = assembly.jacobian(0.5, &y, &mut jac).expect("supplied").unwrap();
    assert_eq!(supplied, (8..n).collect::<Vec<_>>());
    let mut direct = DMatrix::<f64>::zeros(n, n);
    assembly.joint_jacobian(0.5, &y, &mut direct).expect("available").unwrap();
    assert_eq!(jac, direct);
    assert!(jac.columns(8, n - 8).amax() > 0.0);
}

#[test]
fn the_jacobian_from_the_last_rates_is_the_fresh_one() {
    // the integrator takes its next Jacobian at the state of its last rates, and the Jacobian
    // starts from that balance: the same matrix bit for bit, and only at exactly that state
    for model in [preset("thesis-flex").unwrap(), preset("bench-flex-cyl").unwrap()] {
        let (assembly, _) = Assembly::new(&model).unwrap();
        let n = assembly.dimension();
        let y = bent_state(&assembly);
        let fresh = |t: f64, y: &[f64]| {
            let (assembly, _) = Assembly::new(&model).unwrap();
            let mut jac = DMatrix::<f64>::zeros(n, n);
            assembly.joint_jacobian(t, y, &mut jac).expect("available").unwrap();
            jac
        };
        let mut dydt = vec![0.0; n];
        let mut jac = DMatrix::<f64>::zeros(n, n);
        assembly.rates(0.5, &y, &mut dydt).unwrap();
        assembly.joint_jacobian(0.5, &y, &mut jac).expect("available").unwrap();
        assert_eq!(jac, fresh(0.5, &y));
        // rates at another state (and another time) are not taken for this one
        let mut other = y.clone();
        other[9] += 0.05;
        assembly.rates(0.5, &other, &mut dydt).unwrap();
        jac.fill(0.0);
        assembly.joint_jacobian(0.5, &y, &mut jac).expect("available").unwrap();
        assert_eq!(jac, fresh(0.5, &y));
        assembly.rates(0.25, &y, &mut dydt).unwrap();
        jac.fill(0.0);
        assembly.joint_jacobian(0.5, &y, &mut jac).expect("available").unwrap();
        assert_eq!(jac, fresh(0.5, &y));
        // and the kept balance is used once: a second Jacobian at the state is computed afresh
        assembly.rates(0.5, &y, &mut dydt).unwrap();
        let mut first = DMatrix::<f64>::zeros(n, n);
        assembly.joint_jacobian(0.5, &y, &mut first).expect("available").unwrap();
        let mut second = DMatrix::<f64>::zeros(n, n);
        assembly.joint_jacobian(0.5, &y, &mut second).expect("available").unwrap();
        assert_eq!(first, second);
    }
}
