//! The exact Jacobian of the equations of motion (`inertia = true`) in the joint and velocity
//! columns, for local drag in free space without weight and a rate drive.
//!
//! The equations of motion of [`super::inertia`] are ID(q, u, u̇) = Q(q): the generalized force
//! of the inertial, velocity-product and drag wrenches of every level,
//!
//! ```text
//! ID_a = ξ_a · F_ℓ(a),  F_ℓ = Σ_{ℓ' ≥ ℓ} f_ℓ',  f_ℓ = M_ℓ A_ℓ + V_ℓ ×* (M_ℓ V_ℓ) + R_ℓ V_ℓ
//! ```
//!
//! (plus the body's own wrench in its free rows), with A_ℓ = Σ_{level b ≤ ℓ} (ξ_b u̇_b + ξ̇_b u_b)
//! the spatial acceleration of level ℓ and Q the springs. With M̃ the mass matrix (factored by
//! the articulated-body recursion of the solve itself), ∂u̇/∂x = M̃⁻¹ (∂Q/∂x − ∂ID/∂x) at the
//! accelerations u̇ of the state: one O(N) back-substitution per column.
//!
//! **Joint coordinate q_c** (level ℓ_c). It turns every level ℓ ≥ ℓ_c rigidly about ξ_c (the
//! product-of-exponentials order of the chain): a quantity of those levels that turns with them
//! (M_ℓ, R_ℓ, the axes ξ_b of later coordinates b > c and their part of the twists and
//! accelerations) changes by ξ_c × (·) or ξ_c ×* (·), which leaves every ξ_b · F of the turned part
//! unchanged (Featherstone's spatial cross products; Carpentier & Mansard, RSS 2018). What does
//! not turn is the motion of the levels before c, P_c = Σ_{b ≤ c} ξ_b u_b and
//! A_c = Σ_{b ≤ c} (ξ_b u̇_b + ξ̇_b u_b). With m = ξ_c × P_c and g = ξ_c × A_c − m × P_c the
//! twists and accelerations of the turned levels change by ξ_c × (·) plus ΔV = −m and
//! ΔA_ℓ = −g − m × V_ℓ, so
//!
//! ```text
//! Δf_ℓ = −M_ℓ (g + m × V_ℓ) − m ×* (M_ℓ V_ℓ) − V_ℓ ×* (M_ℓ m) − R_ℓ m,   N_ℓ = Σ_{ℓ' ≥ ℓ} Δf_ℓ'
//! ∂ID_a/∂q_c = −(ξ_c × ξ_a) · F_ℓc + ξ_a · N_ℓc   (a ≤ c),   ξ_a · N_ℓ(a)   (a > c)
//! ```
//!
//! (the drag part, −R_ℓ m, is the inertialess Jacobian's C m term).
//!
//! **Velocity u_j.** ID is quadratic in u: ∂V_ℓ/∂u_j = ξ_j on the levels ℓ ≥ ℓ_j, and the bias
//! accelerations ξ̇_a = (Σ_{b<a} ξ_b u_b) × ξ_a (a joint or the motor; a body rotation carries
//! the body's translation T: ξ̇_a = T × ξ_a) give ∂B_ℓ/∂u_j = ξ̇_j + ξ_j × (V_ℓ − P_j) for a joint
//! coordinate, ξ_j × V_ℓ for a body translation and T × ξ_j + ξ_j × (V_ℓ − V_b) for a body
//! rotation (V_b the body's twist), so ∂f_ℓ/∂u_j = M_ℓ ∂B_ℓ + ξ_j ×* (M_ℓ V_ℓ) + V_ℓ ×* (M_ℓ ξ_j)
//! + R_ℓ ξ_j.
//!
//! The state's velocity slots hold u/c (c = [`Assembly::velocity_scale`]): ∂(u̇/c)/∂q_c is the
//! column above over c, ∂(u̇/c)/∂(u_j/c) the column itself, and q̇ = c v gives the configuration
//! rows. Checked column by column against central differences (`tests/inertia.rs`).

use super::inertia::force_cross;
use super::*;
use crate::multibody::Loads;

impl Assembly {
    /// Whether [`Assembly::inertial_jacobian`] applies: inertia on, local drag in free space
    /// (no walls, no container), no weight, and a rate drive.
    pub fn inertial_jacobian_available(&self) -> bool {
        self.masses.is_some()
            && self.hydrodynamics == Hydrodynamics::Local
            && self.boundaries.is_empty()
            && self.link_weights.is_none()
            && self.layout.motor_rate().is_none()
    }

    /// The exact Jacobian of the state rates in the joint and velocity columns (every row), written
    /// into `jac` (n × n, zeroed by the caller), with `inertia` (see the module docs). Requires
    /// [`Assembly::inertial_jacobian_available`].
    pub fn inertial_jacobian(&self, time: f64, y: &[f64], jac: &mut DMatrix<f64>) -> std::result::Result<(), Stop> {
        debug_assert!(self.inertial_jacobian_available());
        let s = match self.solve_cache.take(time, y) {
            Some(s) => s,
            None => self.inertial_solve(time, y)?,
        };
        let (cols, xi, dy, u) = (&s.kin.cols, &s.kin.xi, &s.dy, &s.u);
        let (m, r, v) = (&dy.inertia, &s.terms.resistance, &dy.twist);
        let nb = self.body_free.len();
        let n_act = cols.len();
        let levels = m.len();
        let layout = self.layout;
        let c = self.velocity_scale;
        let mut udot = DVector::<f64>::zeros(n_act);
        udot.rows_mut(0, nb).copy_from_slice(&s.motion.body_rates);
        udot[nb] = s.omega_dot;
        udot.rows_mut(nb + 1, self.n_joint).copy_from_slice(&s.motion.joint_rates);
        let acc = level_twists(cols, xi, &udot, levels);
        let f: Vec<Wrench> = (0..levels)
            .map(|l| {
                let a = acc[l] + dy.bias[l];
                m[l] * a + force_cross(&v[l], &(m[l] * v[l])) + r[l] * v[l]
            })
            .collect();
        let big_f = suffix_sums(&f);
        let mv: Vec<Wrench> = (0..levels).map(|l| m[l] * v[l]).collect();
        let joints = &y[layout.joints()];
        let (mut rhs_joint, mut rhs_body) = (vec![0.0; self.n_joint], vec![0.0; nb]);
        let mut partial = vec![Wrench::zeros(); levels + 1];
        let solve_into = |rhs_body: &[f64], rhs_joint: &[f64], slot: usize, scale: f64, jac: &mut DMatrix<f64>| {
            let motion = s.factor.solve(&Loads { motor_rate: 0.0, joint: rhs_joint, body: rhs_body, bias: None });
            for (row, a) in layout.body_rates().zip(&motion.body_rates) {
                jac[(row, slot)] = a * scale;
            }
            for (row, a) in layout.joint_rates().zip(&motion.joint_rates) {
                jac[(row, slot)] = a * scale;
            }
        };
        // joint columns
        let (mut prefix, mut prefix_acc) = (Twist::zeros(), Twist::zeros());
        for col in 0..n_act {
            prefix += xi[col] * u[col];
            prefix_acc += xi[col] * udot[col] + dy.xidot[col] * u[col];
            if col <= nb {
                continue;
            }
            let jj = col - nb - 1;
            let lc = cols[col].level;
            let mm = motion_cross(&xi[col], &prefix);
            let g = motion_cross(&xi[col], &prefix_acc) - motion_cross(&mm, &prefix);
            partial[levels] = Wrench::zeros();
            for l in (lc..levels).rev() {
                // M_ℓ times (g + m × V_ℓ) and m at once
                let pair = m[l] * SMatrix::<f64, 6, 2>::from_columns(&[g + motion_cross(&mm, &v[l]), mm]);
                let df =
                    pair.column(0) + force_cross(&mm, &mv[l]) + force_cross(&v[l], &pair.column(1).into()) + r[l] * mm;
                partial[l] = partial[l + 1] - df;
            }
            for a in (0..n_act).filter(|&a| a != nb) {
                let did = if a <= col {
                    -motion_cross(&xi[col], &xi[a]).dot(&big_f[lc]) + xi[a].dot(&partial[lc])
                } else {
                    xi[a].dot(&partial[cols[a].level])
                };
                let dq = if a == col { self.springs[jj].torque_derivative(joints[jj]) } else { 0.0 };
                if a < nb {
                    rhs_body[a] = dq - did;
                } else {
                    rhs_joint[a - nb - 1] = dq - did;
                }
            }
            solve_into(&rhs_body, &rhs_joint, layout.joints().start + jj, 1.0 / c, jac);
        }
        // velocity columns
        let (mut translation, mut rotation) = (Twist::zeros(), Twist::zeros());
        for (a, &bc) in self.body_free.iter().enumerate() {
            if bc < 3 {
                translation += xi[a] * u[a];
            } else {
                rotation += xi[a] * u[a];
            }
        }
        let (mb, vb) = (&dy.body_inertia, &dy.body_twist);
        let mut prefix = Twist::zeros();
        let mut col_rates = DVector::<f64>::zeros(n_act - 1);
        for j in 0..n_act {
            prefix += xi[j] * u[j];
            if j == nb {
                continue;
            }
            let lj = cols[j].level;
            let body = (j < nb).then(|| self.body_free[j] < 3);
            partial[levels] = Wrench::zeros();
            for l in (lj..levels).rev() {
                let db = match body {
                    None => dy.xidot[j] + motion_cross(&xi[j], &(v[l] - prefix)),
                    Some(true) => motion_cross(&xi[j], &v[l]),
                    Some(false) => motion_cross(&translation, &xi[j]) + motion_cross(&xi[j], &(v[l] - vb)),
                };
                let pair = m[l] * SMatrix::<f64, 6, 2>::from_columns(&[db, xi[j]]);
                let df = pair.column(0)
                    + force_cross(&xi[j], &mv[l])
                    + force_cross(&v[l], &pair.column(1).into())
                    + r[l] * xi[j];
                partial[l] = partial[l + 1] + df;
            }
            let body_wrench = match body {
                None => Wrench::zeros(),
                Some(translational) => {
                    let db = if translational {
                        motion_cross(&xi[j], &rotation)
                    } else {
                        motion_cross(&translation, &xi[j])
                    };
                    let mut w = mb * db + force_cross(&xi[j], &(mb * vb)) + force_cross(vb, &(mb * xi[j]));
                    if let Some(rb) = &s.body_resistance {
                        w += rb * xi[j];
                    }
                    w
                }
            };
            for a in (0..n_act).filter(|&a| a != nb) {
                let la = cols[a].level.max(lj);
                let did = xi[a].dot(&partial[la]);
                if a < nb {
                    rhs_body[a] = -(did + body_wrench[self.body_free[a]]);
                } else {
                    rhs_joint[a - nb - 1] = -did;
                }
            }
            let slot = if j < nb { layout.body_rates().start + j } else { layout.joint_rates().start + (j - nb - 1) };
            solve_into(&rhs_body, &rhs_joint, slot, 1.0, jac);
            // the configuration's rates: q̇ = c v
            col_rates.fill(0.0);
            col_rates[if j < nb { j } else { j - 1 }] = c;
            self.add_rate_column(y, slot, &col_rates, 0.0, jac);
        }
        Ok(())
    }
}
