"""Dynamic similitude between a system and its scaled test bench (SPEC §8; thesis §4.2.2, §5.1).

Buckingham Π with L, ρ, ω repeating: Π₁ = μ/(ρωL²), Π_F = F/(ρω²L⁴), Π_M = M/(ρω²L⁵).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from flagellum import _core
from flagellum.design import TELLUS_100, WATER, Fluid, _instance, as_number
from flagellum.errors import InvalidParameterError

__all__ = [
    "Similitude",
    "similitude",
    "pi_groups",
    "motor_speed_to_omega",
    "ADAMS_SCALING",
    "BENCH_GEAR_RATIO",
]

BENCH_GEAR_RATIO = 64.0
"""Gear ratio G_r of the thesis's test-bench gearbox (eq 5.16)."""

ADAMS_SCALING: dict[str, float] = dict(_core.adams_scaling())
"""SI → ADAMS unit factors of thesis Table A.1 (length, force, torque, density, viscosity)."""


@dataclass(frozen=True)
class Similitude:
    """Ratios between system A and its model B (B over A).

    Attributes
    ----------
    scale : float
        L_B/L_A [-].
    omega_ratio : float
        ω_B/ω_A = (ρ_A/ρ_B)(μ_B/μ_A)(L_A/L_B)² [-] for equal Π₁.
    force_ratio : float
        F_B/F_A = (ρ_B/ρ_A)(ω_B/ω_A)²(L_B/L_A)⁴ [-].
    torque_ratio : float
        M_B/M_A = (ρ_B/ρ_A)(ω_B/ω_A)²(L_B/L_A)⁵ [-].
    fluid_a, fluid_b : Fluid
        The two fluids.
    """

    scale: float
    omega_ratio: float
    force_ratio: float
    torque_ratio: float
    fluid_a: Fluid
    fluid_b: Fluid

    def to_dict(self) -> dict[str, float]:
        """Ratios and fluids as a flat dict (SI)."""
        d = asdict(self)
        fa, fb = d.pop("fluid_a"), d.pop("fluid_b")
        d.update(
            viscosity_a=fa["viscosity"],
            density_a=fa["density"],
            viscosity_b=fb["viscosity"],
            density_b=fb["density"],
        )
        return d


def similitude(
    scale: float = 20.0, fluid_b: Fluid = TELLUS_100, fluid_a: Fluid = WATER
) -> Similitude:
    """Similitude ratios for a model B that is ``scale`` times system A, in ``fluid_b``.

    The defaults are the thesis's test bench: 20× scale in Shell Tellus 100 against water, giving
    ω_B = 0.854 ω_A, F_B = 102 173 F_A, M_B = 2 043 451 M_A.
    """
    scale = as_number("scale", scale)
    fluid_a, fluid_b = _instance("fluid_a", fluid_a, Fluid), _instance("fluid_b", fluid_b, Fluid)
    w, f, m = _core.similitude(
        scale, fluid_a.viscosity, fluid_a.density, fluid_b.viscosity, fluid_b.density
    )
    return Similitude(scale, w, f, m, fluid_a, fluid_b)


def pi_groups(
    fluid: Fluid, omega: float, length: float, force: float = 0.0, torque: float = 0.0
) -> dict[str, float]:
    """Π₁ = μ/(ρωL²), Π_F = F/(ρω²L⁴), Π_M = M/(ρω²L⁵) of one system (SI inputs)."""
    fluid = _instance("fluid", fluid, Fluid)
    omega, length = as_number("omega", omega), as_number("length", length)
    p1, pf, pm = _core.pi_groups(
        fluid.viscosity,
        fluid.density,
        omega,
        length,
        as_number("force", force),
        as_number("torque", torque),
    )
    for name, value in (("pi_viscous", p1), ("pi_force", pf), ("pi_torque", pm)):
        if not math.isfinite(value) or (name == "pi_viscous" and value == 0.0):
            raise InvalidParameterError(
                f"invalid parameter `length` = {length:g} with `omega` = {omega:g}: {name} = {value:g} over- or "
                "underflows; expected a length and a rate whose Π groups are representable numbers"
            )
    return {"pi_viscous": p1, "pi_force": pf, "pi_torque": pm}


def motor_speed_to_omega(
    motor_rpm: float, gear_ratio: float = BENCH_GEAR_RATIO, omega_ratio: float | None = None
) -> float:
    """Bench motor speed [rpm] → the small system's tail rate ω_A [rad/s] (eq 5.16).

    ω_B = rpm/60/G_r·2π and ω_A = ω_B/(ω_B/ω_A); ``omega_ratio`` defaults to the thesis bench's.
    """
    ratio = (
        similitude().omega_ratio if omega_ratio is None else as_number("omega_ratio", omega_ratio)
    )
    return float(
        _core.motor_speed_to_omega(
            as_number("motor_rpm", motor_rpm), as_number("gear_ratio", gear_ratio), ratio
        )
    )
