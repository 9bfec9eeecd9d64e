//! Lighthill's helical-Stokeslet model of a rotating rigid helix (SPEC §7.2; thesis §4.1.2,
//! eqs 4.30–4.42; J. Lighthill, "Flagellar hydrodynamics", SIAM Review 18 (1976) 161–230, §3).
//!
//! # What is computed, and from where
//!
//! Geometry (thesis eqs 4.32–4.34, 4.36): Λ = √(λ² + 4π²b²), k_s = 2π/Λ, α = λ/Λ, and the
//! Stokeslet cut-off ε = 5.2a/Λ (Lighthill's δ = a√e/2 = 0.824a measured in phase, k_s·δ).
//!
//! * [`a1`], [`a1_with_cutoff`]: A₁(α) of thesis eq 4.35,
//!
//!   ```text
//!   A₁(α) = ln ε + ∫_ε^∞ θ sinθ dθ / [α²θ² + 2(1 − α²)(1 − cosθ)]^{3/2}
//!   ```
//!
//!   The thesis prints `αθ²` in the denominator. We use `α²θ²`: the bracket is (k_s·r)², r the
//!   distance between two points of the helix a phase θ apart (axial gap αθ/k_s, chord
//!   2b sin(θ/2), and b²k_s² = 1 − α²), which is what a Stokeslet integral contains; with `α²`
//!   eq 4.30 is recovered term by term from Lighthill's slender-body formula, and the zero-thrust
//!   speed it gives agrees with RFT with Lighthill's coefficients within 2 % on the reference
//!   helix, whereas the printed `α` gives a value 3× smaller. The two forms coincide at α = 1.
//! * U₀ (eq 4.30), U (eq 4.38), F_R (eq 4.40), M_R (eq 4.41), M_R0 (eq 4.42): as printed.
//! * Ω: from the torque balance the thesis states (eqs 4.36, 4.37),
//!   8πμR³Ω = 4πμb²(ω − Ω)χL, i.e. Ω = ω/(2R³/(b²χL) + 1). The thesis's printed eq 4.39,
//!   Ω = ω/(2R/(χL) + 1), is this expression with R = b (true of its reference system), so the
//!   thesis's numbers are unaffected; the printed form is wrong whenever R ≠ b.
//!
//! # What is NOT computed
//!
//! * **χ** (eq 4.36, thesis Fig. 4.4 = Lighthill 1976 Fig. 12) is an *input*. The thesis reads
//!   it off Lighthill's chart, and combining its eqs 4.31 and 4.36 gives χ as 1/[bracket of eq
//!   4.31], which needs **A₂(α)**. Neither the thesis nor any source reachable while this module
//!   was written (Lighthill 1976 itself was not available; Purcell 1997 PNAS, Rodenborn et al.
//!   2013 PNAS and Htet & Lauga 2025 were found only as abstracts) defines A₂, so neither A₂
//!   nor a computed χ is offered. The caller supplies χ from Lighthill's Fig. 12;
//!   [`THESIS_REFERENCE_CHI`] is the value the thesis's own results imply for its reference helix.
//! * **Fixed-body thrust F_R0**: Lighthill's zero-thrust model gives none (thesis §4.1.2 after eq 4.42, "the
//!   Lighthill model predicts a propulsive force (F_R0) value of 0"); [`LighthillModel::fixed`]
//!   returns [`CoreError::ModelValidity`]. Use `analytic::rft` for F_R0. The fixed-body torque
//!   (eq 4.42) is [`LighthillModel::fixed_torque`].
//!
//! # Lengths
//! L = nΛ is the filament length (n = `waves`). Eqs 4.36, 4.41 and 4.42 are printed with Λ and
//! the thesis notes they hold for one wave; the model's force per unit length is uniform along
//! the (infinite-helix) filament, so the torque is taken as 4πμb²(ω − Ω)χL, equal to the printed
//! form for n = 1. χ itself is for the helix as charted by Lighthill; for n ≠ 1 the caller is
//! responsible for a χ that applies.

use crate::analytic::rft::Handedness;
use crate::design::{Fluid, Helix};
use crate::error::{check_finite, check_positive, CoreError, Result};
use std::f64::consts::PI;
use std::sync::OnceLock;

/// χ implied by the thesis's Lighthill results for its reference helix (λ = 5 mm, b = 0.5 mm,
/// a = 0.06 mm, one wave): its Ω (RFT 3.8 % higher than Lighthill, i.e. Ω ≈ 1.841 rad/s at
/// ω = π) gives χ = 0.2397 through eq 4.39, and its M_R0 (RFT 13.0 % higher, ≈ 1.407e-11 N·m)
/// gives χ = 0.2414 through eq 4.42. Two significant figures, as read from a chart. This is
/// *not* a general value of χ.
pub const THESIS_REFERENCE_CHI: f64 = 0.24;

/// Stokeslet cut-off ε = 5.2a/Λ (thesis eq 4.34).
pub fn cutoff(helix: &Helix) -> f64 {
    5.2 * helix.filament_radius / helix.centreline_wavelength()
}

// ---------------------------------------------------------------------------------------------
// Quadrature
// ---------------------------------------------------------------------------------------------

const GL_ORDER: usize = 24;

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton iteration on P_n).
fn gauss_legendre() -> &'static [(f64, f64)] {
    static RULE: OnceLock<Vec<(f64, f64)>> = OnceLock::new();
    RULE.get_or_init(|| {
        let n = GL_ORDER;
        let mut rule = Vec::with_capacity(n);
        for i in 0..n {
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            rule.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
        }
        rule
    })
}

fn integrate<F: Fn(f64) -> f64>(f: &F, lo: f64, hi: f64) -> f64 {
    let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    gauss_legendre().iter().map(|&(x, w)| w * f(mid + half * x)).sum::<f64>() * half
}

/// θ sinθ / ρ³ with ρ² = α²θ² + 2(1 − α²)(1 − cosθ), written with 1 − cosθ = 2 sin²(θ/2).
fn a1_integrand(alpha: f64, theta: f64) -> f64 {
    let s = (0.5 * theta).sin();
    let rho2 = alpha * alpha * theta * theta + 4.0 * (1.0 - alpha * alpha) * s * s;
    theta * theta.sin() / (rho2 * rho2.sqrt())
}

/// ∫_0^x (f − 1/θ) dθ, the regular part near the origin (f ~ 1/θ there).
fn a1_regular_head(alpha: f64, x: f64) -> f64 {
    let g = |t: f64| {
        let s = (0.5 * t).sin();
        let rho2_over_t2 = alpha * alpha + 4.0 * (1.0 - alpha * alpha) * s * s / (t * t);
        let sinc = if t.abs() < 1e-8 { 1.0 - t * t / 6.0 } else { t.sin() / t };
        // f·θ = θ² sinθ / ρ³ = sinc / (ρ²/θ²)^{3/2}
        (sinc / (rho2_over_t2 * rho2_over_t2.sqrt()) - 1.0) / t
    };
    let pieces = 4;
    (0..pieces).map(|i| integrate(&g, x * i as f64 / pieces as f64, x * (i + 1) as f64 / pieces as f64)).sum()
}

fn check_alpha(alpha: f64) -> Result<f64> {
    if alpha.is_finite() && alpha > 0.0 && alpha <= 1.0 {
        Ok(alpha)
    } else {
        Err(CoreError::invalid("alpha", alpha, "a finite number in (0, 1] (α = λ/Λ)"))
    }
}

/// Smallest α for which [`a1`] is offered: below it the integrand's peaks near θ = 2πk
/// (width ≈ 2πkα) need a rapidly growing number of panels. α = 0.01 is a pitch angle of 89.4°.
pub const A1_MIN_ALPHA: f64 = 0.01;

/// Lighthill's A₁(α) in the limit ε → 0 (thesis eq 4.35 with `α²θ²`, see the module docs):
///
/// ```text
/// A₁(α) = lim_{ε→0} [ ln ε + ∫_ε^∞ f dθ ],   f = θ sinθ / (α²θ² + 2(1 − α²)(1 − cosθ))^{3/2}
///       = ∫_0^1 (f − 1/θ) dθ + ∫_1^X f dθ + ∫_X^∞ f dθ.
/// ```
///
/// Quadrature: 24-point Gauss–Legendre on four panels of [0, 1] (regularised integrand), on
/// [1, π], and on P panels of every half-period [kπ, (k+1)π] (between zeros of sinθ) up to
/// X = 2πK, with K ≥ 20 chosen so that c/X² ≤ 1e-3, c = 4(1 − α²)/α², and P = max(2, ⌈1/α⌉).
/// The tail beyond X is summed analytically from the large-θ expansion
/// f = α⁻³ sinθ [θ⁻² − (3/2)c sin²(θ/2) θ⁻⁴ + (15/8)c² sin⁴(θ/2) θ⁻⁶ − …], integrated term by
/// term by parts at X = 2πK (sin X = 0, cos X = 1):
///
/// ```text
/// ∫_X^∞ f dθ ≈ α⁻³ [ X⁻² − (6 + 9c/16) X⁻⁴ + (120 + 225c/16 + 25c²/64) X⁻⁶ ]
/// ```
///
/// whose neglected terms are O(α⁻³ X⁻² (c/X²)³) < 1e-12. Against 30-digit `mpmath` values the
/// absolute error is below 1e-11 for α ∈ [0.01, 1] (see `tests/lighthill.rs`).
/// A₁(1) = 1 − γ (Euler's constant), the straight-line limit.
///
/// Errors: α outside (0, 1] → [`CoreError::InvalidParameter`]; 0 < α < [`A1_MIN_ALPHA`] →
/// [`CoreError::ModelValidity`].
pub fn a1(alpha: f64) -> Result<f64> {
    let alpha = check_alpha(alpha)?;
    if alpha < A1_MIN_ALPHA {
        return Err(CoreError::ModelValidity(format!(
            "A₁(α) is computed for α ≥ {A1_MIN_ALPHA} only (got α = {alpha}: a nearly flat coil, pitch angle \
             above 89.4°)"
        )));
    }
    // A₁ is a pure function of α and costs ~2 000 integrand evaluations: a design grid asks for
    // the same few α over and over (every rate at one pitch), so each thread keeps the values it
    // computed, keyed by α's exact bits (the same bits give the same value)
    memo((alpha, 0.0), || a1_quadrature(alpha))
}

/// `compute()` once per thread and (α, x): kept by their exact bits (the same bits give the same
/// value), see [`a1`].
fn memo(key: (f64, f64), compute: impl FnOnce() -> Result<f64>) -> Result<f64> {
    let key = (key.0.to_bits(), key.1.to_bits());
    if let Some(value) = A1_MEMO.with(|m| m.borrow().get(&key).copied()) {
        return Ok(value);
    }
    let value = compute()?;
    A1_MEMO.with(|m| {
        let mut m = m.borrow_mut();
        if m.len() >= A1_MEMO_CAPACITY {
            m.clear();
        }
        m.insert(key, value);
    });
    Ok(value)
}

/// Values of [`a1`] and of its cut-off correction kept per thread before the memo starts afresh.
const A1_MEMO_CAPACITY: usize = 4096;

thread_local! {
    static A1_MEMO: std::cell::RefCell<std::collections::HashMap<(u64, u64), f64>> =
        std::cell::RefCell::new(std::collections::HashMap::new());
}

/// The quadrature behind [`a1`] (α already checked).
fn a1_quadrature(alpha: f64) -> Result<f64> {
    let f = |t: f64| a1_integrand(alpha, t);
    let c = 4.0 * (1.0 - alpha * alpha) / (alpha * alpha);
    let periods = ((31.7 * c.sqrt() / (2.0 * PI)).ceil() as usize).max(20);
    let panels = ((1.0 / alpha).ceil() as usize).max(2);
    let mut total = a1_regular_head(alpha, 1.0) + integrate(&f, 1.0, PI);
    let width = PI / panels as f64;
    for k in 1..2 * periods {
        let lo = k as f64 * PI;
        // Sum each half-period separately first: its terms share a sign.
        let half: f64 = (0..panels).map(|j| integrate(&f, lo + j as f64 * width, lo + (j + 1) as f64 * width)).sum();
        total += half;
    }
    let x = 2.0 * PI * periods as f64;
    let (x2, a3) = (x * x, alpha.powi(3));
    let tail = (1.0 / x2 - (6.0 + 9.0 * c / 16.0) / (x2 * x2)
        + (120.0 + 225.0 * c / 16.0 + 25.0 * c * c / 64.0) / (x2 * x2 * x2))
        / a3;
    total += tail;
    if !total.is_finite() {
        return Err(CoreError::Solver(format!("A₁ quadrature did not converge for alpha = {alpha}")));
    }
    Ok(total)
}

/// A₁ exactly as eq 4.35 writes it, with the lower limit at the cut-off ε rather than 0:
/// A₁(α, ε) = A₁(α) − ∫_0^ε (f − 1/θ) dθ. The difference from [`a1`] is O(ε²) (2e-4 for the
/// reference helix, ε = 0.053). This is the value the model uses.
///
/// Errors: α outside (0, 1], ε outside (0, 1].
pub fn a1_with_cutoff(alpha: f64, epsilon: f64) -> Result<f64> {
    if !(epsilon.is_finite() && epsilon > 0.0 && epsilon <= 1.0) {
        return Err(CoreError::invalid("epsilon", epsilon, "a finite number in (0, 1] (ε = 5.2a/Λ)"));
    }
    let head = memo((alpha, epsilon), || Ok(a1_regular_head(alpha, epsilon)))?;
    Ok(a1(alpha)? - head)
}

// ---------------------------------------------------------------------------------------------
// The model
// ---------------------------------------------------------------------------------------------

/// Inputs of Lighthill's model (2 DOF: body free to translate along and turn about the axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LighthillModel {
    /// Helix geometry.
    pub helix: Helix,
    /// Fluid.
    pub fluid: Fluid,
    /// Radius R of the spherical body [m] (drag 6πμR, rotational drag D_r = 8πμR³, eq 4.37).
    pub body_radius: f64,
    /// Number of waves n (filament length L = nΛ) [-]. The thesis uses n = 1.
    pub waves: f64,
    /// Handedness: sets the sign of U₀, U and F_R (right-handed → positive, as in `rft`).
    pub handedness: Handedness,
    /// Lighthill's χ [-], read from his Fig. 12 (thesis Fig. 4.4). Not computed: see the
    /// module docs. [`THESIS_REFERENCE_CHI`] for the thesis's reference helix.
    pub chi: f64,
}

/// 2 DOF result of the Lighthill model at one ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LighthillFree {
    /// Swimming speed U [m/s] with the body, eq 4.38; positive forward (as in `rft`).
    pub swimming_speed: f64,
    /// Zero-thrust speed of the helix alone U₀ [m/s], eq 4.30, at the relative rate ω − Ω.
    pub zero_thrust_speed: f64,
    /// Counter-rotation rate of the body Ω [rad/s] (torque balance of eqs 4.36–4.37).
    pub body_rotation_rate: f64,
    /// Propulsive force F_R [N], eq 4.40 as printed.
    pub propulsive_force: f64,
    /// Motor torque M_R = 4πμb²(ω − Ω)χL [N·m], eq 4.41 (= 8πμR³Ω).
    pub motor_torque: f64,
    /// η = F_R U/(M_R ω) [-] (SPEC §7.1).
    pub efficiency: f64,
    /// The χ used [-].
    pub chi: f64,
    /// A₁(α, ε) used [-], eq 4.35.
    pub a1: f64,
}

impl LighthillModel {
    /// The thesis's reference system: reference helix, water, R = 0.5 mm, one wave,
    /// right-handed, χ = [`THESIS_REFERENCE_CHI`].
    pub fn thesis_reference() -> Self {
        LighthillModel {
            helix: Helix::REFERENCE,
            fluid: Fluid::WATER,
            body_radius: 0.5e-3,
            waves: 1.0,
            handedness: Handedness::Right,
            chi: THESIS_REFERENCE_CHI,
        }
    }

    /// Filament length L = nΛ [m].
    pub fn filament_length(&self) -> f64 {
        self.waves * self.helix.centreline_wavelength()
    }

    /// Validate every input; fail with [`CoreError::InvalidParameter`] (bad numbers) or
    /// [`CoreError::ModelValidity`] (a filament too thick for eqs 4.38/4.40: ln(αL/2a) ≤ 2
    /// makes their denominators vanish or change sign).
    pub fn validate(&self) -> Result<()> {
        Helix::new(self.helix.wavelength, self.helix.amplitude, self.helix.filament_radius)?;
        Fluid::new(self.fluid.viscosity, self.fluid.density)?;
        check_positive("body_radius", self.body_radius)?;
        check_positive("waves", self.waves)?;
        check_positive("chi", self.chi)?;
        let eps = cutoff(&self.helix);
        if eps >= 1.0 {
            return Err(CoreError::ModelValidity(format!(
                "Lighthill's cut-off ε = 5.2a/Λ = {eps:.3} is not small: the filament (a = {:e} m) is not slender \
                 against its centreline wavelength Λ = {:e} m",
                self.helix.filament_radius,
                self.helix.centreline_wavelength()
            )));
        }
        let axial = self.helix.alpha() * self.filament_length();
        let log_slender = (axial / (2.0 * self.helix.filament_radius)).ln();
        if log_slender <= 2.0 {
            return Err(CoreError::ModelValidity(format!(
                "ln(αL/2a) = {log_slender:.3} ≤ 2: eqs 4.38 and 4.40 need an axial length αL = {axial:e} m well \
                 above 2e²·a = {:e} m; use more waves or a thinner filament",
                2.0 * (2.0f64).exp() * self.helix.filament_radius
            )));
        }
        Ok(())
    }

    /// Body free along and about the axis (2 DOF), motor rate ω [rad/s] relative to the body.
    pub fn free(&self, omega: f64) -> Result<LighthillFree> {
        check_finite("omega", omega)?;
        self.validate()?;
        let h = &self.helix;
        let mu = self.fluid.viscosity;
        let (b, a, r) = (h.amplitude, h.filament_radius, self.body_radius);
        let alpha = h.alpha();
        let lam_c = h.centreline_wavelength();
        let k_s = 2.0 * PI / lam_c;
        let eps = cutoff(h);
        let length = self.filament_length();
        let chi = self.chi;
        let a1 = a1_with_cutoff(alpha, eps)?;

        // Torque balance (eqs 4.36, 4.37): 8πμR³Ω = 4πμb²(ω − Ω)χL.
        let ratio = 2.0 * r.powi(3) / (b * b * chi * length);
        let big_omega = omega / (ratio + 1.0);
        let omega_e = omega - big_omega;
        // Force per unit length from eq 4.36 with L: F_θ/L = 4πμb(ω − Ω)χ.
        let force_per_length = 4.0 * PI * mu * b * omega_e * chi;
        // Eq 4.30.
        let u0 = self.handedness.sign() * force_per_length * alpha * b * k_s / (4.0 * PI * mu) * (-1.0 - eps.ln() + a1);
        // Eqs 4.38 and 4.40.
        let axial = alpha * length;
        let log_a = (axial / (2.0 * a)).ln();
        let log_r = (axial / r).ln();
        let body_factor = 1.0 + 3.0 * r / axial * (log_a - 1.0);
        let u = u0 / body_factor * (1.0 + (log_r - 1.5) / (2.0 * (log_a - 2.0)));
        let f_r = 6.0 * PI * mu * r * u / body_factor * (1.0 + log_r / (2.0 * (log_a - 2.0)));
        // Eq 4.41.
        let m_r = 4.0 * PI * mu * b * b * omega_e * chi * length;
        let efficiency = if omega == 0.0 { 0.0 } else { f_r * u / (m_r * omega) };
        Ok(LighthillFree {
            swimming_speed: u,
            zero_thrust_speed: u0,
            body_rotation_rate: big_omega,
            propulsive_force: f_r,
            motor_torque: m_r,
            efficiency,
            chi,
            a1,
        })
    }

    /// Body held fixed (0 DOF): **refused**. Lighthill's helical-Stokeslet model is a
    /// zero-thrust solution and gives no fixed-body thrust F_R0 (thesis §4.1.2, after eq 4.42); it always
    /// returns [`CoreError::ModelValidity`]. Use `analytic::rft::RftModel::fixed`. The fixed-body
    /// torque of eq 4.42 is [`LighthillModel::fixed_torque`].
    pub fn fixed(&self, omega: f64) -> Result<crate::analytic::rft::Fixed> {
        check_finite("omega", omega)?;
        self.validate()?;
        Err(CoreError::ModelValidity(
            "Lighthill's helical-Stokeslet model gives no fixed-body thrust (F_R0); use rft".to_string(),
        ))
    }

    /// Fixed-body motor torque M_R0 = 4πμb²ωχL [N·m] (eq 4.42; printed with Λ for one wave).
    pub fn fixed_torque(&self, omega: f64) -> Result<f64> {
        check_finite("omega", omega)?;
        self.validate()?;
        let b = self.helix.amplitude;
        Ok(4.0 * PI * self.fluid.viscosity * b * b * omega * self.chi * self.filament_length())
    }
}
