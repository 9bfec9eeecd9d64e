"""Figures of datasets: heat maps (small multiples) of a sweep, bifurcation diagrams of a branch."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from flagellum.errors import InvalidParameterError
from flagellum.plots._base import Plot, Series, new_figure, pyplot, quantity_label

__all__ = ["bifurcation", "sweep_map", "table_metadata"]


def table_metadata(table: Any) -> dict[str, Any]:
    """The ``flagellum`` schema metadata of an Arrow table ({} when absent or unreadable)."""
    raw = (table.schema.metadata or {}).get(b"flagellum")
    if not raw:
        return {}
    try:
        meta = json.loads(raw)
    except ValueError:
        return {}
    return meta if isinstance(meta, dict) else {}


def _column(table: Any, name: str) -> np.ndarray:
    return np.asarray(table.column(name).to_pylist(), dtype=object)


def _axis_label(col: str) -> str:
    label, _ = quantity_label(col, [1.0])
    return label


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def sweep_map(
    table: Any,
    value: str = "propulsive_force",
    *,
    x: str | None = None,
    y: str | None = None,
    facet: str | None = None,
    where: dict[str, Any] | None = None,
    name: str | None = None,
    title: str | None = None,
    max_panels: int = 12,
) -> Plot:
    """A heat map of ``value`` over two axes of a sweep dataset, one panel per value of a third
    axis (small multiples); failed points (status other than ``ok``) are marked ×.

    Parameters
    ----------
    table : pyarrow.Table
        A sweep dataset (``flagellum.read(path)``).
    value : str
        Output column to colour by.
    x, y, facet : str, optional
        Axis columns (e.g. ``tail_taper``); default: the first varied axes in grid order.
    where : dict, optional
        Fixed values of the remaining axes (default: their first value).
    """
    from flagellum.grid import column_name

    meta = table_metadata(table)
    if meta.get("kind") != "sweep":
        raise InvalidParameterError(
            "kind 'map' needs a sweep dataset (schema metadata kind = sweep)"
        )
    if value not in table.column_names:
        outputs = [
            c
            for c in (
                "propulsive_force",
                "motor_torque",
                "swimming_speed",
                "body_rotation_rate",
                "efficiency",
                "helix_error",
                "lateral_force",
            )
            if c in table.column_names
        ]
        raise InvalidParameterError(
            f"invalid parameter `value` = {value!r}: this sweep has no such column; outputs: {', '.join(outputs)}"
        )
    axes = [column_name(p) for p in meta.get("axes", [])]
    varied = [a for a in axes if a in table.column_names and len(set(_column(table, a))) > 1]
    chosen = [c for c in (x, y, facet) if c is not None]
    for c in chosen:
        if c not in table.column_names:
            raise InvalidParameterError(
                f"invalid parameter `axis` = {c!r}: axes of this sweep: {', '.join(varied)}"
            )
    rest = [a for a in varied if a not in chosen]
    x = x or (rest.pop(0) if rest else None)
    if x is None:
        raise InvalidParameterError("kind 'map' needs a sweep with at least one varied axis")
    y = y or (rest.pop(0) if rest else None)
    facet = facet or (rest.pop(0) if rest else None)
    fixed = {
        a: (where or {}).get(a, sorted(set(_column(table, a)), key=_sort_key)[0]) for a in rest
    }
    status = (
        _column(table, "status")
        if "status" in table.column_names
        else np.array(["ok"] * table.num_rows, dtype=object)
    )
    vals = np.asarray(table.column(value).to_numpy(zero_copy_only=False), dtype=float)
    keep = np.ones(table.num_rows, dtype=bool)
    for a, v in fixed.items():
        keep &= _column(table, a) == v
    xs = sorted(set(_column(table, x)[keep]), key=_sort_key)
    ys = sorted(set(_column(table, y)[keep]), key=_sort_key) if y else [None]
    fs = sorted(set(_column(table, facet)[keep]), key=_sort_key)[:max_panels] if facet else [None]
    dof = meta.get("dof")
    label, factor = quantity_label(
        value, vals[keep & (status == "ok")] if np.any(keep & (status == "ok")) else vals, dof
    )
    finite = vals[keep & np.isfinite(vals)] / factor
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    ncols = min(len(fs), 4)
    nrows = math.ceil(len(fs) / ncols)
    fig, axs = new_figure(ncols, nrows, size=(3.4 * ncols + 1.2, 2.9 * nrows + 0.8), squeeze=False)
    plt = pyplot()
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")
    xcol, ycol = _column(table, x), (_column(table, y) if y else None)
    fcol = _column(table, facet) if facet else None
    mesh = None
    failed_total = 0
    series: list[Series] = []
    for k, fv in enumerate(fs):
        ax = axs[k // ncols][k % ncols]
        grid = np.full((len(ys), len(xs)), np.nan)
        bad = np.zeros_like(grid, dtype=bool)
        sel = keep & ((fcol == fv) if facet else True)
        for r in np.nonzero(sel)[0]:
            i = xs.index(xcol[r])
            j = ys.index(ycol[r]) if y else 0
            grid[j, i] = vals[r] / factor
            bad[j, i] = status[r] != "ok"
        grid[bad] = np.nan
        mesh = ax.pcolormesh(
            np.arange(len(xs) + 1) - 0.5,
            np.arange(len(ys) + 1) - 0.5,
            np.ma.masked_invalid(grid),
            cmap=cmap,
            vmin=vmin,
            vmax=vmax,
            shading="flat",
        )
        jj, ii = np.nonzero(bad)
        failed_total += int(bad.sum())
        if ii.size:
            ax.plot(ii, jj, "x", color="C3", ms=7, mew=1.8, label="failed")
        ax.set_xticks(
            range(len(xs)),
            [_fmt(v) for v in xs],
            fontsize="x-small",
            rotation=45 if len(xs) > 6 else 0,
        )
        ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys] if y else [""], fontsize="x-small")
        ax.set_xlabel(_axis_label(x), fontsize="small")
        if y:
            ax.set_ylabel(_axis_label(y), fontsize="small")
        if facet:
            ax.set_title(f"{_axis_label(facet).split(' [')[0]} = {_fmt(fv)}", fontsize="small")
        series.append(
            Series(
                f"{facet}={_fmt(fv)}" if facet else value,
                np.array(xs, dtype=object),
                grid.ravel() * factor,
                "data",
                value,
            )
        )
    for k in range(len(fs), nrows * ncols):
        axs[k // ncols][k % ncols].set_visible(False)
    fig.colorbar(mesh, ax=axs, label=label, shrink=0.9)
    if failed_total:
        from matplotlib.lines import Line2D

        # a proxy handle: the marked points may sit in any panel
        marker = Line2D([], [], marker="x", linestyle="", color="C3", ms=7, mew=1.8, label="failed")
        axs[0][0].legend(handles=[marker], loc="upper right", fontsize="x-small")
    extra = ", ".join(f"{a} = {_fmt(v)}" for a, v in fixed.items())
    base = meta.get("base") or "sweep"
    fig.suptitle(
        title
        or f"{label.split(' [')[0]}: {base}, {meta.get('mode', '')} mode, {dof} DOF"
        + (f" ({extra})" if extra else ""),
        fontsize="medium",
    )
    notes = [f"{failed_total} failed points marked ×"] if failed_total else []
    return Plot(fig, name or f"map_{value}", "", series, notes)


def _sort_key(v: Any) -> tuple[int, Any]:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return (0, v)
    return (1, str(v))


def _runs(mask: np.ndarray) -> list[tuple[int, int, bool]]:
    """Contiguous runs (start, stop inclusive, value) of a boolean array."""
    out = []
    start = 0
    for i in range(1, mask.size + 1):
        if i == mask.size or mask[i] != mask[start]:
            out.append((start, i - 1, bool(mask[start])))
            start = i
    return out


def bifurcation(
    branch: Any,
    quantities: Sequence[str] = ("propulsive_force", "joint_angles"),
    *,
    name: str | None = None,
    title: str | None = None,
) -> Plot:
    """A bifurcation diagram: outputs against the continuation parameter, stable branches solid,
    unstable dashed, folds marked ◆.

    ``branch`` is a :class:`flagellum.Branch` or its Arrow table. ``joint_angles`` in
    ``quantities`` draws every joint angle [deg] in one panel.
    """
    table = (
        branch.to_arrow()
        if hasattr(branch, "to_arrow") and not hasattr(branch, "schema")
        else branch
    )
    meta = table_metadata(table)
    if meta.get("kind") != "branch":
        raise InvalidParameterError(
            "kind 'bifurcation' needs a continuation branch (schema metadata kind = branch)"
        )
    param = str(meta.get("parameter", ""))
    pcol = param.replace(".", "_")
    if pcol not in table.column_names:
        raise InvalidParameterError(f"branch table has no column {pcol!r} for its parameter")
    p = np.asarray(table.column(pcol).to_numpy(zero_copy_only=False), dtype=float)
    stable = np.asarray(table.column("stable").to_pylist(), dtype=bool)
    fold = np.asarray(table.column("fold").to_pylist(), dtype=bool)
    joints = sorted(
        (c for c in table.column_names if c.startswith("joint_angle_")),
        key=lambda c: int(c.rsplit("_", 1)[1]),
    )
    panels = []
    for q in quantities:
        if q == "joint_angles":
            if joints:
                panels.append(q)
        elif q in table.column_names:
            panels.append(q)
        else:
            raise InvalidParameterError(
                f"invalid parameter `quantity` = {q!r}: not a column of this branch"
            )
    dof = meta.get("model", {}).get("dof")
    fig, axes = new_figure(len(panels), 1, size=(5.0 * len(panels) + 1.0, 4.4), squeeze=False)
    plt = pyplot()
    cmap = plt.get_cmap("viridis")
    series: list[Series] = []
    for ax, q in zip(axes[0], panels):
        if q == "joint_angles":
            ys = [
                (
                    c,
                    np.degrees(np.asarray(table.column(c).to_numpy(zero_copy_only=False), float)),
                    cmap(k / max(len(joints) - 1, 1)),
                )
                for k, c in enumerate(joints)
            ]
            ax.set_ylabel("joint angle φ [deg]")
        else:
            raw = np.asarray(table.column(q).to_numpy(zero_copy_only=False), float)
            label, factor = quantity_label(q, raw, dof)
            ys = [(q, raw / factor, "C0")]
            ax.set_ylabel(label)
        for k, (c, y, colour) in enumerate(ys):
            for a, b, st in _runs(stable):
                lo, hi = max(a - 1, 0) if not st else a, b
                ax.plot(
                    p[lo : hi + 1],
                    y[lo : hi + 1],
                    color=colour,
                    lw=1.6 if st else 1.2,
                    ls="-" if st else "--",
                    label=("stable" if st else "unstable")
                    if k == 0 and (a, b, st) == next(r for r in _runs(stable) if r[2] == st)
                    else None,
                )
            if fold.any():
                ax.plot(p[fold], y[fold], "D", color="k", ms=5, label="fold" if k == 0 else None)
            series.append(Series(c, p, y, "model", c))
        ax.set_xlabel(_axis_label(pcol))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small")
    folds = meta.get("folds", [])
    model = meta.get("model", {})
    omega = model.get("drive", {}).get("omega")
    fig.suptitle(
        title
        or f"Continuation in {param}: {model.get('tail', {}).get('n_links', '?')}-link tail, "
        f"{dof} DOF"
        + (f", ω = {omega:.4g} rad/s" if param != "drive.omega" and omega else "")
        + f"; {len(folds)} fold(s)",
        fontsize="medium",
    )
    notes = [
        f"{int(stable.sum())} of {stable.size} points stable; folds at {param} = "
        + (", ".join(f"{f:.4g}" for f in folds) if folds else "none")
        + f"; branch end: {meta.get('end', '?')}"
    ]
    return Plot(fig, name or "bifurcation", "", series, notes)
