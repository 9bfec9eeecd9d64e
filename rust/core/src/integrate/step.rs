//! One Rosenbrock step of any [`Tableau`], and the linear algebra it needs: the Jacobian
//! (supplied columns, forward differences for the rest) and the block solve with W = I − hγJ.

use nalgebra::{DMatrix, DVector};

use super::tableau::{Tableau, MAX_STAGES};
use super::{OdeSystem, Options, Stop};

/// Buffers of a step (length n each).
pub(super) struct Stages {
    /// The stage increments u_i.
    pub u: Vec<Vec<f64>>,
    /// The point of the current stage.
    pub point: Vec<f64>,
    /// f at that point.
    pub rate: Vec<f64>,
    /// Right-hand side of the current stage's linear system.
    pub rhs: Vec<f64>,
    /// The new state y₊.
    pub y_new: Vec<f64>,
    /// The error estimate Σ (m_i − m̂_i) u_i.
    pub error: Vec<f64>,
}

impl Stages {
    pub fn new(n: usize) -> Self {
        Stages {
            u: vec![vec![0.0; n]; MAX_STAGES],
            point: vec![0.0; n],
            rate: vec![0.0; n],
            rhs: vec![0.0; n],
            y_new: vec![0.0; n],
            error: vec![0.0; n],
        }
    }
}

/// The stage loop: for i = 1…s, W u_i = γ (h f(t + c_i h, y + Σ_j a_ij u_j) + Σ_j C_ij u_j +
/// h² d_i T) with W = I − hγJ (`solve`), then y₊ = y + Σ m_i u_i into `st.y_new` and the error
/// estimate Σ (m_i − m̂_i) u_i into `st.error`. `f0` = f(t, y), `dfdt` = T. Returns false when W
/// is singular (`solve` returned `None`).
#[allow(clippy::too_many_arguments)]
pub(super) fn rosenbrock_step<S: OdeSystem>(
    tab: &Tableau,
    system: &S,
    t: f64,
    h: f64,
    y: &[f64],
    f0: &[f64],
    dfdt: &[f64],
    mut solve: impl FnMut(&[f64], &mut [f64]) -> Option<()>,
    st: &mut Stages,
    rhs_evals: &mut usize,
) -> Result<bool, Stop> {
    let u = &mut st.u;
    for i in 0..tab.stages {
        let rate: &[f64] = if i == 0 {
            f0
        } else {
            st.point.copy_from_slice(y);
            for (j, &a) in tab.a[i][..i].iter().enumerate() {
                if a != 0.0 {
                    for (p, uj) in st.point.iter_mut().zip(&u[j]) {
                        *p += a * uj;
                    }
                }
            }
            system.rates(t + tab.c[i] * h, &st.point, &mut st.rate)?;
            *rhs_evals += 1;
            &st.rate
        };
        let (done, rest) = u.split_at_mut(i);
        let coupling = &tab.c_coupling[i][..i];
        let hhd = h * h * tab.d[i];
        // γ (h f + Σ_j C_ij u_j + h² d_i T), stage vector by stage vector
        for ((r, f), t) in st.rhs.iter_mut().zip(rate).zip(dfdt) {
            *r = h * f + hhd * t;
        }
        for (&cij, uj) in coupling.iter().zip(done.iter()) {
            if cij != 0.0 {
                for (r, x) in st.rhs.iter_mut().zip(uj) {
                    *r += cij * x;
                }
            }
        }
        st.rhs.iter_mut().for_each(|r| *r *= tab.gamma);
        if solve(&st.rhs, &mut rest[0]).is_none() {
            return Ok(false);
        }
    }
    let s = tab.stages;
    st.y_new.copy_from_slice(y);
    st.error.fill(0.0);
    for j in 0..s {
        let (m, e) = (tab.m[j], tab.m_error[j]);
        if m != 0.0 {
            for (yk, x) in st.y_new.iter_mut().zip(&u[j]) {
                *yk += m * x;
            }
        }
        if e != 0.0 {
            for (ek, x) in st.error.iter_mut().zip(&u[j]) {
                *ek += e * x;
            }
        }
    }
    Ok(true)
}

/// The Jacobian of the step: zeroed, the columns the system supplies, forward differences in
/// the other `columns` (f0 = f(t, y); `scratch`, `f_scratch` are work buffers). The increment
/// is √ε·max(|y_j|, atol/(rtol·w_j), 1e-8), at least 1e-12, with w_j the error weight of the
/// component (1 when `weights` is empty): the size of y_j that its tolerance resolves.
#[allow(clippy::too_many_arguments)]
pub(super) fn jacobian<S: OdeSystem>(
    system: &S,
    options: &Options,
    t: f64,
    y: &[f64],
    f0: &[f64],
    columns: &[usize],
    weights: &[f64],
    jac: &mut DMatrix<f64>,
    scratch: &mut [f64],
    f_scratch: &mut [f64],
    rhs_evals: &mut usize,
) -> Result<(), Stop> {
    jac.fill(0.0);
    let supplied = match system.jacobian(t, y, jac) {
        Some(result) => result?,
        None => Vec::new(),
    };
    for &j in columns.iter().filter(|j| !supplied.contains(j)) {
        let yj = y[j];
        let weight = weights.get(j).copied().filter(|w| *w > 0.0).unwrap_or(1.0);
        let resolved = options.atol / (options.rtol.max(1e-300) * weight);
        let delta = (f64::EPSILON.sqrt() * yj.abs().max(resolved).max(1e-8)).max(1e-12);
        scratch.copy_from_slice(y);
        scratch[j] = yj + delta;
        let delta = scratch[j] - yj;
        system.rates(t, scratch, f_scratch)?;
        *rhs_evals += 1;
        for (i, (fi, f0i)) in f_scratch.iter().zip(f0).enumerate() {
            jac[(i, j)] = (fi - f0i) / delta;
        }
    }
    Ok(())
}

/// The coordinates of W's block eliminated before it is factored: pairs (q, v, c) of a
/// second-order system ([`super::OdeSystem::coordinate_pairs`]) whose rows are q̇ = c·y_v, so that
/// W's rows q are x_q − hγc x_v = b_q. With R the other columns of the block (`kept`),
///
/// ```text
/// [I − hγ J_RR − (hγ)² Σ_q c J_Rq e_vᵀ] x_R = b_R + hγ Σ_q J_Rq b_q,   x_q = b_q + hγ c x_v
/// ```
///
/// (Gaussian elimination on the unit pivots of the q rows): the factor is of the order of R.
#[derive(Debug, Clone, Default)]
pub(super) struct Elimination {
    /// (q, v, c), both in the block.
    pub pairs: Vec<(usize, usize, f64)>,
    /// The block's other columns, in order.
    pub kept: Vec<usize>,
    /// Position of a state component in `kept`.
    pub index: Vec<Option<usize>>,
}

impl Elimination {
    /// The elimination of those `pairs` whose two components are both in `columns`; none when no
    /// pair is (the block factored whole).
    pub fn new(n: usize, columns: &[usize], pairs: &[(usize, usize, f64)]) -> Self {
        let in_block = |i: usize| columns.contains(&i);
        let pairs: Vec<(usize, usize, f64)> =
            pairs.iter().copied().filter(|&(q, v, _)| q != v && in_block(q) && in_block(v)).collect();
        let eliminated = |i: usize| pairs.iter().any(|&(q, _, _)| q == i);
        let kept: Vec<usize> = columns.iter().copied().filter(|&j| !eliminated(j)).collect();
        let mut index = vec![None; n];
        for (a, &j) in kept.iter().enumerate() {
            index[j] = Some(a);
        }
        Elimination { pairs, kept, index }
    }

    /// J_{r q} for every kept row r and pair (q, v, c), kept × pairs (column p: pair p's q): what
    /// the eliminated coordinates bring into the kept rows of W's block; taken once per Jacobian.
    pub fn coupling(&self, jac: &DMatrix<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(self.kept.len(), self.pairs.len(), |a, p| jac[(self.kept[a], self.pairs[p].0)])
    }
}

/// The LU factors of W_CC = I − hγ J_CC, the block of W in the Jacobian's nonzero `columns`, with
/// the coordinates of `elim` eliminated (the factor of W_RR's Schur complement then).
pub(super) fn factor(
    jac: &DMatrix<f64>,
    columns: &[usize],
    hg: f64,
    elim: &Elimination,
) -> nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn> {
    if elim.pairs.is_empty() {
        let nc = columns.len();
        return DMatrix::<f64>::from_fn(nc, nc, |a, b| {
            f64::from(u8::from(a == b)) - hg * jac[(columns[a], columns[b])]
        })
        .lu();
    }
    let kept = &elim.kept;
    let nk = kept.len();
    let mut w = DMatrix::<f64>::from_fn(nk, nk, |a, b| f64::from(u8::from(a == b)) - hg * jac[(kept[a], kept[b])]);
    for &(q, v, c) in &elim.pairs {
        if let Some(b) = elim.index[v] {
            for (a, &r) in kept.iter().enumerate() {
                w[(a, b)] -= hg * hg * c * jac[(r, q)];
            }
        }
    }
    w.lu()
}

/// W = I − hγJ with J nonzero only in `columns`: the LU of that block (its coordinates of
/// `elim` eliminated), and the rest by substitution.
pub(super) struct BlockSolve<'a> {
    pub lu: Option<&'a nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    pub columns: &'a [usize],
    /// The rows outside the block that J couples to it ([`coupled_rows`]); the others are
    /// x_i = b_i.
    pub coupled: &'a [usize],
    pub jac: &'a DMatrix<f64>,
    pub hg: f64,
    pub elim: &'a Elimination,
    /// [`Elimination::coupling`] of `jac`.
    pub coupling: &'a DMatrix<f64>,
}

/// The rows outside the block (`in_block` false) with a nonzero entry of `jac` in its `columns`.
pub(super) fn coupled_rows(jac: &DMatrix<f64>, columns: &[usize], in_block: &[bool]) -> Vec<usize> {
    (0..jac.nrows()).filter(|&i| !in_block[i] && columns.iter().any(|&j| jac[(i, j)] != 0.0)).collect()
}

impl BlockSolve<'_> {
    /// W_CC x_C = b_C, then x_i = b_i + hγ Σ_{j∈C} J_ij x_j for the other rows; None when W is
    /// singular. `bc` has the order of the factor.
    pub fn solve(&self, rhs: &[f64], out: &mut [f64], bc: &mut DVector<f64>) -> Option<()> {
        out.copy_from_slice(rhs);
        if self.columns.is_empty() {
            return Some(());
        }
        let hg = self.hg;
        if self.elim.pairs.is_empty() {
            for (a, &j) in self.columns.iter().enumerate() {
                bc[a] = rhs[j];
            }
        } else {
            // b_K + hγ J_KQ b_Q, a column of J_KQ at a time
            for (a, &r) in self.elim.kept.iter().enumerate() {
                bc[a] = rhs[r];
            }
            for (p, &(q, _, _)) in self.elim.pairs.iter().enumerate() {
                bc.axpy(hg * rhs[q], &self.coupling.column(p), 1.0);
            }
        }
        if !self.lu?.solve_mut(bc) {
            return None;
        }
        if self.elim.pairs.is_empty() {
            for (a, &j) in self.columns.iter().enumerate() {
                out[j] = bc[a];
            }
        } else {
            for (a, &j) in self.elim.kept.iter().enumerate() {
                out[j] = bc[a];
            }
            for &(q, v, c) in &self.elim.pairs {
                out[q] = rhs[q] + hg * c * out[v];
            }
        }
        for &i in self.coupled {
            let mut x = rhs[i];
            for &j in self.columns {
                x += hg * self.jac[(i, j)] * out[j];
            }
            out[i] = x;
        }
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::tableau::tests::{ros34pw2_published, untransform, Published};
    use super::super::tableau::{RODAS4, RODAS5, ROS34PW2};
    use super::*;

    /// A nonlinear, non-autonomous system with coupled components.
    struct Nonlinear;
    impl OdeSystem for Nonlinear {
        fn dimension(&self) -> usize {
            3
        }
        fn rates(&self, t: f64, y: &[f64], d: &mut [f64]) -> Result<(), Stop> {
            d[0] = -2.0 * y[0] + y[1] * y[1] + t.sin();
            d[1] = y[0] * y[1] - 0.5 * y[1] + t * t;
            d[2] = -y[2] * y[2] * y[2] + y[0] - 3.0 * y[2];
            Ok(())
        }
    }

    /// One step of the published form: (I − hγJ) k_i = h f(t + α_i h, y + Σ α_ij k_j)
    /// + hJ Σ_{j<i} γ_ij k_j + h² γ_i T, y₊ = y + Σ b_i k_i, error Σ (b_i − b̂_i) k_i.
    fn reference_step(
        p: &Published,
        t: f64,
        h: f64,
        y: &DVector<f64>,
        jac: &DMatrix<f64>,
        dfdt: &DVector<f64>,
    ) -> (DVector<f64>, DVector<f64>) {
        let (n, s) = (y.len(), p.b.len());
        let w = (DMatrix::identity(n, n) - h * p.gamma * jac).lu();
        let mut k: Vec<DVector<f64>> = Vec::new();
        for i in 0..s {
            let mut point = y.clone();
            let mut coupled = DVector::zeros(n);
            for (j, kj) in k.iter().enumerate() {
                point += p.alpha[(i, j)] * kj;
                coupled += p.big_gamma[(i, j)] * kj;
            }
            let (alpha_i, gamma_i) = (p.alpha.row(i).sum(), p.big_gamma.row(i).sum());
            let mut f = vec![0.0; n];
            Nonlinear.rates(t + alpha_i * h, point.as_slice(), &mut f).unwrap();
            let rhs = h * DVector::from_vec(f) + h * jac * coupled + h * h * gamma_i * dfdt;
            k.push(w.solve(&rhs).unwrap());
        }
        let y_new = y + k.iter().zip(p.b.iter()).map(|(kj, b)| *b * kj).sum::<DVector<f64>>();
        let err = k.iter().enumerate().map(|(j, kj)| (p.b[j] - p.b_hat[j]) * kj).sum::<DVector<f64>>();
        (y_new, err)
    }

    #[test]
    fn stage_loop_matches_the_published_form_for_any_jacobian() {
        let (t, h) = (0.7, 0.1);
        let y = [0.3, -0.2, 0.5];
        let mut f0 = [0.0; 3];
        Nonlinear.rates(t, &y, &mut f0).unwrap();
        let dfdt = [t.cos(), 2.0 * t, 0.0];
        // the true Jacobian plus a perturbation: the transformation is exact for any J
        let true_jac = DMatrix::from_row_slice(3, 3, &[-2.0, -0.4, 0.0, -0.2, -0.2, 0.0, 1.0, 0.0, -3.75]);
        let wrong = DMatrix::from_row_slice(3, 3, &[0.3, -0.1, 0.7, 0.2, 0.0, -0.5, -0.4, 0.9, 0.1]);
        let columns = [0usize, 1, 2];
        for (name, tab, published) in [
            ("ros34pw2", ROS34PW2, ros34pw2_published()),
            ("rodas4", RODAS4, untransform(&RODAS4)),
            ("rodas5", RODAS5, untransform(&RODAS5)),
        ] {
            for jac in [true_jac.clone(), &true_jac + &wrong] {
                let elim = Elimination::default();
                let lu = factor(&jac, &columns, h * tab.gamma, &elim);
                let block = BlockSolve {
                    lu: Some(&lu),
                    columns: &columns,
                    coupled: &coupled_rows(&jac, &columns, &[true; 3]),
                    jac: &jac,
                    hg: h * tab.gamma,
                    elim: &elim,
                    coupling: &elim.coupling(&jac),
                };
                let mut bc = DVector::zeros(3);
                let mut st = Stages::new(3);
                let mut evals = 0;
                let solve = |r: &[f64], o: &mut [f64]| block.solve(r, o, &mut bc);
                assert!(rosenbrock_step(&tab, &Nonlinear, t, h, &y, &f0, &dfdt, solve, &mut st, &mut evals).unwrap());
                assert_eq!(evals, tab.stages - 1);
                let (y_ref, e_ref) = reference_step(
                    &published,
                    t,
                    h,
                    &DVector::from_row_slice(&y),
                    &jac,
                    &DVector::from_row_slice(&dfdt),
                );
                for i in 0..3 {
                    assert!((st.y_new[i] - y_ref[i]).abs() < 1e-14, "{name} y₊[{i}]: {} vs {}", st.y_new[i], y_ref[i]);
                    assert!(
                        (st.error[i] - e_ref[i]).abs() < 1e-14,
                        "{name} error[{i}]: {} vs {}",
                        st.error[i],
                        e_ref[i]
                    );
                }
                // the step moved and the estimate is not trivially zero
                assert!((st.y_new[0] - y[0]).abs() > 1e-3 && st.error.iter().any(|e| e.abs() > 1e-9), "{name}");
            }
        }
    }

    #[test]
    fn block_solve_equals_the_dense_solve() {
        // J nonzero in columns 0 and 2 only: W has identity columns 1 and 3
        let jac = DMatrix::from_row_slice(
            4,
            4,
            &[
                -2.0, 0.0, 0.5, 0.0, //
                0.3, 0.0, -0.1, 0.0, //
                1.0, 0.0, -4.0, 0.0, //
                -0.7, 0.0, 0.2, 0.0,
            ],
        );
        let columns = [0usize, 2];
        let in_block = [true, false, true, false];
        let hg = 0.05;
        let elim = Elimination::default();
        let lu = factor(&jac, &columns, hg, &elim);
        let block = BlockSolve {
            lu: Some(&lu),
            columns: &columns,
            coupled: &coupled_rows(&jac, &columns, &in_block),
            jac: &jac,
            hg,
            elim: &elim,
            coupling: &elim.coupling(&jac),
        };
        let rhs = [1.0, -2.0, 0.5, 3.0];
        let mut out = [0.0; 4];
        block.solve(&rhs, &mut out, &mut DVector::zeros(2)).unwrap();
        let dense = (DMatrix::identity(4, 4) - hg * &jac).lu().solve(&DVector::from_row_slice(&rhs)).unwrap();
        for i in 0..4 {
            assert!((out[i] - dense[i]).abs() < 1e-15, "{i}: {} vs {}", out[i], dense[i]);
        }
    }

    #[test]
    fn eliminated_coordinates_give_the_dense_solve() {
        // a second-order block: rows 0 and 1 are q̇ = c v with v = components 2 and 3; component
        // 4 is in the block without a pair, component 5 outside it
        let c = 2.5;
        let mut jac = DMatrix::<f64>::zeros(6, 6);
        jac[(0, 2)] = c;
        jac[(1, 3)] = c;
        let rest = [
            [-3.0, 0.4, -40.0, 2.0, 0.3],
            [0.7, -5.0, 1.5, -60.0, -0.2],
            [0.1, -0.3, 0.6, 0.2, -2.0],
            [0.5, 0.2, -0.1, 0.3, 0.4],
        ];
        for (i, row) in [2usize, 3, 4, 5].iter().zip(&rest) {
            for (j, col) in [0usize, 1, 2, 3, 4].iter().enumerate() {
                jac[(*i, *col)] = row[j];
            }
        }
        let columns = [0usize, 1, 2, 3, 4];
        let in_block = [true, true, true, true, true, false];
        let elim = Elimination::new(6, &columns, &[(0, 2, c), (1, 3, c), (5, 4, 1.0)]);
        assert_eq!(elim.pairs.len(), 2, "a pair outside the block is left out");
        assert_eq!(elim.kept, vec![2, 3, 4]);
        let rhs = [1.0, -2.0, 0.5, 3.0, -0.7, 0.4];
        for hg in [1e-3, 0.05, 2.0] {
            let lu = factor(&jac, &columns, hg, &elim);
            assert_eq!(lu.l().nrows(), 3);
            let block = BlockSolve {
                lu: Some(&lu),
                columns: &columns,
                coupled: &coupled_rows(&jac, &columns, &in_block),
                jac: &jac,
                hg,
                elim: &elim,
                coupling: &elim.coupling(&jac),
            };
            let mut out = [0.0; 6];
            block.solve(&rhs, &mut out, &mut DVector::zeros(3)).unwrap();
            let dense = (DMatrix::identity(6, 6) - hg * &jac).lu().solve(&DVector::from_row_slice(&rhs)).unwrap();
            for i in 0..6 {
                assert!((out[i] - dense[i]).abs() < 1e-13 * dense.amax(), "hγ {hg}, {i}: {} vs {}", out[i], dense[i]);
            }
        }
    }
}
