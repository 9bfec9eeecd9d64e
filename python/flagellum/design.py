"""Design quantities of a helical tail (SPEC §1; thesis eqs 3.3–3.11, 4.47, 4.50, 4.58, 4.59).

All lengths in metres, angles in radians, rates in rad/s.
"""

from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from flagellum import _core
from flagellum.errors import InvalidParameterError

__all__ = ["Fluid", "Helix", "DesignQuantities", "design_quantities", "WATER", "TELLUS_100"]


def as_number(name: str, value: Any) -> float:
    """``value`` as a float: Python and numpy numbers and 0-d arrays are accepted (the core checks
    the range and names the parameter); anything else is refused by name."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (numbers.Real, np.floating, np.integer)
    ):
        raise InvalidParameterError(
            f"invalid parameter `{name}` = {value!r} (a {type(value).__name__}): expected a number"
        )
    return float(value)


def as_choice(name: str, value: Any, choices: tuple[str, ...] | list[str]) -> str:
    """``value`` if it is a string (the core checks the name against its own list), else a clear
    refusal listing ``choices``."""
    if not isinstance(value, str):
        raise InvalidParameterError(
            f"invalid parameter `{name}` = {value!r}: expected one of {', '.join(choices)}"
        )
    return value


def _as_int(name: str, value: object, low: int = 1, expected: str | None = None) -> int:
    """An integer (numpy integers, 0-d arrays and integral floats too); the range is the core's."""
    wanted = expected or f"an integer >= {low}"
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (bool, np.bool_)):
        raise InvalidParameterError(f"invalid parameter `{name}` = {value!r}: expected {wanted}")
    if isinstance(value, (numbers.Integral, np.integer)):
        return int(value)
    if isinstance(value, (numbers.Real, np.floating)) and float(value).is_integer():
        return int(float(value))
    raise InvalidParameterError(f"invalid parameter `{name}` = {value!r}: expected {wanted}")


def _instance(name: str, value: Any, cls: type) -> Any:
    if not isinstance(value, cls):
        raise InvalidParameterError(
            f"invalid parameter `{name}` = {value!r}: expected a flagellum.{cls.__name__}(...)"
        )
    return value


def _numbers_only(obj: Any) -> None:
    for f in fields(obj):
        object.__setattr__(obj, f.name, as_number(f.name, getattr(obj, f.name)))


@dataclass(frozen=True)
class Fluid:
    """A Newtonian fluid.

    Attributes
    ----------
    viscosity : float
        Dynamic viscosity μ [Pa·s].
    density : float
        Density ρ [kg/m³].
    """

    viscosity: float = 1.0e-3
    density: float = 1000.0

    def __post_init__(self) -> None:
        _numbers_only(self)


WATER = Fluid(1.0e-3, 1000.0)
"""Water as in the thesis: μ = 1 mPa·s, ρ = 1000 kg/m³."""

TELLUS_100 = Fluid(0.299, 875.0)
"""Shell Tellus 100 at 20 °C, the thesis's test-bench oil."""


@dataclass(frozen=True)
class Helix:
    """A regular helix made of a round filament.

    Attributes
    ----------
    wavelength : float
        Pitch λ [m] (axial length of one turn). Default: the thesis's 5 mm.
    amplitude : float
        Helix radius b [m]. Default 0.5 mm.
    filament_radius : float
        Filament cross-section radius a [m]; must be smaller than ``amplitude``. Default 0.06 mm.
    """

    wavelength: float = 5.0e-3
    amplitude: float = 0.5e-3
    filament_radius: float = 0.06e-3

    def __post_init__(self) -> None:
        _numbers_only(self)


@dataclass(frozen=True)
class DesignQuantities:
    """Every design quantity of SPEC §1 for one helix cut into ``n_links`` links (SI, rad)."""

    centreline_wavelength: float
    """Λ = √(λ² + 4π²b²) [m] (eq 3.6)."""
    alpha: float
    """α = λ/Λ [-]."""
    wavenumber: float
    """k = 2π/λ [1/m]."""
    kappa: float
    """κ = kb [-]."""
    torsion: float
    """τ = 2πλ/(4π²b² + λ²) [1/m] (eq 4.58)."""
    twist_turns: float
    """τΛ/2π [-]: turns of twist of the Frenet frame along one wave."""
    curvature_radius: float
    """R_c = b + λ²/(4π²b) [m] (eq 4.50)."""
    pitch_angle: float
    """β = atan(kb) [rad]."""
    link_length: float
    """L = Λ/N [m]."""
    joint_twist: float
    """ξ = τL [rad] (eq 4.59)."""
    joint_deflection: float
    """φ = π − 2·acos(L/(2R_c)) [rad]."""
    first_joint_deflection: float
    """φ₁ = φ/2 [rad]."""
    omega_max: float
    """Low-Re limit ω < μ/(2ρbαa) [rad/s] (eq 4.47)."""
    max_body_diameter: float
    """Largest body diameter for Re < 1 at one body length per second, √(μ/(ρn)) [m] (eq 3.7)."""
    bejan_marden_speed: float
    """Bejan–Marden speed g^½ ρ_b^(−1/6) M_b^(1/6) [m/s] of a neutrally buoyant body (eq 3.4)."""
    bejan_marden_reynolds: float
    """Its Reynolds number ρU(2R)/μ [-]."""
    body_mass: float
    """M_b = ρ_b·4/3·πR³ [kg] (eq 3.3)."""

    def to_dict(self) -> dict[str, float]:
        """The quantities as a plain dict (SI, rad)."""
        return asdict(self)


def design_quantities(
    helix: Helix = Helix(),
    fluid: Fluid = WATER,
    body_radius: float = 0.5e-3,
    n_links: int = 8,
) -> DesignQuantities:
    """Compute the design quantities of SPEC §1.

    Parameters
    ----------
    helix : Helix
        Helix geometry [m].
    fluid : Fluid
        The fluid.
    body_radius : float
        Radius of the spherical body [m] (Bejan–Marden estimate).
    n_links : int
        Number of links the filament is cut into.

    Raises
    ------
    InvalidParameterError
        For non-finite or non-positive inputs, a filament not thinner than the helix radius, or
        links longer than the diameter of curvature.
    """
    helix = _instance("helix", helix, Helix)
    fluid = _instance("fluid", fluid, Fluid)
    values: dict[str, Any] = _core.design_quantities(
        helix.wavelength,
        helix.amplitude,
        helix.filament_radius,
        as_number("body_radius", body_radius),
        fluid.viscosity,
        fluid.density,
        _as_int("n_links", n_links),
    )
    return DesignQuantities(**values)
