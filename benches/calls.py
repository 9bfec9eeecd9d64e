"""The same public calls on whichever flagellum build is installed: best-of timings, JSON out.

Run it in two virtual environments (one build each) back to back to compare builds:
``python benches/calls.py > after.json``. Not a test: nothing here passes or fails."""

import json
import sys
import tempfile
import time
import warnings

import flagellum

warnings.simplefilter("ignore")


def best(f, n):
    t = []
    for _ in range(n):
        a = time.perf_counter()
        f()
        t.append(time.perf_counter() - a)
    return min(t)


out = {}
m10 = flagellum.Model.preset("thesis-flex").replace({"solver.revolutions": 10})
out["thesis-flex 10 rev simulate [ms]"] = 1e3 * best(lambda: flagellum.simulate(m10), 15)
out["thesis-rigid simulate [us]"] = 1e6 * best(lambda: flagellum.simulate("thesis-rigid"), 100)
m = flagellum.Model.preset("thesis-flex")
out["steady(model) [us]"] = 1e6 * best(lambda: flagellum.steady(m), 300)
out["steady core wall_time [us]"] = 1e6 * min(flagellum.steady(m).wall_time for _ in range(300))
out["steady(model, omega=...) [us]"] = 1e6 * best(lambda: flagellum.steady(m, omega=7.0), 300)
# long chains: the silicone cylinder in free space, Lighthill drag (the structured path from 33
# links on), end to end from Python
cylinder = flagellum.Model.preset("bench-flex-cyl").replace(
    {"walls": [], "gravity": [0, 0, 0], "drag.law": "lighthill"}
)
for n in (8, 128, 1024):
    long = cylinder.replace({"tail.n_links": n})
    out[f"steady cylinder N={n} [ms]"] = 1e3 * best(lambda m=long: flagellum.steady(m), 5)
for threads in (1, 2):
    g = flagellum.Grid(
        base=m,
        mode="steady",
        axes={"drive.omega": [2 + 0.01 * i for i in range(2000)]},
        threads=threads,
    )
    d = tempfile.mkdtemp()
    a = time.perf_counter()
    flagellum.sweep(g, d + "/o", progress=False)
    el = time.perf_counter() - a
    out[f"steady sweep 2000 pts, {threads} thread(s) [pts/s]"] = 2000 / el
    g = flagellum.Grid(
        base=m,
        mode="rft",
        axes={"drive.omega": [2 + 0.0001 * i for i in range(100000)]},
        threads=threads,
    )
    d = tempfile.mkdtemp()
    a = time.perf_counter()
    flagellum.sweep(g, d + "/o", progress=False)
    el = time.perf_counter() - a
    out[f"rft sweep 100000 pts, {threads} thread(s) [pts/s]"] = 100000 / el
json.dump(out, sys.stdout, indent=1)
