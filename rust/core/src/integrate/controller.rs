//! Step-size control and the Jacobian-reuse policy of the integrator.

use super::tableau::MAX_STAGES;
use super::Options;

/// The weighted RMS norm of the error estimate: √(Σ (w_i e_i / sc_i)² / n) with
/// sc_i = atol + rtol·max(|y_i|, |y₊_i|, |y_r|, |y₊_r|), r the reference of component i when it
/// has one ([`super::OdeSystem::error_references`]), and the system's error weights w_i
/// ([`super::OdeSystem::error_weights`]; all 1 when `weights` is empty). A step is acceptable
/// when it is ≤ 1.
pub(super) fn error_norm(
    options: &Options,
    y: &[f64],
    y_new: &[f64],
    error: &[f64],
    weights: &[f64],
    references: &[Option<usize>],
) -> f64 {
    let mut sum = 0.0;
    for (i, ((yi, yn), e)) in y.iter().zip(y_new).zip(error).enumerate() {
        let mut size = yi.abs().max(yn.abs());
        if let Some(&Some(r)) = references.get(i) {
            size = size.max(y[r].abs()).max(y_new[r].abs());
        }
        let sc = options.atol + options.rtol * size;
        let w = weights.get(i).copied().unwrap_or(1.0);
        sum += (w * e / sc).powi(2);
    }
    (sum / y.len().max(1) as f64).sqrt()
}

/// The step size: first guess, shrinking after a rejection, PI control (Gustafsson 1991) after
/// an acceptance, all with the exponent 1/q of the estimate's order q.
pub(super) struct StepSize {
    q: f64,
    fixed: Option<f64>,
    max_step: f64,
    /// The previous accepted error (≥ 1e-4).
    err_previous: f64,
}

impl StepSize {
    pub fn new(options: &Options, estimate_order: f64) -> Self {
        StepSize { q: estimate_order, fixed: options.fixed_step, max_step: options.max_step, err_previous: 1.0 }
    }

    /// The first step: `fixed_step`, else `initial_step`, else 0.01·‖y‖/‖f‖ in the scaled norm
    /// (Hairer, Nørsett & Wanner I, §II.4), 1e-6 of the span when either is tiny, at most a
    /// tenth of the span and `max_step`.
    pub fn initial(&self, options: &Options, y: &[f64], f0: &[f64], span: f64) -> f64 {
        let n = y.len();
        let scale = |i: usize| options.atol + options.rtol * y[i].abs();
        let h = match (options.fixed_step, options.initial_step) {
            (Some(hf), _) => hf,
            (None, Some(h0)) => h0,
            (None, None) => {
                let d0 = (0..n).map(|i| (y[i] / scale(i)).powi(2)).sum::<f64>().sqrt() / (n as f64).sqrt();
                let d1 = (0..n).map(|i| (f0[i] / scale(i)).powi(2)).sum::<f64>().sqrt() / (n as f64).sqrt();
                let h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 * span.abs().max(1e-300) } else { 0.01 * d0 / d1 };
                h0.min(0.1 * span)
            }
        };
        h.min(self.max_step)
    }

    /// Whether a step with the finite error norm `err` is accepted (always with a fixed step).
    pub fn accepts(&self, err: f64) -> bool {
        self.fixed.is_some() || err <= 1.0
    }

    /// Whether the run stops at a non-finite step instead of retrying (a fixed step cannot
    /// shrink).
    pub fn is_fixed(&self) -> bool {
        self.fixed.is_some()
    }

    /// The step after a rejection with error norm `err` > 1: h·0.8·err^(−1/q), within
    /// [0.1 h, 0.5 h].
    pub fn rejected(&self, h: f64, err: f64) -> f64 {
        h * (0.8 * err.powf(-1.0 / self.q)).clamp(0.1, 0.5)
    }

    /// The step after a non-finite or singular one.
    pub fn non_finite(&self, h: f64) -> f64 {
        0.1 * h
    }

    /// The next step after an accepted one with error norm `err`: PI control,
    /// h·0.9·err^(−0.7/q)·err_prev^(0.4/q) within [0.2 h, 5 h] (5 h for err = 0), which smooths
    /// the step sequence and avoids the reject–shrink–grow cycles of pure I control.
    pub fn accepted(&mut self, h: f64, err: f64) -> f64 {
        if let Some(hf) = self.fixed {
            return hf;
        }
        let q = self.q;
        let factor = if err == 0.0 {
            5.0
        } else {
            (0.9 * err.powf(-0.7 / q) * self.err_previous.max(1e-4).powf(0.4 / q)).clamp(0.2, 5.0)
        };
        self.err_previous = err.max(1e-4);
        (h * factor).min(self.max_step)
    }
}

/// When the Jacobian (and with it W) is recomputed: after `reuse` accepted steps, and at once
/// when a step made with a reused one fails (rejected or non-finite).
pub(super) struct JacobianAge {
    reuse: usize,
    /// Accepted steps since the last evaluation (`usize::MAX`: none yet, or invalidated).
    age: usize,
    /// Evaluated for the current step attempt.
    fresh: bool,
}

impl JacobianAge {
    pub fn new(reuse: usize) -> Self {
        JacobianAge { reuse: reuse.max(1), age: usize::MAX, fresh: false }
    }
    /// Whether the next attempt needs a new Jacobian.
    pub fn due(&self) -> bool {
        self.age >= self.reuse
    }
    /// A new Jacobian was evaluated.
    pub fn evaluated(&mut self) {
        self.age = 0;
        self.fresh = true;
    }
    /// The attempt failed: a reused Jacobian is suspect and renewed; a fresh one is kept.
    pub fn failed(&mut self) {
        if !self.fresh {
            self.age = usize::MAX;
        }
    }
    /// The attempt was accepted.
    pub fn accepted(&mut self) {
        self.age = self.age.saturating_add(1);
        self.fresh = false;
    }
}

/// Cubic Hermite interpolation on a step from (y0, f0) to (y1, f1) of length `step`, at the
/// fraction `s` ∈ [0, 1] of it (error O(h⁴)), into `out`.
pub(super) fn hermite(s: f64, step: f64, y0: &[f64], f0: &[f64], y1: &[f64], f1: &[f64], out: &mut [f64]) {
    let (s2, s3) = (s * s, s * s * s);
    let (h00, h10, h01, h11) = (2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2);
    for i in 0..out.len() {
        out[i] = h00 * y0[i] + h10 * step * f0[i] + h01 * y1[i] + h11 * step * f1[i];
    }
}

/// K_r = Σ_j h_rj u_j (r = 1, 2, 3) of a formula's own dense output from the step's stage
/// increments `u` ([`super::tableau::Tableau::dense`]).
pub(super) fn dense_terms(rows: &[[f64; MAX_STAGES]; 3], stages: usize, u: &[Vec<f64>], k: &mut [Vec<f64>]) {
    for (kr, hr) in k.iter_mut().zip(rows) {
        kr.iter_mut().for_each(|x| *x = 0.0);
        for (uj, &h) in u[..stages].iter().zip(hr) {
            if h != 0.0 {
                for (x, v) in kr.iter_mut().zip(uj) {
                    *x += h * v;
                }
            }
        }
    }
}

/// y(t + sh) = (1 − s) y₀ + s (y₁ + (1 − s)(K₁ + s (K₂ + s K₃))) into `out`.
pub(super) fn stage_interpolant(s: f64, y0: &[f64], y1: &[f64], k: &[Vec<f64>], out: &mut [f64]) {
    let r = 1.0 - s;
    for i in 0..out.len() {
        out[i] = r * y0[i] + s * (y1[i] + r * (k[0][i] + s * (k[1][i] + s * k[2][i])));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_reproduces_cubics() {
        // y = 1 + 2t − t² + 0.5t³ on [0.3, 1.1]: exact for a cubic
        let y = |t: f64| 1.0 + 2.0 * t - t * t + 0.5 * t * t * t;
        let dy = |t: f64| 2.0 - 2.0 * t + 1.5 * t * t;
        let (t0, t1) = (0.3, 1.1);
        let mut out = [0.0];
        for s in [0.0, 0.25, 0.5, 0.9, 1.0] {
            hermite(s, t1 - t0, &[y(t0)], &[dy(t0)], &[y(t1)], &[dy(t1)], &mut out);
            assert!((out[0] - y(t0 + s * (t1 - t0))).abs() < 1e-14, "s = {s}: {}", out[0]);
        }
    }

    #[test]
    fn error_weights_scale_the_components() {
        let options = Options { rtol: 1e-3, atol: 1e-6, ..Options::default() };
        let (y, y_new, e) = ([1.0, 0.0], [1.0, 0.0], [2e-3, 3e-6]);
        // sc = (1e-3 + 1e-6, 1e-6)
        let plain = error_norm(&options, &y, &y_new, &e, &[], &[]);
        let expected = ((2e-3f64 / 1.001e-3).powi(2) + 9.0) / 2.0;
        assert!((plain - expected.sqrt()).abs() < 1e-12);
        assert_eq!(plain, error_norm(&options, &y, &y_new, &e, &[1.0, 1.0], &[]));
        let weighted = error_norm(&options, &y, &y_new, &e, &[1.0, 0.1], &[]);
        let expected = ((2e-3f64 / 1.001e-3).powi(2) + 0.09) / 2.0;
        assert!((weighted - expected.sqrt()).abs() < 1e-12);
        // the second component's scale referred to the first: sc = (1.001e-3, 1.001e-3)
        let referred = error_norm(&options, &y, &y_new, &e, &[1.0, 0.1], &[None, Some(0)]);
        let expected = ((2e-3f64 / 1.001e-3).powi(2) + (3e-7f64 / 1.001e-3).powi(2)) / 2.0;
        assert!((referred - expected.sqrt()).abs() < 1e-12);
        // a reference with a larger new value counts too
        let grown = error_norm(&options, &y, &[2.0, 0.0], &e, &[], &[None, Some(0)]);
        let expected = ((2e-3f64 / 2.001e-3).powi(2) + (3e-6f64 / 2.001e-3).powi(2)) / 2.0;
        assert!((grown - expected.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn controller_limits() {
        let options = Options::default();
        let mut c = StepSize::new(&options, 3.0);
        assert!(c.accepts(1.0) && !c.accepts(1.0 + 1e-12));
        assert_eq!(c.rejected(1.0, 1e6), 0.1);
        assert_eq!(c.rejected(1.0, 1.0 + 1e-9), 0.5);
        assert_eq!(c.accepted(1.0, 0.0), 5.0);
        assert_eq!(c.accepted(1.0, 1e9), 0.2);
        let fixed = StepSize::new(&Options { fixed_step: Some(0.01), ..options }, 3.0);
        assert!(fixed.accepts(1e9));
    }

    #[test]
    fn jacobian_reuse_policy() {
        let mut age = JacobianAge::new(3);
        assert!(age.due());
        age.evaluated();
        age.failed(); // a fresh one is kept after a failure
        assert!(!age.due());
        for _ in 0..3 {
            age.accepted();
        }
        assert!(age.due());
        age.evaluated();
        age.accepted();
        assert!(!age.due());
        age.failed(); // a reused one is renewed at once
        assert!(age.due());
    }
}
