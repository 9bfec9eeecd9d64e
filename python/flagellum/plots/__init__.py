"""Figures of flagellum's results (needs matplotlib: ``pip install 'flagellum[plot]'``).

``from flagellum import plots`` — not imported by ``import flagellum``; matplotlib itself is
imported only when a figure is drawn, on the non-interactive Agg backend (no display needed).

Every function returns a :class:`Plot` (the matplotlib figure, a file stem, the curves in SI
units and notes); ``plot.save(directory, svg=True)`` writes PNG and SVG.

* :func:`curves` — one output against ω: RFT and Lighthill overlays, presets (steady states, or
  transients for set-ups with walls and gravity; bench presets scaled to the small system), and
  the thesis's fitted lines (:mod:`flagellum.plots.thesis`, Tables A.5 and B.1).
* :func:`joint_angles` — joint angles against time with the design deflections and Tables
  A.2–A.4 (Figs 4.28, 4.37).
* :func:`tail_shape` — the tail in 3-D at chosen times, with an end view (Figs 4.25–4.27, 4.35).
* :func:`trajectory` — top and side view of the body's path (Fig. 4.36).
* :func:`forces` — forces, torque, speed and body rotation against time.
* :func:`sweep_map` — heat maps / small multiples of one slice of a sweep dataset, failed points
  marked; :func:`sweep_maps` — every slice, one figure each; :func:`parse_where` — a slice from
  ``column=value`` text.
* :func:`bifurcation` — a continuation branch: stable solid, unstable dashed, folds marked.
* :func:`animate` — an animated GIF of the filament forming its helix.
* :func:`plot_file` — any Parquet file or dataset the package writes, by its schema metadata.
* :func:`report` — the thesis's figure set with an ``index.html``.
"""

from __future__ import annotations

from flagellum.plots._base import Plot, Series, quantity_label
from flagellum.plots.curves import analytic_curve, curves, model_curve
from flagellum.plots.files import KINDS, identify, plot_file, plots_for
from flagellum.plots.maps import bifurcation, parse_where, sweep_map, sweep_maps
from flagellum.plots.motion import animate, forces, joint_angles, run_data, tail_shape, trajectory
from flagellum.plots.report import FIGURES, report

__all__ = [
    "FIGURES",
    "KINDS",
    "Plot",
    "Series",
    "analytic_curve",
    "animate",
    "bifurcation",
    "curves",
    "forces",
    "identify",
    "joint_angles",
    "model_curve",
    "parse_where",
    "plot_file",
    "plots_for",
    "quantity_label",
    "report",
    "run_data",
    "sweep_map",
    "sweep_maps",
    "tail_shape",
    "trajectory",
]
