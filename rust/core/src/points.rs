//! Many design points of any mode in parallel, each reduced to one row of summary outputs (the
//! unit of work of a sweep).
//!
//! Rows are JSON objects with `status`, `message`, `wall_time` and the outputs of the mode. A
//! point that fails (invalid model, no convergence, a panic) is a row with its status, never an
//! error for the batch. The pool is local to the call and runs are serial and deterministic, so
//! the rows are identical for any thread count.

use crate::analytic::lighthill::{LighthillModel, THESIS_REFERENCE_CHI};
use crate::analytic::rft::{Motion, RftModel};
use crate::design::{Fluid, Helix};
use crate::error::{CoreError, Result};
use crate::model::{Dof, Model};
use crate::simulate::simulate;
use crate::steady::steady;
use rayon::prelude::*;
use serde_json::{json, Map, Value};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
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
/// keys (plus `status`, `message`, `within_validity` and `wall_time`). The one definition of the
/// row schema.
pub fn output_columns(mode: &str, dof: u8) -> Result<Vec<OutputColumn>> {
    let dofs = check_mode(mode)?;
    if !dofs.contains(&dof) {
        return Err(CoreError::invalid("dof", dof, &format!("one of {dofs:?} for mode {mode}")));
    }
    use ColumnKind::*;
    let names: Vec<(&'static str, ColumnKind)> = match mode {
        "rft" if dof == 0 => vec![("propulsive_force", Float), ("motor_torque", Float)],
        "rft" => vec![
            ("propulsive_force", Float),
            ("motor_torque", Float),
            ("swimming_speed", Float),
            ("body_rotation_rate", Float),
            ("efficiency", Float),
        ],
        "lighthill" => vec![
            ("swimming_speed", Float),
            ("body_rotation_rate", Float),
            ("propulsive_force", Float),
            ("motor_torque", Float),
            ("efficiency", Float),
            ("chi", Float),
            ("a1", Float),
        ],
        _ => {
            let mut v = vec![
                ("propulsive_force", Float),
                ("motor_torque", Float),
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
                v.extend([("converged", Bool), ("stable", Bool), ("iterations", Int), ("residual", Float)]);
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

fn row_error(err: CoreError, wall_time: f64) -> Value {
    json!({"status": status_of(&err), "message": err.to_string(), "wall_time": wall_time})
}

fn analytic_inputs(model: &Model) -> Result<(Helix, Fluid, f64)> {
    let helix = Helix::new(model.tail.wavelength, model.tail.amplitude, model.tail.filament_radius)?;
    let fluid = Fluid::new(model.fluid.viscosity, model.fluid.density)?;
    Ok((helix, fluid, model.body.radius()))
}

/// Set `path` (dotted) in a JSON object to `value`, creating tables on the way.
fn set_path(root: &mut Value, path: &str, value: Value) -> Result<()> {
    let mut node = root;
    let parts: Vec<&str> = path.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let Value::Object(map) = node else {
            return Err(CoreError::invalid(
                path,
                "override",
                &format!("a path through tables (`{}` is not one)", parts[..i].join(".")),
            ));
        };
        if i + 1 == parts.len() {
            // a new variant of a tagged table (`body.kind`, `tail.stiffness.kind`, ...) replaces
            // the table: the old variant's fields do not belong to the new one
            if *part == "kind" && map.get("kind").is_some_and(|old| *old != value) {
                map.clear();
            }
            map.insert((*part).to_string(), value);
            return Ok(());
        }
        node = map.entry((*part).to_string()).or_insert_with(|| Value::Object(Map::new()));
        // a value that is not a table (null, or a name such as `tail.start = "straight"`) becomes
        // one when a field below it is set (`tail.start.angles`)
        if !node.is_object() {
            *node = Value::Object(Map::new());
        }
    }
    Ok(())
}

/// The model of one point: `base` with the dotted-path `overrides` (a JSON object) applied.
fn model_of(base: &Value, overrides: &str) -> Result<Model> {
    let changes: Map<String, Value> = serde_json::from_str(overrides)
        .map_err(|e| CoreError::invalid("overrides", e, "a JSON object of dotted paths and values"))?;
    let mut value = base.clone();
    // variants first, so that the fields given for a new variant land in its fresh table
    let (mut kinds, fields): (Vec<_>, Vec<_>) = changes.into_iter().partition(|(p, _)| p.ends_with(".kind"));
    // the shallowest first: a new `tail.stiffness` variant must not wipe a new section kind
    kinds.sort_by_key(|(p, _)| p.matches('.').count());
    for (path, v) in kinds.into_iter().chain(fields) {
        set_path(&mut value, &path, v)?;
    }
    Model::from_value(&value)
}

/// Every output a mode computed, by name; [`output_columns`] picks the row from it.
type Outputs = Vec<(&'static str, Value)>;

/// A mode's outputs, status, message and validation warnings.
type Evaluated = (Outputs, &'static str, String, Vec<String>);

fn simulate_outputs(model: &Model) -> Result<Evaluated> {
    let s = simulate(model)?;
    let m = &s.summary;
    let outputs = vec![
        ("propulsive_force", json!(m.propulsive_force)),
        ("motor_torque", json!(m.motor_torque)),
        ("lateral_force", json!(m.lateral_force)),
        ("swimming_speed", json!(m.swimming_speed)),
        ("body_rotation_rate", json!(m.body_rotation_rate)),
        ("efficiency", json!(m.efficiency)),
        ("helix_error", json!(m.helix_error)),
        ("joint_angles", json!(m.joint_angles)),
        ("revolutions_to_steady", json!(m.revolutions_to_steady)),
    ];
    Ok((outputs, s.status.name(), s.message, s.warnings))
}

fn steady_outputs(model: &Model) -> Result<Evaluated> {
    let s = steady(model, None)?;
    let outputs = vec![
        ("propulsive_force", json!(s.propulsive_force)),
        ("motor_torque", json!(s.motor_torque)),
        ("lateral_force", json!(s.lateral_force)),
        ("swimming_speed", json!(s.swimming_speed)),
        ("body_rotation_rate", json!(s.body_rotation_rate)),
        ("efficiency", json!(s.efficiency)),
        ("helix_error", json!(s.helix_error)),
        ("residual", json!(s.residual)),
        ("joint_angles", json!(s.joint_angles)),
        ("converged", json!(s.converged)),
        ("stable", json!(s.stable)),
        ("iterations", json!(s.iterations)),
    ];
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
    } else if !s.stable {
        ("unstable", "the fixed point is linearly unstable".to_string())
    } else {
        ("ok", String::new())
    };
    Ok((outputs, status, message, s.warnings))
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
    let omega = model.drive.omega;
    let outputs = match model.dof {
        Dof::Fixed => {
            let r = rft.fixed(omega)?;
            vec![("propulsive_force", json!(r.propulsive_force)), ("motor_torque", json!(r.motor_torque))]
        }
        Dof::Axial => {
            let r = rft.free(omega)?;
            vec![
                ("propulsive_force", json!(r.propulsive_force)),
                ("motor_torque", json!(r.motor_torque)),
                ("swimming_speed", json!(r.swimming_speed)),
                ("body_rotation_rate", json!(r.body_rotation_rate)),
                ("efficiency", json!(r.efficiency)),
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
    let r = l.free(model.drive.omega)?;
    let outputs = vec![
        ("swimming_speed", json!(r.swimming_speed)),
        ("body_rotation_rate", json!(r.body_rotation_rate)),
        ("propulsive_force", json!(r.propulsive_force)),
        ("motor_torque", json!(r.motor_torque)),
        ("efficiency", json!(r.efficiency)),
        ("chi", json!(r.chi)),
        ("a1", json!(r.a1)),
    ];
    Ok((outputs, "ok", String::new(), warnings))
}

fn evaluate_point(mode: &str, base: &Value, overrides: &str) -> Value {
    let clock = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(|| -> Result<Value> {
        let model = model_of(base, overrides)?;
        // simulate and steady validate while assembling and return the warnings with the
        // result; the analytic modes validate here
        let (outputs, status, message, warnings) = match mode {
            "simulate" => simulate_outputs(&model)?,
            "steady" => steady_outputs(&model)?,
            "rft" => rft_outputs(&model)?,
            "lighthill" => lighthill_outputs(&model)?,
            other => {
                return Err(check_mode(other).err().unwrap_or_else(|| CoreError::invalid("mode", other, "a mode")))
            }
        };
        let mut row = Map::new();
        for column in output_columns(mode, model.dof.into())? {
            let value = outputs.iter().find(|(k, _)| *k == column.name).map_or(Value::Null, |(_, v)| v.clone());
            row.insert(column.name.to_string(), value);
        }
        // every validation warning is about the model's validity: the row says so twice
        let message = match (message.is_empty(), warnings.is_empty()) {
            (_, true) => message,
            (true, false) => warnings.join("; "),
            (false, false) => format!("{message}; {}", warnings.join("; ")),
        };
        row.insert("status".into(), json!(status));
        row.insert("message".into(), json!(message));
        row.insert("within_validity".into(), json!(warnings.is_empty()));
        Ok(Value::Object(row))
    }));
    let wall_time = clock.elapsed().as_secs_f64();
    let mut row = match outcome {
        Ok(Ok(row)) => row,
        Ok(Err(err)) => row_error(err, wall_time),
        Err(panic) => {
            let what = crate::error::panic_message(&*panic);
            json!({"status": "internal_error", "message": format!("internal error (panic): {what}")})
        }
    };
    if let Value::Object(map) = &mut row {
        map.insert("wall_time".into(), json!(wall_time));
    }
    row
}

/// Evaluate every point — the `base` model (JSON) with the dotted-path `overrides` of that point
/// (one JSON object per point) — in `mode` on a local pool of `threads` threads; order is
/// preserved. `cancel` stops the points (those not started get status `cancelled`; a running one
/// stops at its next check, [`crate::cancel`]); `progress` counts finished points.
pub fn run_point_overrides(
    mode: &str,
    base: &str,
    overrides: &[String],
    threads: usize,
    cancel: &Arc<AtomicBool>,
    progress: &AtomicUsize,
) -> Result<Vec<String>> {
    let base: Value = serde_json::from_str(base).map_err(|e| CoreError::invalid("model", e, "a JSON object"))?;
    check_mode(mode)?;
    check_threads(threads)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CoreError::Solver(format!("cannot start a thread pool: {e}")))?;
    let rows = pool.install(|| {
        overrides
            .par_iter()
            .map(|point| {
                let row = if cancel.load(Ordering::Relaxed) {
                    json!({"status": "cancelled", "message": "cancelled before it started", "wall_time": 0.0})
                } else {
                    crate::cancel::with_flag(cancel, || evaluate_point(mode, &base, point))
                };
                progress.fetch_add(1, Ordering::Relaxed);
                row.to_string()
            })
            .collect()
    });
    Ok(rows)
}

/// The most threads a batch may ask for.
pub const MAX_THREADS: usize = 1024;

fn check_threads(threads: usize) -> Result<()> {
    if threads == 0 || threads > MAX_THREADS {
        return Err(CoreError::invalid("threads", threads, &format!("an integer in 1..={MAX_THREADS}")));
    }
    Ok(())
}
