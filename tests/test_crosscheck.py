"""The cross-code case of docs/crosscheck.md: the clamped, base-driven rod.

The numbers documented there (flagellum's steady state at N = 32, ω = 2π, and the second-order
convergence in N that the Richardson extrapolation against the other code relies on) are checked
here, so the page cannot drift from the code."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import flagellum

ROD = Path(__file__).resolve().parent.parent / "docs" / "crosscheck" / "rod.toml"


def rod(n: int) -> flagellum.Model:
    return flagellum.Model.load(ROD).replace({"tail.n_links": n, "tail.joint_twists": [0.0] * n})


def test_the_documented_steady_state_at_32_links() -> None:
    st = flagellum.steady(flagellum.Model.load(ROD))
    assert st.converged and st.stable
    # docs/crosscheck.md §3.1: F = 0.2106 mN (0.210647), M = 27.490 µN·m (27.4895)
    assert st.propulsive_force == pytest.approx(0.210647e-3, rel=2e-5)
    assert st.motor_torque == pytest.approx(27.4895e-6, rel=2e-5)


def test_the_rod_converges_at_second_order_in_the_link_count() -> None:
    forces = [flagellum.steady(rod(n)).propulsive_force for n in (16, 32, 64)]
    order = math.log2((forces[0] - forces[1]) / (forces[1] - forces[2]))
    assert 1.7 < order < 2.3, order
    # the extrapolated limit is the documented one (0.2120 mN)
    limit = forces[2] + (forces[2] - forces[1]) / (2**order - 1)
    assert limit == pytest.approx(0.2120e-3, rel=1e-3)
