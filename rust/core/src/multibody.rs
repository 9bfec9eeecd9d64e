//! The inertialess balance of a chain of rigid pieces as a recursive multibody solve, O(N).
//!
//! With local drag every piece has a 6×6 resistance R exactly where a rigid body has a 6×6
//! inertia, and the balance (SPEC §5) `Jᵀ R J u = Q` is solved the way the articulated-body
//! algorithm solves a forward-dynamics problem (Featherstone, "Rigid Body Dynamics Algorithms",
//! 2008, ch. 7): one backward pass accumulates the *articulated resistance* of every subtree and
//! one forward pass gives the rates, instead of assembling and factoring the dense composite
//! matrix.
//!
//! # Conventions
//! All spatial quantities are in world axes about one common reference point X (the body
//! centre): a [`Twist`] is (v_X, ω), a [`Wrench`] is (F, τ_X), and a resistance maps twists to
//! the wrench the piece needs to move so (the fluid exerts its negative). With one reference
//! point no transforms between link frames are needed: the twist of a child is its parent's
//! plus the joint's motion subspace times the joint rates.
//!
//! # The recursion
//! Levels ℓ = 0 … n: level 0 is the rotor (the crank, turning with the motor), level j + 1 is
//! link j, joined to level j by joint j with subspace S_j (0 to 3 columns). Each level has a
//! resistance R_ℓ and a bias wrench b_ℓ (minus the weight of its pieces); joint j has
//! generalized forces τ_j (the springs). The wrench level ℓ and everything outboard need is
//! F_ℓ = R^A_ℓ T_ℓ + p_ℓ, with, backward from the tip (R^A_n = R_n, p_n = b_n),
//!
//! ```text
//! U = R^A_{j+1} S_j,  D = S_jᵀ U,  z_j = D⁻¹ (τ_j − S_jᵀ p_{j+1})
//! R^A_j = R_j + R^A_{j+1} − U D⁻¹ Uᵀ,  p_j = b_j + p_{j+1} + U z_j
//! ```
//!
//! and forward from the rotor, whose twist is the body's plus the prescribed motor twist
//! ξ_θ ω (a prescribed joint rate), q̇_j = z_j − D⁻¹ Uᵀ T_j and T_{j+1} = T_j + S_j q̇_j.
//! The floating base is the body, with resistance R_b and free directions E (none, U_z and
//! Ω_z, or all six): Eᵀ (R_b + R^A_0) E u_b = f_b − Eᵀ (R^A_0 ξ_θ ω + p_0). The motor torque is
//! ξ_θᵀ F_0. With inertialess Stokes drag there is no velocity-product bias: the bias is the
//! prescribed motor rate and the external generalized forces only.

use crate::drag::LinkResistance;
use nalgebra::{SMatrix, SVector, Vector3};

/// A rigid motion (v at the reference point, ω), world axes.
pub type Twist = SVector<f64, 6>;
/// A force and its moment about the reference point (F, τ), world axes.
pub type Wrench = SVector<f64, 6>;
/// A 6×6 resistance: twist → wrench, symmetric positive semi-definite.
pub type Resistance = SMatrix<f64, 6, 6>;

/// Twist from a velocity and an angular velocity.
pub fn twist(v: &Vector3<f64>, w: &Vector3<f64>) -> Twist {
    Twist::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// Unit-rate twist of a rotation about `axis` through `point`, seen at `reference`:
/// (axis × (reference − point), axis).
pub fn rotation_twist(axis: &Vector3<f64>, point: &Vector3<f64>, reference: &Vector3<f64>) -> Twist {
    twist(&axis.cross(&(reference - point)), axis)
}

/// The resistance about the reference point of a straight piece with local resistance `r`
/// (A = α I + β ttᵀ on forces, B = γ I + δ ttᵀ on moments about its centre c), `rel` = c − X:
/// Sᵀ diag(A, B) S with S(v, ω) = (v + ω × rel, ω), i.e.
///
/// ```text
/// [ A        −A[r]×           ]      −A[r]× = −α[r]× − β t (t × r)ᵀ
/// [ [r]×A    B − [r]×A[r]×    ]      B − [r]×A[r]× = (γ + α r²) I + δ ttᵀ − α rrᵀ + β wwᵀ, w = r × t
/// ```
pub fn piece_resistance_about(r: &LinkResistance, t: &Vector3<f64>, rel: &Vector3<f64>) -> Resistance {
    let mut out = Resistance::zeros();
    add_piece_resistance_about(&mut out, r, t, rel);
    out
}

/// Adds [`piece_resistance_about`] to `out` (a level's sum of its pieces, without the temporary).
pub fn add_piece_resistance_about(out: &mut Resistance, r: &LinkResistance, t: &Vector3<f64>, rel: &Vector3<f64>) {
    piece_resistance_into::<true>(out, r, t, rel);
}

/// Writes [`piece_resistance_about`] into `out` (every entry; `out` is not read).
pub fn set_piece_resistance_about(out: &mut Resistance, r: &LinkResistance, t: &Vector3<f64>, rel: &Vector3<f64>) {
    piece_resistance_into::<false>(out, r, t, rel);
}

/// [`piece_resistance_about`] added to `out` (`ADD`) or written into it.
fn piece_resistance_into<const ADD: bool>(
    out: &mut Resistance,
    r: &LinkResistance,
    t: &Vector3<f64>,
    rel: &Vector3<f64>,
) {
    let mut put = |i: usize, j: usize, v: f64| {
        if ADD {
            out[(i, j)] += v;
        } else {
            out[(i, j)] = v;
        }
    };
    let (a, b, g, d) = (r.force_isotropic, r.force_axial, r.moment_isotropic, r.moment_axial);
    let tr = t.cross(rel);
    let w = -tr;
    let diag = g + a * rel.norm_squared();
    // the symmetric blocks, upper triangle (i ≤ j), mirrored
    for i in 0..3 {
        for j in i..3 {
            let ff = b * t[i] * t[j];
            let mm = d * t[i] * t[j] - a * rel[i] * rel[j] + b * w[i] * w[j];
            let (ff, mm) = if i == j { (ff + a, mm + diag) } else { (ff, mm) };
            put(i, j, ff);
            put(i + 3, j + 3, mm);
            if i != j {
                put(j, i, ff);
                put(j + 3, i + 3, mm);
            }
        }
    }
    // the coupling block −α[r]× − β t (t × r)ᵀ and its transpose
    let cross = [[0.0, -rel.z, rel.y], [rel.z, 0.0, -rel.x], [-rel.y, rel.x, 0.0]];
    for i in 0..3 {
        for j in 0..3 {
            let off = -a * cross[i][j] - b * t[i] * tr[j];
            put(i, j + 3, off);
            put(j + 3, i, off);
        }
    }
}

/// The wrench (F, r × F) about the reference point of a force `force` acting at `rel` from it.
pub fn force_wrench(force: &Vector3<f64>, rel: &Vector3<f64>) -> Wrench {
    twist(force, &rel.cross(force))
}

/// One joint coordinate of the backward pass, a rank-one factor: its unit-rate twist s, u = R^A s
/// (R^A outboard of the coordinate) and 1/d, d = s·u.
///
/// A joint of k coordinates is factored as k one-coordinate joints in a row with nothing between
/// them (the last coordinate outboard): the Schur complements of its block D = SᵀR^A S in turn,
/// R^A − U D⁻¹ Uᵀ = R^A − Σ_c u_c u_cᵀ / d_c with u_c = R^A_c s_c taken on the resistance left by
/// the coordinates outboard of c. The massless links between the coordinates carry no resistance
/// and no bias, so the rates are those of the block solve; d_c > 0 for every c is D > 0.
#[derive(Debug, Clone, Copy)]
struct CoordinateFactor {
    s: Twist,
    u: Twist,
    d_inv: f64,
    /// The coordinate's slot among the joint coordinates.
    slot: usize,
}

/// The coordinate factors of one joint: `count` of them from `start`, outboard coordinate first.
#[derive(Debug, Clone, Copy)]
struct JointFactor {
    start: usize,
    count: usize,
}

/// The chain to solve: per level its resistance, per joint its motion subspace (the unit-rate
/// twists of its coordinates), and the body.
#[derive(Debug, Clone)]
pub struct Chain<'a> {
    /// Resistance of every level (rotor first), about the reference point.
    pub levels: &'a [Resistance],
    /// Number of coordinates of every joint: 0 (locked), 1 (revolute), 2 (universal) or 3
    /// (spherical); joint j joins level j to level j + 1 (`levels.len() − 1` joints).
    pub joint_dims: &'a [usize],
    /// The unit-rate twist of every joint coordinate, joint by joint in coordinate order (the
    /// columns of the joints' motion subspaces S_j; Σ `joint_dims` of them).
    pub coordinates: &'a [Twist],
    /// The body's resistance about the reference point (used in its free directions).
    pub body: Resistance,
    /// Free body directions (0..6: U_x, U_y, U_z, Ω_x, Ω_y, Ω_z).
    pub body_free: &'a [usize],
    /// Unit-rate twist of the motor (the rotor relative to the body).
    pub motor: Twist,
}

/// The generalized forces and bias wrenches of one solve.
#[derive(Debug, Clone, Copy)]
pub struct Loads<'a> {
    /// Prescribed motor rate [rad/s].
    pub motor_rate: f64,
    /// Generalized force on every joint coordinate (springs).
    pub joint: &'a [f64],
    /// Generalized force on every free body direction.
    pub body: &'a [f64],
    /// Bias wrench of every level (minus its weight), or none.
    pub bias: Option<&'a [Wrench]>,
}

/// The rates of one solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// Rates of the free body directions.
    pub body_rates: Vec<f64>,
    /// Joint coordinate rates.
    pub joint_rates: Vec<f64>,
    /// Generalized force the motor applies, ξ_θᵀ F_0.
    pub motor_torque: f64,
}

/// The factored chain (the backward pass of the resistances): solves for any loads in O(N).
///
/// Allocation-free in the steady state of a simulation: the joint factors live in a buffer that
/// a dropped factor hands back to its thread ([`Articulated::new`] takes it again), and the body
/// block is a fixed 6 × 6 array.
#[derive(Debug, Clone)]
pub struct Articulated {
    /// The joints from the tip to the root.
    joints: Vec<JointFactor>,
    /// Their coordinates' factors, in the order of `joints`.
    coordinates: Vec<CoordinateFactor>,
    /// R^A_0 (the rotor and everything outboard).
    root: Resistance,
    /// Inverse of the free body block (the first `n_body` rows and columns), when there is one.
    body_factor: Option<Resistance>,
    body_free: [usize; 6],
    n_body: usize,
    motor: Twist,
    n_levels: usize,
    n_coords: usize,
}

thread_local! {
    /// The factor buffers of the last dropped [`Articulated`] of this thread.
    static SPARE: std::cell::RefCell<(Vec<JointFactor>, Vec<CoordinateFactor>)> =
        const { std::cell::RefCell::new((Vec::new(), Vec::new())) };
}

impl Drop for Articulated {
    fn drop(&mut self) {
        let buffers = (std::mem::take(&mut self.joints), std::mem::take(&mut self.coordinates));
        // keep the larger buffers; nothing to do while the thread is being torn down
        let _ = SPARE.try_with(|spare| {
            if let Ok(mut spare) = spare.try_borrow_mut() {
                if buffers.1.capacity() >= spare.1.capacity() {
                    *spare = buffers;
                }
            }
        });
    }
}

/// Factor buffers with room for `joints` joints and `coordinates` coordinates: the thread's spare
/// ones if there are, else new ones.
fn factor_buffers(joints: usize, coordinates: usize) -> (Vec<JointFactor>, Vec<CoordinateFactor>) {
    let (mut j, mut c) = SPARE
        .try_with(|spare| spare.try_borrow_mut().map(|mut s| std::mem::take(&mut *s)).unwrap_or_default())
        .unwrap_or_default();
    j.clear();
    c.clear();
    j.reserve(joints);
    c.reserve(coordinates);
    (j, c)
}

/// Inverse of a symmetric positive definite matrix: Cholesky, LU as fall-back.
fn spd_inverse<const N: usize>(d: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let inv = match d.cholesky() {
        Some(c) => c.inverse(),
        None => d.try_inverse()?,
    };
    inv.iter().all(|v| v.is_finite()).then_some(inv)
}

/// One joint of the backward pass: its coordinates' rank-one factors into `out`, outboard
/// coordinate first, and `articulated` (R^A outboard of it) replaced by the part the parent sees,
/// R^A − U D⁻¹ Uᵀ; `None` unless D is positive definite.
fn factor_joint(
    subspace: &[Twist],
    articulated: &mut Resistance,
    offset: usize,
    out: &mut Vec<CoordinateFactor>,
) -> Option<()> {
    for (c, &s) in subspace.iter().enumerate().rev() {
        // R^A s by reference (`*articulated * s` would copy the 6 × 6 first)
        let mut u = Twist::zeros();
        u.gemv(1.0, articulated, &s, 0.0);
        let d = s.dot(&u);
        let d_inv = 1.0 / d;
        if d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || !d_inv.is_finite() {
            return None;
        }
        articulated.ger(-d_inv, &u, &u, 1.0);
        out.push(CoordinateFactor { s, u, d_inv, slot: offset + c });
    }
    Some(())
}

impl Articulated {
    /// The backward pass over `chain`; `None` when a joint or the body block is singular.
    pub fn new(chain: &Chain) -> Option<Articulated> {
        let (joints, coordinates) = factor_buffers(chain.joint_dims.len(), chain.coordinates.len());
        let mut factor = Articulated {
            joints,
            coordinates,
            root: Resistance::zeros(),
            body_factor: None,
            body_free: [0; 6],
            n_body: 0,
            motor: Twist::zeros(),
            n_levels: 0,
            n_coords: 0,
        };
        factor.refactor(chain)?;
        Some(factor)
    }

    /// [`Articulated::new`] in place: the backward pass over `chain` into this factor's own
    /// buffers (a factor kept from an earlier solve allocates nothing); `None` when a joint or the
    /// body block is singular (the factor is then unusable until refactored).
    pub fn refactor(&mut self, chain: &Chain) -> Option<()> {
        let n_levels = chain.levels.len();
        assert_eq!(chain.joint_dims.len() + 1, n_levels, "one joint between consecutive levels");
        assert!(chain.body_free.len() <= 6, "a body has at most six free directions");
        assert!(chain.joint_dims.iter().all(|&k| k <= 3), "a joint has at most three coordinates");
        let n_coords = chain.coordinates.len();
        assert_eq!(chain.joint_dims.iter().sum::<usize>(), n_coords, "a twist for every joint coordinate");
        self.joints.clear();
        self.coordinates.clear();
        // marked unusable until the pass completes
        self.n_levels = 0;
        self.root = chain.levels[n_levels - 1];
        let mut offset = n_coords;
        for j in (0..chain.joint_dims.len()).rev() {
            offset -= chain.joint_dims[j];
            let start = self.coordinates.len();
            let subspace = &chain.coordinates[offset..offset + chain.joint_dims[j]];
            factor_joint(subspace, &mut self.root, offset, &mut self.coordinates)?;
            self.joints.push(JointFactor { start, count: self.coordinates.len() - start });
            self.root += &chain.levels[j];
        }
        let nb = chain.body_free.len();
        self.body_free = [0; 6];
        self.body_free[..nb].copy_from_slice(chain.body_free);
        self.body_factor = if nb > 0 {
            let total = chain.body + self.root;
            let body_free = self.body_free;
            // the free block, padded with the identity
            let block = Resistance::from_fn(|a, b| {
                if a < nb && b < nb {
                    total[(body_free[a], body_free[b])]
                } else {
                    f64::from(u8::from(a == b))
                }
            });
            Some(spd_inverse(&block)?)
        } else {
            None
        };
        self.n_body = nb;
        self.motor = chain.motor;
        self.n_coords = n_coords;
        self.n_levels = n_levels;
        Some(())
    }

    /// Number of joint coordinates.
    pub fn coordinates(&self) -> usize {
        self.n_coords
    }

    /// The bias pass, backward: z_c = (τ_c − s_c·p)/d_c into the coordinates' slots of `z` and
    /// p += u_c z_c, coordinate by coordinate, the level's bias after each joint; returns p_0.
    fn bias_pass(&self, loads: &Loads, z: &mut [f64]) -> Wrench {
        let bias = |l: usize| loads.bias.map_or(Wrench::zeros(), |b| b[l]);
        let mut p = bias(self.n_levels - 1);
        let n_joints = self.joints.len();
        for (idx, jf) in self.joints.iter().enumerate() {
            for cf in &self.coordinates[jf.start..jf.start + jf.count] {
                let zc = cf.d_inv * (loads.joint[cf.slot] - cf.s.dot(&p));
                z[cf.slot] = zc;
                p += cf.u * zc;
            }
            p += bias(n_joints - 1 - idx);
        }
        p
    }

    /// The rates for `loads` (the bias pass backward, then the forward pass).
    pub fn solve(&self, loads: &Loads) -> Motion {
        let mut body_rates = vec![0.0; self.n_body];
        let mut joint_rates = vec![0.0; self.n_coords];
        let motor_torque = self.solve_into(loads, &mut body_rates, &mut joint_rates);
        Motion { body_rates, joint_rates, motor_torque }
    }

    /// The rates at unit motor rate without loads, and the torque that takes: the unit solution
    /// of a free motor (a torque or motor drive), T₁ its rotational resistance (or inertia).
    pub fn unit_motor(&self) -> Motion {
        let zeros = vec![0.0; self.n_body + self.n_coords];
        let (body, joint) = zeros.split_at(self.n_body);
        self.solve(&Loads { motor_rate: 1.0, joint, body, bias: None })
    }

    /// [`Articulated::solve`] into `body_rates` and `joint_rates` without allocating; returns the
    /// motor torque.
    pub fn solve_into(&self, loads: &Loads, body_rates: &mut [f64], joint_rates: &mut [f64]) -> f64 {
        // z_j in the joint-rate slots, replaced by the rates in the forward pass
        let p0 = self.bias_pass(loads, joint_rates);
        let prescribed = self.motor * loads.motor_rate;
        let mut body = Twist::zeros();
        if let Some(inv) = &self.body_factor {
            let rhs0 = self.root * prescribed + p0;
            let nb = self.n_body;
            for a in 0..nb {
                let v: f64 = (0..nb).map(|b| inv[(a, b)] * (loads.body[b] - rhs0[self.body_free[b]])).sum();
                body_rates[a] = v;
                body[self.body_free[a]] = v;
            }
        }
        let mut t = body + prescribed;
        // (t = 0 for a pure generalized-force solve without a body: the Jacobian's columns)
        let motor_torque = if loads.motor_rate == 0.0 && self.body_factor.is_none() {
            self.motor.dot(&p0)
        } else {
            self.motor.dot(&(self.root * t + p0))
        };
        // root to tip, the coordinates of a joint inboard first: q̇_c = z_c − u_c·T/d_c
        for cf in self.coordinates.iter().rev() {
            let rate = joint_rates[cf.slot] - cf.d_inv * cf.u.dot(&t);
            joint_rates[cf.slot] = rate;
            t += cf.s * rate;
        }
        motor_torque
    }

    /// [`Articulated::solve_into`] for `m` loads at once, with the motor held (rate 0) and no
    /// bias: load r is `rhs[r·n .. (r+1)·n]`, n = body directions + joint coordinates (body
    /// first), its rates go to the same slots of `x` and its motor torque to `torques[r]`. Each
    /// sweep takes the coordinates in turn with every load inside, so the m recursions, each a
    /// chain of dependent steps, overlap instead of running one after the other.
    pub fn solve_many(&self, m: usize, rhs: &[f64], x: &mut [f64], torques: &mut [f64]) {
        let (nb, nc) = (self.n_body, self.n_coords);
        let n = nb + nc;
        assert!(rhs.len() == n * m && x.len() == n * m && torques.len() == m, "m loads of n each");
        let mut p = vec![Wrench::zeros(); m];
        for cf in &self.coordinates {
            for (r, pr) in p.iter_mut().enumerate() {
                let zc = cf.d_inv * (rhs[r * n + nb + cf.slot] - cf.s.dot(pr));
                x[r * n + nb + cf.slot] = zc;
                *pr += cf.u * zc;
            }
        }
        let mut t = vec![Twist::zeros(); m];
        for r in 0..m {
            let p0 = p[r];
            if let Some(inv) = &self.body_factor {
                let mut body = Twist::zeros();
                for a in 0..nb {
                    let v: f64 = (0..nb).map(|b| inv[(a, b)] * (rhs[r * n + b] - p0[self.body_free[b]])).sum();
                    x[r * n + a] = v;
                    body[self.body_free[a]] = v;
                }
                t[r] = body;
                torques[r] = self.motor.dot(&(self.root * body + p0));
            } else {
                torques[r] = self.motor.dot(&p0);
            }
        }
        for cf in self.coordinates.iter().rev() {
            for (r, tr) in t.iter_mut().enumerate() {
                let slot = r * n + nb + cf.slot;
                let rate = x[slot] - cf.d_inv * cf.u.dot(tr);
                x[slot] = rate;
                *tr += cf.s * rate;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A random-looking symmetric positive definite resistance.
    fn resistance(seed: usize) -> Resistance {
        let b = Resistance::from_fn(|i, j| (((i * 7 + j * 3 + seed * 5) % 11) as f64 - 5.0) / 5.0);
        b.transpose() * b + Resistance::identity() * 0.1
    }

    #[test]
    fn the_recursion_solves_the_dense_balance() {
        // a revolute, a universal, a locked and a spherical joint under a free body
        let twists: Vec<Twist> = (0..6).map(|i| Twist::from_fn(|r, _| ((r * 3 + i * 5) % 7) as f64 - 3.0)).collect();
        let joint_dims = [1, 2, 0, 3];
        let levels: Vec<Resistance> = (0..5).map(resistance).collect();
        let motor = Twist::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let body_free = [0usize, 2, 3, 5];
        let chain = Chain {
            levels: &levels,
            joint_dims: &joint_dims,
            coordinates: &twists,
            body: resistance(9),
            body_free: &body_free,
            motor,
        };
        let bias: Vec<Wrench> = (0..5).map(|l| Wrench::from_fn(|r, _| (r + l) as f64 * 0.1 - 0.2)).collect();
        let tau = [0.3, -0.2, 0.5, 0.1, -0.4, 0.7];
        let fb = [0.05, 0.0, -0.1, 0.2];
        let loads = Loads { motor_rate: 1.7, joint: &tau, body: &fb, bias: Some(&bias) };
        let motion = Articulated::new(&chain).unwrap().solve(&loads);
        // dense: columns (body, motor, joints) with their levels, M = Σ_levels Jᵀ R J
        let mut cols: Vec<(Twist, usize)> = body_free.iter().map(|&c| (Twist::ith(c, 1.0), 0)).collect();
        cols.push((motor, 0));
        let mut next = twists.iter();
        for (j, &k) in joint_dims.iter().enumerate() {
            for s in next.by_ref().take(k) {
                cols.push((*s, j + 1));
            }
        }
        let n = cols.len();
        let mut m = DMatrix::<f64>::zeros(n, n);
        let mut q = DVector::<f64>::zeros(n);
        for a in 0..n {
            for b in 0..n {
                let top = cols[a].1.max(cols[b].1);
                let c: Resistance = levels[top..].iter().sum();
                m[(a, b)] = cols[a].0.dot(&(c * cols[b].0));
            }
            let w: Wrench = bias[cols[a].1..].iter().sum();
            q[a] = -cols[a].0.dot(&w);
        }
        for a in 0..body_free.len() {
            for b in 0..body_free.len() {
                m[(a, b)] += chain.body[(body_free[a], body_free[b])];
            }
            q[a] += fb[a];
        }
        for (i, t) in tau.iter().enumerate() {
            q[body_free.len() + 1 + i] += t;
        }
        let th = body_free.len();
        let free: Vec<usize> = (0..n).filter(|&i| i != th).collect();
        let mff = DMatrix::<f64>::from_fn(n - 1, n - 1, |i, j| m[(free[i], free[j])]);
        let rhs = DVector::<f64>::from_fn(n - 1, |i, _| q[free[i]] - m[(free[i], th)] * 1.7);
        let uf = mff.lu().solve(&rhs).unwrap();
        let got: Vec<f64> = motion.body_rates.iter().chain(&motion.joint_rates).copied().collect();
        for (g, r) in got.iter().zip(uf.iter()) {
            assert!((g - r).abs() < 1e-12 * uf.amax(), "{g} vs {r}");
        }
        let mut u = DVector::<f64>::zeros(n);
        for (i, &f) in free.iter().enumerate() {
            u[f] = uf[i];
        }
        u[th] = 1.7;
        let torque = (0..n).map(|b| m[(th, b)] * u[b]).sum::<f64>() - q[th];
        assert!((motion.motor_torque - torque).abs() < 1e-12 * torque.abs().max(1.0));
    }

    #[test]
    fn many_loads_at_once_equal_one_at_a_time() {
        // the joints of the dense test under a free body, with and without it
        let twists: Vec<Twist> = (0..6).map(|i| Twist::from_fn(|r, _| ((r * 5 + i * 3) % 7) as f64 - 3.0)).collect();
        let joint_dims = [1, 2, 0, 3];
        let levels: Vec<Resistance> = (0..5).map(|l| resistance(l + 2)).collect();
        let motor = Twist::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        for body_free in [&[][..], &[1usize, 2, 4][..]] {
            let chain = Chain {
                levels: &levels,
                joint_dims: &joint_dims,
                coordinates: &twists,
                body: resistance(7),
                body_free,
                motor,
            };
            let factor = Articulated::new(&chain).unwrap();
            let (nb, n, m) = (body_free.len(), body_free.len() + 6, 4);
            let rhs: Vec<f64> = (0..n * m).map(|k| ((k * 7 % 13) as f64 - 6.0) / 3.0).collect();
            let (mut x, mut torques) = (vec![0.0; n * m], vec![0.0; m]);
            factor.solve_many(m, &rhs, &mut x, &mut torques);
            for r in 0..m {
                let load = &rhs[r * n..(r + 1) * n];
                let loads = Loads { motor_rate: 0.0, joint: &load[nb..], body: &load[..nb], bias: None };
                let one = factor.solve(&loads);
                let got = &x[r * n..(r + 1) * n];
                let want: Vec<f64> = one.body_rates.iter().chain(&one.joint_rates).copied().collect();
                let scale = want.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                for (g, w) in got.iter().zip(&want) {
                    assert!((g - w).abs() <= 1e-14 * scale, "load {r}: {g} vs {w}");
                }
                assert!((torques[r] - one.motor_torque).abs() <= 1e-14 * one.motor_torque.abs().max(scale));
            }
        }
    }
}
