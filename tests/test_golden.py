"""The golden vectors of tests/golden, checked through the Python bindings.

`cargo test` checks the same files from Rust (rust/core/tests/golden.rs).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from conftest import golden_cases, rel_tol

import flagellum


def _design(i: dict[str, Any]) -> dict[str, float]:
    return flagellum.design_quantities(
        flagellum.Helix(i["wavelength"], i["amplitude"], i["filament_radius"]),
        flagellum.Fluid(i["viscosity"], i["density"]),
        i["body_radius"],
        i["n_links"],
    ).to_dict()


def _rft(i: dict[str, Any]) -> dict[str, float]:
    r = flagellum.rft(
        i["omega"],
        dof=i["dof"],
        helix=flagellum.Helix(i["wavelength"], i["amplitude"], i["filament_radius"]),
        fluid=flagellum.Fluid(i["viscosity"], i["density"]),
        body_radius=i["body_radius"],
        waves=i["waves"],
        coefficients=i["coefficients"],
        handedness=i["handedness"],
        eukaryotic=i["eukaryotic"],
    )
    return {k: float(v[0]) for k, v in r.columns.items()}


def _similitude(i: dict[str, Any]) -> dict[str, float]:
    s = flagellum.similitude(
        i["scale"],
        flagellum.Fluid(i["viscosity_b"], i["density_b"]),
        flagellum.Fluid(i["viscosity_a"], i["density_a"]),
    )
    return {
        "omega_ratio": s.omega_ratio,
        "force_ratio": s.force_ratio,
        "torque_ratio": s.torque_ratio,
    }


def _evaluators() -> dict[str, Callable[[dict[str, Any]], dict[str, float]]]:
    from golden_models import EXTRA_EVALUATORS

    return {"design": _design, "rft": _rft, "similitude": _similitude, **EXTRA_EVALUATORS}


CASES = golden_cases()


def test_there_are_golden_cases() -> None:
    assert len(CASES) >= 4


@pytest.mark.parametrize("case", CASES, ids=[c["case"] for c in CASES])
def test_golden(case: dict[str, Any]) -> None:
    evaluators = _evaluators()
    assert case["model"] in evaluators, f"no Python evaluator for golden model {case['model']!r}"
    got = evaluators[case["model"]](case["inputs"])
    for key, expected in case["expected"].items():
        assert got[key] == pytest.approx(expected, rel=rel_tol(case, key)), key
