//! The model description of one simulation (SPEC §2–§5): serde, JSON-compatible.
//!
//! The Python layer builds this as JSON; [`Model::from_json`] parses it and maps every serde
//! error to [`CoreError::InvalidParameter`] with the dotted path of the offending field.
//! [`Model::validate`] checks ranges and the validity of the drag law, and returns warnings
//! (the core does no logging; the caller re-emits them).
//!
//! Units are SI everywhere (m, s, kg, N, N·m, Pa·s, rad).

use crate::analytic::rft::Handedness;
use crate::coefficients::{CoefficientSet, LocalDrag, BROKAW_GAMMA};
use crate::design::Helix;
use crate::error::{
    check_finite as finite, check_non_negative as non_negative, check_positive as positive, CoreError, Result,
};
use serde::{Deserialize, Serialize};

/// A Newtonian fluid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Dynamic viscosity μ [Pa·s].
    pub viscosity: f64,
    /// Density ρ [kg/m³].
    pub density: f64,
}

/// The body the tail is attached to.
#[allow(clippy::large_enum_variant)] // a 6×6 matrix inline keeps the model plain data (288 bytes)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum BodySpec {
    /// A sphere of `radius` [m] centred at the body origin: 6πμR, 8πμR³.
    Sphere {
        /// Radius R [m].
        radius: f64,
        /// Density ρ_b [kg/m³] (with `inertia`: m = (4/3)πR³ρ_b, I = (2/5)mR²); default the
        /// fluid's (neutrally buoyant).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        density: Option<f64>,
    },
    /// A 6×6 resistance matrix about the body centre, in body axes:
    /// [force; torque] = −R [U; Ω] (N·s/m, N·s, N·m·s blocks).
    Resistance {
        /// Row-major 6×6 matrix, symmetric positive definite.
        matrix: [[f64; 6]; 6],
        /// With `inertia`: the body's 6×6 inertia about its centre in body axes, row-major,
        /// [momentum; angular momentum] = M [U; Ω] (kg, kg·m, kg·m² blocks; added mass of the
        /// fluid included), symmetric positive definite. Required when `inertia = true`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        inertia: Option<[[f64; 6]; 6]>,
    },
}

impl BodySpec {
    /// Radius of the sphere, or 0 for a general resistance.
    pub fn radius(&self) -> f64 {
        match self {
            BodySpec::Sphere { radius, .. } => *radius,
            BodySpec::Resistance { .. } => 0.0,
        }
    }
}

fn default_true() -> bool {
    true
}
fn default_one() -> f64 {
    1.0
}

/// The rigid link (crank) from the body to the filament base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrankSpec {
    /// Length [m]; may be 0 (no crank).
    pub length: f64,
    /// Tilt from the motor axis about the global y axis [rad] (start pose).
    pub tilt: f64,
    /// Attachment point on the body in body axes [m]; default (0, 0, body radius).
    #[serde(default)]
    pub attachment: Option<[f64; 3]>,
    /// Drag radius [m]; default the filament radius.
    #[serde(default)]
    pub radius: Option<f64>,
    /// Whether the crank feels drag (default true).
    #[serde(default = "default_true")]
    pub drag: bool,
}

/// Kind of the joints between links (SPEC §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum JointKind {
    /// One bending axis (the local x of the link frame).
    #[default]
    Revolute,
    /// Two bending axes: Rx(a)·Ry(b).
    Universal,
    /// Two bending axes and twist: Rx(a)·Ry(b)·Rz(c).
    Spherical,
    /// Rigid tail at prescribed angles.
    Locked,
}

impl JointKind {
    /// Generalized coordinates per joint.
    pub fn coordinates(self) -> usize {
        match self {
            JointKind::Revolute => 1,
            JointKind::Universal => 2,
            JointKind::Spherical => 3,
            JointKind::Locked => 0,
        }
    }
}

/// Cross-section of the filament for the `section` stiffness law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SectionSpec {
    /// Circular, of the (tapered) link radius: I = πr⁴/4, J = πr⁴/2.
    Circular,
    /// Rectangle `width` × `height` [m] at the base (tapered like the radius): bending about the
    /// joint axis uses I₁ = w·h³/12 (the soft axis), the second axis I₂ = h·w³/12.
    Rectangular {
        /// Width w [m] (along the link's local y).
        width: f64,
        /// Height h [m] (along the link's local x, the joint axis direction of the soft bend).
        height: f64,
    },
}

/// Restoring torque law of the joints (SPEC §3). Angles are measured from the straight start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum StiffnessSpec {
    /// T = −sign(φ)|φ/m|^(2j+1) [N·m], φ in rad, per joint (thesis eq 4.51, Table 4.1).
    ///
    /// Every per-joint vector of a stiffness law has N entries, or K ≥ 2 entries given for a
    /// K-link discretisation of the same filament: it is then resampled to N joints (the first
    /// joint, at the crank, maps to the first; the others are interpolated along the filament)
    /// and rescaled so that the moment–curvature law of the filament is the same (angles scale
    /// with the link length, K/N; stiffnesses with its inverse, N/K).
    OddPower {
        /// m per joint [rad] (length N, or K ≥ 2 to resample).
        m: Vec<f64>,
        /// Exponent index j (T ∝ φ^(2j+1)).
        j: u32,
    },
    /// T = −kφ per joint [N·m/rad].
    Linear {
        /// Bending stiffness about the first axis per joint [N·m/rad] (length N).
        k: Vec<f64>,
        /// Second bending axis (universal/spherical) [N·m/rad]; default `k`.
        #[serde(default)]
        k2: Option<Vec<f64>>,
        /// Twist stiffness (spherical) [N·m/rad]; required for spherical joints.
        #[serde(default)]
        k_twist: Option<Vec<f64>>,
    },
    /// k_i = E·I_i/L_i from the (tapered) cross-section (eq 5.17), GJ/L for twist.
    Section {
        /// Young's modulus E [Pa].
        youngs_modulus: f64,
        /// Poisson ratio ν (G = E/(2(1+ν))); default 0.5 (silicone).
        #[serde(default = "default_poisson")]
        poisson: f64,
        /// Cross-section.
        section: SectionSpec,
        /// Factor on the first joint (the thesis's k₁ = 2k); default 2.
        #[serde(default = "default_first_joint_factor")]
        first_joint_factor: f64,
        /// A stiffening geometry (a stop or sleeve that engages at a bend angle): beyond the
        /// switch angle each bending coordinate is `stiff_ratio` times stiffer (k_stiff/k_soft);
        /// default 1, one stage.
        #[serde(default = "one")]
        stiff_ratio: f64,
        /// Switch angle of each joint's bending coordinates as a fraction of that joint's design
        /// angle (1: the stop engages exactly at the design helix); default 1.
        #[serde(default = "one")]
        switch_fraction: f64,
    },
    /// Piecewise linear: k_soft up to |φ| = switch_angle, k_stiff beyond (continuous torque).
    TwoStage {
        /// Soft stiffness per joint [N·m/rad].
        k_soft: Vec<f64>,
        /// Stiff stiffness per joint [N·m/rad].
        k_stiff: Vec<f64>,
        /// Switch angle per joint [rad].
        switch_angle: Vec<f64>,
    },
}

fn default_poisson() -> f64 {
    0.5
}
fn default_first_joint_factor() -> f64 {
    2.0
}

/// Named start configurations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StartName {
    /// All joint angles zero: the filament is straight along t₀.
    Straight,
    /// The design angles φ₁ = φ/2, φ₂..N = φ.
    Design,
}

/// Initial joint angles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum StartSpec {
    /// `"straight"` or `"design"`.
    Named(StartName),
    /// Explicit angles [rad]: N values (first bending axis) or N × coordinates per joint.
    Angles {
        /// The angles [rad].
        angles: Vec<f64>,
    },
}

impl Default for StartSpec {
    fn default() -> Self {
        StartSpec::Named(StartName::Straight)
    }
}

/// The filament: N links along one wave of the design helix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TailSpec {
    /// Number of links N.
    pub n_links: usize,
    /// Design helix pitch λ [m].
    pub wavelength: f64,
    /// Design helix radius b [m].
    pub amplitude: f64,
    /// Filament radius a [m] at the base.
    pub filament_radius: f64,
    /// Handedness of the design helix.
    #[serde(default)]
    pub handedness: Handedness,
    /// Link lengths [m] (length N); default Λ/N each.
    #[serde(default)]
    pub link_lengths: Option<Vec<f64>>,
    /// Link drag radii [m] (length N); default from `filament_radius` and `taper`.
    #[serde(default)]
    pub link_radii: Option<Vec<f64>>,
    /// r_tip/r_base − 1 (negative: thinning): r(s)/r_base = 1 + taper·(s/Λ)^taper_exponent.
    #[serde(default)]
    pub taper: f64,
    /// Exponent of the radius profile (1: linear in arc length, the default; > 1 keeps the base
    /// radius further along and changes it near the tip, < 1 changes it near the base).
    #[serde(default = "one")]
    pub taper_exponent: f64,
    /// Joint kind.
    #[serde(default)]
    pub joint: JointKind,
    /// Stiffness law (required unless `joint` is `locked`).
    #[serde(default)]
    pub stiffness: Option<StiffnessSpec>,
    /// Factor on every stiffness (default 1).
    #[serde(default = "default_one")]
    pub stiffness_scale: f64,
    /// k_tip/k_base − 1 of a stiffness ramp along the tail, on top of the law and the taper: the
    /// joint at arc length s has its stiffness × (1 + ramp·(s/Λ)^stiffness_ramp_exponent)
    /// (default 0: none). With `section` stiffness it is a modulus graded along the tail.
    #[serde(default)]
    pub stiffness_ramp: f64,
    /// Exponent of the stiffness ramp (1: linear in arc length, the default).
    #[serde(default = "one")]
    pub stiffness_ramp_exponent: f64,
    /// Start configuration.
    #[serde(default)]
    pub start: StartSpec,
    /// Angles of `locked` joints [rad] (length N); default the design angles.
    #[serde(default)]
    pub locked_angles: Option<Vec<f64>>,
    /// Twist between consecutive joint axes [rad] (length N, the last unused); default ξ = τL_i.
    #[serde(default)]
    pub joint_twists: Option<Vec<f64>>,
    /// Filament (and crank) density for gravity/buoyancy and inertia [kg/m³]; default: neutrally
    /// buoyant (the fluid's).
    #[serde(default)]
    pub density: Option<f64>,
}

/// The drag law as a model names it (`drag.law`): a name only, its parameters (`drag.gamma`,
/// `drag.tangential`, `drag.normal`) are fields of [`DragSpec`]. [`DragSpec::coefficient_set`]
/// joins the two into the [`CoefficientSet`] that evaluates C_s and C_n.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DragLaw {
    /// Cox (1970), per link (the ADAMS model).
    #[default]
    Cox,
    /// Lighthill (1976).
    Lighthill,
    /// Gray & Hancock (1955).
    GrayHancock,
    /// C_n = γ C_s (γ from `gamma`, default 2).
    Gamma,
    /// γ = 1.8.
    Brokaw,
    /// User-given `tangential` and `normal` [N·s/m²].
    User,
    /// The level recommended for design questions (docs/limits.md, "Which model for which
    /// question"): Lighthill's coefficients applied integrated along each link, whatever
    /// `drag.application` says ([`DragSpec::resolved`]).
    Design,
}

/// How the local drag is applied to a straight link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Application {
    /// Force from the velocity of the link centre; torque only from spin (ADAMS).
    #[default]
    Centroid,
    /// Exact integral along the link: adds K_n L³/12 about the normal axes.
    Integrated,
}

/// The cross-section the drag sees (`drag.section`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DragSection {
    /// A circular filament of `tail.filament_radius` (or `tail.link_radii`), tapered: what the
    /// thesis assumed (the bench presets' 1.2 mm is the cylinder of the rectangle's surface area).
    #[default]
    Cylinder,
    /// The rectangular `tail.stiffness.section` by its slender-body equivalent radius, the
    /// rectangle's logarithmic capacity ([`crate::coefficients::rectangle_equivalent_radius`];
    /// w/4 for a thin ribbon, Koens & Lauga 2016), tapered like the section. It replaces the
    /// radius in every drag term of the tail's links (the law's coefficients, the spin drag and
    /// the Stokeslets' regularization); the crank keeps its own radius.
    Ribbon,
}

/// Local drag settings (SPEC §4.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DragSpec {
    /// Coefficient law.
    #[serde(default)]
    pub law: DragLaw,
    /// γ for `gamma`.
    #[serde(default)]
    pub gamma: Option<f64>,
    /// C_s for `user` [N·s/m²].
    #[serde(default)]
    pub tangential: Option<f64>,
    /// C_n for `user` [N·s/m²].
    #[serde(default)]
    pub normal: Option<f64>,
    /// Centroid or integrated.
    #[serde(default)]
    pub application: Application,
    /// Factor on both coefficients (default 1).
    #[serde(default = "default_one")]
    pub scale: f64,
    /// The cross-section of the links' drag (default `cylinder`).
    #[serde(default)]
    pub section: DragSection,
}

impl Default for DragSpec {
    fn default() -> Self {
        DragSpec {
            law: DragLaw::Cox,
            gamma: None,
            tangential: None,
            normal: None,
            application: Application::Centroid,
            scale: 1.0,
            section: DragSection::Cylinder,
        }
    }
}

impl DragSpec {
    /// The law and application the model computes with: `design` is Lighthill, integrated;
    /// every other law is itself with `application`.
    pub fn resolved(&self) -> (DragLaw, Application) {
        match self.law {
            DragLaw::Design => (DragLaw::Lighthill, Application::Integrated),
            law => (law, self.application),
        }
    }

    /// The coefficient set of [`crate::coefficients`].
    pub fn coefficient_set(&self) -> CoefficientSet {
        match self.law {
            DragLaw::Cox => CoefficientSet::Cox,
            DragLaw::Lighthill | DragLaw::Design => CoefficientSet::Lighthill,
            DragLaw::GrayHancock => CoefficientSet::GrayHancock,
            DragLaw::Gamma => CoefficientSet::Gamma(self.gamma.unwrap_or(2.0)),
            DragLaw::Brokaw => CoefficientSet::Gamma(BROKAW_GAMMA),
            DragLaw::User => CoefficientSet::User(LocalDrag {
                tangential: self.tangential.unwrap_or(f64::NAN),
                normal: self.normal.unwrap_or(f64::NAN),
            }),
        }
    }
}

/// Wall kind (SPEC §4.2 terms).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallKind {
    /// Wall parallel to the motor axis: −3L/(16h) on K_s, −3L/(4h) on K_n.
    Side,
    /// Wall perpendicular to the motor axis: −3L/(8h) on both.
    Bottom,
}

/// A plane wall (half-space boundary), fixed in the world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// A point on the wall [m].
    pub point: [f64; 3],
    /// Normal pointing into the fluid (normalized internally).
    pub normal: [f64; 3],
    /// Side or bottom.
    pub kind: WallKind,
}

/// A cylinder coaxial with the (initial) motor axis, acting as a side wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContainerSpec {
    /// Radius [m].
    pub radius: f64,
}

/// How the motor drives the tail (`drive.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DriveMode {
    /// The rate ω is prescribed (`drive.omega`); the torque is an output.
    #[default]
    Rate,
    /// The torque on the tail is prescribed (`drive.torque`); the rate is an output.
    Torque,
    /// A DC motor with a linear torque–speed line (`drive.stall_torque`, `drive.no_load_speed`)
    /// through a gearhead: rate and torque are where the line meets the load.
    Motor,
}

impl DriveMode {
    /// The name used in model files.
    pub fn name(self) -> &'static str {
        match self {
            DriveMode::Rate => "rate",
            DriveMode::Torque => "torque",
            DriveMode::Motor => "motor",
        }
    }
}

fn is_rate(mode: &DriveMode) -> bool {
    *mode == DriveMode::Rate
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn is_one(v: &f64) -> bool {
    *v == 1.0
}

/// x^p on [0, 1] (x = s/Λ), with 0^p = 0 for every p > 0.
fn profile_shape(x: f64, p: f64) -> f64 {
    if p == 1.0 {
        x
    } else if x <= 0.0 {
        0.0
    } else {
        x.powf(p)
    }
}

fn one() -> f64 {
    1.0
}

/// The motor drive.
///
/// With `mode = rate` the motor turns the tail at the prescribed rate ω(t) relative to the body.
/// With `mode = torque` or `motor` it applies a torque T on the tail relative to the body (signs
/// as SPEC §5: positive in the design sense) and the rate θ̇ is an unknown of the balance, found
/// from the motor's torque–speed law T(θ̇) = T₀ − c θ̇ ([`DriveSpec::law_at`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveSpec {
    /// `rate` (default), `torque` or `motor`.
    #[serde(default, skip_serializing_if = "is_rate")]
    pub mode: DriveMode,
    /// Motor rate ω relative to the body [rad/s]; > 0 is the design sense. Required with
    /// `mode = rate`; not used by the other modes (0 there).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub omega: f64,
    /// Linear ramp of ω (rate mode) or of the torque (torque and motor modes) from 0 over this
    /// time [s] (default 0: step start).
    #[serde(default)]
    pub ramp_time: f64,
    /// Torque on the tail relative to the body [N·m], `mode = torque`; > 0 (the design sense).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque: Option<f64>,
    /// Stall torque of the motor at its shaft [N·m], `mode = motor`; > 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stall_torque: Option<f64>,
    /// No-load speed of the motor at its shaft [rad/s], `mode = motor`; > 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_load_speed: Option<f64>,
    /// Gear ratio G (motor turns per tail turn) of the gearhead between motor and tail [-].
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub gear_ratio: f64,
    /// Efficiency η_g of the gearhead [-], in (0, 1].
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub gear_efficiency: f64,
    /// Supply scale s (the voltage over its nominal value) [-]: a DC motor's stall torque and
    /// no-load speed are both proportional to its voltage, so s multiplies both.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub supply_scale: f64,
}

impl Default for DriveSpec {
    fn default() -> Self {
        DriveSpec {
            mode: DriveMode::Rate,
            omega: 0.0,
            ramp_time: 0.0,
            torque: None,
            stall_torque: None,
            no_load_speed: None,
            gear_ratio: 1.0,
            gear_efficiency: 1.0,
            supply_scale: 1.0,
        }
    }
}

/// The drive's law at one instant: a prescribed rate, or the torque–speed line
/// T(θ̇) = `torque` − `damping`·θ̇ of a torque or motor drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DriveLaw {
    /// θ̇ = this [rad/s].
    Rate(f64),
    /// T(θ̇) = `torque` − `damping` θ̇ on the tail relative to the body.
    Torque {
        /// Torque at θ̇ = 0 [N·m].
        torque: f64,
        /// Slope of the line, ≥ 0 [N·m·s].
        damping: f64,
    },
}

impl DriveSpec {
    /// A rate drive at ω [rad/s], no ramp.
    pub fn rate(omega: f64) -> DriveSpec {
        DriveSpec { omega, ..DriveSpec::default() }
    }

    /// The ramp factor at `time`: t/ramp_time during the ramp, 1 after.
    fn ramp(&self, time: f64) -> f64 {
        if self.ramp_time > 0.0 && time < self.ramp_time {
            (time / self.ramp_time).max(0.0)
        } else {
            1.0
        }
    }

    /// ω(t) [rad/s] of a rate drive (0 in the other modes: the rate is an output there).
    pub fn omega_at(&self, time: f64) -> f64 {
        self.omega * self.ramp(time)
    }

    /// dω/dt at `time` [rad/s²] of a rate drive: ω/ramp_time during the ramp, 0 after (and before).
    pub fn omega_rate_at(&self, time: f64) -> f64 {
        if self.ramp_time > 0.0 && time >= 0.0 && time < self.ramp_time {
            self.omega / self.ramp_time
        } else {
            0.0
        }
    }

    /// The stall torque and no-load speed of the motor line seen by the tail, after the gearhead
    /// and the supply scale: (G η_g s T_stall [N·m], s ω₀/G [rad/s]).
    pub fn output_line(&self) -> Option<(f64, f64)> {
        let (t, w) = (self.stall_torque?, self.no_load_speed?);
        let s = self.supply_scale;
        Some((self.gear_ratio * self.gear_efficiency * s * t, s * w / self.gear_ratio))
    }

    /// The law at `time` (the torque ramped like ω).
    pub fn law_at(&self, time: f64) -> DriveLaw {
        let ramp = self.ramp(time);
        match self.mode {
            DriveMode::Rate => DriveLaw::Rate(self.omega * ramp),
            DriveMode::Torque => DriveLaw::Torque { torque: self.torque.unwrap_or(0.0) * ramp, damping: 0.0 },
            DriveMode::Motor => {
                let (t0, w0) = self.output_line().unwrap_or((0.0, 1.0));
                DriveLaw::Torque { torque: t0 * ramp, damping: t0 / w0 }
            }
        }
    }

    /// Whether the rate is an output (torque and motor modes).
    pub fn torque_driven(&self) -> bool {
        self.mode != DriveMode::Rate
    }

    /// Power drawn by the drive at the operating point (rate `omega`, torque on the tail
    /// `torque`) [W]: the mechanical power Tθ̇ of an ideal rate or torque drive; for the motor,
    /// its electrical input T_m ω₀ = T_m V/k (an ideal DC motor, T_m = T/(G η_g) at the shaft).
    pub fn power_drawn(&self, omega: f64, torque: f64) -> f64 {
        match (self.mode, self.stall_torque, self.no_load_speed) {
            (DriveMode::Motor, Some(_), Some(w0)) => {
                torque / (self.gear_ratio * self.gear_efficiency) * (self.supply_scale * w0)
            }
            _ => torque * omega,
        }
    }

    /// Efficiency of the motor and gearhead, Tθ̇ / power drawn [-] (motor mode only: η_g θ̇G/(sω₀)).
    pub fn motor_efficiency(&self, omega: f64, torque: f64) -> Option<f64> {
        let p = self.power_drawn(omega, torque);
        (self.mode == DriveMode::Motor && p != 0.0 && p.is_finite()).then(|| torque * omega / p)
    }
}

/// Hydrodynamic model of the tail pieces (crank and links).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Hydrodynamics {
    /// Local drag per piece (`drag` law; wall corrections of `walls`/`container`). The default.
    #[default]
    Local,
    /// Nonlocal regularized-Stokeslet resistance of the crank and links together (every
    /// link–link interaction; [`crate::stokeslet::piece_resistance`], default options). By
    /// default the body keeps its own exact resistance (6πμR, 8πμR³ for a sphere, or
    /// `body.matrix`), uncoupled from the tail; with `couple_body = true` a spherical body's
    /// surface points join the same resistance, so body and tail interact. Plane `walls` and the
    /// `container` enter by image systems (a transient then computes the resistance exactly at
    /// accepted steps and extrapolates it to the stages between them, within the run's rtol;
    /// docs/stokeslet.md); `drag.law`, `drag.scale` and `drag.application` are not used. In free space
    /// the resistance is cached in the body frame and recomputed when a joint angle moves by
    /// `solver.resistance_tolerance`.
    Stokeslet,
}

/// Freedom of the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(try_from = "u8", into = "u8")]
pub enum Dof {
    /// Body held (0 DOF).
    #[default]
    Fixed,
    /// Translation along and rotation about the world z axis (2 DOF).
    Axial,
    /// Free rigid body (6 DOF).
    Free,
}

impl TryFrom<u8> for Dof {
    type Error = String;
    fn try_from(value: u8) -> std::result::Result<Self, String> {
        match value {
            0 => Ok(Dof::Fixed),
            2 => Ok(Dof::Axial),
            6 => Ok(Dof::Free),
            other => Err(format!("invalid dof {other}, expected one of 0, 2, 6")),
        }
    }
}

impl From<Dof> for u8 {
    fn from(d: Dof) -> u8 {
        match d {
            Dof::Fixed => 0,
            Dof::Axial => 2,
            Dof::Free => 6,
        }
    }
}

/// The integration formula of transient runs ([`crate::integrate::Method`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorMethod {
    /// `rodas5` for a flexible tail where the exact Jacobian of the joint block is available
    /// (local drag, no walls, no container, no gravity; with inertia also a rate drive: the
    /// joint and velocity columns), `ros34pw2` otherwise (and for rigid tails). The default.
    #[default]
    Auto,
    /// ROS34PW2, an order-3(2) W-method: the Jacobian may be stale, so it is reused over
    /// `jacobian_reuse` steps (default 10). Default `rtol` 1e-6.
    Ros34pw2,
    /// RODAS, order 4(3), stiffly accurate: a fresh Jacobian every step (default
    /// `jacobian_reuse` 1), exact in the joint block where available. About ten times more
    /// accurate than ROS34PW2 at the same `rtol`; default `rtol` 1e-5, which gives the accuracy
    /// of ROS34PW2 at 1e-6.
    Rodas4,
    /// RODAS5, order 5(4), stiffly accurate, 8 stages, with its own order-4 dense output: like
    /// `rodas4` a fresh Jacobian every step, exact in the joint block where available. At the
    /// same `rtol` (default 1e-5) fewer steps and evaluations than `rodas4` and a more accurate
    /// time series on the flexible presets.
    Rodas5,
}

impl IntegratorMethod {
    /// `Auto` resolved for a set-up where the exact joint Jacobian is (or is not) available.
    pub fn resolved(self, exact_jacobian: bool) -> IntegratorMethod {
        match self {
            IntegratorMethod::Auto if exact_jacobian => IntegratorMethod::Rodas5,
            IntegratorMethod::Auto => IntegratorMethod::Ros34pw2,
            other => other,
        }
    }
    /// The integrator's formula (`Auto` must be resolved first; it maps to ROS34PW2).
    pub fn method(self) -> crate::integrate::Method {
        match self {
            IntegratorMethod::Rodas4 => crate::integrate::Method::Rodas4,
            IntegratorMethod::Rodas5 => crate::integrate::Method::Rodas5,
            IntegratorMethod::Ros34pw2 | IntegratorMethod::Auto => crate::integrate::Method::Ros34pw2,
        }
    }
    /// Accepted steps per Jacobian when `solver.jacobian_reuse` is not given.
    pub fn default_jacobian_reuse(self) -> usize {
        match self {
            IntegratorMethod::Rodas4 | IntegratorMethod::Rodas5 => 1,
            IntegratorMethod::Ros34pw2 | IntegratorMethod::Auto => 10,
        }
    }
    /// Relative tolerance when `solver.rtol` is not given: the two formulas then reach the same
    /// accuracy (thesis-flex thrust within ~5e-6 of a converged run).
    pub fn default_rtol(self) -> f64 {
        match self {
            IntegratorMethod::Rodas4 | IntegratorMethod::Rodas5 => 1e-5,
            IntegratorMethod::Ros34pw2 | IntegratorMethod::Auto => 1e-6,
        }
    }
}

/// Integration settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    /// Relative tolerance; default the method's (1e-6 for ROS34PW2, 1e-5 for RODAS).
    pub rtol: Option<f64>,
    /// Absolute tolerance (state units: m, rad).
    pub atol: f64,
    /// Maximum number of steps.
    pub max_steps: usize,
    /// Length of the run in motor revolutions.
    pub revolutions: f64,
    /// Output samples per revolution.
    pub output_per_revolution: usize,
    /// Steady-state tolerance on joint angles over one revolution [rad].
    pub steady_tolerance: f64,
    /// `hydrodynamics = "stokeslet"`: in free space the cached resistance is reused while every
    /// joint angle is within this of the angles it was computed at [rad]; with walls or the
    /// container a positive value lets a transient extrapolate it between exact ones; 0 computes
    /// it at every new configuration.
    pub resistance_tolerance: f64,
    /// Integration formula of transient runs.
    pub method: IntegratorMethod,
    /// Accepted steps between finite-difference Jacobians (1 = every step; default: the
    /// method's, 10 for ROS34PW2 and 1 for RODAS).
    pub jacobian_reuse: Option<usize>,
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec {
            rtol: None,
            atol: 1e-9,
            max_steps: 200_000,
            revolutions: 10.0,
            output_per_revolution: 36,
            steady_tolerance: 1e-3,
            resistance_tolerance: 1e-3,
            method: IntegratorMethod::default(),
            jacobian_reuse: None,
        }
    }
}

/// One simulation: geometry, materials, fluid, drive, body freedom and solver settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// The fluid.
    pub fluid: FluidSpec,
    /// The body.
    pub body: BodySpec,
    /// The crank.
    pub crank: CrankSpec,
    /// The filament.
    pub tail: TailSpec,
    /// Drag law (local hydrodynamics).
    #[serde(default)]
    pub drag: DragSpec,
    /// Local drag or nonlocal regularized Stokeslets for the tail (default local).
    #[serde(default)]
    pub hydrodynamics: Hydrodynamics,
    /// With `hydrodynamics = stokeslet` and a spherical body: put the body's surface points
    /// (400, Richardson-extrapolated) into the same resistance as the crank and links, so that
    /// body and tail interact hydrodynamically (~0.4 s per resistance instead of ~10 ms).
    /// Default false: the body keeps its exact 6πμR, 8πμR³ resistance, uncoupled.
    #[serde(default)]
    pub couple_body: bool,
    /// Plane walls.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Coaxial cylindrical container.
    #[serde(default)]
    pub container: Option<ContainerSpec>,
    /// Gravity vector [m/s²] (world axes).
    #[serde(default)]
    pub gravity: Option<[f64; 3]>,
    /// The drive.
    pub drive: DriveSpec,
    /// Body freedom: 0, 2 or 6.
    #[serde(default)]
    pub dof: Dof,
    /// Solver settings.
    #[serde(default)]
    pub solver: SolverSpec,
    /// Inertia of the body, crank and links (and, with `added_mass`, of the fluid they carry):
    /// the generalized velocities become state and the balance a second-order system
    /// (`docs/simulator.md`, "Inertia"). Default false: the inertialess balance.
    #[serde(default)]
    pub inertia: bool,
    /// With `inertia`: the added mass of the fluid, ρ_f π a² per unit length across each link
    /// (none along it) and ½ρ_f V on the translation of a spherical body. Default false.
    #[serde(default)]
    pub added_mass: bool,
}

/// A Stokes number (filament ρ_s|ω|a²/μ or fluid ρ_f|ω|a²/μ) above this without `inertia` gives
/// a validity warning.
pub const INERTIA_WARNING_LIMIT: f64 = 0.1;

/// Check a row-major 6×6 matrix: finite, symmetric, positive definite.
fn spd_matrix(name: &str, matrix: &[[f64; 6]; 6]) -> Result<()> {
    let m = nalgebra::SMatrix::<f64, 6, 6>::from_fn(|i, j| matrix[i][j]);
    if m.iter().any(|x| !x.is_finite()) {
        return Err(CoreError::invalid(name, "non-finite entry", "finite numbers"));
    }
    if (m - m.transpose()).norm() > 1e-9 * m.norm() || m.cholesky().is_none() {
        return Err(CoreError::invalid(name, format!("{matrix:?}"), "a symmetric positive definite 6x6 matrix"));
    }
    Ok(())
}

/// The most links a filament may have (the balance costs O(N²) per evaluation).
pub const MAX_LINKS: usize = 4096;
/// The longest transient [revolutions].
pub const MAX_REVOLUTIONS: f64 = 1e5;
/// The most output values (f64) one transient may store: 2.5e8, 2 GB.
pub const MAX_OUTPUT_VALUES: usize = 250_000_000;

fn serde_error(path: &str, err: serde_json::Error) -> CoreError {
    let text = err.to_string();
    let text = match text.find(" at line ") {
        Some(i) => text[..i].to_string(),
        None => text,
    };
    let (value, expected) = match text.find(", expected ") {
        Some(i) => (text[..i].to_string(), text[i + ", expected ".len()..].to_string()),
        None => (text.clone(), "a value of the documented type".to_string()),
    };
    // Rust's type names mean nothing to a user
    let expected = match expected.as_str() {
        "usize" | "u64" | "u32" => "an integer >= 0".to_string(),
        "u8" => "an integer in 0..=255".to_string(),
        "f64" | "f32" => "a number".to_string(),
        "a boolean" | "bool" => "true or false".to_string(),
        _ => expected,
    };
    CoreError::invalid(path, value, &expected)
}

impl Model {
    /// Parse a JSON model. Serde errors become [`CoreError::InvalidParameter`] naming the field
    /// path (`tail.joint`, `drag.law`, `walls[1].normal`, ...) and the valid set.
    pub fn from_json(text: &str) -> Result<Model> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| CoreError::invalid("model", e, "a JSON object"))?;
        Model::from_value(&value)
    }

    /// Parse a JSON value (see [`Model::from_json`]). The error names the path of the first field
    /// that does not fit (`tail.stiffness.m`, `walls[1].normal`; found by `serde_path_to_error`,
    /// so every field of the serde structure is covered without a list of them here).
    pub fn from_value(value: &serde_json::Value) -> Result<Model> {
        // no container is written `container = {}` in a file (TOML has no null)
        let emptied;
        let value = match value.get("container") {
            Some(serde_json::Value::Object(c)) if c.is_empty() => {
                let mut v = value.clone();
                v["container"] = serde_json::Value::Null;
                emptied = v;
                &emptied
            }
            _ => value,
        };
        let mut m: Model = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            let path = if path.is_empty() || path == "." { "model".to_string() } else { path };
            serde_error(&path, e.into_inner())
        })?;
        // no gravity is written `gravity = [0, 0, 0]` in a file (TOML has no null)
        if m.gravity == Some([0.0; 3]) {
            m.gravity = None;
        }
        Ok(m)
    }

    /// Serialize to JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// The design helix of the tail.
    pub fn helix(&self) -> Helix {
        Helix {
            wavelength: self.tail.wavelength,
            amplitude: self.tail.amplitude,
            filament_radius: self.tail.filament_radius,
        }
    }

    /// Link lengths L_i [m].
    pub fn link_lengths(&self) -> Vec<f64> {
        match &self.tail.link_lengths {
            Some(l) => l.clone(),
            None => vec![self.helix().link_length(self.tail.n_links.max(1)); self.tail.n_links],
        }
    }

    /// Arc length of the base of each link and the total filament length [m].
    pub fn arc_positions(&self) -> (Vec<f64>, f64) {
        let lengths = self.link_lengths();
        let mut s = Vec::with_capacity(lengths.len());
        let mut acc = 0.0;
        for l in &lengths {
            s.push(acc);
            acc += l;
        }
        (s, acc)
    }

    /// Section scale factor r(s)/r_base = 1 + taper·(s/Λ)^taper_exponent at arc length `s`.
    pub fn taper_factor(&self, s: f64) -> f64 {
        let (_, total) = self.arc_positions();
        if total > 0.0 {
            1.0 + self.tail.taper * profile_shape(s / total, self.tail.taper_exponent)
        } else {
            1.0
        }
    }

    /// The stiffness ramp's factor 1 + ramp·(s/Λ)^exponent at the joint of each link (its base).
    pub fn joint_stiffness_ramp(&self) -> Vec<f64> {
        let (s, total) = self.arc_positions();
        let t = &self.tail;
        s.iter()
            .map(|s0| {
                if total > 0.0 && t.stiffness_ramp != 0.0 {
                    1.0 + t.stiffness_ramp * profile_shape(s0 / total, t.stiffness_ramp_exponent)
                } else {
                    1.0
                }
            })
            .collect()
    }

    /// Drag radius of each link [m] (taper evaluated at the link centre).
    pub fn link_radii(&self) -> Vec<f64> {
        if let Some(r) = &self.tail.link_radii {
            return r.clone();
        }
        let lengths = self.link_lengths();
        let (s, _) = self.arc_positions();
        let base = self.ribbon_radius().unwrap_or(self.tail.filament_radius);
        s.iter().zip(&lengths).map(|(s0, l)| base * self.taper_factor(s0 + 0.5 * l)).collect()
    }

    /// The equivalent radius [m] of the base section with `drag.section = ribbon` and a
    /// rectangular `tail.stiffness.section` (`None` otherwise, or for a section
    /// [`Model::validate`] refuses).
    pub fn ribbon_radius(&self) -> Option<f64> {
        if self.drag.section != DragSection::Ribbon {
            return None;
        }
        match &self.tail.stiffness {
            Some(StiffnessSpec::Section { section: SectionSpec::Rectangular { width, height }, .. }) => {
                crate::coefficients::rectangle_equivalent_radius(*width, *height).ok()
            }
            _ => None,
        }
    }

    /// Section scale factor of each joint (at the base of its link) relative to the base.
    pub fn joint_section_factors(&self) -> Vec<f64> {
        if let Some(r) = &self.tail.link_radii {
            return r.iter().map(|ri| ri / self.tail.filament_radius).collect();
        }
        let (s, _) = self.arc_positions();
        s.iter().map(|s0| self.taper_factor(*s0)).collect()
    }

    /// Built-in twist after each link, ξ_i = τL_i [rad], signed with the handedness at use.
    pub fn joint_twists(&self) -> Vec<f64> {
        match &self.tail.joint_twists {
            Some(x) => x.clone(),
            None => {
                let tau = self.helix().torsion();
                self.link_lengths().iter().map(|l| tau * l).collect()
            }
        }
    }

    /// Design deflections: φ₁ = asin(L₁/2R_c) (= φ/2), φ_i = 2·asin(L̄/2R_c) with L̄ the mean of
    /// the adjacent links (= φ for equal links) [rad].
    pub fn design_angles(&self) -> Vec<f64> {
        let rc = self.helix().curvature_radius();
        let l = self.link_lengths();
        (0..l.len())
            .map(|i| {
                if i == 0 {
                    (l[0] / (2.0 * rc)).min(1.0).asin()
                } else {
                    2.0 * (0.5 * (l[i - 1] + l[i]) / (2.0 * rc)).min(1.0).asin()
                }
            })
            .collect()
    }

    /// Number of joint coordinates (N × coordinates per joint).
    pub fn joint_coordinates(&self) -> usize {
        self.tail.n_links * self.tail.joint.coordinates()
    }

    /// Length of one revolution at the rate scale [s] ([`Model::rate_scale`]).
    pub fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.rate_scale()
    }

    /// Initial joint coordinates [rad].
    pub fn start_angles(&self) -> Vec<f64> {
        let k = self.tail.joint.coordinates();
        let n = self.tail.n_links;
        let first_axis: Vec<f64> = match &self.tail.start {
            StartSpec::Named(StartName::Straight) => vec![0.0; n],
            StartSpec::Named(StartName::Design) => self.design_angles(),
            StartSpec::Angles { angles } if angles.len() == n * k => return angles.clone(),
            StartSpec::Angles { angles } => angles.clone(),
        };
        let mut q = vec![0.0; n * k];
        for i in 0..n.min(first_axis.len()) {
            if k > 0 {
                q[i * k] = first_axis[i];
            }
        }
        q
    }

    /// The angles of locked joints [rad].
    pub fn locked_angles(&self) -> Vec<f64> {
        self.tail.locked_angles.clone().unwrap_or_else(|| self.design_angles())
    }

    /// Check every parameter; returns warnings (e.g. Cox with L/a < 10).
    pub fn validate(&self) -> Result<Vec<String>> {
        let mut warnings = Vec::new();
        positive("fluid.viscosity", self.fluid.viscosity)?;
        positive("fluid.density", self.fluid.density)?;
        match &self.body {
            BodySpec::Sphere { radius, density } => {
                positive("body.radius", *radius)?;
                if let Some(d) = density {
                    non_negative("body.density", *d)?;
                }
            }
            BodySpec::Resistance { matrix, inertia } => {
                if let Some(m) = inertia {
                    spd_matrix("body.inertia", m)?;
                    let e = nalgebra::SMatrix::<f64, 6, 6>::from_fn(|i, j| m[i][j]).symmetric_eigenvalues();
                    if e.min() <= 1e-12 * e.max() {
                        return Err(CoreError::invalid(
                            "body.inertia",
                            format!("{m:?} (condition {:.3e})", e.max() / e.min()),
                            "a symmetric positive definite, non-singular 6x6 matrix",
                        ));
                    }
                } else if self.inertia {
                    return Err(CoreError::invalid(
                        "body.inertia",
                        "missing",
                        "a symmetric positive definite 6x6 inertia (kg, kg·m, kg·m² blocks) when inertia = true \
                         with a resistance-matrix body",
                    ));
                }
                let m = nalgebra::SMatrix::<f64, 6, 6>::from_fn(|i, j| matrix[i][j]);
                if m.iter().any(|x| !x.is_finite()) {
                    return Err(CoreError::invalid("body.matrix", "non-finite entry", "finite numbers"));
                }
                if (m - m.transpose()).norm() > 1e-9 * m.norm() || m.cholesky().is_none() {
                    return Err(CoreError::invalid(
                        "body.matrix",
                        format!("{matrix:?}"),
                        "a symmetric positive definite 6x6 matrix",
                    ));
                }
            }
        }
        non_negative("crank.length", self.crank.length)?;
        finite("crank.tilt", self.crank.tilt)?;
        if let Some(a) = self.crank.attachment {
            for (i, x) in a.iter().enumerate() {
                finite(&format!("crank.attachment[{i}]"), *x)?;
            }
        }
        if let Some(r) = self.crank.radius {
            positive("crank.radius", r)?;
        }
        let t = &self.tail;
        if t.n_links == 0 || t.n_links > MAX_LINKS {
            return Err(CoreError::invalid("tail.n_links", t.n_links, &format!("an integer in 1..={MAX_LINKS}")));
        }
        positive("tail.wavelength", t.wavelength)?;
        positive("tail.amplitude", t.amplitude)?;
        positive("tail.filament_radius", t.filament_radius)?;
        finite("tail.taper", t.taper)?;
        if t.taper <= -1.0 {
            return Err(CoreError::invalid("tail.taper", t.taper, "a number > -1 (r_tip/r_base - 1)"));
        }
        positive("tail.taper_exponent", t.taper_exponent)?;
        finite("tail.stiffness_ramp", t.stiffness_ramp)?;
        if t.stiffness_ramp <= -1.0 {
            return Err(CoreError::invalid(
                "tail.stiffness_ramp",
                t.stiffness_ramp,
                "a number > -1 (k_tip/k_base - 1)",
            ));
        }
        positive("tail.stiffness_ramp_exponent", t.stiffness_ramp_exponent)?;
        let n = t.n_links;
        if let Some(l) = &t.link_lengths {
            vector("tail.link_lengths", l, n, true)?;
        }
        if let Some(r) = &t.link_radii {
            vector("tail.link_radii", r, n, true)?;
        }
        if let Some(x) = &t.joint_twists {
            vector_finite("tail.joint_twists", x, n)?;
        }
        positive("tail.stiffness_scale", t.stiffness_scale)?;
        if let Some(d) = t.density {
            non_negative("tail.density", d)?;
        }
        let rc = self.helix().curvature_radius();
        for (i, l) in self.link_lengths().iter().enumerate() {
            if *l >= 2.0 * rc {
                return Err(CoreError::invalid(
                    "tail.n_links",
                    n,
                    &format!(
                        "enough links that each is shorter than 2·R_c = {:.4e} m (link {i} is {l:.4e} m)",
                        2.0 * rc
                    ),
                ));
            }
        }
        if t.joint == JointKind::Locked {
            if let Some(a) = &t.locked_angles {
                vector_finite("tail.locked_angles", a, n)?;
            }
        } else {
            self.validate_stiffness()?;
        }
        if let StartSpec::Angles { angles } = &t.start {
            let k = t.joint.coordinates();
            if angles.len() != n && angles.len() != n * k {
                return Err(CoreError::invalid(
                    "tail.start.angles",
                    format!("{} values", angles.len()),
                    &format!("{n} values (or {} = N x coordinates per joint)", n * k),
                ));
            }
            vector_finite("tail.start.angles", angles, angles.len())?;
        }
        // Drag law.
        let d = &self.drag;
        positive("drag.scale", d.scale)?;
        match d.law {
            DragLaw::Gamma => {
                if let Some(g) = d.gamma {
                    positive("drag.gamma", g)?;
                }
            }
            DragLaw::User => {
                positive("drag.tangential", d.tangential.unwrap_or(f64::NAN))?;
                positive("drag.normal", d.normal.unwrap_or(f64::NAN))?;
            }
            _ => {}
        }
        if d.section == DragSection::Ribbon {
            let rectangular = matches!(
                &t.stiffness,
                Some(StiffnessSpec::Section { section: SectionSpec::Rectangular { width, height }, .. })
                    if *width > 0.0 && *height > 0.0 && width.is_finite() && height.is_finite()
            );
            if !rectangular {
                return Err(CoreError::invalid(
                    "drag.section",
                    "ribbon",
                    "cylinder unless tail.stiffness is a section law with a rectangular section (the ribbon's \
                     width and height)",
                ));
            }
            if t.link_radii.is_some() {
                return Err(CoreError::invalid(
                    "drag.section",
                    "ribbon",
                    "cylinder when tail.link_radii is given (the ribbon's radius comes from its section)",
                ));
            }
        }
        let has_walls = !self.walls.is_empty() || self.container.is_some();
        if has_walls && matches!(d.law, DragLaw::Gamma | DragLaw::Brokaw | DragLaw::User) {
            return Err(CoreError::invalid(
                "drag.law",
                format!("{:?}", d.law).to_lowercase(),
                "cox, lighthill or gray-hancock when walls or a container are given (the wall correction acts on \
                 the logarithmic denominators)",
            ));
        }
        let set = d.coefficient_set();
        let helix = self.helix();
        let lam_c = helix.centreline_wavelength();
        let radii = self.link_radii();
        for (i, (l, a)) in self.link_lengths().iter().zip(&radii).enumerate() {
            if let Err(e) = set.evaluate(self.fluid.viscosity, *a, t.wavelength, lam_c, *l) {
                let ratio = l / a;
                return Err(CoreError::invalid(
                    "tail.n_links",
                    format!(
                        "{n} (with tail.filament_radius = {:e} m: link {i} has L/a = {ratio:.3})",
                        t.filament_radius
                    ),
                    &format!(
                        "L/a > 2.24 for the {:?} law (positive drag coefficients); fewer links, a thinner filament or \
                         the lighthill law ({e})",
                        d.law
                    ),
                ));
            }
        }
        let shortest = self.link_lengths().iter().zip(&radii).map(|(l, a)| l / a).fold(f64::INFINITY, f64::min);
        if d.law == DragLaw::Cox && shortest < 10.0 && self.hydrodynamics == Hydrodynamics::Local {
            warnings.push(format!(
                "Cox drag with link length / filament radius = {shortest:.3} < 10 (tail.n_links = {n}, \
                 tail.filament_radius = {:e} m): the slender-body coefficients are unreliable",
                t.filament_radius
            ));
        }
        if self.crank.drag && self.crank.length > 0.0 {
            let a = self.crank.radius.unwrap_or(t.filament_radius);
            if set.evaluate(self.fluid.viscosity, a, t.wavelength, lam_c, self.crank.length).is_err() {
                return Err(CoreError::invalid(
                    "crank.length",
                    self.crank.length,
                    &format!("crank length / radius > 2.24 for the {:?} law, or crank.drag = false", d.law),
                ));
            }
        }
        for (i, w) in self.walls.iter().enumerate() {
            for k in 0..3 {
                finite(&format!("walls[{i}].point[{k}]"), w.point[k])?;
                finite(&format!("walls[{i}].normal[{k}]"), w.normal[k])?;
            }
            let norm = (w.normal[0].powi(2) + w.normal[1].powi(2) + w.normal[2].powi(2)).sqrt();
            if norm == 0.0 {
                return Err(CoreError::invalid(&format!("walls[{i}].normal"), "[0, 0, 0]", "a non-zero vector"));
            }
        }
        if let Some(c) = self.container {
            positive("container.radius", c.radius)?;
        }
        if let Some(g) = self.gravity {
            for k in 0..3 {
                finite(&format!("gravity[{k}]"), g[k])?;
            }
        }
        self.validate_drive()?;
        if self.drive.torque_driven() {
            let (rate, k) = (self.rate_scale(), self.design_rotational_drag());
            if !(rate.is_finite() && rate > 0.0) {
                let (name, value) = match self.drive.mode {
                    DriveMode::Motor => ("drive.stall_torque", self.drive.stall_torque),
                    _ => ("drive.torque", self.drive.torque),
                };
                return Err(CoreError::invalid(
                    name,
                    crate::error::number(value.unwrap_or(f64::NAN)),
                    &format!(
                        "a torque that turns the rigid design helix (rotational drag K = {} N·m·s) at a finite rate; \
                         it gives {} rad/s",
                        crate::error::number(k),
                        crate::error::number(rate)
                    ),
                ));
            }
        }
        let fluid = crate::design::Fluid { viscosity: self.fluid.viscosity, density: self.fluid.density };
        let omega_max = helix.omega_max(&fluid);
        let rate = self.rate_scale();
        if rate > omega_max {
            let what = if self.drive.torque_driven() {
                format!(
                    "the {} drive's rate scale (the rate it gives the rigid design helix) {} rad/s",
                    self.drive.mode.name(),
                    crate::error::number(rate)
                )
            } else {
                format!("|drive.omega| = {} rad/s", crate::error::number(rate))
            };
            warnings.push(format!(
                "{what} is above the low-Reynolds-number limit μ/(2ρbαa) = {omega_max:.4} rad/s \
                 (eq 4.47): inertia of the fluid, which the model neglects, is no longer small"
            ));
        }
        non_negative("drive.ramp_time", self.drive.ramp_time)?;
        let s = &self.solver;
        if let Some(rtol) = s.rtol {
            positive("solver.rtol", rtol)?;
        }
        positive("solver.atol", s.atol)?;
        positive("solver.revolutions", s.revolutions)?;
        if s.revolutions > MAX_REVOLUTIONS {
            return Err(CoreError::invalid(
                "solver.revolutions",
                crate::error::number(s.revolutions),
                &format!("a number in (0, {MAX_REVOLUTIONS:e}]"),
            ));
        }
        positive("solver.steady_tolerance", s.steady_tolerance)?;
        non_negative("solver.resistance_tolerance", s.resistance_tolerance)?;
        if s.jacobian_reuse == Some(0) {
            return Err(CoreError::invalid("solver.jacobian_reuse", 0, "an integer ≥ 1 (accepted steps per Jacobian)"));
        }
        if self.couple_body {
            if self.hydrodynamics != Hydrodynamics::Stokeslet {
                return Err(CoreError::invalid(
                    "couple_body",
                    "true",
                    "false unless hydrodynamics = stokeslet (local drag has no body–tail interaction)",
                ));
            }
            if !matches!(self.body, BodySpec::Sphere { .. }) {
                return Err(CoreError::invalid(
                    "couple_body",
                    "true with a resistance-matrix body",
                    "a spherical body (body.kind = sphere) to couple by surface points",
                ));
            }
        }
        if s.max_steps == 0 {
            return Err(CoreError::invalid("solver.max_steps", 0, "an integer >= 1"));
        }
        if s.output_per_revolution == 0 {
            return Err(CoreError::invalid("solver.output_per_revolution", 0, "an integer >= 1"));
        }
        // every sample stores the N + 2 chain points and a few vectors: bound the output before
        // anything is allocated
        let samples = s.revolutions * s.output_per_revolution as f64 + 2.0;
        let per_sample = 3.0 * (t.n_links as f64 + 2.0) + t.n_links as f64 * t.joint.coordinates() as f64 + 24.0;
        if samples * per_sample > MAX_OUTPUT_VALUES as f64 {
            return Err(CoreError::invalid(
                "solver.output_per_revolution",
                format!("{} (× solver.revolutions = {} → {samples:.3e} samples of {per_sample} values)", s.output_per_revolution, s.revolutions),
                &format!(
                    "at most {MAX_OUTPUT_VALUES:.1e} output values in all (about {:.0} MB): fewer revolutions or samples per revolution",
                    MAX_OUTPUT_VALUES as f64 * 8e-6
                ),
            ));
        }
        self.validate_inertia(&mut warnings)?;
        Ok(warnings)
    }

    /// Density of the filament and the crank [kg/m³] (`tail.density`, default the fluid's).
    pub fn tail_density(&self) -> f64 {
        self.tail.density.unwrap_or(self.fluid.density)
    }

    /// The drive's fields for its mode: a non-zero rate for `rate`; a torque > 0 for `torque`; a
    /// stall torque and a no-load speed > 0 and a gearhead for `motor`. Fields of another mode
    /// are refused (they would be silently ignored).
    fn validate_drive(&self) -> Result<()> {
        let d = &self.drive;
        let mode = d.mode.name();
        let unused = |name: &str, used_by: &str| {
            CoreError::invalid(
                name,
                format!("a value with drive.mode = {mode}"),
                &format!("no value: {name} belongs to drive.mode = {used_by}"),
            )
        };
        match d.mode {
            DriveMode::Rate => {
                finite("drive.omega", d.omega)?;
                if d.omega == 0.0 {
                    return Err(CoreError::invalid(
                        "drive.omega",
                        0,
                        "a finite non-zero rate [rad/s] (required with drive.mode = rate)",
                    ));
                }
            }
            DriveMode::Torque | DriveMode::Motor => {
                if d.omega != 0.0 {
                    return Err(CoreError::invalid(
                        "drive.omega",
                        crate::error::number(d.omega),
                        &format!(
                            "no value with drive.mode = {mode}: the rate is an output of a {mode} drive (remove \
                             drive.omega, or set drive.mode = \"rate\")"
                        ),
                    ));
                }
            }
        }
        match d.mode {
            DriveMode::Torque => {
                let Some(t) = d.torque else {
                    return Err(CoreError::invalid(
                        "drive.torque",
                        "missing",
                        "a torque > 0 N·m on the tail (required with drive.mode = torque)",
                    ));
                };
                finite("drive.torque", t)?;
                if t <= 0.0 {
                    return Err(CoreError::invalid(
                        "drive.torque",
                        crate::error::number(t),
                        "a torque > 0 N·m: positive turns the tail in its design sense (SPEC §5); to turn it the \
                         other way mirror the tail (tail.handedness) or use drive.mode = rate with ω < 0",
                    ));
                }
            }
            _ => {
                if d.torque.is_some() {
                    return Err(unused("drive.torque", "torque"));
                }
            }
        }
        if d.mode == DriveMode::Motor {
            for (name, v) in [("drive.stall_torque", d.stall_torque), ("drive.no_load_speed", d.no_load_speed)] {
                let Some(v) = v else {
                    return Err(CoreError::invalid(
                        name,
                        "missing",
                        "a value > 0 (required with drive.mode = motor: the motor's torque–speed line)",
                    ));
                };
                positive(name, v)?;
            }
            positive("drive.gear_ratio", d.gear_ratio)?;
            positive("drive.supply_scale", d.supply_scale)?;
            if !(d.gear_efficiency > 0.0 && d.gear_efficiency <= 1.0) {
                return Err(CoreError::invalid(
                    "drive.gear_efficiency",
                    crate::error::number(d.gear_efficiency),
                    "a number in (0, 1]",
                ));
            }
        } else {
            if d.stall_torque.is_some() {
                return Err(unused("drive.stall_torque", "motor"));
            }
            if d.no_load_speed.is_some() {
                return Err(unused("drive.no_load_speed", "motor"));
            }
            for (name, v) in [
                ("drive.gear_ratio", d.gear_ratio),
                ("drive.gear_efficiency", d.gear_efficiency),
                ("drive.supply_scale", d.supply_scale),
            ] {
                if v != 1.0 {
                    return Err(unused(name, "motor"));
                }
            }
        }
        Ok(())
    }

    /// The rigid tail of the same design helix, the reference of the thrust ratio: every joint
    /// locked at its design angle, with the same links, radii, drag, crank, body, fluid and
    /// drive. The stiffness fields, which a locked tail does not use, are cleared (a `section`
    /// law keeps only its cross-section, which a ribbon's drag radius and a rectangle's mass
    /// need), so designs that differ only in stiffness share one reference.
    pub fn rigid_reference(&self) -> Model {
        let mut m = self.clone();
        let t = &mut m.tail;
        t.joint = JointKind::Locked;
        t.start = StartSpec::Named(StartName::Design);
        t.locked_angles = None;
        // a section's shape sets a ribbon's drag radius and a rectangle's mass: it stays, with
        // canonical material fields; every other law goes
        t.stiffness = match t.stiffness.take() {
            Some(StiffnessSpec::Section { section, .. }) => Some(StiffnessSpec::Section {
                youngs_modulus: 1.0,
                poisson: 0.5,
                section,
                first_joint_factor: 1.0,
                stiff_ratio: 1.0,
                switch_fraction: 1.0,
            }),
            _ => None,
        };
        t.stiffness_scale = 1.0;
        t.stiffness_ramp = 0.0;
        t.stiffness_ramp_exponent = 1.0;
        m
    }

    /// The rotational drag K [N·m·s] of the rigid design helix (one wave) held at 0 DOF turning
    /// about its axis, by resistive-force theory with the model's drag law and scale: the load
    /// line T = Kθ̇ behind [`Model::rate_scale`].
    pub fn design_rotational_drag(&self) -> f64 {
        let h = self.helix();
        let lam_c = h.centreline_wavelength();
        let coefficients = self.drag.coefficient_set();
        let Ok(c) = coefficients.evaluate(self.fluid.viscosity, h.filament_radius, h.wavelength, lam_c, lam_c) else {
            return f64::NAN;
        };
        let (s, co) = h.pitch_angle().sin_cos();
        let b = h.amplitude;
        lam_c * b * b * (c.normal * co * co + c.tangential * s * s) * self.drag.scale
    }

    /// The drive's rate scale [rad/s]: |ω| of a rate drive; for a torque or motor drive the rate
    /// it gives the rigid design helix held at 0 DOF ([`Model::design_rotational_drag`] K):
    /// T/K, or T₀/(K + T₀/ω₀) on the motor line. Durations in revolutions, tolerances and the
    /// Reynolds and Stokes numbers are measured with it; the operating rate is an output.
    pub fn rate_scale(&self) -> f64 {
        let d = &self.drive;
        match d.law_at(f64::INFINITY) {
            DriveLaw::Rate(w) => w.abs(),
            DriveLaw::Torque { torque, damping } => (torque / (self.design_rotational_drag() + damping)).abs(),
        }
    }

    /// Filament Reynolds number Re = ρ_f U d/μ with the speed of a filament section on the
    /// design helix U = |ω| b α and the filament diameter d = 2a (thesis eqs 4.43–4.47; the
    /// thesis's limit ω < μ/(2ρbαa) is Re < 1) [-].
    pub fn reynolds_number(&self) -> f64 {
        let h = self.helix();
        2.0 * self.fluid.density * self.rate_scale() * h.amplitude * h.alpha() * h.filament_radius
            / self.fluid.viscosity
    }

    /// Stokes number St = ρ_s |ω| a²/μ of the filament (density ρ_s, radius a): the ratio of the
    /// viscous relaxation time ρ_s a²/μ of a filament section to the drive's time 1/|ω| [-].
    pub fn stokes_number(&self) -> f64 {
        let a = self.tail.filament_radius;
        self.tail_density() * self.rate_scale() * a * a / self.fluid.viscosity
    }

    /// The inertia settings: a chain with mass, local drag; and the warning when inertia is off
    /// although a Stokes number is not small.
    fn validate_inertia(&self, warnings: &mut Vec<String>) -> Result<()> {
        if self.inertia {
            if self.hydrodynamics == Hydrodynamics::Stokeslet {
                return Err(CoreError::invalid(
                    "inertia",
                    "true with hydrodynamics = stokeslet",
                    "false, or hydrodynamics = local (inertia is modelled with local drag only)",
                ));
            }
            let rho = self.tail_density();
            if rho == 0.0 && !self.added_mass {
                return Err(CoreError::invalid(
                    "tail.density",
                    0,
                    "a density > 0 kg/m³ when inertia = true without added_mass (a massless chain has no \
                     acceleration)",
                ));
            }
            if rho == 0.0 && self.tail.joint == JointKind::Spherical {
                return Err(CoreError::invalid(
                    "tail.density",
                    0,
                    "a density > 0 kg/m³ with spherical joints and inertia = true (the added mass has no inertia \
                     about the link axis, the twist coordinate)",
                ));
            }
        }
        if !self.inertia {
            // the filament's own inertia and the fluid's unsteady (added-mass) inertia, the two
            // that `inertia` and `added_mass` model; the steady-streaming Reynolds number has its
            // own limit (Re < 1, eq 4.47, above)
            let st = self.stokes_number();
            let a = self.tail.filament_radius;
            let st_fluid = self.fluid.density * self.rate_scale() * a * a / self.fluid.viscosity;
            if st.max(st_fluid) > INERTIA_WARNING_LIMIT {
                warnings.push(format!(
                    "inertia is off but the filament's Stokes number ρ_s|ω|a²/μ = {st:.3} or the fluid's ρ_f|ω|a²/μ = \
                     {st_fluid:.3} exceeds {INERTIA_WARNING_LIMIT}: the inertia of the filament and of the fluid it \
                     carries is no longer negligible (set inertia = true, added_mass = true)"
                ));
            }
        }
        Ok(())
    }

    fn validate_stiffness(&self) -> Result<()> {
        let n = self.tail.n_links;
        let joint = self.tail.joint;
        let Some(stiffness) = &self.tail.stiffness else {
            return Err(CoreError::invalid(
                "tail.stiffness",
                "missing",
                "a stiffness law (odd-power, linear, section, two-stage) unless tail.joint = locked",
            ));
        };
        match stiffness {
            StiffnessSpec::OddPower { m, j } => {
                profile("tail.stiffness.m", m, n, true)?;
                if *j > 30 {
                    return Err(CoreError::invalid("tail.stiffness.j", j, "an integer in 0..=30"));
                }
                if joint == JointKind::Spherical {
                    return Err(CoreError::invalid(
                        "tail.stiffness.kind",
                        "odd-power",
                        "linear (with k_twist) or section for spherical joints (twist needs a stiffness)",
                    ));
                }
            }
            StiffnessSpec::Linear { k, k2, k_twist } => {
                profile("tail.stiffness.k", k, n, true)?;
                if let Some(k2) = k2 {
                    profile("tail.stiffness.k2", k2, n, true)?;
                }
                match k_twist {
                    Some(kt) => profile("tail.stiffness.k_twist", kt, n, true)?,
                    None if joint == JointKind::Spherical => {
                        return Err(CoreError::invalid(
                            "tail.stiffness.k_twist",
                            "missing",
                            "N twist stiffnesses [N·m/rad] for spherical joints",
                        ))
                    }
                    None => {}
                }
            }
            StiffnessSpec::Section {
                youngs_modulus,
                poisson,
                section,
                first_joint_factor,
                stiff_ratio,
                switch_fraction,
            } => {
                positive("tail.stiffness.youngs_modulus", *youngs_modulus)?;
                positive("tail.stiffness.stiff_ratio", *stiff_ratio)?;
                positive("tail.stiffness.switch_fraction", *switch_fraction)?;
                finite("tail.stiffness.poisson", *poisson)?;
                if *poisson <= -1.0 || *poisson > 0.5 {
                    return Err(CoreError::invalid("tail.stiffness.poisson", poisson, "a number in (-1, 0.5]"));
                }
                positive("tail.stiffness.first_joint_factor", *first_joint_factor)?;
                if let SectionSpec::Rectangular { width, height } = section {
                    positive("tail.stiffness.section.width", *width)?;
                    positive("tail.stiffness.section.height", *height)?;
                }
            }
            StiffnessSpec::TwoStage { k_soft, k_stiff, switch_angle } => {
                profile("tail.stiffness.k_soft", k_soft, n, true)?;
                profile("tail.stiffness.k_stiff", k_stiff, n, true)?;
                profile("tail.stiffness.switch_angle", switch_angle, n, true)?;
                if joint == JointKind::Spherical {
                    return Err(CoreError::invalid(
                        "tail.stiffness.kind",
                        "two-stage",
                        "linear (with k_twist) or section for spherical joints (twist needs a stiffness)",
                    ));
                }
            }
        }
        Ok(())
    }
}

fn vector(name: &str, v: &[f64], n: usize, positive_entries: bool) -> Result<()> {
    if v.len() != n {
        return Err(CoreError::invalid(name, format!("{} values", v.len()), &format!("{n} values (one per link)")));
    }
    for (i, x) in v.iter().enumerate() {
        if positive_entries {
            positive(&format!("{name}[{i}]"), *x)?;
        } else {
            finite(&format!("{name}[{i}]"), *x)?;
        }
    }
    Ok(())
}
/// A per-joint stiffness profile: N values, or K ≥ 2 values resampled along the filament
/// (see [`crate::elastic::resample_profile`]).
fn profile(name: &str, v: &[f64], n: usize, positive_entries: bool) -> Result<()> {
    if v.len() != n && v.len() < 2 {
        return Err(CoreError::invalid(
            name,
            format!("{} values", v.len()),
            &format!("{n} values (one per joint), or at least 2 values to resample along the filament"),
        ));
    }
    vector(name, v, v.len(), positive_entries)
}
fn vector_finite(name: &str, v: &[f64], n: usize) -> Result<()> {
    vector(name, v, n, false)
}
