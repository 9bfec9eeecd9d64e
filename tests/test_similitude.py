"""Similitude (SPEC §8)."""

from __future__ import annotations

import math

import pytest

import flagellum


def test_thesis_bench_ratios() -> None:
    s = flagellum.similitude()
    assert s.omega_ratio == pytest.approx(0.854, abs=5e-4)
    assert s.force_ratio == pytest.approx(102_173, abs=1.0)
    assert s.torque_ratio == pytest.approx(2_043_451, abs=1.0)


def test_pi_groups_are_equal_in_both_systems() -> None:
    s = flagellum.similitude(13.0, flagellum.Fluid(0.5, 900.0))
    length, omega, force, torque = 5e-3, 2.0, 3e-9, 1e-11
    pa = flagellum.pi_groups(flagellum.WATER, omega, length, force, torque)
    pb = flagellum.pi_groups(
        s.fluid_b,
        omega * s.omega_ratio,
        length * s.scale,
        force * s.force_ratio,
        torque * s.torque_ratio,
    )
    for key in pa:
        assert pb[key] == pytest.approx(pa[key], rel=1e-12), key


def test_identity_scaling() -> None:
    s = flagellum.similitude(1.0, flagellum.WATER)
    assert (s.omega_ratio, s.force_ratio, s.torque_ratio) == pytest.approx((1.0, 1.0, 1.0))


def test_motor_speed_conversion_eq_5_16() -> None:
    rpm = 3000.0
    w = flagellum.motor_speed_to_omega(rpm, 64.0, 0.853)
    assert w == pytest.approx(rpm / 60 / 64 / 0.853 * 2 * math.pi, rel=1e-14)


def test_adams_scaling_table_a1() -> None:
    from flagellum.similitude import ADAMS_SCALING

    assert ADAMS_SCALING == {
        "length": 1e3,
        "force": 1e3,
        "torque": 1e6,
        "density": 1e-9,
        "viscosity": 1e-3,
    }


@pytest.mark.parametrize("scale", [0.0, -2.0, float("nan")])
def test_bad_scale(scale: float) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="`scale`"):
        flagellum.similitude(scale)
