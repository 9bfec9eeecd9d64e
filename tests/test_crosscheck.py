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


def test_the_rods_inertia_adds_what_the_cosserat_code_finds() -> None:
    """docs/crosscheck.md §3.4: at ω = 2π, N = 32, rigid clamp joint, the rod's inertia
    (density 1300 kg/m³, no added mass) raises the thrust by 3.99 % (the other code: 4.06 %)."""
    n, length, radius = 32, 0.118101, 0.0012
    ei = 2.6e6 * math.pi * radius**4 / 4
    stiffness = {"kind": "linear", "k": [1e4 * ei / (length / n)] + [ei / (length / n)] * (n - 1)}
    base = rod(n).replace({"tail.stiffness": stiffness})
    off = flagellum.steady(base)
    on = flagellum.steady(base.replace({"inertia": True, "tail.density": 1300.0}))
    assert on.converged and on.stable
    gain = on.propulsive_force / off.propulsive_force - 1
    assert gain == pytest.approx(0.03986, abs=2e-4)
    assert abs(gain - 0.0406) < 0.003
    # the density scales it: half the density, about half the gain
    half = flagellum.steady(base.replace({"inertia": True, "tail.density": 650.0}))
    assert half.propulsive_force / off.propulsive_force - 1 == pytest.approx(gain / 2, rel=0.05)
