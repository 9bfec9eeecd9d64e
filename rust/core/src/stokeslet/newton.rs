//! Newton's method for fixed points whose residual is costly through one part only: the
//! Stokeslet resistance R(q) of the steady state.
//!
//! The residual F(q) = F(q, R(q)) needs a new resistance at every q, the rest (kinematics,
//! springs, the projection Jᵀ R J) costs next to nothing with R held. So each outer iteration
//! linearizes R alone: at the iterate q_k, with F_k(q) the residual with R held at R(q_k) and B_k
//! = ∂F/∂R · ∂R/∂q at q_k (the exact Jacobian less the held one), it solves the model
//!
//! ```text
//! G_k(q) = F_k(q) + B_k (q − q_k) = 0
//! ```
//!
//! to convergence by Newton's method without a resistance ([`crate::nonlinear::newton_with`]), and
//! takes its root as the next iterate, with a backtracking line search on the true residual. G_k
//! matches F to first order at q_k (the same Jacobian), so the outer iteration converges
//! quadratically like Newton's, while the strong nonlinearity of the joints (stiffening springs,
//! the turning of the links) is resolved inside, where it costs no resistance: a few resistances in
//! all, against one per Newton iteration and line-search trial. The convergence test is that of
//! [`crate::nonlinear::newton_with`] on the true residual, and the Jacobian returned is the exact one
//! at the solution. When the model's root does not lower the true residual, the iteration hands over
//! to [`crate::nonlinear::newton_with`] with the exact Jacobian from where it is.

use crate::error::{CoreError, Result};
use crate::nonlinear::{newton_with, NewtonOptions, NewtonResult};
use nalgebra::{DMatrix, DVector};

/// The residual of a Stokeslet fixed point and its parts ([`newton_resistance_linearized`]).
pub trait LinearizedResidual {
    /// The true residual F(q) (R computed at q, and then held by the next calls).
    fn residual(&self, q: &[f64]) -> Result<Vec<f64>>;
    /// The exact Jacobian ∂F/∂q and the one with R held, at q (R(q) computed unless held already).
    fn jacobians(&self, q: &[f64]) -> Result<(DMatrix<f64>, DMatrix<f64>)>;
    /// The residual with R held at the last one computed.
    fn held_residual(&self, q: &[f64]) -> Result<Vec<f64>>;
    /// The Jacobian of [`LinearizedResidual::held_residual`] at q.
    fn held_jacobian(&self, q: &[f64]) -> Result<DMatrix<f64>>;
}

fn max_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

fn merit(v: &[f64]) -> f64 {
    0.5 * v.iter().map(|x| x * x).sum::<f64>()
}

/// Most halvings of the line search on the true residual.
const LINE_SEARCH_HALVINGS: usize = 12;

/// The fixed point of `problem` from `x0` by the outer iteration of the module docs, with the
/// tolerances and iteration limit of `options` (the outer iterations count as iterations, the true
/// residuals and exact Jacobians as evaluations).
pub fn newton_resistance_linearized<P: LinearizedResidual>(
    problem: &P,
    x0: &[f64],
    options: &NewtonOptions,
) -> Result<NewtonResult> {
    let mut x = x0.to_vec();
    let mut fx = problem.residual(&x)?;
    if x.is_empty() {
        let residual = max_norm(&fx);
        return Ok(NewtonResult {
            x,
            residual,
            iterations: 0,
            converged: true,
            jacobian: DMatrix::zeros(fx.len(), 0),
            evaluations: 1,
            history: vec![residual],
        });
    }
    if !fx.iter().all(|v| v.is_finite()) {
        return Err(CoreError::Solver("the residual at the initial guess is not finite".into()));
    }
    let mut evaluations = 1;
    let mut history = vec![max_norm(&fx)];
    let mut converged = history[0] < options.residual_tolerance;
    let mut iterations = 0;
    let inner = NewtonOptions { residual_tolerance: 0.1 * options.residual_tolerance, stall_iterations: 0, ..*options };
    let mut handed_over = false;
    while !converged && iterations < options.max_iterations {
        crate::cancel::check()?;
        iterations += 1;
        let (exact, held) = problem.jacobians(&x)?;
        evaluations += 1;
        let b = &exact - &held;
        let xk = DVector::from_column_slice(&x);
        let model = |q: &[f64]| -> Result<Vec<f64>> {
            let mut g = problem.held_residual(q)?;
            let shift = &b * (DVector::from_column_slice(q) - &xk);
            g.iter_mut().zip(shift.iter()).for_each(|(a, s)| *a += s);
            Ok(g)
        };
        let model_jacobian = |q: &[f64]| -> Result<Option<DMatrix<f64>>> { Ok(Some(problem.held_jacobian(q)? + &b)) };
        let target = match newton_with(model, model_jacobian, &x, &inner) {
            Ok(r) if r.converged => r.x,
            _ => {
                // the model has no root near: a Newton step with the exact Jacobian
                let step = exact.clone().lu().solve(&-DVector::from_column_slice(&fx));
                match step {
                    Some(s) => x.iter().zip(s.iter()).map(|(a, d)| a + d).collect(),
                    None => {
                        handed_over = true;
                        break;
                    }
                }
            }
        };
        let m0 = merit(&fx);
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..LINE_SEARCH_HALVINGS {
            let trial: Vec<f64> = x.iter().zip(&target).map(|(a, t)| a + alpha * (t - a)).collect();
            evaluations += 1;
            if let Ok(ft) = problem.residual(&trial) {
                if ft.iter().all(|v| v.is_finite())
                    && (merit(&ft) <= (1.0 - 1e-4 * alpha) * m0
                        || merit(&ft) < 0.25 * options.residual_tolerance.powi(2))
                {
                    accepted = Some((trial, ft));
                    break;
                }
            }
            alpha *= 0.5;
        }
        let Some((trial, ft)) = accepted else {
            handed_over = true;
            break;
        };
        let step_norm = x.iter().zip(&trial).fold(0.0_f64, |m, (a, t)| m.max((a - t).abs()));
        let previous = history[history.len() - 1];
        let r = max_norm(&ft);
        x = trial;
        fx = ft;
        history.push(r);
        let floor = f64::EPSILON * row_norm(&exact) * max_norm(&x).max(1.0);
        converged = r < options.residual_tolerance
            || (step_norm < options.step_tolerance && r < 1e3 * options.residual_tolerance)
            || (r > 0.5 * previous && r < floor);
        if !converged && stalled(&history, options) {
            break;
        }
    }
    if handed_over {
        // the true residual at x is the last one computed: R(x) is held for the exact Jacobian
        problem.residual(&x)?;
        let remaining = NewtonOptions { max_iterations: options.max_iterations.saturating_sub(iterations), ..*options };
        let mut r = newton_with(
            |q: &[f64]| problem.residual(q),
            |q: &[f64]| problem.jacobians(q).map(|(j, _)| Some(j)),
            &x,
            &remaining,
        )?;
        r.iterations += iterations;
        r.evaluations += evaluations + 1;
        history.extend(r.history.iter().skip(1));
        r.history = history;
        return Ok(r);
    }
    let (jacobian, _) = problem.jacobians(&x)?;
    evaluations += 1;
    Ok(NewtonResult { residual: max_norm(&fx), x, iterations, converged, jacobian, evaluations, history })
}

fn row_norm(m: &DMatrix<f64>) -> f64 {
    (0..m.nrows()).map(|i| m.row(i).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0_f64, f64::max)
}

/// [`NewtonOptions::stall_iterations`]: the residual has not halved over that many iterations
/// (never within 1e3 × the tolerance).
fn stalled(history: &[f64], options: &NewtonOptions) -> bool {
    let window = options.stall_iterations;
    let last = history[history.len() - 1];
    window > 0
        && history.len() > window
        && last >= 1e3 * options.residual_tolerance
        && last > 0.5 * history[history.len() - 1 - window]
}
