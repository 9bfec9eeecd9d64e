//! Rosenbrock formulas as data: the coefficients of each method in the transformed form that
//! the one stage loop ([`super::step`]) runs.
//!
//! A Rosenbrock method in its published form (Hairer & Wanner, Solving ODEs II, §IV.7) is
//! (I − hγJ) k_i = h f(t + α_i h, y + Σ_j α_ij k_j) + hJ Σ_{j<i} γ_ij k_j + h² γ_i T,
//! y₊ = y + Σ b_i k_i, with T = ∂f/∂t, α_i = Σ_j α_ij and γ_i = Σ_{j≤i} γ_ij (γ_ii = γ). With
//! Γ = (γ_ij) and the new unknowns u = Γk it becomes
//! (I/(hγ) − J) u_i = f(t + c_i h, y + Σ_j a_ij u_j) + Σ_j (C_ij / h) u_j + h d_i T,
//! y₊ = y + Σ m_i u_i, error estimate Σ (m_i − m̂_i) u_i, where
//! A = (α_ij) Γ⁻¹, C = diag(1/γ) − Γ⁻¹, m = bᵀΓ⁻¹, m̂ = b̂ᵀΓ⁻¹, c_i = α_i, d_i = γ_i.
//! The product J·Σγ_ij k_j is gone, and the identity holds for any matrix J, so a W-method
//! keeps its W-property. The transformed coefficients of ROS34PW2 below were computed in exact
//! rational arithmetic from the published ones (kept in the tests, which check the
//! transformation, the order conditions and a step against the published form).

/// Most stages of any tableau.
pub(super) const MAX_STAGES: usize = 6;

/// A Rosenbrock method in transformed form (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Tableau {
    /// Number of stages s (≤ [`MAX_STAGES`]).
    pub stages: usize,
    /// The diagonal γ of Γ.
    pub gamma: f64,
    /// a_ij, strictly lower triangular: stage i is evaluated at y + Σ_j a_ij u_j.
    pub a: [[f64; MAX_STAGES]; MAX_STAGES],
    /// C_ij, strictly lower triangular: coupling of stage i to the earlier u_j.
    pub c_coupling: [[f64; MAX_STAGES]; MAX_STAGES],
    /// Stage times c_i (fractions of h).
    pub c: [f64; MAX_STAGES],
    /// d_i, the coefficients of h·T (non-autonomous systems).
    pub d: [f64; MAX_STAGES],
    /// Solution weights m_i.
    pub m: [f64; MAX_STAGES],
    /// Error weights m_i − m̂_i.
    pub m_error: [f64; MAX_STAGES],
    /// The power of h in the local error estimate (the order of the embedded solution plus one);
    /// the step controller's exponent is 1/this.
    pub estimate_order: f64,
}

/// ROS34PW2 (Rang & Angermann, BIT 45 (2005) 761–787, Table 4.1): order 3 with an embedded
/// order-2 estimate, 4 stages, stiffly accurate (m = a_4· + e_4), L-stable, a W-method. The
/// transformed coefficients of the published α_ij, γ_ij, b_i, b̂_i, γ = 0.435866521508459;
/// d_4 = γ_4 = 0 exactly.
pub(super) const ROS34PW2: Tableau = Tableau {
    stages: 4,
    gamma: 0.435866521508459,
    a: [
        [0.0; MAX_STAGES],
        [2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.4192173174557647, -0.2592322116729697, 0.0, 0.0, 0.0, 0.0],
        [4.18476048231916, -0.28519201735549593, 2.294280360279042, 0.0, 0.0, 0.0],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
    ],
    c_coupling: [
        [0.0; MAX_STAGES],
        [-4.588560720558084, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-4.18476048231916, 0.28519201735549593, 0.0, 0.0, 0.0, 0.0],
        [-6.368179200128358, -6.795620944466836, 2.870098604331056, 0.0, 0.0, 0.0],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
    ],
    c: [0.0, 0.871733043016918, 0.7315799577888524, 1.0, 0.0, 0.0],
    d: [0.435866521508459, -0.435866521508459, -0.4133333762338865, 0.0, 0.0, 0.0],
    m: [4.18476048231916, -0.2851920173554959, 2.2942803602790414, 1.0, 0.0, 0.0],
    m_error: [0.2777499476479681, -1.403239895175999, 1.7726301276675507, 0.5, 0.0, 0.0],
    estimate_order: 3.0,
};

/// RODAS (Hairer & Wanner, Solving ODEs II, §VI.4, code `rodas.f`, method 1; the same numbers
/// as OrdinaryDiffEq.jl's `Rodas4`): order 4 with an embedded order-3 estimate, 6 stages (5
/// new evaluations per step), stiffly accurate: the embedded solution is the point of stage 6,
/// y₊ adds u_6 to it (m = a_6· + e_6), so the error estimate is u_6. Published in this form.
#[allow(clippy::excessive_precision)] // the published 16-digit coefficients, kept as printed
pub(super) const RODAS4: Tableau = Tableau {
    stages: 6,
    gamma: 0.25,
    a: [
        [0.0; MAX_STAGES],
        [1.544, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.946_678_528_081_582_6, 0.255_701_169_898_328_4, 0.0, 0.0, 0.0, 0.0],
        [3.314_825_187_068_521, 2.896_124_015_972_201, 0.998_641_913_997_781_7, 0.0, 0.0, 0.0],
        [1.221_224_509_226_641, 6.019_134_481_288_629, 12.537_083_329_320_87, -0.687_886_036_105_895, 0.0, 0.0],
        [1.221_224_509_226_641, 6.019_134_481_288_629, 12.537_083_329_320_87, -0.687_886_036_105_895, 1.0, 0.0],
    ],
    c_coupling: [
        [0.0; MAX_STAGES],
        [-5.6688, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-2.430_093_356_833_875, -0.206_359_915_709_191_5, 0.0, 0.0, 0.0, 0.0],
        [-0.107_352_905_815_137_5, -9.594_562_251_023_355, -20.470_286_148_096_16, 0.0, 0.0, 0.0],
        [7.496_443_313_967_647, -10.246_804_314_643_52, -33.999_903_528_199_05, 11.708_908_932_061_6, 0.0, 0.0],
        [
            8.083_246_795_921_522,
            -7.981_132_988_064_893,
            -31.521_594_328_743_71,
            16.319_305_431_231_36,
            -6.058_818_238_834_054,
            0.0,
        ],
    ],
    c: [0.0, 0.386, 0.21, 0.63, 1.0, 1.0],
    d: [0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0],
    m: [1.221_224_509_226_641, 6.019_134_481_288_629, 12.537_083_329_320_87, -0.687_886_036_105_895, 1.0, 1.0],
    m_error: [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    estimate_order: 4.0,
};

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A method in its published (untransformed) form.
    pub struct Published {
        pub gamma: f64,
        /// α_ij (s × s, strictly lower).
        pub alpha: DMatrix<f64>,
        /// Γ (lower, γ on the diagonal).
        pub big_gamma: DMatrix<f64>,
        pub b: DVector<f64>,
        pub b_hat: DVector<f64>,
    }

    /// ROS34PW2 as printed by Rang & Angermann (17 digits).
    #[allow(clippy::excessive_precision)]
    pub fn ros34pw2_published() -> Published {
        let g = 4.358_665_215_084_59e-1;
        let alpha = [
            [0.0, 0.0, 0.0, 0.0],
            [8.717_330_430_169_180_1e-1, 0.0, 0.0, 0.0],
            [8.445_706_001_536_942_3e-1, -1.129_906_423_648_418_5e-1, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        let gammas = [
            [g, 0.0, 0.0, 0.0],
            [-8.717_330_430_169_180_1e-1, g, 0.0, 0.0],
            [-9.033_805_701_304_408_2e-1, 5.418_067_238_809_532_6e-2, g, 0.0],
            [2.421_238_070_609_534_6e-1, -1.223_250_583_904_514_7, 5.452_602_553_351_021_4e-1, g],
        ];
        Published {
            gamma: g,
            alpha: DMatrix::from_fn(4, 4, |i, j| alpha[i][j]),
            big_gamma: DMatrix::from_fn(4, 4, |i, j| gammas[i][j]),
            b: DVector::from_vec(vec![2.421_238_070_609_534_6e-1, -1.223_250_583_904_514_7, 1.545_260_255_335_102, g]),
            b_hat: DVector::from_vec(vec![
                3.781_090_314_581_936_9e-1,
                -9.604_229_221_242_317_8e-2,
                0.5,
                2.179_332_607_542_295e-1,
            ]),
        }
    }

    /// The published form of a transformed tableau: Γ⁻¹ = diag(1/γ) − C, Γ = (Γ⁻¹)⁻¹,
    /// α = AΓ, b = Γᵀm, b̂ = Γᵀm̂.
    pub fn untransform(t: &Tableau) -> Published {
        let s = t.stages;
        let gamma_inv = DMatrix::from_fn(s, s, |i, j| if i == j { 1.0 / t.gamma } else { -t.c_coupling[i][j] });
        let big_gamma = gamma_inv.try_inverse().unwrap();
        let a = DMatrix::from_fn(s, s, |i, j| t.a[i][j]);
        let m = DVector::from_fn(s, |i, _| t.m[i]);
        let m_hat = DVector::from_fn(s, |i, _| t.m[i] - t.m_error[i]);
        Published {
            gamma: t.gamma,
            alpha: &a * &big_gamma,
            b: big_gamma.transpose() * m,
            b_hat: big_gamma.transpose() * m_hat,
            big_gamma,
        }
    }

    /// Residuals of the order conditions of a Rosenbrock method (Hairer & Wanner II, Table
    /// IV.7.1) for the weights `b`, up to `order` ≤ 4.
    pub fn order_residuals(p: &Published, b: &DVector<f64>, order: usize) -> Vec<f64> {
        let s = b.len();
        let g = p.gamma;
        let alpha = &p.alpha;
        // β_ij = α_ij + γ_ij for j < i (Γ without its diagonal)
        let beta = DMatrix::from_fn(s, s, |i, j| if j < i { alpha[(i, j)] + p.big_gamma[(i, j)] } else { 0.0 });
        let ai = alpha.column_sum();
        let bi = beta.column_sum();
        let one = DVector::from_element(s, 1.0);
        let sq = |v: &DVector<f64>| v.component_mul(v);
        let mut r = vec![b.dot(&one) - 1.0];
        if order >= 2 {
            r.push(b.dot(&bi) - (0.5 - g));
        }
        if order >= 3 {
            r.push(b.dot(&sq(&ai)) - 1.0 / 3.0);
            r.push(b.dot(&(&beta * &bi)) - (1.0 / 6.0 - g + g * g));
        }
        if order >= 4 {
            r.push(b.dot(&ai.component_mul(&sq(&ai))) - 0.25);
            r.push(b.dot(&ai.component_mul(&(alpha * &bi))) - (1.0 / 8.0 - g / 3.0));
            r.push(b.dot(&(&beta * sq(&ai))) - (1.0 / 12.0 - g / 3.0));
            r.push(b.dot(&(&beta * (&beta * &bi))) - (1.0 / 24.0 - g / 2.0 + 1.5 * g * g - g * g * g));
        }
        r
    }

    #[test]
    fn ros34pw2_tableau_is_the_transformed_published_method() {
        let published = ros34pw2_published();
        let back = untransform(&ROS34PW2);
        let close = |a: &DMatrix<f64>, b: &DMatrix<f64>| (a - b).abs().max() < 1e-14;
        assert!(close(&back.alpha, &published.alpha), "{} vs {}", back.alpha, published.alpha);
        assert!(close(&back.big_gamma, &published.big_gamma), "{} vs {}", back.big_gamma, published.big_gamma);
        assert!((&back.b - &published.b).abs().max() < 1e-14, "{} vs {}", back.b, published.b);
        assert!((&back.b_hat - &published.b_hat).abs().max() < 1e-14, "{} vs {}", back.b_hat, published.b_hat);
    }

    #[test]
    fn stage_times_and_t_coefficients_are_the_row_sums() {
        for t in [ROS34PW2, RODAS4] {
            let p = untransform(&t);
            for i in 0..t.stages {
                let alpha_i: f64 = p.alpha.row(i).sum();
                let gamma_i: f64 = p.big_gamma.row(i).sum();
                assert!((alpha_i - t.c[i]).abs() < 1e-12, "c_{i}: {alpha_i} vs {}", t.c[i]);
                assert!((gamma_i - t.d[i]).abs() < 1e-12, "d_{i}: {gamma_i} vs {}", t.d[i]);
            }
        }
    }

    #[test]
    fn tableaus_satisfy_their_order_conditions() {
        for (t, order, embedded) in [(ROS34PW2, 3, 2), (RODAS4, 4, 3)] {
            let p = untransform(&t);
            for r in order_residuals(&p, &p.b, order) {
                assert!(r.abs() < 1e-12, "order {order}: residual {r}");
            }
            for r in order_residuals(&p, &p.b_hat, embedded) {
                assert!(r.abs() < 1e-12, "embedded order {embedded}: residual {r}");
            }
            // and not one order higher: the estimate measures a real difference
            assert!(order_residuals(&p, &p.b_hat, embedded + 1).iter().any(|r| r.abs() > 1e-3));
            assert_eq!(t.estimate_order, (embedded + 1) as f64);
        }
        // ROS34PW2 is not of order 4
        let p = untransform(&ROS34PW2);
        assert!(order_residuals(&p, &p.b, 4).iter().any(|r| r.abs() > 1e-3));
    }

    #[test]
    fn stiffly_accurate_and_l_stable() {
        for t in [ROS34PW2, RODAS4] {
            let s = t.stages;
            // m = last row of A plus e_s: y₊ is the last stage point plus u_s
            for j in 0..s {
                let expect = t.a[s - 1][j] + f64::from(u8::from(j == s - 1));
                assert!((t.m[j] - expect).abs() < 1e-14, "m_{j}: {} vs {expect}", t.m[j]);
            }
            // R(z) = 1 + z bᵀ(I − zB)⁻¹1 with B = α + Γ (Hairer & Wanner IV.7): R(∞) = 1 − bᵀB⁻¹1,
            // zero for an L-stable method
            let p = untransform(&t);
            let big_b = &p.alpha + &p.big_gamma;
            let r_inf = 1.0 - p.b.dot(&big_b.try_inverse().unwrap().column_sum());
            assert!(r_inf.abs() < 1e-12, "R(∞) = {r_inf}");
        }
    }
}
