"""Resistive-force theory for a rigid helix (SPEC §7.1)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import flagellum
from flagellum import Fluid, Helix

PI = math.pi


def direct_rft_integral(
    helix: Helix, fluid: Fluid, omega: float, n: int = 20000
) -> tuple[float, float]:
    """Thrust and torque of a helix rotating at ω about the body-held axis, from a direct
    quadrature of the local drag law along the centreline (an independent implementation).

    The right-handed helix r(s) = (b cos θ, b sin θ, c θ); turning at angular velocity −ω e_z
    (SPEC §5: the design sense), the point velocity is v = −ω e_z × r."""
    c_s, c_n = (flagellum.rft_matrix(helix, fluid)[k] for k in ("tangential_drag", "normal_drag"))
    b = helix.amplitude
    c = helix.wavelength / (2 * PI)
    theta = (np.arange(n) + 0.5) * 2 * PI / n
    r = np.stack([b * np.cos(theta), b * np.sin(theta), c * theta], axis=1)
    t = np.stack([-b * np.sin(theta), b * np.cos(theta), np.full(n, c)], axis=1)
    ds = np.linalg.norm(t, axis=1) * 2 * PI / n
    t /= np.linalg.norm(t, axis=1)[:, None]
    v = np.cross(np.array([0, 0, -omega]), r)
    vt = np.sum(v * t, axis=1)[:, None] * t
    f = -c_s * vt - c_n * (v - vt)  # force per length of the fluid on the filament
    force = (f * ds[:, None]).sum(axis=0)
    torque = (np.cross(r, f) * ds[:, None]).sum(axis=0)
    # thrust = fluid force along −z; motor torque = torque the motor supplies about −z
    return -force[2], torque[2]


def test_matches_a_direct_quadrature_of_the_drag_law() -> None:
    h, f = Helix(), flagellum.WATER
    thrust, torque = direct_rft_integral(h, f, PI)
    r = flagellum.rft(PI, dof=0, helix=h, fluid=f)
    assert r.propulsive_force[0] == pytest.approx(thrust, rel=1e-6)
    spin = flagellum.rft_matrix(h, f)["spin"]
    assert r.motor_torque[0] - spin * PI == pytest.approx(torque, rel=1e-6)


def test_thrust_is_linear_and_odd_in_omega() -> None:
    w = np.array([-2 * PI, -PI, 0.0, PI, 2 * PI])
    r = flagellum.rft(w, dof=0)
    f = r.propulsive_force
    assert f[2] == 0.0
    np.testing.assert_allclose(f[::-1], -f, rtol=1e-14)
    np.testing.assert_allclose(f[4], 2 * f[3], rtol=1e-14)
    assert f[3] > 0  # the reference design pushes forward at ω > 0
    r2 = flagellum.rft(w, dof=2)
    np.testing.assert_allclose(r2.swimming_speed[::-1], -r2.swimming_speed, rtol=1e-14)
    assert r2.swimming_speed[3] > 0


def test_no_thrust_without_drag_anisotropy() -> None:
    r = flagellum.rft([PI, 3.0], dof=0, coefficients="gamma", gamma=1.0)
    np.testing.assert_allclose(r.propulsive_force, 0.0, atol=1e-25)
    r2 = flagellum.rft(PI, dof=2, coefficients="gamma", gamma=1.0)
    assert abs(r2.swimming_speed[0]) < 1e-20


def test_handedness_flips_the_thrust() -> None:
    right = flagellum.rft(PI, dof=2, handedness="right")
    left = flagellum.rft(PI, dof=2, handedness="left")
    assert left.swimming_speed[0] == pytest.approx(-right.swimming_speed[0], rel=1e-14)
    assert left.body_rotation_rate[0] == pytest.approx(right.body_rotation_rate[0], rel=1e-14)
    assert left.efficiency[0] == pytest.approx(right.efficiency[0], rel=1e-14)


@pytest.mark.parametrize("coefficients", ["lighthill", "gray-hancock", "brokaw", "gamma"])
@pytest.mark.parametrize("eukaryotic", [False, True])
def test_two_dof_balances_hold_to_round_off(coefficients: str, eukaryotic: bool) -> None:
    omega = 2.5
    p = flagellum.rft_matrix(coefficients=coefficients)  # type: ignore[arg-type]
    r = flagellum.rft(omega, dof=2, coefficients=coefficients, eukaryotic=eukaryotic)  # type: ignore[arg-type]
    u, big_omega = r.swimming_speed[0], r.body_rotation_rate[0]
    mu, radius = 1e-3, 0.5e-3
    a_b, d_b = 6 * PI * mu * radius, 8 * PI * mu * radius**3
    omega_e = omega - big_omega
    # force: thrust of the tail minus its own drag equals the body drag
    assert p["B"] * omega_e - p["A"] * u == pytest.approx(a_b * u, rel=1e-12)
    # torque: what the fluid resists on the tail equals the counter-torque on the body
    if eukaryotic:
        tail_torque = (p["D"] - p["spin"]) * omega_e - p["B"] * u - p["spin"] * big_omega
    else:
        tail_torque = p["D"] * omega_e - p["B"] * u
    assert tail_torque == pytest.approx(d_b * big_omega, rel=1e-12)
    assert r.propulsive_force[0] == pytest.approx(a_b * u, rel=1e-14)
    assert r.motor_torque[0] == pytest.approx(d_b * big_omega, rel=1e-14)
    assert 0 < r.efficiency[0] < 1


def test_eukaryotic_over_prokaryotic_speed_eq_4_49() -> None:
    h = Helix()
    up = flagellum.rft(PI, dof=2).swimming_speed[0]
    ue = flagellum.rft(PI, dof=2, eukaryotic=True).swimming_speed[0]
    radius = 0.5e-3
    expected = 1 + h.filament_radius**2 * h.wavelength / (
        2 * radius**3 * math.sqrt(1 + 4 * PI**2 * (h.amplitude / h.wavelength) ** 2)
    )
    assert ue / up == pytest.approx(expected, rel=1e-12)
    assert ue / up == pytest.approx(1.06, abs=0.002)


def test_waves_scale_the_fixed_body_thrust() -> None:
    one = flagellum.rft(PI, waves=1.0).propulsive_force[0]
    two = flagellum.rft(PI, waves=2.0).propulsive_force[0]
    assert two == pytest.approx(2 * one, rel=1e-14)


def test_zero_thrust_speed_ratio_cross_check() -> None:
    p = flagellum.rft_matrix()
    beta = flagellum.design_quantities().pitch_angle
    ratio = p["normal_drag"] / p["tangential_drag"]
    b = Helix().amplitude
    assert p["B"] / (p["A"] * b) == pytest.approx(
        flagellum.zero_thrust_speed_ratio(beta, ratio), rel=1e-12
    )


def test_gray_hancock_gives_more_thrust_than_lighthill_here() -> None:
    # a different law is really used (and the ordering follows from C_n − C_s)
    lh = flagellum.rft_matrix(coefficients="lighthill")
    gh = flagellum.rft_matrix(coefficients="gray-hancock")
    assert (lh["B"] > gh["B"]) == (
        lh["normal_drag"] - lh["tangential_drag"] > gh["normal_drag"] - gh["tangential_drag"]
    )
    assert lh["B"] != gh["B"]


def test_user_coefficients() -> None:
    r = flagellum.rft(PI, coefficients="user", tangential_drag=1e-3, normal_drag=2e-3)
    p = flagellum.rft_matrix(coefficients="user", tangential_drag=1e-3, normal_drag=2e-3)
    assert r.propulsive_force[0] == pytest.approx(p["B"] * PI, rel=1e-14)
    with pytest.raises(flagellum.InvalidParameterError, match="tangential_drag"):
        flagellum.rft(PI, coefficients="user", tangential_drag=1e-3)


def test_validity_warning_above_the_low_re_limit() -> None:
    with pytest.warns(flagellum.ValidityWarning, match="low-Reynolds"):
        flagellum.rft(25.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        flagellum.rft(7 * PI * 0.89)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(dof=1), "dof"),
        (dict(coefficients="stokes"), "coefficients"),
        (dict(waves=0.0), "waves"),
        (dict(body_radius=0.0), "body_radius"),
        (dict(handedness="up"), "handedness"),
        (dict(gamma=-1.0, coefficients="gamma"), "gamma"),
    ],
)
def test_bad_input(kwargs: dict, name: str) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match=f"`{name}`"):
        flagellum.rft(PI, **kwargs)


def test_bad_omega() -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="omega"):
        flagellum.rft([1.0, float("nan")])
    with pytest.raises(flagellum.InvalidParameterError, match="omega"):
        flagellum.rft(np.ones((2, 2)))


def test_result_tables_carry_units() -> None:
    r = flagellum.rft(np.linspace(0, 2 * PI, 5), dof=2)
    t = r.to_arrow()
    assert t.num_rows == 5
    assert t.schema.field("propulsive_force").metadata[b"unit"] == b"N"
    assert t.schema.field("omega").metadata[b"unit"] == b"rad/s"
    df = r.to_pandas()
    assert list(df.columns)[0] == "omega"
