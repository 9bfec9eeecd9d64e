//! The inertialess balance (SPEC §5): generalized velocities from the configuration.
//!
//! Generalized velocities u = [body U (3), body Ω (3), θ̇, joint rates], world axes, the body
//! rotation about the body centre. Every rigid piece k (body, crank, links) has a 6-row Jacobian
//! J_k (velocity of its centre; angular velocity): a body translation e gives [e; 0], a body
//! rotation e gives [e × (c − X); e], a rotational coordinate with world axis a through p gives
//! [a × (c − p); a]. With the piece resistances R_k ([`crate::drag`]),
//!
//! ```text
//! (Σ_k J_kᵀ R_k J_k) u = Q_elastic + Q_gravity + Q_constraint
//! ```
//!
//! The body coordinates allowed by the dof setting (0: none, 2: U_z and Ω_z, 6: all) and the joint
//! rates are free, θ̇ = ω(t) is prescribed by a rate drive (with a torque or motor drive θ̇ is free
//! too, on the drive's torque–speed line: docs/drive.md), the other body coordinates are held
//! (u = 0). With local drag the free block is solved in O(N) by the articulated-resistance
//! recursion of [`crate::multibody`]; with Stokeslets it is assembled densely and solved by Cholesky (LU as
//! fall-back), the path [`Assembly::evaluate_dense`] also offers as the recursion's reference. The
//! motor torque is the generalized force the motor applies on θ, and the wrench that holds the
//! body is minus the sum of the external (hydrodynamic and gravitational) wrenches on the
//! assembly.
//!
//! State vector: [X (3), body quaternion (w, x, y, z), θ, joint coordinates], and with inertia the
//! free body rates and the joint rates after them ([`crate::state::StateLayout`]). With
//! `inertia = true` the balance becomes the second-order equations of motion of [`inertia`].
//!
//! # Nonlocal hydrodynamics (`hydrodynamics = "stokeslet"`)
//! The crank and links then share one dense 6n × 6n regularized-Stokeslet resistance R
//! ([`crate::stokeslet::piece_resistance`], about each piece's centre), and with J the stacked
//! 6n-row Jacobian of the tail pieces, the tail contributes Jᵀ R J to the balance; the fluid
//! wrench on piece k is −Σ_l R_kl J_l u. By default the body keeps its exact block-diagonal
//! resistance, uncoupled; with `couple_body` a spherical body's surface points are part of the
//! same resistance (body–tail interaction included). With walls or the container, R includes
//! their image systems; a ROS34PW2 transient computes it at accepted steps and extrapolates it to
//! the stages in between ([`Assembly::extrapolated_world`]), every other evaluation computes it
//! at each new configuration. In free space R is computed in the
//! tail frame (body frame before the motor rotation), where the configuration depends only on
//! the joint angles, and rotated to the world, R_world = G R Gᵀ with G = blockdiag(B·Rz(−hθ)).
//! It is cached per assembly and recomputed when a joint angle has moved by more than
//! `solver.resistance_tolerance` from the angles of the cached matrix
//! ([`Assembly::resistance_evals`] counts the computations). In free space the joint Jacobian
//! is exact ([`Assembly::stokeslet_joint_jacobian`]: the resistance's analytic derivative);
//! with walls the W-method takes it with the resistance held ([`Assembly::held_joint_jacobian`]).

use crate::drag::{sphere_resistance, Boundary, DragGradient, LinkResistance, PieceDrag};
use crate::elastic::{spring_laws, SpringLaw};
use crate::error::{CoreError, Result};
use crate::geometry::{quaternion_matrix, rot_z, Chain, ChainPose, JointAxis};
use crate::integrate::{OdeSystem, Status, Stop};
use crate::model::{
    Application, BodySpec, Dof, DriveLaw, DriveSpec, Hydrodynamics, IntegratorMethod, JointKind, Model,
};
use crate::multibody::{
    add_piece_resistance_about, force_wrench, set_piece_resistance_about, twist, Articulated, Chain as MultibodyChain,
    Loads, Resistance, Twist, Wrench,
};
use crate::state::StateLayout;
use crate::stokeslet::{
    piece_resistance, piece_resistance_derivative, CoaxialCylinder, PieceRotation, RigidPiece, StokesletOptions,
    Wall as StokesWall,
};
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, Vector3};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

#[path = "inertia.rs"]
pub mod inertia;
#[path = "inertia_jacobian.rs"]
pub mod inertia_jacobian;
#[path = "steady_balance.rs"]
pub mod steady_balance;

/// A rigid piece of the tail with drag.
#[derive(Debug, Clone, PartialEq)]
struct Piece {
    drag: PieceDrag,
    /// Index of the link (None for the crank).
    link: Option<usize>,
    /// Length [m] and radius [m] of the piece (for the Stokeslet resistance).
    length: f64,
    radius: f64,
}

/// The tail-frame Stokeslet resistance at the joint angles it was computed for.
#[derive(Debug, Clone)]
struct CachedResistance {
    joints: Vec<f64>,
    matrix: DMatrix<f64>,
}

/// When a cached Stokeslet resistance may stand in for the one at the configuration asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reuse {
    /// Within `solver.resistance_tolerance` of the cached joint angles (0: only at the very same
    /// configuration).
    Tolerance,
    /// The integrator's right-hand side: the cached matrix whatever the distance when the
    /// tolerance is positive (refreshed between steps by [`OdeSystem::step_accepted`]).
    Step,
    /// The cached matrix whatever the distance and the tolerance: the resistance held fixed while
    /// the kinematics move (the held part of a Jacobian).
    Held,
    /// Only the matrix of this very configuration (computed unless it is the cached one).
    Exact,
}

/// The world-frame Stokeslet resistance with walls or the container, at the configuration
/// (position, orientation, motor angle, joints) it was computed for.
#[derive(Debug, Clone)]
struct CachedWorld {
    configuration: Vec<f64>,
    matrix: DMatrix<f64>,
}

/// Per-assembly cache of the Stokeslet resistance (interior mutability; `Send + Sync`).
#[derive(Debug, Default)]
struct ResistanceCache {
    entry: Mutex<Option<CachedResistance>>,
    world: Mutex<Option<CachedWorld>>,
    /// With walls or the container in a transient: the resistance at the last accepted steps,
    /// turned into the tail frame, with their times (at most [`EXTRAPOLATION_NODES`]).
    history: Mutex<Vec<(f64, DMatrix<f64>)>>,
    /// Accepted steps between exact resistances of the extrapolation, and steps since the last.
    refresh: Mutex<(usize, usize)>,
    evaluations: AtomicUsize,
    /// `evaluations` at the last accepted step of the integrator.
    seen: AtomicUsize,
}

impl Clone for ResistanceCache {
    fn clone(&self) -> Self {
        let entry = self.entry.lock().map(|e| e.clone()).unwrap_or(None);
        let world = self.world.lock().map(|e| e.clone()).unwrap_or(None);
        let history = self.history.lock().map(|e| e.clone()).unwrap_or_default();
        ResistanceCache {
            entry: Mutex::new(entry),
            world: Mutex::new(world),
            history: Mutex::new(history),
            refresh: Mutex::new(self.refresh.lock().map(|r| *r).unwrap_or((1, 0))),
            evaluations: AtomicUsize::new(self.evaluations.load(Ordering::Relaxed)),
            seen: AtomicUsize::new(self.seen.load(Ordering::Relaxed)),
        }
    }
}

/// The assembled model: everything the balance needs, precomputed.
#[derive(Debug, Clone)]
pub struct Assembly {
    /// The validated model.
    pub model: Model,
    /// Chain geometry.
    pub chain: Chain,
    pieces: Vec<Piece>,
    /// The resistance of every piece without boundaries (the same at every state).
    free_resistance: Vec<LinkResistance>,
    boundaries: Vec<Boundary>,
    body_resistance: SMatrix<f64, 6, 6>,
    springs: Vec<SpringLaw>,
    /// Net weight minus buoyancy of each link [N] (world), if gravity is on.
    link_weights: Option<Vec<Vector3<f64>>>,
    /// Free body coordinates (0..6: U_x, U_y, U_z, Ω_x, Ω_y, Ω_z).
    body_free: Vec<usize>,
    application: Application,
    drive: DriveSpec,
    n_joint: usize,
    /// Coordinates of every joint (the same for all: the model's joint kind).
    joint_dims: Vec<usize>,
    hydrodynamics: Hydrodynamics,
    /// Reuse the cached Stokeslet resistance while max |q − q_cached| < this [rad].
    pub resistance_tolerance: f64,
    /// The integration formula, `solver.method` with `auto` resolved for this set-up.
    pub method: IntegratorMethod,
    cache: ResistanceCache,
    layout: StateLayout,
    /// The velocity slots of the state hold u / this (|ω| of the model) [rad/s].
    velocity_scale: f64,
    /// Mass properties of the pieces and the body (with `inertia`).
    masses: Option<inertia::MassModel>,
    /// Error weight of the velocity slots ([`Assembly::velocity_error_weight`]; 1 without them).
    velocity_weight: f64,
    /// With inertia: the last solve of the equations of motion, for the Jacobian at its state.
    solve_cache: StateCache<inertia::InertialSolve>,
    /// Without inertia (local drag): the last balance of the integrator's rates, for the
    /// Jacobian at its state.
    balance_cache: StateCache<BalanceParts>,
}

/// The last result computed at one (time, state), for a later call at exactly that point — the
/// integrator takes its next Jacobian at the state of its last rates (interior mutability,
/// `Send + Sync`; a clone starts empty).
pub(super) struct StateCache<T>(Mutex<Option<(f64, Vec<f64>, T)>>);

impl<T> Default for StateCache<T> {
    fn default() -> Self {
        StateCache(Mutex::new(None))
    }
}

impl<T> StateCache<T> {
    /// Keep `value`, computed at (`time`, `y`).
    pub(super) fn store(&self, time: f64, y: &[f64], value: T) {
        if let Ok(mut entry) = self.0.lock() {
            let mut state = match entry.take() {
                Some((_, state, _)) => state,
                None => Vec::with_capacity(y.len()),
            };
            state.clear();
            state.extend_from_slice(y);
            *entry = Some((time, state, value));
        }
    }
    /// The value kept for exactly (`time`, `y`), if it is the last one stored.
    pub(super) fn take(&self, time: f64, y: &[f64]) -> Option<T> {
        let mut entry = self.0.lock().ok()?;
        match entry.as_ref() {
            Some((t, state, _)) if *t == time && state.as_slice() == y => entry.take().map(|(_, _, v)| v),
            _ => None,
        }
    }
}

impl<T> Clone for StateCache<T> {
    fn clone(&self) -> Self {
        StateCache::default()
    }
}

impl<T> std::fmt::Debug for StateCache<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StateCache")
    }
}

/// One inertialess balance: its kinematics, level terms and solution.
struct BalanceParts {
    kin: Kinematics,
    terms: LevelTerms,
    solution: Solution,
}

/// The instantaneous balance at one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// q̇ (state layout of [`Assembly`]).
    pub rates: Vec<f64>,
    /// Joint coordinate rates [rad/s].
    pub joint_rates: Vec<f64>,
    /// Motor rate ω(t) [rad/s].
    pub motor_rate: f64,
    /// Body velocity U [m/s] (world).
    pub body_velocity: [f64; 3],
    /// Body angular velocity Ω [rad/s] (world).
    pub body_angular_velocity: [f64; 3],
    /// Axial force of the fluid on the tail along −(body axis) [N]; positive = forward push.
    pub propulsive_force: f64,
    /// Magnitude of the fluid force on the tail across the body axis [N].
    pub lateral_force: f64,
    /// Generalized force of the motor on θ [N·m]; positive for ω > 0.
    pub motor_torque: f64,
    /// Body speed along −(body axis) [m/s].
    pub swimming_speed: f64,
    /// Body rotation rate about the body axis, positive against the tail's design sense [rad/s].
    pub body_rotation_rate: f64,
    /// Fluid force on the tail (crank + links) [N] (world).
    pub tail_force: [f64; 3],
    /// Fluid torque on the tail about the body centre [N·m] (world).
    pub tail_torque: [f64; 3],
    /// Fluid force on the body [N] (world).
    pub body_force: [f64; 3],
    /// Fluid torque on the body about its centre [N·m] (world).
    pub body_torque: [f64; 3],
    /// Wrench that holds the body: [force; torque about the body centre] (world); zero in the
    /// free directions up to round-off. With inertia it is the rate of change of the assembly's
    /// momentum less the external wrenches.
    pub holding_wrench: [f64; 6],
}

/// A state in named form.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Time [s].
    pub time: f64,
    /// Body centre X [m].
    pub body_position: [f64; 3],
    /// Body orientation, unit quaternion [w, x, y, z].
    pub body_orientation: [f64; 4],
    /// Motor angle θ [rad].
    pub motor_angle: f64,
    /// Joint coordinates [rad].
    pub joint_angles: Vec<f64>,
}

impl State {
    /// Flat state vector of the configuration ([`StateLayout::configuration`]).
    pub fn to_vector(&self) -> Vec<f64> {
        let layout = StateLayout::configuration(self.joint_angles.len());
        self.to_vector_in(&layout)
    }
    /// Flat state vector in `layout`, at rest (velocity slots zero).
    pub fn to_vector_in(&self, layout: &StateLayout) -> Vec<f64> {
        let mut y = vec![0.0; layout.dimension()];
        y[layout.position()].copy_from_slice(&self.body_position);
        y[layout.orientation()].copy_from_slice(&self.body_orientation);
        y[layout.motor()] = self.motor_angle;
        let joints = layout.joints();
        let n = joints.len().min(self.joint_angles.len());
        y[joints.start..joints.start + n].copy_from_slice(&self.joint_angles[..n]);
        y
    }
    /// From a flat configuration vector (every slot after the motor angle a joint coordinate).
    pub fn from_vector(time: f64, y: &[f64]) -> State {
        State::from_vector_in(&StateLayout::configuration(y.len().saturating_sub(8)), time, y)
    }
    /// From a flat state vector in `layout` (the velocities are not part of a [`State`]).
    pub fn from_vector_in(layout: &StateLayout, time: f64, y: &[f64]) -> State {
        let (p, o) = (&y[layout.position()], &y[layout.orientation()]);
        State {
            time,
            body_position: [p[0], p[1], p[2]],
            body_orientation: [o[0], o[1], o[2], o[3]],
            motor_angle: y[layout.motor()],
            joint_angles: y[layout.joints()].to_vec(),
        }
    }
}

/// How the free block of the balance is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Solver {
    /// The articulated-resistance recursion, O(N) (local drag; Stokeslets fall back to dense).
    Recursive,
    /// The composite resistance and its Cholesky factor.
    Dense,
}

/// The geometry of one evaluation: pose, coordinate twists and levels, drag pieces.
struct Kinematics {
    wp: WorldPose,
    cols: Vec<Column>,
    xi: Vec<Twist>,
    states: Vec<PieceState>,
}

/// The vectors of a [`Kinematics`], kept per thread for the next evaluation (their contents
/// are not used).
#[derive(Default)]
struct KinematicsBuffers {
    points: Vec<Vector3<f64>>,
    tangents: Vec<Vector3<f64>>,
    frames: Vec<Matrix3<f64>>,
    axes: Vec<JointAxis>,
    cols: Vec<Column>,
    xi: Vec<Twist>,
    states: Vec<PieceState>,
}

/// A thread's spare values of one kind: the buffers of dropped parts of an evaluation, for the
/// next one (an evaluation holds at most three of a kind at once; [`SPARES`] are kept).
type Spares<T> = std::cell::RefCell<Vec<T>>;
const SPARES: usize = 4;

/// A spare value from `pool`, if this thread has one.
fn take_spare<T: 'static>(pool: &'static std::thread::LocalKey<Spares<T>>) -> Option<T> {
    pool.try_with(|spare| spare.try_borrow_mut().ok().and_then(|mut s| s.pop())).ok().flatten()
}

/// Keep `value` in `pool`, unless it holds enough already (or the thread is being torn down).
fn keep_spare<T: 'static>(pool: &'static std::thread::LocalKey<Spares<T>>, value: T) {
    let _ = pool.try_with(|spare| {
        if let Ok(mut spare) = spare.try_borrow_mut() {
            if spare.len() < SPARES {
                spare.push(value);
            }
        }
    });
}

thread_local! {
    static SPARE_KINEMATICS: Spares<KinematicsBuffers> = const { std::cell::RefCell::new(Vec::new()) };
}

impl KinematicsBuffers {
    /// The thread's spare vectors if there are, else new ones.
    fn spare() -> Self {
        take_spare(&SPARE_KINEMATICS).unwrap_or_default()
    }
}

impl Drop for Kinematics {
    fn drop(&mut self) {
        let buffers = KinematicsBuffers {
            points: std::mem::take(&mut self.wp.points),
            tangents: std::mem::take(&mut self.wp.tangents),
            frames: std::mem::take(&mut self.wp.frames),
            axes: std::mem::take(&mut self.wp.axes),
            cols: std::mem::take(&mut self.cols),
            xi: std::mem::take(&mut self.xi),
            states: std::mem::take(&mut self.states),
        };
        keep_spare(&SPARE_KINEMATICS, buffers);
    }
}

/// Per level: local resistance and net weight wrench about the body centre.
struct LevelTerms {
    resistance: Vec<Resistance>,
    weight: Vec<Wrench>,
}

thread_local! {
    /// Level buffers of dropped [`LevelTerms`] of this thread, for the next ones: a chain's levels
    /// are larger than the allocator's per-thread cache keeps, and an evaluation needs them anew.
    static SPARE_LEVELS: Spares<(Vec<Resistance>, Vec<Wrench>)> = const { std::cell::RefCell::new(Vec::new()) };
}

impl LevelTerms {
    /// Terms for `levels` levels, in a spare buffer of this thread if there is one: the contents
    /// are those of its last use (zero in a new buffer), for the caller to write.
    fn buffers(levels: usize) -> LevelTerms {
        let (mut resistance, mut weight) = take_spare(&SPARE_LEVELS).unwrap_or_default();
        resistance.resize(levels, Resistance::zeros());
        resistance.truncate(levels);
        weight.resize(levels, Wrench::zeros());
        weight.truncate(levels);
        LevelTerms { resistance, weight }
    }
}

impl Drop for LevelTerms {
    fn drop(&mut self) {
        keep_spare(&SPARE_LEVELS, (std::mem::take(&mut self.resistance), std::mem::take(&mut self.weight)));
    }
}

/// The factor of the free block, for further right-hand sides (the Jacobian's columns).
enum FreeFactor {
    /// No free coordinate.
    Empty,
    /// Row-major Cholesky factor of order n.
    Cholesky(Vec<f64>, usize),
    /// LU (the Cholesky factorization failed).
    Lu(nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>),
    /// The articulated chain.
    Recursive(RecycledFactor),
}

thread_local! {
    /// The articulated factors of dropped solutions of this thread, with their buffers.
    static SPARE_FACTOR: Spares<Box<Articulated>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// An articulated factor that goes back to its thread when dropped: the next balance refactors
/// it in place ([`Articulated::refactor`]) instead of allocating and moving a new one.
pub(super) struct RecycledFactor(Option<Box<Articulated>>);

impl RecycledFactor {
    /// The thread's spare factor, or a new one, refactored for `chain`; `None` when singular.
    pub(super) fn new(chain: &MultibodyChain) -> Option<RecycledFactor> {
        let factor = match take_spare(&SPARE_FACTOR) {
            Some(mut f) => {
                let ok = f.refactor(chain).is_some();
                let factor = RecycledFactor(Some(f));
                // a failed factor goes back too (dropped here), to be refactored next time
                ok.then_some(factor)?
            }
            None => RecycledFactor(Some(Box::new(Articulated::new(chain)?))),
        };
        Some(factor)
    }
}

impl std::ops::Deref for RecycledFactor {
    type Target = Articulated;
    fn deref(&self) -> &Articulated {
        self.0.as_deref().expect("a factor until dropped")
    }
}

impl Drop for RecycledFactor {
    fn drop(&mut self) {
        if let Some(factor) = self.0.take() {
            keep_spare(&SPARE_FACTOR, factor);
        }
    }
}

/// The free motor of a torque or motor drive: the balance is linear in θ̇ at a fixed
/// configuration, u = u₀ + θ̇ u₁ and T = T₀ + θ̇ T₁, with u₀ the solution with the motor held
/// (θ̇ = 0) and u₁ the one at unit rate without loads. The drive's line T = T_d − c θ̇ then gives
/// θ̇ = (T_d − T₀)/(T₁ + c); T₁ is the rotational resistance the motor sees with everything else
/// free (a Schur complement of the composite resistance, > 0).
struct FreeMotor {
    /// u₁: every generalized velocity at unit motor rate, no loads (u₁[θ] = 1).
    unit: DVector<f64>,
    /// T₁ [N·m·s].
    resistance: f64,
    /// c of the drive's line [N·m·s].
    damping: f64,
}

/// The generalized velocities u (body free, θ, joints) of one balance and what the read-out needs.
struct Solution {
    u: DVector<f64>,
    motor_torque: f64,
    /// The θ column of the composite resistance (dense path), for solves with a free motor.
    motor_column: Option<DVector<f64>>,
    /// With a torque or motor drive: the free motor's unit solution.
    motor: Option<FreeMotor>,
    /// The stacked piece Jacobian and world resistance of the Stokeslet path.
    coupled: Option<(DMatrix<f64>, DMatrix<f64>)>,
    factor: FreeFactor,
    /// With inertia: the rate of change of the assembly's momentum about X (world).
    inertial: Option<Wrench>,
}

impl Solution {
    /// x with M_ff x = `rhs` (free coordinates: `nb` body rates, then the joints) into `x`; false
    /// when singular.
    fn solve_free(&self, rhs: &DVector<f64>, nb: usize, x: &mut DVector<f64>) -> bool {
        match &self.factor {
            FreeFactor::Empty => true,
            FreeFactor::Cholesky(l, n) => {
                x.copy_from(rhs);
                cholesky_solve_in_place(l, *n, x.as_mut_slice());
                true
            }
            FreeFactor::Lu(lu) => lu.solve(rhs).map(|s| x.copy_from(&s)).is_some(),
            FreeFactor::Recursive(chain) => {
                let loads =
                    Loads { motor_rate: 0.0, joint: &rhs.as_slice()[nb..], body: &rhs.as_slice()[..nb], bias: None };
                let (body, joints) = x.as_mut_slice().split_at_mut(nb);
                chain.solve_into(&loads, body, joints);
                x.iter().all(|v| v.is_finite())
            }
        }
    }

    /// [`Solution::solve_free`] and the torque the motor then needs to stay held, M_θf x; `None`
    /// when singular.
    fn solve_free_torque(&self, rhs: &DVector<f64>, nb: usize, x: &mut DVector<f64>) -> Option<f64> {
        if let FreeFactor::Recursive(chain) = &self.factor {
            let loads =
                Loads { motor_rate: 0.0, joint: &rhs.as_slice()[nb..], body: &rhs.as_slice()[..nb], bias: None };
            let (body, joints) = x.as_mut_slice().split_at_mut(nb);
            let torque = chain.solve_into(&loads, body, joints);
            return (x.iter().all(|v| v.is_finite()) && torque.is_finite()).then_some(torque);
        }
        if !self.solve_free(rhs, nb, x) {
            return None;
        }
        let column = self.motor_column.as_ref()?;
        let free = |i: usize| if i < nb { i } else { i + 1 };
        Some((0..x.len()).map(|i| column[free(i)] * x[i]).sum())
    }

    /// x with M̃ x = (`rhs`, `rhs_motor`) over the free coordinates and, with a free motor, θ too
    /// (M̃ = M + c e_θe_θᵀ): x_θ into the return value (0 with a prescribed rate), the rest into
    /// `x`; `None` when singular.
    fn solve_with_motor(&self, rhs: &DVector<f64>, rhs_motor: f64, nb: usize, x: &mut DVector<f64>) -> Option<f64> {
        let Some(motor) = &self.motor else {
            return self.solve_free(rhs, nb, x).then_some(0.0);
        };
        let held = self.solve_free_torque(rhs, nb, x)?;
        let rate = (rhs_motor - held) / (motor.resistance + motor.damping);
        let free = |i: usize| if i < nb { i } else { i + 1 };
        for i in 0..x.len() {
            x[i] += rate * motor.unit[free(i)];
        }
        rate.is_finite().then_some(rate)
    }

    /// [`Solution::solve_with_motor`] for every column of `rhs` (n_free × m) with the motor's
    /// rows `rhs_motor` (m): the solutions into the columns of `x`, the motor rates returned;
    /// `None` when singular. The recursive factor solves all columns in one pass
    /// ([`Articulated::solve_many`]).
    fn solve_many_with_motor(
        &self,
        rhs: &DMatrix<f64>,
        rhs_motor: &[f64],
        nb: usize,
        x: &mut DMatrix<f64>,
    ) -> Option<Vec<f64>> {
        let m = rhs.ncols();
        let FreeFactor::Recursive(chain) = &self.factor else {
            let (mut col, mut out) = (DVector::<f64>::zeros(rhs.nrows()), Vec::with_capacity(m));
            for c in 0..m {
                out.push(self.solve_with_motor(&rhs.column(c).into_owned(), rhs_motor[c], nb, &mut col)?);
                x.set_column(c, &col);
            }
            return Some(out);
        };
        let mut held = vec![0.0; m];
        chain.solve_many(m, rhs.as_slice(), x.as_mut_slice(), &mut held);
        let free = |i: usize| if i < nb { i } else { i + 1 };
        let mut rates = vec![0.0; m];
        for c in 0..m {
            if let Some(motor) = &self.motor {
                rates[c] = (rhs_motor[c] - held[c]) / (motor.resistance + motor.damping);
                for i in 0..x.nrows() {
                    x[(i, c)] += rates[c] * motor.unit[free(i)];
                }
            }
            if !(held[c].is_finite() && rates[c].is_finite()) {
                return None;
            }
        }
        x.iter().all(|v| v.is_finite()).then_some(rates)
    }
}

/// A generalized coordinate's twist at the body centre and its level (see [`Assembly::balance`]).
struct Column {
    v: Vector3<f64>,
    w: Vector3<f64>,
    level: usize,
}

impl Column {
    /// The twist as a 6-vector (v_X, ω).
    fn spatial(&self) -> SMatrix<f64, 6, 1> {
        SMatrix::<f64, 6, 1>::from_column_slice(&[self.v.x, self.v.y, self.v.z, self.w.x, self.w.y, self.w.z])
    }
}

/// The twist of each level, T_L = Σ_{level a ≤ L} ξ_a u_a: the motion of the pieces of level L.
fn level_twists(
    cols: &[Column],
    xi: &[SMatrix<f64, 6, 1>],
    u: &DVector<f64>,
    levels: usize,
) -> Vec<SMatrix<f64, 6, 1>> {
    let mut t = vec![SMatrix::<f64, 6, 1>::zeros(); levels];
    for (a, c) in cols.iter().enumerate() {
        t[c.level] += xi[a] * u[a];
    }
    for l in 1..levels {
        let previous = t[l - 1];
        t[l] += previous;
    }
    t
}

/// The spatial cross product of motions (v, ω): m₁ × m₂ = (ω₁ × v₂ + v₁ × ω₂, ω₁ × ω₂), the
/// rate of change of m₂ when its body turns with the twist m₁.
fn motion_cross(m1: &SMatrix<f64, 6, 1>, m2: &SMatrix<f64, 6, 1>) -> SMatrix<f64, 6, 1> {
    let (v1, w1) = (Vector3::new(m1[0], m1[1], m1[2]), Vector3::new(m1[3], m1[4], m1[5]));
    let (v2, w2) = (Vector3::new(m2[0], m2[1], m2[2]), Vector3::new(m2[3], m2[4], m2[5]));
    let v = w1.cross(&v2) + v1.cross(&w2);
    let w = w1.cross(&w2);
    SMatrix::<f64, 6, 1>::from_column_slice(&[v.x, v.y, v.z, w.x, w.y, w.z])
}

/// A drag piece at one evaluation.
struct PieceState {
    centre: Vector3<f64>,
    tangent: Vector3<f64>,
    resistance: LinkResistance,
    level: usize,
}

/// World-frame geometry of one evaluation.
struct WorldPose {
    /// Body centre.
    body_centre: Vector3<f64>,
    /// Body axis B e_z.
    body_axis: Vector3<f64>,
    /// Body rotation.
    body_rotation: Matrix3<f64>,
    /// Motor axis (−h B e_z).
    motor_axis: Vector3<f64>,
    /// Joint points (world), N + 1 (the last is the tip).
    points: Vec<Vector3<f64>>,
    /// Link tangents (world).
    tangents: Vec<Vector3<f64>>,
    /// Link frames (world; columns: first joint axis, second, tangent).
    frames: Vec<Matrix3<f64>>,
    /// Joint coordinate axes (world) and their joint index.
    axes: Vec<JointAxis>,
    /// Crank base (world).
    crank_base: Vector3<f64>,
}

impl Assembly {
    /// Validate and assemble `model`; the warnings of [`Model::validate`] are returned too.
    pub fn new(model: &Model) -> Result<(Assembly, Vec<String>)> {
        let warnings = model.validate()?;
        let helix = model.helix();
        let lam_c = helix.centreline_wavelength();
        let law = model.drag.coefficient_set();
        let mu = model.fluid.viscosity;
        let mut pieces = Vec::new();
        if model.crank.drag && model.crank.length > 0.0 {
            let a = model.crank.radius.unwrap_or(model.tail.filament_radius);
            pieces.push(Piece {
                drag: PieceDrag::new(&law, mu, a, helix.wavelength, lam_c, model.crank.length, model.drag.scale)?,
                link: None,
                length: model.crank.length,
                radius: a,
            });
        }
        let radii = model.link_radii();
        let lengths = model.link_lengths();
        for i in 0..model.tail.n_links {
            pieces.push(Piece {
                drag: PieceDrag::new(&law, mu, radii[i], helix.wavelength, lam_c, lengths[i], model.drag.scale)?,
                link: Some(i),
                length: lengths[i],
                radius: radii[i],
            });
        }
        let mut boundaries: Vec<Boundary> = model
            .walls
            .iter()
            .map(|w| {
                let n = Vector3::from(w.normal);
                Boundary::Plane { point: Vector3::from(w.point), normal: n / n.norm(), kind: w.kind }
            })
            .collect();
        if let Some(c) = model.container {
            boundaries.push(Boundary::Cylinder { radius: c.radius });
        }
        let body_resistance = match &model.body {
            BodySpec::Sphere { radius, .. } => sphere_resistance(mu, *radius),
            BodySpec::Resistance { matrix, .. } => SMatrix::<f64, 6, 6>::from_fn(|i, j| matrix[i][j]),
        };
        let link_weights = model.gravity.map(|g| {
            let g = Vector3::from(g);
            let rho = model.tail.density.unwrap_or(model.fluid.density);
            (0..model.tail.n_links)
                .map(|i| (rho - model.fluid.density) * PI * radii[i] * radii[i] * lengths[i] * g)
                .collect()
        });
        let body_free = match model.dof {
            Dof::Fixed => vec![],
            Dof::Axial => vec![2, 5],
            Dof::Free => (0..6).collect(),
        };
        let application = model.drag.resolved().1;
        let free_resistance = pieces
            .iter()
            .map(|p| p.drag.local(&Vector3::zeros(), &[]).map(|local| p.drag.resistance(&local, application)))
            .collect::<std::result::Result<Vec<_>, _>>()
            .expect("no wall without boundaries");
        let assembly = Assembly {
            model: model.clone(),
            chain: Chain::new(model),
            pieces,
            free_resistance,
            boundaries,
            body_resistance,
            springs: spring_laws(model),
            link_weights,
            body_free,
            application,
            drive: model.drive,
            n_joint: model.joint_coordinates(),
            joint_dims: vec![model.tail.joint.coordinates(); model.tail.n_links],
            hydrodynamics: model.hydrodynamics,
            resistance_tolerance: model.solver.resistance_tolerance,
            method: model.solver.method,
            cache: ResistanceCache::default(),
            layout: StateLayout::of_model(model),
            velocity_scale: model.rate_scale(),
            masses: if model.inertia { Some(inertia::MassModel::new(model)?) } else { None },
            velocity_weight: 1.0,
            solve_cache: StateCache::default(),
            balance_cache: StateCache::default(),
        };
        let mut assembly = assembly;
        if assembly.masses.is_some() {
            assembly.velocity_weight = assembly.velocity_error_weight();
        }
        // a rigid tail has no stiff joint block: the cheaper steps of ROS34PW2 win there; without
        // inertia, with walls, the container or gravity `auto` keeps ROS34PW2 (the formula those
        // set-ups have been run with), although the exact joint block is available there too;
        // with inertia RODAS5 wherever the Jacobian is exact (its lightly damped elastic–inertial
        // modes take a W-method with a reused Jacobian 5–8× the steps, docs/simulator.md)
        let free_space = assembly.boundaries.is_empty() && assembly.link_weights.is_none();
        let exact = (assembly.analytic_jacobian_available() && free_space) || assembly.inertial_jacobian_available();
        assembly.method = model.solver.method.resolved(assembly.n_joint > 0 && exact);
        // Refuse a start pose inside the body, and a wall that is too close already at the start.
        if let Err(stop) = assembly.check_start() {
            if stop.status == Status::BodyContact {
                return Err(CoreError::invalid(
                    "tail.start",
                    serde_json::to_string(&model.tail.start).unwrap_or_default(),
                    &format!(
                        "a start pose outside the body ({}); change crank.tilt, crank.length, crank.attachment \
                         or tail.start",
                        stop.message
                    ),
                ));
            }
            return Err(stop.into());
        }
        Ok((assembly, warnings))
    }

    /// The start state can be evaluated: the balance there, or with Stokeslets in free space the
    /// pose (body contact) and the discretisation of the pieces (their number of points) without
    /// the resistance itself, which the first evaluation computes (a steady solve starts
    /// elsewhere).
    fn check_start(&self) -> std::result::Result<(), Stop> {
        let y = self.initial_state();
        if !self.stokeslet_jacobian_available() {
            return self.evaluate_vector(0.0, &y).map(|_| ());
        }
        let kin = self.kinematics(&y)?;
        let pieces = self.stokeslet_pieces(&kin.wp.crank_base, &kin.wp.points, &kin.wp.body_centre);
        crate::stokeslet::discretise(&pieces, &StokesletOptions::default())
            .map(|_| ())
            .map_err(|e| Stop { status: Status::NonFinite, message: format!("Stokeslet resistance failed: {e}") })
    }

    /// Number of Stokeslet resistance computations so far (0 for local hydrodynamics).
    pub fn resistance_evals(&self) -> usize {
        self.cache.evaluations.load(Ordering::Relaxed)
    }

    /// The tail-frame 6n × 6n Stokeslet resistance of the drag pieces at joint coordinates `q`
    /// (cached; see the module docs).
    ///
    /// [`Reuse::Step`] (the integrator's right-hand side): reuse the cached matrix whatever the
    /// distance, so that f is smooth within a step; [`OdeSystem::step_accepted`] refreshes it
    /// between steps. [`Reuse::Tolerance`]: reuse it only within `resistance_tolerance`; a
    /// tolerance of 0 recomputes at every new configuration (the same joint angles again reuse
    /// it; a rigid tail is computed once). [`Reuse::Held`]: the cached matrix in any case.
    fn tail_resistance(&self, q: &[f64], reuse: Reuse) -> std::result::Result<DMatrix<f64>, Stop> {
        let mut entry = self.cache.entry.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(c) = entry.as_ref() {
            let tol = self.resistance_tolerance;
            let close = c.joints.len() == q.len()
                && (q.is_empty()
                    || c.joints == q
                    || match reuse {
                        Reuse::Held => true,
                        Reuse::Exact => false,
                        Reuse::Step => tol > 0.0,
                        Reuse::Tolerance => tol > 0.0 && max_distance(&c.joints, q) < tol,
                    });
            if close {
                return Ok(c.matrix.clone());
            }
        }
        let pose = self.chain.pose(q);
        // the body centre is the origin of the tail frame
        let pieces = self.stokeslet_pieces(&self.chain.attachment, &pose.points, &Vector3::zeros());
        let matrix = piece_resistance(&pieces, self.model.fluid.viscosity, &StokesletOptions::default())
            .map_err(|e| Stop { status: Status::NonFinite, message: format!("Stokeslet resistance failed: {e}") })?;
        self.cache.evaluations.fetch_add(1, Ordering::Relaxed);
        *entry = Some(CachedResistance { joints: q.to_vec(), matrix: matrix.clone() });
        Ok(matrix)
    }

    /// The crank and links as Stokeslet segments (crank from `crank_base` to the first joint,
    /// links between the joint `points`), and the body sphere at `body_centre` when it is coupled.
    fn stokeslet_pieces(
        &self,
        crank_base: &Vector3<f64>,
        points: &[Vector3<f64>],
        body_centre: &Vector3<f64>,
    ) -> Vec<RigidPiece> {
        let mut pieces: Vec<RigidPiece> = self
            .pieces
            .iter()
            .map(|p| {
                let (a, b) = match p.link {
                    None => (*crank_base, points[0]),
                    Some(i) => (points[i], points[i + 1]),
                };
                let c = 0.5 * (a + b);
                let d = b - a;
                RigidPiece::Segment {
                    centre: [c.x, c.y, c.z],
                    direction: [d.x, d.y, d.z],
                    length: p.length,
                    radius: p.radius,
                }
            })
            .collect();
        if self.model.couple_body {
            let c = body_centre;
            pieces.push(RigidPiece::Sphere { centre: [c.x, c.y, c.z], radius: self.model.body.radius() });
        }
        pieces
    }

    /// The world-frame 6n × 6n Stokeslet resistance of the drag pieces at the pose `wp`, with the
    /// plane walls (Ainley image systems) and the coaxial container (nearest tangent-plane
    /// images) of the model. Walls break the rotation invariance that the tail-frame cache relies
    /// on, so this is computed afresh at each new configuration (the last one is kept, and
    /// [`Reuse::Held`] keeps it while the kinematics move).
    fn world_resistance(&self, y: &[f64], wp: &WorldPose, reuse: Reuse) -> std::result::Result<DMatrix<f64>, Stop> {
        let configuration: Vec<f64> = y[self.layout.configuration_range()].to_vec();
        let mut world = self.cache.world.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(c) = world.as_ref() {
            if c.configuration == configuration
                || (reuse == Reuse::Held && c.configuration.len() == configuration.len())
            {
                return Ok(c.matrix.clone());
            }
        }
        let pieces = self.stokeslet_pieces(&wp.crank_base, &wp.points, &wp.body_centre);
        let options = StokesletOptions {
            walls: self.model.walls.iter().map(|w| StokesWall { point: w.point, normal: w.normal }).collect(),
            cylinder: self.model.container.as_ref().map(|c| CoaxialCylinder {
                axis_point: [0.0, 0.0, 0.0],
                axis: [0.0, 0.0, 1.0],
                radius: c.radius,
            }),
            ..StokesletOptions::default()
        };
        let matrix = piece_resistance(&pieces, self.model.fluid.viscosity, &options).map_err(|e| Stop {
            status: Status::WallContact,
            message: format!("Stokeslet resistance with walls failed: {e}"),
        })?;
        self.cache.evaluations.fetch_add(1, Ordering::Relaxed);
        *world = Some(CachedWorld { configuration, matrix: matrix.clone() });
        Ok(matrix)
    }

    /// The rotation from the tail frame to the world, G = B·Rz(−hθ).
    fn tail_rotation(&self, y: &[f64], wp: &WorldPose) -> Matrix3<f64> {
        wp.body_rotation * rot_z(-self.chain.hand * y[self.layout.motor()])
    }

    /// Whether the transient's right-hand side extrapolates the resistance with walls or the
    /// container ([`Assembly::extrapolated_world`]): ROS34PW2 (a W-method) and a positive
    /// `solver.resistance_tolerance`, without inertia.
    fn extrapolates(&self) -> bool {
        (!self.model.walls.is_empty() || self.model.container.is_some())
            && self.method == IntegratorMethod::Ros34pw2
            && self.resistance_tolerance > 0.0
            && self.masses.is_none()
    }

    /// The world-frame resistance with walls or the container for the integrator's stages: the
    /// exact ones of the last accepted steps ([`OdeSystem::step_accepted`]), in the tail frame
    /// R̂ = Gᵀ R G, extrapolated to `time` by the polynomial through them (cubic through the last
    /// four: error O(h⁴)), turned back with this state's G. R̂ changes only as the tail moves
    /// relative to the walls (and with the joints), slowly and smoothly. The first call of a run,
    /// and a time before the last accepted step or more than [`EXTRAPOLATION_MAX_INTERVAL`] × a
    /// period/8 (the longest step) after it, compute it.
    fn extrapolated_world(&self, time: f64, y: &[f64], wp: &WorldPose) -> std::result::Result<DMatrix<f64>, Stop> {
        let g = self.tail_rotation(y, wp);
        if let Some(r_tail) = self.extrapolated_tail(time) {
            return Ok(rotate_blocks(&r_tail, &g));
        }
        let r = self.world_resistance(y, wp, Reuse::Exact)?;
        self.record_history(time, &r, &g);
        Ok(r)
    }

    /// The tail-frame resistance at `time` by the polynomial through the kept ones; `None`
    /// without them or outside the span after the last ([`Assembly::extrapolated_world`]).
    fn extrapolated_tail(&self, time: f64) -> Option<DMatrix<f64>> {
        let history = self.cache.history.lock().unwrap_or_else(|p| p.into_inner());
        // a few steps on from the last accepted one at most (a run that starts over computes afresh)
        let span = EXTRAPOLATION_MAX_INTERVAL as f64 * self.model.period() / 8.0;
        if !history.last().is_some_and(|(t, _)| time >= *t && time <= *t + span) {
            return None;
        }
        let mut r_tail = DMatrix::<f64>::zeros(history[0].1.nrows(), history[0].1.ncols());
        for (i, (ti, ri)) in history.iter().enumerate() {
            let w: f64 = history
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, (tj, _))| (time - tj) / (ti - tj))
                .product();
            r_tail += ri * w;
        }
        Some(r_tail)
    }

    /// Keeps the world resistance `r` at `time` (tail rotation `g`) for the extrapolation.
    fn record_history(&self, time: f64, r: &DMatrix<f64>, g: &Matrix3<f64>) {
        let mut history = self.cache.history.lock().unwrap_or_else(|p| p.into_inner());
        let r_tail = rotate_blocks(r, &g.transpose());
        if history.last().is_some_and(|(t, _)| *t >= time) {
            history.retain(|(t, _)| *t < time);
        }
        history.push((time, r_tail));
        if history.len() > EXTRAPOLATION_NODES {
            history.remove(0);
        }
    }

    /// Number of joint coordinates.
    pub fn joint_coordinates(&self) -> usize {
        self.n_joint
    }

    /// The layout of the state vector.
    pub fn layout(&self) -> StateLayout {
        self.layout
    }

    /// The velocity slots of the state hold the generalized velocities divided by this, |ω| of
    /// the model [rad/s] ([`StateLayout`]).
    pub fn velocity_scale(&self) -> f64 {
        self.velocity_scale
    }

    /// The free body directions, in the order of the body rates (0..6: U_x, U_y, U_z, Ω_x, Ω_y,
    /// Ω_z).
    pub fn body_free_directions(&self) -> &[usize] {
        &self.body_free
    }

    /// The start state: body at the origin with identity orientation, θ = 0, start joint angles.
    /// With inertia the chain starts at rest relative to the motor (body and joint rates 0).
    pub fn initial_state(&self) -> Vec<f64> {
        State {
            time: 0.0,
            body_position: [0.0; 3],
            body_orientation: [1.0, 0.0, 0.0, 0.0],
            motor_angle: 0.0,
            joint_angles: if self.model.tail.joint == JointKind::Locked { vec![] } else { self.model.start_angles() },
        }
        .to_vector_in(&self.layout)
    }

    fn world_pose(&self, y: &[f64]) -> WorldPose {
        self.world_pose_in(y, KinematicsBuffers::default())
    }

    /// [`Assembly::world_pose`] in the vectors of `buffers`.
    fn world_pose_in(&self, y: &[f64], buffers: KinematicsBuffers) -> WorldPose {
        let l = &self.layout;
        let p = &y[l.position()];
        let x = Vector3::new(p[0], p[1], p[2]);
        let q = &y[l.orientation()];
        let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        let qn = [q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm];
        let b = quaternion_matrix(&qn);
        let h = self.chain.hand;
        let g = b * rot_z(-h * y[l.motor()]);
        let KinematicsBuffers { points, frames, axes, mut tangents, .. } = buffers;
        let mut pose = ChainPose { points, frames, axes };
        self.chain.pose_into(&y[l.joints()], &g, &x, &mut pose);
        tangents.clear();
        tangents.extend(pose.frames.iter().map(|f| f.column(2).into_owned()));
        WorldPose {
            body_centre: x,
            body_axis: b.column(2).into_owned(),
            body_rotation: b,
            motor_axis: -h * b.column(2).into_owned(),
            points: pose.points,
            tangents,
            frames: pose.frames,
            axes: pose.axes,
            crank_base: x + g * self.chain.attachment,
        }
    }

    /// The full balance at (t, y) by the dense solve of the composite resistance (O(N²) assembly,
    /// O(N³) Cholesky), the path the Stokeslet resistance always takes: the reference that the
    /// O(N) recursion of [`Assembly::evaluate_vector`] is tested against.
    pub fn evaluate_dense(&self, time: f64, y: &[f64]) -> std::result::Result<Evaluation, Stop> {
        let mut rates = vec![0.0; y.len()];
        let e = self.balance(time, y, None, Reuse::Tolerance, &mut rates, true, Solver::Dense)?;
        Ok(e.expect("read-out requested"))
    }

    /// q̇ at (t, y) and the full balance.
    pub fn evaluate_vector(&self, time: f64, y: &[f64]) -> std::result::Result<Evaluation, Stop> {
        let mut rates = vec![0.0; y.len()];
        let e = self.balance(time, y, None, Reuse::Tolerance, &mut rates, true, Solver::Recursive)?;
        Ok(e.expect("read-out requested"))
    }

    /// [`Assembly::evaluate_vector`] at an output of a transient, (t, y) on the trajectory
    /// between the last accepted step and the next: with walls or the container and the
    /// resistance extrapolated ([`Assembly::extrapolated_world`]) the read-out takes the
    /// integrator's resistance instead of computing one; otherwise the same.
    pub fn evaluate_output(&self, time: f64, y: &[f64]) -> std::result::Result<Evaluation, Stop> {
        let reuse = if self.extrapolates() { Reuse::Step } else { Reuse::Tolerance };
        let mut rates = vec![0.0; y.len()];
        let e = self.balance(time, y, None, reuse, &mut rates, true, Solver::Recursive)?;
        Ok(e.expect("read-out requested"))
    }

    /// Whether [`Assembly::joint_jacobian`] is exact for this model: local drag (walls, the
    /// container and gravity included) without inertia.
    pub fn analytic_jacobian_available(&self) -> bool {
        self.masses.is_none() && self.hydrodynamics == Hydrodynamics::Local
    }

    /// Whether [`Assembly::joint_jacobian`] gives the exact joint Jacobian of the Stokeslet
    /// balance: free space (no walls, no container), no inertia.
    pub fn stokeslet_jacobian_available(&self) -> bool {
        self.masses.is_none()
            && self.hydrodynamics == Hydrodynamics::Stokeslet
            && self.model.walls.is_empty()
            && self.model.container.is_none()
    }

    /// The exact Jacobian ∂q̇/∂q of the state rates in the joint columns (every row), written into
    /// `jacobian` (n × n, zeroed by the caller); `None` when it is not available for this model
    /// ([`Assembly::analytic_jacobian_available`], [`Assembly::stokeslet_jacobian_available`]).
    /// Local drag: one balance plus O(N²) work and one back-substitution per column, instead of
    /// one balance per column by finite differences. Stokeslets: see
    /// [`Assembly::stokeslet_joint_jacobian`].
    pub fn joint_jacobian(
        &self,
        time: f64,
        y: &[f64],
        jacobian: &mut DMatrix<f64>,
    ) -> Option<std::result::Result<(), Stop>> {
        if self.stokeslet_jacobian_available() {
            return Some(self.stokeslet_joint_jacobian(time, y, jacobian));
        }
        if !self.analytic_jacobian_available() {
            return None;
        }
        if let Some(parts) = self.balance_cache.take(time, y) {
            let BalanceParts { kin, terms, solution } = &parts;
            return Some(self.fill_joint_jacobian(time, y, kin, terms, solution, jacobian));
        }
        let mut rates = vec![0.0; y.len()];
        Some(self.balance(time, y, Some(jacobian), Reuse::Step, &mut rates, false, Solver::Recursive).map(|_| ()))
    }

    /// The joint Jacobian of the Stokeslet balance in free space, exact: with the resistance R at
    /// exactly this configuration (one resistance, unless it is the cached one), q̇ = F(q, R(q))
    /// and ∂q̇/∂q_c = ∂F/∂q_c at R held + ∂F/∂R · ∂R/∂q_c.
    /// - R held (the kinematics J, the projection Jᵀ R J, the springs): central differences of the
    ///   balance with the tail-frame R held fixed ([`Reuse::Held`]; no resistance computed);
    /// - R's own change: M̃ ∂u = −Jᵀ (G ∂R_tail Gᵀ) J u, with (∂R_tail/∂q_c)(Gᵀ J u) from the
    ///   resistance's analytic derivative ([`crate::stokeslet::piece_resistance_derivative`]: the
    ///   links outboard of the coordinate's joint turn about its axis), one solve with the factor of
    ///   the balance per column.
    ///
    /// Every row of the joint columns is written into `jac` (n × n, zeroed by the caller).
    pub fn stokeslet_joint_jacobian(
        &self,
        time: f64,
        y: &[f64],
        jac: &mut DMatrix<f64>,
    ) -> std::result::Result<(), Stop> {
        self.stokeslet_jacobians(time, y, jac, None)
    }

    /// [`Assembly::stokeslet_joint_jacobian`] into `jac` and, with `held`, its part with the
    /// resistance held ([`Assembly::held_joint_jacobian`] at this state) into `held` (both n × n,
    /// zeroed by the caller).
    pub fn stokeslet_jacobians(
        &self,
        time: f64,
        y: &[f64],
        jac: &mut DMatrix<f64>,
        held_part: Option<&mut DMatrix<f64>>,
    ) -> std::result::Result<(), Stop> {
        if !y.iter().all(|v| v.is_finite()) {
            return Err(Stop { status: Status::NonFinite, message: format!("non-finite state at t = {time}") });
        }
        let kin = self.kinematics(y)?;
        let terms = self.level_terms(&kin);
        let law = self.drive.law_at(time);
        let held = match law {
            DriveLaw::Rate(w) => w,
            DriveLaw::Torque { .. } => 0.0,
        };
        let mut solution = self.solve_dense(time, y, &kin, &terms, held, Reuse::Exact)?;
        if let DriveLaw::Torque { torque, damping } = law {
            self.free_motor(time, &mut solution, torque, damping)?;
        }
        let layout = self.layout;
        // 1. R held: the one of y, just computed
        self.held_joint_jacobian(time, y, jac, false)?;
        if let Some(part) = held_part {
            part.copy_from(jac);
        }
        // 2. R's own change, in the tail frame
        let Some((jmat, _)) = solution.coupled.as_ref() else {
            return Err(Stop { status: Status::NonFinite, message: "no Stokeslet resistance in the balance".into() });
        };
        let g = kin.wp.body_rotation * rot_z(-self.chain.hand * y[layout.motor()]);
        let v_world = jmat * &solution.u;
        let mut v_tail = vec![0.0; v_world.len()];
        for k in 0..v_world.len() / 3 {
            let w = g.transpose() * Vector3::new(v_world[3 * k], v_world[3 * k + 1], v_world[3 * k + 2]);
            v_tail[3 * k..3 * k + 3].copy_from_slice(w.as_slice());
        }
        let pose = self.chain.pose(&y[layout.joints()]);
        let pieces = self.stokeslet_pieces(&self.chain.attachment, &pose.points, &Vector3::zeros());
        let rotations: Vec<PieceRotation> = pose
            .axes
            .iter()
            .map(|ax| PieceRotation {
                axis: ax.axis.into(),
                point: pose.points[ax.joint].into(),
                moved: (0..pieces.len())
                    .map(|k| self.pieces.get(k).and_then(|p| p.link).is_some_and(|i| i >= ax.joint))
                    .collect(),
            })
            .collect();
        let dr = piece_resistance_derivative(
            &pieces,
            self.model.fluid.viscosity,
            &StokesletOptions::default(),
            &v_tail,
            &rotations,
        )
        .map_err(|e| Stop {
            status: Status::NonFinite,
            message: format!("Stokeslet resistance derivative failed: {e}"),
        })?;
        let nb = self.body_free.len();
        let n_act = jmat.ncols();
        let free = |i: usize| if i < nb { i } else { i + 1 };
        let mut rhs = DVector::<f64>::zeros(n_act - 1);
        let mut col = DVector::<f64>::zeros(n_act - 1);
        let mut d_world = DVector::<f64>::zeros(v_world.len());
        for (c, slot) in layout.joints().enumerate() {
            for k in 0..d_world.len() / 3 {
                let w = g * Vector3::new(dr[c][3 * k], dr[c][3 * k + 1], dr[c][3 * k + 2]);
                d_world.rows_mut(3 * k, 3).copy_from(&w);
            }
            let generalized = jmat.transpose() * &d_world;
            for i in 0..n_act - 1 {
                rhs[i] = -generalized[free(i)];
            }
            let Some(motor_rate) = solution.solve_with_motor(&rhs, -generalized[nb], nb, &mut col) else {
                return Err(Stop {
                    status: Status::NonFinite,
                    message: format!("singular resistance matrix at t = {time}"),
                });
            };
            self.add_rate_column(y, slot, &col, motor_rate, jac);
        }
        Ok(())
    }

    /// Adds to column `slot` of the state-rate Jacobian the rates of a change `col` of the free
    /// generalized velocities (body rates, then the joints) and `motor_rate` of the motor's.
    fn add_rate_column(&self, y: &[f64], slot: usize, col: &DVector<f64>, motor_rate: f64, jac: &mut DMatrix<f64>) {
        let layout = &self.layout;
        let nb = self.body_free.len();
        jac[(layout.motor(), slot)] += motor_rate;
        for (i, row) in layout.joints().enumerate() {
            jac[(row, slot)] += col[nb + i];
        }
        let quat = &y[layout.orientation()];
        let (qw, qv) = (quat[0], Vector3::new(quat[1], quat[2], quat[3]));
        let (pos, ori) = (layout.position(), layout.orientation());
        for (a, &bc) in self.body_free.iter().enumerate() {
            if bc < 3 {
                jac[(pos.start + bc, slot)] += col[a];
            } else {
                let ek = Vector3::ith(bc - 3, 1.0);
                jac[(ori.start, slot)] += -0.5 * ek.dot(&qv) * col[a];
                let dv = 0.5 * (qw * ek + ek.cross(&qv)) * col[a];
                jac[(ori.start + 1, slot)] += dv.x;
                jac[(ori.start + 2, slot)] += dv.y;
                jac[(ori.start + 3, slot)] += dv.z;
            }
        }
    }

    /// The joint columns of the state-rate Jacobian with the Stokeslet resistance held (walls or
    /// the container: the world-frame matrix; free space: the tail-frame one), by central
    /// differences of the balance: every other dependence on the joints is in it, the
    /// resistance's own change is not. With `at_state` the resistance held is the one of `y`
    /// (computed unless it is the cached one): an approximate Jacobian for the W-method
    /// (ROS34PW2) at no resistance beyond the one of the state; else the last one computed
    /// ([`Assembly::held_rates`]).
    pub fn held_joint_jacobian(
        &self,
        time: f64,
        y: &[f64],
        jac: &mut DMatrix<f64>,
        at_state: bool,
    ) -> std::result::Result<(), Stop> {
        if at_state {
            let mut f0 = vec![0.0; y.len()];
            self.balance(time, y, None, Reuse::Exact, &mut f0, false, Solver::Dense)?;
        }
        let (mut yp, mut fp, mut fm) = (y.to_vec(), vec![0.0; y.len()], vec![0.0; y.len()]);
        for slot in self.layout.joints() {
            let h = HELD_STEP * y[slot].abs().max(1.0);
            yp[slot] = y[slot] + h;
            let plus = yp[slot];
            self.balance(time, &yp, None, Reuse::Held, &mut fp, false, Solver::Dense)?;
            yp[slot] = y[slot] - h;
            let span = plus - yp[slot];
            self.balance(time, &yp, None, Reuse::Held, &mut fm, false, Solver::Dense)?;
            yp[slot] = y[slot];
            for r in 0..y.len() {
                jac[(r, slot)] = (fp[r] - fm[r]) / span;
            }
        }
        Ok(())
    }

    /// The free block M_ff of the composite resistance at `y` (rows and columns: the free body
    /// coordinates, then the joint coordinates; symmetric positive definite), where
    /// [`Assembly::joint_jacobian`] is available, else `None`. With a torque or motor drive the
    /// motor is free too: its row and column follow the body's, with the slope c of the drive's
    /// line added on the diagonal (after any ramp).
    pub fn free_resistance(&self, y: &[f64]) -> Option<std::result::Result<DMatrix<f64>, Stop>> {
        if !self.analytic_jacobian_available() {
            return None;
        }
        let assemble = || {
            let kin = self.kinematics(y)?;
            let terms = self.level_terms(&kin);
            Ok(self.free_resistance_of(&kin, &terms))
        };
        Some(assemble())
    }

    /// The state rates (into `rates`), [`Assembly::joint_jacobian`] (into `jacobian`) and
    /// [`Assembly::free_resistance`] (returned) at `y`, from one kinematics.
    pub fn joint_linearization(
        &self,
        time: f64,
        y: &[f64],
        jacobian: &mut DMatrix<f64>,
        rates: &mut [f64],
    ) -> Option<std::result::Result<DMatrix<f64>, Stop>> {
        if !self.analytic_jacobian_available() {
            return None;
        }
        let mut linearize = || {
            if !y.iter().all(|v| v.is_finite()) {
                return Err(Stop { status: Status::NonFinite, message: format!("non-finite state at t = {time}") });
            }
            let kin = self.kinematics(y)?;
            let terms = self.level_terms(&kin);
            self.solve_at(time, y, &kin, &terms, Some(jacobian), Reuse::Step, rates, Solver::Recursive)?;
            Ok(self.free_resistance_of(&kin, &terms))
        };
        Some(linearize())
    }

    /// M_ff of [`Assembly::free_resistance`] for the kinematics and level terms of one state.
    fn free_resistance_of(&self, kin: &Kinematics, terms: &LevelTerms) -> DMatrix<f64> {
        let composite = suffix_sums(&terms.resistance);
        let nb = self.body_free.len();
        let motor_free = self.drive.torque_driven();
        let free: Vec<usize> = (0..kin.cols.len()).filter(|&a| a != nb || motor_free).collect();
        let mut mat = DMatrix::<f64>::zeros(free.len(), free.len());
        for (j, &b) in free.iter().enumerate() {
            let wb = composite[kin.cols[b].level] * kin.xi[b];
            for (i, &a) in free.iter().enumerate().take(j + 1) {
                let value = kin.xi[a].dot(&wb);
                mat[(i, j)] = value;
                mat[(j, i)] = value;
            }
        }
        if let Some(r_world) = self.body_world(&kin.wp) {
            for (a, &ca) in self.body_free.iter().enumerate() {
                for (b, &cb) in self.body_free.iter().enumerate() {
                    mat[(a, b)] += r_world[(ca, cb)];
                }
            }
        }
        if let DriveLaw::Torque { damping, .. } = self.drive.law_at(f64::INFINITY) {
            mat[(nb, nb)] += damping;
        }
        mat
    }

    /// The balance at (t, y): q̇ into `dydt`, with `readout` the forces and torques too, and with
    /// `jacobian` the exact joint Jacobian where it is available.
    ///
    /// Every generalized coordinate a has a twist ξ_a = (v_X, ω) at the body centre X (a body
    /// translation e: (e, 0); a body rotation or the motor: (0, e); a joint axis e through p:
    /// (e × (X − p), e)), and a level ℓ_a: 0 for the body and the motor, j + 1 for the
    /// coordinates of joint j. Piece k (crank: level 0, link i: level i + 1) moves with the
    /// coordinates of level ≤ its own, and its resistance about X is R_k^X = Sᵀ R_k S with
    /// S(v_X, ω) = (v_X + ω × r_k, ω), r_k = c_k − X. With local drag the balance is solved by
    /// the articulated-resistance recursion of [`crate::multibody`] in O(N); the Stokeslet
    /// resistance couples all pieces and is solved densely ([`Assembly::evaluate_dense`]).
    fn balance(
        &self,
        time: f64,
        y: &[f64],
        jacobian: Option<&mut DMatrix<f64>>,
        reuse: Reuse,
        dydt: &mut [f64],
        readout: bool,
        solver: Solver,
    ) -> std::result::Result<Option<Evaluation>, Stop> {
        self.balance_keeping(time, y, jacobian, reuse, dydt, readout, solver, false)
    }

    /// [`Assembly::balance`]; with `keep` (the integrator's rates at a point where it takes its
    /// next Jacobian) its parts are kept for that Jacobian ([`Assembly::joint_jacobian`], with
    /// inertia [`Assembly::inertial_jacobian`]).
    #[allow(clippy::too_many_arguments)]
    fn balance_keeping(
        &self,
        time: f64,
        y: &[f64],
        jacobian: Option<&mut DMatrix<f64>>,
        reuse: Reuse,
        dydt: &mut [f64],
        readout: bool,
        solver: Solver,
        keep: bool,
    ) -> std::result::Result<Option<Evaluation>, Stop> {
        if self.masses.is_some() {
            return self.balance_inertial(time, y, dydt, readout, keep);
        }
        if !y.iter().all(|v| v.is_finite()) {
            return Err(Stop { status: Status::NonFinite, message: format!("non-finite state at t = {time}") });
        }
        let kin = self.kinematics(y)?;
        let terms = self.level_terms(&kin);
        let keep = keep
            && jacobian.is_none()
            && !readout
            && reuse == Reuse::Step
            && solver == Solver::Recursive
            && self.analytic_jacobian_available();
        let (solution, omega) = self.solve_at(time, y, &kin, &terms, jacobian, reuse, dydt, solver)?;
        if keep {
            self.balance_cache.store(time, y, BalanceParts { kin, terms, solution });
            return Ok(None);
        }
        if !readout {
            return Ok(None);
        }
        self.read_out(time, &kin, &solution, omega, dydt).map(Some)
    }

    /// The balance at (t, y) for its kinematics: the solution and the motor rate, q̇ into `dydt`,
    /// and with `jacobian` the exact joint Jacobian where it is available.
    #[allow(clippy::too_many_arguments)]
    fn solve_at(
        &self,
        time: f64,
        y: &[f64],
        kin: &Kinematics,
        terms: &LevelTerms,
        jacobian: Option<&mut DMatrix<f64>>,
        reuse: Reuse,
        dydt: &mut [f64],
        solver: Solver,
    ) -> std::result::Result<(Solution, f64), Stop> {
        let law = self.drive.law_at(time);
        let held = match law {
            DriveLaw::Rate(w) => w,
            DriveLaw::Torque { .. } => 0.0,
        };
        let solver = if self.hydrodynamics == Hydrodynamics::Stokeslet { Solver::Dense } else { solver };
        let mut solution = match solver {
            Solver::Recursive => self.solve_recursive(time, y, kin, terms, held)?,
            Solver::Dense => self.solve_dense(time, y, kin, terms, held, reuse)?,
        };
        let omega = match law {
            DriveLaw::Rate(w) => w,
            DriveLaw::Torque { torque, damping } => self.free_motor(time, &mut solution, torque, damping)?,
        };
        if let (Some(jac), true) = (jacobian, self.analytic_jacobian_available()) {
            self.fill_joint_jacobian(time, y, kin, terms, &solution, jac)?;
        }
        self.state_rates(time, y, &solution.u, omega, dydt)?;
        Ok((solution, omega))
    }

    /// Kinematics of one evaluation: the world pose, the generalized coordinates' twists and
    /// levels, and every drag piece with its local resistance (walls included).
    fn kinematics(&self, y: &[f64]) -> std::result::Result<Kinematics, Stop> {
        let mut buffers = KinematicsBuffers::spare();
        let (mut cols, mut xi, mut states) =
            (std::mem::take(&mut buffers.cols), std::mem::take(&mut buffers.xi), std::mem::take(&mut buffers.states));
        cols.clear();
        xi.clear();
        states.clear();
        let wp = self.world_pose_in(y, buffers);
        self.check_body_contact(&wp)?;
        let x = wp.body_centre;
        for &c in &self.body_free {
            cols.push(if c < 3 {
                Column { v: Vector3::ith(c, 1.0), w: Vector3::zeros(), level: 0 }
            } else {
                Column { v: Vector3::zeros(), w: Vector3::ith(c - 3, 1.0), level: 0 }
            });
        }
        cols.push(Column { v: Vector3::zeros(), w: wp.motor_axis, level: 0 });
        for JointAxis { axis, joint } in &wp.axes {
            cols.push(Column { v: axis.cross(&(x - wp.points[*joint])), w: *axis, level: joint + 1 });
        }
        xi.extend(cols.iter().map(Column::spatial));
        let stokeslet = self.hydrodynamics == Hydrodynamics::Stokeslet;
        for (piece, free) in self.pieces.iter().zip(&self.free_resistance) {
            let (centre, tangent, lv) = match piece.link {
                None => (0.5 * (wp.crank_base + wp.points[0]), (wp.points[0] - wp.crank_base).normalize(), 0),
                Some(i) => (0.5 * (wp.points[i] + wp.points[i + 1]), wp.tangents[i], i + 1),
            };
            let r = if stokeslet {
                LinkResistance { force_isotropic: 0.0, force_axial: 0.0, moment_isotropic: 0.0, moment_axial: 0.0 }
            } else if self.boundaries.is_empty() {
                *free
            } else {
                let local = piece.drag.local(&centre, &self.boundaries).map_err(|c| Stop {
                    status: Status::WallContact,
                    message: format!(
                        "{} ({})",
                        c.message,
                        piece.link.map_or("crank".to_string(), |i| format!("link {i}"))
                    ),
                })?;
                piece.drag.resistance(&local, self.application)
            };
            states.push(PieceState { centre, tangent, resistance: r, level: lv });
        }
        Ok(Kinematics { wp, cols, xi, states })
    }

    /// Adds to `wrench` every level's local drag wrench about X, its pieces moving with the
    /// level's twist in `twists`: Σ R_k V_ℓ without forming the level resistances (local drag).
    fn add_level_drag(&self, kin: &Kinematics, twists: &[Twist], wrench: &mut [Wrench]) {
        debug_assert_eq!(self.hydrodynamics, Hydrodynamics::Local);
        for s in &kin.states {
            let rel = s.centre - kin.wp.body_centre;
            wrench[s.level] += piece_wrench(&s.resistance, &s.tangent, &rel, &twists[s.level]);
        }
    }

    /// Subtracts from `wrench` every level's net weight wrench about X (nothing without
    /// gravity): [`Assembly::level_terms`]' weights without the resistances.
    fn subtract_level_weights(&self, kin: &Kinematics, wrench: &mut [Wrench]) {
        if let Some(weights) = &self.link_weights {
            for (k, s) in kin.states.iter().enumerate() {
                if let Some(i) = self.pieces[k].link {
                    wrench[s.level] -= force_wrench(&weights[i], &(s.centre - kin.wp.body_centre));
                }
            }
        }
    }

    /// Per level (crank, then link by link) the local resistance about X (zero with Stokeslets)
    /// and the net weight wrench about X.
    fn level_terms(&self, kin: &Kinematics) -> LevelTerms {
        let levels = self.chain.n_links() + 1;
        let mut terms = LevelTerms::buffers(levels);
        let LevelTerms { resistance, weight } = &mut terms;
        let local = self.hydrodynamics == Hydrodynamics::Local;
        // every level is written before anything is added to it: the levels below `next` are
        // (the pieces come in level order, one a level: the crank on level 0, link i on i + 1)
        let mut next = 0;
        for (k, s) in kin.states.iter().enumerate() {
            let rel = s.centre - kin.wp.body_centre;
            let weight_wrench = match (&self.link_weights, self.pieces[k].link) {
                (Some(weights), Some(i)) => force_wrench(&weights[i], &rel),
                _ => Wrench::zeros(),
            };
            if s.level < next {
                // a level written already: add to it
                if local {
                    add_piece_resistance_about(&mut resistance[s.level], &s.resistance, &s.tangent, &rel);
                }
                weight[s.level] += weight_wrench;
                continue;
            }
            for l in next..s.level {
                resistance[l].fill(0.0);
                weight[l].fill(0.0);
            }
            next = s.level + 1;
            if local {
                set_piece_resistance_about(&mut resistance[s.level], &s.resistance, &s.tangent, &rel);
            } else {
                resistance[s.level].fill(0.0);
            }
            weight[s.level] = weight_wrench;
        }
        for l in next..levels {
            resistance[l].fill(0.0);
            weight[l].fill(0.0);
        }
        terms
    }

    /// The body's resistance in world axes about its centre, when it has free directions.
    fn body_world(&self, wp: &WorldPose) -> Option<Resistance> {
        (!self.body_free.is_empty()).then(|| {
            let b = wp.body_rotation;
            let mut rot6 = Resistance::zeros();
            rot6.fixed_view_mut::<3, 3>(0, 0).copy_from(&b);
            rot6.fixed_view_mut::<3, 3>(3, 3).copy_from(&b);
            rot6 * self.body_resistance * rot6.transpose()
        })
    }

    /// The rate of a free motor (torque and motor drives) from the solution with the motor held
    /// (`solution`, θ̇ = 0): the unit solution u₁ and T₁ with the same factor, θ̇ = (T_d − T₀)/(T₁ + c)
    /// on the drive's line T = `torque` − `damping` θ̇ (see [`FreeMotor`]); `solution` becomes the
    /// solution at that rate. Returns θ̇ [rad/s].
    fn free_motor(
        &self,
        time: f64,
        solution: &mut Solution,
        torque: f64,
        damping: f64,
    ) -> std::result::Result<f64, Stop> {
        let nb = self.body_free.len();
        let n_act = solution.u.len();
        let singular = || Stop {
            status: Status::NonFinite,
            message: format!("singular resistance of the free motor at t = {time}"),
        };
        let mut unit = DVector::<f64>::zeros(n_act);
        unit[nb] = 1.0;
        let resistance = match (&solution.factor, &solution.motor_column) {
            (FreeFactor::Recursive(chain), _) => {
                let motion = chain.unit_motor();
                unit.rows_mut(0, nb).copy_from_slice(&motion.body_rates);
                unit.rows_mut(nb + 1, n_act - nb - 1).copy_from_slice(&motion.joint_rates);
                motion.motor_torque
            }
            (_, Some(column)) => {
                let nf = n_act - 1;
                let free = |i: usize| if i < nb { i } else { i + 1 };
                let rhs = DVector::<f64>::from_fn(nf, |i, _| -column[free(i)]);
                let mut x = DVector::<f64>::zeros(nf);
                if !solution.solve_free(&rhs, nb, &mut x) {
                    return Err(singular());
                }
                for i in 0..nf {
                    unit[free(i)] = x[i];
                }
                (0..n_act).map(|b| column[b] * unit[b]).sum()
            }
            (_, None) => return Err(singular()),
        };
        let rate = (torque - solution.motor_torque) / (resistance + damping);
        if !(resistance > 0.0 && rate.is_finite() && unit.iter().all(|v| v.is_finite())) {
            return Err(singular());
        }
        solution.u.axpy(rate, &unit, 1.0);
        solution.motor_torque += rate * resistance;
        solution.motor = Some(FreeMotor { unit, resistance, damping });
        Ok(rate)
    }

    /// The O(N) solve by the articulated-resistance recursion (local drag).
    fn solve_recursive(
        &self,
        time: f64,
        y: &[f64],
        kin: &Kinematics,
        terms: &LevelTerms,
        omega: f64,
    ) -> std::result::Result<Solution, Stop> {
        let nb = self.body_free.len();
        thread_local! {
            /// The spring torques of the last solve on this thread (reused).
            static SCRATCH: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        let mut springs = SCRATCH.with(|s| std::mem::take(&mut *s.borrow_mut()));
        let chain = MultibodyChain {
            levels: &terms.resistance,
            joint_dims: &self.joint_dims,
            coordinates: &kin.xi[nb + 1..],
            body: self.body_world(&kin.wp).unwrap_or_else(Resistance::zeros),
            body_free: &self.body_free,
            motor: kin.xi[nb],
        };
        let singular =
            || Stop { status: Status::NonFinite, message: format!("singular resistance matrix at t = {time}") };
        let factor = RecycledFactor::new(&chain);
        let q = &y[self.layout.joints()];
        springs.clear();
        springs.extend(self.springs.iter().enumerate().map(|(j, law)| law.torque(q[j])));
        let bias: Vec<Wrench> = match self.link_weights {
            Some(_) => terms.weight.iter().map(|w| -w).collect(),
            None => Vec::new(),
        };
        let body = [0.0; 6];
        let loads = Loads {
            motor_rate: omega,
            joint: &springs,
            body: &body[..nb],
            bias: self.link_weights.as_ref().map(|_| bias.as_slice()),
        };
        let mut u = DVector::<f64>::zeros(nb + 1 + self.n_joint);
        let motor_torque = factor.as_ref().map(|f| {
            let (body_rates, rest) = u.as_mut_slice().split_at_mut(nb);
            f.solve_into(&loads, body_rates, &mut rest[1..])
        });
        SCRATCH.with(|s| *s.borrow_mut() = springs);
        let (factor, motor_torque) = (factor.ok_or_else(singular)?, motor_torque.unwrap_or_default());
        u[nb] = omega;
        Ok(Solution {
            u,
            motor_torque,
            motor_column: None,
            motor: None,
            coupled: None,
            factor: FreeFactor::Recursive(factor),
            inertial: None,
        })
    }

    /// The dense solve: the composite resistance M (O(N²)) and its Cholesky factor (O(N³)); the
    /// path of the Stokeslet resistance, and the reference of the recursion.
    fn solve_dense(
        &self,
        time: f64,
        y: &[f64],
        kin: &Kinematics,
        terms: &LevelTerms,
        omega: f64,
        reuse: Reuse,
    ) -> std::result::Result<Solution, Stop> {
        let (cols, xi) = (&kin.cols, &kin.xi);
        let nb = self.body_free.len();
        let n_act = cols.len();
        let theta_col = nb;
        let stokeslet = self.hydrodynamics == Hydrodynamics::Stokeslet;
        let mut mat = DMatrix::<f64>::zeros(n_act, n_act);
        let mut q_gen = DVector::<f64>::zeros(n_act);
        // Composite resistances C_L = Σ_{level ≥ L} R_ℓ and composite weights, one backward sweep.
        let composite = suffix_sums(&terms.resistance);
        let weight = suffix_sums(&terms.weight);
        for b in 0..n_act {
            let xb = xi[b];
            if !stokeslet {
                let wb = composite[cols[b].level] * xb;
                for a in 0..=b {
                    let value = xi[a].dot(&wb);
                    mat[(a, b)] = value;
                    mat[(b, a)] = value;
                }
            }
            if self.link_weights.is_some() {
                q_gen[b] += xb.dot(&weight[cols[b].level]);
            }
        }
        let coupled = if stokeslet { Some(self.add_stokeslet(time, y, kin, reuse, &mut mat)?) } else { None };
        if let Some(r_world) = &self.body_world(&kin.wp) {
            if !(stokeslet && self.model.couple_body) {
                for (a, &ca) in self.body_free.iter().enumerate() {
                    for (bb, &cb) in self.body_free.iter().enumerate() {
                        mat[(a, bb)] += r_world[(ca, cb)];
                    }
                }
            }
        }
        let joints = &y[self.layout.joints()];
        for (j, law) in self.springs.iter().enumerate() {
            q_gen[nb + 1 + j] += law.torque(joints[j]);
        }
        // Solve the free block: M_ff is symmetric positive definite (a dissipation), Cholesky in
        // place; LU if round-off made it indefinite.
        let nf = n_act - 1;
        let free = |i: usize| if i < theta_col { i } else { i + 1 };
        let mut u = DVector::<f64>::zeros(n_act);
        u[theta_col] = omega;
        let factor = if nf > 0 {
            let mut mff: Vec<f64> = (0..nf * nf).map(|k| mat[(free(k / nf), free(k % nf))]).collect();
            if cholesky_in_place(&mut mff, nf) {
                FreeFactor::Cholesky(mff, nf)
            } else {
                FreeFactor::Lu(DMatrix::<f64>::from_fn(nf, nf, |i, j| mat[(free(i), free(j))]).lu())
            }
        } else {
            FreeFactor::Empty
        };
        let motor_column = self.drive.torque_driven().then(|| mat.column(theta_col).into_owned());
        let mut solution =
            Solution { u: u.clone(), motor_torque: 0.0, motor_column, motor: None, coupled, factor, inertial: None };
        if nf > 0 {
            let rhs = DVector::<f64>::from_fn(nf, |i, _| q_gen[free(i)] - mat[(free(i), theta_col)] * omega);
            let mut uf = DVector::<f64>::zeros(nf);
            if !solution.solve_free(&rhs, nb, &mut uf) {
                return Err(Stop {
                    status: Status::NonFinite,
                    message: format!("singular resistance matrix at t = {time}"),
                });
            }
            for i in 0..nf {
                u[free(i)] = uf[i];
            }
        }
        solution.motor_torque = (0..n_act).map(|b| mat[(theta_col, b)] * u[b]).sum::<f64>() - q_gen[theta_col];
        solution.u = u;
        Ok(solution)
    }

    /// The nonlocal tail resistance: M += Jᵀ R J with J the stacked 6n-row Jacobian of the pieces
    /// (and of the body when it is coupled); returns J and the world-frame R.
    fn add_stokeslet(
        &self,
        time: f64,
        y: &[f64],
        kin: &Kinematics,
        reuse: Reuse,
        mat: &mut DMatrix<f64>,
    ) -> std::result::Result<(DMatrix<f64>, DMatrix<f64>), Stop> {
        let (wp, cols, states) = (&kin.wp, &kin.cols, &kin.states);
        let np = self.pieces.len();
        let n_act = cols.len();
        let r_world = if self.model.walls.is_empty() && self.model.container.is_none() {
            let r_tail = self.tail_resistance(&y[self.layout.joints()], reuse)?;
            rotate_blocks(&r_tail, &self.tail_rotation(y, wp))
        } else if reuse == Reuse::Step && self.extrapolates() {
            self.extrapolated_world(time, y, wp)?
        } else {
            self.world_resistance(y, wp, reuse)?
        };
        let mut jac = DMatrix::<f64>::zeros(r_world.nrows(), n_act);
        for k in 0..np {
            let rel = states[k].centre - wp.body_centre;
            for a in 0..n_act {
                if cols[a].level > states[k].level {
                    continue;
                }
                let v = cols[a].v + cols[a].w.cross(&rel);
                let w = cols[a].w;
                for i in 0..3 {
                    jac[(6 * k + i, a)] = v[i];
                    jac[(6 * k + 3 + i, a)] = w[i];
                }
            }
        }
        if self.model.couple_body {
            // the body piece moves with the body coordinates only (about its own centre)
            for (a, &c) in self.body_free.iter().enumerate() {
                jac[(6 * np + c, a)] = 1.0;
            }
        }
        let rj = &r_world * &jac;
        *mat += jac.transpose() * &rj;
        // Exactly symmetric (round-off of the product).
        let sym = (&*mat + mat.transpose()) * 0.5;
        *mat = sym;
        Ok((jac, r_world))
    }

    /// ∂q̇/∂q in the joint columns, analytic (see [`Assembly::joint_jacobian`]): with G = M(q) u at
    /// fixed u, M_ff ∂u_f/∂q_c = ∂Q_f/∂q_c − ∂G_f/∂q_c, and turning the chain outboard of
    /// coordinate c by its twist ξ_c moves the outboard twists by ξ_c × ξ_a and the outboard
    /// resistances by −(crmᵀ R + R crm), which leaves
    ///   ∂G_a = −(ξ_c × ξ_a)·W_ℓc − ξ_a·C_ℓc m   (a ≤ c),   −ξ_a·C_ℓa m   (a > c),
    /// with m = ξ_c × P_c, P_c = Σ_{b ≤ c} ξ_b u_b, W_L = Σ_{level k ≥ L} R_k T_k. Every column
    /// is one solve with the factor of the balance.
    ///
    /// Walls and the container make the local resistance depend on where the piece is: a piece
    /// of level ≥ ℓ_c moves its centre by δc_k = v_c + ω_c × r_k per unit q_c, which changes its
    /// coefficients by ∇K·δc_k ([`crate::drag::PieceDrag::local_with_gradient`]) and adds
    /// ξ_a·E_max(ℓa, ℓc) to ∂G_a, with E_L = Σ_{level k ≥ L, ≥ ℓc} δR_k^X T_k. Gravity: the weight F_k
    /// is fixed in the world while its point moves, so its wrench (F_k, r_k × F_k) about X changes
    /// by (0, δc_k × F_k), and the twists outboard of c turn, which gives
    ///   ∂Q_a = ξ_a·D_max(ℓa, ℓc) + [a > c] (ξ_c × ξ_a)·Γ_ℓa,
    /// with D_L = Σ_{level k ≥ L, ≥ ℓc} (0, δc_k × F_k) and Γ_L the weight wrench of the levels ≥ L.
    fn fill_joint_jacobian(
        &self,
        time: f64,
        y: &[f64],
        kin: &Kinematics,
        terms: &LevelTerms,
        solution: &Solution,
        jac: &mut DMatrix<f64>,
    ) -> std::result::Result<(), Stop> {
        let (cols, xi, u) = (&kin.cols, &kin.xi, &solution.u);
        let nb = self.body_free.len();
        let n_act = cols.len();
        let theta_col = nb;
        let levels = self.chain.n_links() + 1;
        let joints = &y[self.layout.joints()];
        let composite = suffix_sums(&terms.resistance);
        let t_level = level_twists(cols, xi, u, levels);
        let mut w_level = vec![Wrench::zeros(); levels + 1];
        for l in (0..levels).rev() {
            w_level[l] = w_level[l + 1] + terms.resistance[l] * t_level[l];
        }
        let quat = &y[self.layout.orientation()];
        let (qw, qv) = (quat[0], Vector3::new(quat[1], quat[2], quat[3]));
        let mut prefix = Twist::zeros();
        let mut rhs = DVector::<f64>::zeros(n_act - 1);
        // every joint column's right-hand side and motor row, solved together below
        let n_cols = n_act - theta_col - 1;
        let mut rhs_all = DMatrix::<f64>::zeros(n_act - 1, n_cols);
        let mut rhs_motor_all = vec![0.0; n_cols];
        let mut cm: Vec<Option<Wrench>> = vec![None; levels + 1];
        let free_motor = solution.motor.is_some();
        let mut moved = if self.boundaries.is_empty() && self.link_weights.is_none() {
            None
        } else {
            Some(MovedPieces::new(self, kin, terms, t_level.clone())?)
        };
        for c in 0..n_act {
            prefix += xi[c] * u[c];
            if c <= theta_col {
                continue;
            }
            let jj = c - nb - 1;
            let lc = cols[c].level;
            let m = motion_cross(&xi[c], &prefix);
            cm.iter_mut().for_each(|v| *v = None);
            let mut c_times_m = |l: usize| *cm[l].get_or_insert_with(|| composite[l] * m);
            // the motor's row (a = θ ≤ c, no spring): needed when the motor is free
            let mut rhs_motor = if free_motor {
                motion_cross(&xi[c], &xi[theta_col]).dot(&w_level[lc]) + xi[theta_col].dot(&c_times_m(lc))
            } else {
                0.0
            };
            for a in 0..n_act {
                if a == theta_col {
                    continue;
                }
                let dg = if a <= c {
                    -motion_cross(&xi[c], &xi[a]).dot(&w_level[lc]) - xi[a].dot(&c_times_m(lc))
                } else {
                    -xi[a].dot(&c_times_m(cols[a].level))
                };
                let dq = if a == c { self.springs[jj].torque_derivative(joints[jj]) } else { 0.0 };
                rhs[if a < theta_col { a } else { a - 1 }] = dq - dg;
            }
            if let Some(moved) = moved.as_mut() {
                moved.add_to(self, kin, c, rhs.as_mut_slice(), &mut rhs_motor);
            }
            rhs_all.set_column(jj, &rhs);
            rhs_motor_all[jj] = rhs_motor;
        }
        let mut cols_all = DMatrix::<f64>::zeros(n_act - 1, n_cols);
        let Some(motor_rates) = solution.solve_many_with_motor(&rhs_all, &rhs_motor_all, nb, &mut cols_all) else {
            return Err(Stop {
                status: Status::NonFinite,
                message: format!("singular resistance matrix at t = {time}"),
            });
        };
        for (jj, &motor_rate) in motor_rates.iter().enumerate() {
            let col = cols_all.column(jj);
            let layout = &self.layout;
            let sc = layout.joints().start + jj;
            jac[(layout.motor(), sc)] = motor_rate;
            for (i, row) in layout.joints().enumerate() {
                jac[(row, sc)] = col[nb + i];
            }
            let (pos, ori) = (layout.position(), layout.orientation());
            for (a, &bc) in self.body_free.iter().enumerate() {
                if bc < 3 {
                    jac[(pos.start + bc, sc)] = col[a];
                } else {
                    let ek = Vector3::ith(bc - 3, 1.0);
                    jac[(ori.start, sc)] += -0.5 * ek.dot(&qv) * col[a];
                    let dv = 0.5 * (qw * ek + ek.cross(&qv)) * col[a];
                    jac[(ori.start + 1, sc)] += dv.x;
                    jac[(ori.start + 2, sc)] += dv.y;
                    jac[(ori.start + 3, sc)] += dv.z;
                }
            }
        }
        Ok(())
    }

    /// The state rates q̇ from the generalized velocities `u` (body, motor, joints).
    fn state_rates(
        &self,
        time: f64,
        y: &[f64],
        u: &DVector<f64>,
        omega: f64,
        dydt: &mut [f64],
    ) -> std::result::Result<(), Stop> {
        let nb = self.body_free.len();
        let l = &self.layout;
        let (body_u, body_w) = self.body_twist(u);
        dydt[l.position()].copy_from_slice(body_u.as_slice());
        let quat = &y[l.orientation()];
        let (qw, qv) = (quat[0], Vector3::new(quat[1], quat[2], quat[3]));
        let dv = 0.5 * (qw * body_w + body_w.cross(&qv));
        dydt[l.orientation()].copy_from_slice(&[-0.5 * body_w.dot(&qv), dv.x, dv.y, dv.z]);
        dydt[l.motor()] = omega;
        for (j, slot) in l.joints().enumerate() {
            dydt[slot] = u[nb + 1 + j];
        }
        if !dydt.iter().all(|v| v.is_finite()) {
            return Err(Stop { status: Status::NonFinite, message: format!("non-finite rates at t = {time}") });
        }
        Ok(())
    }

    /// Body velocity and angular velocity from the free body rates in `u`.
    fn body_twist(&self, u: &DVector<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let mut body_u = Vector3::zeros();
        let mut body_w = Vector3::zeros();
        for (a, &c) in self.body_free.iter().enumerate() {
            if c < 3 {
                body_u[c] = u[a];
            } else {
                body_w[c - 3] = u[a];
            }
        }
        (body_u, body_w)
    }

    /// Forces and torques of the balance: the fluid wrench on every piece from its level's twist
    /// (or from the coupled resistance), the body's, and the wrench that holds the body.
    fn read_out(
        &self,
        time: f64,
        kin: &Kinematics,
        solution: &Solution,
        omega: f64,
        dydt: &[f64],
    ) -> std::result::Result<Evaluation, Stop> {
        let motor_torque = solution.motor_torque;
        if !motor_torque.is_finite() {
            return Err(Stop { status: Status::NonFinite, message: format!("non-finite motor torque at t = {time}") });
        }
        let (wp, states, u) = (&kin.wp, &kin.states, &solution.u);
        let x = wp.body_centre;
        let level_twist = level_twists(&kin.cols, &kin.xi, u, self.chain.n_links() + 1);
        let mut tail_force = Vector3::zeros();
        let mut tail_torque = Vector3::zeros();
        let mut gravity_force = Vector3::zeros();
        let mut gravity_torque = Vector3::zeros();
        let coupled_wrench = solution.coupled.as_ref().map(|(jac, r_world)| -(r_world * (jac * u)));
        for k in 0..self.pieces.len() {
            let (tangent, r) = (&states[k].tangent, &states[k].resistance);
            let arm = states[k].centre - x;
            let (force, torque) = match &coupled_wrench {
                Some(wr) => (
                    Vector3::new(wr[6 * k], wr[6 * k + 1], wr[6 * k + 2]),
                    Vector3::new(wr[6 * k + 3], wr[6 * k + 4], wr[6 * k + 5]),
                ),
                None => {
                    let t = &level_twist[states[k].level];
                    let (vx, ang) = (Vector3::new(t[0], t[1], t[2]), Vector3::new(t[3], t[4], t[5]));
                    let vel = vx + ang.cross(&arm);
                    (
                        -(r.force_isotropic * vel + r.force_axial * tangent.dot(&vel) * tangent),
                        -(r.moment_isotropic * ang + r.moment_axial * tangent.dot(&ang) * tangent),
                    )
                }
            };
            tail_force += force;
            tail_torque += torque + arm.cross(&force);
            if let (Some(weights), Some(i)) = (&self.link_weights, self.pieces[k].link) {
                gravity_force += weights[i];
                gravity_torque += arm.cross(&weights[i]);
            }
        }
        let (body_u, body_w) = self.body_twist(u);
        let body_wrench = match &coupled_wrench {
            Some(wr) if self.model.couple_body => {
                let np = self.pieces.len();
                Wrench::from_column_slice(&wr.as_slice()[6 * np..6 * np + 6])
            }
            _ => match &self.body_world(wp) {
                Some(r_world) => -(r_world * twist(&body_u, &body_w)),
                None => Wrench::zeros(),
            },
        };
        let body_force = Vector3::new(body_wrench[0], body_wrench[1], body_wrench[2]);
        let body_torque = Vector3::new(body_wrench[3], body_wrench[4], body_wrench[5]);
        let mut hold_f = -(tail_force + body_force + gravity_force);
        let mut hold_m = -(tail_torque + body_torque + gravity_torque);
        if let Some(rate) = &solution.inertial {
            hold_f += Vector3::new(rate[0], rate[1], rate[2]);
            hold_m += Vector3::new(rate[3], rate[4], rate[5]);
        }
        let e = wp.body_axis;
        let axial = tail_force.dot(&e);
        let lateral = (tail_force - axial * e).norm();
        Ok(Evaluation {
            joint_rates: dydt[self.layout.joints()].to_vec(),
            rates: dydt.to_vec(),
            motor_rate: omega,
            body_velocity: body_u.into(),
            body_angular_velocity: body_w.into(),
            propulsive_force: -axial,
            lateral_force: lateral,
            motor_torque,
            swimming_speed: -body_u.dot(&e),
            body_rotation_rate: self.chain.hand * body_w.dot(&e),
            tail_force: tail_force.into(),
            tail_torque: tail_torque.into(),
            body_force: body_force.into(),
            body_torque: body_torque.into(),
            holding_wrench: [hold_f.x, hold_f.y, hold_f.z, hold_m.x, hold_m.y, hold_m.z],
        })
    }

    /// q̇ at (t, y) into `dydt`, with a cached Stokeslet resistance refreshed first when the joints
    /// have moved past `solver.resistance_tolerance` (the steady solver's residual). Within an
    /// integrator step, [`OdeSystem::rates`] instead keeps the cached resistance frozen and
    /// refreshes it only between steps.
    pub fn rates_refreshed(&self, time: f64, state: &[f64], dydt: &mut [f64]) -> std::result::Result<(), Stop> {
        self.balance(time, state, None, Reuse::Tolerance, dydt, false, Solver::Recursive).map(|_| ())
    }

    /// q̇ at (t, y) into `dydt` with the Stokeslet resistance held at the last one computed,
    /// whatever the configuration (the model of [`crate::stokeslet::newton`]); the balance with a
    /// fresh resistance when none has been computed yet.
    pub fn held_rates(&self, time: f64, state: &[f64], dydt: &mut [f64]) -> std::result::Result<(), Stop> {
        self.balance(time, state, None, Reuse::Held, dydt, false, Solver::Dense).map(|_| ())
    }

    /// A spherical body must not contain any point of a link or the crank's end (the crank
    /// starts on the body's surface): the distance from the centre to every link segment is at
    /// least the radius, to a relative 1e-9.
    fn check_body_contact(&self, wp: &WorldPose) -> std::result::Result<(), Stop> {
        let BodySpec::Sphere { radius, .. } = self.model.body else {
            return Ok(());
        };
        let limit = radius * (1.0 - 1e-9);
        let c = wp.body_centre;
        let inside = |d: f64, what: String| Stop {
            status: Status::BodyContact,
            message: format!("{what} is inside the body: {d:.4e} m from its centre, radius {radius:.4e} m"),
        };
        // squared distances; a root and a division only where needed
        let limit2 = limit * limit;
        let d0 = (wp.points[0] - c).norm_squared();
        if d0 < limit2 {
            return Err(inside(d0.sqrt(), "the crank's end".to_string()));
        }
        for i in 0..wp.points.len() - 1 {
            let (a, b) = (wp.points[i] - c, wp.points[i + 1] - c);
            let ab = b - a;
            let (len2, along) = (ab.norm_squared(), -a.dot(&ab));
            // the nearest point of the segment: its start, its end, or between them
            let d2 = if along <= 0.0 || len2 <= 0.0 {
                a.norm_squared()
            } else if along >= len2 {
                b.norm_squared()
            } else {
                (a + (along / len2) * ab).norm_squared()
            };
            if d2 < limit2 {
                return Err(inside(d2.sqrt(), format!("link {i}")));
            }
        }
        Ok(())
    }

    /// Points of the chain in the world for state `y`: crank base, crank end, then the end of
    /// every link (N + 2 points).
    pub fn link_points(&self, y: &[f64]) -> Vec<[f64; 3]> {
        let wp = self.world_pose(y);
        let mut pts = Vec::with_capacity(wp.points.len() + 1);
        pts.push(wp.crank_base.into());
        pts.extend(wp.points.iter().map(|p| [p.x, p.y, p.z]));
        pts
    }
}

impl OdeSystem for Assembly {
    fn dimension(&self) -> usize {
        self.layout.dimension()
    }
    fn rates(&self, time: f64, state: &[f64], dydt: &mut [f64]) -> std::result::Result<(), Stop> {
        self.balance(time, state, None, Reuse::Step, dydt, false, Solver::Recursive).map(|_| ())
    }
    fn rates_before_jacobian(&self, time: f64, state: &[f64], dydt: &mut [f64]) -> std::result::Result<(), Stop> {
        self.balance_keeping(time, state, None, Reuse::Step, dydt, false, Solver::Recursive, true).map(|_| ())
    }
    fn step_accepted(&self, time: f64, state: &[f64]) -> bool {
        if self.hydrodynamics != Hydrodynamics::Stokeslet || self.resistance_tolerance <= 0.0 {
            return false;
        }
        if self.extrapolates() {
            let (interval, since) = {
                let mut refresh = self.cache.refresh.lock().unwrap_or_else(|p| p.into_inner());
                refresh.1 += 1;
                *refresh
            };
            if since < interval.max(1) {
                return false;
            }
            // the exact resistance of the new step's start, for f there and the extrapolation;
            // its distance from the extrapolated one sets the next interval
            let wp = self.world_pose(state);
            let g = self.tail_rotation(state, &wp);
            if let Ok(r) = self.world_resistance(state, &wp, Reuse::Exact) {
                let predicted = self.extrapolated_tail(time);
                self.record_history(time, &r, &g);
                let mut refresh = self.cache.refresh.lock().unwrap_or_else(|p| p.into_inner());
                refresh.1 = 0;
                if let Some(p) = predicted {
                    let exact = rotate_blocks(&r, &g.transpose());
                    let scale = exact.amax();
                    let error = (p - &exact).amax() / scale;
                    let target = EXTRAPOLATION_SHARE * self.model.solver.rtol.unwrap_or(self.method.default_rtol());
                    refresh.0 = if error > target {
                        1
                    } else if error < 0.1 * target {
                        (refresh.0.max(1) + 1).min(EXTRAPOLATION_MAX_INTERVAL)
                    } else {
                        refresh.0.max(1)
                    };
                }
            }
            // (an error is reported by the next evaluation)
            return true;
        }
        if !self.model.walls.is_empty() || self.model.container.is_some() {
            return false;
        }
        let q = &state[self.layout.joints()];
        let stale = {
            let entry = self.cache.entry.lock().unwrap_or_else(|p| p.into_inner());
            entry
                .as_ref()
                .map_or(true, |c| c.joints.len() != q.len() || max_distance(&c.joints, q) >= self.resistance_tolerance)
        };
        if stale {
            // An error is reported by the next evaluation.
            let _ = self.tail_resistance(q, Reuse::Tolerance);
        }
        let count = self.resistance_evals();
        self.cache.seen.swap(count, Ordering::Relaxed) != count
    }
    /// The joint block always. RODAS4 and RODAS5 (not W-methods) needs every column that f depends on and
    /// that moves: the body orientation when the body is free, the motor angle when walls or
    /// gravity break the symmetry about the motor axis or when the body moves sideways (6 DOF:
    /// its velocity turns with the tail), the body position when walls break
    /// translation invariance. Components that never move (f and its rows zero) are left out
    /// exactly.
    fn jacobian_columns(&self) -> Vec<usize> {
        let mut columns = Vec::new();
        let l = &self.layout;
        if matches!(self.method, IntegratorMethod::Rodas4 | IntegratorMethod::Rodas5) {
            let bounded = !self.model.walls.is_empty() || self.model.container.is_some();
            if self.model.dof != Dof::Fixed {
                if bounded {
                    columns.extend(l.position());
                }
                columns.extend(l.orientation());
            }
            if bounded || self.model.gravity.is_some() || self.model.dof == Dof::Free {
                columns.push(l.motor());
            }
        }
        columns.extend(l.joints());
        // with inertia the accelerations depend on the velocities
        columns.extend(l.velocities());
        columns
    }
    fn jacobian(
        &self,
        time: f64,
        state: &[f64],
        jacobian: &mut DMatrix<f64>,
    ) -> Option<std::result::Result<Vec<usize>, Stop>> {
        let joints = || self.layout.joints().collect();
        match self.hydrodynamics {
            Hydrodynamics::Local if self.masses.is_some() => self.inertial_jacobian_available().then(|| {
                self.inertial_jacobian(time, state, jacobian)
                    .map(|()| self.layout.joints().chain(self.layout.velocities()).collect())
            }),
            Hydrodynamics::Local => self.joint_jacobian(time, state, jacobian).map(|r| r.map(|()| joints())),
            // with walls or the container every difference column would be a new resistance: the
            // W-method takes the joint columns with the resistance held
            Hydrodynamics::Stokeslet
                if self.method == IntegratorMethod::Ros34pw2
                    && self.masses.is_none()
                    && (!self.model.walls.is_empty() || self.model.container.is_some()) =>
            {
                Some(self.held_joint_jacobian(time, state, jacobian, true).map(|()| joints()))
            }
            Hydrodynamics::Stokeslet => None,
        }
    }
    /// The velocity slots (with inertia) weighted by [`Assembly::velocity_error_weight`].
    fn error_weights(&self) -> Vec<f64> {
        if self.layout.velocities().is_empty() || self.velocity_weight == 1.0 {
            return Vec::new();
        }
        let mut w = vec![1.0; self.layout.dimension()];
        w[self.layout.velocities()].iter_mut().for_each(|x| *x = self.velocity_weight);
        w
    }
    /// With inertia, the joint rates: their error, weighted as the displacement it causes, is
    /// measured against the tolerance of the joint's coordinate (the rates vanish at a steady
    /// state, where their own scale would be `atol` alone). Body and motor rates keep their own.
    fn error_references(&self) -> Vec<Option<usize>> {
        let l = &self.layout;
        if l.velocities().is_empty() {
            return Vec::new();
        }
        let mut r = vec![None; l.dimension()];
        for (slot, joint) in l.joint_rates().zip(l.joints()) {
            r[slot] = Some(joint);
        }
        r
    }
    /// With inertia, every joint coordinate and its rate slot: q̇_j = c v_j.
    fn coordinate_pairs(&self) -> Vec<(usize, usize, f64)> {
        let l = &self.layout;
        l.joints().zip(l.joint_rates()).map(|(q, v)| (q, v, self.velocity_scale)).collect()
    }
    fn is_autonomous_at(&self, time: f64) -> bool {
        self.drive.ramp_time <= 0.0 || time >= self.drive.ramp_time
    }
    fn project(&self, state: &mut [f64]) {
        let q = &mut state[self.layout.orientation()];
        let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        if norm > 0.0 && norm.is_finite() {
            q.iter_mut().for_each(|x| *x /= norm);
        }
    }
}

/// The terms of the joint Jacobian from pieces that move relative to the walls and to gravity
/// (see [`Assembly::fill_joint_jacobian`]): per piece the gradient of its local coefficients,
/// the weight wrench of the levels ≥ L, and per level the wall-drag (E) and weight (D) terms of
/// one column, suffix-summed.
struct MovedPieces {
    gradients: Vec<Option<DragGradient>>,
    level_twists: Vec<Twist>,
    weight: Option<Vec<Wrench>>,
    e: Vec<Wrench>,
    d: Vec<Wrench>,
}

impl MovedPieces {
    fn new(
        assembly: &Assembly,
        kin: &Kinematics,
        terms: &LevelTerms,
        level_twists: Vec<Twist>,
    ) -> std::result::Result<Self, Stop> {
        let mut gradients = Vec::with_capacity(kin.states.len());
        for (piece, s) in assembly.pieces.iter().zip(&kin.states) {
            gradients.push(if assembly.boundaries.is_empty() {
                None
            } else {
                let (_, g) = piece
                    .drag
                    .local_with_gradient(&s.centre, &assembly.boundaries)
                    .map_err(|c| Stop { status: Status::WallContact, message: c.message })?;
                Some(g)
            });
        }
        let levels = level_twists.len();
        Ok(MovedPieces {
            gradients,
            level_twists,
            weight: assembly.link_weights.as_ref().map(|_| suffix_sums(&terms.weight)),
            e: vec![Wrench::zeros(); levels + 1],
            d: vec![Wrench::zeros(); levels + 1],
        })
    }

    /// Adds ∂Q_a/∂q_c − ∂G_a/∂q_c of the walls and gravity for joint coordinate `c` to `rhs`
    /// (free rows: the motor's left out) and the motor's row to `motor`.
    fn add_to(&mut self, assembly: &Assembly, kin: &Kinematics, c: usize, rhs: &mut [f64], motor: &mut f64) {
        let (cols, xi) = (&kin.cols, &kin.xi);
        let lc = cols[c].level;
        let theta_col = assembly.body_free.len();
        let x = kin.wp.body_centre;
        self.e.iter_mut().for_each(|v| *v = Wrench::zeros());
        self.d.iter_mut().for_each(|v| *v = Wrench::zeros());
        let (vc, wc) = (Vector3::new(xi[c][0], xi[c][1], xi[c][2]), Vector3::new(xi[c][3], xi[c][4], xi[c][5]));
        for (k, s) in kin.states.iter().enumerate().filter(|(_, s)| s.level >= lc) {
            let rel = s.centre - x;
            let moved = vc + wc.cross(&rel);
            if let Some(g) = &self.gradients[k] {
                let dr = assembly.pieces[k].drag.resistance_change(
                    g.tangential.dot(&moved),
                    g.normal.dot(&moved),
                    assembly.application,
                );
                self.e[s.level] += piece_wrench(&dr, &s.tangent, &rel, &self.level_twists[s.level]);
            }
            if let (Some(w), Some(i)) = (&assembly.link_weights, assembly.pieces[k].link) {
                self.d[s.level] += twist(&Vector3::zeros(), &moved.cross(&w[i]));
            }
        }
        for l in (0..self.level_twists.len()).rev() {
            let (e_next, d_next) = (self.e[l + 1], self.d[l + 1]);
            self.e[l] += e_next;
            self.d[l] += d_next;
        }
        *motor += xi[theta_col].dot(&self.d[lc]) - xi[theta_col].dot(&self.e[lc]);
        for a in (0..cols.len()).filter(|&a| a != theta_col) {
            let l = cols[a].level.max(lc);
            let mut value = xi[a].dot(&self.d[l]) - xi[a].dot(&self.e[l]);
            if let (Some(gamma), true) = (&self.weight, a > c) {
                value += motion_cross(&xi[c], &xi[a]).dot(&gamma[cols[a].level]);
            }
            rhs[if a < theta_col { a } else { a - 1 }] += value;
        }
    }
}

/// The wrench about X that a piece with the resistance scalars `r` (tangent `t`, centre at `rel`
/// from X) needs to move with the twist `motion` (v_X, ω): R^X · motion without forming R^X.
fn piece_wrench(r: &LinkResistance, t: &Vector3<f64>, rel: &Vector3<f64>, motion: &Twist) -> Wrench {
    let (v, w) = (Vector3::new(motion[0], motion[1], motion[2]), Vector3::new(motion[3], motion[4], motion[5]));
    let vel = v + w.cross(rel);
    let f = r.force_isotropic * vel + r.force_axial * t.dot(&vel) * t;
    let m = r.moment_isotropic * w + r.moment_axial * t.dot(&w) * t;
    twist(&f, &(rel.cross(&f) + m))
}

/// C_L = Σ_{ℓ ≥ L} v_ℓ for every level, one backward sweep (one more entry, zero, at the end).
fn suffix_sums<T: Copy + Default + for<'a> std::ops::AddAssign<&'a T>>(v: &[T]) -> Vec<T> {
    let mut out = vec![T::default(); v.len() + 1];
    for l in (0..v.len()).rev() {
        let (head, tail) = out.split_at_mut(l + 1);
        head[l] = tail[0];
        head[l] += &v[l];
    }
    out
}

/// Cholesky factorization A = L Lᵀ of the n × n row-major symmetric `a`, L written into its lower
/// triangle. False when A is not (numerically) positive definite.
fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut v = a[i * n + j];
            for k in 0..j {
                v -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = v / d;
        }
    }
    true
}

/// Solve L Lᵀ x = b in place (`l` from [`cholesky_in_place`]).
fn cholesky_solve_in_place(l: &[f64], n: usize, x: &mut [f64]) {
    for i in 0..n {
        let mut v = x[i];
        for k in 0..i {
            v -= l[i * n + k] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = x[i];
        for k in i + 1..n {
            v -= l[k * n + i] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
}

/// `blockdiag(G) m blockdiag(G)ᵀ` over the 3 × 3 blocks of `m`.
fn rotate_blocks(m: &DMatrix<f64>, g: &Matrix3<f64>) -> DMatrix<f64> {
    let mut out = m.clone();
    let blocks = m.nrows() / 3;
    for k in 0..blocks {
        for l in 0..blocks {
            let block = m.fixed_view::<3, 3>(3 * k, 3 * l).into_owned();
            out.fixed_view_mut::<3, 3>(3 * k, 3 * l).copy_from(&(g * block * g.transpose()));
        }
    }
    out
}

/// Accepted steps whose resistance the transient with walls extrapolates from (cubic: error
/// O(h⁴), below the O(h³) local error of ROS34PW2).
const EXTRAPOLATION_NODES: usize = 4;

/// The extrapolated resistance may differ from the exact one by this fraction of the run's
/// `rtol` (max-norm of the difference over that of the matrix) at the step where it is next
/// computed; below a tenth of it the interval between exact ones grows by a step, above it
/// falls back to every step.
const EXTRAPOLATION_SHARE: f64 = 1.0;

/// Most accepted steps between exact resistances of the extrapolation.
const EXTRAPOLATION_MAX_INTERVAL: usize = 4;

/// Relative step of the central differences with the Stokeslet resistance held
/// ([`Assembly::stokeslet_joint_jacobian`]): truncation O(h²) ≈ 1e-10, round-off ≈ 1e-16/h.
const HELD_STEP: f64 = 1e-5;

fn max_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// The instantaneous balance of `model` at `state` (for the steady solver and diagnostics).
pub fn evaluate(model: &Model, state: &State) -> Result<Evaluation> {
    let (assembly, _) = Assembly::new(model)?;
    let layout = assembly.layout();
    if state.joint_angles.len() != layout.joint_count() {
        return Err(CoreError::invalid(
            "state.joint_angles",
            format!("{} values", state.joint_angles.len()),
            &format!("{} joint coordinates", assembly.joint_coordinates()),
        ));
    }
    let y = state.to_vector_in(&layout);
    Ok(assembly.evaluate_vector(state.time, &y)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_symmetric_positive_definite_system() {
        // A = Bᵀ B + I for a fixed B; x from the factorization matches nalgebra's LU
        let n = 5;
        let b = DMatrix::<f64>::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 5) as f64 - 1.5);
        let a = b.transpose() * &b + DMatrix::<f64>::identity(n, n);
        let rhs = DVector::<f64>::from_fn(n, |i, _| i as f64 + 0.5);
        let mut flat: Vec<f64> = (0..n * n).map(|k| a[(k / n, k % n)]).collect();
        assert!(cholesky_in_place(&mut flat, n));
        let mut x = rhs.clone();
        cholesky_solve_in_place(&flat, n, x.as_mut_slice());
        let reference = a.clone().lu().solve(&rhs).unwrap();
        assert!((x - reference).norm() < 1e-12);
        let mut indefinite = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_in_place(&mut indefinite, 2));
    }
}
