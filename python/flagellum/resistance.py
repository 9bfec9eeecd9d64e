"""Propulsion matrix of a rigid helix: nonlocal regularized Stokeslets or resistive-force theory.

Along the helix axis the fluid exerts the force F = −A·U + B·ω and the torque T = B·U − D·ω on
a rigid helix translating at U and turning at ω (ω > 0 in the design sense; B > 0 for a
right-handed helix; SPEC §5, §7.1). ``stokeslet`` resolves every hydrodynamic interaction
between the turns (Cortez 2005 regularized Stokeslets, ε = √e·a; docs/stokeslet.md); the RFT
models are local.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

from flagellum import _core
from flagellum.design import Helix, _instance, as_choice, as_number
from flagellum.errors import InvalidParameterError

__all__ = ["HYDRODYNAMICS", "SLENDER_BODY_EPSILON_RATIO", "HelixResistance", "resistance"]

Hydrodynamics = Literal["stokeslet", "rft-lighthill", "rft-gray-hancock", "cox"]
HYDRODYNAMICS: tuple[str, ...] = ("stokeslet", "rft-lighthill", "rft-gray-hancock", "cox")
"""Names of the hydrodynamic models of :func:`resistance`."""

SLENDER_BODY_EPSILON_RATIO: float = float(_core.SLENDER_BODY_EPSILON_RATIO)
"""ε/a = √e ≈ 1.6487: a line of regularized Stokeslets then matches slender-body theory."""


@dataclass(frozen=True)
class HelixResistance:
    """Propulsion matrix of a rigid helix along its axis.

    Attributes
    ----------
    A : float
        Axial drag [N·s/m].
    B : float
        Coupling [N·s]; positive for a right-handed helix (the thrust at U = 0 is B·ω).
    D : float
        Axial rotational drag [N·m·s], including the filament's spin drag 4πμa² per length.
    efficiency_bound : float
        B²/(4AD) [-], the largest propulsive efficiency the helix can reach.
    hydrodynamics : str
        The model used.
    points : int or None
        Regularized Stokeslets used (``stokeslet`` only).
    epsilon : float or None
        Regularization parameter ε [m] (``stokeslet`` only).
    spacing : float or None
        Arc-length spacing of the points [m] (``stokeslet`` only).
    """

    A: float
    B: float
    D: float
    efficiency_bound: float
    hydrodynamics: str
    points: int | None = None
    epsilon: float | None = None
    spacing: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (SI units)."""
        return asdict(self)


def resistance(
    helix: Helix = Helix(),
    axial_length: float = 5.0e-3,
    hydrodynamics: Hydrodynamics = "stokeslet",
    viscosity: float = 1.0e-3,
    *,
    handedness: Literal["right", "left"] = "right",
    points_per_epsilon: float = 2.0,
    epsilon_factor: float | None = None,
    walls: Sequence[tuple[Sequence[float], Sequence[float]]] = (),
    shaft_length: float = 0.0,
    shaft_radius: float | None = None,
    container_radius: float | None = None,
) -> HelixResistance:
    """A, B, D of a rigid helix.

    Parameters
    ----------
    helix : Helix
        Wavelength λ, amplitude b, filament radius a [m]; default the thesis's reference helix.
    axial_length : float
        Length of the helix along its axis [m] (waves = axial_length/λ). Default one wave, 5 mm.
    hydrodynamics : {"stokeslet", "rft-lighthill", "rft-gray-hancock", "cox"}
        Nonlocal regularized Stokeslets, or RFT with Lighthill's, Gray & Hancock's or Cox's
        coefficients.
    viscosity : float
        μ [Pa·s].
    handedness : {"right", "left"}
        A left-handed helix has the opposite B.
    points_per_epsilon : float
        ``stokeslet``: points per ε of arc length (spacing ε/points_per_epsilon); default 2, at
        most 8 (closer points make the grand mobility near-singular; docs/helix-accuracy.md).
    epsilon_factor : float, optional
        ``stokeslet``: ε = epsilon_factor·a instead of the slender-body rule ε = √e·a.
    walls : sequence of (point, normal)
        ``stokeslet``: no-slip plane walls (normal into the fluid) around the helix, which lies
        along +z from the origin.
    shaft_length : float
        ``stokeslet``: length [m] of a straight rod on the helix axis (the driving shaft), from
        z = −shaft_length to the helix's start at z = 0, turning and translating with the helix
        as one rigid body (its spin drag 4πμa_s² per length included). Default 0: no rod.
    shaft_radius : float, optional
        ``stokeslet``: radius a_s [m] of the rod, 0 < a_s < amplitude − filament_radius;
        default the filament radius. Its ε follows the same rule (√e·a_s or epsilon_factor·a_s).
    container_radius : float, optional
        ``stokeslet``: inner radius R [m] of a coaxial cylindrical container (the helix axis is
        its axis), R > amplitude + filament_radius (and > shaft_radius). Nearest-tangent-plane
        images: each Stokeslet is imaged in the plane tangent to the container nearest to it
        (approximate; docs/helix-accuracy.md). A bottom is a plane wall in ``walls``.

    Raises
    ------
    InvalidParameterError
        Non-positive lengths or viscosity, a ≥ b, an unknown model, too few points, a wall with
        zero normal or crossing the helix, a shaft or container out of range, a shaft or
        container with an RFT model; the message names the parameter.
    """
    helix = _instance("helix", helix, Helix)
    shaft_length = as_number("shaft_length", shaft_length)
    if not shaft_length >= 0.0:
        raise InvalidParameterError(
            f"invalid parameter `shaft_length` = {shaft_length!r}: expected a length ≥ 0 [m]"
        )
    if shaft_radius is not None:
        shaft_radius = as_number("shaft_radius", shaft_radius)
        limit = helix.amplitude - helix.filament_radius
        if not 0.0 < shaft_radius < limit:
            raise InvalidParameterError(
                f"invalid parameter `shaft_radius` = {shaft_radius!r}: expected 0 < shaft_radius"
                f" < amplitude − filament_radius = {limit!r} [m]"
            )
    if container_radius is not None:
        container_radius = as_number("container_radius", container_radius)
        reach = helix.amplitude + helix.filament_radius
        if not container_radius > reach:
            raise InvalidParameterError(
                f"invalid parameter `container_radius` = {container_radius!r}: expected a radius"
                f" > amplitude + filament_radius = {reach!r} [m]"
            )
    if hydrodynamics in HYDRODYNAMICS[1:] and (shaft_length > 0.0 or container_radius is not None):
        name, value = (
            ("shaft_length", shaft_length)
            if shaft_length > 0.0
            else ("container_radius", container_radius)
        )
        raise InvalidParameterError(
            f"invalid parameter `{name}` = {value!r}: expected 0 / None with"
            f" hydrodynamics={hydrodynamics!r} (a shaft or container needs 'stokeslet')"
        )
    out = _core.helix_resistance(
        wavelength=helix.wavelength,
        amplitude=helix.amplitude,
        filament_radius=helix.filament_radius,
        axial_length=as_number("axial_length", axial_length),
        viscosity=as_number("viscosity", viscosity),
        hydrodynamics=as_choice("hydrodynamics", hydrodynamics, HYDRODYNAMICS),
        handedness=as_choice("handedness", handedness, ("right", "left")),
        points_per_epsilon=as_number("points_per_epsilon", points_per_epsilon),
        epsilon_factor=None
        if epsilon_factor is None
        else as_number("epsilon_factor", epsilon_factor),
        walls=_walls(walls),
        shaft_length=shaft_length,
        shaft_radius=shaft_radius,
        container_radius=container_radius,
    )
    return HelixResistance(
        A=float(out["A"]),
        B=float(out["B"]),
        D=float(out["D"]),
        efficiency_bound=float(out["efficiency_bound"]),
        hydrodynamics=str(hydrodynamics),
        points=None if out["points"] is None else int(out["points"]),
        epsilon=None if out["epsilon"] is None else float(out["epsilon"]),
        spacing=None if out["spacing"] is None else float(out["spacing"]),
    )


def _walls(walls: Any) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    def vector(where: str, v: Any) -> tuple[float, ...]:
        try:
            items = list(v)
        except TypeError:
            items = []
        if len(items) != 3:
            raise InvalidParameterError(
                f"invalid parameter `{where}` = {v!r}: expected 3 numbers [x, y, z]"
            )
        return tuple(as_number(f"{where}[{k}]", x) for k, x in enumerate(items))

    try:
        pairs = list(walls)
    except TypeError:
        pairs = None
    if pairs is None or isinstance(walls, (str, bytes)):
        raise InvalidParameterError(
            f"invalid parameter `walls` = {walls!r}: expected a list of (point, normal) pairs"
        )
    out = []
    for i, pair in enumerate(pairs):
        try:
            point, normal = pair
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"invalid parameter `walls[{i}]` = {pair!r}: expected a (point, normal) pair"
            ) from None
        out.append((vector(f"walls[{i}].point", point), vector(f"walls[{i}].normal", normal)))
    return out
