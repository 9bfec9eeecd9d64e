//! Inertia of the body, crank and links: the balance as equations of motion (`inertia = true`).
//!
//! With inertia the generalized velocities u are state ([`crate::state::StateLayout`]) and the
//! balance of SPEC §5 gains the rate of change of every piece's momentum:
//!
//! ```text
//! Σ_k J_kᵀ [ M_k (J_k u̇ + J̇_k u) + V_k ×* (M_k V_k) ] = Q_elastic + Q_gravity − Σ_k J_kᵀ R_k V_k + Q_constraint
//! ```
//!
//! with V_k = J_k u the twist of piece k, M_k its 6×6 spatial inertia about the body centre X
//! (world axes; the fluid's added mass included when `added_mass` is on), R_k its local drag
//! resistance (walls included) and ×* the spatial cross product of forces,
//! (v, ω) ×* (f, n) = (ω × f, v × f + ω × n). The motor rate θ̇ = ω(t) of a rate drive stays
//! prescribed (θ̈ from the drive's ramp); held body directions have u = u̇ = 0. With a torque or
//! motor drive θ̇ is a velocity of the state and θ̈ an unknown: the accelerations are linear in it,
//! u̇ = u̇₀ + θ̈ u̇₁ and T = T₀ + θ̈ T₁ (u̇₀, T₀ with θ̈ = 0 and every load; u̇₁, T₁ at unit θ̈ without
//! loads, T₁ the rotational inertia the motor sees with everything else free), and the drive's
//! line T = T_d − c θ̇ gives θ̈ = (T_d − c θ̇ − T₀)/T₁ (the rotor itself massless).
//!
//! Every quantity is taken in the inertial frame whose origin coincides with X at the instant of
//! evaluation, so that the twists ξ_a of [`super::Assembly`] are Plücker coordinates about a fixed
//! point and their rates are spatial cross products: a body translation is constant, a body
//! rotation about X is carried by the translation, ξ̇ = (U, 0) × ξ, and the motor and every joint
//! coordinate are carried by the coordinates before them, ξ̇_a = (Σ_{b<a} ξ_b u_b) × ξ_a (the
//! product-of-exponentials order of the chain). The velocity-product (Coriolis and centrifugal)
//! bias of level ℓ is then M_ℓ Σ_{a: level ≤ ℓ} ξ̇_a u_a + V_ℓ ×* (M_ℓ V_ℓ).
//!
//! The accelerations follow from the articulated-body algorithm (Featherstone, "Rigid Body
//! Dynamics Algorithms", 2008, ch. 7): the recursion of [`crate::multibody`] with the level
//! inertias in place of the resistances, the drag, elastic, gravity and velocity-product terms as
//! bias wrenches and generalized forces, and θ̈ as the prescribed motor rate; O(N).
//!
//! # Mass properties
//! - Link i: a cylinder of its drag radius a_i, or, with the `section` stiffness law and a
//!   rectangular section, the w × h rectangle (tapered at the link centre), of length L_i and
//!   density ρ_s (`tail.density`, default the fluid's): m = ρ_s A L; about its centre
//!   I_axial = m a²/2, I_transverse = m (L²/12 + a²/4) (circle), or m (L² + w²)/12 about the
//!   height axis, m (L² + h²)/12 about the width axis, m (w² + h²)/12 about the link (rectangle).
//! - The crank: a cylinder of `crank.radius` (default the filament's) and `crank.length`, of the
//!   filament's density.
//! - The body: a sphere of `body.density` (default the fluid's), m = (4/3)πR³ρ_b, I = (2/5)mR²;
//!   a resistance-matrix body has the 6×6 `body.inertia` (body axes, about its centre).
//! - Added mass (`added_mass = true`): ρ_f A per unit length across a link or the crank, none along
//!   it (A = πa², for a rectangle its area: the circle of equal area), so ρ_f A L across and
//!   ρ_f A L³/12 on the transverse rotations; ½ρ_f V on the translation of a spherical body; none
//!   for a resistance-matrix body (include it in `body.inertia`). The added masses of different
//!   pieces do not interact (local, like the drag).

use super::*;
use crate::model::{SectionSpec, StiffnessSpec};
use crate::multibody::Motion;

/// The mass properties of one rigid piece, in its own frame (x: the first joint axis, y, z: along
/// the piece) about its centre.
#[derive(Debug, Clone, PartialEq)]
pub struct MassPiece {
    /// Index of the link (None for the crank).
    pub link: Option<usize>,
    /// Mass of the piece [kg].
    pub mass: f64,
    /// Added mass of the fluid across the piece [kg] (0 without `added_mass`).
    pub added_mass: f64,
    /// Linear inertia along the frame axes [kg] (mass plus added mass across).
    pub linear: [f64; 3],
    /// Rotary inertia about the frame axes through the centre [kg·m²].
    pub rotary: [f64; 3],
}

/// Mass properties of the assembly.
#[derive(Debug, Clone, PartialEq)]
pub struct MassModel {
    /// Crank (if it has a length) and links.
    pub pieces: Vec<MassPiece>,
    /// Spatial inertia of the body about its centre in body axes, [momentum; angular momentum]
    /// = M [U; Ω] [kg, kg·m, kg·m²].
    pub body: SMatrix<f64, 6, 6>,
}

/// (mass, rotary about (x, y, z), added mass, added rotary about (x, y, z)) of a straight piece of
/// length `l`, cross-section area `area` and second moments about its centre.
fn piece_properties(model: &Model, link: Option<usize>, l: f64, section: Section) -> MassPiece {
    let rho = model.tail_density();
    let (area, ix, iy, iz) = match section {
        Section::Circle { radius: a } => {
            let area = PI * a * a;
            (area, l * l / 12.0 + a * a / 4.0, l * l / 12.0 + a * a / 4.0, a * a / 2.0)
        }
        Section::Rectangle { width: w, height: h } => {
            (w * h, (l * l + w * w) / 12.0, (l * l + h * h) / 12.0, (w * w + h * h) / 12.0)
        }
    };
    let mass = rho * area * l;
    let added = if model.added_mass { model.fluid.density * area * l } else { 0.0 };
    MassPiece {
        link,
        mass,
        added_mass: added,
        linear: [mass + added, mass + added, mass],
        rotary: [mass * ix + added * l * l / 12.0, mass * iy + added * l * l / 12.0, mass * iz],
    }
}

#[derive(Debug, Clone, Copy)]
enum Section {
    Circle { radius: f64 },
    Rectangle { width: f64, height: f64 },
}

impl MassModel {
    /// The mass properties of `model` (see the module docs).
    pub fn new(model: &Model) -> Result<MassModel> {
        let mut pieces = Vec::new();
        if model.crank.length > 0.0 {
            let a = model.crank.radius.unwrap_or(model.tail.filament_radius);
            pieces.push(piece_properties(model, None, model.crank.length, Section::Circle { radius: a }));
        }
        let radii = model.link_radii();
        let lengths = model.link_lengths();
        let (starts, _) = model.arc_positions();
        let rectangle = match &model.tail.stiffness {
            Some(StiffnessSpec::Section { section: SectionSpec::Rectangular { width, height }, .. })
                if model.tail.joint != JointKind::Locked =>
            {
                Some((*width, *height))
            }
            _ => None,
        };
        for i in 0..model.tail.n_links {
            let section = match rectangle {
                Some((w, h)) => {
                    let f = model.taper_factor(starts[i] + 0.5 * lengths[i]);
                    Section::Rectangle { width: w * f, height: h * f }
                }
                None => Section::Circle { radius: radii[i] },
            };
            pieces.push(piece_properties(model, Some(i), lengths[i], section));
        }
        let body =
            match &model.body {
                BodySpec::Sphere { radius, density } => {
                    let volume = 4.0 / 3.0 * PI * radius.powi(3);
                    let m = volume * density.unwrap_or(model.fluid.density);
                    let added = if model.added_mass { 0.5 * model.fluid.density * volume } else { 0.0 };
                    let rot = 0.4 * m * radius * radius;
                    SMatrix::<f64, 6, 6>::from_diagonal(&SMatrix::<f64, 6, 1>::from_column_slice(&[
                        m + added,
                        m + added,
                        m + added,
                        rot,
                        rot,
                        rot,
                    ]))
                }
                BodySpec::Resistance { inertia, .. } => match inertia {
                    Some(m) => SMatrix::<f64, 6, 6>::from_fn(|i, j| m[i][j]),
                    None => return Err(CoreError::invalid(
                        "body.inertia",
                        "missing",
                        "a symmetric positive definite 6x6 inertia when inertia = true with a resistance-matrix body",
                    )),
                },
            };
        let total: f64 = pieces.iter().map(|p| p.mass + p.added_mass).sum();
        if total.is_nan() || total <= 0.0 {
            return Err(CoreError::invalid(
                "tail.density",
                model.tail_density(),
                "a density > 0 kg/m³ (or added_mass = true) when inertia = true: the chain has no mass",
            ));
        }
        Ok(MassModel { pieces, body })
    }

    /// Total mass of the crank and links (without added mass) [kg].
    pub fn chain_mass(&self) -> f64 {
        self.pieces.iter().map(|p| p.mass).sum()
    }
}

/// The spatial inertia about the reference point of a piece with linear inertia `a` and rotary
/// inertia `b` (world axes, about its centre) at `rel` = c − X: Sᵀ diag(A, B) S with
/// S(v, ω) = (v + ω × rel, ω).
pub fn spatial_inertia_about(a: &Matrix3<f64>, b: &Matrix3<f64>, rel: &Vector3<f64>) -> Resistance {
    let rx = rel.cross_matrix();
    let mut out = Resistance::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
    let off = -(a * rx);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&off);
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&off.transpose());
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&(b - rx * a * rx));
    out
}

/// The spatial cross product of a motion with a force: (v, ω) ×* (f, n) = (ω × f, v × f + ω × n).
pub fn force_cross(m: &Twist, f: &Wrench) -> Wrench {
    let (v, w) = (Vector3::new(m[0], m[1], m[2]), Vector3::new(m[3], m[4], m[5]));
    let (ff, n) = (Vector3::new(f[0], f[1], f[2]), Vector3::new(f[3], f[4], f[5]));
    twist(&w.cross(&ff), &(v.cross(&ff) + w.cross(&n)))
}

/// The inertial bias wrench of one level, M B + V ×* (M V) (M its inertia, V its twist, B its
/// bias acceleration): both products in one sweep over the columns of M.
fn level_bias(m: &Resistance, v: &Twist, b: &Twist) -> Wrench {
    // the columns of M, and the twists, as arrays
    let ms = &m.data.0;
    let (bs, vs) = (&b.data.0[0], &v.data.0[0]);
    let (mut mb, mut mv) = ([0.0; 6], [0.0; 6]);
    for j in 0..6 {
        for i in 0..6 {
            mb[i] += ms[j][i] * bs[j];
            mv[i] += ms[j][i] * vs[j];
        }
    }
    let (mb, mv) = (Wrench::from(mb), Wrench::from(mv));
    mb + force_cross(v, &mv)
}

/// The velocity-product terms of one inertial evaluation.
pub(super) struct Dynamics {
    /// Spatial inertia of every level about X.
    pub(super) inertia: Vec<Resistance>,
    /// Twist of every level.
    pub(super) twist: Vec<Twist>,
    /// Bias acceleration of every level, Σ ξ̇_a u_a.
    pub(super) bias: Vec<Twist>,
    /// ξ̇_a of every column (body free directions, motor, joint coordinates).
    pub(super) xidot: Vec<Twist>,
    /// The bias wrench of every level, the load of the solve: inertial, drag, minus weight
    /// ([`Assembly::inertial_solve`] fills it; empty until then).
    pub(super) wrench: Vec<Wrench>,
    /// The body's inertia (world, about X), twist and bias acceleration.
    pub(super) body_inertia: Resistance,
    pub(super) body_twist: Twist,
    pub(super) body_bias: Twist,
}

/// The vectors of a [`Dynamics`], kept per thread for the next evaluation (their contents are
/// not used).
#[derive(Default)]
struct DynamicsBuffers {
    inertia: Vec<Resistance>,
    twist: Vec<Twist>,
    bias: Vec<Twist>,
    xidot: Vec<Twist>,
    wrench: Vec<Wrench>,
}

thread_local! {
    /// The buffers of dropped [`Dynamics`] of this thread (a chain's levels are larger than the
    /// allocator's per-thread cache keeps).
    static SPARE_DYNAMICS: Spares<DynamicsBuffers> = const { std::cell::RefCell::new(Vec::new()) };
}

impl Drop for Dynamics {
    fn drop(&mut self) {
        let buffers = DynamicsBuffers {
            inertia: std::mem::take(&mut self.inertia),
            twist: std::mem::take(&mut self.twist),
            bias: std::mem::take(&mut self.bias),
            xidot: std::mem::take(&mut self.xidot),
            wrench: std::mem::take(&mut self.wrench),
        };
        keep_spare(&SPARE_DYNAMICS, buffers);
    }
}

/// One solve of the equations of motion: the terms at the state and the accelerations.
pub(super) struct InertialSolve {
    pub(super) kin: Kinematics,
    /// Motor rate θ̇ [rad/s].
    pub(super) omega: f64,
    /// Generalized velocities (body free, θ̇, joints), physical units.
    pub(super) u: DVector<f64>,
    pub(super) dy: Dynamics,
    /// The body's resistance (world, about X), when the body has free directions.
    pub(super) body_resistance: Option<Resistance>,
    /// Accelerations of the free body directions and the joints, the motor torque.
    pub(super) motion: Motion,
    /// Motor acceleration θ̈ [rad/s²].
    pub(super) omega_dot: f64,
    /// The articulated factor of the mass matrix (motor held), for the Jacobian's columns.
    pub(super) factor: RecycledFactor,
}

impl Assembly {
    /// Mass properties (with `inertia`).
    pub fn mass_model(&self) -> Option<&MassModel> {
        self.masses.as_ref()
    }

    /// The motor rate at (t, y): the state's θ̇ slot of a free motor (times the velocity scale),
    /// else the drive's ω(t).
    pub(super) fn motor_rate_of(&self, time: f64, y: &[f64]) -> f64 {
        match self.layout.motor_rate() {
            Some(slot) => self.velocity_scale * y[slot],
            None => self.drive.omega_at(time),
        }
    }

    /// The generalized velocities u (body free, θ̇, joints) at (t, y) with `inertia`: from the
    /// state (times the velocity scale), θ̇ = `omega`.
    pub(super) fn state_velocities(&self, y: &[f64], omega: f64) -> DVector<f64> {
        let nb = self.body_free.len();
        let c = self.velocity_scale;
        let mut u = DVector::<f64>::zeros(nb + 1 + self.n_joint);
        for (a, v) in y[self.layout.body_rates()].iter().enumerate() {
            u[a] = c * v;
        }
        u[nb] = omega;
        for (j, v) in y[self.layout.joint_rates()].iter().enumerate() {
            u[nb + 1 + j] = c * v;
        }
        u
    }

    /// Level inertias, twists and bias accelerations at the pose of `kin` with velocities `u`.
    pub(super) fn dynamics_terms(&self, masses: &MassModel, kin: &Kinematics, u: &DVector<f64>) -> Dynamics {
        let (wp, cols, xi) = (&kin.wp, &kin.cols, &kin.xi);
        let nb = self.body_free.len();
        let levels = self.chain.n_links() + 1;
        let DynamicsBuffers { mut inertia, twist: mut twist_l, mut bias, mut xidot, mut wrench } =
            take_spare(&SPARE_DYNAMICS).unwrap_or_default();
        // every level is written below
        inertia.resize_with(levels, Resistance::zeros);
        inertia.truncate(levels);
        wrench.clear();
        let x = wp.body_centre;
        // every level is written before anything is added to it: the levels below `next` are
        // (the pieces come in level order: the crank on level 0, link i on i + 1)
        let mut next = 0;
        for p in &masses.pieces {
            let (centre, frame, level) = match p.link {
                None => {
                    let t = (wp.points[0] - wp.crank_base).normalize();
                    // a circular section: any frame with z along the crank
                    let e = if t.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
                    let fx = e.cross(&t).normalize();
                    let fy = t.cross(&fx);
                    (0.5 * (wp.crank_base + wp.points[0]), Matrix3::from_columns(&[fx, fy, t]), 0)
                }
                Some(i) => (0.5 * (wp.points[i] + wp.points[i + 1]), wp.frames[i], i + 1),
            };
            let written = level < next;
            if !written {
                inertia[next..level].iter_mut().for_each(|m| m.fill(0.0));
                next = level + 1;
            }
            if p.linear[0] == p.linear[1] && p.rotary[0] == p.rotary[1] {
                // axisymmetric about the piece (a circular section): A = a₀ I + (a₂ − a₀) ttᵀ and
                // B = b₀ I + (b₂ − b₀) ttᵀ, the form of a local drag resistance
                let form = crate::drag::LinkResistance {
                    force_isotropic: p.linear[0],
                    force_axial: p.linear[2] - p.linear[0],
                    moment_isotropic: p.rotary[0],
                    moment_axial: p.rotary[2] - p.rotary[0],
                };
                let t: Vector3<f64> = frame.column(2).into();
                if written {
                    add_piece_resistance_about(&mut inertia[level], &form, &t, &(centre - x));
                } else {
                    set_piece_resistance_about(&mut inertia[level], &form, &t, &(centre - x));
                }
            } else {
                let a = frame * Matrix3::from_diagonal(&Vector3::from(p.linear)) * frame.transpose();
                let b = frame * Matrix3::from_diagonal(&Vector3::from(p.rotary)) * frame.transpose();
                let piece = spatial_inertia_about(&a, &b, &(centre - x));
                if written {
                    inertia[level] += piece;
                } else {
                    inertia[level] = piece;
                }
            }
        }
        inertia[next..].iter_mut().for_each(|m| m.fill(0.0));
        let (body_u, body_w) = self.body_twist(u);
        let translation = twist(&body_u, &Vector3::zeros());
        // one sweep over the columns, which come in level order: the level twists Σ ξ_a u_a and
        // bias accelerations Σ ξ̇_a u_a are the running sums after a level's last column (a level
        // without a column of its own, behind a locked joint, moves with the one before it)
        xidot.clear();
        twist_l.clear();
        bias.clear();
        let (mut prefix, mut prefix_bias, mut body_bias) = (Twist::zeros(), Twist::zeros(), Twist::zeros());
        for a in 0..cols.len() {
            let d = if a < nb {
                if self.body_free[a] < 3 {
                    Twist::zeros()
                } else {
                    motion_cross(&translation, &xi[a])
                }
            } else {
                motion_cross(&prefix, &xi[a])
            };
            let level = cols[a].level;
            debug_assert!(level + 1 >= twist_l.len(), "columns in level order");
            while twist_l.len() < level {
                twist_l.push(prefix);
                bias.push(prefix_bias);
            }
            prefix += xi[a] * u[a];
            prefix_bias += d * u[a];
            if a + 1 == nb {
                body_bias = prefix_bias;
            }
            xidot.push(d);
            if twist_l.len() == level {
                twist_l.push(prefix);
                bias.push(prefix_bias);
            } else {
                twist_l[level] = prefix;
                bias[level] = prefix_bias;
            }
        }
        twist_l.resize(levels, prefix);
        bias.resize(levels, prefix_bias);
        // a held body (0 DOF) never moves: its inertia never enters
        let body_inertia = if nb == 0 {
            Resistance::zeros()
        } else {
            let b = wp.body_rotation;
            let mut rot6 = Resistance::zeros();
            rot6.fixed_view_mut::<3, 3>(0, 0).copy_from(&b);
            rot6.fixed_view_mut::<3, 3>(3, 3).copy_from(&b);
            rot6 * masses.body * rot6.transpose()
        };
        let body_twist = twist(&body_u, &body_w);
        Dynamics { inertia, twist: twist_l, bias, xidot, wrench, body_inertia, body_twist, body_bias }
    }

    /// The terms of the equations of motion at (t, y) and the accelerations they give.
    pub(super) fn inertial_solve(&self, time: f64, y: &[f64]) -> std::result::Result<InertialSolve, Stop> {
        let masses = self.masses.as_ref().expect("inertial balance without mass properties");
        if !y.iter().all(|v| v.is_finite()) {
            return Err(Stop { status: Status::NonFinite, message: format!("non-finite state at t = {time}") });
        }
        let kin = self.kinematics(y)?;
        let omega = self.motor_rate_of(time, y);
        let law = self.drive.law_at(time);
        let u = self.state_velocities(y, omega);
        let mut dy = self.dynamics_terms(masses, &kin, &u);
        let body_resistance = self.body_world(&kin.wp);
        // the drag wrenches piece by piece: the level resistances are formed for the Jacobian only
        let levels = dy.inertia.len();
        dy.wrench.extend((0..levels).map(|l| level_bias(&dy.inertia[l], &dy.twist[l], &dy.bias[l])));
        self.add_level_drag(&kin, &dy.twist, &mut dy.wrench);
        self.subtract_level_weights(&kin, &mut dy.wrench);
        let mb = &dy.body_inertia;
        let mut body_load = [0.0; 6];
        if !self.body_free.is_empty() {
            let mut body_wrench = mb * dy.body_bias + force_cross(&dy.body_twist, &(mb * dy.body_twist));
            if let Some(r) = &body_resistance {
                body_wrench += r * dy.body_twist;
            }
            for (load, &c) in body_load.iter_mut().zip(&self.body_free) {
                *load = -body_wrench[c];
            }
        }
        let body_load = &body_load[..self.body_free.len()];
        let springs: Vec<f64> =
            y[self.layout.joints()].iter().zip(&self.springs).map(|(q, law)| law.torque(*q)).collect();
        let nb = self.body_free.len();
        let chain = MultibodyChain {
            levels: &dy.inertia,
            joint_dims: &self.joint_dims,
            coordinates: &kin.xi[nb + 1..],
            body: *mb,
            body_free: &self.body_free,
            motor: kin.xi[nb],
        };
        let singular = || Stop { status: Status::NonFinite, message: format!("singular inertia matrix at t = {time}") };
        let factor = RecycledFactor::new(&chain).ok_or_else(singular)?;
        let held = match law {
            DriveLaw::Rate(_) => self.drive.omega_rate_at(time),
            DriveLaw::Torque { .. } => 0.0,
        };
        let loads = Loads { motor_rate: held, joint: &springs, body: body_load, bias: Some(&dy.wrench) };
        let mut motion = factor.solve(&loads);
        let omega_dot = match law {
            DriveLaw::Rate(_) => held,
            DriveLaw::Torque { torque, damping } => {
                // the unit motor acceleration without loads: T₁ and u̇₁
                let unit = factor.unit_motor();
                let accel = (torque - damping * omega - motion.motor_torque) / unit.motor_torque;
                if !(unit.motor_torque > 0.0 && accel.is_finite()) {
                    return Err(singular());
                }
                motion.body_rates.iter_mut().zip(&unit.body_rates).for_each(|(a, b)| *a += accel * b);
                motion.joint_rates.iter_mut().zip(&unit.joint_rates).for_each(|(a, b)| *a += accel * b);
                motion.motor_torque += accel * unit.motor_torque;
                accel
            }
        };
        Ok(InertialSolve { kin, omega, u, dy, body_resistance, motion, omega_dot, factor })
    }

    /// The equations of motion at (t, y): q̇ and u̇ into `dydt`, the read-out when asked.
    pub(super) fn balance_inertial(
        &self,
        time: f64,
        y: &[f64],
        dydt: &mut [f64],
        readout: bool,
        keep: bool,
    ) -> std::result::Result<Option<Evaluation>, Stop> {
        let solve = self.inertial_solve(time, y)?;
        let c = self.velocity_scale;
        if let Some(slot) = self.layout.motor_rate() {
            dydt[slot] = solve.omega_dot / c;
        }
        for (slot, a) in self.layout.body_rates().zip(&solve.motion.body_rates) {
            dydt[slot] = a / c;
        }
        for (slot, a) in self.layout.joint_rates().zip(&solve.motion.joint_rates) {
            dydt[slot] = a / c;
        }
        // the configuration's rates, and every rate checked finite
        self.state_rates(time, y, &solve.u, solve.omega, dydt)?;
        if !readout {
            // the rates before a Jacobian ([`OdeSystem::rates_before_jacobian`]) keep their terms
            // for it; the Jacobian recomputes them for any other state
            if keep && self.inertial_jacobian_available() {
                self.solve_cache.store(time, y, solve);
            }
            return Ok(None);
        }
        let InertialSolve { kin, u, dy, omega, motion, omega_dot, .. } = solve;
        let Motion { body_rates, joint_rates, motor_torque } = motion;
        let nb = self.body_free.len();
        let levels = dy.inertia.len();
        let mb = &dy.body_inertia;
        // the rate of change of the assembly's momentum about X: what the holding wrench adds
        let mut udot = DVector::<f64>::zeros(u.len());
        udot.rows_mut(0, nb).copy_from_slice(&body_rates);
        udot[nb] = omega_dot;
        udot.rows_mut(nb + 1, self.n_joint).copy_from_slice(&joint_rates);
        let acc = level_twists(&kin.cols, &kin.xi, &udot, levels);
        let mut momentum_rate = Wrench::zeros();
        for l in 0..levels {
            let m = &dy.inertia[l];
            momentum_rate += m * (dy.bias[l] + acc[l]) + force_cross(&dy.twist[l], &(m * dy.twist[l]));
        }
        let body_acc = (0..nb).fold(dy.body_bias, |s, a| s + kin.xi[a] * udot[a]);
        momentum_rate += mb * body_acc + force_cross(&dy.body_twist, &(mb * dy.body_twist));
        let solution = Solution {
            u,
            motor_torque,
            motor_column: None,
            motor: None,
            coupled: None,
            factor: FreeFactor::Empty,
            inertial: Some(momentum_rate),
        };
        self.read_out(time, &kin, &solution, omega, dydt).map(Some)
    }

    /// The slowest viscous relaxation rate of the generalized velocities at the pose of `y`
    /// [1/s] (with `inertia`): the smallest λ of D x = λ M x over the free coordinates (the free
    /// body directions and the joints), D the drag and M the mass matrix of the balance
    /// (Σ_k J_kᵀ R_k J_k and Σ_k J_kᵀ M_k J_k). None without inertia, without a free
    /// coordinate, or when M is not positive definite or D not positive definite.
    pub fn velocity_relaxation_rate(&self, y: &[f64]) -> Option<f64> {
        let masses = self.masses.as_ref()?;
        let kin = self.kinematics(y).ok()?;
        let terms = self.level_terms(&kin);
        let nb = self.body_free.len();
        let (cols, xi) = (&kin.cols, &kin.xi);
        let dy = self.dynamics_terms(masses, &kin, &DVector::zeros(cols.len()));
        let (drag, mass) = (suffix_sums(&terms.resistance), suffix_sums(&dy.inertia));
        let body_drag = self.body_world(&kin.wp).unwrap_or_else(Resistance::zeros);
        let free: Vec<usize> = (0..cols.len()).filter(|&a| a != nb).collect();
        let nf = free.len();
        if nf == 0 {
            return None;
        }
        let (mut d, mut m) = (DMatrix::<f64>::zeros(nf, nf), DMatrix::<f64>::zeros(nf, nf));
        for (i, &a) in free.iter().enumerate() {
            for (j, &b) in free.iter().enumerate() {
                let l = cols[a].level.max(cols[b].level);
                d[(i, j)] = xi[a].dot(&(drag[l] * xi[b]));
                m[(i, j)] = xi[a].dot(&(mass[l] * xi[b]));
                if a < nb && b < nb {
                    let (ca, cb) = (self.body_free[a], self.body_free[b]);
                    d[(i, j)] += body_drag[(ca, cb)];
                    m[(i, j)] += dy.body_inertia[(ca, cb)];
                }
            }
        }
        // L⁻¹ D L⁻ᵀ with M = L Lᵀ: symmetric, the same eigenvalues
        let l_inv = m.cholesky()?.l().try_inverse()?;
        let s = &l_inv * d * l_inv.transpose();
        let s = (&s + s.transpose()) * 0.5;
        let rate = s.symmetric_eigenvalues().min();
        (rate.is_finite() && rate > 0.0).then_some(rate)
    }

    /// The error weight of the velocity slots (1 without inertia): the displacement a velocity
    /// error causes, per unit of it. An error δu in a mode m ẍ + ζ ẋ + k x = 0 (x(0) = 0,
    /// ẋ(0) = δu) displaces it by at most m δu/ζ for every spring k ≥ 0, overdamped or not:
    /// while x ≥ 0, (m ẋ + ζ x)˙ = −k x ≤ 0, so at the first maximum ζ x_max ≤ m δu, and the
    /// energy ½mẋ² + ½kx² only decreases after it, so no later excursion is larger. Along any
    /// direction e of the velocities ζ/m = eᵀDe/eᵀMe ≥ λ_min (the Rayleigh quotient of the drag
    /// and mass matrices: λ_min is the slowest viscous relaxation rate of the velocities,
    /// [`Assembly::velocity_relaxation_rate`] at the start pose); with the slots holding u/|ω|, a
    /// slot error δv displaces the chain by at most |ω| δv/λ_min: the weight min(1, |ω|/λ_min)
    /// measures it as that displacement, in the units of the coordinates' tolerance.
    pub fn velocity_error_weight(&self) -> f64 {
        let Some(rate) = self.velocity_relaxation_rate(&self.initial_state()) else {
            return 1.0;
        };
        let w = self.velocity_scale / rate;
        if w > 0.0 && w.is_finite() {
            w.min(1.0)
        } else {
            1.0
        }
    }

    /// Kinetic energy of the pieces and the body at state `y` [J] (with `inertia`; None without).
    pub fn kinetic_energy(&self, time: f64, y: &[f64]) -> Option<f64> {
        let masses = self.masses.as_ref()?;
        let kin = self.kinematics(y).ok()?;
        let u = self.state_velocities(y, self.motor_rate_of(time, y));
        let dy = self.dynamics_terms(masses, &kin, &u);
        let tail: f64 = (0..dy.inertia.len()).map(|l| 0.5 * dy.twist[l].dot(&(dy.inertia[l] * dy.twist[l]))).sum();
        Some(tail + 0.5 * dy.body_twist.dot(&(dy.body_inertia * dy.body_twist)))
    }

    /// Linear momentum [kg·m/s] and angular momentum about the world origin [kg·m²/s] of the
    /// pieces and the body at state `y` (with `inertia`; None without).
    pub fn momentum(&self, time: f64, y: &[f64]) -> Option<([f64; 3], [f64; 3])> {
        let masses = self.masses.as_ref()?;
        let kin = self.kinematics(y).ok()?;
        let u = self.state_velocities(y, self.motor_rate_of(time, y));
        let dy = self.dynamics_terms(masses, &kin, &u);
        let mut h = dy.body_inertia * dy.body_twist;
        for l in 0..dy.inertia.len() {
            h += dy.inertia[l] * dy.twist[l];
        }
        let p = Vector3::new(h[0], h[1], h[2]);
        // about the origin: L_O = L_X + X × p
        let l = Vector3::new(h[3], h[4], h[5]) + kin.wp.body_centre.cross(&p);
        Some((p.into(), l.into()))
    }

    /// The same assembly with the fluid's drag removed and the motor held (θ̇ = 0): the free
    /// motion of the elastic chain in vacuum, which conserves the mechanical energy and, with a
    /// free body, the momentum (a check of the equations of motion). Requires `inertia`.
    pub fn without_fluid(&self) -> Result<Assembly> {
        if self.masses.is_none() {
            return Err(CoreError::invalid("inertia", "false", "true (the free motion in vacuum needs the masses)"));
        }
        let mut a = self.clone();
        a.pieces.clear();
        a.body_resistance = Resistance::zeros();
        a.drive = DriveSpec::default();
        a.link_weights = None;
        a.boundaries.clear();
        Ok(a)
    }

    /// Elastic energy of the joints at state `y` [J] (the springs' potential from the straight
    /// pose, by Gauss–Legendre quadrature of their torques).
    pub fn elastic_energy(&self, y: &[f64]) -> f64 {
        const NODES: [f64; 5] =
            [-0.906_179_845_938_664, -0.538_469_310_105_683, 0.0, 0.538_469_310_105_683, 0.906_179_845_938_664];
        const WEIGHTS: [f64; 5] = [
            0.236_926_885_056_189,
            0.478_628_670_499_366,
            0.568_888_888_888_889,
            0.478_628_670_499_366,
            0.236_926_885_056_189,
        ];
        let mut e = 0.0;
        for (q, law) in y[self.layout.joints()].iter().zip(&self.springs) {
            // E = −∫₀^q T(φ) dφ, in 16 panels of 5-point Gauss–Legendre
            let panels = 16;
            let h = q / panels as f64;
            for p in 0..panels {
                let mid = (p as f64 + 0.5) * h;
                for (x, w) in NODES.iter().zip(&WEIGHTS) {
                    e -= 0.5 * h * w * law.torque(mid + 0.5 * h * x);
                }
            }
        }
        e
    }

    /// The steady-state velocity defect with inertia (for [`crate::steady`]): at the pose `y`
    /// (joint rates zero, body rates from `y`), every piece moving rigidly with the steady motion
    /// of the frame turning with the motor, whose body rates turn with that frame
    /// (u̇_b = Ω_t × u_b, Ω_t = Ω + ω e_motor), the inertial wrenches (centripetal, gyroscopic)
    /// are loads of the inertialess balance; returns the body rates and joint rates that balance
    /// gives (physical units, not scaled). The fixed point has joint rates 0 and body rates equal to
    /// those of `y`. The motor turns at the rate drive's ω(t).
    pub fn steady_velocities(&self, time: f64, y: &[f64]) -> std::result::Result<(Vec<f64>, Vec<f64>), Stop> {
        self.steady_velocities_at(time, y, self.drive.omega_at(time)).map(|(b, j, _)| (b, j))
    }

    /// [`Assembly::steady_velocities`] with the motor turning at `omega` [rad/s] (a torque drive's
    /// candidate rate), and the motor torque that rate takes at this pose.
    pub fn steady_velocities_at(
        &self,
        time: f64,
        y: &[f64],
        omega: f64,
    ) -> std::result::Result<(Vec<f64>, Vec<f64>, f64), Stop> {
        let masses = self.masses.as_ref().expect("steady velocities without mass properties");
        let kin = self.kinematics(y)?;
        let terms = self.level_terms(&kin);
        let u = self.state_velocities(y, omega);
        let dy = self.dynamics_terms(masses, &kin, &u);
        let nb = self.body_free.len();
        let udot_body = self.steady_body_acceleration(&kin, &u, omega);
        let mut body_step = Twist::zeros();
        for a in 0..nb {
            body_step += kin.xi[a] * udot_body[a];
        }
        let levels = dy.inertia.len();
        let bias: Vec<Wrench> = (0..levels)
            .map(|l| {
                let m = &dy.inertia[l];
                m * (dy.bias[l] + body_step) + force_cross(&dy.twist[l], &(m * dy.twist[l])) - terms.weight[l]
            })
            .collect();
        let mb = &dy.body_inertia;
        let body_wrench = mb * (dy.body_bias + body_step) + force_cross(&dy.body_twist, &(mb * dy.body_twist));
        let body_load: Vec<f64> = self.body_free.iter().map(|&c| -body_wrench[c]).collect();
        let springs: Vec<f64> =
            y[self.layout.joints()].iter().zip(&self.springs).map(|(q, law)| law.torque(*q)).collect();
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
        let factor = Articulated::new(&chain).ok_or_else(singular)?;
        let loads = Loads { motor_rate: omega, joint: &springs, body: &body_load, bias: Some(&bias) };
        let motion = factor.solve(&loads);
        Ok((motion.body_rates, motion.joint_rates, motion.motor_torque))
    }

    /// u̇_b of the steady motion: the free body rates (U, Ω) turning with the tail frame,
    /// (Ω_t × U, Ω_t × Ω) with Ω_t = Ω + ω e_motor, in the free directions.
    fn steady_body_acceleration(&self, kin: &Kinematics, u: &DVector<f64>, omega: f64) -> Vec<f64> {
        let (body_u, body_w) = self.body_twist(u);
        let turn = body_w + kin.wp.motor_axis * omega;
        let (du, dw) = (turn.cross(&body_u), turn.cross(&body_w));
        self.body_free.iter().map(|&c| if c < 3 { du[c] } else { dw[c - 3] }).collect()
    }

    /// The rates of the state in the frame turning with the steady motion (for the stability of
    /// a steady state with inertia): the joint coordinate rates, the body-rate rates less their
    /// turning with the tail frame, and the joint accelerations (velocity slots in the state's
    /// units, divided by the velocity scale).
    pub fn turning_frame_rates(&self, time: f64, y: &[f64]) -> std::result::Result<Vec<f64>, Stop> {
        let mut dydt = vec![0.0; y.len()];
        self.balance_inertial(time, y, &mut dydt, false, false)?;
        let kin = self.kinematics(y)?;
        let omega = self.motor_rate_of(time, y);
        let u = self.state_velocities(y, omega);
        let turning = self.steady_body_acceleration(&kin, &u, omega);
        let l = self.layout;
        let c = self.velocity_scale;
        let mut out: Vec<f64> = dydt[l.joints()].to_vec();
        out.extend(dydt[l.body_rates()].iter().zip(&turning).map(|(a, t)| a - t / c));
        if let Some(slot) = l.motor_rate() {
            out.push(dydt[slot]);
        }
        out.extend_from_slice(&dydt[l.joint_rates()]);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spatial_inertia_of_a_point_mass_gives_its_momentum() {
        // a point mass m at r moving with the rigid twist (v, ω) about X: p = m(v + ω × r),
        // L_X = r × p
        let m = 2.5;
        let a = Matrix3::identity() * m;
        let rel = Vector3::new(0.3, -0.2, 0.7);
        let big = spatial_inertia_about(&a, &Matrix3::zeros(), &rel);
        let (v, w) = (Vector3::new(0.1, 0.4, -0.3), Vector3::new(-0.5, 0.2, 0.9));
        let h = big * twist(&v, &w);
        let p = m * (v + w.cross(&rel));
        let l = rel.cross(&p);
        assert!((Vector3::new(h[0], h[1], h[2]) - p).norm() < 1e-14);
        assert!((Vector3::new(h[3], h[4], h[5]) - l).norm() < 1e-14);
    }

    #[test]
    fn the_level_sweep_gives_the_level_sums_also_behind_locked_joints() {
        // the running sums of `dynamics_terms` against the per-level sums of `level_twists`, for
        // a chain of revolute joints and a rigid (locked) tail whose levels have no columns
        for joint in ["revolute", "locked"] {
            for dof in [0, 2, 6] {
                let mut v = serde_json::to_value(crate::preset("thesis-flex").unwrap()).unwrap();
                v["tail"]["n_links"] = serde_json::json!(4);
                v["tail"]["joint"] = serde_json::json!(joint);
                if joint == "locked" {
                    v["tail"]["stiffness"] = serde_json::Value::Null;
                } else {
                    v["tail"]["stiffness"]["m"] = serde_json::json!([0.7, 1.7, 1.5, 1.3]);
                }
                v["inertia"] = serde_json::json!(true);
                v["dof"] = serde_json::json!(dof);
                let model: Model = serde_json::from_value(v).unwrap();
                let (assembly, _) = Assembly::new(&model).unwrap();
                let kin = assembly.kinematics(&assembly.initial_state()).unwrap();
                let n = kin.cols.len();
                let u = DVector::<f64>::from_fn(n, |a, _| 0.3 + 0.17 * a as f64 - 0.05 * (a * a) as f64);
                let dy = assembly.dynamics_terms(assembly.masses.as_ref().unwrap(), &kin, &u);
                let levels = assembly.chain.n_links() + 1;
                let twists = level_twists(&kin.cols, &kin.xi, &u, levels);
                let bias = level_twists(&kin.cols, &dy.xidot, &u, levels);
                let scale = twists.iter().chain(&bias).map(|t| t.norm()).fold(0.0, f64::max);
                assert!(scale > 0.0 && dy.twist.len() == levels && dy.bias.len() == levels);
                for l in 0..levels {
                    let (et, eb) = ((dy.twist[l] - twists[l]).norm(), (dy.bias[l] - bias[l]).norm());
                    assert!(et <= 1e-14 * scale && eb <= 1e-14 * scale, "{joint}, dof {dof}, level {l}: {et:e} {eb:e}");
                }
                let nb = assembly.body_free.len();
                let body_bias = (0..nb).fold(Twist::zeros(), |s, a| s + dy.xidot[a] * u[a]);
                assert!((dy.body_bias - body_bias).norm() <= 1e-14 * scale, "{joint}, dof {dof}");
            }
        }
    }
}
