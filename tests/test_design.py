"""Design quantities (SPEC §1)."""

from __future__ import annotations

import math

import pytest

import flagellum


def test_reference_design_in_degrees() -> None:
    q = flagellum.design_quantities()
    assert math.degrees(q.pitch_angle) == pytest.approx(32.14, abs=0.01)
    assert math.degrees(q.joint_twist) == pytest.approx(38.10, abs=0.01)
    assert math.degrees(q.joint_deflection) == pytest.approx(24.12, abs=0.01)
    assert q.first_joint_deflection == pytest.approx(q.joint_deflection / 2, rel=1e-15)
    assert q.alpha == pytest.approx(5e-3 / q.centreline_wavelength, rel=1e-15)


def test_links_inscribe_the_osculating_circle() -> None:
    # chord L subtends the angle φ on a circle of radius R_c: L = 2 R_c sin(φ/2)
    for n in (4, 8, 16, 64):
        q = flagellum.design_quantities(n_links=n)
        assert q.link_length == pytest.approx(
            2 * q.curvature_radius * math.sin(q.joint_deflection / 2), rel=1e-12
        )
        # total turning over one wave does not depend on N for fine discretisation
    coarse = flagellum.design_quantities(n_links=64)
    fine = flagellum.design_quantities(n_links=128)
    assert 64 * coarse.joint_deflection == pytest.approx(128 * fine.joint_deflection, rel=1e-4)
    assert 128 * fine.joint_deflection == pytest.approx(
        coarse.centreline_wavelength / coarse.curvature_radius, rel=1e-4
    )


def test_torsion_and_curvature_of_the_helix() -> None:
    h = flagellum.Helix(wavelength=3e-3, amplitude=0.7e-3, filament_radius=0.05e-3)
    q = flagellum.design_quantities(h, n_links=8)
    c = h.wavelength / (2 * math.pi)
    b = h.amplitude
    assert q.torsion == pytest.approx(c / (b * b + c * c), rel=1e-12)
    assert q.curvature_radius == pytest.approx((b * b + c * c) / b, rel=1e-12)


def test_bejan_marden_reynolds_range_of_the_thesis() -> None:
    # Re ≈ 22–89 for μ = 4 … 1 cP (thesis §3.2.2)
    high = flagellum.design_quantities(fluid=flagellum.Fluid(1e-3, 1000.0)).bejan_marden_reynolds
    low = flagellum.design_quantities(fluid=flagellum.Fluid(4e-3, 1000.0)).bejan_marden_reynolds
    assert high == pytest.approx(88.9, abs=0.1)
    assert low == pytest.approx(22.2, abs=0.1)


def test_low_re_limit_scales_with_viscosity() -> None:
    w1 = flagellum.design_quantities(fluid=flagellum.Fluid(1e-3, 1000.0)).omega_max
    w4 = flagellum.design_quantities(fluid=flagellum.Fluid(4e-3, 1000.0)).omega_max
    assert w4 == pytest.approx(4 * w1, rel=1e-12)
    assert w1 == pytest.approx(19.7, abs=0.05)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(helix=flagellum.Helix(0.0, 0.5e-3, 0.06e-3)), "wavelength"),
        (dict(helix=flagellum.Helix(float("nan"), 0.5e-3, 0.06e-3)), "wavelength"),
        (dict(helix=flagellum.Helix(5e-3, -1.0, 0.06e-3)), "amplitude"),
        (dict(helix=flagellum.Helix(5e-3, 0.5e-3, 0.6e-3)), "filament_radius"),
        (dict(fluid=flagellum.Fluid(0.0, 1000.0)), "viscosity"),
        (dict(fluid=flagellum.Fluid(1e-3, float("inf"))), "density"),
        (dict(body_radius=-1e-3), "body_radius"),
        (dict(n_links=0), "n_links"),
        (dict(n_links=1), "n_links"),
        (dict(n_links=2.5), "n_links"),
    ],
)
def test_bad_input_names_the_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match=f"`{name}`"):
        flagellum.design_quantities(**kwargs)
    # and it is a ValueError
    with pytest.raises(ValueError):
        flagellum.design_quantities(**kwargs)
