"""``flagellum resistance``: the propulsion matrix A, B, D of a rigid helix."""

from __future__ import annotations

import click

import flagellum
from flagellum.resistance import HYDRODYNAMICS
from flagellum_cli.common import REFERENCE, emit, handle_errors, json_option, units_for

UNITS = units_for(
    "A",
    "B",
    "D",
    "efficiency_bound",
    "epsilon",
    "spacing",
)


@click.command("resistance")
@click.option(
    "--wavelength",
    type=float,
    default=REFERENCE["wavelength"],
    show_default=True,
    metavar="M",
    help="Helix pitch λ [m].",
)
@click.option(
    "--amplitude",
    type=float,
    default=REFERENCE["amplitude"],
    show_default=True,
    metavar="M",
    help="Helix radius b [m].",
)
@click.option(
    "--filament-radius",
    type=float,
    default=REFERENCE["filament_radius"],
    show_default=True,
    metavar="M",
    help="Filament radius a [m]; must be < amplitude.",
)
@click.option(
    "--axial-length",
    type=float,
    default=REFERENCE["wavelength"],
    show_default=True,
    metavar="M",
    help="Length of the helix along its axis [m].",
)
@click.option(
    "--hydrodynamics",
    type=click.Choice(list(HYDRODYNAMICS)),
    default="stokeslet",
    show_default=True,
    help="Nonlocal regularized Stokeslets, or RFT (local).",
)
@click.option(
    "--viscosity",
    type=float,
    default=REFERENCE["viscosity"],
    show_default=True,
    metavar="PA_S",
    help="Fluid viscosity μ [Pa·s].",
)
@click.option(
    "--points-per-epsilon",
    type=float,
    default=2.0,
    show_default=True,
    help="stokeslet: points per ε of arc length, at most 8 (closer points make the system near-singular).",
)
@click.option(
    "--shaft-length",
    type=float,
    default=0.0,
    show_default=True,
    metavar="M",
    help="stokeslet: length [m] of a driving rod on the helix axis, joined to its start.",
)
@click.option(
    "--shaft-radius",
    type=float,
    default=None,
    metavar="M",
    help="stokeslet: radius of the rod [m], < amplitude − filament radius (default: the filament's).",
)
@click.option(
    "--container-radius",
    type=float,
    default=None,
    metavar="M",
    help="stokeslet: radius [m] of a coaxial cylindrical container (approximate images).",
)
@click.option("--left-handed", is_flag=True, help="Mirror the helix (B changes sign).")
@json_option
@handle_errors
def resistance(
    wavelength: float,
    amplitude: float,
    filament_radius: float,
    axial_length: float,
    hydrodynamics: str,
    viscosity: float,
    points_per_epsilon: float,
    shaft_length: float,
    shaft_radius: float | None,
    container_radius: float | None,
    left_handed: bool,
    as_json: bool,
) -> None:
    """Propulsion matrix of a rigid helix: force −A·U + B·ω, torque B·U − D·ω along the axis.

    Prints A [N·s/m], B [N·s], D [N·m·s], the efficiency bound B²/(4AD) and, for
    --hydrodynamics stokeslet, the discretisation (points, epsilon [m], spacing [m]).
    """
    r = flagellum.resistance(
        flagellum.Helix(wavelength, amplitude, filament_radius),
        axial_length,
        hydrodynamics,  # type: ignore[arg-type]
        viscosity,
        handedness="left" if left_handed else "right",
        points_per_epsilon=points_per_epsilon,
        shaft_length=shaft_length,
        shaft_radius=shaft_radius,
        container_radius=container_radius,
    )
    data = r.to_dict()
    if not as_json:
        data = {k: v for k, v in data.items() if v is not None}
    emit(data, as_json, UNITS, title=f"Rigid-helix propulsion matrix ({hydrodynamics})")
