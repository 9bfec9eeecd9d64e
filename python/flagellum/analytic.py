"""Analytical models of a rigid rotating helix (SPEC §7).

* :func:`rft` — resistive-force theory with any coefficient set (thesis eqs 4.19–4.29, corrected
  as in SPEC §7.1), 0 DOF (body held) and 2 DOF (body free along and about the axis),
  prokaryotic (rotating helix) or eukaryotic (helical wave) motion.
* :func:`rft_matrix` — the propulsion matrix A, B, D of the helix.

Signs (SPEC §5): ω > 0 turns the tail in its design sense; the propulsive force is the axial force
of the fluid on the tail toward the body, positive when the tail pushes the body forward.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from flagellum import _core
from flagellum._tables import arrow_table
from flagellum.design import WATER, Fluid, Helix, _as_int, _instance, as_choice, as_number
from flagellum.errors import InvalidParameterError, ValidityWarning

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

__all__ = [
    "COEFFICIENT_SETS",
    "THESIS_REFERENCE_CHI",
    "RftResult",
    "lighthill",
    "lighthill_a1",
    "lighthill_fixed",
    "rft",
    "rft_matrix",
    "zero_thrust_speed_ratio",
]

THESIS_REFERENCE_CHI: float = float(_core.THESIS_REFERENCE_CHI)
"""χ = 0.24: the value the thesis's own Lighthill results imply for its reference helix
(λ = 5 mm, b = 0.5 mm, a = 0.06 mm). The thesis reads χ off Lighthill's chart (its Fig. 4.4) and
prints no number; Lighthill's A₂, which defines χ, is not available here (docs/lighthill.md)."""

Coefficients = Literal["lighthill", "gray-hancock", "gamma", "brokaw", "cox", "user"]
COEFFICIENT_SETS: tuple[str, ...] = ("lighthill", "gray-hancock", "gamma", "brokaw", "cox", "user")
"""Names of the local drag-coefficient laws (SPEC §4.1)."""

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RftResult:
    """Result of :func:`rft`: one entry per rotation rate.

    ``columns`` maps output names to arrays: for ``dof=0`` ``propulsive_force`` [N] and
    ``motor_torque`` [N·m]; for ``dof=2`` also ``swimming_speed`` [m/s], ``body_rotation_rate``
    [rad/s] and ``efficiency`` [-].
    """

    omega: FloatArray
    dof: int
    columns: dict[str, FloatArray]
    inputs: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> FloatArray:
        columns = object.__getattribute__(self, "columns")
        if name in columns:
            return columns[name]  # type: ignore[no-any-return]
        raise AttributeError(f"RftResult has no output {name!r}; outputs: {sorted(columns)}")

    def to_dict(self) -> dict[str, list[float]]:
        """Plain lists, with ``omega`` first."""
        out = {"omega": self.omega.tolist()}
        out.update({k: v.tolist() for k, v in self.columns.items()})
        return out

    def to_arrow(self) -> pa.Table:
        """An Arrow table with units in the field metadata and the inputs in the schema."""
        return arrow_table({"omega": self.omega, **self.columns}, {"model": "rft", **self.inputs})

    def to_pandas(self) -> pd.DataFrame:
        """A pandas DataFrame (needs pandas)."""
        return self.to_arrow().to_pandas()


def _omega_array(omega: float | npt.ArrayLike) -> FloatArray:
    try:
        arr = np.atleast_1d(np.asarray(omega, dtype=np.float64))
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"invalid parameter `omega` = {omega!r}: expected a number or a 1-D array of numbers [rad/s]"
        ) from None
    if arr.ndim != 1:
        raise InvalidParameterError(
            f"invalid parameter `omega` with shape {arr.shape}: expected a scalar or a 1-D array"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError("invalid parameter `omega`: expected finite values [rad/s]")
    return np.ascontiguousarray(arr)


def check_low_reynolds(omega: FloatArray, helix: Helix, fluid: Fluid) -> None:
    """Warn (:class:`ValidityWarning`) when |ω| exceeds the low-Re limit μ/(2ρbαa) (eq 4.47)."""
    limit = float(
        _core.omega_max(
            helix.wavelength, helix.amplitude, helix.filament_radius, fluid.viscosity, fluid.density
        )
    )
    worst = float(np.max(np.abs(omega))) if omega.size else 0.0
    if worst > limit:
        warnings.warn(
            f"|omega| up to {worst:.4g} rad/s exceeds the low-Reynolds-number limit "
            f"{limit:.4g} rad/s (eq 4.47) of this helix and fluid: inertia is no longer negligible "
            "and the Stokes-flow models overestimate their accuracy",
            ValidityWarning,
            stacklevel=3,
        )


def rft(
    omega: float | npt.ArrayLike,
    *,
    dof: int = 0,
    helix: Helix = Helix(),
    fluid: Fluid = WATER,
    body_radius: float = 0.5e-3,
    waves: float = 1.0,
    coefficients: Coefficients = "lighthill",
    gamma: float | None = None,
    tangential_drag: float | None = None,
    normal_drag: float | None = None,
    handedness: Literal["right", "left"] = "right",
    eukaryotic: bool = False,
) -> RftResult:
    """Resistive-force theory for a rigid rotating helix (SPEC §7.1).

    Parameters
    ----------
    omega : float or array_like
        Rotation rate(s) of the tail relative to the body [rad/s]; positive in the design sense.
    dof : {0, 2}
        0: body held fixed (outputs the thrust ``propulsive_force`` F_R0 [N] and ``motor_torque``
        M_R0 [N·m]); 2: body free along and about the axis (adds ``swimming_speed`` U [m/s],
        ``body_rotation_rate`` Ω [rad/s], ``efficiency`` η = F_R U/(M_R ω)).
    helix, fluid : Helix, Fluid
        Geometry [m] and fluid; defaults are the thesis's reference system in water.
    body_radius : float
        Spherical body radius R [m] (2 DOF body drag 6πμR, 8πμR³).
    waves : float
        Number of helical waves n; the filament length is nΛ.
    coefficients : str
        Local drag law: ``lighthill`` (default), ``gray-hancock``, ``gamma`` (C_n = γC_s, γ = 2 or
        ``gamma``), ``brokaw`` (γ = 1.8), ``cox`` (with one wave as element length) or ``user``
        (give ``tangential_drag`` C_s and ``normal_drag`` C_n [N·s/m²]).
    handedness : {"right", "left"}
        A left-handed helix pushes the other way at the same ω.
    eukaryotic : bool
        Helical wave instead of rigid rotation: the spin drag couples to Ω, not ω (eq 4.49).

    Raises
    ------
    InvalidParameterError
        For invalid geometry, fluid, ``dof`` or coefficient set.
    ModelValidityError
        When the chosen coefficient law gives non-positive coefficients.

    Warns
    -----
    ValidityWarning
        When |ω| exceeds the low-Re limit (eq 4.47).
    """
    w = _omega_array(omega)
    helix, fluid = _instance("helix", helix, Helix), _instance("fluid", fluid, Fluid)
    dof = _as_int("dof", dof, 0, "0 or 2")
    body_radius, waves = as_number("body_radius", body_radius), as_number("waves", waves)
    gamma = None if gamma is None else as_number("gamma", gamma)
    tangential_drag = (
        None if tangential_drag is None else as_number("tangential_drag", tangential_drag)
    )
    normal_drag = None if normal_drag is None else as_number("normal_drag", normal_drag)
    coefficients = as_choice("coefficients", coefficients, COEFFICIENT_SETS)  # type: ignore[assignment]
    handedness = as_choice("handedness", handedness, ("right", "left"))  # type: ignore[assignment]
    eukaryotic = _as_bool("eukaryotic", eukaryotic)
    check_low_reynolds(w, helix, fluid)
    columns = _core.rft(
        w,
        dof=dof,
        wavelength=helix.wavelength,
        amplitude=helix.amplitude,
        filament_radius=helix.filament_radius,
        body_radius=body_radius,
        viscosity=fluid.viscosity,
        density=fluid.density,
        waves=waves,
        coefficients=coefficients,
        gamma=gamma,
        tangential_drag=tangential_drag,
        normal_drag=normal_drag,
        handedness=handedness,
        eukaryotic=eukaryotic,
    )
    inputs = {
        "dof": dof,
        "wavelength": helix.wavelength,
        "amplitude": helix.amplitude,
        "filament_radius": helix.filament_radius,
        "body_radius": body_radius,
        "viscosity": fluid.viscosity,
        "density": fluid.density,
        "waves": waves,
        "coefficients": coefficients,
        "handedness": handedness,
        "eukaryotic": eukaryotic,
    }
    return RftResult(omega=w, dof=int(dof), columns=dict(columns), inputs=inputs)


def rft_matrix(
    helix: Helix = Helix(),
    fluid: Fluid = WATER,
    *,
    waves: float = 1.0,
    coefficients: Coefficients = "lighthill",
    gamma: float | None = None,
    tangential_drag: float | None = None,
    normal_drag: float | None = None,
    handedness: Literal["right", "left"] = "right",
) -> dict[str, float]:
    """The RFT propulsion matrix of a rigid helix.

    Returns a dict with ``A`` (axial drag [N·s/m]), ``B`` (coupling [N·s]), ``D`` (rotational drag
    about the axis [N·m·s], including the spin term), ``spin`` (that term, C* = nΛ·4πμa²cos²β),
    and the local coefficients ``tangential_drag``, ``normal_drag`` [N·s/m²]. Force along the axis
    on the helix = −A·U + B·ω, torque = B·U − D·ω.
    """
    helix, fluid = _instance("helix", helix, Helix), _instance("fluid", fluid, Fluid)
    out: dict[str, float] = _core.rft_matrix(
        wavelength=helix.wavelength,
        amplitude=helix.amplitude,
        filament_radius=helix.filament_radius,
        viscosity=fluid.viscosity,
        density=fluid.density,
        waves=as_number("waves", waves),
        coefficients=as_choice("coefficients", coefficients, COEFFICIENT_SETS),
        gamma=None if gamma is None else as_number("gamma", gamma),
        tangential_drag=None
        if tangential_drag is None
        else as_number("tangential_drag", tangential_drag),
        normal_drag=None if normal_drag is None else as_number("normal_drag", normal_drag),
        handedness=as_choice("handedness", handedness, ("right", "left")),
    )
    return out


def zero_thrust_speed_ratio(pitch_angle: float, drag_ratio: float) -> float:
    """RFT zero-thrust speed of a rotating helix, U₀/(ωb) = (ρ−1)sinβcosβ/(cos²β + ρsin²β).

    ``pitch_angle`` β [rad], ``drag_ratio`` ρ = C_n/C_s.
    """
    return float(
        _core.zero_thrust_speed_ratio(
            as_number("pitch_angle", pitch_angle), as_number("drag_ratio", drag_ratio)
        )
    )


def lighthill(
    omega: float | npt.ArrayLike,
    *,
    helix: Helix = Helix(),
    fluid: Fluid = WATER,
    body_radius: float = 0.5e-3,
    waves: float = 1.0,
    handedness: Literal["right", "left"] = "right",
    chi: float | None = None,
) -> RftResult:
    """Lighthill's helical-Stokeslet model of a rotating helix on a spherical body (2 DOF,
    thesis §4.1.2, eqs 4.30–4.42 with the corrections listed in docs/lighthill.md).

    Outputs per ω: ``swimming_speed`` [m/s], ``body_rotation_rate`` [rad/s],
    ``propulsive_force`` [N], ``motor_torque`` [N·m], ``efficiency`` [-], ``zero_thrust_speed``
    U₀ [m/s] (eq 4.30), ``fixed_motor_torque`` M_R0 [N·m] (eq 4.42), ``chi`` and ``a1``
    (A₁(α), eq 4.35, by quadrature).

    Parameters
    ----------
    chi : float, optional
        Lighthill's χ [-] from his chart (thesis Fig. 4.4). Default: :data:`THESIS_REFERENCE_CHI`,
        which belongs to the reference helix only; for another helix a :class:`ValidityWarning`
        asks you to give χ.

    Notes
    -----
    The model gives no fixed-body thrust F_R0: :func:`lighthill_fixed` raises
    :class:`ModelValidityError` instead of returning a number.
    """
    w = _omega_array(omega)
    helix, fluid = _instance("helix", helix, Helix), _instance("fluid", fluid, Fluid)
    body_radius, waves = as_number("body_radius", body_radius), as_number("waves", waves)
    handedness = as_choice("handedness", handedness, ("right", "left"))  # type: ignore[assignment]
    check_low_reynolds(w, helix, fluid)
    if chi is None:
        if helix != Helix():
            warnings.warn(
                f"chi defaults to {THESIS_REFERENCE_CHI}, the value for the thesis's reference helix; "
                "read chi for this helix off Lighthill (1976) Fig. 12 / thesis Fig. 4.4 and pass chi=",
                ValidityWarning,
                stacklevel=2,
            )
        chi = THESIS_REFERENCE_CHI
    chi = as_number("chi", chi)
    columns = _core.lighthill(
        w,
        wavelength=helix.wavelength,
        amplitude=helix.amplitude,
        filament_radius=helix.filament_radius,
        body_radius=body_radius,
        viscosity=fluid.viscosity,
        density=fluid.density,
        waves=waves,
        handedness=handedness,
        chi=chi,
    )
    inputs = {
        "dof": 2,
        "wavelength": helix.wavelength,
        "amplitude": helix.amplitude,
        "filament_radius": helix.filament_radius,
        "body_radius": body_radius,
        "viscosity": fluid.viscosity,
        "density": fluid.density,
        "waves": waves,
        "handedness": handedness,
        "chi": chi,
        "model": "lighthill",
    }
    return RftResult(omega=w, dof=2, columns=dict(columns), inputs=inputs)


def lighthill_fixed(*args: Any, **kwargs: Any) -> RftResult:
    """Always raises :class:`ModelValidityError`: Lighthill's helical-Stokeslet model is a
    free-swimming solution and gives no fixed-body thrust F_R0 (use :func:`rft` with
    ``dof=0``; the fixed-body torque M_R0 is ``lighthill(...).fixed_motor_torque``)."""
    from flagellum.errors import ModelValidityError

    raise ModelValidityError(
        "Lighthill's helical-Stokeslet model gives no fixed-body thrust (F_R0); use rft(omega, dof=0) "
        "for the thrust, or lighthill(...).fixed_motor_torque for M_R0 (eq 4.42)"
    )


def lighthill_a1(alpha: float) -> float:
    """Lighthill's A₁(α) [-] (thesis eq 4.35 with α²θ², limit of vanishing cut-off), by quadrature."""
    return float(_core.lighthill_a1(as_number("alpha", alpha)))


def _as_bool(name: str, value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise InvalidParameterError(f"invalid parameter `{name}` = {value!r}: expected True or False")
