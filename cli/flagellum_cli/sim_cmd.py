"""``flagellum presets`` and ``flagellum simulate``."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

import flagellum
from flagellum._tables import unit_of
from flagellum.steady import CONTINUATION_PARAMETERS
from flagellum_cli.common import (
    SHORTCUTS,
    at_least,
    emit,
    finite,
    handle_errors,
    json_option,
    output_file,
    units_for,
    write_table,
)

F = TypeVar("F", bound=Callable[..., Any])

PRESET_HELP = {
    "thesis-rigid": "rigid 8-link tail locked on the design helix, Cox centroid drag, water (thesis §4.2.3)",
    "thesis-flex": "flexible 8-link tail, odd-power joints of Table 4.1, starts straight (thesis §4.2.3)",
    "bench-rigid": "20x rigid tail in Shell Tellus 100 with the bench walls (thesis ch. 5)",
    "bench-flex-rec": "20x rectangular silicone filament, linear joints k = EI/L, gravity, walls",
    "bench-flex-cyl": "20x cylindrical silicone filament, universal joints, gravity, walls",
}

SUMMARY_UNITS = units_for(
    "propulsive_force",
    "motor_torque",
    "motor_rate",
    "drive_power",
    "motor_efficiency",
    "lateral_force",
    "swimming_speed",
    "body_rotation_rate",
    "efficiency",
    "helix_error",
    "revolutions_to_steady",
    "wall_time",
    "residual",
)


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def model_options(func: F) -> F:
    """Flags that override common model fields."""
    options = [
        click.argument("model", metavar="PRESET|FILE.toml"),
        click.option(
            "--dof",
            type=click.Choice(["0", "2", "6"]),
            default=None,
            help="Body freedom: 0 held, 2 along/about the axis, 6 free.",
        ),
        click.option("--omega", type=float, default=None, help="Motor rate ω [rad/s]."),
        click.option(
            "--n-links", type=int, default=None, callback=at_least(1), help="Number of links N."
        ),
        click.option(
            "--drag",
            type=click.Choice(["design", "cox", "lighthill", "gray-hancock", "gamma", "brokaw"]),
            default=None,
            help="Local drag law; design is the level recommended for design questions "
            "(Lighthill, integrated along each link: docs/limits.md).",
        ),
        click.option(
            "--application",
            type=click.Choice(["centroid", "integrated"]),
            default=None,
            help="centroid: force at the link centre (ADAMS); integrated: exact along the link.",
        ),
        click.option(
            "--taper", type=float, default=None, help="r_tip/r_base − 1 (negative: thinning)."
        ),
        click.option(
            "--hydrodynamics",
            type=click.Choice(["local", "stokeslet"]),
            default=None,
            help="local: drag per link (--drag law, walls); stokeslet: nonlocal regularized Stokeslets "
            "for crank and links, with wall images; the body as an exact sphere, or coupled to the "
            "tail with --set couple_body=true.",
        ),
        click.option(
            "--set",
            "settings",
            multiple=True,
            metavar="PATH=VALUE",
            help="Override any model field by dotted path, e.g. --set tail.stiffness_scale=2 (repeatable).",
        ),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def build_model(
    model: str,
    dof: str | None,
    omega: float | None,
    n_links: int | None,
    drag: str | None,
    application: str | None,
    taper: float | None,
    settings: tuple[str, ...],
    extra: dict[str, Any] | None = None,
    *,
    hydrodynamics: str | None = None,
) -> flagellum.Model:
    changes: dict[str, Any] = {}
    for item in settings:
        if "=" not in item:
            raise click.BadParameter(f"{item!r} is not PATH=VALUE", param_hint="--set")
        path, value = item.split("=", 1)
        changes[path.strip()] = _parse_value(value)
    shortcuts = {
        "dof": int(dof) if dof is not None else None,
        "omega": omega,
        "n_links": n_links,
        "drag": drag,
        "application": application,
        "taper": taper,
        "hydrodynamics": hydrodynamics,
    }
    for path, value in {
        **{SHORTCUTS[name]: v for name, v in shortcuts.items()},
        **(extra or {}),
    }.items():
        if value is not None:
            changes[path] = value
    return flagellum.simulation.resolve_model(model, changes)


@click.command("presets")
@json_option
@handle_errors
def presets(as_json: bool) -> None:
    """List the built-in models (use them as PRESET in simulate, steady, sweep)."""
    names = flagellum.preset_names()
    if as_json:
        click.echo(json.dumps({"presets": {n: PRESET_HELP.get(n, "") for n in names}}))
        return
    width = max(len(n) for n in names)
    for n in names:
        click.echo(f"  {n:<{width}}  {PRESET_HELP.get(n, '')}")


@click.command("simulate")
@model_options
@click.option(
    "--revolutions", type=float, default=None, help="Length of the run in motor revolutions."
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the time series to this Parquet file (units in the schema metadata).",
)
@json_option
@handle_errors
def simulate(
    model: str,
    dof: str | None,
    omega: float | None,
    n_links: int | None,
    drag: str | None,
    application: str | None,
    taper: float | None,
    hydrodynamics: str | None,
    settings: tuple[str, ...],
    revolutions: float | None,
    output: Path | None,
    as_json: bool,
) -> None:
    """Integrate a lumped-link tail from its start position (transient).

    Prints the steady summary over the last full revolution: propulsive_force [N], motor_torque
    [N·m], motor_rate [rad/s], drive_power [W], motor_efficiency, lateral_force [N],
    swimming_speed [m/s], body_rotation_rate [rad/s], efficiency, joint_angles [rad],
    helix_error, revolutions_to_steady, wall_time [s], solver statistics and status. A torque or
    motor drive (drive.mode, docs/drive.md) turns the tail at the rate its torque balance gives.
    Exit 1 when the run failed (status other than ok / not_steady / stalled).

    \b
    Examples:
      flagellum simulate thesis-flex --omega 6.283 --dof 0
      flagellum simulate thesis-rigid --omega 3.1416 --json
      flagellum simulate thesis-flex --dof 2 --revolutions 12 -o run.parquet
      flagellum simulate thesis-rigid --hydrodynamics stokeslet --json
      flagellum simulate bench-flex-rec --set solver.method=rodas4 --set solver.rtol=1e-6

    The integration formula is solver.method: auto (default: rodas5 for a flexible tail in free
    space without gravity, and with inertia also with walls or gravity; ros34pw2 otherwise), ros34pw2,
    rodas4 or rodas5; each has its own default solver.rtol (1e-6, 1e-5, 1e-5)
    (docs/simulator.md). solver.method=rodas4 gives the results of the default before rodas5.
    """
    m = build_model(
        model,
        dof,
        omega,
        n_links,
        drag,
        application,
        taper,
        settings,
        {SHORTCUTS["revolutions"]: revolutions},
        hydrodynamics=hydrodynamics,
    )
    dest = output_file(output)  # checked before the run, written after it
    try:
        sim = flagellum.simulate(m)
        if dest is not None:
            write_table(dest, sim.to_arrow())
    finally:
        if dest is not None:
            dest.discard()
    data: dict[str, Any] = {
        **sim.summary.to_dict(),
        "status": sim.status,
        "message": sim.message,
        "stats": sim.stats,
    }
    if output is not None:
        data["output"] = str(output)
    if not as_json:
        shown = dict(data)
        shown["joint_angles_deg"] = " ".join(
            f"{math.degrees(a):.2f}" for a in sim.summary.joint_angles
        )
        shown.pop("joint_angles")
        shown.pop("stats")
        emit(shown, False, SUMMARY_UNITS, title=f"simulate {model}: {m!r}")
    else:
        emit(data, True)
    if not sim.finished:
        sys.exit(1)


def _parse_guess(text: str | None) -> list[float] | None:
    if text is None:
        return None
    values = []
    for i, item in enumerate(text.split(",")):
        try:
            v = float(item)
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            raise click.BadParameter(
                f"{text!r}: entry {i + 1} ({item.strip()!r}) is not a finite number; give the joint coordinates "
                "in rad separated by commas, e.g. 0.2,0.4,0.4",
                param_hint="--guess",
            )
        values.append(v)
    return values


def _per(unit: str, path: str) -> str:
    """The unit of d(quantity in `unit`)/d(field `path`): N/(rad/s), N (per a dimensionless
    field)."""
    from flagellum import _core

    field_unit = str(_core.field(path).get("unit", "")) or "1"
    unit = unit or "1"
    if field_unit == "1":
        return unit
    if any(c in field_unit for c in "/*"):
        field_unit = f"({field_unit})"
    return f"{unit}/{field_unit}"


@click.command("steady")
@model_options
@click.option(
    "--guess",
    default=None,
    metavar="A1,A2,...",
    help="Starting joint coordinates [rad], comma-separated (default: the design helix, then the start position).",
)
@click.option(
    "--sensitivity",
    "sensitivity",
    multiple=True,
    metavar="PATH",
    help="A float field by dotted path (repeatable): add the derivatives of the outputs and joint "
    "coordinates with respect to it at the fixed point (implicit function theorem), in SI per unit "
    "of the field; --json puts them under `sensitivities`.",
)
@json_option
@handle_errors
def steady(
    model: str,
    dof: str | None,
    omega: float | None,
    n_links: int | None,
    drag: str | None,
    application: str | None,
    taper: float | None,
    hydrodynamics: str | None,
    settings: tuple[str, ...],
    guess: str | None,
    sensitivity: tuple[str, ...],
    as_json: bool,
) -> None:
    """Solve for the steady state directly: a fixed point in the frame turning with the tail.

    Needs a set-up invariant under rotation about the motor axis (no plane walls, no gravity;
    a coaxial cylinder is fine at 0 and 2 DOF); otherwise use `simulate`. Prints the summary keys
    of `simulate` plus converged, stable, iterations, residual [rad/s] and eigenvalues [1/s] of
    the linearised joint dynamics. Exit 1 if Newton did not converge.

    With --sensitivity PATH the derivatives of thrust, torque, speed, efficiency, helix error and
    joint coordinates with respect to that field are added (the state must be a converged fixed
    point; exit 1 otherwise).

    \b
    Examples:
      flagellum steady thesis-flex --omega 6.283 --json
      flagellum steady thesis-flex --dof 2 --set tail.stiffness_scale=0.5
      flagellum steady thesis-flex --sensitivity drive.omega --sensitivity tail.taper
    """
    g = _parse_guess(guess)
    m = build_model(
        model, dof, omega, n_links, drag, application, taper, settings, hydrodynamics=hydrodynamics
    )
    s = flagellum.steady(m, guess=g, sensitivities=list(sensitivity) if sensitivity else None)
    data: dict[str, Any] = s.to_dict()
    if data.get("sensitivities") is None:
        data.pop("sensitivities", None)
    if not as_json:
        shown = dict(data)
        for path, derivatives in (shown.pop("sensitivities", None) or {}).items():
            for name, value in derivatives.items():
                key = f"d {name} / d {path} [{_per(unit_of(name) or 'rad', path)}]"
                if name == "joint_angles":
                    shown[key] = " ".join(f"{v:.4g}" for v in value)
                else:
                    shown[key] = "null" if value is None else f"{value:.6g}"
        shown["joint_angles_deg"] = " ".join(f"{math.degrees(a):.2f}" for a in s.joint_angles)
        shown["eigenvalues"] = " ".join(f"{re:.3g}{im:+.3g}j" for re, im in s.eigenvalues[:4]) + (
            " ..." if len(s.eigenvalues) > 4 else ""
        )
        shown.pop("joint_angles")
        shown.pop("warnings")
        emit(shown, False, SUMMARY_UNITS, title=f"steady {model}: {m!r}")
    else:
        data["eigenvalues"] = [list(e) for e in s.eigenvalues]
        emit(data, True)
    if not s.converged:
        sys.exit(1)


@click.command("continue")
@model_options
@click.option(
    "--param",
    default="drive.omega",
    show_default=True,
    help=f"Parameter to continue in ({', '.join(CONTINUATION_PARAMETERS)}).",
)
@click.option(
    "--from",
    "start",
    type=float,
    required=True,
    callback=finite,
    help="Start value of the parameter.",
)
@click.option(
    "--to", "stop", type=float, required=True, callback=finite, help="End value of the parameter."
)
@click.option(
    "--max-points",
    type=int,
    default=2000,
    show_default=True,
    callback=at_least(1),
    help="Most points on the branch.",
)
@click.option(
    "--max-step",
    type=float,
    default=0.02,
    show_default=True,
    callback=at_least(0, open_=True),
    help="Largest arclength step, parameter in units of |to − from|.",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the branch to this Parquet file.",
)
@json_option
@handle_errors
def continue_(
    model: str,
    dof: str | None,
    omega: float | None,
    n_links: int | None,
    drag: str | None,
    application: str | None,
    taper: float | None,
    hydrodynamics: str | None,
    settings: tuple[str, ...],
    param: str,
    start: float,
    stop: float,
    max_points: int,
    max_step: float,
    output: Path | None,
    as_json: bool,
) -> None:
    """Follow the steady state in a parameter (pseudo-arclength continuation), marking folds.

    The branch is written as rows (parameter, summary keys, joint angles, stable, fold); --json
    prints the number of points, the folds found, how the branch ended, and the jumps at the
    folds (the rate and the propulsive force before and after, where a stable part of the branch
    is there to land on).

    With a torque or motor drive (drive.mode, docs/drive.md) continue in drive.torque or
    drive.supply_scale: the branch's motor_rate column is the operating rate, and an S-shaped
    branch has two folds with an unstable middle between them (the hysteresis loop).

    \b
    Examples:
      flagellum continue thesis-flex --param drive.omega --from 1 --to 21.99 -o branch.parquet --json
      flagellum continue rod.toml --param drive.torque --from 5e-6 --to 4e-5 -o branch.parquet
      flagellum plot branch.parquet --kind bifurcation --value motor_rate -o figs
    """
    if start == stop:
        raise click.BadParameter(
            f"{stop} is the --from value: give a different end", param_hint="--to"
        )
    m = build_model(
        model, dof, omega, n_links, drag, application, taper, settings, hydrodynamics=hydrodynamics
    )
    dest = output_file(output)  # checked before the branch is followed, written after
    try:
        b = flagellum.continuation(
            m, param=param, start=start, stop=stop, max_points=max_points, max_step=max_step
        )
        if dest is not None:
            write_table(dest, b.to_arrow())
    finally:
        if dest is not None:
            dest.discard()
    data = {
        "points": len(b),
        "folds": b.folds,
        "end": b.end,
        "parameter": b.parameter,
        "stable_points": int(sum(s.stable for s in b.states)),
        "jumps": b.jumps(),
        "wall_time": b.wall_time,
        "output": str(output) if output else None,
    }
    emit(data, as_json, {"wall_time": "s"}, title=f"continuation in {param}")
