"""Periodic states through the package: a whirling filament has no stable fixed point, and
``steady``, sweeps and continuation say so with the cycle's data (docs/simulator.md,
"Periodic states"; the core's own tests are rust/core/tests/periodic.rs)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import flagellum

# bench-flex-rec without walls or gravity (invariant under rotation about the motor axis),
# stiffness x0.01, omega = pi (within the low-Reynolds-number limit): the fixed point is unstable
# through a complex pair
WHIRL = {
    "walls": [],
    "gravity": [0.0, 0.0, 0.0],
    "dof": 0,
    "tail.stiffness_scale": 0.01,
    "drive.omega": math.pi,
}


def whirling() -> flagellum.Model:
    return flagellum.Model.preset("bench-flex-rec").replace(WHIRL)


def test_steady_reports_the_stable_cycle() -> None:
    st = flagellum.steady(whirling())
    assert st.periodic and st.stable and st.converged
    assert st.period is not None and 1.8 < st.period < 2.6  # 2.197 s measured
    assert not st.eigenvalues
    assert len(st.floquet_multipliers) == len(st.joint_angles)
    trivial = min(math.hypot(re - 1.0, im) for re, im in st.floquet_multipliers)
    assert trivial < 1e-4
    assert st.joint_ranges is not None and max(st.joint_ranges) > 1e-3
    assert st.extra == {}
    # from a guess, Newton alone: the unstable fixed point inside the cycle
    fixed = flagellum.steady(whirling(), guess=st.joint_angles)
    assert fixed.converged and not fixed.stable and not fixed.periodic and fixed.period is None


def test_a_sweep_answers_the_whirling_point_as_periodic(tmp_path: Path) -> None:
    grid = flagellum.Grid(
        base=whirling(), mode="steady", axes={"tail.stiffness_scale": [1.0, 0.01]}
    )
    result = flagellum.sweep(grid, tmp_path / "o", progress=False)
    assert result.failed == 0
    table = flagellum.read(tmp_path / "o")
    assert table.column("status").to_pylist() == ["ok", "periodic"]
    period = table.column("period").to_pylist()
    assert period[0] is None
    one = flagellum.steady(whirling())
    assert period[1] == pytest.approx(one.period, rel=1e-9)
    force = table.column("propulsive_force").to_pylist()[1]
    assert force == pytest.approx(one.propulsive_force, rel=1e-9)
    assert flagellum.units(table)["period"] == "s"
