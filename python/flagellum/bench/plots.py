"""Figures of the bench pipeline (needs matplotlib; imported only when called).

* :func:`plot_thrust_trace` — raw load-cell record, its moving average and the detected
  segments A–D (like thesis Fig. 5.12).
* :func:`plot_beam_trace` — a characterisation record with its plateaus (like Fig. 5.10).
* :func:`plot_beam_line` — tip force against load-cell force with the fitted line (Fig. 5.11).
* :func:`plot_against_omega` — thrust (or torque) against ω_A per tail, with error bars, fits and
  an optional reference model (Figs 5.15, 5.26).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from flagellum.bench.beam import BeamCharacterization, BeamRecordAnalysis
from flagellum.bench.fits import (
    CurveFits,
    _checked_columns,
    _reference_function,
    _source,
    results_table,
)
from flagellum.bench.io import BenchDataError, Record
from flagellum.bench.segments import moving_average
from flagellum.bench.thrust import ThrustSegments
from flagellum.errors import InvalidParameterError

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["plot_against_omega", "plot_beam_line", "plot_beam_trace", "plot_thrust_trace"]


def _axes(ax: Axes | None) -> Axes:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, new = plt.subplots(figsize=(8, 4.5))
    return new  # type: ignore[no-any-return]


def plot_thrust_trace(
    record: Record, segments: ThrustSegments, window: int = 100, ax: Axes | None = None
) -> Axes:
    """Raw force, the moving average, the steady segments (shaded) and the points A–D."""
    ax = _axes(ax)
    t, x = record.time, record["force"]
    ax.plot(t, x, color="0.75", lw=0.5, label="load cell (raw)")
    ax.plot(t, moving_average(x, window), color="C0", lw=1.2, label=f"{window}-point average")
    spans = [
        (t[0], segments.time_a, "motor off"),
        (segments.time_b, segments.time_c, "motor on"),
        (segments.time_d, t[-1], "motor off"),
    ]
    for (a, b, name), colour in zip(spans, ("C2", "C3", "C2")):
        ax.axvspan(
            a, b, color=colour, alpha=0.12, label=name if colour == "C3" or a == t[0] else None
        )
    for letter, value in zip(
        "ABCD", (segments.time_a, segments.time_b, segments.time_c, segments.time_d)
    ):
        ax.axvline(value, color="k", lw=0.8, ls="--")
        ax.annotate(
            letter, (value, 1.0), xycoords=("data", "axes fraction"), ha="center", va="bottom"
        )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("load-cell force [N]")
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_beam_trace(
    record: Record, analysis: BeamRecordAnalysis, window: int = 100, ax: Axes | None = None
) -> Axes:
    """A characterisation record with its loaded (red) and unloaded (green) plateaus."""
    ax = _axes(ax)
    t, x = record.time, record["force"]
    ax.plot(t, x, color="0.75", lw=0.5, label="load cell (raw)")
    ax.plot(t, moving_average(x, window), color="C0", lw=1.0, label=f"{window}-point average")
    for p in analysis.plateaus:
        ax.hlines(
            p.load_cell.mean, p.start_time, p.end_time, color="C3" if p.loaded else "C2", lw=2.5
        )
    mass = "unknown mass" if math.isnan(analysis.mass) else f"{analysis.mass * 1e3:.2f} g"
    ax.set_title(f"{mass}: {len(analysis.plateaus)} plateaus")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("load-cell force [N]")
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_beam_line(beam: BeamCharacterization, ax: Axes | None = None) -> Axes:
    """Tip force against load-cell force with the fitted characteristic line (eq 5.15)."""
    if not beam.points:
        raise InvalidParameterError(
            "invalid parameter `beam`: the beam characterisation has no plateau points to plot "
            "(a beam file saved by `flagellum bench characterize --output` has them)"
        )
    ax = _axes(ax)
    cell = np.array([p.load_cell_force for p in beam.points])
    net = np.array([p.net_force for p in beam.points])
    ax.plot(cell, net, "o", ms=3, label="plateaus")
    grid = np.linspace(cell.min(), cell.max(), 50)
    ax.plot(grid, beam.net_force(grid), "k-", lw=1, label=beam.equation())
    ax.set_xlabel("load-cell force F_loadcell [N]")
    ax.set_ylabel("net tip force F_net [N]")
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_against_omega(
    results: Any,
    quantity: str = "propulsive_force",
    fits: CurveFits | None = None,
    reference: Any = None,
    models: Sequence[str] = ("linear",),
    ax: Axes | None = None,
    *,
    source: str = "",
) -> Axes:
    """Measured values per tail against ω_A [rad/s] with expanded-uncertainty error bars."""
    table = results_table(results)
    _checked_columns(table, _source(results, source, "results"), quantity, "omega", "results")
    ax = _axes(ax)
    omega = np.asarray(table.column("omega").to_numpy(zero_copy_only=False), dtype=float)
    values = np.asarray(table.column(quantity).to_numpy(zero_copy_only=False), dtype=float)
    err_name = quantity + "_expanded_uncertainty"
    errors = (
        np.asarray(table.column(err_name).to_numpy(zero_copy_only=False), dtype=float)
        if err_name in table.column_names
        else None
    )
    tails = np.asarray([str(t) for t in table.column("tail").to_pylist()], dtype=object)
    if not (np.isfinite(omega) & np.isfinite(values)).any():
        raise BenchDataError(
            _source(results, source, "results"),
            f"has no row with a finite omega and {quantity} to plot",
        )
    grid = np.linspace(0.0, float(np.nanmax(omega)) * 1.05, 100)
    for i, tail in enumerate(sorted({t for t, v in zip(tails, values) if np.isfinite(v)})):
        sel = (tails == tail) & np.isfinite(values)
        colour = f"C{i}"
        ax.errorbar(
            omega[sel],
            values[sel],
            yerr=None if errors is None else errors[sel],
            fmt="o",
            ms=3,
            color=colour,
            capsize=2,
            label=str(tail),
        )
        if fits is not None:
            for model in models:
                try:
                    fit = fits.get(str(tail), model)
                except KeyError:
                    continue
                ax.plot(
                    grid,
                    fit.predict(grid),
                    "-",
                    color=colour,
                    lw=1,
                    label=f"{tail}: {fit.equation()}",
                )
    if reference is not None:
        func, name = _reference_function(reference, quantity)
        span = np.linspace(float(np.nanmin(omega)), float(np.nanmax(omega)), 50)
        ax.plot(span, func(span), "k--", lw=1, label=name)
    ax.set_xlabel("ω_A [rad/s] (small system)")
    unit = "N·m" if "torque" in quantity else "N"
    ax.set_ylabel(f"{quantity} [{unit}]")
    ax.legend(loc="best", fontsize="x-small")
    return ax
