"""Shared pieces of the figures: lazy matplotlib, readable units, the :class:`Plot` result."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flagellum.errors import InvalidParameterError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["Plot", "Series", "pyplot", "quantity_label", "si_scale"]


def pyplot() -> Any:
    """matplotlib.pyplot on the non-interactive Agg backend (no display needed)."""
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - exercised only without the extra
        raise InvalidParameterError(
            "plots need matplotlib: pip install 'flagellum[plot]'"
        ) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# name → (symbol, SI unit, readable name)
QUANTITIES: dict[str, tuple[str, str, str]] = {
    "propulsive_force": ("F_R", "N", "propulsive force"),
    "motor_torque": ("M_R", "N·m", "motor torque"),
    "lateral_force": ("F_lat", "N", "lateral force"),
    "swimming_speed": ("U", "m/s", "swimming speed"),
    "body_rotation_rate": ("Ω", "rad/s", "body rotation rate"),
    "efficiency": ("η", "%", "efficiency"),
    "helix_error": ("e_helix", "%", "helix error"),
    "max_eigenvalue_real": ("max Re λ", "1/s", "largest growth rate"),
    "residual": ("residual", "rad/s", "residual"),
    "omega": ("ω", "rad/s", "motor rate"),
    "drive_omega": ("ω", "rad/s", "motor rate"),
    "tail_taper": ("r_tip/r_base − 1", "-", "taper"),
    "tail_n_links": ("N", "-", "links"),
    "tail_stiffness_scale": ("k/k₀", "-", "stiffness scale"),
    "fluid_viscosity": ("μ", "Pa·s", "viscosity"),
    "crank_tilt": ("tilt", "rad", "crank tilt"),
    "crank_length": ("L_c", "m", "crank length"),
    "tail_filament_radius": ("a", "m", "filament radius"),
    "tail_amplitude": ("b", "m", "helix amplitude"),
    "tail_wavelength": ("λ", "m", "helix wavelength"),
    "tail_slenderness": ("L_i/a", "-", "slenderness"),
    "drag_scale": ("drag ×", "-", "drag scale"),
}

_PREFIXES = ((1.0, ""), (1e-3, "m"), (1e-6, "µ"), (1e-9, "n"), (1e-12, "p"), (1e-15, "f"))
_PERCENT = {"efficiency", "helix_error"}


def si_scale(values: Any, unit: str) -> tuple[float, str]:
    """A factor and prefixed unit that make ``values`` readable (e.g. 6e-9 N → 1e-9, "nN")."""
    if unit in ("", "-", "rad/s", "rad", "1/s", "%", "deg"):
        return 1.0, unit
    arr = np.asarray(values, dtype=float)
    finite = np.abs(arr[np.isfinite(arr)])
    top = float(finite.max()) if finite.size else 1.0
    if top == 0.0:
        return 1.0, unit
    for factor, prefix in _PREFIXES:
        if top >= factor * 0.999:
            return factor, prefix + unit
    return _PREFIXES[-1][0], _PREFIXES[-1][1] + unit


def quantity_label(name: str, values: Any = None, dof: int | None = None) -> tuple[str, float]:
    """Axis label with unit and the factor to divide the SI values by.

    >>> quantity_label("propulsive_force", [6e-9], dof=0)
    ('propulsive force F_R0 [nN]', 1e-09)
    """
    if name.startswith("joint_angle"):
        return f"joint angle {name.rsplit('_', 1)[-1]} [deg]", math.pi / 180
    symbol, unit, readable = QUANTITIES.get(name, (name, "", name.replace("_", " ")))
    if dof == 0 and name in ("propulsive_force", "motor_torque"):
        symbol += "0"
    if name in _PERCENT:
        return f"{readable} {symbol} [%]", 0.01
    factor, shown = si_scale(values if values is not None else [1.0], unit)
    return f"{readable} {symbol} [{shown or '-'}]", factor


@dataclass
class Series:
    """One curve of a figure, in SI units (kept for the report's tables and CSV files)."""

    label: str
    x: np.ndarray
    y: np.ndarray
    kind: str = "model"
    """``model`` (computed by the package), ``thesis`` (a line of the thesis) or ``data``."""
    quantity: str = ""
    note: str = ""


@dataclass
class Plot:
    """A finished figure with the numbers behind it.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    name : str
        Short file stem, e.g. ``fig4_05_rft_thrust_0dof``.
    caption : str
        What it shows (used by the report).
    series : list of Series
        The curves, in SI units.
    notes : list of str
        Comparisons worth printing (e.g. slopes against the thesis's lines).
    """

    figure: Figure
    name: str = "figure"
    caption: str = ""
    series: list[Series] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def save(
        self, directory: str | Path, *, svg: bool = False, dpi: int = 110, close: bool = True
    ) -> list[Path]:
        """Write ``NAME.png`` (and ``NAME.svg``) into ``directory``; returns the paths."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / f"{self.name}.png"]
        self.figure.savefig(paths[0], dpi=dpi)
        if svg:
            paths.append(out / f"{self.name}.svg")
            self.figure.savefig(paths[1])
        if close:
            self.close()
        return paths

    def close(self) -> None:
        """Release the figure."""
        pyplot().close(self.figure)

    def write_csv(self, path: str | Path) -> Path:
        """The series as long-format CSV: series, kind, quantity, x, y (SI)."""
        p = Path(path)
        with p.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["series", "kind", "quantity", "x", "y"])
            for s in self.series:
                for x, y in zip(np.ravel(s.x), np.ravel(s.y)):
                    w.writerow([s.label, s.kind, s.quantity, f"{float(x):.9g}", f"{float(y):.9g}"])
        return p


def new_figure(
    ncols: int = 1, nrows: int = 1, size: Sequence[float] = (7.0, 4.6), **kwargs: Any
) -> tuple[Any, Any]:
    """A figure with constrained layout (no tight_layout warnings)."""
    plt = pyplot()
    return plt.subplots(nrows, ncols, figsize=tuple(size), layout="constrained", **kwargs)


def fit_through_zero(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of y against x/π through zero (the thesis's fits are in ω/π)."""
    xs = np.asarray(x, dtype=float) / math.pi
    ys = np.asarray(y, dtype=float)
    ok = np.isfinite(xs) & np.isfinite(ys)
    den = float(np.sum(xs[ok] ** 2))
    return float(np.sum(xs[ok] * ys[ok]) / den) if den > 0 else math.nan
