"""Which designs of the built-in grid (`flagellum sweep`'s default) each way of finding a steady
state answered: Newton from the design helix, from the start position, the ω-homotopy, the
transient fallback, or a periodic state. Not a test: it prints a table and the designs that
needed the fallback.

Run: ``python benches/default_grid_paths.py``."""

from __future__ import annotations

import collections
import warnings

import flagellum

warnings.simplefilter("ignore")
grid = flagellum.Grid.default()
paths: collections.Counter[str] = collections.Counter()
listed = []
for point in grid.points():
    changes = grid.overrides_for(point)
    s = flagellum.steady(grid.base.replace(changes))
    how = "periodic" if s.periodic else s.started_from
    if not s.converged:
        how = "not_converged"
    paths[how] += 1
    if how not in ("design", "start"):
        listed.append((how, {k: v for k, v in changes.items()}, s.stable))
print(f"{len(grid)} designs:", dict(paths.most_common()))
for how, changes, stable in listed:
    shown = ", ".join(
        f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}" for k, v in changes.items()
    )
    print(f"  {how:<15} stable={stable!s:<5}  {shown}")
