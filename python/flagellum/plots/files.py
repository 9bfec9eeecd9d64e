"""Plot any file the package writes, knowing what it is from the schema metadata.

=================  ==============================================  ==========================
what               how it is recognised                            kinds
=================  ==============================================  ==========================
simulation         ``flagellum`` metadata ``kind = simulation``    joints, shape, trajectory,
                   (``Simulation.to_parquet``, ``simulate -o``)    forces
branch             ``kind = branch`` (``continue -o``)             bifurcation
sweep dataset      ``kind = sweep`` (``flagellum sweep``)          map
analytic table     ``model = rft`` / ``lighthill``                 curves
                   (``RftResult.to_arrow``)
bench results      ``model = bench.thrust`` / ``bench.torque``     omega
                   (``bench thrust/torque --output``)
=================  ==============================================  ==========================
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from flagellum.errors import InvalidParameterError
from flagellum.plots._base import Plot, Series, new_figure, quantity_label
from flagellum.plots.maps import table_metadata

__all__ = ["KINDS", "identify", "load", "plot_file", "plots_for"]

KINDS: dict[str, tuple[str, ...]] = {
    "simulation": ("joints", "shape", "trajectory", "forces"),
    "branch": ("bifurcation",),
    "sweep": ("map",),
    "analytic": ("curves",),
    "bench": ("omega",),
}
"""The plot kinds that fit each kind of file (the first ones are drawn by default)."""


def load(path: str | Path) -> Any:
    """Read a Parquet file, or a sweep dataset directory, as an Arrow table; a clear error for
    anything else."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = Path(path)
    if not p.exists():
        raise InvalidParameterError(
            f"invalid parameter `results` = {str(p)!r}: no such file or directory"
        )
    try:
        if p.is_dir():
            from flagellum.sweep import read

            return read(p)
        return pq.read_table(p)
    except (pa.ArrowInvalid, OSError) as err:
        raise InvalidParameterError(
            f"invalid parameter `results` = {str(p)!r}: not a Parquet file or dataset written by "
            f"flagellum ({str(err).splitlines()[0]})"
        ) from None


def identify(table: Any) -> str:
    """``simulation``, ``branch``, ``sweep``, ``analytic`` or ``bench`` from the schema metadata."""
    meta = table_metadata(table)
    kind = meta.get("kind")
    if kind in ("simulation", "branch", "sweep"):
        return str(kind)
    model = str(meta.get("model", ""))
    if model in ("rft", "lighthill"):
        return "analytic"
    if model in ("bench.thrust", "bench.torque"):
        return "bench"
    if model.startswith("bench."):
        raise InvalidParameterError(
            f"this is a bench {model.split('.', 1)[1]} table; plot the thrust or torque results "
            "it came from (or use `flagellum bench plot`)"
        )
    raise InvalidParameterError(
        "this file was not written by flagellum: its Parquet schema has no `flagellum` metadata "
        "naming a simulation, branch, sweep, analytic or bench result"
    )


def _analytic_curves(table: Any) -> Plot:
    meta = table_metadata(table)
    omega = np.asarray(table.column("omega").to_numpy(zero_copy_only=False), float)
    names = [
        c
        for c in ("propulsive_force", "motor_torque", "swimming_speed", "body_rotation_rate")
        if c in table.column_names
    ]
    dof = int(meta.get("dof", 2 if "swimming_speed" in names else 0))
    ncols = 2 if len(names) > 1 else 1
    nrows = (len(names) + 1) // 2
    fig, axes = new_figure(ncols, nrows, size=(10.0, 3.4 * nrows + 0.6), squeeze=False)
    series = []
    for ax, n in zip(axes.ravel(), names):
        y = np.asarray(table.column(n).to_numpy(zero_copy_only=False), float)
        label, factor = quantity_label(n, y, dof)
        ax.plot(omega, y / factor, "o-", ms=3, label=str(meta.get("model", "")).upper())
        ax.set_xlabel("motor rate ω [rad/s]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small")
        series.append(Series(n, omega, y, "model", n))
    for ax in axes.ravel()[len(names) :]:
        ax.set_visible(False)
    fig.suptitle(
        f"{meta.get('model', '')} ({meta.get('coefficients', '')}), {dof} DOF", fontsize="medium"
    )
    return Plot(fig, "curves", "", series, [])


def _bench_omega(table: Any) -> Plot:
    from flagellum.bench import fit_by_tail
    from flagellum.bench.plots import plot_against_omega
    from flagellum.plots import thesis

    quantity = "motor_torque" if "motor_torque" in table.column_names else "propulsive_force"
    fits = fit_by_tail(table, quantity, ("linear",))
    fig, ax = new_figure(size=(8.0, 4.8))
    plot_against_omega(table, quantity, fits, None, ("linear",), ax=ax)
    omega = np.asarray(table.column("omega").to_numpy(zero_copy_only=False), float)
    dense = np.linspace(0.0, float(np.nanmax(omega)) * 1.05, 50)
    for ln in thesis.lines_for(quantity, 0):
        if ln.source.startswith("experiment"):
            ax.plot(dense, ln(dense), ls=":", lw=1.2, label=ln.label)
    label, _ = quantity_label(quantity, [1e-9], 0)
    ax.set_ylabel(label.split(" [")[0] + " [N]")
    ax.set_xlabel("small-system motor rate ω_A [rad/s]")
    ax.legend(loc="best", fontsize="x-small")
    ax.set_title(
        f"Bench {quantity.replace('_', ' ')} against ω, scaled to the small system",
        fontsize="medium",
    )
    return Plot(
        fig,
        "bench_omega",
        "",
        [
            Series(
                quantity,
                omega,
                np.asarray(table.column(quantity).to_numpy(zero_copy_only=False), float),
                "data",
                quantity,
            )
        ],
        [],
    )


def plots_for(
    table: Any,
    kinds: Sequence[str] | None = None,
    *,
    value: str | None = None,
    where: Sequence[str] | Mapping[str, Any] | None = None,
) -> list[Plot]:
    """The figures of a table for the given kinds (default: every kind that fits).

    A sweep gives one map per slice of the axes the map does not draw (:func:`maps.sweep_maps`);
    ``where`` fixes axes, as ``{column: value}`` or ``["column=value", ...]``
    (:func:`maps.parse_where`), and is refused for the other kinds of file."""
    from flagellum.plots import maps, motion

    what = identify(table)
    if where and what != "sweep":
        raise InvalidParameterError(
            f"invalid parameter `where` = {list(where)!r}: selects a slice of a sweep map, and "
            f"this is a {what} file"
        )
    selection: dict[str, Any] | None = None
    if where:
        selection = (
            dict(where) if isinstance(where, Mapping) else maps.parse_where(table, list(where))
        )
    fitting = KINDS[what]
    wanted = list(kinds) if kinds else list(fitting)
    for k in wanted:
        if k not in fitting:
            raise InvalidParameterError(
                f"kind {k!r} does not fit a {what} file: choose from {', '.join(fitting)}"
            )
    out: list[Plot] = []
    for k in wanted:
        if what == "simulation":
            d = motion.run_data(table)
            if k == "trajectory" and not kinds and d.dof == 0:
                continue  # a held body has no path; only an explicit request is an error
            fn = {
                "joints": motion.joint_angles,
                "shape": motion.tail_shape,
                "trajectory": motion.trajectory,
                "forces": motion.forces,
            }[k]
            out.append(fn(d))
        elif what == "branch":
            qs = (value or "propulsive_force", "joint_angles")
            out.append(maps.bifurcation(table, qs))
        elif what == "sweep":
            out.extend(maps.sweep_maps(table, value or "propulsive_force", where=selection))
        elif what == "analytic":
            out.append(_analytic_curves(table))
        else:
            out.append(_bench_omega(table))
    return out


def plot_file(
    path: str | Path,
    output: str | Path,
    kinds: Sequence[str] | None = None,
    *,
    svg: bool = False,
    value: str | None = None,
    where: Sequence[str] | Mapping[str, Any] | None = None,
) -> list[Path]:
    """Draw every fitting kind (or the given ones) of a file into ``output`` as PNG (and SVG).

    Raises
    ------
    InvalidParameterError
        For a file the package did not write, a kind that does not fit it, or a ``where``
        that names no axis or value of the sweep.
    """
    table = load(path)
    stem = Path(path).stem if Path(path).is_file() else Path(path).name
    written: list[Path] = []
    for plot in plots_for(table, kinds, value=value, where=where):
        plot.name = f"{stem}-{plot.name}"
        written.extend(plot.save(output, svg=svg))
    return written
