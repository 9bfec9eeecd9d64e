"""The lumped-link simulator through the bindings (SPEC §2–§5, §10)."""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

import flagellum
from flagellum_cli.main import main

PI = math.pi
TABLE_A2_DEG = [14.44, 22.75, 25.15, 27.04, 28.59, 26.30, 24.81, 26.53]


def test_rigid_tail_matches_the_adams_rigid_tail() -> None:
    s = flagellum.simulate("thesis-rigid", omega=PI)
    assert s.ok
    # SPEC §10: ADAMS rigid tail, centroid Cox drag, 0 DOF, within 5 %
    assert s.summary.propulsive_force == pytest.approx(3.72e-9, rel=0.05)
    assert s.summary.motor_torque == pytest.approx(1.95e-11, rel=0.05)


def test_rigid_tail_is_linear_and_odd_in_omega() -> None:
    f1 = flagellum.simulate("thesis-rigid", omega=PI).summary
    f2 = flagellum.simulate("thesis-rigid", omega=2 * PI).summary
    fm = flagellum.simulate("thesis-rigid", omega=-PI).summary
    assert f2.propulsive_force == pytest.approx(2 * f1.propulsive_force, rel=1e-6)
    assert f2.motor_torque == pytest.approx(2 * f1.motor_torque, rel=1e-6)
    assert fm.propulsive_force == pytest.approx(-f1.propulsive_force, rel=1e-6)
    assert f1.propulsive_force > 0 and f1.motor_torque > 0


def test_flexible_tail_forms_its_helix_near_table_a2() -> None:
    s = flagellum.simulate("thesis-flex", omega=2 * PI, dof=0, revolutions=10)
    # ten revolutions come close to the helix without settling within 1e-3 rad: not_steady
    assert s.finished, s.message
    angles = np.degrees(s.summary.joint_angles)
    assert np.all(angles > 5), "every joint bends toward the design helix"
    assert s.summary.helix_error < 0.15
    rel = np.abs(angles - TABLE_A2_DEG) / TABLE_A2_DEG
    assert rel.max() < 0.20, rel
    assert rel.mean() < 0.10, rel
    # the straight start really moved: joint angles at t = 0 are zero
    np.testing.assert_allclose(s.joint_angles[0], 0.0)
    assert s.summary.propulsive_force > 0


def test_time_series_shapes_and_parquet(tmp_path) -> None:
    s = flagellum.simulate("thesis-rigid", omega=PI, revolutions=2)
    n = len(s.time)
    assert s.joint_angles.shape[0] == n and s.link_points.shape == (n, 10, 3)
    table = s.to_arrow()
    assert table.schema.field("propulsive_force").metadata[b"unit"] == b"N"
    path = tmp_path / "run.parquet"
    s.to_parquet(str(path))
    meta = json.loads(pq.read_schema(path).metadata[b"flagellum"])
    assert meta["kind"] == "simulation" and meta["status"] == "ok"


def test_far_walls_change_nothing() -> None:
    free = flagellum.simulate("thesis-rigid", omega=PI).summary
    walled = flagellum.simulate(
        "thesis-rigid",
        omega=PI,
        walls=[{"point": [1000.0, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "kind": "side"}],
    ).summary
    assert walled.propulsive_force == pytest.approx(free.propulsive_force, rel=1e-6)


def test_a_failed_run_is_a_status_not_a_number() -> None:
    s = flagellum.simulate("thesis-flex", solver__max_steps=5)
    assert s.status == "max_steps"
    assert s.message
    res = CliRunner().invoke(
        main, ["simulate", "thesis-flex", "--set", "solver.max_steps=5", "--json"]
    )
    assert res.exit_code == 1
    assert json.loads(res.stdout)["status"] == "max_steps"


def test_cox_coefficients_outside_validity() -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="n_links"):
        flagellum.simulate("thesis-rigid", tail__n_links=64)  # L/a = 1.5 < 2.24
    with pytest.warns(flagellum.ValidityWarning, match="< 10"):
        flagellum.simulate("thesis-rigid", tail__n_links=12, revolutions=0.1)  # L/a = 8.3


@pytest.mark.parametrize(
    "changes, needle",
    [
        ({"tail.n_links": 0}, "n_links"),
        ({"drag.law": "stokes"}, "drag.law"),
        ({"tail.joint": "hinge"}, "tail.joint"),
        ({"fluid.viscosity": -1.0}, "viscosity"),
        ({"tail.filament_radius": 0.0}, "filament_radius"),
        ({"dof": 3}, "dof"),
        ({"solver.method": "euler"}, "solver.method.*ros34pw2.*rodas4"),
        ({"solver.jacobian_reuse": 0}, "solver.jacobian_reuse"),
    ],
)
def test_bad_model_fields(changes: dict, needle: str) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match=needle):
        flagellum.Model.preset("thesis-flex").replace(changes)


def test_both_integration_formulas_give_the_same_tail() -> None:
    # RODAS (order 4) at its default rtol, ten times looser, against ROS34PW2 (order 3): mid-
    # transient each is within ~1e-4 of the converged answer, so they agree to 2.5e-4.
    ros = flagellum.simulate("thesis-flex", revolutions=3, solver__method="ros34pw2")
    rodas = flagellum.simulate(
        "thesis-flex", revolutions=3, solver__method="rodas4"
    )  # its default rtol 1e-5
    assert ros.finished and rodas.finished  # mid-transient by design: not_steady
    assert rodas.summary.propulsive_force == pytest.approx(ros.summary.propulsive_force, rel=2.5e-4)
    assert rodas.summary.motor_torque == pytest.approx(ros.summary.motor_torque, rel=2.5e-4)
    np.testing.assert_allclose(rodas.joint_angles[-1], ros.joint_angles[-1], atol=1e-4)
    # RODAS takes a fresh Jacobian every step; the W-method reuses one over several
    assert rodas.stats["jacobian_evals"] >= rodas.stats["steps"]
    assert ros.stats["jacobian_evals"] < ros.stats["steps"] / 5


def test_auto_picks_the_formula_by_set_up() -> None:
    # free space, no gravity: the exact joint Jacobian exists and `auto` is RODAS5 (a fresh
    # Jacobian every step); with walls and gravity (the bench model) it is ROS34PW2 (reused)
    free = flagellum.simulate("thesis-flex", revolutions=1)
    bench = flagellum.simulate("bench-flex-rec", revolutions=1)
    assert free.stats["jacobian_evals"] >= free.stats["steps"]
    assert bench.stats["jacobian_evals"] < bench.stats["steps"] / 5
    explicit = flagellum.simulate(
        "thesis-flex", revolutions=1, solver__method="rodas5", solver__rtol=1e-5
    )
    assert explicit.stats == free.stats
    rodas4 = flagellum.simulate("thesis-flex", revolutions=1, solver__method="rodas4")
    assert rodas4.stats["steps"] > free.stats["steps"]


def test_unknown_preset_lists_the_valid_ones() -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="thesis-flex"):
        flagellum.Model.load("no-such-preset")
    res = CliRunner().invoke(main, ["simulate", "no-such-preset"])
    assert res.exit_code == 2 and "thesis-flex" in res.stderr


def test_model_overrides_from_toml(tmp_path) -> None:
    path = tmp_path / "m.toml"
    path.write_text('base = "thesis-rigid"\ndof = 2\n[drive]\nomega = 2.0\n')
    m = flagellum.Model.from_toml(path)
    assert m["dof"] == 2 and m["drive.omega"] == 2.0 and m["tail.joint"] == "locked"


def test_cli_simulate_json_keys(tmp_path) -> None:
    out = tmp_path / "run.parquet"
    res = CliRunner().invoke(
        main, ["simulate", "thesis-rigid", "--omega", "3.14159", "-o", str(out), "--json"]
    )
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    for key in (
        "propulsive_force",
        "motor_torque",
        "lateral_force",
        "swimming_speed",
        "body_rotation_rate",
        "efficiency",
        "joint_angles",
        "helix_error",
        "revolutions_to_steady",
        "wall_time",
        "status",
    ):
        assert key in d
    assert out.exists()


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_inputs_name_their_field(value: float) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="`drive.omega`"):
        flagellum.Model.preset("thesis-flex").replace({"drive.omega": value})
    res = CliRunner().invoke(main, ["steady", "thesis-flex", "--omega", str(value)])
    assert res.exit_code == 2 and "drive.omega" in res.stderr
