"""A rotating elastic filament with a hysteresis loop: continuation finds its folds, and
transients started on either side of the loop land on the two branches it predicts.

Set-up: the thesis's 8-link revolute tail with soft linear joints (k = 4e-11 N·m/rad, the crank
joint twice that) in water, body held. As ω grows the filament bends further and, between
ω ≈ 6.80 and 7.03 rad/s, two stable shapes coexist with an unstable one between them.
"""

from __future__ import annotations

import numpy as np
import pytest

import flagellum

SOFT = {"tail.stiffness": {"kind": "linear", "k": [8e-11] + [4e-11] * 7}}


@pytest.fixture(scope="module")
def model() -> flagellum.Model:
    return flagellum.Model.preset("thesis-flex").replace(SOFT)


@pytest.fixture(scope="module")
def branch(model: flagellum.Model) -> flagellum.Branch:
    return flagellum.continuation(model, param="drive.omega", start=0.5, stop=12.0, max_points=800)


def test_continuation_finds_two_folds(branch: flagellum.Branch) -> None:
    assert branch.end == "reached"
    assert len(branch.folds) == 2
    lo, hi = sorted(branch.folds)
    assert 6.5 < lo < hi < 7.3 and hi - lo > 0.1
    # the segment between the folds is unstable, the outer ones stable
    inner = [
        s.stable
        for v, s, i in zip(branch.values, branch.states, range(len(branch)))
        if i > np.argmax(branch.fold) and i < len(branch.fold) - 1 - np.argmax(branch.fold[::-1])
    ]
    assert inner and not any(inner[1:-1])
    assert branch.states[0].stable and branch.states[-1].stable


def test_transients_from_either_side_land_on_the_two_branches(
    model: flagellum.Model, branch: flagellum.Branch
) -> None:
    omega = 6.9
    below = flagellum.steady(model, omega=6.0)
    above = flagellum.steady(model, omega=8.0)
    # the two stable states at ω = 6.9, continued from the branch
    candidates = [
        i
        for i in range(len(branch))
        if abs(branch.values[i] - omega) < 0.05 and branch.states[i].stable
    ]
    states = [
        flagellum.steady(model, omega=omega, guess=branch.states[i].joint_angles)
        for i in candidates
    ]
    forces = sorted({round(s.propulsive_force, 12) for s in states if s.converged and s.stable})
    assert len(forces) == 2, forces
    lower, upper = forces
    from_below = flagellum.simulate(
        model, omega=omega, revolutions=30, tail__start={"angles": below.joint_angles}
    )
    from_above = flagellum.simulate(
        model, omega=omega, revolutions=30, tail__start={"angles": above.joint_angles}
    )
    assert from_below.summary.propulsive_force == pytest.approx(lower, rel=1e-3)
    assert from_above.summary.propulsive_force == pytest.approx(upper, rel=1e-3)
    assert upper / lower - 1 > 0.02  # the two shapes really differ


def test_the_unstable_middle_branch_is_left_by_a_transient(
    model: flagellum.Model, branch: flagellum.Branch
) -> None:
    unstable = [i for i in range(len(branch)) if not branch.states[i].stable]
    i = max(unstable, key=lambda k: branch.states[k].eigenvalues[0][0])  # the most unstable point
    middle = branch.states[i]
    omega = float(branch.values[i])
    st = flagellum.steady(model, omega=omega, guess=middle.joint_angles)
    assert st.converged and not st.stable and st.eigenvalues[0][0] > 0
    growth = st.eigenvalues[0][0]  # [1/s]
    kicked = np.asarray(st.joint_angles) + 1e-3
    # long enough for the unstable mode to grow by e^5
    revolutions = max(10.0, 5.0 / growth * omega / (2 * np.pi))
    sim = flagellum.simulate(
        model, omega=omega, revolutions=revolutions, tail__start={"angles": kicked.tolist()}
    )
    assert np.max(np.abs(np.asarray(sim.summary.joint_angles) - st.joint_angles)) > np.radians(1.0)
