//! The stiff integrator: linearly implicit Rosenbrock formulas with error control and dense
//! output.
//!
//! Two formulas ([`Method`]), each a one-step method that solves linear systems with
//! W = I − hγJ instead of Newton iterations, both given as data (module `tableau`) in the
//! transformed form (I/(hγ) − J) u_i = f(t + c_i h, y + Σ a_ij u_j) + Σ (C_ij/h) u_j + h d_i T,
//! y₊ = y + Σ m_i u_i, error Σ (m_i − m̂_i) u_i, and run by one stage loop (module `step`):
//! - ROS34PW2 (Rang & Angermann, BIT 45 (2005)): order 3(2), 4 stages, stiffly accurate,
//!   L-stable, and a W-method — it keeps its order for any matrix J, so the Jacobian may be
//!   approximate and reused over steps. The models' choice with walls, gravity, Stokeslets and
//!   rigid tails (`solver.method = "ros34pw2"`, or `"auto"` there).
//! - RODAS (Hairer & Wanner, Solving ODEs II §VI.4): order 4(3), 6 stages, stiffly accurate,
//!   L-stable; not a W-method, so it needs J close to the true one — the exact joint Jacobian of
//!   the balance ([`OdeSystem::jacobian`], [`crate::dynamics::Assembly::joint_jacobian`]) for
//!   flexible tails in free space, where `"auto"` picks it (`"rodas"`).
//!
//! Jacobian: [`OdeSystem::jacobian`] supplies the columns the system can compute exactly, the
//! other [`OdeSystem::jacobian_columns`] are taken by forward differences, and the rest of J is
//! zero (allowed by the W-methods; RODAS asks for every column f depends on). The factorization
//! is reused for `jacobian_reuse` accepted steps while the step size is unchanged. Step sizes
//! follow a PI controller (Gustafsson 1991) on the embedded error estimate with `rtol`/`atol`
//! (module `controller`). With `dense_output` the steps run freely and the outputs are interpolated
//! (cubic Hermite on a step's end values and rates); without it steps are shortened to land on
//! every output time. Step-size underflow, non-finite values, the step limit, a stop of the
//! system (wall or body contact) and an interruption ([`crate::cancel`]) end the run with a
//! [`Status`] rather than a silent NaN.

mod controller;
mod step;
mod tableau;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Outcome of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Reached the end time.
    #[default]
    Ok,
    /// Ran to the end without reaching a steady state (set by the caller, never by the integrator).
    NotSteady,
    /// The step size fell below the resolution of the time variable.
    StepUnderflow,
    /// The right-hand side or the solution became non-finite.
    NonFinite,
    /// `max_steps` reached.
    MaxSteps,
    /// A link came closer to a wall than the far-field correction allows.
    WallContact,
    /// A link entered the body.
    BodyContact,
    /// Interrupted through [`crate::cancel`] (Ctrl-C, a cancelled batch).
    Cancelled,
    /// A torque or motor drive came to a stop: the load (the tail's weight, a wall) holds it
    /// (set by the caller, never by the integrator).
    Stalled,
}

impl Status {
    /// snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NotSteady => "not_steady",
            Status::StepUnderflow => "step_underflow",
            Status::NonFinite => "non_finite",
            Status::MaxSteps => "max_steps",
            Status::WallContact => "wall_contact",
            Status::BodyContact => "body_contact",
            Status::Cancelled => "cancelled",
            Status::Stalled => "stalled",
        }
    }
}

/// Why a right-hand-side evaluation cannot continue.
#[derive(Debug, Clone, PartialEq)]
pub struct Stop {
    /// The status to report.
    pub status: Status,
    /// Human-readable reason.
    pub message: String,
}

impl From<Stop> for crate::error::CoreError {
    /// A run that cannot continue, as an error for callers that need one value (the start
    /// configuration, a steady-state evaluation): contact with a wall or the body is outside the
    /// model's validity, an interruption stays one, anything else is a solver failure.
    fn from(stop: Stop) -> Self {
        use crate::error::CoreError;
        match stop.status {
            Status::WallContact | Status::BodyContact => CoreError::ModelValidity(stop.message),
            Status::Cancelled => CoreError::Interrupted,
            _ => CoreError::Solver(stop.message),
        }
    }
}

/// A system q̇ = f(q, t).
pub trait OdeSystem {
    /// Length of the state vector.
    fn dimension(&self) -> usize;
    /// Evaluate f(t, y) into `dydt`.
    fn rates(&self, time: f64, state: &[f64], dydt: &mut [f64]) -> Result<(), Stop>;
    /// [`OdeSystem::rates`] at a point where the integrator takes its next Jacobian (the start,
    /// and the new point of an accepted step): a system may keep what the evaluation computed
    /// for that Jacobian ([`OdeSystem::jacobian`] at exactly this time and state). Default: the
    /// rates.
    fn rates_before_jacobian(&self, time: f64, state: &[f64], dydt: &mut [f64]) -> Result<(), Stop> {
        self.rates(time, state, dydt)
    }
    /// State components whose Jacobian columns are computed by finite differences; the other
    /// columns are taken as zero (allowed by the W-method). Default: all.
    fn jacobian_columns(&self) -> Vec<usize> {
        (0..self.dimension()).collect()
    }
    /// Some columns of ∂f/∂y computed by the system, written into `jacobian` (zeroed by the
    /// caller); returns which. The other [`OdeSystem::jacobian_columns`] are taken by finite
    /// differences. `None`: all by finite differences.
    fn jacobian(&self, _time: f64, _state: &[f64], _jacobian: &mut DMatrix<f64>) -> Option<Result<Vec<usize>, Stop>> {
        None
    }
    /// Whether f does not depend explicitly on time at `time` (then T = ∂f/∂t is not computed).
    fn is_autonomous_at(&self, _time: f64) -> bool {
        false
    }
    /// Weights of the components in the error norm (empty: all 1): a component whose error
    /// matters less than its tolerance says (e.g. a fast-relaxing velocity, through the
    /// displacement its error causes) has a weight below 1. The finite-difference increment of
    /// a component grows as 1/weight with it.
    fn error_weights(&self) -> Vec<f64> {
        Vec::new()
    }
    /// For each component, another whose magnitude also sets its error scale (empty: none):
    /// sc_i = atol + rtol·max(|y_i|, |y₊_i|, |y_r|, |y₊_r|) with r the reference of i. A rate whose
    /// error is weighted as the displacement it causes ([`OdeSystem::error_weights`]) is measured
    /// against the tolerance of the coordinate it displaces, which stays finite when the rate
    /// itself tends to zero.
    fn error_references(&self) -> Vec<Option<usize>> {
        Vec::new()
    }
    /// Pairs (q, v, c) of components with f_q = c·y_v exactly, f_q depending on nothing else (the
    /// coordinates and velocities of a second-order system): the integrator eliminates q from the
    /// linear systems of its steps before factoring them (empty: none).
    fn coordinate_pairs(&self) -> Vec<(usize, usize, f64)> {
        Vec::new()
    }
    /// Project a state back onto its manifold after a step (e.g. renormalize a quaternion).
    fn project(&self, _state: &mut [f64]) {}
    /// Called after each accepted step (and its outputs) at the new state: a system that keeps
    /// data frozen during a step (e.g. a cached resistance) may update them here. Returns true
    /// when f changed; the integrator then re-evaluates f at the state.
    fn step_accepted(&self, _time: f64, _state: &[f64]) -> bool {
        false
    }
}

/// Integrator settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Maximum number of steps (accepted + rejected).
    pub max_steps: usize,
    /// Largest step [time units].
    pub max_step: f64,
    /// First step; estimated when `None`.
    pub initial_step: Option<f64>,
    /// Fixed step size (no error control) for convergence tests.
    pub fixed_step: Option<f64>,
    /// Reuse the Jacobian for this many accepted steps (1 = recompute every step).
    pub jacobian_reuse: usize,
    /// The Rosenbrock formula.
    pub method: Method,
    /// Step freely and interpolate the outputs (cubic Hermite on the step's end values and
    /// rates, error O(h⁴)) instead of shortening steps to land on every output time.
    pub dense_output: bool,
}

/// Rosenbrock formulas available.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Rang & Angermann's ROS34PW2 (BIT 45 (2005) 761–787): order 3 with an embedded order-2
    /// estimate, 4 stages, stiffly accurate, L-stable, a W-method (order 3 for any J).
    #[default]
    Ros34pw2,
    /// Hairer & Wanner's RODAS (Solving ODEs II, §VI.4, code `rodas.f`): order 4 with an
    /// embedded order-3 estimate, 6 stages (5 new evaluations per step plus f at the new point),
    /// stiffly accurate, L-stable. Not a W-method: its order needs a Jacobian close to the true
    /// one, so the error estimate asks for a fresh one sooner when it is reused.
    Rodas4,
    /// RODAS5 (Di Marzo 1993, the coefficients of OrdinaryDiffEq.jl's `Rodas5`): order 5 with
    /// an embedded order-4 estimate, 8 stages (7 new evaluations per step plus f at the new
    /// point), stiffly accurate, L-stable; not a W-method.
    Rodas5,
}

impl Method {
    /// The coefficients of the formula.
    fn tableau(self) -> &'static tableau::Tableau {
        match self {
            Method::Ros34pw2 => &tableau::ROS34PW2,
            Method::Rodas4 => &tableau::RODAS4,
            Method::Rodas5 => &tableau::RODAS5,
        }
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            rtol: 1e-6,
            atol: 1e-9,
            max_steps: 100_000,
            max_step: f64::INFINITY,
            initial_step: None,
            fixed_step: None,
            jacobian_reuse: 1,
            method: Method::default(),
            dense_output: false,
        }
    }
}

/// Counters of the integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SolverStats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations (including those of finite differences).
    pub rhs_evals: usize,
    /// Jacobian evaluations.
    pub jacobian_evals: usize,
    /// Computations of the nonlocal (Stokeslet) resistance, cached between evaluations
    /// (0 for local hydrodynamics; counts the one made while assembling the model).
    #[serde(default)]
    pub resistance_evals: usize,
}

/// Result of [`integrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Final status.
    pub status: Status,
    /// Reason when not `Ok`.
    pub message: String,
    /// Counters.
    pub stats: SolverStats,
    /// Time reached.
    pub time: f64,
    /// State at `time`.
    pub state: Vec<f64>,
}

/// The state of the linear algebra and the work buffers of the steps of one run.
struct Stepper<'a, S: OdeSystem> {
    system: &'a S,
    options: &'a Options,
    tab: &'static tableau::Tableau,
    /// The Jacobian's nonzero columns, and membership of each component.
    columns: Vec<usize>,
    in_block: Vec<bool>,
    /// The rows outside the block that the Jacobian couples to it.
    coupled: Vec<usize>,
    /// The coordinates eliminated from W's block before it is factored, and their coupling into
    /// the kept rows at the current Jacobian.
    elim: step::Elimination,
    coupling: DMatrix<f64>,
    /// The error weights of the system (empty: all 1) and the references of its error scales.
    weights: Vec<f64>,
    references: Vec<Option<usize>>,
    jac: DMatrix<f64>,
    jac_age: controller::JacobianAge,
    /// The factors of W's block and the step they were made for.
    lu: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    lu_h: f64,
    bc: DVector<f64>,
    stages: step::Stages,
    dfdt: Vec<f64>,
    scratch: Vec<f64>,
    f_scratch: Vec<f64>,
}

impl<'a, S: OdeSystem> Stepper<'a, S> {
    fn new(system: &'a S, options: &'a Options, tab: &'static tableau::Tableau) -> Self {
        let n = system.dimension();
        let columns = system.jacobian_columns();
        let mut in_block = vec![false; n];
        for &j in &columns {
            in_block[j] = true;
        }
        let elim = step::Elimination::new(n, &columns, &system.coordinate_pairs());
        let order = if elim.pairs.is_empty() { columns.len() } else { elim.kept.len() };
        Stepper {
            system,
            options,
            tab,
            bc: DVector::zeros(order),
            columns,
            in_block,
            coupled: Vec::new(),
            coupling: DMatrix::zeros(elim.kept.len(), elim.pairs.len()),
            elim,
            weights: system.error_weights(),
            references: system.error_references(),
            jac: DMatrix::zeros(n, n),
            jac_age: controller::JacobianAge::new(options.jacobian_reuse),
            lu: None,
            lu_h: f64::NAN,
            stages: step::Stages::new(n),
            dfdt: vec![0.0; n],
            scratch: vec![0.0; n],
            f_scratch: vec![0.0; n],
        }
    }

    /// One attempt from (t, y), f0 = f(t, y), with step h: the Jacobian when due, T, the factors
    /// of W, the stages into `self.stages` (y₊ projected), and f(t + h, y₊) into `f_new` for a step
    /// the controller accepts (zeros otherwise). Returns the error norm, `None` when W is singular.
    #[allow(clippy::too_many_arguments)]
    fn attempt(
        &mut self,
        control: &controller::StepSize,
        t: f64,
        h: f64,
        y: &[f64],
        f0: &[f64],
        f_new: &mut [f64],
        stats: &mut SolverStats,
    ) -> Result<Option<f64>, Stop> {
        let (system, tab) = (self.system, self.tab);
        if self.jac_age.due() {
            let (scratch, f_scratch) = (&mut self.scratch, &mut self.f_scratch);
            let evals = &mut stats.rhs_evals;
            let (columns, weights) = (&self.columns, &self.weights);
            step::jacobian(system, self.options, t, y, f0, columns, weights, &mut self.jac, scratch, f_scratch, evals)?;
            stats.jacobian_evals += 1;
            self.coupled = step::coupled_rows(&self.jac, &self.columns, &self.in_block);
            self.coupling = self.elim.coupling(&self.jac);
            self.jac_age.evaluated();
            self.lu = None;
        }
        if system.is_autonomous_at(t) {
            self.dfdt.iter_mut().for_each(|x| *x = 0.0);
        } else {
            let dt = f64::EPSILON.sqrt() * t.abs().max(h).max(1e-12);
            system.rates(t + dt, y, &mut self.f_scratch)?;
            stats.rhs_evals += 1;
            for ((d, f1), f0) in self.dfdt.iter_mut().zip(&self.f_scratch).zip(f0) {
                *d = (f1 - f0) / dt;
            }
        }
        if (self.lu.is_none() || self.lu_h != h) && !self.columns.is_empty() {
            self.lu = Some(step::factor(&self.jac, &self.columns, h * tab.gamma, &self.elim));
            self.lu_h = h;
        }
        let block = step::BlockSolve {
            lu: self.lu.as_ref(),
            columns: &self.columns,
            coupled: &self.coupled,
            jac: &self.jac,
            hg: h * tab.gamma,
            elim: &self.elim,
            coupling: &self.coupling,
        };
        let bc = &mut self.bc;
        let solve = |rhs: &[f64], out: &mut [f64]| block.solve(rhs, out, bc);
        let st = &mut self.stages;
        if !step::rosenbrock_step(tab, system, t, h, y, f0, &self.dfdt, solve, st, &mut stats.rhs_evals)? {
            return Ok(None);
        }
        let err = controller::error_norm(self.options, y, &st.y_new, &st.error, &self.weights, &self.references);
        system.project(&mut st.y_new);
        if control.accepts(err) {
            system.rates_before_jacobian(t + h, &st.y_new, f_new)?;
            stats.rhs_evals += 1;
        } else {
            f_new.iter_mut().for_each(|x| *x = 0.0);
        }
        Ok(Some(err))
    }
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Integrate from `t0`, `y0` through `output_times` (increasing, ≥ t0), calling `observer` at
/// each output time with the state there: interpolated when `options.dense_output` is set, else
/// reached by shortening steps to land on each output time.
pub fn integrate<S: OdeSystem, F: FnMut(f64, &[f64])>(
    system: &S,
    t0: f64,
    y0: &[f64],
    output_times: &[f64],
    options: &Options,
    mut observer: F,
) -> Outcome {
    let n = system.dimension();
    let tab = options.method.tableau();
    let mut stats = SolverStats::default();
    let mut t = t0;
    let mut y = y0.to_vec();
    let t_end = output_times.last().copied().unwrap_or(t0);
    let finish = |status: Status, message: String, stats: SolverStats, t: f64, y: Vec<f64>| Outcome {
        status,
        message,
        stats,
        time: t,
        state: y,
    };
    let mut out_index = 0;
    while out_index < output_times.len() && output_times[out_index] <= t0 {
        observer(t0, &y);
        out_index += 1;
    }
    if out_index >= output_times.len() {
        return finish(Status::Ok, String::new(), stats, t, y);
    }
    // f at the current point, and at the new point of a step
    let (mut f0, mut f_new) = (vec![0.0; n], vec![0.0; n]);
    if let Err(stop) = system.rates_before_jacobian(t, &y, &mut f0) {
        return finish(stop.status, stop.message, stats, t, y);
    }
    stats.rhs_evals += 1;
    if !all_finite(&f0) {
        return finish(Status::NonFinite, format!("non-finite rates at t = {t}"), stats, t, y);
    }
    let mut control = controller::StepSize::new(options, tab.estimate_order);
    let mut h = control.initial(options, &y, &f0, t_end - t0);
    let mut stepper = Stepper::new(system, options, tab);
    let mut sample = vec![0.0; n];
    // K₁, K₂, K₃ of the formula's own dense output, when it has one
    let mut dense_k = if options.dense_output && tab.dense.is_some() { vec![vec![0.0; n]; 3] } else { Vec::new() };
    let mut consecutive_bad = 0usize;
    loop {
        if crate::cancel::interrupted() {
            return finish(Status::Cancelled, format!("interrupted at t = {t:.6e}"), stats, t, y);
        }
        if stats.steps + stats.rejected >= options.max_steps {
            let message = format!("max_steps = {} reached at t = {t:.6e}", options.max_steps);
            return finish(Status::MaxSteps, message, stats, t, y);
        }
        let t_out = if options.dense_output { t_end } else { output_times[out_index] };
        let mut hit_output = false;
        if t + h >= t_out - 4.0 * f64::EPSILON * t_out.abs() {
            h = t_out - t;
            hit_output = true;
        } else if t + 1.05 * h > t_out {
            // Avoid a sliver step before the output time.
            h = 0.5 * (t_out - t);
        }
        if h <= 16.0 * f64::EPSILON * t.abs().max(1e-300) {
            return finish(Status::StepUnderflow, format!("step size {h:.3e} underflows at t = {t:.9e}"), stats, t, y);
        }
        let err = match stepper.attempt(&control, t, h, &y, &f0, &mut f_new, &mut stats) {
            Err(stop) => return finish(stop.status, stop.message, stats, t, y),
            Ok(err) => err,
        };
        let stages = &mut stepper.stages;
        let err = match err {
            Some(e) if e.is_finite() && all_finite(&stages.y_new) && all_finite(&f_new) => e,
            _ => {
                stats.rejected += 1;
                consecutive_bad += 1;
                if control.is_fixed() || consecutive_bad > 20 {
                    let message = format!("non-finite solution near t = {t:.6e} (step {h:.3e})");
                    return finish(Status::NonFinite, message, stats, t, y);
                }
                h = control.non_finite(h);
                stepper.jac_age.failed();
                continue;
            }
        };
        consecutive_bad = 0;
        if !control.accepts(err) {
            stats.rejected += 1;
            stepper.jac_age.failed();
            h = control.rejected(h, err);
            continue;
        }
        // Accept.
        stats.steps += 1;
        let t_new = if hit_output { t_out } else { t + h };
        if options.dense_output {
            let mut have_k = false;
            while out_index < output_times.len() && output_times[out_index] < t_new {
                let tau = output_times[out_index];
                let span = t_new - t;
                let s = ((tau - t) / span).clamp(0.0, 1.0);
                match &tab.dense {
                    Some(rows) => {
                        if !have_k {
                            controller::dense_terms(rows, tab.stages, &stages.u, &mut dense_k);
                            have_k = true;
                        }
                        controller::stage_interpolant(s, &y, &stages.y_new, &dense_k, &mut sample);
                    }
                    None => controller::hermite(s, span, &y, &f0, &stages.y_new, &f_new, &mut sample),
                }
                system.project(&mut sample);
                observer(tau, &sample);
                out_index += 1;
            }
            hit_output = out_index < output_times.len() && output_times[out_index] <= t_new;
        }
        t = t_new;
        std::mem::swap(&mut y, &mut stages.y_new);
        std::mem::swap(&mut f0, &mut f_new);
        stepper.jac_age.accepted();
        if hit_output {
            observer(t, &y);
            out_index += 1;
            while out_index < output_times.len() && output_times[out_index] <= t {
                observer(t, &y);
                out_index += 1;
            }
            if out_index >= output_times.len() {
                return finish(Status::Ok, String::new(), stats, t, y);
            }
        }
        if system.step_accepted(t, &y) {
            if let Err(stop) = system.rates_before_jacobian(t, &y, &mut f0) {
                return finish(stop.status, stop.message, stats, t, y);
            }
            stats.rhs_evals += 1;
        }
        h = control.accepted(h, err);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Linear;
    impl OdeSystem for Linear {
        fn dimension(&self) -> usize {
            2
        }
        // y' = A y + (0, cos t): exact solution known for y(0) = (1, 0), A = [[-1, 2], [-2, -1]]... use
        // y1' = -y1 + y2, y2' = -y1 - y2 (a damped rotation).
        fn rates(&self, _t: f64, y: &[f64], d: &mut [f64]) -> Result<(), Stop> {
            d[0] = -y[0] + y[1];
            d[1] = -y[0] - y[1];
            Ok(())
        }
    }

    fn linear_exact(t: f64) -> [f64; 2] {
        [(-t).exp() * t.cos(), -(-t).exp() * t.sin()]
    }

    /// Observed convergence orders of fixed-step runs of `system` to t = 2.
    fn observed_orders<S: OdeSystem>(system: &S, method: Method, y0: &[f64], exact: &[f64]) -> Vec<f64> {
        observed_orders_from(system, method, y0, exact, &[20, 40, 80, 160])
    }

    /// The same over the step counts `counts`.
    fn observed_orders_from<S: OdeSystem>(
        system: &S,
        method: Method,
        y0: &[f64],
        exact: &[f64],
        counts: &[usize],
    ) -> Vec<f64> {
        let mut errors = Vec::new();
        for &steps in counts {
            let h = 2.0 / steps as f64;
            let opts = Options { fixed_step: Some(h), method, ..Options::default() };
            let out = integrate(system, 0.0, y0, &[2.0], &opts, |_, _| {});
            assert_eq!(out.status, Status::Ok);
            errors.push(out.state.iter().zip(exact).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt());
        }
        errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
    }

    #[test]
    fn ros34pw2_is_third_order_on_linear_ode() {
        for order in observed_orders(&Linear, Method::Ros34pw2, &[1.0, 0.0], &linear_exact(2.0)) {
            assert!((order - 3.0).abs() < 0.2, "observed order {order}");
        }
    }

    #[test]
    fn rodas4_is_fourth_order_on_linear_and_forced_odes() {
        for order in observed_orders(&Linear, Method::Rodas4, &[1.0, 0.0], &linear_exact(2.0)) {
            assert!((order - 4.0).abs() < 0.25, "observed order {order}");
        }
        // y = t² − 2t + 2 − e^{−t} is matched exactly by the polynomial part; the order shows in e^{−t}
        let exact = [2.0 - (-2.0f64).exp()];
        for order in observed_orders(&Forced, Method::Rodas4, &[1.0], &exact) {
            assert!(order > 3.6, "rodas4 observed order {order}");
        }
    }

    #[test]
    fn rodas5_is_fifth_order_on_linear_and_forced_odes() {
        // fewer steps than for the lower orders: at 80 steps the error is near round-off
        let counts = [4, 8, 16, 32];
        let orders = observed_orders_from(&Linear, Method::Rodas5, &[1.0, 0.0], &linear_exact(2.0), &counts);
        for order in &orders {
            assert!((order - 5.0).abs() < 0.3, "rodas5 observed order {order} ({orders:?})");
        }
        // the forced equation made autonomous (τ' = 1) with its exact Jacobian: the nonlinear
        // order conditions, without the forward-difference ∂f/∂t that limits `Forced`
        let exact = [2.0 - (-2.0f64).exp(), 2.0];
        let orders = observed_orders_from(&ForcedAutonomous, Method::Rodas5, &[1.0, 0.0], &exact, &[8, 16, 32, 64]);
        for order in &orders {
            assert!((order - 5.0).abs() < 0.3, "rodas5 observed order {order} ({orders:?})");
        }
    }

    #[test]
    fn rodas5_interpolates_between_its_steps_to_its_own_order() {
        // fixed steps, outputs inside the steps: the interpolant's error falls like h⁵ (its
        // order 4 locally, h⁵ per step), where the cubic Hermite one of RODAS4 falls like h⁴
        let times: Vec<f64> = (0..12).map(|k| 0.07 + 0.161 * k as f64).collect();
        let max_error = |method: Method, steps: usize| {
            let opts =
                Options { fixed_step: Some(2.0 / steps as f64), dense_output: true, method, ..Options::default() };
            let mut worst = 0.0f64;
            let out = integrate(&Linear, 0.0, &[1.0, 0.0], &times, &opts, |t, y| {
                let ex = linear_exact(t);
                worst = worst.max((y[0] - ex[0]).abs().max((y[1] - ex[1]).abs()));
            });
            assert_eq!(out.status, Status::Ok);
            worst
        };
        for (method, low, high) in [(Method::Rodas5, 4.5, 6.0), (Method::Rodas4, 3.5, 4.5)] {
            let e: Vec<f64> = [5, 10, 20].iter().map(|&s| max_error(method, s)).collect();
            for w in e.windows(2) {
                let order = (w[0] / w[1]).log2();
                assert!(order > low && order < high, "{method:?}: interpolated outputs of order {order} ({e:?})");
            }
        }
    }

    /// The linear system to t = 2 at rtol 1e-9, atol 1e-12, checked against its exact solution to `tol`.
    fn tight_linear_run(method: Method, tol: f64) -> Outcome {
        let opts = Options { rtol: 1e-9, atol: 1e-12, method, ..Options::default() };
        let out = integrate(&Linear, 0.0, &[1.0, 0.0], &[2.0], &opts, |_, _| {});
        let ex = linear_exact(2.0);
        assert_eq!(out.status, Status::Ok);
        assert!((out.state[0] - ex[0]).abs() < tol && (out.state[1] - ex[1]).abs() < tol, "{:?}", out.state);
        out
    }

    #[test]
    fn rodas5_needs_fewer_steps_than_rodas4_at_tight_tolerance() {
        let (rodas4, rodas5) = (tight_linear_run(Method::Rodas4, 1e-8), tight_linear_run(Method::Rodas5, 1e-8));
        // 7 new evaluations a step against 5: fewer evaluations in all
        assert!(rodas5.stats.rhs_evals < rodas4.stats.rhs_evals, "{:?} vs {:?}", rodas5.stats, rodas4.stats);
    }

    #[test]
    fn rodas4_needs_fewer_steps_than_ros34pw2_at_tight_tolerance() {
        let (ros, rodas) = (tight_linear_run(Method::Ros34pw2, 1e-7), tight_linear_run(Method::Rodas4, 1e-7));
        assert!(2 * rodas.stats.steps < ros.stats.steps, "{:?} vs {:?}", rodas.stats, ros.stats);
    }

    /// The linear system with no Jacobian at all (J = 0): a W-method keeps its order.
    struct LinearNoJacobian;
    impl OdeSystem for LinearNoJacobian {
        fn dimension(&self) -> usize {
            2
        }
        fn rates(&self, t: f64, y: &[f64], d: &mut [f64]) -> Result<(), Stop> {
            Linear.rates(t, y, d)
        }
        fn jacobian_columns(&self) -> Vec<usize> {
            vec![]
        }
    }

    #[test]
    fn w_methods_keep_their_order_with_a_wrong_jacobian() {
        for order in observed_orders(&LinearNoJacobian, Method::Ros34pw2, &[1.0, 0.0], &linear_exact(2.0)) {
            assert!((order - 3.0).abs() < 0.2, "ros34pw2 observed order {order}");
        }
    }

    /// y' = −y + t² (non-autonomous), y(0) = 1: y = t² − 2t + 2 − e^{−t}.
    struct Forced;
    impl OdeSystem for Forced {
        fn dimension(&self) -> usize {
            1
        }
        fn rates(&self, t: f64, y: &[f64], d: &mut [f64]) -> Result<(), Stop> {
            d[0] = -y[0] + t * t;
            Ok(())
        }
    }

    /// `Forced` with time as a state, τ' = 1, and the exact Jacobian [[−1, 2τ], [0, 0]].
    struct ForcedAutonomous;
    impl OdeSystem for ForcedAutonomous {
        fn dimension(&self) -> usize {
            2
        }
        fn rates(&self, _t: f64, y: &[f64], d: &mut [f64]) -> Result<(), Stop> {
            d[0] = -y[0] + y[1] * y[1];
            d[1] = 1.0;
            Ok(())
        }
        fn jacobian(&self, _t: f64, y: &[f64], jacobian: &mut DMatrix<f64>) -> Option<Result<Vec<usize>, Stop>> {
            jacobian[(0, 0)] = -1.0;
            jacobian[(0, 1)] = 2.0 * y[1];
            Some(Ok(vec![0, 1]))
        }
        fn is_autonomous_at(&self, _t: f64) -> bool {
            true
        }
    }

    #[test]
    fn non_autonomous_order() {
        let exact = [4.0 - 4.0 + 2.0 - (-2.0f64).exp()];
        for order in observed_orders(&Forced, Method::Ros34pw2, &[1.0], &exact) {
            assert!(order > 2.6, "ros34pw2 observed order {order}");
        }
    }

    #[test]
    fn adaptive_meets_tolerance_on_linear_ode() {
        let opts = Options { rtol: 1e-8, atol: 1e-10, ..Options::default() };
        let out = integrate(&Linear, 0.0, &[1.0, 0.0], &[2.0], &opts, |_, _| {});
        let ex = linear_exact(2.0);
        assert!((out.state[0] - ex[0]).abs() < 1e-6 && (out.state[1] - ex[1]).abs() < 1e-6);
    }

    struct Robertson;
    impl OdeSystem for Robertson {
        fn dimension(&self) -> usize {
            3
        }
        fn rates(&self, _t: f64, y: &[f64], d: &mut [f64]) -> Result<(), Stop> {
            d[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
            d[1] = 0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] * y[1];
            d[2] = 3e7 * y[1] * y[1];
            Ok(())
        }
        fn is_autonomous_at(&self, _t: f64) -> bool {
            true
        }
    }

    #[test]
    fn robertson_stiff_problem() {
        for method in [Method::Ros34pw2, Method::Rodas4, Method::Rodas5] {
            let opts = Options { rtol: 1e-6, atol: 1e-10, method, ..Options::default() };
            let out = integrate(&Robertson, 0.0, &[1.0, 0.0, 0.0], &[40.0], &opts, |_, _| {});
            assert_eq!(out.status, Status::Ok);
            // Reference (Hairer & Wanner): y(40) = (0.7158271, 9.185535e-6, 0.2841637).
            assert!((out.state[0] - 0.715_827_1).abs() < 2e-5, "{:?}", out.state);
            assert!((out.state[1] / 9.185_535e-6 - 1.0).abs() < 2e-3, "{:?}", out.state);
            assert!((out.state.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            // Stiffness would need millions of explicit steps; an L-stable method needs few.
            assert!(out.stats.steps < 2000, "{:?}", out.stats);
        }
    }

    struct VanDerPol(f64);
    impl OdeSystem for VanDerPol {
        fn dimension(&self) -> usize {
            2
        }
        fn rates(&self, _t: f64, y: &[f64], d: &mut [f64]) -> Result<(), Stop> {
            d[0] = y[1];
            d[1] = self.0 * ((1.0 - y[0] * y[0]) * y[1] - y[0]);
            Ok(())
        }
        fn is_autonomous_at(&self, _t: f64) -> bool {
            true
        }
    }

    #[test]
    fn van_der_pol_stiff_agrees_with_tight_run() {
        // y'' = μ((1 − y²)y' − y), μ = 1000 (Hairer & Wanner's scaling: period ≈ 1.6), to t = 2.
        let sys = VanDerPol(1000.0);
        let run = |rtol: f64, atol: f64, method: Method| {
            let opts = Options { rtol, atol, method, max_steps: 1_000_000, ..Options::default() };
            integrate(&sys, 0.0, &[2.0, 0.0], &[2.0], &opts, |_, _| {})
        };
        let tight = run(1e-9, 1e-12, Method::Ros34pw2);
        assert_eq!(tight.status, Status::Ok);
        let ros = run(1e-5, 1e-8, Method::Ros34pw2);
        assert_eq!(ros.status, Status::Ok);
        let rodas = run(1e-5, 1e-8, Method::Rodas4);
        assert_eq!(rodas.status, Status::Ok);
        assert!((rodas.state[0] - tight.state[0]).abs() < 1e-3, "{} {}", rodas.state[0], tight.state[0]);
        let rodas5 = run(1e-5, 1e-8, Method::Rodas5);
        assert_eq!(rodas5.status, Status::Ok);
        assert!((rodas5.state[0] - tight.state[0]).abs() < 1e-3, "{} {}", rodas5.state[0], tight.state[0]);
        assert!(rodas5.stats.steps < 5000, "{:?}", rodas5.stats);
        assert!((ros.state[0] - tight.state[0]).abs() < 1e-3, "{} {}", ros.state[0], tight.state[0]);
        assert!(ros.stats.steps < 5000 && rodas.stats.steps < 5000, "{:?} {:?}", ros.stats, rodas.stats);
    }

    struct Blowup;
    impl OdeSystem for Blowup {
        fn dimension(&self) -> usize {
            1
        }
        fn rates(&self, _t: f64, y: &[f64], d: &mut [f64]) -> Result<(), Stop> {
            d[0] = y[0] * y[0];
            Ok(())
        }
    }

    #[test]
    fn finite_time_blowup_is_a_status() {
        let out = integrate(&Blowup, 0.0, &[1.0], &[2.0], &Options::default(), |_, _| {});
        assert_ne!(out.status, Status::Ok);
        assert!(out.state.iter().all(|x| x.is_finite()));
    }
}
