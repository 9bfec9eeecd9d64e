//! The stiff integrator: linearly implicit Rosenbrock formulas with error control and dense
//! output.
//!
//! Three formulas ([`Method`]), each a one-step method that solves linear systems with
//! W = I − hγJ instead of Newton iterations:
//! - ROS34PW2 (Rang & Angermann, BIT 45 (2005)): order 3(2), 4 stages, stiffly accurate,
//!   L-stable, and a W-method — it keeps its order for any matrix J, so the Jacobian may be
//!   approximate and reused over steps. The models' choice with walls, gravity, Stokeslets and
//!   rigid tails (`solver.method = "ros34pw2"`, or `"auto"` there).
//! - RODAS (Hairer & Wanner, Solving ODEs II §VI.4): order 4(3), 6 stages, stiffly accurate,
//!   L-stable; not a W-method, so it needs J close to the true one — the exact joint Jacobian of
//!   the balance ([`OdeSystem::jacobian`], [`crate::dynamics::Assembly::joint_jacobian`]) for
//!   flexible tails in free space, where `"auto"` picks it (`"rodas"`).
//! - Shampine's ode23s (Shampine & Reichelt, SIAM J. Sci. Comput. 18 (1997)): order 2(3), a
//!   W-method; kept for the order and agreement tests and for library callers, not selectable from
//!   a model.
//!
//! Jacobian: [`OdeSystem::jacobian`] supplies the columns the system can compute exactly, the
//! other [`OdeSystem::jacobian_columns`] are taken by forward differences, and the rest of J is
//! zero (allowed by the W-methods; RODAS asks for every column f depends on). The factorization
//! is reused for `jacobian_reuse` accepted steps while the step size is unchanged. Step sizes
//! follow a PI controller (Gustafsson 1991) on the embedded error estimate with `rtol`/`atol`.
//! With `dense_output` the steps run freely and the outputs are interpolated (cubic Hermite on a
//! step's end values and rates); without it steps are shortened to land on every output time.
//! Step-size underflow, non-finite values, the step limit, a stop of the system (wall or body
//! contact) and an interruption ([`crate::cancel`]) end the run with a [`Status`] rather than a
//! silent NaN.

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

/// Rosenbrock W-methods available.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Shampine's ode23s: order 2, 3 stages (2 new evaluations per step, FSAL), L-stable.
    Ode23s,
    /// Rang & Angermann's ROS34PW2 (BIT 45 (2005) 761–787): order 3 with an embedded order-2
    /// estimate, 4 stages, stiffly accurate, L-stable, a W-method (order 3 for any J).
    #[default]
    Ros34pw2,
    /// Hairer & Wanner's RODAS (Solving ODEs II, §VI.4, code `rodas.f`): order 4 with an
    /// embedded order-3 estimate, 6 stages (5 new evaluations per step plus f at the new point),
    /// stiffly accurate, L-stable. Not a W-method: its order needs a Jacobian close to the true
    /// one, so the error estimate asks for a fresh one sooner when it is reused.
    Rodas4,
}

impl Method {
    /// The power of h in the local error estimate (the step controller's exponent is 1/this).
    fn estimate_order(self) -> f64 {
        match self {
            Method::Ode23s | Method::Ros34pw2 => 3.0,
            Method::Rodas4 => 4.0,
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

const D: f64 = 0.292_893_218_813_452_5; // 1/(2 + √2)
const E32: f64 = 7.414_213_562_373_095; // 6 + √2

/// ROS34PW2 in the form (I − hγJ) k_i = h f(t + α_i h, y + Σ α_ij k_j) + hJ Σ γ_ij k_j + h²γ_i T,
/// y₊ = y + Σ b_i k_i, error Σ (b_i − b̂_i) k_i.
#[allow(clippy::excessive_precision)] // the published 17-digit coefficients, kept as printed
mod ros34pw2 {
    pub const GAMMA: f64 = 4.358_665_215_084_59e-1;
    pub const ALPHA: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [8.717_330_430_169_180_1e-1, 0.0, 0.0],
        [8.445_706_001_536_942_3e-1, -1.129_906_423_648_418_5e-1, 0.0],
        [0.0, 0.0, 1.0],
    ];
    pub const GAMMAS: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [-8.717_330_430_169_180_1e-1, 0.0, 0.0],
        [-9.033_805_701_304_408_2e-1, 5.418_067_238_809_532_6e-2, 0.0],
        [2.421_238_070_609_534_6e-1, -1.223_250_583_904_514_7, 5.452_602_553_351_021_4e-1],
    ];
    pub const B: [f64; 4] = [2.421_238_070_609_534_6e-1, -1.223_250_583_904_514_7, 1.545_260_255_335_102, GAMMA];
    pub const B_HAT: [f64; 4] =
        [3.781_090_314_581_936_9e-1, -9.604_229_221_242_317_8e-2, 0.5, 2.179_332_607_542_295e-1];
}

/// RODAS in its transformed form (Hairer & Wanner, `rodas.f`, method 1): with W = I − hγJ,
/// W u_i = hγ [f(t + c_i h, y + Σ_j a_ij u_j) + Σ_j (C_ij / h) u_j + h d_i T],
/// y₊ = y + Σ_j b_j u_j (b = a_6· + e_6, stiffly accurate), error u_6.
#[allow(clippy::excessive_precision)] // the published 16-digit coefficients, kept as printed
mod rodas4 {
    pub const GAMMA: f64 = 0.25;
    pub const A: [[f64; 5]; 6] = [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [1.544, 0.0, 0.0, 0.0, 0.0],
        [0.946_678_528_081_582_6, 0.255_701_169_898_328_4, 0.0, 0.0, 0.0],
        [3.314_825_187_068_521, 2.896_124_015_972_201, 0.998_641_913_997_781_7, 0.0, 0.0],
        [1.221_224_509_226_641, 6.019_134_481_288_629, 12.537_083_329_320_87, -0.687_886_036_105_895, 0.0],
        [1.221_224_509_226_641, 6.019_134_481_288_629, 12.537_083_329_320_87, -0.687_886_036_105_895, 1.0],
    ];
    pub const C: [[f64; 5]; 6] = [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [-5.6688, 0.0, 0.0, 0.0, 0.0],
        [-2.430_093_356_833_875, -0.206_359_915_709_191_5, 0.0, 0.0, 0.0],
        [-0.107_352_905_815_137_5, -9.594_562_251_023_355, -20.470_286_148_096_16, 0.0, 0.0],
        [7.496_443_313_967_647, -10.246_804_314_643_52, -33.999_903_528_199_05, 11.708_908_932_061_6, 0.0],
        [
            8.083_246_795_921_522,
            -7.981_132_988_064_893,
            -31.521_594_328_743_71,
            16.319_305_431_231_36,
            -6.058_818_238_834_054,
        ],
    ];
    /// Stage times c_i.
    pub const CS: [f64; 6] = [0.0, 0.386, 0.21, 0.63, 1.0, 1.0];
    /// d_i = Σ_j γ_ij (coefficients of h T).
    pub const DS: [f64; 6] = [0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0];
}

struct Workspace {
    f0: Vec<f64>,
    f1: Vec<f64>,
    f2: Vec<f64>,
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    y1: Vec<f64>,
    tmp: Vec<f64>,
    dfdt: Vec<f64>,
    /// Stage increments (up to six).
    stages: Vec<Vec<f64>>,
    comb: Vec<f64>,
    jc: Vec<f64>,
    /// The Jacobian-column block of a right-hand side.
    bc: DVector<f64>,
    /// Dense-output sample.
    sample: Vec<f64>,
}

/// W = I − hγJ with J nonzero only in `columns`: the LU of that block, and the rest by
/// substitution.
struct BlockSolve<'a> {
    lu: Option<&'a nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    columns: &'a [usize],
    in_block: &'a [bool],
    jac: &'a DMatrix<f64>,
    hg: f64,
}

impl BlockSolve<'_> {
    /// W_CC x_C = b_C, then x_i = b_i + hγ Σ_{j∈C} J_ij x_j for the other rows.
    fn solve(&self, rhs: &[f64], out: &mut [f64], bc: &mut DVector<f64>) -> Option<()> {
        out.copy_from_slice(rhs);
        if self.columns.is_empty() {
            return Some(());
        }
        for (a, &j) in self.columns.iter().enumerate() {
            bc[a] = rhs[j];
        }
        if !self.lu?.solve_mut(bc) {
            return None;
        }
        for (a, &j) in self.columns.iter().enumerate() {
            out[j] = bc[a];
        }
        for (i, xi) in out.iter_mut().enumerate() {
            if self.in_block[i] {
                continue;
            }
            for (a, &j) in self.columns.iter().enumerate() {
                *xi += self.hg * self.jac[(i, j)] * bc[a];
            }
        }
        Some(())
    }
}

/// The end of a Rosenbrock step from the squared scaled error `sum`: project the new state, and
/// when the step is accepted evaluate f there (the next step's f₀ and the dense output's end
/// slope); a rejected or non-finite step needs no evaluation.
fn close_step<S: OdeSystem>(
    system: &S,
    options: &Options,
    t_new: f64,
    sum: f64,
    y_new: &mut [f64],
    f_new: &mut [f64],
    rhs_evals: &mut usize,
) -> Result<Option<f64>, Stop> {
    system.project(y_new);
    let err = (sum / y_new.len().max(1) as f64).sqrt();
    if !(err.is_finite() && err <= 1.0) && options.fixed_step.is_none() {
        f_new.iter_mut().for_each(|x| *x = 0.0);
        return Ok(Some(err));
    }
    system.rates(t_new, y_new, f_new)?;
    *rhs_evals += 1;
    Ok(Some(err))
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
    let mut stats = SolverStats::default();
    let mut t = t0;
    let mut y = y0.to_vec();
    let t_end = output_times.last().copied().unwrap_or(t0);
    let mut ws = Workspace {
        f0: vec![0.0; n],
        f1: vec![0.0; n],
        f2: vec![0.0; n],
        k1: vec![0.0; n],
        k2: vec![0.0; n],
        k3: vec![0.0; n],
        y1: vec![0.0; n],
        tmp: vec![0.0; n],
        dfdt: vec![0.0; n],
        stages: vec![vec![0.0; n]; 6],
        comb: vec![0.0; n],
        jc: vec![0.0; n],
        bc: DVector::zeros(0),
        sample: vec![0.0; n],
    };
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
    if let Err(stop) = system.rates(t, &y, &mut ws.f0) {
        return finish(stop.status, stop.message, stats, t, y);
    }
    stats.rhs_evals += 1;
    if !all_finite(&ws.f0) {
        return finish(Status::NonFinite, format!("non-finite rates at t = {t}"), stats, t, y);
    }
    let scale = |y: &[f64], i: usize| options.atol + options.rtol * y[i].abs();
    let mut h = match (options.fixed_step, options.initial_step) {
        (Some(hf), _) => hf,
        (None, Some(h0)) => h0,
        (None, None) => {
            let d0 = (0..n).map(|i| (y[i] / scale(&y, i)).powi(2)).sum::<f64>().sqrt() / (n as f64).sqrt();
            let d1 = (0..n).map(|i| (ws.f0[i] / scale(&y, i)).powi(2)).sum::<f64>().sqrt() / (n as f64).sqrt();
            let h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 * (t_end - t0).abs().max(1e-300) } else { 0.01 * d0 / d1 };
            h0.min(0.1 * (t_end - t0))
        }
    }
    .min(options.max_step);
    let columns = system.jacobian_columns();
    ws.bc = DVector::zeros(columns.len());
    let mut in_block = vec![false; n];
    for &j in &columns {
        in_block[j] = true;
    }
    let q = options.method.estimate_order();
    let mut jac = DMatrix::<f64>::zeros(n, n);
    let mut jac_age = usize::MAX;
    let mut jac_fresh = false;
    // previous accepted error, for the PI step-size controller (Gustafsson 1991)
    let mut err_previous: f64 = 1.0;
    let mut consecutive_bad = 0usize;
    let mut lu: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>> = None;
    let mut lu_h = f64::NAN;
    loop {
        if crate::cancel::interrupted() {
            return finish(Status::Cancelled, format!("interrupted at t = {t:.6e}"), stats, t, y);
        }
        if stats.steps + stats.rejected >= options.max_steps {
            return finish(
                Status::MaxSteps,
                format!("max_steps = {} reached at t = {t:.6e}", options.max_steps),
                stats,
                t,
                y,
            );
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
        // Jacobian (finite differences in the requested columns).
        if jac_age >= options.jacobian_reuse.max(1) {
            jac.fill(0.0);
            let supplied = match system.jacobian(t, &y, &mut jac) {
                Some(Err(stop)) => return finish(stop.status, stop.message, stats, t, y),
                Some(Ok(done)) => done,
                None => Vec::new(),
            };
            for &j in columns.iter().filter(|j| !supplied.contains(j)) {
                let yj = y[j];
                let delta =
                    (f64::EPSILON.sqrt() * yj.abs().max(options.atol / options.rtol.max(1e-300)).max(1e-8)).max(1e-12);
                ws.tmp.copy_from_slice(&y);
                ws.tmp[j] = yj + delta;
                let delta = ws.tmp[j] - yj;
                if let Err(stop) = system.rates(t, &ws.tmp, &mut ws.f1) {
                    return finish(stop.status, stop.message, stats, t, y);
                }
                stats.rhs_evals += 1;
                for i in 0..n {
                    jac[(i, j)] = (ws.f1[i] - ws.f0[i]) / delta;
                }
            }
            stats.jacobian_evals += 1;
            jac_age = 0;
            jac_fresh = true;
            lu = None;
        }
        let autonomous = system.is_autonomous_at(t);
        if autonomous {
            ws.dfdt.iter_mut().for_each(|x| *x = 0.0);
        } else {
            let dt = f64::EPSILON.sqrt() * t.abs().max(h).max(1e-12);
            if let Err(stop) = system.rates(t + dt, &y, &mut ws.f1) {
                return finish(stop.status, stop.message, stats, t, y);
            }
            stats.rhs_evals += 1;
            for i in 0..n {
                ws.dfdt[i] = (ws.f1[i] - ws.f0[i]) / dt;
            }
        }
        let diag = match options.method {
            Method::Ode23s => D,
            Method::Ros34pw2 => ros34pw2::GAMMA,
            Method::Rodas4 => rodas4::GAMMA,
        };
        // W = I − hγJ has identity columns outside `columns`: factor only that block,
        // W_CC x_C = b_C, then x_i = b_i + hγ Σ_{j∈C} J_ij x_j for the other rows.
        if (lu.is_none() || lu_h != h) && !columns.is_empty() {
            let nc = columns.len();
            let w = DMatrix::<f64>::from_fn(nc, nc, |a, b| {
                f64::from(u8::from(a == b)) - h * diag * jac[(columns[a], columns[b])]
            });
            lu = Some(w.lu());
            lu_h = h;
        }
        // solve W x = rhs into `out` (block buffer `bc`); None when W is singular
        let block = BlockSolve { lu: lu.as_ref(), columns: &columns, in_block: &in_block, jac: &jac, hg: h * diag };
        let mut bc = std::mem::take(&mut ws.bc);
        let mut solve = |rhs: &[f64], out: &mut [f64]| -> Option<()> { block.solve(rhs, out, &mut bc) };
        let stage = match options.method {
            Method::Ode23s => {
                // Stage 1.
                for i in 0..n {
                    ws.tmp[i] = ws.f0[i] + h * D * ws.dfdt[i];
                }
                (|| -> Result<Option<f64>, Stop> {
                    if solve(&ws.tmp, &mut ws.k1).is_none() {
                        return Ok(None);
                    }
                    for i in 0..n {
                        ws.y1[i] = y[i] + 0.5 * h * ws.k1[i];
                    }
                    system.rates(t + 0.5 * h, &ws.y1, &mut ws.f1)?;
                    stats.rhs_evals += 1;
                    for i in 0..n {
                        ws.tmp[i] = ws.f1[i] - ws.k1[i];
                    }
                    if solve(&ws.tmp, &mut ws.k2).is_none() {
                        return Ok(None);
                    }
                    for i in 0..n {
                        ws.k2[i] += ws.k1[i];
                        ws.y1[i] = y[i] + h * ws.k2[i];
                    }
                    system.project(&mut ws.y1);
                    system.rates(t + h, &ws.y1, &mut ws.f2)?;
                    stats.rhs_evals += 1;
                    for i in 0..n {
                        ws.tmp[i] =
                            ws.f2[i] - E32 * (ws.k2[i] - ws.f1[i]) - 2.0 * (ws.k1[i] - ws.f0[i]) + h * D * ws.dfdt[i];
                    }
                    if solve(&ws.tmp, &mut ws.k3).is_none() {
                        return Ok(None);
                    }
                    let mut sum = 0.0;
                    for i in 0..n {
                        let e = h / 6.0 * (ws.k1[i] - 2.0 * ws.k2[i] + ws.k3[i]);
                        let sc = options.atol + options.rtol * y[i].abs().max(ws.y1[i].abs());
                        sum += (e / sc).powi(2);
                    }
                    Ok(Some((sum / n.max(1) as f64).sqrt()))
                })()
            }
            Method::Ros34pw2 => {
                use ros34pw2::{ALPHA, B, B_HAT, GAMMA, GAMMAS};
                let jac_times = |v: &[f64], out: &mut [f64]| {
                    out.iter_mut().for_each(|x| *x = 0.0);
                    for &j in &columns {
                        if v[j] != 0.0 {
                            for i in 0..n {
                                out[i] += jac[(i, j)] * v[j];
                            }
                        }
                    }
                };
                (|| -> Result<Option<f64>, Stop> {
                    let ks = &mut ws.stages;
                    let (comb, jc) = (&mut ws.comb, &mut ws.jc);
                    for st in 0..4 {
                        let mut alpha_sum = 0.0;
                        let mut gamma_sum = GAMMA;
                        ws.y1.copy_from_slice(&y);
                        comb.iter_mut().for_each(|x| *x = 0.0);
                        for j in 0..st {
                            alpha_sum += ALPHA[st][j];
                            gamma_sum += GAMMAS[st][j];
                            for i in 0..n {
                                ws.y1[i] += ALPHA[st][j] * ks[j][i];
                                comb[i] += GAMMAS[st][j] * ks[j][i];
                            }
                        }
                        if st == 0 {
                            ws.f1.copy_from_slice(&ws.f0);
                        } else {
                            system.rates(t + alpha_sum * h, &ws.y1, &mut ws.f1)?;
                            stats.rhs_evals += 1;
                        }
                        jac_times(comb, jc);
                        for i in 0..n {
                            ws.tmp[i] = h * ws.f1[i] + h * jc[i] + h * h * gamma_sum * ws.dfdt[i];
                        }
                        if solve(&ws.tmp, &mut ks[st]).is_none() {
                            return Ok(None);
                        }
                    }
                    let mut sum = 0.0;
                    for i in 0..n {
                        let mut e = 0.0;
                        let mut y_new = y[i];
                        for st in 0..4 {
                            y_new += B[st] * ks[st][i];
                            e += (B[st] - B_HAT[st]) * ks[st][i];
                        }
                        ws.y1[i] = y_new;
                        let sc = options.atol + options.rtol * y[i].abs().max(y_new.abs());
                        sum += (e / sc).powi(2);
                    }
                    close_step(system, options, t + h, sum, &mut ws.y1, &mut ws.f2, &mut stats.rhs_evals)
                })()
            }
            Method::Rodas4 => {
                use rodas4::{A, C, CS, DS, GAMMA};
                (|| -> Result<Option<f64>, Stop> {
                    let us = &mut ws.stages;
                    for st in 0..6 {
                        ws.y1.copy_from_slice(&y);
                        for j in 0..st {
                            let a = A[st][j];
                            if a != 0.0 {
                                for i in 0..n {
                                    ws.y1[i] += a * us[j][i];
                                }
                            }
                        }
                        if st == 0 {
                            ws.f1.copy_from_slice(&ws.f0);
                        } else {
                            system.rates(t + CS[st] * h, &ws.y1, &mut ws.f1)?;
                            stats.rhs_evals += 1;
                        }
                        for i in 0..n {
                            let mut coupling = 0.0;
                            for j in 0..st {
                                coupling += C[st][j] * us[j][i];
                            }
                            ws.tmp[i] = GAMMA * (h * ws.f1[i] + coupling + h * h * DS[st] * ws.dfdt[i]);
                        }
                        if solve(&ws.tmp, &mut us[st]).is_none() {
                            return Ok(None);
                        }
                    }
                    // the last stage point plus u_6 is the solution; u_6 is the error estimate
                    let mut sum = 0.0;
                    for i in 0..n {
                        let y_new = ws.y1[i] + us[5][i];
                        let sc = options.atol + options.rtol * y[i].abs().max(y_new.abs());
                        sum += (us[5][i] / sc).powi(2);
                        ws.y1[i] = y_new;
                    }
                    close_step(system, options, t + h, sum, &mut ws.y1, &mut ws.f2, &mut stats.rhs_evals)
                })()
            }
        };
        ws.bc = bc;
        let err = match stage {
            Err(stop) => return finish(stop.status, stop.message, stats, t, y),
            Ok(e) => e,
        };
        let finite = err.is_some_and(|e| e.is_finite()) && all_finite(&ws.y1) && all_finite(&ws.f2);
        if !finite {
            stats.rejected += 1;
            consecutive_bad += 1;
            if options.fixed_step.is_some() || consecutive_bad > 20 {
                return finish(
                    Status::NonFinite,
                    format!("non-finite solution near t = {t:.6e} (step {h:.3e})"),
                    stats,
                    t,
                    y,
                );
            }
            h *= 0.1;
            if !jac_fresh {
                jac_age = usize::MAX;
            }
            continue;
        }
        consecutive_bad = 0;
        let err = err.unwrap_or(0.0);
        if options.fixed_step.is_none() && err > 1.0 {
            stats.rejected += 1;
            if !jac_fresh {
                jac_age = usize::MAX;
            }
            h *= (0.8 * err.powf(-1.0 / q)).clamp(0.1, 0.5);
            continue;
        }
        // Accept.
        stats.steps += 1;
        let t_new = if hit_output { t_out } else { t + h };
        if options.dense_output {
            let buffer = &mut ws.sample;
            while out_index < output_times.len() && output_times[out_index] < t_new {
                let tau = output_times[out_index];
                let step = t_new - t;
                let sv = ((tau - t) / step).clamp(0.0, 1.0);
                let (s2, s3) = (sv * sv, sv * sv * sv);
                let (h00, h10, h01, h11) =
                    (2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + sv, -2.0 * s3 + 3.0 * s2, s3 - s2);
                for i in 0..n {
                    buffer[i] = h00 * y[i] + h10 * step * ws.f0[i] + h01 * ws.y1[i] + h11 * step * ws.f2[i];
                }
                system.project(buffer);
                observer(tau, buffer);
                out_index += 1;
            }
            hit_output = out_index < output_times.len() && output_times[out_index] <= t_new;
        }
        t = t_new;
        std::mem::swap(&mut y, &mut ws.y1);
        std::mem::swap(&mut ws.f0, &mut ws.f2);
        jac_age = jac_age.saturating_add(1);
        jac_fresh = false;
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
            if let Err(stop) = system.rates(t, &y, &mut ws.f0) {
                return finish(stop.status, stop.message, stats, t, y);
            }
            stats.rhs_evals += 1;
        }
        match options.fixed_step {
            Some(hf) => h = hf,
            None => {
                // PI control: h ← h·0.9·err^(−0.7/3)·err_prev^(0.4/3) smooths the step sequence
                // and avoids the reject–shrink–grow cycles of pure I control
                let factor = if err == 0.0 {
                    5.0
                } else {
                    (0.9 * err.powf(-0.7 / q) * err_previous.max(1e-4).powf(0.4 / q)).clamp(0.2, 5.0)
                };
                err_previous = err.max(1e-4);
                h = (h * factor).min(options.max_step);
            }
        }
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
        let mut errors = Vec::new();
        for steps in [20usize, 40, 80, 160] {
            let h = 2.0 / steps as f64;
            let opts = Options { fixed_step: Some(h), method, ..Options::default() };
            let out = integrate(system, 0.0, y0, &[2.0], &opts, |_, _| {});
            assert_eq!(out.status, Status::Ok);
            errors.push(out.state.iter().zip(exact).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt());
        }
        errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
    }

    #[test]
    fn ode23s_is_second_order_on_linear_ode() {
        for order in observed_orders(&Linear, Method::Ode23s, &[1.0, 0.0], &linear_exact(2.0)) {
            assert!((order - 2.0).abs() < 0.15, "observed order {order}");
        }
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
    fn rodas4_needs_fewer_steps_than_ros34pw2_at_tight_tolerance() {
        let run = |method: Method| {
            let opts = Options { rtol: 1e-9, atol: 1e-12, method, ..Options::default() };
            integrate(&Linear, 0.0, &[1.0, 0.0], &[2.0], &opts, |_, _| {})
        };
        let (ros, rodas) = (run(Method::Ros34pw2), run(Method::Rodas4));
        let ex = linear_exact(2.0);
        for out in [&ros, &rodas] {
            assert_eq!(out.status, Status::Ok);
            assert!((out.state[0] - ex[0]).abs() < 1e-7 && (out.state[1] - ex[1]).abs() < 1e-7, "{:?}", out.state);
        }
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
        for order in observed_orders(&LinearNoJacobian, Method::Ode23s, &[1.0, 0.0], &linear_exact(2.0)) {
            assert!((order - 2.0).abs() < 0.2, "ode23s observed order {order}");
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

    #[test]
    fn non_autonomous_order() {
        let exact = [4.0 - 4.0 + 2.0 - (-2.0f64).exp()];
        for order in observed_orders(&Forced, Method::Ros34pw2, &[1.0], &exact) {
            assert!(order > 2.6, "ros34pw2 observed order {order}");
        }
        for order in observed_orders(&Forced, Method::Ode23s, &[1.0], &exact) {
            assert!(order > 1.8, "ode23s observed order {order}");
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
        for method in [Method::Ode23s, Method::Ros34pw2, Method::Rodas4] {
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
        let loose = run(1e-5, 1e-8, Method::Ode23s);
        let ros = run(1e-5, 1e-8, Method::Ros34pw2);
        assert_eq!(ros.status, Status::Ok);
        let rodas = run(1e-5, 1e-8, Method::Rodas4);
        assert_eq!(rodas.status, Status::Ok);
        assert!((rodas.state[0] - tight.state[0]).abs() < 1e-3, "{} {}", rodas.state[0], tight.state[0]);
        assert!((ros.state[0] - tight.state[0]).abs() < 1e-3, "{} {}", ros.state[0], tight.state[0]);
        assert_eq!(loose.status, Status::Ok);
        assert_eq!(tight.status, Status::Ok);
        assert!((loose.state[0] - tight.state[0]).abs() < 1e-3, "{} {}", loose.state[0], tight.state[0]);
        assert!(loose.stats.steps < 5000, "{:?}", loose.stats);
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
