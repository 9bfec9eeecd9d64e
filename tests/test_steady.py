"""Steady states, stability and continuation (SPEC §6)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import flagellum
from flagellum_cli.main import main

PI = math.pi


@pytest.mark.parametrize("dof, revolutions", [(0, 30), (2, 60), (6, 12)])
def test_steady_agrees_with_the_transient(dof: int, revolutions: int) -> None:
    st = flagellum.steady("thesis-flex", omega=2 * PI, dof=dof)
    assert st.converged and st.stable
    sim = flagellum.simulate("thesis-flex", omega=2 * PI, dof=dof, revolutions=revolutions)
    assert sim.summary.propulsive_force == pytest.approx(st.propulsive_force, rel=0.01)
    assert sim.summary.motor_torque == pytest.approx(st.motor_torque, rel=0.01)
    np.testing.assert_allclose(
        np.degrees(sim.summary.joint_angles), np.degrees(st.joint_angles), atol=0.5
    )
    if dof:
        assert sim.summary.swimming_speed == pytest.approx(st.swimming_speed, rel=0.01)
        assert sim.summary.body_rotation_rate == pytest.approx(st.body_rotation_rate, rel=0.01)


def test_rigid_tail_steady_equals_transient_exactly() -> None:
    st = flagellum.steady("thesis-rigid", omega=PI)
    sim = flagellum.simulate("thesis-rigid", omega=PI)
    assert st.propulsive_force == pytest.approx(sim.summary.propulsive_force, rel=1e-9)
    assert st.motor_torque == pytest.approx(sim.summary.motor_torque, rel=1e-9)


def test_stability_flag_matches_a_perturbed_transient() -> None:
    st = flagellum.steady("thesis-flex", omega=2 * PI)
    assert st.stable
    kicked = [a + 0.05 for a in st.joint_angles]
    sim = flagellum.simulate(
        "thesis-flex", omega=2 * PI, revolutions=30, tail__start={"angles": kicked}
    )
    np.testing.assert_allclose(sim.summary.joint_angles, st.joint_angles, atol=np.radians(0.5))
    # the slowest mode decays at the rate of the leading eigenvalue
    assert st.eigenvalues[0][0] < 0


def test_continuation_reproduces_individual_solves() -> None:
    branch = flagellum.continuation("thesis-flex", param="drive.omega", start=3.0, stop=12.0)
    assert branch.end == "reached" and len(branch) > 5
    assert branch.values[0] == 3.0 and branch.values[-1] == 12.0
    for k in np.linspace(0, len(branch) - 1, 5).astype(int):
        single = flagellum.steady("thesis-flex", omega=float(branch.values[k]))
        assert single.converged
        np.testing.assert_allclose(single.joint_angles, branch.states[k].joint_angles, atol=1e-6)
        assert single.propulsive_force == pytest.approx(branch.states[k].propulsive_force, rel=1e-6)
    t = branch.to_arrow()
    assert {"drive_omega", "propulsive_force", "stable", "fold"} <= set(t.column_names)


def test_set_ups_without_rotation_invariance_are_refused() -> None:
    with pytest.raises(flagellum.ModelValidityError, match="simulate"):
        flagellum.steady("bench-rigid")


def test_cli_steady_and_continue(tmp_path) -> None:
    res = CliRunner().invoke(main, ["steady", "thesis-flex", "--omega", "6.283", "--json"])
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    for key in (
        "propulsive_force",
        "motor_torque",
        "converged",
        "stable",
        "iterations",
        "residual",
        "eigenvalues",
        "wall_time",
        "joint_angles",
    ):
        assert key in d
    assert d["converged"] and d["stable"]
    out = tmp_path / "branch.parquet"
    res = CliRunner().invoke(
        main,
        [
            "continue",
            "thesis-flex",
            "--param",
            "drive.omega",
            "--from",
            "2",
            "--to",
            "8",
            "-o",
            str(out),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["points"] > 3 and d["folds"] == [] and out.exists()
    res = CliRunner().invoke(main, ["steady", "bench-rigid"])
    assert res.exit_code == 2 and "simulate" in res.stderr


@pytest.mark.parametrize("dof", [0, 2, 6])
def test_sensitivities_match_central_differences_of_steady_states(dof: int) -> None:
    """d(output)/d(field) by the implicit function theorem in the core against central
    differences of two full steady solves (relative 1e-5 of the output's scale)."""
    m = flagellum.Model.preset("thesis-flex").replace({"dof": dof, "drive.omega": 8.0})
    paths = ["omega", "tail.stiffness_scale", "crank.tilt"]
    s = flagellum.steady(m, sensitivities=paths)
    assert s.sensitivities is not None
    assert list(s.sensitivities) == ["drive.omega", "tail.stiffness_scale", "crank.tilt"]
    for path, derivatives in s.sensitivities.items():
        p = float(m.get(path))
        # the differences converge on the core's value as h² (1e-3: 2e-5 relative; 1e-4: 2e-7)
        h = 1e-4 * abs(p)
        plus = flagellum.steady(m.replace({path: p + h}), guess=s.joint_angles)
        minus = flagellum.steady(m.replace({path: p - h}), guess=s.joint_angles)
        for name in ("propulsive_force", "motor_torque", "helix_error", "efficiency"):
            d = derivatives[name]
            if dof == 0 and name == "efficiency":
                assert d is None
                continue
            ref = (getattr(plus, name) - getattr(minus, name)) / (2 * h)
            scale = max(abs(ref), abs(getattr(s, name)) / abs(p))
            assert d == pytest.approx(ref, abs=1e-5 * scale), (path, name)
        ref_q = (np.array(plus.joint_angles) - np.array(minus.joint_angles)) / (2 * h)
        assert np.allclose(derivatives["joint_angles"], ref_q, atol=1e-5 * np.abs(ref_q).max())


def test_sensitivities_refuse_what_has_no_derivative() -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="tail.n_links"):
        flagellum.steady("thesis-flex", sensitivities=["tail.n_links"])
    with pytest.raises(flagellum.InvalidParameterError, match="`sensitivities`"):
        flagellum.steady("thesis-flex", sensitivities="drive.omega")
    assert flagellum.steady("thesis-flex").sensitivities is None


def test_cli_sensitivity_json() -> None:
    res = CliRunner().invoke(
        main,
        ["steady", "thesis-flex", "--dof", "2", "--sensitivity", "drive.omega", "--json"],
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    d = data["sensitivities"]["drive.omega"]
    s = flagellum.steady("thesis-flex", dof=2, sensitivities=["drive.omega"])
    assert s.sensitivities is not None
    assert d["propulsive_force"] == s.sensitivities["drive.omega"]["propulsive_force"]
    assert len(d["joint_angles"]) == len(s.joint_angles)
    bad = CliRunner().invoke(main, ["steady", "thesis-flex", "--sensitivity", "tail.joint"])
    assert bad.exit_code == 2 and "tail.joint" in bad.output
