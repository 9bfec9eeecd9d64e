"""The core's Rosenbrock integrator against SciPy's Radau on the same right-hand side."""

from __future__ import annotations

import math

import numpy as np
import pytest

import flagellum
from flagellum import _core

scipy_integrate = pytest.importorskip("scipy.integrate")


@pytest.mark.parametrize("method", ["ros34pw2", "rodas4", "rodas5"])
def test_transient_matches_scipy_radau(method: str) -> None:
    """thesis-flex, 0 DOF, ω = 2π, three revolutions from the straight start: the joint angles
    of each Rosenbrock formula agree with SciPy's Radau IIA (order 5) integrating the core's own
    rotating-frame joint rates, to well within the tolerances of both."""
    model = flagellum.Model.preset("thesis-flex").replace({"drive.omega": 2 * math.pi})
    text = model.to_json()
    q0 = [0.0] * 8
    t_end = 3.0  # three revolutions at ω = 2π

    def rates(_t: float, q: np.ndarray) -> list[float]:
        return _core.rotating_frame_rates(text, q.tolist())

    radau = scipy_integrate.solve_ivp(
        rates, (0.0, t_end), q0, method="Radau", rtol=1e-8, atol=1e-10
    )
    assert radau.success, radau.message
    sim = flagellum.simulate(
        model, revolutions=3, solver__rtol=1e-8, solver__atol=1e-10, solver__method=method
    )
    assert sim.finished, sim.message
    np.testing.assert_allclose(sim.joint_angles[-1], radau.y[:, -1], atol=1e-5)
    # and the comparison can fail: a tail with 4x stiffer joints ends elsewhere
    stiffer = flagellum.simulate(model, revolutions=3, tail__stiffness_scale=4.0)
    assert np.max(np.abs(stiffer.joint_angles[-1] - radau.y[:, -1])) > 1e-2


def test_formulas_agree_and_differ_in_cost() -> None:
    """At a tight tolerance the three formulas reach the same state (all converge to one
    answer); the fourth-order RODAS needs fewer steps than the third-order ROS34PW2, and the
    fifth-order RODAS5 fewer steps and fewer evaluations than RODAS."""
    runs = {
        m: flagellum.simulate(
            "thesis-flex", revolutions=2, solver__rtol=1e-9, solver__atol=1e-12, solver__method=m
        )
        for m in ("ros34pw2", "rodas4", "rodas5")
    }
    ros, rodas, rodas5 = runs["ros34pw2"], runs["rodas4"], runs["rodas5"]
    assert ros.finished and rodas.finished and rodas5.finished
    np.testing.assert_allclose(rodas.joint_angles[-1], ros.joint_angles[-1], atol=1e-7)
    np.testing.assert_allclose(rodas5.joint_angles[-1], ros.joint_angles[-1], atol=1e-7)
    assert rodas.stats["steps"] < ros.stats["steps"] / 2
    assert rodas5.stats["steps"] < rodas.stats["steps"] * 0.75
    assert rodas5.stats["rhs_evals"] < rodas.stats["rhs_evals"]


def test_unknown_formula_is_refused() -> None:
    """Only the three tableaus are selectable; another name is refused with the valid ones."""
    with pytest.raises(
        flagellum.InvalidParameterError, match=r"solver\.method.*ros34pw2.*rodas4.*rodas5"
    ):
        flagellum.simulate("thesis-flex", revolutions=1, solver__method="ode23s")
