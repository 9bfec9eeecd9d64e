"""The core's Rosenbrock integrator against SciPy's Radau on the same right-hand side."""

from __future__ import annotations

import math

import numpy as np
import pytest

import flagellum
from flagellum import _core

scipy_integrate = pytest.importorskip("scipy.integrate")


def test_transient_matches_scipy_radau() -> None:
    """thesis-flex, 0 DOF, ω = 2π, three revolutions from the straight start: the joint angles
    of the core's W-method agree with SciPy's Radau IIA (order 5) integrating the core's own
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
    sim = flagellum.simulate(model, revolutions=3, solver__rtol=1e-8, solver__atol=1e-10)
    assert sim.finished, sim.message
    np.testing.assert_allclose(sim.joint_angles[-1], radau.y[:, -1], atol=1e-5)
    # and the comparison can fail: a tail with 4x stiffer joints ends elsewhere
    stiffer = flagellum.simulate(model, revolutions=3, tail__stiffness_scale=4.0)
    assert np.max(np.abs(stiffer.joint_angles[-1] - radau.y[:, -1])) > 1e-2
