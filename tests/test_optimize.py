"""The design search: its gradients, its optimum against a scan, constraints, and bad specs."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import flagellum
from flagellum.search import SearchSpec, _Problem, optimize

SPEC: dict[str, Any] = {
    "base": "thesis-flex",
    "omega": [6.283, 12.566],
    "variables": {
        "tail.stiffness_scale": {"low": 0.3, "high": 3.0, "scale": "log"},
        "tail.taper": {"low": -0.5, "high": 0.5},
    },
    "search": {"starts": 2},
}


def _ratio(model: flagellum.Model) -> float:
    with warnings.catch_warnings():
        # stubby links at the thick end of a tapered tail: the same warning the search logs
        warnings.simplefilter("ignore", flagellum.ValidityWarning)
        flex = flagellum.steady(model)
        rigid = flagellum.steady(model.replace({"tail.joint": "locked", "tail.start": "design"}))
    return flex.propulsive_force / rigid.propulsive_force


def test_thrust_ratio_gradient_equals_central_differences() -> None:
    """The chain rule from the core's sensitivities (flexible and rigid tails, a log variable)
    against central differences of thrust ratios from full steady solves."""
    spec = SearchSpec.from_dict({**SPEC, "base": "thesis-flex", "dof": 2})
    problem = _Problem(spec, {}, [], [0], {})
    u = np.array([0.4, 0.7])
    ev = problem.evaluate(u)
    assert not ev.failed
    for case, (value, grad) in zip(ev.cases, ev.quantities["thrust_ratio"]):
        m = problem.model(u).replace({"drive.omega": case.omega})
        assert value == pytest.approx(_ratio(m), rel=1e-12)
        for j, var in enumerate(spec.variables):

            def difference(h: float, j: int = j, omega: float = case.omega) -> float:
                up, um = u.copy(), u.copy()
                up[j] += h
                um[j] -= h
                mp = problem.model(up).replace({"drive.omega": omega})
                mm = problem.model(um).replace({"drive.omega": omega})
                return (_ratio(mp) - _ratio(mm)) / (2 * h)

            # Richardson's extrapolation of two difference quotients (their h² error removed):
            # the steady solves converge to 1e-9 relative, so a small h is noise over h
            ref = (4 * difference(5e-3) - difference(1e-2)) / 3
            assert grad[j] == pytest.approx(ref, rel=1e-4, abs=1e-7), (var.path, case.omega)


def test_optimum_is_the_best_of_a_scan() -> None:
    """One variable: the search's answer is at least the best of a fine scan of the same
    objective (and the scan's best lies next to it)."""
    spec = {
        **SPEC,
        "variables": {"tail.stiffness_scale": {"low": 0.3, "high": 3.0, "scale": "log"}},
        "search": {"starts": 2},
    }
    result = optimize(spec)
    assert result.status == "ok"
    base = flagellum.Model.preset("thesis-flex")
    scan = []
    for k in np.geomspace(0.3, 3.0, 41):
        m = base.replace({"tail.stiffness_scale": float(k)})
        scan.append(min(_ratio(m.replace({"drive.omega": w})) for w in spec["omega"]))
    assert result.thrust_ratio_min is not None
    assert result.thrust_ratio_min >= max(scan) - 1e-6
    assert result.thrust_ratio_min == pytest.approx(min(result.thrust_ratio))
    # the history has every evaluation, the best among them
    hist = result.history.to_pylist()
    assert len(hist) == result.evaluations
    best = max(r["objective"] for r in hist if r["feasible"])
    assert result.objective == pytest.approx(best)


def test_integer_variable_is_enumerated_and_constraints_hold() -> None:
    spec = {
        **SPEC,
        "variables": {**SPEC["variables"], "tail.n_links": {"values": [6, 8]}},
        "constraints": {"helix_error_max": 0.25, "viscosity_factors": [0.8, 1.0]},
        "search": {"starts": 1},
    }
    result = optimize(spec)
    assert result.status == "ok"
    assert result.variables["tail.n_links"] in (6, 8)
    assert set(result.history.column("tail.n_links").to_pylist()) == {6, 8}
    assert all(h is not None and h <= 0.25 * (1 + 1e-9) for h in result.helix_error)
    assert all(result.stable)
    assert result.thrust_ratio_robust_min is not None and result.thrust_ratio_min is not None
    assert result.thrust_ratio_robust_min <= result.thrust_ratio_min


def test_an_impossible_constraint_is_infeasible(tmp_path: Path) -> None:
    spec = {**SPEC, "constraints": {"helix_error_max": 1e-6}, "search": {"starts": 1}}
    result = optimize(spec)
    assert result.status == "infeasible" and result.objective is None
    assert result.thrust_ratio == [None, None]
    text = (
        'base = "thesis-flex"\nomega = [6.283]\n[variables]\n'
        '"tail.taper" = { low = -0.5, high = 0.5 }\n[constraints]\nhelix_error_max = 1e-6\n'
        "[search]\nstarts = 1\n"
    )
    (tmp_path / "s.toml").write_text(text)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "flagellum_cli.main",
            "optimize",
            str(tmp_path / "s.toml"),
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 1, proc.stderr
    assert json.loads(proc.stdout)["status"] == "infeasible"
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "change, name",
    [
        ({"objective": "max_speed"}, "objective"),
        ({"omega": []}, "omega"),
        ({"omega": [0.0]}, "omega"),
        ({"colour": 1}, "colour"),
        ({"variables": {"tail.taper": {"low": 0.5, "high": -0.5}}}, "variables.tail.taper"),
        ({"variables": {"tail.taper": {"low": -0.5, "high": 0.5, "scale": "log"}}}, "low"),
        ({"variables": {"tail.joint": {"low": 0.0, "high": 1.0}}}, "variables.tail.joint"),
        ({"variables": {"tail.n_links": {"values": [2.5]}}}, "variables.tail.n_links.values"),
        ({"variables": {"tail.taper": {"low": -2.0, "high": 0.5}}}, "tail.taper"),
        ({"variables": {"nope": {"low": 0.0, "high": 1.0}}}, "nope"),
        ({"constraints": {"helix_error_max": -1}}, "constraints.helix_error_max"),
        ({"search": {"starts": 0}}, "search.starts"),
        ({"objective": "mean_efficiency"}, "objective"),
    ],
)
def test_bad_specs_name_the_entry(change: dict[str, Any], name: str) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match=name.replace(".", r"\.")):
        SearchSpec.from_dict({**SPEC, **change})


def test_cli_bad_spec_exits_2(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text('omega = [1.0]\nobjective = "fastest"\n[variables]\n')
    proc = subprocess.run(
        [sys.executable, "-m", "flagellum_cli.main", "optimize", str(tmp_path / "s.toml")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "objective" in proc.stderr and "Traceback" not in proc.stderr
