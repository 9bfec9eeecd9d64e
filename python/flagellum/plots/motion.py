"""Figures of one transient run: joint angles, the tail's shape, the body's path, the forces,
and an animated GIF of the filament forming its helix.

Every function takes a :class:`flagellum.Simulation` or the Arrow table it wrote
(``Simulation.to_arrow()`` / a Parquet file read back).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flagellum._tables import joint_angle_matrix
from flagellum.errors import InvalidParameterError
from flagellum.plots import thesis as _thesis
from flagellum.plots._base import Plot, Series, new_figure, pyplot, quantity_label, si_scale

__all__ = ["RunData", "animate", "forces", "joint_angles", "run_data", "tail_shape", "trajectory"]


@dataclass
class RunData:
    """The arrays of a run (SI, rad), from a Simulation or its table."""

    time: np.ndarray
    joint_angles: np.ndarray
    link_points: np.ndarray
    body_position: np.ndarray
    outputs: dict[str, np.ndarray]
    model: dict[str, Any]
    summary: dict[str, Any]
    status: str

    @property
    def dof(self) -> int:
        return int(self.model.get("dof", 0))

    @property
    def omega(self) -> float:
        return float(self.model.get("drive", {}).get("omega", math.nan))

    @property
    def n_links(self) -> int:
        return int(self.model.get("tail", {}).get("n_links", self.link_points.shape[1] - 2))

    def describe(self) -> str:
        """``8-link revolute tail, 0 DOF, ω = 6.283 rad/s (2.00π)``."""
        tail = self.model.get("tail", {})
        joint = tail.get("joint", "")
        kind = "rigid" if joint == "locked" else joint
        return (
            f"{self.n_links}-link {kind} tail, {self.dof} DOF, ω = {self.omega:.4g} rad/s "
            f"({self.omega / math.pi:.2f}π)"
        )


def run_data(run: Any) -> RunData:
    """A :class:`RunData` from a Simulation, an Arrow table of one or a Parquet path."""
    if isinstance(run, RunData):
        return run
    if hasattr(run, "link_points") and hasattr(run, "summary"):
        return RunData(
            time=np.asarray(run.time),
            joint_angles=np.asarray(run.joint_angles),
            link_points=np.asarray(run.link_points),
            body_position=np.asarray(run.body_position),
            outputs={
                k: np.asarray(getattr(run, k))
                for k in (
                    "propulsive_force",
                    "lateral_force",
                    "motor_torque",
                    "swimming_speed",
                    "body_rotation_rate",
                )
            },
            model=run.model.to_dict(),
            summary=run.summary.to_dict(),
            status=run.status,
        )
    table = run
    if isinstance(run, (str, Path)):
        import pyarrow.parquet as pq

        table = pq.read_table(run)
    meta = json.loads((table.schema.metadata or {}).get(b"flagellum", b"{}"))
    if meta.get("kind") != "simulation":
        raise InvalidParameterError(
            "expected the table of a simulation (schema metadata kind = simulation)"
        )
    cols = table.column_names

    def col(name: str) -> np.ndarray:
        return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)

    joints = joint_angle_matrix(table)
    points = sorted({int(c.split("_")[1]) for c in cols if c.startswith("point_")})
    n = table.num_rows
    lp = np.zeros((n, len(points), 3))
    for p in points:
        for k, axis in enumerate("xyz"):
            lp[:, p, k] = col(f"point_{p}_{axis}")
    return RunData(
        time=col("time"),
        joint_angles=joints,
        link_points=lp,
        body_position=np.stack([col(f"body_position_{a}") for a in "xyz"], axis=1),
        outputs={
            k: col(k)
            for k in (
                "propulsive_force",
                "lateral_force",
                "motor_torque",
                "swimming_speed",
                "body_rotation_rate",
            )
            if k in cols
        },
        model=meta.get("model", {}),
        summary=meta.get("summary", {}),
        status=meta.get("status", ""),
    )


def _design_deflections(d: RunData) -> np.ndarray:
    import flagellum

    tail = d.model.get("tail", {})
    helix = flagellum.Helix(
        float(tail.get("wavelength", 5e-3)),
        float(tail.get("amplitude", 0.5e-3)),
        float(tail.get("filament_radius", 0.06e-3)),
    )
    q = flagellum.design_quantities(helix, n_links=d.n_links)
    return np.array([q.first_joint_deflection] + [q.joint_deflection] * (d.n_links - 1))


def joint_angles(
    run: Any, *, thesis_dof: int | None = None, name: str | None = None, title: str | None = None
) -> Plot:
    """Joint angles [deg] against time with the design deflections (thesis Figs 4.28, 4.37).

    ``thesis_dof`` (0, 2 or 6) adds the steady ADAMS angles of Tables A.2–A.4 as markers at the
    end of the run (they belong to ω = 2π and 8 links).
    """
    d = run_data(run)
    fig, ax = new_figure(size=(8.0, 4.8))
    ang = np.degrees(d.joint_angles)
    nj = ang.shape[1]
    series: list[Series] = []
    cmap = pyplot().get_cmap("viridis")
    design = np.degrees(_design_deflections(d)) if nj == d.n_links else None
    for j in range(nj):
        colour = cmap(j / max(nj - 1, 1))
        ax.plot(d.time, ang[:, j], color=colour, lw=1.3, label=f"joint {j + 1}")
        series.append(
            Series(f"joint {j + 1}", d.time, d.joint_angles[:, j], "model", f"joint_angle_{j + 1}")
        )
    notes: list[str] = []
    if design is not None:
        ax.axhline(design[0], color="k", ls="--", lw=1.0, label=f"design φ₁ = {design[0]:.2f}°")
        ax.axhline(
            design[1], color="k", ls=(0, (5, 2, 1, 2)), lw=1.0, label=f"design φ = {design[1]:.2f}°"
        )
    if thesis_dof is not None and nj == 8:
        vals = _thesis.JOINT_ANGLES_DEG[thesis_dof]
        tt = np.full(8, d.time[-1] * 1.015)
        ax.scatter(
            tt,
            vals,
            marker="<",
            c=[cmap(j / 7) for j in range(8)],
            edgecolors="k",
            linewidths=0.5,
            s=36,
            zorder=5,
            clip_on=False,
            label=f"thesis ADAMS at ω = 2π ({_thesis.JOINT_ANGLE_TABLES[thesis_dof]})",
        )
        series.append(
            Series(
                f"thesis {_thesis.JOINT_ANGLE_TABLES[thesis_dof]}",
                np.arange(1, 9),
                np.radians(vals),
                "thesis",
                "joint_angle",
            )
        )
        final = ang[-1]
        diff = final - np.array(vals)
        notes.append(
            f"final angles [deg]: {' '.join(f'{a:.2f}' for a in final)}; thesis "
            f"{_thesis.JOINT_ANGLE_TABLES[thesis_dof]}: {' '.join(f'{a:.2f}' for a in vals)}; "
            f"mean |difference| {np.mean(np.abs(diff)):.2f}°, max {np.max(np.abs(diff)):.2f}°"
        )
    if design is not None:
        err = np.abs(ang[-1] / design - 1)
        notes.append(
            f"final deviation from the design deflections: mean {100 * err.mean():.1f} %, "
            f"max {100 * err.max():.1f} %"
        )
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("joint angle φ [deg]")
    ax.set_xlim(d.time[0], d.time[-1] * 1.03)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize="x-small", ncol=2)
    ax.set_title(title or f"Joint angles: {d.describe()}", fontsize="medium")
    return Plot(fig, name or "joint_angles", "", series, notes)


def _time_indices(d: RunData, times: Sequence[float] | None) -> list[int]:
    if times is None:
        period = 2 * math.pi / d.omega if d.omega > 0 else d.time[-1] / 10
        wanted = [0.0, 0.5 * period, 1.0 * period, 2.0 * period, d.time[-1]]
    else:
        wanted = list(times)
    idx = sorted({int(np.argmin(np.abs(d.time - t))) for t in wanted})
    return idx


def _equal_3d(ax: Any, points: np.ndarray, min_fraction: float = 0.45) -> None:
    """Equal scales on the three axes (each at least ``min_fraction`` of the longest), few ticks."""
    from matplotlib.ticker import MaxNLocator

    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2
    longest = float((hi - lo).max()) or 1.0
    half = np.maximum((hi - lo) / 2, min_fraction * longest / 2) * 1.05
    for setter, c, h in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, half):
        setter(c - h, c + h)
    ax.set_box_aspect(tuple(half / half.max()))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.tick_params(labelsize="x-small")


def _sphere(ax: Any, centre: np.ndarray, radius: float, factor: float, colour: str = "0.6") -> None:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 18), np.linspace(0, np.pi, 10))
    x = centre[0] + radius * np.cos(u) * np.sin(v)
    y = centre[1] + radius * np.sin(u) * np.sin(v)
    z = centre[2] + radius * np.cos(v)
    ax.plot_wireframe(x / factor, y / factor, z / factor, color=colour, lw=0.4, alpha=0.6)


def tail_shape(
    run: Any,
    times: Sequence[float] | None = None,
    *,
    name: str | None = None,
    title: str | None = None,
    body: bool = True,
) -> Plot:
    """The tail in 3-D at chosen times, and an end view along the motor axis (thesis Figs
    4.25–4.27, 4.35). Default times: the start, ½, 1 and 2 revolutions and the end."""
    d = run_data(run)
    plt = pyplot()
    fig = plt.figure(figsize=(10.0, 4.8), layout="constrained")
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    idx = _time_indices(d, times)
    pts = d.link_points[idx]
    factor, unit = 1e-3, "mm"
    cmap = plt.get_cmap("plasma")
    series: list[Series] = []
    radius = float(d.model.get("body", {}).get("radius", 0.0) or 0.0)
    for k, i in enumerate(idx):
        colour = cmap(0.85 * k / max(len(idx) - 1, 1))
        p = d.link_points[i] / factor
        label = f"t = {d.time[i]:.2f} s ({d.time[i] * d.omega / (2 * math.pi):.1f} rev)"
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], "o-", color=colour, ms=2.5, lw=1.6, label=label)
        ax2.plot(p[:, 0], p[:, 1], "o-", color=colour, ms=2.5, lw=1.4, label=label)
        series.append(
            Series(label, np.arange(p.shape[0]), d.link_points[i].ravel(), "model", "link_points")
        )
    if body and radius > 0:
        _sphere(ax3, d.body_position[idx[-1]], radius, factor)
        circle = plt.Circle(
            (d.body_position[idx[-1], 0] / factor, d.body_position[idx[-1], 1] / factor),
            radius / factor,
            color="0.6",
            fill=False,
            lw=0.8,
            ls="--",
        )
        ax2.add_patch(circle)
    allp = pts.reshape(-1, 3) / factor
    zmin, zmax = float(allp[:, 2].min()), float(allp[:, 2].max())
    base = d.link_points[idx[-1], 0] / factor
    ax3.plot(
        [base[0], base[0]],
        [base[1], base[1]],
        [min(zmin, base[2] - radius / factor), zmax],
        color="0.5",
        ls=":",
        lw=1.0,
        label="motor axis",
    )
    _equal_3d(ax3, allp)
    ax3.set_xlabel(f"x [{unit}]")
    ax3.set_ylabel(f"y [{unit}]")
    ax3.set_zlabel(f"z [{unit}]")
    ax3.view_init(elev=18, azim=-60)
    ax2.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize="x-small")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel(f"x [{unit}]")
    ax2.set_ylabel(f"y [{unit}]")
    ax2.set_title("end view along the motor axis z", fontsize="small")
    ax2.grid(True, alpha=0.3)
    fig.suptitle(title or f"Tail shape: {d.describe()}", fontsize="medium")
    return Plot(fig, name or "tail_shape", "", series, [])


def trajectory(run: Any, *, name: str | None = None, title: str | None = None) -> Plot:
    """Top view (x–y) and side view (y–z) of the body's path (thesis Fig. 4.36). Needs a run
    whose body moves (2 or 6 DOF)."""
    d = run_data(run)
    pos = d.body_position
    travel = float(np.max(np.linalg.norm(pos - pos[0], axis=1)))
    if d.dof == 0 or travel == 0.0:
        raise InvalidParameterError(
            "kind 'trajectory' does not fit this run: the body is held (0 DOF) and does not move"
        )
    factor, unit = si_scale(pos - pos[0], "m")
    fig, (a1, a2) = new_figure(2, 1, size=(10.0, 4.6))
    p = pos / factor
    cmap = pyplot().get_cmap("viridis")
    for ax, (i, j), view in ((a1, (0, 1), "top view (x–y)"), (a2, (1, 2), "side view (y–z)")):
        sc = ax.scatter(p[:, i], p[:, j], c=d.time, cmap=cmap, s=6)
        ax.plot(p[:, i], p[:, j], color="0.7", lw=0.6, zorder=0)
        ax.plot(p[0, i], p[0, j], "ks", ms=6, label="start")
        ax.plot(p[-1, i], p[-1, j], "r^", ms=7, label="end")
        ax.set_xlabel(f"{'xyz'[i]} [{unit}]")
        ax.set_ylabel(f"{'xyz'[j]} [{unit}]")
        ax.set_title(view, fontsize="small")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small")
    fig.colorbar(sc, ax=[a1, a2], label="time t [s]", shrink=0.85)
    fig.suptitle(title or f"Body trajectory: {d.describe()}", fontsize="medium")
    disp = pos[-1] - pos[0]
    notes = [
        f"net displacement ({', '.join(f'{v / factor:.3g}' for v in disp)}) {unit} over "
        f"{d.time[-1]:.3g} s"
    ]
    series = [Series("body position", d.time, pos.ravel(), "model", "body_position")]
    return Plot(fig, name or "trajectory", "", series, notes)


def forces(run: Any, *, name: str | None = None, title: str | None = None) -> Plot:
    """Propulsive force, motor torque (and at 2/6 DOF swimming speed, body rotation) against time."""
    d = run_data(run)
    names = ["propulsive_force", "motor_torque"]
    if d.dof != 0:
        names += ["swimming_speed", "body_rotation_rate"]
    names = [n for n in names if n in d.outputs]
    fig, axes = new_figure(1, len(names), size=(8.0, 2.0 + 1.5 * len(names)), sharex=True)
    axes = np.atleast_1d(axes)
    series = []
    for ax, n in zip(axes, names):
        y = d.outputs[n]
        label, factor = quantity_label(n, y, d.dof)
        ax.plot(d.time, y / factor, color="C0", lw=1.2)
        s = d.summary.get(n)
        if isinstance(s, (int, float)) and math.isfinite(s):
            ax.axhline(
                s / factor, color="C3", ls="--", lw=1.0, label="mean over the last revolution"
            )
            ax.legend(loc="best", fontsize="x-small")
        ax.set_ylabel(label, fontsize="small")
        ax.grid(True, alpha=0.3)
        series.append(Series(n, d.time, y, "model", n))
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(title or f"Forces: {d.describe()}", fontsize="medium")
    return Plot(fig, name or "forces", "", series, [])


def animate(
    run: Any, output: str | Path, *, frames: int = 60, fps: int = 15, dpi: int = 80
) -> Path:
    """An animated GIF of the tail from the start of the run to its end (PillowWriter)."""
    from matplotlib.animation import PillowWriter

    d = run_data(run)
    plt = pyplot()
    out = Path(output)
    if out.suffix.lower() != ".gif":
        raise InvalidParameterError(
            f"invalid parameter `output` = {str(out)!r}: expected a .gif file"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    n = d.time.size
    idx = np.unique(np.linspace(0, n - 1, max(2, min(frames, n))).round().astype(int))
    factor = 1e-3
    allp = d.link_points.reshape(-1, 3) / factor
    fig = plt.figure(figsize=(5.0, 5.0))
    ax = fig.add_subplot(projection="3d")
    _equal_3d(ax, allp)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.view_init(elev=18, azim=-60)
    (line,) = ax.plot([], [], [], "o-", color="C3", ms=3, lw=2)
    (trace,) = ax.plot([], [], [], "-", color="0.7", lw=0.8)
    text = ax.set_title("", fontsize="small")
    tips: list[np.ndarray] = []
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(out), dpi):
        for i in idx:
            p = d.link_points[i] / factor
            line.set_data_3d(p[:, 0], p[:, 1], p[:, 2])
            tips.append(p[-1])
            tp = np.array(tips)
            trace.set_data_3d(tp[:, 0], tp[:, 1], tp[:, 2])
            text.set_text(f"{d.describe()}\nt = {d.time[i]:.2f} s")
            writer.grab_frame()
    plt.close(fig)
    return out
