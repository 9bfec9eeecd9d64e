"""Calibration on transients (not a test: it only measures and prints).

The bench's flexible tails sit in a tank (walls, gravity), so each row of a calibration is
predicted by a transient. This measures one fit of the silicone's modulus to the Table B.1 fit
of the rectangular tail's thrust (2π…7π, six rows; ``flagellum.validation.bench_data``) on 1
thread and on every core in the same process, and reports the ratio (the runs of a prediction go
to the core as one batch), the number of predictions and runs, and whether both fits agree bit
for bit. ``--stokeslets`` adds the same fit with regularized Stokeslets (minutes).

Run: ``python benches/calibration.py [--stokeslets]``; record the numbers in benches/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
import warnings

import numpy as np

import flagellum
from flagellum.calibration import calibrate
from flagellum.errors import ValidityWarning
from flagellum.validation import bench_data

PRESET = "bench-flex-rec"
FIELD = "tail.stiffness_scale"


def fit(model: flagellum.Model, threads: int) -> dict[str, float]:
    data = bench_data(PRESET, math.pi * np.arange(2.0, 8.0))
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityWarning)
        cal = calibrate(model, data, fit=[FIELD], threads=threads)
    return {
        "seconds": time.perf_counter() - t0,
        "value": cal.parameters[FIELD],
        "chi2_dof": cal.chi2_dof or math.nan,
        "predictions": cal.evaluations,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stokeslets", action="store_true", help="also the Stokeslet level")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    levels = {"local Cox (centroid)": flagellum.Model.preset(PRESET)}
    if args.stokeslets:
        levels["Stokeslets (walls, gravity)"] = levels["local Cox (centroid)"].replace(
            {"hydrodynamics": "stokeslet"}
        )
    out = {}
    for name, model in levels.items():
        # alternated; the local fit best of two each (a process's first run also pays
        # one-time costs), the Stokeslet fit once each (minutes)
        order = (cores, 1, cores, 1) if name.startswith("local") else (1, cores)
        runs = [(t, fit(model, t)) for t in order]
        one = min((r for t, r in runs if t == 1), key=lambda r: r["seconds"])
        many = min((r for t, r in runs if t == cores), key=lambda r: r["seconds"])
        out[name] = {
            "1 thread [s]": one["seconds"],
            f"{cores} threads [s]": many["seconds"],
            "speed-up": one["seconds"] / many["seconds"],
            "predictions": one["predictions"],
            "fitted": one["value"],
            "same fit": one["value"] == many["value"],
            "chi2_dof": one["chi2_dof"],
        }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
