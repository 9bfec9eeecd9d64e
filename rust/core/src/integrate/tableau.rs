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
pub(super) const MAX_STAGES: usize = 8;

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
    /// The method's own dense output, where it has one: rows h_r of
    /// y(t + θh) = (1 − θ) y + θ (y₊ + (1 − θ)(K₁ + θ (K₂ + θ K₃))), K_r = Σ_j h_rj u_j.
    /// `None`: the outputs between steps are cubic Hermite interpolants.
    pub dense: Option<[[f64; MAX_STAGES]; 3]>,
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
        [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.4192173174557647, -0.2592322116729697, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [4.18476048231916, -0.28519201735549593, 2.294280360279042, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
    ],
    c_coupling: [
        [0.0; MAX_STAGES],
        [-4.588560720558084, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-4.18476048231916, 0.28519201735549593, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-6.368179200128358, -6.795620944466836, 2.870098604331056, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
    ],
    c: [0.0, 0.871733043016918, 0.7315799577888524, 1.0, 0.0, 0.0, 0.0, 0.0],
    d: [0.435866521508459, -0.435866521508459, -0.4133333762338865, 0.0, 0.0, 0.0, 0.0, 0.0],
    m: [4.18476048231916, -0.2851920173554959, 2.2942803602790414, 1.0, 0.0, 0.0, 0.0, 0.0],
    m_error: [0.2777499476479681, -1.403239895175999, 1.7726301276675507, 0.5, 0.0, 0.0, 0.0, 0.0],
    estimate_order: 3.0,
    dense: None,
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
        [1.544, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.946_678_528_081_582_6, 0.255_701_169_898_328_4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.314_825_187_068_521, 2.896_124_015_972_201, 0.998_641_913_997_781_7, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            1.221_224_509_226_641,
            6.019_134_481_288_629,
            12.537_083_329_320_87,
            -0.687_886_036_105_895,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            1.221_224_509_226_641,
            6.019_134_481_288_629,
            12.537_083_329_320_87,
            -0.687_886_036_105_895,
            1.0,
            0.0,
            0.0,
            0.0,
        ],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
    ],
    c_coupling: [
        [0.0; MAX_STAGES],
        [-5.6688, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-2.430_093_356_833_875, -0.206_359_915_709_191_5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-0.107_352_905_815_137_5, -9.594_562_251_023_355, -20.470_286_148_096_16, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            7.496_443_313_967_647,
            -10.246_804_314_643_52,
            -33.999_903_528_199_05,
            11.708_908_932_061_6,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            8.083_246_795_921_522,
            -7.981_132_988_064_893,
            -31.521_594_328_743_71,
            16.319_305_431_231_36,
            -6.058_818_238_834_054,
            0.0,
            0.0,
            0.0,
        ],
        [0.0; MAX_STAGES],
        [0.0; MAX_STAGES],
    ],
    c: [0.0, 0.386, 0.21, 0.63, 1.0, 1.0, 0.0, 0.0],
    d: [0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0, 0.0, 0.0],
    m: [
        1.221_224_509_226_641,
        6.019_134_481_288_629,
        12.537_083_329_320_87,
        -0.687_886_036_105_895,
        1.0,
        1.0,
        0.0,
        0.0,
    ],
    m_error: [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
    estimate_order: 4.0,
    dense: None,
};

/// RODAS5 (Di Marzo 1993; Hairer & Wanner's `rodas5` family; the coefficients of
/// OrdinaryDiffEq.jl's `Rodas5`): order 5 with an embedded order-4 estimate, 8 stages (7 new
/// evaluations per step), stiffly accurate: stages 7 and 8 are evaluated at the stage-6 point
/// plus u_6 and plus u_6 + u_7, the embedded solution is the point of stage 8 and y₊ adds u_8
/// to it, so the error estimate is u_8. Published in this form.
#[allow(clippy::excessive_precision)]
pub(super) const RODAS5: Tableau = Tableau {
    stages: 8,
    gamma: 0.19,
    a: [
        [0.0; MAX_STAGES],
        [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.040894194418781, 1.041747909077569, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [2.576417536461461, 1.622083060776640, -0.9089668560264532, 0.0, 0.0, 0.0, 0.0, 0.0],
        [2.760842080225597, 1.446624659844071, -0.3036980084553738, 0.2877498600325443, 0.0, 0.0, 0.0, 0.0],
        [
            -14.09640773051259,
            6.925207756232704,
            -41.47510893210728,
            2.343771018586405,
            24.13215229196062,
            0.0,
            0.0,
            0.0,
        ],
        [
            -14.09640773051259,
            6.925207756232704,
            -41.47510893210728,
            2.343771018586405,
            24.13215229196062,
            1.0,
            0.0,
            0.0,
        ],
        [
            -14.09640773051259,
            6.925207756232704,
            -41.47510893210728,
            2.343771018586405,
            24.13215229196062,
            1.0,
            1.0,
            0.0,
        ],
    ],
    c_coupling: [
        [0.0; MAX_STAGES],
        [-10.31323885133993, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-21.04823117650003, -7.234992135176716, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [32.22751541853323, -4.943732386540191, 19.44922031041879, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-20.69865579590063, -8.816374604402768, 1.260436877740897, -0.7495647613787146, 0.0, 0.0, 0.0, 0.0],
        [
            -46.22004352711257,
            -17.49534862857472,
            -289.6389582892057,
            93.60855400400906,
            318.3822534212147,
            0.0,
            0.0,
            0.0,
        ],
        [
            34.20013733472935,
            -14.15535402717690,
            57.82335640988400,
            25.83362985412365,
            1.408950972071624,
            -6.551835421242162,
            0.0,
            0.0,
        ],
        [
            42.57076742291101,
            -13.80770672017997,
            93.98938432427124,
            18.77919633714503,
            -31.58359187223370,
            -6.685968952921985,
            -5.810979938412932,
            0.0,
        ],
    ],
    c: [0.0, 0.38, 0.3878509998321533, 0.4839718937873840, 0.4570477008819580, 1.0, 1.0, 1.0],
    d: [0.19, -0.1823079225333714636, -0.319231832186874912, 0.3449828624725343, -0.377417564392089818, 0.0, 0.0, 0.0],
    m: [-14.09640773051259, 6.925207756232704, -41.47510893210728, 2.343771018586405, 24.13215229196062, 1.0, 1.0, 1.0],
    m_error: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    estimate_order: 5.0,
    // the order-4 interpolant of OrdinaryDiffEq.jl's `Rodas5` (its h21…h48); the tests check
    // the order conditions of y(t + θh) up to order 4
    dense: Some([
        [
            27.354592673333357,
            -6.925207756232857,
            26.40037733258859,
            0.5635230501052979,
            -4.699151156849391,
            -1.6008677469422725,
            -1.5306074446748028,
            -1.3929872940716344,
        ],
        [
            44.19024239501722,
            1.3677947663381929e-13,
            202.93261852171622,
            -35.5669339789154,
            -181.91095152160645,
            3.4116351403665033,
            2.5793540257308067,
            2.2435122582734066,
        ],
        [
            -44.0988150021747,
            -5.755396159656812e-13,
            -181.26175034586677,
            56.99302194811676,
            183.21182741427398,
            -7.480257918273637,
            -5.792426076169686,
            -5.32503859794143,
        ],
    ]),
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
        order_residuals_at(p, b, order, 1.0)
    }

    /// The same for the weights b(θ) of a dense output at θ: each condition's right-hand side
    /// θ^ρ(t)/γ(t) written, as in the table, with β = α + Γ less its diagonal (θ = 1: the table).
    pub fn order_residuals_at(p: &Published, b: &DVector<f64>, order: usize, theta: f64) -> Vec<f64> {
        let s = b.len();
        let g = p.gamma;
        let alpha = &p.alpha;
        // β_ij = α_ij + γ_ij for j < i (Γ without its diagonal)
        let beta = DMatrix::from_fn(s, s, |i, j| if j < i { alpha[(i, j)] + p.big_gamma[(i, j)] } else { 0.0 });
        let ai = alpha.column_sum();
        let bi = beta.column_sum();
        let one = DVector::from_element(s, 1.0);
        let sq = |v: &DVector<f64>| v.component_mul(v);
        let (t2, t3, t4) = (theta * theta, theta.powi(3), theta.powi(4));
        let mut r = vec![b.dot(&one) - theta];
        if order >= 2 {
            r.push(b.dot(&bi) - (t2 / 2.0 - g * theta));
        }
        if order >= 3 {
            r.push(b.dot(&sq(&ai)) - t3 / 3.0);
            r.push(b.dot(&(&beta * &bi)) - (t3 / 6.0 - g * t2 + g * g * theta));
        }
        if order >= 4 {
            r.push(b.dot(&ai.component_mul(&sq(&ai))) - t4 / 4.0);
            r.push(b.dot(&ai.component_mul(&(alpha * &bi))) - (t4 / 8.0 - g * t3 / 3.0));
            r.push(b.dot(&(&beta * sq(&ai))) - (t4 / 12.0 - g * t3 / 3.0));
            r.push(b.dot(&(&beta * (&beta * &bi))) - (t4 / 24.0 - g * t3 / 2.0 + 1.5 * g * g * t2 - g * g * g * theta));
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
        for t in [ROS34PW2, RODAS4, RODAS5] {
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
        // RODAS5: solution and embedded solution both of order 4 at least (these conditions go
        // to order 4; its fifth order is observed in `rodas5_is_fifth_order_on_linear_and_forced_odes`),
        // and the two differ
        let p = untransform(&RODAS5);
        for (w, what) in [(&p.b, "solution"), (&p.b_hat, "embedded")] {
            for r in order_residuals(&p, w, 4) {
                assert!(r.abs() < 1e-9, "rodas5 {what}: residual {r}");
            }
        }
        assert!((&p.b - &p.b_hat).abs().max() > 1e-3);
        assert_eq!(RODAS5.estimate_order, 5.0);
    }

    /// The weights b(θ) (published form) of a tableau's dense output at θ: y(t + θh) = y +
    /// Σ m_j(θ) u_j with m(θ) = θ m + θ(1 − θ)(h₁ + θ h₂ + θ² h₃), and b(θ) = Γᵀ m(θ).
    fn dense_weights(t: &Tableau, p: &Published, theta: f64) -> DVector<f64> {
        let h = t.dense.expect("a dense output");
        let m = DVector::from_fn(t.stages, |j, _| {
            theta * t.m[j] + theta * (1.0 - theta) * (h[0][j] + theta * (h[1][j] + theta * h[2][j]))
        });
        p.big_gamma.transpose() * m
    }

    #[test]
    fn rodas5_dense_output_is_of_order_four() {
        let p = untransform(&RODAS5);
        for theta in [0.1, 0.3, 0.5, 0.7, 0.9] {
            let b = dense_weights(&RODAS5, &p, theta);
            // the conditions at θ: Σ b_i(θ) Φ_i(t) = θ^ρ(t)/γ(t)
            let residuals = order_residuals_at(&p, &b, 4, theta);
            for (k, r) in residuals.iter().enumerate() {
                assert!(r.abs() < 1e-11, "θ = {theta}, condition {k}: residual {r}");
            }
            // the θ = 1 forms are the method's conditions: at θ = 1 the weights are b
            assert!((dense_weights(&RODAS5, &p, 1.0) - &p.b).abs().max() < 1e-13);
            // and in the stiff limit it amplifies nothing: |R(θ, ∞)| = |1 − b(θ)ᵀB⁻¹1| < 1
            // (at most 0.79 on (0, 1], near θ = 0.89; 0 at θ = 1, where it is L-stable)
            let big_b = &p.alpha + &p.big_gamma;
            let r_inf = 1.0 - b.dot(&big_b.try_inverse().unwrap().column_sum());
            assert!(r_inf.abs() < 0.8, "θ = {theta}: R(θ, ∞) = {r_inf}");
        }
    }

    #[test]
    fn stiffly_accurate_and_l_stable() {
        for t in [ROS34PW2, RODAS4, RODAS5] {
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
