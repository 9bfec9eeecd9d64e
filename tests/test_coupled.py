"""Nonlocal hydrodynamics in the lumped-link simulator: ``hydrodynamics = "stokeslet"``."""

from __future__ import annotations

import json
import math
import time

import pytest
from click.testing import CliRunner

import flagellum
from flagellum_cli.main import main

PI = math.pi


def test_default_is_local_and_old_models_stay_valid() -> None:
    m = flagellum.Model.load("thesis-rigid")
    d = m.to_dict()
    assert d["hydrodynamics"] == "local"
    assert d["solver"]["resistance_tolerance"] == pytest.approx(1e-3)
    del d["hydrodynamics"]
    del d["solver"]["resistance_tolerance"]
    assert flagellum.Model.from_dict(d).to_dict() == m.to_dict()


def test_rigid_stokeslet_thrust_is_positive_linear_and_odd_in_omega() -> None:
    run = lambda omega: flagellum.simulate(  # noqa: E731
        "thesis-rigid", omega=omega, revolutions=0.05, hydrodynamics="stokeslet"
    )
    s1, s2, sr = run(PI), run(2 * PI), run(-PI)
    local = flagellum.simulate("thesis-rigid", omega=PI, revolutions=0.05)
    f1 = s1.propulsive_force[0]
    print(
        f"thesis-rigid ω = π: stokeslet F_R0 = {f1:.4e} N, local Cox {local.propulsive_force[0]:.4e} N "
        f"(RFT 6.43e-9, ADAMS 3.72e-9, experiment 5.21e-9)"
    )
    assert f1 > 0 and s1.motor_torque[0] > 0
    assert f1 != pytest.approx(local.propulsive_force[0], rel=1e-3), "the option is used"
    assert s2.propulsive_force[0] == pytest.approx(2 * f1, rel=1e-9)
    assert sr.propulsive_force[0] == pytest.approx(-f1, rel=1e-9)
    assert s1.stats["resistance_evals"] == 1, s1.stats
    assert local.stats["resistance_evals"] == 0


def test_steady_stokeslet_converges_quickly_and_rigid_equals_transient() -> None:
    start = time.perf_counter()
    st = flagellum.steady("thesis-flex", hydrodynamics="stokeslet")
    elapsed = time.perf_counter() - start
    print(
        f"steady thesis-flex stokeslet: {elapsed:.3f} s, {st.iterations} iterations, F = {st.propulsive_force:.4e} N"
    )
    assert st.converged and st.propulsive_force > 0
    assert elapsed < 5.0, "target < 1 s; generous for a loaded machine"
    rigid = flagellum.steady("thesis-rigid", omega=PI, hydrodynamics="stokeslet")
    sim = flagellum.simulate("thesis-rigid", omega=PI, hydrodynamics="stokeslet", revolutions=0.05)
    assert rigid.propulsive_force == pytest.approx(sim.summary.propulsive_force, rel=1e-9)
    assert rigid.motor_torque == pytest.approx(sim.summary.motor_torque, rel=1e-9)


def test_unsupported_options_are_refused_by_name() -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="hydrodynamics"):
        flagellum.simulate("thesis-flex", hydrodynamics="bem")
    with pytest.raises(flagellum.InvalidParameterError, match="solver.resistance_tolerance"):
        flagellum.simulate(
            "thesis-flex", hydrodynamics="stokeslet", solver__resistance_tolerance=-1.0
        )


def test_cli_hydrodynamics_flag() -> None:
    res = CliRunner().invoke(
        main,
        [
            "simulate",
            "thesis-rigid",
            "--hydrodynamics",
            "stokeslet",
            "--revolutions",
            "0.05",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["stats"]["resistance_evals"] == 1
    local = json.loads(
        CliRunner()
        .invoke(main, ["simulate", "thesis-rigid", "--revolutions", "0.05", "--json"])
        .output
    )
    assert data["propulsive_force"] > 0
    assert data["propulsive_force"] != pytest.approx(local["propulsive_force"], rel=1e-3)
    res = CliRunner().invoke(main, ["simulate", "thesis-rigid", "--hydrodynamics", "bem"])
    assert res.exit_code != 0


def test_a_near_wall_adds_drag_and_a_far_one_changes_nothing() -> None:
    def thrust(**kw: object) -> float:
        s = flagellum.simulate(
            "thesis-rigid", omega=PI, hydrodynamics="stokeslet", revolutions=0.05, **kw
        )
        # a rigid tail is steady at once in free space and in a coaxial tube; beside a wall its
        # summary over a twentieth of a revolution is not a revolution's mean, and says so
        assert s.status == ("not_steady" if kw.get("walls") else "ok"), s.message
        return s.summary.propulsive_force

    free = thrust()
    far = thrust(walls=[{"point": [-1.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "kind": "side"}])
    near = thrust(walls=[{"point": [-2e-3, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "kind": "side"}])
    assert far == pytest.approx(free, rel=1e-3)
    assert near > free * 1.001
    with pytest.raises(flagellum.ModelValidityError):
        flagellum.steady(
            "thesis-rigid",
            hydrodynamics="stokeslet",
            walls=[{"point": [-2e-3, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "kind": "side"}],
        )


def test_coupling_the_body_raises_the_thrust_of_the_rigid_tail() -> None:
    """The body's no-slip surface next to the crank (surface points in the same resistance):
    +5…15 % on the held rigid tail's thrust, faster swimming at 2 DOF."""
    alone = flagellum.simulate(
        "thesis-rigid", omega=PI, hydrodynamics="stokeslet", revolutions=0.05
    )
    coupled = flagellum.simulate(
        "thesis-rigid", omega=PI, hydrodynamics="stokeslet", couple_body=True, revolutions=0.05
    )
    assert alone.ok and coupled.ok
    gain = coupled.summary.propulsive_force / alone.summary.propulsive_force - 1
    assert 0.05 < gain < 0.15, gain
    free_alone = flagellum.simulate(
        "thesis-rigid", omega=PI, dof=2, hydrodynamics="stokeslet", revolutions=0.5
    )
    free_coupled = flagellum.simulate(
        "thesis-rigid",
        omega=PI,
        dof=2,
        hydrodynamics="stokeslet",
        couple_body=True,
        revolutions=0.5,
    )
    assert free_coupled.summary.swimming_speed > free_alone.summary.swimming_speed > 0
    with pytest.raises(flagellum.InvalidParameterError, match="couple_body"):
        flagellum.simulate("thesis-rigid", couple_body=True)  # local drag has no body–tail coupling


def test_sweep_hydrodynamics_flag(tmp_path) -> None:
    grid = tmp_path / "g.toml"
    grid.write_text(
        'base = "thesis-rigid"\nmode = "steady"\ndof = 0\n[axes]\n"drive.omega" = [1.0, 2.0]\n'
    )
    res = CliRunner().invoke(
        main,
        ["sweep", str(grid), "-o", str(tmp_path / "s"), "--hydrodynamics", "stokeslet", "--json"],
    )
    assert res.exit_code == 0, res.output
    local = CliRunner().invoke(main, ["sweep", str(grid), "-o", str(tmp_path / "l"), "--json"])
    assert local.exit_code == 0
    a = flagellum.read(tmp_path / "s").column("propulsive_force").to_pylist()
    b = flagellum.read(tmp_path / "l").column("propulsive_force").to_pylist()
    assert a[1] == pytest.approx(2 * a[0], rel=1e-9) and a[0] != pytest.approx(b[0], rel=1e-3)
