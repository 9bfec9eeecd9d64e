//! The exact Jacobian of the equations of motion (`inertia = true`) in the joint and velocity
//! columns, for local drag (walls, the container, gravity and every drive included).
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
//! accelerations u̇ of the state: one O(N) back-substitution per column, all columns at once
//! ([`crate::multibody::Articulated::solve_many`]).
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
//! **Walls, the container and gravity.** A piece outboard of q_c moves by δc = v_c + ω_c × r per
//! unit q_c: its wall-dependent resistance changes by ∇K·δc and its weight wrench about X by
//! (0, δc × F), and a weight does not turn with the levels, so the turned wrench F_ℓ above leaves
//! the weights out and the rows outboard of c gain (ξ_c × ξ_a)·Γ_ℓa (Γ the weight of the levels
//! ≥ ℓ): the terms of the inertialess joint Jacobian (`MovedPieces`), with the twists V_ℓ.
//!
//! **A free motor** (torque or motor drive): θ̇ is a velocity and θ̈ an unknown. Its row
//! r_θ = ∂Q_θ − ∂ID_θ (∂Q_θ/∂θ̇ = −c, the drive line's slope) and its column (the joint formula
//! with ξ_θ) are formed like the others; with the motor held the factor gives x₀ and the torque
//! T₀ that holding it takes, and θ̈ = (r_θ − T₀)/T₁, u̇ = x₀ + θ̈ u₁ with the unit-motor solution
//! (u₁, T₁), as the solve itself does.
//!
//! The state's velocity slots hold u/c (c = [`Assembly::velocity_scale`]): ∂(u̇/c)/∂q_c is the
//! column above over c, ∂(u̇/c)/∂(u_j/c) the column itself, and q̇ = c v gives the configuration
//! rows. Checked column by column against central differences (`tests/inertia.rs`).

use super::inertia::force_cross;
use super::*;

impl Assembly {
    /// Whether [`Assembly::inertial_jacobian`] applies: inertia on with local drag (walls, the
    /// container, gravity and every drive included).
    pub fn inertial_jacobian_available(&self) -> bool {
        self.masses.is_some() && self.hydrodynamics == Hydrodynamics::Local
    }

    /// The exact Jacobian of the state rates in the joint and velocity columns (every row), written
    /// into `jac` (n × n, zeroed by the caller), with `inertia` (see the module docs). Requires
    /// [`Assembly::inertial_jacobian_available`].
    ///
    /// Every column's change of the level wrenches is M_ℓ x + K_ℓ z for two twists (x, z) of the
    /// column, K_ℓ z = M_ℓ (z × V_ℓ) + z ×* (M_ℓ V_ℓ) + V_ℓ ×* (M_ℓ z) + R_ℓ z: a joint coordinate
    /// has (x, z) = (−g, −m), a velocity u_j has (ξ̇_j − ξ_j × P_j, ξ_j) (a body translation
    /// (0, ξ_j), a body rotation (T × ξ_j − ξ_j × V_b, ξ_j)). With the suffix sums CM and CK of M
    /// and K, a row a outboard of the column's level reads (CM_ℓa ξ_a)·x + (CK_ℓaᵀ ξ_a)·z, so a
    /// column costs O(N) dot products; M̃⁻¹ of all columns is one batched O(N) pass each through
    /// the articulated factor the solve made ([`Articulated::solve_many`]), with the motor held;
    /// a free motor (torque or motor drive) then takes the unit-motor solution times
    /// (r_θ − T_c)/T₁, as the solve does. Walls, the container and gravity add the terms of the
    /// pieces moving against them to the joint columns ([`MovedPieces`], as without inertia).
    pub fn inertial_jacobian(&self, time: f64, y: &[f64], jac: &mut DMatrix<f64>) -> std::result::Result<(), Stop> {
        debug_assert!(self.inertial_jacobian_available());
        let s = match self.solve_cache.take(time, y) {
            Some(s) => s,
            None => self.inertial_solve(time, y)?,
        };
        let (cols, xi, dy, u) = (&s.kin.cols, &s.kin.xi, &s.dy, &s.u);
        let terms = self.level_terms(&s.kin);
        let (m, r, v) = (&dy.inertia, &terms.resistance, &dy.twist);
        let nb = self.body_free.len();
        let n_act = cols.len();
        let levels = m.len();
        let layout = self.layout;
        let c = self.velocity_scale;
        // the motor's damping ∂Q_θ/∂θ̇ when it is free (a torque or motor drive)
        let motor_damping = match (layout.motor_rate(), self.drive.law_at(time)) {
            (Some(_), DriveLaw::Torque { damping, .. }) => Some(damping),
            _ => None,
        };
        let mut udot = DVector::<f64>::zeros(n_act);
        udot.rows_mut(0, nb).copy_from_slice(&s.motion.body_rates);
        udot[nb] = s.omega_dot;
        udot.rows_mut(nb + 1, self.n_joint).copy_from_slice(&s.motion.joint_rates);
        let acc = level_twists(cols, xi, &udot, levels);
        let mut k = Vec::with_capacity(levels);
        let mut f = Vec::with_capacity(levels);
        for l in 0..levels {
            let mv = m[l] * v[l];
            // the solve's bias wrench is M B + V ×* (M V) + R V − weight; the wrench that turns
            // with the levels leaves the weight out (it stays fixed in the world: the Γ term of
            // [`MovedPieces`])
            f.push(m[l] * acc[l] + dy.wrench[l] + terms.weight[l]);
            k.push(velocity_product_matrix(&m[l], &v[l], &mv) + r[l]);
        }
        let (big_f, cm, ck) = (suffix_sums(&f), suffix_sums(m), suffix_sums(&k));
        let alpha: Vec<Twist> = (0..n_act).map(|a| cm[cols[a].level] * xi[a]).collect();
        let beta: Vec<Twist> = (0..n_act).map(|a| ck[cols[a].level].tr_mul(&xi[a])).collect();
        // the factor's coordinates (the motor held), in its order; the velocity columns (the
        // motor's too when it is free)
        let free: Vec<usize> = (0..n_act).filter(|&a| a != nb).collect();
        let velocity_columns: Vec<usize> = (0..n_act).filter(|&a| a != nb || motor_damping.is_some()).collect();
        let nf = free.len();
        let columns = self.n_joint + velocity_columns.len();
        let mb = &dy.body_inertia;
        let joints = &y[layout.joints()];
        let mut rhs = DMatrix::<f64>::zeros(nf, columns);
        // the motor's row of every column (used when it is free)
        let mut rhs_motor = vec![0.0; columns];
        let mut moved = if self.boundaries.is_empty() && self.link_weights.is_none() {
            None
        } else {
            Some(MovedPieces::new(self, &s.kin, &terms, v.clone())?)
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
            // −(ξ_c × ξ_a)·F = ξ_a·(ξ_c ×* F): one wrench for every row inboard of c
            let at_lc = force_cross(&xi[col], &big_f[lc]) - (cm[lc] * g + ck[lc] * mm);
            let column = &mut rhs.as_mut_slice()[jj * nf..(jj + 1) * nf];
            for (i, &a) in free.iter().enumerate() {
                let did = if a <= col { xi[a].dot(&at_lc) } else { -(alpha[a].dot(&g) + beta[a].dot(&mm)) };
                let dq = if a == col { self.springs[jj].torque_derivative(joints[jj]) } else { 0.0 };
                column[i] = dq - did;
            }
            rhs_motor[jj] = -xi[nb].dot(&at_lc);
            if let Some(moved) = moved.as_mut() {
                moved.add_to(self, &s.kin, col, column, &mut rhs_motor[jj]);
            }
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
        let vb = &dy.body_twist;
        let mut prefix = Twist::zeros();
        let mut vc = self.n_joint;
        for j in 0..n_act {
            // P_j: every coordinate up to j, the motor's (prescribed or free) rate included
            prefix += xi[j] * u[j];
            if j == nb && motor_damping.is_none() {
                continue;
            }
            let lj = cols[j].level;
            let body = (j < nb).then(|| self.body_free[j] < 3);
            let x = match body {
                None => dy.xidot[j] - motion_cross(&xi[j], &prefix),
                Some(true) => Twist::zeros(),
                Some(false) => motion_cross(&translation, &xi[j]) - motion_cross(&xi[j], vb),
            };
            let at_lj = cm[lj] * x + ck[lj] * xi[j];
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
            let column = &mut rhs.as_mut_slice()[vc * nf..(vc + 1) * nf];
            for (i, &a) in free.iter().enumerate() {
                let mut did =
                    if cols[a].level > lj { alpha[a].dot(&x) + beta[a].dot(&xi[j]) } else { xi[a].dot(&at_lj) };
                if a < nb {
                    did += body_wrench[self.body_free[a]];
                }
                column[i] = -did;
            }
            if let Some(damping) = motor_damping {
                // the motor's row (θ ≤ every joint; its level is the crank's)
                let did =
                    if cols[nb].level > lj { alpha[nb].dot(&x) + beta[nb].dot(&xi[j]) } else { xi[nb].dot(&at_lj) };
                rhs_motor[vc] = -did - if j == nb { damping } else { 0.0 };
            }
            vc += 1;
        }
        // M̃⁻¹ of every column at once through the solve's articulated factor (motor held)
        let mut solved = DMatrix::<f64>::zeros(nf, columns);
        let mut torques = vec![0.0; columns];
        s.factor.solve_many(columns, rhs.as_slice(), solved.as_mut_slice(), &mut torques);
        let singular = || Stop { status: Status::NonFinite, message: format!("singular inertia matrix at t = {time}") };
        // a free motor: its acceleration θ̈ = (r_θ − T)/T₁ replaces its row, and every column
        // takes θ̈ times the unit-motor rates
        if motor_damping.is_some() {
            let unit = s.factor.unit_motor();
            if unit.motor_torque <= 0.0 || !unit.motor_torque.is_finite() {
                return Err(singular());
            }
            let unit_rates: Vec<f64> = unit.body_rates.iter().chain(&unit.joint_rates).copied().collect();
            for (col, motor) in rhs_motor.iter_mut().enumerate() {
                *motor = (*motor - torques[col]) / unit.motor_torque;
                solved.column_mut(col).iter_mut().zip(&unit_rates).for_each(|(x, e)| *x += *motor * e);
            }
        }
        let (rhs, motor_acc) = (solved, rhs_motor);
        if !(rhs.iter().all(|x| x.is_finite()) && motor_acc.iter().all(|x| x.is_finite())) {
            return Err(singular());
        }
        // the state slot of generalized velocity a
        let velocity_slot = |a: usize| match a.cmp(&nb) {
            std::cmp::Ordering::Less => layout.body_rates().start + a,
            std::cmp::Ordering::Equal => layout.motor_rate().expect("a free motor"),
            std::cmp::Ordering::Greater => layout.joint_rates().start + (a - nb - 1),
        };
        let rows: Vec<usize> = free.iter().map(|&a| velocity_slot(a)).collect();
        let write = |jac: &mut DMatrix<f64>, col: usize, slot: usize, scale: f64| {
            let mut target = jac.column_mut(slot);
            for (&row, x) in rows.iter().zip(rhs.column(col).iter()) {
                target[row] = x / scale;
            }
            if motor_damping.is_some() {
                target[velocity_slot(nb)] = motor_acc[col] / scale;
            }
        };
        for jj in 0..self.n_joint {
            write(jac, jj, layout.joints().start + jj, c);
        }
        let mut col_rates = DVector::<f64>::zeros(nf);
        for (k, &j) in velocity_columns.iter().enumerate() {
            let slot = velocity_slot(j);
            write(jac, self.n_joint + k, slot, 1.0);
            // the configuration's rates: q̇ = c v (θ̇ = c v_θ)
            col_rates.fill(0.0);
            let motor_rate = if j == nb {
                c
            } else {
                col_rates[if j < nb { j } else { j - 1 }] = c;
                0.0
            };
            self.add_rate_column(y, slot, &col_rates, motor_rate, jac);
        }
        Ok(())
    }
}

/// The 6×6 matrix of z ↦ M (z × V) + z ×* (M V) + V ×* (M z) (the velocity-product part of
/// K_ℓ). With [V×] the motion cross-product matrix ([[ω] [v]; 0 [ω]] in 3×3 blocks, [x] the
/// cross-product matrix), z × V = −[V×] z and V ×* = −[V×]ᵀ, so with P = M [V×] and M
/// symmetric the first and last terms are −P z and −Pᵀ z; z ×* (F, τ) = [0 −[F]; −[F] −[τ]] z
/// with M V = (F, τ). P takes six 3×3 products: with M = [A B; Bᵀ C],
/// P = [A[ω]  A[v] + B[ω]; Bᵀ[ω]  Bᵀ[v] + C[ω]].
fn velocity_product_matrix(m: &Resistance, v: &Twist, mv: &Wrench) -> Resistance {
    let skew = |x: Vector3<f64>| x.cross_matrix();
    let (vx, wx) = (skew(Vector3::new(v[0], v[1], v[2])), skew(Vector3::new(v[3], v[4], v[5])));
    let (fx, tx) = (skew(Vector3::new(mv[0], mv[1], mv[2])), skew(Vector3::new(mv[3], mv[4], mv[5])));
    let a: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into();
    let b: Matrix3<f64> = m.fixed_view::<3, 3>(0, 3).into();
    let c: Matrix3<f64> = m.fixed_view::<3, 3>(3, 3).into();
    let bt = b.transpose();
    let p00 = a * wx;
    let p01 = a * vx + b * wx;
    let p10 = bt * wx;
    let p11 = bt * vx + c * wx;
    let mut k = Resistance::zeros();
    k.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-p00 - p00.transpose()));
    k.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-p01 - p10.transpose() - fx));
    k.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-p10 - p01.transpose() - fx));
    k.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-p11 - p11.transpose() - tx));
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_velocity_product_matrix_is_its_three_products() {
        // a symmetric positive definite M, a twist V and a direction z, nothing aligned
        let g = Resistance::from_fn(|i, j| (((i * 5 + j * 7 + 3) % 13) as f64 - 6.0) / 4.0);
        let m = g.transpose() * g + Resistance::identity();
        let v = Twist::new(0.3, -1.1, 0.7, 2.0, -0.4, 0.9);
        let mv = m * v;
        let k = velocity_product_matrix(&m, &v, &mv);
        for s in 0..6 {
            let z = Twist::from_fn(|r, _| ((r * 3 + s * 5) % 7) as f64 - 3.0);
            let direct = m * motion_cross(&z, &v) + force_cross(&z, &mv) + force_cross(&v, &(m * z));
            assert!((k * z - direct).norm() <= 1e-12 * direct.norm().max(1.0), "{}", (k * z - direct).norm());
        }
    }
}
