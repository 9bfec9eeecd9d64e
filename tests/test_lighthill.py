"""Lighthill's helical-Stokeslet model (SPEC §7.2) through the bindings."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import flagellum
from flagellum_cli.main import main

PI = math.pi


def test_a1_straight_line_limit() -> None:
    # A₁(1) = 1 − Euler's γ (the straight-filament limit of eq 4.35)
    assert flagellum.analytic.lighthill_a1(1.0) == pytest.approx(1 - 0.5772156649015329, abs=1e-10)


def test_thesis_numbers_that_follow_from_chi() -> None:
    r = flagellum.lighthill(PI)
    # body rotation rate and torques implied by the thesis's §4.1.3 comparison with RFT
    assert r.body_rotation_rate[0] == pytest.approx(1.841, rel=0.01)
    assert r.motor_torque[0] == pytest.approx(5.78e-12, rel=0.01)
    assert r.fixed_motor_torque[0] == pytest.approx(1.407e-11, rel=0.015)


def test_torque_balance_on_the_body() -> None:
    r = flagellum.lighthill(2.0)
    radius, mu = 0.5e-3, 1e-3
    assert r.motor_torque[0] == pytest.approx(
        8 * PI * mu * radius**3 * r.body_rotation_rate[0], rel=1e-12
    )


def test_zero_thrust_speed_close_to_rft() -> None:
    r = flagellum.lighthill(PI)
    p = flagellum.rft_matrix()
    b = flagellum.Helix().amplitude
    omega_e = PI - r.body_rotation_rate[0]
    u0_rft = p["B"] / p["A"] * omega_e
    assert r.zero_thrust_speed[0] == pytest.approx(u0_rft, rel=0.05)
    assert flagellum.zero_thrust_speed_ratio(
        flagellum.design_quantities().pitch_angle, p["normal_drag"] / p["tangential_drag"]
    ) == pytest.approx(p["B"] / (p["A"] * b))


def test_linear_odd_and_handedness() -> None:
    w = np.array([-PI, PI, 2 * PI])
    r = flagellum.lighthill(w)
    assert r.swimming_speed[0] == pytest.approx(-r.swimming_speed[1], rel=1e-12)
    assert r.swimming_speed[2] == pytest.approx(2 * r.swimming_speed[1], rel=1e-12)
    left = flagellum.lighthill(PI, handedness="left")
    assert left.swimming_speed[0] == pytest.approx(-r.swimming_speed[1], rel=1e-12)
    assert left.motor_torque[0] == pytest.approx(r.motor_torque[1], rel=1e-12)


def test_no_fixed_body_thrust() -> None:
    with pytest.raises(flagellum.ModelValidityError, match="no fixed-body thrust"):
        flagellum.lighthill_fixed(PI)
    code = CliRunner().invoke(main, ["analytic", "lighthill", "--omega", "1", "--dof", "0"])
    assert code.exit_code == 2 and "no fixed-body thrust" in code.stderr


def test_chi_default_warns_for_another_helix() -> None:
    with pytest.warns(flagellum.ValidityWarning, match="chi"):
        flagellum.lighthill(PI, helix=flagellum.Helix(4e-3, 0.5e-3, 0.06e-3))
    with pytest.raises(flagellum.InvalidParameterError, match="chi"):
        flagellum.lighthill(PI, chi=-1.0)


def test_cli_lighthill_keys() -> None:
    res = CliRunner().invoke(main, ["analytic", "lighthill", "--omega", str(PI), "--json"])
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    assert set(d) >= {
        "swimming_speed",
        "body_rotation_rate",
        "propulsive_force",
        "motor_torque",
        "efficiency",
        "chi",
        "a1",
    }
    assert d["chi"] == 0.24
