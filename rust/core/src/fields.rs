//! The registry of model fields: every field of [`Model`] by its dotted path, with its type,
//! unit, default, valid range and a one-line description — the one list that dotted-path
//! overrides, sweep axes, the Python `flagellum.fields` helper and `docs/fields.md` read.
//!
//! [`set_path`] and [`get_path`] address a model (as a JSON value or as a typed [`Model`]) by
//! these paths, with typed checks: a value of the wrong type, outside the range or not among the
//! choices is refused naming the path, the value and what is valid. The registry also holds the
//! derived field `tail.slenderness` (L/a with L = Λ/N the nominal link length and Λ the helix
//! centreline length of one wave), which reads and sets `tail.filament_radius`.
//!
//! A test serializes every preset (and one model of every tagged-table kind) and requires its
//! leaf paths to be exactly the registry's, so a field added to [`crate::model`] without an
//! entry here fails the tests. [`Model::validate`] stays the authority on cross-field checks
//! (link length against the curvature radius, the drag law's slenderness); the ranges here are
//! the single-field ones it applies, and a test checks that the two agree.

use crate::error::{number, CoreError, Result};
use crate::model::{Model, MAX_LINKS, MAX_REVOLUTIONS};
use serde::Serialize;
use serde_json::{Map, Value};

/// The type of a field's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// A finite number.
    Float,
    /// An integer.
    Int,
    /// `true` or `false`.
    Bool,
    /// One of the field's `choices` (a string).
    Choice,
    /// A list of finite numbers (per link, per joint, or a 3-vector).
    FloatList,
    /// A list of lists of numbers (`body.matrix`).
    Matrix,
    /// A list of tables (`walls`).
    TableList,
}

impl Kind {
    /// The name Python and the documentation use.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Float => "float",
            Kind::Int => "int",
            Kind::Bool => "bool",
            Kind::Choice => "choice",
            Kind::FloatList => "float_list",
            Kind::Matrix => "matrix",
            Kind::TableList => "table_list",
        }
    }
}

/// The valid values of a scalar field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// Any finite number.
    Finite,
    /// A finite number > 0.
    Positive,
    /// A finite number >= 0.
    NonNegative,
    /// A finite number other than 0.
    NonZero,
    /// A finite number between `min` and `max` (each bound open or closed).
    Interval {
        /// Lower bound.
        min: f64,
        /// Whether `min` itself is excluded.
        min_open: bool,
        /// Upper bound (infinite: none).
        max: f64,
        /// Whether `max` itself is excluded.
        max_open: bool,
    },
    /// An integer in `min..=max` (`max` = `u64::MAX`: no upper bound).
    Integers {
        /// Smallest value.
        min: u64,
        /// Largest value.
        max: u64,
    },
}

impl Range {
    /// Whether `x` is valid.
    pub fn contains(&self, x: f64) -> bool {
        if !x.is_finite() {
            return false;
        }
        match *self {
            Range::Finite => true,
            Range::Positive => x > 0.0,
            Range::NonNegative => x >= 0.0,
            Range::NonZero => x != 0.0,
            Range::Interval { min, min_open, max, max_open } => {
                (if min_open { x > min } else { x >= min }) && (if max_open { x < max } else { x <= max })
            }
            Range::Integers { min, max } => x.fract() == 0.0 && x >= min as f64 && x <= max as f64,
        }
    }

    /// The range as an error message and the documentation state it ("a number > 0").
    pub fn describe(&self) -> String {
        match *self {
            Range::Finite => "a finite number".into(),
            Range::Positive => "a number > 0".into(),
            Range::NonNegative => "a number >= 0".into(),
            Range::NonZero => "a finite non-zero number".into(),
            Range::Interval { min, min_open, max, max_open } => {
                let lo = if min_open { "(" } else { "[" };
                if max.is_infinite() {
                    format!("a number {} {}", if min_open { ">" } else { ">=" }, number(min))
                } else {
                    let hi = if max_open { ")" } else { "]" };
                    format!("a number in {lo}{}, {}{hi}", number(min), number(max))
                }
            }
            Range::Integers { min, max } if max == u64::MAX => format!("an integer >= {min}"),
            Range::Integers { min, max } => format!("an integer in {min}..={max}"),
        }
    }

    /// (min, max) as numbers, infinite where unbounded.
    pub fn bounds(&self) -> (f64, f64) {
        match *self {
            Range::Finite | Range::NonZero => (f64::NEG_INFINITY, f64::INFINITY),
            Range::Positive | Range::NonNegative => (0.0, f64::INFINITY),
            Range::Interval { min, max, .. } => (min, max),
            Range::Integers { min, max } => (min as f64, if max == u64::MAX { f64::INFINITY } else { max as f64 }),
        }
    }
}

/// One model field.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Dotted path (`tail.stiffness.youngs_modulus`).
    pub path: &'static str,
    /// Type of the value.
    pub kind: Kind,
    /// The valid values of a `Choice` (and of `dof`, an integer with choices).
    pub choices: &'static [&'static str],
    /// SI unit, written as in [`crate::units`] (`N*m/rad`, `kg/m^3`; "1" dimensionless; "" none).
    pub unit: &'static str,
    /// Default when the field is left out, as the documentation states it; `None`: required.
    pub default: Option<&'static str>,
    /// Whether the field may be absent (null): an optional table or value with a computed default.
    pub optional: bool,
    /// Valid values of a scalar (single-field; [`Model::validate`] adds cross-field checks).
    pub range: Option<Range>,
    /// For a field of one kind of a tagged table: (path of the tag, kind), e.g.
    /// (`body.kind`, `sphere`).
    pub variant: Option<(&'static str, &'static str)>,
    /// One line.
    pub doc: &'static str,
    /// A derived field: not stored in the model, it reads and sets other fields.
    pub derived: bool,
}

const REQUIRED: Option<&str> = None;

#[allow(clippy::too_many_arguments)]
const fn f(
    path: &'static str,
    kind: Kind,
    unit: &'static str,
    default: Option<&'static str>,
    range: Option<Range>,
    doc: &'static str,
) -> Field {
    Field { path, kind, choices: &[], unit, default, optional: false, range, variant: None, doc, derived: false }
}

const fn choice(
    path: &'static str,
    choices: &'static [&'static str],
    default: Option<&'static str>,
    doc: &'static str,
) -> Field {
    Field {
        path,
        kind: Kind::Choice,
        choices,
        unit: "",
        default,
        optional: false,
        range: None,
        variant: None,
        doc,
        derived: false,
    }
}

const fn opt(mut field: Field) -> Field {
    field.optional = true;
    field
}

const fn of(mut field: Field, tag: &'static str, kind: &'static str) -> Field {
    field.variant = Some((tag, kind));
    field
}

use Kind::*;
use Range::*;

const POS: Option<Range> = Some(Positive);
const NONNEG: Option<Range> = Some(NonNegative);
const FIN: Option<Range> = Some(Finite);

/// The tag paths of the tagged tables and their kinds.
pub const TAGGED_TABLES: &[(&str, &[&str])] = &[
    ("body.kind", &["sphere", "resistance"]),
    ("tail.stiffness.kind", &["odd-power", "linear", "section", "two-stage"]),
    ("tail.stiffness.section.kind", &["circular", "rectangular"]),
    ("drive.mode", &["rate", "torque", "motor"]),
];

/// Every model field, in the order of the documentation.
pub static FIELDS: &[Field] = &[
    // fluid and body
    f("fluid.viscosity", Float, "Pa*s", REQUIRED, POS, "dynamic viscosity μ"),
    f("fluid.density", Float, "kg/m^3", REQUIRED, POS, "density ρ (buoyancy, Reynolds numbers)"),
    choice("body.kind", &["sphere", "resistance"], REQUIRED, "a sphere, or a general 6×6 resistance"),
    of(f("body.radius", Float, "m", REQUIRED, POS, "radius R of the sphere (6πμR, 8πμR³)"), "body.kind", "sphere"),
    of(
        f(
            "body.matrix",
            Matrix,
            "N*s/m, N*s, N*m*s",
            REQUIRED,
            None,
            "row-major 6×6 symmetric positive definite resistance about the body centre in body axes, \
             [force; torque] = −R [U; Ω]",
        ),
        "body.kind",
        "resistance",
    ),
    of(
        opt(f(
            "body.density",
            Float,
            "kg/m^3",
            Some("fluid density"),
            NONNEG,
            "with `inertia`: density ρ_b of the sphere (m = (4/3)πR³ρ_b, I = (2/5)mR²)",
        )),
        "body.kind",
        "sphere",
    ),
    of(
        opt(f(
            "body.inertia",
            Matrix,
            "kg, kg*m, kg*m^2",
            Some("none"),
            None,
            "with `inertia` (then required): row-major 6×6 symmetric positive definite spatial inertia about the \
             body centre in body axes, [p; L] = M [U; Ω], added mass included",
        )),
        "body.kind",
        "resistance",
    ),
    Field {
        choices: &["0", "2", "6"],
        ..f("dof", Int, "", Some("0"), None, "body freedom: 0 held, 2 along and about the motor axis, 6 free")
    },
    f(
        "inertia",
        Bool,
        "",
        Some("false"),
        None,
        "mass and rotary inertia of body, crank and links: the velocities become state (docs/simulator.md, Inertia)",
    ),
    f(
        "added_mass",
        Bool,
        "",
        Some("false"),
        None,
        "with `inertia`: the fluid's added mass, ρ_f π a² per length across each link and ½ρ_f V for a sphere",
    ),
    // crank
    f(
        "crank.length",
        Float,
        "m",
        REQUIRED,
        NONNEG,
        "length of the rigid link from the body to the filament; 0 for none",
    ),
    f("crank.tilt", Float, "rad", REQUIRED, FIN, "tilt from the motor axis (start pose)"),
    opt(f(
        "crank.attachment",
        FloatList,
        "m",
        Some("(0, 0, body radius)"),
        None,
        "attachment point on the body, body axes (3 values)",
    )),
    opt(f("crank.radius", Float, "m", Some("filament radius"), POS, "drag radius")),
    f("crank.drag", Bool, "", Some("true"), None, "whether the crank feels drag"),
    // tail
    f("tail.n_links", Int, "1", REQUIRED, Some(Integers { min: 1, max: MAX_LINKS as u64 }), "number of links N"),
    f("tail.wavelength", Float, "m", REQUIRED, POS, "design helix pitch λ"),
    f("tail.amplitude", Float, "m", REQUIRED, POS, "design helix radius b"),
    f("tail.filament_radius", Float, "m", REQUIRED, POS, "filament radius a at the base"),
    choice("tail.handedness", &["right", "left"], Some("right"), "sense of the design helix (left: the mirror image)"),
    opt(f("tail.link_lengths", FloatList, "m", Some("Λ/N each"), None, "per-link lengths (N values > 0)")),
    opt(f(
        "tail.link_radii",
        FloatList,
        "m",
        Some("from radius and taper"),
        None,
        "per-link drag radii (N values > 0)",
    )),
    f(
        "tail.taper",
        Float,
        "1",
        Some("0"),
        Some(Interval { min: -1.0, min_open: true, max: f64::INFINITY, max_open: true }),
        "r_tip/r_base − 1 (negative: thinning); r(s)/r_base = 1 + taper·(s/Λ)^taper_exponent",
    ),
    f(
        "tail.taper_exponent",
        Float,
        "1",
        Some("1"),
        POS,
        "exponent p of the radius profile (1: linear in arc length; > 1 changes the radius near the tip, < 1 near the base)",
    ),
    choice(
        "tail.joint",
        &["revolute", "universal", "spherical", "locked"],
        Some("revolute"),
        "kind of the joints between links",
    ),
    opt(choice(
        "tail.stiffness.kind",
        &["odd-power", "linear", "section", "two-stage"],
        Some("none (required unless tail.joint = locked)"),
        "joint law",
    )),
    of(
        f(
            "tail.stiffness.m",
            FloatList,
            "rad",
            REQUIRED,
            None,
            "m per joint, T = −sign(φ)|φ/m|^(2j+1) N·m (thesis eq 4.51)",
        ),
        "tail.stiffness.kind",
        "odd-power",
    ),
    of(
        f("tail.stiffness.j", Int, "1", REQUIRED, Some(Integers { min: 0, max: 30 }), "exponent index j, T ∝ φ^(2j+1)"),
        "tail.stiffness.kind",
        "odd-power",
    ),
    of(
        f(
            "tail.stiffness.k",
            FloatList,
            "N*m/rad",
            REQUIRED,
            None,
            "stiffness per joint about the first axis, T = −kφ",
        ),
        "tail.stiffness.kind",
        "linear",
    ),
    of(
        opt(f(
            "tail.stiffness.k2",
            FloatList,
            "N*m/rad",
            Some("k"),
            None,
            "second bending axis (universal, spherical)",
        )),
        "tail.stiffness.kind",
        "linear",
    ),
    of(
        opt(f(
            "tail.stiffness.k_twist",
            FloatList,
            "N*m/rad",
            Some("none (required for spherical joints)"),
            None,
            "twist stiffness per joint",
        )),
        "tail.stiffness.kind",
        "linear",
    ),
    of(
        f(
            "tail.stiffness.youngs_modulus",
            Float,
            "Pa",
            REQUIRED,
            POS,
            "Young's modulus E: k_i = E·I/L_i of the tapered section (eq 5.17)",
        ),
        "tail.stiffness.kind",
        "section",
    ),
    of(
        f(
            "tail.stiffness.poisson",
            Float,
            "1",
            Some("0.5"),
            Some(Interval { min: -1.0, min_open: true, max: 0.5, max_open: false }),
            "Poisson ratio ν, G = E/(2(1+ν)) for the twist stiffness GJ/L",
        ),
        "tail.stiffness.kind",
        "section",
    ),
    of(
        choice(
            "tail.stiffness.section.kind",
            &["circular", "rectangular"],
            REQUIRED,
            "cross-section: circular of the link radius, or rectangular",
        ),
        "tail.stiffness.kind",
        "section",
    ),
    of(
        f("tail.stiffness.section.width", Float, "m", REQUIRED, POS, "width w at the base (local y; I₂ = h·w³/12)"),
        "tail.stiffness.section.kind",
        "rectangular",
    ),
    of(
        f(
            "tail.stiffness.section.height",
            Float,
            "m",
            REQUIRED,
            POS,
            "height h at the base (local x; soft bend I₁ = w·h³/12)",
        ),
        "tail.stiffness.section.kind",
        "rectangular",
    ),
    of(
        f(
            "tail.stiffness.first_joint_factor",
            Float,
            "1",
            Some("2"),
            POS,
            "factor on the first joint (the thesis's k₁ = 2k)",
        ),
        "tail.stiffness.kind",
        "section",
    ),
    of(
        f(
            "tail.stiffness.stiff_ratio",
            Float,
            "1",
            Some("1"),
            POS,
            "a stiffening geometry (a stop that engages at a bend angle): k_stiff/k_soft of each bending coordinate beyond its switch angle; 1: one stage",
        ),
        "tail.stiffness.kind",
        "section",
    ),
    of(
        f(
            "tail.stiffness.switch_fraction",
            Float,
            "1",
            Some("1"),
            POS,
            "with `stiff_ratio`: the switch angle of each joint as a fraction of its design angle (1: the stop engages at the design helix)",
        ),
        "tail.stiffness.kind",
        "section",
    ),
    of(
        f(
            "tail.stiffness.k_soft",
            FloatList,
            "N*m/rad",
            REQUIRED,
            None,
            "soft stiffness per joint, up to the switch angle",
        ),
        "tail.stiffness.kind",
        "two-stage",
    ),
    of(
        f(
            "tail.stiffness.k_stiff",
            FloatList,
            "N*m/rad",
            REQUIRED,
            None,
            "stiff stiffness per joint, beyond the switch angle",
        ),
        "tail.stiffness.kind",
        "two-stage",
    ),
    of(
        f(
            "tail.stiffness.switch_angle",
            FloatList,
            "rad",
            REQUIRED,
            None,
            "switch angle per joint (the torque is continuous)",
        ),
        "tail.stiffness.kind",
        "two-stage",
    ),
    f("tail.stiffness_scale", Float, "1", Some("1"), POS, "factor on every stiffness"),
    f(
        "tail.stiffness_ramp",
        Float,
        "1",
        Some("0"),
        Some(Interval { min: -1.0, min_open: true, max: f64::INFINITY, max_open: true }),
        "k_tip/k_base − 1 of a stiffness ramp on top of the law and the taper: each joint's stiffness × (1 + ramp·(s/Λ)^q), s its arc position (a graded modulus with `section`)",
    ),
    f(
        "tail.stiffness_ramp_exponent",
        Float,
        "1",
        Some("1"),
        POS,
        "exponent q of the stiffness ramp (1: linear in arc length)",
    ),
    choice(
        "tail.start",
        &["straight", "design"],
        Some("straight"),
        "start configuration: straight, or the design angles φ₁ = φ/2, φ₂..N = φ",
    ),
    f(
        "tail.start.angles",
        FloatList,
        "rad",
        Some("none (a named start)"),
        None,
        "explicit start angles: N values (first axis) or N × coordinates per joint",
    ),
    opt(f("tail.locked_angles", FloatList, "rad", Some("design angles"), None, "angles of locked joints (N values)")),
    opt(f(
        "tail.joint_twists",
        FloatList,
        "rad",
        Some("ξ = τL_i"),
        None,
        "twist between consecutive joint axes (N values)",
    )),
    opt(f(
        "tail.density",
        Float,
        "kg/m^3",
        Some("fluid density"),
        NONNEG,
        "filament and crank density for gravity, buoyancy and inertia",
    )),
    Field {
        derived: true,
        ..f(
            "tail.slenderness",
            Float,
            "1",
            Some("derived"),
            POS,
            "L/a with L = Λ/N the nominal link length (Λ the centreline length of one wave): sets tail.filament_radius",
        )
    },
    // drag and hydrodynamics
    choice(
        "hydrodynamics",
        &["local", "stokeslet"],
        Some("local"),
        "local drag per piece, or regularized Stokeslets for crank and links",
    ),
    f(
        "couple_body",
        Bool,
        "",
        Some("false"),
        None,
        "stokeslet with a sphere: the body's surface points in the same resistance as the tail",
    ),
    choice(
        "drag.law",
        &["cox", "lighthill", "gray-hancock", "gamma", "brokaw", "user", "design"],
        Some("cox"),
        "local drag coefficient law; design: the level docs/limits.md recommends for design grids \
         (lighthill, applied integrated whatever drag.application says)",
    ),
    opt(f("drag.gamma", Float, "1", Some("2"), POS, "C_n/C_s for the gamma law")),
    opt(f("drag.tangential", Float, "N*s/m^2", Some("none (required for user)"), POS, "C_s for the user law")),
    opt(f("drag.normal", Float, "N*s/m^2", Some("none (required for user)"), POS, "C_n for the user law")),
    choice(
        "drag.application",
        &["centroid", "integrated"],
        Some("centroid"),
        "force at the link centre (ADAMS), or the exact integral along the link",
    ),
    f("drag.scale", Float, "1", Some("1"), POS, "factor on both drag coefficients"),
    choice(
        "drag.section",
        &["cylinder", "ribbon"],
        Some("cylinder"),
        "the links' drag section: the tail's radius, or the rectangular stiffness section by its \
         slender-body equivalent radius (its logarithmic capacity; w/4 for a thin ribbon)",
    ),
    f(
        "walls",
        TableList,
        "m",
        Some("none"),
        None,
        "plane walls { point = [x, y, z], normal = [..], kind = \"side\" | \"bottom\" }, the normal into the fluid",
    ),
    opt(f(
        "container.radius",
        Float,
        "m",
        Some("none"),
        POS,
        "radius of a cylinder coaxial with the initial motor axis",
    )),
    opt(f(
        "gravity",
        FloatList,
        "m/s^2",
        Some("none"),
        None,
        "gravity vector in world axes, e.g. [0, 0, -9.81]; [0, 0, 0] is none",
    )),
    // drive
    choice(
        "drive.mode",
        &["rate", "torque", "motor"],
        Some("rate"),
        "what the motor sets: the rate (drive.omega), the torque (drive.torque), or a DC motor's torque–speed line \
         (drive.stall_torque, drive.no_load_speed); a new mode clears the old mode's fields",
    ),
    f(
        "drive.omega",
        Float,
        "rad/s",
        Some("required with drive.mode = rate"),
        Some(NonZero),
        "motor rate relative to the body; > 0 is the design sense",
    ),
    f(
        "drive.ramp_time",
        Float,
        "s",
        Some("0"),
        NONNEG,
        "linear ramp of ω (or of the torque) from 0 over this time (0: step start)",
    ),
    of(
        opt(f(
            "drive.torque",
            Float,
            "N*m",
            Some("required with drive.mode = torque"),
            POS,
            "torque on the tail relative to the body, > 0 in the design sense; the rate is an output",
        )),
        "drive.mode",
        "torque",
    ),
    of(
        opt(f(
            "drive.stall_torque",
            Float,
            "N*m",
            Some("required with drive.mode = motor"),
            POS,
            "stall torque T_s of the motor at its shaft (the torque–speed line T = T_s(1 − ω_m/ω₀))",
        )),
        "drive.mode",
        "motor",
    ),
    of(
        opt(f(
            "drive.no_load_speed",
            Float,
            "rad/s",
            Some("required with drive.mode = motor"),
            POS,
            "no-load speed ω₀ of the motor at its shaft",
        )),
        "drive.mode",
        "motor",
    ),
    of(
        f("drive.gear_ratio", Float, "1", Some("1"), POS, "gear ratio G: motor turns per tail turn"),
        "drive.mode",
        "motor",
    ),
    of(
        f(
            "drive.gear_efficiency",
            Float,
            "1",
            Some("1"),
            Some(Interval { min: 0.0, min_open: true, max: 1.0, max_open: false }),
            "efficiency η_g of the gearhead: the tail gets G·η_g·T_m",
        ),
        "drive.mode",
        "motor",
    ),
    of(
        f(
            "drive.supply_scale",
            Float,
            "1",
            Some("1"),
            POS,
            "supply voltage over its nominal value: scales the stall torque and the no-load speed together",
        ),
        "drive.mode",
        "motor",
    ),
    // solver
    f(
        "solver.revolutions",
        Float,
        "rev",
        Some("10"),
        Some(Interval { min: 0.0, min_open: true, max: MAX_REVOLUTIONS, max_open: false }),
        "length of a transient in motor revolutions",
    ),
    opt(f(
        "solver.rtol",
        Float,
        "1",
        Some("the method's: 1e-6 (ros34pw2), 1e-5 (rodas4, rodas5)"),
        POS,
        "relative tolerance of the integrator",
    )),
    f("solver.atol", Float, "m, rad", Some("1e-9"), POS, "absolute tolerance (state units)"),
    f(
        "solver.max_steps",
        Int,
        "1",
        Some("200000"),
        Some(Integers { min: 1, max: u64::MAX }),
        "step limit (status max_steps when reached)",
    ),
    f(
        "solver.output_per_revolution",
        Int,
        "1",
        Some("36"),
        Some(Integers { min: 1, max: u64::MAX }),
        "samples of the time series per revolution",
    ),
    f(
        "solver.steady_tolerance",
        Float,
        "rad",
        Some("1e-3"),
        POS,
        "a transient is steady when the joint angles change less than this over one revolution",
    ),
    f(
        "solver.resistance_tolerance",
        Float,
        "rad",
        Some("1e-3"),
        NONNEG,
        "stokeslet: joint-angle change that triggers a new resistance; 0 recomputes at every evaluation",
    ),
    choice(
        "solver.method",
        &["auto", "ros34pw2", "rodas4", "rodas5"],
        Some("auto"),
        "integration formula of transients (auto: rodas5 where the exact joint Jacobian is available)",
    ),
    opt(f(
        "solver.jacobian_reuse",
        Int,
        "1",
        Some("10 (ros34pw2), 1 (rodas4, rodas5)"),
        Some(Integers { min: 1, max: u64::MAX }),
        "accepted steps per finite-difference Jacobian",
    )),
];

/// Every field (stored and derived).
pub fn fields() -> &'static [Field] {
    FIELDS
}

/// The field at `path`, or an error naming the closest paths.
pub fn field(path: &str) -> Result<&'static Field> {
    FIELDS.iter().find(|f| f.path == path).ok_or_else(|| unknown(path))
}

/// The registered paths closest to `path` (by edit distance), best first.
pub fn closest(path: &str, n: usize) -> Vec<&'static str> {
    let mut scored: Vec<(usize, &'static str)> = FIELDS
        .iter()
        .map(|f| {
            let leaf = path.rsplit('.').next().unwrap_or(path);
            let field_leaf = f.path.rsplit('.').next().unwrap_or(f.path);
            (edit_distance(path, f.path).min(edit_distance(leaf, field_leaf) + 1), f.path)
        })
        .collect();
    scored.sort();
    let limit = (path.len() / 2).max(3);
    scored.into_iter().filter(|(d, _)| *d <= limit).take(n).map(|(_, p)| p).collect()
}

fn unknown(path: &str) -> CoreError {
    let near = closest(path, 3);
    let hint = if near.is_empty() {
        let tops: std::collections::BTreeSet<&str> =
            FIELDS.iter().map(|f| f.path.split('.').next().unwrap_or("")).collect();
        format!("a model field; top-level fields: {}", tops.into_iter().collect::<Vec<_>>().join(", "))
    } else {
        format!("a model field, e.g. {}", near.join(", "))
    };
    CoreError::invalid(path, "unknown field", &hint)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// Whether `path` names a table of fields (`tail`, `tail.stiffness`, `container`), not a field.
pub fn is_table(path: &str) -> bool {
    FIELDS.iter().any(|f| {
        !f.derived && f.path.len() > path.len() && f.path.starts_with(path) && f.path.as_bytes()[path.len()] == b'.'
    })
}

fn show(value: &Value) -> String {
    let text = value.to_string();
    if text.chars().count() > 60 {
        format!("{}...", text.chars().take(57).collect::<String>())
    } else {
        text
    }
}

/// What `field` accepts, as an error states it.
pub fn expected(field: &Field) -> String {
    let null = if field.optional { " (or null for the default)" } else { "" };
    let what = match field.kind {
        Float => field.range.map_or_else(|| "a finite number".to_string(), |r| r.describe()),
        Int if !field.choices.is_empty() => format!("one of {}", field.choices.join(", ")),
        Int => field.range.map_or_else(|| "an integer".to_string(), |r| r.describe()),
        Bool => "true or false".to_string(),
        Choice => format!("one of {}", field.choices.join(", ")),
        FloatList => "a list of finite numbers".to_string(),
        Matrix => "a list of lists of finite numbers (6 × 6)".to_string(),
        TableList => "a list of tables".to_string(),
    };
    format!("{what}{null}")
}

fn finite_list(path: &str, value: &Value, depth: usize) -> Result<()> {
    let Value::Array(items) = value else {
        return Err(CoreError::invalid(path, show(value), "a list of finite numbers"));
    };
    for (i, v) in items.iter().enumerate() {
        let here = format!("{path}[{i}]");
        if depth > 1 {
            finite_list(&here, v, depth - 1)?;
        } else if !v.as_f64().is_some_and(f64::is_finite) {
            return Err(CoreError::invalid(&here, show(v), "a finite number"));
        }
    }
    Ok(())
}

/// Check `value` against the type, range and choices of `field` (the single-field checks; the
/// whole model is validated by [`Model::validate`]).
pub fn check(field: &Field, value: &Value) -> Result<()> {
    let path = field.path;
    if value.is_null() {
        return if field.optional {
            Ok(())
        } else {
            Err(CoreError::invalid(path, "null", &format!("{} (the field has no null)", expected(field))))
        };
    }
    let bad = || CoreError::invalid(path, show(value), &expected(field));
    match field.kind {
        Float => {
            let x = value.as_f64().filter(|_| value.is_number()).ok_or_else(bad)?;
            if let Some(r) = field.range {
                if !r.contains(x) {
                    return Err(CoreError::invalid(path, number(x), &r.describe()));
                }
            } else if !x.is_finite() {
                return Err(bad());
            }
        }
        Int => {
            let x = value.as_u64().ok_or_else(bad)?;
            if !field.choices.is_empty() {
                if !field.choices.contains(&x.to_string().as_str()) {
                    return Err(bad());
                }
            } else if let Some(r) = field.range {
                if !r.contains(x as f64) {
                    return Err(CoreError::invalid(path, x, &r.describe()));
                }
            }
        }
        Bool => {
            if !value.is_boolean() {
                return Err(bad());
            }
        }
        Choice => {
            let s = value.as_str().ok_or_else(bad)?;
            if !field.choices.contains(&s) {
                return Err(CoreError::invalid(path, format!("{s:?}"), &expected(field)));
            }
        }
        FloatList => finite_list(path, value, 1)?,
        Matrix => finite_list(path, value, 2)?,
        TableList => {
            if !value.as_array().is_some_and(|a| a.iter().all(Value::is_object)) {
                return Err(bad());
            }
        }
    }
    Ok(())
}

fn lookup<'a>(root: &'a Value, path: &str) -> Option<&'a Value> {
    path.split('.').try_fold(root, |node, part| node.as_object()?.get(part))
}

/// Nominal link length Λ/N of a model value [m] (Λ the centreline length of one wave).
fn nominal_link_length(root: &Value) -> Option<f64> {
    let lambda = lookup(root, "tail.wavelength")?.as_f64()?;
    let b = lookup(root, "tail.amplitude")?.as_f64()?;
    let n = lookup(root, "tail.n_links")?.as_f64()?;
    let centreline = (lambda * lambda + 4.0 * std::f64::consts::PI.powi(2) * b * b).sqrt();
    Some(centreline / n)
}

/// The value at `path` of a model given as JSON: a field, a table, or the derived
/// `tail.slenderness`. An absent optional field reads as null.
pub fn get_value(root: &Value, path: &str) -> Result<Value> {
    if path == "tail.slenderness" {
        let l = nominal_link_length(root);
        let a = lookup(root, "tail.filament_radius").and_then(Value::as_f64);
        return match (l, a) {
            (Some(l), Some(a)) if a > 0.0 => Ok(Value::from(l / a)),
            _ => Ok(Value::Null),
        };
    }
    if !is_table(path) {
        field(path)?;
    }
    if let Some(v) = lookup(root, path) {
        return Ok(v.clone());
    }
    // `tail.start.angles` of a named start, the radius of no container, the fields of an absent
    // or other-kind table: no value
    Ok(Value::Null)
}

/// The value at `path` of a model (see [`get_value`]).
pub fn get_path(model: &Model, path: &str) -> Result<Value> {
    match path {
        "drive.omega" => return Ok(Value::from(model.drive.omega)),
        "tail.n_links" => return Ok(Value::from(model.tail.n_links)),
        _ => {}
    }
    let value = serde_json::to_value(model).map_err(|e| CoreError::Solver(format!("model to JSON: {e}")))?;
    get_value(&value, path)
}

/// Set `path` in a model given as JSON (not yet validated as a whole: [`Model::from_value`] and
/// [`Model::validate`] do that).
///
/// A field's value is checked against its type, range and choices. A table path (`container`,
/// `tail.stiffness`) takes a table, or null where the table is optional; its fields are checked
/// when the model is parsed. A new `kind` of a tagged table (`body.kind`, `tail.stiffness.kind`,
/// `tail.stiffness.section.kind`) replaces the table, so the old kind's fields do not linger; a
/// field of one kind is refused while the table has another (set the kind first, or together
/// with [`set_values`]). `tail.start.angles` replaces a named start. The derived
/// `tail.slenderness` sets `tail.filament_radius` from the current wavelength, amplitude and
/// number of links.
pub fn set_value(root: &mut Value, path: &str, value: Value) -> Result<()> {
    if !root.is_object() {
        return Err(CoreError::invalid("model", show(root), "a table of model fields"));
    }
    let named = FIELDS.iter().any(|f| f.path == path);
    // `tail.start` is a name or a table of fields: a table goes in as a table
    if is_table(path) && (!named || value.is_object()) {
        let optional = matches!(path, "container" | "tail.stiffness");
        if !(value.is_object() || (value.is_null() && optional)) {
            let null = if optional { " (or null for none)" } else { "" };
            return Err(CoreError::invalid(path, show(&value), &format!("a table of fields{null}")));
        }
        return put(root, path, value);
    }
    let field = field(path)?;
    check(field, &value)?;
    if field.derived {
        let slenderness = value.as_f64().unwrap_or(f64::NAN);
        let l = nominal_link_length(root).ok_or_else(|| {
            CoreError::invalid(
                path,
                number(slenderness),
                "a model with tail.wavelength, tail.amplitude and tail.n_links",
            )
        })?;
        return put(root, "tail.filament_radius", Value::from(l / slenderness));
    }
    if let Some((tag, kind)) = field.variant {
        let current = lookup(root, tag).and_then(Value::as_str).or(default_tag(tag));
        if current != Some(kind) {
            let now = current.map_or_else(|| "none".to_string(), |k| format!("{k:?}"));
            return Err(CoreError::invalid(
                path,
                show(&value),
                &format!("a field of {tag} = {kind:?} only (the model's {tag} is {now}); set {tag} = {kind:?} with it"),
            ));
        }
    }
    if path == "drive.mode" {
        // a new mode clears the old mode's fields (the ramp stays)
        if lookup(root, path).and_then(Value::as_str).or(default_tag(path)) != value.as_str() {
            let mut fresh = Map::new();
            if let Some(ramp) = lookup(root, "drive.ramp_time") {
                fresh.insert("ramp_time".into(), ramp.clone());
            }
            fresh.insert("mode".into(), value);
            return put(root, "drive", Value::Object(fresh));
        }
        return Ok(());
    }
    if let Some(table) = path.strip_suffix(".kind") {
        let old = lookup(root, path).cloned();
        if old.as_ref() != Some(&value) {
            let mut fresh = Map::new();
            fresh.insert("kind".into(), value);
            return put(root, table, Value::Object(fresh));
        }
        return Ok(());
    }
    put(root, path, value)
}

/// The value a tag has when the model leaves it out (`drive.mode`: `rate`).
fn default_tag(tag: &str) -> Option<&'static str> {
    (tag == "drive.mode").then_some("rate")
}

/// Put `value` at `path`, making tables on the way (a null or a named value on the way, such as
/// `tail.start = "straight"` under `tail.start.angles`, becomes a table).
fn put(root: &mut Value, path: &str, value: Value) -> Result<()> {
    let mut node = root;
    let mut parts = path.split('.').peekable();
    while let Some(part) = parts.next() {
        let Value::Object(map) = node else {
            return Err(CoreError::invalid(path, show(&value), "a path through tables"));
        };
        if parts.peek().is_none() {
            map.insert(part.to_string(), value);
            return Ok(());
        }
        node = map.entry(part.to_string()).or_insert_with(|| Value::Object(Map::new()));
        if !node.is_object() {
            *node = Value::Object(Map::new());
        }
    }
    Ok(())
}

/// Apply several changes as one: new kinds first (the shallowest first, so a new
/// `tail.stiffness` kind does not wipe a new section kind), then the fields, then derived fields
/// (`tail.slenderness` with the new wavelength, amplitude and number of links).
pub fn set_values(root: &mut Value, changes: Vec<(String, Value)>) -> Result<()> {
    let rank = |p: &str| -> (u8, usize) {
        if p == "drive.mode" {
            (0, 0)
        } else if p.ends_with(".kind") {
            (0, p.matches('.').count())
        } else if FIELDS.iter().any(|f| f.derived && f.path == p) {
            (2, 0)
        } else {
            (1, 0)
        }
    };
    let mut changes = changes;
    changes.sort_by_key(|(p, _)| rank(p));
    for (path, value) in changes {
        set_value(root, &path, value)?;
    }
    Ok(())
}

/// Set `path` of a typed model to `value` (checked as [`set_value`] does) and re-parse; the
/// result is not validated as a whole (call [`Model::validate`]).
pub fn set_path(model: &mut Model, path: &str, value: Value) -> Result<()> {
    set_paths(model, vec![(path.to_string(), value)])
}

/// Several changes to a typed model as one (see [`set_values`]). Scalar fields of the untagged
/// tables are assigned directly; any other change goes through the model's JSON form.
/// A refused change leaves `model` as it was.
pub fn set_paths(model: &mut Model, changes: Vec<(String, Value)>) -> Result<()> {
    let mut next = model.clone();
    let mut rest = Vec::new();
    // a new drive mode clears the drive's other fields first ([`set_values`]): every change then
    // goes in that order, none assigned before it
    let mode_change = changes.iter().any(|(p, _)| p == "drive.mode");
    for (path, value) in changes {
        if mode_change || !assign(&mut next, &path, &value)? {
            rest.push((path, value));
        }
    }
    if !rest.is_empty() {
        let mut root = serde_json::to_value(&next).map_err(|e| CoreError::Solver(format!("model to JSON: {e}")))?;
        set_values(&mut root, rest)?;
        next = Model::from_value(&root)?;
    }
    *model = next;
    Ok(())
}

/// Assign a scalar field of an untagged table in place (after the registry's check); false for
/// any other path, which then goes through JSON.
fn assign(model: &mut Model, path: &str, value: &Value) -> Result<bool> {
    let slot: &mut f64 = match path {
        "drive.omega" => &mut model.drive.omega,
        "drive.ramp_time" => &mut model.drive.ramp_time,
        "fluid.viscosity" => &mut model.fluid.viscosity,
        "fluid.density" => &mut model.fluid.density,
        "crank.length" => &mut model.crank.length,
        "crank.tilt" => &mut model.crank.tilt,
        "tail.wavelength" => &mut model.tail.wavelength,
        "tail.amplitude" => &mut model.tail.amplitude,
        "tail.filament_radius" => &mut model.tail.filament_radius,
        "tail.taper" => &mut model.tail.taper,
        "tail.stiffness_scale" => &mut model.tail.stiffness_scale,
        "tail.taper_exponent" => &mut model.tail.taper_exponent,
        "tail.stiffness_ramp" => &mut model.tail.stiffness_ramp,
        "tail.stiffness_ramp_exponent" => &mut model.tail.stiffness_ramp_exponent,
        "drag.scale" => &mut model.drag.scale,
        "solver.revolutions" => &mut model.solver.revolutions,
        "solver.atol" => &mut model.solver.atol,
        "solver.steady_tolerance" => &mut model.solver.steady_tolerance,
        "solver.resistance_tolerance" => &mut model.solver.resistance_tolerance,
        "tail.n_links" => {
            check(field(path)?, value)?;
            model.tail.n_links = value.as_u64().unwrap_or(1) as usize;
            return Ok(true);
        }
        _ => return Ok(false),
    };
    check(field(path)?, value)?;
    *slot = value.as_f64().unwrap_or(f64::NAN);
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::{preset, preset_names};
    use serde_json::json;
    use std::collections::BTreeSet;

    /// Leaf paths of a model's JSON: tables are walked, anything else (lists, null, strings) is a
    /// leaf.
    fn leaves(value: &Value, prefix: &str, out: &mut BTreeSet<String>) {
        if let Value::Object(map) = value {
            for (k, v) in map {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                if v.is_object() {
                    leaves(v, &path, out);
                } else {
                    out.insert(path);
                }
            }
        }
    }

    /// Presets, and one model of every kind of each tagged table and each alternative form.
    fn models() -> Vec<(String, Value)> {
        let mut out: Vec<(String, Value)> =
            preset_names().iter().map(|n| (n.to_string(), serde_json::to_value(preset(n).unwrap()).unwrap())).collect();
        let flex = serde_json::to_value(preset("thesis-flex").unwrap()).unwrap();
        let n = 8;
        let variants: Vec<(&str, Value)> = vec![
            ("linear", json!({"kind": "linear", "k": vec![1e-6; n], "k2": vec![1e-6; n], "k_twist": vec![1e-6; n]})),
            (
                "two-stage",
                json!({"kind": "two-stage", "k_soft": vec![1e-6; n], "k_stiff": vec![1e-5; n], "switch_angle": vec![0.3; n]}),
            ),
            (
                "section-rect",
                json!({"kind": "section", "youngs_modulus": 1e6, "section": {"kind": "rectangular", "width": 1e-4, "height": 5e-5}}),
            ),
            ("section-circ", json!({"kind": "section", "youngs_modulus": 1e6, "section": {"kind": "circular"}})),
        ];
        for (name, stiffness) in variants {
            let mut m = flex.clone();
            m["tail"]["stiffness"] = stiffness;
            out.push((name.to_string(), m));
        }
        let mut m = flex.clone();
        let mut matrix = vec![vec![0.0; 6]; 6];
        for (i, row) in matrix.iter_mut().enumerate() {
            row[i] = 1e-5;
        }
        m["body"] = json!({"kind": "resistance", "matrix": matrix, "inertia": matrix});
        m["container"] = json!({"radius": 5e-3});
        m["tail"]["start"] = json!({"angles": vec![0.1; n]});
        out.push(("resistance-container-angles".into(), m));
        let mut m = flex.clone();
        m["body"]["density"] = json!(1200.0);
        m["inertia"] = json!(true);
        m["added_mass"] = json!(true);
        out.push(("sphere-inertia".into(), m));
        let mut m = flex.clone();
        m["drive"] = json!({"mode": "torque", "torque": 2e-8, "ramp_time": 0.1});
        out.push(("torque-drive".into(), m));
        let mut m = flex.clone();
        m["drive"] = json!({"mode": "motor", "stall_torque": 2e-9, "no_load_speed": 1e3, "gear_ratio": 64.0,
            "gear_efficiency": 0.7, "supply_scale": 0.8});
        out.push(("motor-drive".into(), m));
        // every model parses (the variants are real models); its paths are those of its
        // serialized form, defaults filled in
        for (name, v) in out.iter_mut() {
            let m = Model::from_value(v).unwrap_or_else(|e| panic!("{name}: {e}"));
            *v = serde_json::to_value(m).unwrap();
        }
        out
    }

    fn registered(path: &str) -> bool {
        FIELDS.iter().any(|f| !f.derived && f.path == path)
    }

    #[test]
    fn the_registry_covers_exactly_the_model_fields() {
        let mut seen = BTreeSet::new();
        for (name, value) in models() {
            let mut paths = BTreeSet::new();
            leaves(&value, "", &mut paths);
            for p in &paths {
                let v = lookup(&value, p).unwrap();
                // an absent optional table (`container`, `tail.stiffness` of a locked tail) or a
                // named start stands for the fields below it
                let ok = registered(p) || ((v.is_null() || v.is_string()) && is_table(p));
                assert!(ok, "{name}: model field `{p}` has no entry in fields::FIELDS");
                seen.insert(p.clone());
            }
            // each variant field only with its kind
            for f in FIELDS.iter().filter(|f| f.variant.is_some()) {
                let (tag, kind) = f.variant.unwrap();
                if paths.contains(f.path) {
                    assert_eq!(lookup(&value, tag).and_then(Value::as_str), Some(kind), "{name}: {}", f.path);
                }
            }
        }
        for f in FIELDS.iter().filter(|f| !f.derived) {
            assert!(seen.contains(f.path), "registry entry `{}` is not a field of any model", f.path);
        }
    }

    #[test]
    fn the_registry_is_well_formed() {
        let mut paths = BTreeSet::new();
        for f in FIELDS {
            assert!(paths.insert(f.path), "{} twice", f.path);
            assert!(!f.doc.is_empty(), "{}", f.path);
            assert_eq!(f.kind == Choice, !f.choices.is_empty() && f.kind != Int, "{}", f.path);
            if matches!(f.kind, Float | Int) && f.choices.is_empty() {
                assert!(f.range.is_some(), "scalar {} without a range", f.path);
            }
            if let Some((tag, kind)) = f.variant {
                let (_, kinds) = TAGGED_TABLES.iter().find(|(t, _)| *t == tag).expect("tag listed");
                assert!(kinds.contains(&kind), "{}", f.path);
                assert_eq!(field(tag).unwrap().choices, *kinds);
            }
        }
    }

    /// The choices are exactly the names serde accepts: an unknown name's error lists them.
    #[test]
    fn choices_are_the_serde_names() {
        let flex = serde_json::to_value(preset("thesis-flex").unwrap()).unwrap();
        // `tail.start` is a name or a table (an untagged form: serde does not list names for it)
        for f in FIELDS.iter().filter(|f| f.kind == Choice && f.path != "tail.start") {
            let mut m = flex.clone();
            if f.path.starts_with("tail.stiffness.section") {
                m["tail"]["stiffness"] =
                    json!({"kind": "section", "youngs_modulus": 1e6, "section": {"kind": "circular"}});
            }
            for c in f.choices {
                put(&mut m, f.path, json!(c)).unwrap();
                if let Err(e) = Model::from_value(&m) {
                    // a new kind lacks its fields (body.radius of a resistance): not a name error
                    assert!(!e.to_string().contains("unknown variant"), "{}: {c}: {e}", f.path);
                }
            }
            put(&mut m, f.path, json!("no-such-name")).unwrap();
            let e = Model::from_value(&m).unwrap_err().to_string();
            for c in f.choices {
                assert!(e.contains(&format!("`{c}`")), "{}: {c} not in {e}", f.path);
            }
            let listed = e.split("expected").nth(1).unwrap_or("");
            assert_eq!(listed.matches('`').count(), 2 * f.choices.len(), "{}: serde has other names: {e}", f.path);
        }
    }

    /// A value outside a scalar's registered range is refused by [`Model::validate`] too, naming
    /// the same path, and the registry refuses it before.
    #[test]
    fn ranges_agree_with_validation() {
        let section = json!({"kind": "section", "youngs_modulus": 1e6, "section": {"kind": "rectangular", "width": 1e-4, "height": 5e-5}});
        for f in FIELDS.iter().filter(|f| f.range.is_some() && !f.derived) {
            let name =
                if f.path.starts_with("tail.stiffness.") && f.path != "tail.stiffness.j" { "" } else { "thesis-flex" };
            let mut m = serde_json::to_value(preset("thesis-flex").unwrap()).unwrap();
            if name.is_empty() {
                m["tail"]["stiffness"] = section.clone();
            }
            // the drag law's own parameters are checked for that law
            match f.path {
                "drag.gamma" => m["drag"]["law"] = json!("gamma"),
                "drag.tangential" | "drag.normal" => {
                    m["drag"] = json!({"law": "user", "tangential": 1e-3, "normal": 2e-3});
                }
                _ => {}
            }
            let r = f.range.unwrap();
            let (lo, hi) = r.bounds();
            let mut outside: Vec<f64> = Vec::new();
            match r {
                Range::NonZero => outside.push(0.0),
                Range::Integers { .. } => {
                    if lo > 0.0 {
                        outside.push(lo - 1.0);
                    }
                    if hi.is_finite() {
                        outside.push(hi + 1.0);
                    }
                }
                Range::Interval { min_open, max_open, .. } => {
                    outside.push(if min_open { lo } else { lo - 1e-3 });
                    if hi.is_finite() {
                        outside.push(if max_open { hi } else { hi * 1.001 + 1e-3 });
                    }
                }
                Range::Positive => outside.extend([0.0, -1.0]),
                Range::NonNegative => outside.push(-1e-3),
                Range::Finite => {}
            }
            for x in outside {
                let v = if f.kind == Int { json!(x as i64) } else { json!(x) };
                if f.kind == Int && x < 0.0 {
                    continue;
                }
                let mut bad = m.clone();
                let e = set_value(&mut bad, f.path, v.clone()).unwrap_err().to_string();
                assert!(e.contains(&format!("`{}`", f.path)), "{e}");
                put(&mut bad, f.path, v).unwrap();
                let result = Model::from_value(&bad).and_then(|m| m.validate());
                let e = result.expect_err(&format!("{} = {x} validates", f.path)).to_string();
                assert!(
                    e.contains(f.path) || e.contains(&f.path.replace("tail.stiffness.", "")),
                    "{} = {x}: {e}",
                    f.path
                );
            }
        }
    }

    #[test]
    fn input_units_agree_with_the_output_table() {
        for f in FIELDS {
            let leaf = f.path.rsplit('.').next().unwrap();
            if let Some((_, unit)) = crate::units::UNITS.iter().find(|(n, _)| *n == leaf) {
                if matches!(f.kind, Float | Int) {
                    assert_eq!(*unit, f.unit, "{}", f.path);
                }
            }
        }
    }

    #[test]
    fn set_and_get_by_path() {
        let mut m = preset("thesis-flex").unwrap();
        set_path(&mut m, "drive.omega", json!(3.0)).unwrap();
        assert_eq!(m.drive.omega, 3.0);
        set_path(&mut m, "tail.n_links", json!(12)).unwrap();
        assert_eq!(m.tail.n_links, 12);
        set_path(&mut m, "container.radius", json!(4e-3)).unwrap();
        assert_eq!(m.container.unwrap().radius, 4e-3);
        assert_eq!(get_path(&m, "container.radius").unwrap(), json!(4e-3));
        set_path(&mut m, "container", Value::Null).unwrap();
        assert!(m.container.is_none());
        assert_eq!(get_path(&m, "container.radius").unwrap(), Value::Null);
        // integers where floats are expected are numbers too
        set_path(&mut m, "tail.stiffness_scale", json!(2)).unwrap();
        assert_eq!(m.tail.stiffness_scale, 2.0);
        set_path(&mut m, "tail.start.angles", json!(vec![0.1; 12])).unwrap();
        assert!(matches!(m.tail.start, crate::model::StartSpec::Angles { .. }));
        set_path(&mut m, "tail.start", json!("design")).unwrap();
        assert_eq!(m.tail.start, crate::model::StartSpec::Named(crate::model::StartName::Design));
        // a new kind starts the table afresh, its fields with it in one call
        set_paths(
            &mut m,
            vec![
                ("tail.stiffness.youngs_modulus".into(), json!(2e6)),
                ("tail.stiffness.kind".into(), json!("section")),
            ],
        )
        .unwrap_err(); // a section needs its cross-section
        set_paths(
            &mut m,
            vec![
                ("tail.stiffness.section.width".into(), json!(1e-4)),
                ("tail.stiffness.youngs_modulus".into(), json!(2e6)),
                ("tail.stiffness.section.height".into(), json!(5e-5)),
                ("tail.stiffness.section.kind".into(), json!("rectangular")),
                ("tail.stiffness.kind".into(), json!("section")),
            ],
        )
        .unwrap();
        let Some(crate::model::StiffnessSpec::Section { youngs_modulus, section, poisson, .. }) = &m.tail.stiffness
        else {
            panic!("{:?}", m.tail.stiffness)
        };
        assert_eq!((*youngs_modulus, *poisson), (2e6, 0.5));
        assert_eq!(*section, crate::model::SectionSpec::Rectangular { width: 1e-4, height: 5e-5 });
        m.validate().unwrap();
    }

    #[test]
    fn bad_values_name_path_value_and_range() {
        let mut m = preset("thesis-flex").unwrap();
        let cases: Vec<(&str, Value, &str)> = vec![
            ("tail.n_links", json!(0), "1..=4096"),
            ("tail.n_links", json!(2.5), "an integer"),
            ("tail.taper", json!(-1.0), "> -1"),
            ("drive.omega", json!(0.0), "non-zero"),
            ("drag.law", json!("stokes"), "cox, lighthill"),
            ("dof", json!(3), "one of 0, 2, 6"),
            ("crank.drag", json!("yes"), "true or false"),
            ("tail.link_lengths", json!([1e-3, "x"]), "tail.link_lengths[1]"),
            ("tail.stiffness.k", json!([1.0]), "tail.stiffness.kind = \"linear\""),
            ("drive.omeg", json!(1.0), "drive.omega"),
            ("tail.nlinks", json!(1.0), "tail.n_links"),
            ("container", json!(3.0), "a table"),
            ("fluid.viscosity", Value::Null, "no null"),
        ];
        for (path, value, hint) in cases {
            let before = m.clone();
            let e = set_path(&mut m, path, value.clone()).unwrap_err().to_string();
            assert!(e.contains(hint), "{path} = {value}: {e}");
            assert!(e.contains(path.split('[').next().unwrap()), "{path}: {e}");
            assert_eq!(m, before, "{path}: a refused change leaves the model as it was");
        }
    }

    #[test]
    fn slenderness_is_derived_from_the_filament_radius() {
        let mut m = preset("thesis-flex").unwrap();
        let s0 = get_path(&m, "tail.slenderness").unwrap().as_f64().unwrap();
        let helix = m.helix();
        let link = helix.link_length(m.tail.n_links);
        assert!((s0 - link / m.tail.filament_radius).abs() < 1e-12 * s0, "{s0} vs {}", link / m.tail.filament_radius);
        set_path(&mut m, "tail.slenderness", json!(20.0)).unwrap();
        assert!((m.tail.filament_radius - link / 20.0).abs() < 1e-18);
        // with a new number of links in the same call, the slenderness is of the new links
        set_paths(&mut m, vec![("tail.slenderness".into(), json!(20.0)), ("tail.n_links".into(), json!(16))]).unwrap();
        assert!((m.tail.filament_radius - helix.link_length(16) / 20.0).abs() < 1e-18);
        assert!(set_path(&mut m, "tail.slenderness", json!(0.0)).is_err());
    }
}
