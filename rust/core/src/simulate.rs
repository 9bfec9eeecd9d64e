//! One transient run: integrate the inertialess balance and sample it (SPEC §5).
//!
//! [`simulate`] returns `Err` only for invalid input (and a wall too close at the start); every
//! failure during the run is data: [`Simulation::status`] and [`Simulation::message`].

use crate::dynamics::{Assembly, Evaluation};
use crate::error::{CoreError, Result};
use crate::integrate::{integrate, Options, SolverStats, Status};
use crate::model::{Dof, JointKind, Model};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Means over the last full revolution and end-of-run quantities.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Summary {
    /// Mean propulsive force (fluid on tail along −body axis) [N].
    pub propulsive_force: f64,
    /// Mean motor torque [N·m].
    pub motor_torque: f64,
    /// Mean motor rate relative to the body [rad/s] (the prescribed ω of a rate drive; the
    /// operating rate of a torque or motor drive).
    #[serde(default)]
    pub motor_rate: f64,
    /// Mean power the drive draws [W] ([`crate::model::DriveSpec::power_drawn`]).
    #[serde(default)]
    pub drive_power: f64,
    /// Mechanical efficiency of motor and gearhead, mean Tθ̇ over the mean power drawn [-];
    /// None unless `drive.mode = motor`.
    #[serde(default)]
    pub motor_efficiency: Option<f64>,
    /// Mean lateral force magnitude [N].
    pub lateral_force: f64,
    /// Mean swimming speed [m/s]: 2 DOF along −z; 6 DOF along the screw axis of the last
    /// revolution's net rigid motion (signed so that it is ≥ 0); 0 for 0 DOF.
    pub swimming_speed: f64,
    /// Mean body rotation rate [rad/s]: 2 DOF about z (positive against the tail's design sense);
    /// 6 DOF about the screw axis; 0 for 0 DOF.
    pub body_rotation_rate: f64,
    /// Body drag F_R = A_b U (6πμRU for a sphere) [N]; 0 for 0 DOF.
    pub body_drag_force: f64,
    /// Body torque M_R = D_b Ω (8πμR³Ω for a sphere) [N·m]; 0 for 0 DOF.
    pub body_drag_torque: f64,
    /// η = F_R U/(M_R ω) [-]; None for 0 DOF (undefined).
    pub efficiency: Option<f64>,
    /// Direction of the net body displacement over the last revolution (6 DOF), unit vector.
    pub travel_direction: Option<[f64; 3]>,
    /// Joint coordinates at the end [rad].
    pub joint_angles: Vec<f64>,
    /// RMS relative deviation of the final bending angles from the design deflections [-].
    pub helix_error: f64,
    /// First whole revolution after which every joint angle changes by less than
    /// `steady_tolerance` between samples one revolution apart, to the end; None if never.
    pub revolutions_to_steady: Option<f64>,
    /// Seconds spent integrating (model set-up excluded).
    pub wall_time: f64,
    /// Filament Reynolds number 2ρ_f|ω|bαa/μ of the run [-] ([`Model::reynolds_number`]).
    #[serde(default)]
    pub reynolds_number: f64,
    /// Filament Stokes number ρ_s|ω|a²/μ of the run [-] ([`Model::stokes_number`]).
    #[serde(default)]
    pub stokes_number: f64,
}

/// The sampled result of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Simulation {
    /// Output times [s].
    pub time: Vec<f64>,
    /// Motor angle θ [rad].
    pub motor_angle: Vec<f64>,
    /// Joint coordinates per output time [rad] (locked: the fixed angles).
    pub joint_angles: Vec<Vec<f64>>,
    /// Chain points per output time (crank base, crank end, end of every link: N + 2) [m].
    pub link_points: Vec<Vec<[f64; 3]>>,
    /// Body centre [m].
    pub body_position: Vec<[f64; 3]>,
    /// Body orientation quaternion [w, x, y, z].
    pub body_orientation: Vec<[f64; 4]>,
    /// Propulsive force [N].
    pub propulsive_force: Vec<f64>,
    /// Lateral force magnitude [N].
    pub lateral_force: Vec<f64>,
    /// Motor torque [N·m].
    pub motor_torque: Vec<f64>,
    /// Motor rate θ̇ [rad/s].
    #[serde(default)]
    pub motor_rate: Vec<f64>,
    /// Body speed along −(body axis) [m/s].
    pub swimming_speed: Vec<f64>,
    /// Body rotation rate about the body axis [rad/s].
    pub body_rotation_rate: Vec<f64>,
    /// Body velocity U (world) [m/s].
    pub body_velocity: Vec<[f64; 3]>,
    /// Body angular velocity Ω (world) [rad/s].
    pub body_angular_velocity: Vec<[f64; 3]>,
    /// Summary.
    pub summary: Summary,
    /// Integrator counters.
    pub stats: SolverStats,
    /// Outcome.
    pub status: Status,
    /// Explanation (failure reason, steady-state note).
    pub message: String,
    /// Warnings of the validation (e.g. Cox with L/a < 10).
    pub warnings: Vec<String>,
}

/// Output times: `output_per_revolution` per revolution, plus the end time.
fn output_times(model: &Model) -> Vec<f64> {
    let period = model.period();
    let t_end = model.solver.revolutions * period;
    let per = model.solver.output_per_revolution;
    let dt = period / per as f64;
    let count = (model.solver.revolutions * per as f64 + 1e-9).floor() as usize;
    let mut times: Vec<f64> = (0..=count).map(|k| k as f64 * dt).collect();
    if t_end - times.last().copied().unwrap_or(0.0) > 1e-9 * period {
        times.push(t_end);
    } else if let Some(last) = times.last_mut() {
        *last = t_end;
    }
    times
}

/// Run `model`. An interruption ([`crate::cancel`]) is `Err(CoreError::Interrupted)`.
pub fn simulate(model: &Model) -> Result<Simulation> {
    let (assembly, warnings) = Assembly::new(model)?;
    let sim = run(&assembly, warnings);
    if sim.status == Status::Cancelled {
        return Err(CoreError::Interrupted);
    }
    Ok(sim)
}

fn run(assembly: &Assembly, warnings: Vec<String>) -> Simulation {
    let model = &assembly.model;
    let times = output_times(model);
    let y0 = assembly.initial_state();
    let period = model.period();
    let options = Options {
        rtol: model.solver.rtol.unwrap_or(assembly.method.default_rtol()),
        atol: model.solver.atol,
        max_steps: model.solver.max_steps,
        max_step: period / 8.0,
        initial_step: None,
        fixed_step: None,
        jacobian_reuse: model.solver.jacobian_reuse.unwrap_or(assembly.method.default_jacobian_reuse()),
        method: assembly.method.method(),
        dense_output: true,
    };
    let mut sim = Simulation { warnings, ..Simulation::default() };
    let mut record_failure: Option<String> = None;
    let locked = model.tail.joint == JointKind::Locked;
    let locked_angles = model.locked_angles();
    let layout = assembly.layout();
    let start = Instant::now();
    let outcome = integrate(assembly, 0.0, &y0, &times, &options, |t, y| {
        let e: Evaluation = match assembly.evaluate_output(t, y) {
            Ok(e) => e,
            Err(stop) => {
                record_failure.get_or_insert(stop.message);
                return;
            }
        };
        sim.time.push(t);
        sim.motor_angle.push(y[layout.motor()]);
        sim.joint_angles.push(if locked { locked_angles.clone() } else { y[layout.joints()].to_vec() });
        sim.link_points.push(assembly.link_points(y));
        let (p, o) = (&y[layout.position()], &y[layout.orientation()]);
        sim.body_position.push([p[0], p[1], p[2]]);
        sim.body_orientation.push([o[0], o[1], o[2], o[3]]);
        sim.propulsive_force.push(e.propulsive_force);
        sim.lateral_force.push(e.lateral_force);
        sim.motor_torque.push(e.motor_torque);
        sim.motor_rate.push(e.motor_rate);
        sim.swimming_speed.push(e.swimming_speed);
        sim.body_rotation_rate.push(e.body_rotation_rate);
        sim.body_velocity.push(e.body_velocity);
        sim.body_angular_velocity.push(e.body_angular_velocity);
    });
    let wall_time = start.elapsed().as_secs_f64();
    sim.stats = outcome.stats;
    sim.stats.resistance_evals = assembly.resistance_evals();
    sim.status = outcome.status;
    sim.message = outcome.message;
    if let Some(m) = record_failure {
        if sim.status == Status::Ok {
            sim.status = Status::NonFinite;
            sim.message = m;
        }
    }
    sim.summary = summarize(assembly, &sim, period);
    sim.summary.wall_time = wall_time;
    sim.summary.reynolds_number = model.reynolds_number();
    sim.summary.stokes_number = model.stokes_number();
    // a rigid tail in a set-up invariant under rotation about the motor axis moves steadily as
    // soon as the drive has ramped up: its summary needs no whole revolution
    let steady_at_once = locked
        && crate::steady::check_invariant(model).is_ok()
        && model.solver.revolutions * period >= model.drive.ramp_time;
    if sim.status == Status::Ok && model.solver.revolutions < 1.0 && !steady_at_once {
        sim.status = Status::NotSteady;
        sim.message = format!(
            "the run is shorter than one revolution (solver.revolutions = {}): the summary averages over the \
             whole run, not over a revolution of a settled motion",
            model.solver.revolutions
        );
    } else if sim.status == Status::Ok && sim.summary.revolutions_to_steady.is_none() && !locked {
        sim.status = Status::NotSteady;
        sim.message = format!(
            "no steady state within solver.steady_tolerance = {:e} rad over {} revolutions: the summary is the \
             mean over the last revolution of a motion still changing; run longer or use `steady`",
            model.solver.steady_tolerance, model.solver.revolutions
        );
    }
    if model.drive.torque_driven() && matches!(sim.status, Status::Ok | Status::NotSteady) {
        let scale = model.rate_scale();
        if sim.summary.motor_rate <= STALL_FRACTION * scale {
            let drive = match model.drive.law_at(f64::INFINITY) {
                crate::model::DriveLaw::Torque { torque, damping } if damping > 0.0 => format!(
                    "a motor line of stall torque {} N·m at the tail (no-load speed {} rad/s)",
                    crate::error::number(torque),
                    crate::error::number(torque / damping)
                ),
                crate::model::DriveLaw::Torque { torque, .. } => {
                    format!("a torque of {} N·m", crate::error::number(torque))
                }
                crate::model::DriveLaw::Rate(_) => String::new(),
            };
            sim.status = Status::Stalled;
            sim.message = format!(
                "the motor stalled: {drive} turned the tail at a mean {} rad/s over the last revolution (the drive's \
                 rate scale is {} rad/s), the load (the tail's weight or a wall) holds it; raise the torque or \
                 see docs/drive.md",
                crate::error::number(sim.summary.motor_rate),
                crate::error::number(scale)
            );
        }
    }
    sim
}

/// A torque-driven run whose mean motor rate over its last revolution is at most this fraction
/// of the drive's rate scale ([`Model::rate_scale`]) has stalled ([`Status::Stalled`]).
pub const STALL_FRACTION: f64 = 1e-3;

/// Trapezoidal mean of `values` over the samples with time ≥ `from`.
fn mean_since(time: &[f64], values: &[f64], from: f64) -> f64 {
    let start = time.iter().position(|t| *t >= from - 1e-12 * from.abs().max(1e-30)).unwrap_or(0);
    let (t, v) = (&time[start..], &values[start..]);
    if t.len() < 2 {
        return v.last().copied().unwrap_or(0.0);
    }
    let mut sum = 0.0;
    for k in 1..t.len() {
        sum += 0.5 * (v[k] + v[k - 1]) * (t[k] - t[k - 1]);
    }
    sum / (t[t.len() - 1] - t[0])
}

fn summarize(assembly: &Assembly, sim: &Simulation, period: f64) -> Summary {
    let model = &assembly.model;
    let mut s = Summary::default();
    let n = sim.time.len();
    if n == 0 {
        return s;
    }
    let t_end = sim.time[n - 1];
    let from = (t_end - period).max(0.0);
    s.propulsive_force = mean_since(&sim.time, &sim.propulsive_force, from);
    s.motor_torque = mean_since(&sim.time, &sim.motor_torque, from);
    s.lateral_force = mean_since(&sim.time, &sim.lateral_force, from);
    s.motor_rate = mean_since(&sim.time, &sim.motor_rate, from);
    let drive = &model.drive;
    let drawn: Vec<f64> =
        sim.motor_rate.iter().zip(&sim.motor_torque).map(|(w, t)| drive.power_drawn(*w, *t)).collect();
    s.drive_power = mean_since(&sim.time, &drawn, from);
    if drive.mode == crate::model::DriveMode::Motor && s.drive_power != 0.0 {
        let power: Vec<f64> = sim.motor_rate.iter().zip(&sim.motor_torque).map(|(w, t)| w * t).collect();
        s.motor_efficiency = Some(mean_since(&sim.time, &power, from) / s.drive_power);
    }
    s.joint_angles = sim.joint_angles[n - 1].clone();
    let bending = assembly.chain.bending_angles(if model.tail.joint == JointKind::Locked {
        &[]
    } else {
        &sim.joint_angles[n - 1]
    });
    s.helix_error = crate::outputs::helix_error(&bending, &model.design_angles());
    // Body motion.
    let start = sim.time.iter().position(|t| *t >= from - 1e-12).unwrap_or(0);
    let (a_b, d_b) = crate::outputs::body_axial_resistance(model);
    match model.dof {
        Dof::Fixed => {}
        Dof::Axial => {
            s.swimming_speed = mean_since(&sim.time, &sim.swimming_speed, from);
            s.body_rotation_rate = mean_since(&sim.time, &sim.body_rotation_rate, from);
        }
        Dof::Free => {
            let dt = sim.time[n - 1] - sim.time[start];
            if dt > 0.0 {
                let p0 = nalgebra::Vector3::from(sim.body_position[start]);
                let p1 = nalgebra::Vector3::from(sim.body_position[n - 1]);
                let q = |k: usize| {
                    let o = sim.body_orientation[k];
                    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o[0], o[1], o[2], o[3]))
                };
                let rel = q(n - 1) * q(start).inverse();
                let dx = p1 - p0;
                // Screw axis: the axis of the net rotation over the last revolution (the angle is
                // ambiguous modulo 2π, so the rate is the mean angular velocity along the axis),
                // oriented along the net displacement.
                let axis = match rel.axis_angle() {
                    Some((ax, _)) => ax.into_inner(),
                    None => {
                        if dx.norm() > 0.0 {
                            dx.normalize()
                        } else {
                            nalgebra::Vector3::z()
                        }
                    }
                };
                let axis = if dx.dot(&axis) < 0.0 { -axis } else { axis };
                s.swimming_speed = dx.dot(&axis) / dt;
                let spin: Vec<f64> = sim
                    .body_angular_velocity
                    .iter()
                    .zip(&sim.body_orientation)
                    .map(|(w, o)| {
                        // Counted positive against the motor's sense (as in 2 DOF).
                        let b = crate::geometry::quaternion_matrix(o);
                        let motor_axis = -assembly.chain.hand * b.column(2).into_owned();
                        let sense = if motor_axis.dot(&axis) < 0.0 { 1.0 } else { -1.0 };
                        sense * nalgebra::Vector3::from(*w).dot(&axis)
                    })
                    .collect();
                s.body_rotation_rate = mean_since(&sim.time, &spin, from);
                if dx.norm() > 0.0 {
                    let d = dx.normalize();
                    s.travel_direction = Some([d.x, d.y, d.z]);
                }
            }
        }
    }
    if model.dof != Dof::Fixed {
        s.body_drag_force = a_b * s.swimming_speed;
        s.body_drag_torque = d_b * s.body_rotation_rate;
        s.efficiency = crate::outputs::efficiency(model, s.swimming_speed, s.body_rotation_rate, s.motor_rate);
    }
    // Steady state.
    let per = model.solver.output_per_revolution;
    let tol = model.solver.steady_tolerance;
    if model.tail.joint == JointKind::Locked {
        s.revolutions_to_steady = Some(0.0);
    } else if n > per {
        let diff: Vec<f64> = (0..n - per)
            .map(|i| {
                sim.joint_angles[i]
                    .iter()
                    .zip(&sim.joint_angles[i + per])
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            })
            .collect();
        // Last sample index that is not steady.
        match diff.iter().rposition(|d| d.is_nan() || *d > tol) {
            None => s.revolutions_to_steady = Some(0.0),
            Some(last_bad) => {
                let rev = ((last_bad + 1) as f64 / per as f64).ceil();
                let first_index = (rev as usize) * per;
                if first_index < diff.len() {
                    s.revolutions_to_steady = Some(rev);
                }
            }
        }
    }
    s
}
