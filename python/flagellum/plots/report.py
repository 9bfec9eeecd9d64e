"""``flagellum report``: the thesis's figure set from presets, in one go, with an ``index.html``.

Each entry of :data:`FIGURES` names the thesis figures it reproduces and builds a
:class:`~flagellum.plots.Plot`; :func:`report` draws them all, writes ``NAME.png`` (``.svg``),
``NAME.csv`` (the numbers behind every curve, SI) and an ``index.html`` with captions and a table
per figure: the least-squares slope per ω/π of every curve (the thesis fits in ω/π) and its value
at ω = 2π, against the thesis's line.
"""

from __future__ import annotations

import html
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flagellum.errors import ValidityWarning
from flagellum.plots import thesis as _thesis
from flagellum.plots._base import Plot, fit_through_zero, quantity_label

__all__ = ["FIGURES", "FigureSpec", "report"]

_PAIRS = [
    ("propulsive_force", 0),
    ("motor_torque", 0),
    ("swimming_speed", 2),
    ("body_rotation_rate", 2),
    ("propulsive_force", 2),
    ("motor_torque", 2),
]
_NAMES = {
    "propulsive_force": "propulsive force",
    "motor_torque": "motor torque",
    "swimming_speed": "swimming speed",
    "body_rotation_rate": "body rotation rate",
}


@dataclass(frozen=True)
class FigureSpec:
    """One figure of the report: a file stem, the thesis figures, a caption and a builder."""

    name: str
    thesis: str
    caption: str
    build: Callable[[_Context], Plot]


class _Context:
    """Runs shared between figures (computed once)."""

    def __init__(self, quick: bool) -> None:
        self.quick = quick
        self.omega = np.linspace(math.pi / 2, 7 * math.pi, 7 if quick else 14)
        self.bench_omega = np.linspace(math.pi, 7 * math.pi, 4 if quick else 7)
        self._runs: dict[Any, Any] = {}

    def run(self, preset: str, dof: int, revolutions: float = 10.0) -> Any:
        import flagellum

        key = (preset, dof, revolutions)
        if key not in self._runs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ValidityWarning)
                self._runs[key] = flagellum.simulate(
                    preset, dof=dof, omega=2 * math.pi, revolutions=revolutions
                )
        return self._runs[key]


def _curve_spec(fig: str, quantity: str, dof: int, group: str) -> FigureSpec:
    from flagellum.plots.curves import curves

    what = f"{_NAMES[quantity]}, {dof} DOF"
    if group == "analytic":

        def build(c: _Context) -> Plot:
            return curves(
                quantity,
                dof,
                c.omega,
                analytic=("rft", "lighthill"),
                thesis=("RFT",),
                title=f"Fig. {fig}: {what}, analytic models, reference helix in water",
            )

        caption = (
            f"{what.capitalize()} of the rigid reference helix from the package's RFT "
            "(Lighthill coefficients) and Lighthill's helical-Stokeslet model, with the "
            "thesis's RFT result (§4.1.3) dotted."
        )
    elif group == "rigid":

        def build(c: _Context) -> Plot:
            return curves(
                quantity,
                dof,
                c.omega,
                analytic=("rft", "lighthill"),
                presets=("thesis-rigid",),
                thesis=("ADAMS rigid", "RFT"),
                title=f"Fig. {fig}: {what}, preset thesis-rigid (lumped 8-link rigid tail)",
            )

        caption = (
            f"{what.capitalize()} of the lumped-link rigid tail (preset thesis-rigid: Cox "
            "centroid drag like ADAMS; steady solver) against the analytic models; dashed: the "
            "thesis's ADAMS rigid tail (slope from the percentages of §4.2.3, SPEC §10), dotted: "
            "the thesis's RFT."
        )
    else:

        def build(c: _Context) -> Plot:
            return curves(
                quantity,
                dof,
                c.omega,
                analytic=("rft",),
                presets=("thesis-flex", "thesis-rigid"),
                thesis=("ADAMS flexible", "ADAMS rigid"),
                title=f"Fig. {fig}: {what}, preset thesis-flex vs thesis-rigid",
            )

        caption = (
            f"{what.capitalize()} of the flexible tail (preset thesis-flex: odd-power joints of "
            "Table 4.1, steady state) next to the rigid tail and RFT; dashed: the thesis's ADAMS "
            "flexible-tail fit (Table A.5) and ADAMS rigid tail."
        )
    major, minor = fig.split(".")
    return FigureSpec(
        f"fig{major}_{int(minor):02d}_{quantity}_{dof}dof", f"Fig. {fig}", caption, build
    )


def _six_dof_spec(fig: str, quantity: str) -> FigureSpec:
    from flagellum.plots.curves import curves

    def build(c: _Context) -> Plot:
        lines = _thesis.lines_for(quantity, 6) + _thesis.lines_for(quantity, 2, ("ADAMS flexible",))
        return curves(
            quantity,
            6,
            c.omega,
            analytic=("rft",),
            presets=(("thesis-flex", 6), ("thesis-flex", 2), ("thesis-rigid", 2)),
            thesis=lines,
            title=f"Fig. {fig}: {_NAMES[quantity]}, free body (6 DOF), preset thesis-flex",
        )

    caption = (
        f"{_NAMES[quantity].capitalize()} of the flexible tail on a free body (6 DOF, steady "
        "state in the frame turning with the tail) next to 2 DOF and RFT; dashed: the thesis's "
        "6 DOF and 2 DOF flexible-tail fits (Table A.5)."
    )
    return FigureSpec(f"fig{fig.replace('.', '_')}_{quantity}_6dof", f"Fig. {fig}", caption, build)


def _bench_spec(fig: str) -> FigureSpec:
    from flagellum.plots.curves import curves

    if fig == "5.15":

        def build(c: _Context) -> Plot:
            return curves(
                "propulsive_force",
                0,
                c.bench_omega,
                analytic=("rft",),
                presets=("bench-rigid", "bench-flex-cyl", "bench-flex-rec"),
                thesis=(
                    "experiment rigid",
                    "experiment Flex Tail: Cyl",
                    "experiment Flex Tail: Rec",
                    "ADAMS rigid",
                ),
                title="Fig. 5.15: propulsive force, 0 DOF, bench presets scaled to the small system",
            )

        caption = (
            "Thrust of the three 20× bench tails (presets bench-rigid, bench-flex-cyl, "
            "bench-flex-rec: Shell Tellus 100, container walls, gravity; transient runs) "
            "converted to the small system by similitude (thesis §5.1), against the "
            "thesis's experimental fits (Table B.1) and RFT."
        )
        return FigureSpec("fig5_15_bench_thrust", "Fig. 5.15", caption, build)

    def build2(c: _Context) -> Plot:
        return curves(
            "propulsive_force",
            0,
            c.bench_omega,
            analytic=(),
            presets=("bench-flex-rec", "bench-rigid"),
            thesis=("experiment Flex Tail: Rec", "experiment rigid"),
            title="Fig. 5.21: propulsive force, 0 DOF, constant-stiffness filament (bench-flex-rec)",
        )

    caption = (
        "The thesis's second ADAMS model (constant stiffness k = EI/L, gravity) corresponds to "
        "preset bench-flex-rec; its thrust, scaled to the small system, against the "
        "experimental fits of the rectangular and rigid tails (Table B.1). The thesis "
        "considers its own model invalid above ω = 4π."
    )
    return FigureSpec("fig5_21_bench_rec_thrust", "Fig. 5.21", caption, build2)


def _motion_specs() -> list[FigureSpec]:
    from flagellum.plots import motion

    def shapes(c: _Context) -> Plot:
        run = c.run("thesis-flex", 0)
        return motion.tail_shape(
            run,
            [0.0, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0],
            name="fig4_25_tail_shape_0dof",
            title="Figs 4.25–4.27: thesis-flex, 0 DOF, ω = 2π rad/s, from the straight start",
        )

    def joints(dof: int, fig: str) -> Callable[[_Context], Plot]:
        def build(c: _Context) -> Plot:
            run = c.run("thesis-flex", dof)
            return motion.joint_angles(
                run,
                thesis_dof=dof,
                title=f"Fig. {fig}: joint angles, thesis-flex, {dof} DOF, ω = 2π rad/s",
            )

        return build

    def shapes6(c: _Context) -> Plot:
        run = c.run("thesis-flex", 6)
        return motion.tail_shape(
            run, [0.0, 10.0], title="Fig. 4.35: thesis-flex, free body (6 DOF), t = 0 and 10 s"
        )

    def path6(c: _Context) -> Plot:
        return motion.trajectory(
            c.run("thesis-flex", 6),
            title="Fig. 4.36: body trajectory over 10 s, thesis-flex, 6 DOF, ω = 2π rad/s",
        )

    return [
        FigureSpec(
            "fig4_25_tail_shape_0dof",
            "Figs 4.25–4.27",
            "The flexible tail curling from its straight start into a helix, body held, ω = 2π "
            "rad/s (0 to 10 revolutions); right: the same shapes seen along the motor axis.",
            shapes,
        ),
        FigureSpec(
            "fig4_28_joint_angles_0dof",
            "Fig. 4.28",
            "Joint angles of the flexible tail against time at 0 DOF, ω = 2π rad/s, with the "
            "design deflections (dashed) and the thesis's steady ADAMS angles (Table A.2, ◀).",
            joints(0, "4.28"),
        ),
        FigureSpec(
            "figA_3_joint_angles_2dof",
            "Table A.3 (2 DOF, no figure in the thesis)",
            "Joint angles at 2 DOF, ω = 2π rad/s, against the design and Table A.3.",
            joints(2, "A.3"),
        ),
        FigureSpec(
            "fig4_35_tail_shape_6dof",
            "Fig. 4.35",
            "The free-swimming (6 DOF) model at t = 0 and t = 10 s, ω = 2π rad/s.",
            shapes6,
        ),
        FigureSpec(
            "fig4_36_trajectory_6dof",
            "Fig. 4.36",
            "Top and side view of the body's path over 10 s at 6 DOF: it is pulled toward the "
            "tail and travels along a helix about its mean direction.",
            path6,
        ),
        FigureSpec(
            "fig4_37_joint_angles_6dof",
            "Fig. 4.37",
            "Joint angles at 6 DOF, ω = 2π rad/s, with the design deflections and Table A.4.",
            joints(6, "4.37"),
        ),
    ]


def _extra_specs() -> list[FigureSpec]:
    from flagellum.plots import maps

    def branch(c: _Context) -> Plot:
        import flagellum

        m = flagellum.Model.preset("thesis-flex").replace(
            {"tail.stiffness": {"kind": "linear", "k": [2e-11] * 8}}
        )
        b = flagellum.continuation(
            m, param="drive.omega", start=1.0, stop=22.0, dof=0, max_points=1000
        )
        return maps.bifurcation(
            b,
            name="extra_bifurcation_soft_linear",
            title="Continuation in ω: thesis-flex with soft linear joints k = 2e-11 N·m/rad, 0 DOF",
        )

    def sweep(c: _Context) -> Plot:
        import tempfile

        import flagellum

        text = (
            'base = "thesis-flex"\nmode = "steady"\ndof = 0\n[axes]\n'
            '"tail.taper" = { start = -0.5, stop = 0.5, num = 5 }\n'
            '"tail.n_links" = [8, 12, 16]\n"drive.omega" = [6.283, 15.71]\n'
        )
        grid = flagellum.Grid.from_toml_text(text)
        with tempfile.TemporaryDirectory() as tmp:
            flagellum.sweep(grid, Path(tmp) / "taper", progress=False)
            table = flagellum.read(Path(tmp) / "taper")
        return maps.sweep_map(
            table,
            "propulsive_force",
            x="tail_taper",
            y="tail_n_links",
            facet="drive_omega",
            name="extra_sweep_taper_links",
            title="Sweep: propulsive force of thesis-flex, taper × N × ω (steady, 0 DOF)",
        )

    return [
        FigureSpec(
            "extra_bifurcation_soft_linear",
            "(beyond the thesis)",
            "Bifurcation diagram: the 0 DOF steady state of the flexible tail with soft linear "
            "joints (k = 2e-11 N·m/rad instead of the odd-power law) followed in ω by "
            "pseudo-arclength continuation; stable solid, unstable dashed, folds ◆. With the "
            "thesis's odd-power joints the branch has no fold up to 7π.",
            branch,
        ),
        FigureSpec(
            "extra_sweep_taper_links",
            "(beyond the thesis; §6 open question)",
            "Heat maps from a sweep dataset: thrust of the flexible tail over taper × number of "
            "links at two rates; failed points would be marked ×.",
            sweep,
        ),
    ]


def _all_figures() -> list[FigureSpec]:
    figs: list[FigureSpec] = []
    for group, first in (("analytic", 5), ("rigid", 19), ("flex", 29)):
        for k, (q, dof) in enumerate(_PAIRS):
            figs.append(_curve_spec(f"4.{first + k}", q, dof, group))
    for k, q in enumerate(
        ("swimming_speed", "body_rotation_rate", "propulsive_force", "motor_torque")
    ):
        figs.append(_six_dof_spec(f"4.{38 + k}", q))
    figs += _motion_specs()
    figs += [_bench_spec("5.15"), _bench_spec("5.21")]
    figs += _extra_specs()
    return figs


FIGURES: list[FigureSpec] = _all_figures()
"""Every figure :func:`report` writes, in order."""


def _fmt(v: float) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.3g}"


def _numbers_table(plot: Plot) -> str:
    curves = [s for s in plot.series if s.quantity in _NAMES and s.x.dtype != object]
    if not curves or not any(s.kind == "thesis" for s in curves):
        return ""
    q = curves[0].quantity
    dof = (
        0
        if "F_R0" in plot.figure.axes[0].get_ylabel() or "M_R0" in plot.figure.axes[0].get_ylabel()
        else 2
    )
    unit = quantity_label(q, [c.y for c in curves][0], dof)[0].split("[")[-1].rstrip("]")
    _, factor = quantity_label(q, np.concatenate([c.y for c in curves]), dof)
    ref = next((s for s in curves if s.kind == "thesis"), None)
    ref_slope = fit_through_zero(ref.x, ref.y) if ref is not None else math.nan
    rows = []
    for s in curves:
        slope = fit_through_zero(s.x, s.y)
        at = float(np.interp(2 * math.pi, s.x, s.y)) if np.isfinite(s.y).any() else math.nan
        diff = (
            100 * (slope / ref_slope - 1)
            if ref is not None and s is not ref and ref_slope
            else math.nan
        )
        rows.append(
            f"<tr><td>{html.escape(s.label)}</td><td>{html.escape(s.kind)}</td>"
            f"<td>{_fmt(slope / factor)}</td><td>{_fmt(at / factor)}</td>"
            f"<td>{'' if not math.isfinite(diff) else f'{diff:+.1f} %'}</td>"
            f"<td>{html.escape(s.note)}</td></tr>"
        )
    head = (
        f"<tr><th>curve</th><th>kind</th><th>slope per ω/π [{html.escape(unit)}]</th>"
        f"<th>at ω = 2π [{html.escape(unit)}]</th><th>slope vs {html.escape(ref.label) if ref else '–'}</th>"
        "<th>note</th></tr>"
    )
    return f"<table>{head}{''.join(rows)}</table>"


_CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222}
figure{margin:2em 0;border-top:1px solid #ccc;padding-top:1em}img{max-width:100%}
table{border-collapse:collapse;font-size:0.85em;margin-top:0.5em}td,th{border:1px solid #ddd;padding:2px 6px}
th{background:#f4f4f4}figcaption{margin:0.4em 0}.thesis{color:#555}code{background:#f4f4f4}"""


def report(
    output: str | Path,
    *,
    svg: bool = False,
    quick: bool = False,
    gif: bool = True,
    only: list[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Draw :data:`FIGURES` into ``output`` with ``index.html``.

    Parameters
    ----------
    svg : bool
        Also write SVG files.
    quick : bool
        Fewer ω points (7 instead of 14, 4 instead of 7 for the bench presets), for tests.
    gif : bool
        Also write ``helix-formation.gif`` (the 0 DOF run as an animation).
    only : list of str, optional
        Names of the figures to draw (default all).
    progress : callable, optional
        Called with one line per figure as it is finished, e.g.
        ``[3/40] fig4_07_swimming_speed_2dof: 0.4 s`` (``failed: ...`` for one that failed).

    Returns
    -------
    dict
        ``figures`` (name → list of files), ``index`` (path), ``failed`` (name → message),
        ``wall_time`` [s].
    """
    from flagellum.plots import motion

    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    ctx = _Context(quick)
    written: dict[str, list[str]] = {}
    failed: dict[str, str] = {}
    sections: list[str] = []
    specs = [f for f in FIGURES if only is None or f.name in only]
    total = len(specs) + (1 if gif and only is None else 0)

    def tell(k: int, name: str, since: float, failure: str = "") -> None:
        if progress is not None:
            took = time.perf_counter() - since
            progress(
                f"[{k}/{total}] {name}: " + (f"failed: {failure}" if failure else f"{took:.1f} s")
            )

    for k, spec in enumerate(specs, start=1):
        t_fig = time.perf_counter()
        try:
            plot = spec.build(ctx)
        except Exception as err:  # keep going; the report says what failed
            failed[spec.name] = f"{type(err).__name__}: {err}"
            tell(k, spec.name, t_fig, failed[spec.name])
            sections.append(
                f"<figure id='{spec.name}'><h3>{html.escape(spec.thesis)}</h3>"
                f"<p><b>failed:</b> {html.escape(failed[spec.name])}</p></figure>"
            )
            continue
        plot.name = spec.name
        plot.caption = spec.caption
        table = _numbers_table(plot)
        csv_path = plot.write_csv(out / f"{spec.name}.csv")
        files = [str(p) for p in plot.save(out, svg=svg)] + [str(csv_path)]
        written[spec.name] = files
        notes = "".join(f"<li>{html.escape(n)}</li>" for n in plot.notes)
        sections.append(
            f"<figure id='{spec.name}'><h3>{html.escape(spec.thesis)}: <code>{spec.name}</code></h3>"
            f"<img src='{spec.name}.png' alt='{html.escape(spec.caption)}'>"
            f"<figcaption>{html.escape(spec.caption)}</figcaption>{table}"
            + (f"<ul>{notes}</ul>" if notes else "")
            + f"<p class='thesis'>numbers: <a href='{spec.name}.csv'>{spec.name}.csv</a> (SI)</p></figure>"
        )
        tell(k, spec.name, t_fig)
    if gif and only is None:
        t_fig = time.perf_counter()
        path = motion.animate(
            ctx.run("thesis-flex", 0), out / "helix-formation.gif", frames=24 if quick else 60
        )
        written["helix-formation"] = [str(path)]
        sections.append(
            "<figure id='helix-formation'><h3>Animation</h3>"
            "<img src='helix-formation.gif' alt='the filament forming its helix'>"
            "<figcaption>thesis-flex, 0 DOF, ω = 2π rad/s: the filament forming its helix "
            "from the straight start (grey: the tip's path).</figcaption></figure>"
        )
        tell(total, "helix-formation.gif", t_fig)
    import flagellum

    index = out / "index.html"
    index.write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>flagellum: thesis figures</title>"
        f"<style>{_CSS}</style></head><body><h1>flagellum {html.escape(flagellum.__version__)}: "
        "the thesis's figures</h1><p>Curves of this package next to the thesis's fitted lines "
        "(Tables A.5, B.1; RFT of §4.1.3; ADAMS rigid from the percentages of §4.2.3, marked ≈). "
        "Slopes are least-squares fits through zero in ω/π, the thesis's fitting variable. "
        f"{len(written)} figures, {len(failed)} failed, {time.perf_counter() - t0:.1f} s"
        f"{' (quick)' if quick else ''}.</p>" + "".join(sections) + "</body></html>",
        encoding="utf-8",
    )
    return {
        "figures": written,
        "index": str(index),
        "failed": failed,
        "wall_time": time.perf_counter() - t0,
    }
