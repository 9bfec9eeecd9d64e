"""Inertia of the body, crank and links (`inertia = true`) through the Python API: the default is
today's model, the dimensionless numbers reach the summaries, bad input is refused by name, and a
run with inertia relaxes onto its steady state."""

from __future__ import annotations

import math

import pytest

import flagellum
from flagellum import InvalidParameterError

SMALL = {
    "tail.n_links": 3,
    "tail.stiffness": {"kind": "linear", "k": [2e-9, 1e-9, 1e-9]},
    "tail.start": "design",
}
SMALL_OVERRIDES = {k.replace(".", "__"): v for k, v in SMALL.items()}


def test_inertia_is_off_by_default_and_explicit_off_is_the_same() -> None:
    model = flagellum.Model.preset("thesis-flex")
    assert model["inertia"] is False and model["added_mass"] is False
    a = flagellum.simulate(model, revolutions=0.5)
    b = flagellum.simulate(model.replace({"inertia": False, "added_mass": False}), revolutions=0.5)
    assert a.summary.joint_angles == b.summary.joint_angles
    assert a.summary.motor_torque == b.summary.motor_torque


def test_reynolds_and_stokes_numbers_are_in_the_summaries() -> None:
    model = flagellum.Model.preset("thesis-flex")
    omega, mu, rho, a, b = 2 * math.pi, 1e-3, 1000.0, 0.06e-3, 0.5e-3
    lam = 5e-3
    alpha = lam / math.hypot(lam, 2 * math.pi * b)
    re = 2 * rho * omega * b * alpha * a / mu
    st = rho * omega * a * a / mu
    sim = flagellum.simulate(model, revolutions=0.25)
    assert sim.summary.reynolds_number == pytest.approx(re, rel=1e-12)
    assert sim.summary.stokes_number == pytest.approx(st, rel=1e-12)
    state = flagellum.steady(model.replace(SMALL))
    assert state.stokes_number == pytest.approx(st, rel=1e-12)


def test_a_dense_filament_without_inertia_is_warned_about() -> None:
    with pytest.warns(flagellum.ValidityWarning, match="Stokes number"):
        flagellum.simulate("thesis-flex", revolutions=0.25, tail__density=1e4)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"tail__density": -1.0}, "tail.density"),
        ({"body__density": -2.0}, "body.density"),
        ({"tail__density": 0.0}, "tail.density"),
        ({"hydrodynamics": "stokeslet"}, "inertia"),
    ],
)
def test_bad_inertia_input_names_the_field(changes: dict[str, object], field: str) -> None:
    with pytest.raises(InvalidParameterError, match=f"`{field}`"):
        flagellum.simulate(
            "thesis-flex", revolutions=0.25, inertia=True, **SMALL_OVERRIDES, **changes
        )


def test_a_run_with_inertia_settles_on_the_steady_state_with_inertia() -> None:
    model = flagellum.Model.preset("thesis-flex").replace(
        {**SMALL, "inertia": True, "added_mass": True, "tail.density": 1e4, "dof": 2}
    )
    state = flagellum.steady(model)
    assert state.converged and state.stable
    assert len(state.eigenvalues) == 2 * 3 + 2  # joints, body rates, joint rates
    sim = flagellum.simulate(model, revolutions=30, solver__rtol=1e-9, solver__atol=1e-13)
    assert sim.status == "ok", sim.message
    assert sim.summary.joint_angles == pytest.approx(state.joint_angles, rel=1e-5)
    assert sim.summary.swimming_speed == pytest.approx(state.swimming_speed, rel=1e-4)
    with pytest.warns(flagellum.ValidityWarning, match="Stokes number"):  # St = 0.23
        off = flagellum.steady(model.replace({"inertia": False, "added_mass": False}))
    assert max(abs(x - y) for x, y in zip(off.joint_angles, state.joint_angles)) > 1e-4
