"""The design search's speed (not a test): one optimization over five continuous variables and
eight rates on the local model, with the evaluations per second and, as the baseline in the
same process, the cost of the same number of plain steady solves.

Run: ``python benches/optimize.py``."""

from __future__ import annotations

import json
import math
import time
import warnings

import flagellum

warnings.simplefilter("ignore")
SPEC = {
    "base": "thesis-flex",
    "omega": [math.pi * k for k in (2, 2.7, 3.4, 4.1, 4.9, 5.6, 6.3, 7)],
    "objective": "min_thrust_ratio",
    "variables": {
        "tail.stiffness_scale": {"low": 0.3, "high": 3.0, "scale": "log"},
        "tail.taper": {"low": -0.5, "high": 0.5},
        "crank.tilt": {"low": 0.3, "high": 0.7},
        "crank.length": {"low": 0.8e-3, "high": 1.4e-3},
        "tail.filament_radius": {"low": 4e-5, "high": 8e-5},
    },
    "constraints": {"helix_error_max": 0.3},
    "search": {"starts": 2, "seed": 0},
}
t0 = time.perf_counter()
result = flagellum.optimize(SPEC)
elapsed = time.perf_counter() - t0
cases = result.evaluations * len(SPEC["omega"])
m = flagellum.Model.preset("thesis-flex")
t1 = time.perf_counter()
for i in range(cases):
    flagellum.steady(m, omega=SPEC["omega"][i % len(SPEC["omega"])])
plain = time.perf_counter() - t1
print(
    json.dumps(
        {
            "status": result.status,
            "thrust_ratio_min": result.thrust_ratio_min,
            "evaluations": result.evaluations,
            "wall_time_s": elapsed,
            "evaluations_per_s": result.evaluations / elapsed,
            "plain_steady_solves_s": plain,
            "ratio_to_plain_solves": elapsed / plain,
        },
        indent=1,
    )
)
