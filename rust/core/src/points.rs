//! Many design points of any mode in parallel, each reduced to one row of summary outputs (the
//! unit of work of a sweep).
//!
//! A batch comes back as columns ([`run_point_columns`]: one typed column per output of the
//! mode's schema, [`output_columns`], plus `status`, `message`, `within_validity`,
//! `model_level` ([`model_level`]) and `wall_time`), the points given as typed columns of dotted-path overrides of one base model
//! ([`Override`]); or, the same evaluation, as one JSON row per point ([`run_point_overrides`],
//! overrides as JSON texts). A point that fails (invalid model, no convergence, a panic) is a row
//! with its status, never an error for the batch. Every point starts from its own model, so the
//! rows are identical for any thread count, batch size and order of evaluation.
//!
//! Nulls: an output the point did not compute (a failed point, an output the mode has not at that
//! DOF) is null, and so is every non-finite float and an output that is undefined for the model:
//! the efficiency, swimming speed and body rotation rate of a held body (`dof = 0`).

use crate::analytic::lighthill::{LighthillModel, THESIS_REFERENCE_CHI};
use crate::analytic::rft::{Motion, RftModel};
use crate::design::{Fluid, Helix};
use crate::error::{CoreError, Result};
use crate::model::{Dof, Model};
use crate::simulate::simulate;
use crate::steady::steady;
use serde_json::{json, Map, Value};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Instant;

/// Modes a point can be evaluated in, with the body freedoms each accepts.
pub const MODES: &[(&str, &[u8])] =
    &[("simulate", &[0, 2, 6]), ("steady", &[0, 2, 6]), ("rft", &[0, 2]), ("lighthill", &[2])];

/// The type of an output column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ColumnKind {
    /// A float (null when undefined for the row).
    Float,
    /// A boolean.
    Bool,
    /// An integer.
    Int,
    /// A list of floats (one per joint coordinate).
    FloatList,
}

/// One output column of a mode: its name, type and unit (SI, angles in rad).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OutputColumn {
    /// Column name (as in the row).
    pub name: &'static str,
    /// Type.
    pub kind: ColumnKind,
    /// Unit, from [`crate::units`].
    pub unit: &'static str,
}

fn check_mode(mode: &str) -> Result<&'static [u8]> {
    MODES.iter().find(|(m, _)| *m == mode).map(|(_, d)| *d).ok_or_else(|| {
        let names: Vec<&str> = MODES.iter().map(|(m, _)| *m).collect();
        CoreError::invalid("mode", mode, &format!("one of {}", names.join(", ")))
    })
}

/// The body freedoms (`dof`) a mode accepts.
pub fn mode_dofs(mode: &str) -> Result<&'static [u8]> {
    check_mode(mode)
}

/// The output columns of `mode` at `dof`, in order: every row of that mode has exactly these
/// keys (plus `status`, `message`, `within_validity`, `model_level` and `wall_time`). The one definition of the
/// row schema.
pub fn output_columns(mode: &str, dof: u8) -> Result<Vec<OutputColumn>> {
    let dofs = check_mode(mode)?;
    if !dofs.contains(&dof) {
        return Err(CoreError::invalid("dof", dof, &format!("one of {dofs:?} for mode {mode}")));
    }
    use ColumnKind::*;
    let names: Vec<(&'static str, ColumnKind)> = match mode {
        "rft" if dof == 0 => vec![("propulsive_force", Float), ("motor_torque", Float), ("motor_rate", Float)],
        "rft" => vec![
            ("propulsive_force", Float),
            ("motor_torque", Float),
            ("motor_rate", Float),
            ("swimming_speed", Float),
            ("body_rotation_rate", Float),
            ("efficiency", Float),
        ],
        "lighthill" => vec![
            ("swimming_speed", Float),
            ("body_rotation_rate", Float),
            ("propulsive_force", Float),
            ("motor_torque", Float),
            ("motor_rate", Float),
            ("efficiency", Float),
            ("chi", Float),
            ("a1", Float),
        ],
        _ => {
            let mut v = vec![
                ("propulsive_force", Float),
                ("thrust_ratio", Float),
                ("motor_torque", Float),
                ("motor_rate", Float),
                ("drive_power", Float),
                ("motor_efficiency", Float),
                ("lateral_force", Float),
                ("swimming_speed", Float),
                ("body_rotation_rate", Float),
                ("efficiency", Float),
                ("helix_error", Float),
                ("joint_angles", FloatList),
            ];
            if mode == "simulate" {
                v.push(("revolutions_to_steady", Float));
            } else {
                v.extend([
                    ("converged", Bool),
                    ("stable", Bool),
                    ("iterations", Int),
                    ("residual", Float),
                    ("period", Float),
                ]);
            }
            v
        }
    };
    Ok(names.into_iter().map(|(name, kind)| OutputColumn { name, kind, unit: crate::units::unit_of(name) }).collect())
}

fn status_of(err: &CoreError) -> &'static str {
    match err {
        CoreError::InvalidParameter { .. } => "invalid",
        CoreError::ModelValidity(_) => "outside_validity",
        CoreError::Solver(_) => "solver_error",
        CoreError::Interrupted => "cancelled",
    }
}

/// One output of a point, typed as its column.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// Undefined (or a non-finite float).
    Null,
    /// A finite float.
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// An integer.
    Int(i64),
    /// A list of floats (joint coordinates, rad).
    FloatList(Vec<f64>),
}

impl Cell {
    fn float(x: f64) -> Cell {
        if x.is_finite() {
            Cell::Float(x)
        } else {
            Cell::Null
        }
    }

    fn maybe(x: Option<f64>) -> Cell {
        x.map_or(Cell::Null, Cell::float)
    }

    fn int(x: usize) -> Cell {
        i64::try_from(x).map_or(Cell::Null, Cell::Int)
    }

    fn to_json(&self) -> Value {
        match self {
            Cell::Null => Value::Null,
            Cell::Float(x) => json!(x),
            Cell::Bool(b) => json!(b),
            Cell::Int(i) => json!(i),
            Cell::FloatList(v) => json!(v),
        }
    }
}

/// The model level a point of `mode` computes with, one text: for `simulate` and `steady` the
/// hydrodynamics — `stokeslet`, or the resolved local law and its application
/// (`cox-centroid`, `lighthill-integrated`, `gray-hancock-centroid`, ...; `drag.law = design`
/// resolves to `lighthill-integrated`) — followed by what the model adds, in this order:
/// `+ribbon` (`drag.section = ribbon`), `+walls` (plane walls or the container), `+body` (the
/// body coupled to the Stokeslets), `+gravity` (a non-zero gravity) and `+inertia`. The
/// analytic modes: `rft-<law>` (resistive-force theory of the rigid helix with the resolved
/// law) and `lighthill-sbt` (Lighthill's slender-body theory of the rigid helix).
pub fn model_level(mode: &str, model: &Model) -> String {
    use crate::model::Hydrodynamics;
    let name = |v: Value| v.as_str().unwrap_or_default().to_string();
    let (law, application) = model.drag.resolved();
    let law = name(json!(law));
    match mode {
        "rft" => return format!("rft-{law}"),
        "lighthill" => return "lighthill-sbt".into(),
        _ => {}
    }
    let mut level = match model.hydrodynamics {
        Hydrodynamics::Stokeslet => "stokeslet".to_string(),
        Hydrodynamics::Local => format!("{law}-{}", name(json!(application))),
    };
    if model.drag.section == crate::model::DragSection::Ribbon {
        level.push_str("+ribbon");
    }
    if !model.walls.is_empty() || model.container.is_some() {
        level.push_str("+walls");
    }
    if model.couple_body && model.hydrodynamics == Hydrodynamics::Stokeslet {
        level.push_str("+body");
    }
    if model.gravity.is_some_and(|g| g.iter().any(|x| *x != 0.0)) {
        level.push_str("+gravity");
    }
    if model.inertia {
        level.push_str("+inertia");
    }
    level
}

/// The result of one point, before it becomes a JSON row or a slot of each column.
#[derive(Debug, Clone, PartialEq)]
struct PointRow {
    /// The outputs of the row schema of the point's mode and DOF, in its order; `None` when the
    /// point computed no outputs (an error, a rejected or cancelled point).
    cells: Option<Vec<(&'static str, Cell)>>,
    status: &'static str,
    message: String,
    /// Null when the point was not evaluated.
    within_validity: Option<bool>,
    /// [`model_level`]; null when the point's model was not made (refused).
    model_level: Option<String>,
    wall_time: f64,
}

impl PointRow {
    fn failed(status: &'static str, message: String, wall_time: f64) -> PointRow {
        PointRow { cells: None, status, message, within_validity: None, model_level: None, wall_time }
    }

    /// The JSON row: the outputs (when computed), `status`, `message`, `within_validity` (when
    /// evaluated) and `wall_time`.
    fn to_json(&self) -> Value {
        let mut row = Map::new();
        for (name, cell) in self.cells.iter().flatten() {
            row.insert((*name).to_string(), cell.to_json());
        }
        row.insert("status".into(), json!(self.status));
        row.insert("message".into(), json!(self.message));
        if let Some(valid) = self.within_validity {
            row.insert("within_validity".into(), json!(valid));
        }
        if let Some(level) = &self.model_level {
            row.insert("model_level".into(), json!(level));
        }
        row.insert("wall_time".into(), json!(self.wall_time));
        Value::Object(row)
    }
}

fn analytic_inputs(model: &Model) -> Result<(Helix, Fluid, f64)> {
    let helix = Helix::new(model.tail.wavelength, model.tail.amplitude, model.tail.filament_radius)?;
    let fluid = Fluid::new(model.fluid.viscosity, model.fluid.density)?;
    Ok((helix, fluid, model.body.radius()))
}

/// The model of one point: `base` with the dotted-path `overrides` (a JSON object) applied.
fn model_of(base: &Value, overrides: &str) -> Result<Model> {
    let changes: Map<String, Value> = serde_json::from_str(overrides)
        .map_err(|e| CoreError::invalid("overrides", e, "a JSON object of dotted paths and values"))?;
    model_with(base, changes.into_iter().collect())
}

/// `base` with the dotted-path `changes` applied by the field registry
/// ([`crate::fields::set_values`]: each value checked against its field's type and range, new
/// kinds first, derived fields last), in the order of their paths.
fn model_with(base: &Value, mut changes: Vec<(String, Value)>) -> Result<Model> {
    changes.sort_by(|a, b| a.0.cmp(&b.0));
    let mut value = base.clone();
    crate::fields::set_values(&mut value, changes)?;
    Model::from_value(&value)
}

/// The values one dotted path takes, one per point of a batch.
#[derive(Debug, Clone, PartialEq)]
pub enum OverrideValues {
    /// Floats (a field of type float, or an integer field given a whole float is refused as the
    /// model file would refuse it).
    Float(Vec<f64>),
    /// Integers.
    Int(Vec<i64>),
    /// Booleans.
    Bool(Vec<bool>),
    /// Names (`drag.law`, `tail.joint`, ...).
    Text(Vec<String>),
    /// Any scalar per point (a column of mixed types, kept value by value).
    Json(Vec<Value>),
}

impl OverrideValues {
    fn len(&self) -> usize {
        match self {
            OverrideValues::Float(v) => v.len(),
            OverrideValues::Int(v) => v.len(),
            OverrideValues::Bool(v) => v.len(),
            OverrideValues::Text(v) => v.len(),
            OverrideValues::Json(v) => v.len(),
        }
    }

    fn value(&self, i: usize) -> Value {
        match self {
            OverrideValues::Float(v) => json!(v[i]),
            OverrideValues::Int(v) => json!(v[i]),
            OverrideValues::Bool(v) => json!(v[i]),
            OverrideValues::Text(v) => json!(v[i]),
            OverrideValues::Json(v) => v[i].clone(),
        }
    }
}

/// A dotted path of the model (`drive.omega`, `tail.stiffness.kind`, `dof`) and its value at
/// every point of a batch: the typed form of the per-point overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Dotted path.
    pub path: String,
    /// One value per point.
    pub values: OverrideValues,
}

/// A field the batch sets on the parsed model directly (no JSON per point): plain numbers
/// without a serde transformation, so that setting one gives the model that
/// [`Model::from_value`] makes of the JSON with the field set (the test
/// `typed_fields_equal_the_json_path` checks each).
#[derive(Debug, Clone, Copy)]
enum TypedField {
    Float(fn(&mut Model) -> &mut f64),
    Count(fn(&mut Model) -> &mut usize),
    Dof,
}

fn typed_field(path: &str) -> Option<TypedField> {
    use TypedField::{Count, Float};
    Some(match path {
        "drive.omega" => Float(|m| &mut m.drive.omega),
        "drive.ramp_time" => Float(|m| &mut m.drive.ramp_time),
        "fluid.viscosity" => Float(|m| &mut m.fluid.viscosity),
        "fluid.density" => Float(|m| &mut m.fluid.density),
        "tail.wavelength" => Float(|m| &mut m.tail.wavelength),
        "tail.amplitude" => Float(|m| &mut m.tail.amplitude),
        "tail.filament_radius" => Float(|m| &mut m.tail.filament_radius),
        "tail.taper" => Float(|m| &mut m.tail.taper),
        "tail.stiffness_scale" => Float(|m| &mut m.tail.stiffness_scale),
        "tail.n_links" => Count(|m| &mut m.tail.n_links),
        "crank.length" => Float(|m| &mut m.crank.length),
        "crank.tilt" => Float(|m| &mut m.crank.tilt),
        "drag.scale" => Float(|m| &mut m.drag.scale),
        "solver.atol" => Float(|m| &mut m.solver.atol),
        "solver.revolutions" => Float(|m| &mut m.solver.revolutions),
        "solver.steady_tolerance" => Float(|m| &mut m.solver.steady_tolerance),
        "solver.resistance_tolerance" => Float(|m| &mut m.solver.resistance_tolerance),
        "solver.max_steps" => Count(|m| &mut m.solver.max_steps),
        "solver.output_per_revolution" => Count(|m| &mut m.solver.output_per_revolution),
        "dof" => TypedField::Dof,
        _ => return None,
    })
}

/// Set `field` of `model` to `value` when the value is one the JSON path would take without a
/// word (the registry's check of `entry` passes, and it is a finite number for a float, an
/// integer >= 0 for a count, 0, 2 or 6 for `dof`); false otherwise (the JSON path then makes the
/// point, and its error, so both paths refuse a value in the same words).
fn set_typed(model: &mut Model, (field, entry): (TypedField, &crate::fields::Field), value: &Value) -> bool {
    if crate::fields::check(entry, value).is_err() {
        return false;
    }
    match (field, value) {
        (TypedField::Float(get), Value::Number(x)) => match x.as_f64() {
            Some(x) if x.is_finite() => {
                *get(model) = x;
                true
            }
            _ => false,
        },
        (TypedField::Count(get), Value::Number(x)) => match x.as_u64().and_then(|x| usize::try_from(x).ok()) {
            Some(x) => {
                *get(model) = x;
                true
            }
            None => false,
        },
        (TypedField::Dof, Value::Number(x)) => {
            match x.as_u64().and_then(|x| u8::try_from(x).ok()).and_then(|x| Dof::try_from(x).ok()) {
                Some(d) => {
                    model.dof = d;
                    true
                }
                None => false,
            }
        }
        _ => false,
    }
}

/// The model of point `i` of a batch: on the parsed `typed_base` through [`set_typed`] when every
/// override is a typed field and its value fits, else on the JSON of `base` ([`model_with`]).
fn point_model(
    base: &Value,
    typed_base: Option<&(Model, Vec<(TypedField, &'static crate::fields::Field)>)>,
    overrides: &[Override],
    i: usize,
) -> Result<Model> {
    let values: Vec<(String, Value)> = overrides.iter().map(|o| (o.path.clone(), o.values.value(i))).collect();
    if let Some((model, fields)) = typed_base {
        let mut model = model.clone();
        if fields.iter().zip(&values).all(|(field, (_, value))| set_typed(&mut model, *field, value)) {
            return Ok(model);
        }
    }
    model_with(base, values)
}

/// Every output a mode computed, by name; [`output_columns`] picks the row from it.
type Outputs = Vec<(&'static str, Cell)>;

/// A mode's outputs, status, message and validation warnings.
type Evaluated = (Outputs, &'static str, String, Vec<String>);

/// The swimming speed and body rotation rate of a body that is free to move; null for a held
/// body (`dof = 0`: there is no motion to report, only the constraint's zero).
fn body_motion(model: &Model, speed: f64, rotation: f64) -> (Cell, Cell) {
    if model.dof == Dof::Fixed {
        (Cell::Null, Cell::Null)
    } else {
        (Cell::float(speed), Cell::float(rotation))
    }
}

fn simulate_outputs(model: &Model) -> Result<Evaluated> {
    let s = simulate(model)?;
    let m = &s.summary;
    let (speed, rotation) = body_motion(model, m.swimming_speed, m.body_rotation_rate);
    let outputs = vec![
        ("propulsive_force", Cell::float(m.propulsive_force)),
        ("thrust_ratio", thrust_ratio(model, m.propulsive_force)),
        ("motor_torque", Cell::float(m.motor_torque)),
        ("motor_rate", Cell::float(m.motor_rate)),
        ("drive_power", Cell::float(m.drive_power)),
        ("motor_efficiency", Cell::maybe(m.motor_efficiency)),
        ("lateral_force", Cell::float(m.lateral_force)),
        ("swimming_speed", speed),
        ("body_rotation_rate", rotation),
        ("efficiency", Cell::maybe(m.efficiency)),
        ("helix_error", Cell::float(m.helix_error)),
        ("joint_angles", Cell::FloatList(m.joint_angles.clone())),
        ("revolutions_to_steady", Cell::maybe(m.revolutions_to_steady)),
    ];
    Ok((outputs, s.status.name(), s.message, s.warnings))
}

fn steady_outputs(model: &Model) -> Result<Evaluated> {
    let s = steady(model, None)?;
    let (speed, rotation) = body_motion(model, s.swimming_speed, s.body_rotation_rate);
    let (status, message) = if !s.converged {
        (
            "not_converged",
            format!(
                "no steady state found: {} stopped at joint rates {:.3e} rad/s; the tail may not settle (a \
                 periodic or drifting shape): run `simulate` to see it",
                crate::steady::fallback_description(),
                s.residual
            ),
        )
    } else if s.periodic {
        (
            "periodic",
            format!(
                "no stable fixed point: the tail settles on a cycle of period {:.4e} s in the frame turning with \
                 the motor; the outputs are its cycle averages",
                s.period.unwrap_or(f64::NAN)
            ),
        )
    } else if !s.stable {
        ("unstable", "the fixed point is linearly unstable".to_string())
    } else {
        ("ok", String::new())
    };
    let outputs = vec![
        ("propulsive_force", Cell::float(s.propulsive_force)),
        ("thrust_ratio", thrust_ratio(model, s.propulsive_force)),
        ("motor_torque", Cell::float(s.motor_torque)),
        ("motor_rate", Cell::float(s.motor_rate)),
        ("drive_power", Cell::float(s.drive_power)),
        ("motor_efficiency", Cell::maybe(s.motor_efficiency)),
        ("lateral_force", Cell::float(s.lateral_force)),
        ("swimming_speed", speed),
        ("body_rotation_rate", rotation),
        ("efficiency", Cell::maybe(s.efficiency)),
        ("helix_error", Cell::float(s.helix_error)),
        ("residual", Cell::float(s.residual)),
        ("joint_angles", Cell::FloatList(s.joint_angles)),
        ("converged", Cell::Bool(s.converged)),
        ("stable", Cell::Bool(s.stable)),
        ("iterations", Cell::int(s.iterations)),
        ("period", Cell::maybe(s.period)),
    ];
    Ok((outputs, status, message, s.warnings))
}

/// Rigid references kept per worker thread (their propulsive force [N] by the reference model's
/// JSON, `None` where the reference has no converged steady state), cleared when full.
const KEPT_RIGID_REFERENCES: usize = 4096;

/// The thrust ratio F/F_rigid of a design whose propulsive force is `force` [N]: F_rigid from the
/// steady state of [`Model::rigid_reference`], solved once per distinct reference in each worker
/// thread (designs that differ only in stiffness share it; at a prescribed rate without gravity or
/// inertia, designs that differ only in the rate too, by linearity). Null when the reference has no
/// converged steady state or no thrust (|F_rigid| below 1e-12 of the force scale μωΛ²).
fn thrust_ratio(model: &Model, force: f64) -> Cell {
    thread_local! {
        static RIGID: std::cell::RefCell<std::collections::HashMap<String, Option<f64>>> =
            Default::default();
        // the last reference of this thread, compared field by field before any JSON is made
        // (consecutive points of a sweep mostly share it)
        static LAST: std::cell::RefCell<Option<(Model, Option<f64>)>> = const { std::cell::RefCell::new(None) };
    }
    let mut rigid = model.rigid_reference();
    // Stokes flow is linear: a rigid tail turned at a prescribed rate without gravity or inertia
    // pushes in proportion to the rate, so one reference at 1 rad/s serves every rate
    let omega = model.drive.omega;
    let linear = model.drive.mode == crate::model::DriveMode::Rate
        && !model.inertia
        && model.gravity.map_or(true, |g| g == [0.0; 3])
        && omega != 0.0;
    if linear {
        rigid.drive.omega = 1.0;
    }
    let last = LAST.with(|last| last.borrow().as_ref().filter(|(m, _)| *m == rigid).map(|(_, value)| *value));
    let reference = match last {
        Some(value) => value,
        None => {
            let Ok(key) = serde_json::to_string(&rigid) else {
                return Cell::Null;
            };
            let known = RIGID.with(|cache| cache.borrow().get(&key).copied());
            let value = match known {
                Some(value) => value,
                None => {
                    let value = steady(&rigid, None).ok().filter(|s| s.converged).map(|s| s.propulsive_force);
                    RIGID.with(|cache| {
                        let mut cache = cache.borrow_mut();
                        if cache.len() >= KEPT_RIGID_REFERENCES {
                            cache.clear();
                        }
                        cache.insert(key, value);
                    });
                    value
                }
            };
            LAST.with(|last| *last.borrow_mut() = Some((rigid, value)));
            value
        }
    };
    let (_, length) = model.arc_positions();
    let scale = model.fluid.viscosity * model.rate_scale() * length * length;
    let reference = if linear { reference.map(|f| f * omega) } else { reference };
    match reference {
        Some(f_rigid) if f_rigid.abs() > 1e-12 * scale => Cell::float(force / f_rigid),
        _ => Cell::Null,
    }
}

/// The motor rate of an analytic (rigid-helix) model whose motor torque is `torque_per_rate` ω:
/// the prescribed ω of a rate drive, else where the drive's line T₀ − cω meets the load Kω,
/// ω = T₀/(K + c).
fn operating_rate(model: &Model, torque_per_rate: f64) -> f64 {
    match model.drive.law_at(f64::INFINITY) {
        crate::model::DriveLaw::Rate(w) => w,
        crate::model::DriveLaw::Torque { torque, damping } => torque / (torque_per_rate + damping),
    }
}

fn rft_outputs(model: &Model) -> Result<Evaluated> {
    let warnings = model.validate()?;
    let (helix, fluid, body_radius) = analytic_inputs(model)?;
    let rft = RftModel {
        helix,
        fluid,
        body_radius,
        waves: 1.0,
        coefficients: model.drag.coefficient_set(),
        handedness: model.tail.handedness,
        motion: Motion::Prokaryotic,
    };
    let omega = match model.dof {
        Dof::Fixed => operating_rate(model, rft.fixed(1.0)?.motor_torque),
        _ => operating_rate(model, rft.free(1.0)?.motor_torque),
    };
    let outputs = match model.dof {
        Dof::Fixed => {
            let r = rft.fixed(omega)?;
            vec![
                ("propulsive_force", Cell::float(r.propulsive_force)),
                ("motor_torque", Cell::float(r.motor_torque)),
                ("motor_rate", Cell::float(omega)),
            ]
        }
        Dof::Axial => {
            let r = rft.free(omega)?;
            vec![
                ("propulsive_force", Cell::float(r.propulsive_force)),
                ("motor_torque", Cell::float(r.motor_torque)),
                ("motor_rate", Cell::float(omega)),
                ("swimming_speed", Cell::float(r.swimming_speed)),
                ("body_rotation_rate", Cell::float(r.body_rotation_rate)),
                ("efficiency", Cell::float(r.efficiency)),
            ]
        }
        Dof::Free => return Err(CoreError::invalid("dof", 6, "0 or 2 for mode rft")),
    };
    Ok((outputs, "ok", String::new(), warnings))
}

fn lighthill_outputs(model: &Model) -> Result<Evaluated> {
    let warnings = model.validate()?;
    let (helix, fluid, body_radius) = analytic_inputs(model)?;
    if model.dof != Dof::Axial {
        return Err(CoreError::ModelValidity(
            "Lighthill's helical-Stokeslet model is a 2 DOF model (no fixed-body thrust)".into(),
        ));
    }
    let l = LighthillModel {
        helix,
        fluid,
        body_radius,
        waves: 1.0,
        handedness: model.tail.handedness,
        chi: THESIS_REFERENCE_CHI,
    };
    let omega = operating_rate(model, l.free(1.0)?.motor_torque);
    let r = l.free(omega)?;
    let outputs = vec![
        ("swimming_speed", Cell::float(r.swimming_speed)),
        ("body_rotation_rate", Cell::float(r.body_rotation_rate)),
        ("propulsive_force", Cell::float(r.propulsive_force)),
        ("motor_torque", Cell::float(r.motor_torque)),
        ("motor_rate", Cell::float(omega)),
        ("efficiency", Cell::float(r.efficiency)),
        ("chi", Cell::float(r.chi)),
        ("a1", Cell::float(r.a1)),
    ];
    Ok((outputs, "ok", String::new(), warnings))
}

/// Evaluate one point in `mode`, its model made by `model` (any error there is the point's).
fn evaluate_point(mode: &str, model: impl FnOnce() -> Result<Model>) -> PointRow {
    let clock = Instant::now();
    // the level of a point whose model was made, also when its evaluation then fails
    let mut made: Option<String> = None;
    let outcome = catch_unwind(AssertUnwindSafe(|| -> Result<PointRow> {
        let model = model()?;
        let level = model_level(mode, &model);
        made = Some(level.clone());
        // simulate and steady validate while assembling and return the warnings with the
        // result; the analytic modes validate here
        let (mut outputs, status, message, warnings) = match mode {
            "simulate" => simulate_outputs(&model)?,
            "steady" => steady_outputs(&model)?,
            "rft" => rft_outputs(&model)?,
            "lighthill" => lighthill_outputs(&model)?,
            other => {
                return Err(check_mode(other).err().unwrap_or_else(|| CoreError::invalid("mode", other, "a mode")))
            }
        };
        let cells = output_columns(mode, model.dof.into())?
            .into_iter()
            .map(|column| {
                let cell = outputs
                    .iter_mut()
                    .find(|(k, _)| *k == column.name)
                    .map_or(Cell::Null, |(_, v)| std::mem::replace(v, Cell::Null));
                (column.name, cell)
            })
            .collect();
        // every validation warning is about the model's validity: the row says so twice
        let message = match (message.is_empty(), warnings.is_empty()) {
            (_, true) => message,
            (true, false) => warnings.join("; "),
            (false, false) => format!("{message}; {}", warnings.join("; ")),
        };
        Ok(PointRow {
            cells: Some(cells),
            status,
            message,
            within_validity: Some(warnings.is_empty()),
            model_level: Some(level),
            wall_time: 0.0,
        })
    }));
    let wall_time = clock.elapsed().as_secs_f64();
    match outcome {
        Ok(Ok(row)) => PointRow { wall_time, ..row },
        Ok(Err(err)) => PointRow { model_level: made, ..PointRow::failed(status_of(&err), err.to_string(), wall_time) },
        Err(panic) => {
            let what = crate::error::panic_message(&*panic);
            PointRow {
                model_level: made,
                ..PointRow::failed("internal_error", format!("internal error (panic): {what}"), wall_time)
            }
        }
    }
}

/// The pool of `threads` worker threads, started on first use and kept for the process: a
/// sweep calls a batch per chunk, and starting threads each time would cost more than a chunk
/// of analytic points. Batches asking for the same count share one pool, served in the order
/// they came ([`run_points`]).
fn pool(threads: usize) -> Result<Arc<rayon::ThreadPool>> {
    static POOLS: std::sync::OnceLock<std::sync::Mutex<std::collections::HashMap<usize, Arc<rayon::ThreadPool>>>> =
        std::sync::OnceLock::new();
    check_threads(threads)?;
    let pools = POOLS.get_or_init(Default::default);
    let mut pools = pools.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some(pool) = pools.get(&threads) {
        return Ok(pool.clone());
    }
    let pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(move |i| format!("flagellum-{threads}-{i}"))
            .build()
            .map_err(|e| CoreError::Solver(format!("cannot start a thread pool: {e}")))?,
    );
    if pools.len() >= KEPT_POOLS {
        // a pool still running a batch lives on in that batch's handle
        pools.clear();
    }
    pools.insert(threads, pool.clone());
    Ok(pool)
}

/// Points a worker claims at once in `mode`: one for the modes whose points take tens of
/// microseconds or more (a steady solve, a transient), so that the threads of a batch finish
/// within one point of each other; a block of the analytic modes' microsecond points, so that
/// claiming costs nothing beside them.
fn claim_size(mode: &str) -> usize {
    match mode {
        "rft" | "lighthill" => 16,
        _ => 1,
    }
}

/// A value alone on its cache lines (128 bytes: a line and the neighbour the prefetcher pairs
/// with it), so that a thread writing it does not slow the others reading what lies next to it.
#[repr(align(128))]
struct Padded<T>(T);

/// One batch on a pool: what every point reads, the points claimed and finished, and the rows
/// of the jobs that have ended.
struct Batch<F> {
    points: usize,
    claim: usize,
    cancel: Arc<AtomicBool>,
    point: F,
    /// The first point not yet claimed.
    next: Padded<AtomicUsize>,
    /// Points finished (the batch's progress).
    finished: Padded<AtomicUsize>,
    /// The rows of the jobs that have ended, and the jobs still running.
    rows: Mutex<(Vec<Option<PointRow>>, usize)>,
    ended: Condvar,
}

impl<F: Fn(usize) -> PointRow> Batch<F> {
    fn row(&self, i: usize) -> PointRow {
        if self.cancel.load(Ordering::Relaxed) {
            return PointRow::failed("cancelled", "cancelled before it started".into(), 0.0);
        }
        // a point catches its own panics (evaluate_point); this keeps a worker alive whatever
        // `point` does
        catch_unwind(AssertUnwindSafe(|| (self.point)(i))).unwrap_or_else(|panic| {
            let what = crate::error::panic_message(&*panic);
            PointRow::failed("internal_error", format!("internal error (panic): {what}"), 0.0)
        })
    }

    /// One job: claim points until none is left (the cancel flag installed once for all of
    /// them), keeping the rows here, and hand them over when done.
    fn work(&self) {
        let mut mine = Vec::new();
        crate::cancel::with_flag(&self.cancel, || loop {
            let start = self.next.0.fetch_add(self.claim, Ordering::Relaxed);
            if start >= self.points {
                return;
            }
            let stop = (start + self.claim).min(self.points);
            for i in start..stop {
                mine.push((i, self.row(i)));
            }
            self.finished.0.fetch_add(stop - start, Ordering::Relaxed);
        });
        let mut rows = lock(&self.rows);
        for (i, row) in mine {
            rows.0[i] = Some(row);
        }
        rows.1 -= 1;
        if rows.1 == 0 {
            self.ended.notify_all();
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Run `point(i)` for every `i < n` on `pool` and return the rows in order, honouring `cancel`
/// (points not started come back `cancelled`) and counting finished points in `progress`.
///
/// The pool's threads claim the points one by one (a block at a time in the analytic modes,
/// [`claim_size`]) from a counter, so they finish within a point of each other. A batch is
/// `threads` jobs spawned on the pool, each claiming until no point is left, and the calling
/// thread waits outside the pool: batches given to one pool at once are served in the order
/// they came (the pool's queue is first in, first out), every thread on the first until its
/// points are all claimed, then on the next. No batch runs nested inside another one's wait, so
/// the first batch is done in about half the time with two threads, not at the end of both.
/// Which thread evaluates a point does not change its row: every point starts from its own
/// model.
fn run_points<F>(
    pool: &rayon::ThreadPool,
    n: usize,
    claim: usize,
    cancel: &Arc<AtomicBool>,
    progress: &AtomicUsize,
    point: F,
) -> Vec<PointRow>
where
    F: Fn(usize) -> PointRow + Send + Sync + 'static,
{
    if n == 0 {
        return Vec::new();
    }
    let claim = claim.max(1);
    let workers = pool.current_num_threads().min(n.div_ceil(claim)).max(1);
    let batch = Arc::new(Batch {
        points: n,
        claim,
        cancel: cancel.clone(),
        point,
        next: Padded(AtomicUsize::new(0)),
        finished: Padded(AtomicUsize::new(0)),
        rows: Mutex::new(((0..n).map(|_| None).collect(), workers)),
        ended: Condvar::new(),
    });
    {
        // a batch's jobs enter the queue together, not interleaved with another batch's
        static SPAWNING: Mutex<()> = Mutex::new(());
        let _queue = lock(&SPAWNING);
        for _ in 0..workers {
            let batch = batch.clone();
            pool.spawn(move || batch.work());
        }
    }
    let mut rows = lock(&batch.rows);
    while rows.1 > 0 {
        rows = batch
            .ended
            .wait_timeout(rows, std::time::Duration::from_millis(20))
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .0;
        progress.store(batch.finished.0.load(Ordering::Relaxed), Ordering::Relaxed);
    }
    let rows = std::mem::take(&mut rows.0);
    progress.store(n, Ordering::Relaxed);
    rows.into_iter()
        .map(|row| {
            row.unwrap_or_else(|| PointRow::failed("internal_error", "internal error: a point was lost".into(), 0.0))
        })
        .collect()
}

fn parse_base(base: &str) -> Result<Value> {
    serde_json::from_str(base).map_err(|e| CoreError::invalid("model", e, "a JSON object"))
}

/// Evaluate every point — the `base` model (JSON) with the dotted-path `overrides` of that point
/// (one JSON object per point) — in `mode` on a local pool of `threads` threads; order is
/// preserved. `cancel` stops the points (those not started get status `cancelled`; a running one
/// stops at its next check, [`crate::cancel`]); `progress` counts finished points. Each row is a
/// JSON object with the outputs of the mode at the point's DOF (when computed), `status`,
/// `message`, `within_validity` (when evaluated) and `wall_time`: the same evaluation as
/// [`run_point_columns`], row by row.
pub fn run_point_overrides(
    mode: &str,
    base: &str,
    overrides: &[String],
    threads: usize,
    cancel: &Arc<AtomicBool>,
    progress: &AtomicUsize,
) -> Result<Vec<String>> {
    let base = parse_base(base)?;
    check_mode(mode)?;
    let pool = pool(threads)?;
    let (mode, overrides) = (mode.to_string(), overrides.to_vec());
    let rows = run_points(&pool, overrides.len(), claim_size(&mode), cancel, progress, move |i| {
        evaluate_point(&mode, || model_of(&base, &overrides[i]))
    });
    Ok(rows.iter().map(|row| row.to_json().to_string()).collect())
}

/// One output column of a batch: a value or a null per point.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    /// Floats; null where undefined or not finite.
    Float(Vec<Option<f64>>),
    /// Booleans.
    Bool(Vec<Option<bool>>),
    /// Integers.
    Int(Vec<Option<i64>>),
    /// Lists of floats (joint coordinates [rad]; an element that is not finite is NaN).
    FloatList(Vec<Option<Vec<f64>>>),
}

impl ColumnData {
    fn with_capacity(kind: ColumnKind, n: usize) -> ColumnData {
        match kind {
            ColumnKind::Float => ColumnData::Float(Vec::with_capacity(n)),
            ColumnKind::Bool => ColumnData::Bool(Vec::with_capacity(n)),
            ColumnKind::Int => ColumnData::Int(Vec::with_capacity(n)),
            ColumnKind::FloatList => ColumnData::FloatList(Vec::with_capacity(n)),
        }
    }

    /// Append `cell` (a cell of another type, which the schema rules out, is a null).
    fn push(&mut self, cell: Cell) {
        match (self, cell) {
            (ColumnData::Float(v), Cell::Float(x)) => v.push(Some(x)),
            (ColumnData::Float(v), _) => v.push(None),
            (ColumnData::Bool(v), Cell::Bool(x)) => v.push(Some(x)),
            (ColumnData::Bool(v), _) => v.push(None),
            (ColumnData::Int(v), Cell::Int(x)) => v.push(Some(x)),
            (ColumnData::Int(v), _) => v.push(None),
            (ColumnData::FloatList(v), Cell::FloatList(x)) => {
                v.push(Some(x.into_iter().map(|a| if a.is_finite() { a } else { f64::NAN }).collect()))
            }
            (ColumnData::FloatList(v), _) => v.push(None),
        }
    }

    /// Points in the column.
    pub fn len(&self) -> usize {
        match self {
            ColumnData::Float(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
            ColumnData::Int(v) => v.len(),
            ColumnData::FloatList(v) => v.len(),
        }
    }

    /// No points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A batch as columns, in point order: the outputs of the schema asked for
/// ([`output_columns`]), then `status`, `message`, `within_validity` (null when the point was not
/// evaluated), `model_level` and `wall_time` [s].
#[derive(Debug, Clone, PartialEq)]
pub struct PointColumns {
    /// One column per output of the schema, in its order.
    pub outputs: Vec<(OutputColumn, ColumnData)>,
    /// Status of each point (`ok`, `invalid`, `not_converged`, ...).
    pub status: Vec<&'static str>,
    /// The reason in words and the validity warnings ("" when there is nothing to say).
    pub message: Vec<String>,
    /// False when the model gave validity warnings; null when the point was not evaluated.
    pub within_validity: Vec<Option<bool>>,
    /// [`model_level`] of each point; "" when the point's model was not made (refused).
    pub model_level: Vec<String>,
    /// Seconds spent on each point.
    pub wall_time: Vec<f64>,
}

impl PointColumns {
    fn from_rows(columns: Vec<OutputColumn>, rows: Vec<PointRow>) -> PointColumns {
        let n = rows.len();
        let mut outputs: Vec<(OutputColumn, ColumnData)> =
            columns.into_iter().map(|c| (c.clone(), ColumnData::with_capacity(c.kind, n))).collect();
        let mut out = PointColumns {
            outputs: Vec::new(),
            status: Vec::with_capacity(n),
            message: Vec::with_capacity(n),
            within_validity: Vec::with_capacity(n),
            model_level: Vec::with_capacity(n),
            wall_time: Vec::with_capacity(n),
        };
        for row in rows {
            let mut cells = row.cells.unwrap_or_default();
            for (column, data) in &mut outputs {
                let cell = cells
                    .iter_mut()
                    .find(|(k, _)| *k == column.name)
                    .map_or(Cell::Null, |(_, v)| std::mem::replace(v, Cell::Null));
                data.push(cell);
            }
            out.status.push(row.status);
            out.message.push(row.message);
            out.within_validity.push(row.within_validity);
            out.model_level.push(row.model_level.unwrap_or_default());
            out.wall_time.push(row.wall_time);
        }
        out.outputs = outputs;
        out
    }

    /// Points in the batch.
    pub fn len(&self) -> usize {
        self.status.len()
    }

    /// No points.
    pub fn is_empty(&self) -> bool {
        self.status.is_empty()
    }
}

/// Evaluate `points` design points in `mode` on a local pool of `threads` threads and return
/// them as columns, the outputs those of [`output_columns`]`(mode, dof)` (a point whose model has
/// another DOF fills the columns it shares). Point `i` is the `base` model (JSON) with every
/// `overrides[k].path` set to `overrides[k].values[i]` (on the JSON of the model by its dotted
/// path, a new `kind` replacing its table; plain number fields such as `drive.omega` and
/// `tail.n_links` directly on the parsed base model, the same model without JSON per point);
/// each `(i, message)` of `rejected` is a point refused before the batch: status `invalid` with
/// that message, not evaluated. `cancel` and `progress` as in
/// [`run_point_overrides`]; the rows are those of [`run_point_overrides`] with the same changes.
#[allow(clippy::too_many_arguments)]
pub fn run_point_columns(
    mode: &str,
    dof: u8,
    base: &str,
    points: usize,
    overrides: &[Override],
    rejected: &[(usize, String)],
    threads: usize,
    cancel: &Arc<AtomicBool>,
    progress: &AtomicUsize,
) -> Result<PointColumns> {
    let columns = output_columns(mode, dof)?;
    let base = parse_base(base)?;
    for o in overrides {
        if o.values.len() != points {
            return Err(CoreError::invalid(
                &format!("overrides[{}]", o.path),
                format!("{} values", o.values.len()),
                &format!("one value per point ({points})"),
            ));
        }
    }
    let mut refused: Vec<Option<String>> = vec![None; points];
    for (i, message) in rejected {
        let slot = refused
            .get_mut(*i)
            .ok_or_else(|| CoreError::invalid("rejected", i, &format!("a point index below {points}")))?;
        *slot = Some(message.clone());
    }
    // the parsed base and the typed setter of every override, when there is one for each
    let fields: Option<Vec<_>> =
        overrides.iter().map(|o| Some((typed_field(&o.path)?, crate::fields::field(&o.path).ok()?))).collect();
    let typed_base = match (fields, Model::from_value(&base)) {
        (Some(fields), Ok(model)) => Some((model, fields)),
        _ => None,
    };
    let pool = pool(threads)?;
    let (mode, overrides) = (mode.to_string(), overrides.to_vec());
    let rows = run_points(&pool, points, claim_size(&mode), cancel, progress, move |i| match &refused[i] {
        Some(message) => PointRow::failed("invalid", message.clone(), 0.0),
        None => evaluate_point(&mode, || point_model(&base, typed_base.as_ref(), &overrides, i)),
    });
    Ok(PointColumns::from_rows(columns, rows))
}

/// How many pools of different sizes are kept at once.
const KEPT_POOLS: usize = 4;

/// The most threads a batch may ask for.
pub const MAX_THREADS: usize = 1024;

fn check_threads(threads: usize) -> Result<()> {
    if threads == 0 || threads > MAX_THREADS {
        return Err(CoreError::invalid("threads", threads, &format!("an integer in 1..={MAX_THREADS}")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base(name: &str) -> Model {
        let mut m = crate::presets::preset(name).unwrap();
        m.solver.revolutions = 2.0;
        m
    }

    #[test]
    fn typed_fields_equal_the_json_path() {
        let base = serde_json::to_value(base("thesis-flex")).unwrap();
        let parsed = Model::from_value(&base).unwrap();
        let paths = [
            "drive.omega",
            "drive.ramp_time",
            "fluid.viscosity",
            "fluid.density",
            "tail.wavelength",
            "tail.amplitude",
            "tail.filament_radius",
            "tail.taper",
            "tail.stiffness_scale",
            "tail.n_links",
            "crank.length",
            "crank.tilt",
            "drag.scale",
            "solver.atol",
            "solver.revolutions",
            "solver.steady_tolerance",
            "solver.resistance_tolerance",
            "solver.max_steps",
            "solver.output_per_revolution",
            "dof",
        ];
        let values =
            [json!(2), json!(6), json!(0), json!(12), json!(2.5), json!(-1), json!(-0.25), json!("x"), json!(true)];
        let mut typed = 0;
        for path in paths {
            let field = (
                typed_field(path).unwrap_or_else(|| panic!("{path} has no typed setter")),
                crate::fields::field(path).unwrap_or_else(|_| panic!("{path} is not registered")),
            );
            for value in &values {
                let mut model = parsed.clone();
                let by_json = model_with(&base, vec![(path.to_string(), value.clone())]);
                if set_typed(&mut model, field, value) {
                    typed += 1;
                    assert_eq!(by_json.as_ref().ok(), Some(&model), "{path} = {value}");
                } else {
                    // what the typed setter leaves to the JSON path is a value the JSON path refuses
                    // or reads in its own way; either way the point is made there
                    assert!(
                        by_json.is_err() || !matches!(value, Value::Number(_)) || path == "dof",
                        "{path} = {value}"
                    );
                }
            }
        }
        assert!(typed > 60, "{typed} typed settings");
        assert!(typed_field("tail.joint").is_none() && typed_field("tail.stiffness.kind").is_none());
    }

    fn json_rows(mode: &str, base: &str, points: &[Value], threads: usize) -> Vec<Value> {
        let texts: Vec<String> = points.iter().map(Value::to_string).collect();
        let cancel = Arc::new(AtomicBool::new(false));
        run_point_overrides(mode, base, &texts, threads, &cancel, &AtomicUsize::new(0))
            .unwrap()
            .iter()
            .map(|r| serde_json::from_str(r).unwrap())
            .collect()
    }

    /// The columns as JSON rows of the columns' schema (null for a column a row has not).
    fn column_rows(c: &PointColumns) -> Vec<Value> {
        (0..c.len())
            .map(|i| {
                let mut row = Map::new();
                for (column, data) in &c.outputs {
                    let v = match data {
                        ColumnData::Float(v) => json!(v[i]),
                        ColumnData::Bool(v) => json!(v[i]),
                        ColumnData::Int(v) => json!(v[i]),
                        ColumnData::FloatList(v) => json!(v[i]),
                    };
                    row.insert(column.name.into(), v);
                }
                row.insert("status".into(), json!(c.status[i]));
                row.insert("message".into(), json!(c.message[i]));
                row.insert("within_validity".into(), json!(c.within_validity[i]));
                if !c.model_level[i].is_empty() {
                    row.insert("model_level".into(), json!(c.model_level[i]));
                }
                Value::Object(row)
            })
            .collect()
    }

    /// A JSON row seen through a schema: its outputs (null when absent), status, message, validity.
    fn through(schema: &[OutputColumn], row: &Value) -> Value {
        let mut out = Map::new();
        for column in schema {
            out.insert(column.name.into(), row.get(column.name).cloned().unwrap_or(Value::Null));
        }
        for key in ["status", "message", "within_validity"] {
            out.insert(key.into(), row.get(key).cloned().unwrap_or(Value::Null));
        }
        if let Some(level) = row.get("model_level") {
            out.insert("model_level".into(), level.clone());
        }
        Value::Object(out)
    }

    #[test]
    fn columns_hold_exactly_the_rows_of_the_json_path() {
        let cancel = Arc::new(AtomicBool::new(false));
        for (mode, dofs) in MODES {
            let model = base(if matches!(*mode, "rft" | "lighthill") { "thesis-rigid" } else { "thesis-flex" });
            let base_json = model.to_json();
            for &dof in *dofs {
                // ω typed, a negative viscosity (invalid in the core), a joint name (JSON path), a
                // point refused beforehand, an ω as an integer
                let omega = [3.0, 6.0, 4.0, 5.0, 7.0];
                let viscosity = [json!(1e-3), json!(1e-3), json!(-1e-3), json!(1e-3), json!(2e-3)];
                let points = omega.len();
                let overrides = vec![
                    Override { path: "drive.omega".into(), values: OverrideValues::Float(omega.to_vec()) },
                    Override { path: "fluid.viscosity".into(), values: OverrideValues::Json(viscosity.to_vec()) },
                    Override { path: "dof".into(), values: OverrideValues::Int(vec![i64::from(dof); points]) },
                ];
                let rejected = vec![(3, "invalid parameter `axes.x` = -1: expected more".to_string())];
                for threads in [1, 2] {
                    let c = run_point_columns(
                        mode,
                        dof,
                        &base_json,
                        points,
                        &overrides,
                        &rejected,
                        threads,
                        &cancel,
                        &AtomicUsize::new(0),
                    )
                    .unwrap();
                    let schema = output_columns(mode, dof).unwrap();
                    assert_eq!(c.outputs.iter().map(|(o, _)| o.clone()).collect::<Vec<_>>(), schema);
                    let changes: Vec<Value> = (0..points)
                        .map(|i| json!({"drive.omega": omega[i], "fluid.viscosity": viscosity[i], "dof": dof}))
                        .collect();
                    let rows = json_rows(mode, &base_json, &changes, threads);
                    let got = column_rows(&c);
                    for i in 0..points {
                        if i == 3 {
                            assert_eq!(c.status[i], "invalid");
                            assert_eq!(c.message[i], rejected[0].1);
                            assert_eq!(c.within_validity[i], None);
                            assert_eq!(c.model_level[i], "");
                            assert_eq!(c.wall_time[i], 0.0);
                            continue;
                        }
                        assert_eq!(got[i], through(&schema, &rows[i]), "{mode} dof {dof} point {i}");
                    }
                    assert_eq!(c.status[2], "invalid", "{mode} dof {dof}: {}", c.message[2]);
                    assert!(c.message[2].contains("fluid.viscosity"), "{}", c.message[2]);
                    assert!(c.outputs.iter().all(|(_, d)| d.len() == points));
                }
            }
        }
    }

    #[test]
    fn every_row_names_its_model_level() {
        use crate::model::{DragLaw, DragSection, Hydrodynamics, SectionSpec, StiffnessSpec};
        let flex = base("thesis-flex");
        assert_eq!(model_level("steady", &flex), "cox-centroid");
        let mut design = flex.clone();
        design.drag.law = DragLaw::Design;
        assert_eq!(model_level("steady", &design), "lighthill-integrated");
        assert_eq!(model_level("rft", &design), "rft-lighthill");
        assert_eq!(model_level("lighthill", &design), "lighthill-sbt");
        let mut bench = base("bench-flex-rec");
        assert_eq!(model_level("simulate", &bench), "cox-centroid+walls+gravity");
        bench.inertia = true;
        assert_eq!(model_level("simulate", &bench), "cox-centroid+walls+gravity+inertia");
        bench.inertia = false;
        bench.tail.stiffness = Some(StiffnessSpec::Section {
            youngs_modulus: 2.6e6,
            poisson: 0.5,
            section: SectionSpec::Rectangular { width: 2.5e-3, height: 1.25e-3 },
            first_joint_factor: 2.0,
            stiff_ratio: 1.0,
            switch_fraction: 1.0,
        });
        bench.drag.section = DragSection::Ribbon;
        bench.drag.law = DragLaw::Design;
        assert_eq!(model_level("simulate", &bench), "lighthill-integrated+ribbon+walls+gravity");
        let mut stokeslet = base("bench-rigid");
        stokeslet.hydrodynamics = Hydrodynamics::Stokeslet;
        stokeslet.couple_body = true;
        assert_eq!(model_level("simulate", &stokeslet), "stokeslet+walls+body+gravity");
        // in the rows: the design law and Cox side by side, as in the default grid; a point whose
        // model is refused has no level
        let cancel = Arc::new(AtomicBool::new(false));
        let overrides = vec![
            Override {
                path: "drag.law".into(),
                values: OverrideValues::Json(vec![json!("cox"), json!("design"), json!("cox")]),
            },
            Override {
                path: "fluid.viscosity".into(),
                values: OverrideValues::Json(vec![json!(1e-3), json!(1e-3), json!(-1e-3)]),
            },
        ];
        let c = run_point_columns("steady", 0, &flex.to_json(), 3, &overrides, &[], 1, &cancel, &AtomicUsize::new(0))
            .unwrap();
        assert_eq!(c.model_level, ["cox-centroid", "lighthill-integrated", ""]);
        assert_eq!(c.status[2], "invalid");
    }

    #[test]
    fn undefined_outputs_of_a_held_body_are_null() {
        let cancel = Arc::new(AtomicBool::new(false));
        for mode in ["steady", "simulate"] {
            for dof in [0u8, 2] {
                let c = run_point_columns(
                    mode,
                    dof,
                    &base("thesis-flex").to_json(),
                    1,
                    &[Override { path: "dof".into(), values: OverrideValues::Int(vec![i64::from(dof)]) }],
                    &[],
                    1,
                    &cancel,
                    &AtomicUsize::new(0),
                )
                .unwrap();
                let get = |name: &str| match &c.outputs.iter().find(|(o, _)| o.name == name).unwrap().1 {
                    ColumnData::Float(v) => v[0],
                    other => panic!("{name}: {other:?}"),
                };
                assert!(c.within_validity[0].is_some(), "{mode} {dof}: {}", c.message[0]);
                for name in ["swimming_speed", "body_rotation_rate", "efficiency"] {
                    assert_eq!(get(name).is_none(), dof == 0, "{mode} dof {dof}: {name} = {:?}", get(name));
                }
                assert!(get("propulsive_force").is_some_and(|f| f > 0.0));
            }
        }
    }

    #[test]
    fn bad_batches_are_refused_naming_the_argument() {
        let cancel = Arc::new(AtomicBool::new(false));
        let base = base("thesis-rigid").to_json();
        let run = |overrides: &[Override], rejected: &[(usize, String)], mode: &str, dof: u8| {
            run_point_columns(mode, dof, &base, 2, overrides, rejected, 1, &cancel, &AtomicUsize::new(0))
        };
        let name = |e: CoreError| match e {
            CoreError::InvalidParameter { name, .. } => name,
            other => panic!("{other:?}"),
        };
        let short = [Override { path: "drive.omega".into(), values: OverrideValues::Float(vec![1.0]) }];
        assert_eq!(name(run(&short, &[], "rft", 2).unwrap_err()), "overrides[drive.omega]");
        assert_eq!(name(run(&[], &[(2, "x".into())], "rft", 2).unwrap_err()), "rejected");
        assert_eq!(name(run(&[], &[], "fast", 2).unwrap_err()), "mode");
        assert_eq!(name(run(&[], &[], "lighthill", 0).unwrap_err()), "dof");
        let c = run(&[], &[], "rft", 2).unwrap();
        assert_eq!(c.status, ["ok", "ok"]);
    }
}
